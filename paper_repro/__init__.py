"""paper_repro: a reproduction of "Effective Lazy Training Method for Deep Q-Network in Obstacle
Avoidance and Path Planning" (lazy learning + removing unnecessary repetition)."""

from paper_repro.config import LazyConfig, MazeConfig, TrainConfig, make_config
from paper_repro.maze import MazeEnv, _register
from paper_repro.result import RunResult
from paper_repro.trainer import train

__version__ = "0.1.0"

_register()

__all__ = ["LazyConfig", "MazeConfig", "MazeEnv", "RunResult", "TrainConfig", "make_config", "train"]
