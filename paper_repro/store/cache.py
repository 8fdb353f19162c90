"""The result cache: one validated run file per run, written atomically.

Layout under the results directory::

    runs/<key>.npz         one stored run (key = config_hash(config, seed, code_version))
    quarantine/            invalid files moved out of the way (never deleted)
    failures/<key>.txt     traceback of a run that raised

A run file is a compressed NumPy archive (``numpy.savez_compressed``; read with
``allow_pickle=False``): the member ``record`` holds the run's header as canonical JSON (schema,
key, config hash, code version, seed, provenance, checksum, and the payload: config, counters,
final state and how each per-episode column is encoded), and one member ``episodes.<field>`` per
per-episode column, typed: floats as float64 (NaN kept), integers in the smallest signed type that
holds them, the cumulative counts (``updates``, ``random_actions``) as their per-episode increments,
and ``env_steps`` as the running sum of ``steps`` whenever it is one. Decoding gives back the same
Python numbers, bit for bit. The checksum is a sha256 over the payload's canonical JSON and every
column's name, dtype, shape and bytes.

A file that cannot be trusted (truncated, corrupt, foreign, stale, wrong schema, too large) is
reported with one :class:`CacheWarning`, moved into ``quarantine/`` and treated as absent, so the
caller recomputes the run. Runs stored in the retired JSON format (``runs/<key>.json``, schema 1) are
not read: one warning names how many there are. No pickle anywhere.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import shutil
import tempfile
import warnings
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.config import TrainConfig, config_hash
from paper_repro.core.jsonsafe import json_safe
from paper_repro.store.provenance import provenance
from paper_repro.store.result import RunResult

__all__ = [
    "MAX_RESULT_BYTES",
    "SCHEMA_VERSION",
    "CacheWarning",
    "ResultStore",
    "StoreError",
    "decode_episodes",
    "encode_episodes",
    "payload_checksum",
    "run_key",
    "write_atomic",
]

SCHEMA_VERSION = 2
#: Larger files are not read (a followed 20x20 run of 170,000 episodes is about 2 MB).
MAX_RESULT_BYTES = 64 * 1024 * 1024
#: The per-episode counts stored as their increments (they only grow).
CUMULATIVE = frozenset({"updates", "env_steps", "random_actions"})
_INT_TYPES = (np.int8, np.int16, np.int32, np.int64)
_RECORD = "record"
_COLUMN = "episodes."


class StoreError(OSError):
    """The results directory cannot be used or written. The message is one line."""


class CacheWarning(UserWarning):
    """A stored run was invalid and has been quarantined; it will be recomputed."""


class _Invalid(Exception):
    """Internal: why a stored file was rejected."""


def run_key(config: TrainConfig, seed: int, code_version: str) -> str:
    """The file name (without ``.npz``) of a run: ``config_hash(config, seed, code_version)``."""
    return config_hash(config, seed, code_version)


def result_from_payload(payload: dict[str, Any]) -> RunResult:
    """The :class:`RunResult` of a stored payload: a maze or Gymnasium run (``config_from_dict``),
    or a run of the SB3 study, whose config is ``{"sb3": {...}}`` (:class:`SB3Config`)."""
    config = payload["config"]
    if isinstance(config, dict) and "sb3" in config:
        from paper_repro.core.sb3_config import SB3Config

        return dataclasses.replace(RunResult.from_dict({**payload, "config": {}}), config=SB3Config.from_dict(config))
    return RunResult.from_dict(payload)


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


# -- the per-episode columns ----------------------------------------------------------------
def _smallest_int(a: np.ndarray) -> np.ndarray:
    lo, hi = (int(a.min()), int(a.max())) if a.size else (0, 0)
    for t in _INT_TYPES:
        info = np.iinfo(t)
        if info.min <= lo and hi <= info.max:
            return a.astype(t)
    raise ValueError("an integer column does not fit in int64")


def encode_episodes(episodes: dict[str, list]) -> tuple[dict[str, dict[str, str]], dict[str, np.ndarray]]:
    """(how each column is encoded, the arrays to store): see the module docstring."""
    spec: dict[str, dict[str, str]] = {}
    arrays: dict[str, np.ndarray] = {}
    steps = episodes.get("steps")
    for name, values in episodes.items():
        a = np.asarray(values)
        if a.ndim != 1:
            raise ValueError(f"per-episode column {name!r} is not a list of numbers")
        if a.dtype.kind not in "iu":  # floats (NaN included); an empty column too
            arrays[name] = a.astype(np.float64)
            spec[name] = {"encoding": "float"}
            continue
        a = a.astype(np.int64)
        if name == "env_steps" and steps is not None and len(steps) == len(values):
            if np.array_equal(np.cumsum(np.asarray(steps, dtype=np.int64)), a):
                spec[name] = {"encoding": "cumsum", "of": "steps"}
                continue
        if name in CUMULATIVE and a.size and np.all(np.diff(a, prepend=0) >= 0):
            arrays[name] = _smallest_int(np.diff(a, prepend=0))
            spec[name] = {"encoding": "increments"}
        else:
            arrays[name] = _smallest_int(a)
            spec[name] = {"encoding": "int"}
    return spec, arrays


def decode_episodes(spec: dict[str, dict[str, str]], arrays: dict[str, np.ndarray]) -> dict[str, list]:
    """The per-episode columns :func:`encode_episodes` stored, as Python lists."""
    out: dict[str, list] = {}
    for name, how in spec.items():
        kind = how.get("encoding")
        if kind == "cumsum":
            continue
        a = arrays[name]
        if kind == "float":
            out[name] = a.astype(np.float64).tolist()
        elif kind == "int":
            out[name] = a.astype(np.int64).tolist()
        elif kind == "increments":
            out[name] = np.cumsum(a, dtype=np.int64).tolist()
        else:
            raise ValueError(f"column {name!r} has an unknown encoding {kind!r}")
    for name, how in spec.items():
        if how.get("encoding") == "cumsum":
            out[name] = np.cumsum(np.asarray(out[how["of"]], dtype=np.int64)).tolist()
    return {name: out[name] for name in spec}


def payload_checksum(payload: dict[str, Any], arrays: dict[str, np.ndarray] | None = None) -> str:
    """sha256 hex of the canonical JSON of a payload and then, in name order, each array's name,
    dtype, shape and bytes."""
    h = hashlib.sha256(_canonical(payload).encode())
    for name in sorted(arrays or {}):
        a = np.ascontiguousarray((arrays or {})[name])
        h.update(f"\n{name}:{a.dtype.str}:{a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _reject_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


def _fsync_dir(directory: Path) -> None:
    if os.name != "posix":
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` (text, UTF-8, or bytes) to ``path`` so that readers see the old file or the
    new one, never a mix.

    Temp file in the same directory, fsync, ``os.replace``, fsync of the directory. On failure the
    temp file is removed, an earlier ``path`` is left intact, and :class:`StoreError` is raised.
    """
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    tmp_name: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(
            "wb", dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", delete=False
        ) as f:
            tmp_name = f.name
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
        tmp_name = None
        _fsync_dir(path.parent)
    except OSError as e:
        if tmp_name is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp_name)
        raise StoreError(f"cannot write results to {path}: {e.strerror or e}") from e


