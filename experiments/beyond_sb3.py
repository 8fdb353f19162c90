"""SB3's own DQN with RL Zoo's tuned hyperparameters, with and without the lazy schedule (not in the paper).

A SKELETON: the command line, the scales, the arms and one run are written; the rate-matched arm
and the measures / table / record are not yet, and no study has been run.

Arms, per env (CartPole-v1, Acrobot-v1, MountainCar-v0), all SB3's ``DQN`` (Huber loss, Adam,
gradient clipping: SB3's numerics, unlike ``beyond_classic_control``'s package trainer, A41):

- ``zoo``: the zoo's tuned entry (``experiments/zoo/dqn_lazy.yml`` without its ``callback:``,
  which is rl_zoo3 2.9.2's ``hyperparams/dqn.yml`` entry), SB3's schedule;
- ``lazy``: the same plus ``paper_repro.sb3.LazyTrainFreq`` with the yml's threshold, c1, c2
  (target period translated to gradient steps, register A52);
- ``rate``: the same number of gradient steps as ``lazy`` spread evenly (A51's control), one
  gradient step whenever floor(r·k) grows; *not written yet*.

``python experiments/beyond_sb3.py --scale quick --dry-run`` lists the runs; ``--help``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ZOO_FILE = ROOT / "experiments" / "zoo" / "dqn_lazy.yml"
ENVS = ("CartPole-v1", "Acrobot-v1", "MountainCar-v0")
ARMS = ("zoo", "lazy", "rate")
EVAL_SEED = 10_000  # evaluation episode i resets with EVAL_SEED + i


@dataclass(frozen=True)
class Scale:
    envs: tuple[str, ...]
    seeds: tuple[int, ...]
    budget_fraction: float  # of the zoo's n_timesteps
    eval_episodes: int


SCALES = {
    "quick": Scale(envs=("CartPole-v1",), seeds=(0, 1), budget_fraction=0.2, eval_episodes=5),
    "full": Scale(envs=ENVS, seeds=tuple(range(10)), budget_fraction=1.0, eval_episodes=10),
}


def zoo_entry(env_id: str) -> tuple[dict[str, Any], dict[str, Any], int]:
    """(DQN kwargs, LazyTrainFreq kwargs, the zoo's n_timesteps) from the repo's yml."""
    import yaml

    entry = dict(yaml.safe_load(ZOO_FILE.read_text())[env_id])
    (callback,) = entry.pop("callback")
    ((_, lazy_kwargs),) = callback.items()
    n_timesteps = int(entry.pop("n_timesteps"))
    entry.pop("policy")
    entry["policy_kwargs"] = eval(entry["policy_kwargs"])  # the zoo's own reading of this field
    return entry, dict(lazy_kwargs), n_timesteps


def plan(scale: Scale, arms: tuple[str, ...]) -> list[dict[str, Any]]:
    runs = []
    for env_id in scale.envs:
        _, lazy_kwargs, n = zoo_entry(env_id)
        for arm in arms:
            for seed in scale.seeds:
                runs.append(
                    {
                        "env": env_id,
                        "arm": arm,
                        "seed": seed,
                        "steps": round(n * scale.budget_fraction),
                        "lazy": lazy_kwargs if arm == "lazy" else None,
                    }
                )
    return runs


def run_one(spec: dict[str, Any], eval_episodes: int) -> dict[str, Any]:
    """Train one arm on one seed and return its updates, wall seconds and final greedy return."""
    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3 import DQN

    from paper_repro.sb3 import LazyTrainFreq

    if spec["arm"] == "rate":
        raise NotImplementedError("the rate-matched arm is not written yet")
    torch.set_num_threads(1)
    kwargs, _, _ = zoo_entry(spec["env"])
    model = DQN("MlpPolicy", spec["env"], seed=spec["seed"], **kwargs)
    callback = LazyTrainFreq(**spec["lazy"]) if spec["arm"] == "lazy" else None
    start = time.perf_counter()
    model.learn(spec["steps"], callback=callback)
    seconds = time.perf_counter() - start
    env, returns = gym.make(spec["env"]), []
    for i in range(eval_episodes):
        obs, _ = env.reset(seed=EVAL_SEED + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(int(model.predict(obs, deterministic=True)[0]))
            total, done = total + float(reward), terminated or truncated
        returns.append(total)
    return {
        **spec,
        "updates": int(model._n_updates),
        "train_seconds": seconds,
        "final_return": float(np.mean(returns)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scale",
        choices=sorted(SCALES),
        default="quick",
        help="quick: CartPole-v1, 2 seeds, 20%% of the zoo's budget; full: 3 envs, 10 seeds",
    )
    parser.add_argument("--envs", nargs="+", choices=ENVS, help="override the scale's envs")
    parser.add_argument(
        "--arms", nargs="+", choices=ARMS, default=["zoo", "lazy"], help="arms to run (rate: not written yet)"
    )
    parser.add_argument(
        "--results",
        type=Path,
        default=Path("results") / "beyond_sb3.jsonl",
        help="one JSON line per run is appended here",
    )
    parser.add_argument("--dry-run", action="store_true", help="list the runs and stop")
    args = parser.parse_args(argv)
    scale = SCALES[args.scale]
    if args.envs:
        scale = Scale(tuple(args.envs), scale.seeds, scale.budget_fraction, scale.eval_episodes)
    runs = plan(scale, tuple(args.arms))
    if args.dry_run:
        for spec in runs:
            print(spec["env"], spec["arm"], spec["seed"], spec["steps"], spec["lazy"] or "")
        print(f"{len(runs)} runs")
        return 0
    args.results.parent.mkdir(parents=True, exist_ok=True)
    for spec in runs:
        record = run_one(spec, scale.eval_episodes)
        print(json.dumps(record), flush=True)
        with args.results.open("a") as f:
            f.write(json.dumps(record) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
