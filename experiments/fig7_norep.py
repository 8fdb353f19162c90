"""Fig 7 / §4.3: removing unnecessary repetition vs the traditional method, training time.

Paper: 464.639 -> 418.984 s (-9.83 %), 828.339 -> 767.709 s (-7.32 %), 1295.928 -> 1197.485 s
(-7.24 %), mean -8.13 %. (The paper's Fig 7 caption repeats Fig 6's; its text is about repetition
removal.) The rule forbids a random action leading straight back to s_{t-1} (A13, ``norep_rule``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from paper_repro.plotting import time_until_solved_figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import READINGS, Measurement, reading_id
from paper_repro.study.comparisons import relative_change_measurements, time_until_solved_columns
from paper_repro.study.context import Context
from paper_repro.study.scales import MAZE_KEYS_AND_MEAN

NAME = "fig7_norep"
CLAIMS = [*(reading_id(f"fig7.norep.{m}", r) for r in READINGS for m in MAZE_KEYS_AND_MEAN)]


def measure(ctx: Context) -> list[Measurement]:
    return relative_change_measurements(ctx, "norep", "fig7.norep")


def draw(ctx: Context) -> list[Path]:
    return ctx.savefig(
        time_until_solved_figure(
            ctx.protocol.mazes, time_until_solved_columns(ctx, "norep"), "Fig 7: no repetition vs traditional"
        ),
        NAME,
    )


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
