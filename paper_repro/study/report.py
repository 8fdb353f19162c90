"""Rendering results for people: the console lines of measurements, the markdown verdict table,
and the generated blocks of REPRODUCE.md and README.md (:func:`regenerate`; the blocks themselves
are :mod:`paper_repro.study.report_blocks`)."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from paper_repro.core.paths import REPO_ROOT
from paper_repro.study.claims import CLAIMS, Claim, Measurement

__all__ = [
    "cmd_report",
    "format_value",
    "print_measurements",
    "regenerate",
    "verdict_table",
]

#: the markers of REPRODUCE.md's verdict table (the ``verdicts`` block of :mod:`~paper_repro.study.report_blocks`)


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


def print_measurements(measurements: Sequence[Measurement], out: Any = sys.stdout) -> None:
    """One line per claim: the paper's value and ours (with its CI) in the same unit, and the verdict."""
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


def regenerate(root: Path | str = REPO_ROOT, *, check: bool = False) -> list[Path]:
    """Rebuild every generated block of REPRODUCE.md and README.md under ``root`` from committed
    files only (``expectations/*.json``, ``docs/ambiguities.md``, the figures' metadata, the lock);
    no stored runs, no training. Returns the files that changed (with ``check``: that would change,
    nothing written). ``reproduce`` and ``figures`` call it at the end."""
    from paper_repro.study.report_blocks import regenerate as _regenerate

    return _regenerate(Path(root), check=check)


def cmd_report(args: Any) -> int:
    """``python -m paper_repro report [--check]``: exit 0, or with ``--check`` 1 if a block is stale."""
    root = Path(args.root)
    changed = regenerate(root, check=args.check)
    for path in changed:
        rel = path.relative_to(root) if path.is_relative_to(root) else path
        print(f"{'stale' if args.check else 'rewrote'}: {rel}")
    if not changed:
        print("every generated block is up to date")
    return 1 if (args.check and changed) else 0
