"""Survival analysis of the time to solve, for runs capped by a budget (right-censored).

Data contract
-------------
A run's time to solve is one number per seed: the count (env steps, updates or seconds) at the
solved point if the run solved, else at the end of the run (its budget), with
``censored = not solved``. An arm is a pair of 1-D arrays ``values`` (float) and ``censored``
(bool), one entry per seed. Comparisons between two arms are paired by seed (the same index is the
same seed) where the method allows it (RMST bootstrap and permutation test); the log-rank test
treats the arms as independent samples. A seed whose value is NaN is dropped (from both arms when
paired, from every task in the averaged-over-tasks variant), as in :mod:`paper_repro.stats.paired`.

Kaplan–Meier and log-rank come from :mod:`scipy.stats` (``ecdf`` on ``CensoredData``,
``logrank``). The restricted mean time to solve (RMST) is the area under the Kaplan–Meier survival
curve ``S(t) = P(not yet solved at t)`` from 0 to ``tau`` (the budget): a mean time that respects
censoring (Royston & Parmar 2013). Its bootstrap and permutation replicates use
:func:`_rmst_rows`, a vectorised product-limit integral over many resamples at once, which the tests
check against the scipy-based :func:`rmst`. Randomness only from an explicit seed; results are
deterministic given it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from paper_repro.core.jsonsafe import JsonRecord, json_safe
from paper_repro.stats.resampling import Estimate, SeedLike, _rng, resample_rows, undefined

__all__ = [
    "KaplanMeier",
    "LogRankResult",
    "RmstComparison",
    "compare_rmst_over_tasks",
    "km",
    "logrank",
    "p_faster_censored",
    "rmst",
    "stratified_rmst_difference",
]


# --------------------------------------------------------------------------- helpers


def _arm(values: ArrayLike, censored: ArrayLike, name: str = "values") -> tuple[np.ndarray, np.ndarray]:
    """Validate one arm; returns float values and bool censored flags (NaN values kept)."""
    x = np.asarray(values, dtype=float)
    c = np.asarray(censored)
    if x.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {x.shape}")
    if c.shape != x.shape:
        raise ValueError(f"{name}: censored has shape {c.shape}, values {x.shape}")
    if c.dtype != bool:
        if not np.all((c == 0) | (c == 1)):
            raise ValueError(f"{name}: censored must be boolean (or 0/1)")
        c = c.astype(bool)
    if np.any(x[~np.isnan(x)] < 0):
        raise ValueError(f"{name} must be >= 0 (times to solve)")
    return x, c


def _drop_nan(x: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keep = ~np.isnan(x)
    return x[keep], c[keep]


def _ecdf(x: np.ndarray, c: np.ndarray) -> Any:
    return stats.ecdf(stats.CensoredData.right_censored(x, c))


def _check_tau(x: np.ndarray, c: np.ndarray, tau: float, name: str) -> None:
    """RMST up to ``tau`` needs the KM curve defined up to ``tau``: past the last observation it is
    undefined unless no run is censored there (then every run still at risk solved and ``S`` is 0)."""
    if not tau > 0 or not math.isfinite(tau):
        raise ValueError(f"tau must be a positive finite number, got {tau}")
    last = float(np.max(x))
    if tau > last and bool(np.any(c[x == last])):
        raise ValueError(
            f"{name}: tau={tau:g} is past the last observation ({last:g}, censored): the survival curve "
            "is undefined there; use tau <= the budget every run reached"
        )


# --------------------------------------------------------------------------- Kaplan–Meier


@dataclass(frozen=True)
class KaplanMeier:
    """Kaplan–Meier estimate of one arm, as plain arrays for plotting.

    ``time`` holds the distinct observed values (solves and censorings, ascending); at each,
    ``sf`` is P(not yet solved) just after it (the curve is right-continuous and equals 1 before
    ``time[0]``), ``sf_low``/``sf_high`` its pointwise CI (scipy's Greenwood-based interval,
    ``method`` as given; NaN where the formula is undefined, e.g. where ``sf`` reaches 0), and
    ``solved = 1 - sf`` = P(solved by then) with ``solved_low = 1 - sf_high``,
    ``solved_high = 1 - sf_low``. Plot with ``drawstyle="steps-post"`` on :meth:`steps`.
    """

    n: int
    events: int
    confidence: float
    ci_method: str
    time: np.ndarray
    sf: np.ndarray
    sf_low: np.ndarray
    sf_high: np.ndarray
    solved: np.ndarray
    solved_low: np.ndarray
    solved_high: np.ndarray

    def steps(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, P(solved))`` with the origin ``(0, 0)`` prepended, for a ``steps-post`` plot."""
        return np.concatenate([[0.0], self.time]), np.concatenate([[0.0], self.solved])

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (arrays as lists); NaN becomes None for JSON."""
        return json_safe({k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in asdict(self).items()})


def km(
    values: ArrayLike, censored: ArrayLike, *, confidence: float = 0.95, ci_method: str = "linear"
) -> KaplanMeier:
    """Kaplan–Meier curve of the time to solve: ``scipy.stats.ecdf`` on right-censored data.

    Parameters
    ----------
    values : array_like
        1-D, one per seed: the count at the solve, or at the end of the run if unsolved. NaN
        entries are dropped.
    censored : array_like of bool
        Same shape: True where the run hit its budget unsolved.
    confidence : float
        Level of the pointwise CI (``.sf.confidence_interval(confidence)``).
    ci_method : {"linear", "log-log"}
        scipy's CI method: "linear" (its default, Greenwood's variance, clipped to [0, 1]) or
        "log-log" (stays inside (0, 1); undefined where ``sf`` is 1 or 0).

    Returns
    -------
    KaplanMeier
        With no values: every array empty.
    """
    x, c = _drop_nan(*_arm(values, censored))
    empty = np.array([], dtype=float)
    if x.size == 0:
        return KaplanMeier(0, 0, confidence, ci_method, *(empty,) * 7)
    res = _ecdf(x, c)
    with warnings.catch_warnings():
        # scipy warns where Greenwood's formula is undefined (sf = 0); those points are NaN.
        warnings.simplefilter("ignore", category=RuntimeWarning)
        ci = res.sf.confidence_interval(confidence_level=confidence, method=ci_method)
    sf = np.asarray(res.sf.probabilities, dtype=float)
    lo = np.asarray(ci.low.probabilities, dtype=float)
    hi = np.asarray(ci.high.probabilities, dtype=float)
    return KaplanMeier(
        n=int(x.size),
        events=int(np.sum(~c)),
        confidence=float(confidence),
        ci_method=ci_method,
        time=np.asarray(res.sf.quantiles, dtype=float),
        sf=sf,
        sf_low=lo,
        sf_high=hi,
        solved=1.0 - sf,
        solved_low=1.0 - hi,
        solved_high=1.0 - lo,
    )


# --------------------------------------------------------------------------- log-rank


@dataclass(frozen=True)
class LogRankResult(JsonRecord):
    """``scipy.stats.logrank`` of arm a against arm b (independent samples, pairing ignored).

    ``statistic`` is the signed z-score ``(O_a - E_a) / sqrt(V)``: positive when arm a solves more
    often than expected under equal hazards, i.e. sooner than b. ``p_value`` is for the
    ``alternative`` given (two-sided by default). Both NaN when there is no solve in either arm or an
    arm is empty.
    """

    n_a: int
    n_b: int
    events_a: int
    events_b: int
    statistic: float
    p_value: float
    alternative: str


def logrank(
    values_a: ArrayLike,
    censored_a: ArrayLike,
    values_b: ArrayLike,
    censored_b: ArrayLike,
    *,
    alternative: str = "two-sided",
) -> LogRankResult:
    """Log-rank test of equal time-to-solve distributions (``scipy.stats.logrank``).

    Each arm is ``(values, censored)`` as in :func:`km`; NaN values are dropped per arm.
    """
    xa, ca = _drop_nan(*_arm(values_a, censored_a, "values_a"))
    xb, cb = _drop_nan(*_arm(values_b, censored_b, "values_b"))
    ea, eb = int(np.sum(~ca)), int(np.sum(~cb))
    stat = p = math.nan
    if xa.size and xb.size and ea + eb > 0:
        res = stats.logrank(
            stats.CensoredData.right_censored(xa, ca),
            stats.CensoredData.right_censored(xb, cb),
            alternative=alternative,
        )
        stat, p = float(res.statistic), float(res.pvalue)
    return LogRankResult(int(xa.size), int(xb.size), ea, eb, stat, p, alternative)


# --------------------------------------------------------------------------- RMST


def rmst(values: ArrayLike, censored: ArrayLike, tau: float) -> float:
    """Restricted mean time to solve: ``∫_0^tau S(t) dt`` under the Kaplan–Meier curve ``S``.

    Without censoring this is ``mean(min(values, tau))``. ``tau`` is the budget; the curve must be
    defined up to it, so ``tau`` past the last observation raises ``ValueError`` when that
    observation is censored (with every run capped at the budget, ``tau = budget`` always works).
    NaN values are dropped; no values gives NaN.
    """
    x, c = _drop_nan(*_arm(values, censored))
    if x.size == 0:
        return math.nan
    tau = float(tau)
    _check_tau(x, c, tau, "values")
    res = _ecdf(x, c)
    t = np.asarray(res.sf.quantiles, dtype=float)
    grid = np.concatenate([[0.0], t[t < tau], [tau]])
    # S is right-continuous and constant between observed values: a sum of rectangles.
    return float(np.sum(np.diff(grid) * res.sf.evaluate(grid[:-1])))


def _rmst_rows(x: np.ndarray, c: np.ndarray, tau: float) -> np.ndarray:
    """RMST of every row of ``x`` (…, n) with censored flags ``c``, by the product-limit formula.

    Sorting each row by value, solves before censorings at ties, the factors ``1 - 1/r`` of the
    solves (``r`` = runs still at risk) multiply to Kaplan–Meier's ``1 - d/r`` per distinct time.
    Past a row's last observation ``S`` keeps its last value (a resample may lack the longest run).
    """
    order = np.lexsort((c, x), axis=-1)
    xs = np.minimum(np.take_along_axis(x, order, axis=-1), tau)
    solved = ~np.take_along_axis(c, order, axis=-1)
    n = x.shape[-1]
    at_risk = n - np.arange(n)
    s = np.cumprod(np.where(solved, 1.0 - 1.0 / at_risk, 1.0), axis=-1)
    nxt = np.concatenate([xs[..., 1:], np.full((*xs.shape[:-1], 1), tau)], axis=-1)
    return xs[..., 0] + np.sum(s * (nxt - xs), axis=-1)


@dataclass(frozen=True)
class RmstComparison(JsonRecord):
    """RMST of a treatment against a baseline, paired by seed; relative values are fractions.

    ``rel_change = mean_k(RMST_k(t) / RMST_k(b)) - 1`` over tasks (with one task: the relative
    change of the RMST, -0.47 = 47 % sooner), ``difference = mean_k(RMST_k(t) - RMST_k(b))`` (in the
    values' unit). CIs: paired bootstrap over seeds (one resample of seed indices for every task and
    both arms; BCa, percentile where BCa is undefined). ``p_value``: two-sided paired permutation
    test of ``difference`` (the arms swapped within seeds; exact when ``2**n <= n_resamples``).
    ``baseline_rmst``/``treatment_rmst`` are the RMSTs (the mean over tasks with several), ``per_task``
    each task's relative change, ``tau`` each task's restriction. Bootstrap replicates hold ``S`` at
    its last value past a resample's last observation (the observed data must reach ``tau``).
    """

    n: int
    tasks: int
    tau: tuple[float, ...]
    baseline_rmst: float
    treatment_rmst: float
    rel_change: float
    ci_low: float
    ci_high: float
    difference: float
    diff_ci_low: float
    diff_ci_high: float
    p_value: float
    per_task: tuple[float, ...]


Arms = tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike]


def compare_rmst_over_tasks(
    tasks: Sequence[Arms],
    tau: Sequence[float],
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: SeedLike = 0,
) -> RmstComparison:
    """Mean over tasks (mazes) of the per-task relative change of the RMST, paired by seed.

    The RMST counterpart of :func:`paper_repro.stats.paired.compare_ratio_of_means`: ``tasks`` =
    ``[(baseline, baseline_censored, treatment, treatment_censored)]`` per task, each a per-seed
    array in the same seed order (every task the same seeds), ``tau`` the per-task budget. A seed
    with a NaN in any task or arm is dropped from every task. One bootstrap resample of seed indices
    (and one permutation of arms within seeds) is shared by every task. See :class:`RmstComparison`.
    """
    if not tasks:
        raise ValueError("no tasks to compare")
    if len(tau) != len(tasks):
        raise ValueError(f"{len(tasks)} tasks but {len(tau)} tau values")
    arms = []
    for k, (b, cb, t, ct) in enumerate(tasks):
        arms.append((_arm(b, cb, f"task {k} baseline"), _arm(t, ct, f"task {k} treatment")))
    n0 = arms[0][0][0].size
    if any(a[0].size != n0 for pair in arms for a in pair):
        raise ValueError("every task needs the same number of seeds in both arms")
    keep = np.ones(n0, dtype=bool)
    for pair in arms:
        for x, _ in pair:
            keep &= ~np.isnan(x)
    n, k = int(keep.sum()), len(arms)
    taus = tuple(float(v) for v in tau)
    # Per task: values and flags of both arms stacked, baseline at [0, n), treatment at [n, 2n).
    xs = [np.concatenate([b[keep], t[keep]]) for (b, _), (t, _) in arms]
    cs = [np.concatenate([cb[keep], ct[keep]]) for (_, cb), (_, ct) in arms]
    nan = math.nan
    if n == 0:
        return RmstComparison(0, k, taus, nan, nan, nan, nan, nan, nan, nan, nan, nan, ())
    for i, (x, c) in enumerate(zip(xs, cs, strict=True)):
        _check_tau(x[:n], c[:n], taus[i], f"task {i} baseline")
        _check_tau(x[n:], c[n:], taus[i], f"task {i} treatment")

    def task_rmst(idx: np.ndarray) -> list[np.ndarray]:
        idx = np.asarray(idx, dtype=np.intp)
        return [_rmst_rows(x[idx], c[idx], tau_k) for x, c, tau_k in zip(xs, cs, taus, strict=True)]

    def rel(ib: np.ndarray, it: np.ndarray) -> np.ndarray:
        rb, rt = task_rmst(ib), task_rmst(it)
        return np.mean([t / b for b, t in zip(rb, rt, strict=True)], axis=0) - 1.0

    def diff(ib: np.ndarray, it: np.ndarray) -> np.ndarray:
        rb, rt = task_rmst(ib), task_rmst(it)
        return np.mean([t - b for b, t in zip(rb, rt, strict=True)], axis=0)

    ib0, it0 = np.arange(n), np.arange(n, 2 * n)
    rb0 = [rmst(x[:n], c[:n], tau_k) for x, c, tau_k in zip(xs, cs, taus, strict=True)]
    rt0 = [rmst(x[n:], c[n:], tau_k) for x, c, tau_k in zip(xs, cs, taus, strict=True)]
    if any(b == 0 for b in rb0):  # every baseline run solved at 0: no relative change
        return RmstComparison(n, k, taus, *(nan,) * 10, ())
    per_task = tuple(float(t / b - 1.0) for b, t in zip(rb0, rt0, strict=True))
    point_rel = float(np.mean(per_task))
    point_diff = float(np.mean([t - b for b, t in zip(rb0, rt0, strict=True)]))

    def boot(statistic: Any) -> Any:
        # Resampling seed indices i keeps each seed's baseline (i) and treatment (n + i) together.
        est = resample_rows(
            {"seeds": (ib0,)}, lambda d: statistic(d["seeds"][0], d["seeds"][0] + n), confidence=confidence,
            n_resamples=n_resamples, seed=seed,
        )  # fmt: skip
        return est

    rel_ci, diff_ci = boot(rel), boot(diff)
    p = nan
    if n >= 2:
        perm = stats.permutation_test(
            (ib0, it0),
            lambda ib, it, axis=-1: diff(ib, it),
            permutation_type="samples",
            vectorized=True,
            n_resamples=n_resamples,
            alternative="two-sided",
            rng=_rng(seed),
        )
        p = float(perm.pvalue)
    return RmstComparison(
        n=n,
        tasks=k,
        tau=taus,
        baseline_rmst=float(np.mean(rb0)),
        treatment_rmst=float(np.mean(rt0)),
        rel_change=point_rel,
        ci_low=rel_ci.lo,
        ci_high=rel_ci.hi,
        difference=point_diff,
        diff_ci_low=diff_ci.lo,
        diff_ci_high=diff_ci.hi,
        p_value=p,
        per_task=per_task,
    )


# --------------------------------------------------------------------------- P(faster), censored


def _gehan_score(x: np.ndarray, xc: np.ndarray, y: np.ndarray, yc: np.ndarray) -> np.ndarray:
    """Mean Gehan score over all pairs of the last axes: ``P(X < Y) + P(tie) / 2``, batched."""
    xi, xci = x[..., :, None], xc[..., :, None]
    yj, ycj = y[..., None, :], yc[..., None, :]
    x_wins = ~xci & ((xi < yj) | ((xi == yj) & ycj))
    y_wins = ~ycj & ((yj < xi) | ((yj == xi) & xci))
    n = x.shape[-1] * y.shape[-1]
    return 0.5 + 0.5 * (np.sum(x_wins, axis=(-2, -1)) - np.sum(y_wins, axis=(-2, -1))) / n


def p_faster_censored(
    x_time: ArrayLike, x_censored: ArrayLike, y_time: ArrayLike, y_censored: ArrayLike
) -> float:
    """P(X solves sooner than Y) under right-censoring, Gehan's generalised Wilcoxon scoring.

    Over all ``n_x * n_y`` pairs of a run of X and a run of Y: X is definitely sooner if X's run
    solved at ``x`` and Y's run solved later (``y > x``) or was capped at ``y >= x`` (it had not
    solved by x); Y is definitely sooner symmetrically; every other pair cannot be ordered and is a
    tie counting one half: both solved at the same count, both capped, or one capped before the
    other solved. The result is ``(#X sooner + #ties / 2) / (n_x n_y)``: 1 if every X run solves
    before every Y run is capped; two capped runs tie whatever their budgets. Without censoring it
    is the Mann–Whitney ``P(X < Y) + P(X = Y) / 2``. NaN values are dropped; an empty arm gives NaN.
    """
    x, xc = _drop_nan(*_arm(x_time, x_censored, "x_time"))
    y, yc = _drop_nan(*_arm(y_time, y_censored, "y_time"))
    if x.size == 0 or y.size == 0:
        return math.nan
    return float(_gehan_score(x, xc, y, yc))


Arm = tuple[ArrayLike, ArrayLike]


def stratified_rmst_difference(
    baseline: Mapping[Hashable, Arm],
    treatment: Mapping[Hashable, Arm],
    tau: float | Mapping[Hashable, float],
    *,
    relative: bool = False,
    n_resamples: int = 9999,
    confidence: float = 0.95,
    seed: SeedLike = 0,
    method: str = "BCa",
) -> Estimate:
    """Mean over mazes of the per-maze RMST difference, paired by seed, with a stratified CI.

    ``baseline[maze]``, ``treatment[maze]`` are ``(values, censored)`` per seed in the same seed
    order; ``tau`` one declared restriction for every maze or one per maze. The statistic is
    ``mean_k(RMST_k(treatment) - RMST_k(baseline))`` in the values' unit, or with ``relative=True``
    ``mean_k(RMST_k(treatment) / RMST_k(baseline)) - 1`` (a fraction, the paper's statistic on the
    RMST). Seeds are resampled within each maze, a seed's two runs
    together; bootstrap replicates hold ``S`` at its last value past a resample's last observation
    (:func:`_rmst_rows`). The point estimate is the Kaplan–Meier RMST of the
    data, which must reach ``tau``.
    """
    if set(baseline) != set(treatment):
        raise ValueError(
            f"baseline mazes {sorted(map(str, baseline))} != treatment mazes {sorted(map(str, treatment))}"
        )
    mazes = list(baseline)
    taus = {k: float(tau[k] if isinstance(tau, Mapping) else tau) for k in mazes}
    strata: dict[Hashable, tuple[np.ndarray, ...]] = {}
    for k in mazes:
        (b, cb), (t, ct) = _arm(*baseline[k], f"baseline[{k!r}]"), _arm(*treatment[k], f"treatment[{k!r}]")
        if b.shape != t.shape:
            raise ValueError(f"maze {k!r}: baseline {b.shape} and treatment {t.shape} are not paired by seed")
        strata[k] = (b, cb, t, ct)
        keep = ~(np.isnan(b) | np.isnan(t))
        for v, c in ((b, cb), (t, ct)):
            if keep.any():
                rmst(v[keep], c[keep], taus[k])  # raises if the data do not reach tau
        if relative and keep.any() and rmst(b[keep], cb[keep], taus[k]) == 0:
            return undefined()

    def stat(d: dict[Hashable, tuple[np.ndarray, ...]]) -> np.ndarray:
        per = []
        for k in mazes:
            b, cb, t, ct = d[k]
            rb, rt = _rmst_rows(b, cb, taus[k]), _rmst_rows(t, ct, taus[k])
            per.append(rt / rb if relative else rt - rb)
        return np.mean(per, axis=0) - (1.0 if relative else 0.0)

    return resample_rows(
        strata, stat, n_resamples=n_resamples, confidence=confidence, seed=seed, method=method
    )
