"""``python -m paper_repro.bench``: the compiled trainer, the numpy oracle and Stable-Baselines3 DQN.

All three train the traditional method (one gradient step per env step after 200 stored
transitions, batch 32, memory 5000, 2-10-10-4 ReLU net, RMSprop lr 0.01, gamma 0.9, ε = 0.1,
target copy every 200 updates) on the 10×10 maze with exploring starts, for the same number of
env steps, one thread each, interleaved (compiled, numpy, SB3, compiled, ...) so that a shared
machine's load falls on all alike. Rates are medians (and min–max) over the repetitions. An
untimed warm-up run of each comes first (for the compiled trainer that is also where numba
compiles or loads its cache).

* compiled: ``train()``'s ``wall_time_s``, the training clock (episode-end checks excluded) and,
  next to it, training + checks.
* numpy: the numpy trainer this package used before the compiled one (``paper_repro/agent/oracle.py``),
  its ``wall_time_s`` minus its ``eval_time_s`` (the same training clock) and, next to it, with
  the checks (its ``wall_time_s``, as it always measured).
* SB3: ``time.perf_counter`` around ``model.learn`` (construction excluded).

Unit costs (µs per update, greedy action, random action, env step, episode-end check) are each
measured in isolation, a compiled loop repeating only that piece
(:func:`paper_repro.cost_calibration.unit_costs`), and printed beside the rates; the committed
ones (``expectations/unit_costs.json``, the modelled time Σ count × unit cost) are measured by
``python -m paper_repro calibrate-costs``.
The first-call compile time is measured in fresh processes: with an empty numba cache (a new
machine) and with the cache filled (every later process).

The arithmetic floor of one update: its FLOP count (:func:`update_flops`, exact from the layer
sizes: about 43 kFLOP for 2-10-10-4 on 32 rows with RMSprop) over the core's throughput measured in
the same run by a small in-cache probe (:func:`probe_gflops`: independent unfused multiply-add
pairs, in L1, in the widest SIMD vectors the kernels use: ``numerics.ROW_LANES`` float64). The compiled trainer also runs at lazy's rate (``train_rate`` = 0.25: one
update every 4 env steps), interleaved with the others, and its updates/s and env-steps/s are
printed for both rates.

The last two lines printed are ``update_vs_floor: X`` (the update's unit cost over the floor) and
``speedup_vs_sb3: Y`` (median compiled env-steps/s over median SB3's).
Bad arguments get one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numba import njit

from paper_repro.agent import numerics, trainer
from paper_repro.argtypes import OneLineParser, nonneg_int, positive_int
from paper_repro.core.config import TrainConfig, make_config
from paper_repro.core.paths import REPO_ROOT
from paper_repro.cost_calibration import unit_costs
from paper_repro.stats import cost_model

__all__ = [
    "END_TO_END",
    "FULL_REPRO_ENV_STEPS",
    "compile_profile",
    "compile_seconds",
    "end_to_end",
    "estimate_full_repro_hours",
    "main",
    "profile",
    "quick_warm_up",
    "run_numpy",
    "run_ours",
    "run_sb3",
]

#: Rough env steps of a full reproduction (``reproduce`` at full scale), for planning only: 390
#: runs (10 seeds × 3 mazes × 13 configurations: traditional, no-repetition, the step sweep
#: N = 2..10, lazy, combined) at a guessed mean of 100,000 env steps each (the budget caps a run
#: at 300,000; solved runs stop earlier, after at least 300 episodes). Not a measurement.
FULL_REPRO_ENV_STEPS = 390 * 100_000

MAZE = "10x10"  # MazeEnv(size=10, n_obstacles=9)
RSS_STEPS_CAP = 5_000  # the peak-RSS runs: enough steps to fill the 5000-transition memory

SB3_REMAINING_DIFFERENCES = (
    "SB3 differs from ours in ways that hardly change the work per step: Huber (smooth L1) loss "
    "instead of squared error; float32 instead of float64 networks; its target copy counts env "
    "steps from step 0 (ours counts updates); it computes a gradient-norm clip (max_grad_norm=1e9, "
    "a no-op); its own random streams (same maze layout). RMSprop is torch's in both, with its "
    "defaults (alpha 0.99, eps 1e-8, no momentum)."
)


def estimate_full_repro_hours(env_steps_per_s: float, total_env_steps: float = FULL_REPRO_ENV_STEPS) -> float:
    """Planning estimate: hours for ``total_env_steps`` at a measured rate, one process, training
    every step (the lazy and N > 1 runs train less, so this errs long). Not a measurement."""
    if not env_steps_per_s > 0:
        raise ValueError(f"env_steps_per_s must be > 0, got {env_steps_per_s!r}")
    return total_env_steps / env_steps_per_s / 3600.0


# ---------------------------------------------------------------------------------- the two runs


def _our_config(steps: int) -> TrainConfig:
    return make_config(MAZE, "traditional", max_env_steps=steps, stop_when_solved=False, max_episodes=10**9)


def run_ours(steps: int, seed: int = 0, train_rate: float | None = None) -> dict[str, Any]:
    """One run of the compiled trainer: rates from its training clock, and with the checks;
    ``train_rate`` = 0.25 trains at about lazy's rate (one update every 4 env steps)."""
    r = trainer.train(_our_config(steps).replace(train_rate=train_rate), seed)
    c = r.counters
    return {
        "env_steps": c["env_steps"],
        "updates": c["updates"],
        "seconds": c["wall_time_s"],
        "steps_per_s": c["env_steps"] / c["wall_time_s"],
        "updates_per_s": c["updates"] / c["wall_time_s"],
        "steps_per_s_with_checks": c["env_steps"] / (c["wall_time_s"] + c["eval_time_s"]),
        "counters": c,
        "result": r,
    }


