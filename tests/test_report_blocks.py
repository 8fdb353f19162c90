"""The generated blocks: REPRODUCE.md and README.md are what ``report`` regenerates from the
committed files; the machinery rewrites blocks in place; the README's layout names real paths;
prose outside generated blocks quotes no measured number."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from paper_repro.cli import main
from paper_repro.core.paths import REPO_ROOT
from paper_repro.report import beyond, blocks, format


def test_committed_documents_are_what_report_regenerates() -> None:
    stale = blocks.regenerate(REPO_ROOT, check=True)
    assert stale == [], f"run `python -m paper_repro report`: stale {[p.name for p in stale]}"


def test_every_marker_names_a_known_block_and_every_block_has_a_source() -> None:
    for name in blocks.DOCUMENTS:
        text = (REPO_ROOT / name).read_text()
        begins = re.findall(r"<!-- BEGIN GENERATED ([^>]*?) -->", text)
        ends = re.findall(r"<!-- END GENERATED ([^>]*?) -->", text)
        assert begins == ends, f"{name}: unbalanced markers"
        for key in begins:
            assert key.split(" ")[0] in blocks.BLOCKS, key
    for block in blocks.BLOCKS.values():
        assert block.sources


def _tiny_root(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    (root / "expectations").mkdir(parents=True)
    (root / "docs").mkdir()
    shutil.copy(REPO_ROOT / "expectations" / "full.json", root / "expectations" / "full.json")
    (root / "docs" / "ambiguities.md").write_text("### A1 — x\n\n### A2 — y\n\n### A5 — z\n")
    (root / "REPRODUCE.md").write_text(
        "# t\n\nprose stays\n\n<!-- BEGIN GENERATED register -->\nold\n<!-- END GENERATED register -->\n\n"
        "<!-- BEGIN GENERATED answer -->\n<!-- END GENERATED answer -->\n\nmore prose\n"
    )
    return root


def test_regenerate_rewrites_blocks_in_place_and_check_reports_stale(tmp_path: Path) -> None:
    root = _tiny_root(tmp_path)
    assert blocks.regenerate(root, check=True) == [root / "REPRODUCE.md"]
    assert "old" in (root / "REPRODUCE.md").read_text()  # --check writes nothing
    assert blocks.regenerate(root) == [root / "REPRODUCE.md"]
    text = (root / "REPRODUCE.md").read_text()
    assert "prose stays" in text and "more prose" in text and "\nold\n" not in text
    assert "has 3 entries, A1–A5 (numbers A3–A4 are not used)" in text
    assert "`expectations/powered_pooled.json` is not committed yet" in text  # one line, no crash
    assert blocks.regenerate(root) == []  # idempotent
    assert main(["report", "--root", str(root), "--check"]) == 0


def test_cli_report_check_exits_1_when_stale(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = _tiny_root(tmp_path)
    assert main(["report", "--root", str(root), "--check"]) == 1
    assert "stale: REPRODUCE.md" in capsys.readouterr().out
    assert main(["report", "--root", str(root)]) == 0
    assert main(["report", "--root", str(root), "--check"]) == 0


def test_report_on_a_folder_without_reproduce_md_fails_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", "--root", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no REPRODUCE.md" in err[0]


def test_a_block_with_several_arguments_is_regenerated(tmp_path: Path) -> None:
    """A marker the pattern skipped was never rewritten: the ``moved OLD NEW WHICH`` blocks (three
    arguments) stayed as typed. Every marker now pairs, or ``report`` refuses (exit 2)."""
    root = _tiny_root(tmp_path)
    (root / "expectations" / "superseded").mkdir()
    shutil.copy(REPO_ROOT / "expectations" / "full.json", root / "expectations" / "superseded" / "old.json")
    key = "moved old full primary"
    (root / "README.md").write_text(f"<!-- BEGIN GENERATED {key} -->\nstale\n<!-- END GENERATED {key} -->\n")
    assert main(["report", "--root", str(root)]) == 0
    text = (root / "README.md").read_text()
    assert "stale" not in text and re.search(r"\n\d+ primary claims kept their labels; 0 moved\.\n", text)
    (root / "README.md").write_text(f"<!-- BEGIN GENERATED {key} -->\nx\n<!-- END GENERATED moved -->\n")
    assert main(["report", "--root", str(root)]) == 2


def test_an_unknown_block_is_one_line_and_exit_2(tmp_path: Path) -> None:
    root = _tiny_root(tmp_path)
    (root / "README.md").write_text("<!-- BEGIN GENERATED nonsense -->\n<!-- END GENERATED nonsense -->\n")
    assert main(["report", "--root", str(root)]) == 2


def test_the_pooled_answer_renders_when_its_file_exists(tmp_path: Path) -> None:
    root = _tiny_root(tmp_path)
    cid = "primary.compute.rho2.lazy.mean"
    claim = {
        "primary": True, "direction": "decrease", "size": "larger", "equivalence": None, "n": 60, "ours": -0.65,
        "ci_low": -0.72, "ci_high": -0.58, "paper": -0.4691, "paper_text": "-46.91 %", "family": "compute.rho2",
    }  # fmt: skip
    lost = {"primary": True, "direction": "decrease", "size": None, "equivalence": "loss", "n": 20, "ours": -0.25,
            "ci_low": -0.35, "ci_high": -0.15, "family": "no_loss300"}  # fmt: skip
    untold = {**lost, "equivalence": "not informative", "direction": "undetermined", "ours": 0.0, "ci_low": 0.0,
              "ci_high": 0.0, "details": {"success_rates": {"baseline": 0.0, "treatment": 0.0}}}  # fmt: skip
    pooled = {
        "claims": {cid: claim, "primary.compute.rho2.lazy.10": {**claim, "n": 20},
                   "primary.no_loss300.lazy.10": lost, "primary.no_loss300.lazy.20": untold},
        "replication": {"hard_flips": [], "soft_flips": [cid], "claims": {cid: {"flip": {"direction": "soft"}}}},
    }  # fmt: skip
    (root / "expectations" / "powered_pooled.json").write_text(json.dumps(pooled))
    (root / "expectations" / "powered.json").write_text(json.dumps({"claims": {cid: claim}}))
    answer = blocks.render(root, "answer")
    assert "60 (maze, seed) pairs" in answer
    # per maze, a loss in bold, said as plainly as a saving
    assert "| lazy | 10×10 | -65.0 % [-72.0, -58.0] decrease |" in answer
    assert "**-25.0 pt [-35.0, -15.0] loss**" in answer
    assert "**Lost** (definite): lazy on 10×10, success after 300 episodes -25.0 points [-35.0, -15.0] (beyond" in answer
    assert "**Saved** (definite): lazy over the mazes, compute to solve (ρ = 2) -65.0 % [-72.0, -58.0]; lazy on 10×10," in answer
    assert "lazy on 20×20, success after 300 episodes (traditional succeeds in 0 % of seeds)" in answer
    assert "0 pooled claims flip between two definite labels and 1 between" in answer
    table = blocks.render(root, "primary")
    assert "lazy.10" not in table  # the averages over the mazes only
    assert (
        "| `compute.rho2.lazy` | -46.91 % | -65.0 % [-72.0, -58.0] | 60 | – | -65.0 % [-72.0, -58.0] | – | "
        "decrease, size larger | soft flip |" in table
    )


def test_the_speed_block_reads_the_bench_json_when_there(tmp_path: Path) -> None:
    root = _tiny_root(tmp_path)
    assert "not measured yet" in blocks.render(root, "speed")
    bench = {
        **format.BENCH_SHAPE,
        "steps_per_s": {"compiled": [100.0, 120.0, 110.0], "numpy": [10.0, 11.0], "sb3": [1.0]},
        "steps_per_s_with_checks": {"compiled": [90.0], "numpy": [10.0]},
    }
    (root / "expectations" / "bench.json").write_text(json.dumps(bench))
    text = blocks.render(root, "speed")
    assert "110 (100–120)" in text and "10.5×" in text and "110.0×" in text and "9.0×" in text


# -- the README's layout table names real paths -----------------------------------------------------
def _layout_paths(readme: str) -> list[str]:
    table = readme.split("## Layout", 1)[1].split("\n\n", 2)[1]
    paths = []
    for line in table.splitlines()[2:]:
        cell = line.split("|")[1]
        names = re.findall(r"`([^`]+)`", cell)
        base = ""
        for name in names:
            if "/" in name.rstrip("/"):
                base = name.rsplit("/", 1)[0] + "/"
                paths.append(name)
            else:
                paths.append(name if name.endswith("/") or not base else base + name)
    return paths


def test_every_path_in_the_readme_layout_exists() -> None:
    paths = _layout_paths((REPO_ROOT / "docs" / "architecture.md").read_text())
    assert "paper_repro/agent/exploration.py" in paths and "experiments/" in paths
    missing = [p for p in paths if not (REPO_ROOT / p).exists()]
    assert not missing, f"README's layout names missing paths: {missing}"


def _module_named(name: str) -> str:
    """The dotted name of the package's module ``name``.py, whichever subpackage holds it."""
    package = REPO_ROOT / "paper_repro"
    (path,) = package.rglob(f"{name}.py")
    return ".".join(["paper_repro", *path.relative_to(package).with_suffix("").parts])


