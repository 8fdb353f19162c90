"""Beyond the maze: does lazy learning transfer to CartPole-v1, Acrobot-v1 and MountainCar-v0
against RL Baselines3 Zoo's tuned DQN? Not in the paper; not part of the reproduction.

Arms, per env (``paper_repro.agent.gym_trainer``; the zoo's values in ``zoo.ZOO_DQN``):

- ``zoo``: the zoo's own schedule (``env.gradient_steps`` every ``env.train_freq`` env steps);
- ``lazy``: Algorithm 1, one gradient step every C1 env steps while the latest TD loss is above T,
  every C2 at or below it (A40: C1 = train_freq / gradient_steps, C2 = 3 C1). T is calibrated per
  env on the zoo arm's runs of the calibration seeds (``measures.calibrate_threshold``, the maze's
  rule, A30);
- ``fixed``: one gradient step every N env steps, N = the lazy arm's realised interval over the
  learning phase (Σ (env steps - learning_starts) / Σ updates) on the calibration seeds (the maze
  controls' rule, A33, without the warm-up the zoo's 1,000 steps would add; A40): about as many
  updates as lazy, without the loss-adaptive switch.

Every arm runs the zoo's budget and is evaluated (greedy, 10 episodes, own seeded env, off the
training clock) every ``env.eval_every`` env steps. Declared readings (A43), per env:

- *time saved*: the lazy arm's MODELLED training seconds over the whole budget relative to the zoo
  arm's, paired by seed (``stats.compare_paired``: mean per-seed relative change, BCa CI); also
  against ``fixed``. Modelled = updates × the unit cost of a gradient step + env steps × that of an
  env step + greedy forwards × that of a forward pass, the unit costs timed in this invocation per
  env (``cost_calibration.gym_unit_costs``): on a shared machine a run's wall time carries the load of its
  neighbours (the measured training seconds are reported beside it);
- *final return*: the last evaluation's mean return; IQM per arm with rliable's stratified
  bootstrap CI; P(lazy > zoo), P(lazy > fixed) (rliable's probability of improvement, CI);
- *performance kept*: the CI of P(lazy > zoo) reaches 0.5 or above (lazy not shown worse);
- *the claim transfers* on an env when the time saved's CI lies above 0 and performance is kept;
- time to threshold: Kaplan–Meier over seeds (unsolved runs censored at the budget), in env steps
  and in modelled training seconds.

Scales: ``full`` = 10 seeds per (env, arm), 3 calibration seeds, the zoo budget; ``quick`` = 2 seeds,
1 calibration seed, 4,000 env steps and a 32-32 network (plumbing for CI, not an answer).
Outputs: ``figures/beyond_{curves,survival,final}.png`` (+ PDF) at full scale (else under the results
directory), and ``<results>/beyond_classic_control.{json,md}`` (the verdict table).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.config import make_env_config
from paper_repro.core.jsonsafe import json_safe
from paper_repro.cost_calibration import gym_unit_costs
from paper_repro.plotting import figure, final_iqm_bars, improvement_points, iqm_panel, km_panel
from paper_repro.scripts import cli_main
from paper_repro.stats.cost_model import gym_modelled_seconds
from paper_repro.store.cache import write_atomic
from paper_repro.study import transfer
from paper_repro.study.claims import CLASSIC_SANITY_ENV as SANITY_ENV
from paper_repro.study.claims import CLASSIC_SANITY_MIN_SHARE as SANITY_MIN_SHARE
from paper_repro.study.claims import CLASSIC_TOLERANCE, Measurement
from paper_repro.study.context import Context
from paper_repro.study.runner import RunSpec
from paper_repro.study.scales import CLASSIC_ENVS as ENVS
from paper_repro.study.scales import CLASSIC_SCALES, ClassicScale
from paper_repro.study.transfer import add_expect_argument, ci_text, on_grid, pct_ci
from paper_repro.study.verdicts import transfers

NAME = "beyond_classic_control"
CLAIMS: list[str] = []  # not a claim of the paper: a verdict table of its own
ARMS = ("zoo", "lazy", "fixed")
COLORS = {"zoo": "#4c72b0", "lazy": "#dd8452", "fixed": "#55a868"}


def add_arguments(parser: Any) -> None:
    parser.add_argument(
        "--envs", default=None, help=f"comma-separated Gymnasium ids (default: {','.join(ENVS)})"
    )
    add_expect_argument(parser, "committed expectations (e.g. expectations/beyond_quick.json)")
    parser.add_argument(
        "--write-expect", type=Path, default=None, metavar="JSON", help="write this run's expectations"
    )
    parser.add_argument(
        "--sanity",
        action="store_true",
        help=f"only the sanity bar: the zoo arm on {SANITY_ENV} at the scale's seeds (the same runs the "
        f"whole experiment stores and reuses); exit 1 if it reaches the threshold in < {SANITY_MIN_SHARE:.0%}".replace("%", "%%"),
    )


def scale_of(ctx: Context) -> ClassicScale:
    """This study's scale (``transfer.scale_of`` of ``--scale``, ``--envs`` and the seeds); the
    rate control's too."""
    return transfer.scale_of(ctx, CLASSIC_SCALES, "classic-control study")


