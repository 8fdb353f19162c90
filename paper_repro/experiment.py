"""Shared machinery of the experiment scripts in ``experiments/``.

An experiment module declares ``NAME``, ``CLAIMS`` (the claim ids it measures) and two functions:

* ``measure(ctx) -> list[Measurement]`` — asks the context for runs (computed once, cached on disk,
  shared between experiments) and turns them into numbers keyed by claim id;
* ``draw(ctx) -> list[Path]`` — draws its figure from stored runs only.

The protocol (which seeds, mazes, budgets) is declared here, per scale, before any measurement.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from paper_repro import stats
from paper_repro.claims import CLAIMS, Measurement, verdict
from paper_repro.paths import EXPERIMENTS, FIGURES
from paper_repro.result import RunResult
from paper_repro.runner import RunSpec, add_sweep_arguments, run_sweep, spec, sweep_kwargs

__all__ = ["EXPERIMENT_ORDER", "SCALES", "Context", "Protocol", "cli_main", "load_experiment"]

PAPER_MAZES = ("10x10", "15x15", "20x20")


@dataclass(frozen=True)
class Protocol:
    """What a scale runs. ``overrides`` apply to every run of the scale."""

    name: str
    seeds: tuple[int, ...]
    mazes: tuple[str, ...]
    sweep_n: tuple[int, ...]
    overrides: tuple[tuple[str, Any], ...] = ()
    n_resamples: int = 9999


#: full = the paper's protocol; quick = the same artefacts on 3 seeds with a 30,000-step budget.
SCALES: dict[str, Protocol] = {
    "full": Protocol("full", tuple(range(10)), PAPER_MAZES, tuple(range(1, 11)), (("min_episodes", 300),)),
    "quick": Protocol(
        "quick",
        (0, 1, 2),
        PAPER_MAZES,
        (1, 2, 3, 4, 6, 8, 10),
        (("min_episodes", 300), ("max_env_steps", 30_000)),
        n_resamples=1999,
    ),
}

#: The order ``reproduce`` runs the experiments in (the paper's order).
EXPERIMENT_ORDER = (
    "table1",
    "fig4_threshold_calibration",
    "fig5_step_sweep",
    "fig6_lazy",
    "table2_repetition",
    "fig7_norep",
    "fig8_combined",
    "fig9_stability",
)


def load_experiment(name: str) -> ModuleType:
    """Import ``experiments/<name>.py`` by path (the folder is not an installed package)."""
    path = EXPERIMENTS / f"{name}.py"
    mod_name = f"paper_repro_experiments.{name}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec_ = importlib.util.spec_from_file_location(mod_name, path)
    if spec_ is None or spec_.loader is None:
        raise FileNotFoundError(path)
    module = importlib.util.module_from_spec(spec_)
    sys.modules[mod_name] = module
    spec_.loader.exec_module(module)
    return module


class MissingRuns(RuntimeError):
    """Offline mode (figures only) found runs that are not stored."""


@dataclass
class Context:
    """Runs, thresholds and statistics shared by the experiments of one invocation."""

    protocol: Protocol
    sweep: dict[str, Any]
    offline: bool = False
    figures_dir: Path = FIGURES
    _results: dict[RunSpec, RunResult] = field(default_factory=dict)
    failures: dict[RunSpec, str] = field(default_factory=dict)
    _thresholds: dict[str, float] | None = None

    # -- runs -------------------------------------------------------------------------------
    def spec(self, maze: str, method: str, seed: int, **overrides: Any) -> RunSpec:
        return spec(maze, method, seed, **dict(self.protocol.overrides), **overrides)

    def specs(self, method: str, mazes: Sequence[str] | None = None, **overrides: Any) -> list[RunSpec]:
        mazes = self.protocol.mazes if mazes is None else mazes
        return [self.spec(m, method, s, **overrides) for m in mazes for s in self.protocol.seeds]

    def run(self, specs: Sequence[RunSpec], desc: str = "runs") -> dict[RunSpec, RunResult]:
        """Results of ``specs``, computing the ones not stored (largest mazes first)."""
        todo = [s for s in specs if s not in self._results]
        if todo:
            todo.sort(key=lambda s: -s.config().maze.size)
            kwargs = dict(self.sweep, resume=True)
            if self.offline:
                kwargs.update(workers=1, executor=None, progress=False)
                sweep = run_sweep(todo, **kwargs, run_fn=_refuse)
                if sweep.failures:
                    raise MissingRuns(
                        f"{len(sweep.failures)} runs are not stored in {kwargs['results_dir']} "
                        f"(first: {next(iter(sweep.failures)).label}); run the experiment first"
                    )
            else:
                sweep = run_sweep(todo, **kwargs, desc=desc)
            self._results.update(sweep.results)
            self.failures.update(sweep.failures)
        return {s: self._results[s] for s in specs if s in self._results}

    def by_seed(self, method: str, maze: str, **overrides: Any) -> list[RunResult | None]:
        """Runs of one arm in seed order (None where a run failed): the pairing unit."""
        specs = [self.spec(maze, method, s, **overrides) for s in self.protocol.seeds]
        got = self.run(specs, desc=f"{maze} {method}")
        return [got.get(s) for s in specs]

    # -- the lazy threshold (Fig 4's calibration, §4.2) ---------------------------------------
    def threshold(self, maze: str, signal: str = "td_loss") -> float:
        """T for ``maze``, calibrated on the traditional runs' record of the lazy ``signal``."""
        if self._thresholds is None:
            self._thresholds = {}
        key = f"{maze}:{signal}"
        if key not in self._thresholds:
            runs = [r for r in self.by_seed("traditional", maze) if r is not None]
            column_name = {"td_loss": "loss", "net_diff": "net_diff"}[signal]
            self._thresholds[key] = calibrate_threshold(runs, column_name)["T"]
        return self._thresholds[key]

    def lazy_overrides(self, maze: str, signal: str = "td_loss") -> dict[str, Any]:
        extra = {} if signal == "td_loss" else {"lazy.signal": signal}
        return {"lazy.threshold": round(self.threshold(maze, signal), 6), **extra}

    # -- statistics ---------------------------------------------------------------------------
    def compare_times(
        self, claim: str, pairs: Sequence[tuple[Sequence[float], Sequence[float]]]
    ) -> Measurement:
        """The paper's statistic: change of the mean time (averaged over ``pairs``' mazes), paired CI."""
        c = stats.compare_ratio_of_means(pairs, n_resamples=self.protocol.n_resamples, seed=0)
        m = Measurement(claim, c.rel_change, c.ci_low, c.ci_high, c.n, c.mde_rel, details=c.to_dict())
        m.verdict = verdict(m)
        return m

    def mean_of(self, claim: str, parts: Sequence[Measurement]) -> Measurement:
        """The average over mazes of the per-maze changes of mean time (the paper's "average")."""
        pairs = [(p.details["baseline_times"], p.details["treatment_times"]) for p in parts]
        m = self.compare_times(claim, pairs)
        m.details["per_maze"] = [p.ours for p in parts]
        return m

    def savefig(self, fig: Any, name: str) -> list[Path]:
        from paper_repro.plotting import save

        return save(fig, self.figures_dir / name)


