"""The blocks of the protocol and its runs: the run times, the artifact's commands and claims, the
verdicts, the seed sets, the cost model and the thresholds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from paper_repro.report.format import (
    POOLED,
    SET_A,
    SET_B,
    _ci,
    _is_pct,
    _load,
    _machine,
    _minutes,
    _missing,
    _paper,
    _when,
)
from paper_repro.study.scales import MAZE_KEYS_AND_MEAN

# -- protocol and runs ----------------------------------------------------------------------------
RUN_SUMMARIES = {
    "full": "expectations/full.json",
    "quick": "expectations/quick.json",
    "powered, set A": SET_A,
    "powered, set B": SET_B,
}


def _seed_range(seeds: list[int]) -> str:
    return f"{seeds[0]}–{seeds[-1]}" if seeds else "–"


def _load_cell(prov: dict[str, Any]) -> str:
    """The 1-minute load average at the start and at the end of the invocation, or – if unrecorded."""
    load = prov.get("load_average") or {}
    if not load.get("start") or not load.get("end"):
        return "–"
    return f"{load['start'][0]:.2f} → {load['end'][0]:.2f}"


def _costs_cell(s: dict[str, Any]) -> str:
    c = s.get("run_costs")
    if not c or c.get("evaluation_share") is None:
        return "–"
    per = c.get("store_bytes_per_episode")
    return f"{100 * c['evaluation_share']:.1f} % / {per:.1f} B" if per is not None else f"{100 * c['evaluation_share']:.1f} % / –"


def block_run_times(root: Path, _: str | None = None) -> str:
    """Seeds, runs and the wall time of the invocation that wrote each committed summary, with the
    machine's load at its start and end, the runs' evaluation share of their clocks and the run
    store's bytes per episode."""
    rows = [
        "| scale | summary | seeds | runs | wall time of the invocation | load average (1 min), start → end "
        "| evaluation share / store per episode | machine | written |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, name in RUN_SUMMARIES.items():
        s = _load(root, name)
        if s is None:
            rows.append(f"| {label} | `{name}` (not committed) | | | | | | | |")
            continue
        prov = s.get("provenance") or {}
        n_runs = (s.get("run_costs") or {}).get("runs") or ((s.get("reports") or {}).get("cost_model") or {}).get(
            "n_runs", "–"
        )
        rows.append(
            f"| {label} | `{name}` | {_seed_range(s['seeds'])} ({len(s['seeds'])}) | {n_runs} | "
            f"{_minutes(s['total_wall_time_s'])}{' (offline)' if s.get('offline') else ''} | {_load_cell(prov)} | "
            f"{_costs_cell(s)} | {_machine(prov)} | {_when(prov)} |"
        )
    return "\n".join(rows)


def _disk(n: float | None) -> str:
    return "–" if not n else f"{n / 1e6:.0f} MB" if n >= 1e6 else f"{n / 1e3:.0f} kB"


#: Each committed run summary's scale and the command that runs it.
_COMMANDS = {
    "full": ("full", "nox -s reproduce"),
    "quick": ("quick", "nox -s reproduce -- --scale quick"),
    "powered, set A": ("powered", "nox -s reproduce -- --scale powered"),
    "powered, set B": ("powered_b", "nox -s reproduce -- --scale powered_b"),
}


def _writes(scale: str, committed: str) -> str:
    """What ``reproduce`` at ``scale`` writes: ``results/summary.json`` (what ``check`` compares with
    the committed file of its scale), and that committed file only with the maintainers'
    ``--update-expectations``."""
    return (f"`results/summary.json` (`check` compares it with `{committed}`); with `--update-expectations` "
            f"also `{committed}`")


def block_artifact_commands(root: Path, _: str | None = None) -> str:
    """The artifact appendix's commands: what each writes, its wall time and the run store it
    wrote, from the committed summaries (``run_costs``), with the machine they ran on."""
    rows = ["| command | writes | wall time | runs | run store | machine | written |", "|---|---|---|---|---|---|---|"]
    for label, name in RUN_SUMMARIES.items():
        s = _load(root, name)
        if s is None:
            continue
        prov, costs = s.get("provenance") or {}, s.get("run_costs") or {}
        scale, command = _COMMANDS[label]
        rows.append(
            f"| `{command}` | {_writes(scale, name)} | {_minutes(s['total_wall_time_s'])} | {costs.get('runs', '–')} | "
            f"{_disk(costs.get('store_bytes'))} | {_machine(prov)} | {_when(prov)} |"
        )
    pooled = _load(root, POOLED)
    if pooled is not None:
        rows.append(f"| `python -m paper_repro pool --a {SET_A} --b {SET_B} --out {POOLED}` | `{POOLED}` | "
                    f"(no runs) | 0 | – | {_machine(pooled.get('provenance') or {})} | {_when(pooled.get('provenance') or {})} |")  # fmt: skip
    return "\n".join(rows)


def block_artifact_machine(root: Path, _: str | None = None) -> str:
    """The machine (or machines) the committed summaries ran on, from their ``provenance``, each
    with the summaries it wrote."""
    machines: dict[str, list[str]] = {}
    for name in (*RUN_SUMMARIES.values(), POOLED):
        s = _load(root, name)
        if s is None:
            continue
        prov = s.get("provenance") or {}
        mach, packages = prov.get("machine") or {}, prov.get("packages") or {}
        key = (
            f"{_machine(prov)} ({mach.get('machine', '?')}, {mach.get('platform', '?')}), Python "
            f"{packages.get('python', '?')}, torch {packages.get('torch', '?')}"
        )
        machines.setdefault(key, []).append(f"`{name}`")
    if not machines:
        return "*No committed summary names its machine.*"
    return "\n".join(f"{', '.join(names)}: {key}." for key, names in machines.items())


def block_artifact_claims(root: Path, _: str | None = None) -> str:
    """The declared claims by family, with their rule and tolerance, from the registry."""
    from paper_repro.study.claims import CLAIMS

    groups: dict[tuple[str, str, str], int] = {}
    for c in CLAIMS.values():
        kind = c.family or c.id.split(".")[0]
        tol = "–" if c.tolerance is None else f"{c.tolerance:g}"
        key = (kind, c.rule, tol)
        groups[key] = groups.get(key, 0) + 1
    rows = ["| family or group | rule | tolerance | claims |", "|---|---|---|---|"]
    rows += [f"| `{k}` | {r} | {t} | {n} |" for (k, r, t), n in sorted(groups.items())]
    return "\n".join(rows)


def _headline_secondary(cid: str) -> bool:
    """A secondary claim on its headline reading: a time claim's modelled reading, a control's
    average over the mazes, every other measured secondary claim as it is."""
    from paper_repro.study.claims import CLAIMS

    c = CLAIMS[cid]
    if c.primary or cid.endswith(".rmst") or c.rule in ("config", "subset", "count"):
        return False  # the settings of Table I are in docs/verdicts.md
    if cid.startswith("ctrl.") and not cid.endswith(".mean"):
        return False  # the controls' averages over the mazes; per maze in docs/verdicts.md
    return not (c.timing and f"{cid}.modelled" in CLAIMS)


def block_verdicts(root: Path, arg: str | None = None) -> str:
    """The committed full run's claims (:func:`paper_repro.report.tables.verdict_table`): ``all`` of them,
    or (``secondary``) the secondary claims on their headline reading."""
    from paper_repro.report.tables import verdict_table

    s = _load(root, "expectations/full.json")
    if s is None:
        return _missing("expectations/full.json", "The full run's verdicts")
    if arg == "counts":
        return _verdict_counts(s)
    return verdict_table(s, keep=_headline_secondary if arg == "secondary" else None)


def _verdict_counts(s: dict[str, Any]) -> str:
    """``verdicts counts``: the secondary claims on their headline reading, counted by verdict and
    by the direction of their 95 % CI."""
    shown = [m for cid, m in s["claims"].items() if _headline_secondary(cid)]

    def counts(key: str) -> str:
        tally: dict[str, int] = {}
        for m in shown:
            label = "without a CI" if m.get(key) is None else str(m[key])
            tally[label] = tally.get(label, 0) + 1
        return ", ".join(f"{n} {label}" for label, n in sorted(tally.items(), key=lambda kv: -kv[1]))

    return (
        f"{len(shown)} secondary claims of the full run (`expectations/full.json`) on their headline reading: "
        f"{counts('verdict')} by the declared rules; by where the 95 % CI lies, {counts('direction')}."
    )


#: the headline claims shown for the full run and both powered sets
HEADLINE = (
    tuple(
        f"{fig}.{m}.modelled"
        for fig in ("fig6.lazy", "fig7.norep", "fig8.combined")
        for m in MAZE_KEYS_AND_MEAN
    )
    + tuple(f"{fig}.mean.rmst" for fig in ("fig6.lazy", "fig7.norep", "fig8.combined"))
    + tuple(f"ctrl.{c}.{m}" for c in ("matched", "fixed6") for m in MAZE_KEYS_AND_MEAN)
    + ("ctrl.combined_matched.mean", "ctrl.combined_fixed6.mean", "claim.no_loss")
)


def _sets(root: Path) -> dict[str, dict[str, Any]]:
    out = {}
    for label, name in (("full (0–9)", "expectations/full.json"), ("A (1000–)", SET_A), ("B (2000–)", SET_B)):
        s = _load(root, name)
        if s is not None:
            out[label] = s["claims"]
    return out


def block_seed_sets(root: Path, _: str | None = None) -> str:
    """The headline claims on their verdict reading in the full run and both powered sets."""
    sets = _sets(root)
    rows = ["| claim | paper | " + " | ".join(sets) + " |", "|---|---|" + "---|" * len(sets)]
    for cid in HEADLINE:
        any_m = next((c[cid] for c in sets.values() if cid in c), None)
        if any_m is None:
            continue
        pct = _is_pct(cid, any_m)
        cells = [f"{_ci(c[cid], pct)} {c[cid]['verdict']}" if cid in c else "–" for c in sets.values()]
        rows.append(f"| `{cid}` | {_paper(cid, any_m)} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def block_set_differences(root: Path, _: str | None = None) -> str:
    """The measured verdicts that differ between powered set A and set B."""
    a = (_load(root, SET_A) or {}).get("claims")
    b = (_load(root, SET_B) or {}).get("claims")
    if a is None or b is None:
        return _missing(SET_B if a else SET_A, "The comparison of the two powered sets")
    measured = [cid for cid in a if cid in b and a[cid].get("n")]
    differ = [cid for cid in measured if a[cid]["verdict"] != b[cid]["verdict"]]
    items = [f"`{cid}` ({a[cid]['verdict']} in A, {b[cid]['verdict']} in B)" for cid in differ]
    return (
        f"{len(differ)} of the {len(measured)} measured verdicts differ between set A and set B"
        + (": " + "; ".join(items) if items else "")
        + "."
    )


def block_powered_protocol(root: Path, _: str | None = None) -> str:
    """Seeds per maze, thresholds and training code of the two powered sets."""
    rows = [
        "| set | seeds per maze | T per maze (each calibration draw) | training code | registry | written |",
        "|---|---|---|---|---|---|",
    ]
    for label, name in (("A", SET_A), ("B", SET_B)):
        s = _load(root, name)
        if s is None:
            continue
        claims = s.get("claims") or {}
        per_maze = {
            m: (claims.get(f"fig6.lazy.{m.split('x')[0]}.modelled") or {}).get("n") for m in s["mazes"]
        }
        seeds = " / ".join(f"{m}: {n}" for m, n in per_maze.items() if n) or f"{len(s['seeds'])}"
        draws = ((s.get("calibration") or {}).get("draws")) or {}
        if draws:  # every calibration draw's T (A65), per maze
            thresholds = "; ".join(f"{m}: " + ", ".join(f"{d['threshold']:.3g}" for d in v) for m, v in draws.items())
        else:
            thresholds = " / ".join(f"{v:.3g}" for v in (s.get("thresholds") or {}).values())
        rows.append(
            f"| {label} (`{name}`) | {seeds} | {thresholds} | `{s['code_version']}` | "
            f"`{s.get('claims_registry')}` | {_when(s.get('provenance') or {})} |"
        )
    return "\n".join(rows)


def block_cost_model(root: Path, _: str | None = None) -> str:
    """The cost model's fit over the committed full run (its ``reports.cost_model``)."""
    s = _load(root, "expectations/full.json")
    fit = ((s or {}).get("reports") or {}).get("cost_model")
    if not fit:
        return _missing("expectations/full.json", "The cost model's fit")
    return (
        f"Over the {fit['n_runs']} runs of the committed full run (`expectations/full.json`): "
        f"R² = {fit['r2']:.3f}, median absolute relative error {100 * fit['median_abs_rel_error']:.0f} %, "
        + (
            f"least-squares line measured = {fit['slope']:.3f} × modelled {fit['intercept_s']:+.3f} s, "
            if "slope" in fit
            else ""
        )
        + f"totals {fit['total_modelled_s']:.1f} s of cost-weighted counts against "
        f"{fit['total_measured_s']:.1f} s measured."
    )


def block_thresholds(root: Path, _: str | None = None) -> str:
    s = _load(root, "expectations/full.json")
    if not s:
        return _missing("expectations/full.json", "The calibrated thresholds")
    seeds = s.get("calibration_seeds") or []
    return (
        f"T calibrated on seeds {_seed_range(seeds)}: "
        + ", ".join(f"{m} {v:.3g}" for m, v in s["thresholds"].items())
        + f" (`expectations/full.json`, registry `{s.get('claims_registry')}`, training code `{s['code_version']}`)."
    )


def block_check_loop(root: Path, _: str | None = None) -> str:
    """The reader's loop in three lines: reproduce into the results directory, check against the
    committed reference of the scale (``check.COMMITTED_SUMMARIES``), what check says."""
    from paper_repro.study.check import COMMITTED_SUMMARIES
    from paper_repro.study.claims import TIMING_NOISE

    refs = ", ".join(f"`expectations/{name}`" for name in COMMITTED_SUMMARIES.values() if (root / "expectations" / name).is_file())
    return "\n".join([
        "1. `nox -s reproduce -- --scale quick` (likewise `full`, the default, `powered` and `powered_b`) writes `results/summary.json`, "
        "`results/verdicts.md` and `results/figures/`, and nothing committed (only the maintainers' "
        "`--update-expectations` rewrites `expectations/`, `figures/` and the documents' generated blocks).",
        f"2. `nox -s check -- --summary results/summary.json` compares it with the committed reference of its scale ({refs}).",
        "3. check prints per claim the committed and the reproduced number, the check tolerance and whether the "
        "number is within it, and exits 1 if any claim is not; a wall-clock claim is decided by the counts behind it, "
        f"its time only noted if it moved beyond `TIMING_NOISE` ({TIMING_NOISE:g}; `--timing strict` decides on it too, for a rerun on the same machine).",
    ])  # fmt: skip
