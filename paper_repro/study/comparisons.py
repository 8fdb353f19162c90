"""The training-time comparisons of Figs 6, 7 and 8 and of the matched controls: one arm against
another, paired by seed, per maze and averaged over the mazes, in the paper's statistic (the
relative change of the mean time), read three ways (``claims.READINGS``): ``wall`` seconds,
``modelled`` seconds (Σ count × unit cost) and ``rmst``, the restricted mean modelled time to solve
under censoring.
Each measurement carries the counts that explain it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from paper_repro.stats import paired as stats
from paper_repro.stats import survival
from paper_repro.store.result import RunResult
from paper_repro.study.claims import READINGS, Measurement, reading_id
from paper_repro.study.context import Context
from paper_repro.study.endpoints import paired_estimate
from paper_repro.study.measures import budget_time, column, counts_summary, time_to_solve, until_solved
from paper_repro.study.scales import MAZE_IDS

__all__ = ["Runs", "claim_family", "compare", "paired_runs", "relative_change_measurements", "time_functions", "time_until_solved_columns"]

#: Per maze: (baseline runs, treatment runs), each in seed order.
Runs = dict[str, tuple[list[RunResult | None], list[RunResult | None]]]


def time_functions(
    ctx: Context, reading: str
) -> tuple[Callable[[RunResult], float], Callable[[RunResult], float]]:
    """(time until solved, time of the fixed episode budget) of a run under ``reading`` (``wall`` or
    ``modelled``)."""
    if reading == "wall":
        return time_to_solve, budget_time
    if reading != "modelled":
        raise ValueError(f"no time function for reading {reading!r}; use wall or modelled")
    return (lambda r: ctx.modelled(r, "solved")), (
        lambda r: ctx.modelled(r, "budget") if _has_budget(r) else np.nan
    )


def _has_budget(r: RunResult) -> bool:
    return bool(r.config.min_episodes) and r.counters["episodes"] >= r.config.min_episodes


def _ratio_measurement(
    ctx: Context, claim: str, pairs: Sequence[tuple[list[float], list[float]]]
) -> Measurement:
    c = stats.compare_ratio_of_means(pairs, n_resamples=ctx.protocol.n_resamples, seed=0)
    m = Measurement(claim, c.rel_change, c.ci_low, c.ci_high, c.n, c.mde_rel, details=c.to_dict())
    m.details["baseline_times"] = [b for b, _ in pairs] if len(pairs) > 1 else list(pairs[0][0])
    m.details["treatment_times"] = [t for _, t in pairs] if len(pairs) > 1 else list(pairs[0][1])
    return m


def _censored_arm(ctx: Context, runs: list[RunResult | None]) -> tuple[np.ndarray, np.ndarray]:
    t = np.array(column(runs, lambda r: ctx.modelled(r, "solved")))
    return t, np.array([r is not None and not r.counters["solved"] for r in runs])


def _rmst_measurement(ctx: Context, claim: str, runs: Runs) -> Measurement:
    tasks, taus = [], []
    common = min(len(b) for b, _ in runs.values())  # the seeds every maze has
    for base, treat in runs.values():
        (b, cb), (t, ct) = _censored_arm(ctx, base[:common]), _censored_arm(ctx, treat[:common])
        tasks.append((b, cb, t, ct))
        taus.append(float(min(np.nanmax(b), np.nanmax(t))))  # the longest time both arms reach
    c = survival.compare_rmst_over_tasks(tasks, taus, n_resamples=ctx.protocol.n_resamples, seed=0)
    m = Measurement(claim, c.rel_change, c.ci_low, c.ci_high, c.n, details=c.to_dict())
    if len(runs) > 1:  # a mean over mazes: every seed of every maze, stratified by maze
        arms = {maze: (_censored_arm(ctx, b), _censored_arm(ctx, t)) for maze, (b, t) in runs.items()}
        tau = {maze: float(min(np.nanmax(b[0]), np.nanmax(t[0]))) for maze, (b, t) in arms.items()}
        est = survival.stratified_rmst_difference(
            {k: v[0] for k, v in arms.items()}, {k: v[1] for k, v in arms.items()}, tau, relative=True,
            n_resamples=ctx.protocol.n_resamples, seed=0,
        )  # fmt: skip
        _every_seed(m, est.estimate, est.lo, est.hi, sum(len(b) for b, _ in runs.values()))
    return m


def _every_seed(m: Measurement, estimate: float, lo: float, hi: float, n: int) -> None:
    """A mean over mazes read from every seed of every maze (a bootstrap stratified by maze); the
    number on the seeds every maze shares is kept in ``details.common_seeds``."""
    m.details["common_seeds"] = {"ours": m.ours, "ci_low": m.ci_low, "ci_high": m.ci_high, "n": m.n}
    m.ours, m.ci_low, m.ci_high, m.n = estimate, lo, hi, n


def compare(ctx: Context, claim: str, runs: Runs, reading: str = "wall") -> Measurement:
    """``claim`` (one maze, or the mean over several) of the treatment against the baseline runs,
    paired by seed, under ``reading`` (a key of ``claims.READINGS``: ``wall``, ``modelled``, ``rmst``).

    The number is the paper's statistic, the relative change of the mean time over seeds ("reduced
    from 464.639 to 242.567, about 47.79 %"), averaged over the mazes for a ``.mean`` claim; the
    fixed-budget reading (A11), the per-seed relative changes and the counts are in the details.
    """
    if reading == "rmst":
        return _rmst_measurement(ctx, claim, runs)
    until, budget = time_functions(ctx, reading)
    common = min(len(b) for b, _ in runs.values())  # the seeds every maze has
    pairs = [(column(b[:common], until), column(t[:common], until)) for b, t in runs.values()]
    m = _ratio_measurement(ctx, claim, pairs)
    if len(runs) > 1:  # a mean over mazes: every seed of every maze, stratified by maze
        strata = {maze: (column(b, until), column(t, until)) for maze, (b, t) in runs.items()}
        est = paired_estimate(strata, n_resamples=ctx.protocol.n_resamples, seed=0)
        _every_seed(m, est["estimate"], *est["ci"], est["n"])
        return m
    [(base, treat)] = runs.values()
    [(b, t)] = pairs
    m.details["per_seed"] = stats.relative_change(b, t).tolist()
    m.details["per_seed_rel_change"] = stats.compare_paired(
        b, t, n_resamples=ctx.protocol.n_resamples, seed=0
    ).to_dict()
    m.details["baseline"] = counts_summary(base)
    m.details["treatment"] = counts_summary(treat)
    bb, tb = column(base, budget), column(treat, budget)
    m.details["fixed_budget"] = stats.compare_ratio_of_means(
        [(bb, tb)], n_resamples=ctx.protocol.n_resamples, seed=0
    ).to_dict()
    for count in ("updates", "env_steps"):
        cb = np.array(column(base, lambda r, k=count: until_solved(r, k)))
        ct = np.array(column(treat, lambda r, k=count: until_solved(r, k)))
        m.details[f"{count}_change_of_mean"] = float(np.nanmean(ct) / np.nanmean(cb) - 1)
    return m


def paired_runs(
    ctx: Context,
    treatment: Callable[[str], list[RunResult | None]],
    baseline: Callable[[str], list[RunResult | None]],
) -> Runs:
    """Per paper maze of the protocol: (baseline runs, treatment runs), each ``f(maze)`` in seed order."""
    return {maze: (baseline(maze), treatment(maze)) for maze in ctx.protocol.mazes if maze in MAZE_IDS}


def claim_family(ctx: Context, prefix: str, runs: Runs, readings: Sequence[str]) -> list[Measurement]:
    """``<prefix>.<maze>`` per maze and ``<prefix>.mean`` (when every paper maze is there), per reading."""
    out = []
    for reading in readings:
        out += [
            compare(ctx, reading_id(f"{prefix}.{MAZE_IDS[maze]}", reading), {maze: pair}, reading)
            for maze, pair in runs.items()
        ]
        if len(runs) == len(MAZE_IDS):
            out.append(compare(ctx, reading_id(f"{prefix}.mean", reading), runs, reading))
    return out


def relative_change_measurements(ctx: Context, method: str, prefix: str) -> list[Measurement]:
    """``<prefix>.<size>[reading]`` and ``<prefix>.mean[reading]`` for ``method`` vs traditional."""
    runs = paired_runs(ctx, lambda maze: ctx.arm(method, maze), lambda maze: ctx.arm("traditional", maze))
    return claim_family(ctx, prefix, runs, tuple(READINGS))


def time_until_solved_columns(ctx: Context, method: str) -> dict[str, dict[str, list[list[float]]]]:
    """Per arm and maze, the per-seed times and updates until solved (what Figs 6-8 draw):
    ``{"time": {arm: [per maze: per seed]}, "modelled": {...}, "updates": {...}}``."""
    out: dict[str, dict[str, list[list[Any]]]] = {"time": {}, "modelled": {}, "updates": {}, "capped": {}}
    for arm in ("traditional", method):
        runs = [ctx.arm(arm, maze) for maze in ctx.protocol.mazes]
        out["capped"][arm] = [[r is not None and not r.counters["solved"] for r in rs] for rs in runs]
        out["time"][arm] = [column(r, time_to_solve) for r in runs]
        out["modelled"][arm] = [column(r, lambda x: ctx.modelled(x, "solved")) for r in runs]
        out["updates"][arm] = [column(r, lambda x: until_solved(x, "updates")) for r in runs]
    return out
