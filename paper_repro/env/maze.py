"""The grid maze of §4.1 (Fig 1/2) as a Gymnasium environment.

The agent (red) starts in the top-left corner, the goal (yellow) is the bottom-right corner,
obstacles (black) are placed at random from the env's ``np_random`` with a path from start to goal
guaranteed by breadth-first search, and the gray border is the wall. A layout is drawn at
``reset(seed=...)`` and kept for every later ``reset()`` without a seed, so a training run sees one
maze and runs with the same seed see the same maze whatever the method (paired comparisons).

Observation: (agent - goal) / size as float32 (A6, Morvan's relative position). Actions:
0 up, 1 down, 2 left, 3 right. Rewards and terminal rules come from :class:`MazeConfig`; a move
into the wall (or into an obstacle when obstacles are not terminal) leaves the agent in place.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from paper_repro.core.config import MAZE_PRESETS, ConfigError, MazeConfig

__all__ = ["ACTIONS", "Layout", "MazeEnv", "bfs_distances", "generate_layout", "shortest_path"]

#: (row, col) displacement of each action.
ACTIONS: np.ndarray = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)], dtype=np.int64)
ACTION_NAMES = ("up", "down", "left", "right")

#: Outcome codes of one move, used by :meth:`Layout.transition`.
MOVE, WALL, OBSTACLE, GOAL = 0, 1, 2, 3

_MAX_LAYOUT_ATTEMPTS = 1000


def bfs_distances(obstacles: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Shortest number of moves from ``source`` to every cell (-1 where unreachable)."""
    n = obstacles.shape[0]
    dist = np.full(obstacles.shape, -1, dtype=np.int64)
    dist[source] = 0
    queue = deque([source])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ACTIONS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n and 0 <= cc < n and not obstacles[rr, cc] and dist[rr, cc] < 0:
                dist[rr, cc] = dist[r, c] + 1
                queue.append((rr, cc))
    return dist


