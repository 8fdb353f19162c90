"""What the studies beyond the maze share (``experiments/beyond_classic_control.py``,
``beyond_rate_control.py``, ``beyond_sb3.py``: does the paper's claim transfer?): their scale
options; their calibration (T, then the lazy arm's realised rate) and their arms' one sweep; the
time to the reward threshold; their ``--expect`` numbers and check; their records; and their
evaluation curves on a common grid. Their figure panels are in :mod:`paper_repro.plotting`.

A study is a run function ``sweep(specs, desc) -> {spec: result}`` (the maze's ``Context.run``,
or the SB3 study's store) and a spec function ``spec(env, arm, seed, calibrated)``, where
``calibrated`` is the env's entry of :func:`calibrate` (empty for the calibration's zoo runs): the
arm's values (T, N, r) go into its config there, under the study's own option names.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.store.cache import write_atomic
from paper_repro.store.provenance import provenance, registry_hash
from paper_repro.store.result import RunResult
from paper_repro.study.context import Context
from paper_repro.study.measures import calibrate_threshold

#: A study's run function: the results of the specs it is given (``desc`` names the progress bar).
Sweep = Callable[[Sequence[Any], str], dict[Any, RunResult]]
#: A study's spec function: (env, arm, seed, the env's calibrated values) -> a ``RunSpec``.
Spec = Callable[[str, str, int, dict[str, Any]], Any]

__all__ = [
    "add_expect_argument",
    "calibrate",
    "check_expectations",
    "chosen",
    "ci_text",
    "compare_expectations",
    "eval_curve",
    "expect_failures",
    "expectations",
    "on_grid",
    "pct_ci",
    "permuted",
    "record",
    "run_arms",
    "scale_of",
    "solved_index",
    "step_grid",
    "time_to_threshold",
    "write_table",
]


# -- options --------------------------------------------------------------------------------
def add_expect_argument(parser: Any, what: str) -> None:
    """``--expect JSON``: compare with ``what`` within its tolerances."""
    parser.add_argument(
        "--expect", type=Path, default=None, metavar="JSON",
        help=f"compare with {what} within its tolerances; exit 1 on a mismatch",
    )  # fmt: skip


def scale_of(ctx: Context, scales: dict[str, Any], study: str) -> Any:
    """The study's scale (``--scale``, one of ``scales``; else a one-line ``ValueError`` naming the
    ``study``), with ``--envs``, ``--seeds``, ``--calibration-seeds`` applied (:func:`chosen`)."""
    name = ctx.protocol.name
    if name not in scales:
        raise ValueError(f"the {study} has the scales {', '.join(scales)}, not {name!r}")
    s = scales[name]
    envs, seeds, calib = chosen(s, ctx.options)
    return replace(s, envs=envs, seeds=seeds, calibration_seeds=calib)


def chosen(s: Any, options: Mapping[str, Any]) -> tuple[tuple[str, ...], tuple[int, ...], tuple[int, ...]]:
    """The envs, seeds and calibration seeds of scale ``s`` with the ``options`` ``--envs`` /
    ``--seeds`` / ``--calibration-seeds`` applied (``ValueError`` if the seeds overlap)."""
    envs = tuple(options["envs"].split(",")) if options.get("envs") else s.envs
    seeds = tuple(options["seeds"]) if options.get("seeds") is not None else s.seeds
    calib = options.get("calibration_seeds")
    calib = tuple(calib) if calib is not None else s.calibration_seeds
    if set(seeds) & set(calib):
        raise ValueError("calibration seeds overlap the evaluation seeds; choose disjoint ones")
    return envs, seeds, calib


# -- calibration and arms --------------------------------------------------------------------
def calibrate(
    envs: Sequence[str],
    seeds: Sequence[int],
    spec: Spec,
    sweep: Sweep,
    signal_run: Callable[[str, Any], Any],
    learning_steps: Callable[[Any], int],
) -> dict[str, dict[str, Any]]:
    """Per env, from the calibration ``seeds``: T by the maze's rule (``measures.calibrate_threshold``,
    A30) on the zoo arm's runs, each read by ``signal_run(env, run)``; then, from the lazy arm's runs
    with that T, its realised replay ratio over the learning phase (Σ ``learning_steps`` / Σ updates)
    as the matched integer interval N (A40) and as a rate r (A51, A60): ``{env: {"T", "T_levels",
    "N", "rate"}}``. An env whose calibration runs are not all there is left out."""
    zoo = {e: [spec(e, "zoo", s, {}) for s in seeds] for e in envs}
    got = sweep([s for v in zoo.values() for s in v], "calibration (zoo)")
    out: dict[str, dict[str, Any]] = {}
    for e, v in zoo.items():
        if all(s in got for s in v):
            t = calibrate_threshold([signal_run(e, got[s]) for s in v])
            out[e] = {"T": round(t["T"], 6), "T_levels": t["levels"]}
    lazy = {e: [spec(e, "lazy", s, out[e]) for s in seeds] for e in out}
    got = sweep([s for v in lazy.values() for s in v], "calibration (lazy)")
    for e, v in lazy.items():
        runs = [got[s] for s in v if s in got]
        if len(runs) < len(v):
            del out[e]
            continue
        steps, updates = sum(learning_steps(r) for r in runs), sum(r.counters["updates"] for r in runs)
        out[e]["N"] = max(1, round(steps / updates)) if updates else 1
        out[e]["rate"] = round(min(1.0, updates / steps), 6) if updates and steps > 0 else 1.0
    return out


def permuted(seed: int) -> Callable[[dict[tuple[str, str], list[Any]]], list[Any]]:
    """A sweep order: every run of every (env, arm) in one order randomised by ``seed`` (A31)."""

    def order(specs: dict[tuple[str, str], list[Any]]) -> list[Any]:
        flat = [s for v in specs.values() for s in v]
        return [flat[i] for i in np.random.default_rng(seed).permutation(len(flat))]

    return order


def run_arms(
    calibrated: dict[str, dict[str, Any]],
    seeds: Sequence[int],
    arms: Sequence[str],
    spec: Spec,
    sweep: Sweep,
    order: Callable[[dict[tuple[str, str], list[Any]]], list[Any]],
    desc: str,
) -> dict[str, dict[str, list[Any]]]:
    """Every evaluation run of every calibrated env, arm and seed in one sweep, in ``order``:
    ``{env: {arm: [result or None, ...]}}`` (None: a run that is not there), in seed order."""
    specs = {(e, a): [spec(e, a, s, c) for s in seeds] for e, c in calibrated.items() for a in arms}
    got = sweep(order(specs), desc)
    return {e: {a: [got.get(s) for s in specs[e, a]] for a in arms} for e in calibrated}


def solved_index(r: RunResult, threshold: float) -> int | None:
    """The first evaluation whose mean return reaches ``threshold``, or None."""
    hits = np.flatnonzero(np.asarray(r.final_state["eval_return"], dtype=float) >= threshold)
    return int(hits[0]) if hits.size else None


def time_to_threshold(
    runs: Sequence[RunResult], x: str, threshold: float, costs: dict[str, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(the clock ``x`` at the first evaluation at ``threshold``, else at the last; censored) per
    run: ``x`` is one of :func:`eval_curve`'s clocks."""
    values, censored = [], []
    for r in runs:
        xs, _ = eval_curve(r, x, costs)
        i = solved_index(r, threshold)
        values.append(xs[-1 if i is None else i])
        censored.append(i is None)
    return np.asarray(values, dtype=float), np.asarray(censored, dtype=bool)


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


