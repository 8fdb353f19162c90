"""The blocks of the speed and the statistics' power: the bench, the profile, the log-rank tests,
the power of each claim, the measured coverage of the intervals."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from paper_repro.report.answer import _METHOD_WORDS
from paper_repro.report.format import POOLED, SET_A, SET_B, _load, _machine, _missing, _when
from paper_repro.study.scales import MAZE_KEYS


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
            f"`{prov.get('code_version')}`): {units}"
            + (f"; Stable-Baselines3 DQN: {sb3}" if sb3 else "")
            + ".",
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


def block_compile_profile(root: Path, _: str | None = None) -> str:
    """The first call's compilation (``expectations/compile_profile.json``, written by ``python -m
    paper_repro.bench --compile-profile``): each case in a fresh process with an empty numba cache,
    its wall and CPU seconds, and, in a second such process recording numba's compile events (which
    slows it), its seconds of compiling and its costliest compiled functions."""
    d = _load(root, "expectations/compile_profile.json")
    if d is None:
        return _missing("expectations/compile_profile.json", "The compile profile")
    prov, cases = d.get("provenance") or {}, d["cases"]
    out = [
        "`python -m paper_repro.bench --compile-profile expectations/compile_profile.json`: each command in a fresh "
        f"process with an empty `NUMBA_CACHE_DIR`; {_machine(prov)}, {_when(prov)}.",
        "",
        "| command | wall | CPU | cache entries | load (1 min) at start / end | recorded: wall, compiling, compilations |",
        "|---|---|---|---|---|---|",
    ]
    for name, c in cases.items():
        load = c["load_average"]
        out.append(
            f"| `{' '.join(c['argv'])}` ({name}) | {c['wall_s']:.1f} s | {c['cpu_s']:.1f} s | {c['cache_entries']} | "
            f"{load['start'][0]:.2f} / {load['end'][0]:.2f} | {c['recorded']['wall_s']:.1f} s, "
            f"{c['recorded']['compile_s']:.1f} s, {c['compilations']} |"
        )
    for name, c in cases.items():
        out += ["", f"Costliest functions, {name} (seconds of compiling each, exclusive of the functions it compiled "
                "first, which includes optimising and emitting the code of everything it calls):", ""]  # fmt: skip
        out.append(", ".join(f"`{r['function']}` {r['seconds']:.2f} s" + (f" ({r['compilations']}×)" if r["compilations"] > 1 else "")
                             for r in c["top"]) + ".")  # fmt: skip
    return "\n".join(out)


_PROFILE_NAMES = {"path": "the path walk (default)", "signals": "every cell, both nets (`record_signals`)"}


def block_logrank(root: Path, _: str | None = None) -> str:
    """Per method and maze, the log-rank test of time to solve on compute at equal compute (each
    set, each ρ: ``details.logrank`` of the per-maze primary claims), the success within the
    horizon, and the runs at risk at τ (the fewer of the two arms: the rule wants at least 10)."""
    sets = {
        "A": (_load(root, SET_A) or {}).get("claims", {}),
        "B": (_load(root, SET_B) or {}).get("claims", {}),
    }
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
        for maze in MAZE_KEYS:
            d = {
                k: sets[k].get(f"primary.compute.rho32.{method}.{maze}", {}).get("details", {}) for k in sets
            }
            won = d["A"].get("success_within") or {}
            risk = [min((d[k].get("at_risk_at_tau") or {"x": 0}).values()) for k in sets]
            solved = f"{won.get('baseline', 0):.2f} / {won.get('treatment', 0):.2f}" if won else "–"
            rows.append(
                f"| {method}, {maze}×{maze} | "
                + " | ".join(test(k, r, method, maze) for r in ("rho2", "rho32") for k in sets)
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
        fam = families.setdefault(
            cid.split(".", 1)[1].rsplit(".", 2)[0], {"direction": [0, 0, 0], "size": [0, 0, 0]}
        )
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


# -- the coverage of the intervals ----------------------------------------------------------------
COVERAGE = "expectations/coverage.json"
_DESIGN_WORDS = {
    "complete": "own calibration per seed",
    "draws5": "five calibration draws",
    "fixed": "T fixed per maze",
}


def block_coverage(root: Path, _: str | None = None) -> str:
    """The coverage study (register A76, ``expectations/coverage.json``): per procedure and scenario
    the worst claim's 95 % coverage (lowest and highest of the four claims), the lowest family-level
    coverage (± its Monte-Carlo standard error), the swap-null's family-wise error, and whether the
    declared rules hold; then each procedure's verdict. A later run merged into the record (P4,
    register A78) is named with its own runtime, load and revision, and its check (P1's percentile
    intervals read off the same resamples) is reported."""
    cov = _load(root, COVERAGE)
    if cov is None:
        return _missing(COVERAGE, "The coverage study")
    par = cov["params"]
    lo, hi = par["band"]
    rows = [
        f"{cov['params']['datasets']:,} simulated data sets per scenario, {par['resamples']:,} bootstrap resamples per "
        f"interval; a scenario passes when every claim's 95 % coverage lies in [{lo}, {hi}] and the family-level "
        f"coverage (level {par['family_level']:.4f}) is at least that level less 2 MCSE; the swap-null's FWER "
        f"at most {par['alpha']} + 2 MCSE. {cov['runtime_s']:,.0f} s with {cov['workers']} worker processes, "
        f"load average {cov['load_average']['start'][0]:.1f} at the start; {_when(cov.get('provenance') or {})} "
        f"(`{COVERAGE}`, `nox -s coverage`)."
        + "".join(
            f" {', '.join(r.get('roles') or [])} (register {r.get('register')}, run later and merged): "
            f"{r['runtime_s']:,.0f} s with {r['workers']} worker processes, load average "
            f"{r['load_average']['start'][0]:.1f} at the start; {_when(r.get('provenance') or {})}."
            for r in cov.get("later_runs", [])
        ),
        "",
        "| procedure | scenario | 95 % coverage, worst claims | family coverage, worst claim | FWER | passes |",
        "|---|---|---|---|---|---|",
    ]
    names = {
        "P1": "P1 (seed pairs)",
        "P2": "P2 (two-level)",
        "P3": "P3 (T fixed)",
        "P4": "P4 (BCa, seed pairs)",
        "info": "P1 on five draws (information)",
    }

    def line(
        proc: str, scenario: str, worst: dict[str, float] | None, fwer: str, failed: list[str] | None
    ) -> str:
        ci = "–" if worst is None else f"{worst['ci95_min']:.3f}–{worst['ci95_max']:.3f}"
        fam = "–" if worst is None else f"{worst['family_min']:.4f} ± {worst['family_min_mcse']:.4f}"
        ok = "–" if failed is None else "yes" if not failed else "no"
        return f"| {proc} | {scenario} | {ci} | {fam} | {fwer} | {ok} |"

    for role in ("P1", "P2", "P3", "P4", "info"):
        for r in (x for x in cov["scenarios"] if x["role"] == role):
            what = f"`{r['endpoint']}`, β = {r['beta']:g}, {_DESIGN_WORDS[r['design']]}"
            what += ", P1's data sets" if "data_of" in r else ""
            judged = None if role == "info" else r["failed"]
            rows.append(line(names[role], what, r["worst"], "–", judged))
            if "worst_conditional" in r:
                rows.append(
                    line(
                        names[role],
                        what + ", conditional on its T",
                        r["worst_conditional"],
                        "–",
                        r["failed_conditional"],
                    )
                )
        for f in (x for x in cov["fwer"] if x["role"] == role):
            what = f"swap-null, `{f['family']}` (twelve claims), {_DESIGN_WORDS[f['design']]}"
            what += ", P1's data sets" if "data_of" in f else ""
            rows.append(line(names[role], what, None, f"{f['fwer']:.3f} ± {f['mcse']:.3f}", f["failed"]))
    verdicts = []
    for name, v in cov["procedures"].items():
        verdicts.append(
            f"{name} {'not judged' if v['passes'] is None else 'passes' if v['passes'] else 'fails'}"
        )
    rows += ["", "Declared rules: " + "; ".join(verdicts) + "."]
    checked = [r for r in cov["scenarios"] + cov["fwer"] if "percentile_check_matches" in r]
    if checked:
        off = [r["name"] for r in checked if not r["percentile_check_matches"]]
        rows += ["", "P4 runs on P1's data sets and resamples (A78): P1's percentile intervals read off them "
                 + ("give P1's committed worst coverage and FWER again in every one of its "
                    f"{len(checked)} scenarios." if not off else "differ from P1's committed ones in " + ", ".join(off) + ".")]  # fmt: skip
    return "\n".join(rows)
