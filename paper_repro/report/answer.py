"""The blocks of the primary answer (REPRODUCE.md's first screen): the answer, the primary
endpoints, the horizon sensitivity, and the changes made after measuring."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from paper_repro.report.format import POOLED, SET_A, SET_B, _ci, _load, _missing, _num, _paper
from paper_repro.study.scales import MAZE_KEYS, MAZE_KEYS_AND_MEAN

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


#: The mark of a cell whose 95 % CI and label disagree (A77).
DISAGREE = "†"


def _disagrees(m: dict[str, Any], points: bool) -> bool:
    """Whether the 95 % CI says more than the label (decided at the claim's Holm level, or for a no-loss
    label at the family's Bonferroni level): a CI that excludes 0 beside an undetermined direction, or
    one inside / beyond the no-loss margin beside an undetermined equivalence (A77)."""
    lo, hi = m.get("ci_low"), m.get("ci_high")
    if not isinstance(lo, (int, float)) or not isinstance(hi, (int, float)):
        return False
    if points:
        margin = dict((m.get("details") or {}).get("params") or ()).get("margin", 0.10)
        eq = m.get("equivalence")
        return eq == "undetermined" and (lo > -margin or hi < -margin)
    return m.get("direction") == "undetermined" and (hi < 0 or lo > 0)


def _short(m: dict[str, Any] | None, points: bool, per_maze: bool = True) -> str:
    """``ours [lo, hi] label``: a claim's estimate, 95 % CI and its deciding label (the equivalence
    of a no-loss claim, else the direction), marked where the 95 % CI and the label disagree, in bold
    only where it is a per-maze ``loss`` (A77)."""
    if m is None:
        return "–"
    ci = _ci(m, True, 1)
    ci = ci.replace(" %", " pt") if points else ci
    label = (m.get("equivalence") or m.get("direction")) if points else m.get("direction")
    text = f"{ci} {label or '–'}" + (DISAGREE if _disagrees(m, points) else "")
    return f"**{text}**" if per_maze and label == "loss" else text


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
        if cid.endswith(".mean") and m.get("equivalence") != "loss":
            pass  # a mean over mazes dilutes the per-maze findings: "Lost" lists those (A77)
        elif points and (m.get("equivalence") == "loss" or m.get("direction") == "decrease"):
            how = {"loss": "beyond the 10-point margin",
                   "not informative": "a definite drop, in a mean over mazes where the traditional arm rarely succeeds",
                   }.get(m.get("equivalence"), "a definite drop; beyond the 10-point margin: undetermined")  # fmt: skip
            lost.append(f"{_where(cid)}, {what} {num} ({how})")
        elif not points and m.get("direction") == "increase":
            lost.append(f"{_where(cid)}, {what} {num}")
        if not points and m.get("direction") == "decrease" and fam.startswith(("compute", "episodes")):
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


#: A secondary reading is shown only where it is defined in at least this share of its resamples (A77).
DEFINED_AT_LEAST = 0.95


def _defined(r: dict[str, Any]) -> bool:
    d = r.get("defined")
    return not isinstance(d, (int, float)) or d >= DEFINED_AT_LEAST


def _sensitivity_line(c: dict[str, Any]) -> str:
    """Which compute labels a secondary reading of endpoint (a) would change (A66)."""
    changed: dict[str, list[str]] = {}
    for cid, m in c.items():
        sens = (m.get("details") or {}).get("sensitivity")
        if not sens:
            continue
        for name, r in sens.items():
            lo, hi = r.get("ci_family") or (None, None)
            if lo is None or hi is None or not _defined(r):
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

    def mde(m: dict[str, Any]) -> str:
        return f" (MDE {_num(m['mde'], True, 0).lstrip('+')})" if isinstance(m.get("mde"), (int, float)) else ""

    yoked = [f"{_MAZES.get(cid.rsplit('.', 1)[1])}, {rho(cid.split('.')[2])}: {_ci(m, True, 1)} {m.get('verdict')}{mde(m)}"
             for cid, m in c.items() if cid.startswith("ctrl.yoked.")]  # fmt: skip
    why = [f"T × {WHY_POINTS[cid.rsplit('.', 1)[1]]:g}, {rho(cid.split('.')[1])}: {_ci(m, True, 1)} "
           f"{m.get('direction') or m.get('verdict')}{mde(m)}" for cid, m in c.items() if cid.startswith("why.")]  # fmt: skip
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


def _pairs_line(c: dict[str, Any]) -> str:
    """The (maze, seed) pairs per maze behind the answer's columns (the largest n of a maze's claims)."""
    per = {}
    for mz in MAZE_KEYS:
        ns = [m.get("n") or 0 for cid, m in c.items() if cid.startswith("primary.") and cid.endswith("." + mz)]
        if ns:
            per[mz] = max(ns)
    return ", ".join(f"{v} on {_MAZES[k]}" for k, v in per.items())


def _dropped_line(sets: dict[str, dict[str, Any]]) -> str:
    """Every pair a set's claim left out, with why (A77): from each set's per-maze claims' ``dropped``."""
    seen: dict[tuple[str, int, str], str] = {}
    for name, claims in sets.items():
        for cid, m in claims.items():
            for d in (m.get("details") or {}).get("dropped") or []:
                mz = cid.rsplit(".", 1)[1]
                arm = "yoked control" if cid.startswith(("ctrl.yoked.", "why.")) else cid.rsplit(".", 2)[0]
                seen.setdefault((f"set {name}, {_MAZES.get(mz, mz)}", int(d["seed"]), arm), d["reason"])
    if not seen:
        return ""
    return "**Pairs left out:** " + "; ".join(f"{where} seed {seed} ({arm}): {why}" for (where, seed, arm), why in seen.items()) + "."


