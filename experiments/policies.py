"""What the trained agents do: final greedy paths, and which runs solved their maze how fast.

Per maze, from stored runs only:

* the final greedy path from the start of the traditional and the combined method, on the seed
  whose traditional time to solve is the median (lower median for an even number of seeds; time
  to solve = ``solved_time_s`` if solved, else the run's whole ``wall_time_s``). The greedy
  actions are recomputed from the stored final weights (``final_state["eval_net"]``) and traced
  with the solved check's rules; a path that does not arrive is marked where it bumps a wall,
  hits an obstacle or loops;
* a seeds x methods grid (traditional, lazy, no repetition, combined): each cell marked solved
  (✓) or not (✗) and coloured by the gradient updates to solve (``solved_updates`` if solved,
  else all the run's ``updates``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.agent.policy import Trace, greedy_actions, greedy_trace, run_layout
from paper_repro.core.config import METHODS
from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, describe_trace, draw_maze, draw_trace, figure
from paper_repro.scripts import cli_main
from paper_repro.store.result import RunResult
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.measures import time_to_solve

NAME = "policies"
CLAIMS: list[str] = []

PATH_METHODS = ("traditional", "combined")


def median_seed(runs: list[RunResult | None], time: Callable[[RunResult], float] = time_to_solve) -> int:
    """The seed whose ``time`` to solve is the (lower) median over the runs that exist; ties go to
    the first seed. The figures pass the modelled time, which does not move between reruns."""
    ok = sorted((time(r), r.seed) for r in runs if r is not None)
    if not ok:
        raise ValueError("no stored run to pick a median seed from")
    return ok[(len(ok) - 1) // 2][1]


def updates_to_solve(r: RunResult) -> int:
    c = r.counters
    return int(c["updates"] if c["solved_updates"] is None else c["solved_updates"])


def final_trace(r: RunResult) -> Trace:
    """The greedy path from the start of a run's final network, on the run's own layout."""
    layout = run_layout(r.config.maze, r.seed)
    return greedy_trace(layout, greedy_actions(r.config, r.final_state["eval_net"], layout))


def runs_of(ctx: Context, maze: str) -> dict[str, list[RunResult | None]]:
    return {m: ctx.arm(m, maze) for m in METHODS}


def maze_data(ctx: Context, maze: str) -> dict[str, Any]:
    """What one row of the figure draws: the median seed's layout and traces, and the grid."""
    runs = runs_of(ctx, maze)
    seed = median_seed(runs["traditional"], lambda r: ctx.modelled(r, "solved"))
    row = list(ctx.protocol.seeds_for(maze)).index(seed)
    paths = {}
    for m in PATH_METHODS:
        r = runs[m][row]
        paths[m] = None if r is None else final_trace(r)
    shape = (len(ctx.protocol.seeds_for(maze)), len(METHODS))
    solved, updates = np.zeros(shape, dtype=bool), np.full(shape, np.nan)
    for j, m in enumerate(METHODS):
        for i, r in enumerate(runs[m]):
            if r is not None:
                solved[i, j] = bool(r.counters["solved"])
                updates[i, j] = updates_to_solve(r)
    first = next(r for r in runs["traditional"] if r is not None)
    return {
        "maze": maze,
        "seed": seed,
        "layout": run_layout(first.config.maze, seed),
        "paths": paths,
        "solved": solved,
        "updates": updates,
    }


def measure(ctx: Context) -> list[Measurement]:
    return []


def draw(ctx: Context) -> list[Path]:
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    mazes = list(ctx.protocol.mazes)
    fig, axes = figure(3, len(mazes), width=3.3, height=3.4)
    for k, maze in enumerate(mazes):
        d = maze_data(ctx, maze)
        seeds = list(ctx.protocol.seeds_for(maze))
        layout = d["layout"]
        for j, m in enumerate(PATH_METHODS):
            ax = axes[k, j]
            draw_maze(ax, layout)
            trace = d["paths"][m]
            how = "run failed" if trace is None else describe_trace(trace, layout.shortest_path_length)
            if trace is not None:
                draw_trace(ax, layout, trace, METHOD_COLORS[m])
            ax.set_title(f"{maze}, {METHOD_LABELS[m]}, seed {d['seed']}\n{how}", fontsize=8.5)
        ax = axes[k, 2]
        u = d["updates"]
        finite = u[np.isfinite(u)]
        lo, hi = (max(finite.min(), 1), max(finite.max(), 2)) if finite.size else (1, 2)
        im = ax.imshow(u, cmap="viridis_r", norm=LogNorm(lo, hi), aspect="auto")
        for (i, j), ok in np.ndenumerate(d["solved"]):
            if np.isnan(u[i, j]):
                continue  # the run failed: left blank
            r, g, b, _ = im.cmap(im.norm(u[i, j]))
            dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
            ax.text(
                j, i, "✓" if ok else "✗", ha="center", va="center", fontsize=11, color="w" if dark else "k"
            )
        ax.add_patch(
            Rectangle((-0.5, seeds.index(d["seed"]) - 0.5), len(METHODS), 1, fill=False, ec="k", lw=1.5)
        )
        ax.set_xticks(range(len(METHODS)), [METHOD_LABELS[m].replace(" ", "\n", 1) for m in METHODS])
        ticks = range(0, len(seeds), 1 if len(seeds) <= 12 else 10)
        ax.set_yticks(list(ticks), [f"seed {seeds[i]}" for i in ticks])
        ax.tick_params(labelsize=7)
        ax.grid(False)
        ax.set_title(f"{maze}: solved ✓ / not ✗ (box: median seed)", fontsize=8.5)
        fig.colorbar(im, ax=ax, label="updates to solve (all updates if unsolved)", shrink=0.9)
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
