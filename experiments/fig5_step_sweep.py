"""Fig 5 / §4.2: training time against a fixed training interval N (train every N steps).

The paper: training time falls as N grows, the biggest cut at N = 2, nearly flat beyond N = 6;
hence C1 = 2 (loss > T) and C2 = 6 (loss <= T). The traditional runs are the N = 1 arm. The
verdict tests are declared in ``paper_repro.study.claims`` (``fig5.step_sweep``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy import stats as st

from paper_repro.plotting import MAZE_COLORS, figure
from paper_repro.scripts import cli_main
from paper_repro.stats.paired import mean_t_interval
from paper_repro.study.claims import Measurement, reading_id
from paper_repro.study.comparisons import time_functions
from paper_repro.study.context import Context
from paper_repro.study.measures import column, counts_summary, until_solved
from paper_repro.study.scales import POWERED_SWEEP

NAME = "fig5_step_sweep"
CLAIMS = [reading_id("fig5.step_sweep", r) for r in ("wall", "modelled")]


def sweep_arm(ctx: Context, maze: str, n: int):
    """The step sweep's arm at N: the traditional method trained every N env steps, in seed order."""
    return ctx.by_seed("traditional", maze) if n == 1 else ctx.by_seed("traditional", maze, train_every=n)


def sweep_times(ctx: Context, maze: str, reading: str = "wall") -> dict[int, list[float]]:
    until = time_functions(ctx, reading)[0]
    return {n: column(sweep_arm(ctx, maze, n), until) for n in ctx.protocol.sweep_n}


def step_sweep(ctx: Context, reading: str = "wall") -> Measurement:
    ns = ctx.protocol.sweep_n
    per_maze: dict[str, dict] = {}
    for maze in ctx.protocol.mazes:
        times = sweep_times(ctx, maze, reading)
        means = {n: float(np.nanmean(v)) for n, v in times.items()}
        t1, t2 = np.asarray(times[1]), np.asarray(times.get(2, [np.nan]))
        p = float(st.wilcoxon(t2, t1).pvalue) if 2 in times and np.any(t2 != t1) else float("nan")
        per_maze[maze] = {
            "mean_time_s": means,
            "n2_vs_n1_p": p,
            "rel_to_n1": {n: means[n] / means[1] - 1 for n in ns},
            "counts": {n: counts_summary(sweep_arm(ctx, maze, n)) for n in ns},
        }
    rel2 = [d["rel_to_n1"].get(2, np.nan) for d in per_maze.values()]
    details = {"ours_is": "mean over mazes of time(N=2)/time(N=1) - 1", "per_maze": per_maze}
    return Measurement(
        reading_id("fig5.step_sweep", reading),
        float(np.nanmean(rel2)),
        None,
        None,
        len(ctx.protocol.seeds),
        details=details,
    )


def swept(ctx: Context) -> bool:
    """Does the scale run a step sweep to read (the powered sets run N = 1, 2 and 6 only, the fixed
    controls' arms: Fig 5 is not measured there, A69)?"""
    return ctx.protocol.sweep_n != POWERED_SWEEP


def measure(ctx: Context) -> list[Measurement]:
    return [step_sweep(ctx), step_sweep(ctx, "modelled")] if swept(ctx) else []


def draw(ctx: Context) -> list[Path]:
    if not swept(ctx):
        return []
    fig, axes = figure(2, 1, width=3.6, height=2.7)
    for maze in ctx.protocol.mazes:
        times = sweep_times(ctx, maze)
        ns = sorted(times)
        mean, lo, hi = np.array([mean_t_interval(times[n]) for n in ns]).T
        col = MAZE_COLORS.get(maze, "k")
        yerr = np.nan_to_num([mean - lo, hi - mean])
        axes[0, 0].errorbar(ns, mean, yerr=yerr, color=col, marker="o", ms=3, capsize=2, label=maze)
        upd = [np.nanmedian(column(sweep_arm(ctx, maze, n), lambda r: until_solved(r, "updates"))) for n in ns]
        steps = [np.nanmedian(column(sweep_arm(ctx, maze, n), lambda r: until_solved(r, "env_steps"))) for n in ns]
        axes[0, 1].plot(ns, upd, color=col, marker="o", ms=3, label=f"{maze} updates")
        axes[0, 1].plot(ns, steps, color=col, marker="s", ms=3, ls="--", label=f"{maze} env steps")
    axes[0, 0].set(
        xlabel="training interval N (steps)",
        ylabel="wall s until solved (mean ± 95 % CI)",
        title="Fig 5: training time vs N",
    )
    axes[0, 1].set(
        xlabel="training interval N (steps)",
        ylabel="median count until solved",
        yscale="log",
        title="the counts behind it",
    )
    axes[0, 0].legend()
    axes[0, 1].legend(fontsize=6)
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
