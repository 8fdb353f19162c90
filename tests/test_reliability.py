"""Fault injection on sweeps and the result store: kill -9 mid-sweep, kill mid-write, disk full,
different layouts of the same work; plus a scan of the sources for unsafe deserialisation."""

from __future__ import annotations

import ast
import errno
import json
import multiprocessing
import os
import re
import select
import signal
import stat
import subprocess
import sys
import textwrap
import time
import tokenize
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import paper_repro.study.runner as runner_mod
from paper_repro.store.cache import CacheWarning, ResultStore, StoreError, run_key
from paper_repro.store.result import RunResult
from paper_repro.study.runner import RunSpec, run_sweep, spec

ROOT = Path(__file__).resolve().parents[1]
#: Runs are keyed by this code version, in the test and in its driver processes: the real one
#: hashes the compute modules, which other people may be editing while the tests run.
VERSION = "reliabilitytest01"
#: The name write_atomic gives its temp file: ``.<key>.npz.<random>.tmp``.
TEMP_NAME = re.compile(r"\.[0-9a-f]{20}\.npz\.[^/]+\.tmp")

# Runs for the kill test: a fixed budget of 6000 env steps, not stopping when solved (about 0.7 s
# each on one core), so that the pool workers are busy when they are killed. When the kill comes is
# decided by the store (KILL_AFTER runs stored), not by time.
SLOW = {"max_episodes": 100_000, "max_env_steps": 6000, "stop_when_solved": False}
SLOW_SPECS = [spec("8x8:4", "traditional", s, **SLOW) for s in range(12)]
TINY_SPECS = [spec("5x5:2", "traditional", s, max_episodes=40) for s in range(8)]


def deterministic(r: RunResult) -> dict[str, Any]:
    """A run without its timings."""
    return {
        "counters": {k: v for k, v in r.counters.items() if not k.endswith("_time_s")},
        "episodes": {k: v for k, v in r.to_dict()["episodes"].items() if not k.endswith("_time_s")},
        "final_state": r.final_state,
    }


def assert_same_runs(a: dict[RunSpec, RunResult], b: dict[RunSpec, RunResult], specs: list[RunSpec]) -> None:
    assert set(a) == set(b) == set(specs)
    for s in specs:
        assert deterministic(a[s]) == deterministic(b[s]), s.label


@pytest.fixture(scope="module", autouse=True)
def pinned_version() -> Any:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner_mod, "code_version", lambda: VERSION)
        yield VERSION


def sweep(specs: list[RunSpec], results_dir: Path, **kw: Any):
    return run_sweep(specs, results_dir=results_dir, progress=False, **{"workers": 1, **kw})


def write_driver(tmp_path: Path, specs: list[RunSpec], workers: int, prelude: str = "") -> Path:
    """A script that runs ``specs`` into ``argv[1]``, after ``prelude`` (fault injection)."""
    (tmp_path / "specs.json").write_text(
        json.dumps([[s.config.to_dict(), s.seed, s.label] for s in specs])
    )
    driver = tmp_path / "driver.py"
    driver.write_text(
        textwrap.dedent(f"""\
        import json, os, sys
        import paper_repro.study.runner
        from paper_repro.core.config import TrainConfig
        from paper_repro.study.runner import RunSpec, run_sweep
        paper_repro.study.runner.code_version = lambda: {VERSION!r}
        {textwrap.indent(textwrap.dedent(prelude), "        ").strip()}
        specs = [RunSpec(TrainConfig.from_dict(c), seed, label)
                 for c, seed, label in json.load(open({str(tmp_path / "specs.json")!r}))]
        run_sweep(specs, results_dir=sys.argv[1], workers={workers}, resume=True, progress=False)
        """)
    )
    return driver


def driver_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}


