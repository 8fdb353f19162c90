"""The equivalence check of the compiled trainer against the numpy trainer it replaced.

For every (maze, method, seed) of 3 mazes × 4 methods × seeds 0-29 both trainers run the same
config at a small budget (``--max-env-steps``, default 8000, stopping when solved); the script
records, per run, whether the counts (updates, env steps, random actions, repetitions, solved,
solved_step, ...), the per-episode records and the final weights are identical, and per (maze,
method) the paired success rates and median updates to solve of the two. Written to
``expectations/trainer_equivalence.json`` with provenance. The numpy trainer is
``paper_repro/agent/oracle.py``.

    python experiments/trainer_equivalence.py [--seeds 30] [--max-env-steps 8000] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

from paper_repro.agent.oracle import train_oracle
from paper_repro.agent.trainer import train, warm_up
from paper_repro.core.config import METHODS, make_config
from paper_repro.core.paths import EXPECTATIONS
from paper_repro.store.provenance import provenance
from paper_repro.study.scales import PAPER_MAZES

COUNTS = ("episodes", "env_steps", "updates", "greedy_forwards", "random_actions", "repetitions_back",
          "repetitions_stay", "resamples_rejected", "solved", "solved_episode", "solved_step", "solved_updates")  # fmt: skip
EXACT_RECORDS = ("steps", "return", "qsum", "net_diff", "path_length", "updates", "env_steps")
MAZES = PAPER_MAZES


def _max_rel(a: list[float], b: list[float]) -> float:
    worst = 0.0
    for x, y in zip(a, b, strict=True):
        if (math.isnan(x) and math.isnan(y)) or x == y:
            continue
        worst = max(worst, abs(x - y) / max(abs(x), abs(y)))
    return worst


def compare(maze: str, method: str, seed: int, max_env_steps: int) -> dict:
    cfg = make_config(maze, method, max_env_steps=max_env_steps)
    got, want = train(cfg, seed), train_oracle(cfg, seed)
    diff = {k: (got.counters[k], want.counters[k]) for k in COUNTS if got.counters[k] != want.counters[k]}
    records_same = all(got.episodes[k] == want.episodes[k] for k in EXACT_RECORDS)
    return {
        "maze": maze,
        "method": method,
        "seed": seed,
        "counts_identical": not diff,
        "count_differences": diff,
        "records_identical": records_same,
        "final_weights_identical": got.final_state["eval_net"] == want.final_state["eval_net"],
        "loss_max_rel_diff": _max_rel(got.episodes["loss"], want.episodes["loss"]),
        "solved": [got.counters["solved"], want.counters["solved"]],
        "solved_updates": [got.counters["solved_updates"], want.counters["solved_updates"]],
        "seconds": [got.counters["wall_time_s"] + got.counters["eval_time_s"], want.counters["wall_time_s"]],
    }


def summarise(runs: list[dict]) -> dict:
    out = {}
    for maze in MAZES:
        for method in METHODS:
            rs = [r for r in runs if r["maze"] == maze and r["method"] == method]
            if not rs:
                continue
            cell = {"runs": len(rs), "identical_runs": sum(r["counts_identical"] for r in rs)}
            for i, who in enumerate(("compiled", "numpy")):
                solved = [r["solved_updates"][i] for r in rs if r["solved"][i]]
                cell[f"{who}_success_rate"] = len(solved) / len(rs)
                cell[f"{who}_median_updates_to_solve"] = statistics.median(solved) if solved else None
            # paired: the per-seed difference in updates to solve (both solved) and in success
            both = [r for r in rs if all(r["solved"])]
            cell["paired_max_abs_diff_updates_to_solve"] = max(
                (abs(r["solved_updates"][0] - r["solved_updates"][1]) for r in both), default=0
            )
            cell["paired_success_disagreements"] = sum(r["solved"][0] != r["solved"][1] for r in rs)
            out[f"{maze}/{method}"] = cell
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=30)
    p.add_argument("--max-env-steps", type=int, default=8000)
    p.add_argument("--out", type=Path, default=EXPECTATIONS / "trainer_equivalence.json")
    args = p.parse_args(argv)
    warm_up()
    t0 = time.perf_counter()
    runs = []
    for maze in MAZES:
        for method in METHODS:
            for seed in range(args.seeds):
                runs.append(compare(maze, method, seed, args.max_env_steps))
            cell = [r for r in runs if r["maze"] == maze and r["method"] == method]
            print(
                f"{maze} {method}: {sum(r['counts_identical'] for r in cell)}/{len(cell)} identical",
                flush=True,
            )
    n_same = sum(r["counts_identical"] for r in runs)
    doc = {
        "what": "compiled trainer vs the numpy trainer (paper_repro/agent/oracle.py), same configs and seeds",
        "budget": {
            "max_env_steps": args.max_env_steps,
            "stop_when_solved": True,
            "seeds": list(range(args.seeds)),
        },
        "runs_total": len(runs),
        "runs_identical_counts": n_same,
        "runs_identical_records": sum(r["records_identical"] for r in runs),
        "runs_identical_final_weights": sum(r["final_weights_identical"] for r in runs),
        "loss_max_rel_diff": max(r["loss_max_rel_diff"] for r in runs),
        "seconds_compiled_total": sum(r["seconds"][0] for r in runs),
        "seconds_numpy_total": sum(r["seconds"][1] for r in runs),
        "by_maze_method": summarise(runs),
        "differing_runs": [r for r in runs if not (r["counts_identical"] and r["final_weights_identical"])],
        "elapsed_s": time.perf_counter() - t0,
        "provenance": provenance(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    tmp.replace(args.out)
    print(f"{n_same}/{len(runs)} runs with identical counts; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
