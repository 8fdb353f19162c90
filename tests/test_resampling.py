"""Tests for paper_repro.stats.resampling: the stratified, two-level bootstrap and its weighted
statistics, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from paper_repro.stats.resampling import (
    bootstrap,
    median_event,
    paired_change,
    resample_counts,
)


def weighted_mean(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A statistic of counts for the tests: sum(w x) / sum(w) per resample."""
    return (w @ x) / w.sum(axis=-1)


def test_counts_of_one_level_resamples_draw_every_stratum_its_own_size() -> None:
    c = resample_counts({"a": 5, "b": 2}, 300, np.random.default_rng(0))
    assert c["a"].shape == (300, 5) and c["b"].shape == (300, 2)
    assert (c["a"].sum(axis=1) == 5).all() and (c["b"].sum(axis=1) == 2).all()
    assert (c["a"] >= 0).all() and len({tuple(r) for r in c["a"]}) > 50  # they vary


def test_two_level_counts_draw_whole_clusters_then_rows_within_them() -> None:
    """Clusters of 1 and 3 rows: a cluster drawn k times gets k times its size in draws of its own
    rows, and the two clusters are drawn 2 times in all."""
    labels = np.array([0, 1, 1, 1])
    c = resample_counts({"s": 4}, 2000, np.random.default_rng(1), clusters={"s": labels})["s"]
    first, rest = c[:, 0], c[:, 1:].sum(axis=1)
    assert set(first.tolist()) <= {0, 1, 2}
    assert (rest == 3 * (2 - first)).all()
    assert abs(np.mean(first == 2) - 0.25) < 0.05 and abs(np.mean(first == 0) - 0.25) < 0.05


def test_the_bootstrap_of_a_mean_and_its_p_value() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    est = bootstrap({"x": 5}, lambda w: weighted_mean(w["x"], x), n_resamples=4000, seed=0)
    assert est.estimate == pytest.approx(4.0)
    lo, hi = est.ci
    assert lo < 4.0 < hi and 1.0 <= lo and hi <= 10.0
    assert est.n == 5 and est.n_resamples == 4000 and est.distribution.size == 4000
    assert est.p_value() < 0.01  # every value is positive: no resample mean reaches 0
    p = est.p_value(3.0)
    lo_p, hi_p = est.interval(1 - p + 1e-9)  # the CI at level 1 - p just reaches the null
    assert lo_p <= 3.0 + 1e-9 or hi_p >= 3.0 - 1e-9
    again = bootstrap({"x": 5}, lambda w: weighted_mean(w["x"], x), n_resamples=4000, seed=0)
    assert np.array_equal(again.distribution, est.distribution)  # the seed alone decides


def test_degenerate_strata() -> None:
    one = bootstrap({"x": 1}, lambda w: weighted_mean(w["x"], np.array([2.0])), n_resamples=100)
    assert one.estimate == 2.0 and all(math.isnan(v) for v in one.ci)
    empty = bootstrap({"x": 0}, lambda w: w["x"].sum(axis=-1), n_resamples=100)
    assert math.isnan(empty.estimate)


def test_paired_change_by_hand() -> None:
    pairs = {"a": (np.array([1.0, 2.0]), np.array([2.0, 2.0])), "b": (np.array([2.0, 2.0]), np.array([1.0, 1.0]))}
    unit = {k: np.ones((1, 2)) for k in pairs}
    # per stratum: a 4/3 - 1 = 1/3, b 2/4 - 1 = -1/2; the mean over them -1/12
    assert paired_change(pairs)(unit)[0] == pytest.approx(-1 / 12)
    # differences of the means: a (4 - 3) / 2, b (2 - 4) / 2
    assert paired_change(pairs, "difference")(unit)[0] == pytest.approx((0.5 - 1.0) / 2)
    # one group of both strata: the pooled means, 6 / 7 - 1
    assert paired_change(pairs, group_of={"a": 0, "b": 0})(unit)[0] == pytest.approx(6 / 7 - 1)
    # B - A with weights +1 / -1
    assert paired_change(pairs, group_of={"a": "A", "b": "B"}, weights={"A": -1.0, "B": 1.0})(unit)[0] == pytest.approx(
        -0.5 - 1 / 3
    )
    # a weight of 2 on the first pair of a: (2 * 2 + 2) / (2 * 1 + 2) - 1 = 1/2
    w = {"a": np.array([[2, 1]]), "b": np.ones((1, 2))}
    assert paired_change({"a": pairs["a"]})({"a": w["a"]})[0] == pytest.approx(0.5)


def test_median_event_by_hand() -> None:
    x, e = np.array([1.0, 2.0, 3.0, 10.0]), np.array([True, True, True, False])
    assert median_event(np.ones((1, 4)), x, e)[0] == 2.0  # a half solved by 2
    assert median_event(np.array([[0, 1, 1, 2]]), x, e)[0] == 3.0
    assert math.isnan(median_event(np.array([[0, 1, 0, 3]]), x, e)[0])  # a quarter solved: past the horizon


def test_the_two_level_bootstrap_carries_the_clusters_variance() -> None:
    """Two calibration draws whose seeds differ by a shift: resampling the draws too widens the CI
    of the mean; with one draw the two designs are the same resamples."""
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.normal(0, 1, 20), rng.normal(3, 1, 20)])
    labels = np.repeat([0, 1], 20)

    def stat(w):
        return weighted_mean(w["s"], x)

    flat = bootstrap({"s": 40}, stat, n_resamples=3000, seed=0)
    two = bootstrap({"s": 40}, stat, n_resamples=3000, seed=0, clusters={"s": labels})
    assert (two.ci[1] - two.ci[0]) > 2 * (flat.ci[1] - flat.ci[0])
    same = bootstrap({"s": 40}, stat, n_resamples=3000, seed=0, clusters={"s": np.zeros(40)})
    assert np.array_equal(same.distribution, flat.distribution)


def test_the_engine_leaves_numpy_global_generator_alone_and_depends_on_its_seed_only() -> None:
    from paper_repro.stats.resampling import bootstrap, paired_change, resample_rows

    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    pairs = {"m": (np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5, 1.5, 2.0, 2.0]))}
    a = bootstrap({"m": 4}, paired_change(pairs), n_resamples=299, seed=5)
    b = bootstrap({"m": 4}, paired_change(pairs), n_resamples=299, seed=np.random.default_rng(5))
    rows = resample_rows({"m": pairs["m"]}, lambda d: d["m"][1].mean(axis=-1) / d["m"][0].mean(axis=-1) - 1,
                         n_resamples=299, seed=5)  # fmt: skip
    assert np.array_equal(np.random.get_state()[1], before)
    assert a.ci == b.ci and a.estimate == rows.estimate
