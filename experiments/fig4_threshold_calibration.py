"""Fig 4 / §4.2: the traditional method's stability signal per episode, and the threshold T.

The paper plots "the sum of the Q-value of four actions" per episode and reads T = 2500 off the
level where it settles. Our Q-sum is the sum over every free cell of the four Q-values at the end
of each episode (A2). The lazy schedule compares T with a *loss* signal (Algorithm 1: "loss =
Q evaluate - Q target"); we calibrate T on that signal the way §4.2 does: the level where the
traditional runs settle (declared rule in ``paper_repro.study.measures.calibrate_threshold``), on the
traditional runs of the calibration seeds, which are disjoint from the evaluation seeds (register
A30), so that T is never fitted on the runs it is then compared on.

Measured for ``fig4.threshold``: the share of traditional runs whose Q-sum curve *settles*, i.e.
whose median over the last quarter of episodes differs from the median over the quarter before by
at most 10 % of the curve's 5-95 % range (the verdict's levels are in ``paper_repro.study.claims``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from paper_repro.plotting import MAZE_COLORS, band, figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.measures import calibrate_threshold

NAME = "fig4_threshold_calibration"
CLAIMS = ["fig4.threshold"]


def settles(curve: np.ndarray) -> bool:
    x = np.asarray(curve, dtype=float)
    x = x[~np.isnan(x)]
    if x.size < 8:
        return False
    q = x.size // 4
    last, before = np.median(x[-q:]), np.median(x[-2 * q : -q])
    lo, hi = np.percentile(x, [5, 95])
    return bool(abs(last - before) <= 0.1 * max(hi - lo, 1e-12))


def measure(ctx: Context) -> list[Measurement]:
    per_maze, settled = {}, []
    for maze in ctx.protocol.mazes:
        runs = ctx.calibration_runs(maze)
        cal = calibrate_threshold(runs)
        cal_nd = calibrate_threshold(runs, "net_diff")
        flags = [settles(np.asarray(r.episodes["qsum"])) for r in runs]
        settled += flags
        per_maze[maze] = {
            "T": cal["T"],
            "T_ci": [cal["ci_low"], cal["ci_high"]],
            "levels": cal["levels"],
            "T_net_diff": cal_nd["T"],
            "qsum_settled": sum(flags),
            "runs": len(flags),
            "qsum_final_median": float(np.median([r.episodes["qsum"][-1] for r in runs])),
        }
    share = float(np.mean(settled)) if settled else float("nan")
    ts = [d["T"] for d in per_maze.values()]
    return [
        Measurement(
            "fig4.threshold",
            float(np.median(ts)),
            float(min(ts)),
            float(max(ts)),
            len(settled),
            details={
                "share_settled": share,
                "per_maze": per_maze,
                "units": "mean squared TD error of a mini-batch",
                "ci_is": "min-max of the per-maze T",
            },
        )
    ]


def draw(ctx: Context) -> list[Path]:
    fig, axes = figure(2, 1, width=3.6, height=2.6)
    for maze in ctx.protocol.mazes:
        runs = ctx.calibration_runs(maze)
        col = MAZE_COLORS.get(maze, "k")
        band(axes[0, 0], [np.asarray(r.episodes["qsum"], float) for r in runs], col, maze, smooth=5)
        band(axes[0, 1], [np.asarray(r.episodes["loss"], float) for r in runs], col, maze, smooth=5)
        axes[0, 1].axhline(ctx.threshold(maze), color=col, ls="--", lw=0.8)
    axes[0, 0].set(
        xlabel="episode", ylabel="Σ over free cells of Σ_a Q(s,a)", title="Fig 4: traditional Q-sum"
    )
    axes[0, 1].set(
        xlabel="episode",
        ylabel="episode mean TD loss",
        yscale="log",
        title="loss signal; dashed: calibrated T",
    )
    axes[0, 0].legend()
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
