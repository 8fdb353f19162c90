"""One picture of every measured claim: the paper's value against our estimate and its 95 % CI, on
the full scale (seeds 0-9) and on the two powered seed sets, drawn from the committed summaries
(``expectations/full.json``, ``powered.json``, ``powered_b.json``; a missing one is left out).

Shown: every secondary claim with a number and a CI, training-time claims on their modelled
reading; percentages as percentages. A second picture, ``primary_forest``, shows the primary claims
(averages over the mazes) on both seed sets and pooled (``powered_pooled.json``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from paper_repro.core.paths import EXPECTATIONS
from paper_repro.plotting import figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import CLAIMS as REGISTRY
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "claims_forest"
CLAIMS: list[str] = []
SETS = {"full, seeds 0-9": "full.json", "powered, set A": "powered.json", "powered, set B": "powered_b.json"}
PRIMARY_SETS = {**SETS, "pooled A + B": "powered_pooled.json"}
COLORS = ("#4c72b0", "#dd8452", "#55a868", "#222222")


def shown(cid: str) -> bool:
    """Claims with a CI, on their verdict reading: the modelled time for the time claims."""
    c = REGISTRY[cid]
    if c.primary:
        return False
    if c.rule not in ("effect", "value", "superiority", "ci_below_zero") or cid.endswith(".rmst"):
        return False
    return not (c.rule == "effect" and f"{cid}.modelled" in REGISTRY)


def summaries(sets: dict[str, str] = SETS) -> dict[str, dict[str, Any]]:
    out = {}
    for label, name in sets.items():
        path = EXPECTATIONS / name
        if path.is_file():
            out[label] = json.loads(path.read_text())["claims"]
    return out


def measure(ctx: Context) -> list[Measurement]:
    return []


def draw(ctx: Context) -> list[Path]:
    data = summaries()
    ids = [cid for cid in REGISTRY if shown(cid) and any(cid in d for d in data.values())]
    paths = _forest(ctx, data, ids, "every measured claim (secondary)", NAME)
    primary = summaries(PRIMARY_SETS)
    pids = [c for c in REGISTRY if REGISTRY[c].primary and c.endswith(".mean") and any(c in d for d in primary.values())]
    return paths + _forest(ctx, primary, pids, "the primary claims, averages over the mazes", "primary_forest")


def _forest(ctx: Context, data: dict[str, dict[str, Any]], ids: list[str], title: str, name: str) -> list[Path]:
    fig, axes = figure(1, 1, width=7.0, height=0.22 * len(ids) + 1.2)
    ax = axes[0, 0]
    for k, (label, claims) in enumerate(data.items()):
        for i, cid in enumerate(ids):
            m = claims.get(cid)
            if m is None or m["ours"] is None or m["ci_low"] is None:
                continue
            scale = 100.0 if REGISTRY[cid].unit == "%" else 1.0
            y = i + (k - (len(data) - 1) / 2) * 0.2
            x, lo, hi = (scale * m[key] for key in ("ours", "ci_low", "ci_high"))
            ax.errorbar(x, y, xerr=[[x - lo], [hi - x]], fmt="o", ms=2.5, color=COLORS[k], lw=0.8, capsize=1.5,
                        label=label if i == 0 else None)  # fmt: skip
    for i, cid in enumerate(ids):
        p = REGISTRY[cid].paper
        if isinstance(p, (int, float)):
            ax.plot(100.0 * p if REGISTRY[cid].unit == "%" else p, i, "k|", ms=9, mew=1.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_yticks(range(len(ids)), ids, fontsize=6)
    ax.invert_yaxis()
    ax.set(xlabel="our estimate, 95 % CI (%, or the claim's unit); black tick: the paper", title=title)
    if ids:
        ax.legend(fontsize=7, loc="lower right")
    return ctx.savefig(fig, name)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
