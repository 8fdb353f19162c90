"""The declared design of the complete algorithm, the A/A control, the tuned fixed interval and the
why's vocabulary (register A71-A75, A77): hand-checked properties a user relies on."""

from __future__ import annotations

import numpy as np
import pytest

from paper_repro import make_config
from paper_repro.agent.trainer import seed_streams
from paper_repro.core.config import config_hash
from paper_repro.study.claims import CLAIMS, TUNING_GRID, WHY_MARGIN, Measurement, follow_factor
from paper_repro.study.rules import decide, family_labels, minimum_detectable_effect, yoked_label
from paper_repro.study.scales import SCALES


def test_the_aa_stream_keeps_layout_and_network_and_changes_exploration_and_replay() -> None:
    own, other = seed_streams(7), seed_streams(7, 1)
    for name in ("layout", "init"):
        assert np.array_equal(own[name].generate_state(4), other[name].generate_state(4))
    for name in ("explore", "replay"):
        assert not np.array_equal(own[name].generate_state(4), other[name].generate_state(4))
    assert not np.array_equal(seed_streams(7, 1)["explore"].generate_state(4), seed_streams(7, 2)["explore"].generate_state(4))


def test_the_stream_field_is_out_of_the_run_key_at_its_default() -> None:
    c = make_config("10x10", "traditional")
    assert "stream" not in c.to_dict()
    assert config_hash(c, 0) == config_hash(make_config("10x10", "traditional", stream=0), 0)
    assert config_hash(c, 0) != config_hash(make_config("10x10", "traditional", stream=1), 0)
    with pytest.raises(ValueError, match="stream"):
        make_config("10x10", "traditional", stream=-1)


@pytest.mark.parametrize("scale", ["quick", "powered", "powered_b", "why"])
def test_every_evaluation_seed_has_its_own_calibration_seeds(scale: str) -> None:
    p = SCALES[scale]
    k = p.calibration_per_seed
    assert k >= 3
    for maze in p.mazes:
        units = [p.calibration_seeds_of(maze, s) for s in p.seeds_for(maze)]
        flat = [c for u in units for c in u]
        assert all(len(u) == k for u in units) and len(set(flat)) == len(flat)  # shared with no other seed
        assert not set(flat) & set(p.seeds)
        assert set(p.signal_seeds(maze)) <= set(flat)
        assert set(p.tuning_pool(maze)) <= set(flat)


def test_the_two_powered_sets_calibrate_on_disjoint_seeds() -> None:
    a, b = SCALES["powered"], SCALES["powered_b"]
    assert not set(a.calibration_seeds) & set(b.calibration_seeds)
    assert a.tuning_seeds == 30 and a.aa_mazes == ("10x10", "15x15") and a.pooled_t


def test_follow_factor_reaches_every_horizon_for_the_grid() -> None:
    budget, c3 = 300_000, 200
    for n in TUNING_GRID:
        steps = follow_factor(n) * budget
        assert (steps - c3) // n >= budget - c3  # the B - C3 updates of the traditional arm's budget
    assert follow_factor(1) == 6 and follow_factor(12) == 12


def test_yoked_vocabulary_by_hand() -> None:
    assert yoked_label((-0.30, -0.05), WHY_MARGIN) == "adaptive faster"
    assert yoked_label((0.02, 0.40), WHY_MARGIN) == "control faster"
    assert yoked_label((-0.10, 0.12), WHY_MARGIN) == "equivalent"
    assert yoked_label((-0.20, 0.12), WHY_MARGIN) == "undetermined"
    assert yoked_label((float("nan"), 0.1), WHY_MARGIN) == "inconclusive"
    # (1.959964 + 0.841621) x 0.1
    assert minimum_detectable_effect(0.1) == pytest.approx(0.2801585, abs=1e-6)


def test_a_yoked_claim_carries_its_mde_and_one_label_under_every_bootstrap_seed() -> None:
    m = Measurement("ctrl.yoked.rho2.15", -0.02, -0.10, 0.08, 600,
                    details={"standard_error": 0.05, "monte_carlo": {"ci": [[-0.10, 0.08], [-0.11, 0.07]]}})
    assert decide(m) == "equivalent" and m.mde == pytest.approx(0.14008, abs=1e-4)
    m2 = Measurement("why.rho2.half", -0.02, -0.10, 0.08, 600,
                     details={"standard_error": 0.05, "monte_carlo": {"ci": [[-0.10, 0.08], [-0.20, 0.07]]}})
    assert decide(m2) == "borderline"


def test_the_aa_family_labels_directions_and_no_loss() -> None:
    fam = [cid for cid, c in CLAIMS.items() if c.family == "ctrl.aa"]
    assert len(fam) == 14 and all(CLAIMS[c].paper in (None, "no loss") for c in fam)
    rows = {cid: {"estimate": 0.01, "p_value": 0.5, "ci_family": [-0.05, 0.06], "informative": True} for cid in fam}
    rows["ctrl.aa.compute.rho2.10"].update(p_value=1e-6, estimate=-0.3)  # rejected at any Holm level
    got = family_labels(rows)
    assert got["ctrl.aa.compute.rho2.10"][0] == "decrease"
    assert got["ctrl.aa.no_loss300.10"][2] == "no loss"  # CI's lower end above -0.10
    assert got["ctrl.aa.updates.15"][1] is None  # no size label against the paper


