"""``train(config, seed) -> RunResult``: DQN on the maze with the paper's two ideas (Algorithm 3).

The module reads top-down as Algorithm 3:

* :func:`train` prepares everything in plain Python (validate, build the maze, draw the seeds,
  allocate the arrays, gathered in the records :class:`Maze`, :class:`Learner`, :class:`Memory`,
  :class:`Run`, :class:`Streams`, :class:`Hyper` and :class:`Protocol`), hands them to the
  compiled :func:`run_episodes` and reads the counts and records back (up to ``CHUNK`` episodes a
  call);
* :func:`run_episodes` is Algorithm 3's loop over episodes: each episode is a
  :func:`run_episode`, then the episode-end solved check (A12) with the Fig 4/9 diagnostics
  (:func:`evaluate`), then the bookkeeping of the solved and fixed-budget points and of the stop;
* :func:`run_episode` is the loop over steps: act ε-greedily (a random action is drawn by the
  explorer, ``exploration.draw_random_action``: Algorithm 2), step the maze, store the
  transition, ask the schedule (``schedules.should_train``: Algorithm 1) and, when it says so,
  :func:`learn` (a gradient step, the target copy).

All are numba ``@njit(cache=True)`` kernels over arrays and scalars, serial per run: a skipped
update really is skipped (lazy learning's saving). :func:`run_episodes` first borrows its
records' arrays (``numerics.borrowed``: :func:`train` keeps them alive), so that the calls below
it skip numba's reference counting, an atomic add and subtract per array per call, which cost
more than a quarter of the step. With ``check_every`` = M > 0 (A47) the solved
check runs after every M-th env step instead: :func:`run_episode` returns there (its walk state
kept in ``Run.walk``) and :func:`run_episodes` checks and resumes it. The TF1-lineage options are
branches of the same kernels: ``tf1_rmsprop`` and the ``morvan`` loss in ``qnet.dqn_update``,
``target_update_unit`` and the ``skip_store`` norep rule in :func:`run_episode`. The numeric
helpers (numpy's pairwise sum, the clock) are in ``paper_repro.agent.numerics``.

The schedule and the explorer are records of a compiled rule and its numbers
(``schedules.Compiled``, ``exploration.Compiled``), built from the config by
``schedules.from_config`` and the explorer classes; ``train(config, seed, schedule=...,
explorer=...)`` runs any other schedule or explorer object on the maze (one class each, see
``schedules``), with no recompilation.

A run stops at the end of the step (or episode) where it is solved (``stop_when_solved``), at
``max_env_steps``, at the compute budget ``max_cost`` (cost = env steps w0 + updates w1 + greedy
forwards w2 + random actions w3, ``cost_weights``), or after ``max_episodes``; the counters say
which (``stopped_by``) and the final ``cost``.

Every random draw comes from generators derived from the one ``seed`` with
``numpy.random.SeedSequence``: the layout and the exploring starts (the env's ``np_random``), the
ε coin and random actions, the mini-batch indices, and the network initialisation (a
``torch.Generator``). numba's ``np.random.Generator`` methods draw the same streams as NumPy's,
bit for bit (``tests/test_trainer.py``), so the compiled run is the numpy oracle's run
(``paper_repro/agent/oracle.py``). The layout stream is the same for every method, so runs with
one seed are paired on one maze.

Clocks: compilation happens in an untimed warm-up (:func:`warm_up`), once per machine and version
of the sources (numba's disk cache, in a directory keyed by the package's sources:
``paper_repro/__init__``), and in a sweep once, in its parent, whose forked workers inherit the
compiled kernels (``runner.run_sweep``). numba has
no clock in nopython mode, so :func:`_clock` reads ``time.perf_counter``'s clock through
:func:`numerics.perf_counter` (``clock_gettime`` called directly on Linux, about 0.03 µs; elsewhere
an ``objmode`` block, about 0.4 µs) right before and after each episode-end check. A run's
``wall_time_s`` (and ``solved_time_s``, ``budget_time_s``, the per-episode ``wall_time_s``) is the
TRAINING clock, the episode loop without the episode-end evaluation, whose seconds are kept apart
in ``eval_time_s`` (and ``solved_eval_time_s``, ``budget_eval_time_s``, per-episode
``eval_time_s``): the evaluation-included reading is the sum of the two.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from collections.abc import Iterable
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np
import torch
from numba import njit, typeof

from paper_repro.agent import exploration, qnet, replay, schedules
from paper_repro.agent.numerics import borrowed, pairwise_sum, perf_counter
from paper_repro.core.config import GymConfig, TrainConfig, check_seed
from paper_repro.env.maze import GOAL, MOVE, OBSTACLE, MazeEnv
from paper_repro.store.result import EPISODE_FIELDS, SIGNAL_FIELDS, RunResult

__all__ = [
    "STOP_REASONS",
    "Hyper",
    "Learner",
    "Maze",
    "Memory",
    "Protocol",
    "Run",
    "Streams",
    "compile_notice",
    "evaluate",
    "greedy_path",
    "maze_step",
    "run_episode",
    "run_episodes",
    "seed_streams",
    "train",
    "warm_up",
]

CHUNK = 1024  # episodes per kernel call
NO_SIGNAL, TD_LOSS, NET_DIFF = 0, 1, 2  # Hyper.signal_kind


class Count(IntEnum):
    """Slots of the run's integer counters (``Run.counts``)."""

    STEP = 0  # env steps = stored transitions (Algorithm 1's step)
    UPDATES = 1
    GREEDY = 2  # greedy actions (one forward pass each)
    RANDOM = 3  # random actions
    REP_BACK = 4  # random moves straight back (A13 definition 1)
    REP_STAY = 5  # random moves that bumped and stayed (A13 definition 2)
    SIGNAL_FORWARDS = 6  # forward passes of the net_diff signal
    EPISODES = 7
    STREAK = 8  # consecutive solved checks
    DONE = 9  # the run has stopped
    SKIPPED_STORES = 10
    FIRST_STEP_RANDOM = 11  # random actions at an episode's first step (A49)
    CHECKS = 12  # solved checks run
    STOPPED_BY = 13  # why the run stopped: an index into STOP_REASONS
    CHECKED_UPDATES = 14  # updates at the latest solved check (no update since: the same path)
    CHECK_FORWARDS = 15  # greedy forward passes the solved checks' walks ran