def _difference_line(rep: dict[str, Any]) -> str:
    """The pooled claims whose B - A CI excludes 0 (A77)."""
    named = []
    for cid, chk in (rep.get("claims") or {}).items():
        lo, hi = ((chk.get("difference_b_minus_a") or {}).get("ci")) or (None, None)
        if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and (lo > 0 or hi < 0):
            named.append(f"`{cid.removeprefix('primary.')}`")
    return (", and the CI of B − A excludes 0 on " + ", ".join(named)) if named else ", and the CI of B − A contains 0 on every pooled claim"


def _tuned_line(c: dict[str, Any]) -> str:
    """Lazy learning against the tuned fixed interval (A73), per maze and over the mazes."""
    rows = {cid: m for cid, m in c.items() if cid.startswith("primary.vs_tuned.")}
    if not rows:
        return "**Against a tuned fixed interval** (register A73): not yet measured on the pooled sets."
    parts = []
    for r in ("rho2", "rho32"):
        cells = [f"{_MAZES[cid.rsplit('.', 1)[1]]} {_ci(m, True, 1)} {m.get('direction')}" + (DISAGREE if _disagrees(m, False) else "")
                 for cid, m in rows.items() if cid.startswith(f"primary.vs_tuned.{r}.lazy.")]  # fmt: skip
        parts.append(f"ρ = {r.removeprefix('rho')}: " + "; ".join(cells))
    beats = [cid for cid, m in rows.items() if ".lazy." in cid and m.get("direction") == "decrease"]
    loses = [cid for cid, m in rows.items() if ".lazy." in cid and m.get("direction") == "increase"]
    verdict = ("lazy learning needs less compute to solve than the best fixed interval on " + ", ".join(
        f"`{x.removeprefix('primary.vs_tuned.')}`" for x in beats) if beats else
        "lazy learning beats the best fixed interval nowhere")  # fmt: skip
    if loses:
        verdict += "; it needs more on " + ", ".join(f"`{x.removeprefix('primary.vs_tuned.')}`" for x in loses)
    return f"**Against a tuned fixed interval** (N* per maze and ρ from the declared grid, A73): {verdict}. Lazy vs fixed N*: " + "; ".join(parts) + "."


