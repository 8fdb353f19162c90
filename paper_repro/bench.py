"""``python -m paper_repro.bench``: our trainer against Stable-Baselines3 DQN, same env steps.

Both train the traditional method (one gradient step per env step after 200 stored transitions,
batch 32, memory 5000, 2-10-10-4 ReLU net, RMSprop lr 0.01, gamma 0.9, ε = 0.1, target copy every
200 updates) on the 10×10 maze with exploring starts, for the same number of env steps, one
torch thread each, interleaved (ours, SB3, ours, SB3, ...) so that a shared machine's load falls
on both alike. Reported rates are medians (and min–max) over the repetitions. An untimed warm-up
run of each comes first, so one-time imports and lazy initialisation are not in any timing.

* ours: ``train()``'s own ``wall_time_s`` (the training loop, episode-end evaluation included;
  building the env, layout and networks excluded).
* SB3: ``time.perf_counter`` around ``model.learn`` (construction excluded).

The last line printed is ``speedup_vs_sb3: X`` (median ours env-steps/s over median SB3's).
Bad arguments get one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym

from paper_repro.argtypes import OneLineParser, nonneg_int, positive_int
from paper_repro.config import TrainConfig, make_config
from paper_repro.maze import MazeEnv

__all__ = ["FULL_REPRO_ENV_STEPS", "estimate_full_repro_hours", "main", "run_ours", "run_sb3"]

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


def run_ours(steps: int, seed: int = 0) -> dict[str, Any]:
    """One run of our trainer; rates and the per-piece times from its counters."""
    from paper_repro.trainer import train

    r = train(_our_config(steps), seed)
    c = r.counters
    return {
        "env_steps": c["env_steps"],
        "seconds": c["wall_time_s"],
        "steps_per_s": c["env_steps"] / c["wall_time_s"],
        "us_per_update": 1e6 * c["learn_time_s"] / max(c["updates"], 1),
        "us_per_greedy_action": 1e6 * c["act_time_s"] / max(c["greedy_forwards"], 1),
        "us_per_env_step": 1e6 * c["env_time_s"] / max(c["env_steps"], 1),
        "episodes": r.episodes,
    }


class RandomStarts(gym.Wrapper):
    """Every reset starts on a random free cell (our exploring starts, A18) of the layout the env
    already has: SB3's reset seed is not passed on, so SB3 trains on our run's maze."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        return self.env.reset(options={"random_start": True})


def make_sb3(seed: int = 0):
    """SB3's DQN with our hyperparameters on our env (through the Gymnasium API)."""
    import torch
    from stable_baselines3 import DQN

    from paper_repro.trainer import seed_streams

    maze = MazeEnv(size=10, n_obstacles=9)
    maze.reset(seed=int(seed_streams(seed)["layout"].generate_state(1)[0]))  # train()'s layout
    env = RandomStarts(maze)
    return DQN(
        "MlpPolicy",
        env,
        learning_rate=0.01,
        gamma=0.9,
        batch_size=32,
        buffer_size=5000,
        learning_starts=200,
        target_update_interval=200,  # env steps; = 200 updates with train_freq 1, 1 gradient step
        train_freq=1,
        gradient_steps=1,
        exploration_initial_eps=0.1,
        exploration_final_eps=0.1,
        exploration_fraction=1.0,  # ε = 0.1
        policy_kwargs=dict(
            net_arch=[10, 10], optimizer_class=torch.optim.RMSprop, activation_fn=torch.nn.ReLU
        ),
        max_grad_norm=1e9,  # effectively no clipping
        device="cpu",
        seed=seed,
        verbose=0,
    )


