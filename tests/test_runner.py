"""Tests for paper_repro.study.runner (cached and parallel sweeps) and the sweep options of
paper_repro.argtypes (seed specs, --resume / --fresh, ...)."""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import importlib.util
import os
import warnings
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

import paper_repro.argtypes as argtypes
from paper_repro.agent.trainer import train
from paper_repro.argtypes import add_sweep_arguments, parse_seeds, sweep_kwargs, usable_cores
from paper_repro.core.config import TrainConfig
from paper_repro.core.paths import DEFAULT_RESULTS
from paper_repro.store.cache import CacheWarning, ResultStore
from paper_repro.store.result import RunResult
from paper_repro.study.runner import RunSpec, run_sweep, spec

TINY = {"max_episodes": 30}


def tiny_specs(seeds=range(4)) -> list[RunSpec]:
    return [spec("5x5:2", "traditional", s, **TINY) for s in seeds]


def fails_for_seed_2(config: TrainConfig, seed: int) -> RunResult:
    """A worker function (module level, so process pools can import it) that fails one run."""
    if seed == 2:
        raise RuntimeError("boom at seed 2")
    return train(config, seed)


def deterministic(r: RunResult) -> dict[str, Any]:
    """A run without its timings."""
    return {
        "counters": {k: v for k, v in r.counters.items() if not k.endswith("_time_s")},
        "episodes": {k: v for k, v in r.to_dict()["episodes"].items() if not k.endswith("_time_s")},
        "final_state": r.final_state,
    }


# -- parse_seeds ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("10", list(range(10))),
        ("1", [0]),
        ("0-9", list(range(10))),
        ("100-109", list(range(100, 110))),
        ("3,7,11", [3, 7, 11]),
        ("0-2,5", [0, 1, 2, 5]),
        ("5-5", [5]),
        (" 1, 2 ", [1, 2]),
    ],
)
def test_parse_seeds(text: str, seeds: list[int]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("   ", "empty"),
        ("0", "zero seeds"),
        ("abc", "malformed"),
        ("1-", "malformed"),
        ("1,,2", "malformed"),
        ("1.5", "malformed"),
        ("-3", "non-negative"),
        ("0--3", "non-negative"),
        ("9-0", "reversed"),
        ("1,1", "twice"),
        ("0-3,2", "twice"),
        ("10000000", "at most"),
    ],
)
def test_parse_seeds_rejects(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as info:
        parse_seeds(text)
    assert "\n" not in str(info.value)


@given(st.lists(st.integers(0, 10**6), min_size=2, max_size=20, unique=True))
def test_parse_seeds_list_round_trip(seeds: list[int]) -> None:
    assert parse_seeds(",".join(map(str, seeds))) == seeds


# -- command-line options -------------------------------------------------------------------
def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="exp")
    add_sweep_arguments(parser, default_scale="quick")
    return parser


def test_sweep_arguments_defaults() -> None:
    args = make_parser().parse_args([])
    assert args.scale == "quick" and args.seeds is None and args.mazes is None
    assert args.workers >= 1 and args.results_dir == DEFAULT_RESULTS
    kw = sweep_kwargs(args)
    assert kw == {
        "results_dir": DEFAULT_RESULTS,
        "workers": args.workers,
        "executor": None,
        "scheduler": None,
        "progress": True,
    }
    assert args.resume is False  # reproduce's default: start afresh