def _aa_line(c: dict[str, Any]) -> str:
    """The A/A control (A72): every label it gives, and which are not the expected ones."""
    rows = {cid: m for cid, m in c.items() if cid.startswith("ctrl.aa.")}
    if not rows:
        return "**A/A control** (register A72): not yet measured on the pooled sets."
    odd = [f"`{cid}` {_label(m)}" for cid, m in rows.items()
           if m.get("direction") not in ("undetermined", None) or m.get("equivalence") not in (None, "no loss", "not informative")]  # fmt: skip
    return (f"**A/A control** (traditional against itself on other random streams, {len(rows)} claims, A72): "
            + ("every direction `undetermined` and every informative no-loss label `no loss`, as a pipeline "
               "that manufactures no labels must give" if not odd else "not as expected on " + "; ".join(odd)) + ".")


COVERAGE = "expectations/coverage.json"


def _coverage_line(root: Path) -> str:
    """What the coverage study (A76) says of the intervals on this screen: which procedures pass, and
    the family-wise error of each procedure's Holm labels under the swap-null."""
    got = _load(root, COVERAGE)
    if got is None:
        return "**Coverage** (register A76): the coverage study has not run (`nox -s coverage`)."
    procs = got.get("procedures") or {}
    passing = [k for k, v in procs.items() if v.get("passes")]
    fwer = {f["name"].split()[-1]: f for f in got.get("fwer") or []}

    def err(key: str) -> str:
        f = fwer.get(key)
        return f"{f['fwer']:.3f} ± {f['mcse']:.3f}" if f else "–"

    text = ("**Coverage** (the coverage study of these intervals, A76, the block below): "
            + (f"{', '.join(passing)} {'passes' if len(passing) == 1 else 'pass'} every declared rule" if passing
               else "no procedure passes every declared rule")
            + f". The two-level bootstrap these committed intervals come from (P2) over-covers, so its labels are "
            f"conservative: the FWER of its Holm labels under a null is {err('draws5+P2')}; the plain bootstrap of "
            f"seed pairs that A71 adopts (P1) under-covers, its FWER {err('complete+P1')}, above the declared "
            "0.05 plus two Monte-Carlo errors")  # fmt: skip
    p4 = procs.get("P4")
    if p4 is not None and p4.get("passes") is not None:
        text += (". P4, the BCa interval on P1's resamples (A78, chosen after P1's result), "
                 + ("passes: the reruns' answer takes its intervals and Holm labels from it" if p4["passes"]
                    else f"fails too ({len(p4['failed'])} broken rules)")
                 + f"; its FWER {err('complete+P4')}")  # fmt: skip
    return text + "."


