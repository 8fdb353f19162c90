"""Claims registry, verdict rules, the tolerance check, and a tiny end-to-end reproduction."""

from __future__ import annotations

import copy
import itertools
import json
from pathlib import Path

import pytest

from paper_repro.experiments import EXPERIMENT_ORDER, load_experiment
from paper_repro.reproduce import run_all
from paper_repro.study.check import check_summary
from paper_repro.study.claims import CLAIMS, Measurement
from paper_repro.study.context import Context, MissingRuns
from paper_repro.study.plan import reproduction_runs
from paper_repro.study.rules import decide
from paper_repro.study.scales import MAZE_IDS, Protocol

#: The per-maze suffixes of the registry's ids (``scales.MAZE_IDS``) and their average.
MAZES = tuple(MAZE_IDS.values())
PER_MAZE = (*MAZES, "mean")
#: The ids of the paper's claims list (its settings and numbers), spelt with the registry's
#: maze suffixes: the registry must hold each.
CLAIM_IDS_IN_CLAIMS_MD = [
    *[f"setup.{k}" for k in ("mazes", "actions", "net", "runs")],
    *[f"table1.{k}" for k in ("lr", "gamma", "eps", "batch", "memory", "rewards")],
    "fig4.threshold",
    "fig5.step_sweep",
    *[f"{fig}.{m}" for fig in ("fig6.lazy", "fig7.norep", "fig8.combined") for m in PER_MAZE],
    *[f"table2.{k}.{m}" for k in ("random", "repeat", "pct") for m in MAZES],
    "table2.pct.mean",
    "fig9.stability",
    "claim.no_loss",
    "claim.scaling",
]


def test_registry_covers_every_claim_of_claims_md() -> None:
    from paper_repro.study.claims import (
        AA_ENDPOINTS,
        PRIMARY_ENDPOINTS,
        PRIMARY_METHODS,
        RHOS,
        TIME_CLAIMS,
        VS_TUNED,
        WHY_POINTS,
    )
    from paper_repro.study.scales import CONTROLS

    assert set(CLAIM_IDS_IN_CLAIMS_MD) <= set(CLAIMS)
    readings = {f"{c}{r}" for c in TIME_CLAIMS for r in (".modelled", ".rmst")}
    readings |= {"fig5.step_sweep.modelled", "claim.scaling.modelled"}
    controls = {f"ctrl.{c}.{m}" for c in CONTROLS for m in PER_MAZE}
    controls |= {f"ctrl.yoked.{r}.{m}" for r in RHOS for m in PER_MAZE}
    why = {f"why.{r}.{p}" for r in RHOS for p in WHY_POINTS}
    primary = {
        f"primary.{e}.{method}.{m}"
        for e in PRIMARY_ENDPOINTS
        for method in PRIMARY_METHODS
        for m in PER_MAZE
    }
    primary |= {f"primary.vs_tuned.{r}.{c}.{m}" for r in RHOS for c in VS_TUNED for m in PER_MAZE}  # A73
    aa = {f"ctrl.aa.{e}.{m}" for e in AA_ENDPOINTS for m in ("10", "15")}  # A72
    sens = {f"sens.pooled_T.{r}.lazy.{m}" for r in RHOS for m in PER_MAZE}  # A71
    assert {cid for cid, c in CLAIMS.items() if c.primary} == primary
    assert set(CLAIMS) == set(CLAIM_IDS_IN_CLAIMS_MD) | readings | controls | primary | why | aa | sens
    assert len(TIME_CLAIMS) == 12
    declared = [cid for name in EXPERIMENT_ORDER for cid in load_experiment(name).CLAIMS]
    assert sorted(declared) == sorted(CLAIMS)  # every claim measured by exactly one experiment


def test_every_reading_has_a_name_and_the_wall_reading_keeps_the_bare_id() -> None:
    from paper_repro.core.paths import EXPECTATIONS
    from paper_repro.study.claims import READINGS, TIME_CLAIMS, reading_id
    from paper_repro.study.comparisons import time_functions

    assert list(READINGS) == ["wall", "modelled", "rmst"] and all(READINGS.values())
    committed = json.loads((EXPECTATIONS / "quick.json").read_text())["claims"]
    for cid in TIME_CLAIMS:
        ids = [reading_id(cid, r) for r in READINGS]
        assert ids == [cid, f"{cid}.modelled", f"{cid}.rmst"]  # the ids committed summaries use
        assert set(ids) <= set(CLAIMS) and set(ids) <= set(committed)
    assert reading_id("claim.scaling", "modelled") in committed
    with pytest.raises(ValueError, match=r"reading '\.modelled'"):
        time_functions(None, ".modelled")  # type: ignore[arg-type]  # a suffix is not a reading


