"""What every generated block shares: the types of a block, reading the committed files, and
numbers, intervals, machines and revisions as the documents write them."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: the documents whose generated blocks :func:`regenerate` rewrites
DOCUMENTS = ("REPRODUCE.md", "README.md", "docs/verdicts.md", "docs/profile.md", "docs/artifact.md")

#: what ``expectations/bench.json`` is read as (``python -m paper_repro.bench --json`` writes it)
BENCH_SHAPE = {
    "maze": "10x10",
    "steps": 20000,
    "reps": 5,
    "steps_per_s": {"compiled": [0.0], "numpy": [0.0], "sb3": [0.0]},
    "steps_per_s_with_checks": {"compiled": [0.0], "numpy": [0.0]},
    "peak_rss_mib": {"compiled": 0.0, "numpy": 0.0, "sb3": 0.0},
    "compile_s": {"cold": 0.0, "cached": 0.0},
    "provenance": {"git_revision": "…", "date_utc": "…", "machine": {"processor": "…", "cpu_count": 2}},
}

#: The pooled answer and the two seed sets it pools (the primary answer's files).
POOLED, SET_A, SET_B = (
    "expectations/powered_pooled.json",
    "expectations/powered.json",
    "expectations/powered_b.json",
)

MARKER = re.compile(
    r"<!-- BEGIN GENERATED (?P<key>[\w.-]+(?: [\w.-]+)*) -->\n(?P<body>.*?)<!-- END GENERATED (?P=key) -->",
    re.S,
)


class UnknownBlock(ValueError):
    """A marker names a block :data:`BLOCKS` does not have."""


@dataclass(frozen=True)
class Block:
    render: Callable[[Path, str | None], str]
    sources: tuple[str, ...]
    """The committed files the block reads (``{arg}`` is the marker's argument)."""


# -- reading and formatting -----------------------------------------------------------------------
def _load(root: Path, name: str) -> dict[str, Any] | None:
    path = root / name
    return json.loads(path.read_text()) if path.is_file() else None


def _missing(name: str, what: str) -> str:
    return (
        f"*{what}: `{name}` is not committed yet; `python -m paper_repro report` fills this in once it is.*"
    )


def _is_pct(cid: str, m: dict[str, Any]) -> bool:
    from paper_repro.study.claims import CLAIMS

    if cid in CLAIMS:
        return CLAIMS[cid].unit == "%"
    return m.get("unit") == "%" or str(m.get("paper_text") or "").rstrip().endswith("%")


def _num(v: Any, pct: bool, digits: int = 0) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return "–"
    if pct:
        return f"{100 * v:+.{digits}f} %"
    return f"{v:.3g}"


def _ci(m: dict[str, Any], pct: bool, digits: int = 0) -> str:
    """``ours [lo, hi]`` (percent points without the unit inside the brackets)."""
    ours = _num(m.get("ours"), pct, digits)
    lo, hi = m.get("ci_low"), m.get("ci_high")
    if lo is None or hi is None:
        return ours
    if pct:
        return f"{ours} [{100 * lo:+.{digits}f}, {100 * hi:+.{digits}f}]"
    return f"{ours} [{lo:.3g}, {hi:.3g}]"


def _paper(cid: str, m: dict[str, Any]) -> str:
    text = m.get("paper_text")
    if text:
        return str(text)
    paper = m.get("paper")
    return _num(paper, _is_pct(cid, m), 2) if isinstance(paper, (int, float)) else str(paper or "")


def _minutes(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


def _machine(prov: dict[str, Any]) -> str:
    mach = prov.get("machine") or {}
    return f"{mach.get('processor') or mach.get('machine') or '?'}, {mach.get('cpu_count', '?')} cores"


def _rev(prov: dict[str, Any]) -> str:
    rev = prov.get("git_revision") or "?"
    return f"`{rev[:7]}`" + (" with uncommitted changes" if rev.endswith("-dirty") else "")


def _when(prov: dict[str, Any]) -> str:
    return f"{(prov.get('date_utc') or '')[:10]}, git {_rev(prov)}"