def compare_expectations(got: dict[str, Any], path: Path, key: str | None = None) -> list[str]:
    """:func:`check_expectations` of ``got`` against the JSON at ``path`` (its ``key`` entry if
    given), with a summary printed: one line per mismatch."""
    expected = json.loads(path.read_text())
    bad = check_expectations(got, expected if key is None else expected[key])
    print(f"expectations {path}: {'within tolerance' if not bad else f'{len(bad)} mismatches'}")
    return bad


def expect_failures(ctx: Context, got: dict[str, Any], key: str | None = None) -> list[str]:
    """The mismatches of ``got`` with ``--expect``'s file (none without ``--expect``): a study's
    report lists them under ``failed``, which makes the command exit 1."""
    path = ctx.options.get("expect")
    return [] if path is None else compare_expectations(got, Path(path), key)


# -- records ----------------------------------------------------------------------------------
def record(name: str, scale: Any, **fields: Any) -> dict[str, Any]:
    """A study's report: the scale's ``name``, its seeds, calibration seeds and overrides,
    ``fields``, the claims registry's hash and the provenance (the command adds the experiment's
    name and time)."""
    return {
        "scale": name,
        "seeds": list(scale.seeds),
        "calibration_seeds": list(scale.calibration_seeds),
        "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in scale.overrides.items()},
        **fields,
        "claims_registry": registry_hash(),
        "provenance": provenance(),
    }


def write_table(ctx: Context, name: str, table: str) -> Path:
    """A study's markdown ``table`` as ``<results>/<name>.md`` (atomically), printed."""
    out = ctx.results_dir / f"{name}.md"
    write_atomic(out, table)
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
