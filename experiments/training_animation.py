"""How the greedy path from the start evolves over one 20×20 training run (an animated GIF).

The run is the combined (proposed) method on the first seed whose combined run solves the maze
(a path that converges is what the animation is for; the policies figure shows the median seed),
or, if none does, on the seed whose traditional time to solve is the median. It is run once
more with ``record_policy_every=K``: every K episodes the trainer stores the greedy action of
every cell (``final_state["policy_greedy"]``, episode numbers in ``final_state["policy_episodes"]``).
Recording only reads the Q-values the solved check computes anyway, so the recorded run trains
exactly as the unrecorded one. The last frame is the final network (``final_state["eval_net"]``)
when the last episode is not a multiple of K. Without a 20×20 maze in the protocol, the largest
maze is used.

``python experiments/training_animation.py [--record-policy-every K] [sweep options]``: K
defaults to 10 episodes at quick scale and 25 at full scale. Besides the GIF, a PNG + PDF strip
of four frames.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.agent.policy import greedy_actions, greedy_trace, run_layout
from paper_repro.argtypes import positive_int
from paper_repro.core.config import parse_maze
from paper_repro.experiments import policies
from paper_repro.plotting import METHOD_COLORS, describe_trace, draw_maze, draw_trace, figure
from paper_repro.scripts import cli_main
from paper_repro.store.result import RunResult
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "training_animation"
CLAIMS: list[str] = []

METHOD = "combined"
DEFAULT_EVERY = {"quick": 10, "full": 25}
MAX_FRAMES = 120  # longer records are thinned evenly (first and last frames kept)
FPS = 6


def record_every(ctx: Context) -> int:
    """K of ``--record-policy-every K``; by default the scale's (DEFAULT_EVERY)."""
    k = ctx.options.get("record_policy_every")
    return k if k is not None else DEFAULT_EVERY.get(ctx.protocol.name, 10)


def animation_maze(ctx: Context) -> str:
    mazes = list(ctx.protocol.mazes)
    return "20x20" if "20x20" in mazes else max(mazes, key=lambda m: parse_maze(m)[0])


def animation_seed(ctx: Context, maze: str) -> tuple[int, str]:
    """The first seed whose (unrecorded) combined run solved ``maze``, so that the animation shows
    a path that converges; without one, the seed whose traditional time to solve is the median
    (the policies figure's seed). Returns the seed and the rule that picked it, for the title."""
    runs = ctx.arm(METHOD, maze)
    solved = [r.seed for r in runs if r is not None and r.counters["solved"]]
    if solved:
        return solved[0], f"first seed the {METHOD} method solves"
    return policies.median_seed(
        ctx.by_seed("traditional", maze), lambda r: ctx.modelled(r, "solved")
    ), "median seed, none solves"


def recorded_run(ctx: Context) -> tuple[RunResult, str]:
    """The one recorded run (computed once, then loaded from the results store like any run)
    and why its seed was picked."""
    maze = animation_maze(ctx)
    seed, why = animation_seed(ctx, maze)
    ov = dict(ctx.method_overrides(METHOD, maze, seed=seed), record_policy_every=record_every(ctx))
    spec = next(s for s in ctx.specs(METHOD, [maze], **ov) if s.seed == seed)
    with ctx.extra_runs():  # its own rerun with policy snapshots: no claim reads it, the plan does not declare it
        got = ctx.run([spec], desc=f"{maze} {METHOD} (recorded)")
    if spec not in got:
        raise RuntimeError(f"the recorded run {spec.label} failed")
    return got[spec], why


def frames(r: RunResult) -> list[dict[str, Any]]:
    """One frame per snapshot: episode number, greedy trace and how it ends; then the final
    network if the last episode was not recorded. Thinned to at most ``MAX_FRAMES``."""
    layout = run_layout(r.config.maze, r.seed)
    state = r.final_state
    snaps = [
        (int(ep), greedy_trace(layout, actions))
        for ep, actions in zip(state["policy_episodes"], state["policy_greedy"], strict=True)
    ]
    last = int(r.counters["episodes"])
    if not snaps or snaps[-1][0] != last:
        snaps.append((last, greedy_trace(layout, greedy_actions(r.config, state["eval_net"], layout))))
    if len(snaps) > MAX_FRAMES:
        keep = np.unique(np.linspace(0, len(snaps) - 1, MAX_FRAMES).round().astype(int))
        snaps = [snaps[i] for i in keep]
    solved_ep = r.counters["solved_episode"]
    return [
        {"episode": ep, "trace": t, "solved_by_then": solved_ep is not None and ep >= solved_ep}
        for ep, t in snaps
    ]


def measure(ctx: Context) -> list[Measurement]:
    recorded_run(ctx)  # request the extra run here, so that `figures` (offline) finds it stored
    return []


def _panel(ax: Any, layout: Any, frame: dict[str, Any], r: RunResult) -> None:
    ax.clear()
    draw_maze(ax, layout)
    draw_trace(ax, layout, frame["trace"], METHOD_COLORS[METHOD])
    solved = " (solved)" if frame["solved_by_then"] else ""
    ax.set_title(
        f"episode {frame['episode']} of {r.counters['episodes']}{solved}\n"
        f"{describe_trace(frame['trace'], layout.shortest_path_length)}",
        fontsize=8.5,
    )


def draw(ctx: Context) -> list[Path]:
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    r, why = recorded_run(ctx)
    layout = run_layout(r.config.maze, r.seed)
    fr = frames(r)
    maze = animation_maze(ctx)
    head = f"{maze}, {METHOD}, seed {r.seed} ({why}): greedy path from the start"
    fig, axes = figure(1, 1, width=4.0, height=4.4)
    ax = axes[0, 0]

    def update(i: int) -> None:
        _panel(ax, layout, fr[i], r)

    fig.suptitle(head, fontsize=9)
    fig.tight_layout()
    gif = ctx.figures_dir / f"training_{maze}.gif"
    gif.parent.mkdir(parents=True, exist_ok=True)
    FuncAnimation(fig, update, frames=len(fr)).save(gif, writer=PillowWriter(fps=FPS))
    plt.close(fig)
    # a still of four frames (first, two between, last) for the PDF and the docs
    picks = sorted({0, len(fr) // 3, 2 * len(fr) // 3, len(fr) - 1})
    still, axes = figure(len(picks), 1, width=3.0, height=3.7)
    for a, i in zip(axes[0], picks, strict=True):
        _panel(a, layout, fr[i], r)
    still.suptitle(f"{head}, every {r.config.record_policy_every} episodes", fontsize=9)
    return [gif, *ctx.savefig(still, f"training_{maze}")]


def add_arguments(parser: Any) -> None:
    parser.add_argument(
        "--record-policy-every",
        type=positive_int,
        default=None,
        metavar="K",
        help="record the greedy policy every K episodes (default: 10 at quick scale, 25 at full)",
    )


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
