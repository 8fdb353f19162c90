"""Bad input at every entry point: exit code 2, one line on stderr, no traceback, nothing written.

Entry points: ``python -m paper_repro train|reproduce|figures|check``, every experiment script
(``python experiments/<name>.py``, through :func:`paper_repro.scripts.cli_main`) and
``python -m paper_repro.bench``. Most cases call ``main`` in-process (fast); a few run the real
commands as subprocesses, started together. Also: the config constructors reject bad values.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from paper_repro.cli import main
from paper_repro.core.config import ConfigError, LazyConfig, MazeConfig, TrainConfig
from paper_repro.experiments import CHECKS, load_experiment
from paper_repro.scripts import cli_main

ROOT = Path(__file__).resolve().parents[1]
CLI_EXPERIMENTS = sorted(p.stem for p in (ROOT / "experiments").glob("*.py") if "cli_main(" in p.read_text())
UNSOLVABLE = "6x6:25"  # passes MazeConfig (at most 25) but no layout in 1000 attempts for any seed tried
NAN_JSON = "NaN"  # json.loads("NaN") is nan


def assert_one_line_error(code: Any, out: str, err: str) -> str:
    assert code == 2, (code, out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "error" in lines[0]
    return lines[0]


def call(fn: Any, argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[Any, str, str]:
    try:
        code = fn(argv)
    except SystemExit as e:  # argparse errors exit
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty cwd (relative defaults land here) with a plain file ``afile`` in it."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("not a directory\n")
    return tmp_path


def assert_nothing_written(workdir: Path) -> None:
    assert sorted(p.name for p in workdir.iterdir()) == ["afile"]
    assert (workdir / "afile").read_text() == "not a directory\n"


# -- python -m paper_repro train ----------------------------------------------------------------
TRAIN_CASES = {
    "unknown maze": (["--maze", "7x8"], "unknown maze '7x8'"),
    "maze garbage": (["--maze", "abc"], "unknown maze"),
    "unknown method": (["--method", "dqn"], "invalid choice"),
    "unknown config key": (["--set", "foo=1"], "unknown config key 'foo'"),
    "unknown nested key": (["--set", "lazy.foo=1"], "unknown config key"),
    "override without =": (["--set", "gamma"], "KEY=VALUE"),
    "negative seed": (["--seed", "-3"], "non-negative integer"),
    "seed not a number": (["--seed", "abc"], "non-negative integer"),
    "too many obstacles": (["--maze", "3x3:8"], "at most 4"),
    "size below 2": (["--maze", "1x1"], "maze size must be an integer >= 2"),
    "unsolvable layout": (["--maze", UNSOLVABLE], "could not place 25 obstacles"),
    "negative threshold": (["--method", "lazy", "--threshold", "-1"], "finite number >= 0"),
    "nan threshold": (["--method", "lazy", "--threshold", "nan"], "finite number >= 0"),
    "inf threshold": (["--method", "lazy", "--threshold", "inf"], "finite number >= 0"),
    "nan threshold via --set": (
        ["--method", "lazy", "--set", f"lazy.threshold={NAN_JSON}"],
        "threshold must be",
    ),
    "negative threshold via --set": (["--set", "lazy.threshold=-0.5"], "threshold must be"),
    "c1 zero": (["--set", "lazy.c1=0"], "c1 must be an integer >= 1"),
    "c2 zero": (["--set", "lazy.c2=0"], "c2 must be an integer >= 1"),
    "zero episodes": (["--max-episodes", "0"], "max_episodes must be an integer >= 1"),
    "gamma 1": (["--set", "gamma=1"], "gamma must be in [0, 1)"),
    "obstacles via --set": (["--maze", "5x5:2", "--set", "maze.n_obstacles=17"], "at most 16"),
}


@pytest.mark.parametrize("case", list(TRAIN_CASES))
def test_train_bad_input(case: str, workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv, message = TRAIN_CASES[case]
    line = assert_one_line_error(*call(main, ["train", *argv], capsys))
    assert message in line
    assert_nothing_written(workdir)


# -- reproduce / figures / experiment scripts: the shared sweep options ------------------------------
SWEEP_CASES = {
    "unknown maze": (["--mazes", "7x8"], "unknown maze '7x8'"),
    "unknown maze in a list": (["--mazes", "10x10,7x8"], "unknown maze '7x8'"),
    "empty maze in a list": (["--mazes", "10x10,"], "empty maze name"),
    "maze twice": (["--mazes", "10x10,10x10"], "appears twice"),
    "too many obstacles": (["--mazes", "3x3:8"], "at most 4"),
    "size below 2": (["--mazes", "1x1"], "maze size must be an integer >= 2"),
    "unsolvable layout": (["--mazes", UNSOLVABLE], "could not place 25 obstacles"),
    "empty seeds": (["--seeds", ""], "empty seed spec"),
    "seeds abc": (["--seeds", "abc"], "malformed seed spec"),
    "negative seeds": (["--seeds", "-3"], "non-negative"),
    "zero seeds": (["--seeds", "0"], "zero seeds"),
    "reversed seeds": (["--seeds", "5-2"], "reversed"),
    "seed twice": (["--seeds", "3,3"], "appears twice"),
    "too many seeds": (["--seeds", "100001"], "at most"),
    "workers 0": (["--workers", "0"], "workers must be an integer >= 1"),
    "workers negative": (["--workers", "-2"], "workers must be an integer >= 1"),
    "workers abc": (["--workers", "abc"], "workers must be an integer >= 1"),
    "unknown scale": (["--scale", "huge"], "invalid choice"),
    "unknown executor": (["--executor", "mpi"], "invalid choice"),
    "scheduler without dask": (
        ["--executor", "process", "--scheduler", "tcp://127.0.0.1:1"],
        "--scheduler needs",
    ),
    "results dir is a file": (["--results-dir", "afile"], "not a directory"),
    "results dir under a file": (["--results-dir", "afile/results"], "not a directory"),
}


def sweep_argv(argv: list[str]) -> list[str]:
    """``argv`` with a results dir in the work dir (unless the case sets one), small settings."""
    base = ["--scale", "quick", "--workers", "1", "--no-progress"]
    if "--results-dir" not in argv:
        base += ["--results-dir", "results"]
    return [*base, *argv]  # later options win


@pytest.mark.parametrize("case", list(SWEEP_CASES))
@pytest.mark.parametrize("command", ["reproduce", "figures"])
def test_reproduce_and_figures_bad_input(
    command: str, case: str, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv, message = SWEEP_CASES[case]
    line = assert_one_line_error(*call(main, [command, *sweep_argv(argv)], capsys))
    assert message in line
    assert_nothing_written(workdir)


@pytest.mark.parametrize("case", list(SWEEP_CASES))
def test_experiment_script_bad_input(case: str, workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = load_experiment("fig6_lazy")
    argv, message = SWEEP_CASES[case]
    line = assert_one_line_error(*call(lambda a: cli_main(module, a), sweep_argv(argv), capsys))
    assert line.startswith("experiments/fig6_lazy.py: error:") and message in line
    assert_nothing_written(workdir)


@pytest.mark.parametrize("name", CLI_EXPERIMENTS)
@pytest.mark.parametrize(
    "case", ["unknown maze", "seeds abc", "workers 0", "results dir is a file", "unsolvable layout"]
)
def test_every_experiment_script_bad_input(
    name: str, case: str, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    module = load_experiment(name)
    argv, message = SWEEP_CASES[case]
    line = assert_one_line_error(*call(lambda a: cli_main(module, a), sweep_argv([*argv, "--fresh"]), capsys))
    assert message in line
    assert_nothing_written(workdir)


HELP_COMMANDS = [[], ["train"], ["reproduce"], ["figures"], ["check"], ["pool"], ["report"], ["calibrate-costs"]]


@pytest.mark.parametrize("name", [*CLI_EXPERIMENTS, *CHECKS])
def test_every_experiment_script_has_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """``--help`` prints the usage and exits 0 (a '%' in a help text used to crash argparse)."""
    module = load_experiment(name)
    main_of = (lambda a: cli_main(module, a)) if name in CLI_EXPERIMENTS else module.main
    code, out, _ = call(main_of, ["--help"], capsys)
    assert code == 0 and out.startswith("usage:") and "--help" in out


@pytest.mark.parametrize("command", HELP_COMMANDS, ids=lambda c: " ".join(c) or "paper_repro")
def test_every_command_has_help(command: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = call(main, [*command, "--help"], capsys)
    assert code == 0 and out.startswith("usage:") and "--help" in out


def test_bench_has_help(capsys: pytest.CaptureFixture[str]) -> None:
    from paper_repro import bench

    code, out, _ = call(bench.main, ["--help"], capsys)
    assert code == 0 and out.startswith("usage:") and "calibrate-costs" in out and "--calibrate " not in out


@pytest.mark.parametrize("argv", [["--units", "0"], ["--units", "x"], ["--seed", "-1"]])
def test_calibrate_costs_bad_arguments(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    line = assert_one_line_error(*call(main, ["calibrate-costs", *argv], capsys))
    assert "integer" in line


@pytest.mark.skipif(
    os.geteuid() == 0, reason="root writes through chmod; see test_unwritable_results_dir_faked"
)
def test_unwritable_results_dir(workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    locked = workdir / "locked"
    locked.mkdir(mode=0o500)
    try:
        line = assert_one_line_error(
            *call(main, ["reproduce", *sweep_argv(["--results-dir", str(locked)])], capsys)
        )
        assert "not writable" in line
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


@pytest.mark.parametrize("entry", ["reproduce", "experiment"])
def test_unwritable_results_dir_faked(
    entry: str, workdir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same as root: the permission check (os.access) says no."""
    locked = workdir / "locked"
    locked.mkdir()
    monkeypatch.setattr(os, "access", lambda *a, **k: False)
    argv = sweep_argv(["--results-dir", str(locked), "--mazes", "5x5:2", "--seeds", "1"])
    if entry == "reproduce":
        result = call(main, ["reproduce", *argv], capsys)
    else:
        module = load_experiment("fig6_lazy")
        result = call(lambda a: cli_main(module, a), argv, capsys)
    assert "not writable" in assert_one_line_error(*result)
    assert list(locked.iterdir()) == []