def _oracle():
    """``paper_repro.agent.oracle``: the numpy trainer, kept as the test oracle (imported when timed)."""
    from paper_repro.agent import oracle

    return oracle


def run_numpy(steps: int, seed: int = 0) -> dict[str, Any]:
    """One run of the numpy trainer (the oracle), same config and seed. Its ``wall_time_s``
    includes the episode-end checks (its ``eval_time_s``): the rate without them is the one
    comparable with the compiled trainer's training clock."""
    r = _oracle().train_oracle(_our_config(steps), seed)
    c = r.counters
    train_s = c["wall_time_s"] - c["eval_time_s"]
    return {
        "env_steps": c["env_steps"],
        "seconds": train_s,
        "steps_per_s": c["env_steps"] / train_s,
        "steps_per_s_with_checks": c["env_steps"] / c["wall_time_s"],
    }


def run_sb3(steps: int, seed: int = 0) -> dict[str, Any]:
    """One SB3 run (``integrations.sb3.maze_dqn``): ``learn`` timed with perf_counter, construction excluded."""
    from paper_repro.integrations.sb3 import maze_dqn

    model = maze_dqn(seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - t0
    return {"env_steps": steps, "seconds": seconds, "steps_per_s": steps / seconds}


# ------------------------------------------------------------------------- memory and flatness


_RSS_CHILD = """
import sys, torch
torch.set_num_threads(1)
from paper_repro import bench
from paper_repro.agent.trainer import warm_up
warm_up()
if sys.argv[1] != "imports_only":
    getattr(bench, sys.argv[1])(int(sys.argv[2]))
print(bench.own_peak_rss_kib())
"""


def own_peak_rss_kib() -> int:
    """This process's peak resident set size in KiB: ``VmHWM`` of ``/proc/self/status`` where it
    exists (Linux), else ``ru_maxrss``. Not ``ru_maxrss`` on Linux: it survives ``exec``, so a
    child started from a big parent would report the parent's peak."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak  # bytes on macOS, KiB elsewhere


def peak_rss_mib(jobs: Sequence[tuple[str, int]]) -> list[float]:
    """Peak RSS of fresh Python processes, one per ``(which, steps)``, each doing one
    ``run_ours``/``run_numpy``/``run_sb3`` of ``steps`` (interpreter, imports, torch, the compiled
    kernels loaded from numba's cache, and the run itself;
    ``imports_only`` runs nothing). The processes run side by side: memory does not mind."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _RSS_CHILD, which, str(steps)], stdout=subprocess.PIPE, text=True
        )
        for which, steps in jobs
    ]
    outs = [p.communicate()[0] for p in procs]
    for p, (which, _) in zip(procs, jobs, strict=True):
        if p.returncode != 0:
            raise RuntimeError(f"peak-RSS child {which!r} failed with exit code {p.returncode}")
    return [int(out.split()[-1]) / 1024.0 for out in outs]


