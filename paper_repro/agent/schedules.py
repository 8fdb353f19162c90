"""When to train (Algorithm 1): the traditional every-N-steps schedule, Algorithm 1's lazy
schedule, and a fixed fractional rate (a control arm, not in the paper).

A schedule is asked one question per stored transition, ``should_train(step, signal)``, where
``step`` counts stored transitions (Algorithm 1's ``step``) and ``signal`` is the current loss
signal. Nothing trains until more than C3 transitions are stored (``learning_starts``).

One source for every loop: :func:`from_config` builds the schedule of a run (the maze kernel,
the Gymnasium loop), and every question goes through the one compiled :func:`should_train`,
which takes the schedule as a :class:`Compiled` record: the schedule class's compiled ``RULE``
(a ``numba.cfunc`` of :data:`RULE_SIGNATURE`: parameter vector, step, signal -> train?) and its
``params()`` vector. The Python methods (:meth:`EveryN.should_train`, used by the SB3 callback)
call the same compiled function.

Adding a schedule: write one class with a ``RULE`` cfunc of :data:`RULE_SIGNATURE` and a
``params()`` method (a float64 vector the rule reads), and give :func:`from_config` the config
value that selects it. The compiled kernels take any rule of that signature without being
compiled again (``tests/test_kernel_rules.py`` runs a toy prime-steps schedule on the maze).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numba import carray, cfunc, njit, types

from paper_repro.core.config import GymConfig

if TYPE_CHECKING:
    from paper_repro.core.config import TrainConfig

__all__ = [
    "EVERY_N",
    "LAZY",
    "RATE",
    "RULE_SIGNATURE",
    "Compiled",
    "EveryN",
    "Lazy",
    "Rate",
    "compiled",
    "from_config",
    "interval",
    "should_train",
]

EVERY_N, LAZY, RATE = 0, 1, 2
# parameter vector slots (every built-in schedule's vector has these seven)
N, LEARNING_STARTS, THRESHOLD, C1, C2, REVERSE, RATIO = range(7)
N_PARAMS = 7

#: A schedule's compiled rule: (pointer to its parameter vector, step, signal) -> train now?
RULE_SIGNATURE = types.boolean(types.CPointer(types.float64), types.int64, types.float64)


class Compiled(NamedTuple):
    """A schedule as the compiled loops hold it: its rule (a cfunc) and its parameter vector."""

    rule: Any
    params: np.ndarray


@njit(cache=True)
def interval(kind, params, signal):  # pragma: no cover - compiled
    """The training interval N of an interval schedule (kind code, parameter vector) at this
    signal: Algorithm 1's C1 while ``signal > threshold``, else C2 (swapped by ``reverse``)."""
    if kind == LAZY:
        high = signal > params[THRESHOLD]
        if params[REVERSE] != 0.0:
            high = not high
        return np.int64(params[C1]) if high else np.int64(params[C2])
    return np.int64(params[N])


@cfunc(RULE_SIGNATURE, cache=True)
def _every_n_rule(p, step, signal):  # pragma: no cover - compiled
    params = carray(p, N_PARAMS)
    return step > params[LEARNING_STARTS] and step % interval(EVERY_N, params, signal) == 0


@cfunc(RULE_SIGNATURE, cache=True)
def _lazy_rule(p, step, signal):  # pragma: no cover - compiled
    """Algorithm 1's test: more than C3 transitions stored and ``step % N == 0``."""
    params = carray(p, N_PARAMS)
    return step > params[LEARNING_STARTS] and step % interval(LAZY, params, signal) == 0


@cfunc(RULE_SIGNATURE, cache=True)
def _rate_rule(p, step, signal):  # pragma: no cover - compiled
    """floor(rate k) grew at the k-th step after C3."""
    params = carray(p, N_PARAMS)
    k = step - params[LEARNING_STARTS]
    return k > 0 and np.floor(k * params[RATIO]) > np.floor((k - 1) * params[RATIO])


