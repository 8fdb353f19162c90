"""Fig 8 / §4.4 and the abstract: both methods together vs the traditional method.

Paper: -55.77 % (10x10), -52.05 % (15x15), -52.32 % (20x20), mean -53.38 % (the headline), "with
no performance loss". The no-loss claim is tested here too, as equivalence (paired TOST, with the
margins declared in ``paper_repro.study.claims``) of success rate and path optimality, combined vs
traditional, over the seeds of every maze.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from paper_repro.plotting import time_until_solved_figure
from paper_repro.scripts import cli_main
from paper_repro.stats import paired as stats
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import READINGS, Measurement, reading_id
from paper_repro.study.comparisons import relative_change_measurements, time_until_solved_columns
from paper_repro.study.context import Context
from paper_repro.study.measures import column, optimality, success
from paper_repro.study.scales import MAZE_KEYS_AND_MEAN

NAME = "fig8_combined"
CLAIMS = [*(reading_id(f"fig8.combined.{m}", r) for r in READINGS for m in MAZE_KEYS_AND_MEAN), "claim.no_loss"]


def no_loss(ctx: Context) -> Measurement:
    claim = REGISTRY["claim.no_loss"]
    base_s, treat_s, base_o, treat_o = [], [], [], []
    for maze in ctx.protocol.mazes:
        base, treat = ctx.arm("traditional", maze), ctx.arm("combined", maze)
        base_s += column(base, success)
        treat_s += column(treat, success)
        base_o += column(base, optimality)
        treat_o += column(treat, optimality)
    t_success = stats.tost_proportions_paired(base_s, treat_s, claim.param("success_margin"))
    t_opt = stats.tost_paired(base_o, treat_o, claim.param("optimality_margin"))
    return Measurement(
        "claim.no_loss",
        float(np.nanmean(treat_s) - np.nanmean(base_s)),
        t_success.ci_low,
        t_success.ci_high,
        t_success.n,
        details={
            "ours_is": "success rate difference combined - traditional (CI: 90 % TOST interval)",
            "success_tost": t_success.to_dict(),
            "optimality_tost": t_opt.to_dict(),
            "success_traditional": float(np.nanmean(base_s)),
            "success_combined": float(np.nanmean(treat_s)),
            "optimality_traditional": float(np.nanmean(base_o)),
            "optimality_combined": float(np.nanmean(treat_o)),
        },
    )


def measure(ctx: Context) -> list[Measurement]:
    return [*relative_change_measurements(ctx, "combined", "fig8.combined"), no_loss(ctx)]


def draw(ctx: Context) -> list[Path]:
    return ctx.savefig(
        time_until_solved_figure(
            ctx.protocol.mazes, time_until_solved_columns(ctx, "combined"), "Fig 8: proposed (both) vs traditional"
        ),
        NAME,
    )


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
