"""The package's resampling engine: every bootstrap of its statistics is drawn here.

Two doors, one module:

* :func:`bootstrap` is the **stratified, optionally clustered bootstrap** of any statistic of weighted
  rows: every stratum (a maze, a maze × seed set, a maze × arm) is resampled on its own; within a
  stratum the rows (a seed's pair, a run) are drawn with replacement, or, with ``clusters``, first the
  clusters (a calibration draw and the seeds it serves) with replacement and then the rows within
  each drawn cluster (a two-level bootstrap: the calibration's variance inside the CI). A resample is
  a matrix of counts, how often each row was drawn (``(resamples, rows)`` per stratum), so a
  statistic is a weighted one (:func:`paired_change`, :func:`median_event`) and every design takes the same
  statistic. It returns an :class:`Estimate`:
  the point estimate, the percentile CI, the bootstrap distribution, its standard error, and the
  two-sided p-value dual to the percentile CI (the CI at level ``1 - a`` excludes the null exactly
  when ``p < a``). With ``method="bca"`` (register A78) it also evaluates the statistic on the
  jackknife of every row of every stratum, and the estimate's CI, :meth:`Estimate.interval` and
  :meth:`Estimate.p_value` are the BCa interval and its dual p-value, read off the same resamples.
* :func:`bootstrap_interval` / :func:`bootstrap_ci` are the package's one call of
  ``scipy.stats.bootstrap``, for one sample or equal-length paired samples (BCa), the secondary
  claims' single-stratum intervals.

Randomness only from an explicit seed or :class:`numpy.random.Generator`; a resample's counts are
drawn in batches of :data:`BATCH` from one generator, so the result depends on the seed alone.
rliable's ``StratifiedBootstrap`` is not used: it needs equal runs per task and draws from numpy's
global generator.

The labels the package reads off these intervals are repeated under several bootstrap seeds
(``paper_repro.study.claims.MONTE_CARLO_SEEDS``, ``paper_repro.study.rules``): a label is definite
only when every seed gives it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import special, stats

__all__ = [
    "BATCH",
    "METHODS",
    "BootstrapInterval",
    "Estimate",
    "SeedLike",
    "bootstrap",
    "bootstrap_ci",
    "bootstrap_interval",
    "jackknife",
    "jackknife_acceleration",
    "median_event",
    "paired_change",
    "percentile_interval",
    "resample_counts",
    "resample_rows",
    "undefined",
]

SeedLike = int | np.random.Generator
Weights = Mapping[Hashable, np.ndarray]
#: Resamples drawn and evaluated at once (bounds the count matrices in memory).
BATCH = 2000
#: The intervals :func:`bootstrap` reads off its resamples: percentile, or BCa (register A78).
METHODS = ("percentile", "bca")


def _rng(seed: SeedLike) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


# --------------------------------------------------------------------------- the estimate


def percentile_interval(distribution: np.ndarray, confidence: float) -> tuple[float, float]:
    """The percentile interval of a bootstrap distribution (its finite values) at ``confidence``."""
    d = np.asarray(distribution, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return (math.nan, math.nan)
    a = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(d, [a, 1.0 - a])
    return (float(lo), float(hi))


def _share_below(d: np.ndarray, x: float) -> float:
    """``(#{d < x} + #{d <= x}) / (2 len(d))``: the share of ``d`` below ``x``, ties counted half."""
    return float((np.count_nonzero(d < x) + np.count_nonzero(d <= x)) / (2 * d.size))


def jackknife_acceleration(jackknife: Sequence[np.ndarray]) -> float:
    """BCa's acceleration from leave-one-out values per stratum (register A78): with
    ``U_ki = (n_k - 1)(mean_k - theta_(ki))``, ``sum_k sum_i U_ki^3 / n_k^3`` over
    ``6 (sum_k sum_i U_ki^2 / n_k^2)^(3/2)`` (``scipy.stats.bootstrap``'s multi-sample form; the
    one-sample formula for one stratum). NaN when a value is not finite or every value is equal."""
    if not jackknife or any(np.asarray(j).size < 2 for j in jackknife):
        return math.nan
    num = den = 0.0
    for values in jackknife:
        v = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(v)):
            return math.nan
        n = float(v.size)
        u = (n - 1.0) * (v.mean() - v)
        num += float(np.sum(u**3)) / n**3
        den += float(np.sum(u**2)) / n**2
    return num / (6.0 * den**1.5) if den > 0.0 else math.nan


