"""How actions are chosen: ε-greedy (Table I, ε = 0.1 random) and Algorithm 2's rule.

Algorithm 2 (removing unnecessary repetition): a *random* action whose next state equals the
previous state s_{t-1} is drawn again. In a dead end, where every action is forbidden, the first
draw is kept, so the loop always ends (on a square grid with the maze's move table this cannot
happen: at most one move leads back and at most two bump, and a move into an obstacle is never
forbidden; the fallback guards custom move tables). The greedy action is never changed.

An explorer is a *forbidden* predicate: a ``numba.cfunc`` of :data:`FORBID_SIGNATURE` (the move
table, its width, the cell, the previous cell (-1 at an episode's first step), the action ->
forbidden?) as the class's ``FORBID``. The compiled loop holds it as a :class:`Compiled` record
(predicate, move table, counters) and calls :func:`draw_random_action`, the one draw loop; the
Python classes call the same compiled functions. Adding an explorer is one class with a
``FORBID`` cfunc (``tests/test_kernel_rules.py`` runs a toy one on the maze).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import cfunc, njit, types

__all__ = [
    "BACK",
    "BACK_OR_STAY",
    "FORBID_SIGNATURE",
    "RULES",
    "UNIFORM",
    "Compiled",
    "NoRepetition",
    "RandomActionPolicy",
    "draw_random_action",
    "forbidden",
]

UNIFORM, BACK, BACK_OR_STAY = 0, 1, 2
RULES: dict[str, int] = {"back": BACK, "back_or_stay": BACK_OR_STAY}
REJECTED, DEAD_ENDS = 0, 1  # slots of the counts array

#: An explorer's predicate: (move table, its width, cell, previous cell, action) -> forbidden?
FORBID_SIGNATURE = types.boolean(types.CPointer(types.int64), types.int64, types.int64, types.int64, types.int64)


class Compiled(NamedTuple):
    """An explorer as the compiled loops hold it: its predicate, the move table
    ``next_cell[cell, a]`` it reads, and its counters [resamples rejected, dead ends]."""

    forbid: Any
    next_cell: np.ndarray
    counts: np.ndarray


@cfunc(FORBID_SIGNATURE, cache=True)
def _uniform(next_cell, width, cell, prev_cell, a):  # pragma: no cover - compiled
    return False


@cfunc(FORBID_SIGNATURE, cache=True)
def _back(next_cell, width, cell, prev_cell, a):  # pragma: no cover - compiled
    """Algorithm 2: the move leads straight back to s_{t-1}."""
    return prev_cell >= 0 and next_cell[cell * width + a] == prev_cell


@cfunc(FORBID_SIGNATURE, cache=True)
def _back_or_stay(next_cell, width, cell, prev_cell, a):  # pragma: no cover - compiled
    """A13's second definition: straight back, or a bump that stays put."""
    nxt = next_cell[cell * width + a]
    return (prev_cell >= 0 and nxt == prev_cell) or nxt == cell


class RandomActionPolicy:
    """Uniform random exploratory action (the traditional method)."""

    rule = UNIFORM
    FORBID = _uniform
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

    def compiled(self) -> Compiled:
        """This explorer as the compiled loops take it (its counters are shared, not copied)."""
        return Compiled(self.FORBID, self.next_cell, self.counts)

    def draw(self, rng: np.random.Generator, cell: int, prev_cell: int) -> int:
        return int(draw_random_action(rng, self.compiled(), cell, prev_cell))

    def forbidden(self, cell: int, prev_cell: int, a: int) -> bool:
        return bool(forbidden(self.compiled(), cell, prev_cell, a))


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
        self.FORBID = _back if rule == "back" else _back_or_stay


@njit(cache=True)
def forbidden(explorer, cell, prev_cell, a):  # pragma: no cover - compiled
    """Does the explorer (a :class:`Compiled` record) forbid random action ``a`` in ``cell``
    (having come from ``prev_cell``, -1 at an episode's first step)?"""
    table = explorer.next_cell
    return explorer.forbid(table.ctypes, table.shape[1], cell, prev_cell, a)


@njit(cache=True)
def draw_random_action(rng, explorer, cell, prev_cell):  # pragma: no cover - compiled
    """Algorithm 2: draw uniformly, redraw while the explorer forbids the draw (each redraw
    counted in ``counts[0]``); in a dead end keep the first draw (counted in ``counts[1]``)."""
    a = rng.integers(0, 4)
    if not forbidden(explorer, cell, prev_cell, a):
        return a
    dead_end = True
    for b in range(4):
        if not forbidden(explorer, cell, prev_cell, b):
            dead_end = False
    if dead_end:
        explorer.counts[DEAD_ENDS] += 1
        return a
    while forbidden(explorer, cell, prev_cell, a):
        explorer.counts[REJECTED] += 1
        a = rng.integers(0, 4)
    return a
