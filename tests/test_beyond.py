"""A tiny end-to-end run of experiments/beyond_classic_control.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from paper_repro.experiments import load_experiment
from paper_repro.study.scales import CLASSIC_SCALES, ClassicScale

pytest.importorskip("rliable")

beyond = load_experiment("beyond_classic_control")
TINY = ClassicScale(
    (0, 1),
    (10_000,),
    ("CartPole-v1",),
    {"max_env_steps": 600, "hidden": (8, 8), "learning_starts": 100, "env.eval_every": 200,
     "env.eval_episodes": 2, "env.train_freq": 50, "env.gradient_steps": 25},
    reps=50,
    grid=5,
)  # fmt: skip


def test_tiny_end_to_end(tmp_path, monkeypatch):
    monkeypatch.setitem(CLASSIC_SCALES, "quick", TINY)
    results = tmp_path / "results"
    argv = ["--scale", "quick", "--workers", "1", "--results-dir", str(results), "--no-progress"]
    assert beyond.cli_main(beyond, argv) == 0
    record = json.loads((results / f"{beyond.NAME}.json").read_text())
    m = record["envs"]["CartPole-v1"]
    assert m["seeds"] == 2 and set(m["arms"]) == {"zoo", "lazy", "fixed"}
    # the zoo arm: rounds at steps 150, 200, ..., 600 of 25 gradient steps each
    assert m["arms"]["zoo"]["updates_mean"] == 10 * 25
    # the fixed arm: one step every N env steps after learning starts
    n = m["N"]
    assert m["arms"]["fixed"]["updates_mean"] == len([s for s in range(101, 601) if s % n == 0])
    assert m["T"] > 0 and np.isfinite(m["lazy_vs_zoo"]["time_saved"])
    assert 0 <= m["lazy_vs_zoo"]["p_improvement"] <= 1
    assert "CartPole-v1" in (results / f"{beyond.NAME}.md").read_text()
    for stem in ("beyond_curves", "beyond_survival", "beyond_final"):
        assert (results / "figures" / f"{stem}.png").stat().st_size > 0
    # a second invocation reuses the stored runs (the same numbers) and checks expectations
    expect = tmp_path / "expect.json"
    assert beyond.cli_main(beyond, [*argv, "--write-expect", str(expect)]) == 0
    assert beyond.cli_main(beyond, [*argv, "--expect", str(expect)]) == 0
    wrong = json.loads(expect.read_text())
    wrong["envs"]["CartPole-v1"]["arms"]["zoo"]["updates_mean"] = 1000
    expect.write_text(json.dumps(wrong))
    assert beyond.cli_main(beyond, [*argv, "--expect", str(expect)]) == 1
    # the sanity bar alone reuses the zoo runs (600 steps cannot reach 475: it fails, exit 1)
    n_runs = len(list((results / "runs").glob("*.npz")))
    assert beyond.cli_main(beyond, [*argv, "--sanity"]) == 1
    bar = json.loads((results / f"{beyond.NAME}.json").read_text())
    assert bar["sanity"] == {"env": "CartPole-v1", "solved": 0, "seeds": 2, "passed": False} and bar["failed"]
    assert len(list((results / "runs").glob("*.npz"))) == n_runs
    # the study again, from the stored runs: the same numbers
    assert beyond.cli_main(beyond, argv) == 0
    again = json.loads((results / f"{beyond.NAME}.json").read_text())["envs"]["CartPole-v1"]
    assert again["arms"]["lazy"]["final_return"] == m["arms"]["lazy"]["final_return"]
    assert len(list((results / "runs").glob("*.npz"))) == n_runs


def test_on_grid_is_a_step_function():
    class R:  # the two fields on_grid reads
        def __init__(self, x, y):
            self.final_state = {"eval_updates": x, "eval_return": y}

    runs = [R([0, 10, 20], [1.0, 2.0, 3.0]), R([1e-12, 5, 15], [0.0, 4.0, 5.0])]
    grid, values = beyond.on_grid(runs, "eval_updates", 4)
    assert grid.tolist() == [0.0, 5.0, 10.0, 15.0]
    # a first evaluation a rounding error after 0 still holds at 0 (not the last value)
    assert values.tolist() == [[1.0, 1.0, 2.0, 2.0], [0.0, 4.0, 4.0, 5.0]]


def test_rate_control_tiny(tmp_path, monkeypatch):
    """experiments/beyond_rate_control.py: r from the calibration lazy runs, the rate arm makes
    floor(r × learning-phase steps) updates, lazy's runs are beyond_classic_control's own."""
    rate = load_experiment("beyond_rate_control")
    monkeypatch.setitem(CLASSIC_SCALES, "quick", TINY)
    results = tmp_path / "results"
    argv = ["--scale", "quick", "--workers", "1", "--results-dir", str(results), "--no-progress",
            "--envs", "CartPole-v1"]  # fmt: skip
    assert rate.cli_main(rate, argv) == 0
    m = json.loads((results / f"{rate.NAME}.json").read_text())["envs"]["CartPole-v1"]
    assert set(m["arms"]) == {"lazy", "rate"} and m["seeds"] == 2
    assert 0 < m["rate"] <= 1
    assert m["arms"]["rate"]["updates_mean"] == int(np.floor(m["rate"] * (600 - 100)))
    assert m["reading"] in ("lazy keeps more", "lazy keeps less", "no difference detected")
    assert "CartPole-v1" in (results / f"{rate.NAME}.md").read_text()
    # the beyond experiment in the same directory reuses the calibration and lazy runs
    n_runs = len(list((results / "runs").glob("*.npz")))
    assert beyond.cli_main(beyond, argv) == 0
    assert len(list((results / "runs").glob("*.npz"))) == n_runs + 2 * 2  # only zoo and fixed are new
    lazy = json.loads((results / f"{beyond.NAME}.json").read_text())["envs"]["CartPole-v1"]["arms"]["lazy"]
    assert lazy["final_return"] == m["arms"]["lazy"]["final_return"]
