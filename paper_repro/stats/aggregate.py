"""Aggregate metrics over seeds and mazes from ``rliable`` (Agarwal et al. 2021), the field's standard.

Data contract (rliable's)
-------------------------
Scores are ``{method: array(runs × tasks)}``: row ``n`` is one run (seed), column ``m`` one task
(maze); ``scores[n, m]`` is that run's score on that task. A 1-D array is one task. A run (row) with
a NaN on any task is dropped from that matrix before anything is computed (its ``runs`` count
says how many are kept). Point estimates and stratified-bootstrap CIs (runs resampled with
replacement within each task) come from ``rliable.library.get_interval_estimates`` with
``rliable.metrics.aggregate_iqm`` and ``rliable.metrics.probability_of_improvement``; nothing of
them is reimplemented here.

Times (lower is better)
-----------------------
rliable's metrics read higher as better. For a time to solve (env steps, updates or seconds;
capped runs at their budget):

- P(treatment faster than traditional) is the probability of improvement of the *negated* times,
  ``probability_of_improvement(treatment, traditional, lower_is_better=True)``, which equals that
  of traditional's times over treatment's: the chance that a random treatment run on a random maze
  solves sooner than a random traditional run there (ties count one half, so two capped runs tie).
  rliable resamples the two arms independently: the pairing by seed is not used.
- The IQM of the normalised time is ``iqm(times, normalise_by="traditional")``: each time divided
  by the traditional method's mean time on that maze (traditional's own IQM is then near 1; 0.6 =
  40 % less time). A capped run enters at its budget, a lower bound of its time.

Determinism
-----------
rliable 1.2.0's stratified bootstraps draw their resample indices from numpy's legacy global
generator (``np.random.choice`` in ``StratifiedBootstrap.update_indices``) and ignore the
``random_state`` they are given (checked: the same ``RandomState(1)`` twice gave different CIs). So
each call here seeds that global generator with ``seed`` for the duration of the rliable call and
restores its previous state afterwards (:func:`_seeded_legacy_rng`); ``random_state`` is passed the
same seed too. The result is a function of the data and the seed; the caller's global state is
left as it was. This is not thread-safe against other threads drawing from ``np.random.*`` at the
same moment (nothing in this package does).

rliable is an optional extra (``pip install 'paper_repro[stats]'``): it is imported inside the
functions, so the rest of the package works without it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from paper_repro.core.jsonsafe import JsonRecord
from paper_repro.stats.resampling import SeedLike

__all__ = ["IntervalEstimate", "iqm", "iqm_band", "normalise", "probability_of_improvement"]

_EXTRA = "pip install 'paper_repro[stats]' (rliable==1.2.0, arch==7.2.0, pandas<3)"


def _rliable() -> tuple[Any, Any]:
    """``(rliable.library, rliable.metrics)``, or an ImportError naming the extra."""
    try:
        from rliable import library, metrics
    except ImportError as e:
        raise ImportError(f"aggregate metrics need rliable: {_EXTRA}; import failed: {e}") from e
    return library, metrics


def _as_matrix(scores: ArrayLike, name: str) -> np.ndarray:
    """runs × tasks float matrix (1-D = one task), rows with a NaN dropped."""
    a = np.asarray(scores, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must be runs × tasks (2-D) or one task (1-D), got shape {a.shape}")
    return a[~np.any(np.isnan(a), axis=1)]


def _int_seed(seed: SeedLike) -> int:
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(2**32))
    return int(seed)


@contextmanager
def _seeded_legacy_rng(seed: int) -> Iterator[np.random.RandomState]:
    """Seed numpy's legacy global generator (rliable draws from it) and restore it on exit."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield np.random.RandomState(seed)
    finally:
        np.random.set_state(saved)


@dataclass(frozen=True)
class IntervalEstimate(JsonRecord):
    """One rliable point estimate with its stratified-bootstrap CI.

    ``runs`` is the number of runs kept per input matrix (one for IQM, two for PoI: x then y),
    ``tasks`` the number of tasks, ``reps`` the bootstrap replications, ``method`` the CI method,
    ``seed`` the integer seed used.
    """

    metric: str
    point: float
    ci_low: float
    ci_high: float
    confidence: float
    runs: tuple[int, ...]
    tasks: int
    reps: int
    method: str
    seed: int


def _estimate(
    metric: str,
    matrices: list[np.ndarray],
    func: Callable[..., np.ndarray],
    *,
    reps: int,
    confidence: float,
    seed: SeedLike,
    method: str,
) -> IntervalEstimate:
    library, _ = _rliable()
    s = _int_seed(seed)
    runs = tuple(int(m.shape[0]) for m in matrices)
    tasks = int(matrices[0].shape[1])
    if min(runs) == 0:
        return IntervalEstimate(
            metric, math.nan, math.nan, math.nan, confidence, runs, tasks, reps, method, s
        )
    data = matrices[0] if len(matrices) == 1 else list(matrices)
    with _seeded_legacy_rng(s) as rs, warnings.catch_warnings():
        # arch deprecates random_state (rliable passes it on); it is unused by rliable's resampling.
        warnings.simplefilter("ignore", category=FutureWarning)
        point, ci = library.get_interval_estimates(
            {metric: data},
            func,
            method=method,
            reps=reps,
            confidence_interval_size=confidence,
            random_state=rs,
        )
    lo, hi = np.asarray(ci[metric], dtype=float).reshape(2)
    return IntervalEstimate(
        metric,
        float(np.asarray(point[metric]).item()),
        float(lo),
        float(hi),
        confidence,
        runs,
        tasks,
        reps,
        method,
        s,
    )