@dataclass(frozen=True)
class Estimate:
    """A statistic of the data and its bootstrap: ``ci`` is the interval of ``method`` at
    ``confidence`` (the percentile interval, or the BCa interval of register A78), :meth:`interval`
    the one at any other level, :meth:`p_value` the two-sided p-value dual to them. ``defined`` is
    the share of resamples where the statistic is finite (the others are left out). ``jackknife``
    holds, per stratum, the statistic with each row left out in turn (only with ``method="bca"``);
    :meth:`bca_interval` and :meth:`bca_p_value` read it, whatever ``method``."""

    estimate: float
    ci: tuple[float, float]
    confidence: float
    n: int
    n_resamples: int
    distribution: np.ndarray = field(repr=False, compare=False)
    jackknife: tuple[np.ndarray, ...] = field(default=(), repr=False, compare=False)
    method: str = "percentile"

    @property
    def standard_error(self) -> float:
        d = self.distribution[np.isfinite(self.distribution)]
        return float(np.std(d, ddof=1)) if d.size > 1 else math.nan

    @property
    def defined(self) -> float:
        return float(np.mean(np.isfinite(self.distribution))) if self.distribution.size else math.nan

    @property
    def lo(self) -> float:
        return self.ci[0]

    @property
    def hi(self) -> float:
        return self.ci[1]

    def __iter__(self) -> Any:
        """Unpacks as ``(estimate, lo, hi)``."""
        return iter((self.estimate, *self.ci))

    def interval(self, confidence: float) -> tuple[float, float]:
        """The interval of ``method`` at ``confidence``."""
        if self.method == "bca":
            return self.bca_interval(confidence)
        return percentile_interval(self.distribution, confidence)

    def p_value(self, null: float = 0.0) -> float:
        """The two-sided p-value dual to :meth:`interval` (:meth:`percentile_p_value` or
        :meth:`bca_p_value`)."""
        if self.method == "bca":
            return self.bca_p_value(null)
        return self.percentile_p_value(null)

    def percentile_p_value(self, null: float = 0.0) -> float:
        """``min(1, 2 min(P*(d <= null), P*(d >= null)))`` over the finite bootstrap values ``d``:
        the percentile interval at level ``1 - a`` excludes ``null`` exactly when this is below ``a``."""
        d = self.distribution[np.isfinite(self.distribution)]
        if d.size == 0 or not math.isfinite(self.estimate):
            return math.nan
        return float(min(1.0, 2.0 * min(np.mean(d <= null), np.mean(d >= null))))

    # ------------------------------------------------------------------- BCa (register A78)

    @property
    def bias_correction(self) -> float:
        """BCa's ``z0 = Phi^-1(G(estimate))``, ``G`` the share of the finite bootstrap values below,
        ties counted half (infinite when every value lies on one side; NaN without a distribution)."""
        d = self.distribution[np.isfinite(self.distribution)]
        if d.size == 0 or not math.isfinite(self.estimate):
            return math.nan
        return float(special.ndtri(_share_below(d, self.estimate)))

    @property
    def acceleration(self) -> float:
        """BCa's acceleration from :attr:`jackknife` (:func:`jackknife_acceleration`; NaN without one)."""
        return jackknife_acceleration(self.jackknife)

    @property
    def bca_defined(self) -> bool:
        """Whether z0 and a are finite; where not, the BCa methods give the percentile ones."""
        return math.isfinite(self.bias_correction) and math.isfinite(self.acceleration)

    def bca_levels(self, confidence: float) -> tuple[float, float]:
        """The adjusted quantile levels ``Phi(z0 + (z0 + z) / (1 - a (z0 + z)))`` at
        ``z = Phi^-1(alpha / 2)`` and ``Phi^-1(1 - alpha / 2)``, ``alpha = 1 - confidence``."""
        z0, a = self.bias_correction, self.acceleration
        z = float(special.ndtri((1.0 - confidence) / 2.0))
        levels = []
        for zz in (z, -z):
            u = z0 + zz
            levels.append(float(special.ndtr(z0 + u / (1.0 - a * u))))
        return (levels[0], levels[1])

    def bca_interval(self, confidence: float) -> tuple[float, float]:
        """The BCa interval at ``confidence``: the finite bootstrap values' quantiles at
        :meth:`bca_levels`; the percentile interval where z0 or a is undefined."""
        if not self.bca_defined:
            return percentile_interval(self.distribution, confidence)
        d = self.distribution[np.isfinite(self.distribution)]
        lo, hi = np.quantile(d, self.bca_levels(confidence))
        return (float(lo), float(hi))

    def bca_p_value(self, null: float = 0.0) -> float:
        """The smallest ``alpha`` at which :meth:`bca_interval` at level ``1 - alpha`` excludes ``null``:
        with ``w = Phi^-1(G(null))`` and ``zeta = (w - z0) / (1 + a (w - z0)) - z0``,
        ``min(1, 2 min(Phi(zeta), 1 - Phi(zeta)))``; 0 where every value lies on one side of ``null``
        or where ``1 + a (w - z0) <= 0`` (no level's end reaches it); :meth:`percentile_p_value`
        where z0 or a is undefined."""
        d = self.distribution[np.isfinite(self.distribution)]
        if d.size == 0 or not math.isfinite(self.estimate):
            return math.nan
        if not self.bca_defined:
            return self.percentile_p_value(null)
        g = _share_below(d, null)
        if g <= 0.0 or g >= 1.0:
            return 0.0
        z0, a = self.bias_correction, self.acceleration
        v = float(special.ndtri(g)) - z0
        den = 1.0 + a * v
        if den <= 0.0:
            return 0.0
        zeta = v / den - z0
        return float(min(1.0, 2.0 * min(special.ndtr(zeta), special.ndtr(-zeta))))

    def to_dict(self) -> dict[str, Any]:
        out = {
            "estimate": self.estimate, "ci": list(self.ci), "confidence": self.confidence, "n": self.n,
            "n_resamples": self.n_resamples, "standard_error": self.standard_error, "defined": self.defined,
        }  # fmt: skip
        if self.method != "percentile":
            out.update(method=self.method, bias_correction=self.bias_correction, acceleration=self.acceleration)
        return out


