"""Tests for paper_repro.stats.survival against hand-computed Kaplan–Meier, RMST and log-rank values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as sps

from paper_repro.stats.survival import (
    _rmst_rows,
    compare_rmst_over_tasks,
    km,
    logrank,
    rmst,
)

NR = 999  # bootstrap resamples in tests (speed)


def compare_rmst(b, cb, t, ct, tau, **kwargs):  # type: ignore[no-untyped-def]
    """One task (maze): :func:`compare_rmst_over_tasks` with one ``(b, cb, t, ct)`` and one ``tau``."""
    return compare_rmst_over_tasks([(b, cb, t, ct)], [tau], **kwargs)

# The hand-worked example: 5 runs, the 2nd and 4th capped (censored).
X = [2.0, 3.0, 4.0, 5.0, 6.0]
C = [False, True, False, True, False]


# --------------------------------------------------------------------------- Kaplan–Meier


def test_km_product_limit_by_hand() -> None:
    k = km(X, C)
    # t=2: 5 at risk, 1 solves -> 4/5; t=3 censored; t=4: 3 at risk, 1 solves -> 4/5 * 2/3;
    # t=5 censored; t=6: 1 at risk, 1 solves -> 0.
    np.testing.assert_array_equal(k.time, X)
    np.testing.assert_allclose(k.sf, [0.8, 0.8, 8 / 15, 8 / 15, 0.0])
    np.testing.assert_allclose(k.solved, [0.2, 0.2, 7 / 15, 7 / 15, 1.0])
    assert (k.n, k.events) == (5, 3)


def test_km_greenwood_linear_ci_by_hand() -> None:
    k = km(X, C)
    z = sps.norm.ppf(0.975)
    se2 = 0.8 * math.sqrt(1 / (5 * 4))  # Greenwood: S * sqrt(sum d / (r (r - d)))
    se4 = 8 / 15 * math.sqrt(1 / (5 * 4) + 1 / (3 * 2))
    np.testing.assert_allclose(k.sf_low[[0, 2]], [0.8 - z * se2, 8 / 15 - z * se4])
    np.testing.assert_allclose(k.sf_high[[0, 2]], [1.0, 1.0])  # clipped to 1
    assert math.isnan(k.sf_low[-1])  # undefined where S reaches 0
    np.testing.assert_allclose(k.solved_high[[0, 2]], 1 - k.sf_low[[0, 2]])
    np.testing.assert_allclose(k.solved_low[[0, 2]], [0.0, 0.0])


def test_km_ties() -> None:
    np.testing.assert_allclose(km([1, 2, 2, 3], [0, 0, 0, 0]).sf, [0.75, 0.25, 0.0])
    # A solve and a censoring at the same time: the censored run is still at risk there.
    k = km([2, 2, 3], [False, True, False])
    np.testing.assert_array_equal(k.time, [2, 3])
    np.testing.assert_allclose(k.sf, [2 / 3, 0.0])


def test_km_nan_dropped_empty_steps_and_json() -> None:
    k = km([2, np.nan, 3, 4, 5, 6], [False, False, True, False, True, False])
    np.testing.assert_allclose(k.sf, km(X, C).sf)
    assert k.n == 5
    t, p = k.steps()
    np.testing.assert_array_equal(t, [0, 2, 3, 4, 5, 6])
    np.testing.assert_allclose(p, [0, 0.2, 0.2, 7 / 15, 7 / 15, 1.0])
    d = json.loads(json.dumps(k.to_dict(), allow_nan=False))
    assert d["sf"][0] == pytest.approx(0.8) and d["sf_low"][-1] is None
    e = km([], [])
    assert e.n == 0 and e.time.size == 0
    all_capped = km([5, 5, 5], [True, True, True])
    np.testing.assert_array_equal(all_capped.sf, [1.0])


def test_km_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        km([1, 2], [True])
    with pytest.raises(ValueError):
        km([1, 2], [0, 2])
    with pytest.raises(ValueError):
        km([-1, 2], [0, 0])


# --------------------------------------------------------------------------- RMST


@pytest.mark.parametrize("tau", [0.5, 2.5, 3.0, 5.0])
def test_rmst_without_censoring_is_mean_of_capped_values(tau: float) -> None:
    x = np.array([1.0, 2.0, 2.0, 3.0])
    assert rmst(x, np.zeros(4, bool), tau) == pytest.approx(np.mean(np.minimum(x, tau)))


def test_rmst_censored_by_hand() -> None:
    # Area under S: [0,2) at 1, [2,4) at 0.8, [4,6) at 8/15: 2 + 1.6 + 16/15 = 14/3.
    assert rmst(X, C, 6.0) == pytest.approx(14 / 3)
    assert rmst(X, C, 3.5) == pytest.approx(2 + 0.8 * 1.5)
    # Every run capped at the budget: RMST is the budget.
    assert rmst([300, 300], [True, True], 300) == pytest.approx(300)


def test_rmst_tau_past_a_censored_last_observation_raises() -> None:
    with pytest.raises(ValueError, match="undefined"):
        rmst(X[:4], C[:4], 6.0)  # last observation (5) is censored
    with pytest.raises(ValueError):
        rmst(X, C, 0.0)
    assert rmst(X, C, 8.0) == pytest.approx(14 / 3)  # S is 0 after the last solve
    assert math.isnan(rmst([np.nan], [False], 1.0))


def test_vectorised_rmst_matches_scipy_km() -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        n = int(rng.integers(1, 12))
        x = rng.integers(0, 6, n).astype(float)  # many ties
        c = rng.random(n) < 0.4
        tau = float(rng.integers(1, 7))
        try:
            ref = rmst(x, c, tau)
        except ValueError:
            continue
        assert _rmst_rows(x[None], c[None], tau)[0] == pytest.approx(ref, abs=1e-12)
        checked += 1
    assert checked > 150
    rows = np.array([X, [6, 5, 4, 3, 2]])
    np.testing.assert_allclose(_rmst_rows(rows, np.array([C, C]), 6.0), [14 / 3, rmst(rows[1], C, 6.0)])


# --------------------------------------------------------------------------- log-rank


def test_logrank_hand_value() -> None:
    # a solves at 1, 2; b at 3, 4. At t=1: 4 at risk (2 in a), E_a = 1/2, V = 1/4;
    # t=2: 3 at risk (1 in a), E_a = 1/3, V = 2/9. O_a - E_a = 7/6, V = 17/36, z = 7 / sqrt(17).
    r = logrank([1, 2], [0, 0], [3, 4], [0, 0])
    assert r.statistic == pytest.approx(7 / math.sqrt(17))
    assert r.p_value == pytest.approx(2 * sps.norm.sf(7 / math.sqrt(17)))
    assert (r.n_a, r.n_b, r.events_a, r.events_b) == (2, 2, 2, 2)


def test_logrank_symmetric_and_degenerate() -> None:
    b = [3, 4, 6, 6, 6]
    cb = [False, False, True, True, True]
    ab, ba = logrank(X, C, b, cb), logrank(b, cb, X, C)
    assert ab.statistic == pytest.approx(-ba.statistic) and ab.p_value == pytest.approx(ba.p_value)
    same = logrank(X, C, X, C)
    assert same.statistic == pytest.approx(0.0) and same.p_value == pytest.approx(1.0)
    none = logrank([5, 5], [True, True], [5, 5], [True, True])
    assert math.isnan(none.statistic) and math.isnan(none.p_value)
    assert json.loads(json.dumps(none.to_dict(), allow_nan=False))["p_value"] is None


# --------------------------------------------------------------------------- compare_rmst


def test_compare_rmst_hand_values() -> None:
    t = [1.0, 2.0, 3.0, 4.0, 5.0]
    r = compare_rmst(X, C, t, [False] * 5, 6.0, n_resamples=NR)
    assert (r.n, r.tasks, r.tau) == (5, 1, (6.0,))
    assert r.baseline_rmst == pytest.approx(14 / 3) and r.treatment_rmst == pytest.approx(3.0)
    assert r.rel_change == pytest.approx(3 / (14 / 3) - 1)  # -5/14
    assert r.difference == pytest.approx(3 - 14 / 3)
    assert r.ci_low <= r.rel_change <= r.ci_high
    assert r.diff_ci_low <= r.difference <= r.diff_ci_high
    assert r.per_task == pytest.approx((-5 / 14,))


def test_compare_rmst_exact_halving_has_a_point_ci() -> None:
    b = np.array([10.0, 40.0, 20.0, 80.0, 30.0, 60.0])
    r = compare_rmst(b, [False] * 6, b / 2, [False] * 6, 100.0, n_resamples=NR)
    assert r.rel_change == pytest.approx(-0.5)
    assert (r.ci_low, r.ci_high) == pytest.approx((-0.5, -0.5))  # every resample halves
    assert r.difference == pytest.approx(-np.mean(b) / 2)


def test_compare_rmst_keeps_pairs() -> None:
    # Treatment identical to baseline seed by seed: a paired resample always gives 0 change
    # (an unpaired one would not), and no within-seed swap changes anything (p = 1).
    b = [5.0, 9.0, 2.0, 10.0, 7.0, 10.0]
    cb = [False, False, False, True, False, True]
    r = compare_rmst(b, cb, b, cb, 10.0, n_resamples=NR)
    assert (r.ci_low, r.ci_high, r.diff_ci_low, r.diff_ci_high) == pytest.approx((0, 0, 0, 0))
    assert r.p_value == pytest.approx(1.0)


def test_compare_rmst_exact_permutation_p() -> None:
    # No censoring, tau above every value: the RMST difference is mean(t - b), and with every
    # d = -1 only the two all-same-sign swaps of 2**5 reach |observed|: p = 2/32.
    b = np.array([3.0, 5.0, 4.0, 6.0, 8.0])
    r = compare_rmst(b, [False] * 5, b - 1, [False] * 5, 10.0, n_resamples=NR)
    assert r.difference == pytest.approx(-1.0)
    assert r.p_value == pytest.approx(2 / 32)


def test_compare_rmst_deterministic_and_seeded() -> None:
    rng = np.random.default_rng(3)
    b = rng.uniform(50, 300, 12)
    cb = b > 250
    b[cb] = 300
    t = b * rng.uniform(0.4, 1.1, 12)
    ct = np.zeros(12, bool)
    r1 = compare_rmst(b, cb, t, ct, 300, n_resamples=NR, seed=11)
    assert r1 == compare_rmst(b, cb, t, ct, 300, n_resamples=NR, seed=11)
    r2 = compare_rmst(b, cb, t, ct, 300, n_resamples=NR, seed=12)
    assert r2.rel_change == r1.rel_change and (r2.ci_low, r2.ci_high) != (r1.ci_low, r1.ci_high)
    gen = compare_rmst(b, cb, t, ct, 300, n_resamples=NR, seed=np.random.default_rng(11))
    assert (gen.ci_low, gen.ci_high) == (r1.ci_low, r1.ci_high)


def test_compare_rmst_drops_nan_seed_from_both_arms() -> None:
    t = [1.0, 2.0, np.nan, 4.0, 5.0]
    r = compare_rmst(X, C, t, [False] * 5, 6.0, n_resamples=NR)
    kept = [0, 1, 3, 4]
    assert r.n == 4
    assert r.baseline_rmst == pytest.approx(rmst(np.take(X, kept), np.take(C, kept), 6.0))
    assert math.isnan(compare_rmst([np.nan], [False], [1.0], [False], 2.0).rel_change)


def test_compare_rmst_single_seed_has_no_interval() -> None:
    r = compare_rmst([4.0], [False], [2.0], [False], 5.0)
    assert r.rel_change == pytest.approx(-0.5)
    assert math.isnan(r.ci_low) and math.isnan(r.p_value)


def test_compare_rmst_over_tasks() -> None:
    t1 = [1.0, 2.0, 3.0, 4.0, 5.0]
    b2 = [10.0, 20.0, 30.0, 40.0, 50.0]
    tasks = [(X, C, t1, [False] * 5), (b2, [False] * 5, [5.0, 10.0, 15.0, 20.0, 25.0], [False] * 5)]
    r = compare_rmst_over_tasks(tasks, [6.0, 60.0], n_resamples=NR)
    assert r.tasks == 2 and r.n == 5
    assert r.per_task == pytest.approx((-5 / 14, -0.5))
    assert r.rel_change == pytest.approx((-5 / 14 - 0.5) / 2)
    assert r.difference == pytest.approx(((3 - 14 / 3) + (15 - 30)) / 2)
    assert r.ci_low <= r.rel_change <= r.ci_high
    one = compare_rmst_over_tasks(tasks[:1], [6.0], n_resamples=NR)
    assert one.per_task == pytest.approx((-5 / 14,)) and one.tasks == 1
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["tau"] == [6.0, 60.0] and len(d["per_task"]) == 2


def test_compare_rmst_errors() -> None:
    with pytest.raises(ValueError, match="tau"):
        compare_rmst_over_tasks([(X, C, X, C)], [6.0, 7.0])
    with pytest.raises(ValueError, match="same number"):
        compare_rmst(X, C, X[:4], C[:4], 6.0)
    with pytest.raises(ValueError, match="undefined"):
        compare_rmst(X, C, [*X[:4], 5.0], [*C[:4], True], 6.0)
    with pytest.raises(ValueError):
        compare_rmst_over_tasks([], [])