# ------------------------------------------------------------------------------------ runs

#: each arm's calibrated values (``transfer.calibrate``) as config overrides
ARM_VALUES = {
    "zoo": lambda c: {},
    "lazy": lambda c: {"lazy.threshold": c["T"]},
    "fixed": lambda c: {"env.train_freq": c["N"], "env.gradient_steps": 1},
    "rate": lambda c: {"env.train_rate": c["rate"]},
}


def arm_spec(env: str, arm: str, seed: int, scale: ClassicScale, calibrated: dict[str, Any]) -> RunSpec:
    """One run of ``arm`` (its calibrated values from ``calibrated``) on ``env``."""
    method = "lazy" if arm == "lazy" else "traditional"
    extra = ARM_VALUES[arm](calibrated)
    label = f"{env} {arm} seed={seed}" + "".join(f" {k}={v}" for k, v in sorted(extra.items()))
    return RunSpec(make_env_config(env, method, **{**scale.overrides, **extra}), seed, label)


def calibration(ctx: Context, scale: ClassicScale) -> dict[str, dict[str, Any]]:
    """Per env, from the calibration seeds (``transfer.calibrate``): T from the zoo arm's runs
    (A21/A30); N (A40) and r (A51) from the lazy arm's runs with that T. The rate control reads
    the same (a shared results directory reuses the runs)."""
    return transfer.calibrate(
        scale.envs, scale.calibration_seeds, lambda e, a, s, c: arm_spec(e, a, s, scale, c), ctx.run,
        lambda e, r: r, lambda r: r.counters["env_steps"] - r.config.learning_starts,
    )  # fmt: skip


def study_runs(ctx: Context, scale: ClassicScale, arms: Sequence[str], order_seed: int) -> dict[str, Any]:
    """Calibrate, then every evaluation run of ``arms`` in one randomised sweep (``order_seed``,
    A31): ``{env: {"T", "N", "rate", "runs": {arm: [RunResult | None, ...]}}}``."""
    cal = calibration(ctx, scale)
    runs = transfer.run_arms(cal, scale.seeds, arms, lambda e, a, s, c: arm_spec(e, a, s, scale, c), ctx.run,
                             transfer.permuted(order_seed), f"{'/'.join(arms)} runs")  # fmt: skip
    return {e: {"T": c["T"], "N": c["N"], "rate": c["rate"], "runs": runs[e]} for e, c in cal.items()}


def unit_costs(block: dict[str, Any], arm: str) -> dict[str, float]:
    """The unit costs of an env (``cost_calibration.gym_unit_costs``), timed in this invocation on the
    config of its first stored run of ``arm`` (empty if it has none)."""
    first = next((r for r in block["runs"][arm] if r is not None), None)
    return gym_unit_costs(first.config) if first is not None else {}


# ------------------------------------------------------------------------------- measures


