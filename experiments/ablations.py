"""Sensitivity of the headline numbers to the choices the paper leaves open.

For each ambiguity that can move a headline, the three headline comparisons (Fig 6 lazy, Fig 7
no repetition, Fig 8 both; the paper's statistic: mean over mazes of the relative change of the
mean wall seconds until solved, with a paired BCa bootstrap CI over seeds) and the success rates
are recomputed under the alternative choice, with T recalibrated on that variant's own
traditional runs exactly as Fig 4 does. A11 needs no new runs: the
fixed-budget reading of the baseline runs is reported beside the until-solved one. Every row
also shows the traditional success rate per maze. The fidelity rows (A9, A14, A18,
A44–A47) test the TensorFlow-1 lineage of Morvan's code and the register's consequential choices.

Readings of each row (declared before the full-scale run on the compiled trainer): the paper's
wall seconds until solved (``until_solved``), the same statistic on MODELLED seconds until solved
(``until_solved_modelled``: Σ count × the committed unit costs, ``cost_model``; deterministic, so
it is the one to read when rows ran beside other work on a shared machine), and A11's fixed
budget. The modelled reading uses the 2-10-10-4 net's unit costs for every row, so on the A7 and
A20 rows (other nets) it weighs updates as that net's; it is marked there.

Primary readings (declared before their run on the unfused kernel, register A54-A57): the rows
whose conclusion the primary endpoints could change (:data:`PRIMARY_ROWS`: the baseline, whose
fixed-schedule reading is A11, then A18 and A45) are also read on the study's primary endpoints,
with the lazy arms followed to the equal-compute horizon as in ``primary_endpoints``: compute to
solve at ρ = 2 and 32, the first 300 episodes' compute and the greedy policy's success after them,
updates and env steps to solve. Each is the mean over mazes, from a percentile bootstrap over the
seed pairs stratified by maze (``endpoints.paired_estimate``), labelled by where its 95 % CI lies
(``verdicts.direction``); no Holm here: an ablation row is a sensitivity check, not a claim.

``python experiments/ablations.py [--scale quick|full] [--only A3,A7]``; ``nox -s ablations``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.config import LAZY_METHODS
from paper_repro.core.jsonsafe import json_safe
from paper_repro.plotting import METHOD_COLORS, figure
from paper_repro.report.beyond import ablation_primary_table
from paper_repro.scripts import cli_main
from paper_repro.stats import paired as stats
from paper_repro.store.cache import write_atomic
from paper_repro.store.provenance import code_version, provenance
from paper_repro.study.claims import CLAIMS, PRIMARY_ENDPOINTS, Measurement
from paper_repro.study.context import Context
from paper_repro.study.endpoints import ENDPOINT_FUNCTIONS, paired_estimate
from paper_repro.study.measures import budget_time, column, success, time_to_solve
from paper_repro.study.verdicts import direction

NAME = "ablations"

#: variant name -> (ambiguity, overrides for every arm, overrides for the lazy arms only)
VARIANTS: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "baseline": ("-", {}, {}),
    "A1 high loss -> C2=6 (reversed)": ("A1", {}, {"lazy.reverse": True}),
    "A2 signal net_diff": ("A2", {}, {"lazy.signal": "net_diff"}),
    "A3 C3=32": ("A3", {"learning_starts": 32}, {}),
    "A3 C3=1000": ("A3", {"learning_starts": 1000}, {}),
    "A4 terminal walls": ("A4", {"maze.wall_terminal": True}, {}),
    "A7 2-10-4 net": ("A7", {"hidden": (10,)}, {}),
    "A12 K=1": ("A12", {"solved_k": 1}, {}),
    "A12 K=10": ("A12", {"solved_k": 10}, {}),
    "A20 2-64-64-4 net": ("A20", {"hidden": (64, 64)}, {}),
    # fidelity to the TF1 lineage and the register's consequential choices
    "A44 norep: skip the store (§3.2 reading 2)": ("A44", {"norep_rule": "skip_store"}, {}),
    "A45 TF1 RMSProp": ("A45", {"optimizer": "tf1_rmsprop"}, {}),
    "A45 Morvan loss (mse / 4)": ("A45", {"loss": "morvan"}, {}),
    "A45 Morvan's optimiser (TF1 RMSProp + loss)": (
        "A45",
        {"optimizer": "tf1_rmsprop", "loss": "morvan"},
        {},
    ),
    "A9 Adam, same lr": ("A9", {"optimizer": "adam"}, {}),
    "A46 target every 200 env steps": ("A46", {"target_update_unit": "env_steps"}, {}),
    "A47 check every 500 env steps": ("A47", {"check_every": 500}, {}),
    "A18 fixed start": ("A18", {"exploring_starts": False}, {}),
    "A14 cap 1x free cells": ("A14", {"maze.max_steps_factor": 1.0}, {}),
    "A14 cap 4x free cells": ("A14", {"maze.max_steps_factor": 4.0}, {}),
}
#: the quick scale's rows: four of the original ones and three fidelity rows (Morvan's whole
#: optimiser, the target period in env steps, the skip-store reading of norep)
QUICK_VARIANTS = (
    "baseline",
    "A1 high loss -> C2=6 (reversed)",
    "A2 signal net_diff",
    "A4 terminal walls",
    "A7 2-10-4 net",
    "A45 Morvan's optimiser (TF1 RMSProp + loss)",
    "A46 target every 200 env steps",
    "A44 norep: skip the store (§3.2 reading 2)",
)
#: overrides that only the norep arms (norep, combined) read: the other arms run without them, so
#: they share the baseline's runs (and T) instead of repeating identical runs under a new key
NOREP_ONLY = frozenset({"norep_rule"})
NOREP_METHODS = ("norep", "combined")
METHODS = ("lazy", "norep", "combined")
#: the paper's headline of each method (claims registry): mean over mazes
PAPER_CLAIM = {"lazy": "fig6.lazy.mean", "norep": "fig7.norep.mean", "combined": "fig8.combined.mean"}
#: A11 needs no runs of its own: the baseline runs timed over a fixed budget of episodes
A11_ROW = "A11 fixed budget (first 300 episodes)"
#: the ambiguities whose rows are also read on the primary endpoints (with the baseline's)
PRIMARY_ROWS = ("A18", "A45")


def common_overrides(variant: str, method: str) -> dict[str, Any]:
    """The variant's overrides for every arm, without the norep-only ones outside the norep arms."""
    _, common, _ = VARIANTS[variant]
    return {k: v for k, v in common.items() if method in NOREP_METHODS or k not in NOREP_ONLY}