def _empty(estimate: float, n: int, confidence: float, method: str = "percentile") -> Estimate:
    return Estimate(estimate, (math.nan, math.nan), confidence, n, 0, np.empty(0), method=method)


def undefined(estimate: float = math.nan, *, confidence: float = 0.95) -> Estimate:
    """An estimate without an interval (a statistic undefined on the data, or too few rows)."""
    return _empty(estimate, 0, confidence)


# --------------------------------------------------------------------------- the resamples


def _row_counts(rows: np.ndarray, n: int, valid: np.ndarray | None = None) -> np.ndarray:
    """``(b, n)`` counts of the row indices ``rows`` (b, k) drawn per resample (``valid`` masks draws)."""
    b = rows.shape[0]
    flat = (rows + n * np.arange(b)[:, None]).ravel()
    w = None if valid is None else valid.ravel().astype(np.float64)
    return np.bincount(flat, weights=w, minlength=b * n).reshape(b, n).astype(np.int32)


def resample_counts(
    sizes: Mapping[Hashable, int],
    n_resamples: int,
    rng: np.random.Generator,
    clusters: Mapping[Hashable, ArrayLike] | None = None,
) -> dict[Hashable, np.ndarray]:
    """Per stratum, a ``(n_resamples, rows)`` int array of how often each row was drawn.

    Without a cluster labelling the stratum's n rows are drawn n times with replacement. With
    ``clusters[key]`` (one label per row) the stratum's G clusters are drawn G times with
    replacement, and each drawn cluster's m rows m times with replacement within it (a cluster drawn
    twice is resampled twice): the two-level bootstrap, blocks then rows."""
    out: dict[Hashable, np.ndarray] = {}
    for key, n in sizes.items():
        labels = None if clusters is None or key not in clusters else np.asarray(clusters[key])
        if labels is None or len(np.unique(labels)) <= 1:
            out[key] = _row_counts(rng.integers(0, n, size=(n_resamples, n)), n)
            continue
        if labels.shape != (n,):
            raise ValueError(f"stratum {key!r}: {labels.shape} cluster labels for {n} rows")
        _, cluster_of = np.unique(labels, return_inverse=True)
        order = np.argsort(cluster_of, kind="stable")  # rows grouped by cluster
        size = np.bincount(cluster_of)
        offset = np.concatenate([[0], np.cumsum(size)[:-1]])
        g, widest = size.size, int(size.max())
        picks = rng.integers(0, g, size=(n_resamples, g))
        counts = np.zeros((n_resamples, n), dtype=np.int32)
        for j in range(g):
            c = picks[:, j]
            m = size[c]
            local = np.floor(rng.random((n_resamples, widest)) * m[:, None]).astype(np.int64)
            valid = np.arange(widest)[None, :] < m[:, None]
            rows = order[np.minimum(offset[c][:, None] + local, n - 1)]
            counts += _row_counts(rows, n, valid)
        out[key] = counts
    return out


