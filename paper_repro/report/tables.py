"""Rendering results for people: the console lines of measurements and the markdown verdict table
(the generated blocks of REPRODUCE.md and README.md are :mod:`paper_repro.report.blocks`,
which reads this module; this module reads nothing of it)."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

from paper_repro.study.claims import CLAIMS, Claim, Measurement

__all__ = [
    "format_value",
    "print_measurements",
    "verdict_table",
]

#: the markers of REPRODUCE.md's verdict table (the ``verdicts`` block of :mod:`~paper_repro.report.runs`)


def format_value(claim: Claim, v: Any, digits: int = 4) -> str:
    """A number in its claim's unit (fractions of ``%`` claims as percentages), '–' if missing."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if claim.unit == "%":
            return f"{100 * v:+.{max(digits - 3, 1)}f} %"
        return f"{v:.{digits}g}"
    return str(v)


def _paper(claim: Claim) -> str:
    if claim.unit == "%" and isinstance(claim.paper, (int, float)):
        return format_value(claim, claim.paper, digits=5)
    return claim.paper_text or str(claim.paper)


def print_measurements(measurements: Sequence[Measurement], out: Any = None) -> None:
    """One line per claim: the paper's value and ours (with its CI) in the same unit, and the verdict
    (``out``: the standard output at the time of the call, not of the import)."""
    out = sys.stdout if out is None else out
    for m in measurements:
        c = CLAIMS[m.claim]
        ours = format_value(c, m.ours, digits=5)
        ci = f" [{format_value(c, m.ci_low)}, {format_value(c, m.ci_high)}]" if m.ci_low is not None else ""
        print(f"{m.claim:22s} paper {_paper(c):>14}  ours {ours}{ci}  n={m.n}  -> {m.verdict}", file=out)


def verdict_table(summary: dict[str, Any], keep: Any = None) -> str:
    """The markdown verdict table of a ``reproduce`` summary, with its provenance line: every claim
    (or those ``keep(claim_id)`` accepts), its rule's verdict and its interval labels."""
    rows = [
        f"Scale `{summary['scale']}`, seeds {_seed_text(summary['seeds'])}, code `{summary['code_version']}`, "
        f"claims registry `{summary.get('claims_registry')}`, "
        f"git `{summary['provenance'].get('git_revision')}`, {summary['provenance'].get('date_utc', '')[:10]}, "
        f"total {summary['total_wall_time_s'] / 60:.1f} min.",
        "",
        "| claim | paper | ours | 95 % CI | n | verdict | direction | size |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for cid, m in summary["claims"].items():
        if cid not in CLAIMS or (keep is not None and not keep(cid)):
            continue
        c = CLAIMS[cid]
        ci = (
            f"[{format_value(c, m['ci_low'])}, {format_value(c, m['ci_high'])}]"
            if m["ci_low"] is not None
            else ""
        )
        paper = m["paper_text"] or str(m["paper"])
        labels = f"{m.get('direction') or ''} | {m.get('size') or m.get('equivalence') or ''}"
        rows.append(
            f"| `{cid}` | {paper} | {format_value(c, m['ours'])} | {ci} | {m['n'] or ''} | {m['verdict']} | {labels} |"
        )
    return "\n".join(rows)


def _seed_text(seeds: Sequence[int]) -> str:
    s = list(seeds)
    return f"{s[0]}–{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))