def arm_overrides(ctx: Context, method: str, maze: str, variant: str) -> dict[str, Any]:
    """The variant's overrides for one arm; the lazy arms get T recalibrated under the variant, on the
    first calibration draw (every seed of a variant's arm shares one T, as at full scale)."""
    _, _, lazy = VARIANTS[variant]
    return ctx.method_overrides(method, maze, draw=0, **common_overrides(variant, method), **lazy)


def variant_rows(ctx: Context, variant: str) -> dict[str, Any]:
    common = common_overrides(variant, "traditional")
    mazes = list(ctx.protocol.mazes)
    ctx.run(
        [s for m in mazes for s in ctx.specs("traditional", [m], **common)], desc=f"{variant}: traditional"
    )
    lazy_specs = [
        s
        for m in mazes
        for meth in METHODS
        for s in ctx.specs(meth, [m], **arm_overrides(ctx, meth, m, variant))
    ]
    ctx.run(lazy_specs, desc=f"{variant}: methods")
    overrides = {**VARIANTS[variant][1], **VARIANTS[variant][2]}
    row: dict[str, Any] = {"ambiguity": VARIANTS[variant][0], "overrides": overrides}
    base = {m: ctx.by_seed("traditional", m, **common) for m in mazes}
    row["success"] = {"traditional": float(np.mean([success(r) for m in mazes for r in base[m] if r]))}
    row["traditional_success_per_maze"] = {m: _rate(base[m]) for m in mazes}

    def modelled(r: Any) -> float:
        return ctx.modelled(r, "solved")

    for meth in METHODS:
        pairs, pairs_budget, pairs_modelled, succ = [], [], [], []
        for m in mazes:
            treat = ctx.by_seed(meth, m, **arm_overrides(ctx, meth, m, variant))
            pairs.append((column(base[m], time_to_solve), column(treat, time_to_solve)))
            pairs_budget.append((column(base[m], budget_time), column(treat, budget_time)))
            pairs_modelled.append((column(base[m], modelled), column(treat, modelled)))
            succ += [success(r) for r in treat if r]
        readings = (
            ("until_solved", pairs),
            ("fixed_budget", pairs_budget),
            ("until_solved_modelled", pairs_modelled),
        )
        for key, p in readings:
            # the paper's statistic, as in the claims: mean over mazes of the change of mean time
            c = stats.compare_ratio_of_means(p, n_resamples=ctx.protocol.n_resamples, seed=0)
            row.setdefault(meth, {})[key] = {
                "mean": c.rel_change,
                "ci": [c.ci_low, c.ci_high],
                "n": c.n,
                "p_value": c.p_value,
            }
        row["success"][meth] = float(np.mean(succ)) if succ else None
    if variant == "baseline" or VARIANTS[variant][0] in PRIMARY_ROWS:
        row["primary"] = primary_readings(ctx, variant, base)
    return row