def test_the_readme_run_path_names_functions_that_exist() -> None:
    import importlib

    readme = (REPO_ROOT / "docs" / "architecture.md").read_text()
    line = readme[readme.index("A run goes") :]
    for module, name in re.findall(r"`(\w+)\.(\w+)`", line):
        if module in ("nox", "summary"):
            continue
        mod = {"Context": "context", "RunResult": "result"}.get(module, module)
        obj = importlib.import_module(_module_named(mod))
        target = getattr(obj, module) if module in ("Context", "RunResult") else obj
        assert hasattr(target, name), f"README's run path names {module}.{name}, which does not exist"


# -- no measured number outside a generated block ---------------------------------------------------
#: a decimal or a percentage; versions (x.y.z), section numbers (§3.2) and ids are not measurements
NUMBER = re.compile(r"(?<![\w.§/-])[−+-]?\d+(?:\.\d+)?\s?%|(?<![\w.§/-])\d+\.\d+(?![\w.])")


def _prose(text: str) -> str:
    text = format.MARKER.sub("", text)
    text = re.sub(r"\b3\.1[0-9]\b", "", text)  # Python versions
    return re.sub(r"```.*?```", "", text, flags=re.S)


@pytest.mark.parametrize("name", ["REPRODUCE.md", "README.md"])
def test_prose_quotes_no_measured_number(name: str) -> None:
    text = (REPO_ROOT / name).read_text()
    if name == "README.md":  # the SB3 section is documented by its own tests
        head, _, rest = text.partition("## Lazy learning in Stable-Baselines3")
        text = head + rest.partition("\n## Layout")[2]
    found = [m.group(0) for m in NUMBER.finditer(_prose(text))]
    allowed = {"95 %", "80 %", "0.5"}  # declared levels (CI, power, A43's chance line), not measurements
    assert [x for x in found if x.strip() not in allowed] == []


