"""When to train: the traditional every-N-steps schedule and Algorithm 1's lazy schedule.

A schedule is asked one question per stored transition, ``should_train(step, signal)``, where
``step`` counts stored transitions (Algorithm 1's ``step``) and ``signal`` is the current loss
signal. Nothing trains until more than C3 transitions are stored (``learning_starts``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EveryN", "Lazy", "Schedule"]


@dataclass
class EveryN:
    """Train every ``n`` steps once ``step > learning_starts`` (the traditional method is n = 1)."""

    n: int = 1
    learning_starts: int = 0

    def interval(self, signal: float) -> int:
        return self.n

    def should_train(self, step: int, signal: float = math.inf) -> bool:
        return step > self.learning_starts and step % self.interval(signal) == 0


@dataclass
class Lazy(EveryN):
    """Algorithm 1: N = C1 while ``signal > threshold``, else C2; train when step % N == 0.

    ``reverse=True`` swaps the two sides (A1's literal "C1 is bigger than C2" reading). A signal
    that does not exist yet (no update so far) is ``inf``: the high-loss side.
    """

    threshold: float = 0.0
    c1: int = 2
    c2: int = 6
    reverse: bool = False

    def interval(self, signal: float) -> int:
        high = signal > self.threshold
        if self.reverse:
            high = not high
        return self.c1 if high else self.c2


Schedule = EveryN
