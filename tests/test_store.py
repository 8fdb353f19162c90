"""Tests for paper_repro.store.cache: the typed run files, atomic writes, validation, quarantine."""

from __future__ import annotations

import json
import math
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from paper_repro.agent.trainer import train
from paper_repro.core.config import make_config
from paper_repro.store import cache as store_mod
from paper_repro.store.cache import (
    SCHEMA_VERSION,
    CacheWarning,
    ResultStore,
    StoreError,
    decode_episodes,
    encode_episodes,
    payload_checksum,
    run_key,
)
from paper_repro.store.provenance import code_version, provenance
from paper_repro.store.result import RunResult

VERSION = "testversion0001"
CONFIG = make_config("5x5:2", "traditional", max_episodes=30)


@pytest.fixture(scope="module")
def results() -> list[RunResult]:
    return [train(CONFIG, seed) for seed in range(2)]


@pytest.fixture
def result(results: list[RunResult]) -> RunResult:
    return results[0]


@pytest.fixture
def store(tmp_path: Path) -> ResultStore:
    return ResultStore(tmp_path / "results")


def load_warned(store: ResultStore, config, seed: int, version: str) -> tuple[RunResult | None, list[str]]:
    """``store.load`` plus the CacheWarning messages it emitted."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = store.load(config, seed, version)
    return loaded, [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]


def assert_quarantined(store: ResultStore, path: Path, messages: list[str], reason: str) -> None:
    assert len(messages) == 1, messages
    assert str(path) in messages[0] and reason in messages[0]
    assert not path.exists()
    assert len(list(store.quarantine_dir.iterdir())) == 1


def members(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def read_record(path: Path) -> dict:
    return json.loads(members(path)["record"].tobytes().decode())


def rewrite(path: Path, edit, edit_arrays=None) -> None:
    """Edit a run file's record (and optionally its arrays) and write it back as a valid archive."""
    m = members(path)
    record = json.loads(m.pop("record").tobytes().decode())
    edit(record)
    if edit_arrays is not None:
        edit_arrays(m)
    with open(path, "wb") as f:
        np.savez_compressed(f, record=np.frombuffer(json.dumps(record).encode(), dtype=np.uint8), **m)


