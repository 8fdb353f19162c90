"""Fig 6 / §4.2: lazy learning vs the traditional method, training time per maze and on average.

Paper: 464.639 -> 242.567 s (-47.79 %), 828.339 -> 435.007 s (-47.48 %), 1295.928 -> 704.101 s
(-45.46 %), mean -46.91 %. Ours, the paper's statistic: the relative change of the mean wall seconds
until solved over seeds (mean lazy time / mean traditional time - 1), paired by seed (same maze,
same seed), with a paired BCa bootstrap CI; the average over mazes is the mean of the per-maze
changes. The per-seed relative changes, the fixed-budget reading and the update / env-step counts
are in each measurement's details. T is calibrated per maze from the traditional runs (Fig 4).

Fig 6 also shows that training time grows with maze size (``claim.scaling``): the traditional
mean time per maze, in size order, with a Wilcoxon test of 20x20 against 10x10.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy import stats as st

from paper_repro.plotting import time_until_solved_figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import READINGS, Measurement, reading_id
from paper_repro.study.comparisons import (
    relative_change_measurements,
    time_functions,
    time_until_solved_columns,
)
from paper_repro.study.context import Context
from paper_repro.study.measures import column
from paper_repro.study.scales import MAZE_KEYS_AND_MEAN, PAPER_MAZES

NAME = "fig6_lazy"
CLAIMS = [
    *(reading_id(f"fig6.lazy.{m}", r) for r in READINGS for m in MAZE_KEYS_AND_MEAN),
    *(reading_id("claim.scaling", r) for r in ("wall", "modelled")),
]


def scaling(ctx: Context, reading: str = "wall") -> Measurement:
    """claim.scaling: the traditional runs' mean time per paper maze, in size order."""
    until = time_functions(ctx, reading)[0]
    per = {
        m: np.array(column(ctx.arm("traditional", m), until))
        for m in PAPER_MAZES
        if m in ctx.protocol.mazes
    }
    means = {m: float(np.nanmean(v)) for m, v in per.items()}
    p = ratio = float("nan")
    if "10x10" in per and "20x20" in per:
        n = min(len(per["20x20"]), len(per["10x10"]))  # paired by the seeds both mazes have
        d = per["20x20"][:n] - per["10x10"][:n]
        p = float(st.wilcoxon(d).pvalue) if np.any(d != 0) else float("nan")
        ratio = means["20x20"] / means["10x10"]
    details = {"ours_is": "mean time 20x20 / mean time 10x10", "mean_time_s": means, "wilcoxon_p_20_vs_10": p}
    return Measurement(reading_id("claim.scaling", reading), ratio, None, None, len(ctx.protocol.seeds), details=details)


def measure(ctx: Context) -> list[Measurement]:
    return [*relative_change_measurements(ctx, "lazy", "fig6.lazy"), scaling(ctx), scaling(ctx, "modelled")]


def draw(ctx: Context) -> list[Path]:
    columns = time_until_solved_columns(ctx, "lazy")
    return ctx.savefig(time_until_solved_figure(ctx.protocol.mazes, columns, "Fig 6: lazy vs traditional"), NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