def primary_readings(ctx: Context, variant: str, base: dict[str, list[Any]]) -> dict[str, Any]:
    """Per method and primary endpoint, the mean over mazes of the change against traditional
    (``base``: the variant's traditional runs per maze), its 95 % CI, n and direction label; the
    lazy methods' arms followed to the equal-compute horizon (``Context.follow_budget``)."""
    mazes = list(base)
    followed = {
        (meth, m): ctx.by_seed(meth, m, **arm_overrides(ctx, meth, m, variant),
                               **(ctx.follow_budget if meth in LAZY_METHODS else {}))
        for meth in METHODS
        for m in mazes
    }  # fmt: skip
    out: dict[str, Any] = {}
    for meth in METHODS:
        for endpoint in PRIMARY_ENDPOINTS:
            fn, kind = ENDPOINT_FUNCTIONS[endpoint]

            def values(runs: list[Any], fn: Any = fn) -> list[float]:
                return [fn(r, ctx.budget)[0] if r is not None else float("nan") for r in runs]

            strata = {m: (values(base[m]), values(followed[meth, m])) for m in mazes}
            est = paired_estimate(strata, kind=kind, family_size=1, n_resamples=ctx.protocol.n_resamples, seed=0)
            out.setdefault(meth, {})[endpoint] = {
                "estimate": est["estimate"],
                "ci": est["ci"],
                "n": est["n"],
                "kind": kind,
                "direction": direction(tuple(est["ci"])),
            }
    return out


def _rate(runs: list[Any]) -> float | None:
    """Success rate of the runs that exist (None if none does)."""
    done = [success(r) for r in runs if r is not None]
    return float(np.mean(done)) if done else None


#: the readings the table and figure show: (key in a row, label); the A11 row is wall-only
SHOWN = (("until_solved", "wall s"), ("until_solved_modelled", "modelled s"))
#: rows whose net is not the 2-10-10-4 the unit costs were measured on (their modelled reading
#: weighs an update as that net's)
OTHER_NET = ("A7", "A20")


def display_rows(rows: dict[str, dict[str, Any]], reading: str = "until_solved") -> dict[str, dict[str, Any]]:
    """The table's rows: each variant's ``reading`` (a row key: ``until_solved`` or
    ``until_solved_modelled``), with the A11 row right after baseline under the wall reading.

    Each value maps a method to its ``{"mean", "ci", "n", "p_value"}`` and ``"success"`` to the
    success rates; the A11 row is the baseline runs' fixed-budget reading (same runs, same success).
    """
    out: dict[str, dict[str, Any]] = {}
    for name, r in rows.items():
        per_maze = r.get("traditional_success_per_maze", {})
        if reading not in r[METHODS[0]]:  # a summary from before the modelled reading existed
            continue
        label = (
            f"{name} (unit costs of 2-10-10-4)"
            if reading != "until_solved" and r["ambiguity"] in OTHER_NET
            else name
        )
        out[label] = {
            **{m: r[m][reading] for m in METHODS},
            "success": r["success"],
            "per_maze": per_maze,
        }
        if name == "baseline" and reading == "until_solved":
            out[A11_ROW] = {
                **{m: r[m]["fixed_budget"] for m in METHODS},
                "success": r["success"],
                "per_maze": per_maze,
            }
    return out


def markdown(rows: dict[str, dict[str, Any]]) -> str:
    """One table per shown reading (:data:`SHOWN`)."""

    def cell(d: dict[str, Any]) -> str:
        if d["mean"] is None:
            return "–"
        lo, hi = d["ci"]
        if lo is None or hi is None:
            return f"{100 * d['mean']:+.1f} % [no CI]"
        return f"{100 * d['mean']:+.1f} % [{100 * lo:+.1f}, {100 * hi:+.1f}]"

    def rate(v: float | None) -> str:
        return "–" if v is None else f"{v:.2f}"

    paper = " | ".join(CLAIMS[PAPER_CLAIM[m]].paper_text for m in METHODS)
    out: list[str] = []
    for reading, label in SHOWN:
        shown = display_rows(rows, reading)
        if not shown:
            continue
        if out:
            out.append("")  # a blank line between the tables
        out += [
            f"Change of the mean {label} until solved against traditional (mean over mazes, 95 % paired BCa CI):\n",
            "| variant | fig6 lazy | fig7 norep | fig8 both | success trad / lazy / norep / both "
            "| traditional success per maze |",
            "|---|---|---|---|---|---|",
            f"| paper | {paper} | not reported | not reported |",
        ]
        for name, r in shown.items():
            s = r["success"]
            per_maze = " / ".join(f"{m} {rate(v)}" for m, v in r["per_maze"].items()) or "–"
            out.append(
                f"| {name} | "
                + " | ".join(cell(r[m]) for m in METHODS)
                + " | "
                + " / ".join(rate(s[k]) for k in ("traditional", *METHODS))
                + f" | {per_maze} |"
            )
    primary = ablation_primary_table(rows)
    if len(primary) > 2:
        out += ["", "Primary endpoints against traditional (mean over mazes, 95 % CI stratified by maze, label):\n", *primary]
    return "\n".join(out)


