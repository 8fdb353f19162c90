"""Labels decided from intervals, their family-wise correction, and the over-maze statistics they
are read from.

Data contract
-------------
A *confidence interval* is a pair ``(lo, hi)`` of floats with ``lo <= hi``; a NaN in either end
means "no interval" and every label read from it is ``"undetermined"``. Effects are fractions as in
:mod:`paper_repro.stats.paired` (``-0.47`` is a 47 % cut).

Over-maze data are mappings ``{maze: ...}`` (any hashable key). Mazes may hold different numbers
of seeds (e.g. 107, 30 and 30): every seed of every maze is used. Within a maze the arms are paired
by seed (index ``i`` of the baseline and of the treatment is the same seed) wherever a function says
"paired"; a pair with a NaN in either arm is dropped from that maze only. Times to solve with
right-censoring are ``(values, censored)`` as in :mod:`paper_repro.stats.survival` (``censored`` = the run
hit its budget unsolved, ``values`` its count there).

Bootstrap
---------
Every interval here is drawn by the package's one resampling engine, :mod:`paper_repro.stats.resampling`
(:func:`~paper_repro.stats.resampling.resample_rows`: every stratum, a maze or a maze × arm for
independent arms, resampled with replacement on its own, a seed's rows staying together; scipy's
BCa interval, the percentile interval where BCa is undefined), and is one
:class:`~paper_repro.stats.resampling.Estimate`. Randomness only from an explicit seed or
:class:`numpy.random.Generator`.

Which correction for labels
---------------------------
:func:`holm` adjusts p-values (Holm 1979): a **direction** label is Holm's step-down test of "no
effect" over the family (family-wise error ``alpha`` over the claims' directions, more power than
Bonferroni), and a **size** label from CIs at :func:`bonferroni_level` (``1 -
alpha / m``, the lowest Holm level): a size label compares the CI with the paper's band, not with
0, so Holm's ordering by the zero-null p-values does not apply to it, whereas Bonferroni CIs cover
all m effects simultaneously, so every size label holds jointly with probability ``>= 1 - alpha``.
The agreement with Holm is exact when the p-value is dual to the interval (the CI excludes 0 at
level ``1 - a`` iff ``p < a``); with a p-value from another test (e.g. Wilcoxon next to a bootstrap
CI) it is approximate, and the CI decides.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from typing import Any

from paper_repro.stats.resampling import Estimate

__all__ = [
    "DIRECTIONS",
    "MATCHES",
    "SIZES",
    "Estimate",
    "bonferroni_level",
    "direction",
    "flip",
    "holm",
    "match",
    "replication",
    "size",
    "transfers",
]

UNDETERMINED = "undetermined"
DIRECTIONS = ("decrease", "increase", UNDETERMINED)
SIZES = ("as paper", "larger", "smaller", UNDETERMINED)
MATCHES = ("matched", "not matched", UNDETERMINED)


# --------------------------------------------------------------------------- labels


def _ci(ci: tuple[float, float]) -> tuple[float, float] | None:
    """``(lo, hi)`` as floats, or None if either end is NaN; ``lo > hi`` raises."""
    lo, hi = (float(v) for v in ci)
    if math.isnan(lo) or math.isnan(hi):
        return None
    if lo > hi:
        raise ValueError(f"CI low {lo} > high {hi}")
    return lo, hi


def direction(ci: tuple[float, float]) -> str:
    """``"decrease"`` if the CI lies below 0 (``hi < 0``), ``"increase"`` if above (``lo > 0``),
    else (0 inside or on an end, or a NaN end) ``"undetermined"``."""
    c = _ci(ci)
    if c is None:
        return UNDETERMINED
    lo, hi = c
    return "decrease" if hi < 0 else "increase" if lo > 0 else UNDETERMINED


def size(ci: tuple[float, float], paper: float, tol: float) -> str:
    """The effect's size against the paper's, from the CI alone.

    ``"as paper"`` if the CI lies inside the band ``[paper - tol, paper + tol]`` (ends included).
    Otherwise sizes are magnitudes *along the paper's direction*: with ``s = sign(paper)`` the CI is
    read as ``s * CI`` and the band as ``[|paper| - tol, |paper| + tol]``; ``"larger"`` if that CI
    lies wholly above the band, ``"smaller"`` if wholly below, else ``"undetermined"``. So for the
    paper's -47 % cut (tol 0.1) a CI of [-0.75, -0.65] is ``"larger"`` (a deeper cut) and [-0.2,
    -0.1] ``"smaller"``; an effect of the opposite sign, e.g. [0.05, 0.6], is ``"smaller"`` too (less
    than no cut at all; :func:`direction` tells the sign). With ``paper == 0`` there is no
    direction and the magnitude is ``|effect|``: ``"larger"`` if the CI lies wholly outside
    ``[-tol, tol]`` on either side (``lo > tol`` or ``hi < -tol``); ``"smaller"`` cannot occur.
    A NaN end gives ``"undetermined"``; ``tol`` must be ``>= 0``.
    """
    if not tol >= 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    c = _ci(ci)
    if c is None or math.isnan(paper):
        return UNDETERMINED
    lo, hi = c
    if paper - tol <= lo and hi <= paper + tol:
        return "as paper"
    if paper == 0:
        return "larger" if lo > tol or hi < -tol else UNDETERMINED
    s = 1.0 if paper > 0 else -1.0
    mlo, mhi = sorted((s * lo, s * hi))
    if mlo > abs(paper) + tol:
        return "larger"
    if mhi < abs(paper) - tol:
        return "smaller"
    return UNDETERMINED


def match(ci: tuple[float, float], tol: float, target: float = 0.0) -> str:
    """Does an effect sit at ``target`` within ``tol``? ``"matched"`` if the CI lies inside
    ``[target - tol, target + tol]`` (ends included), ``"not matched"`` if it lies wholly outside
    (above or below), else (or with a NaN end) ``"undetermined"``: e.g. a control's updates
    against the arm it is matched to (a relative change, target 0)."""
    if not tol >= 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    c = _ci(ci)
    if c is None:
        return UNDETERMINED
    lo, hi = c
    if target - tol <= lo and hi <= target + tol:
        return "matched"
    if lo > target + tol or hi < target - tol:
        return "not matched"
    return UNDETERMINED


# --------------------------------------------------------------------------- family-wise correction


def _check_alpha(alpha: float) -> None:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")


def _holm_order(pvalues: Mapping[Hashable, float]) -> list[tuple[Hashable, float]]:
    """Keys by ascending p (stable on ties); NaN p-values last, in their given order."""
    items = [(k, float(p)) for k, p in pvalues.items()]
    for k, p in items:
        if not (math.isnan(p) or 0.0 <= p <= 1.0):
            raise ValueError(f"p-value of {k!r} is {p}, not in [0, 1]")
    return sorted(items, key=lambda kp: (math.isnan(kp[1]), 0.0 if math.isnan(kp[1]) else kp[1]))


def holm(pvalues: Mapping[Hashable, float], alpha: float = 0.05) -> dict[Hashable, dict[str, Any]]:
    """Holm's step-down adjustment of a family of p-values.

    With the m p-values sorted ascending, ``p_(1) <= ... <= p_(m)``, the adjusted value at rank r
    is ``max_{j <= r} min(1, (m - j + 1) p_(j))`` (monotone in rank, capped at 1), and a claim is
    rejected iff its adjusted p is ``<= alpha`` (the same as Holm's sequence of tests
    ``p_(j) <= alpha / (m - j + 1)`` for every ``j <= r``). A NaN p-value counts in m (conservative),
    ranks last, is never rejected and has a NaN adjusted p.

    Returns
    -------
    dict
        Per key, in the input's key order: ``{"p": raw, "p_adjusted": ..., "rank": r (1-based),
        "reject": bool}``.
    """
    _check_alpha(alpha)
    order = _holm_order(pvalues)
    m = len(order)
    out: dict[Hashable, dict[str, Any]] = {}
    running = 0.0
    for r, (k, p) in enumerate(order, start=1):
        if math.isnan(p):
            out[k] = {"p": p, "p_adjusted": math.nan, "rank": r, "reject": False}
            continue
        running = max(running, min(1.0, (m - r + 1) * p))
        out[k] = {"p": p, "p_adjusted": running, "rank": r, "reject": running <= alpha}
    return {k: out[k] for k in pvalues}




def bonferroni_level(m: int, alpha: float = 0.05) -> float:
    """``1 - alpha / m``: the level at which m CIs cover their effects simultaneously with
    probability ``>= 1 - alpha`` (the level for size labels)."""
    _check_alpha(alpha)
    if m < 1:
        raise ValueError(f"m must be >= 1, got {m}")
    return 1.0 - alpha / m


# --------------------------------------------------------------------------- replication


def _overlap(a: tuple[float, float] | None, b: tuple[float, float] | None) -> bool | None:
    if a is None or b is None:
        return None
    return a[0] <= b[1] and b[0] <= a[1]


def _contains(ci: tuple[float, float] | None, v: float) -> bool | None:
    if ci is None or math.isnan(v):
        return None
    return ci[0] <= v <= ci[1]


def replication(
    a_ci: tuple[float, float],
    a_est: float,
    b_ci: tuple[float, float],
    b_est: float,
    diff_ci: tuple[float, float],
) -> dict[str, bool | None]:
    """Does seed set B replicate seed set A on one claim?

    ``a_ci``/``b_ci`` are the claim's CIs on the two (disjoint) seed sets, ``a_est``/``b_est`` its
    estimates, ``diff_ci`` a CI of ``B - A``. Returns ``cis_overlap`` (the two CIs share a point,
    ends included), ``diff_contains_zero`` (no difference between the sets detected: the one of the
    two to decide on; overlapping CIs do not imply it nor the reverse), ``a_in_b`` (``a_est`` inside
    ``b_ci``) and ``b_in_a``. A value is None where an input it needs is NaN.
    """
    a, b, d = _ci(a_ci), _ci(b_ci), _ci(diff_ci)
    return {
        "cis_overlap": _overlap(a, b),
        "diff_contains_zero": _contains(d, 0.0),
        "a_in_b": _contains(b, float(a_est)),
        "b_in_a": _contains(a, float(b_est)),
    }


#: Labels that say nothing was settled: a flip between one of them and a settled label is ``soft``.
INDEFINITE = (UNDETERMINED, "borderline", "not informative", "no difference detected", "inconclusive")


def flip(label_a: str, label_b: str) -> str:
    """How a label changed between two seed sets: ``"hard"`` if both are definite (not in
    :data:`INDEFINITE`) and differ (e.g. "decrease" vs "increase", "loss" vs "no loss", "adaptive
    faster" vs "control faster"), ``"soft"`` if they differ and at least one is indefinite, ``"none"``
    if they are equal (register A58; the rule ``pool`` has applied to every label kind, the no-loss
    and yoked labels included, since its pooled results, disclosed in REPRODUCE.md)."""
    if label_a == label_b:
        return "none"
    return "soft" if label_a in INDEFINITE or label_b in INDEFINITE else "hard"


def transfers(time_saved_ci: Sequence[float], p_improvement_ci: Sequence[float]) -> dict[str, bool]:
    """The classic-control study's rule (A43): lazy learning's saving *transfers* to an env when the
    95 % CI of the modelled time it saves lies above 0 and the CI of P(lazy > zoo) reaches 0.5 (no
    performance loss detected)."""
    saved = bool(time_saved_ci[0] > 0)
    kept = bool(p_improvement_ci[1] >= 0.5)
    return {"time_saved": saved, "performance_kept": kept, "transfers": saved and kept}
