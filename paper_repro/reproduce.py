"""``reproduce`` and ``figures``: run every experiment of :data:`~paper_repro.artefacts.EXPERIMENT_ORDER`
on one context, and write ``<results>/summary.json`` and ``<results>/verdicts.md``.

* ``reproduce`` computes every run (in two pooled sweeps: the runs that need no threshold, then the
  lazy ones with T from Fig 4), then measures, decides (the claims registry) and draws. At full
  scale on the committed seeds it writes the figures to ``figures/`` and REPRODUCE.md's verdict
  table; other scales write both under the results directory, so a quick run never overwrites the
  committed full-run artefacts.
* ``figures`` does the same from stored runs only: no training, and nothing written under the
  results directory but the figures and the summary.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from paper_repro.artefacts import EXPERIMENT_ORDER, load_experiment
from paper_repro.claims import CLAIMS, Measurement, decide
from paper_repro.context import Context, MissingRuns, build_context, is_full
from paper_repro.paths import require_checkout
from paper_repro.provenance import code_version, provenance
from paper_repro.report import print_measurements, update_reproduce_md, verdict_table
from paper_repro.runner import RunSpec
from paper_repro.store import ResultStore, write_atomic

__all__ = ["cmd_figures", "cmd_reproduce", "planned_runs", "run_all", "run_experiment"]


def planned_runs(ctx: Context) -> tuple[list[RunSpec], list[RunSpec]]:
    """Every run of a reproduction: those that need no threshold (traditional, the step sweep,
    no repetition), and the lazy ones, whose T is calibrated on the first."""
    p = ctx.protocol
    first: list[RunSpec] = []
    for maze in p.mazes:
        first += ctx.specs("traditional", [maze]) + ctx.specs("norep", [maze])
        first += [s for n in p.sweep_n if n > 1 for s in ctx.specs("traditional", [maze], train_every=n)]
    lazy = [
        s
        for maze in p.mazes
        for method in ("lazy", "combined")
        for s in ctx.specs(method, [maze], **ctx.method_overrides(method, maze))
    ]
    return first, lazy


def run_experiment(name: str, ctx: Context) -> list[Measurement]:
    """Measure, decide and draw one experiment module."""
    module = load_experiment(name)
    measurements = module.measure(ctx)
    for m in measurements:
        decide(m)
    module.draw(ctx)
    return measurements


def run_all(ctx: Context, *, update_docs: bool = False) -> dict[str, Any]:
    """Every experiment on one context; writes summary.json and verdicts.md in the results dir."""
    t0 = time.perf_counter()
    # Every run first (offline: loaded, or MissingRuns before anything is drawn); the lazy specs
    # need the thresholds calibrated on the first batch.
    ctx.run(planned_runs(ctx)[0], desc="runs (1/2)")
    ctx.run(planned_runs(ctx)[1], desc="runs (2/2, lazy)")
    measurements = [m for name in EXPERIMENT_ORDER for m in run_experiment(name, ctx)]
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
    write_atomic(ctx.results_dir / "summary.json", json.dumps(summary, indent=1, allow_nan=False))
    table = verdict_table(summary)
    write_atomic(ctx.results_dir / "verdicts.md", table + "\n")
    if update_docs:
        update_reproduce_md(table)
    print_measurements(measurements)
    print(f"summary: {ctx.results_dir / 'summary.json'}  figures: {ctx.figures_dir}  ({elapsed:.0f} s)")
    return summary


def cmd_reproduce(args: argparse.Namespace) -> int:
    require_checkout("reproduce", EXPERIMENT_ORDER)  # before anything is written
    ctx = build_context(args)
    if not args.resume:
        ResultStore(ctx.results_dir).clear()  # start from an empty results directory
    summary = run_all(ctx, update_docs=is_full(ctx.protocol) and args.update_docs is not False)
    if summary["failures"]:
        print(f"{len(summary['failures'])} runs failed: {', '.join(summary['failures'])}", file=sys.stderr)
        return 1
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    require_checkout("figures", EXPERIMENT_ORDER)
    try:
        ctx = build_context(args, offline=True)
        run_all(ctx, update_docs=is_full(ctx.protocol) and args.update_docs is not False)
    except MissingRuns as e:
        print(f"paper_repro figures: error: {e}", file=sys.stderr)
        return 2
    return 0