def shortest_path(
    obstacles: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> list[tuple[int, int]]:
    """One BFS-shortest path as its cells, ``start`` first and ``goal`` last ([] if unreachable).

    Walks from ``start`` to a neighbour one move closer to ``goal`` each step (distances from
    :func:`bfs_distances` of the goal); ties go to the first action in ``ACTIONS`` order."""
    n = obstacles.shape[0]
    dist = bfs_distances(obstacles, goal)
    if dist[start] < 0:
        return []
    path = [start]
    r, c = start
    while (r, c) != goal:
        for dr, dc in ACTIONS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n and 0 <= cc < n and dist[rr, cc] == dist[r, c] - 1:
                r, c = int(rr), int(cc)
                break
        path.append((r, c))
    return path


@dataclass(frozen=True)
class Layout:
    """One maze: which cells are obstacles, where start and goal are, and its move table.

    Cells are numbered ``row * size + col``. ``next_cell[cell, action]`` and
    ``outcome[cell, action]`` tabulate the deterministic dynamics.
    """

    size: int
    obstacles: np.ndarray
    start: tuple[int, int]
    goal: tuple[int, int]
    shortest_path_length: int
    next_cell: np.ndarray
    outcome: np.ndarray

    @property
    def start_cell(self) -> int:
        return self.start[0] * self.size + self.start[1]

    @property
    def goal_cell(self) -> int:
        return self.goal[0] * self.size + self.goal[1]

    @property
    def free_cells(self) -> np.ndarray:
        """Indices of the cells an agent may stand on (obstacles excluded, goal included)."""
        return np.flatnonzero(~self.obstacles.ravel())

    def observation(self, cells: np.ndarray | int) -> np.ndarray:
        """(agent - goal) / size for one cell index or an array of them."""
        cells = np.asarray(cells)
        rows, cols = np.divmod(cells, self.size)
        obs = np.stack([rows - self.goal[0], cols - self.goal[1]], axis=-1) / self.size
        return obs.astype(np.float32)


def generate_layout(config: MazeConfig, rng: np.random.Generator) -> Layout:
    """Draw obstacles uniformly among the non-corner cells until BFS finds a path."""
    n = config.size
    start, goal = (0, 0), (n - 1, n - 1)
    candidates = np.array([i for i in range(n * n) if i not in (0, n * n - 1)])
    for _ in range(_MAX_LAYOUT_ATTEMPTS):
        obstacles = np.zeros(n * n, dtype=bool)
        obstacles[rng.choice(candidates, size=config.n_obstacles, replace=False)] = True
        obstacles = obstacles.reshape(n, n)
        dist = bfs_distances(obstacles, start)
        if dist[goal] >= 0:
            break
    else:
        raise ConfigError(
            f"could not place {config.n_obstacles} obstacles in a {n}x{n} maze with a path from "
            f"start to goal in {_MAX_LAYOUT_ATTEMPTS} attempts; use fewer obstacles"
        )
    next_cell = np.empty((n * n, 4), dtype=np.int64)
    outcome = np.empty((n * n, 4), dtype=np.int64)
    for cell in range(n * n):
        r, c = divmod(cell, n)
        for a, (dr, dc) in enumerate(ACTIONS):
            rr, cc = r + dr, c + dc
            if not (0 <= rr < n and 0 <= cc < n):
                next_cell[cell, a], outcome[cell, a] = cell, WALL
            elif obstacles[rr, cc]:
                next_cell[cell, a], outcome[cell, a] = rr * n + cc, OBSTACLE
            elif (rr, cc) == goal:
                next_cell[cell, a], outcome[cell, a] = rr * n + cc, GOAL
            else:
                next_cell[cell, a], outcome[cell, a] = rr * n + cc, MOVE
    next_cell.setflags(write=False)
    outcome.setflags(write=False)
    obstacles.setflags(write=False)
    return Layout(n, obstacles, start, goal, int(dist[goal]), next_cell, outcome)


class MazeEnv(gym.Env[np.ndarray, np.int64]):
    """The paper's maze. ``MazeEnv(size=15, n_obstacles=27)`` or ``MazeEnv(config=MazeConfig(...))``.

    ``reset(options={"random_start": True})`` starts the episode on a uniformly drawn free
    non-goal cell (exploring starts, A18); the default is the fixed start corner.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        size: int | None = None,
        n_obstacles: int | None = None,
        *,
        config: MazeConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        if config is None:
            kwargs: dict[str, Any] = {}
            if size is not None:
                kwargs["size"] = size
            if n_obstacles is not None:
                kwargs["n_obstacles"] = n_obstacles
            config = MazeConfig(**kwargs)
        elif size is not None or n_obstacles is not None:
            raise ValueError("pass either config or size/n_obstacles, not both")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unsupported render_mode {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(4)
        self.max_episode_steps = config.max_episode_steps
        self._layout: Layout | None = None
        self._obs_table: np.ndarray | None = None
        # the layout's move tables as nested Python lists, for step(): indexing a list is several
        # times cheaper than indexing a numpy array for one element, and step() runs every env step
        self._outcome_rows: list[list[int]] = []
        self._next_rows: list[list[int]] = []
        self.cell = 0
        self.elapsed = 0
        c = config
        # reward and terminal flag by outcome code (MOVE, WALL, OBSTACLE, GOAL)
        self._reward = (c.reward_step, c.reward_wall, c.reward_obstacle, c.reward_goal)
        self._terminal = (False, c.wall_terminal, c.obstacle_terminal, True)

    @property
    def layout(self) -> Layout:
        if self._layout is None:
            raise RuntimeError("call reset() before using the layout")
        return self._layout

    @property
    def obs_table(self) -> np.ndarray:
        """Observation of every cell, shape (size*size, 2)."""
        if self._obs_table is None:
            raise RuntimeError("call reset() before using the layout")
        return self._obs_table

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None or self._layout is None:
            self._layout = generate_layout(self.config, self.np_random)
            self._obs_table = self._layout.observation(np.arange(self.config.size**2))
            self._starts = np.setdiff1d(self._layout.free_cells, [self._layout.goal_cell])
            self._outcome_rows = self._layout.outcome.tolist()
            self._next_rows = self._layout.next_cell.tolist()
        if options and options.get("random_start"):
            # = int(np_random.choice(starts)), same draw, without choice()'s argument handling
            self.cell = int(self._starts[self.np_random.integers(len(self._starts))])
        else:
            self.cell = self.layout.start_cell
        self.elapsed = 0
        return self._obs_table[self.cell].copy(), {
            "shortest_path_length": self.layout.shortest_path_length,
            "cell": self.cell,
        }

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._layout is None:
            raise RuntimeError("call reset() before using the layout")
        a = int(action)
        if not 0 <= a < 4:
            raise ValueError(f"invalid action {action!r}")
        code = self._outcome_rows[self.cell][a]  # = layout.outcome[cell, a]
        if code == MOVE or code == GOAL or (code == OBSTACLE and self._terminal[OBSTACLE]):
            self.cell = self._next_rows[self.cell][a]  # = layout.next_cell[cell, a]
        self.elapsed += 1
        terminated = self._terminal[code]
        truncated = (not terminated) and self.elapsed >= self.max_episode_steps
        return (
            self._obs_table[self.cell].copy(),
            self._reward[code],
            terminated,
            truncated,
            {"cell": self.cell},
        )

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return render_layout(self.layout, self.cell)


def render_layout(layout: Layout, agent_cell: int | None = None, scale: int = 16) -> np.ndarray:
    """Fig 1/2's picture: gray wall border, black obstacles, yellow goal, red agent."""
    n = layout.size
    img = np.full((n + 2, n + 2, 3), 128, dtype=np.uint8)  # gray wall border
    img[1:-1, 1:-1] = 255
    img[1:-1, 1:-1][layout.obstacles] = 0
    img[layout.goal[0] + 1, layout.goal[1] + 1] = (255, 215, 0)
    cell = layout.start_cell if agent_cell is None else agent_cell
    r, c = divmod(cell, n)
    img[r + 1, c + 1] = (220, 0, 0)
    img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
    img[::scale, :] = 200  # grid lines
    img[:, ::scale] = 200
    return img


def _register() -> None:
    for name, (size, n_obstacles) in MAZE_PRESETS.items():
        env_id = f"paper_repro/Maze-{name}-v0"
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="paper_repro.env.maze:MazeEnv",
                kwargs={"size": size, "n_obstacles": n_obstacles},
            )


_register()
