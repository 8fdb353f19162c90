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

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, figure
from paper_repro.scripts import cli_main
from paper_repro.stats import survival
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import RHOS, Measurement
from paper_repro.study.context import Context
from paper_repro.study.endpoints import compute_horizon, compute_to_solve
from paper_repro.study.primary import ARMS, CLAIM_PREFIXES, arm_values, mazes_of, primary_claims

NAME = "primary_endpoints"
CLAIMS: list[str] = [c for c in REGISTRY if c.startswith(CLAIM_PREFIXES)]


def measure(ctx: Context) -> list[Measurement]:
    return primary_claims(ctx)


def _pooled_sources(ctx: Context) -> list[Any] | None:
    """The two powered sets' per-run tables as sources (``data/``), when both are committed and the
    context is the full scale: the committed figure is drawn from the pooled powered seeds."""
    from paper_repro.core.paths import EXPECTATIONS
    from paper_repro.study.dataset import DATA, TableSource, read_table

    tables = [DATA / "powered.csv.gz", DATA / "powered_b.csv.gz"]
    if ctx.protocol.name != "full" or not all(t.is_file() for t in tables):
        return None
    summaries = [json.loads((EXPECTATIONS / f"{t.name.split('.')[0]}.json").read_text()) for t in tables]
    return [TableSource(read_table(t), s) for t, s in zip(tables, summaries, strict=True)]


def draw(ctx: Context) -> list[Path]:
    """Kaplan-Meier curves of the compute to solve per maze and cost ratio, on a log compute axis
    (as a share of the horizon): from the pooled powered sets' tables where committed, else from the
    context's own runs."""
    pooled = _pooled_sources(ctx)
    sources: list[Any] = pooled if pooled is not None else [ctx]
    mazes = mazes_of(ctx)
    fig, axes = figure(len(mazes), len(RHOS), width=3.0, height=2.3)  # columns: mazes; rows: ρ
    for j, maze in enumerate(mazes):
        ns: set[int] = set()
        for i, rho in enumerate(RHOS.values()):
            ax = axes[i, j]
            horizon = compute_horizon(rho, ctx.budget)
            for method in ARMS:
                parts = [arm_values(src.followed(method, maze), lambda r, b, rho=rho: compute_to_solve(r, rho, b), src.budget)
                         for src in sources]  # fmt: skip
                x = np.concatenate([p[0] for p in parts])
                event = np.concatenate([p[1] for p in parts])
                keep = ~np.isnan(x)
                if not keep.any():
                    continue
                t, p = survival.km(x[keep], ~event[keep]).steps()
                ns.add(int(keep.sum()))
                ax.plot(np.maximum(t / horizon, 1e-4), 1 - p, drawstyle="steps-post", color=METHOD_COLORS[method],
                        lw=1.1, label=METHOD_LABELS[method])  # fmt: skip
            ax.set_xscale("log")
            ax.set(xlabel=f"compute / horizon (ρ = {rho:g}, log)", ylabel="P(not solved)", ylim=(-0.02, 1.02),
                   xlim=(1e-4, 1))  # fmt: skip
        if ns:  # the seeds per arm in the maze's title, the one legend beside the panels (covering no curve)
            axes[0, j].set_title(f"{maze}, n = {'-'.join(map(str, sorted({min(ns), max(ns)})))} per arm", fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        axes[0, -1].legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    where = "the pooled powered sets (data/)" if pooled is not None else f"the {ctx.protocol.name} scale"
    fig.suptitle(f"Kaplan-Meier curves of the compute to solve, every arm followed to the horizon: {where}", fontsize=9)
    if pooled is None:
        return ctx.savefig(fig, "primary_survival")
    from paper_repro.plotting import save

    return save(fig, ctx.figures_dir / "primary_survival", summary="data/powered.csv.gz, data/powered_b.csv.gz")


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