def halves(short: dict[str, Any], long: dict[str, Any]) -> tuple[float, float]:
    """µs per env step of the first half and of the second half of a run: ``short`` and ``long`` are
    the counters of two runs with one seed and config but for the budget (``long`` twice
    ``short``'s), so that ``long`` repeats ``short``'s steps and then goes on; the second half is
    what ``long`` adds (training clocks, ``wall_time_s``)."""
    n1, n2 = short["env_steps"], long["env_steps"]
    if not 0 < n1 < n2:
        raise ValueError(f"the longer run ({n2} steps) must go past the shorter one ({n1})")
    t1, t2 = short["wall_time_s"], long["wall_time_s"]
    return 1e6 * t1 / n1, 1e6 * (t2 - t1) / (n2 - n1)


# ------------------------------------------------------------------------ a study's run, end to end

#: The end-to-end run: a followed 20x20 lazy run as the powered seed sets run it (the equal-compute
#: arm, 6 x the 300,000-step budget and 6 x the episode budget, at least 300 episodes), seed 1000 (set
#: A's first 20x20 seed) at set A's committed 20x20 threshold, 0.0941 (``expectations/powered.json``).
END_TO_END = {"maze": "20x20", "seed": 1000, "threshold": 0.0941, "max_env_steps": 1_800_000, "max_episodes": 600_000}


def end_to_end(record_signals: bool = False, seed: int | None = None) -> dict[str, Any]:
    """One followed 20x20 lazy run (:data:`END_TO_END`) timed phase by phase: ``setup`` (the maze and
    the arrays), ``training`` (the compiled episode loop without its checks), ``evaluation`` (the
    solved checks), ``recording`` (everything else ``train`` does: the per-episode records copied out
    of the kernel between its calls, the counters), ``storing`` (``ResultStore.save``) and
    ``loading`` (``ResultStore.load``), in seconds; with the env steps, episodes and the run file's
    bytes. ``record_signals`` also records the Fig 4/9 signals, every cell through both nets at each
    check (what every check did before the path walk)."""
    from paper_repro.store.cache import ResultStore
    from paper_repro.store.provenance import code_version

    e = END_TO_END
    cfg = make_config(
        str(e["maze"]), "lazy", min_episodes=300, max_env_steps=int(e["max_env_steps"]),
        max_episodes=int(e["max_episodes"]), record_signals=record_signals, **{"lazy.threshold": e["threshold"]},
    )  # fmt: skip
    seed = int(e["seed"]) if seed is None else seed
    trainer.warm_up()
    kernel = [0.0]
    run_episodes = trainer.run_episodes

    def timed(*args: Any) -> Any:
        t = time.perf_counter()
        out = run_episodes(*args)
        kernel[0] += time.perf_counter() - t
        return out

    trainer.run_episodes = timed
    try:
        t0 = time.perf_counter()
        r = trainer.train(cfg, seed)
        total = time.perf_counter() - t0
    finally:
        trainer.run_episodes = run_episodes
    c = r.counters
    with tempfile.TemporaryDirectory() as d:
        store, version = ResultStore(d), code_version()
        t0 = time.perf_counter()
        path = store.save(r, version)
        t1 = time.perf_counter()
        loaded = store.load(cfg, seed, version)
        t2 = time.perf_counter()
        size = path.stat().st_size
    if loaded is None or loaded.counters != r.counters:
        raise RuntimeError("the stored run did not load back as it was saved")
    phases = {
        "setup": c["setup_time_s"],
        "training": kernel[0] - c["eval_time_s"],
        "evaluation": c["eval_time_s"],
        "recording": total - kernel[0] - c["setup_time_s"],
        "storing": t1 - t0,
        "loading": t2 - t1,
    }
    return {
        "record_signals": record_signals, "seed": seed, "phases_s": phases, "total_s": sum(phases.values()),
        "env_steps": c["env_steps"], "updates": c["updates"], "episodes": c["episodes"], "solved": c["solved"],
        "eval_checks": c["eval_checks"], "check_forwards": c["check_forwards"], "store_bytes": size,
        "env_steps_per_s": c["env_steps"] / sum(phases.values()),
        "training_env_steps_per_s": c["env_steps"] / phases["training"],
    }  # fmt: skip


def profile(reps: int = 3) -> dict[str, Any]:
    """:func:`end_to_end` with the path walk and with the full check (``record_signals``),
    interleaved, ``reps`` times each: the table of ``docs/profile.md``."""
    runs: dict[str, list[dict[str, Any]]] = {"path": [], "signals": []}
    load = [os.getloadavg()]
    for _ in range(reps):
        runs["path"].append(end_to_end(False))
        runs["signals"].append(end_to_end(True))
    load.append(os.getloadavg())
    from paper_repro.store.provenance import provenance

    return {"run": END_TO_END, "reps": reps, "runs": runs, "load_average": {"start": load[0], "end": load[1]},
            "provenance": provenance()}  # fmt: skip


