"""Provenance of a stored run: code version, git revision, package versions, machine, date."""

from __future__ import annotations

import ast
import datetime as dt
import hashlib
import importlib.metadata
import os
import platform
import re
import subprocess
from functools import lru_cache
from pathlib import Path
from typing import Any

from paper_repro.core.paths import REPO_ROOT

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
_PACKAGE_DIR = Path(__file__).resolve().parents[1]

#: The training loops (dotted, under the package): the maze's (``trainer``) and the Gymnasium one
#: (``gym_trainer``). What a run
#: computes is these modules and every package module they import, directly or not
#: (:func:`compute_modules`); editing anything else (stats, plotting, the runner, the claims)
#: keeps stored runs valid.
COMPUTE_ROOTS: tuple[str, ...] = ("agent.trainer", "agent.gym_trainer")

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
REGISTRY_MODULES: tuple[str, ...] = ("study/claims.py", "study/rules.py", "study/scales.py", "study/verdicts.py")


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


def _module_file(root: Path, parts: list[str]) -> str | None:
    """The file (relative to ``root``, the package folder) of the module ``paper_repro.<parts>``: a
    module file, else a package's ``__init__.py``; None if neither is there."""
    if parts and (root.joinpath(*parts[:-1]) / f"{parts[-1]}.py").is_file():
        return "/".join([*parts[:-1], f"{parts[-1]}.py"])
    if (root.joinpath(*parts) / "__init__.py").is_file():
        return "/".join([*parts, "__init__.py"])
    return None


def _package_imports(tree: ast.AST, package_dir: Path, here: str = "") -> set[str]:
    """Files (relative to ``package_dir``) of the package's modules that ``tree`` imports, anywhere
    in it (a function's lazy import too): ``import paper_repro.<a>.<b>``, ``from paper_repro.<a>
    import <b>``, ``from paper_repro.<a>.<b> import <name>`` and their relative spellings (``from .
    import <b>``, ``from ..<a> import <b>``; ``here``: the importing module's file, for those). ``from P import n`` counts the
    module ``P.n`` if there is one, else ``P`` itself (a package's ``__init__.py``)."""
    package = here.split("/")[:-1]
    found: set[str | None] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == _PACKAGE:
                    found.add(_module_file(package_dir, parts[1:]))
        elif isinstance(node, ast.ImportFrom):
            module = node.module.split(".") if node.module else []
            if node.level == 0 and module and module[0] == _PACKAGE:
                base = module[1:]
            elif node.level > 0 and node.level - 1 <= len(package):
                base = package[: len(package) - (node.level - 1)] + module
            else:
                continue
            for alias in node.names:
                found.add(_module_file(package_dir, [*base, alias.name]) or _module_file(package_dir, base))
    return {name for name in found if name is not None}


def _parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _file_name_order(path: str) -> tuple[str, str]:
    return (path.rsplit("/", 1)[-1], path)


def compute_modules(
    package_dir: str | os.PathLike[str] | None = None, roots: tuple[str, ...] = COMPUTE_ROOTS
) -> tuple[str, ...]:
    """Files (relative to the package folder, in the order of their file names) of the modules a
    training run executes: ``roots`` (default :data:`COMPUTE_ROOTS`, the maze's and the Gymnasium
    task's loops) and the package modules they import, followed recursively through the imports
    written in their sources (read, not executed). ``package_dir``: a copy of the package (default:
    this one)."""
    root = _PACKAGE_DIR if package_dir is None else Path(package_dir)
    seen: set[str] = set()
    todo = [f for f in (_module_file(root, name.split(".")) for name in roots) if f is not None]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(_package_imports(_parse(root / name), root, name) - seen)
    return tuple(sorted(seen, key=_file_name_order))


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