def check_runs_dir(results: Path, specs: list[RunSpec]) -> list[RunSpec]:
    """Every ``*.npz`` in runs/ validates (no CacheWarning); anything else is a temp file whose
    name cannot be taken for a result. Returns the specs whose run is stored."""
    store = ResultStore(results)
    version = VERSION
    by_key = {run_key(s.config, s.seed, version): s for s in specs}
    entries = sorted(store.runs_dir.iterdir()) if store.runs_dir.exists() else []
    stored = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)  # an invalid file fails the test
        for path in entries:
            if path.suffix == ".npz":
                s = by_key[path.stem]
                assert store.load(s.config, s.seed, version) is not None, path
                stored.append(s)
            else:
                assert TEMP_NAME.fullmatch(path.name), path  # hidden, ends in .tmp, not .npz
                assert not path.name.endswith(".npz")
        assert len(list(store.runs_dir.glob("*.npz"))) == len(stored)  # temp files are not *.npz
    assert not store.quarantine_dir.exists()
    return stored


def live_in_group(pgid: int) -> list[int]:
    """Pids of the non-zombie processes of process group ``pgid`` (Linux /proc)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            pids.append(int(d.name))
    return pids


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory: pytest.TempPathFactory, pinned_version: str) -> dict[RunSpec, RunResult]:
    """An uninterrupted sweep of SLOW_SPECS."""
    ref = sweep(SLOW_SPECS, tmp_path_factory.mktemp("reference"), workers=2)
    assert ref.ok and ref.computed == len(SLOW_SPECS)
    return ref.results


@pytest.fixture(scope="module")
def tiny_reference(tmp_path_factory: pytest.TempPathFactory, pinned_version: str) -> dict[RunSpec, RunResult]:
    ref = sweep(TINY_SPECS, tmp_path_factory.mktemp("tiny_reference"))
    assert ref.ok and ref.computed == len(TINY_SPECS)
    return ref.results


# -- kill -9 of the whole sweep (parent and workers) --------------------------------------
#: The kill comes after this many runs are stored (of the 12), whatever the machine's load.
KILL_AFTER = 3
#: Fault injection in the driver, the sweep's parent process, which stores every run: the
#: KILL_AFTER-th save says so on stdout, then blocks for good, so no further run is stored. Test-only
#: (the driver's prelude); nothing in the package changes.
BLOCK_AFTER_KTH_SAVE = f"""
    import threading
    import paper_repro.store.cache as store_mod
    _real_save = store_mod.ResultStore.save
    _saved = [0]
    def _save(self, result, code_version):
        path = _real_save(self, result, code_version)
        _saved[0] += 1
        if _saved[0] == {KILL_AFTER}:
            print("stored", _saved[0], flush=True)
            threading.Event().wait()  # until killed
        return path
    store_mod.ResultStore.save = _save
