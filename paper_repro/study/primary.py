"""The primary claims of a source of runs (register A54-A58, A64-A68): what
``experiments/primary_endpoints.py`` measures, and what ``verify-data`` recomputes from the per-run
tables (:mod:`paper_repro.study.dataset`).

A *source* is a :class:`~paper_repro.study.context.Context` or a
:class:`~paper_repro.study.dataset.TableSource`: it serves ``protocol`` (``mazes``, ``seeds_for``,
``why_factors``, ``n_resamples``), ``budget``, ``draw_of(maze, seed)``, ``followed(method, maze,
t_factor)`` and ``yoked(maze, t_factor)``. :func:`primary_claims` plans every claim (per maze and
the mean over mazes, each with its per-seed values, calibration draws and secondary readings) and
estimates them all under every bootstrap seed (``endpoints.estimate_claims``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from paper_repro.stats import survival
from paper_repro.stats.survival import p_faster_censored
from paper_repro.store.result import RunResult
from paper_repro.study.claims import (
    AA_ENDPOINTS,
    INFORMATIVE_SUCCESS,
    MONTE_CARLO_SEEDS,
    NO_LOSS_FAMILIES,
    PRIMARY_ENDPOINTS,
    PRIMARY_METHODS,
    RHOS,
    VS_TUNED,
    WHY_POINTS,
    Measurement,
)
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.endpoints import (
    ENDPOINT_FUNCTIONS,
    PairedClaim,
    compute_horizon,
    compute_to_solve,
    estimate_claims,
    paired_claim,
    realised_rate,
    sensitivity_statistics,
)
from paper_repro.study.scales import MAZE_IDS, WHY_MAZE

__all__ = ["ARMS", "CLAIM_PREFIXES", "arm_values", "mazes_of", "primary_claims"]

#: The claims :func:`primary_claims` measures: their ids start so.
CLAIM_PREFIXES = ("primary.", "ctrl.yoked.", "why.", "ctrl.aa.", "sens.pooled_T.")
ARMS = ("traditional", *PRIMARY_METHODS)
_MISSING = (math.nan, False, False)
Arms = dict[str, tuple[list[RunResult | None], list[RunResult | None]]]
Source = Any


def mazes_of(ctx: Source) -> list[str]:
    return [m for m in ctx.protocol.mazes if m in MAZE_IDS]


def arm_values(runs: list[RunResult | None], fn: Any, budget: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(value, solved within the restriction, reached the restriction) per seed."""
    rows = [fn(r, budget) if r is not None else _MISSING for r in runs]
    return (np.array([v for v, _, _ in rows], dtype=float), np.array([e for _, e, _ in rows]),
            np.array([h for _, _, h in rows]))  # fmt: skip


def _maze_details(
    ctx: Source, maze: str, base: list[RunResult | None], treat: list[RunResult | None], fn: Any, censored: bool
) -> dict[str, Any]:
    """What a per-maze claim keeps beside its number: the per-seed values of both arms and the
    calibration draw of each seed (for pooling seed sets and for recomputing the claim), and for a
    restricted endpoint whether each run solved within it, the success within it, the runs at risk at
    tau, whether every run reached tau, the log-rank test and P(treatment solves sooner) with
    capped-vs-capped ties."""
    (b, eb, hb), (t, et, ht) = arm_values(base, fn, ctx.budget), arm_values(treat, fn, ctx.budget)
    seeds = list(ctx.protocol.seeds_for(maze))
    values: dict[str, Any] = {"seeds": seeds, "baseline": b.tolist(), "treatment": t.tolist()}
    if not getattr(ctx.protocol, "calibration_per_seed", 0):  # the draws a two-level bootstrap resamples (A65)
        values["draws"] = [ctx.draw_of(maze, s) for s in seeds]
    out: dict[str, Any] = {"values": values}
    if censored:
        values["baseline_solved"], values["treatment_solved"] = eb.tolist(), et.tolist()
        ok = ~(np.isnan(b) | np.isnan(t))
        out["success_within"] = {"baseline": float(eb[ok].mean()) if ok.any() else None,
                                 "treatment": float(et[ok].mean()) if ok.any() else None}  # fmt: skip
        out["at_risk_at_tau"] = {"baseline": int((~eb[ok]).sum()), "treatment": int((~et[ok]).sum())}
        out["horizon_reached"] = bool(hb[ok].all() and ht[ok].all())
        if ok.sum() >= 2:
            lr = survival.logrank(t[ok], ~et[ok], b[ok], ~eb[ok])
            out["logrank"] = {"z": lr.statistic, "p": lr.p_value}
            out["p_faster"] = p_faster_censored(t[ok], ~et[ok], b[ok], ~eb[ok])
    return out