class _FlatNames(ast.NodeTransformer):
    """The package's module names without their subpackage (``paper_repro.<sub>.<module>`` ->
    ``paper_repro.<module>``, ``from paper_repro.<sub> import <module>`` -> ``from paper_repro import
    <module>``, also in a string such as a Gymnasium entry point): where a module sits in the package
    is not what a run computes."""

    def __init__(self, subpackages: set[str]) -> None:
        self.subpackages = subpackages

    def flat(self, name: str) -> str:
        parts = name.split(".")
        if parts[0] == _PACKAGE and len(parts) > 1 and parts[1] in self.subpackages:
            del parts[1]
        return ".".join(parts)

    def visit_Import(self, node: ast.Import) -> ast.Import:
        for alias in node.names:
            alias.name = self.flat(alias.name)
        return node

    def visit_ImportFrom(self, node: ast.ImportFrom) -> ast.ImportFrom:
        if node.level == 0 and node.module:
            node.module = self.flat(node.module)
        return node

    def visit_Constant(self, node: ast.Constant) -> ast.Constant:
        if isinstance(node.value, str) and re.fullmatch(r"paper_repro(\.\w+)+(:[\w.]+)?", node.value):
            module, colon, attr = node.value.partition(":")
            node.value = self.flat(module) + colon + attr
        return node


def _is_package_import(stmt: ast.stmt) -> bool:
    if isinstance(stmt, ast.Import):
        return all(a.name.split(".")[0] == _PACKAGE for a in stmt.names)
    return isinstance(stmt, ast.ImportFrom) and stmt.level == 0 and (stmt.module or "").split(".")[0] == _PACKAGE


def _import_order(stmt: ast.stmt) -> tuple[bool, str]:
    name = stmt.module if isinstance(stmt, ast.ImportFrom) else stmt.names[0].name  # type: ignore[attr-defined]
    return (isinstance(stmt, ast.ImportFrom), (name or "").lower())


def _sort_package_imports(tree: ast.Module) -> ast.Module:
    """Each run of consecutive imports of the package's own modules in the order isort gives their
    names without subpackage: moving a module reorders the import lines, not what is imported."""
    for node in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            body = getattr(node, field, None)
            if not isinstance(body, list):
                continue
            i = 0
            while i < len(body):
                j = i
                while j < len(body) and _is_package_import(body[j]):
                    j += 1
                body[i:j] = sorted(body[i:j], key=_import_order)
                i = j + 1
    return tree


def _code_version(root: Path, roots: tuple[str, ...] = COMPUTE_ROOTS) -> str:
    subpackages = {p.parent.name for p in root.glob("*/__init__.py")}
    h = hashlib.sha256()
    for name in compute_modules(root, roots):
        tree = _sort_package_imports(_FlatNames(subpackages).visit(_strip_docstrings(_parse(root / name))))
        h.update(name.rsplit("/", 1)[-1].encode() + b"\0")
        h.update(ast.dump(tree, annotate_fields=True, include_attributes=False).encode() + b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=4)
def _installed_code_version(roots: tuple[str, ...] = COMPUTE_ROOTS) -> str:
    return _code_version(_PACKAGE_DIR, roots)


def code_version(package_dir: str | os.PathLike[str] | None = None, roots: tuple[str, ...] = COMPUTE_ROOTS) -> str:
    """What a training run computes, as 16 hex digits: a sha256 over the syntax trees of
    :func:`compute_modules`, without their docstrings (comments are not in a syntax tree), with no
    line or column numbers. Editing a comment, a docstring or the layout of the code keeps it;
    changing the code of a module a training loop imports changes it; moving a module to another
    subpackage keeps it (a module counts by its file name, and the package's module names are read
    without their subpackage), renaming one changes it. The trees are
    :func:`ast.dump`'s text, which a new Python version may spell differently (a new field): the
    runs stored under another Python are then recomputed. ``package_dir``: a copy of the package
    (computed afresh; default: this package, computed once per process). ``roots``: the modules a
    run starts from (default :data:`COMPUTE_ROOTS`; the SB3 study's runs start from their own,
    ``study.sb3_runs.SB3_ROOTS``)."""
    if package_dir is None:
        return _installed_code_version(roots)
    return _code_version(Path(package_dir), roots)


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
