"""What a run records: ``RunResult``, JSON-serialisable (no pickle).

Times (run totals in ``counters``; the per-episode records hold counts only, register A63):
``wall_time_s``, ``solved_time_s`` and ``budget_time_s`` are the TRAINING clock (the episode loop; compilation and the evaluation excluded). The evaluation
is the maze's solved check (at every episode end, or every ``check_every`` env steps) and a
Gymnasium run's greedy evaluation every ``env.eval_every`` env steps (``gym_trainer``).
``eval_time_s``, ``solved_eval_time_s`` and
``budget_eval_time_s`` are the evaluation's seconds up to the same points, so the
evaluation-included time is the sum. ``compile_time_s`` is the one-off warm-up this run paid (0
unless it was the process's first run); ``setup_time_s`` builds the env (the maze, or the
Gymnasium envs) and the arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from paper_repro.core.config import GymConfig, TrainConfig, config_from_dict
from paper_repro.core.jsonsafe import json_safe

__all__ = ["EPISODE_FIELDS", "SIGNAL_FIELDS", "SUMMARY_KEYS", "RunResult"]

#: Per-episode columns (one entry per episode, in order). ``qsum`` and ``net_diff`` are recorded only by
#: a run with ``record_signals`` (:data:`SIGNAL_FIELDS`); a Gymnasium run has neither, nor a path.
EPISODE_FIELDS: tuple[str, ...] = (
    "steps",  # env steps in the episode
    "return",  # undiscounted return
    "loss",  # mean TD loss of the episode's updates (nan if none)
    "qsum",  # Fig 4/9 signal: sum over free cells of the sum of the four Q-values (A2, A16, A24)
    "net_diff",  # mean |Q_eval - Q_target| over free cells and actions
    "path_length",  # greedy path length from the start (-1: does not reach the goal)
    "updates",  # gradient updates so far
    "env_steps",  # env steps so far
    "random_actions",  # random (exploratory) actions so far: with env_steps, the modelled time's counts
)
#: The per-episode signals only a run with ``TrainConfig.record_signals`` records (Fig 4, Fig 9, A2).
SIGNAL_FIELDS: tuple[str, ...] = ("qsum", "net_diff")

#: Counters a stored run may still carry that no run records any more; :meth:`RunResult.from_dict`
#: drops them. ``repetitions`` was ``repetitions_back`` under its first name.
RETIRED_COUNTERS: frozenset[str] = frozenset({"repetitions"})

#: Keys of ``RunResult.summary()``; ``--json`` prints these.
SUMMARY_KEYS: tuple[str, ...] = (
    "maze",
    "method",
    "seed",
    "episodes",
    "env_steps",
    "updates",
    "forward_passes",
    "greedy_forwards",
    "random_actions",
    "repetitions_back",
    "repetitions_stay",
    "resamples_rejected",
    "dead_ends",
    "skipped_stores",
    "first_step_random_actions",
    "solved",
    "solved_episode",
    "solved_step",
    "solved_updates",
    "solved_time_s",
    "solved_eval_time_s",
    "budget_time_s",
    "budget_eval_time_s",
    "budget_updates",
    "budget_env_steps",
    "final_path_length",
    "shortest_path_length",
    "eval_checks",
    "check_forwards",
    "wall_time_s",
    "eval_time_s",
    "setup_time_s",
    "compile_time_s",
)


@dataclass
class RunResult:
    """One training run: its config and seed, run counters, and per-episode records."""

    config: TrainConfig | GymConfig
    seed: int
    counters: dict[str, Any] = field(default_factory=dict)
    episodes: dict[str, list] = field(default_factory=dict)
    final_state: dict[str, list] = field(default_factory=dict)

    @classmethod
    def empty(cls, config: TrainConfig | GymConfig, seed: int, shortest_path_length: int) -> RunResult:
        counters: dict[str, Any] = {
            "solved": False,
            "solved_episode": None,
            "solved_step": None,
            "solved_updates": None,
            "solved_time_s": None,
            "solved_eval_time_s": None,
            "budget_time_s": None,
            "budget_eval_time_s": None,
            "budget_updates": None,
            "budget_env_steps": None,
            "shortest_path_length": shortest_path_length,
        }
        return cls(config, seed, counters)

    def __getattr__(self, name: str) -> Any:
        # counters read as attributes: result.updates, result.solved, ...
        counters = self.__dict__.get("counters", {})
        if name in counters:
            return counters[name]
        raise AttributeError(name)

    def summary(self) -> dict[str, Any]:
        """The run's :data:`SUMMARY_KEYS`; a Gymnasium run names its ``env`` instead of a maze."""
        c = self.config
        if isinstance(c, GymConfig):
            where = {"env": c.env.id}
        else:
            where = {"maze": f"{c.maze.size}x{c.maze.size}:{c.maze.n_obstacles}"}
        d: dict[str, Any] = {**where, "method": c.method, "seed": self.seed}
        for k in SUMMARY_KEYS[3:]:
            d[k] = self.counters.get(k)
        return d

    def to_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "seed": self.seed,
            "counters": json_safe(self.counters),
            "episodes": json_safe(self.episodes),
            "final_state": json_safe(self.final_state),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunResult:
        episodes = {k: [math.nan if v is None else v for v in vals] for k, vals in d["episodes"].items()}
        state = {
            k: [math.nan if v is None else v for v in vals] for k, vals in d.get("final_state", {}).items()
        }
        counters = {k: v for k, v in d["counters"].items() if k not in RETIRED_COUNTERS}
        return cls(config_from_dict(d["config"]), int(d["seed"]), counters, episodes, state)
