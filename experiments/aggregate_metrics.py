"""Aggregate metrics the field reports (rliable; not in the paper): the probability that a run of a
method solves with less compute than a run of the traditional method, and the interquartile mean
of its normalised compute, each with a stratified-bootstrap 95 % CI over seeds, the mazes being the
tasks.

Data contract (rliable's): ``{method: array(seeds × mazes)}`` of the primary endpoint (a) at ρ = 32:
compute to solve at equal compute, env steps + 32 × updates, every arm followed to the horizon, a
run not solved within it counting the horizon (register A54). Two runs that both reach the horizon
unsolved tie (rliable counts a tie as half a win). Normalised compute = compute / the traditional
method's mean on that maze. rliable needs as many runs per task: the seeds every maze has.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, figure
from paper_repro.scripts import cli_main
from paper_repro.stats import aggregate
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.endpoints import compute_to_solve
from paper_repro.study.measures import column

NAME = "aggregate_metrics"
CLAIMS: list[str] = []
METHODS = ("traditional", "lazy", "norep", "combined")
RHO = 32.0  # the cost ratio of the compute axis (claims.RHOS: a compiled trainer)


def scores(ctx: Context) -> dict[str, np.ndarray]:
    """``{method: array(seeds × mazes)}`` of compute to solve at equal compute (ρ = 32), on the
    seeds every maze has (the powered scale runs more seeds on some mazes)."""
    n = min(len(ctx.protocol.seeds_for(maze)) for maze in ctx.protocol.mazes)
    return {
        m: np.array(
            [column(ctx.followed(m, maze)[:n], lambda r: compute_to_solve(r, RHO, ctx.budget)[0])
             for maze in ctx.protocol.mazes]
        ).T
        for m in METHODS
    }


def measure(ctx: Context) -> list[Measurement]:
    return []


def report(ctx: Context) -> dict[str, Any]:
    """The IQM and the probabilities of improvement with their bootstrap CIs (computed once per
    context: :meth:`Context.memo`; ``draw`` plots the same numbers)."""
    return ctx.memo(NAME, lambda: _compute(ctx))


def _compute(ctx: Context) -> dict[str, Any]:
    s = scores(ctx)
    n = ctx.protocol.reps
    iqm = aggregate.iqm(s, normalise_by="traditional", reps=n, seed=0)
    poi = {
        m: aggregate.probability_of_improvement(
            s[m], s["traditional"], lower_is_better=True, reps=n, seed=0
        )
        for m in METHODS[1:]
    }
    return {
        "iqm_normalised_time": {m: v.to_dict() for m, v in iqm.items()},
        "p_faster_than_traditional": {m: v.to_dict() for m, v in poi.items()},
    }


def draw(ctx: Context) -> list[Path]:
    r = report(ctx)
    fig, axes = figure(2, 1, width=3.4, height=2.4)
    for i, m in enumerate(METHODS):
        e = r["iqm_normalised_time"][m]
        axes[0, 0].errorbar(e["point"], i, xerr=[[e["point"] - e["ci_low"]], [e["ci_high"] - e["point"]]],
                            fmt="o", color=METHOD_COLORS[m], capsize=2)  # fmt: skip
    axes[0, 0].set_yticks(range(len(METHODS)), [METHOD_LABELS[m] for m in METHODS])
    axes[0, 0].axvline(1.0, color="k", lw=0.6)
    axes[0, 0].set(xlabel="IQM of compute / traditional mean\n(95 % CI)", title="compute to solve at equal\ncompute (ρ = 32)")
    for i, m in enumerate(METHODS[1:]):
        e = r["p_faster_than_traditional"][m]
        axes[0, 1].errorbar(e["point"], i, xerr=[[e["point"] - e["ci_low"]], [e["ci_high"] - e["point"]]],
                            fmt="o", color=METHOD_COLORS[m], capsize=2)  # fmt: skip
    axes[0, 1].set_yticks(range(len(METHODS) - 1), [METHOD_LABELS[m] for m in METHODS[1:]])
    axes[0, 1].axvline(0.5, color="k", lw=0.6)
    axes[0, 1].set(
        xlabel="P(less compute than traditional)\n(95 % CI)", xlim=(0, 1), title="probability of improvement"
    )
    return ctx.savefig(fig, "aggregate")


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
