"""``train(config, seed) -> RunResult``: DQN on the maze with the paper's two ideas (Algorithm 3).

``train`` prepares everything in plain Python (validate, build the maze, draw the seeds, allocate
arrays), then runs Algorithm 3 one episode at a time: the compiled :func:`run_episode` *is* the
algorithm's inner loop (ε-greedy act, env step, store, train when the schedule says so, copy the
target net), and the compiled :func:`evaluate` is the episode-end solved check (A12) with the
Fig 4/9 diagnostics. Both are numba ``@njit(cache=True)`` kernels over arrays and scalars, serial
per run: a skipped update really is skipped (lazy learning's saving).

The two ideas are pieces the loop asks a question of: the *schedule* (``schedules.should_train``
with the ``EveryN`` / ``Lazy`` kind code and parameters) says whether this step trains, and the
*explorer* (``exploration.draw_random_action`` with the uniform / ``NoRepetition`` rule code)
draws the random action. ``schedules`` says how to add a third schedule.

Every random draw comes from generators derived from the one ``seed`` with
``numpy.random.SeedSequence``: the layout and the exploring starts (the env's ``np_random``), the
ε coin and random actions, the mini-batch indices, and the network initialisation (a
``torch.Generator``). numba's ``np.random.Generator`` methods draw the same streams as NumPy's,
bit for bit (``tests/test_trainer.py``), so the compiled run is the numpy oracle's run
(``tests/oracle_numpy_trainer.py``). The layout stream is the same for every method, so runs with
one seed are paired on one maze.

Clocks: compilation happens once per process in an untimed warm-up (:func:`warm_up`); a run's
``wall_time_s`` (and ``solved_time_s``, ``budget_time_s``, the per-episode ``wall_time_s``) is the
TRAINING clock, the episode loop without the episode-end evaluation, whose seconds are kept apart
in ``eval_time_s`` (and ``solved_eval_time_s``, ``budget_eval_time_s``, per-episode
``eval_time_s``): the evaluation-included reading is the sum of the two.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np
import torch
from numba import njit

from paper_repro import exploration, qnet, replay, schedules
from paper_repro.config import TrainConfig
from paper_repro.maze import GOAL, MOVE, OBSTACLE, Layout, MazeEnv
from paper_repro.result import EPISODE_FIELDS, RunResult

__all__ = ["Hyper", "evaluate", "greedy_path_length", "run_episode", "seed_streams", "train", "warm_up"]

# slots of the run's integer counters (one int64 array the kernels update)
STEP, UPDATES, GREEDY, RANDOM, REP_BACK, REP_STAY, SIGNAL_FORWARDS = range(7)
# slots of one episode's outputs
EP_STEPS, EP_RETURN, EP_LOSS_SUM, EP_UPDATES = range(4)
NO_SIGNAL, TD_LOSS, NET_DIFF = 0, 1, 2


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """The independent streams of one run, all derived from ``seed``."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    names = ("layout", "explore", "replay", "init")
    return dict(zip(names, np.random.SeedSequence(int(seed)).spawn(len(names)), strict=True))


class Hyper(NamedTuple):
    """The scalars of Algorithm 3 the episode kernel reads (from :class:`TrainConfig`), in the
    order of :func:`run_episode`'s first parameters (passed as ``*hyper``: plain scalars cost the
    dispatcher far less than a tuple)."""

    epsilon: float
    gamma: float
    learning_rate: float
    batch_size: int
    target_update: int
    max_env_steps: int
    max_episode_steps: int
    learning_starts: int
    random_before_learning: bool
    terminal_mask: bool
    optimizer: int  # qnet.SGD / RMSPROP / ADAM
    signal_kind: int  # NO_SIGNAL (not lazy), TD_LOSS or NET_DIFF (A2)
    schedule: int  # schedules.EVERY_N / LAZY
    explore_rule: int  # exploration.UNIFORM / BACK / BACK_OR_STAY


# --------------------------------------------------------------------- the compiled Algorithm 3


@njit(cache=True)
def maze_step(next_cell, outcome, reward_of, terminal_of, cell, action):  # pragma: no cover
    """``MazeEnv.step`` on the layout's tables: (next cell, reward, terminated)."""
    code = outcome[cell, action]
    if code == MOVE or code == GOAL or (code == OBSTACLE and terminal_of[OBSTACLE]):
        cell = next_cell[cell, action]
    return cell, reward_of[code], terminal_of[code]