@njit(cache=True)
def should_train(schedule, step, signal):  # pragma: no cover - compiled
    """Does the schedule (a :class:`Compiled` record) train at this stored-transition ``step``
    with this loss ``signal``? The one question every loop asks."""
    return schedule.rule(schedule.params.ctypes, step, signal)


def compiled(schedule: Any) -> Compiled:
    """The :class:`Compiled` record of a schedule object (its ``RULE`` and ``params()``)."""
    return Compiled(schedule.RULE, np.ascontiguousarray(schedule.params(), dtype=np.float64))


class _Asked:
    """The Python face of a schedule: ``should_train`` through the compiled function."""

    def should_train(self, step: int, signal: float = math.inf) -> bool:
        return bool(should_train(compiled(self), int(step), float(signal)))


class _Interval(_Asked):
    """A schedule that trains every N steps, N read from its parameter vector (:func:`interval`)."""

    KIND: int

    def params(self) -> np.ndarray:
        raise NotImplementedError

    def interval(self, signal: float) -> int:
        return int(interval(self.KIND, self.params(), signal))


@dataclass
class EveryN(_Interval):
    """Train every ``n`` steps once ``step > learning_starts`` (the traditional method is n = 1)."""

    KIND = EVERY_N
    RULE = _every_n_rule
    n: int = 1
    learning_starts: int = 0

    def params(self) -> np.ndarray:
        return np.array([self.n, self.learning_starts, 0.0, 1, 1, 0, 0.0], dtype=np.float64)


@dataclass
class Lazy(_Interval):
    """Algorithm 1: N = C1 while ``signal > threshold``, else C2; train when step % N == 0.

    ``reverse=True`` swaps the two sides (A1's literal "C1 is bigger than C2" reading). A signal
    that does not exist yet (no update so far) is ``inf``: the high-loss side.
    """

    KIND = LAZY
    RULE = _lazy_rule
    learning_starts: int = 0
    threshold: float = 0.0
    c1: int = 2
    c2: int = 6
    reverse: bool = False

    def params(self) -> np.ndarray:
        # slot N is not read by the lazy rule (N is C1 or C2); 1 keeps the vector of every stored run
        return np.array(
            [1, self.learning_starts, self.threshold, self.c1, self.c2, float(self.reverse), 0.0],
            dtype=np.float64,
        )


@dataclass
class Rate(_Asked):
    """``rate`` updates per stored transition, spread evenly, once ``step > learning_starts``: train
    at the k-th learning-phase step (k = step - learning_starts) when floor(rate k) grows, so that
    exactly floor(rate k) updates are made by then. The control arm that matches a realised replay
    ratio an integer N cannot (register A51: Acrobot-v1's lazy arm makes 0.78 updates per step)."""

    KIND = RATE
    RULE = _rate_rule
    rate: float = 1.0
    learning_starts: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.rate, (int, float)) and 0.0 < self.rate <= 1.0):
            raise ValueError(f"rate must be in (0, 1], got {self.rate!r}")

    def params(self) -> np.ndarray:
        return np.array([1, self.learning_starts, 0.0, 1, 1, 0, self.rate], dtype=np.float64)


def from_config(config: TrainConfig | GymConfig) -> EveryN | Lazy | Rate:
    """The schedule of a run: Algorithm 1 (:class:`Lazy`) for the lazy methods, else the fixed
    rate when one is set (the maze's ``train_rate``, a Gymnasium env's ``env.train_rate``), else
    every N steps (the maze's ``train_every``, a Gymnasium env's ``env.train_freq``). C3 is
    ``learning_starts``."""
    c = config
    if c.uses_lazy:
        lz = c.lazy
        return Lazy(learning_starts=c.learning_starts, threshold=lz.threshold, c1=lz.c1, c2=lz.c2,
                    reverse=lz.reverse)  # fmt: skip
    gym = isinstance(c, GymConfig)
    rate = (c.env.train_rate or None) if gym else c.train_rate
    if rate is not None:
        return Rate(rate=rate, learning_starts=c.learning_starts)
    return EveryN(n=c.env.train_freq if gym else c.train_every, learning_starts=c.learning_starts)
