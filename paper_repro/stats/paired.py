"""Paired statistics for comparing DQN variants across seeds.

Data contract
-------------
Runs are paired by seed. A comparison takes two 1-D float arrays ``baseline`` and
``treatment`` of equal length (one entry per seed, in the same seed order). A pair with a
NaN in either entry is dropped before any computation; the number of pairs kept is
reported as ``n``. Differences are always ``treatment - baseline`` and relative changes
``(treatment - baseline) / baseline`` (a 47 % cut is ``-0.47``).

All inferential machinery comes from :mod:`scipy.stats`. Randomness (bootstrap only) comes
from an explicit integer seed or :class:`numpy.random.Generator`; results are
deterministic given the seed. Global RNG state is never used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, stats

from paper_repro.core.jsonsafe import JsonRecord
from paper_repro.stats.resampling import BootstrapInterval, SeedLike, bootstrap_ci, bootstrap_interval

__all__ = [
    "BootstrapInterval",
    "PairedComparison",
    "RatioComparison",
    "TostResult",
    "bootstrap_ci",
    "bootstrap_interval",
    "compare_paired",
    "compare_ratio_of_means",
    "mean_ci_over_runs",
    "mean_t_interval",
    "min_detectable_effect",
    "relative_change",
    "seeds_needed",
    "stability_metrics",
    "tost_paired",
    "tost_proportions_paired",
]



# --------------------------------------------------------------------------- helpers


def _as_1d(x: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    return arr


def _paired(baseline: ArrayLike, treatment: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Validate a paired sample and drop pairs containing a NaN."""
    b = _as_1d(baseline, "baseline")
    t = _as_1d(treatment, "treatment")
    if b.shape != t.shape:
        raise ValueError(f"length mismatch: baseline {b.size} vs treatment {t.size}")
    keep = ~(np.isnan(b) | np.isnan(t))
    return b[keep], t[keep]


def _check_alpha(alpha: float) -> None:
    if not 0.0 < alpha < 0.5:
        raise ValueError(f"alpha must be in (0, 0.5), got {alpha}")


# --------------------------------------------------------------------------- basics


def relative_change(baseline: ArrayLike, treatment: ArrayLike) -> np.ndarray:
    """Per-seed relative change ``(treatment - baseline) / baseline``.

    Parameters
    ----------
    baseline, treatment : array_like
        1-D, equal length, paired by seed.

    Returns
    -------
    np.ndarray
        Same length as the inputs; NaN where either entry is NaN (nothing is dropped).

    Raises
    ------
    ValueError
        On length mismatch or if any (non-NaN) baseline entry is 0.
    """
    b = _as_1d(baseline, "baseline")
    t = _as_1d(treatment, "treatment")
    if b.shape != t.shape:
        raise ValueError(f"length mismatch: baseline {b.size} vs treatment {t.size}")
    if np.any(b == 0):
        raise ValueError("baseline contains 0; relative change undefined")
    return (t - b) / b


# --------------------------------------------------------------------------- power