def test_sweep_arguments_values(tmp_path: Path) -> None:
    args = make_parser().parse_args(
        [
            "--scale",
            "full",
            "--seeds",
            "0-2,5",
            "--mazes",
            "10x10,8x8:5",
            "--workers",
            "3",
            "--results-dir",
            str(tmp_path),
            "--resume",
            "--scheduler",
            "tcp://h:8786",
            "--no-progress",
        ]
    )
    assert args.seeds == [0, 1, 2, 5] and args.mazes == ["10x10", "8x8:5"]
    kw = sweep_kwargs(args)
    assert kw == {
        "results_dir": tmp_path,
        "workers": 3,
        "executor": "dask",
        "scheduler": "tcp://h:8786",
        "progress": False,
    }
    assert args.resume is True
    args = make_parser().parse_args(["--executor", "process", "--scheduler", "tcp://h:8786"])
    with pytest.raises(ValueError, match="--executor dask"):
        sweep_kwargs(args)


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    """A process that may run on two cores of a larger machine."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 64)


@pytest.mark.usefixtures("two_cores")
def test_workers_above_the_usable_cores_are_clamped(capsys: pytest.CaptureFixture[str]) -> None:
    assert usable_cores() == 2
    kw = sweep_kwargs(make_parser().parse_args(["--workers", "64"]))
    assert kw["workers"] == 2
    assert capsys.readouterr().err == "note: --workers 64 > 2 usable cores; using 2\n"
    for text, used in (("1", 1), ("2", 2), ("100000", 2)):
        assert sweep_kwargs(make_parser().parse_args(["--workers", text]))["workers"] == used
    assert capsys.readouterr().err.count("note:") == 1  # only 100000 is clamped
    # the default is the usable cores, not the machine's: no note
    args = make_parser().parse_args([])
    assert args.workers == 2 and sweep_kwargs(args)["workers"] == 2
    assert capsys.readouterr().err == ""


@pytest.mark.usefixtures("two_cores")
def test_workers_under_dask_are_the_clusters(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["--executor", "dask"], ["--scheduler", "tcp://h:8786"]):
        assert sweep_kwargs(make_parser().parse_args([*argv, "--workers", "64"]))["workers"] == 64
    assert capsys.readouterr().err == ""


def test_usable_cores_without_affinity(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    assert argtypes.usable_cores() == 3
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert argtypes.usable_cores() == 1


@pytest.mark.usefixtures("two_cores")
def test_commands_clamp_their_workers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``figures`` (no runs stored: exit 2 after the context is built) reports the clamp."""
    from paper_repro.cli import main

    argv = ["figures", "--scale", "quick", "--seeds", "0-0", "--mazes", "5x5:2", "--calibration-seeds", "9-11",
            "--workers", "64", "--no-progress", "--results-dir", str(tmp_path)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "note: --workers 64 > 2 usable cores; using 2"
    assert "not stored" in err[-1]


@pytest.mark.parametrize(
    "argv",
    [
        ["--seeds", "9-0"],
        ["--seeds", "0"],
        ["--mazes", "7x8"],
        ["--mazes", "10x10,,15x15"],
        ["--workers", "0"],
        ["--workers", "two"],
        ["--scale", "huge"],
        ["--executor", "mpi"],
    ],
)
def test_sweep_arguments_reject(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        make_parser().parse_args(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("exp: error: argument " + argv[0])


def test_results_dir_argument_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(SystemExit) as info:
        make_parser().parse_args(["--results-dir", str(f)])
    assert info.value.code == 2


# -- sweeps ---------------------------------------------------------------------------------
def test_spec_sorts_overrides() -> None:
    a = spec("5x5:2", "lazy", 0, max_episodes=30, **{"lazy.threshold": 0.1})
    b = spec("5x5:2", "lazy", 0, **{"lazy.threshold": 0.1}, max_episodes=30)
    assert a == b and hash(a) == hash(b)
    assert a.config.lazy.threshold == 0.1 and a.config.max_episodes == 30
    assert "seed=0" in a.label and "lazy.threshold=0.1" in a.label
    # one form of the config: the spec holds the TrainConfig the worker trains
    assert spec("5x5:2", "lazy", 0, gamma=0.9) == spec("5x5:2", "lazy", 0)  # the default, spelled out


def test_resume_and_fresh_options() -> None:
    """--resume and --fresh set one flag whose default the command chooses; neither overwrites
    the other, and each help text names the right default (defect 2)."""

    def parser(resume: bool) -> argparse.ArgumentParser:
        p = argparse.ArgumentParser(prog="exp")
        add_sweep_arguments(p, resume=resume)
        return p

    for default in (False, True):
        p = parser(default)
        assert p.parse_args([]).resume is default
        assert p.parse_args(["--resume"]).resume is True
        assert p.parse_args(["--fresh"]).resume is False
        text = " ".join(p.format_help().split())
        assert ("compute only the missing ones (default)" in text) is default
        assert ("then compute every run (default)" in text) is not default
    with pytest.raises(SystemExit):
        parser(True).parse_args(["--resume", "--fresh"])


def test_sweep_caches_and_resumes(tmp_path: Path) -> None:
    first = run_sweep(tiny_specs(), results_dir=tmp_path, workers=1, progress=False)
    assert (first.computed, first.cached, first.failures) == (4, 0, {})
    assert list(first.results) == tiny_specs()

    again = run_sweep(tiny_specs(), results_dir=tmp_path, workers=1, progress=False)
    assert (again.computed, again.cached) == (0, 4)
    for s in tiny_specs():
        assert again.results[s].counters == first.results[s].counters  # loaded, timings included

    fresh = run_sweep(tiny_specs(), results_dir=tmp_path, workers=1, resume=False, progress=False)
    assert (fresh.computed, fresh.cached) == (4, 0)
    for s in tiny_specs():
        assert deterministic(fresh.results[s]) == deterministic(first.results[s])


def test_sweep_deduplicates(tmp_path: Path) -> None:
    specs = [*tiny_specs(range(2)), *tiny_specs(range(2)), spec("5x5:2", "traditional", 0, gamma=0.9, **TINY)]
    sweep = run_sweep(specs, results_dir=tmp_path, workers=1, progress=False)
    assert (sweep.computed, sweep.cached) == (2, 0)
    assert len(sweep.results) == 2  # specs are their config and seed: gamma=0.9 is the default
    assert sweep.results[specs[-1]] is sweep.results[specs[0]]


def test_sweep_recomputes_a_corrupt_file(tmp_path: Path) -> None:
    run_sweep(tiny_specs(), results_dir=tmp_path, workers=1, progress=False)
    victim = sorted(ResultStore(tmp_path).runs_dir.iterdir())[0]
    victim.write_bytes(victim.read_bytes()[:100])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sweep = run_sweep(tiny_specs(), results_dir=tmp_path, workers=1, progress=False)
    assert [str(victim) in str(w.message) for w in caught if w.category is CacheWarning] == [True]
    assert (sweep.computed, sweep.cached) == (1, 3)
    assert victim.exists()


def test_sweep_keeps_going_after_a_failure(tmp_path: Path) -> None:
    specs = tiny_specs()
    sweep = run_sweep(specs, results_dir=tmp_path, workers=2, progress=False, run_fn=fails_for_seed_2)
    assert sorted(s.seed for s in sweep.results) == [0, 1, 3]
    assert list(sweep.failures) == [specs[2]] and not sweep.ok
    assert "RuntimeError: boom at seed 2" in sweep.failures[specs[2]]
    assert (sweep.computed, sweep.cached) == (3, 0)
    store = ResultStore(tmp_path)
    [path] = list(store.failures_dir.glob("*.txt"))
    text = path.read_text()
    assert "seed=2" in text and "boom at seed 2" in text and "fails_for_seed_2" in text

    retry = run_sweep(specs, results_dir=tmp_path, workers=2, progress=False)
    assert (retry.computed, retry.cached, retry.failures) == (1, 3, {})
    assert not path.exists()


def test_workers_1_and_2_agree(tmp_path: Path) -> None:
    specs = [*tiny_specs(), spec("5x5:2", "combined", 0, **TINY)]
    one = run_sweep(specs, results_dir=tmp_path / "one", workers=1, progress=False)
    two = run_sweep(specs, results_dir=tmp_path / "two", workers=2, progress=False)
    assert two.computed == len(specs)
    for s in specs:
        assert deterministic(one.results[s]) == deterministic(two.results[s])


def test_caller_owned_executor_stays_open(tmp_path: Path) -> None:
    with cf.ProcessPoolExecutor(max_workers=2) as pool:
        sweep = run_sweep(tiny_specs(range(2)), results_dir=tmp_path, executor=pool, progress=False)
        assert sweep.computed == 2
        assert pool.submit(abs, -1).result() == 1


class _Recording(cf.ThreadPoolExecutor):
    """An executor that records the seeds of the runs in the order they are submitted."""

    def __init__(self) -> None:
        super().__init__(max_workers=1)
        self.order: list[int] = []

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> cf.Future:
        self.order.append(args[1])
        return super().submit(fn, *args, **kwargs)


def test_the_sweep_submits_its_runs_in_the_order_given(tmp_path: Path) -> None:
    """A sweep's order is its specs' (the SB3 study's interleaved order, A61, relies on it: a process
    pool takes its tasks in submission order); a stored run is loaded, not resubmitted, and the
    stored-only reader runs nothing."""
    from paper_repro.study.runner import stored_results

    specs = tiny_specs([3, 0, 2, 1])
    with _Recording() as pool:
        run_sweep(specs[:1], results_dir=tmp_path, executor=pool, progress=False)
        run_sweep(specs, results_dir=tmp_path, executor=pool, progress=False)
    assert pool.order == [3, 0, 2, 1]
    assert set(stored_results([*specs, *tiny_specs([7])], tmp_path)) == set(specs)


def test_bad_seed_and_executor(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        spec("5x5:2", "traditional", -1)
    with pytest.raises(ValueError, match="unknown executor"):
        run_sweep(tiny_specs(), results_dir=tmp_path, executor="mpi", progress=False)


@pytest.mark.parametrize("workers", [0, -1, 1.5, True])
def test_sweep_rejects_bad_workers(tmp_path: Path, workers: Any) -> None:
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        run_sweep(tiny_specs(), results_dir=tmp_path, workers=workers, progress=False)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="dask.distributed not installed")
def test_dask_matches_process_pool(tmp_path: Path) -> None:
    specs = tiny_specs()
    local = run_sweep(specs, results_dir=tmp_path / "local", workers=2, progress=False)
    dask = run_sweep(specs, results_dir=tmp_path / "dask", workers=2, executor="dask", progress=False)
    assert (dask.computed, dask.failures) == (4, {})
    for s in specs:
        assert deterministic(dask.results[s]) == deterministic(local.results[s])