def measure_env(
    env: str,
    block: dict[str, Any],
    reps: int,
    costs: dict[str, float],
    arms: tuple[str, ...] = ARMS,
    bases: tuple[str, ...] = ("zoo", "fixed"),
) -> dict[str, Any]:
    """The numbers of one env: per arm counts, final IQM, times; lazy vs each of ``bases`` (the
    zoo and the fixed arm; the rate control's script asks for its own arms)."""
    from paper_repro.stats.aggregate import iqm, probability_of_improvement
    from paper_repro.stats.paired import compare_paired

    runs = block["runs"]
    complete = [i for i in range(len(runs[arms[0]])) if all(runs[a][i] is not None for a in arms)]
    arm_runs = {a: [runs[a][i] for i in complete] for a in arms}
    final = {a: np.array([r.counters["final_eval_return"] for r in v]) for a, v in arm_runs.items()}
    wall = {a: np.array([r.counters["wall_time_s"] for r in v]) for a, v in arm_runs.items()}
    updates = {a: np.array([r.counters["updates"] for r in v], dtype=float) for a, v in arm_runs.items()}
    modelled = {a: np.array([gym_modelled_seconds(r, costs) for r in v]) for a, v in arm_runs.items()}
    out: dict[str, Any] = {"env": env, "T": block["T"], "N": block["N"], "seeds": len(complete),
                           "unit_costs_s": costs, "arms": {}}  # fmt: skip
    final_iqm = iqm(final, reps=reps)
    for a, v in arm_runs.items():
        out["arms"][a] = {
            "updates_mean": float(np.mean([r.counters["updates"] for r in v])),
            "train_s_mean": float(np.mean(wall[a])),
            "modelled_s_mean": float(np.mean(modelled[a])),
            "solved": int(sum(bool(r.counters.get("solved")) for r in v)),
            "final_return": final[a].tolist(),
            "final_iqm": final_iqm[a].to_dict(),
            "reward_threshold": v[0].counters["reward_threshold"] if v else None,
        }
    for base in bases:
        if len(complete) < 2:
            continue
        t = compare_paired(modelled[base], modelled["lazy"], n_resamples=9999, seed=0)
        w = compare_paired(wall[base], wall["lazy"], n_resamples=9999, seed=0)
        u = compare_paired(updates[base], updates["lazy"], n_resamples=9999, seed=0)
        poi = probability_of_improvement(final["lazy"], final[base], reps=reps)
        out[f"lazy_vs_{base}"] = {
            "time_saved": -t.mean_rel_change,
            "time_saved_ci": [-t.ci_high, -t.ci_low],
            "time_p_value": t.p_value,
            "wall_time_saved": -w.mean_rel_change,
            "wall_time_saved_ci": [-w.ci_high, -w.ci_low],
            "updates_saved": -u.mean_rel_change,
            "updates_saved_ci": [-u.ci_high, -u.ci_low],
            "p_improvement": poi.point,
            "p_improvement_ci": [poi.ci_low, poi.ci_high],
        }
    vz = out.get("lazy_vs_zoo")
    if vz:
        out["verdict"] = transfers(vz["time_saved_ci"], vz["p_improvement_ci"])
    return out