@pytest.mark.parametrize(
    ("ours", "lo", "hi", "mde", "expected"),
    [
        (-0.45, -0.55, -0.35, 0.2, "reproduced"),  # CI below 0, within 0.10 of -0.4779
        (-0.20, -0.30, -0.10, 0.2, "partly"),  # right direction, too small
        (0.10, 0.05, 0.15, 0.2, "not reproduced"),  # opposite direction
        (-0.02, -0.08, 0.04, 0.2, "not reproduced"),  # CI holds 0, rules out -0.48 ± 0.10, powered
        (-0.02, -0.08, 0.04, 0.9, "inconclusive"),  # same CI, but 10 seeds could not detect 0.48
        (-0.30, -0.70, 0.10, 0.2, "inconclusive"),  # CI holds both 0 and the paper's value
    ],
)
def test_effect_rule(ours: float, lo: float, hi: float, mde: float, expected: str) -> None:
    assert decide(Measurement("fig6.lazy.10", ours, lo, hi, 10, mde)) == expected


def test_value_ratio_config_rules() -> None:
    assert decide(Measurement("table2.pct.10", 0.33, 0.30, 0.36, 10)) == "reproduced"  # |0.33-0.3037| <= 0.05
    assert decide(Measurement("table2.pct.10", 0.22, 0.20, 0.24, 10)) == "partly"  # within 2 x 0.05
    assert decide(Measurement("table2.pct.10", 0.10, 0.08, 0.12, 10)) == "not reproduced"
    assert decide(Measurement("table2.pct.10", 0.10, 0.0, 0.9, 10)) == "inconclusive"
    assert decide(Measurement("table2.random.10", 13258 * 1.9)) == "reproduced"  # within x2
    assert decide(Measurement("table2.random.10", 13258 / 3)) == "partly"  # within x4
    assert decide(Measurement("table2.random.10", 13258 / 10)) == "not reproduced"
    assert decide(Measurement("table1.lr", 0.01)) == "reproduced"
    assert decide(Measurement("table1.lr", 0.001)) == "not reproduced"
    assert decide(Measurement("fig9.stability", -0.2, -0.3, -0.1, 10)) == "reproduced"
    assert decide(Measurement("fig9.stability", 0.2, 0.1, 0.3, 10)) == "not reproduced"
    assert decide(Measurement("fig9.stability", 0.1)) == "inconclusive"  # no CI


def test_setting_rules() -> None:
    assert decide(Measurement("setup.mazes", "10x10:9,15x15:27,20x20:52")) == "reproduced"
    assert decide(Measurement("setup.mazes", "20x20:52,10x10:9")) == "partly"  # a subset
    assert decide(Measurement("setup.mazes", "8x8:5")) == "not reproduced"
    assert decide(Measurement("setup.runs", 10)) == "reproduced"
    assert decide(Measurement("setup.runs", 3)) == "partly"


def test_share_rule() -> None:
    def m(share: float) -> Measurement:
        return Measurement("fig4.threshold", 0.1, details={"share_settled": share})

    assert [decide(m(x)) for x in (0.8, 0.79, 0.5, 0.49)] == [
        "reproduced",
        "partly",
        "partly",
        "not reproduced",
    ]


def _sweep(means: dict[int, float], p: float) -> dict:
    return {"mean_time_s": means, "n2_vs_n1_p": p}


