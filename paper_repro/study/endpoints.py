"""The primary endpoints of a run (register A54-A57, A67) and how their claims are estimated.

Every endpoint is a count, so it is the same on every machine:

* compute to solve at cost ratio ρ: ``env steps + ρ × updates`` at the solved point, restricted to
  the equal-compute horizon ``H(ρ)`` (what the traditional arm's 300,000 steps cost). Every arm is
  followed to the horizon (the lazy arms by a larger env-step cap, ``claims.FOLLOW_FACTOR`` × the budget), so
  no run is censored before it and the restricted mean (RMST at tau = H) is the plain mean of
  ``min(T, H)``: a run not solved within the horizon counts ``H``, in every arm alike;
* updates and env steps to solve, restricted in the same way (tau = 299,800 updates, 300,000 steps);
* the compute of the paper's fixed schedule (the first 300 episodes) and the success of the greedy
  policy after it; the success within the equal-compute horizon (ρ = 2).

:func:`estimate_claims` estimates a set of :class:`PairedClaim` s: the paper's statistic over seed
pairs stratified by maze (and seed set), its stratified bootstrap (``stats.resampling``), two-level
over the calibration draws a stratum's seeds take their T from (A65), repeated under every bootstrap
seed of ``claims.MONTE_CARLO_SEEDS`` (A64): the first seed's estimate and percentile CIs at 95 % and
at the family's Bonferroni level, every seed's p-value (dual to the percentile CI; Holm reads it) and
intervals, the CI with T held fixed (the draws not resampled), and the claim's secondary readings.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from paper_repro.stats.resampling import bootstrap, median_event, paired_change
from paper_repro.store.result import RunResult

__all__ = [
    "ENDPOINT_FUNCTIONS",
    "Endpoint",
    "PairedClaim",
    "compute_horizon",
    "estimate_claims",
    "paired_claim",
    "paired_estimate",
    "realised_rate",
    "sensitivity_statistics",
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


def success_within_horizon(r: RunResult, budget: int, rho: float = 2.0) -> float:
    """1 if the run solved before its compute reached the equal-compute horizon :func:`compute_horizon`
    (every arm followed to it), 0 if not (A67)."""
    _, solved_within, _ = compute_to_solve(r, rho, budget)
    return 1.0 if solved_within else 0.0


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
    "no_loss_h": (lambda r, b: (success_within_horizon(r, b), True, True), "difference"),
}


# ------------------------------------------------------------------------- estimating claims
Key = Hashable


@dataclass(frozen=True)
class PairedClaim:
    """One claim to estimate from seed pairs: per stratum (a maze, or a maze × seed set) the baseline
    and treatment values of the seeds kept (no NaN), paired by index; the calibration draw of each seed
    (``clusters``; None: T is fixed); the statistic (``kind``, ``group_of``, ``weights`` as in
    ``stats.resampling.paired_change``); the size of its family (the Bonferroni level of ``ci_family``);
    and secondary statistics read at the first seed (name -> a statistic of the counts)."""

    claim: str
    pairs: dict[Key, tuple[np.ndarray, np.ndarray]]
    kind: str = "relative"
    clusters: dict[Key, np.ndarray] | None = None
    group_of: dict[Key, Key] | None = None
    weights: dict[Key, float] | None = None
    family_size: int = 1
    extra: dict[str, Callable[[Mapping[Key, np.ndarray]], np.ndarray]] = field(default_factory=dict)

    @property
    def sizes(self) -> dict[Key, int]:
        return {k: int(b.size) for k, (b, _) in self.pairs.items()}

    def design(self) -> tuple:
        """What its resamples depend on: the strata sizes and the draw labels."""
        labels = self.clusters or {}
        return tuple((repr(k), n, np.asarray(labels.get(k, [])).tobytes()) for k, n in self.sizes.items())


def paired_claim(
    claim: str,
    strata: Mapping[Key, tuple[Sequence[float], Sequence[float]]],
    *,
    draws: Mapping[Key, Sequence[int]] | None = None,
    keep: Mapping[Key, np.ndarray] | None = None,
    **options: Any,
) -> tuple[PairedClaim, dict[Key, np.ndarray]]:
    """A :class:`PairedClaim` from per-seed values ``{key: (baseline, treatment)}`` (a pair with a
    NaN is dropped) and, per stratum, the calibration draw of each seed; also the mask of the seeds
    kept per stratum (for statistics that read more columns of the same seeds)."""
    pairs, clusters, kept = {}, {}, {}
    for k, (b, t) in strata.items():
        b, t = np.asarray(b, dtype=float), np.asarray(t, dtype=float)
        if b.shape != t.shape:
            raise ValueError(f"stratum {k!r}: {b.shape} baseline vs {t.shape} treatment values")
        ok = ~(np.isnan(b) | np.isnan(t))
        if keep is not None:
            ok &= keep[k]
        kept[k] = ok
        pairs[k] = (b[ok], t[ok])
        if draws is not None:
            clusters[k] = np.asarray(draws[k])[ok]
    return PairedClaim(claim, pairs, clusters=clusters if draws is not None else None, **options), kept


def sensitivity_statistics(
    values: Mapping[Key, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    horizon: Mapping[Key, float],
    group_of: Mapping[Key, Key] | None = None,
) -> dict[str, Callable[[Mapping[Key, np.ndarray]], np.ndarray]]:
    """The secondary readings of a compute claim (A66) as statistics of the counts, from the kept seeds'
    ``(baseline, treatment, baseline solved, treatment solved)`` per stratum (values restricted to the
    stratum's ``horizon`` H): the restricted means at tau = 0.1 H and 0.25 H, the ratio of the
    Kaplan-Meier medians, and the ratio of the means over the seeds both arms solved, each the change
    of the treatment against the baseline, per group (maze) then the mean over groups."""
    from paper_repro.study.claims import SENSITIVITY

    group_of = dict(group_of or {k: k for k in values})
    groups = list(dict.fromkeys(group_of[k] for k in values))
    members = {g: [k for k in values if group_of[k] == g] for g in groups}

    def restricted(share: float) -> Callable[[Mapping[Key, np.ndarray]], np.ndarray]:
        pairs = {k: (np.minimum(b, share * horizon[k]), np.minimum(t, share * horizon[k]))
                 for k, (b, t, _, _) in values.items()}  # fmt: skip
        return paired_change(pairs, "relative", group_of)

    def km_median(w: Mapping[Key, np.ndarray]) -> np.ndarray:
        per = []
        for g in groups:
            ks = members[g]
            cat = [np.concatenate([values[k][i] for k in ks]) for i in range(4)]
            ww = np.concatenate([w[k] for k in ks], axis=-1)
            mb, mt = median_event(ww, cat[0], cat[2]), median_event(ww, cat[1], cat[3])
            with np.errstate(divide="ignore", invalid="ignore"):
                per.append(mt / mb - 1.0)
        return np.mean(per, axis=0)

    def both_solved(w: Mapping[Key, np.ndarray]) -> np.ndarray:
        per = []
        for g in groups:
            sb = sum(w[k] @ (values[k][0] * (values[k][2] & values[k][3])) for k in members[g])
            st = sum(w[k] @ (values[k][1] * (values[k][2] & values[k][3])) for k in members[g])
            with np.errstate(divide="ignore", invalid="ignore"):
                per.append(st / sb - 1.0)
        return np.mean(per, axis=0)

    out: dict[str, Callable[[Mapping[Key, np.ndarray]], np.ndarray]] = {}
    for name, share in SENSITIVITY.items():
        if share is not None:
            out[name] = restricted(share)
    out["km_median_ratio"] = km_median
    out["both_solved_ratio"] = both_solved
    return out


def _interval(est: Any, level: float) -> list[float]:
    return list(est.interval(level))


def estimate_claims(
    claims: Sequence[PairedClaim], *, seeds: Sequence[int], n_resamples: int, alpha: float = 0.05
) -> dict[str, dict[str, Any]]:
    """Every claim's estimate and bootstrap under every seed of ``seeds`` (the first is the committed
    one): per claim ``estimate``, ``n``, ``strata``, ``ci`` (95 %), ``ci_family`` (level ``1 - alpha /
    family_size``), ``family_level``, ``p_value``; ``ci_fixed_T`` and ``calibration_widening`` (the
    95 % CI's width over the width with the draws not resampled) where the seeds take T from several
    draws; ``sensitivity`` (each extra statistic's estimate, 95 % CI and family-level CI); and
    ``monte_carlo`` = every seed's ``p_value``, ``ci`` and ``ci_family``. Seeds run in the outer loop
    and claims in the order of their designs, so that claims resampled alike share their resamples."""
    order = sorted(claims, key=lambda c: c.design())
    out: dict[str, dict[str, Any]] = {}
    for i, seed in enumerate(seeds):
        for c in order:
            stat = paired_change(c.pairs, c.kind, c.group_of, c.weights)
            est = bootstrap(c.sizes, stat, clusters=c.clusters, n_resamples=n_resamples, seed=seed)
            level = 1.0 - alpha / c.family_size
            row = out.setdefault(c.claim, {"monte_carlo": {"seeds": list(seeds), "p_value": [], "ci": [], "ci_family": []}})
            mc = row["monte_carlo"]
            mc["p_value"].append(est.p_value())
            mc["ci"].append(list(est.ci))
            mc["ci_family"].append(_interval(est, level))
            if i:
                continue
            row.update(
                estimate=est.estimate, n=est.n, strata={str(k): v for k, v in c.sizes.items()}, ci=list(est.ci),
                ci_family=_interval(est, level), family_level=level, p_value=est.p_value(),
                n_resamples=n_resamples, standard_error=est.standard_error,
            )  # fmt: skip
            if c.clusters is not None and any(len(np.unique(v)) > 1 for v in c.clusters.values()):
                fixed = bootstrap(c.sizes, stat, n_resamples=n_resamples, seed=seed)
                width, fixed_width = est.ci[1] - est.ci[0], fixed.ci[1] - fixed.ci[0]
                row["ci_fixed_T"] = list(fixed.ci)
                row["calibration_widening"] = width / fixed_width if fixed_width > 0 else math.nan
            if c.extra:
                row["sensitivity"] = {}
                for name, extra in c.extra.items():
                    e = bootstrap(c.sizes, extra, clusters=c.clusters, n_resamples=n_resamples, seed=seed)
                    row["sensitivity"][name] = {
                        "estimate": e.estimate, "ci": list(e.ci), "ci_family": _interval(e, level), "defined": e.defined,
                    }  # fmt: skip
    return out


def paired_estimate(
    strata: Mapping[Key, tuple[Sequence[float], Sequence[float]]],
    *,
    kind: str = "relative",
    group_of: Mapping[Key, Key] | None = None,
    weights: Mapping[Key, float] | None = None,
    draws: Mapping[Key, Sequence[int]] | None = None,
    family_size: int = 12,
    alpha: float = 0.05,
    n_resamples: int = 9999,
    seed: int = 0,
) -> dict[str, Any]:
    """One claim's change of ``treatment`` against ``baseline`` over strata ``{key: (baseline,
    treatment)}`` (per-seed values paired by index, a pair with a NaN dropped) under one bootstrap
    seed: :func:`estimate_claims` of one :func:`paired_claim` (``kind``, ``group_of``, ``weights``,
    ``draws`` as there), without the Monte-Carlo lists. Returns ``estimate``, ``ci`` (95 %),
    ``ci_family`` (level ``1 - alpha / family_size``), ``p_value``, ``n`` and ``strata``."""
    claim, _ = paired_claim("claim", strata, draws=draws, kind=kind, group_of=dict(group_of) if group_of else None,
                            weights=dict(weights) if weights else None, family_size=family_size)  # fmt: skip
    row = estimate_claims([claim], seeds=[seed], n_resamples=n_resamples, alpha=alpha)["claim"]
    row.pop("monte_carlo")
    return row
