"""Beyond the maze, inside Stable-Baselines3: lazy learning in SB3's own DQN against RL Zoo's tuned DQN
and a rate-matched control. Not in the paper; not part of the reproduction.

Arms, per env (``paper_repro.study.sb3_runs``, register A59): ``zoo`` = SB3's ``DQN`` with rl_zoo3 2.9.2's
``hyperparams/dqn.yml`` entry as read from the installed package; ``lazy`` = the same with
``paper_repro.integrations.sb3.LazyTrainFreq(T, C1, C2)``; ``rate`` = the same with ``RateTrainFreq(r)``. T and r
are calibrated per env on calibration seeds disjoint from the evaluation seeds (A60: the zoo arm's
runs give T by A30's rule, the lazy arm's runs with that T give r). Then every evaluation run of
every env, arm and seed in one randomised order on at most 2 workers, one torch thread each: the
wall seconds compared are from that one sweep, each stored with the env steps and updates of the
same moment.

Envs: the full scale runs CartPole-v1, Acrobot-v1, MountainCar-v0 and LunarLander-v3 (box2d, in the
``sb3`` extra) at the zoo's budget (A61: per env the seeds whose three arms finished before the
declared deadline of its sweep; LunarLander-v3's three arms took about 2,000 worker-seconds a seed in
its sweep).

This script only measures and draws. Its scales are ``paper_repro.study.scales.SB3_SCALES``, its claims
and labels ``paper_repro.study.claims.SB3_COMPARISONS`` / ``sb3_labels`` (A61), declared before the runs.

Outputs: ``<results>/beyond_sb3.json`` (the record: calibration, per env and arm the counts and
times, each claim's estimate, CI and labels, the ``--expect`` numbers, the registry hash and the
code revision) and ``.md`` (the table); ``figures/beyond_sb3_{curves,survival,final}.png`` (+ PDF)
at full scale, else under the results directory. The runs are swept and stored as every run of the
package is (``runner.run_sweep`` into a ``ResultStore`` under ``<results>/beyond_sb3_runs/``, one
``RunResult`` each) and reused (``--fresh`` removes them).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from paper_repro.core.sb3_config import SB3Config
from paper_repro.plotting import figure, final_iqm_bars, improvement_points, iqm_panel, km_panel
from paper_repro.scripts import cli_main
from paper_repro.store.cache import ResultStore
from paper_repro.store.provenance import provenance, registry_hash
from paper_repro.store.result import RunResult
from paper_repro.study import transfer
from paper_repro.study.claims import SB3_CHECK_TOLERANCE, SB3_COMPARISONS, Measurement, sb3_claims
from paper_repro.study.context import Context
from paper_repro.study.measures import SIGNAL_COLUMN
from paper_repro.study.rules import sb3_labels, sb3_level
from paper_repro.study.runner import RunSpec
from paper_repro.study.scales import SB3_ORDER_SEED, SB3_SCALES, SB3Scale

NAME = "beyond_sb3"
CLAIMS: list[str] = []  # not claims of the paper: claims.SB3_COMPARISONS
ARMS = ("zoo", "lazy", "rate")
COLORS = {"zoo": "#4c72b0", "lazy": "#dd8452", "rate": "#55a868"}
RUNS_DIR = "beyond_sb3_runs"
MAX_WORKERS = 2
#: the curves' and the survival figure's x axes: (a run's evaluation column, ``sb3_runs.EVAL_FIELDS``; label)
CLOCKS = (("eval_step", "env steps"), ("eval_updates", "gradient updates"), ("eval_train_s", "training wall s"))




def add_arguments(parser: Any) -> None:
    parser.add_argument("--envs", default=None, help="comma-separated Gymnasium ids (default: the scale's)")
    parser.add_argument(
        "--stored-only",
        action="store_true",
        help="run nothing new: measure and draw from the stored runs, on the seeds whose every env and "
        "arm is stored (the full scale's stopping rule, register A61)",
    )
    transfer.add_expect_argument(parser, "a committed record (e.g. expectations/beyond_sb3_quick.json)")


# ------------------------------------------------------------------------------------ runs


#: each arm's calibrated values (``transfer.calibrate``) as ``SB3Config`` fields
ARM_VALUES = {"zoo": lambda c: {}, "lazy": lambda c: {"threshold": c["T"]}, "rate": lambda c: {"rate": c["rate"]}}


def _spec(env: str, arm: str, seed: int, scale: SB3Scale, calibrated: dict[str, Any]) -> RunSpec:
    from paper_repro.study.sb3_runs import zoo_hyperparams

    arm_value = ARM_VALUES[arm](calibrated)
    budget = scale.n_timesteps or zoo_hyperparams(env)["n_timesteps"]
    config = SB3Config(env, arm, n_timesteps=scale.n_timesteps, net_arch=scale.net_arch,
                       eval_every=max(1, budget // scale.eval_points), eval_episodes=scale.eval_episodes,
                       **arm_value)  # fmt: skip
    return RunSpec(config, seed, config.label(seed))


def sweep(ctx: Context, specs: Sequence[RunSpec], desc: str, stored_only: bool = False) -> dict[RunSpec, RunResult]:
    """The runs of ``specs`` (``runner.run_sweep``: stored ones loaded, the others run in the order
    given on at most :data:`MAX_WORKERS` forked processes; with ``stored_only`` the stored ones
    only); failures go to ``ctx.failures``."""
    from paper_repro.study.runner import run_sweep, stored_results
    from paper_repro.study.sb3_runs import run, sb3_code_version

    store, version = ctx.results_dir / RUNS_DIR, sb3_code_version()
    if stored_only:
        return stored_results(specs, store, version)
    workers = max(1, min(MAX_WORKERS, int(ctx.sweep.get("workers") or 1)))
    got = run_sweep(specs, results_dir=store, workers=workers, progress=ctx.sweep.get("progress", True), desc=desc,
                    run_fn=run, version=version, fork=True)  # fmt: skip
    ctx.failures.update(got.failures)
    return got.results


def reward_threshold(env: str) -> float:
    """Gymnasium's ``reward_threshold`` of the env's registered spec (A59)."""
    import gymnasium

    t = gymnasium.spec(env).reward_threshold
    if t is None:
        raise ValueError(f"{env} has no reward_threshold in its Gymnasium spec")
    return float(t)


def _for_calibration(r: RunResult, threshold: float) -> Any:
    """A zoo run as ``measures.calibrate_threshold`` reads a run: per-episode signal, solved episode."""
    signal = np.asarray(r.episodes["signal"], dtype=float)
    i = transfer.solved_index(r, threshold)
    solved_episode = 0
    if i is not None:
        step = r.final_state["eval_step"][i]
        solved_episode = int(sum(s <= step for s in r.episodes["end_step"]))
    return SimpleNamespace(episodes={SIGNAL_COLUMN["td_loss"]: signal}, counters={"solved_episode": solved_episode})


def sb3_calibration(ctx: Context, scale: SB3Scale, stored_only: bool = False) -> dict[str, dict[str, Any]]:
    """Per env, T from the zoo arm's calibration runs and r from the lazy arm's with that T
    (``transfer.calibrate``, A60), and the env's reward threshold. With ``stored_only`` an env
    whose calibration runs are not all stored is left out."""
    from paper_repro.study.sb3_runs import learning_phase_steps

    cal = transfer.calibrate(
        scale.envs, scale.calibration_seeds, lambda e, a, s, c: _spec(e, a, s, scale, c),
        lambda specs, desc: sweep(ctx, specs, desc, stored_only),
        lambda e, r: _for_calibration(r, reward_threshold(e)), learning_phase_steps,
    )  # fmt: skip
    return {e: {**c, "threshold": reward_threshold(e)} for e, c in cal.items()}


def sweep_order(envs: Sequence[str], seeds: Sequence[int]) -> list[tuple[str, str, int]]:
    """The evaluation sweep's order (A61): seed blocks in seed order, each block every (env, arm) of
    its seed in a randomised order (``SB3_ORDER_SEED`` and the seed)."""
    out = []
    for seed in seeds:
        block = [(e, a, seed) for e in envs for a in ARMS]
        out += [block[i] for i in np.random.default_rng([SB3_ORDER_SEED, seed]).permutation(len(block))]
    return out


def evaluation_runs(ctx: Context, scale: SB3Scale, stored_only: bool = False) -> tuple[dict[str, Any], dict[str, Any], dict[str, list[int]]]:
    """Calibration, then every evaluation run in :func:`sweep_order` (with ``stored_only``: the stored
    runs only): (calibration, {env: {arm: runs of the env's complete seeds}}, {env: those seeds})."""
    cal = sb3_calibration(ctx, scale, stored_only)
    index = {s: i for i, s in enumerate(scale.seeds)}

    def order(specs: dict[tuple[str, str], list[RunSpec]]) -> list[RunSpec]:
        return [specs[e, a][index[s]] for e, a, s in sweep_order(list(cal), scale.seeds)]

    got = transfer.run_arms(cal, scale.seeds, ARMS, lambda e, a, s, c: _spec(e, a, s, scale, c),
                            lambda specs, desc: sweep(ctx, specs, desc, stored_only), order,
                            "SB3 runs (interleaved)")  # fmt: skip
    # A61: per env only the seeds whose three arms are all stored are compared
    seeds = {e: [s for i, s in enumerate(scale.seeds) if all(got[e][a][i] is not None for a in ARMS)] for e in got}
    runs = {e: {a: [got[e][a][index[s]] for s in seeds[e]] for a in ARMS} for e in got}
    return cal, runs, seeds


# ------------------------------------------------------------------------------- measures


def _paired(runs: dict[str, list[RunResult]], key: str, base: str, treat: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-seed values of counter ``key`` of two arms on the seeds both have."""
    b = {r.seed: r.counters[key] for r in runs[base]}
    t = {r.seed: r.counters[key] for r in runs[treat]}
    seeds = sorted(set(b) & set(t))
    return np.array([b[s] for s in seeds], dtype=float), np.array([t[s] for s in seeds], dtype=float)


def _at_threshold(r: RunResult, threshold: float) -> int | None:
    """Env steps at the first evaluation at the threshold (None: never reached)."""
    i = transfer.solved_index(r, threshold)
    return None if i is None else int(r.final_state["eval_step"][i])


def _final(recs: Sequence[RunResult]) -> np.ndarray:
    return np.array([r.final_state["eval_return"][-1] for r in recs], dtype=float)


def env_numbers(env: str, cal: dict[str, Any], runs: dict[str, list[RunResult]], scale: SB3Scale,
                n_envs: int) -> dict[str, Any]:  # fmt: skip
    """One env's numbers: per arm counts, times and final IQM; every claim's estimate, CI (at the
    Bonferroni level over ``n_envs``) and labels."""
    from paper_repro.stats.aggregate import iqm, probability_of_improvement
    from paper_repro.study.claims import SB3_ALPHA
    from paper_repro.study.endpoints import paired_estimate
    from paper_repro.study.sb3_runs import learning_phase_steps

    thr = cal["threshold"]
    level = sb3_level(n_envs)
    final = {a: _final(v) for a, v in runs.items() if v}
    q = iqm(final, reps=scale.reps) if final else {}
    arms: dict[str, Any] = {}
    for a, v in runs.items():
        if not v:
            continue
        c = [r.counters for r in v]
        rate = [x["updates"] / max(1, learning_phase_steps(r)) for x, r in zip(c, v, strict=True)]
        arms[a] = {
            "n": len(v),
            "updates_mean": float(np.mean([x["updates"] for x in c])),
            "env_steps_mean": float(np.mean([x["env_steps"] for x in c])),
            "train_s_mean": float(np.mean([x["train_s"] for x in c])),
            "updates_per_learning_step": float(np.mean(rate)),
            # descriptive: training wall seconds (env steps included) per gradient update, mean over runs
            "train_us_per_update": float(np.mean([1e6 * x["train_s"] / max(1, x["updates"]) for x in c])),
            "final_return": final[a].tolist(),
            "final_iqm": q[a].to_dict(),
            "solved": int(sum(transfer.solved_index(r, thr) is not None for r in v)),
            "target_period": c[0]["target_period"],
            # per seed (A70): what the wall and updates claims are recomputed from
            "seeds": [r.seed for r in v],
            "train_s": [float(x["train_s"]) for x in c],
            "updates": [int(x["updates"]) for x in c],
            "reached_threshold": [transfer.solved_index(r, thr) is not None for r in v],
            "env_steps_to_threshold": [_at_threshold(r, thr) for r in v],
        }
    claims = sb3_claims([env])
    out_claims: dict[str, Any] = {}
    for comp, (_, _, rule, _) in SB3_COMPARISONS.items():
        cid = f"sb3.{comp}.{env}"
        kind, pair = comp.split(".")[0], ("lazy", "zoo") if "zoo" in comp else ("lazy", "rate")
        if comp == "rate_match":
            pair = ("rate", "lazy")
        treat, base = pair
        if not (runs.get(treat) and runs.get(base)) or min(len(runs[treat]), len(runs[base])) < 2:
            continue
        details: dict[str, Any] = {}
        if kind == "final":
            e = probability_of_improvement(final[treat], final[base], reps=scale.reps, confidence=level)
            est, ci = e.point, (e.ci_low, e.ci_high)
        else:
            key = "train_s" if kind == "wall" else "updates"
            b, t = _paired(runs, key, base, treat)
            # the declared statistic, the change of the mean (A70), through the one engine
            c = paired_estimate({env: (b, t)}, family_size=n_envs, alpha=SB3_ALPHA, n_resamples=scale.n_resamples, seed=0)
            est, ci = c["estimate"], tuple(c["ci_family"])
            details = {"n": c["n"], "baseline_mean": float(np.mean(b)), "treatment_mean": float(np.mean(t)),
                       "p_value": c["p_value"], "mean_of_ratios": float(np.mean(t / b - 1.0))}  # fmt: skip
            if comp == "rate_match":
                details["rate_ratio"] = arms["rate"]["updates_per_learning_step"] / arms["lazy"]["updates_per_learning_step"]
        out_claims[cid] = {"estimate": est, "ci": list(ci), "level": level, **sb3_labels(claims[cid], ci),
                           "rule": rule, "details": details}  # fmt: skip
    return {"env": env, "T": cal["T"], "rate": cal["rate"], "threshold": thr, "arms": arms, "claims": out_claims}


# ------------------------------------------------------------------------------------ table


def _ci(c: dict[str, Any], pct: bool) -> str:
    f = (lambda x: f"{100 * x:.0f}") if pct else (lambda x: f"{x:.2f}")
    return f"{f(c['estimate'])} [{f(c['ci'][0])}, {f(c['ci'][1])}]" + (" %" if pct else "")


def claim_cell(m: dict[str, Any], comp: str) -> str:
    """A claim's estimate, CI and labels (``n/a`` if not measured)."""
    c = m["claims"].get(f"sb3.{comp}.{m['env']}")
    if c is None:
        return "n/a"
    text = f"{_ci(c, not comp.startswith('final'))} {c['direction']}"
    return text + (f", {c['match']}" if "match" in c else "")


def claims_table(measured: dict[str, Any]) -> str:
    """The markdown table: per env T, r, counts, every claim's estimate, CI and labels, final IQMs."""
    level = next((c["level"] for m in measured.values() for c in m["claims"].values()), math.nan)
    lines = [
        f"CIs at the {100 * level:.2f} % level (Bonferroni over the envs); labels from where they lie.",
        "",
        "| env | T | r | updates zoo / lazy / rate | updates lazy vs zoo | wall s lazy vs zoo | P(lazy > zoo) | "
        "wall s lazy vs rate | P(lazy > rate) | updates rate vs lazy | final IQM zoo / lazy / rate | solved |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, m in measured.items():
        a = m["arms"]
        ks = [k for k in ARMS if k in a]
        cells = [claim_cell(m, c) for c in SB3_COMPARISONS]
        lines.append(
            f"| {env} | {m['T']:.4g} | {m['rate']:.4g} | {' / '.join(format(a[k]['updates_mean'], '.0f') for k in ks)} | "
            + " | ".join(cells)
            + f" | {' / '.join(transfer.ci_text(a[k]['final_iqm']['point'], a[k]['final_iqm']['ci_low'], a[k]['final_iqm']['ci_high'], '{:.1f}') for k in ks)}"
            + f" | {' / '.join(str(a[k]['solved']) + '/' + str(a[k]['n']) for k in ks)} |"
        )
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ measure, report and draw


def sb3_study(ctx: Context) -> dict[str, Any]:
    """The study, once per invocation: its scale, calibration, runs and measured numbers."""

    def compute() -> dict[str, Any]:
        scale = transfer.scale_of(ctx, SB3_SCALES, "SB3 study")
        if not ctx.options.get("resume", True):  # --fresh: the store's own clear, as for every store
            ResultStore(ctx.results_dir / RUNS_DIR).clear()
        cal, runs, seeds = evaluation_runs(ctx, scale, bool(ctx.options.get("stored_only")))
        # the Bonferroni level counts the scale's envs, measured or not (A61)
        measured = {e: env_numbers(e, cal[e], runs[e], scale, len(scale.envs)) for e in runs if seeds[e]}
        return {"scale": scale, "calibration": cal, "runs": runs, "seeds": seeds, "measured": measured}

    return ctx.memo(NAME, compute)


def measure(ctx: Context) -> list[Measurement]:
    """No claim of the paper: this study's claims (``claims.SB3_COMPARISONS``) are in :func:`report`."""
    sb3_study(ctx)
    return []


def report(ctx: Context) -> dict[str, Any]:
    """The record: calibration, per env and arm the counts and times, each claim's estimate, CI
    and labels, the ``--expect`` numbers (and ``--expect``'s mismatches under ``failed``)."""
    s = sb3_study(ctx)
    scale, measured, seeds = s["scale"], s["measured"], s["seeds"]
    expect = transfer.expectations(measured, SB3_CHECK_TOLERANCE,
                                   lambda m: {"T": m["T"], "rate": m["rate"], "threshold": m["threshold"]})  # fmt: skip
    return {
        "scale": scale.name,
        "envs": list(scale.envs),
        "seeds": {e: seeds[e] for e in measured},
        "seeds_declared": list(scale.seeds),
        "not_run": [e for e in scale.envs if e not in measured],  # no calibration, or no seed complete
        "calibration_seeds": list(scale.calibration_seeds),
        "n_timesteps": scale.n_timesteps,
        "net_arch": scale.net_arch,
        "calibration": s["calibration"],
        "measured": measured,
        "expect": expect,
        "failed": transfer.expect_failures(ctx, expect, "expect"),
        "claims_registry": registry_hash(),
        "provenance": provenance(),
    }


def draw(ctx: Context) -> list[Path]:
    """The table (``<results>/beyond_sb3.md``) and the figures: IQM curves, Kaplan–Meier time to
    the reward threshold, final IQM and probability of improvement."""
    s = sb3_study(ctx)
    scale, measured = s["scale"], s["measured"]
    text = claims_table(measured)
    if scale.name != "full":
        text = f"> {scale.name} scale ({len(scale.seeds)} seeds, {scale.n_timesteps} steps): the plumbing, not an answer.\n\n" + text
    transfer.write_table(ctx, NAME, text)
    runs = {e: s["runs"][e] for e in measured}
    envs = [e for e in runs if all(runs[e][a] for a in ARMS)]
    paths: list[Path] = []
    if not envs:
        return paths
    fig, axes = figure(3, len(envs), width=3.3, height=2.4)
    for row, env in enumerate(envs):
        for col, (clock, label) in enumerate(CLOCKS):
            curves = {arm: transfer.on_grid(runs[env][arm], clock, scale.grid) for arm in ARMS}
            iqm_panel(axes[row, col], curves, scale.reps, COLORS, measured[env]["threshold"], label,
                             f"{env}\nIQM eval return" if col == 0 else "")  # fmt: skip
    axes[0, 1].set_title("SB3 DQN: IQM greedy return, 95 % stratified-bootstrap band (rliable)")
    axes[0, -1].legend(*axes[0, 0].get_legend_handles_labels(), fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    paths += ctx.savefig(fig, f"{NAME}_curves")

    fig, axes = figure(3, len(envs), width=3.3, height=2.4)
    for row, env in enumerate(envs):
        for col, (clock, label) in enumerate(CLOCKS):
            times = {arm: transfer.time_to_threshold(runs[env][arm], clock, measured[env]["threshold"]) for arm in ARMS}
            km_panel(axes[row, col], times, COLORS, label, f"{env}\nP(reached)" if col == 0 else "")
    axes[0, 1].set_title("SB3 DQN: Kaplan–Meier time to the reward threshold")
    axes[0, -1].legend(*axes[0, 0].get_legend_handles_labels(), fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    paths += ctx.savefig(fig, f"{NAME}_survival")

    fig, axes = figure(2, 1, width=4.8, height=2.8)
    final_iqm_bars(axes[0, 0], measured, envs, ARMS, COLORS, "final IQM eval return (95 % CI)")
    points = {}
    for base in ("zoo", "rate"):
        cs = [measured[e]["claims"].get(f"sb3.final.lazy_vs_{base}.{e}") for e in envs]
        points[base] = [(c["estimate"], *c["ci"]) if c else None for c in cs]
    improvement_points(axes[0, 1], envs, points, COLORS, "probability of improvement (family CI)")
    paths += ctx.savefig(fig, f"{NAME}_final")
    return paths


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