def _refuse(config: dict[str, Any], seed: int) -> dict[str, Any]:
    raise RuntimeError("not stored (figures are drawn from stored runs only)")


# -- measures shared by several experiments ---------------------------------------------------------
def time_to_solve(r: RunResult) -> float:
    """Wall seconds until solved; an unsolved run counts with its whole (budget-capped) time."""
    return float(r.counters["solved_time_s"] if r.counters["solved"] else r.counters["wall_time_s"])


def budget_time(r: RunResult) -> float:
    """Wall seconds of the fixed episode budget (``min_episodes``), NaN if the run stopped sooner."""
    v = r.counters.get("budget_time_s")
    return float("nan") if v is None else float(v)


def column(runs: Sequence[RunResult | None], fn: Any) -> list[float]:
    return [float("nan") if r is None else float(fn(r)) for r in runs]


def success(r: RunResult) -> float:
    return 1.0 if r.counters["solved"] else 0.0


def optimality(r: RunResult) -> float:
    """shortest / final greedy path length (1 = optimal, 0 = never reaches the goal)."""
    final = r.counters["final_path_length"]
    return 0.0 if final is None or final <= 0 else r.counters["shortest_path_length"] / final


def counts_summary(runs: Sequence[RunResult | None]) -> dict[str, Any]:
    """The counts that explain a time: medians of updates, env steps, success rate."""
    ok = [r for r in runs if r is not None]
    return {
        "success_rate": float(np.mean([success(r) for r in ok])) if ok else None,
        "median_updates": float(
            np.median([r.counters["solved_updates"] or r.counters["updates"] for r in ok])
        )
        if ok
        else None,
        "median_env_steps": float(
            np.median([r.counters["solved_step"] or r.counters["env_steps"] for r in ok])
        )
        if ok
        else None,
        "median_time_s": float(np.median([time_to_solve(r) for r in ok])) if ok else None,
    }


