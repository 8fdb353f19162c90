"""The why, on a scale that can settle it (register A74, A75): lazy learning against its yoked control,
a fixed schedule at each lazy run's own realised updates per env step, per maze and over the mazes at
both cost ratios, and on 15×15 the same at T × ½ and × 2, every arm followed to the equal-compute
horizon. Each label is read from its 95 % CI with the ±15 % equivalence margin (``adaptive faster``,
``control faster``, ``equivalent``, ``undetermined``), the minimum detectable effect beside it.

Run on the why scale (``nox -s why``: ``python experiments/why.py --scale why``; a fresh seed set from
5000, each seed calibrated on its own 5 seeds from 50000, A71), its record is ``<results>/why.json``;
the committed copy is ``expectations/why.json``. On another scale it reads that scale's yoked arms.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.plotting import figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import WHY_MARGIN, Measurement
from paper_repro.study.context import Context
from paper_repro.study.primary import primary_claims
from paper_repro.study.scales import WHY_BUDGET, WHY_SEEDS_NEEDED

NAME = "why"
PREFIXES = ("ctrl.yoked.", "why.")
CLAIMS: list[str] = [c for c in REGISTRY if c.startswith(PREFIXES)]


def _measured(ctx: Context) -> list[Measurement]:
    return ctx.memo("why_measurements", lambda: [m for m in primary_claims(ctx) if m.claim.startswith(PREFIXES)])


def measure(ctx: Context) -> list[Measurement]:
    return _measured(ctx)


def report(ctx: Context) -> dict[str, Any]:
    """The design the labels rest on (A75): per maze the seeds run, the seeds the margin needs and the
    budget, and whether the need fits."""
    p = ctx.protocol
    return {
        "margin": WHY_MARGIN,
        "design": {
            m: {"seeds": len(p.seeds_for(m)), "seeds_needed": WHY_SEEDS_NEEDED.get(m), "budget": WHY_BUDGET.get(m),
                "need_fits": WHY_SEEDS_NEEDED.get(m, 0) <= WHY_BUDGET.get(m, 0),
                "calibration_per_seed": p.calibration_per_seed}
            for m in p.mazes
        },
    }  # fmt: skip


def draw(ctx: Context) -> list[Path]:
    """Every why claim's estimate and 95 % CI against the ±margin band, its MDE as a bar beside it."""
    ms = [m for m in _measured(ctx) if m.ci_low is not None]
    fig, axes = figure(1, 1, width=5.6, height=0.32 * max(len(ms), 4) + 1.0)
    ax = axes[0, 0]
    y = np.arange(len(ms))[::-1]
    ax.axvspan(-100 * WHY_MARGIN, 100 * WHY_MARGIN, color="0.9", label=f"equivalence margin ±{100 * WHY_MARGIN:g} %")
    ax.axvline(0, color="0.5", lw=0.8)
    for yi, m in zip(y, ms, strict=True):
        ax.plot([100 * m.ci_low, 100 * m.ci_high], [yi, yi], color="C0", lw=1.5)
        ax.plot([100 * m.ours], [yi], "o", color="C0", ms=3)
    ax.set_yticks(y, [f"{m.claim}  ({m.verdict}, n {m.n})" for m in ms], fontsize=6)
    ax.set_xlabel("lazy vs its yoked control: change of the restricted mean compute to solve (%)")
    ax.legend(fontsize=6, loc="lower right")
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
