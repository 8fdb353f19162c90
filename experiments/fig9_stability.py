"""Fig 9 / §4.5: is the proposed method's training more stable than the traditional one's?

The paper shows the proposed method's Q-sum curves beside Fig 4's and calls them smoother. Our
stability number (A16, declared before measuring): the normalised total variation of a run's
Q-sum curve after a 20 % warm-up (mean |first difference| / mean |value|; lower = smoother),
compared per seed, combined vs traditional, with a bootstrap CI and a Wilcoxon test, on the runs of
the calibration seeds, the ones that record the Q-sum (A63: Fig 4's traditional runs, and the
combined runs the matched controls read).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from paper_repro.plotting import METHOD_COLORS, band, figure
from paper_repro.scripts import cli_main
from paper_repro.stats import paired as stats
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.measures import column

NAME = "fig9_stability"
CLAIMS = ["fig9.stability"]


def tv(r) -> float:
    return stats.stability_metrics(np.asarray(r.episodes["qsum"], float))["total_variation"]


def measure(ctx: Context) -> list[Measurement]:
    base, treat = [], []
    for maze in ctx.protocol.mazes:
        base += column(ctx.calibration_arm("traditional", maze), tv)
        treat += column(ctx.calibration_arm("combined", maze, **ctx.method_overrides("combined", maze, draw=0)), tv)
    c = stats.compare_paired(base, treat, n_resamples=ctx.protocol.n_resamples, seed=0)
    return [
        Measurement(
            "fig9.stability",
            c.mean_rel_change,
            c.ci_low,
            c.ci_high,
            c.n,
            c.mde_rel,
            details={**c.to_dict(), "metric": "normalised total variation of the Q-sum curve"},
        )
    ]


def draw(ctx: Context) -> list[Path]:
    mazes = list(ctx.protocol.mazes)
    fig, axes = figure(len(mazes), 1, width=3.0, height=2.5)
    for i, maze in enumerate(mazes):
        ax = axes[0, i]
        for method in ("traditional", "combined"):
            runs = [r for r in ctx.calibration_arm(method, maze, **ctx.method_overrides(method, maze, draw=0)) if r is not None]
            band(
                ax,
                [np.asarray(r.episodes["qsum"], float) for r in runs],
                METHOD_COLORS[method],
                method,
                smooth=5,
            )
        ax.set(title=f"Fig 9: {maze}", xlabel="episode", ylabel="Q-sum over free cells")
        if i == 0:
            ax.legend()
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
