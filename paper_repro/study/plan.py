"""The plan of a reproduction: every run it declares, phase by phase. The calibration runs (T comes
from them, Fig 4, A65), the matching runs (the lazy methods on the calibration seeds: Fig 9 and the
matched N, A33), the evaluation sweep in one seeded random order (:func:`sweep_order`, A31) and the
yoked controls (A55). Each phase's list is built from the runs of the phases before
(``Context.planning``); ``paper_repro.reproduce`` runs them in that order.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from paper_repro.core.config import LAZY_METHODS
from paper_repro.study.context import Context
from paper_repro.study.runner import RunSpec
from paper_repro.study.scales import CONTROLS, SWEEP_ORDER_SEED

__all__ = ["arms", "calibration_runs", "matching_runs", "reproduction_runs", "sweep_order", "yoked_runs"]


def calibration_runs(ctx: Context) -> list[RunSpec]:
    """The traditional runs of every calibration seed, per maze: each draw's T is read from its own
    block (Fig 4, A65), or each evaluation seed's from its own seeds (A71); the signal seeds' runs
    record the Fig 4/9 signals (A63); and the tuning grid's arms on the tuning seeds (A73), which
    need no T."""
    from paper_repro.study.claims import TUNING_GRID

    p = ctx.protocol
    out = [ctx.calibration_spec(m, "traditional", s) for m in p.mazes for s in p.calibration_pool(m)]
    if p.tuning_seeds:
        out += [ctx.grid_spec(m, n, s) for m in p.mazes for n in TUNING_GRID if n > 1 for s in p.tuning_pool(m)]
    return out


def matching_runs(ctx: Context) -> list[RunSpec]:
    """The lazy methods' runs on calibration seeds, each with its seed's T: the combined ones of the
    signal seeds, which Fig 9 reads (A63), and, where the scale runs a matched control, the lazy and
    combined runs of every draw, whose realised interval is its N (A33)."""
    p = ctx.protocol
    if p.arm_set == "why":
        return []
    matched = any(CONTROLS[c][2] == "matched" for c in p.controls)
    out: list[RunSpec] = []
    for m in p.mazes:
        blocks = [p.signal_seeds(m)] if p.calibration_per_seed else list(p.calibration_blocks())
        for d, block in enumerate(blocks):
            for method in LAZY_METHODS:
                if not (matched or (d == 0 and method == "combined")):
                    continue
                out += [ctx.calibration_spec(m, method, s, **ctx.method_overrides(method, m, seed=s)) for s in block]
    return out


def arms(ctx: Context, maze: str, seed: int) -> list[tuple[str, dict[str, Any]]]:
    """Every arm a reproduction runs on ``maze`` for evaluation ``seed``: (method, overrides). The
    lazy arms carry the T of the seed's calibration (its draw's, A65, or its own, A71); the step
    sweep and the controls are the scale's (A69); on the why's maze, lazy followed at T times each of
    the scale's factors (A68); the tuned fixed arms at each ρ's N* (A73), the A/A control (A72) and
    lazy at the pooled T (A71) where the scale runs them. The why scale (A74) runs lazy followed and
    the dose-response only."""
    from paper_repro.study.claims import RHOS
    from paper_repro.study.scales import WHY_MAZE

    p = ctx.protocol
    followed = [(m, {**ctx.method_overrides(m, maze, seed=seed), **ctx.follow_budget}) for m in LAZY_METHODS]
    why = [
        ("lazy", {**ctx.method_overrides("lazy", maze, seed=seed, t_factor=f), **ctx.follow_budget})
        for f in (p.why_factors if maze == WHY_MAZE else ())
    ]
    if p.arm_set == "why":
        return [followed[0], *why]
    sweep = [("traditional", {"train_every": n}) for n in p.sweep_n if n > 1]
    lazy = [(m, ctx.method_overrides(m, maze, seed=seed)) for m in LAZY_METHODS]
    controls = [ctx.control_arm(c, maze, seed) for c in p.controls]
    extra: list[tuple[str, dict[str, Any]]] = []
    if p.tuning_seeds:
        for rho in RHOS:
            n = ctx.n_star(maze, rho)
            extra += [("traditional", ctx.fixed_overrides(n)), ("norep", ctx.fixed_overrides(n))]
    if maze in p.aa_mazes:
        extra.append(("traditional", {"stream": 1}))
    if p.pooled_t:
        extra.append(("lazy", {"lazy.threshold": round(ctx.pooled_threshold(maze), 6), **ctx.follow_budget}))
    out: list[tuple[str, dict[str, Any]]] = []
    for a in [("traditional", {}), ("norep", {}), *sweep, *lazy, *followed, *controls, *why, *extra]:
        if a not in out:  # a control may coincide with a step-sweep arm
            out.append(a)
    return out


def sweep_order(ctx: Context) -> list[RunSpec]:
    """Every evaluation run of a reproduction, in one seeded random order: the (maze, seed) blocks
    are shuffled, and so are the arms inside each block, so that no arm and no maze runs as a
    group and machine drift falls on every arm alike (the runs of one block stay together)."""
    rng = np.random.default_rng(SWEEP_ORDER_SEED)
    blocks = [(maze, seed) for maze in ctx.protocol.mazes for seed in ctx.protocol.seeds_for(maze)]
    order: list[RunSpec] = []
    for i in rng.permutation(len(blocks)):
        maze, seed = blocks[i]
        block = arms(ctx, maze, seed)
        order += [ctx.spec(maze, block[j][0], seed, **block[j][1]) for j in rng.permutation(len(block))]
    return order


def yoked_runs(ctx: Context) -> list[RunSpec]:
    """The yoked controls (A55): each trains at its seed's followed lazy run's realised rate, so
    they run after the sweep; on the why's maze one per T factor of the dose-response too (A68)."""
    from paper_repro.study.scales import WHY_MAZE

    p = ctx.protocol
    factors = {m: (1.0, *(p.why_factors if m == WHY_MAZE else ())) for m in p.mazes}
    return [s for m in p.mazes for f in factors[m] for s in ctx.yoked_specs(m, f) if s is not None]


def reproduction_runs(ctx: Context) -> list[RunSpec]:
    """Every run a reproduction declares, in the order :func:`run_all` computes them: the
    calibration runs, the matching runs, the evaluation sweep, then the yoked controls (each list
    built from the runs of the ones before, which this computes on a context that lacks them). (An
    experiment may load more, e.g. the animation's rerun with policy snapshots; those are not part
    of this set.)"""
    return calibration_runs(ctx) + matching_runs(ctx) + sweep_order(ctx) + yoked_runs(ctx)
