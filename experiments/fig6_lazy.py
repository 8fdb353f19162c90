"""Fig 6 / §4.2: lazy learning vs the traditional method, training time per maze and on average.

Paper: 464.639 -> 242.567 s (-47.79 %), 828.339 -> 435.007 s (-47.48 %), 1295.928 -> 704.101 s
(-45.46 %), mean -46.91 %. Ours: per-seed relative change of wall seconds until solved, paired by
seed (same maze, same seed); the fixed-budget reading and the update / env-step counts are in
each measurement's details. T is calibrated per maze from the traditional runs (Fig 4).
"""

from __future__ import annotations

import sys
from pathlib import Path

from paper_repro.claims import Measurement
from paper_repro.experiment import Context, cli_main, draw_speedup, speedup_measurements

NAME = "fig6_lazy"
CLAIMS = ["fig6.lazy.10", "fig6.lazy.15", "fig6.lazy.20", "fig6.lazy.mean"]


def measure(ctx: Context) -> list[Measurement]:
    return speedup_measurements(ctx, "lazy", "fig6.lazy")


def draw(ctx: Context) -> list[Path]:
    return draw_speedup(ctx, "lazy", NAME, "Fig 6: lazy vs traditional")


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
