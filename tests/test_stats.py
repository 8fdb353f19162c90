"""Tests for paper_repro.stats.paired against hand-computed values."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from paper_repro.stats.paired import (
    PairedComparison,
    TostResult,
    bootstrap_ci,
    compare_paired,
    mean_ci_over_runs,
    min_detectable_effect,
    relative_change,
    stability_metrics,
    tost_paired,
    tost_proportions_paired,
)

NR = 999  # bootstrap resamples in tests (speed)


# --------------------------------------------------------------------------- relative_change


def test_relative_change_hand_values() -> None:
    np.testing.assert_array_equal(relative_change([10, 20], [5, 15]), [-0.5, -0.25])
    np.testing.assert_allclose(relative_change([100.0], [53.0]), [-0.47])


def test_relative_change_errors_and_nan() -> None:
    with pytest.raises(ValueError):
        relative_change([1, 2], [1, 2, 3])
    with pytest.raises(ValueError):
        relative_change([0, 2], [1, 2])
    out = relative_change([1.0, np.nan, 4.0], [2.0, 1.0, 2.0])
    assert out[0] == 1.0 and math.isnan(out[1]) and out[2] == -0.5


# --------------------------------------------------------------------------- bootstrap_ci


def test_bootstrap_ci_contains_mean_within_range() -> None:
    x = np.array([3.1, 4.7, 2.2, 9.8, 5.5, 4.1, 3.3, 6.0, 2.9, 4.4])
    lo, hi = bootstrap_ci(x, n_resamples=NR, seed=1)
    assert x.min() <= lo < x.mean() < hi <= x.max()


def test_bootstrap_ci_degenerate() -> None:
    assert bootstrap_ci([2.5] * 7, n_resamples=NR) == (2.5, 2.5)
    assert bootstrap_ci([2.5, 2.5, np.nan], n_resamples=NR) == (2.5, 2.5)
    lo, hi = bootstrap_ci([1.0], n_resamples=NR)
    assert math.isnan(lo) and math.isnan(hi)
    lo, hi = bootstrap_ci([], n_resamples=NR)
    assert math.isnan(lo) and math.isnan(hi)


def test_bootstrap_ci_bca_fallback_to_percentile() -> None:
    # BCa is undefined for the median here (scipy returns nan); percentile is used instead.
    x = [1.0, 1.0, 1.0, 1.0, 5.0]
    lo, hi = bootstrap_ci(x, np.median, n_resamples=NR, seed=0)
    assert not (math.isnan(lo) or math.isnan(hi))
    assert 1.0 <= lo <= hi <= 5.0


def test_bootstrap_ci_deterministic() -> None:
    x = np.random.default_rng(5).lognormal(size=10)
    a = bootstrap_ci(x, n_resamples=NR, seed=7)
    assert a == bootstrap_ci(x, n_resamples=NR, seed=7)
    assert a == bootstrap_ci(x, n_resamples=NR, seed=np.random.default_rng(7))
    assert a != bootstrap_ci(x, n_resamples=NR, seed=8)


@settings(max_examples=25, deadline=None, database=None)
@given(st.lists(st.floats(min_value=-1e3, max_value=1e3, allow_nan=False), min_size=2, max_size=12))
def test_bootstrap_ci_property_within_range(xs: list[float]) -> None:
    x = np.array(xs)
    lo, hi = bootstrap_ci(x, n_resamples=199, seed=0)
    tol = 1e-9 * (1 + np.abs(x).max())
    assert x.min() - tol <= lo <= hi <= x.max() + tol


# --------------------------------------------------------------------------- compare_paired


def test_compare_paired_half_of_baseline() -> None:
    base = np.array([812.0, 1030.0, 655.0, 1420.0, 990.0, 770.0, 1205.0, 880.0, 1111.0, 934.0])
    res = compare_paired(base, 0.5 * base, n_resamples=NR)
    assert isinstance(res, PairedComparison)
    assert res.n == 10
    assert res.mean_rel_change == -0.5
    assert res.median_rel_change == -0.5
    assert (res.ci_low, res.ci_high) == (-0.5, -0.5)
    assert res.baseline_mean == pytest.approx(base.mean())
    assert res.treatment_mean == pytest.approx(0.5 * base.mean())
    assert res.test == "wilcoxon"
    # all 10 differences negative with distinct magnitudes: exact two-sided p = 2 / 2**10
    assert res.p_value == pytest.approx(2 / 1024, rel=1e-12)
    assert res.p_value < 0.05
    assert res.t_p_value == pytest.approx(sps.ttest_rel(0.5 * base, base).pvalue)
    assert res.mde_rel == 0.0  # zero spread of relative changes


def test_compare_paired_wilcoxon_matches_scipy() -> None:
    base = np.array([10.0, 12.0, 9.0, 15.0, 11.0, 13.0])
    treat = np.array([11.0, 10.5, 9.0, 12.5, 7.0, 13.8])
    res = compare_paired(base, treat, n_resamples=NR)
    assert res.p_value == sps.wilcoxon(treat - base).pvalue
    assert res.t_p_value == pytest.approx(sps.ttest_rel(treat, base).pvalue)
    rel = (treat - base) / base
    assert res.mean_rel_change == pytest.approx(rel.mean())
    assert res.median_rel_change == pytest.approx(np.median(rel))
    assert res.ci_low <= res.mean_rel_change <= res.ci_high
    assert res.mde_rel == pytest.approx(min_detectable_effect(float(np.std(rel, ddof=1)), 6))


def test_compare_paired_nan_pairs_dropped() -> None:
    base = np.array([10.0, 12.0, np.nan, 15.0, 11.0, 13.0, 9.0])
    treat = np.array([8.0, 10.5, 9.0, 12.5, np.nan, 11.8, 8.5])
    keep = ~(np.isnan(base) | np.isnan(treat))
    a = compare_paired(base, treat, n_resamples=NR, seed=3)
    b = compare_paired(base[keep], treat[keep], n_resamples=NR, seed=3)
    assert a.n == 5
    assert a == b


def test_compare_paired_degenerate() -> None:
    res = compare_paired([5.0, 6.0, 7.0], [5.0, 6.0, 7.0], n_resamples=NR)
    assert res.mean_rel_change == 0.0
    assert math.isnan(res.p_value) and math.isnan(res.t_p_value)
    one = compare_paired([5.0], [4.0], n_resamples=NR)
    assert one.n == 1 and one.mean_rel_change == pytest.approx(-0.2)
    assert math.isnan(one.p_value) and math.isnan(one.ci_low) and math.isnan(one.mde_rel)
    empty = compare_paired([np.nan], [1.0], n_resamples=NR)
    assert empty.n == 0 and math.isnan(empty.mean_rel_change)
    with pytest.raises(ValueError):
        compare_paired([1.0, 2.0], [1.0])


def test_compare_paired_to_dict_json() -> None:
    d = compare_paired([5.0], [4.0], n_resamples=NR).to_dict()
    assert d["n"] == 1 and type(d["n"]) is int
    assert d["p_value"] is None and d["test"] == "wilcoxon"
    assert type(d["mean_rel_change"]) is float
    json.dumps(d, allow_nan=False)


def test_compare_paired_deterministic() -> None:
    rng = np.random.default_rng(0)
    base = rng.lognormal(3, 0.5, 10)
    treat = base * rng.uniform(0.4, 0.9, 10)
    a = compare_paired(base, treat, n_resamples=NR, seed=11)
    assert a == compare_paired(base, treat, n_resamples=NR, seed=11)


# --------------------------------------------------------------------------- TOST


def test_tost_equivalent_hand_computed() -> None:
    base = np.array([10.0, 11.0, 12.0, 13.0, 14.0])
    d = np.array([0.1, -0.1, 0.2, 0.0, -0.2])
    res = tost_paired(base, base + d, margin=1.0)
    assert isinstance(res, TostResult)
    n, m, s = 5, d.mean(), d.std(ddof=1)
    se = s / math.sqrt(n)
    assert res.mean_diff == pytest.approx(m)
    assert res.p_lower == pytest.approx(sps.t.sf((m + 1.0) / se, n - 1))
    assert res.p_upper == pytest.approx(sps.t.cdf((m - 1.0) / se, n - 1))
    assert res.p_value == max(res.p_lower, res.p_upper)
    half = sps.t.ppf(0.95, n - 1) * se
    assert (res.ci_low, res.ci_high) == pytest.approx((m - half, m + half))
    assert res.equivalent


def test_tost_not_equivalent_when_margin_below_mean() -> None:
    base = np.arange(1.0, 11.0)
    d = 0.5 + np.array([0.01, -0.02, 0.03, 0.0, -0.01, 0.02, -0.03, 0.01, 0.0, -0.01])
    res = tost_paired(base, base + d, margin=0.3)
    assert not res.equivalent
    assert res.p_value == max(res.p_lower, res.p_upper)
    assert res.p_upper > 0.5  # mean clearly above +margin
    assert res.ci_low > 0.3


def test_tost_degenerate() -> None:
    base = np.array([1.0, 2.0, 3.0])
    inside = tost_paired(base, base + 0.25, margin=0.5)
    assert inside.equivalent and inside.p_value == 0.0
    assert inside.ci_low == inside.ci_high == inside.mean_diff
    outside = tost_paired(base, base + 0.75, margin=0.5)
    assert not outside.equivalent and outside.p_value == 1.0
    short = tost_paired([1.0], [1.0], margin=0.5)
    assert short.n == 1 and not short.equivalent and math.isnan(short.p_value)
    assert short.to_dict()["p_value"] is None
    with pytest.raises(ValueError):
        tost_paired(base, base, margin=0.0)


def test_tost_proportions_paired() -> None:
    b = np.array([1, 1, 0, 1, 1, 0, 1, 1, 1, 0], dtype=bool)
    t = np.array([1, 1, 0, 1, 0, 1, 1, 1, 1, 0], dtype=bool)
    res = tost_proportions_paired(b, t, margin=0.4)
    ref = tost_paired(b.astype(float), t.astype(float), 0.4)
    assert res == ref
    assert res.mean_diff == 0.0
    assert res.p_value == max(res.p_lower, res.p_upper)
    with pytest.raises(ValueError):
        tost_proportions_paired([0.5, 1.0], [1.0, 1.0], 0.2)


# --------------------------------------------------------------------------- MDE


def test_mde_known_value_and_power() -> None:
    mde = min_detectable_effect(1.0, 10)
    assert mde == pytest.approx(0.996, abs=0.01)
    df, nc = 9, mde * math.sqrt(10)
    tc = sps.t.ppf(0.975, df)
    assert sps.nct.sf(tc, df, nc) + sps.nct.cdf(-tc, df, nc) == pytest.approx(0.8, abs=1e-6)
    assert min_detectable_effect(2.0, 10) == pytest.approx(2 * mde)


def test_mde_simulation() -> None:
    # Monte-Carlo power of the paired t-test at the MDE (SE of the estimate ~0.003).
    rng = np.random.default_rng(123)
    x = rng.standard_normal((20000, 10)) + min_detectable_effect(1.0, 10)
    power = np.mean(sps.ttest_1samp(x, 0.0, axis=1).pvalue < 0.05)
    assert power == pytest.approx(0.8, abs=0.015)


def test_mde_monotone_and_degenerate() -> None:
    vals = [min_detectable_effect(1.0, n) for n in (2, 3, 5, 10, 20, 50)]
    assert all(a > b for a, b in itertools.pairwise(vals))
    assert math.isfinite(vals[0])
    assert math.isnan(min_detectable_effect(1.0, 1))
    assert math.isnan(min_detectable_effect(math.nan, 10))
    assert min_detectable_effect(0.0, 10) == 0.0


# --------------------------------------------------------------------------- stability


def test_stability_constant_curve() -> None:
    m = stability_metrics(np.full(50, 3.0))
    assert m == {"std": 0.0, "total_variation": 0.0, "oscillations": 0.0}


def test_stability_alternating_curve() -> None:
    m = stability_metrics(np.tile([1.0, -1.0], 20))
    assert m["oscillations"] == 1.0
    assert m["std"] == 1.0
    assert m["total_variation"] == 2.0


def test_stability_hand_computed_with_warmup_and_nan() -> None:
    # floor(0.2 * 6) = 1 episode dropped, then the NaN: [1, 3, 5, 4]
    m = stability_metrics([100.0, 1.0, 3.0, np.nan, 5.0, 4.0], warmup_frac=0.2)
    assert m["std"] == pytest.approx(math.sqrt(2.1875))
    assert m["total_variation"] == pytest.approx((5 / 3) / (13 / 4))
    assert m["oscillations"] == 0.5


def test_stability_too_short() -> None:
    m = stability_metrics([1.0, 2.0, np.nan, 3.0], warmup_frac=0.25)
    assert all(math.isnan(v) for v in m.values())
    assert math.isnan(stability_metrics(np.zeros(10))["total_variation"])


# --------------------------------------------------------------------------- mean_ci_over_runs


def test_mean_ci_over_runs_ragged() -> None:
    mean, lo, hi = mean_ci_over_runs([np.array([1.0, 2.0, 3.0]), [3.0, 4.0], [5.0]])
    assert mean.shape == lo.shape == hi.shape == (3,)
    h0 = sps.t.ppf(0.975, 2) * 2.0 / math.sqrt(3)
    h1 = sps.t.ppf(0.975, 1) * math.sqrt(2) / math.sqrt(2)
    np.testing.assert_allclose(mean[:2], [3.0, 3.0])
    np.testing.assert_allclose(lo[:2], [3.0 - h0, 3.0 - h1])
    np.testing.assert_allclose(hi[:2], [3.0 + h0, 3.0 + h1])
    assert np.isnan([mean[2], lo[2], hi[2]]).all()


def test_mean_ci_over_runs_nan_and_identical() -> None:
    mean, lo, hi = mean_ci_over_runs([[2.0, np.nan], [2.0, 1.0], [2.0, 3.0]], confidence=0.9)
    assert (mean[0], lo[0], hi[0]) == (2.0, 2.0, 2.0)
    h = sps.t.ppf(0.95, 1) * math.sqrt(2) / math.sqrt(2)
    assert (mean[1], lo[1], hi[1]) == pytest.approx((2.0, 2.0 - h, 2.0 + h))
    empty = mean_ci_over_runs([])
    assert all(a.size == 0 for a in empty)
