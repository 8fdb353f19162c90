"""The generated blocks of REPRODUCE.md and README.md: every number the documents show comes from
a committed file through one of these functions.

A block is the text between ``<!-- BEGIN GENERATED name -->`` and ``<!-- END GENERATED name -->``
(``name`` may carry one argument: ``figure fig6_lazy``). :data:`BLOCKS` maps each name to the
function that renders it and the committed files it reads (paths relative to the repository
root). :func:`regenerate` rewrites every block of :data:`DOCUMENTS` in place (atomic writes) and
returns the files that changed; ``python -m paper_repro report`` is its command line, with
``--check`` for CI. Nothing here trains or needs stored runs.

A file that may not exist yet renders as one line saying so:

* ``expectations/powered_pooled.json`` (the primary answer): ``{"claims": {id: {"primary": bool,
  "direction": str, "size": str | null, "n": int, "ours": float, "ci_low": float, "ci_high":
  float, "paper": float, ...}}}``, with ``expectations/powered.json`` / ``powered_b.json`` (sets A
  and B, the same claim ids, ``reproduce`` summaries).
* ``expectations/bench.json`` (the speed table), the shape of :data:`BENCH_SHAPE`.
"""

from __future__ import annotations

import json
import math
import re
import statistics
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "BENCH_SHAPE",
    "BLOCKS",
    "DOCUMENTS",
    "Block",
    "UnknownBlock",
    "cmd_report",
    "regenerate",
    "regenerate_text",
    "render",
]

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


# -- the primary answer ---------------------------------------------------------------------------
POOLED, SET_A, SET_B = (
    "expectations/powered_pooled.json",
    "expectations/powered.json",
    "expectations/powered_b.json",
)


def _primary(root: Path) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]] | None:
    pooled = _load(root, POOLED)
    if pooled is None:
        return None
    claims = pooled["claims"]
    primary = {cid: m for cid, m in claims.items() if m.get("primary")} or claims
    a = (_load(root, SET_A) or {}).get("claims", {})
    b = (_load(root, SET_B) or {}).get("claims", {})
    return primary, a, b


def _label(m: dict[str, Any]) -> str:
    """A primary claim's labels (``direction``, ``size``, ``equivalence``) as one phrase."""
    parts = [str(m.get("direction") or "–")]
    if m.get("size"):
        parts.append(f"size {m['size']}")
    if m.get("equivalence"):
        parts.append(str(m["equivalence"]))
    return ", ".join(parts)


_METHOD_WORDS = {"lazy": "Lazy learning", "norep": "Removing repetitions", "combined": "The two combined"}


def _phrase(claims: dict[str, Any], cid: str, paper: bool = True, unit: str = " %") -> str:
    """``ours [lo, hi] (paper ..; labels)``, in percent (``unit`` " %") or percentage points."""
    m = claims.get(cid)
    if m is None:
        return "not measured"

    def num(v: Any, inner: bool = False) -> str:  # percentage points: the unit once, outside the brackets
        return _num(v, True, 1).replace(" %", "" if inner and unit != " %" else unit)

    text = f"{num(m.get('ours'))} [{num(m.get('ci_low'), True)}, {num(m.get('ci_high'), True)}]"
    ref = f"paper {_num(m['paper'], True, 1)}; " if paper and isinstance(m.get("paper"), (int, float)) else ""
    return f"{text} ({ref}{_label(m)})"


_MAZES = {"10": "10×10", "15": "15×15", "20": "20×20", "mean": "mean"}
_INDEFINITE = ("undetermined", "borderline", "not informative", None)
_ANSWER_COLUMNS = (
    ("compute.rho2", "compute to solve, ρ = 2"),
    ("compute.rho32", "compute to solve, ρ = 32"),
    ("episodes300.rho2", "compute of 300 episodes"),
    ("no_loss300", "success after 300 episodes"),
    ("no_loss_h", "success at equal compute"),
)
_POINTS = ("no_loss300", "no_loss_h")


def _short(m: dict[str, Any] | None, points: bool) -> str:
    """``ours [lo, hi] label``: a claim's estimate, 95 % CI and its deciding label (the equivalence
    of a no-loss claim, else the direction), in bold where it says a loss."""
    if m is None:
        return "–"
    ci = _ci(m, True, 1)
    ci = ci.replace(" %", " pt") if points else ci
    label = (m.get("equivalence") or m.get("direction")) if points else m.get("direction")
    lost = label == "loss" or (not points and label == "increase") or (points and m.get("direction") == "decrease")
    text = f"{ci} {label or '–'}"
    return f"**{text}**" if lost else text


def _where(cid: str) -> str:
    prefix, mz = cid.rsplit(".", 1)
    method = prefix.rsplit(".", 1)[1]
    return f"{method} on {_MAZES.get(mz, mz)}" if mz != "mean" else f"{method} over the mazes"


def _answer_lists(c: dict[str, Any]) -> list[str]:
    """The definite losses, the definite savings, and what the data cannot tell, each one line."""
    lost, saved, untold = [], [], []
    for cid, m in c.items():
        fam = m.get("family") or ""
        if not cid.startswith("primary."):
            continue
        what = {"compute.rho2": "compute to solve (ρ = 2)", "compute.rho32": "compute to solve (ρ = 32)",
                "episodes300.rho2": "compute of 300 episodes", "updates": "updates to solve",
                "env_steps": "env steps to solve", "no_loss300": "success after 300 episodes",
                "no_loss_h": "success at equal compute"}.get(fam, fam)  # fmt: skip
        points = fam in _POINTS
        unit = " points" if points else " %"
        num = _ci(m, True, 1).replace(" %", unit)
        if points and (m.get("equivalence") == "loss" or m.get("direction") == "decrease"):
            how = {"loss": "beyond the 10-point margin",
                   "not informative": "a definite drop, in a mean over mazes where the traditional arm rarely succeeds",
                   }.get(m.get("equivalence"), "a definite drop; beyond the 10-point margin: undetermined")  # fmt: skip
            lost.append(f"{_where(cid)}, {what} {num} ({how})")
        elif not points and m.get("direction") == "increase":
            lost.append(f"{_where(cid)}, {what} {num}")
        elif not points and m.get("direction") == "decrease" and fam.startswith(("compute", "episodes")):
            saved.append(f"{_where(cid)}, {what} {num}")
        if m.get("equivalence") == "not informative" and not cid.endswith(".mean"):
            base = (m.get("details") or {}).get("success_rates", {}).get("baseline")
            share = "–" if base is None else f"{100 * base:.0f} %"
            untold.append(f"{_where(cid)}, {what} (traditional succeeds in {share} of seeds)")
        if "borderline" in (m.get("direction"), m.get("size"), m.get("equivalence")):
            mc = (m.get("details") or {}).get("monte_carlo") or {}
            untold.append(f"{_where(cid)}, {what}: borderline (the labels of {_num(mc.get('agreement'), True, 0)} "
                          f"of {mc.get('bootstrap_seeds')} bootstrap seeds agree)")  # fmt: skip
    return [
        "**Lost** (definite): " + ("; ".join(lost) if lost else "nothing") + ".",
        "**Saved** (definite): " + ("; ".join(saved) if saved else "nothing") + ".",
        "**Cannot be told here**: " + ("; ".join(untold) if untold else "nothing") + ".",
    ]


def _sensitivity_line(c: dict[str, Any]) -> str:
    """Which compute labels a secondary reading of endpoint (a) would change (A66)."""
    changed: dict[str, list[str]] = {}
    for cid, m in c.items():
        sens = (m.get("details") or {}).get("sensitivity")
        if not sens:
            continue
        for name, r in sens.items():
            lo, hi = r.get("ci_family") or (None, None)
            if lo is None or hi is None:
                continue
            label = "decrease" if hi < 0 else "increase" if lo > 0 else "undetermined"
            if label != m.get("direction"):
                changed.setdefault(name, []).append(f"{_where(cid)} ρ = {cid.split('.')[2].removeprefix('rho')} → {label}")
    if not any("sensitivity" in (m.get("details") or {}) for m in c.values()):
        return ""
    if not changed:
        return "**Horizon:** no primary compute label changes under the other readings of endpoint (a) (the sensitivity block)."
    return "**Horizon:** read with a shorter horizon or without it, these labels change (family-level CI of the reading; the sensitivity block): " + "; ".join(
        f"{name}: {', '.join(v)}" for name, v in changed.items()) + "."  # fmt: skip


