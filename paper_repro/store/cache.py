"""The result cache: one validated JSON file per run, written atomically.

Layout under the results directory::

    runs/<key>.json        one stored run (key = config_hash(config, seed, code_version))
    quarantine/            invalid files moved out of the way (never deleted)
    failures/<key>.txt     traceback of a run that raised

A file that cannot be trusted (truncated, corrupt, foreign, stale, wrong schema, too large) is
reported with one :class:`CacheWarning`, moved into ``quarantine/`` and treated as absent, so the
caller recomputes the run. No pickle: everything is JSON.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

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
    "payload_checksum",
    "run_key",
    "write_atomic",
]

SCHEMA_VERSION = 1
#: Larger files are not read (a run of the full budget is a few MB).
MAX_RESULT_BYTES = 64 * 1024 * 1024


class StoreError(OSError):
    """The results directory cannot be used or written. The message is one line."""


class CacheWarning(UserWarning):
    """A stored run was invalid and has been quarantined; it will be recomputed."""


class _Invalid(Exception):
    """Internal: why a stored file was rejected."""


def run_key(config: TrainConfig, seed: int, code_version: str) -> str:
    """The file name (without ``.json``) of a run: ``config_hash(config, seed, code_version)``."""
    return config_hash(config, seed, code_version)


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def payload_checksum(payload: dict[str, Any]) -> str:
    """sha256 hex of the canonical JSON of a payload."""
    return _checksum(_canonical(payload))


def _checksum(canonical_payload: str) -> str:
    return hashlib.sha256(canonical_payload.encode()).hexdigest()


_PAYLOAD_SLOT = "@payload@"  # where the record's canonical text takes the payload's


def _canonical_record(record: dict[str, Any], payload_text: str) -> str:
    """``_canonical({**record, "payload": payload})`` given the payload's canonical text, without
    serialising the payload a second time (a run's payload is most of its ~1 MB)."""
    head = _canonical({**record, "payload": _PAYLOAD_SLOT})
    slot = json.dumps(_PAYLOAD_SLOT)
    if head.count(slot) != 1:
        raise RuntimeError(f"a run record's fields contain {slot}")
    return head.replace(slot, payload_text)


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


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the new one, never a mix.

    Temp file in the same directory, fsync, ``os.replace``, fsync of the directory. On failure the
    temp file is removed, an earlier ``path`` is left intact, and :class:`StoreError` is raised.
    """
    path = Path(path)
    tmp_name: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(
            "w", encoding="utf-8", dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", delete=False
        ) as f:
            tmp_name = f.name
            f.write(text)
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


def _check_usable(root: Path, writable: bool) -> None:
    """Raise StoreError if ``root`` cannot serve as a results directory. Creates nothing."""
    if root.exists():
        if not root.is_dir():
            raise StoreError(f"results directory {root} exists and is not a directory")
        if writable and not os.access(root, os.W_OK | os.X_OK):
            raise StoreError(f"results directory {root} is not writable")
        return
    if not writable:
        return
    ancestor = root.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise StoreError(f"results directory {root} cannot be created: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise StoreError(f"results directory {root} cannot be created: {ancestor} is not writable")


class ResultStore:
    """One JSON file per run under ``root``; directories are created on the first write.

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

    def __repr__(self) -> str:
        return f"ResultStore({str(self.root)!r})"

    # -- paths ------------------------------------------------------------------------------
    def path_for(self, key: str) -> Path:
        return self.runs_dir / f"{key}.json"

    def failure_path(self, key: str) -> Path:
        return self.failures_dir / f"{key}.txt"

    # -- runs -------------------------------------------------------------------------------
    def save(self, result: RunResult, code_version: str) -> Path:
        """Store a run atomically; returns its file."""
        key = run_key(result.config, result.seed, code_version)
        payload_text = _canonical(json_safe(result.to_dict()))
        record = {
            "schema": SCHEMA_VERSION,
            "key": key,
            "config_hash": config_hash(result.config, result.seed, ""),
            "code_version": code_version,
            "seed": result.seed,
            "provenance": provenance(),
            "checksum": _checksum(payload_text),
        }
        path = self.path_for(key)
        write_atomic(path, _canonical_record(record, payload_text) + "\n")
        return path

    def load(self, config: TrainConfig, seed: int, code_version: str) -> RunResult | None:
        """The stored run, or None if absent or invalid (then warned about and quarantined)."""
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

    def stored_runs(self) -> int:
        """How many run files the store holds."""
        return sum(1 for _ in self.runs_dir.glob("*.json")) if self.runs_dir.is_dir() else 0

    def clear(self) -> None:
        """Remove all stored runs, quarantined files and failure records."""
        for d in (self.runs_dir, self.quarantine_dir, self.failures_dir):
            try:
                shutil.rmtree(d)
            except FileNotFoundError:
                pass
            except OSError as e:
                raise StoreError(f"cannot clear {d}: {e.strerror or e}") from e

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
    def _parse(self, path: Path) -> dict[str, Any]:
        try:
            size = path.stat().st_size
        except OSError as e:
            raise _Invalid(f"unreadable ({e.strerror or e})") from e
        if size > MAX_RESULT_BYTES:
            raise _Invalid(f"too large ({size} bytes > limit {MAX_RESULT_BYTES})")
        try:
            data = path.read_bytes()
        except OSError as e:
            raise _Invalid(f"unreadable ({e.strerror or e})") from e
        try:
            record = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            raise _Invalid(f"not valid JSON, truncated or garbage ({type(e).__name__})") from e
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
        return record

    def _read(
        self,
        path: Path,
        *,
        code_version: str | None,
        expected: dict[str, Any],
    ) -> RunResult | None:
        """Validate ``path``; ``code_version`` None accepts the record's own version."""
        record = self._parse(path)
        payload = record["payload"]
        try:
            checksum = payload_checksum(payload)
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
            result = RunResult.from_dict(payload)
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
            fd, target = tempfile.mkstemp(dir=self.quarantine_dir, prefix=f"{path.stem}.", suffix=".json")
            os.close(fd)
            os.replace(path, target)
            where = f"moved to {target}"
        except OSError as e:
            if target is not None:
                with contextlib.suppress(OSError):
                    os.unlink(target)
            where = f"could not be quarantined ({e.strerror or e})"
        warnings.warn(f"ignoring stored run {path}: {reason}; {where}", CacheWarning, stacklevel=3)
