"""Figs 1-3, the policies figure and the training animation: the data they draw.

Hand-made layouts go through the real move table: ``generate_layout`` with a stub generator
that places the obstacles we choose.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from paper_repro.agent.exploration import NoRepetition
from paper_repro.agent.policy import greedy_actions, greedy_trace, run_layout
from paper_repro.agent.qnet import build_mlp, init_params, q_table
from paper_repro.agent.trainer import greedy_path, train
from paper_repro.core.config import ConfigError, MazeConfig, make_config
from paper_repro.env.maze import bfs_distances, generate_layout, render_layout, shortest_path
from paper_repro.experiments import load_experiment
from paper_repro.store.result import RunResult
from paper_repro.study.context import Context
from paper_repro.study.scales import Protocol

UP, DOWN, LEFT, RIGHT = range(4)


class _Placed:
    """Stands in for the generator: ``choice`` returns the obstacle cells we picked."""

    def __init__(self, cells: list[int]) -> None:
        self.cells = np.array(cells)

    def choice(self, a: np.ndarray, size: int, replace: bool) -> np.ndarray:
        assert size == len(self.cells) and set(self.cells) <= set(a.tolist())
        return self.cells


def hand_layout(size: int, obstacles: list[int]):
    return generate_layout(MazeConfig(size=size, n_obstacles=len(obstacles)), _Placed(obstacles))  # type: ignore[arg-type]


# 4x4, obstacles at (1,1) and (1,2):   S . . .
#                                       . X X .
#                                       . . . .
#                                       . . . G
LAYOUT4 = hand_layout(4, [5, 6])


# -- shortest_path ----------------------------------------------------------------------------------
def test_shortest_path_on_a_hand_made_layout() -> None:
    # 3x3 with obstacles at (0,1) and (1,1): the only way is down, down, right, right
    lay = hand_layout(3, [1, 4])
    assert shortest_path(lay.obstacles, lay.start, lay.goal) == [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2)]
    # ties go to the first action in ACTIONS order (up, down, left, right): down before right
    path = shortest_path(LAYOUT4.obstacles, LAYOUT4.start, LAYOUT4.goal)
    assert path == [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (3, 3)]
    assert len(path) - 1 == LAYOUT4.shortest_path_length == bfs_distances(LAYOUT4.obstacles, (0, 0))[3, 3]
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 1] = blocked[1, 0] = True
    assert shortest_path(blocked, (0, 0), (2, 2)) == []


@pytest.mark.parametrize(("maze", "seed"), [("10x10", 0), ("15x15", 3), ("20x20", 7)])
def test_shortest_path_is_a_free_path_of_bfs_length(maze: str, seed: int) -> None:
    lay = run_layout(make_config(maze).maze, seed)
    path = shortest_path(lay.obstacles, lay.start, lay.goal)
    assert path[0] == lay.start and path[-1] == lay.goal and len(path) - 1 == lay.shortest_path_length
    for (r, c), (rr, cc) in itertools.pairwise(path):
        assert abs(r - rr) + abs(c - cc) == 1 and not lay.obstacles[rr, cc]


# -- q_table ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("hidden", [(10, 10), (10,), (64, 64)])
def test_q_table_matches_the_torch_module(hidden: tuple[int, ...]) -> None:
    module = build_mlp(hidden, "morvan", torch.Generator().manual_seed(3))
    flat = init_params(hidden, "morvan", torch.Generator().manual_seed(3))  # final_state["eval_net"] layout
    obs = np.random.default_rng(0).uniform(-1, 1, size=(50, 2))
    with torch.no_grad():
        expected = module(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(q_table(flat.tolist(), hidden, obs), expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="parameters"):
        q_table(flat[:-1], hidden, obs)


# -- greedy_trace -------------------------------------------------------------------------------------
def _greedy(default: int, **cells: int) -> np.ndarray:
    g = np.full(16, default)
    for k, a in cells.items():
        g[int(k[1:])] = a
    return g


@pytest.mark.parametrize(
    ("greedy", "end", "cells", "end_cell"),
    [
        (_greedy(RIGHT, c3=DOWN, c7=DOWN, c11=DOWN), "goal", (0, 1, 2, 3, 7, 11), 15),
        (_greedy(UP), "wall", (0,), 0),
        (_greedy(RIGHT, c1=DOWN), "obstacle", (0, 1), 5),
        (_greedy(RIGHT, c1=LEFT), "loop", (0, 1), 0),
    ],
)
def test_greedy_trace_endings_on_a_hand_made_layout(
    greedy: np.ndarray, end: str, cells: tuple[int, ...], end_cell: int
) -> None:
    t = greedy_trace(LAYOUT4, greedy)
    assert (t.end, t.cells, t.end_cell, t.moves) == (end, cells, end_cell, len(cells))
    assert t.actions == tuple(int(greedy[c]) for c in cells)
    # the same verdict as the trainer's solved check
    lay = LAYOUT4
    path = greedy_path(lay.next_cell, lay.obstacles.ravel(), lay.start_cell, lay.goal_cell, greedy.astype(np.int64))
    assert path == (t.moves if end == "goal" else -1)


def test_greedy_trace_too_long_and_bad_input() -> None:
    t = greedy_trace(LAYOUT4, _greedy(RIGHT, c3=DOWN, c7=DOWN, c11=DOWN), max_steps=2)
    assert (t.end, t.cells, t.moves) == ("too long", (0, 1, 2), 2)
    with pytest.raises(ValueError, match="one greedy action per cell"):
        greedy_trace(LAYOUT4, [0] * 15)


# -- the recording for the animation ------------------------------------------------------------------
def test_recording_the_policy_does_not_change_the_run() -> None:
    base = make_config("6x6:3", "traditional", max_env_steps=1500, learning_starts=50)
    plain, rec = train(base, 4), train(base.replace(record_policy_every=3), 4)
    assert "policy_episodes" not in plain.final_state
    assert rec.final_state["eval_net"] == plain.final_state["eval_net"]
    for k, v in plain.episodes.items():
        if k not in ("wall_time_s", "eval_time_s"):
            assert rec.episodes[k] == pytest.approx(v, nan_ok=True), k
    eps = rec.final_state["policy_episodes"]
    n = rec.counters["episodes"]
    assert eps == list(range(3, n + 1, 3)) and len(rec.final_state["policy_greedy"]) == len(eps)
    layout = run_layout(base.maze, 4)
    for ep, greedy in zip(eps, rec.final_state["policy_greedy"], strict=True):
        assert len(greedy) == 36 and set(greedy) <= {0, 1, 2, 3}
        t = greedy_trace(layout, greedy)  # agrees with the trainer's own path length that episode
        assert rec.episodes["path_length"][ep - 1] == (t.moves if t.end == "goal" else -1)
    back = RunResult.from_dict(rec.to_dict())
    assert back.final_state["policy_greedy"] == rec.final_state["policy_greedy"]
    with pytest.raises(ConfigError, match="record_policy_every"):
        base.replace(record_policy_every=-1)


# -- Fig 1 --------------------------------------------------------------------------------------------
def test_fig1_forbidden_action_is_the_one_the_explorer_rejects() -> None:
    fig1 = load_experiment("fig1_repetition_example")
    layout = run_layout(make_config("10x10").maze, 0)
    ex = fig1.example(layout)
    cell, prev = ex["cell"], ex["prev_cell"]
    assert layout.next_cell[prev, RIGHT] == cell and ex["on_shortest_path"]  # the agent moved right
    assert ex["forbidden"] == [LEFT] and layout.next_cell[cell, LEFT] == prev  # left leads back
    assert sorted(ex["allowed"] + ex["forbidden"]) == [0, 1, 2, 3]
    explorer = NoRepetition(layout.next_cell, "back")
    for d in ex["actions"]:
        assert d["forbidden"] == explorer.forbidden(cell, prev, d["action"])
        assert d["next_cell"] == layout.next_cell[cell, d["action"]]
    # and Algorithm 2 really never lets the forbidden action through, and lets all the others
    rng = np.random.default_rng(0)
    drawn = {explorer.draw(rng, cell, prev) for _ in range(400)}
    assert drawn == set(ex["allowed"])
    assert "obstacle" in {d["outcome"] for d in ex["actions"]}  # preferred: a cell beside an obstacle


def test_fig1_prefers_a_cell_beside_an_obstacle_on_the_path() -> None:
    ex = load_experiment("fig1_repetition_example").example(LAYOUT4)
    # the path goes down to (3,0), then right; no cell along it touches an obstacle, (3,2) touches
    # the goal, so the first right move on the path, (3,0) -> (3,1), is the one shown
    assert (ex["prev_cell"], ex["cell"], ex["forbidden"]) == (12, 13, [LEFT])


# -- Fig 2 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("maze", "count"), [("10x10", 9), ("15x15", 27), ("20x20", 52)])
def test_fig2_panel_data(maze: str, count: int) -> None:
    p = load_experiment("fig2_mazes").maze_picture(maze)
    layout = p["layout"]
    assert p["n_obstacles"] == count == int(layout.obstacles.sum())
    assert p["path_length"] == layout.shortest_path_length and p["path"][0] == layout.start
    assert layout.shortest_path_length == run_layout(make_config(maze).maze, 0).shortest_path_length
    np.testing.assert_array_equal(p["image"], render_layout(layout, layout.start_cell))


# -- Fig 3 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("hidden", "units", "params"), [((10, 10), [2, 10, 10, 4], 184), ((64, 64), [2, 64, 64, 4], 4612)]
)
def test_fig3_reads_the_network(hidden: tuple[int, ...], units: list[int], params: int) -> None:
    fig3 = load_experiment("fig3_network")
    config = make_config("10x10", hidden=hidden)
    net = fig3.network(config)
    assert net["units"] == units and net["params"] == params
    assert [layer["shape"] for layer in net["layers"]] == list(itertools.pairwise(units))
    assert [layer["activation"] for layer in net["layers"]] == ["ReLU"] * (len(units) - 2) + [None]
    assert params == sum(p.numel() for p in build_mlp(hidden, "morvan", torch.Generator()).parameters())


# -- policies and the animation, end to end on a tiny protocol ---------------------------------------
TINY = Protocol("tiny", (0, 1, 2), ("10x10",), (1,), (("max_env_steps", 3000), ("min_episodes", 20)))


@pytest.fixture(scope="module")
def tiny_ctx(tmp_path_factory: pytest.TempPathFactory) -> Context:
    out = tmp_path_factory.mktemp("figs")
    sweep = {"results_dir": out / "results", "workers": 1, "executor": None, "scheduler": None,
             "progress": False}  # fmt: skip
    return Context(TINY, sweep, figures_dir=out / "figures")


def _fake(seed: int, solved: bool, time_s: float, updates: int = 10, solved_updates: int | None = None):
    counters = {"solved": solved, "solved_time_s": time_s if solved else None, "wall_time_s": time_s + 1,
                "updates": updates, "solved_updates": solved_updates}  # fmt: skip
    return RunResult(make_config("10x10"), seed, counters)


def test_median_seed_and_updates_to_solve() -> None:
    pol = load_experiment("policies")
    runs = [_fake(0, True, 5.0), _fake(1, False, 1.0), None, _fake(3, True, 3.0), _fake(4, True, 9.0)]
    # times to solve 5, 2 (unsolved: whole wall time), 3, 9 -> lower median 3 -> seed 3
    assert pol.median_seed(runs) == 3
    assert pol.median_seed(runs[:2]) == 1  # times 5 and 2: the lower one
    assert pol.updates_to_solve(_fake(0, True, 1.0, updates=50, solved_updates=0)) == 0  # 0 is a count
    assert pol.updates_to_solve(_fake(0, False, 1.0, updates=50)) == 50


def test_policies_data_from_stored_runs(tiny_ctx: Context) -> None:
    pol = load_experiment("policies")
    d = pol.maze_data(tiny_ctx, "10x10")
    trad = tiny_ctx.by_seed("traditional", "10x10")
    times = [tiny_ctx.modelled(r, "solved") for r in trad]
    assert times[list(TINY.seeds).index(d["seed"])] == sorted(times)[1]  # the median of three
    for m in pol.PATH_METHODS:
        r = tiny_ctx.arm(m, "10x10")[
            TINY.seeds.index(d["seed"])
        ]
        t = d["paths"][m]
        final = r.counters["final_path_length"]  # the trainer's own last solved check
        assert (t.moves if t.end == "goal" else -1) == final
    for j, m in enumerate(("traditional", "lazy", "norep", "combined")):
        for i, r in enumerate(tiny_ctx.arm(m, "10x10")):
            c = r.counters
            assert d["solved"][i, j] == c["solved"]
            assert d["updates"][i, j] == (c["solved_updates"] if c["solved"] else c["updates"])
    paths = pol.draw(tiny_ctx)
    assert {p.suffix for p in paths} == {".png", ".pdf"} and all(p.stat().st_size > 0 for p in paths)


def test_animation_frames_come_from_the_recorded_run(
    tiny_ctx: Context, monkeypatch: pytest.MonkeyPatch
) -> None:
    anim = load_experiment("training_animation")
    monkeypatch.setitem(tiny_ctx.options, "record_policy_every", 4)
    monkeypatch.setattr(anim, "MAX_FRAMES", 5)
    assert anim.animation_maze(tiny_ctx) == "10x10"  # no 20x20 in the protocol: the largest maze
    r, why = anim.recorded_run(tiny_ctx)
    assert r.config.record_policy_every == 4 and r.config.method == "combined"
    plain = tiny_ctx.arm("combined", "10x10")
    same = plain[TINY.seeds.index(r.seed)]
    solved = [p.seed for p in plain if p.counters["solved"]]
    assert r.seed == (solved[0] if solved else load_experiment("policies").median_seed(
        tiny_ctx.by_seed("traditional", "10x10"), lambda x: tiny_ctx.modelled(x, "solved")))  # fmt: skip
    assert r.final_state["eval_net"] == same.final_state["eval_net"]  # recording changes nothing
    fr = anim.frames(r)
    eps = [f["episode"] for f in fr]
    assert len(fr) <= 5 and eps == sorted(set(eps)) and eps[-1] == r.counters["episodes"]
    assert set(eps[:-1]) <= set(r.final_state["policy_episodes"])
    assert fr[-1]["trace"] == load_experiment("policies").final_trace(same)  # last frame = final net
    layout = run_layout(r.config.maze, r.seed)
    for f in fr:
        assert f["trace"] == greedy_trace(layout, _snapshot(r, f["episode"], layout))
    paths = anim.draw(tiny_ctx)
    assert {p.suffix for p in paths} == {".gif", ".png", ".pdf"} and all(p.stat().st_size > 0 for p in paths)
    assert why


def _snapshot(r: RunResult, episode: int, layout) -> np.ndarray:
    st = r.final_state
    if episode in st["policy_episodes"]:
        return np.array(st["policy_greedy"][st["policy_episodes"].index(episode)])
    return greedy_actions(r.config, st["eval_net"], layout)


def test_fig3_draws_the_ablation_nets_the_project_runs(tiny_ctx: Context) -> None:
    fig3 = load_experiment("fig3_network")
    nets = {name: c.hidden for name, c in fig3.ablation_configs(tiny_ctx).items()}
    variants = load_experiment("ablations").VARIANTS
    assert nets == {k: v[1]["hidden"] for k, v in variants.items() if "hidden" in v[1]}
    assert (64, 64) in nets.values()
