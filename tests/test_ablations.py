"""The sensitivity-ablation script end to end at a tiny scale, and its input errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from paper_repro.experiments import load_experiment
from paper_repro.scripts import cli_main
from paper_repro.study.claims import PRIMARY_ENDPOINTS
from paper_repro.study.endpoints import ENDPOINT_FUNCTIONS

ROOT = Path(__file__).resolve().parents[1]


def _tiny_ablation(out: Path, figs: Path) -> int:
    """The A7 row on two seeds of 10x10 at the quick scale, one worker."""
    argv = ["--scale", "quick", "--seeds", "0,1", "--mazes", "10x10", "--only", "A7", "--workers", "1",
            "--no-progress", "--results-dir", str(out), "--figures-dir", str(figs)]  # fmt: skip
    return cli_main(load_experiment("ablations"), argv)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, int]:
    out = tmp_path_factory.mktemp("ablations")
    figs = out / "figs"
    rc = _tiny_ablation(out, figs)
    return out, figs, rc


def test_tiny_ablation_writes_table_figure_and_strict_json(tiny: tuple[Path, Path, int]) -> None:
    out, figs, rc = tiny
    assert rc == 0
    doc = json.loads((out / "ablations.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert doc["scale"] == "quick" and doc["seeds"] == [0, 1] and doc["mazes"] == ["10x10"]
    assert doc["provenance"]["packages"]["torch"] and doc["code_version"]
    assert list(doc["rows"]) == ["baseline", "A7 2-10-4 net"]
    a7 = doc["rows"]["A7 2-10-4 net"]
    assert a7["ambiguity"] == "A7" and a7["overrides"] == {"hidden": [10]}
    for row in doc["rows"].values():
        for value in row["success"].values():
            assert 0.0 <= value <= 1.0
        for meth in ("lazy", "norep", "combined"):
            for reading in ("until_solved", "fixed_budget", "until_solved_modelled"):
                d = row[meth][reading]
                assert d["n"] <= 2
                if d["mean"] is not None and None not in d["ci"]:
                    assert d["ci"][0] <= d["ci"][1] and math.isfinite(d["mean"])
    text = (figs / "ablations.md").read_text()
    # two tables: the wall reading (with A11), then the modelled one (A7 marked: other net)
    text, primary_part = text.split("Primary endpoints against traditional")
    wall_part, modelled_part = text.split("Change of the mean modelled s until solved")
    # the baseline row (A11's fixed schedule among them) is read on the primary endpoints, A7 is not
    assert "primary" in doc["rows"]["baseline"] and "primary" not in a7
    for meth, readings in doc["rows"]["baseline"]["primary"].items():
        assert set(readings) == set(PRIMARY_ENDPOINTS)
        for endpoint, x in readings.items():
            assert x["n"] == 2 and x["direction"] in ("decrease", "increase", "undetermined")
            assert x["kind"] == ENDPOINT_FUNCTIONS[endpoint][1]
            assert sum(line.startswith(f"| baseline | {meth} |") for line in primary_part.splitlines()) == 1
    table = wall_part.splitlines()
    assert sum(line.startswith("| baseline |") for line in table) == 1
    assert sum(line.startswith("| A7 2-10-4 net |") for line in table) == 1
    assert any(line.startswith("| paper | -46.91 % | -8.13 % | -53.38 % |") for line in table)
    modelled = modelled_part.splitlines()
    assert sum(line.startswith("| baseline |") for line in modelled) == 1
    assert sum(line.startswith("| A7 2-10-4 net (unit costs of 2-10-10-4) |") for line in modelled) == 1
    assert not any(line.startswith("| A11") for line in modelled)
    base = doc["rows"]["baseline"]["lazy"]["until_solved_modelled"]
    shown_modelled = load_experiment("ablations").display_rows(doc["rows"], "until_solved_modelled")
    assert shown_modelled["baseline"]["lazy"] == base
    # A11 has no runs of its own: its row is the baseline's fixed-budget reading
    shown = load_experiment("ablations").display_rows(doc["rows"])
    a11 = shown["A11 fixed budget (first 300 episodes)"]
    assert a11["lazy"] == doc["rows"]["baseline"]["lazy"]["fixed_budget"]
    assert list(shown)[:2] == ["baseline", "A11 fixed budget (first 300 episodes)"]
    assert sum(line.startswith("| A11 fixed budget") for line in table) == 1
    assert (figs / "ablations.png").stat().st_size > 0 and (figs / "ablations.pdf").stat().st_size > 0
    # every row shows the traditional success rate per maze
    assert any(x.startswith("| variant |") and x.endswith("| traditional success per maze |") for x in table)
    for name, row in doc["rows"].items():
        rate = row["traditional_success_per_maze"]["10x10"]
        assert 0.0 <= rate <= 1.0 and rate == row["success"]["traditional"]  # one maze: the same runs
        line = next(x for x in table if x.startswith(f"| {name} |"))
        assert line.endswith(f"| 10x10 {rate:.2f} |")


def test_norep_only_overrides_stay_out_of_the_other_arms() -> None:
    """The skip-store row changes the norep arms only; the traditional and lazy arms keep the
    baseline's runs (the same config key), so T and the baseline are shared."""
    ablations = load_experiment("ablations")
    name = "A44 norep: skip the store (§3.2 reading 2)"
    assert ablations.common_overrides(name, "traditional") == {}
    assert ablations.common_overrides(name, "lazy") == {}
    assert ablations.common_overrides(name, "norep") == {"norep_rule": "skip_store"}
    assert ablations.common_overrides(name, "combined") == {"norep_rule": "skip_store"}
    assert ablations.common_overrides("A45 TF1 RMSProp", "traditional") == {"optimizer": "tf1_rmsprop"}
    issue14 = {v[0] for v in ablations.VARIANTS.values()}
    assert {"A9", "A14", "A18", "A44", "A45", "A46", "A47"} <= issue14
    assert set(ablations.QUICK_VARIANTS) <= set(ablations.VARIANTS)


def test_rerun_is_served_from_the_cache_with_identical_rows(tiny: tuple[Path, Path, int]) -> None:
    out, figs, _ = tiny
    before = json.loads((out / "ablations.json").read_text())["rows"]
    runs = sorted(p.name for p in (out / "runs").glob("*.npz"))
    rc = _tiny_ablation(out, figs)
    assert rc == 0
    assert sorted(p.name for p in (out / "runs").glob("*.npz")) == runs  # nothing recomputed
    assert json.loads((out / "ablations.json").read_text())["rows"] == before


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--only", "A99"], "unknown ambiguity in --only: A99"),
        (["--seeds", "x"], "--seeds"),
        (["--workers", "0"], "workers must be an integer >= 1"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "experiments/ablations.py", "--results-dir", str(tmp_path / "r"), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("experiments/ablations.py: error:") and message in lines[0]
    assert not (tmp_path / "r").exists()


def test_fresh_clears_the_results_directory(tiny: tuple[Path, Path, int]) -> None:
    """Defect 1: ``--fresh`` starts from an empty results directory (it used to do nothing)."""
    out, figs, _ = tiny
    planted = out / "runs" / "planted.json"
    planted.write_text("{}")
    argv = ["--scale", "quick", "--seeds", "0-0", "--mazes", "10x10", "--only", "A7", "--workers", "1"]
    rc = cli_main(
        load_experiment("ablations"),
        [*argv, "--no-progress", "--fresh", "--results-dir", str(out), "--figures-dir", str(figs)],
    )
    assert rc == 0
    assert not planted.exists()
    assert json.loads((out / "ablations.json").read_text())["seeds"] == [0]
