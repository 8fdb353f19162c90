"""Time to solve as a censored outcome (not in the paper): Kaplan-Meier curves of P(solved) against
env steps, gradient updates and modelled training seconds, per maze and method, and a log-rank
test of every method against the traditional one.

A run that hits its budget unsolved is right-censored at the budget (register A23): a mean of
capped times treats it as solved there. The Kaplan-Meier curve and the log-rank test treat it as
"not solved by then", which is what it is. The restricted-mean readings of the Fig 6-8 claims
(``<claim>.rmst``) are measured in ``paper_repro.study.comparisons`` from the same curves.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, figure
from paper_repro.scripts import cli_main
from paper_repro.stats import survival
from paper_repro.store.result import RunResult
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.measures import column, until_solved

NAME = "survival_curves"
CLAIMS: list[str] = []
METHODS = ("traditional", "lazy", "norep", "combined")


def axes_of(ctx: Context) -> dict[str, Callable[[RunResult], float]]:
    """The three clocks a run's time to solve is read on."""
    return {
        "env steps": lambda r: until_solved(r, "env_steps"),
        "gradient updates": lambda r: until_solved(r, "updates"),
        "modelled training s": lambda r: ctx.modelled(r, "solved"),
    }


def times_to_solve(
    ctx: Context, method: str, maze: str, clock: Callable[[RunResult], float]
) -> tuple[np.ndarray, np.ndarray]:
    """``method``'s runs on ``maze`` as (time to solve by ``clock``, censored: not solved), seed order."""
    runs = ctx.arm(method, maze)
    return np.array(column(runs, clock)), np.array([r is not None and not r.counters["solved"] for r in runs])


def measure(ctx: Context) -> list[Measurement]:
    return []


def report(ctx: Context) -> dict[str, Any]:
    """Per maze and clock: each method's Kaplan-Meier summary and its log-rank test against the
    traditional method (two-sided; z > 0: the method solves sooner)."""
    out: dict[str, Any] = {}
    for maze in ctx.protocol.mazes:
        for name, clock in axes_of(ctx).items():
            base = times_to_solve(ctx, "traditional", maze, clock)
            row: dict[str, Any] = {}
            for method in METHODS:
                x, c = times_to_solve(ctx, method, maze, clock)
                row[method] = {"solved": int((~c).sum()), "n": len(c)}
                if method != "traditional":
                    lr = survival.logrank(x, c, *base)
                    row[method]["logrank_vs_traditional"] = {"z": lr.statistic, "p": lr.p_value}
            out.setdefault(maze, {})[name] = row
    return out


def draw(ctx: Context) -> list[Path]:
    clocks = axes_of(ctx)
    mazes = list(ctx.protocol.mazes)
    fig, axes = figure(len(mazes), len(clocks), width=3.0, height=2.3)
    for j, maze in enumerate(mazes):
        for i, (name, clock) in enumerate(clocks.items()):
            ax = axes[i, j]
            for method in METHODS:
                x, c = times_to_solve(ctx, method, maze, clock)
                curve = survival.km(x, c)
                t, p = curve.steps()
                ax.plot(t, p, drawstyle="steps-post", color=METHOD_COLORS[method], lw=1.1,
                        label=METHOD_LABELS[method])  # fmt: skip
            ax.set(xlabel=name, ylabel="P(solved)", ylim=(-0.02, 1.02))
            ax.set_xscale("log")
            if i == 0:
                ax.set_title(f"{maze}: Kaplan-Meier")
    axes[0, 0].legend(fontsize=7)
    return ctx.savefig(fig, "survival")


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
