"""Tests for paper_repro.agent.schedules (every-N, Algorithm 1's lazy schedule, the fixed rate)."""

from __future__ import annotations

import math

import pytest

from paper_repro.agent.schedules import EveryN, Lazy, Rate


def trained_steps(schedule: EveryN | Rate, signals: dict[int, float] | None = None, last: int = 24) -> list[int]:
    signals = signals or {}
    return [s for s in range(1, last + 1) if schedule.should_train(s, signals.get(s, math.inf))]


def test_every_step_after_learning_starts() -> None:
    assert trained_steps(EveryN(n=1, learning_starts=3), last=10) == [4, 5, 6, 7, 8, 9, 10]


def test_every_third_step() -> None:
    assert trained_steps(EveryN(n=3, learning_starts=0), last=12) == [3, 6, 9, 12]
    assert trained_steps(EveryN(n=3, learning_starts=6), last=15) == [9, 12, 15]  # step > C3
    assert trained_steps(EveryN(n=3, learning_starts=5), last=15) == [6, 9, 12, 15]


def test_every_n_ignores_signal() -> None:
    s = EveryN(n=2, learning_starts=0)
    assert [s.should_train(4, x) for x in (math.inf, 0.0, -1.0, 1e9)] == [True] * 4
    assert s.interval(0.0) == 2


# step -> signal: inf (no update yet) is high; 1.0 == threshold is low
SCRIPT = {
    1: math.inf,
    2: math.inf,
    3: 5.0,
    4: 5.0,
    5: 1.0,
    6: 1.0,
    7: 1.0,
    8: 1.0,
    9: 0.5,
    10: 0.5,
    11: 0.5,
    12: 0.5,
    13: 2.0,
    14: 2.0,
    15: 0.9,
    16: 0.9,
    17: 0.9,
    18: 0.9,
    19: 1.5,
    20: 1.5,
    21: 1.5,
    22: 1.5,
    23: 1.0,
    24: 1.0,
}


def test_lazy_scripted_signal() -> None:
    lazy = Lazy(threshold=1.0, c1=2, c2=6, learning_starts=0)
    # high (> 1): step % 2 == 0 -> 2 (inf), 4 (5.0), 14 (2.0), 20, 22 (1.5)
    # low (<= 1): step % 6 == 0 -> 6, 12, 18, 24; 8 and 10 are even but low, so no training
    assert trained_steps(lazy, SCRIPT) == [2, 4, 6, 12, 14, 18, 20, 22, 24]
    assert lazy.interval(math.inf) == 2
    assert lazy.interval(1.0) == 6  # equal to the threshold: low side
    assert lazy.interval(1.0 + 1e-12) == 2


def test_lazy_reverse_swaps_sides() -> None:
    lazy = Lazy(threshold=1.0, c1=2, c2=6, learning_starts=0, reverse=True)
    # high (incl. inf): step % 6 == 0 -> none of 2, 4 (not multiples of 6), 14, 20, 22; 24 is low
    # low: step % 2 == 0 -> 6, 8, 10, 12, 16, 18, 24
    assert trained_steps(lazy, SCRIPT) == [6, 8, 10, 12, 16, 18, 24]
    assert lazy.interval(math.inf) == 6
    assert lazy.interval(1.0) == 2


def test_lazy_respects_learning_starts() -> None:
    lazy = Lazy(threshold=1.0, c1=2, c2=6, learning_starts=6)
    assert trained_steps(lazy, SCRIPT) == [12, 14, 18, 20, 22, 24]


def test_lazy_zero_threshold() -> None:
    lazy = Lazy(threshold=0.0, c1=3, c2=5, learning_starts=0)
    assert lazy.interval(0.0) == 5
    assert lazy.interval(1e-300) == 3
    assert trained_steps(lazy, {s: 0.0 for s in range(1, 21)}, last=20) == [5, 10, 15, 20]


def test_rate_spreads_a_fractional_ratio_evenly() -> None:
    # floor(0.75 k) grows at k = 2, 3, 4, 6, 7, 8, 10, ...: three updates in every four steps
    assert trained_steps(Rate(rate=0.75, learning_starts=0), last=12) == [2, 3, 4, 6, 7, 8, 10, 11, 12]
    # k counts from C3: with learning_starts = 5 the same pattern starts at step 6
    assert trained_steps(Rate(rate=0.75, learning_starts=5), last=13) == [7, 8, 9, 11, 12, 13]
    assert trained_steps(Rate(rate=0.5, learning_starts=0), last=8) == [2, 4, 6, 8]  # = EveryN(2)
    assert trained_steps(Rate(rate=1.0, learning_starts=3), last=6) == [4, 5, 6]  # = EveryN(1)
    # exactly floor(rate k) updates by the k-th step, whatever the signal
    r = Rate(rate=0.78, learning_starts=0)
    assert sum(r.should_train(k, 0.0) for k in range(1, 100_001)) == 78_000
    assert sum(r.should_train(k) for k in range(1, 10)) == 7  # floor(7.02)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5])
def test_rate_rejects_ratios_outside_0_1(bad: float) -> None:
    with pytest.raises(ValueError, match="rate must be in"):
        Rate(rate=bad)