def _set_thresholds(pooled: dict[str, Any]) -> str:
    """Each set's T per maze, the mean over its calibration draws (what a flip of the why may follow)."""
    parts = []
    for k, s in (pooled.get("sets") or {}).items():
        draws = ((s.get("calibration") or {}).get("draws")) or {}
        t = {m: sum(d["threshold"] for d in v) / len(v) for m, v in draws.items() if v} or (s.get("thresholds") or {})
        if t:
            parts.append(f"set {k} " + ", ".join(f"{m} {v:.3g}" for m, v in t.items()))
    return "; ".join(parts)


def _why_line(c: dict[str, Any], rep: dict[str, Any], pooled: dict[str, Any] | None = None) -> str:
    from paper_repro.study.claims import RHOS, WHY_POINTS

    def rho(r: str) -> str:
        return f"ρ = {RHOS[r]:g}"

    yoked = [f"{_MAZES.get(cid.rsplit('.', 1)[1])}, {rho(cid.split('.')[2])}: {_ci(m, True, 1)} {m.get('verdict')}"
             for cid, m in c.items() if cid.startswith("ctrl.yoked.")]  # fmt: skip
    why = [f"T × {WHY_POINTS[cid.rsplit('.', 1)[1]]:g}, {rho(cid.split('.')[1])}: {_ci(m, True, 1)} {m.get('direction')}"
           for cid, m in c.items() if cid.startswith("why.")]  # fmt: skip
    if not yoked and not why:
        return ""
    flips = [cid for cid in rep.get("hard_flips", []) if cid.startswith(("ctrl.yoked.", "why."))]
    soft = [cid for cid in rep.get("soft_flips", []) if cid.startswith(("ctrl.yoked.", "why."))]
    text = "**Why** (lazy against a fixed schedule at its own realised rate, the yoked control; − = the adaptive schedule needs less): "
    text += "; ".join(yoked) if yoked else "not pooled"
    if why:
        text += ". On 15×15 at other T: " + "; ".join(why)
    text += f". Between the sets it flips on {', '.join(flips)}" if flips else ". No label of it flips between two definite labels"
    if soft:
        text += f" (definite in one set only: {', '.join(soft)})"
    if (flips or soft) and pooled is not None and (t := _set_thresholds(pooled)):
        text += f"; the sets' T (mean over their calibration draws): {t}"
    return text + "."


def block_answer(root: Path, _: str | None = None) -> str:
    """The answer, per maze first: a table of every primary endpoint per method and maze (pooled
    estimate, 95 % CI, deciding label, a loss in bold), the definite losses and savings and what
    the data cannot tell, which labels the horizon decides, the why, and the replication check."""
    pooled = _load(root, POOLED)
    if pooled is None:
        return _missing(POOLED, "The pooled answer over both powered seed sets")
    c = pooled["claims"]
    n = max((m.get("n") or 0) for m in c.values())
    mc = next((m["details"]["monte_carlo"] for m in c.values() if (m.get("details") or {}).get("monte_carlo")), None)
    widen = [m["details"]["calibration_widening"] for m in c.values()
             if isinstance((m.get("details") or {}).get("calibration_widening"), (int, float))]  # fmt: skip
    how = f"Pooled over both powered seed sets ({n} (maze, seed) pairs per mean over the mazes), 95 % CIs"
    if widen:
        how += (f" that include the calibration's variance (T drawn {len(pooled['sets']['A'].get('calibration', {}).get('draws', {}).get('10x10', [])) or 'several'} "
                f"times per set; the CIs are {min(widen):.2f}–{max(widen):.2f} × as wide as with T fixed)")  # fmt: skip
    if mc:
        how += f"; a label is definite only when all {mc.get('bootstrap_seeds')} bootstrap seeds give it, else `borderline`"
    lines = [how + ". A loss is in bold."]
    table = ["| method | maze | " + " | ".join(h for _, h in _ANSWER_COLUMNS) + " |", "|---|---|" + "---|" * len(_ANSWER_COLUMNS)]
    for method in _METHOD_WORDS:
        for mz, word in _MAZES.items():
            cells = [_short(c.get(f"primary.{fam}.{method}.{mz}"), fam in _POINTS) for fam, _ in _ANSWER_COLUMNS]
            table.append(f"| {method} | {word} | " + " | ".join(cells) + " |")
    lines.append("\n".join(table))
    lines += _answer_lists(c)
    for extra in (_sensitivity_line(c), _why_line(c, pooled.get("replication", {}), pooled)):
        if extra:
            lines.append(extra)
    rep = pooled.get("replication", {})
    lines.append(
        f"**Replication:** set B against set A, {len(rep.get('hard_flips', []))} pooled claims flip between two "
        f"definite labels and {len(rep.get('soft_flips', []))} between a definite label and an indefinite one "
        "(the table below and `expectations/powered_pooled.json`)."
    )
    return "\n\n".join(lines)


def block_sensitivity(root: Path, _: str | None = None) -> str:
    """The secondary readings of every pooled primary compute claim (register A66): the restricted
    means at tau = 0.1 H and 0.25 H, the ratio of the Kaplan-Meier medians and the ratio of the means
    over the seeds both arms solved, each estimate and 95 % CI, beside the claim's own."""
    from paper_repro.study.claims import SENSITIVITY

    pooled = _load(root, POOLED)
    if pooled is None:
        return _missing(POOLED, "The horizon sensitivity of the pooled compute claims")
    c = pooled["claims"]
    rows = ["| claim | restricted mean at H (primary) | " + " | ".join(f"`{k}`" for k in SENSITIVITY) + " |",
            "|---|---|" + "---|" * len(SENSITIVITY)]  # fmt: skip
    for cid, m in c.items():
        sens = (m.get("details") or {}).get("sensitivity")
        if not sens or not cid.startswith("primary.compute."):
            continue
        cells = []
        for k in SENSITIVITY:
            r = sens.get(k) or {}
            ci = r.get("ci") or [None, None]
            cells.append(_ci({"ours": r.get("estimate"), "ci_low": ci[0], "ci_high": ci[1]}, True, 1))
        rows.append(f"| `{cid.removeprefix('primary.')}` | {_ci(m, True, 1)} {m.get('direction')} | " + " | ".join(cells) + " |")
    if len(rows) == 2:
        return "The pooled summary carries no sensitivity readings (it predates register A66)."
    return "\n".join(rows)


