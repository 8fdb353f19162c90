"""``train(config, seed) -> RunResult``: DQN on the maze with the paper's two ideas (Algorithm 3).

``train`` prepares everything in plain Python (validate, build the maze, draw the seeds, allocate
arrays), hands the compiled :func:`run_episodes` the arrays, and reads the counts and records
back (up to ``CHUNK`` episodes a call). That kernel *is* Algorithm 3's loop over episodes: each
episode is :func:`run_episode` (ε-greedy act, env step, store, train when the schedule says so,
copy the target net), then the episode-end solved check (A12) with the Fig 4/9 diagnostics,
:func:`evaluate`, then the bookkeeping of the solved and fixed-budget points. All are numba
``@njit(cache=True)`` kernels over arrays and scalars, serial per run: a skipped update really is
skipped (lazy learning's saving). With ``check_every`` = M > 0 (A47) the solved check runs after
every M-th env step instead: :func:`run_episode` returns there (its walk state kept in a small
array) and :func:`run_episodes` checks and resumes it. The TF1-lineage options of issue 14 are
branches of the same kernels: ``tf1_rmsprop`` and the ``morvan`` loss in ``qnet.dqn_update``,
``target_update_unit`` and the ``skip_store`` norep rule in :func:`run_episode`.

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

Clocks: compilation happens in an untimed warm-up (:func:`warm_up`), once per machine and version
of the sources (numba's disk cache, in a directory keyed by the package's sources:
``paper_repro/__init__``), and in a sweep once, in its parent, whose forked workers inherit the
compiled kernels (``runner.run_sweep``). numba has
no clock in nopython mode, so :func:`_clock` reads ``time.perf_counter`` in an ``objmode`` block
(about 0.5 µs) right before and after each episode-end check. A run's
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
from numba import njit, objmode

from paper_repro import exploration, qnet, replay, schedules
from paper_repro.config import TrainConfig
from paper_repro.maze import GOAL, MOVE, OBSTACLE, Layout, MazeEnv
from paper_repro.result import EPISODE_FIELDS, RunResult

__all__ = [
    "Hyper",
    "evaluate",
    "greedy_path_length",
    "run_episode",
    "run_episodes",
    "seed_streams",
    "train",
    "warm_up",
]

# slots of the run's integer counters (one int64 array the kernels update)
(STEP, UPDATES, GREEDY, RANDOM, REP_BACK, REP_STAY, SIGNAL_FORWARDS, EPISODES, STREAK, DONE, SKIPPED_STORES,
 FIRST_STEP_RANDOM, CHECKS) = range(13)  # fmt: skip
N_COUNTS = 13
# slots of the run's clocks and loss signal (one float64 array)
T_LOOP, T_EVAL, SIGNAL = range(3)
# columns of the per-episode records a chunk of episodes writes (result.EPISODE_FIELDS' order)
RECORD_FIELDS = EPISODE_FIELDS
(R_STEPS, R_RETURN, R_LOSS, R_SIGNAL, R_QSUM, R_NET_DIFF, R_PATH, R_UPDATES, R_ENV_STEPS, R_RANDOM, R_WALL,
 R_EVAL) = range(12)  # fmt: skip
INT_FIELDS = frozenset({"steps", "path_length", "updates", "env_steps", "random_actions"})
# the solved point and the fixed-budget point (A11, A12): episode, env steps, updates, wall, eval
P_EPISODE, P_STEP, P_UPDATES, P_WALL, P_EVAL = range(5)
CHUNK = 1024  # episodes per kernel call
# slots of one episode's outputs
EP_STEPS, EP_RETURN, EP_LOSS_SUM, EP_UPDATES = range(4)
# slots of the walk state an episode resumes from (an episode pauses at every step-cadence check)
W_CELL, W_PREV, W_ELAPSED = range(3)
NO_SIGNAL, TD_LOSS, NET_DIFF = 0, 1, 2


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """The independent streams of one run, all derived from ``seed``."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    names = ("layout", "explore", "replay", "init")
    return dict(zip(names, np.random.SeedSequence(int(seed)).spawn(len(names)), strict=True))


class Hyper(NamedTuple):
    """The scalars of Algorithm 3 the episode kernel reads (from :class:`TrainConfig`)."""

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
    loss_kind: int  # qnet.MSE / MORVAN (A45)
    target_in_env_steps: bool  # target copy every target_update env steps after C3 (A46)
    skip_back_store: bool  # norep_rule skip_store: do not store a random move straight back (A44)
    check_every: int  # 0: solved check at episode ends; M: every M env steps (A47)


# --------------------------------------------------------------------- the compiled Algorithm 3