def test_the_tuned_families_are_primary_with_twelve_claims_each() -> None:
    for rho in ("rho2", "rho32"):
        fam = [c for c in CLAIMS.values() if c.family == f"vs_tuned.{rho}"]
        assert len(fam) == 12 and all(c.primary and c.paper is None for c in fam)


def test_the_answer_bolds_only_per_maze_losses_and_marks_disagreeing_cells() -> None:
    from paper_repro.report.answer import DISAGREE, _short

    loss = {"ours": -0.25, "ci_low": -0.33, "ci_high": -0.16, "equivalence": "loss", "direction": "decrease"}
    diluted = {"ours": -0.09, "ci_low": -0.13, "ci_high": -0.06, "equivalence": "not informative", "direction": "decrease"}
    assert _short(loss, True).startswith("**") and not _short(loss, True, per_maze=False).startswith("**")
    assert not _short(diluted, True, per_maze=False).startswith("**")
    holm = {"ours": -0.25, "ci_low": -0.46, "ci_high": -0.03, "direction": "undetermined"}  # 95 % CI below 0
    assert _short(holm, False).endswith(DISAGREE)
    settled = {"ours": -0.37, "ci_low": -0.57, "ci_high": -0.17, "direction": "decrease"}
    assert not _short(settled, False).endswith(DISAGREE)


def test_a_tiny_per_seed_reproduction_plans_measures_and_recomputes_the_new_families(tmp_path) -> None:
    """The complete algorithm end to end on a tiny protocol: the plan's phases run the calibration,
    tuning grid, sweep (with the tuned, A/A and pooled-T arms) and yoked runs; the new families are
    measured, and recomputed from the per-run table alone they agree to the last bit."""
    import json

    from paper_repro.reproduce import calibration_record, protocol_record
    from paper_repro.study import dataset
    from paper_repro.study.context import Context
    from paper_repro.study.plan import calibration_runs, matching_runs, sweep_order, yoked_runs
    from paper_repro.study.primary import primary_claims
    from paper_repro.study.rules import decide, decide_families
    from paper_repro.study.scales import PAPER_MAZES, Protocol

    tiny = Protocol("tiny_per_seed", (0, 1), PAPER_MAZES, (1,), (("max_env_steps", 1500), ("min_episodes", 10)),
                    n_resamples=99, calibration_seeds=tuple(range(10_000, 10_006)), controls=(), why_factors=(0.5, 2.0),
                    calibration_per_seed=3, calibration_start=10_000, tuning_seeds=3, aa_mazes=("10x10", "15x15"),
                    pooled_t=True)  # fmt: skip
    sweep = {"results_dir": tmp_path, "workers": 1, "executor": None, "scheduler": None, "progress": False}
    ctx = Context(tiny, sweep, figures_dir=tmp_path / "figures")
    for phase in (calibration_runs, matching_runs, sweep_order, yoked_runs):
        with ctx.planning():
            specs = phase(ctx)
        ctx.run(specs)
    assert not ctx.failures
    n_runs = len(ctx.results)
    ms = primary_claims(ctx)
    assert len(ctx.results) == n_runs  # every run the claims read was in the plan: nothing trained late
    for m in ms:
        decide(m)
    decide_families(ms)
    got = {m.claim: m for m in ms}
    assert {"primary.vs_tuned.rho2.lazy.mean", "ctrl.aa.compute.rho2.15", "sens.pooled_T.rho32.lazy.mean"} <= set(got)
    assert got["primary.vs_tuned.rho32.norep.10"].details["n_star"]["10x10"] in (1, 2, 3, 4, 6, 8, 12)
    assert "draws" not in got["primary.compute.rho2.lazy.10"].details["values"]  # no clusters (A71)
    summary = json.loads(json.dumps({
        "scale": "quick", "seeds": list(tiny.seeds), "mazes": list(tiny.mazes), "protocol": protocol_record(ctx),
        "calibration": calibration_record(ctx), "tuning": {m: ctx.tuning(m) for m in tiny.mazes},
        "claims": {m.claim: m.to_dict() for m in ms},
    }, default=float))  # fmt: skip
    rows = dataset.export_rows(ctx)
    table = tmp_path / "t.csv.gz"
    dataset.write_table(rows, table)
    assert dataset._check_thresholds("tiny", dataset.read_table(table), summary) == []
    again = dataset.recompute(dataset.read_table(table), summary)
    assert dataset._compare("tiny", again, summary, again) == []


def test_a_yoked_claim_whose_arms_rarely_solve_is_not_informative() -> None:
    m = Measurement("ctrl.yoked.rho2.20", 0.0, 0.0, 0.0, 60,
                    details={"standard_error": 0.0, "success_within": {"baseline": 0.1, "treatment": 0.4}})
    assert decide(m) == "not informative"


def test_a_sealed_context_refuses_an_undeclared_run(tmp_path) -> None:
    from paper_repro.study.context import Context, UndeclaredRun
    from paper_repro.study.scales import SCALES

    ctx = Context(SCALES["quick"], {"results_dir": tmp_path, "workers": 1, "executor": None, "scheduler": None,
                                    "progress": False})  # fmt: skip
    ctx.seal()
    with pytest.raises(UndeclaredRun, match="the plan does not declare"):
        ctx.by_seed("traditional", "10x10", seeds=[0])
    assert ctx.results == {}  # nothing trained