def test_ablation_primary_table_cells() -> None:
    from paper_repro.report.beyond import ABLATION_PRIMARY, ablation_primary_table

    rel = {"estimate": -0.123, "ci": [-0.2, -0.05], "n": 30, "kind": "relative", "direction": "decrease"}
    diff = {"estimate": 0.02, "ci": [-0.01, 0.05], "n": 30, "kind": "difference", "direction": "undetermined"}
    nan = {"estimate": float("nan"), "ci": [float("nan"), float("nan")], "n": 0, "kind": "relative",
           "direction": "undetermined"}  # fmt: skip
    readings = {e: (diff if e == "no_loss300" else nan if e == "updates" else rel) for e, _ in ABLATION_PRIMARY}
    rows = {"baseline": {"primary": {m: readings for m in ("lazy", "norep", "combined")}}, "A7": {}}
    lines = ablation_primary_table(rows)
    assert len(lines) == 2 + 3  # header, rule, one line per method of the one row with readings
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[:3] == ["baseline", "lazy", "-12.3 % [-20.0, -5.0] decrease"]
    assert cells[5] == "+2.0 [-1.0, +5.0] undetermined" and cells[6] == "–"


def test_reproduce_md_answers_first() -> None:
    """REPRODUCE.md: the generated answer and the primary forest on its first screen (60 lines)."""
    lines = (REPO_ROOT / "REPRODUCE.md").read_text().splitlines()
    head = "\n".join(lines[:60])
    assert "<!-- BEGIN GENERATED answer -->" in head and "figures/primary_forest.png" in head