@njit(cache=True)
def maze_step(next_cell, outcome, reward_of, terminal_of, cell, action):  # pragma: no cover
    """``MazeEnv.step`` on the layout's tables: (next cell, reward, terminated)."""
    code = outcome[cell, action]
    if code == MOVE or code == GOAL or (code == OBSTACLE and terminal_of[OBSTACLE]):
        cell = next_cell[cell, action]
    return cell, reward_of[code], terminal_of[code]


@njit(cache=True)
def _argmax(q):  # pragma: no cover - compiled
    """np.argmax of a vector: the first maximum (the first NaN if there is one)."""
    best = 0
    for j in range(q.shape[0]):
        if q[j] != q[j]:
            return j
        if q[j] > q[best]:
            best = j
    return best


@njit(cache=True)
def run_episode(
    hyper,
    walk, counts, episode, signal,  # run state
    obs_table, next_cell, outcome, reward_of, terminal_of,  # the maze
    eval_net, target_net, sizes, opt, scratch, act_buf,  # the learner
    table, actions, memory,  # replay memory D
    schedule_params, explore_counts, obs_free, diff_buf,
    rng, replay_rng,
):  # fmt: skip  # pragma: no cover - compiled
    """One episode of Algorithm 3 from ``walk`` (cell, previous cell (-1 at the start), steps so
    far); returns (the loss signal after it, whether the episode ended).

    ``counts`` (run totals, slots STEP...) and ``episode`` (this episode's steps, return, loss sum,
    updates) are updated in place; ``signal`` is the lazy schedule's loss signal (inf until the
    first update). With ``hyper.check_every`` = M > 0 the episode pauses (returns, not ended, with
    ``walk`` updated) after every M-th env step of the run, for the solved check (A47), and is
    resumed by calling again."""
    (epsilon, gamma, learning_rate, batch_size, target_update, max_env_steps, max_episode_steps,
     learning_starts, random_before_learning, terminal_mask, optimizer, signal_kind, schedule,
     explore_rule, loss_kind, target_in_env_steps, skip_back_store, check_every) = hyper  # fmt: skip
    cell, prev_cell, elapsed = walk[W_CELL], walk[W_PREV], walk[W_ELAPSED]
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
            counts[FIRST_STEP_RANDOM] += elapsed == 0  # Table II's other denominator (A49)
        else:
            q = qnet.forward_one(eval_net, sizes, obs, act_buf)
            action = _argmax(q)
            counts[GREEDY] += 1
        new_cell, reward, terminated = maze_step(next_cell, outcome, reward_of, terminal_of, cell, action)
        elapsed += 1
        truncated = (not terminated) and elapsed >= max_episode_steps
        back = explore and new_cell == prev_cell
        if explore:
            counts[REP_BACK] += back  # A13 definition 1: straight back
            counts[REP_STAY] += new_cell == cell  # A13 definition 2: bumped, stayed put
        # -- store the transition; the done flag is `terminated` only (A14) ------------------
        if skip_back_store and back:  # §3.2's second reading (A44): not stored, still a step
            counts[SKIPPED_STORES] += 1
        else:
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
                optimizer, learning_rate, opt, counts[UPDATES], scratch, loss_kind,
            )  # fmt: skip
            episode[EP_UPDATES] += 1
            episode[EP_LOSS_SUM] += loss
            if not target_in_env_steps and counts[UPDATES] % target_update == 0:
                qnet.copy_into(target_net, eval_net)
            if signal_kind == TD_LOSS:
                signal = loss
            elif signal_kind == NET_DIFF:
                signal = _net_diff(eval_net, target_net, sizes, obs_free, diff_buf)
                counts[SIGNAL_FORWARDS] += 2
        if target_in_env_steps and step > learning_starts and (step - learning_starts) % target_update == 0:
            qnet.copy_into(target_net, eval_net)  # A46: the period in env steps, after this step's update
        prev_cell, cell = cell, new_cell
        ended = terminated or truncated or step >= max_env_steps
        if ended or (check_every > 0 and step % check_every == 0):
            walk[W_CELL], walk[W_PREV], walk[W_ELAPSED] = cell, prev_cell, elapsed
            return signal, ended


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
    n_actions, n_free = q.shape
    diff = np.empty(n_actions * n_free)  # cell-major, as numpy sums it
    for c in range(n_free):
        for a in range(n_actions):
            diff[c * n_actions + a] = abs(q[a, c] - q_target[a, c])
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


@njit(cache=True)
def _clock():  # pragma: no cover - compiled
    """time.perf_counter from compiled code (numba has no clock in nopython mode)."""
    with objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True)
