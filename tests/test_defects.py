"""Regression tests for defects found in review (another is in test_reliability.py).

* 7: a huge maze (``train --maze 100000x100000``) hung for minutes allocating its layout; sizes
  above :data:`~paper_repro.core.config.MAX_MAZE_SIZE` are rejected before anything is allocated.
* 9: after a non-editable ``pip install .`` there is no ``experiments/``; ``reproduce`` and
  ``figures`` say so in one line (exit 2) before they compute or write anything.
* 10: ``noxfile.py`` pinned Python 3.11; no session may name an interpreter, so nox runs each on
  the interpreter it runs on, whichever of the supported ones that is.
* 11: ``verify-data`` on a table with a flipped byte ended in a ``zlib.error`` traceback, the
  manifest mismatch lost; now the mismatch with ``data/MANIFEST.sha256`` is one line, exit 2, and a
  damaged table read anyway is a one-line error.
* 12: ``verify-data --root DIR`` on a folder that is no checkout listed "mismatch: ... missing"; now
  one line says it is not a checkout (exit 2).
* 13: ``--scheduler`` (or ``--executor dask``) without dask installed was an ImportError traceback
  (exit 1) once the runs started; now one line, exit 2, before any work.
* 14: ``train --threshold X`` with a method that has no lazy schedule ignored X; now one line, exit 2.
* 15: ``train`` never showed the T it used and printed "greedy path -1 steps" for a run whose greedy
  path does not reach the goal; it now names T and its source, and says the path does not arrive.
"""

from __future__ import annotations

import argparse
import ast
import shutil
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

import paper_repro.agent.trainer as trainer_mod
import paper_repro.core.paths as paths_mod
from paper_repro.cli import _greedy_path, _threshold_line, main
from paper_repro.core.config import (
    MAX_MAZE_SIZE,
    ConfigError,
    LazyConfig,
    MazeConfig,
    TrainConfig,
    make_config,
    parse_maze,
)
from paper_repro.core.paths import CheckoutMissing, require_checkout
from paper_repro.experiments import EXPERIMENT_ORDER
from paper_repro.study import dataset

ROOT = Path(__file__).resolve().parents[1]


