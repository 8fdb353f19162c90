"""The modelled training time (hand-computed), the matched controls' N, the superiority rule."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from paper_repro.core.config import make_config
from paper_repro.stats.cost_model import UnitCosts, counts_at, load_unit_costs, modelled_seconds
from paper_repro.store.result import RunResult
from paper_repro.study.claims import Measurement
from paper_repro.study.rules import decide

COSTS = UnitCosts(update=10.0, greedy_action=0.5, random_action=0.25, random_action_norep=0.5, env_step=0.1,
                  episode=2.0, episode_end_check={10: 8.0, 20: 40.0})  # fmt: skip


def run(method: str = "traditional", solved_episode: int | None = 2) -> RunResult:
    episodes = {"env_steps": [10, 30, 60], "updates": [0, 15, 40], "random_actions": [2, 4, 9]}
    counters = {"solved": solved_episode is not None, "solved_episode": solved_episode}
    return RunResult(make_config("10x10", method, min_episodes=1), 0, counters, episodes)


def test_modelled_seconds_by_hand() -> None:
    r = run()
    # solved at episode 2: 30 steps, 15 updates, 4 random -> 26 greedy, 2 episodes
    us = 15 * 10.0 + 26 * 0.5 + 4 * 0.25 + 30 * 0.1 + 2 * 2.0
    assert modelled_seconds(r, COSTS, "solved") == pytest.approx(us / 1e6)
    assert modelled_seconds(r, COSTS, "solved", with_eval=True) == pytest.approx((us + 2 * 8.0) / 1e6)
    # the fixed budget of min_episodes = 1: the first episode
    assert modelled_seconds(r, COSTS, "budget") == pytest.approx((8 * 0.5 + 2 * 0.25 + 10 * 0.1 + 2.0) / 1e6)
    # unsolved: the end of the run; no repetition pays its own random-action cost
    end = 40 * 10.0 + 51 * 0.5 + 9 * 0.5 + 60 * 0.1 + 3 * 2.0
    assert modelled_seconds(run("norep", None), COSTS, "solved") == pytest.approx(end / 1e6)
    assert counts_at(run(), "end") == {
        "updates": 40,
        "env_steps": 60,
        "random_actions": 9,
        "greedy_actions": 51,
        "checks": 3,
    }
    with pytest.raises(ValueError, match="point"):
        counts_at(r, "later")


def test_check_cost_of_an_unmeasured_size_scales_with_the_cells() -> None:
    assert COSTS.check(10) == 8.0 and COSTS.check(20) == 40.0
    assert COSTS.check(14) == pytest.approx(8.0 * 196 / 100)  # nearest measured size: 10


def test_committed_unit_costs_load() -> None:
    c = load_unit_costs()
    assert all(math.isfinite(v) and v > 0 for v in (c.update, c.greedy_action, c.env_step))
    assert set(c.episode_end_check) == {10, 15, 20}


@pytest.mark.parametrize(
    ("lo", "hi", "verdict"),
    [
        (-0.3, -0.1, "reproduced"),
        (0.05, 0.3, "not reproduced"),
        (-0.05, 0.08, "not reproduced"),
        (-0.3, 0.2, "inconclusive"),
    ],
)
def test_superiority_rule(lo: float, hi: float, verdict: str) -> None:
    """Adaptive faster (CI < 0); control faster, or equivalent within ±0.10: not reproduced."""
    assert decide(Measurement("ctrl.matched.10", (lo + hi) / 2, lo, hi, 10)) == verdict


def test_matched_interval_is_pooled_steps_over_updates(tmp_path) -> None:
    from paper_repro.study.context import Context
    from paper_repro.study.scales import Protocol

    protocol = Protocol(
        "t", (0,), ("6x6:3",), (1,), (("max_env_steps", 1500), ("learning_starts", 50)), 99, (7, 8)
    )
    sweep = {"results_dir": tmp_path, "workers": 1, "executor": None, "scheduler": None, "progress": False}
    ctx = Context(protocol, sweep)
    n = ctx.matched_interval("lazy", "6x6:3")
    runs = ctx.by_seed("lazy", "6x6:3", seeds=(7, 8), **ctx.method_overrides("lazy", "6x6:3"))
    steps, updates = sum(r.counters["env_steps"] for r in runs), sum(r.counters["updates"] for r in runs)
    assert n == round(steps / updates) and 2 <= n <= 6  # between C1 and C2
    assert ctx.control_arm("matched", "6x6:3") == ("traditional", {"train_every": n})
    assert ctx.control_arm("combined_fixed6", "6x6:3") == ("norep", {"train_every": 6})


def test_calibrate_costs_writes_the_committed_format(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``python -m paper_repro calibrate-costs`` (paper_repro.cost_calibration) writes what the committed
    file holds, keys and units alike, and the cost model reads it back."""
    from paper_repro.cli import main
    from paper_repro.stats.cost_model import UNIT_COSTS

    out = tmp_path / "costs.json"
    assert main(["calibrate-costs", "--units", "200", "--out", str(out)]) == 0
    doc, committed = json.loads(out.read_text()), json.loads(UNIT_COSTS.read_text())
    assert set(doc) - {"sb3"} == set(committed) - {"sb3"}
    assert doc["units"] == committed["units"] and set(doc["costs"]) == set(committed["costs"])
    assert all(v > 0 for v in doc["costs"].values())
    assert doc["repetitions"] == 200
    assert {"git_revision", "packages", "machine", "date_utc"} <= set(doc["provenance"])
    assert set(doc.get("sb3", committed["sb3"])) == set(committed["sb3"])
    assert load_unit_costs(out).update == doc["costs"]["us_per_update"]
    assert f"wrote {out}" in capsys.readouterr().out