def sanity(measured: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The sanity bar: the zoo arm reaches CartPole-v1's threshold in >= 70 % of its seeds."""
    m = measured.get(SANITY_ENV)
    if not m or not m["seeds"]:
        return None
    share = m["arms"]["zoo"]["solved"] / m["seeds"]
    return {"env": SANITY_ENV, "solved": m["arms"]["zoo"]["solved"], "seeds": m["seeds"], "passed": share >= SANITY_MIN_SHARE}


def sanity_line(check: dict[str, Any]) -> str:
    """The sanity bar's line: how many seeds of the zoo arm reached the threshold, and the verdict."""
    return (f"sanity: the zoo arm reached {check['env']}'s threshold in {check['solved']}/{check['seeds']} seeds "
            f"({'passed' if check['passed'] else 'FAILED'}: needs >= {SANITY_MIN_SHARE:.0%})")  # fmt: skip


def arm_cells(m: dict[str, Any], arms: Sequence[str]) -> tuple[str, str, str]:
    """The per-arm cells of a table row: mean updates, final IQM return with CI, seeds solved."""
    a = m["arms"]
    q = {k: a[k]["final_iqm"] for k in arms}
    return (
        " / ".join(f"{a[k]['updates_mean']:.0f}" for k in arms),
        " | ".join(ci_text(q[k]["point"], q[k]["ci_low"], q[k]["ci_high"], "{:.1f}") for k in arms),
        " / ".join(f"{a[k]['solved']}/{m['seeds']}" for k in arms),
    )


def verdict_table(measured: dict[str, dict[str, Any]]) -> str:
    """The markdown table "does the paper's claim transfer?"."""
    lines = [
        "| env | T | N | updates zoo / lazy / fixed | updates saved vs zoo | modelled time saved vs zoo | "
        "wall time saved vs zoo | "
        "final IQM return zoo | lazy | fixed | P(lazy > zoo) | solved zoo / lazy / fixed | transfers? |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, m in measured.items():
        vz = m.get("lazy_vs_zoo")
        saved, wall, fewer = (pct_ci(vz, k) for k in ("time_saved", "wall_time_saved", "updates_saved"))
        updates, returns, solved = arm_cells(m, ARMS)
        poi = ci_text(vz["p_improvement"], *vz["p_improvement_ci"]) if vz else "n/a"
        v = m.get("verdict")
        verdict = "n/a" if not v else ("yes" if v["transfers"] else "no" + ("" if v["time_saved"] else ": no time saved")
                                        + ("" if v["performance_kept"] else ": performance lost"))  # fmt: skip
        lines.append(
            f"| {env} | {m['T']:.4g} | {m['N']} | {updates} | {fewer} | {saved} | {wall} | {returns} | {poi} | "
            f"{solved} | {verdict} |"
        )
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------------- measure and draw


def sanity_runs(ctx: Context, scale: ClassicScale) -> dict[str, Any]:
    """``--sanity``: the zoo arm on CartPole-v1 alone, before anything is compared (the sanity bar)."""
    specs = [arm_spec(SANITY_ENV, "zoo", s, scale, {}) for s in scale.seeds]
    runs = [r for r in ctx.run(specs, desc="sanity (zoo, CartPole-v1)").values() if r is not None]
    for r in runs:
        c = r.counters
        reached = f"reached {c['reward_threshold']:g} at env step {c['solved_step']}" if c.get("solved") else "never reached it"
        print(f"seed {r.seed}: {reached}; best eval {max(r.final_state['eval_return']):.1f}, "
              f"final {c['final_eval_return']:.1f}")  # fmt: skip
    solved = sum(bool(r.counters.get("solved")) for r in runs)
    check = {"env": SANITY_ENV, "solved": solved, "seeds": len(runs),
             "passed": bool(runs) and solved / len(runs) >= SANITY_MIN_SHARE}  # fmt: skip
    print(sanity_line(check))
    return {"sanity": check, "failed": [] if check["passed"] else [sanity_line(check)]}


def classic_study(ctx: Context) -> dict[str, Any]:
    """The study, once per invocation: its scale, runs and measured numbers (or ``--sanity``'s)."""

    def compute() -> dict[str, Any]:
        scale = scale_of(ctx)
        if ctx.options.get("sanity"):
            return {"scale": scale, "blocks": {}, "measured": {}, "sanity_only": sanity_runs(ctx, scale)}
        blocks = study_runs(ctx, scale, ("zoo", "lazy", "fixed"), 20_261_215)
        measured = {e: measure_env(e, b, scale.reps, unit_costs(b, "zoo")) for e, b in blocks.items()}
        return {"scale": scale, "blocks": blocks, "measured": measured}

    return ctx.memo(NAME, compute)


def measure(ctx: Context) -> list[Measurement]:
    """No claim of the paper: the verdicts are this study's own (:func:`report`)."""
    classic_study(ctx)
    return []


def report(ctx: Context) -> dict[str, Any]:
    """The record: per env the calibration, counts, times, final IQMs and verdict; the sanity bar
    (full scale); ``--expect``'s mismatches under ``failed``; ``--write-expect`` writes the numbers."""
    s = classic_study(ctx)
    if "sanity_only" in s:
        return s["sanity_only"]
    scale, measured = s["scale"], s["measured"]
    check = sanity(measured) if ctx.protocol.name == "full" else None  # the bar is at the zoo budget
    if check is not None:
        print(sanity_line(check))
    got = transfer.expectations(measured, CLASSIC_TOLERANCE, lambda m: {
        "T": m["T"], "N": m["N"], "threshold": m["arms"]["zoo"]["reward_threshold"]})  # fmt: skip
    if ctx.options.get("write_expect") is not None:
        write_atomic(ctx.options["write_expect"], json.dumps(json_safe(got), indent=1, allow_nan=False))
        print(f"wrote {ctx.options['write_expect']}")
    failed = transfer.expect_failures(ctx, got)
    return transfer.record(ctx.protocol.name, scale, sanity=check, envs=measured, failed=failed)


# ---------------------------------------------------------------------------------- figures


def draw(ctx: Context) -> list[Path]:
    """The verdict table (``<results>/beyond_classic_control.md``) and the figures: IQM curves,
    Kaplan–Meier time to threshold, final IQM and probability of improvement."""
    s = classic_study(ctx)
    if "sanity_only" in s:
        return []
    scale, blocks, measured = s["scale"], s["blocks"], s["measured"]
    table = verdict_table(measured)
    if ctx.protocol.name != "full":
        table = (f"> {ctx.protocol.name} scale ({len(scale.seeds)} seeds, {scale.overrides}): the plumbing, "
                 "not an answer; the answer is the full scale's table.\n\n" + table)  # fmt: skip
    transfer.write_table(ctx, NAME, table)
    envs = [e for e in blocks if measured[e]["seeds"]]
    paths: list[Path] = []
    if not envs:
        return paths
    fig, axes = figure(3, len(envs), width=3.3, height=2.4)
    for row, env in enumerate(envs):
        runs = {a: [r for r in blocks[env]["runs"][a] if r is not None] for a in ARMS}
        for col, (x, label) in enumerate(
            (("eval_step", "env steps"), ("eval_updates", "gradient updates"), ("modelled", "modelled training s"))
        ):
            curves = {arm: on_grid(rs, x, scale.grid, measured[env]["unit_costs_s"]) for arm, rs in runs.items()}
            iqm_panel(axes[row, col], curves, scale.reps, COLORS, measured[env]["arms"]["zoo"]["reward_threshold"],
                      label, f"{env}\nIQM eval return" if col == 0 else "")  # fmt: skip
    axes[0, 1].set_title("IQM greedy return, 95 % stratified-bootstrap band (rliable)")
    axes[0, -1].legend(*axes[0, 0].get_legend_handles_labels(), fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    paths += ctx.savefig(fig, "beyond_curves")

    fig, axes = figure(2, len(envs), width=3.3, height=2.4)
    for row, env in enumerate(envs):
        threshold = measured[env]["arms"]["zoo"]["reward_threshold"]
        for col, (clock, label) in enumerate((("eval_step", "env steps"), ("modelled", "modelled training s"))):
            times = {
                arm: transfer.time_to_threshold([r for r in blocks[env]["runs"][arm] if r is not None], clock,
                                                threshold, measured[env]["unit_costs_s"])
                for arm in ARMS
            }  # fmt: skip
            km_panel(axes[row, col], times, COLORS, label, f"{env}\nP(reached)" if col == 0 else "")
    axes[0, 0].set_title("Kaplan–Meier time to threshold")
    axes[0, -1].legend(*axes[0, 0].get_legend_handles_labels(), fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    paths += ctx.savefig(fig, "beyond_survival")

    fig, axes = figure(2, 1, width=4.8, height=2.8)
    final_iqm_bars(axes[0, 0], measured, envs, ARMS, COLORS, "final IQM eval return")
    points = {}
    for base in ("zoo", "fixed"):
        vs = [measured[e].get(f"lazy_vs_{base}") for e in envs]
        points[base] = [(v["p_improvement"], *v["p_improvement_ci"]) if v else None for v in vs]
    improvement_points(axes[0, 1], envs, points, COLORS, "probability of improvement")
    paths += ctx.savefig(fig, "beyond_final")
    return paths


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