def normalise(score_dict: Mapping[str, ArrayLike], reference: str) -> dict[str, np.ndarray]:
    """``{method: array(runs × tasks)}`` with every score divided by the ``reference`` method's mean
    score on that task (over its runs; rows with a NaN dropped first, as everywhere here)."""
    if reference not in score_dict:
        raise ValueError(f"reference {reference!r} is not one of {sorted(score_dict)}")
    mats = {k: _as_matrix(v, k) for k, v in score_dict.items()}
    ref = np.mean(mats[reference], axis=0)
    for k, m in mats.items():
        if m.shape[1] != ref.size:
            raise ValueError(f"{k} has {m.shape[1]} tasks, {reference} {ref.size}")
    if np.any(ref == 0):
        raise ValueError(f"{reference} has mean 0 on some task; cannot normalise")
    return {k: m / ref for k, m in mats.items()}


def iqm(
    score_dict: Mapping[str, ArrayLike],
    *,
    normalise_by: str | None = None,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: SeedLike = 0,
    method: str = "percentile",
) -> dict[str, IntervalEstimate]:
    """Interquartile mean (25 % trimmed mean over all runs × tasks) per method, with its
    stratified-bootstrap CI (``rliable.metrics.aggregate_iqm`` via ``get_interval_estimates``).

    Parameters
    ----------
    score_dict : mapping
        ``{method: array(runs × tasks)}`` (1-D = one task); rows with a NaN are dropped.
    normalise_by : str, optional
        A key of ``score_dict``: scores are first divided by its per-task mean (:func:`normalise`);
        for times, the traditional method gives "the IQM of the normalised time".
    reps, confidence, method
        Bootstrap replications, CI level, and rliable's CI method ("percentile", its default,
        "basic", "bc" or "bca").
    seed : int or numpy.random.Generator
        Each method's bootstrap is seeded with it afresh (see the module's Determinism note), so a
        method's CI does not depend on which other methods are in the dict.
    """
    _, metrics = _rliable()
    mats = (
        normalise(score_dict, normalise_by)
        if normalise_by
        else {k: _as_matrix(v, k) for k, v in score_dict.items()}
    )
    s = _int_seed(seed)
    return {
        k: _estimate(
            "iqm",
            [m],
            lambda x: np.array([metrics.aggregate_iqm(x)]),
            reps=reps,
            confidence=confidence,
            seed=s,
            method=method,
        )
        for k, m in mats.items()
    }


def probability_of_improvement(
    scores_x: ArrayLike,
    scores_y: ArrayLike,
    *,
    lower_is_better: bool = False,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: SeedLike = 0,
    method: str = "percentile",
) -> IntervalEstimate:
    """P(X > Y): the probability that a random run of X beats a random run of Y on a task, averaged
    over tasks (``rliable.metrics.probability_of_improvement``: per task the Mann–Whitney U over
    ``runs_x * runs_y``, ties counting one half), with a stratified-bootstrap CI in which X's and Y's
    runs are resampled independently (rliable's ``StratifiedIndependentBootstrap``).

    Parameters
    ----------
    scores_x, scores_y : array_like
        ``array(runs × tasks)`` each (1-D = one task), the same tasks in the same column order; the
        run counts may differ. Rows with a NaN are dropped.
    lower_is_better : bool
        For times: both are negated first, so the result is P(X faster than Y), e.g.
        ``probability_of_improvement(treatment_times, traditional_times, lower_is_better=True)``.
    reps, confidence, method, seed
        As in :func:`iqm`.
    """
    _, metrics = _rliable()
    x, y = _as_matrix(scores_x, "scores_x"), _as_matrix(scores_y, "scores_y")
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"scores_x has {x.shape[1]} tasks, scores_y {y.shape[1]}")
    if lower_is_better:
        x, y = -x, -y
    return _estimate(
        "probability_of_improvement",
        [x, y],
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        reps=reps,
        confidence=confidence,
        seed=seed,
        method=method,
    )


def iqm_band(values: np.ndarray, reps: int, seed: int = 0) -> np.ndarray:
    """IQM and its 95 % stratified-bootstrap CI (rliable) at every grid point: (3, grid)."""
    out = np.empty((3, values.shape[1]))
    for j in range(values.shape[1]):
        e = iqm({"x": values[:, j]}, reps=reps, seed=seed)["x"]
        out[:, j] = (e.point, e.ci_low, e.ci_high)
    return out