def test_a_results_dir_that_fails_a_write_stops_reproduce_before_any_run(
    workdir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A directory whose mode bits allow writing but where a write fails (a read-only mount, a full
    disk; root passes every os.access test): reproduce stops in one line before it trains anything."""
    import tempfile

    from paper_repro.study import runner

    target = workdir / "readonly"
    target.mkdir()

    def no_write(*args: object, **kwargs: object) -> None:
        raise OSError(30, "Read-only file system")

    def no_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("a run started")

    monkeypatch.setattr(tempfile, "mkstemp", no_write)
    monkeypatch.setattr(runner, "run_sweep", no_run)
    argv = sweep_argv(["--results-dir", str(target), "--mazes", "5x5:2", "--seeds", "1"])
    assert "not writable" in assert_one_line_error(*call(main, ["reproduce", *argv], capsys))
    assert list(target.iterdir()) == []


# -- check -----------------------------------------------------------------------------------------------
def test_check_missing_and_bad_files(workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (workdir / "garbage.json").write_text("{not json")
    for argv in (
        ["--summary", "missing.json"],
        ["--summary", "garbage.json", "--expected", "missing.json"],
        ["--summary", "garbage.json", "--expected", "garbage.json"],
        ["--summary", "afile"],
    ):
        line = assert_one_line_error(*call(main, ["check", *argv], capsys))
        assert "cannot read" in line, argv
    assert sorted(p.name for p in workdir.iterdir()) == ["afile", "garbage.json"]


def test_no_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert_one_line_error(*call(main, [], capsys))
    assert_one_line_error(*call(main, ["fly"], capsys))


# -- the real commands, as subprocesses (started together to share the import time) -----------------------
# One or two per entry point (each costs an interpreter with torch); every experiment script gets
# the full set of cases in-process above.
SUBPROCESS_CASES: dict[str, tuple[list[str], str]] = {
    "fig6 unknown maze": (["experiments/fig6_lazy.py", "--mazes", "7x8"], "unknown maze"),
    "fig6 results dir is a file": (
        ["experiments/fig6_lazy.py", "--results-dir", "{tmp}/afile"],
        "not a directory",
    ),
    "table1 unsolvable layout": (
        ["experiments/table1.py", "--mazes", UNSOLVABLE, "--seeds", "1"],
        "could not place",
    ),
    "reproduce unknown maze": (["-m", "paper_repro", "reproduce", "--mazes", "7x8"], "unknown maze"),
    "check missing summary": (
        ["-m", "paper_repro", "check", "--summary", "{tmp}/missing.json"],
        "cannot read",
    ),
    "bench zero reps": (["-m", "paper_repro.bench", "--reps", "0"], "positive integer"),
}


@pytest.fixture(scope="module")
def subprocess_results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str, str, Path]]:
    """Start every SUBPROCESS_CASES command at once (cwd = repo root), then collect them."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    procs = {}
    for case, (argv, _) in SUBPROCESS_CASES.items():
        if argv[:2] == ["-m", "paper_repro.bench"] and not (ROOT / "paper_repro" / "bench.py").exists():
            continue
        tmp = tmp_path_factory.mktemp("cli")
        (tmp / "afile").write_text("not a directory\n")
        argv = [a.replace("{tmp}", str(tmp)) for a in argv]
        if "--results-dir" not in argv and "check" not in argv and "paper_repro.bench" not in argv:
            argv += ["--results-dir", str(tmp / "results")]
        procs[case] = (
            subprocess.Popen(
                [sys.executable, *argv],
                cwd=ROOT,
                env=env,
                text=True,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            ),
            tmp,
        )
    out = {}
    for case, (proc, tmp) in procs.items():
        stdout, stderr = proc.communicate(timeout=180)
        out[case] = (proc.returncode, stdout, stderr, tmp)
    return out


@pytest.mark.parametrize("case", list(SUBPROCESS_CASES))
def test_commands_bad_input(case: str, subprocess_results: dict[str, tuple[int, str, str, Path]]) -> None:
    if case not in subprocess_results:
        pytest.skip("paper_repro/bench.py does not exist")
    code, out, err, tmp = subprocess_results[case]
    assert SUBPROCESS_CASES[case][1] in assert_one_line_error(code, out, err)
    assert sorted(p.name for p in tmp.iterdir()) == ["afile"]  # no results dir, nothing else


# -- config constructors (extends tests/test_trainer.py and tests/test_maze.py) ----------------------------
@pytest.mark.parametrize(
    "kwargs",
    [
        {"size": "5"},
        {"size": None},
        {"n_obstacles": 1.5},
        {"n_obstacles": True},
        {"n_obstacles": "3"},
        {"reward_goal": "5"},
        {"reward_goal": None},
        {"reward_obstacle": float("nan")},
        {"reward_step": float("-inf")},
        {"reward_step": True},
        {"max_steps_factor": -1},
        {"max_steps_factor": float("nan")},
        {"max_steps_factor": "2"},
    ],
)
def test_maze_config_rejects(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError):
        MazeConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"threshold": -1e-9},
        {"threshold": float("inf")},
        {"threshold": "0.1"},
        {"threshold": None},
        {"threshold": True},
        {"c1": -1},
        {"c1": 1.5},
        {"c1": True},
        {"c2": 2.0},
        {"c2": None},
        {"signal": None},
        {"signal": "loss"},
    ],
)
def test_lazy_config_rejects(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError):
        LazyConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"maze": "10x10"},
        {"maze": None},
        {"lazy": {}},
        {"method": None},
        {"train_every": 0},
        {"train_every": 1.0},
        {"memory_size": 0},
        {"target_update": 0},
        {"solved_k": 0},
        {"max_env_steps": 0},
        {"max_episodes": -1},
        {"min_episodes": -1},
        {"learning_rate": float("nan")},
        {"learning_rate": float("inf")},
        {"learning_rate": -0.01},
        {"learning_rate": True},
        {"gamma": -0.1},
        {"gamma": float("nan")},
        {"epsilon": -0.1},
        {"epsilon": float("nan")},
        {"batch_size": 1.5},
        {"hidden": (0,)},
        {"hidden": (10, -1)},
        {"hidden": [10, 10]},
        {"hidden": (True,)},
    ],
)
def test_train_config_rejects(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError):
        TrainConfig(**kwargs)