def bootstrap(
    sizes: Mapping[Hashable, int],
    statistic: Callable[[Weights], ArrayLike],
    *,
    clusters: Mapping[Hashable, ArrayLike] | None = None,
    n_resamples: int = 9999,
    confidence: float = 0.95,
    seed: SeedLike = 0,
    method: str = "percentile",
) -> Estimate:
    """A statistic of weighted rows over strata and its stratified (two-level with ``clusters``)
    bootstrap.

    ``sizes``: rows per stratum. ``statistic(weights)`` takes ``{key: (b, rows) counts}`` for every
    stratum and returns ``(b,)`` values; the point estimate is its value at unit weights. A stratum
    with fewer than 2 rows gives no interval (NaN); an empty one a NaN estimate too. ``method``:
    ``percentile``, or ``bca`` (register A78: the same resamples, plus the statistic on the jackknife
    of every row of every stratum, :func:`jackknife`; the one-level bootstrap only)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "bca" and clusters is not None:
        raise ValueError("the BCa interval is defined for the one-level bootstrap only (no clusters)")
    n = int(sum(sizes.values()))
    if not sizes or min(sizes.values()) == 0:
        return _empty(math.nan, n, confidence, method)
    point = float(np.asarray(statistic({k: np.ones((1, m), dtype=np.int32) for k, m in sizes.items()}))[0])
    if min(sizes.values()) < 2 or n_resamples < 1:
        return _empty(point, n, confidence, method)
    parts = []
    for counts in _batches(sizes, clusters, n_resamples, seed):
        with np.errstate(divide="ignore", invalid="ignore"):
            parts.append(np.asarray(statistic(counts), dtype=float))
    dist = np.concatenate(parts)
    if method == "percentile":
        return Estimate(point, percentile_interval(dist, confidence), confidence, n, n_resamples, dist)
    est = Estimate(point, (math.nan, math.nan), confidence, n, n_resamples, dist, jackknife(sizes, statistic), "bca")
    return replace(est, ci=est.bca_interval(confidence))


def jackknife(sizes: Mapping[Hashable, int], statistic: Callable[[Weights], ArrayLike]) -> tuple[np.ndarray, ...]:
    """Per stratum (in the order of ``sizes``), the statistic at unit weights with each of its rows
    in turn at weight 0 (every other stratum's rows at 1), evaluated :data:`BATCH` rows at a time."""
    out = []
    for key, m in sizes.items():
        parts = []
        for lo in range(0, m, BATCH):
            rows = np.arange(lo, min(lo + BATCH, m))
            w = {k: np.ones((rows.size, n), dtype=np.int32) for k, n in sizes.items()}
            w[key][np.arange(rows.size), rows] = 0
            with np.errstate(divide="ignore", invalid="ignore"):
                parts.append(np.asarray(statistic(w), dtype=float).reshape(rows.size))
        out.append(np.concatenate(parts))
    return tuple(out)


def _design_key(sizes: Mapping[Hashable, int], clusters: Mapping[Hashable, ArrayLike] | None) -> tuple:
    labels = {} if clusters is None else {k: np.asarray(v).tobytes() for k, v in clusters.items() if k in sizes}
    return tuple((repr(k), int(n), labels.get(k, b"")) for k, n in sizes.items())


_CACHE: dict[tuple, list[dict[Hashable, np.ndarray]]] = {}
_CACHE_SIZE = 6


def _batches(
    sizes: Mapping[Hashable, int], clusters: Mapping[Hashable, ArrayLike] | None, n_resamples: int, seed: SeedLike
) -> list[dict[Hashable, np.ndarray]]:
    """The resamples' counts in batches of :data:`BATCH`, drawn from ``seed``. For an integer seed the
    counts of the last few designs (strata sizes, clusters, resamples) are kept: the claims of one
    family, bootstrapped under one seed on the same seeds, then share them (the same counts they would
    draw again)."""
    key = None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        key = (int(seed), int(n_resamples), _design_key(sizes, clusters))
        if key in _CACHE:
            _CACHE[key] = _CACHE.pop(key)  # most recently used last
            return _CACHE[key]
    rng, out, done = _rng(seed), [], 0
    while done < n_resamples:
        b = min(BATCH, n_resamples - done)
        out.append(resample_counts(sizes, b, rng, clusters))
        done += b
    if key is not None:
        _CACHE[key] = out
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
    return out


# --------------------------------------------------------------------------- weighted statistics


def paired_change(
    pairs: Mapping[Hashable, tuple[np.ndarray, np.ndarray]],
    kind: str = "relative",
    group_of: Mapping[Hashable, Hashable] | None = None,
    weights: Mapping[Hashable, float] | None = None,
) -> Callable[[Weights], np.ndarray]:
    """The paper's statistic over strata of seed pairs ``{key: (baseline, treatment)}`` (NaN-free,
    equal length): per group (``group_of``, default each stratum its own) the change of the pooled
    means of its strata, ``relative`` (``sum w t / sum w b - 1``) or ``difference`` (of the means);
    then the mean over groups (or the sum with ``weights`` per group, e.g. +1 and -1 for B - A)."""
    if kind not in ("relative", "difference"):
        raise ValueError(f"kind must be 'relative' or 'difference', got {kind!r}")
    group_of = group_of or {k: k for k in pairs}
    groups = list(dict.fromkeys(group_of[k] for k in pairs))
    members = {g: [k for k in pairs if group_of[k] == g] for g in groups}
    w_group = {g: 1.0 / len(groups) for g in groups} if weights is None else {g: float(weights[g]) for g in groups}

    def stat(w: Weights) -> np.ndarray:
        total = 0.0
        for g in groups:
            sb = sum(w[k] @ pairs[k][0] for k in members[g])
            st = sum(w[k] @ pairs[k][1] for k in members[g])
            with np.errstate(divide="ignore", invalid="ignore"):
                if kind == "relative":
                    change = st / sb - 1.0
                else:
                    n = sum(w[k].sum(axis=-1) for k in members[g])
                    change = (st - sb) / n
            total = total + w_group[g] * change
        return np.asarray(total)

    return stat


def median_event(w: np.ndarray, values: np.ndarray, events: np.ndarray) -> np.ndarray:
    """The Kaplan-Meier median of weighted rows whose only censoring is at the largest value (every
    run followed to the horizon): the smallest event value at which the weighted share solved
    reaches one half, NaN where fewer than half solved (the median lies past the horizon)."""
    order = np.argsort(values, kind="stable")
    x, e = values[order], events[order].astype(bool)
    ww = np.asarray(w, dtype=float)[..., order]
    share = np.cumsum(ww * e, axis=-1) / ww.sum(axis=-1, keepdims=True)
    reached = share >= 0.5
    first = np.argmax(reached, axis=-1)
    return np.where(reached.any(axis=-1), x[first], np.nan)


# --------------------------------------------------------------------------- scipy's bootstrap


@dataclass(frozen=True)
class BootstrapInterval:
    """A bootstrap CI and the bootstrap distribution it is read from (empty when nothing was drawn)."""

    low: float
    high: float
    distribution: np.ndarray


def bootstrap_interval(
    samples: Sequence[np.ndarray],
    statistic: Callable[..., Any],
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: SeedLike = 0,
    method: str = "BCa",
    paired: bool = False,
    vectorized: bool | None = None,
    batch: int | None = None,
) -> BootstrapInterval:
    """The package's one call of ``scipy.stats.bootstrap``, for one sample or equal-length samples
    resampled together (``paired=True``).

    ``statistic``, ``n_resamples``, ``method``, ``vectorized`` and ``batch`` are scipy's;
    ``confidence`` its ``confidence_level``; ``seed`` (an int or a Generator) its ``rng``.

    Degenerate cases: a sample with fewer than 2 entries gives ``(nan, nan)`` and an empty
    distribution (no draw). If BCa is undefined (NaN), the percentile interval of the same bootstrap
    distribution is returned instead (no new resamples are drawn).
    """
    if min(np.shape(x)[-1] for x in samples) < 2:
        return BootstrapInterval(math.nan, math.nan, np.empty(0))
    data = tuple(samples)
    options: dict[str, Any] = {"paired": paired, "vectorized": vectorized, "batch": batch}
    with warnings.catch_warnings():
        # scipy warns (DegenerateDataWarning) when BCa is undefined; we fall back below.
        warnings.simplefilter("ignore", category=stats.DegenerateDataWarning)
        warnings.simplefilter("ignore", category=RuntimeWarning)
        res = stats.bootstrap(
            data, statistic, n_resamples=n_resamples, confidence_level=confidence, method=method,
            rng=_rng(seed), **options,
        )  # fmt: skip
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if method.lower() == "bca" and (math.isnan(low) or math.isnan(high)):
            res = stats.bootstrap(
                data, statistic, n_resamples=0, confidence_level=confidence, method="percentile",
                bootstrap_result=res, rng=_rng(seed), **options,
            )  # fmt: skip
            low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return BootstrapInterval(low, high, np.asarray(res.bootstrap_distribution, dtype=float))


def bootstrap_ci(
    values: ArrayLike,
    statistic: Callable[..., Any] = np.mean,
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: SeedLike = 0,
    method: str = "BCa",
) -> tuple[float, float]:
    """Bootstrap confidence interval of a one-sample statistic (:func:`bootstrap_interval`); NaNs are
    dropped; ``(nan, nan)`` with fewer than 2 values, ``(s, s)`` if all values are equal."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"values must be 1-D, got shape {x.shape}")
    x = x[~np.isnan(x)]
    if x.size >= 2 and np.all(x == x[0]):
        s = float(statistic(x))
        return (s, s)
    ci = bootstrap_interval((x,), statistic, confidence=confidence, n_resamples=n_resamples, seed=seed, method=method)
    return (ci.low, ci.high)


# --------------------------------------------------------------------------- rows through scipy
Strata = Mapping[Hashable, Sequence[ArrayLike]]


def _stratum(cols: Sequence[ArrayLike], key: Hashable) -> tuple[np.ndarray, ...]:
    """Equal-length 1-D columns of one stratum, rows with a NaN in any float column dropped."""
    arrays = tuple(np.asarray(c) for c in cols)
    if not arrays:
        raise ValueError(f"stratum {key!r} has no columns")
    n = arrays[0].shape
    for a in arrays:
        if a.ndim != 1 or a.shape != n:
            raise ValueError(
                f"stratum {key!r}: columns must be 1-D of equal length, got {[x.shape for x in arrays]}"
            )
    keep = np.ones(n, dtype=bool)
    for a in arrays:
        if np.issubdtype(a.dtype, np.floating):
            keep &= ~np.isnan(a)
    return tuple(a[keep] for a in arrays)


def resample_rows(
    strata: Strata,
    statistic: Callable[[dict[Hashable, tuple[np.ndarray, ...]]], ArrayLike],
    *,
    n_resamples: int = 9999,
    confidence: float = 0.95,
    seed: SeedLike = 0,
    method: str = "BCa",
    batch: int | None = None,
) -> Estimate:
    """A statistic of rows over strata and its stratified-bootstrap CI through scipy (rows resampled
    within each stratum, the statistic evaluated on the resampled rows themselves; BCa by default):
    the door for statistics that are not weighted sums (Gehan scores, Kaplan-Meier curves of
    per-seed rows), where :func:`bootstrap` needs a statistic of counts.

    Parameters
    ----------
    strata : mapping
        ``{key: (col_1, ..., col_c)}``: per stratum, equal-length 1-D columns whose row i is one
        resampling unit (e.g. a maze's ``(baseline, treatment)`` per seed: the pair stays paired).
        Strata may differ in length. A row with a NaN in any float column is dropped.
    statistic : callable
        ``statistic({key: (col_1[idx], ..., col_c[idx])})``: each column arrives indexed by the
        same resampled rows, of shape ``(..., n_key)`` (leading batch axes shared by every
        stratum); it returns an array of the leading shape (reduce over the last axis).
    n_resamples, confidence, seed, batch
        As in ``scipy.stats.bootstrap`` (``batch`` bounds the resamples evaluated at once).
    method : {"BCa", "percentile", "basic"}
        scipy's interval; BCa falls back to the percentile interval where it is undefined.

    Returns
    -------
    Estimate
        ``statistic`` of the data, and the CI; the CI is ``(nan, nan)`` if a stratum has fewer
        than 2 rows, the estimate NaN if a stratum is empty.
    """
    if not strata:
        raise ValueError("no strata")
    keys = list(strata)
    data = {k: _stratum(strata[k], k) for k in keys}
    sizes = [data[k][0].size for k in keys]
    if min(sizes) == 0:
        return undefined(confidence=confidence)
    point = float(np.asarray(statistic(data)))

    def on_indices(*idx: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.asarray(
            statistic(
                {
                    k: tuple(c[np.asarray(i, dtype=np.intp)] for c in data[k])
                    for k, i in zip(keys, idx, strict=True)
                }
            )
        )

    ci = bootstrap_interval(
        tuple(np.arange(n) for n in sizes), on_indices, confidence=confidence, n_resamples=n_resamples, seed=seed,
        method=method, vectorized=True, batch=batch,
    )  # fmt: skip
    return Estimate(point, (ci.low, ci.high), confidence, int(sum(sizes)), n_resamples, ci.distribution)