def run_episodes(
    hyper, solved_k, min_episodes, stop_when_solved, max_episodes, record_every, shortest,
    starts, start_cell, goal_cell, exploring_starts,  # the protocol
    counts, clocks, records, policy_episodes, policy_greedy, solved_at, budget_at,  # run state, outputs
    obs_table, obs_free, free, next_cell, outcome, reward_of, terminal_of, obstacles,  # the maze
    eval_net, target_net, sizes, opt, scratch, act_buf, all_buf, diff_buf,  # the learner
    table, actions, memory, schedule_params, explore_counts,  # replay memory D, schedule, explorer
    rng, replay_rng, env_rng,
):  # fmt: skip  # pragma: no cover - compiled
    """Algorithm 3's episodes, up to ``records.shape[0]`` of them: each one a :func:`run_episode`
    then the episode-end check :func:`evaluate` on its own clock, and the bookkeeping of the solved
    (A12) and fixed-budget (A11) points. Returns (episodes recorded, policies recorded); sets
    ``counts[DONE]`` when the run stops.

    With ``hyper.check_every`` = M > 0 (A47) the check runs after every M-th env step instead
    (inside an episode, which then resumes), there is no episode-end evaluation, and an episode's
    record carries the latest check's path / Q-sum / net_diff (-1 / NaN before the first check);
    a run that stops when solved stops right after the check that completes the streak (that
    episode is recorded, cut short)."""
    episode_out = np.zeros(4)
    greedy = np.zeros(obs_table.shape[0], dtype=np.int64)
    walk = np.zeros(3, dtype=np.int64)
    check_every = hyper.check_every
    latest = np.array([-1.0, np.nan, np.nan])  # the latest step-cadence check: path, Q-sum, net_diff
    n = n_policy = 0
    while n < records.shape[0] and counts[EPISODES] < max_episodes:
        # exploring starts (A18): MazeEnv.reset's draw, from the env's own generator
        walk[W_CELL] = starts[env_rng.integers(0, starts.shape[0])] if exploring_starts else start_cell
        walk[W_PREV], walk[W_ELAPSED] = -1, 0
        episode_out[:] = 0.0
        ended = False
        while not ended:
            clocks[SIGNAL], ended = run_episode(
                hyper, walk, counts, episode_out, clocks[SIGNAL], obs_table, next_cell, outcome, reward_of,
                terminal_of, eval_net, target_net, sizes, opt, scratch, act_buf, table, actions, memory,
                schedule_params, explore_counts, obs_free, diff_buf, rng, replay_rng,
            )  # fmt: skip
            if check_every > 0 and counts[STEP] % check_every == 0:
                # -- the step-cadence solved check (A47), on the evaluation clock ---------------
                t0 = _clock()
                path, qsum, net_diff = evaluate(
                    eval_net, target_net, sizes, obs_table, obs_free, free, next_cell, obstacles,
                    start_cell, goal_cell, all_buf, greedy,
                )  # fmt: skip
                t1 = _clock()
                clocks[T_EVAL] += t1 - t0
                latest[0], latest[1], latest[2] = path, qsum, net_diff
                counts[CHECKS] += 1
                counts[STREAK] = counts[STREAK] + 1 if path == shortest else 0
                if solved_at[P_EPISODE] < 0 and counts[STREAK] >= solved_k:
                    wall = t1 - clocks[T_LOOP] - clocks[T_EVAL]
                    _mark(solved_at, counts[EPISODES] + 1, counts, wall, clocks[T_EVAL])
                if stop_when_solved and solved_at[P_EPISODE] >= 0 and counts[EPISODES] + 1 >= min_episodes:
                    ended = True  # stop now, mid-episode
        if check_every > 0:
            path, qsum, net_diff = int(latest[0]), latest[1], latest[2]
            wall = _clock() - clocks[T_LOOP] - clocks[T_EVAL]
        else:
            # -- episode end: the solved check (A12) and the Fig 4/9 signals, on their own clock ---
            t0 = _clock()
            path, qsum, net_diff = evaluate(
                eval_net, target_net, sizes, obs_table, obs_free, free, next_cell, obstacles, start_cell,
                goal_cell, all_buf, greedy,
            )  # fmt: skip
            t1 = _clock()
            clocks[T_EVAL] += t1 - t0
            wall = t1 - clocks[T_LOOP] - clocks[T_EVAL]
            counts[CHECKS] += 1
            counts[STREAK] = counts[STREAK] + 1 if path == shortest else 0
        counts[EPISODES] += 1
        episode = counts[EPISODES]
        r = records[n]
        r[R_STEPS], r[R_RETURN] = episode_out[EP_STEPS], episode_out[EP_RETURN]
        n_updates = episode_out[EP_UPDATES]
        r[R_LOSS] = episode_out[EP_LOSS_SUM] / n_updates if n_updates > 0 else np.nan
        r[R_SIGNAL] = clocks[SIGNAL] if hyper.signal_kind != NO_SIGNAL else np.nan
        r[R_QSUM], r[R_NET_DIFF], r[R_PATH] = qsum, net_diff, path
        r[R_UPDATES], r[R_ENV_STEPS], r[R_RANDOM] = counts[UPDATES], counts[STEP], counts[RANDOM]
        r[R_WALL], r[R_EVAL] = wall, clocks[T_EVAL]
        n += 1
        if record_every > 0 and episode % record_every == 0:
            policy_episodes[n_policy] = episode
            qnet.copy_into(policy_greedy[n_policy], greedy)
            n_policy += 1
        if solved_at[P_EPISODE] < 0 and counts[STREAK] >= solved_k:
            _mark(solved_at, episode, counts, wall, clocks[T_EVAL])
        if min_episodes > 0 and episode == min_episodes:
            _mark(budget_at, episode, counts, wall, clocks[T_EVAL])
        solved = solved_at[P_EPISODE] >= 0
        if (solved and stop_when_solved and episode >= min_episodes) or counts[STEP] >= hyper.max_env_steps:
            counts[DONE] = 1
            break
    return n, n_policy


