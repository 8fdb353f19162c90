"""The BCa interval of the resampling engine (register A78, ``bootstrap(..., method="bca")``): scipy's
BCa on the same bootstrap distribution, the percentile interval at z0 = a = 0, the p-value dual to
the interval, the percentile results left as they were, and the undefined cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from paper_repro.stats.resampling import (
    Estimate,
    bootstrap,
    jackknife,
    jackknife_acceleration,
    paired_change,
    percentile_interval,
)


def weighted_mean(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A statistic of counts for the tests: sum(w x) / sum(w) per resample."""
    return (w @ x) / w.sum(axis=-1)

RNG = np.random.default_rng(20261225)
X = RNG.lognormal(0.0, 1.0, 60)  # a skewed sample: BCa moves the interval to the right
Y = RNG.lognormal(0.3, 1.2, 40)


def _mean_of_x(w: dict) -> np.ndarray:
    return weighted_mean(w["x"], X)


def _ratio(w: dict) -> np.ndarray:
    return weighted_mean(w["y"], Y) / weighted_mean(w["x"], X)


def test_bca_is_scipys_on_the_same_bootstrap_distribution() -> None:
    """One stratum (a mean) and two (a ratio of two independent samples' means: scipy resamples each
    sample on its own, the stratified bootstrap): the engine's z0, jackknife acceleration and
    adjusted quantiles give scipy's BCa interval on scipy's own bootstrap values, to rounding."""
    cases = (
        ({"x": X.size}, _mean_of_x, (X,), np.mean),
        ({"x": X.size, "y": Y.size}, _ratio, (X, Y), lambda a, b, axis=-1: b.mean(axis=axis) / a.mean(axis=axis)),
    )
    for sizes, stat, data, sp_stat in cases:
        for confidence in (0.95, 1 - 0.05 / 12):
            res = stats.bootstrap(data, sp_stat, n_resamples=1999, confidence_level=confidence, method="BCa",
                                  rng=np.random.default_rng(1))  # fmt: skip
            point = float(np.asarray(stat({k: np.ones((1, n)) for k, n in sizes.items()}))[0])
            est = Estimate(point, (math.nan, math.nan), confidence, sum(sizes.values()), 1999,
                           np.asarray(res.bootstrap_distribution), jackknife(sizes, stat), "bca")  # fmt: skip
            assert est.bca_interval(confidence) == pytest.approx(tuple(res.confidence_interval), rel=1e-12)


def test_jackknife_leaves_each_row_out() -> None:
    jk = jackknife({"x": X.size, "y": Y.size}, _ratio)
    assert [j.size for j in jk] == [X.size, Y.size]
    assert jk[0][3] == pytest.approx(Y.mean() / np.delete(X, 3).mean())
    assert jk[1][7] == pytest.approx(np.delete(Y, 7).mean() / X.mean())
    # the one-sample acceleration of a mean: sum d^3 / (6 (sum d^2)^1.5), d the deviations from the mean
    d = X - X.mean()
    assert jackknife_acceleration(jackknife({"x": X.size}, _mean_of_x)) == pytest.approx(
        np.sum(d**3) / (6 * np.sum(d**2) ** 1.5)
    )
    assert math.isnan(jackknife_acceleration((np.ones(5),)))  # every value equal
    assert math.isnan(jackknife_acceleration((np.array([1.0, np.inf, 2.0]),)))


def test_bca_agrees_with_scipy_for_large_b() -> None:
    """Independent resamples, 49,999 each: the engine's BCa interval of a mean and scipy's agree
    closely, and both lie to the right of the percentile interval (the sample is right-skewed)."""
    est = bootstrap({"x": X.size}, _mean_of_x, n_resamples=49_999, seed=3, method="bca")
    res = stats.bootstrap((X,), np.mean, n_resamples=49_999, method="BCa", rng=np.random.default_rng(5))
    lo, hi = res.confidence_interval
    assert est.ci == pytest.approx((lo, hi), rel=0.02)
    assert est.acceleration > 0 and est.ci[0] > percentile_interval(est.distribution, 0.95)[0]


def test_zero_bias_and_acceleration_give_the_percentile_interval() -> None:
    """With z0 = 0 and a = 0 the adjusted levels are alpha / 2 and 1 - alpha / 2 exactly."""
    d = np.random.default_rng(2).standard_normal(4001)
    d -= np.median(d)  # half the values below 0, one at 0 (ties half): G(0) = 1/2, z0 = 0
    flat = (np.array([-1.0, 1.0, -1.0, 1.0]),)  # a symmetric jackknife: a = 0
    est = Estimate(0.0, (math.nan, math.nan), 0.95, 4, d.size, d, flat, "bca")
    assert est.bias_correction == 0.0 and est.acceleration == 0.0 and est.bca_defined
    for confidence in (0.5, 0.9, 0.95, 0.99):
        assert est.bca_levels(confidence) == pytest.approx(((1 - confidence) / 2, (1 + confidence) / 2))
        assert est.bca_interval(confidence) == pytest.approx(percentile_interval(d, confidence), rel=1e-12)
    for null in (-1.5, -0.3, 0.7, 2.0):  # no ties at these nulls: the percentile p-value
        assert est.bca_p_value(null) == pytest.approx(est.percentile_p_value(null), abs=1e-12)