def test_step_sweep_rule() -> None:
    shape = {1: 10.0, 2: 5.0, 3: 4.0, 6: 3.0, 8: 2.9, 10: 3.2}  # biggest cut at 2, flat within 10 % from 6
    m = Measurement("fig5.step_sweep", -0.5, details={"per_maze": {"a": _sweep(shape, 0.01)}})
    assert decide(m) == "reproduced"
    assert m.details["tests"]["a"] == {"n2_faster": True, "biggest_drop_at": 2, "flat_from_6": True}
    not_flat = {**shape, 10: 4.0}
    m = Measurement(
        "fig5.step_sweep", -0.5, details={"per_maze": {"a": _sweep(shape, 0.01), "b": _sweep(not_flat, 0.01)}}
    )
    assert decide(m) == "partly"
    m = Measurement("fig5.step_sweep", -0.5, details={"per_maze": {"a": _sweep(shape, 0.2)}})  # n.s.
    assert decide(m) == "not reproduced"
    # JSON round trip: N keys as strings
    m = Measurement(
        "fig5.step_sweep",
        -0.5,
        details={"per_maze": {"a": _sweep({str(k): v for k, v in shape.items()}, 0.01)}},
    )
    assert decide(m) == "reproduced"


def test_equivalence_and_increasing_rules() -> None:
    def eq(s: bool, o: bool, hi: float = 0.1) -> Measurement:
        return Measurement(
            "claim.no_loss",
            0.0,
            details={"success_tost": {"equivalent": s, "ci_high": hi}, "optimality_tost": {"equivalent": o}},
        )

    assert decide(eq(True, True)) == "reproduced"
    assert decide(eq(True, False)) == "partly"
    assert decide(eq(False, False, hi=-0.25)) == "not reproduced"  # lower by more than the 0.2 margin
    assert decide(eq(False, False)) == "inconclusive"

    def sc(means: list[float], p: float) -> Measurement:
        return Measurement(
            "claim.scaling",
            2.0,
            details={"mean_time_s": dict(zip("abc", means, strict=False)), "wilcoxon_p_20_vs_10": p},
        )

    assert decide(sc([1, 2, 3], 0.01)) == "reproduced"
    assert decide(sc([1, 2, 3], 0.2)) == "partly"
    assert decide(sc([1, 3, 2], 0.01)) == "not reproduced"
    assert decide(sc([1], float("nan"))) == "inconclusive"


def test_no_experiment_module_decides_a_verdict() -> None:
    """Every verdict rule lives in the claims registry: no experiment sets a verdict itself."""
    for path in sorted((Path(__file__).resolve().parents[1] / "experiments").glob("*.py")):
        text = path.read_text()
        assert "verdict=" not in text and ".verdict =" not in text, path.name


def _summary() -> dict:
    return {
        "claims": {
            "fig6.lazy.10": {"ours": -0.40, "verdict": "reproduced"},
            "table2.pct.10": {"ours": 0.22, "verdict": "partly"},
            "table2.random.10": {"ours": 1200.0, "verdict": "not reproduced"},
            "fig4.threshold": {"ours": 0.1, "verdict": "partly"},
            "table1.lr": {"ours": 0.01, "verdict": "reproduced"},
        }
    }


def test_check_passes_on_identical_summary() -> None:
    rows = check_summary(_summary(), _summary())
    assert len(rows) == 5 and all(ok for _, ok, _ in rows)


def test_check_fails_on_a_deliberately_perturbed_expectation() -> None:
    expected = _summary()
    # within tolerance (0.10 for fig6.lazy.*): still passes
    near = copy.deepcopy(expected)
    near["claims"]["fig6.lazy.10"]["ours"] = -0.49
    assert dict((c, ok) for c, ok, _ in check_summary(_summary(), near))["fig6.lazy.10"]
    # perturbed past the tolerance: fails, naming the claim
    far = copy.deepcopy(expected)
    far["claims"]["fig6.lazy.10"]["ours"] = -0.55
    far["claims"]["table2.random.10"]["ours"] = 5000.0  # more than x2 away
    far["claims"]["fig4.threshold"]["ours"] = 0.3  # more than 50 % away
    far["claims"]["table1.lr"]["verdict"] = "not reproduced"  # verdict mismatch
    result = {c: (ok, why) for c, ok, why in check_summary(_summary(), far)}
    assert not result["fig6.lazy.10"][0] and "tolerance" in result["fig6.lazy.10"][1]
    assert not result["table2.random.10"][0]
    assert not result["fig4.threshold"][0]
    assert not result["table1.lr"][0] and "verdict" in result["table1.lr"][1]
    assert result["table2.pct.10"][0]
    # a claim missing from the summary fails
    missing = _summary()
    del missing["claims"]["table2.pct.10"]
    assert not dict((c, ok) for c, ok, _ in check_summary(missing, _summary()))["table2.pct.10"]