def block_primary(root: Path, _: str | None = None) -> str:
    """The compact table of the primary claims (averages over the mazes): paper, pooled estimate
    with CI, set A, set B, labels, and whether a label flips between the sets."""
    got = _primary(root)
    if got is None:
        return _missing(POOLED, "The table of primary claims")
    primary, a, b = got
    flips = (_load(root, POOLED) or {}).get("replication", {}).get("claims", {})
    rows = [
        "| claim (mean over mazes) | paper | pooled [95 % CI] | n | CI width / with T fixed | set A | set B | labels (pooled) | A vs B |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cid, m in primary.items():
        if not cid.endswith(".mean"):
            continue
        points = m.get("family") in _POINTS  # the no-loss claims are differences: percentage points

        def ci(x: dict[str, Any], points: bool = points) -> str:
            return _ci(x, True, 1).replace(" %", " points") if points else _ci(x, True, 1)

        sets = [ci(s[cid]) if cid in s else "–" for s in (a, b)]
        f = flips.get(cid, {}).get("flip", {})
        worst = "hard flip" if "hard" in f.values() else "soft flip" if "soft" in f.values() else "same"
        paper = _paper(cid, m) if m.get("paper") is not None else "–"
        widen = (m.get("details") or {}).get("calibration_widening")
        widen = f"{widen:.2f}×" if isinstance(widen, (int, float)) else "–"
        rows.append(
            f"| `{cid.removeprefix('primary.').removesuffix('.mean')}` | {paper} | {ci(m)} | {m.get('n')} | {widen} | "
            f"{sets[0]} | {sets[1]} | {_label(m)} | {worst} |"
        )
    return "\n".join(rows)


# -- changes made after measuring ---------------------------------------------------------------
SUPERSEDED = "expectations/superseded"
_OLD = {
    "full": f"{SUPERSEDED}/full_before_primary_endpoints.json",
    "A": f"{SUPERSEDED}/powered_before_primary_endpoints.json",
    "B": f"{SUPERSEDED}/powered_b_before_primary_endpoints.json",
}
_NEW = {"full": "expectations/full.json", "A": SET_A, "B": SET_B}
#: The primary claim that answers each headline claim of the paper under the new rules.
_HEADLINE_PRIMARY = {"fig6.lazy": "lazy", "fig7.norep": "norep", "fig8.combined": "combined"}


def block_rules_before_after(root: Path, _: str | None = None) -> str:
    """Every headline claim (Figs 6-8, modelled reading) under the old rules (point-estimate
    verdicts; the summaries made before the primary endpoints, on the fused arithmetic) and under
    the new ones: the same claim's verdict and 95 % CI labels on the new runs, and the primary
    claim (compute to solve at equal compute, ρ = 32, pooled) that replaces it."""
    pooled = (_load(root, POOLED) or {}).get("claims", {})
    old = {k: (_load(root, v) or {}).get("claims", {}) for k, v in _OLD.items()}
    new = {k: (_load(root, v) or {}).get("claims", {}) for k, v in _NEW.items()}
    rows = [
        "| claim | old rule: full / A / B | same claim, new runs: full / A / B | primary (pooled, ρ = 32) |",
        "|---|---|---|---|",
    ]
    for fig, method in _HEADLINE_PRIMARY.items():
        for mz in ("10", "15", "20", "mean"):
            cid = f"{fig}.{mz}.modelled"
            before = " / ".join(str(old[k].get(cid, {}).get("verdict", "–")) for k in _OLD)
            after = " / ".join(
                f"{new[k][cid]['verdict']} ({new[k][cid].get('direction') or '–'}, {new[k][cid].get('size') or '–'})"
                if cid in new[k]
                else "–"
                for k in _NEW
            )
            p = pooled.get(f"primary.compute.rho32.{method}.{mz}")
            rows.append(f"| `{cid}` | {before} | {after} | {_label(p) if p else '–'} |")
    return "\n".join(rows)


def _labels(m: dict[str, Any]) -> tuple[Any, ...]:
    return (m.get("verdict"), m.get("direction"), m.get("size"), m.get("equivalence"))


def block_moved(root: Path, arg: str | None = None) -> str:
    """``moved OLD NEW WHICH``: the claims whose labels (verdict, direction, size, equivalence)
    differ between ``expectations/superseded/OLD.json`` and ``expectations/NEW.json``; ``WHICH`` is
    ``primary`` (the primary claims) or ``modelled`` (the secondary claims read on modelled time)."""
    old_name, new_name, which = (arg or "").split()
    old_path, new_path = f"{SUPERSEDED}/{old_name}.json", f"expectations/{new_name}.json"
    first, now = _load(root, old_path), _load(root, new_path)
    if first is None or now is None:
        return _missing(old_path if first is None else new_path, "The comparison of two summaries")

    def chosen(cid: str, m: dict[str, Any]) -> bool:
        return bool(m.get("primary")) if which == "primary" else cid.endswith(".modelled")

    a, b = first["claims"], now["claims"]
    common = [cid for cid, m in b.items() if chosen(cid, m) and cid in a]
    moved = [cid for cid in common if _labels(a[cid]) != _labels(b[cid])]
    rows = [f"{len(common) - len(moved)} {which} claims kept their labels; {len(moved)} moved."]
    if moved:
        rows += ["", f"| claim | `{old_path}` | `{new_path}` |", "|---|---|---|"]
        rows += [f"| `{cid}` | {_ci(a[cid], True, 1)} {a[cid]['verdict']} ({_label(a[cid])}) | "
                 f"{_ci(b[cid], True, 1)} {b[cid]['verdict']} ({_label(b[cid])}) |" for cid in moved]  # fmt: skip
    return "\n".join(rows)


# -- protocol and runs ----------------------------------------------------------------------------
RUN_SUMMARIES = {
    "full": "expectations/full.json",
    "quick": "expectations/quick.json",
    "powered, set A": SET_A,
    "powered, set B": SET_B,
}


def _seed_range(seeds: list[int]) -> str:
    return f"{seeds[0]}–{seeds[-1]}" if seeds else "–"


def _load_cell(prov: dict[str, Any]) -> str:
    """The 1-minute load average at the start and at the end of the invocation, or – if unrecorded."""
    load = prov.get("load_average") or {}
    if not load.get("start") or not load.get("end"):
        return "–"
    return f"{load['start'][0]:.2f} → {load['end'][0]:.2f}"


def _costs_cell(s: dict[str, Any]) -> str:
    c = s.get("run_costs")
    if not c or c.get("evaluation_share") is None:
        return "–"
    per = c.get("store_bytes_per_episode")
    return f"{100 * c['evaluation_share']:.1f} % / {per:.1f} B" if per is not None else f"{100 * c['evaluation_share']:.1f} % / –"


def block_run_times(root: Path, _: str | None = None) -> str:
    """Seeds, runs and the wall time of the invocation that wrote each committed summary, with the
    machine's load at its start and end, the runs' evaluation share of their clocks and the run
    store's bytes per episode."""
    rows = [
        "| scale | summary | seeds | runs | wall time of the invocation | load average (1 min), start → end "
        "| evaluation share / store per episode | machine | written |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, name in RUN_SUMMARIES.items():
        s = _load(root, name)
        if s is None:
            rows.append(f"| {label} | `{name}` (not committed) | | | | | | | |")
            continue
        prov = s.get("provenance") or {}
        n_runs = (s.get("run_costs") or {}).get("runs") or ((s.get("reports") or {}).get("cost_model") or {}).get(
            "n_runs", "–"
        )
        rows.append(
            f"| {label} | `{name}` | {_seed_range(s['seeds'])} ({len(s['seeds'])}) | {n_runs} | "
            f"{_minutes(s['total_wall_time_s'])}{' (offline)' if s.get('offline') else ''} | {_load_cell(prov)} | "
            f"{_costs_cell(s)} | {_machine(prov)} | {_when(prov)} |"
        )
    return "\n".join(rows)


def _disk(n: float | None) -> str:
    return "–" if not n else f"{n / 1e6:.0f} MB" if n >= 1e6 else f"{n / 1e3:.0f} kB"


def block_artifact_commands(root: Path, _: str | None = None) -> str:
    """The artifact appendix's commands: what each rebuilds, its wall time and the run store it
    wrote, from the committed summaries (``run_costs``), with the machine they ran on."""
    rows = ["| command | rebuilds | wall time | runs | run store | machine | written |", "|---|---|---|---|---|---|---|"]
    commands = {
        "quick": "nox -s reproduce -- --scale quick",
        "full": "nox -s reproduce",
        "powered, set A": "nox -s reproduce -- --scale powered",
        "powered, set B": "nox -s reproduce -- --scale powered_b",
    }
    for label, name in RUN_SUMMARIES.items():
        s = _load(root, name)
        if s is None:
            continue
        prov, costs = s.get("provenance") or {}, s.get("run_costs") or {}
        rows.append(
            f"| `{commands[label]}` | `{name}` | {_minutes(s['total_wall_time_s'])} | {costs.get('runs', '–')} | "
            f"{_disk(costs.get('store_bytes'))} | {_machine(prov)} | {_when(prov)} |"
        )
    pooled = _load(root, POOLED)
    if pooled is not None:
        rows.append(f"| `python -m paper_repro pool --a {SET_A} --b {SET_B} --out {POOLED}` | `{POOLED}` | "
                    f"(no runs) | 0 | – | {_machine(pooled.get('provenance') or {})} | {_when(pooled.get('provenance') or {})} |")  # fmt: skip
    return "\n".join(rows)


def block_artifact_claims(root: Path, _: str | None = None) -> str:
    """The declared claims by family, with their rule and tolerance, from the registry."""
    from paper_repro.study.claims import CLAIMS

    groups: dict[tuple[str, str, str], int] = {}
    for c in CLAIMS.values():
        kind = c.family or c.id.split(".")[0]
        tol = "–" if c.tolerance is None else f"{c.tolerance:g}"
        key = (kind, c.rule, tol)
        groups[key] = groups.get(key, 0) + 1
    rows = ["| family or group | rule | tolerance | claims |", "|---|---|---|---|"]
    rows += [f"| `{k}` | {r} | {t} | {n} |" for (k, r, t), n in sorted(groups.items())]
    return "\n".join(rows)


def _headline_secondary(cid: str) -> bool:
    """A secondary claim on its headline reading: a time claim's modelled reading, a control's
    average over the mazes, every other measured secondary claim as it is."""
    from paper_repro.study.claims import CLAIMS

    c = CLAIMS[cid]
    if c.primary or cid.endswith(".rmst") or c.rule in ("config", "subset", "count"):
        return False  # the settings of Table I are in docs/verdicts.md
    if cid.startswith("ctrl.") and not cid.endswith(".mean"):
        return False  # the controls' averages over the mazes; per maze in docs/verdicts.md
    return not (c.timing and f"{cid}.modelled" in CLAIMS)


def block_verdicts(root: Path, arg: str | None = None) -> str:
    """The committed full run's claims (:func:`paper_repro.study.report.verdict_table`): ``all`` of them,
    or (``secondary``) the secondary claims on their headline reading."""
    from paper_repro.study.report import verdict_table

    s = _load(root, "expectations/full.json")
    if s is None:
        return _missing("expectations/full.json", "The full run's verdicts")
    if arg == "counts":
        return _verdict_counts(s)
    return verdict_table(s, keep=_headline_secondary if arg == "secondary" else None)


def _verdict_counts(s: dict[str, Any]) -> str:
    """``verdicts counts``: the secondary claims on their headline reading, counted by verdict and
    by the direction of their 95 % CI."""
    shown = [m for cid, m in s["claims"].items() if _headline_secondary(cid)]

    def counts(key: str) -> str:
        tally: dict[str, int] = {}
        for m in shown:
            label = "without a CI" if m.get(key) is None else str(m[key])
            tally[label] = tally.get(label, 0) + 1
        return ", ".join(f"{n} {label}" for label, n in sorted(tally.items(), key=lambda kv: -kv[1]))

    return (
        f"{len(shown)} secondary claims of the full run (`expectations/full.json`) on their headline reading: "
        f"{counts('verdict')} by the declared rules; by where the 95 % CI lies, {counts('direction')}."
    )


#: the headline claims shown for the full run and both powered sets
HEADLINE = (
    tuple(
        f"{fig}.{m}.modelled"
        for fig in ("fig6.lazy", "fig7.norep", "fig8.combined")
        for m in ("10", "15", "20", "mean")
    )
    + tuple(f"{fig}.mean.rmst" for fig in ("fig6.lazy", "fig7.norep", "fig8.combined"))
    + tuple(f"ctrl.{c}.{m}" for c in ("matched", "fixed6") for m in ("10", "15", "20", "mean"))
    + ("ctrl.combined_matched.mean", "ctrl.combined_fixed6.mean", "claim.no_loss")
)


def _sets(root: Path) -> dict[str, dict[str, Any]]:
    out = {}
    for label, name in (("full (0–9)", "expectations/full.json"), ("A (1000–)", SET_A), ("B (2000–)", SET_B)):
        s = _load(root, name)
        if s is not None:
            out[label] = s["claims"]
    return out


def block_seed_sets(root: Path, _: str | None = None) -> str:
    """The headline claims on their verdict reading in the full run and both powered sets."""
    sets = _sets(root)
    rows = ["| claim | paper | " + " | ".join(sets) + " |", "|---|---|" + "---|" * len(sets)]
    for cid in HEADLINE:
        any_m = next((c[cid] for c in sets.values() if cid in c), None)
        if any_m is None:
            continue
        pct = _is_pct(cid, any_m)
        cells = [f"{_ci(c[cid], pct)} {c[cid]['verdict']}" if cid in c else "–" for c in sets.values()]
        rows.append(f"| `{cid}` | {_paper(cid, any_m)} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def block_set_differences(root: Path, _: str | None = None) -> str:
    """The measured verdicts that differ between powered set A and set B."""
    a = (_load(root, SET_A) or {}).get("claims")
    b = (_load(root, SET_B) or {}).get("claims")
    if a is None or b is None:
        return _missing(SET_B if a else SET_A, "The comparison of the two powered sets")
    measured = [cid for cid in a if cid in b and a[cid].get("n")]
    differ = [cid for cid in measured if a[cid]["verdict"] != b[cid]["verdict"]]
    items = [f"`{cid}` ({a[cid]['verdict']} in A, {b[cid]['verdict']} in B)" for cid in differ]
    return (
        f"{len(differ)} of the {len(measured)} measured verdicts differ between set A and set B"
        + (": " + "; ".join(items) if items else "")
        + "."
    )


def block_powered_protocol(root: Path, _: str | None = None) -> str:
    """Seeds per maze, thresholds and training code of the two powered sets."""
    rows = [
        "| set | seeds per maze | T per maze (each calibration draw) | training code | registry | written |",
        "|---|---|---|---|---|---|",
    ]
    for label, name in (("A", SET_A), ("B", SET_B)):
        s = _load(root, name)
        if s is None:
            continue
        claims = s.get("claims") or {}
        per_maze = {
            m: (claims.get(f"fig6.lazy.{m.split('x')[0]}.modelled") or {}).get("n") for m in s["mazes"]
        }
        seeds = " / ".join(f"{m}: {n}" for m, n in per_maze.items() if n) or f"{len(s['seeds'])}"
        draws = ((s.get("calibration") or {}).get("draws")) or {}
        if draws:  # every calibration draw's T (A65), per maze
            thresholds = "; ".join(f"{m}: " + ", ".join(f"{d['threshold']:.3g}" for d in v) for m, v in draws.items())
        else:
            thresholds = " / ".join(f"{v:.3g}" for v in (s.get("thresholds") or {}).values())
        rows.append(
            f"| {label} (`{name}`) | {seeds} | {thresholds} | `{s['code_version']}` | "
            f"`{s.get('claims_registry')}` | {_when(s.get('provenance') or {})} |"
        )
    return "\n".join(rows)


def block_cost_model(root: Path, _: str | None = None) -> str:
    """The cost model's fit over the committed full run (its ``reports.cost_model``)."""
    s = _load(root, "expectations/full.json")
    fit = ((s or {}).get("reports") or {}).get("cost_model")
    if not fit:
        return _missing("expectations/full.json", "The cost model's fit")
    return (
        f"Over the {fit['n_runs']} runs of the committed full run (`expectations/full.json`): "
        f"R² = {fit['r2']:.3f}, median absolute relative error {100 * fit['median_abs_rel_error']:.0f} %, "
        + (
            f"least-squares line measured = {fit['slope']:.3f} × modelled {fit['intercept_s']:+.3f} s, "
            if "slope" in fit
            else ""
        )
        + f"totals {fit['total_modelled_s']:.1f} s of cost-weighted counts against "
        f"{fit['total_measured_s']:.1f} s measured."
    )


def block_thresholds(root: Path, _: str | None = None) -> str:
    s = _load(root, "expectations/full.json")
    if not s:
        return _missing("expectations/full.json", "The calibrated thresholds")
    seeds = s.get("calibration_seeds") or []
    return (
        f"T calibrated on seeds {_seed_range(seeds)}: "
        + ", ".join(f"{m} {v:.3g}" for m, v in s["thresholds"].items())
        + f" (`expectations/full.json`, registry `{s.get('claims_registry')}`, training code `{s['code_version']}`)."
    )


# -- speed ----------------------------------------------------------------------------------------
def block_speed(root: Path, _: str | None = None) -> str:
    """The bench (``expectations/bench.json``) and the committed unit costs, with their machines."""
    out: list[str] = []
    bench = _load(root, "expectations/bench.json")
    if bench is None:
        out.append(
            "*Bench: not measured yet (`expectations/bench.json` is not committed; "
            "`python -m paper_repro.bench` prints its table).*"
        )
    else:
        from statistics import median

        rates = bench["steps_per_s"]
        med = {k: median(v) for k, v in rates.items()}
        names = [k for k in ("compiled", "numpy", "sb3") if k in rates]
        prov = bench.get("provenance") or {}
        out += [
            f"`python -m paper_repro.bench`: traditional DQN on the {bench.get('maze', '10x10')} maze, "
            f"{bench.get('steps', '?'):,} env steps a run, {bench.get('reps', '?')} interleaved repetitions, "
            f"one thread; {_machine(prov)}, {_when(prov)} (`expectations/bench.json`).",
            "",
            "| | " + " | ".join(names) + " |",
            "|---|" + "---|" * len(names),
            "| env-steps/s, median (min–max) | "
            + " | ".join(f"{med[k]:,.0f} ({min(rates[k]):,.0f}–{max(rates[k]):,.0f})" for k in names)
            + " |",
            "| speedup of compiled over it | "
            + " | ".join(f"{med['compiled'] / med[k]:.1f}×" for k in names)
            + " |",
        ]
        checks = bench.get("steps_per_s_with_checks") or {}
        if "compiled" in checks:
            mc = {k: median(v) for k, v in checks.items()}
            out.append(
                "| with episode-end checks: speedup | "
                + " | ".join(f"{mc['compiled'] / mc[k]:.1f}×" if k in mc else "–" for k in names)
                + " |"
            )
        rss = bench.get("peak_rss_mib") or {}
        if rss:
            out.append(
                "| peak RSS, MiB | " + " | ".join(f"{rss[k]:.0f}" if k in rss else "–" for k in names) + " |"
            )
        upd = bench.get("update")
        if upd:
            lazy = bench.get("lazy_rate") or {}
            out += [
                "",
                f"One update: {upd['us_per_update']:.2f} µs; the arithmetic floor {upd['floor_us']:.2f} µs "
                f"({upd['flops']['total']:,} FLOP at the {median(upd['probe_gflops']):.1f} GFLOP/s an in-cache "
                f"probe measured in the same run): `update_vs_floor` {upd['update_vs_floor']:.2f}, "
                f"`speedup_vs_sb3` {bench.get('speedup_vs_sb3', float('nan')):.0f}"
                + (
                    f" ({bench['speedup_vs_sb3_at_floor']:.0f} with the update at its floor and the rest of a "
                    "step as measured)."
                    if bench.get("speedup_vs_sb3_at_floor") is not None
                    else "."
                )
                + (
                    f" At lazy's rate (one update per 4 env steps): {median(lazy['updates_per_s']):,.0f} "
                    f"updates/s, {median(lazy['steps_per_s']):,.0f} env-steps/s."
                    if lazy
                    else ""
                ),
            ]
        comp = bench.get("compile_s")
        if comp:
            out += [
                "",
                f"First-call compilation: {comp['cold']:.1f} s with an empty numba cache, {comp['cached']:.2f} s cached.",
            ]
        e2e = bench.get("end_to_end")
        if e2e:
            out += [
                "",
                f"End to end, a followed 20×20 lazy run with its checks, records, store and load: "
                f"{e2e['env_steps_per_s']:,.0f} env-steps/s (training alone {e2e['training_env_steps_per_s']:,.0f}; "
                "phase by phase in [docs/profile.md](docs/profile.md)).",
            ]
    costs = _load(root, "expectations/unit_costs.json")
    if costs is not None:
        prov = costs.get("provenance") or {}
        units = ", ".join(f"{k.removeprefix('us_per_')} {v:.3g}" for k, v in costs["costs"].items())
        sb3 = ", ".join(f"{k} {v:.4g}" for k, v in (costs.get("sb3") or {}).items())
        out += [
            "",
            f"Unit costs of the secondary modelled time, µs (`expectations/unit_costs.json`, `python -m "
            f"paper_repro calibrate-costs`; {_machine(prov)}, {_when(prov)}, training code "
            f"`{prov.get('code_version')}`): {units}" + (f"; Stable-Baselines3 DQN: {sb3}" if sb3 else "") + ".",
        ]
    return "\n".join(out).strip()


_PHASES = ("setup", "training", "evaluation", "recording", "storing", "loading")


def block_profile(root: Path, _: str | None = None) -> str:
    """The end-to-end profile of a followed 20x20 lazy run (``expectations/profile.json``, written by
    ``python -m paper_repro.bench --profile``): seconds per phase, median over the repetitions, with
    the path walk (the default check) and with the full check of every cell (the Fig 4/9 signals)."""
    from statistics import median

    d = _load(root, "expectations/profile.json")
    if d is None:
        return _missing("expectations/profile.json", "The profile")
    run, prov, load = d["run"], d.get("provenance") or {}, d.get("load_average") or {}
    first = d["runs"]["path"][0]
    out = [
        f"`python -m paper_repro.bench --profile expectations/profile.json`: one followed {run['maze']} lazy run "
        f"(seed {run['seed']}, T = {run['threshold']}, up to {run['max_env_steps']:,} env steps; "
        f"{first['env_steps']:,} env steps, {first['updates']:,} updates, {first['episodes']:,} episodes, "
        f"{'solved' if first['solved'] else 'not solved'}), {d['reps']} repetitions of each check interleaved, "
        f"medians; {_machine(prov)}, {_when(prov)}; load average (1 min) {load.get('start', ['?'])[0]:.2f} at the "
        f"start, {load.get('end', ['?'])[0]:.2f} at the end.",
        "",
        "| phase | " + " | ".join(_PROFILE_NAMES[k] for k in d["runs"]) + " |",
        "|---|" + "---|" * len(d["runs"]),
    ]
    meds = {k: {p: median(r["phases_s"][p] for r in rs) for p in _PHASES} for k, rs in d["runs"].items()}
    totals = {k: sum(v.values()) for k, v in meds.items()}
    for phase in _PHASES:
        out.append(f"| {phase} | " + " | ".join(
            f"{meds[k][phase]:.2f} s ({100 * meds[k][phase] / totals[k]:.1f} %)" for k in d["runs"]) + " |")  # fmt: skip
    out.append("| total | " + " | ".join(f"{totals[k]:.2f} s" for k in d["runs"]) + " |")
    out.append("| env steps / s, end to end | " + " | ".join(
        f"{median(r['env_steps_per_s'] for r in rs):,.0f}" for rs in d["runs"].values()) + " |")  # fmt: skip
    out.append("| env steps / s, training alone | " + " | ".join(
        f"{median(r['training_env_steps_per_s'] for r in rs):,.0f}" for rs in d["runs"].values()) + " |")  # fmt: skip
    out.append("| forward passes of the checks / check | " + " | ".join(
        f"{rs[0]['check_forwards'] / rs[0]['eval_checks']:.2f}" if rs[0]["check_forwards"] else "every cell, both nets"
        for rs in d["runs"].values()) + " |")  # fmt: skip
    out.append("| run file, bytes / episode | " + " | ".join(
        f"{rs[0]['store_bytes'] / rs[0]['episodes']:.1f}" for rs in d["runs"].values()) + " |")  # fmt: skip
    return "\n".join(out)


_PROFILE_NAMES = {"path": "the path walk (default)", "signals": "every cell, both nets (`record_signals`)"}


def block_logrank(root: Path, _: str | None = None) -> str:
    """Per method and maze, the log-rank test of time to solve on compute at equal compute (each
    set, each ρ: ``details.logrank`` of the per-maze primary claims), the success within the
    horizon, and the runs at risk at τ (the fewer of the two arms: the rule wants at least 10)."""
    sets = {"A": (_load(root, SET_A) or {}).get("claims", {}), "B": (_load(root, SET_B) or {}).get("claims", {})}
    if not sets["A"] or not sets["B"]:
        return _missing(SET_A if not sets["A"] else SET_B, "The log-rank tests")

    def test(s: str, rho: str, method: str, maze: str) -> str:
        d = sets[s].get(f"primary.compute.{rho}.{method}.{maze}", {}).get("details", {})
        lr = d.get("logrank")
        return "–" if not lr else f"z {lr['z']:+.2f}, p {lr['p']:.3f}"

    rows = ["| method, maze | ρ = 2: set A | ρ = 2: set B | ρ = 32: set A | ρ = 32: set B | solved within H (ρ = 32), "
            "A: traditional / method | at risk at τ (ρ = 32), fewer arm: A / B |",
            "|---|---|---|---|---|---|---|"]  # fmt: skip
    for method in _METHOD_WORDS:
        for maze in ("10", "15", "20"):
            d = {k: sets[k].get(f"primary.compute.rho32.{method}.{maze}", {}).get("details", {}) for k in sets}
            won = d["A"].get("success_within") or {}
            risk = [min((d[k].get("at_risk_at_tau") or {"x": 0}).values()) for k in sets]
            solved = f"{won.get('baseline', 0):.2f} / {won.get('treatment', 0):.2f}" if won else "–"
            rows.append(
                f"| {method}, {maze}×{maze} | " + " | ".join(test(k, r, method, maze) for r in ("rho2", "rho32") for k in sets)
                + f" | {solved} | {risk[0]} / {risk[1]} |"
            )
    return "\n".join(rows)


def _power(root: Path) -> dict[str, Any] | None:
    pooled = _load(root, POOLED)
    return None if pooled is None else pooled.get("power")


def block_power(root: Path, arg: str | None = None) -> str:
    """Per primary family, how many of its per-maze labels are settled, how many more seeds per maze
    (both sets together) would settle, and how many no affordable n settles (pooled ``power``);
    ``power all``: every claim (:func:`block_power_all`)."""
    if arg == "all":
        return block_power_all(root)
    pw = _power(root)
    if pw is None:
        return _missing(POOLED, "The pooled sizing of the primary claims")
    cap = pw["affordable_seeds_per_maze"]
    families: dict[str, dict[str, list[int]]] = {}
    for cid, r in pw["claims"].items():
        fam = families.setdefault(cid.split(".", 1)[1].rsplit(".", 2)[0], {"direction": [0, 0, 0], "size": [0, 0, 0]})
        for label, need in r["seeds_to_settle"].items():
            fam[label][0 if need == 0 else 1 if r["affordable"][label] else 2] += 1
    rows = [
        f"Per-maze primary labels (lazy, no repetition, combined × 3 mazes), pooled: settled now; settled by at most "
        f"{cap} seeds per maze (the CI shrinking as 1/√n); not by {cap}.",
        "",
        f"| family | direction: settled / ≤ {cap} / more | size: settled / ≤ {cap} / more |",
        "|---|---|---|",
    ]
    for fam, c in families.items():
        size = " / ".join(map(str, c["size"])) if sum(c["size"]) else "–"
        rows.append(f"| `{fam}` | {' / '.join(map(str, c['direction']))} | {size} |")
    return "\n".join(rows)


def block_power_all(root: Path, _: str | None = None) -> str:
    """Every per-maze primary claim's labels and the seeds per maze that would settle each."""
    pw = _power(root)
    if pw is None:
        return _missing(POOLED, "The pooled sizing of the primary claims")

    def need(v: int | None) -> str:
        return "never" if v is None else "settled" if v == 0 else f"{v:,}"

    rows = ["| claim | n | direction | seeds per maze to settle it | size | seeds per maze to settle it |",
            "|---|---|---|---|---|---|"]  # fmt: skip
    for cid, r in pw["claims"].items():
        s = r["seeds_to_settle"]
        size = f"{r['size']} | {need(s['size'])}" if "size" in s else "– | –"
        rows.append(f"| `{cid}` | {r['n']} | {r['direction']} | {need(s['direction'])} | {size} |")
    return "\n".join(rows)


# -- beyond the maze, ablations, register ---------------------------------------------------------
def _pct_ci(v: dict[str, Any], key: str) -> str:
    lo, hi = v[f"{key}_ci"]
    return f"{100 * v[key]:.0f} [{100 * lo:.0f}, {100 * hi:.0f}] %"


def _iqm(q: dict[str, Any]) -> str:
    return f"{q['point']:.1f} [{q['ci_low']:.1f}, {q['ci_high']:.1f}]"


def block_beyond(root: Path, _: str | None = None) -> str:
    """Lazy learning against RL Zoo's tuned DQN (``beyond_full.json``), the rate-matched control
    (``beyond_rate_full.json``) and CartPole-v1's quiet-machine rerun (``beyond_cartpole_quiet.json``)."""
    d = _load(root, "expectations/beyond_full.json")
    if d is None:
        return _missing("expectations/beyond_full.json", "The classic-control study")
    rows = [
        f"`expectations/beyond_full.json`: {len(d['seeds'])} seeds per env and arm, {_when(d.get('provenance') or {})}.",
        "",
        "| env | T | N | updates zoo / lazy / fixed | modelled time saved vs zoo | wall time saved vs zoo "
        "| final IQM return zoo / lazy / fixed | P(lazy > zoo) | solved zoo / lazy / fixed | transfers? |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, m in d["envs"].items():
        a, vz, v = m["arms"], m["lazy_vs_zoo"], m["verdict"]
        arms = [k for k in ("zoo", "lazy", "fixed") if k in a]
        verdict = (
            "yes"
            if v["transfers"]
            else "no"
            + ("" if v["time_saved"] else ": no time saved")
            + ("" if v["performance_kept"] else ": performance lost")
        )
        rows.append(
            f"| {env} | {m['T']:.4g} | {m['N']} | {' / '.join(format(a[k]['updates_mean'], '.0f') for k in arms)} | "
            f"{_pct_ci(vz, 'time_saved')} | {_pct_ci(vz, 'wall_time_saved')} | "
            f"{' / '.join(_iqm(a[k]['final_iqm']) for k in arms)} | "
            f"{vz['p_improvement']:.2f} [{vz['p_improvement_ci'][0]:.2f}, {vz['p_improvement_ci'][1]:.2f}] | "
            f"{' / '.join(str(a[k]['solved']) + '/' + str(m['seeds']) for k in arms)} | {verdict} |"
        )
    rate = _load(root, "expectations/beyond_rate_full.json")
    if rate is not None:
        for env, m in rate["envs"].items():
            a, vr = m["arms"], m["lazy_vs_rate"]
            rows += [
                "",
                f"Rate-matched control on {env} (`expectations/beyond_rate_full.json`, {_when(rate.get('provenance') or {})}): "
                f"updates lazy {a['lazy']['updates_mean']:.0f}, rate {a['rate']['updates_mean']:.0f}; final IQM "
                f"return lazy {_iqm(a['lazy']['final_iqm'])}, rate {_iqm(a['rate']['final_iqm'])}; "
                f"P(lazy > rate) = {vr['p_improvement']:.2f} [{vr['p_improvement_ci'][0]:.2f}, {vr['p_improvement_ci'][1]:.2f}].",
            ]
    quiet = _load(root, "expectations/beyond_cartpole_quiet.json")
    if quiet is not None:
        for env, m in quiet["envs"].items():
            rows += [
                "",
                f"{env} rerun on a quiet machine (`expectations/beyond_cartpole_quiet.json`): wall time saved by lazy "
                f"vs zoo {_pct_ci(m['lazy_vs_zoo'], 'wall_time_saved')}, lazy vs fixed "
                f"{_pct_ci(m['lazy_vs_fixed'], 'wall_time_saved')}; modelled time saved vs zoo "
                f"{_pct_ci(m['lazy_vs_zoo'], 'time_saved')}.",
            ]
    return "\n".join(rows)


#: The SB3 study's columns: (claim comparison, header, whether the estimate is a fraction shown in %)
SB3_COLUMNS = (
    ("updates.lazy_vs_zoo", "updates lazy vs zoo", True),
    ("wall.lazy_vs_zoo", "wall s lazy vs zoo", True),
    ("final.lazy_vs_zoo", "P(lazy > zoo)", False),
    ("wall.lazy_vs_rate", "wall s lazy vs rate", True),
    ("final.lazy_vs_rate", "P(lazy > rate)", False),
    ("rate_match", "updates rate vs lazy", True),
)


def _sb3_cell(c: dict[str, Any] | None, pct: bool) -> str:
    if c is None:
        return "n/a"
    f = (lambda x: f"{100 * x:.0f}") if pct else (lambda x: f"{x:.2f}")
    labels = c["direction"] + (f", {c['match']}" if "match" in c else "")
    return f"{f(c['estimate'])} [{f(c['ci'][0])}, {f(c['ci'][1])}]{' %' if pct else ''} {labels}"


def _sb3_level(d: dict[str, Any]) -> float:
    """The CI level of an SB3 record's claims (one level per record: Bonferroni over its envs)."""
    return next((c["level"] for m in d["measured"].values() for c in m["claims"].values()), float("nan"))


def block_beyond_sb3(root: Path, _: str | None = None) -> str:
    """The study inside SB3 (``beyond_sb3_full.json``): per env the labels of its claims with their
    CIs (``claims.SB3_COMPARISONS``), and the updates of each arm."""
    name = "expectations/beyond_sb3_full.json"
    d = _load(root, name)
    if d is None:
        return _missing(name, "The SB3 study")
    level = _sb3_level(d)
    rows = [
        f"`{name}`: seeds per env and arm {', '.join(f'{e} {len(v)}' for e, v in d['seeds'].items())} at the zoo budget, {_when(d.get('provenance') or {})}, "
        f"registry `{d.get('claims_registry')}`; CIs at the {100 * level:.2f} % level (Bonferroni over the envs); "
        "figures `figures/beyond_sb3_{curves,survival,final}.png`.",
        "",
        "| env | reached the zoo's threshold zoo / lazy / rate (median env steps to it) | updates zoo / lazy / rate | "
        + " | ".join(h for _, h, _ in SB3_COLUMNS) + " |",
        "|---|---|---|" + "---|" * len(SB3_COLUMNS),
    ]
    losses = []
    for env, m in d["measured"].items():
        a = m["arms"]
        cells = [_sb3_cell(m["claims"].get(f"sb3.{comp}.{env}"), pct) for comp, _, pct in SB3_COLUMNS]
        ks = [k for k in ("zoo", "lazy", "rate") if k in a]
        updates = " / ".join(format(a[k]["updates_mean"], ".0f") for k in ks)
        solved = " / ".join(f"{a[k].get('solved', '–')}/{a[k].get('n', '–')}{_at_threshold(a[k])}" for k in ks)
        rows.append(f"| {env} | {solved} | {updates} | " + " | ".join(cells) + " |")
        if all("solved" in a.get(k, {}) for k in ("zoo", "lazy")) and a["lazy"]["solved"] < a["zoo"]["solved"]:
            losses.append(f"{env} ({a['zoo']['solved']}/{a['zoo']['n']} → {a['lazy']['solved']}/{a['lazy']['n']})")
    if losses:
        rows += ["", f"**Where lazy reaches the zoo's threshold in fewer seeds than the zoo:** {', '.join(losses)}."]
    if not any("train_s" in v for m in d["measured"].values() for v in m["arms"].values()):
        rows += ["", "This record predates A70: it stores per-seed final returns but not each seed's `train_s` "
                 "and `updates`, and its wall and updates estimates are means of per-seed ratios (a rerun of "
                 "`experiments/beyond_sb3.py` stores both and estimates the change of the mean)."]  # fmt: skip
    if d.get("not_run"):
        rows += ["", f"Not run by the declared deadline (register A61): {', '.join(d['not_run'])}."]
    return "\n".join(rows + _sb3_level_change(root, d, level))


def _at_threshold(arm: dict[str, Any]) -> str:
    """`` (median env steps to the threshold of the seeds that reach it)`` where the record has them (A70)."""
    steps = [s for s in arm.get("env_steps_to_threshold") or [] if s is not None]
    return f" (at {statistics.median(steps):,.0f} steps)" if steps else ""


def _sb3_level_change(root: Path, d: dict[str, Any], level: float) -> list[str]:
    """Every label of the three-env record (``beyond_sb3_full_3envs.json``, CIs at 1 - 0.05/3) that
    differs at this record's level (register A61: the level changed when LunarLander-v3 joined)."""
    name = "expectations/beyond_sb3_full_3envs.json"
    old = _load(root, name)
    if old is None:
        return []
    old_level = _sb3_level(old)
    if old_level == level:
        return []
    changed = []
    for env, m in old["measured"].items():
        new = d["measured"].get(env, {}).get("claims", {})
        for cid, c in m["claims"].items():
            for key in ("direction", "match"):
                if key in c and cid in new and new[cid].get(key) != c[key]:
                    changed.append(f"`{cid}` {key} {c[key]} → {new[cid][key]}")
    head = (f"At the three-env level ({100 * old_level:.2f} %, `{name}`, the record before LunarLander-v3 "
            f"joined; register A61) every label of those envs is {'the same' if not changed else 'the same except'}")
    return ["", head + (": " + "; ".join(changed) + "." if changed else ".")]


ABLATION_METHODS = ("lazy", "norep", "combined")


def _ablation_table(d: dict[str, Any], reading: str) -> list[str]:
    rows = [
        "| variant | fig6 lazy | fig7 norep | fig8 both | success trad / lazy / norep / both "
        "| traditional success 10×10 / 15×15 / 20×20 |",
        "|---|---|---|---|---|---|",
    ]

    def cell(x: dict[str, Any] | None) -> str:
        if not x or x.get("mean") is None:
            return "–"
        lo, hi = x["ci"]
        return f"{100 * x['mean']:+.1f} %" + ("" if lo is None else f" [{100 * lo:+.1f}, {100 * hi:+.1f}]")

    for name, r in d["rows"].items():
        if reading not in r[ABLATION_METHODS[0]]:
            continue
        s, per_maze = r["success"], r.get("traditional_success_per_maze") or {}
        rows.append(
            f"| {name} | "
            + " | ".join(cell(r[m].get(reading)) for m in ABLATION_METHODS)
            + f" | {' / '.join(f'{s[k]:.2f}' for k in ('traditional', *ABLATION_METHODS))} | "
            + (" / ".join(f"{v:.2f}" for v in per_maze.values()) or "–")
            + " |"
        )
    return rows


#: the primary readings of an ablation row, as columns: (endpoint, header)
ABLATION_PRIMARY = (
    ("compute.rho2", "compute ρ = 2"),
    ("compute.rho32", "compute ρ = 32"),
    ("episodes300.rho2", "300 episodes, ρ = 2"),
    ("no_loss300", "success after 300 (points)"),
    ("updates", "updates"),
    ("env_steps", "env steps"),
)


def ablation_primary_table(rows: dict[str, dict[str, Any]]) -> list[str]:
    """The rows with primary readings (``experiments/ablations.py``'s ``primary``): per variant
    and method, each endpoint's change against traditional (mean over mazes), its 95 % CI and the
    label its CI gives."""
    out = [
        "| variant | method | " + " | ".join(h for _, h in ABLATION_PRIMARY) + " |",
        "|---|---|" + "---|" * len(ABLATION_PRIMARY),
    ]

    def cell(x: dict[str, Any]) -> str:
        est, (lo, hi) = x["estimate"], x["ci"]
        if est is None or lo is None or hi is None or not all(map(math.isfinite, (est, lo, hi))):
            return "–"
        unit = " %" if x["kind"] == "relative" else ""
        return f"{100 * est:+.1f}{unit} [{100 * lo:+.1f}, {100 * hi:+.1f}] {x['direction']}"

    for name, r in rows.items():
        for meth in ABLATION_METHODS:
            if "primary" in r:
                out.append(f"| {name} | {meth} | " + " | ".join(cell(r["primary"][meth][e]) for e, _ in ABLATION_PRIMARY) + " |")
    return out


def _ablation_block(root: Path, name: str, what: str, caption: str, table: Callable[[dict[str, Any]], list[str]]) -> str:
    """An ablation summary's header line (seeds, mazes, training code, when) + ``caption`` + ``table``."""
    d = _load(root, name)
    if d is None:
        return _missing(name, what)
    seeds = f"{len(d['seeds'])} seeds × {len(d['mazes'])} mazes, " if "seeds" in d else ""
    return "\n".join(
        [f"`{name}` ({seeds}training code `{d['code_version']}`, {_when(d.get('provenance') or {})}). {caption}",
         "", *table(d)]
    )  # fmt: skip


def block_ablations_primary(root: Path, _: str | None = None) -> str:
    """The ablation rows rerun on the primary endpoints (``ablations_primary_full.json``)."""
    return _ablation_block(
        root, "expectations/ablations_primary_full.json", "The ablations on the primary endpoints",
        "Change against traditional, mean over mazes, 95 % percentile CI stratified by maze, and its direction "
        "label (success after 300 episodes: difference in percentage points):",
        lambda d: ablation_primary_table(d["rows"]),
    )  # fmt: skip


def block_ablations(root: Path, _: str | None = None) -> str:
    """The ablation rows on the modelled reading (``ablations_full.json``)."""
    return _ablation_block(
        root, "expectations/ablations_full.json", "The ablations",
        "Change of the mean modelled time until solved against traditional, mean over mazes, 95 % paired BCa CI "
        "over seeds; success over all runs:",
        lambda d: _ablation_table(d, "until_solved_modelled"),
    )  # fmt: skip


def block_ablations_previous(root: Path, _: str | None = None) -> str:
    """The previous protocol's ablation rows (wall reading, ``ablations_full_previous_protocol.json``)."""
    return _ablation_block(
        root, "expectations/ablations_full_previous_protocol.json", "The previous protocol's ablations",
        "Wall time until solved, the solved check inside the clock:",
        lambda d: _ablation_table(d, "until_solved"),
    )  # fmt: skip


def block_register(root: Path, _: str | None = None) -> str:
    """The register's size and id range (the ``### A..`` entries of docs/ambiguities.md)."""
    text = (root / "docs/ambiguities.md").read_text()
    ids = sorted({int(x) for x in re.findall(r"^### A(\d+)\b", text, re.M)})
    unused = sorted(set(range(ids[0], ids[-1] + 1)) - set(ids))
    gaps = _ranges(unused)
    return (
        f"[docs/ambiguities.md](docs/ambiguities.md) has {len(ids)} entries, A{ids[0]}–A{ids[-1]}"
        + (f" (numbers {gaps} are not used)" if gaps else "")
        + "."
    )


def _ranges(xs: list[int]) -> str:
    out, i = [], 0
    while i < len(xs):
        j = i
        while j + 1 < len(xs) and xs[j + 1] == xs[j] + 1:
            j += 1
        out.append(f"A{xs[i]}" if i == j else f"A{xs[i]}–A{xs[j]}")
        i = j + 1
    return ", ".join(out)


def block_lock(root: Path, _: str | None = None) -> str:
    """How many packages the committed lock pins."""
    locks = sorted((root / "requirements").glob("lock-*.txt"))
    if not locks:
        return "*No lock file is committed.*"
    parts = []
    for lock in locks:
        names = re.findall(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==", lock.read_text(), re.M)
        parts.append(f"`{lock.relative_to(root).as_posix()}` pins {len(names)} packages")
    return "; ".join(parts) + "."


# -- figures --------------------------------------------------------------------------------------
def block_figure(root: Path, stem: str | None) -> str:
    """A figure and its caption line, naming the script, summary and revision its PNG records."""
    from paper_repro.plotting import FIGURE_SOURCES, read_source

    if not stem:
        raise UnknownBlock("the figure block needs a figure name: <!-- BEGIN GENERATED figure NAME -->")
    png = root / "figures" / f"{stem}.png"
    if not png.is_file():
        return f"*`figures/{stem}.png` is not committed yet.*"
    got = read_source(png)
    script, summary = FIGURE_SOURCES.get(stem, ("unknown", "unknown"))
    if got:
        caption = (
            f"`figures/{stem}.png`: drawn by `{got.get('Experiment', script)}` from `{got.get('Summary', summary)}` "
            f"at git `{got.get('GitRevision', '?')[:7]}`."
        )
    else:
        caption = (
            f"`figures/{stem}.png`: drawn by `{script}` from `{summary}` (this file predates the source "
            "metadata; the next run that draws it records script, summary and revision in it)."
        )
    return f"![{stem}](figures/{stem}.png)\n\n{caption}"


BLOCKS: dict[str, Block] = {
    "answer": Block(block_answer, (POOLED,)),
    "primary": Block(block_primary, (POOLED, SET_A, SET_B)),
    "sensitivity": Block(block_sensitivity, (POOLED,)),
    "artifact-commands": Block(block_artifact_commands, (*RUN_SUMMARIES.values(), POOLED)),
    "artifact-claims": Block(block_artifact_claims, ("paper_repro/study/claims.py",)),
    "run-times": Block(block_run_times, tuple(RUN_SUMMARIES.values())),
    "verdicts": Block(block_verdicts, ("expectations/full.json",)),
    "thresholds": Block(block_thresholds, ("expectations/full.json",)),
    "seed-sets": Block(block_seed_sets, ("expectations/full.json", SET_A, SET_B)),
    "set-differences": Block(block_set_differences, (SET_A, SET_B)),
    "powered-protocol": Block(block_powered_protocol, (SET_A, SET_B)),
    "cost-model": Block(block_cost_model, ("expectations/full.json",)),
    "speed": Block(block_speed, ("expectations/bench.json", "expectations/unit_costs.json")),
    "profile": Block(block_profile, ("expectations/profile.json",)),
    "beyond": Block(
        block_beyond,
        (
            "expectations/beyond_full.json",
            "expectations/beyond_rate_full.json",
            "expectations/beyond_cartpole_quiet.json",
        ),
    ),
    "beyond-sb3": Block(block_beyond_sb3, ("expectations/beyond_sb3_full.json", "expectations/beyond_sb3_full_3envs.json")),
    "ablations": Block(block_ablations, ("expectations/ablations_full.json",)),
    "power": Block(block_power, (POOLED,)),
    "logrank": Block(block_logrank, (SET_A, SET_B)),
    "ablations-primary": Block(block_ablations_primary, ("expectations/ablations_primary_full.json",)),
    "ablations-previous": Block(
        block_ablations_previous, ("expectations/ablations_full_previous_protocol.json",)
    ),
    "register": Block(block_register, ("docs/ambiguities.md",)),
    "rules-before-after": Block(block_rules_before_after, (*_OLD.values(), *_NEW.values(), POOLED)),
    "moved": Block(block_moved, (f"{SUPERSEDED}/<old>.json", "expectations/<new>.json")),
    "lock": Block(block_lock, ("requirements/lock-*.txt",)),
    "figure": Block(block_figure, ("figures/{arg}.png",)),
}


# -- rewriting ------------------------------------------------------------------------------------
def render(root: Path, key: str) -> str:
    """The text of block ``key`` (``name`` or ``name arg``)."""
    name, _, arg = key.partition(" ")
    if name not in BLOCKS:
        raise UnknownBlock(f"unknown generated block {name!r} (known: {', '.join(BLOCKS)})")
    return BLOCKS[name].render(Path(root), arg or None)


def regenerate_text(text: str, root: Path) -> str:
    """``text`` with every generated block re-rendered from the committed files under ``root``."""

    def sub(m: re.Match[str]) -> str:
        key = m.group("key")
        body = render(root, key).rstrip("\n")
        return f"<!-- BEGIN GENERATED {key} -->\n{body}\n<!-- END GENERATED {key} -->"

    begun, paired = text.count("<!-- BEGIN GENERATED "), len(MARKER.findall(text))
    if paired != begun:  # a block the pattern skips would never be regenerated
        raise UnknownBlock(f"{begun} generated blocks begin but {paired} pair with their END marker")
    return MARKER.sub(sub, text)


def regenerate(
    root: Path | str | None = None, *, check: bool = False, documents: tuple[str, ...] = DOCUMENTS
) -> list[Path]:
    """Rewrite every generated block of ``documents`` under ``root`` (default: this checkout) from
    committed files only (``expectations/*.json``, ``docs/ambiguities.md``, the figures' metadata,
    the lock; no stored runs, no training), atomically; return the files that changed (with
    ``check``: that would change, writing nothing). ``reproduce`` and ``figures`` call it at the end."""
    from paper_repro.core.paths import REPO_ROOT
    from paper_repro.store.cache import write_atomic

    root = REPO_ROOT if root is None else Path(root)
    changed = []
    for name in documents:
        path = root / name
        if not path.is_file():
            continue
        old = path.read_text()
        new = regenerate_text(old, root)
        if new != old:
            changed.append(path)
            if not check:
                write_atomic(path, new)
    return changed


def cmd_report(args: Any) -> int:
    """``python -m paper_repro report [--check]``: exit 0, or with ``--check`` 1 if a block is stale."""
    root = Path(args.root)
    if not (root / "REPRODUCE.md").is_file():
        print(f"paper_repro: error: {root} has no REPRODUCE.md: --root names a checkout of this package", file=sys.stderr)
        return 2
    changed = regenerate(root, check=args.check)
    for path in changed:
        rel = path.relative_to(root) if path.is_relative_to(root) else path
        print(f"{'stale' if args.check else 'rewrote'}: {rel}")
    if not changed:
        print("every generated block is up to date")
    return 1 if (args.check and changed) else 0