def block_answer(root: Path, _: str | None = None) -> str:
    """The answer, per maze first: a table of every primary endpoint per method and maze (pooled
    estimate, 95 % CI, deciding label, a per-maze loss in bold, a cell whose 95 % CI and label disagree
    marked), the definite per-maze losses and the savings and what the data cannot tell, the tuned
    fixed interval, the A/A control, which labels the horizon decides, the why, the pairs left out
    and the replication check."""
    pooled = _load(root, POOLED)
    if pooled is None:
        return _missing(POOLED, "The pooled answer over both powered seed sets")
    c = pooled["claims"]
    n = max((m.get("n") or 0) for m in c.values())
    mc = next((m["details"]["monte_carlo"] for m in c.values() if (m.get("details") or {}).get("monte_carlo")), None)
    widen = [m["details"]["calibration_widening"] for m in c.values()
             if isinstance((m.get("details") or {}).get("calibration_widening"), (int, float))]  # fmt: skip
    how = f"Pooled over both powered seed sets ({n} (maze, seed) pairs per mean over the mazes: {_pairs_line(c)}), 95 % CIs"
    per_seed = (((pooled.get("sets") or {}).get("A") or {}).get("calibration") or {}).get("per_seed")
    if per_seed:
        how += " with each evaluation seed's T from its own calibration seeds (the complete algorithm, A71)"
    elif widen:
        draws = ((((pooled.get("sets") or {}).get("A") or {}).get("calibration") or {}).get("draws") or {}).get("10x10", [])
        how += (f" that include the calibration's variance (T drawn {len(draws) or 'several'} "
                f"times per set, a two-level bootstrap that A71 supersedes; the CIs are {min(widen):.2f}–{max(widen):.2f} × as wide as with T fixed)")  # fmt: skip
    if mc:
        how += f"; a label is definite only when all {mc.get('bootstrap_seeds')} bootstrap seeds give it, else `borderline`"
    how += (f". A per-maze loss is in bold; {DISAGREE} marks a cell whose 95 % CI says more than its label, which is "
            "decided at the claim's Holm level (a direction) or the family's Bonferroni level (a no-loss label)")
    lines = [how + "."]
    table = ["| method | maze | " + " | ".join(h for _, h in _ANSWER_COLUMNS) + " |", "|---|---|" + "---|" * len(_ANSWER_COLUMNS)]
    for method in _METHOD_WORDS:
        for mz, word in _MAZES.items():
            cells = [_short(c.get(f"primary.{fam}.{method}.{mz}"), fam in _POINTS, mz != "mean") for fam, _ in _ANSWER_COLUMNS]
            table.append(f"| {method} | {word} | " + " | ".join(cells) + " |")
    lines.append("\n".join(table))
    lines += _answer_lists(c)
    sets = {"A": (_load(root, SET_A) or {}).get("claims", {}), "B": (_load(root, SET_B) or {}).get("claims", {})}
    rep = pooled.get("replication", {})
    for extra in (_coverage_line(root), _tuned_line(c), _aa_line(c), _sensitivity_line(c), _why_line(c, rep, pooled),
                  _dropped_line(sets)):
        if extra:
            lines.append(extra)
    lines.append(
        f"**Replication:** set B against set A, {len(rep.get('hard_flips', []))} pooled claims flip between two "
        f"definite labels and {len(rep.get('soft_flips', []))} between a definite label and an indefinite one"
        f"{_difference_line(rep)} (the table below and `expectations/powered_pooled.json`)."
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
            shown = _defined(r)
            cells.append(_ci({"ours": r.get("estimate"), "ci_low": ci[0], "ci_high": ci[1]}, True, 1) if shown
                         else f"– (defined in {100 * float(r.get('defined') or 0):.1f} % of resamples)")  # fmt: skip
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
        for mz in MAZE_KEYS_AND_MEAN:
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


# -- rules chosen after their results were seen (A64-A68, A71-A77) ------------------------------------
CHOSEN_AFTER = f"{SUPERSEDED}/rules_before_after.json"
FIRST_YOKED = f"{SUPERSEDED}/yoked_first_run.json"
#: Rule -> (what it changed, the key of its "before" labels in CHOSEN_AFTER).
_CHOSEN = {
    "A64": ("every bootstrap label repeated under 20 bootstrap seeds at 19,999 resamples, `borderline` where they "
            "differ (before: one seed at 9,999)", "A64_before"),
    "A65": ("the two-level bootstrap over 5 calibration draws (before: T held fixed)", "A65_before"),
    "A67": ("`not informative` where the traditional arm succeeds in under a quarter of a maze's seeds (before: "
            "no such label)", "A67_before"),
}


def block_chosen_after(root: Path, _: str | None = None) -> str:
    """A row per rule chosen after results on the same seeds had been seen: the pooled labels that
    differ under the rule before and after it, recomputed from the committed per-seed values
    (``python -m paper_repro.study.disclosure``), the earlier set-A yoked result (A68), and the rules
    declared since (A71-A77), whose labels come with the reruns."""
    got = _load(root, CHOSEN_AFTER)
    if got is None:
        return _missing(CHOSEN_AFTER, "The labels under the rules before and after")
    now = got["now"]
    rows = ["| rule | what it changed | pooled labels that differ (before → after) |", "|---|---|---|"]
    for rule, (what, key) in _CHOSEN.items():
        before = got[key]
        moved = [f"`{cid.removeprefix('primary.')}` {'/'.join(str(x) for x in before[cid][:3] if x)} → "
                 f"{'/'.join(str(x) for x in now[cid][:3] if x)}" for cid in now if cid in before and before[cid][:3] != now[cid][:3]]  # fmt: skip
        rows.append(f"| {rule} | {what} | {len(moved)} of {len(now)}" + (": " + "; ".join(moved) if moved else "") + " |")
    rows.append("| A66 | the horizon-sensitivity readings beside each compute claim | none: the readings carry no label "
                "(the answer's horizon line says which labels they would change) |")
    first = _load(root, FIRST_YOKED)
    if first is not None:
        cells = []
        for name, claims in first["sets"].items():
            m = claims.get("ctrl.yoked.rho2.mean")
            if m:
                cells.append(f"{'set A' if name == 'powered' else 'set B'} {_ci(m, True, 1)} {m['verdict']}")
        rows.append("| A68 | the yoked control pooled over both sets and the T × ½ / 2 dose-response (before: per set) | "
                    f"first run (commit `{first['commit']}`), ρ = 2, mean over mazes: " + "; ".join(cells) +
                    "; the rerun and the pooled labels: the answer's why line |")  # fmt: skip
    rows.append("| A71–A77 | the complete algorithm, the A/A control, the tuned fixed interval, the why's vocabulary and "
                "scale, the coverage study, the first screen (declared before their runs, after the audit of the "
                "committed results) | the labels under the two-level design are the committed pooled file's; those "
                "under the complete algorithm come with the reruns |")
    return "\n".join(rows)


# -- the why on its own scale (A74, A75) -------------------------------------------------------------
WHY = "expectations/why.json"


def block_why(root: Path, _: str | None = None) -> str:
    """The why in one sentence from the why scale's record, then its claims: per maze and over the mazes
    at both ρ, lazy against its yoked control (label, 95 % CI, MDE), the n per maze against the n the
    margin needs, and the dose-response on 15×15."""
    got = _load(root, WHY)
    if got is None:
        return _missing(WHY, "The why on its own scale (register A74, A75; `nox -s why`)")
    claims = {m["claim"]: m for m in got.get("claims", [])}
    design = got.get("design") or {}
    margin = got.get("margin")

    def cell(cid: str) -> str:
        m = claims.get(cid)
        if m is None:
            return "–"
        mde = f", MDE {_num(m['mde'], True, 0).lstrip('+')}" if isinstance(m.get("mde"), (int, float)) else ""
        return f"{_ci(m, True, 1)} {m.get('verdict')}{mde}"

    head = claims.get("ctrl.yoked.rho2.mean")
    margin_text = f"±{_num(margin, True, 0).lstrip('+')}" if isinstance(margin, (int, float)) else "the margin"
    sentence = ("**The why, on its own seeds:** against a fixed schedule at its own realised rate, lazy learning is "
                f"`{head.get('verdict')}` over the mazes at ρ = 2 ({cell('ctrl.yoked.rho2.mean')}; equivalence margin "
                f"{margin_text})" if head else "**The why, on its own seeds:** not measured")  # fmt: skip
    short = [f"{maze} ({d['seeds']} seeds, {d['seeds_needed']} needed)" for maze, d in design.items()
             if d.get("seeds_needed") and d["seeds"] < d["seeds_needed"]]  # fmt: skip
    if short:
        sentence += "; the margin's power is not reached on " + ", ".join(short)
    rows = ["| maze | seeds (needed for the margin) | ρ = 2 | ρ = 32 |", "|---|---|---|---|"]
    for maze, mz in (("10x10", "10"), ("15x15", "15"), ("20x20", "20"), ("mean", "mean")):
        d = design.get(maze) or {}
        n = f"{d.get('seeds')} ({d.get('seeds_needed')})" if d else "–"
        rows.append(f"| {_MAZES[mz]} | {n} | {cell(f'ctrl.yoked.rho2.{mz}')} | {cell(f'ctrl.yoked.rho32.{mz}')} |")
    dose = [f"T × {f}: ρ = 2 {cell(f'why.rho2.{k}')}; ρ = 32 {cell(f'why.rho32.{k}')}"
            for k, f in (("half", "½"), ("one", "1"), ("double", "2"))]  # fmt: skip
    return sentence + ".\n\n" + "\n".join(rows) + "\n\nOn 15×15 at other T (its yoked control each): " + "; ".join(dose) + "."


# -- the headline: the answer in three generated sentences (README's and REPRODUCE.md's first lines) --
_WORDS = {"lazy": "lazy learning", "norep": "removing repetitions", "combined": "the combined method"}


def _join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1] if items else ""


