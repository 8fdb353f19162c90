"""Measuring the unit costs of the modelled time (:mod:`paper_repro.stats.cost_model`) on this machine.

Each piece of the compiled trainer's loop (a gradient update, a greedy action, a random action
uniform and under Algorithm 2, an env step, an episode boundary, the episode-end check of each
maze) is repeated alone in a compiled loop and timed (:func:`unit_costs`); :func:`calibrate` does
so for every maze at ``n`` repetitions, adds Stable-Baselines3's own µs per env step and per update
where SB3 is installed, and writes ``expectations/unit_costs.json`` with provenance
(``python -m paper_repro calibrate-costs``). The bench (``python -m paper_repro.bench``) prints the
same measurement at its own size beside its rates.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numba import njit

from paper_repro.agent import exploration, qnet, replay, schedules, trainer
from paper_repro.agent.numerics import borrowed
from paper_repro.core.config import MAZE_PRESETS, make_config
from paper_repro.env.maze import MazeEnv
from paper_repro.stats.cost_model import UNIT_COSTS
from paper_repro.store.cache import write_atomic
from paper_repro.store.provenance import provenance

__all__ = ["calibrate", "episode_cost", "gym_unit_costs", "sb3_unit_costs", "unit_costs"]

_RULE = qnet.UpdateRule(0.9, True, qnet.RMSPROP, 0.01)


@njit(cache=True)
def _loop_updates(n, net, target, sizes, table, actions, size, rows, batch_actions, opt, scratch, rng):
    """n mini-batch updates (sample + step + the target-copy test), as run_episode does them (on
    borrowed arrays, as trainer.run_episodes runs it: numerics.borrowed)."""
    net, target, sizes, table, actions, rows, batch_actions, opt, scratch = borrowed(
        (net, target, sizes, table, actions, rows, batch_actions, opt, scratch)
    )
    for k in range(n):
        replay.sample(rng, table, actions, size, rows, batch_actions)
        qnet.dqn_update(net, target, sizes, rows, batch_actions, _RULE, opt, k + 1, scratch)
        if (k + 1) % 200 == 0:
            target[:] = net


@njit(cache=True)
def _loop_greedy(n, net, sizes, obs_table, work):
    """n greedy actions (one forward pass + argmax) over the cells in turn."""
    net, sizes, obs_table, work = borrowed((net, sizes, obs_table, work))
    total = 0
    for k in range(n):
        c = k % obs_table.shape[0]
        total += qnet.greedy_action(net, sizes, obs_table[c], work)
    return total


@njit(cache=True)
def _loop_random(n, rng, explorer):
    """n random actions (uniform draws, or Algorithm 2's with its redraws)."""
    total, cell, prev = 0, 0, -1
    explorer = borrowed(explorer)
    next_cell = explorer.next_cell
    for _ in range(n):
        a = exploration.draw_random_action(rng, explorer, cell, prev)
        prev, cell = cell, next_cell[cell, a]
        total += a
    return total


@njit(cache=True)
def _loop_env(n, rng, maze, table, actions, memory, schedule):
    """n env steps as run_episode does them apart from choosing the action: the ε coin, the move,
    storing the transition and asking the schedule."""
    cell, total = 0, 0
    maze, table, actions, memory, schedule = borrowed((maze, table, actions, memory, schedule))
    next_cell, outcome, reward_of, terminal_of, obs_table = maze
    for k in range(n):
        coin = rng.random() < 0.1
        a = (k * 7 + coin) % 4
        new_cell, reward, terminated = trainer.maze_step(next_cell, outcome, reward_of, terminal_of, cell, a)
        replay.store(table, actions, memory, obs_table[cell], a, reward, obs_table[new_cell], terminated)
        total += schedules.should_train(schedule, k + 1, np.inf)
        cell = 0 if terminated else new_cell
    return total


def _maze_arrays(maze: str, seed: int = 0) -> dict[str, Any]:
    cfg = make_config(maze)
    env = MazeEnv(config=cfg.maze)
    env.reset(seed=int(trainer.seed_streams(seed)["layout"].generate_state(1)[0]))
    lay, m = env.layout, cfg.maze
    return {
        "layout": lay,
        "obs": env.obs_table.astype(np.float64),
        "next_cell": np.ascontiguousarray(lay.next_cell),
        "outcome": np.ascontiguousarray(lay.outcome),
        "reward_of": np.array([m.reward_step, m.reward_wall, m.reward_obstacle, m.reward_goal]),
        "terminal_of": np.array([False, m.wall_terminal, m.obstacle_terminal, True]),
    }


def _timed(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def _loop_seconds(loop, n, *args) -> float:
    """Seconds of a compiled loop's n repetitions: ``loop(n, *args)`` minus ``loop(0, *args)`` (the
    call itself: dispatch and unboxing the arguments, tens of µs, which would swamp a small n)."""
    call = min(_timed(loop, 0, *args) for _ in range(3))
    return max(_timed(loop, n, *args) - call, 0.0)


def unit_costs(n: int = 20_000, mazes: Sequence[str] = ("10x10",), seed: int = 0) -> dict[str, float]:
    """µs per unit, each piece of the compiled loop repeated alone ``n`` times (the episode-end
    check n / 20 times per maze); every loop runs once untimed first (compilation, caches)."""
    trainer.warm_up()
    arrays = _maze_arrays("10x10", seed)
    hidden = (10, 10)
    sizes = qnet.layer_sizes(hidden)
    net = qnet.init_params(hidden, "morvan", torch.Generator().manual_seed(seed))
    target, opt = net.copy(), qnet.new_optimizer_state(net.size)
    memory = replay.ReplayMemory(5000)
    rng = np.random.default_rng(seed)
    arr = arrays
    env_args = (arr["next_cell"], arr["outcome"], arr["reward_of"], arr["terminal_of"], arr["obs"])
    schedule = schedules.compiled(schedules.EveryN(1, 200))
    _loop_env(6000, rng, env_args, memory.table, memory.actions, memory.state, schedule)  # fills D
    upd = (net, target, sizes, memory.table, memory.actions, memory.size, np.empty((32, replay.ROW)),
           np.empty(32, dtype=np.int64), opt, qnet.update_workspace(sizes, 32), rng)  # fmt: skip
    work1 = np.empty((2, int(sizes.max())))
    pieces = {
        "update": (_loop_updates, upd),
        "greedy_action": (_loop_greedy, (net, sizes, arr["obs"], work1)),
        "random_action": (_loop_random, (rng, exploration.RandomActionPolicy().compiled())),
        "random_action_norep": (_loop_random, (rng, exploration.NoRepetition(arr["next_cell"]).compiled())),
        "env_step": (_loop_env, (rng, env_args, memory.table, memory.actions, memory.state, schedule)),
    }
    out: dict[str, float] = {}
    for name, (fn, args) in pieces.items():
        fn(10, *args)
        out[f"us_per_{name}"] = 1e6 * _loop_seconds(fn, n, *args) / n
    for maze in mazes:
        a = _maze_arrays(maze, seed)
        env = MazeEnv(config=make_config(maze).maze)
        env.reset(seed=int(trainer.seed_streams(seed)["layout"].generate_state(1)[0]))
        cfg = make_config(maze)
        maze_tables = trainer._maze(cfg, env)
        learner = trainer._learner(
            cfg, trainer.seed_streams(seed)["init"], len(a["obs"]), len(maze_tables.free)
        )
        learner = learner._replace(eval_net=net, target_net=target)
        args = (maze_tables, learner, np.zeros(len(a["obs"]), dtype=np.int64))
        trainer.evaluate(*args)
        reps = max(n // 20, 10)
        t0 = time.perf_counter()
        for _ in range(reps):
            trainer.evaluate(*args)
        out[f"us_per_episode_end_check_{maze}"] = 1e6 * (time.perf_counter() - t0) / reps
    out["us_per_episode"] = max(
        0.0, episode_cost(seed=seed) - out["us_per_env_step"] - out["us_per_random_action"]
    )
    return out


def episode_cost(n: int = 200_000, seed: int = 0) -> float:
    """µs of one episode boundary (start cell, records, clock reads; the check excluded): a real
    training run whose episodes last one random step and which never trains, per episode, minus the
    step's own unit costs (measured alone, :func:`unit_costs`)."""
    cfg = make_config(
        "10x10", "traditional", epsilon=1.0, learning_starts=10**9, max_env_steps=n, stop_when_solved=False,
        max_episodes=10**9, **{"maze.max_steps_factor": 1e-3},
    )  # fmt: skip
    trainer.train(cfg, seed)  # warm
    c = trainer.train(cfg, seed).counters
    return 1e6 * c["wall_time_s"] / c["episodes"]


def sb3_unit_costs(steps: int = 4000, seed: int = 0) -> dict[str, float]:
    """µs per env step (acting included) and per update of SB3's DQN on the 10×10 maze: a run that
    never trains (``learning_starts`` past the budget) gives the step, one that trains every step
    the step plus an update; medians of three interleaved pairs, after an untimed warm-up."""
    from paper_repro.integrations.sb3 import maze_dqn

    maze_dqn(seed).learn(total_timesteps=300)  # warm-up, untimed
    no_train, train = [], []
    for _ in range(3):
        model = maze_dqn(seed, learning_starts=steps + 1)
        no_train.append(_timed(model.learn, steps) / steps)
        model = maze_dqn(seed, learning_starts=0)
        train.append(_timed(model.learn, steps) / steps)
    step = statistics.median(no_train)
    return {"us_per_env_step": 1e6 * step, "us_per_update": 1e6 * (statistics.median(train) - step)}


def calibrate(out: Path = UNIT_COSTS, n: int = 20_000, seed: int = 0) -> dict[str, Any]:
    """Unit costs on this machine, each piece alone, for every maze; written atomically as JSON."""
    torch.set_num_threads(1)
    costs = unit_costs(n, tuple(MAZE_PRESETS), seed)
    doc = {
        "what": "µs per unit of the compiled trainer, each piece repeated alone in a compiled loop "
        "(paper_repro.cost_calibration.unit_costs); modelled time = Σ count × unit cost",
        "units": {
            "us_per_update": "one mini-batch sample + gradient step (batch 32, 2-10-10-4, RMSprop)",
            "us_per_greedy_action": "one forward pass of one observation + argmax",
            "us_per_random_action": "one uniform random action",
            "us_per_random_action_norep": "one random action under Algorithm 2 (rule back), redraws included",
            "us_per_env_step": "ε coin + move + store the transition + ask the schedule",
            "us_per_episode_end_check_<maze>": "trainer.evaluate: Q of every cell, greedy rollout, Fig 4/9 signals",
            "us_per_episode": "one episode boundary in the training clock (start cell, records, clock reads), "
            "from a run of one-step episodes minus that step's costs",
        },
        "repetitions": n,
        "notes": "Updates start from a fresh network on a memory of 6000 transitions. Repeated far "
        "longer (200,000 updates on that one memory) an update slows to ~13-15 µs: parameters whose "
        "gradient stays 0 (dead ReLU units) let RMSprop's square average decay into subnormal "
        "floats. The numpy trainer computes the same numbers, so it pays the same.",
        "costs": {k: round(v, 4) for k, v in costs.items()},
        "provenance": provenance(),
    }
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        pass
    else:  # SB3's own step and update costs, for the cost-ratio figure
        doc["sb3"] = {k: round(v, 2) for k, v in sb3_unit_costs(seed=seed).items()}
    write_atomic(out, json.dumps(doc, indent=2) + "\n")
    return doc


# -- the classic-control study's unit costs, measured per invocation (A43) -------------------------


def gym_unit_costs(config: Any, repeats: int = 3, n: int = 40) -> dict[str, float]:
    """Seconds of one gradient step (sample + update), one env step (+ store, the ε coin and the
    schedule's question) and one greedy forward pass at ``config``'s sizes, each the best of
    ``repeats`` timings of ``n`` calls, on this machine now, with one BLAS thread and subnormals
    flushed as the runs have them (A43: the classic-control study's unit costs, measured per
    invocation; the maze's are the committed ``cost_model.UNIT_COSTS``)."""
    from paper_repro.agent.gym_trainer import make_env

    trainer.warm_up()
    env = make_env(config.env.id)
    d, k = int(env.observation_space.shape[0]), int(env.action_space.n)
    sizes = qnet.layer_sizes(config.hidden, d, k)
    net = qnet.init_params(config.hidden, config.init, torch.Generator().manual_seed(0), d, k)
    target, opt = net.copy(), qnet.new_optimizer_state(net.size)
    scratch, buf = qnet.update_workspace(sizes, config.batch_size), np.empty((2, int(sizes.max())))
    memory = replay.ReplayMemory(max(config.batch_size, 2 * n), d)
    rows, acts = np.empty((config.batch_size, 2 * d + 2)), np.empty(config.batch_size, dtype=np.int64)
    rng = np.random.default_rng(0)
    obs = np.asarray(env.reset(seed=0)[0], dtype=np.float64)

    lazy = schedules.Lazy(learning_starts=10**9)  # asked, never trains

    def env_steps() -> None:  # the loop's per-step work besides the update and the greedy forward
        nonlocal obs
        for i in range(n):
            config.env.epsilon(i, config.max_env_steps) > rng.random()  # noqa: B015 - timed, not used
            schedules.should_train(schedules.compiled(lazy), i, 1.0)
            nxt, r, term, trunc, _ = env.step(int(rng.integers(0, k)))
            nxt = np.asarray(nxt, dtype=np.float64)
            replay.store(memory.table, memory.actions, memory.state, obs, 0, float(r), nxt, term)
            obs = nxt if not (term or trunc) else np.asarray(env.reset()[0], dtype=np.float64)

    rule = qnet.UpdateRule(0.99, True, qnet.OPTIMIZERS[config.optimizer], 1e-4)

    def updates() -> None:
        for i in range(n):
            replay.sample(rng, memory.table, memory.actions, memory.state[1], rows, acts)
            qnet.dqn_update(net, target, sizes, rows, acts, rule, opt, i + 1, scratch)

    def forwards() -> None:
        for _ in range(n):
            qnet.greedy_action(net, sizes, obs, buf)

    out = {}
    env_steps()  # fills the memory before any update samples it
    with qnet.one_blas_thread(), qnet.flush_subnormals():  # as trainer.train runs a gym env
        for name, fn in (("env_step", env_steps), ("update", updates), ("forward", forwards)):
            best = math.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                best = min(best, time.perf_counter() - t0)
            out[name] = best / n
    env.close()
    return out
