"""How a claim's measurement becomes its verdict: every rule of the registry
(:mod:`paper_repro.study.claims`), declared with it before any measurement.

Rules (``Claim.rule``; parameters in ``Claim.params``):

``effect``
    A paired relative change (treatment vs traditional, a fraction: -0.4779 is a 47.79 % cut), the
    paper's statistic: mean time of the treatment over mean time of the traditional method, minus 1
    (for an average over mazes, the mean of the per-maze changes). With m that change, [lo, hi] its
    95 % paired bootstrap CI over seeds, p the paper's value, tol the tolerance (absolute, in the
    same fraction units) and mde the smallest change of the reported statistic the paired design
    detects with 80 % power:

    * the CI excludes 0 on the paper's side: ``reproduced`` if |m - p| <= tol, else ``partly``
      (the direction holds, the size does not);
    * the CI excludes 0 on the other side: ``not reproduced``;
    * the CI contains 0: ``not reproduced`` if the CI also excludes [p - tol, p + tol] (the
      paper's effect is ruled out) and mde <= |p|; otherwise ``inconclusive``.
``value``
    A level (e.g. a percentage as a fraction): ``reproduced`` if |m - p| <= tol, ``partly`` if
    |m - p| <= 2 tol, ``not reproduced`` if the CI lies entirely outside [p - 2 tol, p + 2 tol],
    otherwise ``inconclusive``.
``ratio``
    A count whose absolute size depends on run length: ``reproduced`` if ours / paper lies in
    [1/tol, tol], ``partly`` within [1/tol², tol²], else ``not reproduced``.
``config``
    A setting: ``reproduced`` if ours equals the paper's, else ``not reproduced``.
``subset``
    A list setting (``a,b,c``): ``reproduced`` if equal, ``partly`` if ours is a proper subset of the
    paper's, else ``not reproduced``.
``count``
    A count of repetitions: ``reproduced`` if equal to the paper's, else ``partly``.
``share``
    ``details["share_settled"]`` (a fraction of runs): ``reproduced`` if >= ``reproduced_at``,
    ``partly`` if >= ``partly_at``, else ``not reproduced``.
``step_sweep``
    Per maze, from ``details["per_maze"][maze]`` (``mean_time_s`` per N and ``n2_vs_n1_p``) three
    tests: (1) N = 2 is faster than N = 1 (lower mean and Wilcoxon p < ``alpha``); (2) the largest
    drop of the mean between consecutive N is the one to N = 2; (3) every N >= 6 is within
    ``flat_within`` of N = 6. All three on every maze: ``reproduced``; (1) on every maze: ``partly``;
    else ``not reproduced``.
``equivalence``
    ``details["success_tost"]`` / ``["optimality_tost"]`` (paired TOST within the margins
    ``success_margin`` / ``optimality_margin``): both equivalent ``reproduced``, one ``partly``,
    success lower by more than its margin (upper TOST bound below -margin) ``not reproduced``, else
    ``inconclusive``.
``increasing``
    ``details["mean_time_s"]`` per maze in size order and ``details["wilcoxon_p_20_vs_10"]``: strictly
    increasing and p < ``alpha`` ``reproduced``; increasing only ``partly``; fewer than two mazes
    ``inconclusive``; else ``not reproduced``.
``ci_below_zero``
    ``reproduced`` if the CI lies below 0, ``not reproduced`` if above, else ``inconclusive``.
``superiority``
    A claim the paper implies but does not measure (the matched controls): ``reproduced`` if the CI
    lies below 0; ``not reproduced`` if it lies above 0 or inside [-tol, tol] (equivalence: no
    difference worth the name); else ``inconclusive``.
``yoked``
    The yoked control and the why (A74): ``adaptive faster`` / ``control faster`` where the 95 % CI
    excludes 0, ``equivalent`` where it lies inside ± the claim's tolerance (``claims.WHY_MARGIN``),
    else ``undetermined``, with the minimum detectable effect in ``mde``.
``interval95``
    A sensitivity row (A71): the direction of its 95 % CI, no Holm.
``interval``
    A claim with a family (primary, ``ctrl.aa``): labelled by :func:`decide_families`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

from paper_repro.study import verdicts as labels
from paper_repro.study.claims import (
    BORDERLINE,
    CLAIMS,
    FAMILY_ALPHA,
    INFORMATIVE_SUCCESS,
    NOT_INFORMATIVE,
    SB3_ALPHA,
    Claim,
    Measurement,
)

__all__ = [
    "RULES",
    "decide",
    "decide_families",
    "family_labels",
    "minimum_detectable_effect",
    "monte_carlo_labels",
    "sb3_labels",
    "sb3_level",
    "step_sweep_tests",
    "yoked_label",
]


# -- the rules --------------------------------------------------------------------------------------
def _fin(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _effect(c: Claim, m: Measurement) -> str:
    p, tol, x, lo, hi = c.paper, c.tolerance, m.ours, m.ci_low, m.ci_high
    assert isinstance(p, (int, float)) and tol is not None
    if not (_fin(x) and _fin(lo) and _fin(hi)):
        return "inconclusive"
    sign = 1.0 if p > 0 else -1.0
    if sign * lo > 0 and sign * hi > 0:  # CI excludes 0 on the paper's side
        return "reproduced" if abs(x - p) <= tol else "partly"
    if sign * lo < 0 and sign * hi < 0:  # CI excludes 0 on the other side
        return "not reproduced"
    powered = _fin(m.mde) and m.mde <= abs(p)
    rules_out_paper = hi < p - tol or lo > p + tol
    return "not reproduced" if rules_out_paper and powered else "inconclusive"


def _value(c: Claim, m: Measurement) -> str:
    p, tol, x, lo, hi = c.paper, c.tolerance, m.ours, m.ci_low, m.ci_high
    assert isinstance(p, (int, float)) and tol is not None
    if not _fin(x):
        return "inconclusive"
    if abs(x - p) <= tol:
        return "reproduced"
    if abs(x - p) <= 2 * tol:
        return "partly"
    if _fin(lo) and _fin(hi) and (hi < p - 2 * tol or lo > p + 2 * tol):
        return "not reproduced"
    return "inconclusive"


def _ratio(c: Claim, m: Measurement) -> str:
    p, tol, x = c.paper, c.tolerance, m.ours
    assert isinstance(p, (int, float)) and tol is not None
    if not _fin(x) or p == 0:
        return "inconclusive"
    r = x / p
    if 1 / tol <= r <= tol:
        return "reproduced"
    return "partly" if 1 / tol**2 <= r <= tol**2 else "not reproduced"


def _config(c: Claim, m: Measurement) -> str:
    return "reproduced" if m.ours == c.paper else "not reproduced"


def _subset(c: Claim, m: Measurement) -> str:
    ours, paper = set(str(m.ours).split(",")), set(str(c.paper).split(","))
    return "reproduced" if ours == paper else "partly" if ours < paper else "not reproduced"


def _count(c: Claim, m: Measurement) -> str:
    return "reproduced" if m.ours == c.paper else "partly"


def _share(c: Claim, m: Measurement) -> str:
    share = m.details.get("share_settled")
    if not _fin(share):
        return "inconclusive"
    return (
        "reproduced"
        if share >= c.param("reproduced_at")
        else "partly"
        if share >= c.param("partly_at")
        else "not reproduced"
    )


def step_sweep_tests(per_maze: dict[str, Any], alpha: float, flat_within: float) -> dict[str, dict[str, Any]]:
    """The three Fig 5 tests of every maze, from its mean times per N and the N = 2 vs 1 p-value."""
    out = {}
    for maze, d in per_maze.items():
        means = {int(n): float(v) for n, v in d["mean_time_s"].items()}
        ns = sorted(means)
        p = d.get("n2_vs_n1_p")
        faster = 1 in means and 2 in means and means[2] < means[1] and _fin(p) and p < alpha
        drops = {b: means[a] - means[b] for a, b in itertools.pairwise(ns)}
        biggest = max(drops, key=drops.__getitem__) if drops else None
        flat = 6 in means and all(abs(means[n] - means[6]) <= flat_within * means[6] for n in ns if n >= 6)
        out[maze] = {"n2_faster": bool(faster), "biggest_drop_at": biggest, "flat_from_6": bool(flat)}
    return out


def _step_sweep(c: Claim, m: Measurement) -> str:
    tests = step_sweep_tests(m.details["per_maze"], c.param("alpha"), c.param("flat_within"))
    m.details["tests"] = tests  # what the verdict was read from, kept in the summary
    if not tests:
        return "inconclusive"
    if all(t["n2_faster"] and t["biggest_drop_at"] == 2 and t["flat_from_6"] for t in tests.values()):
        return "reproduced"
    return "partly" if all(t["n2_faster"] for t in tests.values()) else "not reproduced"


def _equivalence(c: Claim, m: Measurement) -> str:
    s, o = m.details["success_tost"], m.details["optimality_tost"]
    if s["equivalent"] and o["equivalent"]:
        return "reproduced"
    if s["equivalent"] or o["equivalent"]:
        return "partly"
    if _fin(s["ci_high"]) and s["ci_high"] < -c.param("success_margin"):
        return "not reproduced"
    return "inconclusive"


def _increasing(c: Claim, m: Measurement) -> str:
    means = list(m.details["mean_time_s"].values())  # in maze-size order
    if len(means) < 2:
        return "inconclusive"
    increasing = all(a < b for a, b in itertools.pairwise(means))
    p = m.details.get("wilcoxon_p_20_vs_10")
    if increasing and _fin(p) and p < c.param("alpha"):
        return "reproduced"
    return "partly" if increasing else "not reproduced"


def _ci_below_zero(c: Claim, m: Measurement) -> str:
    lo, hi = m.ci_low, m.ci_high
    if _fin(hi) and hi < 0:
        return "reproduced"
    if _fin(lo) and lo > 0:
        return "not reproduced"
    return "inconclusive"


def _superiority(c: Claim, m: Measurement) -> str:
    lo, hi, tol = m.ci_low, m.ci_high, c.tolerance
    assert tol is not None
    if not (_fin(lo) and _fin(hi)):
        return "inconclusive"
    if hi < 0:
        return "reproduced"
    if lo > 0 or (-tol <= lo and hi <= tol):
        return "not reproduced"
    return "inconclusive"


RULES: dict[str, Callable[[Claim, Measurement], str]] = {
    "effect": _effect,
    "value": _value,
    "ratio": _ratio,
    "config": _config,
    "subset": _subset,
    "count": _count,
    "share": _share,
    "step_sweep": _step_sweep,
    "equivalence": _equivalence,
    "increasing": _increasing,
    "ci_below_zero": _ci_below_zero,
    "superiority": _superiority,
}


def _interval(c: Claim, m: Measurement) -> str:
    """A primary claim: its labels come from :func:`decide_families` (Holm within the family)."""
    return "pending"


def _per_seed_label(m: Measurement, label: Callable[[tuple[float, float]], str]) -> str:
    """``label`` of the 95 % CI under every bootstrap seed of ``details.monte_carlo.ci`` (A64):
    the label all seeds give, else ``borderline``; the record of what they gave in the details."""
    cis = (m.details.get("monte_carlo") or {}).get("ci") or [(m.ci_low, m.ci_high)]
    got = [label(tuple(ci)) for ci in cis]
    if "monte_carlo" in m.details:
        m.details["monte_carlo"].update(bootstrap_seeds=len(got), agreement=max(got.count(g) for g in got) / len(got),
                                        labels={"verdict": {g: got.count(g) for g in dict.fromkeys(got)}})  # fmt: skip
    return got[0] if len(set(got)) == 1 else BORDERLINE


def _yoked(c: Claim, m: Measurement) -> str:
    """The yoked control and the why (A74): :func:`yoked_label` of the 95 % CI with the claim's
    equivalence margin (its ``tolerance``), under every bootstrap seed (A64); ``mde`` = the change
    the CI detects with 80 % power, (z 0.975 + z 0.80) × the bootstrap standard error."""
    if m.mde is None and _fin(m.details.get("standard_error")):
        m.mde = minimum_detectable_effect(float(m.details["standard_error"]))
    within = m.details.get("success_within") or {}
    shares = [within.get(k) for k in ("baseline", "treatment")]
    if all(_fin(x) for x in shares) and min(shares) < INFORMATIVE_SUCCESS:  # too few solve to compare (A74)
        return NOT_INFORMATIVE
    margin = c.tolerance if c.tolerance is not None else 0.0
    return _per_seed_label(m, lambda ci: yoked_label(ci, margin))


def _interval95(c: Claim, m: Measurement) -> str:
    """A sensitivity row (A71): the direction of its 95 % CI (no Holm), under every bootstrap seed."""
    return _per_seed_label(m, lambda ci: labels.direction(ci) if all(_fin(x) for x in ci) else "inconclusive")


RULES["interval"] = _interval
RULES["yoked"] = _yoked
RULES["interval95"] = _interval95


def decide(m: Measurement) -> str:
    """The verdict of ``m`` under its claim's declared rule; also stored in ``m.verdict``. A
    secondary claim with a numeric CI also gets the interval labels of its 95 % CI (no correction
    for multiplicity: secondary), beside its verdict."""
    c = CLAIMS[m.claim]
    m.verdict = RULES[c.rule](c, m)
    if c.family is None and _fin(m.ci_low) and _fin(m.ci_high) and c.unit == "%":
        m.direction = labels.direction((m.ci_low, m.ci_high))
        if isinstance(c.paper, (int, float)) and c.tolerance is not None and c.rule == "effect":
            m.size = labels.size((m.ci_low, m.ci_high), float(c.paper), c.tolerance)
    return m.verdict


def family_labels(rows: dict[str, dict[str, Any]], alpha: float = FAMILY_ALPHA) -> dict[str, tuple[Any, ...]]:
    """The (direction, size, equivalence) labels of one family's claims under one bootstrap seed.

    ``rows``: per claim id ``{"estimate", "p_value", "ci_family", "informative"}``. ``direction`` is
    ``decrease`` / ``increase`` where Holm's step-down test over the family rejects "no change" (the
    p-value is the bootstrap p-value dual to the claim's percentile CI, so a rejection is the CI at
    the claim's Holm level lying on one side of 0), else ``undetermined``. ``size`` is read from the
    CI at the Bonferroni level ``1 - alpha / m`` (``ci_family``) against the paper's value ± the
    tolerance; None without a paper value. A no-loss claim's ``equivalence`` is ``no loss`` when that
    CI's lower end lies above minus its margin, ``loss`` when its upper end lies below it, ``not
    informative`` where the traditional arm succeeds too rarely for the comparison to say anything
    (``informative`` False, A67), else ``undetermined``."""
    p = {cid: (r["p_value"] if _fin(r["p_value"]) else math.nan) for cid, r in rows.items()}
    tested = labels.holm(p, alpha)
    out: dict[str, tuple[Any, ...]] = {}
    for cid, r in rows.items():
        c = CLAIMS[cid]
        direction = ("decrease" if r["estimate"] < 0 else "increase") if tested[cid]["reject"] and _fin(r["estimate"]) else labels.UNDETERMINED
        lo, hi = r.get("ci_family") or (math.nan, math.nan)
        size = equivalence = None
        if "margin" in dict(c.params):  # a no-loss claim (A57, A67; the A/A control's too, A72)
            margin = c.param("margin")
            if not r.get("informative", True):
                equivalence = NOT_INFORMATIVE
            else:
                equivalence = "no loss" if _fin(lo) and lo > -margin else "loss" if _fin(hi) and hi < -margin else labels.UNDETERMINED
        elif isinstance(c.paper, (int, float)) and c.tolerance is not None:
            size = labels.size((lo, hi), float(c.paper), c.tolerance) if _fin(lo) and _fin(hi) else labels.UNDETERMINED
        out[cid] = (direction, size, equivalence, tested[cid]["p_adjusted"])
    return out


def monte_carlo_labels(per_seed: list[tuple[Any, ...]]) -> tuple[tuple[Any, ...], dict[str, Any]]:
    """The committed labels from one claim's labels under every bootstrap seed (A64): each kind of
    label is the one every seed gave, else ``borderline``; with the record of what the seeds gave
    (``agreement``: the share of seeds that gave the most frequent labels, 1 when all agree)."""
    kinds = ("direction", "size", "equivalence")
    committed = []
    seen: dict[str, dict[str, int]] = {}
    for i, kind in enumerate(kinds):
        values = [row[i] for row in per_seed]
        if values[0] is None:
            committed.append(None)
            continue
        counts: dict[str, int] = {}
        for v in values:
            counts[v] = counts.get(v, 0) + 1
        seen[kind] = counts
        committed.append(values[0] if len(counts) == 1 else BORDERLINE)
    triples = [tuple(row[:3]) for row in per_seed]
    modal = max(set(triples), key=triples.count)
    return tuple(committed), {
        "bootstrap_seeds": len(per_seed),
        "agreement": triples.count(modal) / len(per_seed),
        "labels": seen,
    }


def decide_families(measurements: list[Measurement], alpha: float = FAMILY_ALPHA) -> None:
    """The labels of every claim with a family (the primary ones and the why; register A56, A64),
    family by family, under every bootstrap seed the claims were bootstrapped with
    (``details.monte_carlo.p_value`` / ``.ci_family``, one entry a seed; a claim without them counts
    its ``details.p_value`` / ``ci_family`` as its one seed): :func:`family_labels` per seed, then
    :func:`monte_carlo_labels`. ``verdict`` then holds the labels as one string, so ``check`` compares
    them; ``details.p_holm`` is the first seed's adjusted p-value, with the range over the seeds."""
    by_family: dict[str, list[Measurement]] = {}
    for m in measurements:
        c = CLAIMS[m.claim]
        if c.family is not None:
            by_family.setdefault(c.family, []).append(m)
    for ms in by_family.values():
        seeds = {len((m.details.get("monte_carlo") or {}).get("p_value") or [None]) for m in ms}
        if len(seeds) != 1:
            raise ValueError(f"the claims of one family were bootstrapped under different numbers of seeds: {seeds}")
        k = seeds.pop()
        per_seed: dict[str, list[tuple[Any, ...]]] = {m.claim: [] for m in ms}
        for i in range(k):
            rows = {}
            for m in ms:
                mc = m.details.get("monte_carlo") or {}
                rows[m.claim] = {
                    "estimate": m.ours,
                    "p_value": mc["p_value"][i] if "p_value" in mc else m.details.get("p_value", math.nan),
                    "ci_family": mc["ci_family"][i] if "ci_family" in mc else m.details.get("ci_family"),
                    "informative": m.details.get("informative", True),
                }
            for cid, got in family_labels(rows, alpha).items():
                per_seed[cid].append(got)
        for m in ms:
            (m.direction, m.size, m.equivalence), record = monte_carlo_labels(per_seed[m.claim])
            adjusted = [row[3] for row in per_seed[m.claim] if _fin(row[3])]
            m.details["p_holm"] = per_seed[m.claim][0][3]
            m.details["family_size"] = len(ms)
            m.details["monte_carlo"] = {
                **(m.details.get("monte_carlo") or {}), **record,
                "p_holm_range": [min(adjusted), max(adjusted)] if adjusted else None,
            }  # fmt: skip
            m.verdict = ", ".join(x for x in (m.direction, m.size, m.equivalence) if x is not None)


