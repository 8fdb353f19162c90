"""Compile (or load from numba's cache) the compiled pieces a Gymnasium run shares with the maze
(``qnet``, ``replay``, ``schedules``) on tiny inputs of the types that loop passes, so that no
run's clock includes compilation. The maze's own kernels are warmed by ``trainer.warm_up``; this
module imports neither trainer, so ``gym_trainer`` and ``trainer`` do not import each other."""

from __future__ import annotations

import itertools
import time

import numpy as np

from paper_repro.agent import qnet, replay, schedules

__all__ = ["warm_shared"]

_WARM = False


def warm_shared() -> float:
    """Compile the shared pieces once per process; returns the seconds it took (0 when warm)."""
    global _WARM
    if _WARM:
        return 0.0
    _WARM = True
    t0 = time.perf_counter()
    sizes = qnet.layer_sizes((3,), 2, 2)
    net = np.full(int(sum(o * i + o for i, o in itertools.pairwise(sizes))), 0.1)
    target, batch = net.copy(), 2
    memory = replay.ReplayMemory(4, 2)
    obs = np.zeros(2)
    replay.store(memory.table, memory.actions, memory.state, obs, 1, 1.0, obs, False)
    rows, acts = np.empty((batch, 6)), np.empty(batch, dtype=np.int64)
    replay.sample(np.random.default_rng(0), memory.table, memory.actions, memory.state[1], rows, acts)
    qnet.greedy_action(net, sizes, obs, np.empty((2, int(sizes.max()))))
    scratch = qnet.update_workspace(sizes, batch)
    for optimizer in qnet.OPTIMIZERS.values():
        rule = qnet.UpdateRule(0.9, True, optimizer, 0.01)
        qnet.dqn_update(net, target, sizes, rows, acts, rule, qnet.new_optimizer_state(net.size), 1, scratch)
    for s in (schedules.EveryN(), schedules.Lazy(), schedules.Rate()):
        schedules.should_train(schedules.compiled(s), 1, 1.0)
    return time.perf_counter() - t0