def _probe(directory: Path) -> bool:
    """Can a file be created in ``directory``? Tried, not read off the mode bits: root passes every
    ``os.access`` test, and a read-only mount or a full disk fails only on a write."""
    try:
        fd, name = tempfile.mkstemp(dir=directory, prefix=".probe-")
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


def _check_usable(root: Path, writable: bool) -> None:
    """Raise StoreError if ``root`` cannot serve as a results directory. Creates nothing that stays."""
    if root.exists():
        if not root.is_dir():
            raise StoreError(f"results directory {root} exists and is not a directory")
        if writable and not (os.access(root, os.W_OK | os.X_OK) and _probe(root)):
            raise StoreError(f"results directory {root} is not writable")
        return
    if not writable:
        return
    ancestor = root.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise StoreError(f"results directory {root} cannot be created: {ancestor} is not a directory")
    if not (os.access(ancestor, os.W_OK | os.X_OK) and _probe(ancestor)):
        raise StoreError(f"results directory {root} cannot be created: {ancestor} is not writable")


class ResultStore:
    """One run file per run under ``root``; directories are created on the first write.

    ``writable=False`` reads an archived results directory and writes nothing to it: no
    writability check, and an invalid file is reported but left where it is (not quarantined).
    """

    def __init__(self, root: Path | str, *, writable: bool = True) -> None:
        self.root = Path(root).expanduser()
        self.writable = writable
        _check_usable(self.root, writable)
        self.runs_dir = self.root / "runs"
        self.quarantine_dir = self.root / "quarantine"
        self.failures_dir = self.root / "failures"
        self._legacy_reported = False

    def __repr__(self) -> str:
        return f"ResultStore({str(self.root)!r})"

    # -- paths ------------------------------------------------------------------------------
    def path_for(self, key: str) -> Path:
        return self.runs_dir / f"{key}.npz"

    def failure_path(self, key: str) -> Path:
        return self.failures_dir / f"{key}.txt"

    # -- runs -------------------------------------------------------------------------------
    def save(self, result: RunResult, code_version: str) -> Path:
        """Store a run atomically; returns its file."""
        key = run_key(result.config, result.seed, code_version)
        spec, arrays = encode_episodes(result.episodes)
        payload = {
            "config": result.config.to_dict(),
            "seed": result.seed,
            "counters": json_safe(result.counters),
            "final_state": json_safe(result.final_state),
            "episodes": spec,
        }
        record = {
            "schema": SCHEMA_VERSION,
            "key": key,
            "config_hash": config_hash(result.config, result.seed, ""),
            "code_version": code_version,
            "seed": result.seed,
            "provenance": provenance(),
            "checksum": payload_checksum(payload, arrays),
            "payload": payload,
        }
        members = {_COLUMN + name: a for name, a in arrays.items()}
        members[_RECORD] = np.frombuffer(_canonical(record).encode(), dtype=np.uint8)
        buf = io.BytesIO()
        np.savez_compressed(buf, **members)
        path = self.path_for(key)
        write_atomic(path, buf.getvalue())
        return path

    def load(self, config: TrainConfig, seed: int, code_version: str) -> RunResult | None:
        """The stored run, or None if absent or invalid (then warned about and quarantined)."""
        self._report_legacy()
        key = run_key(config, seed, code_version)
        path = self.path_for(key)
        if not path.is_file():
            return None
        expected = {"key": key, "config_hash": config_hash(config, seed, ""), "seed": seed}
        try:
            return self._read(path, code_version=code_version, expected=expected)
        except _Invalid as e:
            self._reject(path, str(e))
            return None

    def iter_results(self) -> Iterator[RunResult]:
        """Every valid stored run, in file-name order, whatever its code version; an invalid file is
        warned about (and quarantined if the store is writable) and skipped."""
        self._report_legacy()
        if not self.runs_dir.is_dir():
            return
        for path in sorted(self.runs_dir.glob("*.npz")):
            try:
                yield self._read(path, code_version=None, expected={"key": path.stem})
            except _Invalid as e:
                self._reject(path, str(e))

    def stored_runs(self) -> int:
        """How many run files the store holds (those in the retired JSON format too)."""
        if not self.runs_dir.is_dir():
            return 0
        return sum(1 for p in self.runs_dir.iterdir() if p.suffix in (".npz", ".json") and not p.name.startswith("."))

    def clear(self) -> None:
        """Remove all stored runs (the retired JSON ones too), quarantined files and failure records."""
        for d in (self.runs_dir, self.quarantine_dir, self.failures_dir):
            try:
                shutil.rmtree(d)
            except FileNotFoundError:
                pass
            except OSError as e:
                raise StoreError(f"cannot clear {d}: {e.strerror or e}") from e

    def _report_legacy(self) -> None:
        """One warning, once per store, if runs in the retired JSON format (schema 1) are present."""
        if self._legacy_reported or not self.runs_dir.is_dir():
            return
        self._legacy_reported = True
        n = sum(1 for _ in self.runs_dir.glob("*.json"))
        if n:
            warnings.warn(
                f"{n} runs under {self.runs_dir} are in the retired JSON format (schema 1) and are not read: "
                "they are recomputed; delete them (reproduce --fresh) to free the space",
                CacheWarning,
                stacklevel=3,
            )

    # -- failures ---------------------------------------------------------------------------
    def save_failure(self, key: str, spec_description: str, traceback_text: str) -> Path:
        """Record the traceback of a run that raised; returns the file."""
        path = self.failure_path(key)
        write_atomic(path, f"{spec_description.rstrip()}\n\n{traceback_text.rstrip()}\n")
        return path

    def clear_failure(self, key: str) -> None:
        try:
            self.failure_path(key).unlink(missing_ok=True)
        except OSError as e:
            raise StoreError(f"cannot remove {self.failure_path(key)}: {e.strerror or e}") from e

    # -- validation -------------------------------------------------------------------------
    def _parse(self, path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The record and the column arrays of a run file (:class:`_Invalid` if unreadable)."""
        try:
            size = path.stat().st_size
        except OSError as e:
            raise _Invalid(f"unreadable ({e.strerror or e})") from e
        if size > MAX_RESULT_BYTES:
            raise _Invalid(f"too large ({size} bytes > limit {MAX_RESULT_BYTES})")
        try:
            with np.load(path, allow_pickle=False) as npz:
                members = {name: npz[name] for name in npz.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
            raise _Invalid(f"not a valid run file, truncated or garbage ({type(e).__name__})") from e
        raw = members.pop(_RECORD, None)
        if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
            raise _Invalid("not a run record (no record member)")
        try:
            record = json.loads(raw.tobytes().decode("utf-8"), parse_constant=_reject_constant)
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            raise _Invalid(f"not a run record (its header is not valid JSON: {type(e).__name__})") from e
        if not isinstance(record, dict):
            raise _Invalid("not a run record (JSON is not an object)")
        if record.get("schema") != SCHEMA_VERSION:
            raise _Invalid(f"wrong schema {record.get('schema')!r} (expected {SCHEMA_VERSION})")
        for name, kind in (
            ("key", str),
            ("config_hash", str),
            ("code_version", str),
            ("seed", int),
            ("checksum", str),
            ("payload", dict),
        ):
            if not isinstance(record.get(name), kind) or isinstance(record.get(name), bool):
                raise _Invalid(f"malformed record (field {name!r} missing or not {kind.__name__})")
        arrays = {name[len(_COLUMN):]: a for name, a in members.items() if name.startswith(_COLUMN)}
        if len(arrays) != len(members):
            raise _Invalid("malformed record (unknown members)")
        return record, arrays

    def _read(
        self,
        path: Path,
        *,
        code_version: str | None,
        expected: dict[str, Any],
    ) -> RunResult:
        """Validate ``path``; ``code_version`` None accepts the record's own version."""
        record, arrays = self._parse(path)
        payload = record["payload"]
        try:
            checksum = payload_checksum(payload, arrays)
        except ValueError as e:
            raise _Invalid(f"corrupt payload ({e})") from e
        if checksum != record["checksum"]:
            raise _Invalid("checksum mismatch (corrupt)")
        if code_version is not None and record["code_version"] != code_version:
            raise _Invalid(f"stale (code version {record['code_version']}, current {code_version})")
        for name, want in expected.items():
            if record[name] != want:
                raise _Invalid(f"foreign ({name} {record[name]!r}, expected {want!r})")
        try:
            episodes = decode_episodes(payload["episodes"], arrays)
            result = result_from_payload({**payload, "episodes": episodes})
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise _Invalid(f"malformed payload ({type(e).__name__}: {e})") from e
        # The header must describe the payload (and the file name the header).
        if (
            result.seed != record["seed"]
            or config_hash(result.config, result.seed, "") != record["config_hash"]
            or run_key(result.config, result.seed, record["code_version"]) != record["key"]
        ):
            raise _Invalid("foreign (payload does not match its header)")
        return result

    def _reject(self, path: Path, reason: str) -> None:
        """Warn once (pointing at the caller of load), then quarantine ``path`` (if writable)."""
        target: str | None = None
        if not self.writable:
            warnings.warn(f"ignoring stored run {path}: {reason}; left in place (read only)", CacheWarning, stacklevel=3)
            return
        try:
            self.quarantine_dir.mkdir(parents=True, exist_ok=True)
            fd, target = tempfile.mkstemp(dir=self.quarantine_dir, prefix=f"{path.stem}.", suffix=path.suffix)
            os.close(fd)
            os.replace(path, target)
            where = f"moved to {target}"
        except OSError as e:
            if target is not None:
                with contextlib.suppress(OSError):
                    os.unlink(target)
            where = f"could not be quarantined ({e.strerror or e})"
        warnings.warn(f"ignoring stored run {path}: {reason}; {where}", CacheWarning, stacklevel=3)