def block_headline(root: Path, _: str | None = None) -> str:
    """Three sentences from the pooled labels: what is saved (per maze, on the paper's fixed schedule
    and at equal compute), what is lost (per-maze losses only), and what it is measured against (the
    tuned fixed interval and the yoked control), each with the claim ids' labels it reads."""
    pooled = _load(root, POOLED)
    if pooled is None:
        return _missing(POOLED, "The answer in three sentences")
    c = pooled["claims"]

    def where(endpoint: str, method: str, label: str = "decrease", key: str = "direction") -> list[str]:
        return [_MAZES[mz] for mz in MAZE_KEYS if (c.get(f"primary.{endpoint}.{method}.{mz}") or {}).get(key) == label]

    fixed = [f"{_WORDS[m]} on {_join(w)}" for m in _WORDS if (w := where("episodes300.rho2", m))]
    equal = [f"{_WORDS[m]} on {_join(w)} at ρ = {r.removeprefix('rho')}" for r in ("rho2", "rho32") for m in _WORDS
             if (w := where(f"compute.{r}", m))]  # fmt: skip
    s1 = ("**Saved:** on the paper's own schedule of 300 episodes, " + (_join(fixed) or "no method")
          + " spend definitely less compute; followed to the same compute, the per-maze saving is definite for "
          + (_join(equal) if equal else "no method on any maze") + ".")  # fmt: skip
    lost = [f"{_WORDS[m]} on {_join(w)}" for m in _WORDS if (w := where("no_loss300", m, "loss", "equivalence"))]
    lost_h = [f"{_WORDS[m]} on {_join(w)}" for m in _WORDS if (w := where("no_loss_h", m, "loss", "equivalence"))]
    s2 = ("**Lost:** " + (f"success after those 300 episodes, {_join(lost)}" if lost else "no success after 300 episodes on any maze")
          + "; at equal compute " + (f"success, {_join(lost_h)}" if lost_h else "no per-maze loss of success is found")
          + ".")  # fmt: skip
    tuned = [cid for cid, m in c.items() if cid.startswith("primary.vs_tuned.") and ".lazy." in cid and m.get("direction") == "decrease"]
    if any(cid.startswith("primary.vs_tuned.") for cid in c):
        against = ("lazy learning beats the best tuned fixed interval on " + _join([f"`{x.removeprefix('primary.vs_tuned.')}`" for x in tuned])
                   if tuned else "lazy learning beats the best tuned fixed interval on no maze")  # fmt: skip
    else:
        against = "against a tuned fixed interval it is not yet measured"
    yoked = {m.get("verdict") for cid, m in c.items() if cid.startswith("ctrl.yoked.")}
    s3 = (f"**Against what:** {against}; against a fixed schedule at its own realised rate (the yoked control) the labels are "
          + (_join(sorted(f"`{v}`" for v in yoked if v)) or "not measured") + " (the why: REPRODUCE.md).")  # fmt: skip
    return "\n\n".join([s1, s2, s3])


