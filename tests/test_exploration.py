"""Tests for paper_repro.agent.exploration (random actions and Algorithm 2's no-repetition rule)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from paper_repro.agent.exploration import NoRepetition, RandomActionPolicy
from paper_repro.core.config import MazeConfig
from paper_repro.env.maze import MazeEnv

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3


def replay_draws(
    rng: np.random.Generator, policy: NoRepetition, cell: int, prev_cell: int
) -> tuple[int, int]:
    """Algorithm 2 by hand on a copy of ``rng``: (the action, how many draws it took)."""
    a, calls = int(rng.integers(0, 4)), 1
    if not policy.forbidden(cell, prev_cell, a) or all(
        policy.forbidden(cell, prev_cell, b) for b in range(4)
    ):
        return a, calls
    while policy.forbidden(cell, prev_cell, a):
        a, calls = int(rng.integers(0, 4)), calls + 1
    return a, calls


def seeded_layout(seed: int = 0):
    env = MazeEnv(config=MazeConfig(size=10, n_obstacles=9))
    env.reset(seed=seed)
    return env.layout


# A 1x3 corridor as a hand-made move table: cells 0 - 1 - 2, everything else is the wall.
#            up  down left right
CORRIDOR = np.array(
    [
        [0, 0, 0, 1],  # cell 0: only "right" leaves it
        [1, 1, 0, 2],  # cell 1
        [2, 2, 1, 2],  # cell 2: only "left" leaves it
    ]
)


def test_never_goes_back_on_a_real_layout() -> None:
    lay = seeded_layout(0)
    policy = NoRepetition(lay.next_cell, "back")
    rng, ref = np.random.default_rng(1), np.random.default_rng(1)
    draws = calls = 0
    for cell in lay.free_cells:
        cell = int(cell)
        if cell == lay.goal_cell:
            continue
        for a_in in range(4):
            prev = int(lay.next_cell[cell, a_in])  # the agent came from this neighbour
            if prev == cell or lay.obstacles.flat[prev]:
                continue
            for _ in range(30):
                a = policy.draw(rng, cell, prev)
                expected, n_calls = replay_draws(ref, policy, cell, prev)
                assert a == expected  # the compiled draw is the hand replay of the same stream
                draws += 1
                calls += n_calls
                assert 0 <= a < 4
                assert lay.next_cell[cell, a] != prev
    assert draws > 1000
    assert policy.dead_ends == 0
    # every rejected draw costs exactly one extra call of rng.integers
    assert policy.rejected == calls - draws
    assert policy.rejected > 0


def test_allowed_actions_are_uniform() -> None:
    lay = seeded_layout(0)
    policy = NoRepetition(lay.next_cell, "back")
    rng = np.random.default_rng(5)
    # the start corner, having come from the right neighbour: up/down/left allowed, right not
    counts = Counter(policy.draw(rng, 0, 1) for _ in range(6000))
    assert counts[RIGHT] == 0
    for a in (UP, DOWN, LEFT):  # a bump (up, left) is allowed by rule "back"
        assert 1800 < counts[a] < 2200
    # each draw is rejected with probability 1/4, so E[rejections per call] = (1/4) / (3/4) = 1/3: ~2000
    assert 1700 < policy.rejected < 2300


def test_rejected_counts_redraws() -> None:
    policy = NoRepetition(CORRIDOR, "back")
    # at cell 1 coming from cell 2: "right" (3) is forbidden; find a seed whose stream starts
    # right, right, then something else, and one that starts with an allowed action
    seed = next(s for s in range(1000) if list(np.random.default_rng(s).integers(0, 4, 3)) == [3, 3, 0])
    assert policy.draw(np.random.default_rng(seed), 1, 2) == UP
    assert (policy.rejected, policy.dead_ends) == (2, 0)
    seed = next(s for s in range(1000) if np.random.default_rng(s).integers(0, 4) == LEFT)
    assert policy.draw(np.random.default_rng(seed), 1, 2) == LEFT  # allowed at once: nothing rejected
    assert policy.rejected == 2


def test_back_or_stay_forbids_bumps() -> None:
    lay = seeded_layout(0)
    policy = NoRepetition(lay.next_cell, "back_or_stay")
    rng = np.random.default_rng(2)
    # start corner, came from the right: up and left bump, right goes back -> only "down" remains
    # (an obstacle below is still allowed: the rule is about states, not rewards)
    assert {policy.draw(rng, 0, 1) for _ in range(500)} == {DOWN}
    assert policy.dead_ends == 0
    # prev_cell = -1 (first step of an episode): only the two bumps are forbidden
    assert {policy.draw(rng, 0, -1) for _ in range(500)} == {DOWN, RIGHT}


def test_no_prev_cell_means_nothing_forbidden_for_back() -> None:
    policy = NoRepetition(CORRIDOR, "back")
    rng = np.random.default_rng(0)
    assert {policy.draw(rng, 1, -1) for _ in range(400)} == {0, 1, 2, 3}
    assert policy.rejected == 0


def test_dead_end_returns_first_draw_and_counts() -> None:
    policy = NoRepetition(CORRIDOR, "back_or_stay")
    # cell 0 came from cell 1: "right" goes back, the other three bump -> all forbidden
    assert all(policy.forbidden(0, 1, a) for a in range(4))
    rng, ref = np.random.default_rng(4), np.random.default_rng(4)
    assert policy.draw(rng, 0, 1) == ref.integers(0, 4)  # the first draw is kept, no loop
    assert (policy.dead_ends, policy.rejected) == (1, 0)
    for _ in range(100):
        policy.draw(rng, 2, 1)  # the other end of the corridor
    assert (policy.dead_ends, policy.rejected) == (101, 0)
    ref.integers(0, 4, size=100)
    assert rng.random() == ref.random()  # exactly one draw per call


def test_rule_back_allows_bump_in_corridor_end() -> None:
    policy = NoRepetition(CORRIDOR, "back")
    rng = np.random.default_rng(0)
    got = Counter(policy.draw(rng, 0, 1) for _ in range(900))
    assert set(got) == {UP, DOWN, LEFT}  # the bumps, never "right" back to cell 1
    assert policy.dead_ends == 0
    # after a bump prev_cell == cell, so "back" forbids bumping again: only "right" is left
    assert {policy.draw(rng, 0, 0) for _ in range(200)} == {RIGHT}


def test_unknown_rule_rejected() -> None:
    with pytest.raises(ValueError):
        NoRepetition(CORRIDOR, "stay")


def test_random_action_policy_is_one_uniform_draw() -> None:
    policy = RandomActionPolicy()
    got = [policy.draw(np.random.default_rng(9), 0, 1) for _ in range(3)]
    assert got == [int(np.random.default_rng(9).integers(4))] * 3  # numba draws numpy's stream
    rng = np.random.default_rng(1)
    counts = Counter(policy.draw(rng, 5, 4) for _ in range(4000))
    assert set(counts) == {0, 1, 2, 3}
    assert all(900 < v < 1100 for v in counts.values())
    assert policy.rejected == 0