def run_sb3(steps: int, seed: int = 0) -> dict[str, Any]:
    """One SB3 run: ``learn`` timed with perf_counter, construction excluded."""
    model = make_sb3(seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - t0
    return {"env_steps": steps, "seconds": seconds, "steps_per_s": steps / seconds}


# ------------------------------------------------------------------------- memory and flatness


_RSS_CHILD = """
import sys, torch
torch.set_num_threads(1)
from paper_repro import bench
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
    ``run_ours``/``run_sb3`` of ``steps`` (interpreter, imports, torch and the run itself;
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


def halves(episodes: dict[str, list], learning_starts: int = 200) -> tuple[float, float]:
    """µs per env step in the first and second half of a run, from the episode records
    (``wall_time_s`` against ``env_steps``), counted from the first episode end after
    ``learning_starts`` so that both halves train every step."""
    wall, steps = episodes["wall_time_s"], episodes["env_steps"]
    first = next(i for i, s in enumerate(steps) if s > learning_starts)
    target = (steps[first] + steps[-1]) / 2
    mid = min(range(first, len(steps)), key=lambda i: abs(steps[i] - target))
    if not first < mid < len(steps) - 1:
        raise ValueError("run too short to split in two halves")

    def rate(a: int, b: int) -> float:
        return 1e6 * (wall[b] - wall[a]) / (steps[b] - steps[a])

    return rate(first, mid), rate(mid, len(steps) - 1)


# ----------------------------------------------------------------------------------- the CLI


def _steps(text: str) -> int:
    v = positive_int(text)
    if v < 400:
        raise argparse.ArgumentTypeError(f"need at least 400 steps (200 before learning starts), got {v}")
    return v


def _parser() -> OneLineParser:
    p = OneLineParser(
        prog="python -m paper_repro.bench",
        description="Our trainer against Stable-Baselines3 DQN, same env steps, interleaved; "
        "the last line is `speedup_vs_sb3: X`.",
    )
    p.add_argument("--reps", type=positive_int, default=5, help="repetitions of each (default 5)")
    p.add_argument("--steps", type=_steps, default=20_000, help="env steps per run (default 20000)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of every run (default 0)")
    return p


def _spread(xs: Sequence[float], fmt: str = ",.0f") -> str:
    return f"{statistics.median(xs):{fmt}} ({min(xs):{fmt}}–{max(xs):{fmt}})"


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print("bench: needs stable-baselines3 (pip install '.[bench]')", file=sys.stderr)
        return 2
    import torch

    torch.set_num_threads(1)
    steps, reps, seed = args.steps, args.reps, args.seed
    print(
        f"bench: traditional DQN on the {MAZE} maze, {steps:,} env steps a run, {reps} reps, "
        f"interleaved, 1 torch thread",
        flush=True,
    )
    run_ours(min(steps, 1000), seed)  # warm-up, untimed
    run_sb3(min(steps, 300), seed)
    ours: list[dict[str, Any]] = []
    sb3: list[dict[str, Any]] = []
    for k in range(reps):
        ours.append(run_ours(steps, seed))
        sb3.append(run_sb3(steps, seed))
        print(
            f"  rep {k + 1}/{reps}: ours {ours[-1]['steps_per_s']:,.0f} env-steps/s, "
            f"SB3 {sb3[-1]['steps_per_s']:,.0f} env-steps/s",
            flush=True,
        )

    rss_steps = min(steps, RSS_STEPS_CAP)
    rss_ours, rss_sb3, rss_base = peak_rss_mib(
        [("run_ours", rss_steps), ("run_sb3", rss_steps), ("imports_only", 0)]
    )
    long = run_ours(2 * steps, seed)
    h1, h2 = halves(long["episodes"])

    r_ours = [r["steps_per_s"] for r in ours]
    r_sb3 = [r["steps_per_s"] for r in sb3]
    med_ours, med_sb3 = statistics.median(r_ours), statistics.median(r_sb3)
    rows = [
        ("env-steps/s, median (min–max)", _spread(r_ours), _spread(r_sb3)),
        ("µs per update (learn_time / updates)", _spread([r["us_per_update"] for r in ours], ".1f"), "-"),
        (
            "µs per greedy action (act_time / greedy)",
            _spread([r["us_per_greedy_action"] for r in ours], ".1f"),
            "-",
        ),
        ("µs per env step (env_time / env steps)", _spread([r["us_per_env_step"] for r in ours], ".2f"), "-"),
        (f"peak RSS, MiB (fresh process, {rss_steps:,}-step run)", f"{rss_ours:.0f}", f"{rss_sb3:.0f}"),
        (
            "full reproduction, hours (estimate)",
            f"{estimate_full_repro_hours(med_ours):.1f}",
            f"{estimate_full_repro_hours(med_sb3):.1f}",
        ),
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print()
    print(f"{'':{w0}}  {'ours':>{w1}}  SB3")
    for name, a, b in rows:
        print(f"{name:{w0}}  {a:>{w1}}  {b}")
    print()
    print(
        "Times: ours = train()'s wall_time_s (loop + episode-end evaluation, setup excluded); SB3 = "
        "perf_counter around model.learn (construction excluded)."
    )
    print(
        f"Peak RSS: VmHWM (peak resident set) of a fresh python process importing torch and running one "
        f"{rss_steps:,}-step run; the same process with the imports only: {rss_base:.0f} MiB."
    )
    print(
        f"Full reproduction: an estimate from the measured median rates, not a measurement: "
        f"{FULL_REPRO_ENV_STEPS:,} env steps (390 runs x ~100k), one process, training every step."
    )
    print(
        f"Per-step cost over one {2 * steps:,}-step run of ours (from its episode records, after learning "
        f"starts): first half {h1:.1f} µs/step, second half {h2:.1f} µs/step "
        f"(ratio {h2 / h1:.2f}; ~1 = flat)."
    )
    print(SB3_REMAINING_DIFFERENCES)
    print(
        json.dumps(
            {
                "ours_steps_per_s": [round(x, 1) for x in r_ours],
                "sb3_steps_per_s": [round(x, 1) for x in r_sb3],
            }
        )
    )
    print(f"speedup_vs_sb3: {med_ours / med_sb3:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
