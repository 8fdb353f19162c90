"""Replay memory D of Algorithm 1: a preallocated ring buffer of transitions.

The memory is two arrays and a two-slot counter, so the compiled loop can own it: ``table`` holds
one row per transition, [obs | next_obs | reward | terminated] (so a mini-batch of the float
fields is one gather), ``actions`` the actions, and ``state`` = [next slot, stored count]. The
oldest transition is overwritten first. Only ``terminated`` is stored as the done flag (A14): a
truncated episode still bootstraps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ROW", "ReplayMemory", "sample", "store"]

ROW = 6  # the maze's row: obs (2) | next_obs (2) | reward | terminated; a d-dim obs takes 2d + 2


class ReplayMemory:
    """Fixed-capacity FIFO memory (Table I: 5000): the arrays :func:`store` and :func:`sample`
    work on, and named views of the table's columns."""

    def __init__(self, capacity: int, obs_dim: int = 2) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        if obs_dim < 1:
            raise ValueError("obs_dim must be >= 1")
        d = obs_dim
        self.capacity = capacity
        self.table = np.zeros((capacity, 2 * d + 2))
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.state = np.zeros(2, dtype=np.int64)  # [pos, size]
        self.obs = self.table[:, 0:d]
        self.next_obs = self.table[:, d : 2 * d]
        self.rewards = self.table[:, 2 * d]
        self.terminated = self.table[:, 2 * d + 1]

    @property
    def pos(self) -> int:
        """Where the next transition goes."""
        return int(self.state[0])

    @property
    def size(self) -> int:
        """How many transitions are stored."""
        return int(self.state[1])

    def __len__(self) -> int:
        return self.size


@njit(cache=True)
def store(table, actions, state, obs, action, reward, next_obs, terminated):  # pragma: no cover
    """Write one transition into the next slot of the ring (``obs``: d = ``obs.shape[0]`` values)."""
    i = state[0]
    d = obs.shape[0]
    for j in range(d):
        table[i, j] = obs[j]
        table[i, d + j] = next_obs[j]
    table[i, 2 * d] = reward
    table[i, 2 * d + 1] = 1.0 if terminated else 0.0
    actions[i] = action
    state[0] = (i + 1) % table.shape[0]
    if state[1] < table.shape[0]:
        state[1] += 1


@njit(cache=True)
def sample(rng, table, actions, size, rows, batch_actions):  # pragma: no cover
    """Uniform with replacement over the ``size`` stored transitions (Morvan's np.random.choice):
    one ``rng.integers(0, size, size=B)`` call, the same stream numpy draws."""
    idx = rng.integers(0, size, size=rows.shape[0])
    for k in range(rows.shape[0]):
        j = idx[k]
        for c in range(table.shape[1]):  # element by element: a slice copy costs more here
            rows[k, c] = table[j, c]
        batch_actions[k] = actions[j]