def min_detectable_effect(diffs_sd: float, n: int, *, alpha: float = 0.05, power: float = 0.8) -> float:
    """Smallest true mean difference a two-sided paired t-test detects with given power.

    Solves ``P(|T'| > t_{1-alpha/2, n-1}) = power`` for the noncentral t ``T'`` with
    ``df = n - 1`` and noncentrality ``delta * sqrt(n) / diffs_sd`` (both tails counted).

    Parameters
    ----------
    diffs_sd : float
        Standard deviation of the paired differences (data units).
    n : int
        Number of pairs.
    alpha : float
        Two-sided significance level.
    power : float
        Target power, in ``(alpha, 1)``.

    Returns
    -------
    float
        MDE in data units; nan if ``n < 2`` or ``diffs_sd`` is nan; 0 if ``diffs_sd == 0``.
        E.g. ``n=10, sd=1`` -> about 0.996.
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if not alpha < power < 1.0:
        raise ValueError(f"power must be in (alpha, 1), got {power}")
    if n < 2 or math.isnan(diffs_sd):
        return math.nan
    if diffs_sd < 0:
        raise ValueError(f"diffs_sd must be >= 0, got {diffs_sd}")
    if diffs_sd == 0:
        return 0.0
    df = n - 1
    t_crit = float(stats.t.ppf(1.0 - alpha / 2.0, df))
    sqrt_n = math.sqrt(n)

    def power_gap(effect: float) -> float:
        nc = effect * sqrt_n
        # Lower tail written via symmetry, nct.cdf(-t, df, nc) returns nan for large nc.
        p = float(stats.nct.sf(t_crit, df, nc)) + float(stats.nct.sf(t_crit, df, -nc))
        return p - power

    hi = 1.0
    while power_gap(hi) < 0.0:
        hi *= 2.0
        if hi > 1e6:
            return math.inf
    effect = optimize.brentq(power_gap, 0.0, hi, xtol=1e-10, rtol=1e-12)
    return float(effect) * float(diffs_sd)


# --------------------------------------------------------------------------- comparison


@dataclass(frozen=True)
class PairedComparison(JsonRecord):
    """Result of :func:`compare_paired`; relative quantities are fractions (-0.47 = -47 %)."""

    n: int
    baseline_mean: float
    treatment_mean: float
    mean_rel_change: float
    ci_low: float
    ci_high: float
    median_rel_change: float
    test: str
    p_value: float
    t_p_value: float
    mde_rel: float


def _wilcoxon_p(diffs: np.ndarray) -> float:
    if diffs.size < 2 or np.all(diffs == 0):
        return math.nan
    return float(stats.wilcoxon(diffs, alternative="two-sided").pvalue)


def _ttest_rel_p(b: np.ndarray, t: np.ndarray) -> float:
    diffs = t - b
    if diffs.size < 2:
        return math.nan
    if np.all(diffs == diffs[0]):  # zero variance: t = +-inf or 0/0
        return math.nan if diffs[0] == 0 else 0.0
    return float(stats.ttest_rel(t, b).pvalue)


def compare_paired(
    baseline: ArrayLike,
    treatment: ArrayLike,
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: SeedLike = 0,
    alpha: float = 0.05,
    power: float = 0.8,
) -> PairedComparison:
    """Compare a treatment with a baseline over seeds (paired by seed).

    The effect size is the mean per-seed relative change; its CI is a BCa bootstrap over
    seeds of the per-seed relative changes (pairing preserved). The primary test is the
    two-sided Wilcoxon signed-rank test on ``treatment - baseline``: with ~10 seeds and
    skewed, heavy-tailed quantities such as training time, normality of the differences
    cannot be assumed or checked. The paired t-test p-value is reported alongside for
    reference.

    Parameters
    ----------
    baseline, treatment : array_like
        1-D, equal length, one entry per seed in the same order. Pairs with a NaN are
        dropped; baseline entries must be non-zero.
    confidence : float
        Bootstrap CI level.
    n_resamples : int
        Bootstrap resamples.
    seed : int or numpy.random.Generator
        Bootstrap randomness.
    alpha, power : float
        Used for ``mde_rel`` (minimum detectable mean relative change).

    Returns
    -------
    PairedComparison
        ``p_value`` is nan if ``n < 2`` or all differences are zero; ``t_p_value`` is nan
        if ``n < 2`` or all differences are zero (0.0 if they are all equal and non-zero).
    """
    b, t = _paired(baseline, treatment)
    n = int(b.size)
    rel = relative_change(b, t)
    nan = math.nan
    if n == 0:
        return PairedComparison(0, nan, nan, nan, nan, nan, nan, "wilcoxon", nan, nan, nan)
    ci_low, ci_high = bootstrap_ci(rel, np.mean, confidence=confidence, n_resamples=n_resamples, seed=seed)
    rel_sd = float(np.std(rel, ddof=1)) if n >= 2 else nan
    return PairedComparison(
        n=n,
        baseline_mean=float(np.mean(b)),
        treatment_mean=float(np.mean(t)),
        mean_rel_change=float(np.mean(rel)),
        ci_low=ci_low,
        ci_high=ci_high,
        median_rel_change=float(np.median(rel)),
        test="wilcoxon",
        p_value=_wilcoxon_p(t - b),
        t_p_value=_ttest_rel_p(b, t),
        mde_rel=min_detectable_effect(rel_sd, n, alpha=alpha, power=power),
    )


# --------------------------------------------------------------------------- equivalence


@dataclass(frozen=True)
class TostResult(JsonRecord):
    """Result of a paired TOST equivalence test on ``treatment - baseline``."""

    n: int
    mean_diff: float
    ci_low: float
    ci_high: float
    margin: float
    p_lower: float
    p_upper: float
    p_value: float
    equivalent: bool


def tost_paired(
    baseline: ArrayLike, treatment: ArrayLike, margin: float, *, alpha: float = 0.05
) -> TostResult:
    """Paired two one-sided t-tests (TOST) for equivalence within ``(-margin, +margin)``.

    Tests ``H0: mean_diff <= -margin`` (``ttest_1samp(d, -margin, alternative="greater")``)
    and ``H0: mean_diff >= +margin`` (``ttest_1samp(d, margin, alternative="less")``) on
    ``d = treatment - baseline``; ``p_value = max(p_lower, p_upper)`` and
    ``equivalent = p_value < alpha``. The CI is the ``1 - 2*alpha`` t-interval of the mean
    difference (equivalent iff it lies inside the margins).

    Parameters
    ----------
    baseline, treatment : array_like
        Paired 1-D samples (NaN pairs dropped).
    margin : float
        Equivalence margin (> 0) in data units.
    alpha : float
        Level of each one-sided test.

    Returns
    -------
    TostResult
        If ``n < 2``: p-values and CI nan, ``equivalent=False``. If all differences are
        identical (``d``): CI ``(d, d)``, each one-sided p is 0.0 or 1.0, so
        ``equivalent`` iff ``|d| < margin``.
    """
    _check_alpha(alpha)
    if not margin > 0:
        raise ValueError(f"margin must be > 0, got {margin}")
    b, t = _paired(baseline, treatment)
    d = t - b
    n = int(d.size)
    nan = math.nan
    margin = float(margin)
    mean_diff = float(np.mean(d)) if n else nan
    if n < 2:
        return TostResult(n, mean_diff, nan, nan, margin, nan, nan, nan, False)
    if np.all(d == d[0]):
        p_lower = 0.0 if mean_diff > -margin else 1.0
        p_upper = 0.0 if mean_diff < margin else 1.0
        p_value = max(p_lower, p_upper)
        return TostResult(
            n,
            mean_diff,
            mean_diff,
            mean_diff,
            margin,
            p_lower,
            p_upper,
            p_value,
            bool(p_value < alpha),
        )
    p_lower = float(stats.ttest_1samp(d, -margin, alternative="greater").pvalue)
    p_upper = float(stats.ttest_1samp(d, margin, alternative="less").pvalue)
    ci_low, ci_high = mean_t_interval(d, 1.0 - 2.0 * alpha)[1:]
    p_value = max(p_lower, p_upper)
    return TostResult(
        n=n,
        mean_diff=mean_diff,
        ci_low=ci_low,
        ci_high=ci_high,
        margin=margin,
        p_lower=p_lower,
        p_upper=p_upper,
        p_value=p_value,
        equivalent=bool(p_value < alpha),
    )


def tost_proportions_paired(
    baseline_success: ArrayLike,
    treatment_success: ArrayLike,
    margin: float,
    alpha: float = 0.05,
) -> TostResult:
    """Paired TOST on per-seed binary success (e.g. "reached the target score").

    This is :func:`tost_paired` applied to the 0/1 per-seed differences, i.e. a t-based
    TOST of the difference in success rates with margin in proportion units (0.1 = 10
    percentage points). It is an approximation, rough for small n.

    Parameters
    ----------
    baseline_success, treatment_success : array_like
        Booleans or 0/1 floats per seed (NaN = missing seed, pair dropped).
    margin : float
        Equivalence margin on the success-rate difference, in ``(0, 1]``.
    alpha : float
        Level of each one-sided test.

    Returns
    -------
    TostResult
    """
    b = _as_1d(baseline_success, "baseline_success")
    t = _as_1d(treatment_success, "treatment_success")
    for name, arr in (("baseline_success", b), ("treatment_success", t)):
        vals = arr[~np.isnan(arr)]
        if not np.all((vals == 0) | (vals == 1)):
            raise ValueError(f"{name} must contain only 0/1 (or NaN)")
    return tost_paired(b, t, margin, alpha=alpha)


# --------------------------------------------------------------------------- curves


def stability_metrics(curve: ArrayLike, warmup_frac: float = 0.2) -> dict[str, float]:
    """Scale-free stability summary of a per-episode signal (e.g. summed Q-values).

    The first ``floor(warmup_frac * len(curve))`` episodes are dropped, then NaNs.

    Parameters
    ----------
    curve : array_like
        1-D per-episode signal.
    warmup_frac : float
        Fraction of leading episodes to discard, in ``[0, 1)``.

    Returns
    -------
    dict
        ``std``: population standard deviation (ddof=0).
        ``total_variation``: ``mean(|diff|) / mean(|x|)``; nan if ``mean(|x|) == 0``.
        ``oscillations``: fraction of adjacent first-difference pairs with opposite sign
        (``d[i] * d[i+1] < 0``; zero differences never count), i.e. sign changes divided by
        the number of possible ones (``len(diff) - 1``): 0 for monotone/constant, 1 for
        ``[1, -1, 1, -1, ...]``.
        All nan if fewer than 3 points remain.
    """
    if not 0.0 <= warmup_frac < 1.0:
        raise ValueError(f"warmup_frac must be in [0, 1), got {warmup_frac}")
    x = _as_1d(curve, "curve")
    x = x[math.floor(warmup_frac * x.size) :]
    x = x[~np.isnan(x)]
    nan = math.nan
    if x.size < 3:
        return {"std": nan, "total_variation": nan, "oscillations": nan}
    diff = np.diff(x)
    scale = float(np.mean(np.abs(x)))
    tv = float(np.mean(np.abs(diff))) / scale if scale > 0 else nan
    sign = np.sign(diff)
    changes = int(np.count_nonzero(sign[:-1] * sign[1:] < 0))
    return {
        "std": float(np.std(x)),
        "total_variation": tv,
        "oscillations": changes / (diff.size - 1),
    }


def mean_ci_over_runs(
    curves: Sequence[ArrayLike], confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise mean and t-interval over runs of different lengths (for plotting).

    Parameters
    ----------
    curves : sequence of array_like
        1-D per-episode curves, possibly ragged. At index i only runs with an entry there
        contribute; NaN entries count as missing.
    confidence : float
        Two-sided level of the t-interval ``mean +- t_{(1+c)/2, k-1} * s / sqrt(k)``.

    Returns
    -------
    (mean, low, high) : tuple of np.ndarray
        Length = longest curve; all three are nan where fewer than 2 runs contribute.
    """
    arrays = [_as_1d(c, f"curves[{i}]") for i, c in enumerate(curves)]
    length = max((a.size for a in arrays), default=0)
    if length == 0:
        empty = np.empty(0)
        return empty, empty.copy(), empty.copy()
    mat = np.full((len(arrays), length), np.nan)
    for i, a in enumerate(arrays):
        mat[i, : a.size] = a
    k = np.sum(~np.isnan(mat), axis=0)
    ok = k >= 2
    mean = np.full(length, np.nan)
    sub = mat[:, ok]
    kk = k[ok]
    mean[ok] = np.nanmean(sub, axis=0)
    sem = np.nanstd(sub, axis=0, ddof=1) / np.sqrt(kk)
    lo, hi = np.full(length, np.nan), np.full(length, np.nan)
    with np.errstate(invalid="ignore"):  # zero spread: scipy gives nan, the interval is the mean
        lo[ok], hi[ok] = stats.t.interval(confidence, kk - 1, loc=mean[ok], scale=sem)
    flat = ok & (np.nan_to_num(hi - lo, nan=0.0) == 0)
    lo[flat] = hi[flat] = mean[flat]
    return mean, lo, hi