#: ``Count.STOPPED_BY``'s values, in the counters' ``stopped_by``.
STOP_REASONS = ("", "solved", "env_steps", "cost", "episodes")
STOP_SOLVED, STOP_ENV_STEPS, STOP_COST = 1, 2, 3


class Clock(IntEnum):
    """Slots of the run's float state (``Run.clocks``)."""

    LOOP = 0  # perf_counter at the start of the episode loop
    EVAL = 1  # seconds in solved checks so far
    SIGNAL = 2  # the lazy schedule's loss signal (inf until the first update)


class Column(IntEnum):
    """Columns of the per-episode records (``result.EPISODE_FIELDS``' order)."""

    STEPS = 0
    RETURN = 1
    LOSS = 2
    QSUM = 3
    NET_DIFF = 4
    PATH = 5
    UPDATES = 6
    ENV_STEPS = 7
    RANDOM = 8


class Point(IntEnum):
    """Slots of the solved point and the fixed-budget point (A11, A12)."""

    EPISODE = 0
    STEP = 1
    UPDATES = 2
    WALL = 3
    EVAL = 4


class Walk(IntEnum):
    """Slots of the walk state an episode resumes from (it pauses at every step-cadence check)."""

    CELL = 0
    PREV = 1  # the previous cell, -1 at an episode's first step
    ELAPSED = 2  # steps so far in this episode


class Tally(IntEnum):
    """Slots of one episode's sums."""

    STEPS = 0
    RETURN = 1
    LOSS_SUM = 2
    UPDATES = 3


class Check(IntEnum):
    """Slots of the latest solved check's results (at episode ends, or every M env steps: A47)."""

    PATH = 0
    QSUM = 1
    NET_DIFF = 2


INT_FIELDS = frozenset({"steps", "path_length", "updates", "env_steps", "random_actions"})
assert tuple(c.name for c in Column) == ("STEPS", "RETURN", "LOSS", "QSUM", "NET_DIFF", "PATH", "UPDATES",
                                          "ENV_STEPS", "RANDOM") and len(Column) == len(EPISODE_FIELDS)


def seed_streams(seed: int, stream: int = 0) -> dict[str, np.random.SeedSequence]:
    """The independent streams of one run, all derived from ``seed``; ``stream`` k > 0 replaces the
    exploration and replay streams by their k-th alternatives (the A/A control, A72), keeping the
    layout (and so the exploring starts) and the initial network's."""
    names = ("layout", "explore", "replay", "init")
    out = dict(zip(names, np.random.SeedSequence(check_seed(seed)).spawn(len(names)), strict=True))
    if stream:
        for name in ("explore", "replay"):
            ss = out[name]
            out[name] = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, int(stream)))
    return out


# --------------------------------------------------------------------- the records the kernels take


class Hyper(NamedTuple):
    """The scalars of Algorithm 3 the step loop reads (from :class:`TrainConfig`)."""

    epsilon: float
    batch_size: int
    target_update: int
    max_env_steps: int
    max_episode_steps: int
    learning_starts: int
    random_before_learning: bool
    signal_kind: int  # NO_SIGNAL (not lazy), TD_LOSS or NET_DIFF (A2)
    target_in_env_steps: bool  # target copy every target_update env steps after C3 (A46)
    skip_back_store: bool  # norep_rule skip_store: do not store a random move straight back (A44)
    check_every: int  # 0: solved check at episode ends; M: every M env steps (A47)
    max_cost: float  # 0: no compute budget
    cost_weights: tuple[float, float, float, float]  # per env step, update, greedy forward, random action


class Protocol(NamedTuple):
    """The episode loop's rules: when the run is solved, recorded and stopped."""

    solved_k: int
    min_episodes: int
    stop_when_solved: bool
    max_episodes: int
    record_every: int  # record the greedy policy every this many episodes (0: never)
    exploring_starts: bool
    record_signals: bool  # the Fig 4/9 signals (Q-sum, net_diff) at every check; else the path alone


class Maze(NamedTuple):
    """The layout's tables (``maze.Layout``) as the kernels read them."""

    obs_table: np.ndarray  # (cells, 2) observation of every cell
    obs_free: np.ndarray  # (free cells, 2)
    free: np.ndarray  # the free cells
    next_cell: np.ndarray  # (cells, 4) the move table
    outcome: np.ndarray  # (cells, 4) MOVE / WALL / OBSTACLE / GOAL
    reward_of: np.ndarray  # reward per outcome
    terminal_of: np.ndarray  # terminated per outcome
    obstacles: np.ndarray  # (cells,) bool
    starts: np.ndarray  # exploring-start cells
    start_cell: int
    goal_cell: int
    shortest: int  # the BFS-shortest path length


class Learner(NamedTuple):
    """The evaluate and target nets, their gradient step's settings, state and workspaces."""

    eval_net: np.ndarray
    target_net: np.ndarray
    sizes: np.ndarray  # layer sizes (2, *hidden, 4)
    update: qnet.UpdateRule  # gamma, terminal mask, optimiser, learning rate, loss
    opt: np.ndarray  # optimiser state (qnet.new_optimizer_state)
    scratch: np.ndarray  # the update's workspaces
    rows: np.ndarray  # the mini-batch, as replay.sample writes it
    batch_actions: np.ndarray
    act_buf: np.ndarray  # the greedy action's workspace
    all_buf: np.ndarray  # the episode-end check's
    diff_buf: np.ndarray  # the net_diff signal's
    plan: qnet.NetPlan  # the net's sizes and batch as a type: its kernels are chosen while compiling