# -- round trip -----------------------------------------------------------------------------
def test_round_trip(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    assert path == store.runs_dir / f"{run_key(CONFIG, 0, VERSION)}.npz"
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert messages == []
    assert loaded is not None
    assert loaded.to_dict() == result.to_dict()
    assert loaded.counters == result.counters
    record = read_record(path)
    assert record["schema"] == SCHEMA_VERSION
    assert record["seed"] == 0 and record["code_version"] == VERSION
    arrays = {k.removeprefix("episodes."): v for k, v in members(path).items() if k != "record"}
    assert record["checksum"] == payload_checksum(record["payload"], arrays)
    assert set(record["provenance"]) >= {"git_revision", "packages", "machine", "date_utc"}


def test_the_columns_are_typed_and_decode_to_the_same_numbers() -> None:
    """Integers in the smallest type, the cumulative counts as increments, env_steps as the running
    sum of steps, floats (NaN, -0.0, infinities) as float64: the same Python values back."""
    episodes = {
        "steps": [3, 5, 400],
        "return": [-1.0, math.nan, 5.0],
        "loss": [math.nan, -0.0, math.inf],
        "path_length": [-1, -1, 18],
        "updates": [0, 4, 70_000],
        "env_steps": [3, 8, 408],
        "random_actions": [1, 1, 2],
    }
    spec, arrays = encode_episodes(episodes)
    assert spec["env_steps"] == {"encoding": "cumsum", "of": "steps"} and "env_steps" not in arrays
    assert spec["updates"] == {"encoding": "increments"} and arrays["updates"].tolist() == [0, 4, 69_996]
    assert arrays["updates"].dtype == np.int32 and arrays["random_actions"].dtype == np.int8
    assert arrays["steps"].dtype == np.int16 and arrays["path_length"].dtype == np.int8
    assert arrays["loss"].dtype == np.float64
    back = decode_episodes(spec, arrays)
    assert list(back) == list(episodes)
    for k, v in episodes.items():
        assert [type(x) for x in back[k]] == [type(x) for x in v], k
        assert np.array_equal(np.asarray(back[k]), np.asarray(v), equal_nan=True), k
    assert math.copysign(1.0, back["loss"][1]) == -1.0
    spec, _ = encode_episodes({**episodes, "env_steps": [3, 9, 409]})  # not the running sum: stored
    assert spec["env_steps"] == {"encoding": "increments"}


def test_a_followed_run_takes_a_few_bytes_an_episode(store: ResultStore) -> None:
    r = train(make_config("10x10", "lazy", max_env_steps=20_000, stop_when_solved=False), 0)
    path = store.save(r, VERSION)
    assert path.stat().st_size / r.counters["episodes"] <= 20


def test_json_safe_float_lists_fast_path_matches_the_general_rule() -> None:
    from paper_repro.core.jsonsafe import json_safe

    floats = [1.5, math.nan, -0.0, math.inf, -math.inf, 2.0]
    assert json_safe(floats) == [1.5, None, -0.0, None, None, 2.0]
    assert json_safe((1.0, math.nan)) == [1.0, None]
    mixed = [1.0, True, 2, math.nan]  # not all floats: the element-wise rule
    assert json_safe(mixed) == [1.0, True, 2, None]
    assert json_safe([]) == []


def test_absent_is_none_and_creates_nothing(tmp_path: Path) -> None:
    root = tmp_path / "not" / "yet"
    s = ResultStore(root)
    loaded, messages = load_warned(s, CONFIG, 0, VERSION)
    assert loaded is None and messages == []
    assert not (tmp_path / "not").exists()


def test_non_finite_counters_are_stored_as_null(store: ResultStore, result: RunResult) -> None:
    odd = RunResult(result.config, 0, {**result.counters, "extra": math.inf}, result.episodes)
    store.save(odd, VERSION)
    loaded = store.load(CONFIG, 0, VERSION)
    assert loaded is not None and loaded.counters["extra"] is None


def test_a_stored_run_with_the_retired_repetitions_counter_loads(store: ResultStore, result: RunResult) -> None:
    """Runs stored before ``repetitions`` (a copy of ``repetitions_back``) was dropped still load,
    valid (checksum and header intact), and read as a run recorded today."""
    assert "repetitions" not in result.counters
    old = RunResult(result.config, 0, {**result.counters, "repetitions": result.counters["repetitions_back"]},
                    result.episodes, result.final_state)  # fmt: skip
    path = store.save(old, VERSION)
    assert read_record(path)["payload"]["counters"]["repetitions"] == result.counters["repetitions_back"]
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert messages == [] and loaded is not None
    assert loaded.counters == result.counters and loaded.summary() == result.summary()


def test_clear(store: ResultStore, results: list[RunResult]) -> None:
    for r in results:
        store.save(r, VERSION)
    store.save(results[0], "otherversion")
    assert len(list(store.runs_dir.glob("*.npz"))) == 3 == store.stored_runs()
    (store.runs_dir / "0123abcd.json").write_text("{}")  # a run in the retired format counts too
    assert store.stored_runs() == 4
    store.save_failure("somekey", "a run", "Traceback: boom")
    store.clear()
    assert not store.runs_dir.exists() and not store.failures_dir.exists()
    assert store.load(results[0].config, results[0].seed, VERSION) is None


def test_failures(store: ResultStore) -> None:
    path = store.save_failure("abc", "5x5:2 traditional seed=0", "Traceback ...\nRuntimeError: boom")
    assert path == store.failures_dir / "abc.txt"
    assert "RuntimeError: boom" in path.read_text() and "seed=0" in path.read_text()
    store.clear_failure("abc")
    store.clear_failure("abc")  # absent: no error
    assert not path.exists()


# -- invalid files --------------------------------------------------------------------------
def test_truncated(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "not a valid run file")


def test_garbage_bytes(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    path.write_bytes(b"\x00\xff\xfe garbage \x80")
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "not a valid run file")


def test_not_an_object(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    with open(path, "wb") as f:
        np.savez_compressed(f, record=np.frombuffer(b"[1, 2, 3]", dtype=np.uint8))
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "not a run record")


def test_a_pickled_member_is_refused(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    m = members(path)
    with open(path, "wb") as f:
        np.savez_compressed(f, **m, **{"episodes.extra": np.array([{"a": 1}], dtype=object)})
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "not a valid run file")


def test_checksum_covers_the_columns(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)

    def bump(m):
        m["episodes.steps"] = m["episodes.steps"] + 1

    rewrite(path, lambda r: None, bump)
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "checksum mismatch")


def test_checksum_mismatch(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    steps = result.counters["env_steps"]
    rewrite(path, lambda r: r["payload"]["counters"].update(env_steps=steps + 1))
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "checksum mismatch")


def test_foreign_key(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)  # seed 0, stored where seed 1 belongs
    other = store.path_for(run_key(CONFIG, 1, VERSION))
    shutil.copy(path, other)
    loaded, messages = load_warned(store, CONFIG, 1, VERSION)
    assert loaded is None
    assert_quarantined(store, other, messages, "foreign")
    assert path.exists()  # the genuine file is untouched


def test_foreign_seed_in_header(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    rewrite(path, lambda r: r.update(seed=1))
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "foreign")


def test_foreign_payload(store: ResultStore, results: list[RunResult]) -> None:
    """A payload swapped in under a valid header (checksum recomputed) is caught too."""
    path = store.save(results[0], VERSION)
    spec, arrays = encode_episodes(results[1].episodes)
    other = {**results[1].to_dict(), "episodes": spec}

    def swap(m):
        m.clear()
        m.update({"episodes." + k: v for k, v in arrays.items()})

    rewrite(path, lambda r: r.update(payload=other, checksum=payload_checksum(other, arrays)), swap)
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "foreign")