def test_check_command_exit_codes(tmp_path: Path) -> None:
    from paper_repro.cli import main

    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_summary()))
    b.write_text(json.dumps(_summary()))
    assert main(["check", "--summary", str(a), "--expected", str(b)]) == 0
    far = _summary()
    far["claims"]["fig6.lazy.10"]["ours"] = -0.9  # a wall-clock claim: by default its counts decide
    b.write_text(json.dumps(far))
    assert main(["check", "--summary", str(a), "--expected", str(b)]) == 0
    assert main(["check", "--summary", str(a), "--expected", str(b), "--timing", "strict"]) == 1
    far["claims"]["table2.pct.10"]["ours"] = 0.5  # from deterministic runs: decides in either mode
    b.write_text(json.dumps(far))
    assert main(["check", "--summary", str(a), "--expected", str(b)]) == 1


TINY = Protocol(
    "tiny", (0, 1), ("10x10",), (1, 2), (("max_env_steps", 3000), ("min_episodes", 20)), n_resamples=199
)


def test_tiny_end_to_end_reproduction_and_offline_figures(tmp_path: Path) -> None:
    sweep = {
        "results_dir": tmp_path / "results",
        "workers": 1,
        "executor": None,
        "scheduler": None,
        "progress": False,
    }
    ctx = Context(TINY, sweep, figures_dir=tmp_path / "figures")
    summary = run_all(ctx)
    claims = summary["claims"]
    # every claim of a single-maze protocol is there, and every verdict is one of the four
    assert {
        "fig6.lazy.10",
        "fig7.norep.10",
        "fig8.combined.10",
        "table2.pct.10",
        "fig4.threshold",
        "fig5.step_sweep",
        "fig9.stability",
        "claim.no_loss",
        "claim.scaling",
    } <= set(claims)
    assert all(
        m["verdict"] in ("reproduced", "partly", "not reproduced", "inconclusive")
        for cid, m in claims.items()
        if not m["primary"] and not cid.startswith("ctrl.yoked.")
    )
    primary = {cid: m for cid, m in claims.items() if m["primary"]}
    assert primary and {cid.rsplit(".", 1)[-1] for cid in primary} == {"10"}  # one maze: no means
    for m in primary.values():  # the summary's contract: labels from intervals, n = pairs used
        assert m["direction"] in ("decrease", "increase", "undetermined")
        assert m["size"] in ("as paper", "larger", "smaller", "undetermined", None)
        assert m["n"] == 2 and isinstance(m["details"]["p_holm"], float)
    assert claims["fig6.lazy.10"]["n"] == 2
    for stem in (
        "fig4_threshold_calibration",
        "fig5_step_sweep",
        "fig6_lazy",
        "fig7_norep",
        "fig8_combined",
        "fig9_stability",
    ):
        for ext in (".png", ".pdf"):
            assert (tmp_path / "figures" / f"{stem}{ext}").stat().st_size > 1000
    assert (tmp_path / "figures" / "table2_repetition.md").exists()
    saved = json.loads((tmp_path / "results" / "summary.json").read_text())
    assert saved["claims"] == claims and saved["provenance"]["packages"]["numpy"]
    # the cost model fits the declared run set, not whatever the context holds by then (the
    # animation's rerun is loaded too; in a forked analysis its presence would depend on which
    # experiments shared a process, which made this comparison flaky)
    declared = reproduction_runs(ctx)
    assert summary["reports"]["cost_model"]["n_runs"] == len(declared) < len(ctx._results)
    # figures only: the same numbers from the stored runs, nothing trained; with 2 workers the
    # experiments run in forked processes (reproduce.analyse), and must give the same numbers
    offline = Context(TINY, dict(sweep, workers=2), offline=True, figures_dir=tmp_path / "figures2")
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "results").rglob("*"))
    again = run_all(offline)
    assert again["claims"] == claims and again["reports"] == summary["reports"]
    assert sorted(p.name for p in (tmp_path / "figures2").iterdir()) == sorted(
        p.name for p in (tmp_path / "figures").iterdir()
    )
    # offline is read only: the same files as before (summary and verdicts rewritten in place)
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "results").rglob("*")) == before
    # and offline with nothing stored is an error naming the missing runs
    empty = Context(
        TINY, dict(sweep, results_dir=tmp_path / "empty"), offline=True, figures_dir=tmp_path / "f3"
    )
    with pytest.raises(MissingRuns, match="not stored"):
        run_all(empty)
    assert not (tmp_path / "empty").exists() and not (tmp_path / "f3").exists()  # nothing written