@pytest.mark.parametrize(("sizes", "stat"), [({"x": 60}, _mean_of_x), ({"x": 60, "y": 40}, _ratio)])
def test_bca_p_value_is_dual_to_the_interval(sizes: dict, stat: object) -> None:
    """The BCa interval at level 1 - p has an end at the null (between the two bootstrap values
    around it); a tenth narrower (level 1 - 1.1 p) it excludes the null, a tenth wider (1 - 0.9 p)
    it contains it, each to one gap between neighbouring bootstrap values."""
    est = bootstrap(sizes, stat, n_resamples=4999, seed=11, method="bca")
    d = np.sort(est.distribution)
    for null in np.quantile(d, [0.003, 0.01, 0.03, 0.2, 0.6, 0.9, 0.985]):
        p = est.bca_p_value(null)
        assert 0.0 < p < 1.0
        k = np.searchsorted(d, null)
        gap = d[k] - d[k - 1]
        lo, hi = est.bca_interval(1.0 - p)
        end = lo if abs(lo - null) < abs(hi - null) else hi
        assert d[k - 1] <= end <= d[k], (null, p, lo, hi)
        lo, hi = est.bca_interval(1.0 - 1.1 * p)  # narrower: excludes the null
        assert lo > null - gap or hi < null + gap
        lo, hi = est.bca_interval(1.0 - 0.9 * p)  # wider: contains it
        assert lo - gap <= null <= hi + gap
    assert est.bca_p_value(d[0] - 1.0) == 0.0 and est.bca_p_value(d[-1] + 1.0) == 0.0
    # at the estimate, w = z0 and zeta = -z0: p = 2 Phi(-|z0|), 1 only without a bias correction
    assert est.bca_p_value(est.estimate) == pytest.approx(2 * special.ndtr(-abs(est.bias_correction)))


def test_bca_p_value_formula(monkeypatch: pytest.MonkeyPatch) -> None:
    """``zeta = (w - z0) / (1 + a (w - z0)) - z0`` at ``w = Phi^-1(G(null))``; 0 beyond every level."""
    est = bootstrap({"x": 60, "y": 40}, _ratio, n_resamples=999, seed=5, method="bca")
    d, z0, a = est.distribution, est.bias_correction, est.acceleration
    null = float(np.quantile(d, 0.04))
    g = (np.sum(d < null) + np.sum(d <= null)) / (2 * d.size)
    v = special.ndtri(g) - z0
    zeta = v / (1 + a * v) - z0
    assert est.bca_p_value(null) == pytest.approx(2 * min(special.ndtr(zeta), special.ndtr(-zeta)))

    # an acceleration too large for any level's end to reach a null far in the left tail
    monkeypatch.setattr(Estimate, "acceleration", property(lambda self: 0.5))
    low = float(np.quantile(d, 0.002))
    v = special.ndtri((np.sum(d < low) + np.sum(d <= low)) / (2 * d.size)) - est.bias_correction
    assert 1 + 0.5 * v <= 0 and est.bca_p_value(low) == 0.0
    levels = [est.bca_levels(c)[0] for c in (0.9, 0.99, 0.999999)]
    assert min(levels) > (np.sum(d < low) + np.sum(d <= low)) / (2 * d.size)  # no lower end goes below it


def test_method_switches_ci_interval_and_p_value_and_keeps_the_percentile_ones() -> None:
    pairs = {m: (RNG.lognormal(3, 1, n), RNG.lognormal(2.8, 1, n)) for m, n in (("a", 30), ("b", 20))}
    sizes = {m: 30 if m == "a" else 20 for m in pairs}
    stat = paired_change(pairs, "relative")
    per = bootstrap(sizes, stat, n_resamples=999, seed=7)
    bca = bootstrap(sizes, stat, n_resamples=999, seed=7, method="bca")
    assert per.method == "percentile" and per.jackknife == () and "method" not in per.to_dict()
    np.testing.assert_array_equal(per.distribution, bca.distribution)  # the same resamples
    assert per.estimate == bca.estimate
    assert bca.ci == bca.bca_interval(0.95) == bca.interval(0.95) and bca.ci != per.ci
    assert bca.p_value() == bca.bca_p_value() and per.p_value() == per.percentile_p_value()
    assert per.ci == percentile_interval(per.distribution, 0.95) == per.interval(0.95)
    assert per.bca_interval(0.9) == per.interval(0.9)  # no jackknife: a undefined, the percentile one
    assert bca.to_dict()["method"] == "bca" and math.isfinite(bca.to_dict()["acceleration"])
    with pytest.raises(ValueError, match="method must be one of"):
        bootstrap(sizes, stat, n_resamples=9, method="studentized")
    with pytest.raises(ValueError, match="one-level bootstrap only"):
        bootstrap(sizes, stat, n_resamples=9, method="bca", clusters={"a": np.arange(30) % 5})


def test_undefined_bca_falls_back_to_the_percentile_interval() -> None:
    """Every bootstrap value on one side of the estimate (z0 infinite), or too few rows."""
    d = np.linspace(1.0, 2.0, 101)
    est = Estimate(0.5, (math.nan, math.nan), 0.95, 4, d.size, d, (np.array([0.0, 1.0, 3.0]),), "bca")
    assert est.bias_correction == -math.inf and not est.bca_defined
    assert est.bca_interval(0.95) == percentile_interval(d, 0.95)
    assert est.bca_p_value(0.0) == est.percentile_p_value(0.0) == 0.0
    tiny = bootstrap({"x": 1}, lambda w: w["x"] @ np.ones(1), n_resamples=9, method="bca")
    assert math.isnan(tiny.ci[0]) and math.isnan(tiny.p_value()) and tiny.method == "bca"
