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
from pathlib import Path
from typing import Any

from paper_repro.experiments import beyond_classic_control as beyond
from paper_repro.scripts import cli_main
from paper_repro.study import transfer
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "beyond_rate_control"
CLAIMS: list[str] = []  # not a claim of the paper
ARMS = ("lazy", "rate")
DEFAULT_ENVS = ("Acrobot-v1",)


def add_arguments(parser: Any) -> None:
    parser.add_argument(
        "--envs", default=",".join(DEFAULT_ENVS), help="comma-separated Gymnasium ids (default: %(default)s)"
    )


def reading(m: dict[str, Any]) -> str:
    """A51's reading of P(lazy > rate)'s CI."""
    v = m.get("lazy_vs_rate")
    if not v:
        return "n/a"
    lo, hi = v["p_improvement_ci"]
    return "lazy keeps more" if lo > 0.5 else "lazy keeps less" if hi < 0.5 else "no difference detected"


def rate_table(measured: dict[str, dict[str, Any]]) -> str:
    """The markdown table: per env T, r, counts, times saved against the rate arm and A51's reading."""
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


def rate_study(ctx: Context) -> dict[str, Any]:
    """T and r per env from the classic study's calibration, then the lazy and rate arms in one
    randomised sweep (A31), measured against each other; once per invocation."""

    def compute() -> dict[str, Any]:
        scale = beyond.scale_of(ctx)
        blocks = beyond.study_runs(ctx, scale, ARMS, 20_261_216)
        measured = {}
        for e, b in blocks.items():
            m = beyond.measure_env(e, b, scale.reps, beyond.unit_costs(b, "lazy"), arms=ARMS, bases=("rate",))
            measured[e] = {**m, "rate": b["rate"], "reading": reading(m)}
        return {"scale": scale, "measured": measured}

    return ctx.memo(NAME, compute)


def measure(ctx: Context) -> list[Measurement]:
    """No claim of the paper: A51's readings are in :func:`report`."""
    rate_study(ctx)
    return []


def report(ctx: Context) -> dict[str, Any]:
    s = rate_study(ctx)
    return transfer.record(ctx.protocol.name, s["scale"], envs=s["measured"])


def draw(ctx: Context) -> list[Path]:
    """The table, ``<results>/beyond_rate_control.md`` (no figure: ``beyond_classic_control`` draws)."""
    transfer.write_table(ctx, NAME, rate_table(rate_study(ctx)["measured"]))
    return []


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
