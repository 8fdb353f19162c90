"""Power as code: how many seeds each primary claim needs (not in the paper).

Run on a pilot (the full scale's 10 seeds per maze) with the primary endpoints, it reads every
per-maze primary claim's CI and sizes the seeds per maze that would make it settle, assuming the
CI's half-width shrinks as 1 / sqrt(n): for the size labels, a 95 % CI half-width of at most
``claims.POWER_TARGET_HALF_WIDTH`` (10 points, the tolerance's scale); for the direction, a
family-level CI that clears 0. A claim needing more than ``claims.AFFORDABLE_SEEDS_PER_MAZE`` seeds
per maze is one no affordable n settles. ``pooling`` sizes the same way from both powered sets.
The powered scales' seeds (``scales.POWERED_SEEDS``) were declared before these endpoints existed;
this report says what they settle and what they leave open.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from paper_repro.experiments import primary_endpoints
from paper_repro.scripts import cli_main
from paper_repro.stats.paired import seeds_needed
from paper_repro.store.cache import write_atomic
from paper_repro.study.claims import AFFORDABLE_SEEDS_PER_MAZE as AFFORDABLE
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import POWER_TARGET_HALF_WIDTH as TARGET_HALF_WIDTH
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.scales import POWERED_SEEDS

NAME = "power"
CLAIMS: list[str] = []
_POWERED = {"10": POWERED_SEEDS["10x10"], "15": POWERED_SEEDS["15x15"], "20": POWERED_SEEDS["20x20"]}


def measure(ctx: Context) -> list[Measurement]:
    return []


def report(ctx: Context) -> dict[str, Any]:
    """Per per-maze primary claim: the pilot's n, estimate and CI half-widths, the seeds per maze
    for the size labels and for the direction, and whether the powered scale's n reaches them."""
    rows: dict[str, Any] = {}
    for m in ctx.memo("primary_measurements", lambda: primary_endpoints.measure(ctx)):
        maze = m.claim.rsplit(".", 1)[-1]
        if not m.claim.startswith("primary.") or maze == "mean" or not m.n:
            continue
        lo, hi = m.ci_low, m.ci_high
        flo, fhi = m.details.get("ci_family", (math.nan, math.nan))
        if not all(isinstance(x, float) and math.isfinite(x) for x in (lo, hi, flo, fhi, m.ours)):
            rows[m.claim] = {"n": m.n, "settles": None}
            continue
        half, fhalf = (hi - lo) / 2, (fhi - flo) / 2
        n_size = seeds_needed(m.n, half, TARGET_HALF_WIDTH) if REGISTRY[m.claim].paper is not None else None
        n_direction = seeds_needed(m.n, fhalf, abs(m.ours))
        need = max(x for x in (n_size, n_direction) if x is not None)
        rows[m.claim] = {
            "n": m.n, "estimate": m.ours, "half_width": half, "family_half_width": fhalf,
            "seeds_for_size": n_size, "seeds_for_direction": n_direction,
            "powered_seeds": _POWERED[maze], "powered_settles": need <= _POWERED[maze],
            "affordable": need <= AFFORDABLE,
        }  # fmt: skip
    return {
        "target_half_width": TARGET_HALF_WIDTH,
        "affordable_seeds_per_maze": AFFORDABLE,
        "claims": rows,
        "unaffordable": sorted(k for k, r in rows.items() if r.get("affordable") is False),
    }


def draw(ctx: Context) -> list[Path]:
    rep = report(ctx)
    lines = [
        f"Seeds per maze each primary claim needs (from this run's n; CI half-width <= {TARGET_HALF_WIDTH:g} for a "
        f"size label, a family-level CI clear of 0 for a direction). Affordable: <= {AFFORDABLE}.",
        "",
        "| claim | n | estimate | 95 % half-width | seeds for size | seeds for direction | powered n settles |",
        "|---|---|---|---|---|---|---|",
    ]
    for cid, r in rep["claims"].items():
        if r.get("estimate") is None:
            lines.append(f"| `{cid}` | {r['n']} | – | – | – | – | – |")
            continue
        size = "–" if r["seeds_for_size"] is None else f"{r['seeds_for_size']:g}"
        lines.append(
            f"| `{cid}` | {r['n']} | {100 * r['estimate']:+.1f} % | {100 * r['half_width']:.1f} | {size} | "
            f"{r['seeds_for_direction']:g} | {'yes' if r['powered_settles'] else 'no'} |"
        )
    path = ctx.figures_dir / "power.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, "\n".join(lines) + "\n")
    return [path]


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
