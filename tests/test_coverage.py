"""The coverage study of the package's intervals (register A76, ``paper_repro.study.coverage``): its
estimand, its determinism on a tiny run, the swap-null's zero effect, and its command line."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from paper_repro.study import coverage as cv

ROOT = Path(__file__).resolve().parents[1]
TINY = cv.CoverageParams(datasets=30, resamples=199)


def _tiny_population() -> dict[str, cv.Population]:
    rng = np.random.default_rng(3)
    out = {}
    for maze, horizon in zip(cv.MAZES, (100.0, 150.0, 200.0), strict=True):
        t = np.minimum(rng.lognormal(3.5, 1.0, 12), horizon)
        t[:2] = horizon  # values at the horizon stay there
        out[maze] = cv.Population(maze, np.minimum(rng.lognormal(3.8, 1.0, 12), horizon), t, horizon)
    return out


def test_estimand_closed_form_matches_monte_carlo_and_quadrature() -> None:
    pops = _tiny_population()
    z = np.random.default_rng(7).standard_normal(400_000)
    for beta in (0.0, 0.5, 1.5):
        got = cv.theta(pops, beta)
        for maze, p in pops.items():
            exact = cv.partial_expectation(p.treatment, beta, p.horizon)
            mc = cv._effect(p.treatment[:, None], beta, z[None, :], p.horizon).mean(axis=1)
            np.testing.assert_allclose(exact, mc, rtol=3e-3)
            gh = cv.gauss_hermite_expectation(
                lambda x, p=p, beta=beta: cv._effect(p.treatment[:, None], beta, x[None, :], p.horizon), 256
            )
            np.testing.assert_allclose(exact, gh, rtol=5e-3)  # the kink at H slows the quadrature
            assert got[maze.split("x")[0]] == pytest.approx(exact.mean() / p.baseline.mean() - 1.0)
        assert got["mean"] == pytest.approx(np.mean([got[k] for k in ("10", "15", "20")]))
    assert cv.theta(pops, 0.0)["10"] == pytest.approx(
        pops["10x10"].treatment.mean() / pops["10x10"].baseline.mean() - 1
    )


def test_conditional_estimand_averages_to_the_unconditional_one() -> None:
    pops = _tiny_population()
    x, w = np.polynomial.hermite.hermgauss(200)
    z = np.sqrt(2.0) * x
    cond = cv.conditional_theta(pops, 0.5, {m: z for m in pops})
    want = cv.theta(pops, 0.5)
    for k in ("10", "15", "20"):
        assert cond[k] @ (w / np.sqrt(np.pi)) == pytest.approx(want[k], rel=1e-3)


def test_swap_null_has_zero_effect() -> None:
    pops = cv.swap_null(_tiny_population())
    assert all(v == pytest.approx(0.0, abs=1e-15) for v in cv.theta(pops, 0.0).values())
    real = cv.swap_null(cv.load_populations("compute.rho2.lazy", ROOT))
    assert all(v == pytest.approx(0.0, abs=1e-15) for v in cv.theta(real, 0.0).values())


def test_designs_share_the_deviation_as_declared() -> None:
    """complete: one factor e^{beta z} per seed; draws5: one per seed index mod 5; fixed: one per maze."""
    pops = {
        m: cv.Population(m, p.baseline, np.minimum(p.treatment, 50.0), 1e9)
        for m, p in _tiny_population().items()
    }
    p = replace(TINY, datasets=2, sizes=(10, 7, 6))
    plain = cv.simulate(pops, 0.0, "complete", p, np.random.default_rng(0))["treatment"]
    for design, distinct in (("complete", 10), ("draws5", 5), ("fixed", 1)):
        data = cv.simulate(pops, 0.5, design, p, np.random.default_rng(0))  # the same rows drawn
        factor = data["treatment"]["10x10"][0] / plain["10x10"][0]
        assert len(np.unique(factor.round(12))) == distinct, design
        if design == "draws5":
            assert np.allclose(factor[:5], factor[5:])
        assert np.log(factor[0]) / 0.5 == pytest.approx(data["z"]["10x10"][0])
    with pytest.raises(ValueError, match="unknown design"):
        cv.simulate(pops, 0.5, "nope", p, np.random.default_rng(0))


def test_tiny_run_is_deterministic_and_its_rates_are_rates(tmp_path: Path) -> None:
    only = ["compute.rho2.lazy beta=0.5 draws5+P2"]
    a = cv.run_study(TINY, root=ROOT, only=only, fwer=False, progress=False)
    b = cv.run_study(
        TINY, root=ROOT, only=only, fwer=False, progress=False, chunk=7
    )  # other chunks: the same
    assert [s["claims"] for s in a["scenarios"]] == [s["claims"] for s in b["scenarios"]]
    [s] = a["scenarios"]
    assert s["name"] == only[0] and set(s["claims"]) == {"10", "15", "20", "mean"}
    for r in s["claims"].values():
        for kind in ("ci95", "family"):
            assert 0.0 <= r[kind]["coverage"] <= 1.0 and r[kind]["mcse"] >= 0.0
    assert a["procedures"]["P2"]["passes"] is None  # not every scenario of P2 ran: not judged
    json.dumps(a, allow_nan=False)
    # the REPRODUCE.md block renders the record: one row for the one scenario, its numbers from the record
    from paper_repro.report.speed import COVERAGE, block_coverage

    (tmp_path / "expectations").mkdir()
    (tmp_path / COVERAGE).write_text(json.dumps(a))
    text = block_coverage(tmp_path)
    [row] = [line for line in text.splitlines() if line.startswith("| P2")]
    w = s["worst"]
    assert f"{w['ci95_min']:.3f}–{w['ci95_max']:.3f}" in row and row.endswith("| no |" if s["failed"] else "| yes |")
    assert "P2 not judged" in text and "not committed yet" in block_coverage(tmp_path / "elsewhere")


def test_fwer_chunk_labels_the_real_family() -> None:
    p = replace(TINY, datasets=3, resamples=99)
    null = {m: cv.swap_null(cv.load_populations(f"compute.rho2.{m}", ROOT)) for m in p.fwer_methods}
    data = cv._swap_data(null, p, np.random.default_rng(1))
    [rows, bca] = cv._chunk(([("fwer", False, data, "percentile"), ("fwer", False, data, "bca")], range(3), p))
    assert len(rows) == 3 and len(rows[0]["direction"]) == 12
    assert set(rows[0]["direction"]) == {
        f"primary.compute.rho2.{m}.{k}" for m in p.fwer_methods for k in cv.CLAIM_KEYS
    }
    # P4 (A78): its labels from the BCa p-values, and the percentile ones of the same resamples beside
    assert [r["direction_percentile"] for r in bca] == [r["direction"] for r in rows]
    assert "direction_percentile" not in rows[0] and set(bca[0]["direction"]) == set(rows[0]["direction"])


def test_judging_follows_the_declared_rules() -> None:
    p = cv.CoverageParams()
    ok = {"ci95_min": 0.94, "ci95_max": 0.96, "family_min": 0.995, "family_min_mcse": 0.002}
    assert cv.judge(ok, p.band, p.family_level) == []
    assert len(cv.judge({**ok, "ci95_min": 0.92}, p.band, p.family_level)) == 1
    assert len(cv.judge({**ok, "ci95_max": 0.975}, p.band, p.family_level)) == 1
    assert len(cv.judge({**ok, "family_min": 0.98}, p.band, p.family_level)) == 1


def test_command_line_bad_input_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from paper_repro.experiments import coverage_study

    with pytest.raises(SystemExit) as e:
        coverage_study.main(["--datasets", "0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "positive integer" in err[0]


def test_p4_runs_on_p1s_data_and_resamples_and_merges_into_a_record(tmp_path: Path) -> None:
    """Register A78: P4's scenarios take their P1 twin's data streams (A76's streams unchanged), its
    percentile check reproduces P1's record, and a P4-only run merges into a record of P1-P3."""
    p = replace(TINY, datasets=8, resamples=99)
    todo, fw = cv.scenarios(p), cv.fwer_scenarios()
    streams = cv._streams(p, todo, fw)
    spawned = np.random.SeedSequence(p.seed).spawn(18)  # A76's sixteen and two, in their order
    for i, s in enumerate(todo[:16]):
        assert streams[s.name].spawn_key == spawned[i].spawn_key
    assert [streams[s.name].spawn_key for s in fw[:2]] == [spawned[16].spawn_key, spawned[17].spawn_key]
    for s in todo[16:] + fw[2:]:
        assert s.procedure == "P4" and s.method == "bca" and streams[s.name] is streams[s.data_of.name]
    old = cv.run_study(p, root=ROOT, roles=["P1"], progress=False)
    new = cv.run_study(p, root=ROOT, roles=["P4"], progress=False)
    assert [r["role"] for r in new["scenarios"]] == ["P4"] * 4 and [r["name"] for r in new["fwer"]] == ["swap-null complete+P4"]
    assert list(new["procedures"]) == ["P4"] and new["register"] == "A78"
    merged = cv.merge_records(json.loads(json.dumps(old)), json.loads(json.dumps(new)))
    assert merged["scenarios"][:4] == json.loads(json.dumps(old["scenarios"]))  # kept as they ran
    assert [r["percentile_check_matches"] for r in merged["scenarios"][4:] + merged["fwer"][1:]] == [True] * 5
    assert merged["runtime_s"] == old["runtime_s"] and merged["later_runs"][0]["runtime_s"] == new["runtime_s"]
    assert set(merged["procedures"]) == {"P1", "P4"} and merged["procedures"]["P4"]["complete"]
    again = cv.merge_records(merged, json.loads(json.dumps(new)))  # a rerun replaces, it does not pile up
    assert len(again["scenarios"]) == 8 and len(again["later_runs"]) == 1
    with pytest.raises(ValueError, match="declared parameters differ"):
        cv.merge_records(old, cv.run_study(replace(p, datasets=3), root=ROOT, roles=["P4"], fwer=False, progress=False))
    with pytest.raises(ValueError, match="unknown procedure"):
        cv.run_study(p, root=ROOT, roles=["P5"], progress=False)
    # the REPRODUCE.md block shows P4's rows, its later run and its check
    from paper_repro.report.speed import COVERAGE, block_coverage

    (tmp_path / "expectations").mkdir()
    (tmp_path / COVERAGE).write_text(json.dumps(merged))
    text = block_coverage(tmp_path)
    assert len([line for line in text.splitlines() if line.startswith("| P4 (BCa, seed pairs)")]) == 5
    assert "P4 (register A78, run later and merged)" in text and "again in every one of its 5 scenarios" in text
    assert "; P4 " in text.split("Declared rules: ")[1]


def test_command_line_procedures_and_merge_errors_are_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from paper_repro.experiments import coverage_study

    bad = tmp_path / "bad.json"
    bad.write_text("{")
    for argv, want in ((["--procedures", "P9"], "unknown procedure P9"),
                       (["--merge-into", str(tmp_path / "missing.json")], "--merge-into"),
                       (["--merge-into", str(bad)], "--merge-into"),
                       (["--datasets", "3", "--merge-into", str(ROOT / "expectations/coverage.json")], "parameters differ")):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            coverage_study.main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert e.value.code == 2 and len(err) == 1 and want in err[0], (argv, err)


def test_first_screen_line_names_p4_when_judged(tmp_path: Path) -> None:
    """The answer's coverage line (report/answer.py) says whether P4 passes once it is judged."""
    from paper_repro.report.answer import COVERAGE, _coverage_line

    base = json.loads((ROOT / COVERAGE).read_text())
    (tmp_path / "expectations").mkdir()
    for passes in (True, False):
        rec = {**base, "procedures": {**base["procedures"], "P4": {"passes": passes, "failed": [] if passes else ["x", "y"]}},
               "fwer": [*base["fwer"], {"name": "swap-null complete+P4", "fwer": 0.04, "mcse": 0.006}]}  # fmt: skip
        (tmp_path / COVERAGE).write_text(json.dumps(rec))
        line = _coverage_line(tmp_path)
        assert "P4, the BCa interval" in line and "its FWER 0.040 ± 0.006" in line
        assert ("P4 passes every declared rule" in line) == passes and ("fails too (2 broken rules)" in line) != passes
    assert "P4" not in _coverage_line(ROOT) or "P4" in base["procedures"]


def test_committed_p4_record_is_what_register_a78_says() -> None:
    """A78's finding, tied to ``expectations/coverage.json``: P4 fails; its check reproduces P1's
    records; on P1's data sets it covers less than P1 on 10x10 in every scenario (95 % and family
    level) and over the mazes; its swap-null FWER is above P1's and above the bound."""
    rec = json.loads((ROOT / "expectations/coverage.json").read_text())
    assert rec["procedures"]["P4"]["complete"] and rec["procedures"]["P4"]["passes"] is False
    by_name = {r["name"]: r for r in rec["scenarios"] + rec["fwer"]}
    p4 = [r for r in rec["scenarios"] if r["role"] == "P4"]
    assert len(p4) == 4 and all(r["percentile_check_matches"] for r in p4)
    for r in p4:
        twin = by_name[r["data_of"]]
        assert r["percentile_check"] == twin["worst"]
        for k in ("10", "mean"):
            for kind in ("ci95", "family"):
                assert r["claims"][k][kind]["coverage"] < twin["claims"][k][kind]["coverage"], (r["name"], k, kind)
    [f] = [r for r in rec["fwer"] if r["role"] == "P4"]
    assert f["percentile_check_matches"] and f["percentile_check"]["fwer"] == by_name[f["data_of"]]["fwer"]
    assert f["fwer"] > by_name[f["data_of"]]["fwer"] and f["failed"]
    assert "A78" in rec["later_runs"][-1]["register"] and rec["later_runs"][-1]["scenarios"] == [r["name"] for r in p4]
