"""The training-time comparisons of Figs 6, 7 and 8: one method against the traditional one, paired
by seed, per maze and averaged over the mazes, in the paper's statistic (the relative change of the
mean time), with the counts that explain each time."""

from __future__ import annotations

import numpy as np

from paper_repro import stats
from paper_repro.claims import Measurement
from paper_repro.context import Context
from paper_repro.measures import budget_time, column, counts_summary, time_to_solve, until_solved
from paper_repro.scales import MAZE_IDS

__all__ = ["compare_arms", "speedup_columns", "speedup_measurements"]


def _time_measurement(ctx: Context, claim: str, pairs: list[tuple[list[float], list[float]]]) -> Measurement:
    c = stats.compare_ratio_of_means(pairs, n_resamples=ctx.protocol.n_resamples, seed=0)
    return Measurement(claim, c.rel_change, c.ci_low, c.ci_high, c.n, c.mde_rel, details=c.to_dict())


def compare_arms(ctx: Context, claim: str, maze: str, method: str) -> Measurement:
    """Training time of ``method`` vs traditional on one maze, paired by seed, both A11 readings.

    The claim's number is the paper's statistic, the relative change of the mean time over seeds
    ("reduced from 464.639 to 242.567, about 47.79 %"); the mean and median of the per-seed
    relative changes are in the details.
    """
    base, treat = ctx.arm("traditional", maze), ctx.arm(method, maze)
    b, t = column(base, time_to_solve), column(treat, time_to_solve)
    m = _time_measurement(ctx, claim, [(b, t)])
    m.details["baseline_times"], m.details["treatment_times"] = b, t
    m.details["per_seed"] = stats.relative_change(b, t).tolist()
    m.details["per_seed_rel_change"] = stats.compare_paired(
        b, t, n_resamples=ctx.protocol.n_resamples, seed=0
    ).to_dict()
    m.details["baseline"] = counts_summary(base)
    m.details["treatment"] = counts_summary(treat)
    bb, tb = column(base, budget_time), column(treat, budget_time)
    m.details["fixed_budget"] = stats.compare_ratio_of_means(
        [(bb, tb)], n_resamples=ctx.protocol.n_resamples, seed=0
    ).to_dict()
    for count in ("updates", "env_steps"):
        cb = np.array(column(base, lambda r, k=count: until_solved(r, k)))
        ct = np.array(column(treat, lambda r, k=count: until_solved(r, k)))
        m.details[f"{count}_change_of_mean"] = float(np.nanmean(ct) / np.nanmean(cb) - 1)
    return m


def speedup_measurements(ctx: Context, method: str, prefix: str) -> list[Measurement]:
    """``<prefix>.<size>`` per paper maze and ``<prefix>.mean`` for ``method`` vs traditional."""
    for maze in ctx.protocol.mazes:  # one sweep for both arms of every maze keeps the pool full
        ctx.run(
            ctx.specs("traditional", [maze]) + ctx.specs(method, [maze], **ctx.method_overrides(method, maze)),
            desc=f"{maze} {method}",
        )
    out = [
        compare_arms(ctx, f"{prefix}.{MAZE_IDS[maze]}", maze, method)
        for maze in ctx.protocol.mazes
        if maze in MAZE_IDS
    ]
    if len(out) == len(MAZE_IDS):
        pairs = [(p.details["baseline_times"], p.details["treatment_times"]) for p in out]
        mean = _time_measurement(ctx, f"{prefix}.mean", pairs)
        mean.details["per_maze"] = [p.ours for p in out]
        out.append(mean)
    return out


def speedup_columns(ctx: Context, method: str) -> dict[str, dict[str, list[list[float]]]]:
    """Per arm and maze, the per-seed times and updates until solved (what Figs 6-8 draw):
    ``{"time": {arm: [per maze: per seed]}, "updates": {...}}``."""
    out: dict[str, dict[str, list[list[float]]]] = {"time": {}, "updates": {}}
    for arm in ("traditional", method):
        runs = [ctx.arm(arm, maze) for maze in ctx.protocol.mazes]
        out["time"][arm] = [column(r, time_to_solve) for r in runs]
        out["updates"][arm] = [column(r, lambda x: until_solved(x, "updates")) for r in runs]
    return out


