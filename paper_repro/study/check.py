"""``check``: compare a reproduction's summary with committed expectations, claim by claim, within
the check tolerances the claims registry declares (``Claim.check_tol``, ``TIMING_NOISE``,
``COUNT_KEYS``), and the package versions a summary recorded with the committed lock's."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from paper_repro.core.paths import REPO_ROOT
from paper_repro.study.claims import CLAIMS, COUNT_KEYS, TIMING_NOISE

__all__ = ["LOCK", "check_summary", "load_summary", "lock_difference", "lock_versions"]

#: The exact, hashed versions the sessions install (``nox -s lock`` regenerates it). Only in a
#: checkout: after a plain ``pip install .`` it does not exist and the comparison is skipped.
LOCK: Path = REPO_ROOT / "requirements" / "lock-py311-linux-x86_64.txt"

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


def check_summary(
    summary: dict[str, Any], expected: dict[str, Any], *, timing: str = "strict"
) -> list[tuple[str, bool, str]]:
    """Per expected claim: (id, passed, reason).

    ``timing="strict"``: every claim's verdict must match and its number lie within the check
    tolerance of the expected number. ``timing="counts"`` (CI's quick check): the same for every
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
        m = got.get(cid)
        if m is None:
            out.append((cid, False, "missing from the summary"))
            continue
        reasons = []
        loose = timing == "counts" and CLAIMS[cid].timing
        if loose:
            mine, theirs = _counts(m.get("details")), _counts(exp.get("details"))
            for key in sorted(set(mine) | set(theirs)):
                if not _same(mine.get(key), theirs.get(key)):
                    reasons.append(f"count {key}: {mine.get(key)!r} != expected {theirs.get(key)!r}")
        elif m["verdict"] != exp["verdict"]:
            reasons.append(f"verdict {m['verdict']!r} != expected {exp['verdict']!r}")
        a, b = m["ours"], exp["ours"]
        note = ""
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            ok, tol = _within(cid, a, b, loose)
            if not ok and loose:  # a wall-clock number: noted, not failed (its counts decide)
                note = f" (note: the wall-clock number moved beyond TIMING_NOISE {tol})"
            elif not ok:
                reasons.append(f"ours {a:.4g} is not within tolerance {tol} of expected {b:.4g}")
        elif a != b and not (a is None and b is None):
            reasons.append(f"ours {a!r} != expected {b!r}")
        out.append((cid, not reasons, "; ".join(reasons) or f"{_fmt(a)} ~ {_fmt(b)}{note}"))
    return out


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
