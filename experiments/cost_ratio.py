"""How the saving depends on what an update costs (not in the paper).

Lazy learning saves the updates it skips, so its time saving depends on how expensive an update is
next to an env step. With the real runs' counts (env steps S and updates U until solved; unsolved
runs at their budget) and a cost of 1 per env step (acting included) and ρ per update, a run costs
S + ρ U; the modelled saving of a method at ratio ρ is the paper's statistic on those costs (change
of the mean, averaged over the mazes). Marked: this trainer and Stable-Baselines3 (their measured
unit costs, ``expectations/unit_costs.json``), and the ratio the paper's own numbers imply for its
TensorFlow 1 setting on an i3-2100 (a documented estimate, not a measurement; see ``PAPER_RATIO``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.config import LAZY_METHODS
from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, caption, figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.measures import column, until_solved

NAME = "cost_ratio"
CLAIMS: list[str] = []
METHODS = LAZY_METHODS
RATIOS = np.logspace(-1, 3, 81)
#: The update / env-step cost ratio implied by the paper's numbers (estimate): Table II's 13,258 random
#: actions at ε = 0.1 are about 132,600 env steps on 10×10, in 464.6 s, i.e. ~3.5 ms per step with an
#: update each; lazy learning's −47.79 % with about a quarter as many updates (it trains every 2 to 6
#: steps) then needs (1 + ρ f) / (1 + ρ) = 0.522, so ρ = 0.478 / (0.522 − f): 1.5 for f = 0.2, 2.2 for
#: f = 0.3 (same env steps assumed). A TensorFlow 1 ``session.run`` of a few 100 µs to ms per call on a
#: 2011 CPU is consistent with that.
PAPER_RATIO = (1.5, 2.2)


def counts(ctx: Context, method: str, maze: str) -> tuple[np.ndarray, np.ndarray]:
    runs = ctx.arm(method, maze)
    return np.array(column(runs, lambda r: until_solved(r, "env_steps"))), np.array(
        column(runs, lambda r: until_solved(r, "updates"))
    )


def saving(ctx: Context, method: str, ratios: np.ndarray) -> np.ndarray:
    """Mean over mazes of mean(S_t + ρ U_t) / mean(S_b + ρ U_b) − 1, for each ρ."""
    per_maze = []
    for maze in ctx.protocol.mazes:
        sb, ub = counts(ctx, "traditional", maze)
        st, ut = counts(ctx, method, maze)
        per_maze.append(
            (np.nanmean(st) + ratios * np.nanmean(ut)) / (np.nanmean(sb) + ratios * np.nanmean(ub)) - 1
        )
    return np.mean(per_maze, axis=0)


def marked_ratios(ctx: Context) -> dict[str, float]:
    c = ctx.unit_costs
    step = c.env_step + 0.9 * c.greedy_action + 0.1 * c.random_action  # ε = 0.1
    out = {"this trainer": c.update / step}
    if c.sb3 is not None:
        out["Stable-Baselines3"] = c.sb3["us_per_update"] / c.sb3["us_per_env_step"]
    return out


def measure(ctx: Context) -> list[Measurement]:
    return []


def report(ctx: Context) -> dict[str, Any]:
    marks = marked_ratios(ctx)
    marks["paper (estimate, low)"], marks["paper (estimate, high)"] = PAPER_RATIO
    return {
        "ratios": marks,
        "saving_at": {
            m: {k: float(saving(ctx, m, np.array([v]))[0]) for k, v in marks.items()} for m in METHODS
        },
        "paper": {
            m: REGISTRY[f"{p}.mean"].paper for m, p in (("lazy", "fig6.lazy"), ("combined", "fig8.combined"))
        },
    }


def draw(ctx: Context) -> list[Path]:
    fig, axes = figure(1, 1, width=4.6, height=3.2)
    ax = axes[0, 0]
    for m in METHODS:
        ax.semilogx(RATIOS, 100 * saving(ctx, m, RATIOS), color=METHOD_COLORS[m], label=METHOD_LABELS[m])
    r = report(ctx)
    marks = sorted((v, k) for k, v in r["ratios"].items() if not k.startswith("paper"))
    for j, (v, k) in enumerate(marks):  # the lower ratio's name left of its line, the next one right
        ax.axvline(v, color="k", ls=":", lw=0.8)
        ax.annotate(k, (v, 0.97), xycoords=("data", "axes fraction"), xytext=(-2 if j % 2 == 0 else 2, 0),
                    textcoords="offset points", rotation=90, fontsize=7, va="top", ha="right" if j % 2 == 0 else "left")  # fmt: skip
    ax.axvspan(*PAPER_RATIO, color="gray", alpha=0.25, lw=0, label="paper's setting (estimate)")
    for m, p in r["paper"].items():
        ax.axhline(100 * p, color=METHOD_COLORS[m], ls="--", lw=0.7)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="update cost / env-step cost (ρ)", ylabel="modelled change of mean time (%)",
           title="saving against the cost ratio; dashed: paper")  # fmt: skip
    ax.legend(fontsize=7, loc="lower left")
    caption(fig, "A capped measure: env steps S and updates U until solved, an unsolved run counted at its budget, "
            "cost S + ρU. Not the headline's: its primary endpoints follow every arm to the equal-compute horizon "
            "(REPRODUCE.md). Dotted: the measured ratios of the two trainers.")  # fmt: skip
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