def test_maze_config_rejects_infinite_step_factor() -> None:
    with pytest.raises(ConfigError):
        MazeConfig(max_steps_factor=math.inf).max_episode_steps  # noqa: B018


@pytest.mark.parametrize(
    ("cls", "field"),
    [
        (LazyConfig, "reverse"),
        (MazeConfig, "wall_terminal"),
        (MazeConfig, "obstacle_terminal"),
        (TrainConfig, "stop_when_solved"),
        (TrainConfig, "terminal_mask"),
        (TrainConfig, "exploring_starts"),
        (TrainConfig, "random_before_learning"),
    ],
)
def test_bool_fields_reject_non_bools(cls: type, field: str) -> None:
    with pytest.raises(ConfigError):
        cls(**{field: "False"})


def test_reproduce_keeps_stored_runs_unless_told(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``reproduce`` on a results directory that holds runs, with neither --resume nor --fresh:
    one line, exit 2, and the runs are still there (it used to delete them)."""
    from paper_repro.cli import main

    run = tmp_path / "runs" / "0123456789abcdef0123.json"
    run.parent.mkdir()
    run.write_text("{}")
    assert main(["reproduce", "--scale", "quick", "--results-dir", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "holds 1 stored runs" in err and "--resume" in err and "--fresh" in err
    assert run.read_text() == "{}"
