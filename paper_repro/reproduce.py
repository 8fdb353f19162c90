"""``reproduce``, ``figures`` and ``check``: every paper artefact, the summary, the verdict table.

* ``reproduce`` runs every experiment of :data:`EXPERIMENT_ORDER` (all runs in two pooled sweeps:
  the ones that need no threshold, then the lazy ones with T from Fig 4), writes
  ``<results>/summary.json`` and, at full scale, the figures in ``figures/`` and the verdict table
  of ``REPRODUCE.md`` (between its markers). Other scales write figures and the table under the
  results directory, so a quick run never overwrites the committed full-run artefacts.
* ``figures`` does the same from stored runs only (no training).
* ``check`` compares a summary with committed expectations, claim by claim.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from paper_repro.claims import CLAIMS, Measurement
from paper_repro.experiment import (
    EXPERIMENT_ORDER,
    SCALES,
    Context,
    MissingRuns,
    build_context,
    load_experiment,
    method_overrides,
    print_measurements,
    run_experiment,
)
from paper_repro.paths import REPRODUCE_MD, require_checkout
from paper_repro.provenance import code_version, provenance
from paper_repro.runner import RunSpec, run_sweep
from paper_repro.store import write_atomic

__all__ = ["BEGIN", "END", "check_summary", "reproduce"]

BEGIN = "<!-- BEGIN GENERATED VERDICTS (python -m paper_repro reproduce) -->"
END = "<!-- END GENERATED VERDICTS -->"

#: How far a re-run may move from the committed value before ``check`` fails, per rule, in the
#: claim's units. Declared with the claims, before any measurement; ``effect`` / ``value`` /
#: ``ratio`` use the claim's own tolerance.
CHECK_TOLERANCE: dict[str, float] = {
    "fig4.threshold": 0.5,  # relative: T within ±50 % of the committed T
    "fig5.step_sweep": 0.10,
    "claim.no_loss": 0.20,
    "claim.scaling": 0.5,  # relative: ratio 20x20 / 10x10 time
    "fig9.stability": 0.25,
}
RELATIVE_CHECK = {"fig4.threshold", "claim.scaling"}


def first_phase(ctx: Context) -> list[RunSpec]:
    """The runs that need no threshold: traditional, the step sweep, no-repetition."""
    p = ctx.protocol
    first: list[RunSpec] = []
    for maze in p.mazes:
        first += ctx.specs("traditional", [maze]) + ctx.specs("norep", [maze])
        first += [s for n in p.sweep_n if n > 1 for s in ctx.specs("traditional", [maze], train_every=n)]
    return first


def _lazy_specs(ctx: Context) -> list[RunSpec]:
    out: list[RunSpec] = []
    for maze in ctx.protocol.mazes:
        for method in ("lazy", "combined"):
            out += ctx.specs(method, [maze], **method_overrides(ctx, method, maze))
    return out


def scaling(ctx: Context) -> Measurement:
    """claim.scaling: training time grows with maze size (traditional runs)."""
    import numpy as np
    from scipy import stats as st

    from paper_repro.experiment import column, time_to_solve

    means = {}
    per = {}
    for maze in ctx.protocol.mazes:
        per[maze] = np.array(column(ctx.by_seed("traditional", maze), time_to_solve))
        means[maze] = float(np.nanmean(per[maze]))
    order = [m for m in ("10x10", "15x15", "20x20") if m in means]
    increasing = all(means[a] < means[b] for a, b in itertools.pairwise(order))
    p = float("nan")
    ratio = float("nan")
    if "10x10" in per and "20x20" in per:
        d = per["20x20"] - per["10x10"]
        p = float(st.wilcoxon(d).pvalue) if np.any(d != 0) else float("nan")
        ratio = means["20x20"] / means["10x10"]
    if len(order) < 2:
        v = "inconclusive"
    else:
        v = "reproduced" if increasing and p < 0.05 else "partly" if increasing else "not reproduced"
    return Measurement(
        "claim.scaling",
        ratio,
        None,
        None,
        len(ctx.protocol.seeds),
        verdict=v,
        details={
            "ours_is": "mean time 20x20 / mean time 10x10",
            "mean_time_s": means,
            "wilcoxon_p_20_vs_10": p,
        },
    )


def reproduce(args: argparse.Namespace, *, offline: bool = False) -> dict[str, Any]:
    require_checkout("figures" if offline else "reproduce", EXPERIMENT_ORDER)
    ctx = build_context(args, offline=offline)
    full = ctx.protocol.name == "full" and list(ctx.protocol.seeds) == list(SCALES["full"].seeds)
    return run_all(
        ctx, fresh=not offline and not args.resume, update_docs=full and args.update_docs is not False
    )


def run_all(ctx: Context, *, fresh: bool = False, update_docs: bool = False) -> dict[str, Any]:
    """Every experiment on one context; writes summary.json and verdicts.md in the results dir."""
    results_dir = Path(ctx.sweep["results_dir"])
    t0 = time.perf_counter()
    if not ctx.offline:
        if fresh:
            run_sweep([], **dict(ctx.sweep, resume=False, progress=False))  # start from empty
        ctx.run(first_phase(ctx), desc="runs (1/2)")
        ctx.run(_lazy_specs(ctx), desc="runs (2/2, lazy)")
    measurements: list[Measurement] = []
    for name in EXPERIMENT_ORDER:
        measurements += run_experiment(load_experiment(name), ctx)
    measurements.append(scaling(ctx))
    order = {cid: i for i, cid in enumerate(CLAIMS)}
    measurements.sort(key=lambda m: order[m.claim])
    elapsed = time.perf_counter() - t0
    summary = {
        "scale": ctx.protocol.name,
        "seeds": list(ctx.protocol.seeds),
        "mazes": list(ctx.protocol.mazes),
        "protocol": {"overrides": dict(ctx.protocol.overrides), "sweep_n": list(ctx.protocol.sweep_n)},
        "thresholds": {m: ctx.threshold(m) for m in ctx.protocol.mazes},
        "total_wall_time_s": elapsed,
        "offline": ctx.offline,
        "code_version": code_version(),
        "provenance": provenance(),
        "failures": [s.label for s in ctx.failures],
        "claims": {m.claim: m.to_dict() for m in measurements},
    }
    write_atomic(results_dir / "summary.json", json.dumps(summary, indent=1, allow_nan=False))
    table = verdict_table(summary)
    write_atomic(results_dir / "verdicts.md", table + "\n")
    if update_docs:
        update_reproduce_md(table)
    print_measurements(measurements)
    print(f"summary: {results_dir / 'summary.json'}  figures: {ctx.figures_dir}  ({elapsed:.0f} s)")
    return summary


def _fmt(v: Any, pct: bool) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{100 * v:+.1f} %" if pct else f"{v:.4g}"
    return str(v)


def verdict_table(summary: dict[str, Any]) -> str:
    rows = [
        f"Scale `{summary['scale']}`, seeds {_seed_text(summary['seeds'])}, code `{summary['code_version']}`, "
        f"git `{summary['provenance'].get('git_revision')}`, {summary['provenance'].get('date_utc', '')[:10]}, "
        f"total {summary['total_wall_time_s'] / 60:.1f} min.",
        "",
        "| claim | paper | ours | 95 % CI | n | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for cid, m in summary["claims"].items():
        pct = CLAIMS[cid].rule == "effect" or cid.startswith("table2.pct") or cid == "fig5.step_sweep"
        ci = f"[{_fmt(m['ci_low'], pct)}, {_fmt(m['ci_high'], pct)}]" if m["ci_low"] is not None else ""
        paper = m["paper_text"] or str(m["paper"])
        rows.append(
            f"| `{cid}` | {paper} | {_fmt(m['ours'], pct)} | {ci} | {m['n'] or ''} | {m['verdict']} |"
        )
    return "\n".join(rows)


def _seed_text(seeds: Sequence[int]) -> str:
    s = list(seeds)
    return f"{s[0]}–{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))


def update_reproduce_md(table: str, path: Path = REPRODUCE_MD) -> None:
    text = path.read_text() if path.exists() else f"# Reproduction\n\n{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text += f"\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    write_atomic(path, f"{head}{BEGIN}\n{table}\n{END}{tail}")


# -- check ------------------------------------------------------------------------------------
#: Claims whose number is a wall-clock time (everything else is computed from deterministic runs
#: and is bit-identical on a re-run).
TIMING_CLAIMS = frozenset(
    {"fig5.step_sweep", "claim.scaling"}
    | {f"{p}.{m}" for p in ("fig6.lazy", "fig7.norep", "fig8.combined") for m in ("10", "15", "20", "mean")}
)
#: ``--timing counts``: how far a timing claim's number may move (absolute, in fractions; relative
#: for claim.scaling). Declared from two back-to-back quick runs on one idle 2-core machine, which
#: differed by up to 0.23 on these claims (REPRODUCE.md).
TIMING_NOISE = 0.5
#: The deterministic counts behind a timing claim, compared exactly under ``--timing counts``.
COUNT_KEYS = frozenset(
    {
        "success_rate",
        "median_updates",
        "median_env_steps",
        "updates_change_of_mean",
        "env_steps_change_of_mean",
    }
)


def _counts(obj: Any, path: str = "") -> dict[str, Any]:
    """Every COUNT_KEYS value anywhere in a claim's details, keyed by its path."""
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            p = f"{path}.{k}" if path else str(k)
            if k in COUNT_KEYS and not isinstance(v, (dict, list)):
                out[p] = v
            else:
                out.update(_counts(v, p))
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def check_summary(
    summary: dict[str, Any], expected: dict[str, Any], *, timing: str = "strict"
) -> list[tuple[str, bool, str]]:
    """Per expected claim: (id, passed, reason).

    ``timing="strict"``: every claim's verdict must match and its number lie within the check
    tolerance of the expected number. ``timing="counts"`` (CI's quick check): the same for every
    claim computed from deterministic runs; for a wall-time claim, the deterministic counts behind
    it (success rates, updates, env steps) must match exactly and its number lie within
    ``TIMING_NOISE``, and its verdict is not compared (wall time on a shared machine moves verdicts
    near a tolerance boundary; see REPRODUCE.md).
    """
    if timing not in ("strict", "counts"):
        raise ValueError(f"unknown timing mode {timing!r}")
    out = []
    got = summary.get("claims", {})
    for cid, exp in expected.get("claims", {}).items():
        m = got.get(cid)
        if m is None:
            out.append((cid, False, "missing from the summary"))
            continue
        reasons = []
        loose = timing == "counts" and cid in TIMING_CLAIMS
        if loose:
            mine, theirs = _counts(m.get("details")), _counts(exp.get("details"))
            for key in sorted(set(mine) | set(theirs)):
                if not _same(mine.get(key), theirs.get(key)):
                    reasons.append(f"count {key}: {mine.get(key)!r} != expected {theirs.get(key)!r}")
        elif m["verdict"] != exp["verdict"]:
            reasons.append(f"verdict {m['verdict']!r} != expected {exp['verdict']!r}")
        a, b = m["ours"], exp["ours"]
        rule = CLAIMS[cid].rule
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            tol = TIMING_NOISE if loose else CHECK_TOLERANCE.get(cid, CLAIMS[cid].tolerance)
            if rule == "ratio":
                ok = b != 0 and a / b <= tol and b / a <= tol if a and b else a == b
            elif cid in RELATIVE_CHECK:
                ok = abs(a - b) <= tol * abs(b)
            elif tol is None:
                ok = a == b
            else:
                ok = abs(a - b) <= tol
            if not ok:
                reasons.append(f"ours {a:.4g} is not within tolerance {tol} of expected {b:.4g}")
        elif a != b and not (a is None and b is None):
            reasons.append(f"ours {a!r} != expected {b!r}")
        out.append((cid, not reasons, "; ".join(reasons) or f"{_fmt(a, False)} ~ {_fmt(b, False)}"))
    return out


def cmd_check(args: argparse.Namespace) -> int:
    def load(p: Path) -> dict[str, Any]:
        try:
            if p.stat().st_size > 16 * 2**20:
                raise ValueError("file too large")
            return json.loads(p.read_text())
        except (OSError, ValueError) as e:
            raise ValueError(f"cannot read {p}: {e}") from None

    rows = check_summary(load(args.summary), load(args.expected), timing=args.timing)
    for cid, ok, reason in rows:
        print(f"{'PASS' if ok else 'FAIL'}  {cid:22s} {reason}")
    failed = sum(not ok for _, ok, _ in rows)
    print(f"{len(rows) - failed} passed, {failed} failed")
    return 1 if failed else 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    summary = reproduce(args)
    if summary["failures"]:
        print(f"{len(summary['failures'])} runs failed: {', '.join(summary['failures'])}", file=sys.stderr)
        return 1
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    args.resume = True
    try:
        reproduce(args, offline=True)
    except MissingRuns as e:
        print(f"paper_repro figures: error: {e}", file=sys.stderr)
        return 2
    return 0