def one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run the command line in-process; it must exit 2 with one line on stderr. Returns the line."""
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, (code, err)
    return lines[0]


# -- defect 7: maze size bound --------------------------------------------------------------------
HUGE = "1" + "0" * 5000  # more digits than int() converts by default (4300)


@pytest.mark.parametrize(
    "maze", [f"{MAX_MAZE_SIZE + 1}x{MAX_MAZE_SIZE + 1}", "100000x100000", f"{HUGE}x{HUGE}"]
)
def test_parse_maze_rejects_sides_above_the_bound(maze: str) -> None:
    with pytest.raises(ConfigError, match=f"at most {MAX_MAZE_SIZE}") as caught:
        parse_maze(maze)
    assert "\n" not in str(caught.value)


def test_parse_maze_rejects_a_huge_obstacle_count_in_one_line() -> None:
    with pytest.raises(ConfigError, match="more obstacles than its 100 cells"):
        parse_maze(f"10x10:{HUGE}")


def test_the_bound_itself_is_accepted() -> None:
    assert parse_maze(f"{MAX_MAZE_SIZE}x{MAX_MAZE_SIZE}") == (MAX_MAZE_SIZE, round(0.09 * MAX_MAZE_SIZE**2))
    assert parse_maze("0010x0010:5") == (10, 5)  # leading zeros are not "too large"
    assert MazeConfig(size=MAX_MAZE_SIZE, n_obstacles=0).size == MAX_MAZE_SIZE


@pytest.mark.parametrize("size", [MAX_MAZE_SIZE + 1, 100_000])
def test_maze_config_rejects_sides_above_the_bound(size: int) -> None:
    with pytest.raises(ConfigError, match=f"<= {MAX_MAZE_SIZE}"):
        MazeConfig(size=size, n_obstacles=0)
    with pytest.raises(ConfigError, match=f"<= {MAX_MAZE_SIZE}"):  # a stored or overridden config
        TrainConfig().replace(**{"maze.size": size})


@pytest.mark.parametrize(
    "extra", [["--maze", "100000x100000"], ["--set", "maze.size=100000"]], ids=["--maze", "--set"]
)
def test_train_rejects_a_huge_maze_before_training(
    extra: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def reached(*args: Any, **kwargs: Any) -> None:  # without the bound, train() would hang here
        raise AssertionError("train() was reached with an unbounded maze")

    monkeypatch.setattr(trainer_mod, "train", reached)
    line = one_line_exit_2(["train", *extra], capsys)
    assert str(MAX_MAZE_SIZE) in line and "maze" in line


# -- defect 9: reproduce / figures without the checkout -------------------------------------------
def test_require_checkout_passes_in_the_checkout() -> None:
    require_checkout("reproduce", EXPERIMENT_ORDER)


def test_require_checkout_names_the_missing_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(paths_mod, "EXPERIMENTS", tmp_path)
    with pytest.raises(CheckoutMissing) as caught:
        require_checkout("figures", EXPERIMENT_ORDER)
    message = str(caught.value)
    assert message.startswith("figures needs the repository checkout")
    assert str(tmp_path / f"{EXPERIMENT_ORDER[0]}.py") in message and "pip install -e ." in message
    assert "\n" not in message and isinstance(caught.value, OSError)


@pytest.mark.parametrize("command", ["reproduce", "figures"])
def test_reproduce_outside_the_checkout_is_one_line_and_exit_2(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "site-packages" / "experiments"
    empty.mkdir(parents=True)
    # what a non-editable install sees: the experiments path exists in name only
    monkeypatch.setattr(paths_mod, "EXPERIMENTS", empty)
    results = tmp_path / "results"
    if command == "figures":
        results.mkdir()  # figures reads an existing archive
    argv = [command, "--scale", "quick", "--seeds", "0-0", "--mazes", "5x5:2", "--no-progress"]
    line = one_line_exit_2([*argv, "--results-dir", str(results)], capsys)
    assert line == (
        f"paper_repro: error: {command} needs the repository checkout ({empty / EXPERIMENT_ORDER[0]}.py "
        "not found: experiments/ is not installed with the package): clone the repository and run "
        "pip install -e ."
    )
    assert not results.exists() or list(results.iterdir()) == []  # nothing computed, nothing written


# -- defect 10: nox sessions run on the interpreter that is there --------------------------------
def _session_pythons(tree: ast.Module) -> dict[str, Any]:
    """``{session name: its python= (or py=) value}`` of every ``@nox.session`` in a noxfile;
    a module-level constant is resolved; no keyword means None (nox's own interpreter)."""
    constants = {
        t.id: node.value
        for node in tree.body
        if isinstance(node, ast.Assign)
        for t in node.targets
        if isinstance(t, ast.Name)
    }
    pythons: dict[str, Any] = {}
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef):
            continue
        for dec in node.decorator_list:
            call = dec if isinstance(dec, ast.Call) else None
            if ast.unparse(call.func if call else dec) != "nox.session":
                continue
            value: ast.expr | None = None
            for kw in call.keywords if call else []:
                if kw.arg in ("python", "py"):
                    value = kw.value
            if isinstance(value, ast.Name):
                value = constants.get(value.id, value)
            pythons[node.name] = None if value is None else ast.literal_eval(value)
    return pythons


def test_session_pythons_finds_pins() -> None:
    tree = ast.parse(
        'import nox\nPY = "3.11"\n@nox.session(python=PY)\ndef a(s): ...\n'
        '@nox.session(py=["3.12", "3.13"], default=False)\ndef b(s): ...\n@nox.session\ndef c(s): ...\n'
    )
    assert _session_pythons(tree) == {"a": "3.11", "b": ["3.12", "3.13"], "c": None}


def test_no_nox_session_pins_an_interpreter() -> None:
    requires = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    pythons = _session_pythons(ast.parse((ROOT / "noxfile.py").read_text()))
    assert {"tests", "lint", "reproduce", "figures", "check", "bench", "ablations"} <= set(pythons)
    pinned = {name: py for name, py in pythons.items() if py is not None}
    # A pin (even a list of versions) fails for a newcomer whose only interpreter, allowed by
    # requires-python, is not in it; under CI=true nox makes the missing one an error.
    assert pinned == {}, f"sessions pin interpreters {pinned}; requires-python is {requires!r}"


# -- defects 11, 12: verify-data on a damaged table, on a folder that is not a checkout ----------
def _flip_a_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside the deflate stream
    path.write_bytes(bytes(data))


def _copy_of_data(tmp_path: Path) -> Path:
    root = tmp_path / "checkout"
    shutil.copytree(ROOT / "data", root / "data")
    (root / "expectations").mkdir()  # the manifest is checked before any summary is read
    return root


def test_verify_data_reports_the_manifest_mismatch_of_a_damaged_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _copy_of_data(tmp_path)
    _flip_a_byte(root / "data" / "full.csv.gz")
    line = one_line_exit_2(["verify-data", "--root", str(root)], capsys)
    assert line == (
        f"paper_repro: error: {root / 'data'} does not match its MANIFEST.sha256: full.csv.gz: its sha256 "
        "differs from the manifest's (git checkout -- data/ restores the committed tables)"
    )


