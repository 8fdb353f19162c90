"""The primary endpoints of a run (register A54-A57) and the paired, stratified bootstrap their
claims are read from.

Every endpoint is a count, so it is the same on every machine:

* compute to solve at cost ratio ρ: ``env steps + ρ × updates`` at the solved point, restricted to
  the equal-compute horizon ``H(ρ)`` (what the traditional arm's 300,000 steps cost). Every arm is
  followed to the horizon (the lazy arms by a larger env-step cap, ``claims.FOLLOW_FACTOR`` × the budget), so
  no run is censored before it and the restricted mean (RMST at tau = H) is the plain mean of
  ``min(T, H)``: a run not solved within the horizon counts ``H``, in every arm alike;
* updates and env steps to solve, restricted in the same way (tau = 299,800 updates, 300,000 steps);
* the compute of the paper's fixed schedule (the first 300 episodes) and the success of the greedy
  policy after it.

:func:`paired_bootstrap` resamples seed pairs within strata (a maze, or a maze × seed set when two
sets are pooled) with ``scipy.stats.bootstrap`` and returns the percentile CI at 95 % and at the
family's Bonferroni level, and the bootstrap p-value dual to the percentile CI (Holm reads it).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from typing import Any

import numpy as np

from paper_repro.stats.paired import bootstrap_interval
from paper_repro.store.result import RunResult

__all__ = [
    "ENDPOINT_FUNCTIONS",
    "Endpoint",
    "compute_horizon",
    "paired_bootstrap",
    "realised_rate",
    "success_after_fixed_schedule",
]


def compute_horizon(rho: float, budget: int, c3: int = 200) -> float:
    """H(ρ): the cost-weighted counts of the traditional arm's whole budget of ``budget`` env
    steps, ``budget - c3`` updates."""
    return budget + rho * (budget - c3)


def _solved(r: RunResult) -> bool:
    return bool(r.counters["solved"])


def _restricted(r: RunResult, value_at_solve: float, at_end: float, tau: float) -> tuple[float, bool, bool]:
    """(min(T, tau), solved within tau, the run reached tau): T = the value at the solved point."""
    if _solved(r) and value_at_solve <= tau:
        return float(value_at_solve), True, True
    return float(tau), False, bool(_solved(r) or at_end >= tau - 1e-9)


def compute_to_solve(r: RunResult, rho: float, budget: int) -> tuple[float, bool, bool]:
    """env steps + ρ × updates until solved, restricted to :func:`compute_horizon`."""
    c = r.counters
    at_solve = c["solved_step"] + rho * c["solved_updates"] if _solved(r) else math.inf
    tau = compute_horizon(rho, budget, r.config.learning_starts)
    return _restricted(r, at_solve, c["env_steps"] + rho * c["updates"], tau)


def updates_to_solve(r: RunResult, budget: int) -> tuple[float, bool, bool]:
    """Updates until solved, restricted to the traditional arm's budget - C3."""
    c = r.counters
    tau = budget - r.config.learning_starts
    return _restricted(r, c["solved_updates"] if _solved(r) else math.inf, c["updates"], tau)


def env_steps_to_solve(r: RunResult, budget: int) -> tuple[float, bool, bool]:
    """Env steps until solved, restricted to the traditional arm's budget."""
    c = r.counters
    return _restricted(r, c["solved_step"] if _solved(r) else math.inf, c["env_steps"], budget)


def fixed_schedule_compute(r: RunResult, rho: float) -> float:
    """env steps + ρ × updates of the run's fixed episode budget (``min_episodes``: the paper's
    300 at full scale, ``claims.FIXED_EPISODES``); NaN if the run ended sooner or has none."""
    c = r.counters
    if c.get("budget_env_steps") is None or not r.config.min_episodes:
        return math.nan
    return float(c["budget_env_steps"] + rho * c["budget_updates"])


def success_after_fixed_schedule(r: RunResult) -> float:
    """1 if the greedy path from the start is a shortest one after the fixed episode budget
    (``min_episodes``), 0 if not, NaN if the run ended sooner, has none, or its checks did not run
    at episode ends."""
    k = r.config.min_episodes
    paths = r.episodes.get("path_length", [])
    if not k or len(paths) < k or r.config.check_every:
        return math.nan
    return 1.0 if paths[k - 1] == r.counters["shortest_path_length"] else 0.0


def realised_rate(r: RunResult) -> float:
    """Updates per env step after C3, up to the solved point (to the end for an unsolved run): the
    rate the yoked control trains at."""
    c, c3 = r.counters, r.config.learning_starts
    steps, updates = (c["solved_step"], c["solved_updates"]) if _solved(r) else (c["env_steps"], c["updates"])
    return updates / (steps - c3) if steps > c3 else math.nan


