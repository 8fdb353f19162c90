"""When to train: the traditional every-N-steps schedule, Algorithm 1's lazy schedule, and a
fixed fractional rate (a control arm, not in the paper).

A schedule is asked one question per stored transition, ``should_train(step, signal)``, where
``step`` counts stored transitions (Algorithm 1's ``step``) and ``signal`` is the current loss
signal. Nothing trains until more than C3 transitions are stored (``learning_starts``).

The compiled loop takes a schedule as plain numbers: a kind code and a parameter vector
(:meth:`EveryN.params`), and asks the compiled :func:`should_train`, which is also what the
Python method :meth:`EveryN.should_train` calls (one source).

Adding a third schedule: (1) write a dataclass with a new ``KIND`` code whose ``params()`` packs
its numbers into the float vector; (2) add a branch for that code to :func:`interval` (the
training interval N as a function of the parameters and the signal), or, for a schedule that is
no interval, to :func:`should_train`, as the fixed rate does; (3) make ``train`` build it from a
config field. Nothing else in the loop changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["EVERY_N", "LAZY", "RATE", "EveryN", "Lazy", "Rate", "interval", "should_train"]

EVERY_N, LAZY, RATE = 0, 1, 2
# parameter vector slots
N, LEARNING_STARTS, THRESHOLD, C1, C2, REVERSE, RATIO = range(7)


@dataclass
class EveryN:
    """Train every ``n`` steps once ``step > learning_starts`` (the traditional method is n = 1)."""

    KIND = EVERY_N
    n: int = 1
    learning_starts: int = 0

    def params(self) -> np.ndarray:
        return np.array([self.n, self.learning_starts, 0.0, 1, 1, 0, 0.0], dtype=np.float64)

    def interval(self, signal: float) -> int:
        return int(interval(self.KIND, self.params(), signal))

    def should_train(self, step: int, signal: float = math.inf) -> bool:
        return bool(should_train(self.KIND, self.params(), step, signal))


@dataclass
class Lazy(EveryN):
    """Algorithm 1: N = C1 while ``signal > threshold``, else C2; train when step % N == 0.

    ``reverse=True`` swaps the two sides (A1's literal "C1 is bigger than C2" reading). A signal
    that does not exist yet (no update so far) is ``inf``: the high-loss side.
    """

    KIND = LAZY
    threshold: float = 0.0
    c1: int = 2
    c2: int = 6
    reverse: bool = False

    def params(self) -> np.ndarray:
        return np.array(
            [self.n, self.learning_starts, self.threshold, self.c1, self.c2, float(self.reverse), 0.0],
            dtype=np.float64,
        )


@dataclass
class Rate:
    """``rate`` updates per stored transition, spread evenly, once ``step > learning_starts``: train
    at the k-th learning-phase step (k = step - learning_starts) when floor(rate k) grows, so that
    exactly floor(rate k) updates are made by then. The control arm that matches a realised replay
    ratio an integer N cannot (register A51: Acrobot-v1's lazy arm makes 0.78 updates per step)."""

    KIND = RATE
    rate: float = 1.0
    learning_starts: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.rate, (int, float)) and 0.0 < self.rate <= 1.0):
            raise ValueError(f"rate must be in (0, 1], got {self.rate!r}")

    def params(self) -> np.ndarray:
        return np.array([1, self.learning_starts, 0.0, 1, 1, 0, self.rate], dtype=np.float64)

    def should_train(self, step: int, signal: float = math.inf) -> bool:
        return bool(should_train(self.KIND, self.params(), step, signal))


@njit(cache=True)
def interval(kind, params, signal):  # pragma: no cover - compiled
    """The training interval N of a schedule (kind code, parameter vector) at this signal."""
    if kind == LAZY:
        high = signal > params[THRESHOLD]
        if params[REVERSE] != 0.0:
            high = not high
        return np.int64(params[C1]) if high else np.int64(params[C2])
    return np.int64(params[N])


@njit(cache=True)
def should_train(kind, params, step, signal):  # pragma: no cover - compiled
    """Algorithm 1's test: more than C3 transitions stored and ``step % N == 0``; for the fixed
    rate, floor(rate k) grew at the k-th step after C3."""
    if kind == RATE:
        k = step - params[LEARNING_STARTS]
        return k > 0 and np.floor(k * params[RATIO]) > np.floor((k - 1) * params[RATIO])
    return step > params[LEARNING_STARTS] and step % interval(kind, params, signal) == 0
