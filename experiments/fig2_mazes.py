"""Fig 2 / §4.1: the three maze environments (seed 0's layouts, as every method trains on them).

Each maze is the env's own ``rgb_array`` rendering (red agent at the start, yellow goal, gray wall,
black obstacles) with one BFS-shortest path from start to goal drawn over it; the obstacle count
and the path length in the titles are computed from the layout.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.agent.policy import run_env
from paper_repro.core.config import make_config
from paper_repro.env.maze import shortest_path
from paper_repro.plotting import draw_maze, figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "fig2_mazes"
CLAIMS: list[str] = []

SEED = 0


def maze_picture(maze: str, seed: int = SEED) -> dict[str, Any]:
    """What one panel shows: the rendered image, the layout, its obstacle count and a shortest path."""
    env = run_env(make_config(maze).maze, seed, render_mode="rgb_array")
    layout = env.layout
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    return {
        "maze": maze,
        "layout": layout,
        "image": env.render(),
        "n_obstacles": int(np.count_nonzero(layout.obstacles)),
        "path": path,
        "path_length": len(path) - 1,
    }


def measure(ctx: Context) -> list[Measurement]:
    return []


def draw(ctx: Context) -> list[Path]:
    mazes = list(ctx.protocol.mazes)
    fig, axes = figure(len(mazes), 1, width=3.0, height=3.2)
    for ax, maze in zip(axes[0], mazes, strict=True):
        p = maze_picture(maze)
        draw_maze(ax, p["layout"], image=p["image"])
        rows, cols = np.array(p["path"]).T
        ax.plot(cols, rows, "-", color="tab:blue", lw=1.8, alpha=0.8, solid_capstyle="round")
        ax.set_title(f"{maze}: {p['n_obstacles']} obstacles\nshortest path {p['path_length']} moves")
    fig.suptitle(
        f"Fig 2: the maze environments (layouts of seed {SEED}; blue: a BFS-shortest path)", fontsize=10
    )
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
