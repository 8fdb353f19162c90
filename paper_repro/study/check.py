"""``check``: compare a reproduction's summary with committed expectations, claim by claim, within
the check tolerances the claims registry declares (``Claim.check_tol``, ``TIMING_NOISE``,
``COUNT_KEYS``), and the package versions a summary recorded with the committed lock's.

The reference is by default the committed summary of the summary's scale
(:func:`committed_reference`: ``expectations/<scale>.json``, which ``reproduce`` rewrites only with
``--update-expectations``); :func:`compare` gives one :class:`ClaimCheck` per expected claim, the
rows of the command's table, and :func:`check_summary` the same verdicts as (id, passed, reason).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from paper_repro.core.paths import EXPECTATIONS, REPO_ROOT
from paper_repro.study.claims import CLAIMS, COUNT_KEYS, TIMING_NOISE

__all__ = [
    "COMMITTED_SUMMARIES",
    "LOCK",
    "ClaimCheck",
    "check_summary",
    "check_table",
    "committed_reference",
    "compare",
    "load_summary",
    "lock_difference",
    "lock_versions",
]

#: The exact, hashed versions the sessions install (``nox -s lock`` regenerates it). Only in a
#: checkout: after a plain ``pip install .`` it does not exist and the comparison is skipped.
LOCK: Path = REPO_ROOT / "requirements" / "lock-py311-linux-x86_64.txt"

#: The scales whose summary on their own seeds is committed, and where under ``expectations/``: the
#: reference :func:`committed_reference` picks for a summary of that scale.
#: ``context.committed_summary`` says whether a protocol is one (``reproduce --update-expectations``
#: writes it there). Here, not in ``context``, so that ``check`` imports no learner.
COMMITTED_SUMMARIES: dict[str, str] = {
    "full": "full.json",
    "quick": "quick.json",
    "powered": "powered.json",
    "powered_b": "powered_b.json",
}

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(?:\[[^\]]*\])?\s*==\s*([^\s;\\]+)")


def _counts(obj: Any, path: str = "") -> dict[str, Any]:
    """Every COUNT_KEYS value anywhere in a claim's details, keyed by its path."""
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            p = f"{path}.{k}" if path else str(k)
            if k in COUNT_KEYS and not isinstance(v, (dict, list)):
                out[p] = v
            else:
                out.update(_counts(v, p))
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def _within(cid: str, a: float, b: float, loose: bool) -> tuple[bool, float | None]:
    c = CLAIMS[cid]
    tol = TIMING_NOISE if loose else (c.check_tol if c.check_tol is not None else c.tolerance)
    if c.rule == "ratio":
        assert tol is not None
        return (b != 0 and a / b <= tol and b / a <= tol if a and b else a == b), tol
    if tol is None:
        return a == b, tol
    return abs(a - b) <= (tol * abs(b) if c.check_relative else tol), tol


@dataclass(frozen=True)
class ClaimCheck:
    """One expected claim compared: the committed and the reproduced number, the tolerance as
    shown (:func:`tolerance_text`), whether the number lies within it (None: not a number, compared
    for equality), whether the claim passes, and why (or, if it passes, the two numbers)."""

    claim: str
    committed: Any
    reproduced: Any
    tolerance: str
    within: bool | None
    passed: bool
    reason: str
    noted: bool = False
    """A wall-clock number that moved beyond ``TIMING_NOISE`` under ``timing="counts"``: shown, not failed."""


def tolerance_text(cid: str, loose: bool) -> str:
    """The tolerance :func:`_within` applies to claim ``cid``, as the table shows it."""
    c = CLAIMS[cid]
    tol = TIMING_NOISE if loose else (c.check_tol if c.check_tol is not None else c.tolerance)
    if tol is None:
        return "exact"
    if c.rule == "ratio":
        return f"×{tol:g}"
    return f"±{100 * tol:g} %" if c.check_relative else f"±{tol:g}"