COMPILE_PROFILE = "expectations/compile_profile.json"


def block_first_contact(root: Path, _: str | None = None) -> str:
    """What the README's two commands cost on the machine the committed records come from: the
    kernels' first compilation (the compile profile's quick warm-up) and the quick protocol's run
    (its committed summary), beside the install, which neither record times."""
    from paper_repro.report.runs import _machine

    quick = _load(root, "expectations/quick.json")
    prof = _load(root, COMPILE_PROFILE)
    if quick is None:
        return _missing("expectations/quick.json", "The first command's times")
    warm = ((prof or {}).get("cases") or {}).get("quick reproduction's warm-up") or {}
    compile_text = (f"compiles the training kernels for the CPU once ({warm['wall_s']:.0f} s, `{COMPILE_PROFILE}`)"
                    if isinstance(warm.get("wall_s"), (int, float)) else "compiles the training kernels for the CPU once")  # fmt: skip
    return (f"On the machine the committed records come from ({_machine(quick.get('provenance') or {})}), the first "
            "command installs the locked environment (torch's CPU build included) into its own virtualenv, "
            f"{compile_text}, then runs the quick protocol in {quick['total_wall_time_s']:.0f} s "
            f"(`expectations/quick.json`: {quick['run_costs']['runs']} runs); the second installs the same "
            "environment and runs the test suite, several minutes on two cores. Later runs reuse the compiled kernels.")