"""
#: Only turns a hung driver into a failure; the kill point does not depend on it.
HANG_GUARD_S = 900


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_sigkill_mid_sweep_then_resume(tmp_path: Path, slow_reference: dict[RunSpec, RunResult]) -> None:
    results = tmp_path / "results"
    driver = write_driver(tmp_path, SLOW_SPECS, workers=2, prelude=BLOCK_AFTER_KTH_SAVE)
    proc = subprocess.Popen(
        [sys.executable, str(driver), str(results)],
        env=driver_env(),
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], HANG_GUARD_S)
        assert ready, f"the driver stored fewer than {KILL_AFTER} runs in {HANG_GUARD_S} s"
        line = proc.stdout.readline()  # b"" if the driver ended without blocking
        assert line == f"stored {KILL_AFTER}\n".encode(), (
            f"the driver ended early: {proc.stderr.read().decode()}"
        )
        assert len(live_in_group(proc.pid)) >= 2  # the blocked driver and its pool workers
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool workers
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    deadline = time.monotonic() + 10
    while live_in_group(proc.pid) and time.monotonic() < deadline:  # workers die with the driver
        time.sleep(0.05)
    assert live_in_group(proc.pid) == []

    stored = check_runs_dir(results, SLOW_SPECS)
    assert len(stored) == KILL_AFTER  # exactly the runs stored before the kill, none half-written
    assert not (results / "failures").exists()  # a killed run is not recorded as a failure

    resumed = sweep(SLOW_SPECS, results, workers=2, resume=True)
    assert resumed.ok
    assert (resumed.cached, resumed.computed) == (KILL_AFTER, len(SLOW_SPECS) - KILL_AFTER)
    assert_same_runs(resumed.results, slow_reference, SLOW_SPECS)
    assert len(check_runs_dir(results, SLOW_SPECS)) == len(SLOW_SPECS)


# -- killed between writing the temp file and renaming it -----------------------------------
KILL_ON_THIRD_REPLACE = """
    import paper_repro.store.cache as store_mod
    _real_replace = os.replace
    _calls = [0]
    def _replace(src, dst):
        _calls[0] += 1
        if _calls[0] == 3:  # the 3rd save dies with a half-written temp file, before the rename
            with open(src, "r+b") as f:
                f.truncate(os.fstat(f.fileno()).st_size // 2)
            os._exit(9)
        _real_replace(src, dst)
    store_mod.os.replace = _replace
"""


def test_kill_mid_write_then_resume(tmp_path: Path, tiny_reference: dict[RunSpec, RunResult]) -> None:
    results = tmp_path / "results"
    driver = write_driver(tmp_path, TINY_SPECS, workers=1, prelude=KILL_ON_THIRD_REPLACE)
    done = subprocess.run(
        [sys.executable, str(driver), str(results)],
        env=driver_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 9, done.stderr

    temps = [p for p in (results / "runs").iterdir() if p.suffix != ".npz"]
    assert len(temps) == 1 and TEMP_NAME.fullmatch(temps[0].name)  # the half-written one
    with pytest.raises((ValueError, OSError, EOFError, zipfile.BadZipFile)):
        np.load(temps[0], allow_pickle=False)["record"]  # not a whole archive
    stored = check_runs_dir(results, TINY_SPECS)
    assert stored == sorted(TINY_SPECS[:2], key=lambda s: run_key(s.config, s.seed, VERSION))
    store = ResultStore(results)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        assert store.load(TINY_SPECS[2].config, 2, VERSION) is None  # absent, not half-loaded

    resumed = sweep(TINY_SPECS, results, resume=True)
    assert resumed.ok and (resumed.cached, resumed.computed) == (2, len(TINY_SPECS) - 2)
    assert_same_runs(resumed.results, tiny_reference, TINY_SPECS)
    assert len(check_runs_dir(results, TINY_SPECS)) == len(TINY_SPECS)  # the stale temp is still ignored


# -- the same work, laid out differently ------------------------------------------------------
def test_split_sweep_equals_one_sweep(tmp_path: Path, tiny_reference: dict[RunSpec, RunResult]) -> None:
    half = len(TINY_SPECS) // 2
    first = sweep(TINY_SPECS[:half], tmp_path / "split", workers=1, resume=False)
    second = sweep(TINY_SPECS[half:], tmp_path / "split", workers=2, resume=True)
    assert (first.computed, first.cached, second.computed, second.cached) == (
        half,
        0,
        len(TINY_SPECS) - half,
        0,
    )
    again = sweep(TINY_SPECS, tmp_path / "split", workers=2, resume=True)
    assert (again.computed, again.cached) == (0, len(TINY_SPECS))
    assert list(again.results) == TINY_SPECS  # results follow the order of the specs
    assert_same_runs(again.results, tiny_reference, TINY_SPECS)
    # one sweep of all, in reverse order on two workers, agrees too
    reverse = sweep(TINY_SPECS[::-1], tmp_path / "reverse", workers=2)
    assert_same_runs(reverse.results, tiny_reference, TINY_SPECS)


# -- disk full ----------------------------------------------------------------------------------
def enospc_on_save(monkeypatch: pytest.MonkeyPatch, n: int) -> None:
    """``os.fsync`` of a regular file (the run's temp file; not the directory) fails on the n-th save."""
    real = os.fsync
    calls = [0]

    def fsync(fd: int) -> None:
        if stat.S_ISREG(os.fstat(fd).st_mode):
            calls[0] += 1
            if calls[0] == n:
                raise OSError(errno.ENOSPC, "No space left on device")
        real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


@pytest.mark.parametrize("workers", [1, 2])
def test_disk_full_stops_the_sweep_and_keeps_earlier_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_reference: dict[RunSpec, RunResult], workers: int
) -> None:
    results = tmp_path / "results"
    store = ResultStore(results)
    children = set(multiprocessing.active_children())
    enospc_on_save(monkeypatch, 3)
    with pytest.raises(StoreError) as caught:
        sweep(TINY_SPECS, results, workers=workers)
    monkeypatch.undo()
    message = str(caught.value)
    assert "\n" not in message and "No space left on device" in message
    paths = {str(store.path_for(run_key(s.config, s.seed, VERSION))) for s in TINY_SPECS}
    failed_path = re.search(r"cannot write results to (\S+):", message)
    assert failed_path and failed_path.group(1) in paths  # names the run file it could not write
    assert sorted(p.suffix for p in store.runs_dir.iterdir()) == [".npz", ".npz"]  # no temp file left
    assert len(check_runs_dir(results, TINY_SPECS)) == 2
    assert not Path(failed_path.group(1)).exists()
    deadline = time.monotonic() + 20  # the pool was shut down, not left running
    while set(multiprocessing.active_children()) - children and time.monotonic() < deadline:
        time.sleep(0.05)
    assert set(multiprocessing.active_children()) - children == set()

    resumed = sweep(TINY_SPECS, results, workers=1, resume=True)  # space freed: the sweep completes
    assert (resumed.cached, resumed.computed) == (2, len(TINY_SPECS) - 2)
    assert_same_runs(resumed.results, tiny_reference, TINY_SPECS)


# -- no unsafe deserialisation in the sources ---------------------------------------------------
UNSAFE_MODULES = {"pickle", "cPickle", "_pickle", "cloudpickle", "dill", "shelve", "joblib", "marshal"}
UNSAFE_NAMES = UNSAFE_MODULES | {"read_pickle", "to_pickle", "Unpickler"}


def source_files() -> list[Path]:
    files = sorted((ROOT / "paper_repro").rglob("*.py")) + sorted((ROOT / "experiments").glob("*.py"))
    assert len(files) > 10
    return files


def unsafe_uses(path: Path) -> list[str]:
    """Pickle-based loading in one source file: imports and names of pickle-like modules (code
    tokens only: "No pickle" in a docstring is fine), ``allow_pickle``, and ``torch.load``
    without ``weights_only=True``."""
    problems = []
    text = path.read_text()
    with path.open("rb") as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type == tokenize.NAME and tok.string in UNSAFE_NAMES:
                problems.append(f"{path.name}:{tok.start[0]}: {tok.string}")
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            problems += [
                f"{path.name}:{node.lineno}: import {a.name}"
                for a in node.names
                if a.name.split(".")[0] in UNSAFE_MODULES
            ]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in UNSAFE_MODULES:
            problems.append(f"{path.name}:{node.lineno}: from {node.module} import")
        elif isinstance(node, ast.Call) and any(
            k.arg == "allow_pickle" and not (isinstance(k.value, ast.Constant) and k.value.value is False)
            for k in node.keywords
        ):
            problems.append(f"{path.name}:{node.lineno}: allow_pickle")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "load":
            weights_only = any(
                k.arg == "weights_only" and isinstance(k.value, ast.Constant) and k.value.value is True
                for k in node.keywords
            )
            if ast.unparse(node.func.value) == "torch" and not weights_only:
                problems.append(f"{path.name}:{node.lineno}: torch.load without weights_only=True")
    # belt and braces for spellings the AST check would miss (e.g. an aliased torch)
    for i, line in enumerate(text.splitlines(), 1):
        if re.search(r"\bload\(", line) and "torch" in line and "weights_only=True" not in line:
            problems.append(f"{path.name}:{i}: {line.strip()}")
    return problems


def test_unsafe_uses_finds_them(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        '"""No pickle here."""\nimport pickle\nfrom dill import loads\nimport torch, numpy as np\n'
        'torch.load("w.pt")\ntorch.load("w.pt", weights_only=False)\nnp.load("a.npy", allow_pickle=True)\n'
        'torch.load("w.pt", weights_only=True)\n'
    )
    found = "\n".join(unsafe_uses(bad))
    for what in (
        "import pickle",
        "from dill import",
        "bad.py:5: torch.load without",
        "bad.py:6: torch.load without",
        "allow_pickle",
    ):
        assert what in found
    assert "bad.py:1:" not in found and "bad.py:8:" not in found


def test_no_pickle_and_torch_load_is_weights_only() -> None:
    problems = [p for path in source_files() for p in unsafe_uses(path)]
    assert problems == []
