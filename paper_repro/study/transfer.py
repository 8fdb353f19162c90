"""What the studies beyond the maze share (``experiments/beyond_classic_control.py``,
``beyond_rate_control.py``, ``beyond_sb3.py``: does the paper's claim transfer?): their scale
options, their ``--expect`` numbers and check, their records, and their evaluation curves on a
common grid. Their figure panels are in :mod:`paper_repro.plotting`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.jsonsafe import json_safe
from paper_repro.core.paths import repo_relative
from paper_repro.store.cache import write_atomic
from paper_repro.store.provenance import provenance, registry_hash
from paper_repro.store.result import RunResult
from paper_repro.study.context import Context

__all__ = [
    "add_expect_argument",
    "check_expectations",
    "chosen",
    "ci_text",
    "compare_expectations",
    "eval_curve",
    "expectations",
    "on_grid",
    "pct_ci",
    "save_record",
    "scale_of",
    "step_grid",
    "write_record",
]


# -- options --------------------------------------------------------------------------------
def add_expect_argument(parser: Any, what: str) -> None:
    """``--expect JSON``: compare with ``what`` within its tolerances."""
    parser.add_argument(
        "--expect", type=Path, default=None, metavar="JSON",
        help=f"compare with {what} within its tolerances; exit 1 on a mismatch",
    )  # fmt: skip


def scale_of(ctx: Context, args: Any, scales: dict[str, Any], study: str) -> Any:
    """The study's scale (``--scale``, one of ``scales``; else a one-line ``ValueError`` naming the
    ``study``), with ``--envs``, ``--seeds``, ``--calibration-seeds`` applied (:func:`chosen`)."""
    name = ctx.protocol.name
    if name not in scales:
        raise ValueError(f"the {study} has the scales {', '.join(scales)}, not {name!r}")
    s = scales[name]
    envs, seeds, calib = chosen(s, args)
    return replace(s, envs=envs, seeds=seeds, calibration_seeds=calib)


def chosen(s: Any, args: Any) -> tuple[tuple[str, ...], tuple[int, ...], tuple[int, ...]]:
    """The envs, seeds and calibration seeds of scale ``s`` with ``--envs`` / ``--seeds`` /
    ``--calibration-seeds`` applied (``ValueError`` if the seeds overlap)."""
    envs = tuple(args.envs.split(",")) if getattr(args, "envs", None) else s.envs
    seeds = tuple(args.seeds) if args.seeds is not None else s.seeds
    calib = tuple(args.calibration_seeds) if args.calibration_seeds is not None else s.calibration_seeds
    if set(seeds) & set(calib):
        raise ValueError("calibration seeds overlap the evaluation seeds; choose disjoint ones")
    return envs, seeds, calib


# -- the --expect numbers ---------------------------------------------------------------------
def expectations(
    measured: dict[str, dict[str, Any]], tolerance: dict[str, float], per_env: Callable[[dict[str, Any]], dict[str, Any]]
) -> dict[str, Any]:
    """The numbers ``--expect`` compares: per env ``per_env(m)`` (its T, the arm's other calibrated
    value, the reward ``threshold``) and per arm the mean updates and the final IQM return, with
    the study's ``tolerance`` (``T_rel``, ``updates_rel``, ``return_abs``)."""
    return {
        "tolerance": tolerance,
        "envs": {
            e: {**per_env(m), "arms": {a: {"updates_mean": v["updates_mean"], "final_iqm": v["final_iqm"]["point"]}
                                       for a, v in m["arms"].items()}}
            for e, m in measured.items()
        },
    }  # fmt: skip


def check_expectations(got: dict[str, Any], expected: dict[str, Any]) -> list[str]:
    """One line per mismatch between two :func:`expectations` (empty: within tolerance)."""
    tol, bad = expected["tolerance"], []
    for env, x in expected["envs"].items():
        g = got["envs"].get(env)
        if g is None:
            bad.append(f"{env}: not run")
            continue
        if abs(g["T"] - x["T"]) > tol["T_rel"] * abs(x["T"]):
            bad.append(f"{env}: T {g['T']:.4g}, expected {x['T']:.4g} ± {tol['T_rel']:.0%}")
        for arm, xa in x["arms"].items():
            ga = g["arms"][arm]
            if abs(ga["updates_mean"] - xa["updates_mean"]) > tol["updates_rel"] * xa["updates_mean"]:
                bad.append(f"{env} {arm}: {ga['updates_mean']:.0f} updates, expected {xa['updates_mean']:.0f}")
            if abs(ga["final_iqm"] - xa["final_iqm"]) > tol["return_abs"] * abs(x["threshold"]):
                bad.append(f"{env} {arm}: final IQM {ga['final_iqm']:.1f}, expected {xa['final_iqm']:.1f}")
    return bad