def test_timing_counts_mode_compares_counts_exactly_and_times_loosely() -> None:
    def claim(ours: float, verdict: str, updates: float) -> dict:
        return {
            "ours": ours,
            "verdict": verdict,
            "details": {
                "baseline": {"success_rate": 1.0, "median_updates": 100.0, "median_time_s": 0.3},
                "treatment": {"success_rate": 1.0, "median_updates": updates, "median_time_s": 0.1},
                "updates_change_of_mean": updates / 100 - 1,
            },
        }

    expected = {"claims": {"fig6.lazy.10": claim(-0.40, "reproduced", 40.0)}}
    noisy = {"claims": {"fig6.lazy.10": claim(-0.25, "partly", 40.0)}}  # time moved, counts identical
    assert not check_summary(noisy, expected)[0][1]  # strict: the verdict and the number differ
    assert check_summary(noisy, expected, timing="counts")[0][1]
    regressed = {"claims": {"fig6.lazy.10": claim(-0.40, "reproduced", 41.0)}}  # one update more
    ok, why = check_summary(regressed, expected, timing="counts")[0][1:]
    assert not ok and "median_updates" in why
    far = {"claims": {"fig6.lazy.10": claim(+0.20, "not reproduced", 40.0)}}  # beyond the noise allowance
    ok, why = check_summary(far, expected, timing="counts")[0][1:]
    assert ok and "note: the wall-clock number moved beyond TIMING_NOISE" in why  # its counts decide
    assert not check_summary(far, expected)[0][1]  # strict mode compares the number
    # deterministic claims stay strict in counts mode
    exp2 = {"claims": {"table2.pct.10": {"ours": 0.23, "verdict": "partly"}}}
    got2 = {"claims": {"table2.pct.10": {"ours": 0.23, "verdict": "reproduced"}}}
    assert not check_summary(got2, exp2, timing="counts")[0][1]
    with pytest.raises(ValueError, match="timing"):
        check_summary(got2, exp2, timing="loose")


def test_committed_expectations_cover_every_claim() -> None:
    from paper_repro.core.paths import EXPECTATIONS

    # the why's dose-response runs on the scales with why factors (quick and the powered sets, A68);
    # the tuned schedule, the A/A control and the pooled-T row on those with a per-seed calibration (A71-A73)
    why = {cid for cid in CLAIMS if cid.startswith("why.")}
    per_seed = {cid for cid in CLAIMS if cid.startswith(("primary.vs_tuned.", "ctrl.aa.", "sens.pooled_T."))}
    from paper_repro.study.scales import CONTROLS, SCALES

    # the matched controls need calibration draws (A33): not on a scale with a per-seed calibration (A71)
    unmatched = {f"ctrl.{c}.{mz}" for c in CONTROLS if c not in SCALES["quick"].controls for mz in ("10", "15", "20", "mean")}
    for name, absent in (("full.json", why | per_seed), ("quick.json", unmatched)):
        data = json.loads((EXPECTATIONS / name).read_text())
        assert set(data["claims"]) == set(CLAIMS) - absent, name
        assert all(
            m["verdict"] in ("reproduced", "partly", "not reproduced", "inconclusive")
            for cid, m in data["claims"].items()
            if CLAIMS[cid].family is None and CLAIMS[cid].rule not in ("yoked", "interval95")
        )


