"""Does the modelled training time predict the measured one? (not in the paper)

Modelled time = Σ count × unit cost (``paper_repro.stats.cost_model``, unit costs measured one by one by
``python -m paper_repro calibrate-costs``). Over every run of the reproduction it is compared with
the measured training wall time: R² (of measured against modelled, no fitting: the model has no free
parameter), the least-squares line of measured on modelled seconds (``scipy.stats.linregress``:
slope 1 and intercept 0 where the model is right; a slope below 1 where the unit costs, measured
each alone in a loop, over-predict the clock), the median absolute relative error, and the five
worst runs. What the model yields is a cost-weighted count (Σ count × µs per unit), not a time
measured on a clock. The verdicts that CI checks
read the modelled time, so this is what says how far they can be trusted as statements about time.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as sps

from paper_repro.plotting import METHOD_COLORS, METHOD_LABELS, figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "cost_model"
CLAIMS: list[str] = []


def pairs(ctx: Context) -> list[dict[str, Any]]:
    """One row per run the reproduction declares (``plan.reproduction_runs``: calibration,
    matching and evaluation runs; not the runs an experiment loads beyond them, whose presence
    would depend on which experiments ran before in the same process): label, method, measured
    and modelled seconds."""
    from paper_repro.study.plan import reproduction_runs

    rows = []
    for spec, r in ctx.run(reproduction_runs(ctx)).items():
        rows.append({"run": spec.label, "method": r.config.method, "maze": r.config.maze.size,
                     "measured_s": float(r.counters["wall_time_s"]), "modelled_s": ctx.modelled(r, "end")})  # fmt: skip
    return rows


def fit(rows: list[dict[str, Any]]) -> dict[str, Any]:
    y = np.array([r["measured_s"] for r in rows])
    f = np.array([r["modelled_s"] for r in rows])
    rel = (f - y) / y
    r2 = 1.0 - float(np.sum((y - f) ** 2)) / float(np.sum((y - y.mean()) ** 2))
    worst = sorted(range(len(rows)), key=lambda i: -abs(rel[i]))[:5]
    line = sps.linregress(f, y)
    return {
        "n_runs": len(rows),
        "r2": r2,
        "slope": float(line.slope),
        "intercept_s": float(line.intercept),
        "median_abs_rel_error": float(np.median(np.abs(rel))),
        "median_rel_error": float(np.median(rel)),
        "total_measured_s": float(y.sum()),
        "total_modelled_s": float(f.sum()),
        "worst": [{**rows[i], "rel_error": float(rel[i])} for i in worst],
    }


def measure(ctx: Context) -> list[Measurement]:
    return []


def report(ctx: Context) -> dict[str, Any]:
    return {**fit(pairs(ctx)), "unit_costs": ctx.unit_costs.source}


def draw(ctx: Context) -> list[Path]:
    rows = pairs(ctx)
    f = fit(rows)
    fig, axes = figure(1, 1, width=4.0, height=3.4)
    ax = axes[0, 0]
    for method, color in METHOD_COLORS.items():
        sel = [r for r in rows if r["method"] == method]
        if sel:
            ax.loglog([r["modelled_s"] for r in sel], [r["measured_s"] for r in sel], ".", ms=3, color=color,
                      alpha=0.6, label=METHOD_LABELS[method])  # fmt: skip
    lo = min(min(r["modelled_s"], r["measured_s"]) for r in rows)
    hi = max(max(r["modelled_s"], r["measured_s"]) for r in rows)
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.6)
    ax.set(xlabel="modelled training s (Σ count × unit cost)", ylabel="measured training s",
           title=f"cost model: R² = {f['r2']:.3f},\nmedian |rel. error| = {100 * f['median_abs_rel_error']:.1f} %")  # fmt: skip
    ax.legend(fontsize=7, title="line: measured = modelled", title_fontsize=7)
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
