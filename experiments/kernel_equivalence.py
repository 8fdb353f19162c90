"""Is the unfused kernel (register A53) statistically equivalent to the fused one it replaced?

The arithmetic change moved every run in its last bits, and runs are chaotic, so per-seed counts
differ; this check asks whether their distributions over seeds agree. For seeds 0-29 × the three
mazes × the four methods, one source tree runs the full protocol (300 episodes at least, 300,000
steps at most; T at the config's default, the same for both trees) and writes each run's counts:

    PYTHONPATH=<old tree> python experiments/kernel_equivalence.py run --out old.json
    python experiments/kernel_equivalence.py run --out new.json
    python experiments/kernel_equivalence.py compare old.json new.json --out expectations/kernel_equivalence.json

Declared before either run (the margins, the pooling, the test): over all 360 (maze, method, seed)
pairs, paired TOSTs at alpha 0.05 of
* the success rate: the paired difference of solved (0/1) within ``SUCCESS_MARGIN``;
* updates and env steps to solve (unsolved runs at the budget): the paired difference of their
  logarithms within ``log(RATIO_MARGIN)``, i.e. the geometric mean ratio within [1/1.25, 1.25];
and, per (maze, method), the medians of updates and env steps to solve and the success rates of
both trees (reported, not tested: 30 pairs cannot resolve a 25 % ratio of chaotic runs).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

from paper_repro.study.scales import PAPER_MAZES

SEEDS = tuple(range(30))
MAZES = PAPER_MAZES
METHODS = ("traditional", "lazy", "norep", "combined")
SUCCESS_MARGIN = 0.05
RATIO_MARGIN = 1.25
ALPHA = 0.05


def run(out: Path) -> None:
    from paper_repro.agent.trainer import train
    from paper_repro.core.config import make_config
    from paper_repro.store.provenance import code_version, git_revision

    rows = []
    for maze in MAZES:
        for method in METHODS:
            for seed in SEEDS:
                c = train(make_config(maze, method, min_episodes=300), seed).counters
                solved = bool(c["solved"])
                rows.append({
                    "maze": maze, "method": method, "seed": seed, "solved": solved,
                    "updates": c["solved_updates"] if solved else c["updates"],
                    "env_steps": c["solved_step"] if solved else c["env_steps"],
                })  # fmt: skip
            print(maze, method, flush=True)
    out.write_text(json.dumps({"code_version": code_version(), "git_revision": git_revision(), "runs": rows}))


def compare(old_path: Path, new_path: Path, out: Path) -> None:
    from paper_repro.stats.paired import tost_paired
    from paper_repro.store.provenance import provenance

    old, new = (json.loads(p.read_text()) for p in (old_path, new_path))
    key = lambda r: (r["maze"], r["method"], r["seed"])  # noqa: E731
    a, b = {key(r): r for r in old["runs"]}, {key(r): r for r in new["runs"]}
    keys = sorted(a)
    assert keys == sorted(b), "the two runs cover different (maze, method, seed) sets"
    tests = {
        "success": tost_paired([a[k]["solved"] for k in keys], [b[k]["solved"] for k in keys], SUCCESS_MARGIN),
        **{
            count: tost_paired(
                [math.log(a[k][count]) for k in keys], [math.log(b[k][count]) for k in keys], math.log(RATIO_MARGIN)
            )
            for count in ("updates", "env_steps")
        },
    }
    cells = {}
    for maze in MAZES:
        for method in METHODS:
            ks = [k for k in keys if k[:2] == (maze, method)]
            cells[f"{maze}/{method}"] = {
                f"{side}_{what}": (
                    statistics.median(r[k][what] for k in ks) if what != "solved" else sum(r[k]["solved"] for k in ks) / len(ks)
                )
                for side, r in (("fused", a), ("unfused", b))
                for what in ("solved", "updates", "env_steps")
            }  # fmt: skip
    doc = {
        "what": "the unfused kernel (A53) against the fused one it replaced: paired TOSTs over 360 runs",
        "declared": {"success_margin": SUCCESS_MARGIN, "ratio_margin": RATIO_MARGIN, "alpha": ALPHA},
        "trees": {"fused": {k: old[k] for k in ("code_version", "git_revision")},
                  "unfused": {k: new[k] for k in ("code_version", "git_revision")}},
        "tests": {k: v.to_dict() for k, v in tests.items()},
        "equivalent": {k: v.equivalent for k, v in tests.items()},
        "by_maze_method": cells,
        "provenance": provenance(),
    }
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print({k: v.equivalent for k, v in tests.items()})


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the 360 runs of this source tree")
    r.add_argument("--out", type=Path, required=True)
    c = sub.add_parser("compare", help="the paired TOSTs of two trees' runs")
    c.add_argument("old", type=Path)
    c.add_argument("new", type=Path)
    c.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if args.cmd == "run":
        run(args.out)
    else:
        compare(args.old, args.new, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