@njit(cache=True)
def run_episode(
    epsilon, gamma, learning_rate, batch_size, target_update, max_env_steps, max_episode_steps,
    learning_starts, random_before_learning, terminal_mask, optimizer, signal_kind, schedule,
    explore_rule,  # the Hyper scalars
    cell, counts, episode, signal,  # run state
    obs_table, next_cell, outcome, reward_of, terminal_of,  # the maze
    eval_net, target_net, sizes, opt, scratch, act_buf,  # the learner
    table, actions, memory,  # replay memory D
    schedule_params, explore_counts, obs_free, diff_buf,
    rng, replay_rng,
):  # fmt: skip  # pragma: no cover - compiled
    """One episode of Algorithm 3 from ``cell``; returns the loss signal after it.

    ``counts`` (run totals, slots STEP...) and ``episode`` (this episode's steps, return, loss sum,
    updates) are updated in place; ``signal`` is the lazy schedule's loss signal (inf until the
    first update)."""
    prev_cell = -1
    elapsed = 0
    rows = np.empty((batch_size, replay.ROW))  # the mini-batch, as replay.sample writes it
    batch_actions = np.empty(batch_size, dtype=np.int64)
    while True:
        step = counts[STEP]
        obs = obs_table[cell]
        # -- act: ε-greedy; a random action may be redrawn by the explorer (Alg. 2) ----------
        explore = rng.random() < epsilon or (random_before_learning and step < learning_starts)
        if explore:
            action = exploration.draw_random_action(
                rng, next_cell, explore_rule, cell, prev_cell, explore_counts
            )
            counts[RANDOM] += 1
        else:
            q = qnet.forward(eval_net, sizes, obs_table[cell : cell + 1], act_buf)
            action = qnet.column_argmax(q, 0)
            counts[GREEDY] += 1
        new_cell, reward, terminated = maze_step(next_cell, outcome, reward_of, terminal_of, cell, action)
        elapsed += 1
        truncated = (not terminated) and elapsed >= max_episode_steps
        if explore:
            counts[REP_BACK] += new_cell == prev_cell  # A13 definition 1: straight back
            counts[REP_STAY] += new_cell == cell  # A13 definition 2: bumped, stayed put
        # -- store the transition; the done flag is `terminated` only (A14) ------------------
        replay.store(table, actions, memory, obs, action, reward, obs_table[new_cell], terminated)
        step += 1
        counts[STEP] = step
        episode[EP_RETURN] += reward
        episode[EP_STEPS] += 1
        # -- learn when the schedule says so (Alg. 1) ------------------------------------------
        if schedules.should_train(schedule, schedule_params, step, signal):
            replay.sample(replay_rng, table, actions, memory[1], rows, batch_actions)
            counts[UPDATES] += 1
            loss = qnet.dqn_update(
                eval_net, target_net, sizes, rows, batch_actions, gamma, terminal_mask,
                optimizer, learning_rate, opt, counts[UPDATES], scratch,
            )  # fmt: skip
            episode[EP_UPDATES] += 1
            episode[EP_LOSS_SUM] += loss
            if counts[UPDATES] % target_update == 0:
                target_net[:] = eval_net
            if signal_kind == TD_LOSS:
                signal = loss
            elif signal_kind == NET_DIFF:
                signal = _net_diff(eval_net, target_net, sizes, obs_free, diff_buf)
                counts[SIGNAL_FORWARDS] += 2
        prev_cell, cell = cell, new_cell
        if terminated or truncated or step >= max_env_steps:
            return signal


