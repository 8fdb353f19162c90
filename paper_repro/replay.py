"""Replay memory D of Algorithm 1: a preallocated ring buffer of transitions."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["ReplayMemory", "ReplaySamples"]


class ReplaySamples(NamedTuple):
    """A mini-batch, as SB3's ``ReplayBufferSamples``."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray


class ReplayMemory:
    """Fixed-capacity FIFO memory (Table I: 5000). The oldest transition is overwritten first.

    Only ``terminated`` is stored as the done flag (A14): a truncated episode still bootstraps.
    """

    def __init__(self, capacity: int, obs_dim: int = 2) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        # One row per transition, [obs | next_obs | reward | terminated], so that a mini-batch of
        # the float fields is one gather (``gather``); the named fields are views of its columns.
        self._table = np.zeros((capacity, 2 * obs_dim + 2), dtype=np.float64)
        self.obs = self._table[:, :obs_dim]
        self.next_obs = self._table[:, obs_dim : 2 * obs_dim]
        self.rewards = self._table[:, 2 * obs_dim]
        self.terminated = self._table[:, 2 * obs_dim + 1]
        self.actions = np.zeros(capacity, dtype=np.int64)
        self._batch: dict[int, tuple[np.ndarray, ReplaySamples]] = {}  # gather's buffers, by batch size
        self.pos = 0  # where the next transition goes
        self.size = 0  # how many are stored
        self.stored = 0  # how many were ever added

    def __len__(self) -> int:
        return self.size

    def add(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, terminated: bool
    ) -> None:
        i = self.pos
        self.obs[i] = obs
        self.next_obs[i] = next_obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.terminated[i] = terminated
        self.pos = (i + 1) % self.capacity
        if self.size < self.capacity:
            self.size += 1
        self.stored += 1

    def sample_indices(self, rng: np.random.Generator, batch_size: int) -> np.ndarray:
        """Uniform with replacement over the stored transitions (Morvan's np.random.choice)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty memory")
        return rng.integers(0, self.size, size=batch_size)

    def sample(self, rng: np.random.Generator, batch_size: int) -> ReplaySamples:
        idx = self.sample_indices(rng, batch_size)
        return ReplaySamples(
            self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx], self.terminated[idx]
        )

    def gather(self, idx: np.ndarray) -> ReplaySamples:
        """The transitions at ``idx``, as ``sample`` returns them, but written into buffers that
        are reused by the next call with as many indices (copy a batch to keep it)."""
        n = len(idx)
        if n not in self._batch:
            rows, actions, d = (
                np.empty((n, self._table.shape[1])),
                np.empty(n, dtype=np.int64),
                self.obs.shape[1],
            )
            views = ReplaySamples(
                rows[:, :d], actions, rows[:, 2 * d], rows[:, d : 2 * d], rows[:, 2 * d + 1]
            )
            self._batch[n] = (rows, views)
        rows, views = self._batch[n]
        self._table.take(idx, axis=0, out=rows)
        self.actions.take(idx, out=views.actions)
        return views
