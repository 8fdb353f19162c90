"""Tests for paper_repro.agent.replay (the ring-buffer replay memory D)."""

from __future__ import annotations

import numpy as np
import pytest

from paper_repro.agent.replay import ROW, ReplayMemory, sample, store


def add(mem: ReplayMemory, obs, action, reward, next_obs, terminated) -> None:
    store(mem.table, mem.actions, mem.state, obs, action, reward, next_obs, terminated)


def draw(mem: ReplayMemory, rng: np.random.Generator, batch: int) -> tuple[np.ndarray, np.ndarray]:
    rows, actions = np.empty((batch, ROW)), np.empty(batch, dtype=np.int64)
    sample(rng, mem.table, mem.actions, mem.size, rows, actions)
    return rows, actions


def transition(i: int) -> tuple[np.ndarray, int, float, np.ndarray, bool]:
    """Transition number i: every field encodes i, so a row tells which transition it is."""
    obs, next_obs = np.array([i, -i], dtype=np.float64), np.array([i + 0.25, 10 * i])
    return obs, i % 4, float(i) - 0.5, next_obs, i % 2 == 0


def test_ring_wraps_around_and_overwrites_oldest() -> None:
    mem = ReplayMemory(3)
    assert (len(mem), mem.pos) == (0, 0)
    for i in range(5):
        add(mem, *transition(i))
        assert len(mem) == min(i + 1, 3)
        assert mem.pos == (i + 1) % 3
    assert (mem.size, mem.pos) == (3, 2)
    # slot 0 <- 3, slot 1 <- 4, slot 2 still holds 2; 0 and 1 are gone
    for slot, i in ((0, 3), (1, 4), (2, 2)):
        obs, a, r, nxt, term = transition(i)
        np.testing.assert_array_equal(mem.obs[slot], obs)
        assert mem.actions[slot] == a
        assert mem.rewards[slot] == r
        np.testing.assert_array_equal(mem.next_obs[slot], nxt)
        assert mem.terminated[slot] == float(term)
    assert set(mem.obs[:, 0].tolist()) == {2.0, 3.0, 4.0}


def test_terminated_stored_as_given() -> None:
    mem = ReplayMemory(4)
    for term in (True, False, False, True):
        add(mem, np.zeros(2), 0, 0.0, np.zeros(2), term)
    np.testing.assert_array_equal(mem.terminated, [1.0, 0.0, 0.0, 1.0])
    assert mem.terminated.dtype == np.float64


def test_sample_below_size_before_and_after_full() -> None:
    rng = np.random.default_rng(0)
    mem = ReplayMemory(10)
    for i in range(2):
        add(mem, *transition(i))
    rows, _ = draw(mem, rng, 2000)
    assert rows.shape == (2000, 6)
    assert set(rows[:, 0].tolist()) == {0.0, 1.0}  # only the two stored slots, both drawn
    for i in range(2, 25):
        add(mem, *transition(i))  # holds 20..24 in slots 0..4 and 15..19 in slots 5..9
    rows, _ = draw(mem, rng, 5000)
    assert set(rows[:, 0].tolist()) == set(map(float, range(15, 25)))


def test_sample_is_numpys_integers_stream() -> None:
    """One ``rng.integers(0, size, size=B)`` call, bit for bit what numpy draws, and the
    generator's state moves on as numpy's does."""
    mem = ReplayMemory(50)
    for i in range(30):
        add(mem, *transition(i))
    rng = np.random.default_rng(7)
    rows, actions = draw(mem, rng, 32)
    ref = np.random.default_rng(7)
    idx = ref.integers(0, 30, size=32)
    np.testing.assert_array_equal(rows, mem.table[idx])
    np.testing.assert_array_equal(actions, mem.actions[idx])
    assert rng.random() == ref.random()


def test_sampled_rows_match_stored_transitions() -> None:
    mem = ReplayMemory(7)
    for i in range(19):  # holds transitions 12..18
        add(mem, *transition(i))
    rows, actions = draw(mem, np.random.default_rng(3), 256)
    ids = rows[:, 0].astype(int)
    assert set(ids.tolist()) == set(range(12, 19))
    for k, i in enumerate(ids):
        obs, a, r, nxt, term = transition(int(i))
        np.testing.assert_array_equal(rows[k, 0:2], obs)
        np.testing.assert_array_equal(rows[k, 2:4], nxt)
        assert (actions[k], rows[k, 4], rows[k, 5]) == (a, r, float(term))


def test_empty_and_bad_capacity() -> None:
    with pytest.raises(ValueError):
        ReplayMemory(0)
