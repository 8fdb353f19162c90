"""Tests for paper_repro.agent.trainer, paper_repro.store.result and paper_repro.core.config (make_config & validation)."""

from __future__ import annotations

import json
import math
import sys
import time
from typing import ClassVar

import numpy as np
import pytest
from gymnasium.utils import seeding
from numba import typeof as numba_typeof

import paper_repro.agent.trainer as trainer_mod
from paper_repro.agent import numerics, qnet
from paper_repro.agent.numerics import pairwise_sum as _pairwise_sum
from paper_repro.agent.oracle import _greedy_path_length, train_oracle
from paper_repro.agent.trainer import greedy_path, maze_step, seed_streams, train
from paper_repro.core.config import (
    METHODS,
    ConfigError,
    LazyConfig,
    MazeConfig,
    TrainConfig,
    config_hash,
    make_config,
    parse_maze,
)
from paper_repro.env.maze import MazeEnv, bfs_distances, generate_layout
from paper_repro.store.result import EPISODE_FIELDS, SIGNAL_FIELDS, SUMMARY_KEYS, RunResult

SMALL = "5x5:2"
LS = 200  # default learning_starts (C3)


def small(method: str = "traditional", **kw) -> TrainConfig:
    kw.setdefault("max_episodes", 40)
    kw.setdefault("stop_when_solved", False)
    return make_config(SMALL, method, **kw)


def layout_stream_seed(seed: int) -> int:
    return int(seed_streams(seed)["layout"].generate_state(1)[0])


def nan_equal(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)) or x == y
        for x, y in zip(a, b, strict=True)
    )


def without_times(counters: dict) -> dict:
    return {k: v for k, v in counters.items() if not k.endswith("_time_s")}


# --------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("method", METHODS)
def test_same_config_and_seed_is_deterministic(method: str) -> None:
    a, b = train(small(method), 3), train(small(method), 3)
    assert without_times(a.counters) == without_times(b.counters)
    assert set(a.episodes) == set(EPISODE_FIELDS) - set(SIGNAL_FIELDS)  # no signals unless asked for
    for k in a.episodes:
        assert nan_equal(a.episodes[k], b.episodes[k]), k
    assert a.final_state["eval_net"] == b.final_state["eval_net"]
    assert a.updates > 0  # the run did learn something


def test_different_seeds_differ() -> None:
    a, b = train(small(), 0), train(small(), 1)
    assert a.final_state["eval_net"] != b.final_state["eval_net"]
    assert a.episodes["steps"] != b.episodes["steps"]


class RecordingEnv(MazeEnv):
    layouts: ClassVar[list] = []

    def reset(self, *, seed=None, options=None):
        out = super().reset(seed=seed, options=options)
        if seed is not None:
            RecordingEnv.layouts.append((seed, self.layout))
        return out