@njit(cache=True)
def _pairwise_block(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise-summation leaf: n <= 128 elements, eight running sums."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = a[lo : lo + 8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a):  # pragma: no cover - compiled
    """np.sum(a) of a 1-D array, bit for bit: numpy's pairwise summation (split in halves rounded
    down to a multiple of 8 until <= 128 elements), as a post-order walk with explicit stacks
    (numba cannot cache a recursive function)."""
    nodes = np.empty((64, 3), dtype=np.int64)  # (lo, n, children pushed?)
    values = np.empty(64)
    nodes[0, 0], nodes[0, 1], nodes[0, 2] = 0, a.size, 0
    top, n_values = 0, 0
    while top >= 0:
        lo, n, expanded = nodes[top, 0], nodes[top, 1], nodes[top, 2]
        top -= 1
        if n <= 128:
            values[n_values] = _pairwise_block(a, lo, n)
            n_values += 1
        elif expanded:
            n_values -= 1
            values[n_values - 1] = values[n_values - 1] + values[n_values]  # left + right
        else:
            n2 = n // 2
            n2 -= n2 % 8
            for row in ((lo, n, 1), (lo + n2, n - n2, 0), (lo, n2, 0)):  # the left half on top
                top += 1
                nodes[top, 0], nodes[top, 1], nodes[top, 2] = row
    return values[0]


@njit(cache=True)
def _net_diff(eval_net, target_net, sizes, obs_free, buf):  # pragma: no cover - compiled
    """Mean |Q_eval - Q_target| over all free cells and actions (the ``net_diff`` signal, A2)."""
    q = qnet.forward(eval_net, sizes, obs_free, buf[0])
    q_target = qnet.forward(target_net, sizes, obs_free, buf[1])
    diff = np.abs(q - q_target).T.copy().ravel()  # cell-major, as numpy sums it
    return _pairwise_sum(diff) / diff.size


@njit(cache=True)
def _greedy_path(next_cell, obstacles, start, goal, greedy):  # pragma: no cover - compiled
    cell = start
    n_cells = next_cell.shape[0]
    seen = np.zeros(n_cells, dtype=np.bool_)
    seen[cell] = True
    for steps in range(1, n_cells + 1):
        nxt = next_cell[cell, greedy[cell]]
        if nxt == goal:
            return steps
        if nxt == cell or obstacles[nxt] or seen[nxt]:
            return -1
        seen[nxt] = True
        cell = nxt
    return -1


def greedy_path_length(layout: Layout, q_all: np.ndarray) -> int:
    """Steps the greedy policy takes from the start to the goal, or -1 if it never arrives
    (hits an obstacle, bumps a wall, or loops). ``q_all`` holds Q for every cell."""
    greedy = np.asarray(q_all).argmax(axis=1)
    return int(
        _greedy_path(layout.next_cell, layout.obstacles.ravel(), layout.start_cell, layout.goal_cell, greedy)
    )


@njit(cache=True)
def evaluate(
    eval_net, target_net, sizes, obs_all, obs_free, free, next_cell, obstacles, start, goal, buf, greedy
):  # pragma: no cover - compiled
    """The episode-end solved check (A12) and the Fig 4/9 signals: (greedy path length from the
    start, Q-sum over free cells, mean |Q_eval - Q_target| over free cells); the greedy action of
    every cell is written into ``greedy``."""
    q_all = qnet.forward(eval_net, sizes, obs_all, buf[0])  # (4, cells)
    for c in range(q_all.shape[1]):
        greedy[c] = qnet.column_argmax(q_all, c)
    path = _greedy_path(next_cell, obstacles, start, goal, greedy)
    q_target = qnet.forward(target_net, sizes, obs_free, buf[1])  # (4, free cells)
    n_actions, n_free = q_target.shape
    q_free = np.empty(n_free * n_actions)  # Q of the free cells, cell-major as numpy sums them
    diff = np.empty(n_free * n_actions)
    for k in range(n_free):
        for a in range(n_actions):
            q_free[k * n_actions + a] = q_all[a, free[k]]
            diff[k * n_actions + a] = abs(q_all[a, free[k]] - q_target[a, k])
    return path, _pairwise_sum(q_free), _pairwise_sum(diff) / diff.size


# ----------------------------------------------------------------------------- the Python side

_WARM = False


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel once per process, on a tiny run, so that
    no run's clock ever includes compilation; returns the seconds it took (0 when already warm)."""
    global _WARM
    if _WARM:
        return 0.0
    _WARM = True
    from paper_repro.config import make_config

    t0 = time.perf_counter()
    tiny = make_config("3x3:0", "combined", max_env_steps=60, learning_starts=10, batch_size=4)
    for cfg in (tiny, tiny.replace(**{"lazy.signal": "net_diff", "optimizer": "adam"})):
        train(cfg, 0)
    return time.perf_counter() - t0


def _schedule(c: TrainConfig) -> schedules.EveryN:
    if c.uses_lazy:
        lz = c.lazy
        return schedules.Lazy(
            n=1,
            learning_starts=c.learning_starts,
            threshold=lz.threshold,
            c1=lz.c1,
            c2=lz.c2,
            reverse=lz.reverse,
        )
    return schedules.EveryN(n=c.train_every, learning_starts=c.learning_starts)


def _hyper(c: TrainConfig, schedule: schedules.EveryN, explore_rule: int) -> Hyper:
    signal = NO_SIGNAL if not c.uses_lazy else (TD_LOSS if c.lazy.signal == "td_loss" else NET_DIFF)
    return Hyper(
        epsilon=float(c.epsilon),
        gamma=float(c.gamma),
        learning_rate=float(c.learning_rate),
        batch_size=c.batch_size,
        target_update=c.target_update,
        max_env_steps=c.max_env_steps,
        max_episode_steps=c.maze.max_episode_steps,
        learning_starts=c.learning_starts,
        random_before_learning=c.random_before_learning,
        terminal_mask=c.terminal_mask,
        optimizer=qnet.OPTIMIZERS[c.optimizer],
        signal_kind=signal,
        schedule=schedule.KIND,
        explore_rule=explore_rule,
    )


def train(config: TrainConfig, seed: int) -> RunResult:
    """Train one DQN run; stop when solved (``config.stop_when_solved``) or at the budget."""
    compile_s = warm_up()
    streams = seed_streams(seed)
    c = config
    t_start = time.perf_counter()

    # -- environment (one layout per seed) ------------------------------------------------
    env = MazeEnv(config=c.maze)
    env.reset(seed=int(streams["layout"].generate_state(1)[0]))
    layout = env.layout
    obs_all = env.obs_table.astype(np.float64)
    free = layout.free_cells
    m = c.maze
    reward_of = np.array([m.reward_step, m.reward_wall, m.reward_obstacle, m.reward_goal])
    terminal_of = np.array([False, m.wall_terminal, m.obstacle_terminal, True])
    reset_options = {"random_start": c.exploring_starts}

    # -- learner, memory, schedule, explorer -----------------------------------------------
    gen = torch.Generator().manual_seed(int(streams["init"].generate_state(1)[0]))
    eval_net = qnet.init_params(c.hidden, c.init, gen)
    qnet.init_params(c.hidden, c.init, gen)  # the target net's draw: it is then synced (as before)
    target_net = eval_net.copy()
    sizes = qnet.layer_sizes(c.hidden)
    opt = qnet.new_optimizer_state(eval_net.size)
    scratch = np.empty((3, qnet.work_size(sizes, c.batch_size)))  # the update's workspaces
    act_buf = np.empty(qnet.work_size(sizes, 1))  # the greedy action's
    all_buf = np.empty((2, qnet.work_size(sizes, len(obs_all))))  # the episode-end check's
    diff_buf = np.empty((2, qnet.work_size(sizes, len(free))))  # the net_diff signal's
    memory = replay.ReplayMemory(c.memory_size)
    schedule = _schedule(c)
    explorer = (
        exploration.NoRepetition(layout.next_cell, c.norep_rule)
        if c.uses_norep
        else exploration.RandomActionPolicy()
    )
    hyper = _hyper(c, schedule, explorer.rule)
    sched_params = schedule.params()
    next_cell, outcome = np.ascontiguousarray(layout.next_cell), np.ascontiguousarray(layout.outcome)
    obstacles = np.ascontiguousarray(layout.obstacles.ravel())
    obs_free = np.ascontiguousarray(obs_all[free])
    rng = np.random.default_rng(streams["explore"])
    replay_rng = np.random.default_rng(streams["replay"])

    result = RunResult.empty(c, seed, layout.shortest_path_length)
    ep_rec: dict[str, list] = {k: [] for k in EPISODE_FIELDS}
    result.episodes = ep_rec
    policy_episodes: list[int] = []
    policy_greedy: list[list[int]] = []
    counts = np.zeros(7, dtype=np.int64)
    episode_out = np.zeros(4)
    greedy = np.zeros(len(obs_all), dtype=np.int64)
    signal = math.inf  # the lazy schedule's loss signal; inf until the first update
    streak = 0
    t_eval = 0.0
    perf = time.perf_counter
    t_loop = perf()

    for episode in range(c.max_episodes):
        env.reset(options=reset_options)
        episode_out[:] = 0.0
        signal = run_episode(
            *hyper, env.cell, counts, episode_out, signal,
            obs_all, next_cell, outcome, reward_of, terminal_of,
            eval_net, target_net, sizes, opt, scratch, act_buf,
            memory.table, memory.actions, memory.state,
            sched_params, explorer.counts, obs_free, diff_buf,
            rng, replay_rng,
        )  # fmt: skip
        # -- episode end: the solved check (A12) and the Fig 4/9 signals, on their own clock ---
        t0 = perf()
        path, qsum, net_diff = evaluate(
            eval_net, target_net, sizes, obs_all, obs_free, free, next_cell, obstacles,
            layout.start_cell, layout.goal_cell, all_buf, greedy,
        )  # fmt: skip
        t_eval += perf() - t0
        wall = perf() - t_loop - t_eval
        streak = streak + 1 if path == layout.shortest_path_length else 0
        steps, ep_updates = int(episode_out[EP_STEPS]), int(episode_out[EP_UPDATES])
        ep_rec["steps"].append(steps)
        ep_rec["return"].append(float(episode_out[EP_RETURN]))
        ep_rec["loss"].append(float(episode_out[EP_LOSS_SUM]) / ep_updates if ep_updates else math.nan)
        ep_rec["signal"].append(signal if c.uses_lazy else math.nan)
        ep_rec["qsum"].append(float(qsum))
        ep_rec["net_diff"].append(float(net_diff))
        ep_rec["path_length"].append(int(path))
        ep_rec["updates"].append(int(counts[UPDATES]))
        ep_rec["env_steps"].append(int(counts[STEP]))
        ep_rec["wall_time_s"].append(wall)
        ep_rec["eval_time_s"].append(t_eval)
        if c.record_policy_every and (episode + 1) % c.record_policy_every == 0:
            policy_episodes.append(episode + 1)
            policy_greedy.append(greedy.tolist())
        if _end_episode(result, c, episode + 1, streak, wall, t_eval):
            break

    step, updates = int(counts[STEP]), int(counts[UPDATES])
    n_episodes = len(ep_rec["steps"])
    result.counters.update(
        episodes=n_episodes,
        env_steps=step,
        updates=updates,
        forward_passes=int(counts[GREEDY]) + 2 * updates + 2 * n_episodes + int(counts[SIGNAL_FORWARDS]),
        greedy_forwards=int(counts[GREEDY]),
        random_actions=int(counts[RANDOM]),
        repetitions=int(counts[REP_BACK]),
        repetitions_back=int(counts[REP_BACK]),
        repetitions_stay=int(counts[REP_STAY]),
        resamples_rejected=explorer.rejected,
        dead_ends=explorer.dead_ends,
        eval_checks=n_episodes,
        final_path_length=ep_rec["path_length"][-1] if n_episodes else -1,
        wall_time_s=perf() - t_loop - t_eval,
        eval_time_s=t_eval,
        setup_time_s=t_loop - t_start,
        compile_time_s=compile_s,
    )
    result.final_state = {"eval_net": eval_net.tolist()}
    if c.record_policy_every:
        result.final_state["policy_episodes"] = policy_episodes
        result.final_state["policy_greedy"] = policy_greedy
    return result


def _end_episode(
    result: RunResult, c: TrainConfig, episode: int, streak: int, wall: float, t_eval: float
) -> bool:
    """Episode-end bookkeeping: the solved point (A12), the fixed-budget point (A11); returns
    whether the run stops here."""
    counters, ep = result.counters, result.episodes
    step, updates = ep["env_steps"][-1], ep["updates"][-1]
    if not counters["solved"] and streak >= c.solved_k:
        counters.update(
            solved=True,
            solved_episode=episode,
            solved_step=step,
            solved_updates=updates,
            solved_time_s=wall,
            solved_eval_time_s=t_eval,
        )
    if c.min_episodes and episode == c.min_episodes:
        counters.update(
            budget_time_s=wall, budget_eval_time_s=t_eval, budget_updates=updates, budget_env_steps=step
        )
    if counters["solved"] and c.stop_when_solved and episode >= c.min_episodes:
        return True
    return step >= c.max_env_steps
