"""The maze kernel asks ``schedules`` and ``exploration`` through compiled rules: the fixed rate
on the maze, a toy schedule and a toy explorer defined here (one class each), and the compute
budget (``max_cost``) with hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import carray, cfunc

from paper_repro.agent import exploration, schedules
from paper_repro.agent.trainer import train
from paper_repro.core.config import ConfigError, config_hash, make_config

LEARNING_STARTS = 50


def _config(**overrides):
    kw = {"max_env_steps": 400, "stop_when_solved": False, "max_episodes": 10**6,
          "learning_starts": LEARNING_STARTS} | overrides  # fmt: skip
    return make_config("6x6", "traditional", **kw)


def test_a_maze_run_at_rate_a_quarter_makes_floor_of_a_quarter_k_updates() -> None:
    for steps in (400, 401, 403):
        r = train(_config(max_env_steps=steps, train_rate=0.25), 0)
        assert r.counters["env_steps"] == steps
        assert r.counters["updates"] == math.floor(0.25 * (steps - LEARNING_STARTS))


def test_train_rate_is_validated_and_left_out_of_the_key_when_unset() -> None:
    for bad in (0.0, 1.5, -0.1, "x"):
        with pytest.raises(ConfigError):
            _config(train_rate=bad)
    with pytest.raises(ConfigError):
        make_config("6x6", "lazy", train_rate=0.5)
    with pytest.raises(ConfigError):
        _config(train_rate=0.5, train_every=2)
    c = _config()
    assert "train_rate" not in c.to_dict() and "max_cost" not in c.to_dict() and "cost_weights" not in c.to_dict()
    assert config_hash(c, 0) != config_hash(c.replace(train_rate=0.5), 0)
    assert type(schedules.from_config(c.replace(train_rate=0.5))) is schedules.Rate


# -- a toy schedule: train on prime steps (after C3) --------------------------------------------


@cfunc(schedules.RULE_SIGNATURE)
def _prime_rule(p, step, signal):  # pragma: no cover - compiled
    learning_starts = carray(p, 1)[0]
    if step <= learning_starts or step < 2:
        return False
    d = 2
    while d * d <= step:
        if step % d == 0:
            return False
        d += 1
    return True


class PrimeSteps:
    """Train at every prime step after C3 (a schedule of one class)."""

    RULE = _prime_rule

    def __init__(self, learning_starts: int) -> None:
        self.learning_starts = learning_starts

    def params(self) -> np.ndarray:
        return np.array([float(self.learning_starts)])


def _primes_in(lo: int, hi: int) -> int:
    return sum(all(k % d for d in range(2, math.isqrt(k) + 1)) for k in range(max(lo, 2), hi + 1))


def test_the_maze_kernel_runs_a_toy_schedule() -> None:
    r = train(_config(), 0, schedule=PrimeSteps(LEARNING_STARTS))
    assert r.counters["updates"] == _primes_in(LEARNING_STARTS + 1, 400) == 63  # 78 primes <= 400, 15 <= 50
    assert PrimeSteps(0).RULE is _prime_rule
    assert schedules.should_train(schedules.compiled(PrimeSteps(0)), 7, 0.0)


# -- a toy explorer: every random action goes right ---------------------------------------------


@cfunc(exploration.FORBID_SIGNATURE)
def _not_right(next_cell, width, cell, prev_cell, a):  # pragma: no cover - compiled
    return a != 3


class AlwaysRight(exploration.RandomActionPolicy):
    """Forbid every random action but "right" (an explorer of one class)."""

    FORBID = _not_right


def test_the_maze_kernel_runs_a_toy_explorer() -> None:
    cfg = _config(epsilon=1.0)
    toy, uniform = train(cfg, 0, explorer=AlwaysRight()), train(cfg, 0)
    assert toy.counters["random_actions"] == uniform.counters["random_actions"] == 400
    # always right: the agent ends up pressed against the east wall (or stopped by an obstacle)
    assert toy.counters["repetitions_stay"] > 300 > uniform.counters["repetitions_stay"]
    assert toy.counters["resamples_rejected"] > toy.counters["random_actions"]  # 3 redraws a draw on average
    assert uniform.counters["resamples_rejected"] == 0
    assert toy.counters["dead_ends"] == 0


# -- the compute budget ------------------------------------------------------------------------


def test_max_cost_stops_the_run_at_the_end_of_the_step_that_reaches_it() -> None:
    # cost = k + 2 (k - 10) after k > 10 steps training every step: 23 steps cost 49, 24 cost 52
    r = train(_config(learning_starts=10, max_cost=50.0, cost_weights=(1.0, 2.0, 0.0, 0.0)), 0)
    c = r.counters
    assert (c["env_steps"], c["updates"], c["cost"], c["stopped_by"]) == (24, 14, 52.0, "cost")
    # greedy forwards + random actions = env steps: the run stops at exactly 37
    r = train(_config(max_cost=37.0, cost_weights=(0.0, 0.0, 1.0, 1.0)), 0)
    assert (r.counters["env_steps"], r.counters["cost"], r.counters["stopped_by"]) == (37, 37.0, "cost")
    # no budget: the run ends at max_env_steps, its cost still counted
    r = train(_config(cost_weights=(0.5, 0.0, 0.0, 0.0)), 0)
    assert (r.counters["env_steps"], r.counters["cost"], r.counters["stopped_by"]) == (400, 200.0, "env_steps")


def test_stopped_by_solved_and_episodes() -> None:
    r = train(make_config("6x6", "traditional", max_env_steps=20_000), 0)
    assert r.counters["solved"] and r.counters["stopped_by"] == "solved"
    r = train(_config(max_episodes=3), 0)
    assert r.counters["episodes"] == 3 and r.counters["stopped_by"] == "episodes"


@pytest.mark.parametrize(
    "overrides",
    [{"max_cost": -1.0}, {"max_cost": math.inf}, {"max_cost": 5.0},
     {"cost_weights": (1.0, -1.0, 0.0, 0.0)}, {"cost_weights": (1.0, math.nan, 0.0, 0.0)},
     {"cost_weights": (1.0, 0.0, 0.0)}],
)  # fmt: skip
def test_the_budget_is_validated(overrides: dict) -> None:
    with pytest.raises(ConfigError):
        _config(**overrides)
