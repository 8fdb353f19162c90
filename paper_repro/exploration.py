"""How actions are chosen: ε-greedy (Table I, ε = 0.1 random) and Algorithm 2's rule.

Algorithm 2 (removing unnecessary repetition): a *random* action whose next state equals the
previous state s_{t-1} is drawn again. In a dead end, where every action is forbidden, the first
draw is kept, so the loop always ends (on a square grid with the maze's move table this cannot
happen: at most one move leads back and at most two bump, and a move into an obstacle is never
forbidden; the fallback guards custom move tables). The greedy action is never changed.

The compiled loop takes the explorer as a rule code (:data:`UNIFORM`, :data:`BACK`,
:data:`BACK_OR_STAY`) and calls :func:`draw_random_action`; the Python classes call the same
compiled functions.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "BACK",
    "BACK_OR_STAY",
    "RULES",
    "UNIFORM",
    "NoRepetition",
    "RandomActionPolicy",
    "draw_random_action",
    "forbidden",
]

UNIFORM, BACK, BACK_OR_STAY = 0, 1, 2
RULES: dict[str, int] = {"back": BACK, "back_or_stay": BACK_OR_STAY}
REJECTED, DEAD_ENDS = 0, 1  # slots of the counts array


class RandomActionPolicy:
    """Uniform random exploratory action (the traditional method)."""

    rule = UNIFORM
    _NO_MOVES = np.zeros((1, 4), dtype=np.int64)

    def __init__(self) -> None:
        self.counts = np.zeros(2, dtype=np.int64)  # [resamples rejected, dead ends]
        self.next_cell = self._NO_MOVES

    @property
    def rejected(self) -> int:
        return int(self.counts[REJECTED])

    @property
    def dead_ends(self) -> int:
        return int(self.counts[DEAD_ENDS])

    def draw(self, rng: np.random.Generator, cell: int, prev_cell: int) -> int:
        return int(draw_random_action(rng, self.next_cell, self.rule, cell, prev_cell, self.counts))


class NoRepetition(RandomActionPolicy):
    """Resample a random action that leads straight back (``back``), or also one that bumps and
    stays put (``back_or_stay``), A13. ``next_cell[cell, a]`` is the maze's move table with the
    agent's own cell for a wall bump."""

    def __init__(self, next_cell: np.ndarray, rule: str = "back") -> None:
        if rule not in RULES:
            raise ValueError(f"unknown rule {rule!r}")
        super().__init__()
        self.next_cell = np.ascontiguousarray(next_cell, dtype=np.int64)
        self.rule = RULES[rule]

    def forbidden(self, cell: int, prev_cell: int, a: int) -> bool:
        return bool(forbidden(self.next_cell, self.rule, cell, prev_cell, a))


@njit(cache=True)
def forbidden(next_cell, rule, cell, prev_cell, a):  # pragma: no cover - compiled
    """Does the rule forbid random action ``a`` in ``cell`` (having come from ``prev_cell``,
    -1 at an episode's first step)?"""
    if rule == UNIFORM:
        return False
    nxt = next_cell[cell, a]
    return (prev_cell >= 0 and nxt == prev_cell) or (rule == BACK_OR_STAY and nxt == cell)


@njit(cache=True)
def draw_random_action(rng, next_cell, rule, cell, prev_cell, counts):  # pragma: no cover
    """Algorithm 2: draw uniformly, redraw while the rule forbids the draw (each redraw counted in
    ``counts[0]``); in a dead end keep the first draw (counted in ``counts[1]``)."""
    a = rng.integers(0, 4)
    if not forbidden(next_cell, rule, cell, prev_cell, a):
        return a
    dead_end = True
    for b in range(4):
        if not forbidden(next_cell, rule, cell, prev_cell, b):
            dead_end = False
    if dead_end:
        counts[DEAD_ENDS] += 1
        return a
    while forbidden(next_cell, rule, cell, prev_cell, a):
        counts[REJECTED] += 1
        a = rng.integers(0, 4)
    return a