def variants(ctx: Context) -> list[str]:
    """The rows to run: every variant at full scale, :data:`QUICK_VARIANTS` else; ``--only`` keeps
    the baseline and the named ambiguities' rows (``ValueError`` on an unknown one)."""
    names = list(VARIANTS) if ctx.protocol.name == "full" else list(QUICK_VARIANTS)
    only = ctx.options.get("only")
    if only:
        wanted = {w.strip() for w in only.split(",") if w.strip()}
        unknown = wanted - {v[0] for v in VARIANTS.values()}
        if unknown:
            raise ValueError(f"unknown ambiguity in --only: {', '.join(sorted(unknown))}")
        names = ["baseline"] + [n for n in names if n != "baseline" and VARIANTS[n][0] in wanted]
    return names


def rows_of(ctx: Context) -> dict[str, dict[str, Any]]:
    """Every row (:func:`variant_rows`), JSON-safe (no NaN: ``"mean": None`` etc.), once per invocation."""
    return ctx.memo(NAME, lambda: json_safe({name: variant_rows(ctx, name) for name in variants(ctx)}))


def measure(ctx: Context) -> list[Measurement]:
    """No claim is decided here: a row is a sensitivity check of the claims (:func:`report`)."""
    rows_of(ctx)
    return []


def report(ctx: Context) -> dict[str, Any]:
    """The rows, with the protocol, the failed runs and the code version they ran at."""
    return {
        "scale": ctx.protocol.name,
        "seeds": list(ctx.protocol.seeds),
        "mazes": list(ctx.protocol.mazes),
        "protocol": {"overrides": dict(ctx.protocol.overrides)},
        "failures": [s.label for s in ctx.failures],
        "code_version": code_version(),
        "provenance": provenance(),
        "rows": rows_of(ctx),
    }


def draw(ctx: Context) -> list[Path]:
    """The tables (``ablations.md``, printed) and the figure, beside the other figures."""
    rows = rows_of(ctx)
    table = markdown(rows)
    title = f"# Ablations ({ctx.protocol.name} scale, seeds {list(ctx.protocol.seeds)})"
    write_atomic(ctx.figures_dir / "ablations.md", f"{title}\n\n{table}\n")
    print(table)
    panels = [(reading, label, display_rows(rows, reading)) for reading, label in SHOWN]
    panels = [p for p in panels if p[2]]
    height = 0.45 * max(len(p[2]) for p in panels) + 1.4
    fig, axes = figure(len(panels), 1, width=7.0, height=height)
    for ax, (_, label, shown) in zip(axes[0], panels, strict=True):
        names = list(shown)
        for j, meth in enumerate(METHODS):
            for i, name in enumerate(names):
                d = shown[name][meth]
                if d["mean"] is None:
                    continue
                y = i + (j - 1) * 0.25
                lo, hi = (d["mean"] if v is None else v for v in d["ci"])
                ax.errorbar(
                    100 * d["mean"],
                    y,
                    xerr=[[100 * (d["mean"] - lo)], [100 * (hi - d["mean"])]],
                    fmt="o",
                    ms=3,
                    color=METHOD_COLORS[meth],
                    label=meth if i == 0 else None,
                    capsize=2,
                )
        for meth in METHODS:
            ax.axvline(100 * CLAIMS[PAPER_CLAIM[meth]].paper, color=METHOD_COLORS[meth], ls=":", lw=0.8)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_yticks(range(len(names)), names)
        ax.invert_yaxis()
        ax.set(
            xlabel=f"change of mean {label} until solved vs traditional (%)\n95 % CI; dotted: the paper",
            title=f"{label} ({ctx.protocol.name} scale, n = {len(ctx.protocol.seeds)})",
        )
    axes[0, -1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))  # beside the rows, covering none
    return ctx.savefig(fig, NAME)


def add_arguments(parser: Any) -> None:
    parser.add_argument("--only", default=None, help="comma-separated ambiguity ids, e.g. A3,A7")


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
