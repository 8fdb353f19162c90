"""What a reproduction runs at each scale: seeds, mazes, the step sweep and budgets, declared
before any measurement."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from paper_repro.claims import CALIBRATION_SEEDS

__all__ = ["CALIBRATION_SEEDS", "MAZE_IDS", "PAPER_MAZES", "SCALES", "SWEEP_ORDER_SEED", "Protocol"]

#: The paper's three mazes (§4.1) in size order, and the short id each has in claim ids.
PAPER_MAZES = ("10x10", "15x15", "20x20")
MAZE_IDS: dict[str, str] = {"10x10": "10", "15x15": "15", "20x20": "20"}


#: The seed of the order the runs of a reproduction are executed in (``reproduce.sweep_order``).
SWEEP_ORDER_SEED = 20_261_215


@dataclass(frozen=True)
class Protocol:
    """What a scale runs. ``overrides`` apply to every run of the scale; T is calibrated on the
    traditional runs of ``calibration_seeds``."""

    name: str
    seeds: tuple[int, ...]
    mazes: tuple[str, ...]
    sweep_n: tuple[int, ...]
    overrides: tuple[tuple[str, Any], ...] = ()
    n_resamples: int = 9999
    calibration_seeds: tuple[int, ...] = CALIBRATION_SEEDS[:10]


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
        calibration_seeds=CALIBRATION_SEEDS[:3],
    ),
}