#: Endpoint name (``claims.PRIMARY_ENDPOINTS``) -> (value of a run given the scale's budget B:
#: (value, solved within the restriction, reached the restriction), statistic kind).
Endpoint = tuple[Any, str]
ENDPOINT_FUNCTIONS: dict[str, Endpoint] = {
    "compute.rho2": (lambda r, b: compute_to_solve(r, 2.0, b), "relative"),
    "compute.rho32": (lambda r, b: compute_to_solve(r, 32.0, b), "relative"),
    "episodes300.rho2": (lambda r, b: (fixed_schedule_compute(r, 2.0), True, True), "relative"),
    "updates": (updates_to_solve, "relative"),
    "env_steps": (env_steps_to_solve, "relative"),
    "no_loss300": (lambda r, b: (success_after_fixed_schedule(r), True, True), "difference"),
}


def _statistic(kind: str, groups: Sequence[Sequence[int]], weights: Sequence[float]):
    """sum over groups of weight × the group's pooled change (``sum t / sum b - 1``, or ``mean t -
    mean b``): the mean over mazes with equal weights, a difference of two seed sets with ±."""

    def stat(pairs: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        total = 0.0
        for g, w in zip(groups, weights, strict=True):
            b = np.concatenate([pairs[i][0] for i in g], axis=-1)
            t = np.concatenate([pairs[i][1] for i in g], axis=-1)
            if kind == "relative":
                with np.errstate(divide="ignore", invalid="ignore"):
                    change = t.mean(axis=-1) / b.mean(axis=-1) - 1.0
            else:
                change = t.mean(axis=-1) - b.mean(axis=-1)
            total = total + w * change
        return np.asarray(total)

    return stat


def paired_bootstrap(
    strata: Mapping[Hashable, tuple[Sequence[float], Sequence[float]]],
    *,
    kind: str = "relative",
    group_of: Mapping[Hashable, Hashable] | None = None,
    weights: Mapping[Hashable, float] | None = None,
    family_size: int = 12,
    alpha: float = 0.05,
    n_resamples: int = 9999,
    seed: int = 0,
) -> dict[str, Any]:
    """The change of ``treatment`` against ``baseline`` over strata, and its bootstrap CIs.

    ``strata``: ``{key: (baseline, treatment)}``, per-seed values paired by index (a pair with a NaN
    is dropped). ``group_of`` maps a stratum to its group, a maze (default: each stratum its own);
    the statistic is the mean over groups of the group's change (or the sum with ``weights``, e.g.
    +1 and -1 for set B minus set A), ``kind`` ``relative`` (ratio of the pooled means minus 1) or
    ``difference`` (difference of the means). Pairs are resampled within
    each stratum (``scipy.stats.bootstrap``, independent samples, percentile intervals) with
    ``numpy.random.default_rng(seed)``. Returns the estimate, ``ci`` (95 %), ``ci_family`` (level
    ``1 - alpha / family_size``), ``p_value`` (two-sided, dual to the percentile CI: the CI at level
    ``1 - a`` excludes 0 exactly when ``p_value < a``) and ``n`` (pairs used)."""
    keys = list(strata)
    pairs = []
    for k in keys:
        b, t = (np.asarray(x, dtype=float) for x in strata[k])
        if b.shape != t.shape:
            raise ValueError(f"stratum {k!r}: {b.shape} baseline vs {t.shape} treatment values")
        keep = ~(np.isnan(b) | np.isnan(t))
        pairs.append((b[keep], t[keep]))
    group_of = group_of or {k: k for k in keys}
    mazes = list(dict.fromkeys(group_of[k] for k in keys))
    groups = [[i for i, k in enumerate(keys) if group_of[k] == g] for g in mazes]
    w = [1.0 / len(mazes)] * len(mazes) if weights is None else [float(weights[g]) for g in mazes]
    stat = _statistic(kind, groups, w)
    n = int(sum(b.size for b, _ in pairs))
    out: dict[str, Any] = {"n": n, "strata": {str(k): int(p[0].size) for k, p in zip(keys, pairs, strict=True)}}
    if any(b.size == 0 for b, _ in pairs):
        return {**out, "estimate": math.nan, "ci": [math.nan, math.nan], "ci_family": [math.nan, math.nan],
                "p_value": math.nan}  # fmt: skip
    estimate = float(stat(pairs))
    if any(b.size < 2 for b, _ in pairs) or not math.isfinite(estimate):
        return {**out, "estimate": estimate, "ci": [math.nan, math.nan], "ci_family": [math.nan, math.nan],
                "p_value": math.nan}  # fmt: skip

    def on_indices(*idx: np.ndarray, axis: int = -1) -> np.ndarray:
        return stat([(b[i], t[i]) for (b, t), i in zip(pairs, idx, strict=True)])

    ci = bootstrap_interval(
        tuple(np.arange(b.size) for b, _ in pairs), on_indices, n_resamples=n_resamples, seed=seed,
        method="percentile", vectorized=True,
    )  # fmt: skip
    dist = ci.distribution[np.isfinite(ci.distribution)]
    level = 1.0 - alpha / family_size
    ci_family = [float(np.quantile(dist, (1 - level) / 2)), float(np.quantile(dist, 1 - (1 - level) / 2))]
    p = min(1.0, 2.0 * min(float(np.mean(dist <= 0)), float(np.mean(dist >= 0))))
    return {
        **out,
        "estimate": estimate,
        "ci": [ci.low, ci.high],
        "ci_family": ci_family,
        "family_level": level,
        "p_value": p,
    }
