"""The primary endpoints (register A54-A57): lazy, no repetition and combined against traditional,
per maze and averaged over the mazes, each family corrected with Holm (``rules.decide_families``).

* compute to solve at equal compute, env steps + ρ × updates at ρ = 2 (the paper's setting) and
  ρ = 32 (a compiled trainer), every arm followed to the horizon the traditional arm's budget costs;
* the paper's fixed schedule: the compute of the first 300 episodes, and the success of the greedy
  policy after them (no performance loss);
* the machine-free counts: updates and env steps to solve.

Every number is a count, so the same on every machine. Also the yoked control: lazy against a
fixed-rate arm trained at exactly each lazy run's realised rate. The figure is the Kaplan-Meier
curves of P(not solved) against compute at both ρ, per maze.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, figure
from paper_repro.scripts import cli_main
from paper_repro.stats import survival
from paper_repro.store.result import RunResult
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import PRIMARY_ENDPOINTS, PRIMARY_METHODS, RHOS, Measurement
from paper_repro.study.context import Context
from paper_repro.study.endpoints import (
    ENDPOINT_FUNCTIONS,
    compute_horizon,
    compute_to_solve,
    paired_bootstrap,
    realised_rate,
)
from paper_repro.study.scales import MAZE_IDS
from paper_repro.study.verdicts import p_faster_censored

NAME = "primary_endpoints"
CLAIMS: list[str] = [c for c in REGISTRY if c.startswith(("primary.", "ctrl.yoked."))]
ARMS = ("traditional", *PRIMARY_METHODS)
_MISSING = (math.nan, False, False)


def _mazes(ctx: Context) -> list[str]:
    return [m for m in ctx.protocol.mazes if m in MAZE_IDS]


def _values(runs: list[RunResult | None], fn: Any, budget: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(value, solved within the restriction, reached the restriction) per seed."""
    rows = [fn(r, budget) if r is not None else _MISSING for r in runs]
    return (np.array([v for v, _, _ in rows], dtype=float), np.array([e for _, e, _ in rows]),
            np.array([h for _, _, h in rows]))  # fmt: skip


def _maze_details(
    ctx: Context, maze: str, base: list[RunResult | None], treat: list[RunResult | None], fn: Any, censored: bool
) -> dict[str, Any]:
    """What a per-maze claim keeps beside its number: the per-seed values (for pooling seed sets),
    and for a restricted endpoint the success within it, the runs at risk at tau, whether every run
    reached tau, the log-rank test and P(treatment solves sooner) with capped-vs-capped ties."""
    (b, eb, hb), (t, et, ht) = _values(base, fn, ctx.budget), _values(treat, fn, ctx.budget)
    out: dict[str, Any] = {
        "values": {"seeds": list(ctx.protocol.seeds_for(maze)), "baseline": b.tolist(), "treatment": t.tolist()}
    }
    if censored:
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


def _measurement(claim: str, est: dict[str, Any], details: dict[str, Any]) -> Measurement:
    lo, hi = est["ci"]
    return Measurement(claim, est["estimate"], lo, hi, est["n"], details={**est, **details})


def _family(
    ctx: Context, prefix: str, arms: dict[str, tuple[list[RunResult | None], list[RunResult | None]]], fn: Any,
    kind: str, censored: bool, family_size: int,
) -> list[Measurement]:  # fmt: skip
    """``<prefix>.<maze>`` per maze and ``<prefix>.mean`` over every seed of every maze."""
    out, strata = [], {}
    for maze, (base, treat) in arms.items():
        details = _maze_details(ctx, maze, base, treat, fn, censored)
        v = details["values"]
        strata[maze] = (v["baseline"], v["treatment"])
        est = paired_bootstrap({maze: strata[maze]}, kind=kind, family_size=family_size,
                               n_resamples=ctx.protocol.n_resamples, seed=0)  # fmt: skip
        out.append(_measurement(f"{prefix}.{MAZE_IDS[maze]}", est, details))
    if len(strata) == len(MAZE_IDS):
        est = paired_bootstrap(strata, kind=kind, family_size=family_size, n_resamples=ctx.protocol.n_resamples, seed=0)
        out.append(_measurement(f"{prefix}.mean", est, {"mazes": list(strata)}))
    return out


def measure(ctx: Context) -> list[Measurement]:
    mazes = _mazes(ctx)
    out: list[Measurement] = []
    for endpoint in PRIMARY_ENDPOINTS:
        fn, kind = ENDPOINT_FUNCTIONS[endpoint]
        size = sum(1 for c in REGISTRY.values() if c.family == endpoint)
        censored = endpoint.startswith(("compute.", "updates", "env_steps"))
        for method in PRIMARY_METHODS:
            arms = {m: (ctx.followed("traditional", m), ctx.followed(method, m)) for m in mazes}
            out += _family(ctx, f"primary.{endpoint}.{method}", arms, fn, kind, censored, size)
    for r, rho in RHOS.items():
        arms = {m: (ctx.yoked(m), ctx.followed("lazy", m)) for m in mazes}
        for m in _family(ctx, f"ctrl.yoked.{r}", arms, lambda x, b, rho=rho: compute_to_solve(x, rho, b),
                         "relative", True, 1):  # fmt: skip
            maze = next((k for k in mazes if m.claim.endswith("." + MAZE_IDS[k])), None)
            if maze is not None:
                m.details["rate_ratio"] = _rate_ratio(*arms[maze])
            out.append(m)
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


def draw(ctx: Context) -> list[Path]:
    mazes = _mazes(ctx)
    fig, axes = figure(len(mazes), len(RHOS), width=3.0, height=2.3)
    for j, maze in enumerate(mazes):
        for i, rho in enumerate(RHOS.values()):
            ax = axes[i, j]
            horizon = compute_horizon(rho, ctx.budget)
            for method in ARMS:
                x, event, _ = _values(
                    ctx.followed(method, maze), lambda r, b, rho=rho: compute_to_solve(r, rho, b), ctx.budget
                )
                keep = ~np.isnan(x)
                if not keep.any():
                    continue
                t, p = survival.km(x[keep], ~event[keep]).steps()
                ax.plot(t / horizon, 1 - p, drawstyle="steps-post", color=METHOD_COLORS[method], lw=1.1,
                        label=METHOD_LABELS[method])  # fmt: skip
            ax.set(xlabel=f"compute / horizon (ρ = {rho:g})", ylabel="P(not solved)", ylim=(-0.02, 1.02), xlim=(0, 1))
            if i == 0:
                ax.set_title(f"{maze}: Kaplan-Meier at equal compute")
    axes[0, 0].legend(fontsize=7)
    return ctx.savefig(fig, "primary_survival")


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
