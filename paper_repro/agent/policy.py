"""What a trained agent does: its greedy path from the start, traced on the maze's move table.

``greedy_trace(layout, greedy_actions)`` follows the greedy action of every cell from the start
and says how the path ends, with the rules of the solved check
(``trainer.greedy_path``): ``goal``; ``wall`` (the move bumps the border and stays put); ``obstacle`` (the
move enters an obstacle, which ends an episode, A5); ``loop`` (it re-enters a cell it visited);
``too long`` (more than ``max_steps`` moves without any of these).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from paper_repro.agent.qnet import q_table
from paper_repro.agent.trainer import seed_streams
from paper_repro.core.config import MazeConfig, TrainConfig
from paper_repro.env.maze import Layout, MazeEnv

__all__ = ["ENDINGS", "Trace", "greedy_actions", "greedy_trace", "run_env", "run_layout"]

ENDINGS = ("goal", "wall", "obstacle", "loop", "too long")


@dataclass(frozen=True)
class Trace:
    """The greedy path: ``cells`` from the start (the cells stood on, in order), the ``actions``
    taken from each, and how it ends. ``end_cell`` is where the last move leads: the goal, the
    obstacle entered, the revisited cell, or (for ``wall``) the cell that stays put."""

    cells: tuple[int, ...]
    actions: tuple[int, ...]
    end: str
    end_cell: int

    @property
    def moves(self) -> int:
        """Moves made, the last one included (the path length when ``end == "goal"``)."""
        return len(self.actions)


def greedy_trace(
    layout: Layout, greedy_actions: Sequence[int] | np.ndarray, max_steps: int | None = None
) -> Trace:
    """Follow ``greedy_actions[cell]`` (one action per cell, row-major) from ``layout.start``."""
    greedy = np.asarray(greedy_actions, dtype=np.int64).ravel()
    if greedy.shape != (layout.size * layout.size,):
        raise ValueError(f"need one greedy action per cell ({layout.size**2}), got {greedy.shape}")
    limit = layout.size * layout.size if max_steps is None else max_steps
    cell, goal = layout.start_cell, layout.goal_cell
    cells, actions, seen = [cell], [], {cell}
    while len(actions) < limit:
        a = int(greedy[cell])
        nxt = int(layout.next_cell[cell, a])
        actions.append(a)
        if nxt == goal:
            return Trace(tuple(cells), tuple(actions), "goal", nxt)
        if nxt == cell:
            return Trace(tuple(cells), tuple(actions), "wall", nxt)
        if layout.obstacles.flat[nxt]:
            return Trace(tuple(cells), tuple(actions), "obstacle", nxt)
        if nxt in seen:
            return Trace(tuple(cells), tuple(actions), "loop", nxt)
        seen.add(nxt)
        cells.append(nxt)
        cell = nxt
    return Trace(tuple(cells), tuple(actions), "too long", cell)


def run_env(maze: MazeConfig, seed: int, render_mode: str | None = None) -> MazeEnv:
    """The env of a run with ``seed``, reset to its layout as :func:`~paper_repro.agent.trainer.train` does."""
    env = MazeEnv(config=maze, render_mode=render_mode)
    env.reset(seed=int(seed_streams(seed)["layout"].generate_state(1)[0]))
    return env


def run_layout(maze: MazeConfig, seed: int) -> Layout:
    """The layout a run with ``seed`` trains on."""
    return run_env(maze, seed).layout


def greedy_actions(config: TrainConfig, flat: Sequence[float], layout: Layout) -> np.ndarray:
    """The greedy action of every cell (row-major) of the net stored as ``flat`` (the trainer's
    ``final_state["eval_net"]``), with the trainer's observations and tie-break (first maximum)."""
    obs = layout.observation(np.arange(layout.size * layout.size)).astype(np.float64)
    return q_table(flat, config.hidden, obs).argmax(axis=1)