class Memory(NamedTuple):
    """Replay memory D (``replay.ReplayMemory``'s arrays)."""

    table: np.ndarray
    actions: np.ndarray
    state: np.ndarray  # [next slot, stored count]


class Run(NamedTuple):
    """A run's state and outputs, written in place by the kernels."""

    counts: np.ndarray  # int64, Count slots
    clocks: np.ndarray  # float64, Clock slots
    walk: np.ndarray  # int64, Walk slots
    tally: np.ndarray  # float64, Tally slots
    latest: np.ndarray  # float64, Check slots
    greedy: np.ndarray  # the greedy action of every cell at the latest full check (signals, policies)
    visited: np.ndarray  # int64 per cell: the number of the check whose path walk last reached it
    records: np.ndarray  # (episodes, Column) a chunk's episode records
    policy_episodes: np.ndarray
    policy_greedy: np.ndarray
    solved_at: np.ndarray  # Point slots, -1 until solved
    budget_at: np.ndarray  # Point slots, -1 until min_episodes


class Streams(NamedTuple):
    """The run's random generators."""

    explore: np.random.Generator  # ε coin and random actions
    replay: np.random.Generator  # mini-batch indices
    env: np.random.Generator  # exploring starts (the env's np_random)


# ------------------------------------------------------------------------ Algorithm 3: the run


@qnet.one_blas_thread()
@qnet.flush_subnormals()  # A50
def train(config: TrainConfig | GymConfig, seed: int, *, schedule: Any = None, explorer: Any = None) -> RunResult:
    """Train one DQN run; stop when solved (``config.stop_when_solved``), at a budget
    (``max_env_steps``, ``max_cost``, ``max_episodes``). A :class:`GymConfig` is a
    Gymnasium task: ``paper_repro.agent.gym_trainer.train_gym`` runs it. Wide layers multiply through BLAS (:data:`qnet.BLAS_MIN_WEIGHTS`),
    on one thread, and subnormal floats are flushed to zero (:func:`qnet.flush_subnormals`, A50).

    ``schedule`` / ``explorer``: run this schedule object (a class with ``RULE`` and ``params()``,
    see ``schedules``) or explorer object (a class with ``FORBID`` and ``compiled()``, see
    ``exploration``) on the maze instead of the config's (not part of the config, so not of a
    stored run's key: for experiments and tests).

    On the maze, the config takes its one other form here: the kernels' records (:class:`Hyper`,
    :class:`Protocol`, :class:`Maze`, :class:`Learner`, the schedule's and the explorer's
    ``Compiled``), built once before the episode loop."""
    if isinstance(config, GymConfig):
        from paper_repro.agent.gym_trainer import train_gym

        if schedule is not None or explorer is not None:
            raise ValueError("schedule= and explorer= overrides apply to the maze only")
        return train_gym(config, seed)
    compile_s = warm_up([config], schedule=schedule, explorer=explorer)
    c = config
    t_start = time.perf_counter()
    ka = _kernel_args(c, seed, schedule, explorer)
    hyper, protocol, maze, learner, memory_, schedule_, explorer_ = ka.args[:7]
    streams_, layout, explorer = ka.args[8], ka.layout, ka.explorer

    result = RunResult.empty(c, seed, layout.shortest_path_length)
    fields = [(j, k) for j, k in enumerate(EPISODE_FIELDS) if c.record_signals or k not in SIGNAL_FIELDS]
    ep_rec: dict[str, list] = {k: [] for _, k in fields}
    result.episodes = ep_rec
    run = ka.args[7]
    counts, clocks = run.counts, run.clocks
    policies: tuple[list[int], list[list[int]]] = ([], [])
    clocks[Clock.LOOP] = t_loop = time.perf_counter()

    while not counts[Count.DONE] and counts[Count.EPISODES] < c.max_episodes:
        n, n_policy = run_episodes(hyper, protocol, maze, learner, memory_, schedule_, explorer_, run, streams_)
        for j, name in fields:
            column = run.records[:n, j]
            ep_rec[name].extend(column.astype(np.int64).tolist() if name in INT_FIELDS else column.tolist())
        policies[0].extend(run.policy_episodes[:n_policy].tolist())
        policies[1].extend(run.policy_greedy[:n_policy].tolist())

    t_eval = float(clocks[Clock.EVAL])
    _set_points(result.counters, run.solved_at, run.budget_at)
    step, updates = int(counts[Count.STEP]), int(counts[Count.UPDATES])
    greedy, random_actions = int(counts[Count.GREEDY]), int(counts[Count.RANDOM])
    n_episodes = len(ep_rec["steps"])
    w = c.cost_weights
    result.counters.update(
        episodes=n_episodes,
        env_steps=step,
        updates=updates,
        forward_passes=greedy + int(2 * counts[Count.CHECKS] + counts[Count.SIGNAL_FORWARDS]) + 2 * updates,
        greedy_forwards=greedy,
        random_actions=random_actions,
        repetitions_back=int(counts[Count.REP_BACK]),
        repetitions_stay=int(counts[Count.REP_STAY]),
        resamples_rejected=explorer.rejected,
        dead_ends=explorer.dead_ends,
        skipped_stores=int(counts[Count.SKIPPED_STORES]),
        first_step_random_actions=int(counts[Count.FIRST_STEP_RANDOM]),
        eval_checks=int(counts[Count.CHECKS]),
        check_forwards=int(counts[Count.CHECK_FORWARDS]),
        final_path_length=ep_rec["path_length"][-1] if n_episodes else -1,
        stopped_by=STOP_REASONS[int(counts[Count.STOPPED_BY])] if counts[Count.DONE] else "episodes",
        cost=((step * w[0] + updates * w[1]) + greedy * w[2]) + random_actions * w[3],
        wall_time_s=time.perf_counter() - t_loop - t_eval,
        eval_time_s=t_eval,
        setup_time_s=t_loop - t_start,
        compile_time_s=compile_s,
    )
    result.final_state = {"eval_net": learner.eval_net.tolist()}
    if c.record_policy_every:
        result.final_state["policy_episodes"], result.final_state["policy_greedy"] = policies
    return result


