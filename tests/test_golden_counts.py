"""The counts of a handful of short runs (every method on every maze, and the fidelity options),
checked bit for bit against ``expectations/golden_counts.json``: a maze run computes the same
numbers on every CPU (``paper_repro.agent.qnet``'s fixed-order, unfused arithmetic), whichever BLAS
kernel or SIMD width the machine has. ``final_weights_sha256`` hashes the final network's float64
bytes, so a difference in the last bit of any weight fails the test.

Regenerate (only for a deliberate change of what a run computes, with a note in REPRODUCE.md):
``python tests/test_golden_counts.py --write``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from paper_repro.agent.trainer import train
from paper_repro.core.config import METHODS, make_config

GOLDEN = Path(__file__).resolve().parents[1] / "expectations" / "golden_counts.json"
MAZES = ("10x10", "15x15", "20x20")
BUDGET = {"max_env_steps": 4000, "stop_when_solved": False, "max_episodes": 10**6}
#: Options beyond the paper's defaults, each on 10x10 with the combined method.
FIDELITY: dict[str, dict[str, Any]] = {
    "adam_net_diff": {"optimizer": "adam", "lazy.signal": "net_diff"},
    "tf1_morvan_skip_store": {
        "optimizer": "tf1_rmsprop", "loss": "morvan", "norep_rule": "skip_store", "check_every": 50,
        "target_update_unit": "env_steps",
    },
}  # fmt: skip
COUNTERS = (
    "env_steps", "updates", "episodes", "random_actions", "greedy_forwards", "repetitions_back",
    "repetitions_stay", "resamples_rejected", "skipped_stores", "eval_checks", "final_path_length",
    "solved", "solved_step", "solved_updates",
)  # fmt: skip
SEED = 0


def _cases() -> dict[str, tuple[str, str, dict[str, Any]]]:
    cases = {f"{maze}/{method}": (maze, method, {}) for maze in MAZES for method in METHODS}
    cases.update({f"10x10/combined/{name}": ("10x10", "combined", kw) for name, kw in FIDELITY.items()})
    return cases


def golden_record(maze: str, method: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """What the golden file holds for one run: its counters and its final weights' hash."""
    result = train(make_config(maze, method, **BUDGET, **overrides), SEED)
    record = {k: result.counters.get(k) for k in COUNTERS}
    weights = np.asarray(result.final_state["eval_net"], dtype=np.float64)
    record["final_weights_sha256"] = hashlib.sha256(weights.tobytes()).hexdigest()
    record["loss_sum"] = float(np.nansum(result.episodes["loss"])).hex()  # exact, as a hex float
    return record


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("case", sorted(_cases()))
def test_golden_counts_bit_for_bit(case: str, golden: dict[str, Any]) -> None:
    maze, method, overrides = _cases()[case]
    assert golden_record(maze, method, overrides) == golden["runs"][case]


def test_golden_file_covers_every_method_and_maze(golden: dict[str, Any]) -> None:
    assert set(golden["runs"]) == set(_cases())
    assert golden["budget"] == BUDGET and golden["seed"] == SEED
    assert all(r["updates"] > 0 and r["env_steps"] == BUDGET["max_env_steps"] for r in golden["runs"].values())


def write() -> None:
    from paper_repro.store.provenance import code_version

    runs = {case: golden_record(*args) for case, args in sorted(_cases().items())}
    payload = {"what": __doc__.split("\n\n")[0], "seed": SEED, "budget": BUDGET, "code_version": code_version(), "runs": runs}
    GOLDEN.write_text(json.dumps(payload, indent=1) + "\n")
    print(f"wrote {GOLDEN} ({len(runs)} runs)")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_golden_counts.py --write")
    write()