def test_same_seed_same_layout_for_all_methods(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = make_config("10x10", "traditional", max_episodes=2, stop_when_solved=False)
    trainer_mod.warm_up([cfg.replace(method=m) for m in METHODS])  # its records are built before the env is patched
    monkeypatch.setattr(trainer_mod, "MazeEnv", RecordingEnv)
    RecordingEnv.layouts = []
    results = {m: train(cfg.replace(method=m), 5) for m in METHODS}
    assert len(RecordingEnv.layouts) == 4
    env_seed = layout_stream_seed(5)
    # the layout is generate_layout on gymnasium's np_random(seed of the "layout" stream)
    rng, _ = seeding.np_random(env_seed)
    expected = generate_layout(cfg.maze, rng)
    for seed, layout in RecordingEnv.layouts:
        assert seed == env_seed
        np.testing.assert_array_equal(layout.obstacles, expected.obstacles)
    for r in results.values():
        assert r.shortest_path_length == expected.shortest_path_length
    # and another seed gives another maze
    other = generate_layout(cfg.maze, seeding.np_random(layout_stream_seed(6))[0])
    assert not np.array_equal(other.obstacles, expected.obstacles)


def test_seed_streams_validation_and_independence() -> None:
    s = seed_streams(0)
    assert list(s) == ["layout", "explore", "replay", "init"]
    states = {tuple(v.generate_state(2)) for v in s.values()}
    assert len(states) == 4
    init = seed_streams(3)["init"].generate_state(1)[0]
    assert seed_streams(np.int64(3))["init"].generate_state(1)[0] == init
    for bad in (-1, True, 1.5, "3"):
        with pytest.raises(ValueError):
            seed_streams(bad)


# --------------------------------------------------------------------------- counters


def check_consistency(r: RunResult, cfg: TrainConfig) -> None:
    c, ep = r.counters, r.episodes
    assert c["episodes"] == len(ep["steps"]) == c["eval_checks"]
    assert sum(ep["steps"]) == c["env_steps"] == ep["env_steps"][-1]
    assert ep["updates"][-1] == c["updates"]
    assert c["greedy_forwards"] + c["random_actions"] == c["env_steps"]
    assert c["forward_passes"] == c["greedy_forwards"] + 2 * c["updates"] + 2 * c["episodes"]
    assert 0 <= c["repetitions_back"] <= c["random_actions"]
    assert 0 <= c["repetitions_stay"] <= c["random_actions"]
    assert all(s <= cfg.maze.max_episode_steps for s in ep["steps"])
    spl = c["shortest_path_length"]
    assert all(p == -1 or p >= spl for p in ep["path_length"])
    prev = 0
    for u, loss in zip(ep["updates"], ep["loss"], strict=True):
        assert (u == prev) == math.isnan(loss)  # an episode without updates has a nan loss
        prev = u


def test_traditional_repeats_norep_does_not() -> None:
    cfg = make_config("10x10", "traditional", max_episodes=60, stop_when_solved=False)
    trad = train(cfg, 0)
    norep = train(cfg.replace(method="norep"), 0)
    check_consistency(trad, cfg)
    check_consistency(norep, cfg)
    assert trad.repetitions_back > 0
    assert trad.resamples_rejected == 0 and trad.dead_ends == 0
    # rule "back": a random action never leads back except in a dead end (impossible on a square grid)
    assert norep.repetitions_back <= norep.dead_ends
    assert norep.repetitions_back == 0 and norep.dead_ends == 0
    assert norep.resamples_rejected > 0
    assert norep.random_actions > 0


def test_norep_back_or_stay_removes_bumps_too() -> None:
    cfg = make_config("10x10", "norep", max_episodes=60, stop_when_solved=False, norep_rule="back_or_stay")
    r = train(cfg, 0)
    check_consistency(r, cfg)
    assert r.repetitions_back <= r.dead_ends
    assert r.repetitions_stay <= r.dead_ends
    assert r.resamples_rejected > 0


def test_every_n_update_counts_exact() -> None:
    cfg = small("traditional", max_episodes=80)
    r = train(cfg, 0)
    check_consistency(r, cfg)
    assert r.env_steps > LS
    assert r.updates == r.env_steps - LS  # EveryN(1): every step after the first 200
    for s, u in zip(r.episodes["env_steps"], r.episodes["updates"], strict=True):
        assert u == max(0, s - LS)
    r3 = train(small("traditional", max_episodes=80, train_every=3), 0)
    assert r3.updates == r3.env_steps // 3 - LS // 3  # multiples of 3 above 200: 201, 204, ...


def test_lazy_trains_less_than_every_step() -> None:
    cfg = small("lazy", max_episodes=80)
    r = train(cfg, 0)
    check_consistency(r, cfg)
    s = r.env_steps
    assert s > LS
    assert r.updates <= s / 2 + 1  # c1 = 2 at most
    assert r.updates <= s // 2 - LS // 2  # only even steps above 200 can train (c2 = 6 is even)
    assert r.updates >= s // 6 - LS // 6  # every multiple of 6 above 200 trains
    assert r.updates < s - LS  # what the traditional schedule would do with these steps


def test_lazy_exact_counts_for_extreme_thresholds() -> None:
    # threshold 0: the loss is always above it -> every 2nd step above 200
    r = train(small("lazy", max_episodes=60, **{"lazy.threshold": 0.0}), 0)
    assert r.updates == r.env_steps // 2 - LS // 2
    # huge threshold: the first update comes at step 202 (signal inf = high, C1 = 2), then every 6th
    r = train(small("lazy", max_episodes=60, **{"lazy.threshold": 1e9}), 0)
    s = r.env_steps
    assert s >= 204
    assert r.updates == 1 + (s // 6 - 33)  # 202, then the multiples of 6 from 204 = 6 * 34 to s
    for se, u in zip(r.episodes["env_steps"], r.episodes["updates"], strict=True):
        assert u == (0 if se < 202 else 1 + max(0, se // 6 - 33))
    # reverse with threshold 0: high loss -> C2 = 6 from the start
    r = train(small("lazy", max_episodes=60, **{"lazy.threshold": 0.0, "lazy.reverse": True}), 0)
    assert r.updates == r.env_steps // 6 - LS // 6


def test_combined_uses_both_ideas() -> None:
    cfg = make_config("10x10", "combined", max_episodes=40, stop_when_solved=False)
    r = train(cfg, 0)
    check_consistency(r, cfg)
    assert r.repetitions_back == 0 and r.resamples_rejected > 0
    assert r.updates <= r.env_steps // 2 - LS // 2


# --------------------------------------------------------------------------- greedy path


def q_towards_goal(layout) -> np.ndarray:
    """Q for every cell such that the greedy action follows a BFS-shortest path to the goal."""
    dist = bfs_distances(layout.obstacles, layout.goal).ravel()
    n2 = layout.size**2
    q = np.full((n2, 4), -1e9)
    for cell in range(n2):
        for a in range(4):
            nxt = layout.next_cell[cell, a]
            if nxt != cell and dist[nxt] >= 0:
                q[cell, a] = -dist[nxt]
    return q


def greedy_path_length(layout, q_all: np.ndarray) -> int:
    """The solved check's greedy path length of Q table ``q_all`` (cells x actions), from the
    compiled ``trainer.greedy_path``, asserted equal to the numpy oracle's."""
    greedy = np.ascontiguousarray(np.asarray(q_all).argmax(axis=1), dtype=np.int64)
    n = int(greedy_path(layout.next_cell, layout.obstacles.ravel(), layout.start_cell, layout.goal_cell, greedy))
    assert n == _greedy_path_length(layout, np.asarray(q_all))
    return n


def test_greedy_path_length_hand_cases() -> None:
    env = MazeEnv(config=MazeConfig(size=6, n_obstacles=4))
    env.reset(seed=1)
    lay = env.layout
    q = q_towards_goal(lay)
    assert greedy_path_length(lay, q) == lay.shortest_path_length
    bump = q.copy()
    bump[0] = [1.0, 0.0, 0.0, 0.0]  # "up" at the start bumps into the wall
    assert greedy_path_length(lay, bump) == -1
    loop = q.copy()
    loop[0] = [0, 0, 0, 1.0]  # start -> right, and from cell 1 back left: a loop
    loop[1] = [0, 0, 1.0, 0]
    assert greedy_path_length(lay, loop) == -1
    # walk into an obstacle: the free cell nearest the start that has an obstacle next to it
    d_start = bfs_distances(lay.obstacles, lay.start).ravel()
    best = None
    for cell in np.argsort(d_start, kind="stable"):
        cell = int(cell)
        if d_start[cell] < 0:
            continue
        hits = [a for a in range(4) if lay.obstacles.flat[lay.next_cell[cell, a]]]
        if hits and lay.next_cell[cell, hits[0]] != cell:
            best = (cell, hits[0])
            break
    assert best is not None
    src, a_hit = best
    assert d_start[src] < d_start[lay.goal_cell]  # so a shortest route to src avoids the goal
    into = q.copy()
    d_src = bfs_distances(lay.obstacles, divmod(src, 6)).ravel()
    cell = lay.start_cell
    while cell != src:  # greedy: step to the neighbour one move closer to src
        a = next(
            b
            for b in range(4)
            if lay.next_cell[cell, b] != cell and d_src[lay.next_cell[cell, b]] == d_src[cell] - 1
        )
        into[cell] = np.eye(4)[a]
        cell = int(lay.next_cell[cell, a])
    into[src] = np.eye(4)[a_hit]
    assert greedy_path_length(lay, into) == -1


# --------------------------------------------------------------------------- end to end


def test_tiny_run_solves() -> None:
    cfg = make_config(SMALL, "traditional", max_episodes=500)
    r = train(cfg, 0)
    check_consistency(r, cfg)
    assert r.solved is True
    assert r.solved_episode is not None
    assert r.counters["episodes"] == r.solved_episode  # stop_when_solved
    spl = r.shortest_path_length
    assert spl >= 8  # Manhattan distance of the 5x5 corners
    assert r.final_path_length == spl
    assert r.episodes["path_length"][-cfg.solved_k :] == [spl] * cfg.solved_k
    assert r.solved_step == r.env_steps and r.solved_updates == r.updates
    assert 0 < r.solved_time_s <= r.wall_time_s and 0 < r.solved_eval_time_s == r.eval_time_s
    # the stored final weights do give the shortest greedy path
    env = MazeEnv(config=cfg.maze)
    env.reset(seed=layout_stream_seed(0))
    obs = env.obs_table.astype(np.float64)
    sizes = qnet.layer_sizes(cfg.hidden)
    q_all = qnet.forward(
        np.array(r.final_state["eval_net"]), sizes, obs, np.empty(qnet.work_size(sizes, len(obs)))
    )
    assert greedy_path_length(env.layout, q_all.T) == spl


def test_min_episodes_keeps_training_after_solved() -> None:
    r = train(make_config(SMALL, "traditional", max_episodes=500, min_episodes=70), 0)
    first = train(make_config(SMALL, "traditional", max_episodes=500), 0)
    assert r.solved_episode == first.solved_episode < 70
    assert r.counters["episodes"] == 70
    assert r.budget_updates == r.episodes["updates"][69] == r.updates
    assert r.budget_env_steps == r.env_steps
    assert r.solved_time_s <= r.budget_time_s <= r.wall_time_s  # one run's clock, read at three points
    assert 0 < r.budget_eval_time_s == r.eval_time_s


# --------------------------------------------------------------------------- RunResult


@pytest.mark.parametrize("method", ["traditional", "lazy"])
def test_run_result_json_round_trip(method: str) -> None:
    r = train(small(method, max_episodes=30), 2)
    d = r.to_dict()
    text = json.dumps(d, allow_nan=False)
    loaded = json.loads(text)
    back = RunResult.from_dict(loaded)
    assert back.config == r.config
    assert back.seed == 2
    assert back.counters == r.counters
    assert back.final_state == r.final_state
    assert back.to_dict() == loaded
    assert json.dumps(back.to_dict(), allow_nan=False) == text
    for k in r.episodes:
        assert nan_equal(back.episodes[k], r.episodes[k]), k
    assert math.isnan(r.episodes["loss"][0])  # the first episodes end before step 200, with no update
    assert loaded["episodes"]["loss"] == [None if math.isnan(x) else x for x in r.episodes["loss"]]  # nan -> null


def test_run_result_json_with_non_finite_weights() -> None:
    r = RunResult.empty(make_config(SMALL), 0, 8)
    r.episodes = {k: [1.0] for k in EPISODE_FIELDS}
    r.final_state = {"eval_net": [0.5, math.nan, math.inf]}
    text = json.dumps(r.to_dict(), allow_nan=False)
    back = RunResult.from_dict(json.loads(text))
    assert back.final_state["eval_net"][0] == 0.5 and math.isnan(back.final_state["eval_net"][1])


def test_run_result_summary_and_attributes() -> None:
    r = train(small(max_episodes=5), 0)
    s = r.summary()
    assert tuple(s) == SUMMARY_KEYS
    assert (s["maze"], s["method"], s["seed"]) == ("5x5:2", "traditional", 0)
    assert r.updates == r.counters["updates"]
    with pytest.raises(AttributeError):
        _ = r.no_such_counter
    assert r.solved is False and r.solved_episode is None


# --------------------------------------------------------------------------- config


@pytest.mark.parametrize(("maze", "size", "n_obs"), [("10x10", 10, 9), ("15x15", 15, 27), ("20x20", 20, 52)])
@pytest.mark.parametrize("method", METHODS)
def test_make_config_presets_and_methods(maze: str, size: int, n_obs: int, method: str) -> None:
    cfg = make_config(maze, method)
    assert (cfg.maze.size, cfg.maze.n_obstacles, cfg.method) == (size, n_obs, method)
    assert cfg.uses_lazy == (method in ("lazy", "combined"))
    assert cfg.uses_norep == (method in ("norep", "combined"))
    # Table I defaults
    assert (cfg.learning_rate, cfg.gamma, cfg.epsilon, cfg.batch_size, cfg.memory_size) == (
        0.01,
        0.9,
        0.1,
        32,
        5000,
    )
    assert cfg.maze.reward_goal == 5.0 and cfg.maze.reward_obstacle == -1.0 and cfg.maze.reward_wall == -1.0
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg


def test_parse_maze_specs() -> None:
    assert parse_maze("8x8:5") == (8, 5)
    assert parse_maze("8x8") == (8, round(0.09 * 64))  # 6
    assert parse_maze("5x5:0") == (5, 0)


@pytest.mark.parametrize("spec", ["7x8", "abc", "10x10:x", "10", "x10", "1x1", "5x5:20", "-5x-5"])
def test_bad_maze_spec(spec: str) -> None:
    with pytest.raises(ConfigError):
        make_config(spec)


@pytest.mark.parametrize(
    "overrides",
    [
        {"lazy.threshold": -1},
        {"lazy.threshold": float("nan")},
        {"lazy.c1": 0},
        {"lazy.c2": 0},
        {"lazy.signal": "qsum"},
        {"foo": 1},
        {"maze.foo": 1},
        {"lazy": 1},
        {"gamma": 1.0},
        {"epsilon": 1.5},
        {"learning_rate": 0},
        {"batch_size": 0},
        {"batch_size": 6000},
        {"hidden": ()},
        {"optimizer": "sgdx"},
        {"init": "xavier"},
        {"norep_rule": "stay"},
        {"max_episodes": 0},
        {"learning_starts": -1},
        {"train_every": True},
    ],
)
def test_bad_overrides_raise(overrides: dict) -> None:
    with pytest.raises(ConfigError):
        make_config("10x10", "lazy", **overrides)


def test_unknown_method() -> None:
    with pytest.raises(ConfigError):
        make_config("10x10", "dqn")
    with pytest.raises(ConfigError):
        make_config("10x10").replace(method="fast")


def test_replace_and_hash() -> None:
    cfg = make_config("10x10", "lazy")
    new = cfg.replace(**{"lazy.threshold": 0.5, "maze.n_obstacles": 10, "hidden": [20]})
    assert new.lazy == LazyConfig(threshold=0.5)
    assert new.maze.n_obstacles == 10 and new.hidden == (20,)
    assert cfg.lazy.threshold == LazyConfig().threshold  # the original is unchanged
    assert config_hash(cfg, 0) == config_hash(make_config("10x10", "lazy"), 0)
    assert config_hash(cfg, 0) != config_hash(cfg, 1) != config_hash(new, 1)
    assert len(config_hash(cfg, 0)) == 20


# --------------------------------------------------------------------------- the compiled pieces


def test_numba_generator_draws_numpys_streams() -> None:
    """The identity the kernels rely on: numba's Generator.random / integers are NumPy's, bit for
    bit, and they advance the caller's generator."""
    from numba import njit

    @njit
    def draws(rng, n, high):
        out = np.empty((n, 3))
        for i in range(n):
            out[i, 0] = rng.random()
            out[i, 1] = rng.integers(0, 4)
            out[i, 2] = rng.integers(0, high)
        return out

    for high in (1, 7, 91, 5000):
        got = draws(np.random.default_rng(5), 2000, high)
        ref = np.random.default_rng(5)
        want = [[ref.random(), ref.integers(0, 4), ref.integers(0, high)] for _ in range(2000)]
        np.testing.assert_array_equal(got, want)
    g = np.random.default_rng(9)
    draws(g, 10, 5)
    ref = np.random.default_rng(9)
    draws.py_func(ref, 10, 5)
    assert g.random() == ref.random()


def test_maze_step_is_maze_env_step() -> None:
    env = MazeEnv(config=MazeConfig(size=6, n_obstacles=5))
    env.reset(seed=3)
    lay, m = env.layout, env.config
    reward_of = np.array([m.reward_step, m.reward_wall, m.reward_obstacle, m.reward_goal])
    terminal_of = np.array([False, m.wall_terminal, m.obstacle_terminal, True])
    for cell in lay.free_cells:
        for a in range(4):
            env.reset(options={"random_start": False})
            env.cell = int(cell)
            _, reward, terminated, _, info = env.step(a)
            got = maze_step(lay.next_cell, lay.outcome, reward_of, terminal_of, int(cell), a)
            assert got == (info["cell"], reward, terminated)


def test_pairwise_sum_is_numpys_sum() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 7, 8, 100, 128, 129, 364, 1392, 5000):
        x = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3, n)
        assert _pairwise_sum(x) == x.sum()


ORACLE_KEYS = ("episodes", "env_steps", "updates", "greedy_forwards", "random_actions", "repetitions_back",
               "repetitions_stay", "resamples_rejected", "solved", "solved_step", "solved_updates")  # fmt: skip


@pytest.mark.parametrize(
    ("maze", "method", "seed", "overrides"),
    [
        ("10x10", "traditional", 0, {}),
        ("10x10", "lazy", 1, {}),
        ("15x15", "norep", 2, {}),
        ("10x10", "combined", 3, {}),
        ("6x6:3", "lazy", 0, {"lazy.signal": "net_diff", "optimizer": "adam", "init": "torch"}),
        ("6x6:3", "norep", 1, {"norep_rule": "back_or_stay", "terminal_mask": False, "train_every": 3}),
    ],
)
@pytest.mark.parametrize("signals", [False, True])
def test_compiled_run_is_the_numpy_oracles_run(maze: str, method: str, seed: int, overrides: dict, signals: bool) -> None:
    """Same counts, same per-episode records and the same final weights, to the last bit, on any
    CPU, as the numpy trainer (``paper_repro/agent/oracle.py``), which evaluates every cell at each
    episode end: the compiled check's walk along the greedy path (``record_signals`` False) finds
    the same path lengths, and with the signals the same Q-sums and net_diffs too."""
    cfg = make_config(maze, method, max_env_steps=3000, record_signals=signals, **overrides)
    got, want = train(cfg, seed), train_oracle(cfg, seed)
    assert {k: got.counters[k] for k in ORACLE_KEYS} == {k: want.counters[k] for k in ORACLE_KEYS}
    assert set(got.episodes) == set(want.episodes) == set(EPISODE_FIELDS) - (set() if signals else set(SIGNAL_FIELDS))
    for k in got.episodes:  # the batch loss too: both sum it over the rows in order
        assert nan_equal(got.episodes[k], want.episodes[k]), k
    assert got.final_state["eval_net"] == want.final_state["eval_net"]
    assert got.updates > 50


def test_record_policy_every() -> None:
    cfg = small("traditional", max_episodes=23, record_policy_every=5)
    r = train(cfg, 0)
    eps = r.final_state["policy_episodes"]
    assert eps == [5, 10, 15, 20]
    greedy = r.final_state["policy_greedy"]
    assert len(greedy) == 4 and all(len(g) == 25 for g in greedy)
    assert all(a in (0, 1, 2, 3) for g in greedy for a in g)
    # the last record is the final network's greedy action in every cell when the run ends there
    r = train(small("traditional", max_episodes=20, record_policy_every=10), 0)
    env = MazeEnv(config=r.config.maze)
    env.reset(seed=layout_stream_seed(0))
    obs = env.obs_table.astype(np.float64)
    sizes = qnet.layer_sizes(r.config.hidden)
    q = qnet.forward(
        np.array(r.final_state["eval_net"]), sizes, obs, np.empty(qnet.work_size(sizes, len(obs)))
    )
    assert r.final_state["policy_greedy"][-1] == q.argmax(axis=0).tolist()
    assert "policy_greedy" not in train(small(max_episodes=5), 0).final_state  # 0 = off
    with pytest.raises(ConfigError):
        small(record_policy_every=-1)


def test_the_compiled_clock_is_perf_counters_clock() -> None:
    """trainer._clock (numerics.perf_counter: clock_gettime called from compiled code where
    perf_counter reads CLOCK_MONOTONIC) reads the clock time.perf_counter reads, since a run's
    training clock subtracts one from the other: each reading lies between two perf_counter
    readings taken around it, and readings never go back."""
    if sys.platform.startswith("linux"):
        assert numerics.PERF_COUNTER_IS_MONOTONIC
    trainer_mod._clock()  # compiled (or loaded) before the readings
    last = -math.inf
    for _ in range(200):
        before = time.perf_counter()
        now = trainer_mod._clock()
        after = time.perf_counter()
        assert before <= now <= after and now >= last
        last = now


# ------------------------------------------------------------------------------ the warm-up


def test_the_warm_up_compiles_each_variant_once_and_says_so_only_when_cold(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """warm_up keys the variants on run_episodes' argument types: configs that differ only in values
    (the maze, the budget, N) are one variant, another explorer or batch is another; the notice goes
    to stderr, once, before a compilation the disk cache does not hold, and never to stdout."""
    tiny = make_config("3x3:0", "traditional", max_env_steps=50, learning_starts=8, batch_size=8)
    keys = {
        tuple(numba_typeof(a) for a in trainer_mod._kernel_args(c, 0).args)
        for c in (tiny, make_config("4x4:1", "traditional", max_env_steps=50, learning_starts=8, batch_size=8),
                  tiny.replace(max_env_steps=90))
    }
    assert len(keys) == 1
    other = {tuple(numba_typeof(a) for a in trainer_mod._kernel_args(c, 0).args)
             for c in (tiny.replace(method="combined"), tiny.replace(batch_size=9))}  # fmt: skip
    assert len(other) == 2 and not other & keys
    monkeypatch.setattr(trainer_mod, "_WARMED", set())
    monkeypatch.setattr(trainer_mod, "_WARMED_CONFIGS", set())
    monkeypatch.setattr(trainer_mod, "_ANNOUNCED", False)
    monkeypatch.setattr(trainer_mod, "_in_cache", lambda dispatcher, key: False)
    assert trainer_mod.warm_up([tiny, tiny.replace(max_env_steps=90)]) > 0
    first = capsys.readouterr()
    assert first.out == "" and first.err.count("compiling the training kernels for this CPU, once") == 1
    assert trainer_mod.warm_up([tiny]) == 0.0
    assert capsys.readouterr().err == ""
    assert trainer_mod.compile_notice().endswith("later runs reuse them")


def test_in_cache_reads_the_cache_index_of_the_signature() -> None:
    """_in_cache is True for run_episodes' signature once it is compiled and cached (the tests'
    run above), False for a signature it never saw."""
    tiny = make_config("3x3:0", "traditional", max_env_steps=50, learning_starts=8, batch_size=8)
    train(tiny, 0)
    key = tuple(numba_typeof(a) for a in trainer_mod._kernel_args(tiny, 0).args)
    assert trainer_mod._in_cache(trainer_mod.run_episodes, key)
    assert not trainer_mod._in_cache(trainer_mod.run_episodes, key[:-1])
