"""Tests for paper_repro.study.verdicts against hand-computed labels, Holm adjustments, Gehan scores and
RMSTs, and against the package's single-maze comparisons where they coincide."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from paper_repro.stats.resampling import resample_rows
from paper_repro.stats.survival import compare_rmst_over_tasks, p_faster_censored, stratified_rmst_difference
from paper_repro.study.verdicts import direction, flip, holm, replication, size

NR = 2000  # bootstrap resamples in tests (speed)
NAN = math.nan


# --------------------------------------------------------------------------- direction, size


@pytest.mark.parametrize(
    ("ci", "label"),
    [
        ((-0.5, -0.1), "decrease"),
        ((0.1, 0.5), "increase"),
        ((-0.1, 0.1), "undetermined"),
        ((-0.5, 0.0), "undetermined"),  # 0 on an end: not excluded
        ((0.0, 0.5), "undetermined"),
        ((NAN, 0.5), "undetermined"),
        ((-0.5, NAN), "undetermined"),
    ],
)
def test_direction(ci: tuple[float, float], label: str) -> None:
    assert direction(ci) == label


def test_direction_rejects_reversed_ci() -> None:
    with pytest.raises(ValueError, match="low"):
        direction((0.5, 0.1))


@pytest.mark.parametrize(
    ("ci", "paper", "tol", "label"),
    [
        # the paper's -47 % cut, band [-0.57, -0.37]
        ((-0.5, -0.4), -0.47, 0.1, "as paper"),
        ((-0.57, -0.37), -0.47, 0.1, "as paper"),  # ends included
        ((-0.75, -0.65), -0.47, 0.1, "larger"),  # a -70 % cut is a larger cut
        ((-0.2, -0.1), -0.47, 0.1, "smaller"),
        ((-0.3, 0.1), -0.47, 0.1, "smaller"),  # magnitudes along the cut [-0.1, 0.3] < 0.37
        ((0.05, 0.6), -0.47, 0.1, "smaller"),  # an increase: less than no cut
        ((-0.6, -0.5), -0.47, 0.1, "undetermined"),  # straddles the band's edge
        ((-0.8, -0.57), -0.47, 0.1, "undetermined"),  # touches it
        ((-0.8, -0.2), -0.47, 0.1, "undetermined"),  # contains it
        # a positive paper value, band [0.25, 0.35]
        ((0.4, 0.5), 0.3, 0.05, "larger"),
        ((0.1, 0.2), 0.3, 0.05, "smaller"),
        ((-0.5, -0.4), 0.3, 0.05, "smaller"),
        ((0.26, 0.34), 0.3, 0.05, "as paper"),
        # paper == 0: magnitude |effect|, band [-0.05, 0.05]
        ((-0.02, 0.03), 0.0, 0.05, "as paper"),
        ((0.1, 0.2), 0.0, 0.05, "larger"),
        ((-0.3, -0.1), 0.0, 0.05, "larger"),
        ((0.0, 0.2), 0.0, 0.05, "undetermined"),
        ((NAN, NAN), -0.47, 0.1, "undetermined"),
        ((-0.5, -0.4), NAN, 0.1, "undetermined"),
    ],
)
def test_size(ci: tuple[float, float], paper: float, tol: float, label: str) -> None:
    assert size(ci, paper, tol) == label


def test_size_rejects_negative_tol() -> None:
    with pytest.raises(ValueError, match="tol"):
        size((-0.5, -0.4), -0.47, -0.1)


# --------------------------------------------------------------------------- Holm


def test_holm_by_hand() -> None:
    # sorted: d .005, a .01, c .03, b .04 (m = 4): 4 * .005 = .02; max(.02, 3 * .01) = .03;
    # max(.03, 2 * .03) = .06; max(.06, 1 * .04) = .06. Sequential: .005 <= .0125, .01 <= .0167,
    # .03 > .025 stops.
    h = holm({"a": 0.01, "b": 0.04, "c": 0.03, "d": 0.005}, alpha=0.05)
    assert list(h) == ["a", "b", "c", "d"]  # the input's key order
    adj = {k: v["p_adjusted"] for k, v in h.items()}
    assert adj == pytest.approx({"a": 0.03, "b": 0.06, "c": 0.06, "d": 0.02})
    assert {k: v["reject"] for k, v in h.items()} == {"a": True, "b": False, "c": False, "d": True}
    assert {k: v["rank"] for k, v in h.items()} == {"a": 2, "b": 4, "c": 3, "d": 1}


def test_holm_monotone_and_capped() -> None:
    h = holm({"x": 0.02, "y": 0.021})  # 2 * .02 = .04 > .021: monotone max
    assert h["x"]["p_adjusted"] == pytest.approx(0.04)
    assert h["y"]["p_adjusted"] == pytest.approx(0.04)
    h = holm({"x": 0.8, "y": 0.9})  # 1.6 capped at 1
    assert h["x"]["p_adjusted"] == 1.0 and h["y"]["p_adjusted"] == 1.0
    assert not h["x"]["reject"]


def test_holm_nan_counts_in_m_and_is_never_rejected() -> None:
    h = holm({"a": NAN, "b": 0.02})
    assert h["b"]["p_adjusted"] == pytest.approx(0.04) and h["b"]["reject"]
    assert math.isnan(h["a"]["p_adjusted"]) and not h["a"]["reject"] and h["a"]["rank"] == 2


def test_holm_rejects_invalid_p() -> None:
    with pytest.raises(ValueError, match="p-value"):
        holm({"a": 1.5})


# --------------------------------------------------------------------------- stratified bootstrap


def test_stratified_bootstrap_resamples_rows_within_each_stratum() -> None:
    seen: list[tuple[int, ...]] = []

    def stat(d: dict) -> np.ndarray:
        for k, (x, y) in d.items():
            np.testing.assert_array_equal(y, 10 * x)  # a row's columns stay together
            assert np.all(x // 100 == {"a": 1, "b": 2}[k])  # rows never leave their stratum
        seen.append((d["a"][0].shape[-1], d["b"][0].shape[-1]))
        return np.mean(d["a"][0], axis=-1) - np.mean(d["b"][0], axis=-1)

    xa, xb = 100 + np.arange(7.0), 200 + np.arange(3.0)
    est, lo, hi = resample_rows({"a": (xa, 10 * xa), "b": (xb, 10 * xb)}, stat, n_resamples=NR)
    assert est == pytest.approx(np.mean(xa) - np.mean(xb))
    assert lo < est < hi
    assert (7, 3) in seen  # bootstrap resamples keep each stratum's size


def test_stratified_bootstrap_small_strata() -> None:
    def stat(d: dict) -> np.ndarray:
        return np.mean(d["a"][0], axis=-1)

    est, lo, hi = resample_rows({"a": ([3.0],)}, stat)
    assert est == 3.0 and math.isnan(lo) and math.isnan(hi)
    assert all(math.isnan(v) for v in resample_rows({"a": ([NAN],)}, stat))


# --------------------------------------------------------------------------- P(faster), censored


def test_p_faster_censored_by_hand() -> None:
    # x1=1 (solved) beats y=2, y=5 (capped, 5 >= 1) and y=4: 3 wins. x2=3 loses to y=2, beats y=5
    # capped and y=4: 2 wins, 1 loss. x3=5 capped loses to y=2 and y=4 (solved before 5), ties y=5
    # capped. (5 + 1/2) / 9.
    p = p_faster_censored([1, 3, 5], [False, False, True], [2, 5, 4], [False, True, False])
    assert p == pytest.approx(11 / 18)


@pytest.mark.parametrize(
    ("x", "xc", "y", "yc", "p"),
    [
        (4.0, False, 4.0, True, 1.0),  # solved at 4, the other capped at 4: sooner
        (4.0, True, 4.0, False, 0.0),
        (6.0, False, 4.0, True, 0.5),  # capped at 4 before the other solved at 6: cannot order
        (4.0, False, 4.0, False, 0.5),  # solved at the same count
        (3.0, True, 9.0, True, 0.5),  # both capped, whatever the budgets
    ],
)
def test_p_faster_censored_single_pairs(x: float, xc: bool, y: float, yc: bool, p: float) -> None:
    assert p_faster_censored([x], [xc], [y], [yc]) == p


def test_p_faster_every_lazy_run_beats_every_capped_run() -> None:
    assert p_faster_censored([100, 200, 300], [False] * 3, [1000, 1000], [True, True]) == 1.0
    # a capped lazy run ties the capped traditional runs: (4 wins + 2 ties / 2) / 6
    assert p_faster_censored(
        [100, 200, 1000], [False, False, True], [1000, 1000], [True, True]
    ) == pytest.approx(5 / 6)


def test_p_faster_without_censoring_is_mann_whitney() -> None:
    rng = np.random.default_rng(2)
    x, y = rng.integers(0, 10, 15).astype(float), rng.integers(0, 12, 11).astype(float)  # with ties
    u_x = sps.mannwhitneyu(x, y).statistic  # #(x > y) + #ties / 2
    assert p_faster_censored(x, np.zeros(15, bool), y, np.zeros(11, bool)) == pytest.approx(
        1 - u_x / (15 * 11)
    )


def test_p_faster_censored_drops_nan_and_empty() -> None:
    assert p_faster_censored([1.0, NAN], [False, False], [2.0], [False]) == 1.0
    assert math.isnan(p_faster_censored([NAN], [False], [2.0], [False]))


# --------------------------------------------------------------------------- RMST

# The survival tests' example: KM S = 1 on [0, 2), 0.8 on [2, 4), 8/15 on [4, 6), 0 from 6.
X = [2.0, 3.0, 4.0, 5.0, 6.0]
C = [False, True, False, True, False]


def test_stratified_rmst_difference_by_hand() -> None:
    # no censoring: RMST = mean(min(v, tau)). a (tau 8): baseline 6, treatment (2 + 3 + 8) / 3 = 13/3;
    # c (tau 10): 5 and 5. Difference: mean(-5/3, 0) = -5/6; relative: mean(13/18 - 1, 0) = -5/36.
    f2, f3 = [False] * 2, [False] * 3
    b = {"a": ([4.0, 6.0, 8.0], f3), "c": ([5.0, 5.0], f2)}
    t = {"a": ([2.0, 3.0, 10.0], f3), "c": ([5.0, 5.0], f2)}
    tau = {"a": 8.0, "c": 10.0}
    est, lo, hi = stratified_rmst_difference(b, t, tau, n_resamples=NR)
    assert est == pytest.approx(-5 / 6) and lo <= est <= hi
    assert stratified_rmst_difference(b, t, tau, relative=True, n_resamples=NR).estimate == pytest.approx(
        -5 / 36
    )


def test_stratified_rmst_difference_one_maze_matches_compare_rmst() -> None:
    rng = np.random.default_rng(4)
    tb, tt = rng.exponential(60, 25), rng.exponential(35, 25)
    b, cb = np.minimum(tb, 100.0), tb >= 100.0
    t, ct = np.minimum(tt, 100.0), tt >= 100.0
    c = compare_rmst_over_tasks([(b, cb, t, ct)], [100.0], n_resamples=NR, seed=3)
    d = stratified_rmst_difference({"m": (b, cb)}, {"m": (t, ct)}, 100.0, n_resamples=NR, seed=3)
    r = stratified_rmst_difference(
        {"m": (b, cb)}, {"m": (t, ct)}, 100.0, relative=True, n_resamples=NR, seed=3
    )
    assert tuple(d) == pytest.approx((c.difference, c.diff_ci_low, c.diff_ci_high))
    assert tuple(r) == pytest.approx((c.rel_change, c.ci_low, c.ci_high))


def test_stratified_rmst_difference_checks_tau() -> None:
    with pytest.raises(ValueError, match="past the last observation"):
        stratified_rmst_difference(
            {"a": ([1.0, 2.0], [False, True])}, {"a": ([1.0, 1.5], [False, False])}, 3.0
        )


# --------------------------------------------------------------------------- replication


def test_replication() -> None:
    r = replication((-0.5, -0.3), -0.4, (-0.35, -0.1), -0.2, (0.01, 0.39))
    assert r == {"cis_overlap": True, "diff_contains_zero": False, "a_in_b": False, "b_in_a": False}
    r = replication((-0.5, -0.3), -0.4, (-0.3, -0.1), -0.2, (-0.05, 0.4))  # touching ends overlap
    assert r == {"cis_overlap": True, "diff_contains_zero": True, "a_in_b": False, "b_in_a": False}
    r = replication((-0.5, -0.3), -0.4, (-0.45, -0.2), -0.35, (-0.2, 0.3))
    assert r == {"cis_overlap": True, "diff_contains_zero": True, "a_in_b": True, "b_in_a": True}
    r = replication((-0.5, -0.4), -0.45, (0.1, 0.2), 0.15, (NAN, NAN))
    assert r == {"cis_overlap": False, "diff_contains_zero": None, "a_in_b": False, "b_in_a": False}


@pytest.mark.parametrize(
    ("a", "b", "kind"),
    [
        ("decrease", "increase", "hard"),
        ("decrease", "undetermined", "soft"),
        ("undetermined", "increase", "soft"),
        ("decrease", "decrease", "none"),
        ("undetermined", "undetermined", "none"),
        ("as paper", "smaller", "hard"),
        ("larger", "undetermined", "soft"),
        ("loss", "no loss", "hard"),
        ("loss", "not informative", "soft"),
        ("decrease", "borderline", "soft"),
        ("adaptive faster", "control faster", "hard"),
        ("adaptive faster", "no difference detected", "soft"),
    ],
)
def test_flip(a: str, b: str, kind: str) -> None:
    assert flip(a, b) == kind


def test_transfers_rule_of_the_classic_control_study() -> None:
    from paper_repro.study.verdicts import transfers

    assert transfers((0.01, 0.2), (0.3, 0.5)) == {"time_saved": True, "performance_kept": True, "transfers": True}
    assert transfers((0.0, 0.2), (0.3, 0.6))["time_saved"] is False  # a CI touching 0 saves nothing
    assert transfers((0.1, 0.2), (0.1, 0.49)) == {"time_saved": True, "performance_kept": False, "transfers": False}
