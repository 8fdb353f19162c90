"""One picture of every measured claim: the paper's value against our estimate and its 95 % CI, on
the full scale (seeds 0-9) and on the two powered seed sets, drawn from the committed summaries
(``expectations/full.json``, ``powered.json``, ``powered_b.json``; a missing one is left out).

Shown: every secondary claim with a number and a CI, training-time claims on their modelled
reading, each row named by what it claims; one panel per unit (percentages as percentages), the
paper's claims apart from the controls that are not in the paper. A second picture, ``primary_forest``, shows the primary claims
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
#: the pooled powered sets: the primary claims' answer (drawn larger, last in each row)
POOLED = "pooled A + B (the answer)"
PRIMARY_SETS = {**SETS, POOLED: "powered_pooled.json"}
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
    return paths + _primary_forest(ctx, summaries(PRIMARY_SETS))


_METHODS = {"lazy": "lazy", "norep": "no repetition", "combined": "combined"}
_FAMILIES = {
    "compute.rho2": "equal compute, ρ = 2", "compute.rho32": "equal compute, ρ = 32",
    "episodes300.rho2": "300 episodes, ρ = 2", "updates": "updates to solve", "env_steps": "env steps to solve",
    "no_loss300": "success after 300 episodes", "no_loss_h": "success at equal compute",
}  # fmt: skip
_MAZE_WORDS = {"10": "10×10", "15": "15×15", "20": "20×20", "mean": "mean"}


def row_label(cid: str) -> str:
    """A primary claim's row as a reader says it: "lazy, equal compute, ρ = 2" (and the maze)."""
    parts = cid.removeprefix("primary.").split(".")
    maze, method, family = parts[-1], parts[-2], ".".join(parts[:-2])
    where = "" if maze == "mean" else f", {_MAZE_WORDS[maze]}"
    return f"{_METHODS[method]}, {_FAMILIES[family]}{where}"


def _primary_forest(ctx: Context, data: dict[str, dict[str, Any]]) -> list[Path]:
    """The primary claims in two panels: the changes in % (averages over the mazes) and the no-loss
    claims in success points, per maze (the margin of A57 dashed)."""
    pct = [c for c in REGISTRY if REGISTRY[c].primary and REGISTRY[c].family not in ("no_loss300", "no_loss_h")
           and c.endswith(".mean") and any(c in d for d in data.values())]  # fmt: skip
    pts = [c for c in REGISTRY if REGISTRY[c].family in ("no_loss300", "no_loss_h") and any(c in d for d in data.values())]
    fig, axes = figure(2, 1, width=5.5, height=0.2 * max(len(pct), len(pts)) + 1.4)  # two panels side by side
    _rows(axes[0, 0], data, pct)
    axes[0, 0].set(xlabel="change vs traditional, % (95 % CI)\nblack tick: the paper",
                   title="the primary changes, averages over the mazes")  # fmt: skip
    _rows(axes[0, 1], data, pts)  # success points: differences of shares, in %
    axes[0, 1].axvline(-10.0, color="k", lw=0.6, ls="--")
    axes[0, 1].set(xlabel="success, method − traditional, points (95 % CI)\ndashed: the no-loss margin",
                   title="no performance loss, per maze")  # fmt: skip
    for ax, ids in ((axes[0, 0], pct), (axes[0, 1], pts)):
        ax.set_yticks(range(len(ids)), [row_label(c) for c in ids], fontsize=6)
        ax.invert_yaxis()
    if pct or pts:  # right of the panels, covering no interval
        src = axes[0, 0] if pct else axes[0, 1]
        axes[0, 1].legend(*src.get_legend_handles_labels(), fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return ctx.savefig(fig, "primary_forest")


def _unit_scale(cid: str) -> float:
    """Percent claims drawn in %, the others in their own unit."""
    return 100.0 if REGISTRY[cid].unit == "%" else 1.0


def _rows(ax: Any, data: dict[str, dict[str, Any]], ids: list[str], scale: Any = _unit_scale) -> None:
    """Each set's estimate and 95 % CI per claim (row i), the sets offset, the paper's value a black
    tick; ``scale(cid)`` converts a claim's numbers to the axis."""
    for k, (label, claims) in enumerate(data.items()):
        for i, cid in enumerate(ids):
            m = claims.get(cid)
            if m is None or m["ours"] is None or m["ci_low"] is None:
                continue
            y = i + (k - (len(data) - 1) / 2) * 0.2
            x, lo, hi = (scale(cid) * m[key] for key in ("ours", "ci_low", "ci_high"))
            big = label == POOLED
            ax.errorbar(x, y, xerr=[[x - lo], [hi - x]], fmt="D" if big else "o", ms=3.5 if big else 2.5, color=COLORS[k],
                        lw=1.4 if big else 0.8, capsize=1.5, label=label if i == 0 else None)  # fmt: skip
    for i, cid in enumerate(ids):
        p = REGISTRY[cid].paper
        if isinstance(p, (int, float)):
            ax.plot(scale(cid) * p, i, "k|", ms=9, mew=1.5)
    ax.axvline(0, color="k", lw=0.5)


_UNIT_WORDS = {"%": "%", "": "the claim's own unit"}


def claim_label(cid: str) -> str:
    """A secondary claim's row as the registry says what it claims, without the reading every
    time claim shares (the panel's axis names it)."""
    return REGISTRY[cid].what.replace(" (modelled training seconds)", "")


def panels(ids: list[str]) -> list[tuple[str, str, list[str]]]:
    """(title, unit, claim ids) per panel: one unit per axis, the paper's claims apart from the
    fixed-N controls (not in the paper); the registry's order within a panel."""
    out: dict[tuple[str, str], list[str]] = {}
    for cid in ids:
        group = "fixed-N controls (not in the paper)" if cid.startswith("ctrl.") else "the paper's claims"
        out.setdefault((group, REGISTRY[cid].unit), []).append(cid)
    return [(group, unit, rows) for (group, unit), rows in out.items()]


def _forest(ctx: Context, data: dict[str, dict[str, Any]], ids: list[str], title: str, name: str) -> list[Path]:
    shown_panels = panels(ids) or [(title, "%", [])]
    heights = [0.19 * len(p[2]) + 1.1 for p in shown_panels]  # panels one above the other, a row's height each
    fig, axes = figure(1, len(shown_panels), width=9.5, height=sum(heights) / len(heights),
                       gridspec_kw={"height_ratios": heights})  # fmt: skip
    for ax, (group, unit, rows) in zip(axes[:, 0], shown_panels, strict=True):
        _rows(ax, data, rows)
        ax.set_yticks(range(len(rows)), [claim_label(c) for c in rows], fontsize=6)
        ax.invert_yaxis()
        ax.set(xlabel=f"our estimate, {_UNIT_WORDS.get(unit, unit)} (95 % CI)\nblack tick: the paper; time: modelled s",
               title=group)  # fmt: skip
    if ids:
        axes[0, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle(title, fontsize=10)
    return ctx.savefig(fig, name)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
