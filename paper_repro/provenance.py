"""Provenance of a stored run: code version, git revision, package versions, machine, date."""

from __future__ import annotations

import datetime as dt
import hashlib
import importlib.metadata
import os
import platform
import subprocess
from functools import lru_cache
from pathlib import Path
from typing import Any

from paper_repro.paths import REPO_ROOT

__all__ = [
    "COMPUTE_MODULES",
    "REGISTRY_MODULES",
    "code_version",
    "git_revision",
    "machine_info",
    "package_versions",
    "provenance",
    "registry_hash",
]

#: Source files that determine what a training run computes. Editing anything else (stats,
#: plotting, the runner) keeps stored runs valid.
COMPUTE_MODULES: tuple[str, ...] = (
    "config.py",
    "maze.py",
    "qnet.py",
    "replay.py",
    "schedules.py",
    "exploration.py",
    "trainer.py",
    "result.py",
)

_PACKAGES: tuple[str, ...] = (
    "numpy",
    "scipy",
    "numba",
    "llvmlite",
    "torch",
    "gymnasium",
    "matplotlib",
    "paper_repro",
)


#: The files that declare what is claimed, how it is decided and what each scale runs: their hash is
#: recorded in every summary, so a verdict can be traced to the rules that were declared before it.
REGISTRY_MODULES: tuple[str, ...] = ("claims.py", "scales.py")


def _hash_files(names: tuple[str, ...]) -> str:
    package_dir = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode() + b"\0")
        try:
            h.update((package_dir / name).read_bytes())
        except FileNotFoundError:
            h.update(b"<missing>")
        h.update(b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def registry_hash() -> str:
    """First 16 hex digits of a sha256 over the bytes of :data:`REGISTRY_MODULES`."""
    return _hash_files(REGISTRY_MODULES)


@lru_cache(maxsize=1)
def code_version() -> str:
    """First 16 hex digits of a sha256 over the bytes of :data:`COMPUTE_MODULES`."""
    return _hash_files(COMPUTE_MODULES)


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


@lru_cache(maxsize=1)
def git_revision() -> str | None:
    """``git rev-parse HEAD`` (+ ``-dirty`` with uncommitted tracked changes); None without git."""
    head = _git("rev-parse", "HEAD")
    if not head or not head.strip():
        return None
    status = _git("status", "--porcelain", "--untracked-files=no")
    return head.strip() + ("-dirty" if status and status.strip() else "")


@lru_cache(maxsize=1)
def package_versions() -> dict[str, str | None]:
    """Versions of Python and the packages that matter for a run (None: not installed)."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def _cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() in ("model name", "Model", "cpu model"):
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or None


@lru_cache(maxsize=1)
def machine_info() -> dict[str, Any]:
    """Platform string, CPU model and CPU count."""
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": _cpu_model(),
        "cpu_count": os.cpu_count(),
    }


def provenance() -> dict[str, Any]:
    """Everything above plus the current UTC date (ISO 8601)."""
    return {
        "code_version": code_version(),
        "git_revision": git_revision(),
        "packages": package_versions(),
        "machine": machine_info(),
        "date_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }
