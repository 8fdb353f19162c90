"""Provenance of a stored run: code version, git revision, package versions, machine, date."""

from __future__ import annotations

import ast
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
    "COMPUTE_ROOTS",
    "REGISTRY_MODULES",
    "code_version",
    "compute_modules",
    "git_revision",
    "machine_info",
    "package_versions",
    "provenance",
    "registry_hash",
]

_PACKAGE = "paper_repro"
_PACKAGE_DIR = Path(__file__).resolve().parent

#: The training loops: the maze's (``trainer``) and the Gymnasium one (``gym_trainer``). What a run
#: computes is these modules and every package module they import, directly or not
#: (:func:`compute_modules`); editing anything else (stats, plotting, the runner, the claims)
#: keeps stored runs valid.
COMPUTE_ROOTS: tuple[str, ...] = ("trainer", "gym_trainer")

#: The packages whose versions every provenance record holds (the numerics and the figures).
RECORDED_PACKAGES: tuple[str, ...] = (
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
REGISTRY_MODULES: tuple[str, ...] = ("claims.py", "scales.py", "verdicts.py")


def _hash_files(names: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode() + b"\0")
        try:
            h.update((_PACKAGE_DIR / name).read_bytes())
        except FileNotFoundError:
            h.update(b"<missing>")
        h.update(b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def registry_hash() -> str:
    """First 16 hex digits of a sha256 over the bytes of :data:`REGISTRY_MODULES`."""
    return _hash_files(REGISTRY_MODULES)


def _package_imports(tree: ast.AST, package_dir: Path) -> set[str]:
    """Names of the package's modules that ``tree`` imports, anywhere in it (a function's lazy
    import too): ``import paper_repro.x``, ``from paper_repro import x``, ``from paper_repro.x
    import y`` and their relative spellings (``from . import x``, ``from .x import y``). A name
    that ``from paper_repro import`` takes from the package itself is ``__init__``."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == _PACKAGE:
                    found.add(parts[1] if len(parts) > 1 else "__init__")
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module is not None and node.module.split(".")[0] == _PACKAGE:
                parts = node.module.split(".")[1:]
            elif node.level == 1:
                parts = node.module.split(".") if node.module else []
            else:
                continue
            if parts:
                found.add(parts[0])
            else:
                found.update(
                    a.name if (package_dir / f"{a.name}.py").is_file() else "__init__" for a in node.names
                )
    return {name for name in found if (package_dir / f"{name}.py").is_file()}


def _parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def compute_modules(package_dir: str | os.PathLike[str] | None = None) -> tuple[str, ...]:
    """File names (sorted) of the modules a training run executes: :data:`COMPUTE_ROOTS` and the
    package modules they import, followed recursively through the imports written in their
    sources (read, not executed). ``package_dir``: a copy of the package (default: this one)."""
    root = _PACKAGE_DIR if package_dir is None else Path(package_dir)
    seen: set[str] = set()
    todo = [name for name in COMPUTE_ROOTS if (root / f"{name}.py").is_file()]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(_package_imports(_parse(root / f"{name}.py"), root) - seen)
    return tuple(sorted(f"{name}.py" for name in seen))


def _strip_docstrings(tree: ast.Module) -> ast.Module:
    """Drop every statement that is a bare string literal: the module's, classes' and functions'
    docstrings and the attribute docstrings after an assignment. Such a statement computes
    nothing."""
    for node in ast.walk(tree):
        for name in ("body", "orelse", "finalbody"):
            body = getattr(node, name, None)
            if isinstance(body, list):
                body[:] = [
                    stmt
                    for stmt in body
                    if not (
                        isinstance(stmt, ast.Expr)
                        and isinstance(stmt.value, ast.Constant)
                        and isinstance(stmt.value.value, str)
                    )
                ]
    return tree


def _code_version(root: Path) -> str:
    h = hashlib.sha256()
    for name in compute_modules(root):
        tree = _strip_docstrings(_parse(root / name))
        h.update(name.encode() + b"\0")
        h.update(ast.dump(tree, annotate_fields=True, include_attributes=False).encode() + b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def _installed_code_version() -> str:
    return _code_version(_PACKAGE_DIR)


def code_version(package_dir: str | os.PathLike[str] | None = None) -> str:
    """What a training run computes, as 16 hex digits: a sha256 over the syntax trees of
    :func:`compute_modules`, without their docstrings (comments are not in a syntax tree), with no
    line or column numbers. Editing a comment, a docstring or the layout of the code keeps it;
    changing the code of a module a training loop imports changes it. The trees are
    :func:`ast.dump`'s text, which a new Python version may spell differently (a new field): the
    runs stored under another Python are then recomputed. ``package_dir``: a copy of the package
    (computed afresh; default: this package, computed once per process)."""
    if package_dir is None:
        return _installed_code_version()
    return _code_version(Path(package_dir))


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
    for name in RECORDED_PACKAGES:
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