def compare_expectations(got: dict[str, Any], path: Path, key: str | None = None) -> int:
    """:func:`check_expectations` of ``got`` against the JSON at ``path`` (its ``key`` entry if given),
    one ``FAIL`` line per mismatch and a summary printed: the exit code (1 on a mismatch)."""
    expected = json.loads(path.read_text())
    bad = check_expectations(got, expected if key is None else expected[key])
    for line in bad:
        print(f"FAIL  {line}")
    print(f"expectations {path}: {'within tolerance' if not bad else f'{len(bad)} mismatches'}")
    return 1 if bad else 0


# -- records ----------------------------------------------------------------------------------
def write_record(ctx: Context, name: str, scale: Any, table: str, **fields: Any) -> Path:
    """:func:`save_record` of the scale (its seeds, calibration seeds and overrides), ``fields``, the
    claims registry's hash and the provenance."""
    record = {
        "experiment": name,
        "scale": ctx.protocol.name,
        "seeds": list(scale.seeds),
        "calibration_seeds": list(scale.calibration_seeds),
        "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in scale.overrides.items()},
        **fields,
        "claims_registry": registry_hash(),
        "provenance": provenance(),
    }
    return save_record(ctx, name, record, table)


def save_record(ctx: Context, name: str, record: dict[str, Any], table: str) -> Path:
    """``record`` as ``<results>/<name>.json`` and ``table`` as ``<name>.md``, both atomically; the
    table is printed."""
    out = ctx.results_dir / f"{name}.json"
    if "figures" in record:
        record = {**record, "figures": [repo_relative(f) for f in record["figures"]]}
    write_atomic(out, json.dumps(json_safe(record), indent=1, allow_nan=False))
    write_atomic(out.with_suffix(".md"), table)
    print(table, end="")
    return out


def ci_text(x: float, lo: float, hi: float, fmt: str = "{:.2f}") -> str:
    return f"{fmt.format(x)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def pct_ci(v: dict[str, Any] | None, key: str) -> str:
    """``v[key]`` and its CI ``v[key + "_ci"]`` in percent, or n/a."""
    return ci_text(v[key] * 100, *(x * 100 for x in v[f"{key}_ci"]), "{:.0f}") + " %" if v else "n/a"


# -- evaluation curves ------------------------------------------------------------------------
def eval_curve(r: RunResult, x: str, costs: dict[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(x, mean eval return) of a run's evaluations (``final_state``: a Gymnasium run's
    ``gym_trainer.EVAL_FIELDS``, an SB3 run's ``sb3_runs.EVAL_FIELDS``); ``x`` is one of those
    columns, or ``modelled`` (a Gymnasium run's modelled training seconds at each evaluation; the
    greedy forwards there are the run's share of greedy steps times the env steps, as they are not
    recorded per evaluation)."""
    y = np.asarray(r.final_state["eval_return"], dtype=float)
    if x != "modelled":
        return np.asarray(r.final_state[x], dtype=float), y
    assert costs is not None
    steps, upd = (np.asarray(r.final_state[k], dtype=float) for k in ("eval_step", "eval_updates"))
    share = r.counters["greedy_forwards"] / max(1, r.counters["env_steps"])
    return upd * costs["update"] + steps * (costs["env_step"] + share * costs["forward"]), y


def on_grid(
    runs: Sequence[RunResult], x: str, n: int, costs: dict[str, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Every run's eval return as a step function of ``x`` on a common grid up to the smallest
    final ``x`` of the runs (no extrapolation; the evaluation steps themselves for ``eval_step``):
    (grid, runs × grid)."""
    return step_grid([eval_curve(r, x, costs) for r in runs], n, own_x=x == "eval_step")


def step_grid(
    curves: Sequence[tuple[np.ndarray, np.ndarray]], n: int, own_x: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Curves ``(x, y)`` as step functions of x on a common grid up to the smallest final x (no
    extrapolation): ``n`` even points from 0, or with ``own_x`` the first curve's x up there; (grid,
    curves × grid)."""
    end = min(xv[-1] for xv, _ in curves)
    grid = curves[0][0][curves[0][0] <= end] if own_x else np.linspace(0.0, end, n)
    values = np.array([yv[np.maximum(np.searchsorted(xv, grid, side="right") - 1, 0)] for xv, yv in curves])
    return grid, values