@njit(cache=True)
def _mark(point, episode, counts, wall, eval_s):  # pragma: no cover - compiled
    point[P_EPISODE], point[P_STEP], point[P_UPDATES] = episode, counts[STEP], counts[UPDATES]
    point[P_WALL], point[P_EVAL] = wall, eval_s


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
    fidelity = {"optimizer": "tf1_rmsprop", "loss": "morvan", "norep_rule": "skip_store", "check_every": 7}
    for cfg in (
        tiny,
        tiny.replace(**{"lazy.signal": "net_diff", "optimizer": "adam"}),
        tiny.replace(**fidelity, target_update_unit="env_steps"),
    ):
        train(cfg, 0)
    return time.perf_counter() - t0


def _schedule(c: TrainConfig) -> schedules.EveryN | schedules.Rate:
    if c.train_rate is not None:  # the yoked control (A53)
        return schedules.Rate(rate=c.train_rate, learning_starts=c.learning_starts)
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


def _hyper(c: TrainConfig, schedule: schedules.EveryN | schedules.Rate, explore_rule: int) -> Hyper:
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
        loss_kind=qnet.LOSSES[c.loss],
        target_in_env_steps=c.target_update_unit == "env_steps",
        skip_back_store=c.uses_norep and c.norep_rule == "skip_store",
        check_every=c.check_every,
    )


def train(config: TrainConfig, seed: int) -> RunResult:
    """Train one DQN run; stop when solved (``config.stop_when_solved``) or at the budget. A config
    with ``env`` set is a Gymnasium task: :func:`paper_repro.gym_trainer.train_gym` runs it. Wide
    layers multiply through BLAS (:data:`qnet.BLAS_MIN_WEIGHTS`), on one thread, and subnormal
    floats are flushed to zero (:func:`qnet.flush_subnormals`, register A50)."""
    with qnet.one_blas_thread(), qnet.flush_subnormals():  # A50
        if config.env is not None:
            from paper_repro.gym_trainer import train_gym

            return train_gym(config, seed)
        return _train_maze(config, seed)