def test_sweep_order_is_randomised_by_block_and_results_do_not_depend_on_it(tmp_path: Path) -> None:
    """One sweep in a seeded random order; a (maze, seed) block stays together, its arms
    are shuffled; neither arms nor mazes run as a group; the results do not depend on the order."""
    from paper_repro.study.plan import arms, calibration_runs, sweep_order
    from paper_repro.study.runner import run_sweep
    from paper_repro.study.scales import SCALES

    sweep = {"results_dir": tmp_path, "workers": 1, "executor": None, "scheduler": None, "progress": False}
    from paper_repro.study.context import PlanNeedsRuns

    quick = Context(SCALES["quick"], sweep)
    with pytest.raises(PlanNeedsRuns, match="building the spec list needs"), quick.planning():
        sweep_order(quick)  # the lazy arms' T comes from calibration runs not run yet: nothing starts
    assert quick.results == {}
    p = quick.protocol  # each seed's own T (A71), the pooled T (A71) and N* (A73), known without a run:
    for m in p.mazes:
        for i, s in enumerate(p.seeds_for(m)):
            quick._calibrated[repr((m, "td_loss", p.calibration_seeds_of(m, s), []))] = 0.1 + i
        quick._calibrated[repr((m, "td_loss", p.calibration_pool(m), []))] = 0.2
        quick._calibrated[repr(("tuning", m))] = {"rho2": {"n_star": 4}, "rho32": {"n_star": 12}}
    with quick.planning():  # with T and N* known, the list builds without a run
        order = sweep_order(quick)
    n_arms = {(m, s): len(arms(quick, m, s)) for m in quick.protocol.mazes for s in quick.protocol.seeds_for(m)}
    assert len(order) == len(set(order)) == sum(n_arms.values()) and order == sweep_order(quick)  # seeded
    groups = [(k, list(g)) for k, g in itertools.groupby(order, key=lambda s: (s.config.maze.size, s.seed))]
    assert len(groups) == len({k for k, _ in groups}) == 9  # each (maze, seed) block runs together, once
    for (size, seed), g in groups:
        assert len(g) == n_arms[(f"{size}x{size}", seed)]
    arm_orders = {tuple(s.config.method + str(s.config.train_every) for s in g) for _, g in groups}
    assert len(arm_orders) > 1  # arms shuffled inside blocks, not one fixed order
    sizes = [size for (size, _), _ in groups]
    assert sum(a != b for a, b in itertools.pairwise(sizes)) > 2  # mazes interleaved, not grouped
    assert not set(s.seed for s in calibration_runs(quick)) & set(quick.protocol.seeds)
    # the results do not depend on the order: a shuffled and a reversed tiny sweep agree
    tiny = [ctx_spec(m, seed) for m in ("traditional", "norep") for seed in (0, 1)]
    a = run_sweep(tiny, results_dir=tmp_path / "a", workers=1, progress=False)
    b = run_sweep(tiny[::-1], results_dir=tmp_path / "b", workers=1, progress=False)
    for s in tiny:
        assert a.results[s].final_state == b.results[s].final_state
        assert a.results[s].episodes["steps"] == b.results[s].episodes["steps"]


def ctx_spec(method: str, seed: int):
    from paper_repro.study.runner import spec

    return spec("5x5:2", method, seed, max_episodes=20)


def test_the_per_run_table_recomputes_every_primary_claim(tmp_path: Path) -> None:
    """data/: a summary's primary claims recomputed from its per-run table alone (no run store)
    agree with it to the last bit, labels included; the manifest catches an edited table."""
    from paper_repro.study import dataset

    sweep = {"results_dir": tmp_path / "results", "workers": 1, "executor": None, "scheduler": None, "progress": False}
    ctx = Context(TINY, sweep, figures_dir=tmp_path / "figures")
    summary = json.loads(json.dumps(run_all(ctx, update_expectations=False)))
    table = tmp_path / "data" / "tiny.csv.gz"
    rows = dataset.export_rows(ctx)
    dataset.write_table(rows, table)
    assert dataset.read_table(table) == json.loads(json.dumps(rows))  # the rows read back as written
    got = dataset.recompute(dataset.read_table(table), summary)
    primary = {cid for cid in summary["claims"] if CLAIMS[cid].family or cid.startswith("ctrl.yoked.")}
    assert primary and primary <= set(got)
    assert dataset._compare("tiny", got, summary, primary) == []
    dataset.write_manifest(table.parent)
    assert dataset.check_manifest(table.parent) == []
    table.write_bytes(table.read_bytes() + b"\0")
    assert dataset.check_manifest(table.parent) == ["tiny.csv.gz: its sha256 differs from the manifest's"]
