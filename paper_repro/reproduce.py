"""``reproduce`` and ``figures``: run every experiment of :data:`~paper_repro.experiments.EXPERIMENT_ORDER`
on one context, and write ``<results>/summary.json``, ``<results>/verdicts.md`` and the figures
under ``<results>/figures/``. The runs it computes first are the plan's (:mod:`paper_repro.study.plan`).

By default nothing of the checkout is written, so ``check`` compares a run with the committed
reference (``expectations/<scale>.json``), never with itself. ``--update-expectations`` (the
maintainers' reruns) also writes the committed summary of a scale of
:data:`~paper_repro.study.check.COMMITTED_SUMMARIES` on its own seeds, the committed ``figures/``
(full scale on the committed seeds) and the documents' generated blocks (:mod:`paper_repro.report`).

* ``reproduce`` computes every run: first the traditional runs of the calibration seeds, which T is
  read from (Fig 4), then every evaluation run in one sweep of seeded random order
  (``plan.sweep_order``); then it measures, decides (the claims registry) and draws.
* ``figures`` does the same from stored runs only: no training, and nothing written under the
  results directory but the figures and the summary.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from paper_repro.argtypes import usable_cores
from paper_repro.core.jsonsafe import json_safe
from paper_repro.core.paths import EXPECTATIONS, require_checkout
from paper_repro.experiments import EXPERIMENT_ORDER, load_experiment
from paper_repro.report.blocks import regenerate
from paper_repro.report.tables import print_measurements, verdict_table
from paper_repro.store.cache import ResultStore, run_key, write_atomic
from paper_repro.store.provenance import code_version, provenance, registry_hash
from paper_repro.study.claims import CLAIMS, Measurement
from paper_repro.study.context import Context, MissingRuns, build_context, committed_summary
from paper_repro.study.plan import calibration_runs, matching_runs, sweep_order, yoked_runs
from paper_repro.study.rules import decide, decide_families
from paper_repro.study.runner import make_executor

__all__ = [
    "analyse",
    "cmd_figures",
    "cmd_reproduce",
    "exit_code",
    "reproduce_context",
    "run_all",
    "run_experiment",
]


def run_experiment(module: ModuleType, ctx: Context) -> tuple[list[Measurement], dict[str, Any] | None]:
    """Measure, decide and draw one experiment module; also its ``report(ctx)`` (numbers that are
    no claim, e.g. the cost model's fit), if it has one."""
    measurements = module.measure(ctx)
    for m in measurements:
        decide(m)
    report = module.report(ctx) if hasattr(module, "report") else None
    module.draw(ctx)
    return measurements, report


#: The experiments whose analysis takes longest (the rliable bootstraps, the GIF): started first
#: when the experiments run in parallel.
SLOWEST_FIRST = ("aggregate_metrics", "training_animation")
_FORKED: Context | None = None  # the context a forked analysis process inherits


def _run_forked(name: str) -> tuple[list[Measurement], dict[str, Any] | None]:
    assert _FORKED is not None, "only called in a process forked by analyse()"
    ctx = _FORKED
    ctx.sweep = {**ctx.sweep, "workers": 1, "executor": None}  # an extra run trains in this process
    return run_experiment(load_experiment(name), ctx)


def analyse(
    ctx: Context, names: Sequence[str], workers: int | None = None
) -> list[tuple[list[Measurement], dict[str, Any] | None]]:
    """:func:`run_experiment` of each experiment in ``names``, results in that order.

    With ``workers`` > 1 (default: the context's, else the CPU count) the experiments run in
    parallel, each in a process forked from this one, so it inherits every run of ``ctx`` and
    nothing is pickled but the measurements and reports coming back; the slowest are started first.
    Where ``fork`` is not available (Windows, macOS' default) they run here, one after the other.
    These processes are local whatever executor trained the runs: at most the usable cores."""
    global _FORKED
    n = min(workers or ctx.sweep.get("workers") or usable_cores(), usable_cores())
    if n <= 1 or len(names) < 2 or "fork" not in mp.get_all_start_methods():
        return [run_experiment(load_experiment(name), ctx) for name in names]
    first = [x for x in SLOWEST_FIRST if x in names]
    order = first + [x for x in names if x not in first]
    _FORKED = ctx
    try:
        with make_executor("process", min(n, len(names)), fork=True) as pool:
            futures = {name: pool.submit(_run_forked, name) for name in order}
            return [futures[name].result() for name in names]
    finally:
        _FORKED = None


def calibration_record(ctx: Context) -> dict[str, Any]:
    """The calibration draws (A65): per maze, each draw's seeds, its T and the evaluation seeds it
    serves (``thresholds`` keeps the first draw's T, the one the figures show). Under the complete
    algorithm (A71), per maze and evaluation seed its own calibration seeds and T, and the set's
    pooled T (the sensitivity row's)."""
    p = ctx.protocol
    if p.calibration_per_seed:
        out: dict[str, Any] = {
            "per_seed": {
                m: [{"seed": s, "calibration_seeds": list(p.calibration_seeds_of(m, s)), "threshold": ctx.threshold_of(m, s)}
                    for s in p.seeds_for(m)]
                for m in p.mazes
            },
            "signal_seeds": {m: list(p.signal_seeds(m)) for m in p.mazes},
        }  # fmt: skip
        if p.pooled_t:
            out["pooled_threshold"] = {m: ctx.pooled_threshold(m) for m in p.mazes}
        return out
    return {
        "draws": {
            m: [
                {"seeds": list(block), "threshold": ctx.threshold(m, draw=d), "serves": list(p.served_by(m, d))}
                for d, block in enumerate(p.calibration_blocks())
            ]
            for m in p.mazes
        }
    }


def protocol_record(ctx: Context) -> dict[str, Any]:
    """What a summary records of its protocol (``dataset.TableSource`` reads it back)."""
    p = ctx.protocol
    return {
        "overrides": dict(p.overrides), "sweep_n": list(p.sweep_n), "n_resamples": p.n_resamples,
        "why_factors": list(p.why_factors), "calibration_draws": p.calibration_draws,
        "calibration_per_seed": p.calibration_per_seed, "calibration_start": p.calibration_start,
        "tuning_seeds": p.tuning_seeds, "aa_mazes": list(p.aa_mazes), "pooled_t": p.pooled_t, "arm_set": p.arm_set,
        "controls": list(p.controls),
    }  # fmt: skip


def load_average() -> list[float] | None:
    """The machine's 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def run_costs(ctx: Context) -> dict[str, Any]:
    """What the runs of an invocation cost, from their counters and their run files: the training and
    evaluation clocks summed over runs, the episodes, and the bytes of the run store."""
    store, version = ResultStore(ctx.results_dir, writable=False), code_version()
    runs = list(ctx.results.values())
    train = sum(float(r.counters.get("wall_time_s") or 0.0) for r in runs)
    evaluation = sum(float(r.counters.get("eval_time_s") or 0.0) for r in runs)
    episodes = sum(int(r.counters.get("episodes") or 0) for r in runs)
    size = 0
    for r in runs:
        path = store.path_for(run_key(r.config, r.seed, version))
        size += path.stat().st_size if path.is_file() else 0
    return {
        "runs": len(runs), "training_s": train, "evaluation_s": evaluation,
        "evaluation_share": evaluation / (train + evaluation) if train + evaluation > 0 else None,
        "episodes": episodes, "store_bytes": size, "store_bytes_per_episode": size / episodes if episodes else None,
    }  # fmt: skip


def run_all(ctx: Context, *, update_expectations: bool = False) -> dict[str, Any]:
    """Every experiment on one context; writes summary.json and verdicts.md in the results dir
    (the figures go to ``ctx.figures_dir``). With ``update_expectations`` it also writes the
    committed summary of the scale (``context.committed_summary``) and rebuilds the documents'
    generated blocks from the committed files."""
    t0 = time.perf_counter()
    load_at_start = load_average()
    # Every run first (offline: loaded, or MissingRuns before anything is drawn): the calibration
    # runs, which T comes from, then every evaluation run in one randomised sweep.
    # Each phase's spec list is built from the runs of the phases before and starts no run itself
    # (ctx.planning): T from the calibration runs, the matched N from the matching runs, the yoked
    # rates from the followed lazy runs of the sweep.
    for phase, desc in ((calibration_runs, "calibration runs"), (matching_runs, "matching runs"),
                        (sweep_order, "runs"), (yoked_runs, "yoked controls")):  # fmt: skip
        with ctx.planning():
            specs = phase(ctx)
        ctx.run(specs, desc=desc)
    ctx.seal()  # every run a measurement reads is the plan's now: an undeclared read fails, it never trains
    measurements: list[Measurement] = []
    reports: dict[str, Any] = {}
    for name, (got, report) in zip(EXPERIMENT_ORDER, analyse(ctx, EXPERIMENT_ORDER), strict=True):
        measurements += got
        if report is not None:
            reports[name] = report
    decide_families(measurements)  # the primary claims' labels: Holm within each family
    order = {cid: i for i, cid in enumerate(CLAIMS)}
    measurements.sort(key=lambda m: order[m.claim])
    elapsed = time.perf_counter() - t0
    summary = {
        "scale": ctx.protocol.name,
        "seeds": list(ctx.protocol.seeds),
        "mazes": list(ctx.protocol.mazes),
        "protocol": protocol_record(ctx),
        "thresholds": {m: ctx.threshold(m, draw=0) for m in ctx.protocol.mazes},
        "calibration": calibration_record(ctx),
        **({"tuning": {m: ctx.tuning(m) for m in ctx.protocol.mazes}} if ctx.protocol.tuning_seeds else {}),
        "total_wall_time_s": elapsed,
        "offline": ctx.offline,
        "code_version": code_version(),
        "claims_registry": registry_hash(),
        "calibration_seeds": list(ctx.protocol.calibration_seeds),
        "provenance": {**provenance(), "load_average": {"start": load_at_start, "end": load_average()}},
        "run_costs": run_costs(ctx),
        "failures": [s.label for s in ctx.failures],
        "claims": {m.claim: m.to_dict() for m in measurements},
        "reports": json_safe(reports),
    }
    text = json.dumps(summary, indent=1, allow_nan=False)
    write_atomic(ctx.results_dir / "summary.json", text)
    table = verdict_table(summary)
    write_atomic(ctx.results_dir / "verdicts.md", table + "\n")
    if update_expectations:  # the maintainers' rerun: the committed reference and the documents
        committed = committed_summary(ctx.protocol)
        if committed is not None:
            write_atomic(EXPECTATIONS / committed, text)  # the committed summary of this scale
            print(f"rewrote expectations/{committed}")
        for path in regenerate():  # the documents' generated blocks, from the committed files
            print(f"rewrote {path.name}")
    print_measurements(measurements)
    print(f"summary: {ctx.results_dir / 'summary.json'}  figures: {ctx.figures_dir}  ({elapsed:.0f} s)")
    return summary


class StoredRunsPresent(FileExistsError):
    """``reproduce`` was pointed at a results directory that holds runs, without ``--resume`` (reuse
    them) or ``--fresh`` (delete them): hours of runs are not deleted by default. One line, exit 2."""


def reproduce_context(args: argparse.Namespace) -> Context:
    """``reproduce``'s context, its results directory ready: a checkout, stored runs only with
    ``--resume`` (kept) or ``--fresh`` (deleted here). ``cli.main`` hands it to :func:`run_all`."""
    require_checkout("reproduce", EXPERIMENT_ORDER)  # before anything is written
    if args.scale == "why":
        raise ValueError("the why scale runs only the why's arms: nox -s why (python experiments/why.py --scale why)")
    ctx = build_context(args)
    if args.resume is None and (n := ResultStore(ctx.results_dir).stored_runs()):
        raise StoredRunsPresent(
            f"{ctx.results_dir} holds {n} stored runs: --resume reuses them, --fresh deletes them first"
        )
    if not args.resume:
        ResultStore(ctx.results_dir).clear()  # start from an empty results directory
    return ctx


def exit_code(summary: dict[str, Any]) -> int:
    """``reproduce``'s exit code for the summary :func:`run_all` returned: 1 (the failed runs
    named on stderr) if any run failed, else 0."""
    if summary["failures"]:
        print(f"{len(summary['failures'])} runs failed: {', '.join(summary['failures'])}", file=sys.stderr)
        return 1
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``python -m paper_repro reproduce``: :func:`run_all` on :func:`reproduce_context`."""
    summary = run_all(reproduce_context(args), update_expectations=args.update_expectations)
    return exit_code(summary)


def cmd_figures(args: argparse.Namespace) -> int:
    require_checkout("figures", EXPERIMENT_ORDER)
    try:
        ctx = build_context(args, offline=True)
        run_all(ctx, update_expectations=args.update_expectations)
    except MissingRuns as e:
        print(f"paper_repro figures: error: {e}", file=sys.stderr)
        return 2
    return 0