def mean_t_interval(values: ArrayLike, confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and two-sided ``confidence`` t-interval of a sample (``scipy.stats.t.interval``);
    NaNs dropped. Fewer than 2 values: (mean, nan, nan); no spread: (mean, mean, mean)."""
    x = _as_1d(values, "values")
    x = x[~np.isnan(x)]
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(np.mean(x))
    if x.size < 2:
        return (mean, math.nan, math.nan)
    sem = float(np.std(x, ddof=1)) / math.sqrt(x.size)
    if sem == 0:
        return (mean, mean, mean)
    lo, hi = stats.t.interval(confidence, x.size - 1, loc=mean, scale=sem)
    return (mean, float(lo), float(hi))


# --------------------------------------------------------------------------- ratio of means


@dataclass(frozen=True)
class RatioComparison(JsonRecord):
    """Relative change of the mean over tasks of ratio-of-means, ``mean_k(mean(t_k) / mean(b_k)) - 1``.

    With one task this is the paper's statistic: "the average training time is reduced from B to T,
    about (B - T) / B". CI: paired BCa bootstrap over seeds (one resample of seed indices is applied
    to every task and both arms, so the pairing by seed is kept). ``p_value``: two-sided Wilcoxon
    signed-rank test, and ``mde_rel``: the smallest change a paired t-test detects with 80 % power,
    both of the statistic that is reported. Holding each task's baseline mean fixed, ``rel_change``
    is the mean over seeds of ``w_i = mean_k (t_ki - b_ki) / mean(b_k)``; p and MDE are those of w
    (with one task, the per-seed differences in units of the baseline mean).
    """

    n: int
    tasks: int
    baseline_mean: float
    treatment_mean: float
    rel_change: float
    ci_low: float
    ci_high: float
    per_task: tuple[float, ...]
    p_value: float
    mde_rel: float


def compare_ratio_of_means(
    pairs: Sequence[tuple[ArrayLike, ArrayLike]],
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: SeedLike = 0,
    alpha: float = 0.05,
    power: float = 0.8,
) -> RatioComparison:
    """``pairs`` = [(baseline, treatment)] per task, each a per-seed array in the same seed order.

    A seed with a NaN in any task or arm is dropped from every task (n counts the seeds kept).
    """
    arrays = [(_as_1d(b, "baseline"), _as_1d(t, "treatment")) for b, t in pairs]
    if not arrays:
        raise ValueError("no tasks to compare")
    n0 = arrays[0][0].size
    for b, t in arrays:
        if b.size != n0 or t.size != n0:
            raise ValueError("every task needs the same number of seeds in both arms")
    keep = np.ones(n0, dtype=bool)
    for b, t in arrays:
        keep &= ~(np.isnan(b) | np.isnan(t))
    arrays = [(b[keep], t[keep]) for b, t in arrays]
    n, k = int(keep.sum()), len(arrays)

    def statistic(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        ratios = [
            np.mean(samples[2 * i + 1], axis=axis) / np.mean(samples[2 * i], axis=axis) for i in range(k)
        ]
        return np.mean(ratios, axis=0) - 1.0

    flat = [x for b, t in arrays for x in (b, t)]
    nan = math.nan
    if n == 0 or any(np.mean(b) == 0 for b, _ in arrays):
        return RatioComparison(n, k, nan, nan, nan, nan, nan, (), nan, nan)
    point = float(statistic(*flat))
    per_task = tuple(float(np.mean(t) / np.mean(b) - 1.0) for b, t in arrays)
    ci = bootstrap_interval(
        flat, statistic, confidence=confidence, n_resamples=n_resamples, seed=seed, paired=True,
        vectorized=True,
    )  # fmt: skip
    # The reported statistic is linear in the per-seed differences once each task's baseline mean is
    # held fixed: rel_change = mean_i w_i with w_i = mean_k (t_ki - b_ki) / mean(b_k). The test and the
    # MDE are those of w (for one task: the differences in units of the baseline mean).
    w = np.mean([(t - b) / np.mean(b) for b, t in arrays], axis=0)
    sd = float(np.std(w, ddof=1)) if n >= 2 else nan
    mde = min_detectable_effect(sd, n, alpha=alpha, power=power) if n >= 2 else nan
    return RatioComparison(
        n,
        k,
        float(np.mean([np.mean(b) for b, _ in arrays])),
        float(np.mean([np.mean(t) for _, t in arrays])),
        point,
        ci.low,
        ci.high,
        per_task,
        _wilcoxon_p(w),
        mde,
    )


def seeds_needed(n: int, half_width: float, target: float) -> float:
    """Seeds (pairs) for a CI of half-width ``half_width`` at ``n`` pairs to shrink to ``target``,
    assuming it shrinks as 1 / sqrt(n): ``ceil(n (half_width / target)^2)``; infinite for a target
    of 0 or less (an estimate of exactly 0 never clears 0)."""
    return math.inf if target <= 0 else float(math.ceil(n * (half_width / target) ** 2))
