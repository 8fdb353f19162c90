"""How actions are chosen: ε-greedy (Table I, ε = 0.1 random) and Algorithm 2's rule.

Algorithm 2 (removing unnecessary repetition): a *random* action whose next state equals the
previous state s_{t-1} is drawn again. In a dead end, where every action is forbidden, the first
draw is kept, so the loop always ends (on a square grid with the maze's move table this cannot
happen: at most one move leads back and at most two bump, and a move into an obstacle is never
forbidden; the fallback guards custom move tables). The greedy action is never changed.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NoRepetition", "RandomActionPolicy"]


class RandomActionPolicy:
    """Uniform random exploratory action (the traditional method)."""

    rejected = 0  # resamples rejected so far (always 0 here)

    def draw(self, rng: np.random.Generator, cell: int, prev_cell: int) -> int:
        return int(rng.integers(4))


class NoRepetition(RandomActionPolicy):
    """Resample a random action that leads straight back (``back``), or also one that bumps and
    stays put (``back_or_stay``), A13. ``next_cell[cell, a]`` is the maze's move table with the
    agent's own cell for a wall bump."""

    def __init__(self, next_cell: np.ndarray, rule: str = "back") -> None:
        if rule not in ("back", "back_or_stay"):
            raise ValueError(f"unknown rule {rule!r}")
        self.next_cell = next_cell
        self.also_stay = rule == "back_or_stay"
        self.rejected = 0
        self.dead_ends = 0

    def forbidden(self, cell: int, prev_cell: int, a: int) -> bool:
        nxt = self.next_cell[cell, a]
        return (prev_cell >= 0 and nxt == prev_cell) or (self.also_stay and nxt == cell)

    def draw(self, rng: np.random.Generator, cell: int, prev_cell: int) -> int:
        a = int(rng.integers(4))
        if not self.forbidden(cell, prev_cell, a):
            return a
        if all(self.forbidden(cell, prev_cell, b) for b in range(4)):
            self.dead_ends += 1
            return a  # dead end: nothing else is allowed, keep the draw
        while self.forbidden(cell, prev_cell, a):
            self.rejected += 1
            a = int(rng.integers(4))
        return a