def _train_maze(config: TrainConfig, seed: int) -> RunResult:
    """:func:`train` on the maze: Algorithm 3."""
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

    # -- learner, memory, schedule, explorer -----------------------------------------------
    gen = torch.Generator().manual_seed(int(streams["init"].generate_state(1)[0]))
    eval_net = qnet.init_params(c.hidden, c.init, gen)
    qnet.init_params(c.hidden, c.init, gen)  # the target net's draw: it is then synced (as before)
    target_net = eval_net.copy()
    sizes = qnet.layer_sizes(c.hidden)
    opt = qnet.new_optimizer_state(eval_net.size, c.optimizer)
    scratch = np.empty((3, qnet.work_size(sizes, c.batch_size)))  # the update's workspaces
    act_buf = np.empty((2, int(sizes.max())))  # the greedy action's
    all_buf = np.empty((2, qnet.work_size(sizes, len(obs_all))))  # the episode-end check's
    diff_buf = np.empty((2, qnet.work_size(sizes, len(free))))  # the net_diff signal's
    memory = replay.ReplayMemory(c.memory_size)
    schedule = _schedule(c)
    explorer = (
        exploration.NoRepetition(layout.next_cell, c.norep_rule)
        if c.uses_norep and c.norep_rule != "skip_store"  # skip_store acts uniformly, then filters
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
    counts = np.zeros(N_COUNTS, dtype=np.int64)
    clocks = np.array([0.0, 0.0, math.inf])  # loop start, evaluation seconds, loss signal (inf: none yet)
    records = np.empty((min(CHUNK, c.max_episodes), len(RECORD_FIELDS)))
    k = c.record_policy_every
    policy_episodes = np.zeros(len(records) // k + 1 if k else 1, dtype=np.int64)
    policy_greedy = np.zeros((len(policy_episodes) if k else 1, len(obs_all)), dtype=np.int64)
    solved_at, budget_at = np.full(5, -1.0), np.full(5, -1.0)
    starts = np.setdiff1d(free, [layout.goal_cell])  # MazeEnv's exploring-start cells
    policies: tuple[list[int], list[list[int]]] = ([], [])
    clocks[T_LOOP] = t_loop = time.perf_counter()

    while not counts[DONE] and counts[EPISODES] < c.max_episodes:
        n, n_policy = run_episodes(
            hyper, c.solved_k, c.min_episodes, c.stop_when_solved, c.max_episodes, k,
            layout.shortest_path_length, starts, layout.start_cell, layout.goal_cell, c.exploring_starts,
            counts, clocks, records, policy_episodes, policy_greedy, solved_at, budget_at,
            obs_all, obs_free, free, next_cell, outcome, reward_of, terminal_of, obstacles,
            eval_net, target_net, sizes, opt, scratch, act_buf, all_buf, diff_buf,
            memory.table, memory.actions, memory.state, sched_params, explorer.counts,
            rng, replay_rng, env.np_random,
        )  # fmt: skip
        for j, name in enumerate(RECORD_FIELDS):
            column = records[:n, j]
            ep_rec[name].extend(column.astype(np.int64).tolist() if name in INT_FIELDS else column.tolist())
        policies[0].extend(policy_episodes[:n_policy].tolist())
        policies[1].extend(policy_greedy[:n_policy].tolist())

    t_eval = float(clocks[T_EVAL])
    _set_points(result.counters, solved_at, budget_at)
    step, updates = int(counts[STEP]), int(counts[UPDATES])
    n_episodes = len(ep_rec["steps"])
    result.counters.update(
        episodes=n_episodes,
        env_steps=step,
        updates=updates,
        forward_passes=int(counts[GREEDY] + 2 * counts[CHECKS] + counts[SIGNAL_FORWARDS]) + 2 * updates,
        greedy_forwards=int(counts[GREEDY]),
        random_actions=int(counts[RANDOM]),
        repetitions=int(counts[REP_BACK]),
        repetitions_back=int(counts[REP_BACK]),
        repetitions_stay=int(counts[REP_STAY]),
        resamples_rejected=explorer.rejected,
        dead_ends=explorer.dead_ends,
        skipped_stores=int(counts[SKIPPED_STORES]),
        first_step_random_actions=int(counts[FIRST_STEP_RANDOM]),
        eval_checks=int(counts[CHECKS]),
        final_path_length=ep_rec["path_length"][-1] if n_episodes else -1,
        wall_time_s=time.perf_counter() - t_loop - t_eval,
        eval_time_s=t_eval,
        setup_time_s=t_loop - t_start,
        compile_time_s=compile_s,
    )
    result.final_state = {"eval_net": eval_net.tolist()}
    if c.record_policy_every:
        result.final_state["policy_episodes"], result.final_state["policy_greedy"] = policies
    return result


def _set_points(counters: dict, solved_at: np.ndarray, budget_at: np.ndarray) -> None:
    """The solved point (A12) and the fixed-budget point (A11) into the run's counters."""
    if solved_at[P_EPISODE] >= 0:
        counters.update(
            solved=True,
            solved_episode=int(solved_at[P_EPISODE]),
            solved_step=int(solved_at[P_STEP]),
            solved_updates=int(solved_at[P_UPDATES]),
            solved_time_s=float(solved_at[P_WALL]),
            solved_eval_time_s=float(solved_at[P_EVAL]),
        )
    if budget_at[P_EPISODE] >= 0:
        counters.update(
            budget_time_s=float(budget_at[P_WALL]),
            budget_eval_time_s=float(budget_at[P_EVAL]),
            budget_updates=int(budget_at[P_UPDATES]),
            budget_env_steps=int(budget_at[P_STEP]),
        )