# ------------------------------------------------------------------------ the arithmetic floor


def update_flops(hidden: tuple[int, ...] = (10, 10), batch: int = 32, n_in: int = 2, n_out: int = 4) -> dict[str, int]:
    """Floating-point operations (each add, multiply, divide, square root; no comparisons) of one
    ``qnet.dqn_update`` with RMSprop and the MSE loss, counted from its chains: both nets forward
    (2 in out per layer and row), the TD error (per row: 1 - t, times it, times gamma, plus r,
    q - y, its square and the loss sum, times 2 / B; one division for the mean), backward (dW:
    2 in out per row, db: out per row, dh: 2 in out per row below the top layer, the ReLU
    derivative: in per row) and RMSprop's 9 operations per parameter."""
    sizes = (n_in, *hidden, n_out)
    pairs = list(itertools.pairwise(sizes))
    weights = sum(i * o for i, o in pairs)
    n_params = weights + sum(o for _, o in pairs)
    forward = 2 * 2 * weights * batch
    td = 8 * batch + 1
    backward = 2 * weights * batch + sum(o for _, o in pairs) * batch
    backward += sum(2 * i * o * batch + i * batch for i, o in pairs[1:])
    optimiser = 9 * n_params
    return {"forward": forward, "td": td, "backward": backward, "optimiser": optimiser,
            "total": forward + td + backward + optimiser, "params": n_params}  # fmt: skip


@njit(cache=True)
def _probe(y, a, b, reps):  # pragma: no cover - compiled
    """reps passes of y = y * a + b over y: independent multiply-then-add pairs (2 FLOP an
    element, unfused), in the kernels' widest SIMD vectors (:func:`numerics.multiply_add`), y in L1."""
    for _ in range(reps):
        numerics.multiply_add(y, a, b)
    return y[0]


def probe_gflops(n: int = 2048, reps: int = 20_000, repeats: int = 7) -> list[float]:
    """GFLOP/s of :func:`_probe` on a 16 KiB array (in L1), one per repeat: the core's throughput
    for the kernels' kind of arithmetic (unfused multiply and add, SIMD across independent data in
    the widest vectors they use, loads and stores included)."""
    y = np.full(n, 0.5)
    _probe(y, 0.5, 0.25, 2)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _probe(y, 0.5, 0.25, reps)
        out.append(2.0 * n * reps / (time.perf_counter() - t0) / 1e9)
    return out


_COMPILE_CHILD = "from paper_repro.agent.trainer import warm_up; print(warm_up())"


def compile_seconds() -> dict[str, float]:
    """First-call seconds of the kernels in fresh processes: ``cold`` with an empty numba cache
    (what a new machine pays once), ``cached`` with the package's cache (every later process; the
    bench calls this after its warm-up, which fills that cache)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, env in (("cold", {"NUMBA_CACHE_DIR": tmp}), ("cached", {})):
            proc = subprocess.run(
                [sys.executable, "-c", _COMPILE_CHILD], capture_output=True, text=True,
                env={**os.environ, **env}, cwd=REPO_ROOT, check=True,
            )  # fmt: skip
            out[name] = float(proc.stdout.split()[-1])
    return out


#: The compile profile's cases (``--compile-profile``): what a new machine's first commands compile,
#: each in a fresh process with an empty numba cache: ``train`` on each paper maze (lazy), and the
#: warm-up of a quick reproduction (every variant its runs use, ``trainer.warm_up``).
COMPILE_CASES: dict[str, list[str]] = {
    **{f"train {m} lazy": ["train", "--maze", m, "--method", "lazy", "--seed", "0"] for m in ("10x10", "15x15", "20x20")},
    "quick reproduction's warm-up": ["warm-quick"],
}
#: Entries of each case's table (the costliest functions).
COMPILE_TOP = 12

# The child of one case: numba's compile events recorded from the first import on, the command
# run as ``python -m paper_repro`` runs it (its stdout to stderr), then one JSON line on stdout:
# for each compiled function (module.name) its compilations and their seconds, exclusive of the
# functions they compiled in turn, and the process's CPU seconds.
_COMPILE_PROFILE_CHILD = r"""
import contextlib, json, resource, sys
from numba.core import event
installed = event.install_recorder("numba:compile")  # kept: the recorder lives as long as it
recorder = installed.__enter__() if sys.argv[1] == "True" else None
argv = sys.argv[2:]
with contextlib.redirect_stdout(sys.stderr):
    if argv == ["warm-quick"]:
        from paper_repro.bench import quick_warm_up
        quick_warm_up()
    else:
        from paper_repro.cli import main
        main(argv)
