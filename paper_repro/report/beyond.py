"""The blocks beyond the maze: the classic-control and SB3 studies, the ablations, the ambiguity
register and the lock."""

from __future__ import annotations

import math
import re
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

from paper_repro.report.format import _load, _missing, _when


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
