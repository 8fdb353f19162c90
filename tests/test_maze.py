"""Tests for paper_repro.env.maze (the §4.1 grid world) and MazeConfig's validation."""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import paper_repro  # noqa: F401  (registers the gymnasium ids)
from paper_repro.core.config import ConfigError, MazeConfig
from paper_repro.env.maze import MazeEnv, generate_layout

PRESETS = {"10x10": (10, 9), "15x15": (15, 27), "20x20": (20, 52)}
UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
MOVES = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1)}


def independent_bfs(obstacles: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> int:
    """Shortest number of 4-neighbour moves from start to goal avoiding obstacles (-1: none)."""
    n = obstacles.shape[0]
    seen = {start: 0}
    queue = deque([start])
    while queue:
        cur = queue.popleft()
        if cur == goal:
            return seen[cur]
        for dr, dc in MOVES.values():
            nb = (cur[0] + dr, cur[1] + dc)
            if 0 <= nb[0] < n and 0 <= nb[1] < n and not obstacles[nb] and nb not in seen:
                seen[nb] = seen[cur] + 1
                queue.append(nb)
    return -1


def seeded_env(size: int = 10, n_obstacles: int = 9, seed: int = 0, **cfg) -> MazeEnv:
    env = MazeEnv(config=MazeConfig(size=size, n_obstacles=n_obstacles, **cfg))
    env.reset(seed=seed)
    return env


def expected_obs(cell: int, size: int) -> np.ndarray:
    r, c = divmod(cell, size)
    return np.array([(r - (size - 1)) / size, (c - (size - 1)) / size], dtype=np.float32)


# --------------------------------------------------------------------------- gymnasium API


@pytest.mark.parametrize("name", list(PRESETS))
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes_for_presets(name: str, render_mode: str | None) -> None:
    env = gym.make(f"paper_repro/Maze-{name}-v0", render_mode=render_mode)
    check_env(env.unwrapped)
    size, n_obstacles = PRESETS[name]
    assert env.unwrapped.config.size == size
    assert env.unwrapped.config.n_obstacles == n_obstacles
    env.close()


@pytest.mark.parametrize("name", list(PRESETS))
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_preset_obstacle_count_and_bfs_path(name: str, seed: int) -> None:
    size, n_obstacles = PRESETS[name]
    env = gym.make(f"paper_repro/Maze-{name}-v0")
    _, info = env.reset(seed=seed)
    layout = env.unwrapped.layout
    assert layout.obstacles.shape == (size, size)
    assert int(layout.obstacles.sum()) == n_obstacles
    assert layout.start == (0, 0) and layout.goal == (size - 1, size - 1)
    assert not layout.obstacles[0, 0] and not layout.obstacles[size - 1, size - 1]
    d = independent_bfs(layout.obstacles, layout.start, layout.goal)
    assert d >= 2 * (size - 1)  # never shorter than the Manhattan distance
    assert layout.shortest_path_length == d
    assert info["shortest_path_length"] == d
    assert info["cell"] == 0


def test_same_seed_same_layout_different_seed_different_layout() -> None:
    a, b, c = seeded_env(seed=11), seeded_env(seed=11), seeded_env(seed=12)
    np.testing.assert_array_equal(a.layout.obstacles, b.layout.obstacles)
    np.testing.assert_array_equal(a.layout.next_cell, b.layout.next_cell)
    assert not np.array_equal(a.layout.obstacles, c.layout.obstacles)
    # 20 seeds give (almost surely) 20 distinct layouts of C(98, 9) possible ones
    layouts = {seeded_env(seed=s).layout.obstacles.tobytes() for s in range(20)}
    assert len(layouts) == 20


def test_reset_without_seed_keeps_layout() -> None:
    env = seeded_env(seed=5)
    obstacles = env.layout.obstacles.copy()
    spl = env.layout.shortest_path_length
    for options in (None, {"random_start": True}, None, {"random_start": False}):
        _, info = env.reset(options=options)
        np.testing.assert_array_equal(env.layout.obstacles, obstacles)
        assert info["shortest_path_length"] == spl
    env.reset(seed=6)
    assert not np.array_equal(env.layout.obstacles, obstacles)


def test_layout_requires_reset() -> None:
    env = MazeEnv()
    with pytest.raises(RuntimeError):
        _ = env.layout


# --------------------------------------------------------------------------- rewards and terminal rules


def find_obstacle_neighbour(env: MazeEnv) -> tuple[int, int]:
    """A free non-goal cell and the action that moves it into an adjacent obstacle."""
    lay, n = env.layout, env.layout.size
    for r in range(n):
        for c in range(n):
            if lay.obstacles[r, c] or (r, c) == lay.goal:
                continue
            for a, (dr, dc) in MOVES.items():
                rr, cc = r + dr, c + dc
                if 0 <= rr < n and 0 <= cc < n and lay.obstacles[rr, cc]:
                    return r * n + c, a
    raise AssertionError("no obstacle next to a free cell")


def test_step_into_obstacle_gives_minus_one_and_terminates() -> None:
    env = seeded_env(seed=3)
    cell, a = find_obstacle_neighbour(env)
    env.cell = cell
    obs, reward, terminated, truncated, info = env.step(a)
    dr, dc = MOVES[a]
    target = cell + dr * env.layout.size + dc
    assert env.layout.obstacles.flat[target]
    assert reward == -1.0
    assert terminated is True and truncated is False
    assert env.cell == target == info["cell"]
    np.testing.assert_array_equal(obs, expected_obs(target, 10))


def test_wall_bump_not_terminal_by_default() -> None:
    env = seeded_env(seed=3)
    assert env.cell == 0
    for a in (UP, LEFT):  # the top-left corner has the wall above and to the left
        obs, reward, terminated, truncated, info = env.step(a)
        assert reward == -1.0
        assert terminated is False and truncated is False
        assert env.cell == 0 == info["cell"]
        np.testing.assert_array_equal(obs, expected_obs(0, 10))
    # bottom-right border of another cell: (9, 0) bumping down / left
    env.cell = 90 if not env.layout.obstacles[9, 0] else 9
    stay = env.cell
    _, reward, terminated, _, _ = env.step(DOWN if stay == 90 else UP)
    assert (reward, terminated, env.cell) == (-1.0, False, stay)


def test_wall_terminal_option_terminates() -> None:
    env = seeded_env(seed=3, wall_terminal=True)
    _, reward, terminated, truncated, _ = env.step(UP)
    assert reward == -1.0 and terminated is True and truncated is False
    assert env.cell == 0


def test_reaching_goal_gives_plus_five_and_terminates() -> None:
    env = seeded_env(seed=3)
    lay = env.layout
    # the goal (9, 9) is reachable, so (8, 9) or (9, 8) is free
    if not lay.obstacles[8, 9]:
        env.cell, a = 89, DOWN
    else:
        env.cell, a = 98, RIGHT
    obs, reward, terminated, truncated, _ = env.step(a)
    assert reward == 5.0 and terminated is True and truncated is False
    assert env.cell == 99
    np.testing.assert_array_equal(obs, np.zeros(2, dtype=np.float32))


def test_ordinary_move_gives_zero() -> None:
    env = seeded_env(seed=3)
    lay, n = env.layout, 10
    found = False
    for cell in range(n * n - 1):
        r, c = divmod(cell, n)
        if lay.obstacles[r, c] or c == n - 1:
            continue
        if not lay.obstacles[r, c + 1] and (r, c + 1) != lay.goal:
            found = True
            break
    assert found
    env.cell = cell
    obs, reward, terminated, truncated, _ = env.step(RIGHT)
    assert reward == 0.0 and terminated is False and truncated is False
    assert env.cell == cell + 1
    np.testing.assert_array_equal(obs, expected_obs(cell + 1, n))


def test_truncation_after_max_episode_steps() -> None:
    env = seeded_env(seed=3)
    assert env.max_episode_steps == env.config.max_episode_steps == 2 * (100 - 9)  # 182
    for _ in range(181):
        _, _, terminated, truncated, _ = env.step(UP)  # bump forever
        assert not terminated and not truncated
    _, reward, terminated, truncated, _ = env.step(UP)
    assert truncated is True and terminated is False and reward == -1.0
    env.reset()
    _, _, _, truncated, _ = env.step(UP)
    assert truncated is False  # the step counter restarts with the episode


def test_observation_is_relative_position() -> None:
    env = seeded_env(size=15, n_obstacles=27, seed=2)
    obs, _ = env.reset()
    assert obs.dtype == np.float32 and obs.shape == (2,)
    np.testing.assert_array_equal(obs, np.array([-14 / 15, -14 / 15], dtype=np.float32))
    table = env.obs_table
    assert table.shape == (225, 2) and table.dtype == np.float32
    for cell in (0, 14, 17, 210, 224):
        np.testing.assert_array_equal(table[cell], expected_obs(cell, 15))
    np.testing.assert_array_equal(env.layout.observation(224), [0.0, 0.0])
    # the returned observation is a copy, not a view of the table
    obs[0] = 99.0
    assert env.obs_table[0, 0] == np.float32(-14 / 15)


# --------------------------------------------------------------------------- render


def test_render_rgb_array_colours() -> None:
    env = MazeEnv(size=10, n_obstacles=9, render_mode="rgb_array")
    env.reset(seed=4)
    scale = 16

    def pixel(img: np.ndarray, r: int, c: int) -> tuple[int, ...]:
        # centre of the cell, away from the grid lines; +1 for the wall border
        return tuple(int(v) for v in img[(r + 1) * scale + scale // 2, (c + 1) * scale + scale // 2])

    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (12 * scale, 12 * scale, 3)
    assert pixel(img, 0, 0) == (220, 0, 0)  # agent: red
    assert pixel(img, 9, 9) == (255, 215, 0)  # goal: yellow
    r, c = map(int, np.argwhere(env.layout.obstacles)[0])
    assert pixel(img, r, c) == (0, 0, 0)  # obstacle: black
    assert pixel(img, -1, 0) == (128, 128, 128)  # wall border: gray
    # move the agent: its new cell is red, the start is white again
    free = [int(x) for x in env.layout.free_cells if x not in (0, 99)]
    env.cell = free[len(free) // 2]
    img = env.render()
    assert pixel(img, *divmod(env.cell, 10)) == (220, 0, 0)
    assert pixel(img, 0, 0) == (255, 255, 255)
    assert MazeEnv(size=10, n_obstacles=9).render() is None


def test_random_start_never_on_obstacle_or_goal() -> None:
    env = seeded_env(size=5, n_obstacles=2, seed=0)
    lay = env.layout
    allowed = {int(c) for c in lay.free_cells} - {lay.goal_cell}
    assert len(allowed) == 25 - 2 - 1
    seen = set()
    for _ in range(2000):
        obs, info = env.reset(options={"random_start": True})
        assert info["cell"] == env.cell
        assert env.cell in allowed
        np.testing.assert_array_equal(obs, expected_obs(env.cell, 5))
        seen.add(env.cell)
    assert seen == allowed  # every allowed cell is drawn (22 cells, 2000 draws)


# --------------------------------------------------------------------------- MazeConfig validation


@pytest.mark.parametrize("size", [1, 0, -3, 2.5, True])
def test_maze_config_rejects_bad_size(size) -> None:
    with pytest.raises(ConfigError):
        MazeConfig(size=size, n_obstacles=0)


@pytest.mark.parametrize(
    ("size", "ok", "bad"),
    [(2, 1, 2), (3, 4, 5), (10, 81, 82), (20, 361, 362)],  # at most size^2 - (2*size - 1)
)
def test_maze_config_obstacle_limits(size: int, ok: int, bad: int) -> None:
    assert MazeConfig(size=size, n_obstacles=ok).free_cells == size * size - ok
    with pytest.raises(ConfigError):
        MazeConfig(size=size, n_obstacles=bad)
    with pytest.raises(ConfigError):
        MazeConfig(size=size, n_obstacles=size * size)
    with pytest.raises(ConfigError):
        MazeConfig(size=size, n_obstacles=-1)


def test_maze_config_rejects_bad_rewards_and_factor() -> None:
    with pytest.raises(ConfigError):
        MazeConfig(reward_goal=float("nan"))
    with pytest.raises(ConfigError):
        MazeConfig(reward_wall=float("inf"))
    with pytest.raises(ConfigError):
        MazeConfig(max_steps_factor=0)
    assert MazeConfig(max_steps_factor=0.5).max_episode_steps == round(0.5 * 91)


def test_env_constructor_arguments() -> None:
    with pytest.raises(ValueError):
        MazeEnv(size=5, config=MazeConfig())
    with pytest.raises(ValueError):
        MazeEnv(render_mode="human")
    env = MazeEnv(size=5, n_obstacles=2)
    assert (env.config.size, env.config.n_obstacles) == (5, 2)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(4)


# --------------------------------------------------------------------------- property test


@st.composite
def maze_cases(draw):
    size = draw(st.integers(2, 12))
    max_solvable = size * size - (2 * size - 1)
    top = min(int(0.3 * size * size), max_solvable)
    n_obstacles = draw(st.integers(0, top))
    seed = draw(st.integers(0, 2**31 - 1))
    actions = draw(st.lists(st.integers(0, 3), min_size=1, max_size=80))
    return size, n_obstacles, seed, actions


@settings(max_examples=60, deadline=None)
@given(maze_cases())
def test_property_layout_and_walk(case) -> None:
    size, n_obstacles, seed, actions = case
    env = MazeEnv(config=MazeConfig(size=size, n_obstacles=n_obstacles))
    env.reset(seed=seed)
    lay = env.layout
    assert int(lay.obstacles.sum()) == n_obstacles
    d = independent_bfs(lay.obstacles, lay.start, lay.goal)
    assert d >= 0 and d == lay.shortest_path_length
    for a in actions:
        prev = env.cell
        obs, _, terminated, truncated, _ = env.step(a)
        assert 0 <= env.cell < size * size
        r, c = divmod(env.cell, size)
        pr, pc = divmod(prev, size)
        assert abs(r - pr) + abs(c - pc) <= 1  # one move at most
        if lay.obstacles[r, c]:
            assert terminated
        np.testing.assert_array_equal(obs, expected_obs(env.cell, size))
        if terminated or truncated:
            env.reset(options={"random_start": True})
            assert not lay.obstacles.flat[env.cell] and env.cell != lay.goal_cell


def test_generate_layout_is_a_function_of_the_stream() -> None:
    cfg = MazeConfig(size=8, n_obstacles=6)
    a = generate_layout(cfg, np.random.default_rng(123))
    b = generate_layout(cfg, np.random.default_rng(123))
    np.testing.assert_array_equal(a.obstacles, b.obstacles)
    # move table: from the start, up and left bump (stay in cell 0), right goes to cell 1
    assert a.next_cell[0, UP] == 0 and a.next_cell[0, LEFT] == 0
    assert a.next_cell[0, RIGHT] == 1 and a.next_cell[0, DOWN] == 8
