"""The primary endpoints of a run against hand-computed values, the paired stratified bootstrap,
and the labels Holm's correction gives a family (register A54-A56)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from paper_repro.core.config import make_config
from paper_repro.store.result import RunResult
from paper_repro.study.claims import CLAIMS, Measurement
from paper_repro.study.endpoints import (
    compute_horizon,
    compute_to_solve,
    env_steps_to_solve,
    fixed_schedule_compute,
    paired_estimate,
    realised_rate,
    success_after_fixed_schedule,
    updates_to_solve,
)
from paper_repro.study.rules import decide_families

B = 1000  # a budget of 1000 env steps; C3 = 200, so the traditional arm makes 800 updates


def run(solved: bool, step: int, updates: int, end_step: int, end_updates: int, **kw) -> RunResult:
    r = RunResult.empty(make_config("5x5:2", "lazy", max_env_steps=6 * B, min_episodes=3), 0, 8)
    r.counters.update(solved=solved, env_steps=end_step, updates=end_updates, **kw)
    if solved:
        r.counters.update(solved_step=step, solved_updates=updates)
    return r


def test_the_horizon_is_what_the_traditional_budget_costs() -> None:
    assert compute_horizon(2.0, B) == 1000 + 2 * 800
    assert compute_horizon(32.0, 300_000) == 300_000 + 32 * 299_800


def test_compute_to_solve_restricted_to_the_horizon() -> None:
    assert compute_to_solve(run(True, 500, 100, 900, 200), 2.0, B) == (700.0, True, True)
    # solved, but later than the horizon (2600 at rho 2): counts the horizon, not solved within it
    assert compute_to_solve(run(True, 3000, 600, 3100, 620), 2.0, B) == (2600.0, False, True)
    # unsolved, followed past the horizon: counts the horizon
    assert compute_to_solve(run(False, 0, 0, 6000, 900), 2.0, B) == (2600.0, False, True)
    # unsolved and stopped short of the horizon: flagged (the cap bound before it)
    assert compute_to_solve(run(False, 0, 0, 1500, 300), 2.0, B) == (2600.0, False, False)


def test_counts_to_solve_restricted_to_the_budget() -> None:
    r = run(True, 1200, 250, 1500, 300)
    assert env_steps_to_solve(r, B) == (1000.0, False, True)  # solved after B steps
    assert updates_to_solve(r, B) == (250.0, True, True)


def test_fixed_schedule_and_its_success() -> None:
    r = run(True, 500, 100, 900, 200, budget_env_steps=400, budget_updates=50, shortest_path_length=8)
    assert fixed_schedule_compute(r, 2.0) == 500.0
    r.episodes["path_length"] = [-1, 9, 8, 8]
    assert success_after_fixed_schedule(r) == 1.0  # the third episode's path (min_episodes = 3)
    r.episodes["path_length"] = [8, 8, 9]
    assert success_after_fixed_schedule(r) == 0.0
    r.episodes["path_length"] = [8, 8]
    assert math.isnan(success_after_fixed_schedule(r))


def test_realised_rate_up_to_the_solve() -> None:
    assert realised_rate(run(True, 600, 100, 900, 150)) == 100 / 400
    assert realised_rate(run(False, 0, 0, 1200, 250)) == 250 / 1000


def test_paired_bootstrap_by_hand_and_its_dual_p_value() -> None:
    b = np.array([10.0, 20.0, 30.0, 40.0])
    t = b / 2  # every pair halves: the relative change is -0.5 in every resample
    got = paired_estimate({"m": (b, t)}, n_resamples=999, seed=1)
    assert got["estimate"] == pytest.approx(-0.5)
    assert got["ci"] == pytest.approx([-0.5, -0.5]) and got["p_value"] == 0.0 and got["n"] == 4
    # the mean over two mazes of (sum t / sum b - 1); a NaN pair is dropped from its maze only
    two = paired_estimate({"a": (b, t), "b": ([1.0, 1.0, math.nan], [2.0, 2.0, 5.0])}, n_resamples=99)
    assert two["estimate"] == pytest.approx((-0.5 + 1.0) / 2) and two["n"] == 6
    # strata pooled into one maze (two seed sets of one maze)
    pooled = paired_estimate({("m", "A"): (b, t), ("m", "B"): (b, b)}, group_of={("m", "A"): "m", ("m", "B"): "m"},
                              n_resamples=99)  # fmt: skip
    assert pooled["estimate"] == pytest.approx(150 / 200 - 1)
    diff = paired_estimate({"m": ([0.0, 1.0, 1.0], [1.0, 1.0, 1.0])}, kind="difference", n_resamples=99)
    assert diff["estimate"] == pytest.approx(1 / 3)


def test_the_p_value_is_dual_to_the_percentile_interval() -> None:
    rng = np.random.default_rng(0)
    b = rng.uniform(1, 2, 30)
    t = b * rng.uniform(0.7, 1.2, 30)
    got = paired_estimate({"m": (b, t)}, n_resamples=1999, seed=3, family_size=12)
    lo, hi = got["ci"]
    assert (lo > 0 or hi < 0) == (got["p_value"] < 0.05)
    flo, fhi = got["ci_family"]
    assert flo <= lo and fhi >= hi  # the family's level is wider


def _m(cid: str, ours: float, p: float, ci_family: tuple[float, float]) -> Measurement:
    return Measurement(cid, ours, ci_family[0], ci_family[1], 10, details={"p_value": p, "ci_family": list(ci_family)})


def test_holm_within_a_family_decides_the_direction_and_the_bonferroni_ci_the_size() -> None:
    family = [c for c in CLAIMS.values() if c.family == "compute.rho2"]
    assert len(family) == 12
    ms = [_m(c.id, -0.5, 0.5, (-0.6, 0.1)) for c in family]
    ms[0] = _m(family[0].id, -0.45, 0.001, (-0.55, -0.40))  # 0.001 * 12 < 0.05: Holm rejects
    ms[1] = _m(family[1].id, -0.45, 0.01, (-0.55, -0.40))  # 0.01 * 11 > 0.05: not rejected
    decide_families(ms)
    assert ms[0].direction == "decrease" and ms[0].size == "as paper"  # lazy.10: -0.4779 ± 0.10
    assert ms[1].direction == "undetermined"
    assert ms[0].details["p_holm"] == pytest.approx(0.012) and ms[0].verdict == "decrease, as paper"
    assert all(m.direction == "undetermined" for m in ms[2:])


def test_no_loss_labels() -> None:
    ids = [c.id for c in CLAIMS.values() if c.family == "no_loss300"]
    ms = [_m(ids[0], 0.0, 1.0, (-0.05, 0.05)), _m(ids[1], -0.3, 0.001, (-0.4, -0.2)), _m(ids[2], -0.1, 0.2, (-0.3, 0.1))]
    decide_families(ms)
    assert [m.equivalence for m in ms] == ["no loss", "loss", "undetermined"]
    assert [m.size for m in ms] == [None, None, None]


def _summary(seeds: list[int], cal: list[int], b: list[float], t: list[float], labels: tuple[str, str]) -> dict:
    from paper_repro.store.provenance import registry_hash

    claim = {"ours": sum(t) / sum(b) - 1, "ci_low": -0.6, "ci_high": -0.4, "direction": labels[0], "size": labels[1],
             "equivalence": None, "details": {"values": {"seeds": seeds, "baseline": b, "treatment": t}}}  # fmt: skip
    return {"seeds": seeds, "calibration_seeds": cal, "claims_registry": registry_hash(),
            "claims": {"primary.compute.rho2.lazy.10": claim}}  # fmt: skip


def test_pool_two_sets_and_the_replication_check() -> None:
    from paper_repro.study.pooling import pool

    a = _summary([1, 2, 3], [10], [10.0, 20.0, 30.0], [5.0, 10.0, 15.0], ("decrease", "as paper"))
    b = _summary([4, 5, 6], [20], [10.0, 10.0, 10.0], [5.0, 5.0, 5.0], ("undetermined", "as paper"))
    out = pool(a, b, n_resamples=199)
    m = out["claims"]["primary.compute.rho2.lazy.10"]
    assert m["ours"] == pytest.approx(45 / 90 - 1) and m["n"] == 6  # the pooled pairs
    rep = out["replication"]["claims"]["primary.compute.rho2.lazy.10"]
    assert rep["difference_b_minus_a"]["estimate"] == pytest.approx(0.0)  # both sets halve
    assert rep["flip"] == {"direction": "soft", "size": "none", "equivalence": "none"}
    assert out["replication"]["hard_flips"] == [] and out["replication"]["soft_flips"] == ["primary.compute.rho2.lazy.10"]
    with pytest.raises(ValueError, match="overlap"):
        pool(a, a)
    with pytest.raises(ValueError, match="different claims registries"):
        pool(a, {**b, "claims_registry": "0" * 16})
    assert out["claims_registry"] == a["claims_registry"]


def test_pooled_power_by_hand() -> None:
    from paper_repro.study.claims import AFFORDABLE_SEEDS_PER_MAZE, CLAIMS
    from paper_repro.study.pooling import power

    cid = "primary.compute.rho2.lazy.10"
    c = CLAIMS[cid]
    lo_band = c.paper - c.tolerance  # the size's nearest edge for an estimate of -0.1
    # family-level CI of half-width 0.2 at 40 pairs around -0.1: direction needs 40 (0.2/0.1)^2 = 160
    # pairs per maze; the size, clearing the band's upper edge, 40 (0.2 / gap)^2
    undecided = Measurement(cid, -0.1, -0.25, 0.05, 40, details={"ci_family": [-0.3, 0.1]})
    undecided.direction, undecided.size = "undetermined", "undetermined"
    settled = Measurement("primary.updates.lazy.10", -0.5, -0.6, -0.4, 40, details={"ci_family": [-0.7, -0.3]})
    settled.direction = "decrease"
    mean = Measurement("primary.updates.lazy.mean", -0.5, -0.6, -0.4, 120, details={"ci_family": [-0.7, -0.3]})
    mean.direction = "decrease"
    out = power([undecided, settled, mean])
    assert set(out["claims"]) == {cid, "primary.updates.lazy.10"}  # the averages over mazes are not sized
    r = out["claims"][cid]
    gap = min(abs(-0.1 - lo_band), abs(-0.1 - (c.paper + c.tolerance)))
    assert r["seeds_to_settle"] == {"direction": 160, "size": max(40, math.ceil(40 * (0.2 / gap) ** 2))}
    assert r["affordable"]["direction"] == (160 <= AFFORDABLE_SEEDS_PER_MAZE)
    assert out["claims"]["primary.updates.lazy.10"]["seeds_to_settle"] == {"direction": 0}  # no size: no paper value


def test_a_no_loss_label_where_the_baseline_rarely_succeeds_is_not_informative() -> None:
    ids = [c.id for c in CLAIMS.values() if c.family == "no_loss_h"]
    ms = [_m(ids[0], 0.0, 1.0, (-0.05, 0.05)), _m(ids[1], -0.3, 0.001, (-0.4, -0.2))]
    ms[0].details["informative"] = False  # the CI [-0.05, 0.05] would read "no loss"
    decide_families(ms)
    assert [m.equivalence for m in ms] == ["not informative", "loss"]


def test_a_label_that_changes_with_the_bootstrap_seed_reads_borderline() -> None:
    family = [c for c in CLAIMS.values() if c.family == "compute.rho2"]
    ms = [_m(c.id, -0.5, 0.5, (-0.6, 0.1)) for c in family]
    # claim 0 rejected under every seed (p * 12 < 0.05); claim 1 under one seed of three
    ms[0].details["monte_carlo"] = {"p_value": [0.001] * 3, "ci_family": [[-0.6, -0.41]] * 3}
    ms[1].details["monte_carlo"] = {"p_value": [0.001, 0.5, 0.5], "ci_family": [[-0.6, -0.41], [-0.6, 0.1], [-0.6, 0.1]]}
    for m in ms[2:]:
        m.details["monte_carlo"] = {"p_value": [0.5] * 3, "ci_family": [[-0.6, 0.1]] * 3}
    decide_families(ms)
    assert ms[0].direction == "decrease" and ms[0].details["monte_carlo"]["agreement"] == 1.0
    assert ms[1].direction == "borderline" and ms[1].details["monte_carlo"]["bootstrap_seeds"] == 3
    assert ms[1].details["monte_carlo"]["labels"]["direction"] == {"decrease": 1, "undetermined": 2}
    assert ms[1].details["monte_carlo"]["agreement"] == pytest.approx(2 / 3)


def test_pool_resamples_the_calibration_draws_and_checks_the_yoked_control() -> None:
    from paper_repro.study.pooling import pool

    a = _summary([1, 2, 3, 4], [10], [10.0, 20.0, 30.0, 40.0], [5.0, 10.0, 15.0, 25.0], ("decrease", "as paper"))
    b = _summary([5, 6, 7, 8], [20], [10.0, 10.0, 10.0, 12.0], [5.0, 5.0, 6.0, 5.0], ("decrease", "as paper"))
    for s, labels in ((a, "adaptive faster"), (b, "control faster")):
        v = s["claims"]["primary.compute.rho2.lazy.10"]["details"]["values"]
        v["draws"] = [0, 0, 1, 1]
        s["claims"]["ctrl.yoked.rho2.10"] = {"ours": -0.1, "ci_low": -0.2, "ci_high": 0.1, "verdict": labels,
                                             "details": {"values": dict(v)}}  # fmt: skip
    out = pool(a, b, n_resamples=199)
    m = out["claims"]["primary.compute.rho2.lazy.10"]
    assert m["details"]["ci_fixed_T"] and m["details"]["calibration_widening"] > 0  # two draws per set
    assert m["details"]["monte_carlo"]["bootstrap_seeds"] >= 20
    rep = out["replication"]
    assert rep["claims"]["ctrl.yoked.rho2.10"]["flip"] == {"verdict": "hard"}
    assert "ctrl.yoked.rho2.10" in rep["hard_flips"]