def compare(summary: dict[str, Any], expected: dict[str, Any], *, timing: str = "strict") -> list[ClaimCheck]:
    """Per expected claim, a :class:`ClaimCheck`.

    ``timing="strict"``: every claim's verdict must match and its number lie within the check
    tolerance of the expected number. ``timing="counts"`` (``check``'s default): the same for every
    claim computed from deterministic runs; for a wall-time claim (``Claim.timing``), the
    deterministic counts behind it (success rates, updates, env steps) must match exactly; its
    number is shown beside the expected one, with a note where it moved beyond ``TIMING_NOISE``,
    and neither it nor its verdict decides the check (wall time on a shared 2-core machine moves
    them; see REPRODUCE.md, "Changes made after measuring").
    """
    if timing not in ("strict", "counts"):
        raise ValueError(f"unknown timing mode {timing!r}")
    out = []
    got = summary.get("claims", {})
    for cid, exp in expected.get("claims", {}).items():
        loose = timing == "counts" and CLAIMS[cid].timing
        m = got.get(cid)
        if m is None:
            out.append(ClaimCheck(cid, exp.get("ours"), None, tolerance_text(cid, loose), None, False,
                                  "missing from the summary"))  # fmt: skip
            continue
        reasons = []
        if loose:
            mine, theirs = _counts(m.get("details")), _counts(exp.get("details"))
            for key in sorted(set(mine) | set(theirs)):
                if not _same(mine.get(key), theirs.get(key)):
                    reasons.append(f"count {key}: {mine.get(key)!r} != expected {theirs.get(key)!r}")
        elif m["verdict"] != exp["verdict"]:
            reasons.append(f"verdict {m['verdict']!r} != expected {exp['verdict']!r}")
        a, b = m["ours"], exp["ours"]
        note, within = "", None
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            within, tol = _within(cid, a, b, loose)
            if not within and loose:  # a wall-clock number: noted, not failed (its counts decide)
                note = f" (note: the wall-clock number moved beyond TIMING_NOISE {tol})"
            elif not within:
                reasons.append(f"ours {a:.4g} is not within tolerance {tol} of expected {b:.4g}")
        else:
            within = a == b or (a is None and b is None)
            if not within:
                reasons.append(f"ours {a!r} != expected {b!r}")
        reason = "; ".join(reasons) or f"{_fmt(a)} ~ {_fmt(b)}{note}"
        out.append(ClaimCheck(cid, b, a, tolerance_text(cid, loose), within, not reasons, reason, bool(note)))
    return out


def check_summary(
    summary: dict[str, Any], expected: dict[str, Any], *, timing: str = "strict"
) -> list[tuple[str, bool, str]]:
    """Per expected claim: (id, passed, reason), as :func:`compare` decides them."""
    return [(c.claim, c.passed, c.reason) for c in compare(summary, expected, timing=timing)]


def check_table(rows: list[ClaimCheck]) -> list[str]:
    """The lines of ``check``'s table: per claim the committed and the reproduced number, the
    tolerance and whether the number is within it, PASS or FAIL; then the reason of each failure."""
    def cell(v: Any) -> str:
        return "–" if v is None else _fmt(v)

    def within(c: ClaimCheck) -> str:
        if c.noted:
            return "no (noted)"
        return "–" if c.within is None else "yes" if c.within else "no"

    table = [("", "claim", "committed", "reproduced", "tolerance", "within")]
    table += [("PASS" if c.passed else "FAIL", c.claim, cell(c.committed), cell(c.reproduced), c.tolerance,
               within(c)) for c in rows]  # fmt: skip
    widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
    lines = ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)).rstrip() for r in table]
    lines += [f"FAIL  {c.claim}: {c.reason}" for c in rows if not c.passed]
    lines += [f"note  {c.claim}: {c.reason}" for c in rows if c.passed and c.noted]
    return lines


def committed_reference(summary: dict[str, Any], root: Path | None = None) -> Path:
    """The committed summary ``summary`` is checked against by default: ``expectations/<scale>.json``
    of its scale (:data:`COMMITTED_SUMMARIES`). ``ValueError`` (one line) if its scale has none,
    the file is not there (a plain ``pip install .`` has no ``expectations/``), or the summary ran
    other seeds, calibration seeds or mazes than the committed one. ``root``: default ``expectations/``."""
    scale = summary.get("scale")
    name = COMMITTED_SUMMARIES.get(scale) if isinstance(scale, str) else None
    if name is None:
        raise ValueError(
            f"no committed reference for scale {scale!r} (committed: {', '.join(COMMITTED_SUMMARIES)}): "
            "pass --expected"
        )
    path = Path(EXPECTATIONS if root is None else root) / name
    if not path.is_file():
        raise ValueError(f"no committed reference {path} (expectations/ is in the repository checkout): pass --expected")
    reference = load_summary(path)
    for key in ("seeds", "calibration_seeds", "mazes"):
        if key in summary and key in reference and summary[key] != reference[key]:
            raise ValueError(
                f"the summary's {key.replace('_', ' ')} differ from the committed {path.name}'s: "
                "it is not that protocol; pass --expected"
            )
    return path


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def load_summary(path: Path) -> dict[str, Any]:
    """A summary or expectations file; ``ValueError`` (one line) if it cannot be read."""
    try:
        if path.stat().st_size > 16 * 2**20:
            raise ValueError("file too large")
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"cannot read {path}: {e}") from None


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def lock_versions(text: str) -> dict[str, str]:
    """``{canonical name: version}`` of every ``name==version`` line of a requirements lock."""
    out = {}
    for line in text.splitlines():
        m = _PIN.match(line)
        if m:
            out[_canonical(m.group(1))] = m.group(2)
    return out


def lock_difference(packages: dict[str, str | None], locked: dict[str, str]) -> str | None:
    """One line naming each package of ``packages`` (a summary's ``provenance.packages``) whose
    version is not the lock's, e.g. ``versions differ from the lock: numpy 2.4.6 (lock 2.3.1)``;
    None when every package both name agrees. A package recorded as not installed (None) differs."""
    diffs = []
    for name, version in packages.items():
        want = locked.get(_canonical(name))
        if want is not None and version != want:
            diffs.append(f"{name} {version if version is not None else 'not installed'} (lock {want})")
    return "versions differ from the lock: " + ", ".join(diffs) if diffs else None