def compare_arms(ctx: Context, claim: str, maze: str, method: str, **overrides: Any) -> Measurement:
    """Training time of ``method`` vs traditional on one maze, paired by seed, both A11 readings.

    The claim's number is the paper's statistic, the relative change of the mean time over seeds
    ("reduced from 464.639 to 242.567, about 47.79 %"); the mean and median of the per-seed
    relative changes are in the details.
    """
    base = ctx.by_seed("traditional", maze)
    treat = ctx.by_seed(method, maze, **overrides)
    b, t = column(base, time_to_solve), column(treat, time_to_solve)
    m = ctx.compare_times(claim, [(b, t)])
    m.details["baseline_times"], m.details["treatment_times"] = b, t
    m.details["per_seed"] = stats.relative_change(b, t).tolist()
    m.details["per_seed_rel_change"] = stats.compare_paired(
        b, t, n_resamples=ctx.protocol.n_resamples, seed=0
    ).to_dict()
    m.details["baseline"] = counts_summary(base)
    m.details["treatment"] = counts_summary(treat)
    bb, tb = column(base, budget_time), column(treat, budget_time)
    m.details["fixed_budget"] = stats.compare_ratio_of_means(
        [(bb, tb)], n_resamples=ctx.protocol.n_resamples, seed=0
    ).to_dict()

    def count(r: RunResult, solved_key: str, total_key: str) -> float:
        return r.counters[solved_key] or r.counters[total_key]

    for key, sk, tk in (("updates", "solved_updates", "updates"), ("env_steps", "solved_step", "env_steps")):
        cb = np.array(column(base, lambda r, sk=sk, tk=tk: count(r, sk, tk)))
        ct = np.array(column(treat, lambda r, sk=sk, tk=tk: count(r, sk, tk)))
        m.details[f"{key}_change_of_mean"] = float(np.nanmean(ct) / np.nanmean(cb) - 1)
    return m