def yoked_label(ci: tuple[float, float], margin: float = 0.0) -> str:
    """The yoked control's and the why's label from a 95 % CI of lazy's change against its control
    (A74): ``adaptive faster`` (below 0), ``control faster`` (above 0), ``equivalent`` (containing 0
    and inside (-margin, +margin)), else ``undetermined``; ``inconclusive`` without a CI."""
    lo, hi = ci
    if not (_fin(lo) and _fin(hi)):
        return "inconclusive"
    if hi < 0:
        return "adaptive faster"
    if lo > 0:
        return "control faster"
    return "equivalent" if -margin < lo and hi < margin else labels.UNDETERMINED


def minimum_detectable_effect(standard_error: float, power: float | None = None, alpha: float = 0.05) -> float:
    """The smallest change a two-sided test at ``alpha`` detects with ``power`` (``claims.WHY_POWER``)
    given the estimate's standard error: (z 1-alpha/2 + z power) × se (A74)."""
    from scipy.stats import norm

    from paper_repro.study.claims import WHY_POWER

    power = WHY_POWER if power is None else power
    return float((norm.ppf(1 - alpha / 2) + norm.ppf(power)) * standard_error)


# -- the Stable-Baselines3 study's labels (register A61) ------------------------------------------------
def sb3_level(n_envs: int) -> float:
    """The CI level of every SB3 label: Bonferroni over the envs of one comparison."""
    return labels.bonferroni_level(n_envs, SB3_ALPHA)


def sb3_labels(claim: Claim, ci: tuple[float, float]) -> dict[str, str]:
    """The labels of an SB3 claim from its CI at :func:`sb3_level`: ``direction`` (about the
    claim's centre) and, for a ``sb3_match`` claim, ``match``."""
    centre = claim.param("centre")
    lo, hi = (float(v) for v in ci)
    out = {"direction": labels.direction((lo - centre, hi - centre))}
    if claim.rule == "sb3_match":
        assert claim.tolerance is not None
        out["match"] = labels.match((lo, hi), claim.tolerance, centre)
    return out