def test_stale_code_version(store: ResultStore, result: RunResult) -> None:
    old = store.save(result, "oldversion")
    current = store.path_for(run_key(CONFIG, 0, VERSION))
    assert store.load(CONFIG, 0, VERSION) is None  # different key: simply absent
    shutil.copy(old, current)
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, current, messages, "stale")


def test_wrong_schema(store: ResultStore, result: RunResult) -> None:
    path = store.save(result, VERSION)
    rewrite(path, lambda r: r.update(schema=SCHEMA_VERSION + 1))
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "schema")


def test_oversize(store: ResultStore, result: RunResult, monkeypatch: pytest.MonkeyPatch) -> None:
    path = store.save(result, VERSION)
    monkeypatch.setattr(store_mod, "MAX_RESULT_BYTES", 100)
    loaded, messages = load_warned(store, CONFIG, 0, VERSION)
    assert loaded is None
    assert_quarantined(store, path, messages, "too large")


def test_quarantine_names_are_unique(store: ResultStore, result: RunResult) -> None:
    for _ in range(3):
        path = store.save(result, VERSION)
        path.write_bytes(b"{")
        with pytest.warns(CacheWarning):
            assert store.load(CONFIG, 0, VERSION) is None
    assert len(list(store.quarantine_dir.iterdir())) == 3


def test_read_only_store_reports_but_moves_nothing(tmp_path: Path, results: list[RunResult]) -> None:
    """An archive opened read only (``figures``) warns about a bad file and leaves it in place."""
    store = ResultStore(tmp_path)
    bad = store.save(results[1], VERSION)
    bad.write_bytes(b"not a run file")
    archive = ResultStore(tmp_path, writable=False)
    with pytest.warns(CacheWarning, match="left in place"):
        assert archive.load(results[1].config, results[1].seed, VERSION) is None
    assert bad.exists() and not archive.quarantine_dir.exists()


def test_iter_results_yields_every_valid_run(store: ResultStore, results: list[RunResult]) -> None:
    for r in results:
        store.save(r, VERSION)
    store.save(results[0], "otherversion")
    got = list(store.iter_results())
    assert len(got) == 3
    assert sorted(r.seed for r in got) == [0, 0, 1]
    for r in got:
        assert {"wall_time_s", "eval_time_s", "episodes"} <= set(r.counters)
    bad = store.save(results[1], "brokenversion")
    bad.write_bytes(b"junk")
    with pytest.warns(CacheWarning, match="not a valid run file"):
        assert len(list(store.iter_results())) == 3


def test_runs_in_the_retired_json_format_are_named_once_and_not_read(store: ResultStore, result: RunResult) -> None:
    store.save(result, VERSION)
    (store.runs_dir / "0123abcd.json").write_text("{}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert store.load(CONFIG, 0, VERSION) is not None
        assert store.load(CONFIG, 0, VERSION) is not None
        assert len(list(store.iter_results())) == 1
    said = [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]
    assert len(said) == 1 and "1 runs" in said[0] and "retired JSON format" in said[0]


# -- write failures and bad directories -----------------------------------------------------
@pytest.mark.parametrize("failing", ["replace", "fsync"])
def test_write_failure_keeps_earlier_files(
    store: ResultStore, results: list[RunResult], monkeypatch: pytest.MonkeyPatch, failing: str
) -> None:
    first = store.save(results[0], VERSION)
    before = first.read_bytes()

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, failing, boom)
    with pytest.raises(StoreError, match=r"cannot write results to .*No space left on device"):
        store.save(results[0], VERSION)  # overwrite
    with pytest.raises(StoreError, match="cannot write results to"):
        store.save(results[1], VERSION)  # new file
    monkeypatch.undo()
    assert sorted(p.name for p in store.runs_dir.iterdir()) == [first.name]  # no temp files left
    assert first.read_bytes() == before
    assert store.load(CONFIG, 0, VERSION) is not None


def test_results_dir_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "results"
    f.write_text("")
    with pytest.raises(StoreError, match="not a directory"):
        ResultStore(f)
    with pytest.raises(StoreError, match="not a directory"):
        ResultStore(f / "sub")


def test_unwritable_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Tests run as root, where chmod does not block writes: fake the permission check.
    monkeypatch.setattr(os, "access", lambda *a, **k: False)
    with pytest.raises(StoreError, match="not writable"):
        ResultStore(tmp_path)
    ResultStore(tmp_path, writable=False)  # reading is fine


# -- provenance -----------------------------------------------------------------------------
def test_provenance() -> None:
    v = code_version()
    assert len(v) == 16 and int(v, 16) >= 0
    p = provenance()
    assert p["code_version"] == v
    assert p["packages"]["numpy"] and p["packages"]["python"]
    assert p["machine"]["cpu_count"] >= 1
    json.dumps(p, allow_nan=False)