def _success_rates(strata: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[dict[str, Any], bool]:
    """A no-loss claim's success rates per maze (the shares of the kept seeds) and whether every maze's
    traditional arm succeeds often enough to say anything (A67)."""
    rates = {m: {"baseline": float(np.mean(b)) if b.size else None, "treatment": float(np.mean(t)) if t.size else None}
             for m, (b, t) in strata.items()}  # fmt: skip
    informative = all(r["baseline"] is not None and r["baseline"] >= INFORMATIVE_SUCCESS for r in rates.values())
    return rates, informative


def _family(
    ctx: Source, prefix: str, arms: Arms, fn: Any, kind: str, censored: bool, family_size: int, *,
    rho: float | None = None, family: str | None = None, mean: bool = True,
) -> list[tuple[PairedClaim, dict[str, Any]]]:  # fmt: skip
    """``<prefix>.<maze>`` per maze and ``<prefix>.mean`` over every seed of every maze: the claims to
    estimate, each with the details it keeps (``rho``: a compute endpoint's cost ratio, whose claims
    carry the horizon-sensitivity readings; ``family``: a no-loss family's name)."""
    out, per_maze = [], {}
    for maze, (base, treat) in arms.items():
        d = _maze_details(ctx, maze, base, treat, fn, censored)
        v = d["values"]
        draws = {maze: v["draws"]} if "draws" in v else None  # none under the complete algorithm (A71)
        claim, kept = paired_claim(f"{prefix}.{MAZE_IDS[maze]}", {maze: (v["baseline"], v["treatment"])},
                                   draws=draws, kind=kind, family_size=family_size)  # fmt: skip
        d["dropped"] = [{"seed": s, "reason": why} for s, why in _dropped(base, treat, v["seeds"]) if why]
        per_maze[maze] = (d, claim, kept[maze])
    horizon = {m: compute_horizon(rho, ctx.budget, _c3(arms[m])) for m in arms} if rho is not None else {}

    def extras(mazes: list[str]) -> dict[str, Any]:
        if rho is None:
            return {}
        cols = {}
        for m in mazes:
            v, keep = per_maze[m][0]["values"], per_maze[m][2]
            cols[m] = tuple(np.asarray(v[k])[keep] for k in ("baseline", "treatment", "baseline_solved", "treatment_solved"))
        return sensitivity_statistics(cols, {m: horizon[m] for m in mazes})

    for maze, (d, claim, _) in per_maze.items():
        if family in NO_LOSS_FAMILIES:
            rates, d["informative"] = _success_rates(claim.pairs)
            d["success_rates"] = rates[maze]
        if rho is not None:
            d["horizon"] = horizon[maze]
        out.append((PairedClaim(**{**claim.__dict__, "extra": extras([maze])}), d))
    if mean and len(per_maze) == len(MAZE_IDS):
        pairs = {m: c.pairs[m] for m, (_, c, _) in per_maze.items()}
        clusters = {m: c.clusters[m] for m, (_, c, _) in per_maze.items()} if all(
            c.clusters is not None for _, c, _ in per_maze.values()) else None  # fmt: skip
        claim = PairedClaim(f"{prefix}.mean", pairs, kind, clusters, family_size=family_size, extra=extras(list(per_maze)))
        d = {"mazes": list(per_maze)}
        if family in NO_LOSS_FAMILIES:
            d["success_rates"], d["informative"] = _success_rates(pairs)
        out.append((claim, d))
    return out


def _c3(pair: tuple[list[RunResult | None], list[RunResult | None]]) -> int:
    """C3 (learning_starts) of the runs of an arm pair: the horizon's traditional updates start there."""
    return next(r.config.learning_starts for arm in pair for r in arm if r is not None)


def _dropped(base: list[RunResult | None], treat: list[RunResult | None], seeds: list[int]) -> list[tuple[int, str | None]]:
    """Per seed, why its pair is left out of a claim (None: it is not): a missing run, or a yoked
    control that has no rate to train at (its lazy run solved before any update)."""
    out: list[tuple[int, str | None]] = []
    for s, b, t in zip(seeds, base, treat, strict=True):
        if b is not None and t is not None:
            out.append((s, None))
            continue
        reason = "a run failed or is missing"
        lazy = t if b is None else None
        if lazy is not None and b is None and (rate := realised_rate(lazy)) == rate and rate <= 0:
            reason = (f"its lazy run solved at env step {lazy.counters['solved_step']} with 0 updates: no rate for "
                      "the yoked control to train at")  # fmt: skip
        elif lazy is not None and b is None and realised_rate(lazy) != realised_rate(lazy):
            reason = "its lazy run solved before C3 stored transitions: no rate for the yoked control to train at"
        out.append((s, reason))
    return out


def _tuned_runs(ctx: Source, arm: str, maze: str, rho: str) -> list[RunResult | None]:
    """The runs of a comparison arm of the tuned fixed schedule (``claims.VS_TUNED``, A73)."""
    if arm in PRIMARY_METHODS:
        return ctx.followed(arm, maze)
    return ctx.tuned(arm, maze, rho)


def primary_claims(ctx: Source) -> list[Measurement]:
    """Every primary claim, yoked control and why claim of the source, and (where the protocol runs
    them) the tuned fixed schedule's, the A/A control's and the pooled-T row's, estimated (labels not
    yet decided)."""
    mazes = mazes_of(ctx)
    p = ctx.protocol
    planned: list[tuple[PairedClaim, dict[str, Any]]] = []
    paper = getattr(p, "arm_set", "paper") == "paper"
    for endpoint in PRIMARY_ENDPOINTS if paper else ():
        fn, kind = ENDPOINT_FUNCTIONS[endpoint]
        size = sum(1 for c in REGISTRY.values() if c.family == endpoint)
        censored = endpoint.startswith(("compute.", "updates", "env_steps"))
        rho = RHOS[endpoint.split(".")[1]] if endpoint.startswith("compute.") else None
        for method in PRIMARY_METHODS:
            arms = {m: (ctx.followed("traditional", m), ctx.followed(method, m)) for m in mazes}
            planned += _family(ctx, f"primary.{endpoint}.{method}", arms, fn, kind, censored, size, rho=rho,
                               family=endpoint)  # fmt: skip
    if paper and getattr(p, "tuning_seeds", 0):  # A73
        size = sum(1 for c in REGISTRY.values() if c.family == "vs_tuned.rho2")
        for r, rho in RHOS.items():
            fn = lambda x, b, rho=rho: compute_to_solve(x, rho, b)  # noqa: E731
            for comp, (_, treat, base) in VS_TUNED.items():
                arms = {m: (_tuned_runs(ctx, base, m, r), _tuned_runs(ctx, treat, m, r)) for m in mazes}
                got = _family(ctx, f"primary.vs_tuned.{r}.{comp}", arms, fn, "relative", True, size, rho=rho)
                for _, d in got:
                    d["n_star"] = {m: ctx.n_star(m, r) for m in (d.get("mazes") or mazes)}
                planned += got
    aa = [m for m in getattr(p, "aa_mazes", ()) if m in mazes] if paper else []
    if aa:  # A72
        size = sum(1 for c in REGISTRY.values() if c.family == "ctrl.aa")
        for endpoint in AA_ENDPOINTS:
            fn, kind = ENDPOINT_FUNCTIONS[endpoint]
            censored = endpoint.startswith(("compute.", "updates", "env_steps"))
            rho = RHOS[endpoint.split(".")[1]] if endpoint.startswith("compute.") else None
            arms = {m: (ctx.followed("traditional", m), ctx.aa(m)) for m in aa}
            planned += _family(ctx, f"ctrl.aa.{endpoint}", arms, fn, kind, censored, size, rho=rho, family=endpoint,
                               mean=False)  # fmt: skip
    if paper and getattr(p, "pooled_t", False):  # the sensitivity row of A71
        for r, rho in RHOS.items():
            fn = lambda x, b, rho=rho: compute_to_solve(x, rho, b)  # noqa: E731
            arms = {m: (ctx.followed("traditional", m), ctx.pooled_t(m)) for m in mazes}
            got = _family(ctx, f"sens.pooled_T.{r}.lazy", arms, fn, "relative", True, 1, rho=rho)
            for claim, d in got:
                m = next((k for k in mazes if claim.claim.endswith("." + MAZE_IDS[k])), None)
                if m is not None:
                    d["pooled_threshold"] = ctx.pooled_threshold(m)
            planned += got
    for r, rho in RHOS.items():
        arms = {m: (ctx.yoked(m), ctx.followed("lazy", m)) for m in mazes}
        got = _family(ctx, f"ctrl.yoked.{r}", arms, lambda x, b, rho=rho: compute_to_solve(x, rho, b), "relative", True, 1)
        for claim, d in got:
            maze = next((k for k in mazes if claim.claim.endswith("." + MAZE_IDS[k])), None)
            if maze is not None:
                d["rate_ratio"] = _rate_ratio(*arms[maze])
        planned += got
    if WHY_MAZE in mazes and ctx.protocol.why_factors:
        size = 1  # labelled by the 95 % CI, like the yoked control (A74)
        for r, rho in RHOS.items():
            for name, factor in WHY_POINTS.items():
                arms = {WHY_MAZE: (ctx.yoked(WHY_MAZE, factor), ctx.followed("lazy", WHY_MAZE, factor))}
                [(claim, d)] = _family(ctx, "why", arms, lambda x, b, rho=rho: compute_to_solve(x, rho, b), "relative",
                                       True, size, mean=False)  # fmt: skip
                d["rate_ratio"], d["t_factor"] = _rate_ratio(*arms[WHY_MAZE]), factor
                planned.append((PairedClaim(**{**claim.__dict__, "claim": f"why.{r}.{name}"}), d))
    est = estimate_claims([c for c, _ in planned], seeds=MONTE_CARLO_SEEDS, n_resamples=ctx.protocol.n_resamples)
    out = []
    for claim, d in planned:
        e = est[claim.claim]
        lo, hi = e["ci"]
        out.append(Measurement(claim.claim, e["estimate"], lo, hi, e["n"], details={**e, **d}))
    return out


def _rate_ratio(control: list[RunResult | None], lazy: list[RunResult | None]) -> dict[str, Any]:
    """The yoked control's realised rate over lazy's, per seed, and how many lie within ±2 %."""
    ratios = np.array(
        [realised_rate(c) / realised_rate(z) for c, z in zip(control, lazy, strict=True) if c is not None and z is not None]
    )
    if ratios.size == 0:
        return {"n": 0}
    return {
        "n": int(ratios.size),
        "median": float(np.median(ratios)),
        "min": float(ratios.min()),
        "max": float(ratios.max()),
        "within_2pct": int(np.sum(np.abs(ratios - 1) <= 0.02)),
    }
