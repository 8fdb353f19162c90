"""Per-run measures the experiments share: time to solve, counts until solved, success, path
optimality, the lazy threshold's calibration (§4.2), and columns of them in seed order."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from paper_repro.stats import paired as stats
from paper_repro.store.result import RunResult

__all__ = [
    "SIGNAL_COLUMN",
    "budget_time",
    "calibrate_threshold",
    "column",
    "counts_summary",
    "optimality",
    "success",
    "time_to_solve",
    "until_solved",
]

#: The lazy schedule's loss signal (``LazyConfig.signal``) -> the per-episode record that holds it
#: in a traditional run, for calibrating T.
SIGNAL_COLUMN: dict[str, str] = {"td_loss": "loss", "net_diff": "net_diff"}

#: ``until_solved`` count -> (its value at the solved point, its value at the end of the run)
_SOLVED_KEYS = {
    "updates": ("solved_updates", "updates"),
    "env_steps": ("solved_step", "env_steps"),
    "time_s": ("solved_time_s", "wall_time_s"),
}


def until_solved(r: RunResult, count: str) -> float:
    """``count`` (``updates``, ``env_steps`` or ``time_s``) at the solved point; an unsolved run
    counts with its whole, budget-capped value. A run solved with a count of 0 counts 0."""
    solved_key, total_key = _SOLVED_KEYS[count]
    v = r.counters[solved_key] if r.counters["solved"] else None
    return float(r.counters[total_key] if v is None else v)


def time_to_solve(r: RunResult) -> float:
    """Wall seconds until solved; an unsolved run counts with its whole (budget-capped) time."""
    return until_solved(r, "time_s")


def budget_time(r: RunResult) -> float:
    """Wall seconds of the fixed episode budget (``min_episodes``), NaN if the run stopped sooner."""
    v = r.counters.get("budget_time_s")
    return float("nan") if v is None else float(v)


def success(r: RunResult) -> float:
    return 1.0 if r.counters["solved"] else 0.0


def optimality(r: RunResult) -> float:
    """shortest / final greedy path length (1 = optimal, 0 = never reaches the goal)."""
    final = r.counters["final_path_length"]
    return 0.0 if final is None or final <= 0 else r.counters["shortest_path_length"] / final


def column(runs: Sequence[RunResult | None], fn: Callable[[RunResult], float]) -> list[float]:
    """``fn`` of every run in seed order, NaN where a run is missing (the pairing unit)."""
    return [float("nan") if r is None else float(fn(r)) for r in runs]


def counts_summary(runs: Sequence[RunResult | None]) -> dict[str, Any]:
    """The counts that explain a time: success rate, medians of updates, env steps and time."""
    ok = [r for r in runs if r is not None]
    if not ok:
        return {"success_rate": None, "median_updates": None, "median_env_steps": None, "median_time_s": None}
    return {
        "success_rate": float(np.mean([success(r) for r in ok])),
        "median_updates": float(np.median([until_solved(r, "updates") for r in ok])),
        "median_env_steps": float(np.median([until_solved(r, "env_steps") for r in ok])),
        "median_time_s": float(np.median([time_to_solve(r) for r in ok])),
    }


def calibrate_threshold(runs: Sequence[RunResult], signal: str = "td_loss") -> dict[str, Any]:
    """§4.2: T is the level where the traditional runs' loss ``signal`` settles.

    Declared rule: per run, the median of the per-episode signal over the second half of its
    episodes up to the solved point (all episodes if unsolved); T = the median over runs.
    """
    name = SIGNAL_COLUMN[signal]
    levels = []
    for r in runs:
        x = np.asarray(r.episodes[name], dtype=float)
        end = r.counters["solved_episode"] or len(x)
        x = x[:end]
        x = x[len(x) // 2 :]
        x = x[~np.isnan(x)]
        if x.size:
            levels.append(float(np.median(x)))
    if not levels:
        raise ValueError("no run has a loss signal to calibrate T from")
    lo, hi = stats.bootstrap_ci(np.array(levels), np.median, n_resamples=1999, seed=0, method="percentile")
    return {"T": float(np.median(levels)), "ci_low": lo, "ci_high": hi, "levels": levels, "signal": name}
