"""The blocks of the primary answer (REPRODUCE.md's first screen): the answer, the primary
endpoints, the horizon sensitivity, and the changes made after measuring."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from paper_repro.report.format import POOLED, SET_A, SET_B, _ci, _load, _missing, _num, _paper

# -- the primary answer ---------------------------------------------------------------------------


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