stack, rows, total = [], {}, 0.0
for ts, ev in recorder.buffer if recorder else ():
    if ev.is_start:
        stack.append([ts, 0.0])
        continue
    start, inner = stack.pop()
    took = ts - start
    if stack:
        stack[-1][1] += took
    else:
        total += took
    f = ev.data["dispatcher"].py_func
    row = rows.setdefault(f"{f.__module__.rsplit('.', 1)[-1]}.{f.__name__}", [0, 0.0])
    row[0] += 1
    row[1] += took - inner
use = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"compile_s": total, "cpu_s": use.ru_utime + use.ru_stime, "functions": rows}))
"""


def quick_warm_up() -> float:
    """``trainer.warm_up`` of a quick reproduction's maze runs: each method on each of the quick
    scale's mazes, with its overrides (the budget). Its runs (``study.plan.reproduction_runs``, whose
    later lists need the earlier runs' results, so listing them trains) take the same kernel
    argument types, so the same variants: what its sweeps compile before their first timed run."""
    from paper_repro.core.config import METHODS, make_config
    from paper_repro.study.scales import SCALES

    quick = SCALES["quick"]
    return trainer.warm_up([make_config(m, method, **dict(quick.overrides)) for m in quick.mazes for method in METHODS])


def compile_profile(cases: Sequence[str] = tuple(COMPILE_CASES)) -> dict[str, Any]:
    """Each case of :data:`COMPILE_CASES` in a fresh process with a fresh, empty ``NUMBA_CACHE_DIR``:
    the process's wall seconds, its CPU seconds, the seconds numba spent compiling, the cache entries
    it left, the load average before and after, and its costliest functions (compilations, seconds
    exclusive of the functions each compiled in turn, which numba compiles, optimises and caches on
    their own first): the table of ``docs/profile.md``."""
    out: dict[str, Any] = {}
    for name in cases:
        plain, load = _fresh_compile(COMPILE_CASES[name], record=False)  # the wall a user sees
        doc, _ = _fresh_compile(COMPILE_CASES[name], record=True)  # numba's compile events: slower
        top = sorted(doc["functions"].items(), key=lambda kv: -kv[1][1])[:COMPILE_TOP]
        out[name] = {
            "argv": COMPILE_CASES[name], "wall_s": plain["wall_s"], "cpu_s": plain["cpu_s"],
            "cache_entries": plain["cache_entries"], "notice": plain["notice"], "load_average": load,
            "recorded": {"wall_s": doc["wall_s"], "compile_s": doc["compile_s"]},
            "functions": len(doc["functions"]), "compilations": sum(n for n, _ in doc["functions"].values()),
            "top": [{"function": f, "compilations": n, "seconds": t} for f, (n, t) in top],
        }  # fmt: skip
    from paper_repro.store.provenance import provenance

    first = out.get("train 10x10 lazy")
    return {"cases": out, "notice_s": first["wall_s"] if first else None, "provenance": provenance()}


def _fresh_compile(argv: list[str], *, record: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """One case in a fresh process with an empty ``NUMBA_CACHE_DIR`` (recording numba's compile
    events or not): its measurements and the load average before and after."""
    with tempfile.TemporaryDirectory() as tmp:
        load = [os.getloadavg()]
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", _COMPILE_PROFILE_CHILD, str(record), *argv], capture_output=True, text=True,
            env={**os.environ, "NUMBA_CACHE_DIR": tmp}, cwd=REPO_ROOT, check=False,
        )  # fmt: skip
        wall = time.perf_counter() - t0
        load.append(os.getloadavg())
        if proc.returncode != 0:
            raise RuntimeError(f"compile profile {argv} failed: {proc.stderr.strip().splitlines()[-1:]}")
        doc = json.loads(proc.stdout.strip().splitlines()[-1])
        doc.update(wall_s=wall, cache_entries=sum(1 for _ in Path(tmp).rglob("*.nbc")),
                   notice=trainer.compile_notice().split(" (")[0] in proc.stderr)  # fmt: skip
    return doc, {"start": load[0], "end": load[1]}


# ----------------------------------------------------------------------------------- the CLI


def _steps(text: str) -> int:
    v = positive_int(text)
    if v < 400:
        raise argparse.ArgumentTypeError(f"need at least 400 steps (200 before learning starts), got {v}")
    return v


def _parser() -> OneLineParser:
    p = OneLineParser(
        prog="python -m paper_repro.bench",
        description="The compiled trainer, the numpy trainer and Stable-Baselines3 DQN, same env steps, "
        "interleaved; the last line is `speedup_vs_sb3: X`. The committed unit costs are measured by "
        "`python -m paper_repro calibrate-costs`.",
    )
    p.add_argument("--reps", type=positive_int, default=5, help="repetitions of each (default 5)")
    p.add_argument("--steps", type=_steps, default=20_000, help="env steps per run (default 20000)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of every run (default 0)")
    p.add_argument(
        "--json", type=Path, default=None, metavar="PATH",
        help="also write the measurements as JSON (REPRODUCE.md's speed table reads expectations/bench.json)",
    )  # fmt: skip
    p.add_argument(
        "--compile-profile", type=Path, default=None, metavar="PATH",
        help="only profile the first call's compilation (train on each paper maze, lazy, and a quick reproduction's "
        "warm-up, each in a fresh process with an empty numba cache) and write it as JSON (docs/profile.md reads "
        "expectations/compile_profile.json); no SB3 needed",
    )  # fmt: skip
    p.add_argument(
        "--profile", type=Path, default=None, metavar="PATH",
        help="only profile the end-to-end run (a followed 20x20 lazy run, phase by phase, with the path walk and "
        "with the full check, --reps times each) and write it as JSON (docs/profile.md reads "
        "expectations/profile.json); no SB3 needed",
    )  # fmt: skip
    return p


def _spread(xs: Sequence[float], fmt: str = ",.0f") -> str:
    return f"{statistics.median(xs):{fmt}} ({min(xs):{fmt}}–{max(xs):{fmt}})"


def _print_end_to_end(r: dict[str, Any]) -> None:
    ph = r["phases_s"]
    print(
        f"end to end, a followed 20x20 lazy run ({r['env_steps']:,} env steps, {r['episodes']:,} episodes): "
        + ", ".join(f"{k} {v:.2f} s" for k, v in ph.items())
        + f"; evaluation {100 * ph['evaluation'] / r['total_s']:.1f} % of it, store {r['store_bytes'] / r['episodes']:.1f} "
        f"bytes/episode"
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.compile_profile is not None:
        from paper_repro.store.cache import write_atomic

        doc = compile_profile()
        for name, case in doc["cases"].items():
            print(f"-- {name}: {case['wall_s']:.1f} s wall, {case['cpu_s']:.1f} s CPU, {case['cache_entries']} cache "
                  f"entries; load {case['load_average']['start'][0]:.2f}; recorded: {case['recorded']['wall_s']:.1f} s wall, "
                  f"compiling {case['recorded']['compile_s']:.1f} s")  # fmt: skip
            for row in case["top"]:
                print(f"   {row['function']:<40} {row['compilations']:>3} x  {row['seconds']:6.2f} s")
        write_atomic(args.compile_profile, json.dumps(doc, indent=1))
        print(f"wrote {args.compile_profile}")
        return 0
    if args.profile is not None:
        from paper_repro.store.cache import write_atomic

        torch.set_num_threads(1)
        doc = profile(args.reps)
        for name, rs in doc["runs"].items():
            print(f"-- {name}")
            for r in rs:
                _print_end_to_end(r)
        write_atomic(args.profile, json.dumps(doc, indent=1))
        print(f"wrote {args.profile}")
        return 0
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print("bench: needs stable-baselines3 (pip install '.[bench]')", file=sys.stderr)
        return 2

    torch.set_num_threads(1)
    steps, reps, seed = args.steps, args.reps, args.seed
    print(
        f"bench: traditional DQN on the {MAZE} maze, {steps:,} env steps a run, {reps} reps, "
        f"interleaved, 1 thread",
        flush=True,
    )
    run_ours(min(steps, 1000), seed)  # warm-up, untimed (it also fills numba's cache, if empty)
    compile_s = compile_seconds()  # after the warm-up, so that "cached" finds the cache filled
    run_numpy(min(steps, 1000), seed)
    run_sb3(min(steps, 300), seed)
    runs: dict[str, list[dict[str, Any]]] = {"compiled": [], "numpy": [], "sb3": []}
    quarter: list[dict[str, Any]] = []  # the compiled trainer at lazy's rate, interleaved too
    gflops: list[float] = []  # the probe, interleaved too
    for k in range(reps):
        for name, fn in (("compiled", run_ours), ("numpy", run_numpy), ("sb3", run_sb3)):
            runs[name].append(fn(steps, seed))
        quarter.append(run_ours(steps, seed, train_rate=0.25))
        gflops += probe_gflops(repeats=3)
        print(
            f"  rep {k + 1}/{reps}: "
            + ", ".join(f"{name} {rs[-1]['steps_per_s']:,.0f}" for name, rs in runs.items())
            + " env-steps/s",
            flush=True,
        )
    e2e = end_to_end()
    _print_end_to_end(e2e)
    costs = unit_costs(min(20_000, 4 * steps), (MAZE,), seed)
    rss_steps = min(steps, RSS_STEPS_CAP)
    rss = dict(
        zip(
            ("compiled", "numpy", "sb3", "imports"),
            peak_rss_mib(
                [
                    ("run_ours", rss_steps),
                    ("run_numpy", rss_steps),
                    ("run_sb3", rss_steps),
                    ("imports_only", 0),
                ]
            ),
            strict=True,
        )
    )
    h1, h2 = halves(run_ours(steps, seed)["counters"], run_ours(2 * steps, seed)["counters"])

    rates = {name: [r["steps_per_s"] for r in rs] for name, rs in runs.items()}
    med = {name: statistics.median(v) for name, v in rates.items()}
    with_checks = {name: [r["steps_per_s_with_checks"] for r in runs[name]] for name in ("compiled", "numpy")}
    med_checks = {name: statistics.median(v) for name, v in with_checks.items()}
    last = runs["compiled"][-1]["counters"]
    modelled = cost_model.modelled_seconds(runs["compiled"][-1]["result"], cost_model.unit_costs_from(costs), "end")
    checks = last["eval_checks"] * costs[f"us_per_episode_end_check_{MAZE}"] / 1e6
    rows = [
        ("env-steps/s, median (min–max)", _spread(rates["compiled"]), _spread(rates["numpy"]), _spread(rates["sb3"])),
        ("speedup of compiled over it", "1", f"{med['compiled'] / med['numpy']:.1f}", f"{med['compiled'] / med['sb3']:.0f}"),
        ("  incl. episode-end checks, env-steps/s", _spread(with_checks["compiled"]), _spread(with_checks["numpy"]), "-"),
        ("  speedup of compiled over it", "1", f"{med_checks['compiled'] / med_checks['numpy']:.1f}", "-"),
        (f"peak RSS, MiB (fresh process, {rss_steps:,}-step run)", f"{rss['compiled']:.0f}", f"{rss['numpy']:.0f}", f"{rss['sb3']:.0f}"),
        ("full reproduction, hours (estimate)", *(f"{estimate_full_repro_hours(med[n]):.2f}" for n in runs)),
    ]  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    print()
    print(f"{'':{widths[0]}}  {'compiled':>{widths[1]}}  {'numpy':>{widths[2]}}  SB3")
    for r in rows:
        print(f"{r[0]:{widths[0]}}  {r[1]:>{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}")
    print()
    print("Unit costs of the compiled trainer, µs (each piece alone in a compiled loop):")
    for k, v in costs.items():
        print(f"  {k}: {v:.3f}")
    print(
        f"First-call compile time (fresh process): {compile_s['cold']:.1f} s with an empty numba cache, "
        f"{compile_s['cached']:.2f} s from the cache; never inside a run's clock (trainer.warm_up)."
    )
    print(
        f"Model check, last compiled run: Σ count × unit cost = {modelled:.3f} s of training "
        f"(measured {last['wall_time_s']:.3f} s) and {checks:.3f} s of episode-end checks "
        f"(measured {last['eval_time_s']:.3f} s, {last['eval_checks']} checks)."
    )
    print(
        "Times: compiled = train()'s wall_time_s (training clock, episode-end checks excluded); numpy = "
        "the old trainer's wall_time_s minus its eval_time_s (the same clock); the 'incl.' rows add the "
        "checks to both; SB3 = perf_counter around model.learn (construction excluded; SB3 has no "
        "per-episode check)."
    )
    print(
        f"Peak RSS: VmHWM of a fresh python process importing torch and running one {rss_steps:,}-step "
        f"run; the same process with the imports only: {rss['imports']:.0f} MiB."
    )
    print(
        f"Full reproduction: an estimate from the measured median rates, not a measurement: "
        f"{FULL_REPRO_ENV_STEPS:,} env steps (390 runs x ~100k), one process, training every step."
    )
    print(
        f"Per-step cost of one {2 * steps:,}-step compiled run (its first {steps:,} steps are a "
        f"{steps:,}-step run with the same seed): first half {h1:.2f} µs/step, second half {h2:.2f} µs/step "
        f"(ratio {h2 / h1:.2f}; ~1 = flat)."
    )
    print(SB3_REMAINING_DIFFERENCES)
    print(json.dumps({f"{n}_steps_per_s": [round(x, 1) for x in v] for n, v in rates.items()}))
    flops = update_flops()
    gf = statistics.median(gflops)
    floor_us = flops["total"] / (gf * 1e3)
    print(
        f"update FLOPs (2-10-10-4, batch 32, RMSprop, {flops['params']} params): {flops['total']:,} = forward "
        f"{flops['forward']:,} (both nets) + TD {flops['td']:,} + backward {flops['backward']:,} + optimiser "
        f"{flops['optimiser']:,}"
    )
    print(
        f"probe (y = y*a + b over 16 KiB in L1, unfused, {numerics.ROW_LANES}-lane SIMD): {gf:.2f} GFLOP/s median "
        f"({_spread(gflops, '.2f')}, {len(gflops)} timings); floor = {floor_us:.2f} µs per update"
    )
    for label, rs in (("every step", runs["compiled"]), ("rate 1/4 (lazy's)", quarter)):
        r0 = rs[-1]
        print(
            f"compiled, training {label}: {_spread([r['updates_per_s'] for r in rs])} updates/s, "
            f"{_spread([r['steps_per_s'] for r in rs])} env-steps/s ({r0['updates']:,} updates, "
            f"{r0['env_steps']:,} env steps a run, {len(rs)} runs)"
        )
    print(
        f"update alone: {costs['us_per_update']:.3f} µs (sample + dqn_update + target test, "
        f"{min(20_000, 4 * steps):,} updates)"
    )
    # What the ratio to SB3 could be with the update at its floor and the rest of a step as measured:
    # the bound the two targets share on this CPU.
    # Undefined where the update timed alone costs more than a whole step in the loop (seen on an AMD
    # EPYC, AVX2: the isolated update misses the loop's warm caches), so the rest is not measurable.
    rest_us = 1e6 / med["compiled"] - costs["us_per_update"]
    at_floor = (1e6 / med["sb3"]) / (rest_us + floor_us) if rest_us > 0 else None
    if at_floor is None:
        print(
            f"speedup_vs_sb3 with the update at the floor: undefined (the update alone, {costs['us_per_update']:.2f} µs, "
            f"costs more than a whole step in the loop, {1e6 / med['compiled']:.2f} µs)"
        )
    else:
        print(
            f"speedup_vs_sb3 with the update at the floor: {at_floor:.0f} (the rest of a step {rest_us:.2f} µs as "
            f"measured, {floor_us:.2f} µs for the update)"
        )
    if args.json is not None:
        from paper_repro.store.cache import write_atomic
        from paper_repro.store.provenance import provenance

        doc = {
            "maze": MAZE, "steps": steps, "reps": reps, "steps_per_s": rates, "steps_per_s_with_checks": with_checks,
            "peak_rss_mib": rss, "compile_s": compile_s, "unit_costs_us": costs,
            "update": {"flops": flops, "probe_gflops": gflops, "floor_us": floor_us,
                       "us_per_update": costs["us_per_update"], "update_vs_floor": costs["us_per_update"] / floor_us},
            "lazy_rate": {"updates_per_s": [r["updates_per_s"] for r in quarter],
                          "steps_per_s": [r["steps_per_s"] for r in quarter]},
            "speedup_vs_sb3": med["compiled"] / med["sb3"], "speedup_vs_sb3_at_floor": at_floor,
            "end_to_end": e2e, "provenance": provenance(),
        }  # fmt: skip
        write_atomic(args.json, json.dumps(doc, indent=1))
        print(f"wrote {args.json}")
    print(
        f"end_to_end_env_steps_per_s: {e2e['env_steps_per_s']:,.0f} (a followed 20x20 lazy run with its checks, "
        f"records, store and load; training alone {e2e['training_env_steps_per_s']:,.0f})"
    )
    print(f"update_vs_floor: {costs['us_per_update'] / floor_us:.3f}")
    print(f"speedup_vs_sb3: {med['compiled'] / med['sb3']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
