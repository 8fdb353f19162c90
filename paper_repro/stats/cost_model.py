"""A machine-independent training cost: modelled time = Σ count × unit cost.

Every run records its counts (updates, greedy actions, random actions, env steps, episode-end
checks). The unit costs, in µs per unit on one machine, are measured one by one in isolation by
:mod:`paper_repro.cost_calibration` (``python -m paper_repro calibrate-costs``) and committed with their provenance in
``expectations/unit_costs.json``. With the committed costs the modelled time of a run is a
deterministic function of its counts, so verdicts read from it do not move with the machine's load,
and CI checks them strictly; the measured wall time stays an informative reading beside it.

The *training* reading leaves out the episode-end solved check and the Fig 4/9 diagnostics (neither
the paper's loop nor Morvan's has them); ``with_eval=True`` adds them (one check per episode).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from paper_repro.core.paths import EXPECTATIONS
from paper_repro.store.result import RunResult

__all__ = [
    "UNIT_COSTS",
    "UnitCosts",
    "counts_at",
    "gym_modelled_seconds",
    "load_unit_costs",
    "modelled_seconds",
    "unit_costs_from",
]

UNIT_COSTS: Path = EXPECTATIONS / "unit_costs.json"


@dataclass(frozen=True)
class UnitCosts:
    """µs per unit: a gradient update, a greedy action, a random action (uniform, and redrawn by the
    no-repetition rule), an env step, an episode boundary, and the episode-end check of each maze
    size."""

    update: float
    greedy_action: float
    random_action: float
    random_action_norep: float
    env_step: float
    episode: float
    episode_end_check: dict[int, float]
    source: str = ""
    sb3: dict[str, float] | None = None
    """Stable-Baselines3's µs per env step and per update, if the calibration measured them."""

    def check(self, size: int) -> float:
        """The episode-end check's cost on a ``size``×``size`` maze (nearest measured size, scaled
        by the number of cells: the check is one forward pass over every cell)."""
        if size in self.episode_end_check:
            return self.episode_end_check[size]
        near = min(self.episode_end_check, key=lambda s: abs(s - size))
        return self.episode_end_check[near] * (size * size) / (near * near)


def _parse(d: dict[str, Any], source: str) -> UnitCosts:
    c = d["costs"]
    checks = {
        int(k.rsplit("_", 1)[-1].split("x")[0]): float(v) for k, v in c.items() if "episode_end_check_" in k
    }
    return UnitCosts(
        update=float(c["us_per_update"]),
        greedy_action=float(c["us_per_greedy_action"]),
        random_action=float(c["us_per_random_action"]),
        random_action_norep=float(c["us_per_random_action_norep"]),
        env_step=float(c["us_per_env_step"]),
        episode=float(c.get("us_per_episode", 0.0)),
        episode_end_check=checks,
        source=source,
        sb3=d.get("sb3"),
    )


def unit_costs_from(costs: dict[str, float], source: str = "") -> UnitCosts:
    """:class:`UnitCosts` from a ``{"us_per_update": ..., ...}`` mapping (the bench's ``costs``)."""
    return _parse({"costs": costs}, source)


@lru_cache(maxsize=4)
def load_unit_costs(path: Path = UNIT_COSTS) -> UnitCosts:
    """The committed unit costs (``ValueError``, one line, if the file is missing or malformed)."""
    try:
        return _parse(json.loads(Path(path).read_text()), str(path))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(
            f"cannot read the unit costs {path}: {e}; run: python -m paper_repro calibrate-costs"
        ) from None


def counts_at(r: RunResult, point: str) -> dict[str, int]:
    """A run's counts at ``point``: ``solved`` (the solved episode, else the end of the run), ``budget``
    (the fixed-budget episode, ``min_episodes``; the end if the run stopped sooner) or ``end``."""
    ep = r.episodes
    last = len(ep["env_steps"]) - 1
    k = last
    if point == "solved" and r.counters["solved"]:
        k = int(r.counters["solved_episode"]) - 1
    elif point == "budget" and r.config.min_episodes:
        k = min(r.config.min_episodes - 1, last)
    elif point not in ("solved", "budget", "end"):
        raise ValueError(f"unknown point {point!r}")
    steps, random = int(ep["env_steps"][k]), int(ep["random_actions"][k])
    return {"updates": int(ep["updates"][k]), "env_steps": steps, "random_actions": random,
            "greedy_actions": steps - random, "checks": k + 1}  # fmt: skip


def modelled_seconds(
    r: RunResult, costs: UnitCosts, point: str = "solved", *, with_eval: bool = False
) -> float:
    """Σ count × unit cost of ``r`` up to ``point`` (see :func:`counts_at`), in seconds."""
    n = counts_at(r, point)
    random_cost = costs.random_action_norep if r.config.uses_norep else costs.random_action
    us = (
        n["updates"] * costs.update
        + n["greedy_actions"] * costs.greedy_action
        + n["random_actions"] * random_cost
        + n["env_steps"] * costs.env_step
        + n["checks"] * costs.episode  # one episode boundary per episode
    )
    if with_eval:
        us += n["checks"] * costs.check(r.config.maze.size)
    return us / 1e6


# -- the classic-control study's (a Gymnasium env, the package's own trainer) ---------------------


def gym_modelled_seconds(r: RunResult, costs: dict[str, float], point: str = "end") -> float:
    """Cost-weighted counts of a Gymnasium run ``r``, in seconds, by ``cost_calibration.gym_unit_costs``: updates, env steps and greedy forward passes up
    to the end of the run (``point="end"``); the greedy count at the solved point is not recorded,
    so ``solved`` scales it by the share of env steps."""
    if point == "end":
        n_upd, n_env, n_fwd = r.counters["updates"], r.counters["env_steps"], r.counters["greedy_forwards"]
    else:
        n_upd, n_env = r.counters["solved_updates"], r.counters["solved_step"]
        n_fwd = r.counters["greedy_forwards"] * n_env / max(1, r.counters["env_steps"])
    return n_upd * costs["update"] + n_env * costs["env_step"] + n_fwd * costs["forward"]