class _KernelArgs(NamedTuple):
    """What :func:`train` hands the compiled loop (:func:`run_episodes`' arguments), and the layout and
    explorer object it reads back from."""

    args: tuple
    layout: Any
    explorer: Any


def _kernel_args(c: TrainConfig, seed: int, schedule: Any = None, explorer: Any = None) -> _KernelArgs:
    """Build the records :func:`run_episodes` takes for a run of ``c`` with ``seed``: the environment
    (one layout per seed), learner, memory, schedule (Alg. 1), explorer (Alg. 2), protocol, streams
    and the run's arrays."""
    streams = seed_streams(seed, c.stream)
    env = MazeEnv(config=c.maze)
    env.reset(seed=int(streams["layout"].generate_state(1)[0]))
    layout = env.layout
    maze = _maze(c, env)
    learner = _learner(c, streams["init"], len(maze.obs_table), len(maze.free))
    memory = replay.ReplayMemory(c.memory_size)
    if schedule is None:
        schedule = schedules.from_config(c)
    if explorer is None:
        explorer = (
            exploration.NoRepetition(layout.next_cell, c.norep_rule)
            if c.uses_norep and c.norep_rule != "skip_store"  # skip_store acts uniformly, then filters
            else exploration.RandomActionPolicy()
        )
    protocol = Protocol(
        solved_k=c.solved_k,
        min_episodes=c.min_episodes,
        stop_when_solved=c.stop_when_solved,
        max_episodes=c.max_episodes,
        record_every=c.record_policy_every,
        exploring_starts=c.exploring_starts,
        record_signals=c.record_signals,
    )
    streams_ = Streams(
        np.random.default_rng(streams["explore"]), np.random.default_rng(streams["replay"]), env.np_random
    )
    memory_ = Memory(memory.table, memory.actions, memory.state)
    args = (_hyper(c), protocol, maze, learner, memory_, schedules.compiled(schedule), explorer.compiled(),
            _new_run(c, len(maze.obs_table)), streams_)  # fmt: skip
    return _KernelArgs(args, layout, explorer)


def _maze(c: TrainConfig, env: MazeEnv) -> Maze:
    """The layout's tables as the kernels read them."""
    layout, m = env.layout, c.maze
    obs_all = env.obs_table.astype(np.float64)
    free = layout.free_cells
    return Maze(
        obs_table=obs_all,
        obs_free=np.ascontiguousarray(obs_all[free]),
        free=free,
        next_cell=np.ascontiguousarray(layout.next_cell),
        outcome=np.ascontiguousarray(layout.outcome),
        reward_of=np.array([m.reward_step, m.reward_wall, m.reward_obstacle, m.reward_goal]),
        terminal_of=np.array([False, m.wall_terminal, m.obstacle_terminal, True]),
        obstacles=np.ascontiguousarray(layout.obstacles.ravel()),
        starts=np.setdiff1d(free, [layout.goal_cell]),  # MazeEnv's exploring-start cells
        start_cell=layout.start_cell,
        goal_cell=layout.goal_cell,
        shortest=layout.shortest_path_length,
    )


def _learner(c: TrainConfig, init: np.random.SeedSequence, n_cells: int, n_free: int) -> Learner:
    """Both nets from the init stream, the optimiser state and every workspace, allocated once."""
    gen = torch.Generator().manual_seed(int(init.generate_state(1)[0]))
    eval_net = qnet.init_params(c.hidden, c.init, gen)  # the target net starts as its copy
    sizes = qnet.layer_sizes(c.hidden)
    return Learner(
        eval_net=eval_net,
        target_net=eval_net.copy(),
        sizes=sizes,
        update=qnet.UpdateRule(
            gamma=float(c.gamma),
            terminal_mask=c.terminal_mask,
            optimizer=qnet.OPTIMIZERS[c.optimizer],
            learning_rate=float(c.learning_rate),
            loss_kind=qnet.LOSSES[c.loss],
        ),
        opt=qnet.new_optimizer_state(eval_net.size, c.optimizer),
        scratch=qnet.update_workspace(sizes, c.batch_size),
        rows=np.empty((c.batch_size, replay.ROW)),
        batch_actions=np.empty(c.batch_size, dtype=np.int64),
        act_buf=np.empty((2, int(sizes.max()))),
        all_buf=np.empty((2, qnet.work_size(sizes, n_cells))),
        diff_buf=np.empty((2, qnet.work_size(sizes, n_free))),
        plan=qnet.net_plan(sizes, c.batch_size),
    )


