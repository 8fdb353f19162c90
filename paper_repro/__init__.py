"""paper_repro: a reproduction of "Effective Lazy Training Method for Deep Q-Network in Obstacle
Avoidance and Path Planning" (lazy learning + removing unnecessary repetition).

The heavy names (``train``, ``MazeEnv``, ``RunResult``) are imported on first use, so that the
command line's ``--help`` and ``check`` do not pay for torch and the trainer. The maze envs
(``paper_repro/Maze-{10x10,15x15,20x20}-v0``) are registered with Gymnasium when
``paper_repro.env.maze`` is imported, and by ``import paper_repro`` if Gymnasium is already imported.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
from pathlib import Path
from typing import Any

#: The package folders whose modules compiled kernels call into (the learner, the config, the env).
KERNEL_FOLDERS = ("agent", "core", "env")


def _kernel_sources(here: Path) -> list[Path]:
    """The sources a cached kernel can depend on: every module of :data:`KERNEL_FOLDERS` and every
    other module that defines a cached kernel (the bench, the cost calibration). An edit elsewhere
    (the statistics, the report, the plots) keeps the compiled cache."""
    files = {f for d in KERNEL_FOLDERS for f in (here / d).rglob("*.py")}
    files |= {f for f in here.rglob("*.py") if b"cache=True" in f.read_bytes()}
    return sorted(files)


def _numba_cache_dir() -> None:
    """Point numba's on-disk cache at ``paper_repro/__pycache__/numba-<hash of the kernels'
    sources>`` (:func:`_kernel_sources`), unless ``NUMBA_CACHE_DIR`` is set. numba checks only the stamp of the file that
    defines a cached kernel, not of the files of the kernels it calls: after an edit to qnet.py the
    trainer's cached kernel would still run the old qnet code. With one cache per version of the
    sources, an edit anywhere compiles afresh (once). If that directory is not writable, numba
    falls back to its own locations."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in _kernel_sources(here):
        h.update(f.relative_to(here).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    path = str(here / "__pycache__" / f"numba-{h.hexdigest()[:16]}")
    os.environ["NUMBA_CACHE_DIR"] = path  # read when numba is imported; worker processes inherit it
    if "numba" in sys.modules:  # already imported: its config too
        sys.modules["numba"].config.CACHE_DIR = path


_numba_cache_dir()

from paper_repro.core.config import (  # noqa: E402
    GymConfig,
    LazyConfig,
    MazeConfig,
    TrainConfig,
    make_config,
    make_env_config,
)

__version__ = "0.1.0"

_LAZY = {"MazeEnv": "paper_repro.env.maze", "RunResult": "paper_repro.store.result", "train": "paper_repro.agent.trainer"}

__all__ = [
    "GymConfig",
    "LazyConfig",
    "MazeConfig",
    "MazeEnv",
    "RunResult",
    "TrainConfig",
    "make_config",
    "make_env_config",
    "train",
]

if "gymnasium" in sys.modules:
    importlib.import_module("paper_repro.env.maze")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'paper_repro' has no attribute {name!r}")
