"""paper_repro: a reproduction of "Effective Lazy Training Method for Deep Q-Network in Obstacle
Avoidance and Path Planning" (lazy learning + removing unnecessary repetition).

The heavy names (``train``, ``MazeEnv``, ``RunResult``) are imported on first use, so that the
command line's ``--help`` and ``check`` do not pay for torch and the trainer. The maze envs
(``paper_repro/Maze-{10x10,15x15,20x20}-v0``) are registered with Gymnasium when
``paper_repro.maze`` is imported, and by ``import paper_repro`` if Gymnasium is already imported.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

from paper_repro.config import LazyConfig, MazeConfig, TrainConfig, make_config

__version__ = "0.1.0"

_LAZY = {"MazeEnv": "paper_repro.maze", "RunResult": "paper_repro.result", "train": "paper_repro.trainer"}

__all__ = ["LazyConfig", "MazeConfig", "MazeEnv", "RunResult", "TrainConfig", "make_config", "train"]

if "gymnasium" in sys.modules:
    importlib.import_module("paper_repro.maze")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'paper_repro' has no attribute {name!r}")