def _new_run(c: TrainConfig, n_cells: int) -> Run:
    records = np.empty((min(CHUNK, c.max_episodes), len(Column)))
    k = c.record_policy_every
    policy_episodes = np.zeros(len(records) // k + 1 if k else 1, dtype=np.int64)
    return Run(
        counts=np.zeros(len(Count), dtype=np.int64),
        clocks=np.array([0.0, 0.0, math.inf]),  # loop start, evaluation seconds, signal (inf: none yet)
        walk=np.zeros(len(Walk), dtype=np.int64),
        tally=np.zeros(len(Tally)),
        latest=np.array([-1.0, np.nan, np.nan]),  # path, Q-sum, net_diff: none yet
        greedy=np.zeros(n_cells, dtype=np.int64),
        visited=np.full(n_cells, -1, dtype=np.int64),
        records=records,
        policy_episodes=policy_episodes,
        policy_greedy=np.zeros((len(policy_episodes) if k else 1, n_cells), dtype=np.int64),
        solved_at=np.full(len(Point), -1.0),
        budget_at=np.full(len(Point), -1.0),
    )


def _hyper(c: TrainConfig) -> Hyper:
    signal = NO_SIGNAL if not c.uses_lazy else (TD_LOSS if c.lazy.signal == "td_loss" else NET_DIFF)
    return Hyper(
        epsilon=float(c.epsilon),
        batch_size=c.batch_size,
        target_update=c.target_update,
        max_env_steps=c.max_env_steps,
        max_episode_steps=c.maze.max_episode_steps,
        learning_starts=c.learning_starts,
        random_before_learning=c.random_before_learning,
        signal_kind=signal,
        target_in_env_steps=c.target_update_unit == "env_steps",
        skip_back_store=c.uses_norep and c.norep_rule == "skip_store",
        check_every=c.check_every,
        max_cost=float(c.max_cost),
        cost_weights=tuple(float(x) for x in c.cost_weights),
    )


def _set_points(counters: dict, solved_at: np.ndarray, budget_at: np.ndarray) -> None:
    """The solved point (A12) and the fixed-budget point (A11) into the run's counters."""
    if solved_at[Point.EPISODE] >= 0:
        counters.update(
            solved=True,
            solved_episode=int(solved_at[Point.EPISODE]),
            solved_step=int(solved_at[Point.STEP]),
            solved_updates=int(solved_at[Point.UPDATES]),
            solved_time_s=float(solved_at[Point.WALL]),
            solved_eval_time_s=float(solved_at[Point.EVAL]),
        )
    if budget_at[Point.EPISODE] >= 0:
        counters.update(
            budget_time_s=float(budget_at[Point.WALL]),
            budget_eval_time_s=float(budget_at[Point.EVAL]),
            budget_updates=int(budget_at[Point.UPDATES]),
            budget_env_steps=int(budget_at[Point.STEP]),
        )


#: The argument types :func:`run_episodes` has been compiled (or loaded) for in this process.
_WARMED: set[tuple] = set()
#: The configs whose variant is in :data:`_WARMED` (the next warm-up of one builds nothing).
_WARMED_CONFIGS: set[TrainConfig] = set()
_ANNOUNCED = False


def warm_up(
    configs: Iterable[TrainConfig] | None = None, *, schedule: Any = None, explorer: Any = None, strict: bool = True
) -> float:
    """Compile (or load from numba's cache) the kernels the runs of ``configs`` call, once per process,
    so that no run's clock ever includes compilation; returns the seconds it took (0 when already
    warm). Exactly what will run: each distinct set of :func:`run_episodes`' argument types among the
    configs (the records' types carry the variant: explorer, schedule, the net and its batch,
    ``qnet.NetPlan``) is compiled once, by one call of the compiled loop on the config's own records
    stopped after one env step, so nothing is compiled that the runs do not call. ``None``: the
    paper's four methods on the 10x10 maze (one variant each). Before the first compilation with a
    cold numba cache one line on stderr says so (:func:`compile_notice`). ``strict=False`` skips a
    config whose records cannot be built (its run fails on its own, recorded as such)."""
    global _ANNOUNCED
    if configs is None:
        from paper_repro.core.config import METHODS, make_config

        configs = [make_config("10x10", m) for m in METHODS]
    t0 = time.perf_counter()
    compiled = False
    for c in dict.fromkeys(configs):
        if schedule is None and explorer is None and c in _WARMED_CONFIGS:
            continue  # its variant is compiled: no records to build
        try:
            ka = _kernel_args(c, 0, copy.deepcopy(schedule), copy.deepcopy(explorer))  # the run's own stay untouched
        except Exception:
            if strict:
                raise
            continue
        key = tuple(typeof(a) for a in ka.args)
        if schedule is None and explorer is None:
            _WARMED_CONFIGS.add(c)
        if key in _WARMED:
            continue
        _WARMED.add(key)
        if not _ANNOUNCED and not _in_cache(run_episodes, key):
            _ANNOUNCED = True
            print(compile_notice(), file=sys.stderr, flush=True)
        hyper = ka.args[0]._replace(max_env_steps=1)  # one env step: compiles (or loads) the whole loop
        run_episodes(hyper, *ka.args[1:])
        compiled = True
    return time.perf_counter() - t0 if compiled else 0.0


def _in_cache(dispatcher: Any, key: tuple) -> bool:
    """Whether numba's on-disk cache holds ``dispatcher`` compiled for the argument types ``key`` (its
    index file lists the signature); True when that cannot be told (no notice then)."""
    try:
        index = dispatcher._cache._cache_file._load_index()
    except Exception:  # numba's private cache API changed: say nothing
        return True
    return any(entry[0] == key for entry in index)


def compile_notice() -> str:
    """The line printed before the first compilation: how long a cold compile took on the bench."""
    seconds = _recorded_compile_seconds()
    about = f" (about {seconds:.0f} s)" if seconds else ""
    return f"compiling the training kernels for this CPU, once{about}; later runs reuse them"


def _recorded_compile_seconds() -> float | None:
    """The cold compile of one ``train`` (10x10, lazy) the bench recorded, in seconds
    (``expectations/compile_profile.json``), or None."""
    import json
    from pathlib import Path

    try:  # the checkout's expectations/ (not core.paths: no import of it in the training code's version)
        doc = json.loads((Path(__file__).resolve().parents[2] / "expectations" / "compile_profile.json").read_text())
        return float(doc["notice_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


# --------------------------------------------------------------- the compiled loop over episodes


@njit(cache=True)
def run_episodes(hyper, protocol, maze, learner, memory, schedule, explorer, run, streams):  # pragma: no cover
    """Algorithm 3's episodes, up to ``run.records.shape[0]`` of them: each one a
    :func:`run_episode` then the episode-end check :func:`evaluate` on its own clock, and the
    bookkeeping of the solved (A12) and fixed-budget (A11) points. Returns (episodes recorded,
    policies recorded); sets ``Count.DONE`` (and ``Count.STOPPED_BY``) when the run stops.

    With ``hyper.check_every`` = M > 0 (A47) the check runs after every M-th env step instead
    (inside an episode, which then resumes), there is no episode-end evaluation, and an episode's
    record carries the latest check's path / Q-sum / net_diff (-1 / NaN before the first check);
    a run that stops when solved stops right after the check that completes the streak (that
    episode is recorded, cut short)."""
    # the records' arrays, borrowed: no reference counting in the calls below (train holds them)
    maze, learner, memory, schedule, explorer, run = borrowed((maze, learner, memory, schedule, explorer, run))
    counts, clocks, walk, latest = run.counts, run.clocks, run.walk, run.latest
    solved_at, budget_at = run.solved_at, run.budget_at
    check_every = hyper.check_every
    n = n_policy = 0
    while n < run.records.shape[0] and counts[Count.EPISODES] < protocol.max_episodes:
        # exploring starts (A18): MazeEnv.reset's draw, from the env's own generator
        if protocol.exploring_starts:
            walk[Walk.CELL] = maze.starts[streams.env.integers(0, maze.starts.shape[0])]
        else:
            walk[Walk.CELL] = maze.start_cell
        walk[Walk.PREV], walk[Walk.ELAPSED] = -1, 0
        run.tally[:] = 0.0
        ended = False
        while not ended:
            ended = run_episode(hyper, maze, learner, memory, schedule, explorer, run, streams)
            if check_every > 0 and counts[Count.STEP] % check_every == 0:
                # -- the step-cadence solved check (A47), on the evaluation clock ---------------
                t0 = _clock()
                path = solved_check(protocol, maze, learner, run)
                t1 = _clock()
                clocks[Clock.EVAL] += t1 - t0
                _count_check(counts, path == maze.shortest)
                if solved_at[Point.EPISODE] < 0 and counts[Count.STREAK] >= protocol.solved_k:
                    wall = t1 - clocks[Clock.LOOP] - clocks[Clock.EVAL]
                    _mark(solved_at, counts[Count.EPISODES] + 1, counts, wall, clocks[Clock.EVAL])
                if (protocol.stop_when_solved and solved_at[Point.EPISODE] >= 0
                        and counts[Count.EPISODES] + 1 >= protocol.min_episodes):  # fmt: skip
                    ended = True  # stop now, mid-episode
        if check_every > 0:
            wall = _clock() - clocks[Clock.LOOP] - clocks[Clock.EVAL]
        else:
            # -- episode end: the solved check (A12) (and the Fig 4/9 signals), on its own clock ---
            t0 = _clock()
            path = solved_check(protocol, maze, learner, run)
            t1 = _clock()
            clocks[Clock.EVAL] += t1 - t0
            wall = t1 - clocks[Clock.LOOP] - clocks[Clock.EVAL]
            _count_check(counts, path == maze.shortest)
        counts[Count.EPISODES] += 1
        episode = counts[Count.EPISODES]
        _record(run.records[n], run.tally, counts, latest)
        n += 1
        if protocol.record_every > 0 and episode % protocol.record_every == 0:
            run.policy_episodes[n_policy] = episode
            qnet.copy_into(run.policy_greedy[n_policy], run.greedy)
            n_policy += 1
        if solved_at[Point.EPISODE] < 0 and counts[Count.STREAK] >= protocol.solved_k:
            _mark(solved_at, episode, counts, wall, clocks[Clock.EVAL])
        if protocol.min_episodes > 0 and episode == protocol.min_episodes:
            _mark(budget_at, episode, counts, wall, clocks[Clock.EVAL])
        solved = solved_at[Point.EPISODE] >= 0
        if solved and protocol.stop_when_solved and episode >= protocol.min_episodes:
            counts[Count.STOPPED_BY] = STOP_SOLVED
        elif counts[Count.STEP] >= hyper.max_env_steps:
            counts[Count.STOPPED_BY] = STOP_ENV_STEPS
        elif over_budget(hyper, counts):
            counts[Count.STOPPED_BY] = STOP_COST
        if counts[Count.STOPPED_BY] != 0:
            counts[Count.DONE] = 1
            break
    return n, n_policy


# ------------------------------------------------------------------ the compiled loop over steps


@njit(cache=True)
def run_episode(hyper, maze, learner, memory, schedule, explorer, run, streams):  # pragma: no cover
    """One episode of Algorithm 3 from ``run.walk`` (cell, previous cell (-1 at the start), steps
    so far); returns whether the episode ended.

    ``run.counts`` (run totals) and ``run.tally`` (this episode's steps, return, loss sum,
    updates) are updated in place; ``run.clocks[Clock.SIGNAL]`` is the lazy schedule's loss signal
    (inf until the first update). With ``hyper.check_every`` = M > 0 the episode pauses (returns,
    not ended, with ``run.walk`` updated) after every M-th env step of the run, for the solved
    check (A47), and is resumed by calling again."""
    counts, walk, tally = run.counts, run.walk, run.tally
    rng, obs_table = streams.explore, maze.obs_table
    cell, prev_cell, elapsed = walk[Walk.CELL], walk[Walk.PREV], walk[Walk.ELAPSED]
    while True:
        step = counts[Count.STEP]
        obs = obs_table[cell]
        # -- act: ε-greedy; a random action is drawn by the explorer (Alg. 2) ---------------------
        explore = rng.random() < hyper.epsilon or (hyper.random_before_learning and step < hyper.learning_starts)
        if explore:
            action = exploration.draw_random_action(rng, explorer, cell, prev_cell)
            counts[Count.RANDOM] += 1
            counts[Count.FIRST_STEP_RANDOM] += elapsed == 0  # Table II's other denominator (A49)
        else:
            action = qnet.planned_greedy(learner.plan, learner.eval_net, learner.sizes, obs, learner.act_buf)
            counts[Count.GREEDY] += 1
        new_cell, reward, terminated = maze_step(
            maze.next_cell, maze.outcome, maze.reward_of, maze.terminal_of, cell, action
        )
        elapsed += 1
        truncated = (not terminated) and elapsed >= hyper.max_episode_steps
        back = explore and new_cell == prev_cell
        if explore:
            counts[Count.REP_BACK] += back  # A13 definition 1: straight back
            counts[Count.REP_STAY] += new_cell == cell  # A13 definition 2: bumped, stayed put
        # -- store the transition; the done flag is `terminated` only (A14) ------------------
        if hyper.skip_back_store and back:  # §3.2's second reading (A44): not stored, still a step
            counts[Count.SKIPPED_STORES] += 1
        else:
            replay.store(memory.table, memory.actions, memory.state, obs, action, reward, obs_table[new_cell],
                         terminated)  # fmt: skip
        step += 1
        counts[Count.STEP] = step
        tally[Tally.RETURN] += reward
        tally[Tally.STEPS] += 1
        # -- learn when the schedule says so (Alg. 1) ------------------------------------------
        if schedules.should_train(schedule, step, run.clocks[Clock.SIGNAL]):
            learn(hyper, maze, learner, memory, run, streams.replay)
        ls = hyper.learning_starts
        if hyper.target_in_env_steps and step > ls and (step - ls) % hyper.target_update == 0:
            qnet.copy_into(learner.target_net, learner.eval_net)  # A46: in env steps, after this step's update
        prev_cell, cell = cell, new_cell
        ended = terminated or truncated or step >= hyper.max_env_steps or over_budget(hyper, counts)
        if ended or (hyper.check_every > 0 and step % hyper.check_every == 0):
            walk[Walk.CELL], walk[Walk.PREV], walk[Walk.ELAPSED] = cell, prev_cell, elapsed
            return ended


@njit(cache=True)
def learn(hyper, maze, learner, memory, run, replay_rng):  # pragma: no cover - compiled
    """The learning step the schedule asked for (Algorithm 1): one gradient step on a mini-batch
    from memory D, the target copy every ``target_update`` updates, and the new loss signal."""
    counts, clocks, tally = run.counts, run.clocks, run.tally
    replay.sample(replay_rng, memory.table, memory.actions, memory.state[1], learner.rows, learner.batch_actions)
    counts[Count.UPDATES] += 1
    loss = qnet.planned_update(
        learner.plan, learner.eval_net, learner.target_net, learner.sizes, learner.rows, learner.batch_actions,
        learner.update, learner.opt, counts[Count.UPDATES], learner.scratch,
    )  # fmt: skip
    tally[Tally.UPDATES] += 1
    tally[Tally.LOSS_SUM] += loss
    if not hyper.target_in_env_steps and counts[Count.UPDATES] % hyper.target_update == 0:
        qnet.copy_into(learner.target_net, learner.eval_net)
    if hyper.signal_kind == TD_LOSS:
        clocks[Clock.SIGNAL] = loss
    elif hyper.signal_kind == NET_DIFF:
        clocks[Clock.SIGNAL] = _net_diff(maze, learner)
        counts[Count.SIGNAL_FORWARDS] += 2


@njit(cache=True)
def over_budget(hyper, counts):  # pragma: no cover - compiled
    """Has the run spent its compute budget (``max_cost`` > 0)? cost = env steps w0 + updates w1
    + greedy forwards w2 + random actions w3, summed left to right."""
    if hyper.max_cost <= 0.0:
        return False
    w = hyper.cost_weights
    cost = counts[Count.STEP] * w[0] + counts[Count.UPDATES] * w[1]
    cost = cost + counts[Count.GREEDY] * w[2]
    cost = cost + counts[Count.RANDOM] * w[3]
    return cost >= hyper.max_cost


@njit(cache=True)
def maze_step(next_cell, outcome, reward_of, terminal_of, cell, action):  # pragma: no cover
    """``MazeEnv.step`` on the layout's tables: (next cell, reward, terminated)."""
    code = outcome[cell, action]
    if code == MOVE or code == GOAL or (code == OBSTACLE and terminal_of[OBSTACLE]):
        cell = next_cell[cell, action]
    return cell, reward_of[code], terminal_of[code]


# ------------------------------------------------------------ the solved check and the signals


@njit(cache=True)
def solved_check(protocol, maze, learner, run):  # pragma: no cover - compiled
    """The solved check (A12): the length of the greedy path from the start, into
    ``run.latest`` with (when ``protocol.record_signals``) the Fig 4/9 signals.

    Without the signals, the path is walked cell by cell from the start, one greedy forward pass
    (``qnet.greedy_action``, the acting kernel) per step, stopping where :func:`greedy_path` stops
    (the goal, a bump, an obstacle or a loop): the same length as :func:`greedy_path` on the full
    greedy map, since each cell's greedy action is the same chain of the same weights. The path is a
    function of the evaluate net's weights alone, so when no update has happened since the latest
    check it is that check's. With the signals (or a policy to record, ``record_every``) every cell
    is evaluated, as :func:`evaluate` does."""
    counts, latest = run.counts, run.latest
    if protocol.record_signals or protocol.record_every > 0:
        path, qsum, net_diff = evaluate(maze, learner, run.greedy)
        latest[Check.QSUM], latest[Check.NET_DIFF] = qsum, net_diff
    elif counts[Count.CHECKS] > 0 and counts[Count.UPDATES] == counts[Count.CHECKED_UPDATES]:
        path = int(latest[Check.PATH])
    else:
        path = walk_greedy_path(maze, learner, run.visited, counts)
    counts[Count.CHECKED_UPDATES] = counts[Count.UPDATES]
    latest[Check.PATH] = path
    return path


@njit(cache=True)
def walk_greedy_path(maze, learner, visited, counts):  # pragma: no cover - compiled
    """:func:`greedy_path` of the evaluate net's greedy actions, each computed when the walk reaches
    its cell (``qnet.greedy_action``); ``visited[cell]`` holds the number of the check that last
    walked it (no clearing between checks). Counts its forward passes in ``Count.CHECK_FORWARDS``."""
    next_cell, obstacles, goal = maze.next_cell, maze.obstacles, maze.goal_cell
    net, sizes, buf, obs = learner.eval_net, learner.sizes, learner.act_buf, maze.obs_table
    mark = counts[Count.CHECKS]  # this check's number: no earlier check wrote it
    cell = maze.start_cell
    visited[cell] = mark
    for steps in range(1, next_cell.shape[0] + 1):
        counts[Count.CHECK_FORWARDS] += 1
        nxt = next_cell[cell, qnet.planned_greedy(learner.plan, net, sizes, obs[cell], buf)]
        if nxt == goal:
            return steps
        if nxt == cell or obstacles[nxt] or visited[nxt] == mark:
            return -1
        visited[nxt] = mark
        cell = nxt
    return -1


@njit(cache=True)
def evaluate(maze, learner, greedy):  # pragma: no cover - compiled
    """The episode-end solved check (A12) and the Fig 4/9 signals: (greedy path length from the
    start, Q-sum over free cells, mean |Q_eval - Q_target| over free cells); the greedy action of
    every cell is written into ``greedy``."""
    buf, sizes, free = learner.all_buf, learner.sizes, maze.free
    q_all = qnet.planned_forward(learner.plan, learner.eval_net, sizes, maze.obs_table, buf[0])  # (4, cells)
    for c in range(q_all.shape[1]):
        greedy[c] = qnet.column_argmax(q_all, c)
    path = greedy_path(maze.next_cell, maze.obstacles, maze.start_cell, maze.goal_cell, greedy)
    q_target = qnet.planned_forward(learner.plan, learner.target_net, sizes, maze.obs_free, buf[1])  # (4, free cells)
    n_actions, n_free = q_target.shape
    q_free = np.empty(n_free * n_actions)  # Q of the free cells, cell-major as numpy sums them
    diff = np.empty(n_free * n_actions)
    for k in range(n_free):
        for a in range(n_actions):
            q_free[k * n_actions + a] = q_all[a, free[k]]
            diff[k * n_actions + a] = abs(q_all[a, free[k]] - q_target[a, k])
    return path, pairwise_sum(q_free), pairwise_sum(diff) / diff.size


@njit(cache=True)
def greedy_path(next_cell, obstacles, start, goal, greedy):  # pragma: no cover - compiled
    """Steps the greedy actions ``greedy[cell]`` take from ``start`` to ``goal``, or -1 if they
    never arrive (hit an obstacle, bump a wall, or loop)."""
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


@njit(cache=True)
def _net_diff(maze, learner):  # pragma: no cover - compiled
    """Mean |Q_eval - Q_target| over all free cells and actions (the ``net_diff`` signal, A2)."""
    buf = learner.diff_buf
    q = qnet.planned_forward(learner.plan, learner.eval_net, learner.sizes, maze.obs_free, buf[0])
    q_target = qnet.planned_forward(learner.plan, learner.target_net, learner.sizes, maze.obs_free, buf[1])
    n_actions, n_free = q.shape
    diff = np.empty(n_actions * n_free)  # cell-major, as numpy sums it
    for c in range(n_free):
        for a in range(n_actions):
            diff[c * n_actions + a] = abs(q[a, c] - q_target[a, c])
    return pairwise_sum(diff) / diff.size


# ------------------------------------------------------------------------------ bookkeeping


@njit(cache=True)
def _count_check(counts, on_shortest):  # pragma: no cover - compiled
    counts[Count.CHECKS] += 1
    counts[Count.STREAK] = counts[Count.STREAK] + 1 if on_shortest else 0


@njit(cache=True)
def _record(r, tally, counts, latest):  # pragma: no cover - compiled
    """One episode's record (``Column`` slots): its sums, the latest check's path and signals (NaN
    when not recorded), the run's counts so far."""
    r[Column.STEPS], r[Column.RETURN] = tally[Tally.STEPS], tally[Tally.RETURN]
    n_updates = tally[Tally.UPDATES]
    r[Column.LOSS] = tally[Tally.LOSS_SUM] / n_updates if n_updates > 0 else np.nan
    r[Column.QSUM], r[Column.NET_DIFF], r[Column.PATH] = latest[Check.QSUM], latest[Check.NET_DIFF], latest[Check.PATH]
    r[Column.UPDATES], r[Column.ENV_STEPS] = counts[Count.UPDATES], counts[Count.STEP]
    r[Column.RANDOM] = counts[Count.RANDOM]


@njit(cache=True)
def _mark(point, episode, counts, wall, eval_s):  # pragma: no cover - compiled
    point[Point.EPISODE], point[Point.STEP], point[Point.UPDATES] = episode, counts[Count.STEP], counts[Count.UPDATES]
    point[Point.WALL], point[Point.EVAL] = wall, eval_s


@njit(cache=True)
def _clock():  # pragma: no cover - compiled
    """time.perf_counter from compiled code (:func:`numerics.perf_counter`: numba has no clock in
    nopython mode)."""
    return perf_counter()