def test_logrank_block_reads_each_sets_details() -> None:
    import json

    from paper_repro.report.blocks import render

    text = render(REPO_ROOT, "logrank")
    rows = [line for line in text.splitlines()[2:] if line.startswith("| ")]
    assert len(rows) == 9  # three methods x three mazes
    a = json.loads((REPO_ROOT / "expectations" / "powered.json").read_text())["claims"]
    lr = a["primary.compute.rho32.lazy.10"]["details"]["logrank"]
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[0] == "lazy, 10×10" and cells[3] == f"z {lr['z']:+.2f}, p {lr['p']:.3f}"


def test_the_sb3_table_gives_the_median_steps_to_the_threshold_of_the_seeds_that_reach_it() -> None:
    assert beyond._at_threshold({"env_steps_to_threshold": [None, 3000, 1000, 2000]}) == " (at 2,000 steps)"
    assert beyond._at_threshold({"env_steps_to_threshold": [None, None]}) == ""
    assert beyond._at_threshold({}) == ""  # a record made before A70


def test_artifact_blocks_say_what_each_command_writes_and_the_recorded_machine(tmp_path: Path) -> None:
    """Every scale writes ``results/summary.json``, which ``check`` compares with its committed file;
    only the maintainers' ``--update-expectations`` rewrites that. The machine is the summaries'
    ``provenance``, whatever machine renders the block."""
    root = tmp_path / "repo"
    (root / "expectations").mkdir(parents=True)
    prov = {"machine": {"processor": "Some CPU", "machine": "x86_64", "platform": "Linux-x", "cpu_count": 64},
            "packages": {"python": "3.11.9", "torch": "2.13.0+cpu"}, "date_utc": "2026-01-02T00:00:00"}  # fmt: skip
    for name in ("full", "quick"):
        summary = {"total_wall_time_s": 65.0, "provenance": prov, "run_costs": {"runs": 3, "store_bytes": 2e6}}
        (root / "expectations" / f"{name}.json").write_text(json.dumps(summary))
    table = blocks.render(root, "artifact-commands").splitlines()
    assert table[2].startswith(
        "| `nox -s reproduce` | `results/summary.json` (`check` compares it with `expectations/full.json`); "
        "with `--update-expectations` also `expectations/full.json` | 1 min 05 s |"
    )
    assert table[3].startswith(
        "| `nox -s reproduce -- --scale quick` | `results/summary.json` (`check` compares it with "
        "`expectations/quick.json`); with `--update-expectations` also `expectations/quick.json` |"
    )
    assert "Some CPU, 64 cores" in table[3]
    assert blocks.render(root, "artifact-machine") == (
        "`expectations/full.json`, `expectations/quick.json`: Some CPU, 64 cores (x86_64, Linux-x), Python 3.11.9, "
        "torch 2.13.0+cpu."
    )
