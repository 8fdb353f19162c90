"""What a reproduction runs at each scale: seeds, mazes, the step sweep and budgets, declared
before any measurement."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from paper_repro.claims import CALIBRATION_SEEDS, CALIBRATION_SEEDS_B

__all__ = ["MAZE_IDS", "PAPER_MAZES", "POWERED_SEEDS", "SCALES", "SWEEP_ORDER_SEED", "Protocol"]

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
    maze_seeds: tuple[tuple[str, int], ...] = ()
    """Mazes that run only the first n of ``seeds`` (the powered scale's per-maze counts)."""

    def seeds_for(self, maze: str) -> tuple[int, ...]:
        """The evaluation seeds of ``maze``: the first n of ``seeds`` if ``maze_seeds`` names it."""
        n = dict(self.maze_seeds).get(maze)
        return self.seeds if n is None else self.seeds[:n]


#: The powered scale's seed counts (register A34): per maze, the smallest n at which a paired t-test
#: has 80 % power to detect the paper's Fig 6 and Fig 8 effect at the spread of the full run's modelled
#: times (seeds 0-9, w = per-seed difference / traditional mean): 10x10 needs 107 (sd of w 1.75 and
#: 1.71), 15x15 33 (0.93, 0.76), 20x20 9 (0.40, 0.47); at least 30 on every maze. Computed once from
#: expectations/full.json before any powered run (REPRODUCE.md, "Powered scale").
POWERED_SEEDS = {"10x10": 107, "15x15": 33, "20x20": 30}

#: full = the paper's protocol; quick = the same artefacts on 3 seeds with a 30,000-step budget;
#: powered = the full protocol on enough seeds (POWERED_SEEDS): set A = seeds 1000- calibrated on
#: 10000-10009, set B (``powered_b``, disjoint) = seeds 2000- calibrated on its own 20000-20009.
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
    "powered": Protocol(
        "powered",
        tuple(range(1000, 1000 + max(POWERED_SEEDS.values()))),
        PAPER_MAZES,
        tuple(range(1, 11)),
        (("min_episodes", 300),),
        maze_seeds=tuple((m, n) for m, n in POWERED_SEEDS.items() if n < max(POWERED_SEEDS.values())),
    ),
    "powered_b": Protocol(
        "powered_b",
        tuple(range(2000, 2000 + max(POWERED_SEEDS.values()))),
        PAPER_MAZES,
        tuple(range(1, 11)),
        (("min_episodes", 300),),
        calibration_seeds=CALIBRATION_SEEDS_B[:10],
        maze_seeds=tuple((m, n) for m, n in POWERED_SEEDS.items() if n < max(POWERED_SEEDS.values())),
    ),
}