def calibrate_threshold(runs: Sequence[RunResult], signal: str = "loss") -> dict[str, Any]:
    """§4.2: T is the level where the traditional runs' loss signal settles.

    Declared rule: per run, the median of the per-episode signal over the second half of its
    episodes up to the solved point (all episodes if unsolved); T = the median over runs.
    """
    levels = []
    for r in runs:
        x = np.asarray(r.episodes[signal], dtype=float)
        end = r.counters["solved_episode"] or len(x)
        x = x[:end]
        x = x[len(x) // 2 :]
        x = x[~np.isnan(x)]
        if x.size:
            levels.append(float(np.median(x)))
    if not levels:
        raise ValueError("no run has a loss signal to calibrate T from")
    lo, hi = stats.bootstrap_ci(np.array(levels), np.median, n_resamples=1999, seed=0, method="percentile")
    return {"T": float(np.median(levels)), "ci_low": lo, "ci_high": hi, "levels": levels, "signal": signal}


# -- command line ---------------------------------------------------------------------------
def build_context(args: argparse.Namespace, *, offline: bool = False) -> Context:
    protocol = SCALES[args.scale]
    if args.seeds is not None:
        protocol = _replace(protocol, seeds=tuple(args.seeds))
    if args.mazes is not None:
        protocol = _replace(protocol, mazes=tuple(args.mazes))
    kwargs = sweep_kwargs(args)
    # Fail before any run (and before anything is written) on an unusable results directory or
    # a maze that cannot be laid out for a seed: ValueError / StoreError, one line each.
    from paper_repro.runner import check_layouts
    from paper_repro.store import ResultStore

    ResultStore(kwargs["results_dir"], writable=not offline)
    check_layouts(protocol.mazes, protocol.seeds)
    full = protocol.name == "full" and protocol.seeds == SCALES["full"].seeds
    figures_dir = getattr(args, "figures_dir", None)
    if figures_dir is None:
        figures_dir = FIGURES if full else Path(kwargs["results_dir"]) / "figures"
    return Context(protocol, kwargs, offline=offline, figures_dir=Path(figures_dir))


def _replace(p: Protocol, **kw: Any) -> Protocol:
    from dataclasses import replace

    return replace(p, **kw)


def run_experiment(module: ModuleType, ctx: Context) -> list[Measurement]:
    measurements = module.measure(ctx)
    for m in measurements:
        if m.verdict is None or CLAIMS[m.claim].rule not in ("boolean", "config"):
            m.verdict = verdict(m)
    module.draw(ctx)
    return measurements


def print_measurements(measurements: Sequence[Measurement], out: Any = sys.stdout) -> None:
    for m in measurements:
        c = CLAIMS[m.claim]
        ours = _fmt(m.ours)
        ci = f" [{_fmt(m.ci_low)}, {_fmt(m.ci_high)}]" if m.ci_low is not None else ""
        print(
            f"{m.claim:22s} paper {c.paper_text or c.paper!s:>14}  ours {ours}{ci}  n={m.n}  -> {m.verdict}",
            file=out,
        )


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def cli_main(module: ModuleType, argv: Sequence[str] | None = None) -> int:
    """``python experiments/<name>.py [--scale quick] ...``: measure, draw, print, save JSON."""
    from paper_repro.argtypes import OneLineParser  # one-line argparse errors, exit code 2

    parser = OneLineParser(
        prog=f"experiments/{module.NAME}.py", description=(module.__doc__ or "").strip().splitlines()[0]
    )
    add_sweep_arguments(parser)
    parser.add_argument(
        "--fresh",
        action="store_true",
        help="start from an empty results directory (default: reuse stored runs)",
    )
    parser.add_argument(
        "--figures-dir",
        type=Path,
        default=None,
        help="where figures go (default: figures/ at full scale, else RESULTS/figures)",
    )
    args = parser.parse_args(argv)
    args.resume = not args.fresh
    from paper_repro.store import write_atomic

    # Bad input or an unusable results directory (StoreError is an OSError): one line, exit 2.
    try:
        ctx = build_context(args)
        if args.fresh:
            run_sweep([], **dict(ctx.sweep, resume=False, progress=False))
        t0 = time.perf_counter()
        measurements = run_experiment(module, ctx)
        print_measurements(measurements)
        out = Path(ctx.sweep["results_dir"]) / f"{module.NAME}.json"
        write_atomic(
            out,
            json.dumps(
                {
                    "experiment": module.NAME,
                    "scale": ctx.protocol.name,
                    "seeds": list(ctx.protocol.seeds),
                    "wall_time_s": time.perf_counter() - t0,
                    "claims": [m.to_dict() for m in measurements],
                },
                indent=1,
            ),
        )
    except (ValueError, OSError) as e:
        parser.error(str(e))
    print(f"wrote {out}")
    if ctx.failures:
        print(
            f"{len(ctx.failures)} runs failed: " + ", ".join(s.label for s in ctx.failures), file=sys.stderr
        )
        return 1
    return 0


# -- the three training-time comparisons (Figs 6, 7, 8) --------------------------------------
def method_overrides(ctx: Context, method: str, maze: str) -> dict[str, Any]:
    """Lazy methods use the threshold calibrated on this maze's traditional runs (Fig 4)."""
    return ctx.lazy_overrides(maze) if method in ("lazy", "combined") else {}


def speedup_measurements(ctx: Context, method: str, prefix: str) -> list[Measurement]:
    """``<prefix>.<size>`` per maze and ``<prefix>.mean`` for ``method`` vs traditional."""
    sizes = {"10x10": "10", "15x15": "15", "20x20": "20"}
    for maze in ctx.protocol.mazes:  # one sweep for both arms of every maze keeps the pool full
        ctx.run(
            ctx.specs("traditional", [maze])
            + ctx.specs(method, [maze], **method_overrides(ctx, method, maze)),
            desc=f"{maze} {method}",
        )
    out = []
    for maze in ctx.protocol.mazes:
        if maze not in sizes:
            continue
        out.append(
            compare_arms(ctx, f"{prefix}.{sizes[maze]}", maze, method, **method_overrides(ctx, method, maze))
        )
    if len(out) == 3:
        out.append(ctx.mean_of(f"{prefix}.mean", out))
    return out


def draw_speedup(ctx: Context, method: str, name: str, title: str) -> list[Path]:
    from paper_repro.plotting import figure, paired_bars

    mazes = list(ctx.protocol.mazes)
    arms: dict[str, list[list[float]]] = {"traditional": [], method: []}
    updates: dict[str, list[list[float]]] = {"traditional": [], method: []}
    for maze in mazes:
        for arm, ov in (("traditional", {}), (method, method_overrides(ctx, method, maze))):
            runs = ctx.by_seed(arm, maze, **ov)
            arms[arm].append(column(runs, time_to_solve))
            updates[arm].append(column(runs, lambda r: r.counters["solved_updates"] or r.counters["updates"]))
    fig, axes = figure(2, 1, width=3.4, height=2.7)
    paired_bars(axes[0, 0], mazes, arms, "wall s until solved")
    axes[0, 0].set_title(title)
    paired_bars(axes[0, 1], mazes, updates, "gradient updates until solved")
    axes[0, 1].set_title("the updates behind it")
    return ctx.savefig(fig, name)
