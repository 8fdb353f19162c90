"""Acrobot-v1's rate-matched control: lazy learning against a fixed fractional replay ratio (not in the paper)

On Acrobot-v1 the lazy arm of ``beyond_classic_control`` makes 0.78 updates per env step, and the
integer N of its matched arm rounds 1.28 to 1, the zoo's own rate (register A40's note): that run
cannot tell "adaptive" from "fewer updates" there. This control trains at the lazy arm's realised
rate r exactly, one gradient step whenever floor(r × learning-phase steps) grows
(``schedules.Rate``), r measured on the calibration seeds' lazy runs as N is (register A51).

Runs: T and r calibrated as ``beyond_classic_control`` calibrates them (the same runs: a shared
results directory reuses them), then the lazy arm (the same runs again) and the rate arm on the
evaluation seeds, in one randomised order. Reported per env: updates, modelled and wall training
seconds, the final IQM return of each arm and P(lazy > rate) (rliable) with 95 % CIs. Reading
(A51, declared before the full run): the adaptive schedule *keeps more* than the fixed rate if the
CI of P(lazy > rate) lies above 0.5, *keeps less* if it lies below, and otherwise no difference is
detected at these seeds, i.e. the updates, not their timing, carry what lazy keeps or loses.

``python experiments/beyond_rate_control.py --scale full`` (Acrobot-v1, 10 seeds); ``--envs``
chooses others.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from paper_repro.experiments import beyond_classic_control as beyond
from paper_repro.scripts import cli_main
from paper_repro.stats.cost_model import gym_unit_costs
from paper_repro.study import transfer
from paper_repro.study.context import Context

NAME = "beyond_rate_control"
CLAIMS: list[str] = []  # not a claim of the paper
ARMS = ("lazy", "rate")
DEFAULT_ENVS = ("Acrobot-v1",)


def add_arguments(parser: Any) -> None:
    parser.add_argument(
        "--envs", default=",".join(DEFAULT_ENVS), help="comma-separated Gymnasium ids (default: %(default)s)"
    )


def run_arms(ctx: Context, scale: Any) -> dict[str, Any]:
    """T, N and r per env from the calibration seeds, then the lazy and rate arms in one sweep."""
    cal = beyond.calibrate(ctx, scale)
    extra = {
        "lazy": lambda e: {"lazy.threshold": cal[e]["T"]},
        "rate": lambda e: {"env.train_rate": cal[e]["rate"]},
    }
    specs = {
        (e, a): [beyond.arm_spec(e, a, s, scale, **extra[a](e)) for s in scale.seeds]
        for e in scale.envs
        for a in ARMS
    }
    rng = np.random.default_rng(20_261_216)  # one randomised order over both arms (A31)
    flat = [s for v in specs.values() for s in v]
    got = ctx.run([flat[i] for i in rng.permutation(len(flat))], desc="rate-control runs")
    return {e: {**cal[e], "runs": {a: [got.get(s) for s in specs[e, a]] for a in ARMS}} for e in scale.envs}


def reading(m: dict[str, Any]) -> str:
    """A51's reading of P(lazy > rate)'s CI."""
    v = m.get("lazy_vs_rate")
    if not v:
        return "n/a"
    lo, hi = v["p_improvement_ci"]
    return "lazy keeps more" if lo > 0.5 else "lazy keeps less" if hi < 0.5 else "no difference detected"


def table(measured: dict[str, dict[str, Any]]) -> str:
    lines = [
        "| env | T | rate r | updates lazy / rate | modelled time saved vs rate | wall time saved vs rate | "
        "final IQM return lazy | rate | P(lazy > rate) | solved lazy / rate | reading (A51) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, m in measured.items():
        v = m.get("lazy_vs_rate")
        updates, returns, solved = beyond.arm_cells(m, ARMS)
        poi = transfer.ci_text(v["p_improvement"], *v["p_improvement_ci"]) if v else "n/a"
        lines.append(
            f"| {env} | {m['T']:.4g} | {m['rate']:.4g} | {updates} | {transfer.pct_ci(v, 'time_saved')} | "
            f"{transfer.pct_ci(v, 'wall_time_saved')} | {returns} | {poi} | {solved} | {reading(m)} |"
        )
    return "\n".join(lines) + "\n"


def run(ctx: Context, args: Any) -> int:
    scale = beyond.scale_of(ctx, args)
    blocks = run_arms(ctx, scale)
    measured = {}
    for e, b in blocks.items():
        first = next((r for r in b["runs"]["lazy"] if r is not None), None)
        costs = gym_unit_costs(first.config) if first is not None else {}
        m = beyond.measure_env(e, b, scale.reps, costs, arms=ARMS, bases=("rate",))
        measured[e] = {**m, "rate": b["rate"], "reading": reading(m)}
    out = transfer.write_record(ctx, NAME, scale, table(measured), envs=measured)
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
