"""Fig 1 / §3.2: an example of an unnecessary repetition, on a real maze with the real move table.

The layout is seed 0's 10×10 maze, drawn as the trainer draws it. The example is a move to the
right from s_{t-1} to s_t on the BFS-shortest path (preferring a cell beside an obstacle, so that
the picture also shows what the rule does *not* forbid); at s_t each of the four
random actions is judged by the project's own explorer, ``NoRepetition(next_cell, "back")``:
the one that leads straight back to s_{t-1} is redrawn, the others stand.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path
from typing import Any

from paper_repro.agent.exploration import NoRepetition
from paper_repro.agent.policy import run_layout
from paper_repro.core.config import make_config
from paper_repro.env.maze import ACTION_NAMES, ACTIONS, GOAL, MOVE, OBSTACLE, WALL, Layout, shortest_path
from paper_repro.plotting import draw_maze, figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "fig1_repetition_example"
CLAIMS: list[str] = []

MAZE, SEED = "10x10", 0
RIGHT, LEFT = 3, 2
OUTCOMES = {MOVE: "move", WALL: "wall (bump, stays)", OBSTACLE: "obstacle", GOAL: "goal"}


def example(layout: Layout, rule: str = "back") -> dict[str, Any]:
    """The cell pair the figure shows and the explorer's verdict on each random action at s_t.

    Candidates: s_{t-1} -> s_t is a move right between free non-goal cells. Preferred: pairs on
    the BFS-shortest path, then those where one move at s_t enters an obstacle (the rule allows
    it), then those away from the goal; ties go to the first along the path (or in cell order)."""
    n = layout.size
    path = [r * n + c for r, c in shortest_path(layout.obstacles, layout.start, layout.goal)]
    on_path = set(itertools.pairwise(path))
    candidates = [
        (prev, int(layout.next_cell[prev, RIGHT]))
        for prev in layout.free_cells
        if layout.outcome[prev, RIGHT] == MOVE
    ]
    if not candidates:
        raise ValueError("no move to the right between two free cells in this layout")

    def key(pair: tuple[int, int]) -> tuple[bool, bool, bool, int]:
        prev, cell = pair
        outcomes = set(layout.outcome[cell].tolist())
        position = path.index(prev) if pair in on_path else n * n + prev
        return (pair not in on_path, OBSTACLE not in outcomes, GOAL in outcomes, position)

    prev, cell = min(candidates, key=key)
    explorer = NoRepetition(layout.next_cell, rule)
    actions = [
        {
            "action": a,
            "name": ACTION_NAMES[a],
            "next_cell": int(layout.next_cell[cell, a]),
            "outcome": OUTCOMES[int(layout.outcome[cell, a])],
            "forbidden": bool(explorer.forbidden(cell, prev, a)),
        }
        for a in range(4)
    ]
    return {
        "prev_cell": int(prev),
        "cell": int(cell),
        "came_by": RIGHT,
        "rule": rule,
        "on_shortest_path": (prev, cell) in on_path,
        "actions": actions,
        "forbidden": [d["action"] for d in actions if d["forbidden"]],
        "allowed": [d["action"] for d in actions if not d["forbidden"]],
    }


def measure(ctx: Context) -> list[Measurement]:
    return []


def draw(ctx: Context) -> list[Path]:
    from matplotlib.patches import Rectangle

    layout = run_layout(make_config(MAZE).maze, SEED)
    ex = example(layout)
    n = layout.size
    (pr, pc), (r, c) = divmod(ex["prev_cell"], n), divmod(ex["cell"], n)
    fig, axes = figure(2, 1, width=3.3, height=4.4)
    left, right = axes[0, 0], axes[0, 1]
    draw_maze(left, layout, agent_cell=ex["prev_cell"])
    left.annotate("", (c, r), (pc, pr), arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 2.2})
    # the right panel zooms on the 5x5 cells (border included) around s_t
    x0, y0 = min(max(c - 2, -1), n - 4) - 0.5, min(max(r - 2, -1), n - 4) - 0.5
    left.add_patch(Rectangle((x0, y0), 5, 5, fill=False, ec="tab:blue", lw=1.2, ls=":"))
    left.set_title("s$_{t-1}$ -> s$_t$: the agent moves right")
    draw_maze(right, layout, agent_cell=ex["cell"])
    right.set(xlim=(x0, x0 + 5), ylim=(y0 + 5, y0))
    right.plot(pc, pr, "s", mfc="none", mec="tab:blue", ms=30, mew=2)
    right.text(pc, pr, "s$_{t-1}$", ha="center", va="center", color="tab:blue", fontsize=8)
    lines = []
    for d in ex["actions"]:
        dr, dc = ACTIONS[d["action"]] * (0.45 if d["outcome"].startswith("wall") else 0.8)
        color = "red" if d["forbidden"] else "tab:green"
        right.annotate(
            "", (c + dc, r + dr), (c, r),
            arrowprops={"arrowstyle": "-|>", "color": color, "lw": 2.2, "ls": "--" if d["forbidden"] else "-"},
        )  # fmt: skip
        if d["forbidden"]:
            right.plot(c + dc * 0.55, r + dr * 0.55, "x", color="red", ms=14, mew=3)
        verdict = "FORBIDDEN, back to s$_{t-1}$: redrawn" if d["forbidden"] else "allowed"
        lines.append(f"{d['name']:>5s}: {d['outcome']}; {verdict}")
    right.set_title("s$_t$: a random action, Algorithm 2")
    right.set_xlabel("\n".join(lines), fontsize=7.5, loc="left", family="monospace")
    fig.suptitle(f"Fig 1: an unnecessary repetition ({MAZE} maze of seed {SEED})", fontsize=10)
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