def test_verify_data_reports_a_table_the_manifest_names_but_data_lacks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _copy_of_data(tmp_path)
    (root / "data" / "powered_b.csv.gz").unlink()
    line = one_line_exit_2(["verify-data", "--root", str(root)], capsys)
    assert "does not match its MANIFEST.sha256: powered_b.csv.gz: in the manifest, not in" in line


def test_a_damaged_table_read_anyway_is_one_line(tmp_path: Path) -> None:
    table = tmp_path / "full.csv.gz"
    shutil.copy(ROOT / "data" / "full.csv.gz", table)
    _flip_a_byte(table)
    with pytest.raises(ValueError, match="is not a readable table") as caught:
        dataset.read_table(table)
    assert "\n" not in str(caught.value) and str(table) in str(caught.value)
    table.write_bytes(b"not gzip at all")
    with pytest.raises(ValueError, match="is not a readable table"):
        dataset.read_table(table)


@pytest.mark.parametrize("make", ["empty", "data only"])
def test_verify_data_on_a_folder_that_is_not_a_checkout(
    make: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if make == "data only":
        (tmp_path / "data").mkdir()
    absent = "no data/ and no expectations/" if make == "empty" else "no expectations/"
    line = one_line_exit_2(["verify-data", "--root", str(tmp_path)], capsys)
    assert line == (
        f"paper_repro: error: {tmp_path} is not a checkout of the repository ({absent}): "
        "--root takes the checkout's top folder"
    )


# -- defect 13: dask asked for, dask not installed ------------------------------------------------
@pytest.mark.parametrize(
    "extra", [["--scheduler", "tcp://127.0.0.1:1"], ["--executor", "dask"]], ids=["--scheduler", "--executor"]
)
def test_dask_options_without_dask_are_one_line(
    extra: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in ("dask", "dask.distributed", "distributed"):
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError: not installed
    results = tmp_path / "results"
    argv = ["reproduce", "--scale", "quick", "--seeds", "0-0", "--mazes", "5x5:2", "--workers", "1", "--no-progress"]
    line = one_line_exit_2([*argv, "--results-dir", str(results), *extra], capsys)
    option = "--scheduler" if "--scheduler" in extra else "--executor dask"
    assert line == (
        f"paper_repro: error: {option} runs on dask, and dask.distributed is not installed: pip install -e '.[dask]'"
    )
    assert not results.exists() or list(results.iterdir()) == []  # nothing computed, nothing written


# -- defects 14, 15: train's threshold ------------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [
        ["--method", "traditional", "--threshold", "0.3"],
        ["--threshold", "0.3"],  # traditional is the default
        ["--method", "norep", "--threshold", "0.3"],
        ["--env", "CartPole-v1", "--threshold", "0.3"],
    ],
)
def test_train_threshold_without_the_lazy_schedule_is_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def reached(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("train() was reached with a threshold it ignores")

    monkeypatch.setattr(trainer_mod, "train", reached)
    method = argv[argv.index("--method") + 1] if "--method" in argv else "traditional"
    line = one_line_exit_2(["train", *argv], capsys)
    assert line == (
        f"paper_repro: error: --threshold sets T of the lazy schedule; --method {method} has none: "
        "use --method lazy or combined, or drop --threshold"
    )


def _train_args(threshold: float | None = None, overrides: tuple[tuple[str, Any], ...] = ()) -> argparse.Namespace:
    return argparse.Namespace(threshold=threshold, overrides=list(overrides))


def test_train_names_the_threshold_and_its_source() -> None:
    lazy, combined = make_config("15x15", "lazy"), make_config("10x10", "combined", **{"lazy.threshold": 0.3})
    assert _threshold_line(lazy, _train_args()) == [
        f"  T {LazyConfig.threshold:g} (the package default, calibrated on the 10x10 maze; pass --threshold)"
    ]
    assert _threshold_line(combined, _train_args(0.3)) == ["  T 0.3 (--threshold)"]
    assert _threshold_line(combined, _train_args(overrides=(("lazy.threshold", 0.3),))) == [
        "  T 0.3 (--set lazy.threshold)"
    ]
    assert _threshold_line(make_config("10x10", "traditional"), _train_args()) == []  # no T to name


def test_train_says_when_the_greedy_path_does_not_reach_the_goal() -> None:
    assert _greedy_path({"final_path_length": -1, "shortest_path_length": 18}) == (
        "greedy path does not reach the goal (shortest 18)"
    )
    assert _greedy_path({"final_path_length": 20, "shortest_path_length": 18}) == "greedy path 20 steps (shortest 18)"


def test_train_prints_t_and_an_unreached_goal(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--method", "lazy", "--max-episodes", "2", "--seed", "0"]) == 0
    out = capsys.readouterr().out
    assert f"  T {LazyConfig.threshold:g} (the package default, calibrated on the 10x10 maze; pass --threshold)" in out
    assert "greedy path does not reach the goal" in out and "-1 steps" not in out
