"""The SB3 study (experiments/beyond_sb3.py, paper_repro/study/sb3_runs.py) and its declarations: the zoo's
entries as read, the rate arm's schedule, the labels from intervals, and a tiny end-to-end run
(skipped without Stable-Baselines3 and rl-zoo3)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from paper_repro.agent.schedules import Rate
from paper_repro.core.sb3_config import SB3Config
from paper_repro.experiments import load_experiment
from paper_repro.store.cache import ResultStore
from paper_repro.store.result import RunResult
from paper_repro.study import transfer, verdicts
from paper_repro.study.claims import CLAIMS, SB3_COMPARISONS, sb3_claims
from paper_repro.study.rules import sb3_labels, sb3_level
from paper_repro.study.scales import SB3_SCALES

needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None or importlib.util.find_spec("rl_zoo3") is None,
    reason="stable-baselines3 / rl-zoo3 not installed",
)


# -- declarations -------------------------------------------------------------------------------
def test_the_scales_are_disjoint_and_the_claims_kept_out_of_the_papers_registry() -> None:
    for s in SB3_SCALES.values():
        assert not set(s.seeds) & set(s.calibration_seeds)
    claims = sb3_claims(SB3_SCALES["full"].envs)
    assert len(claims) == len(SB3_COMPARISONS) * len(SB3_SCALES["full"].envs)
    assert not set(claims) & set(CLAIMS)
    assert sb3_level(3) == pytest.approx(1 - 0.05 / 3)


@pytest.mark.parametrize(
    ("comp", "ci", "want"),
    [
        ("wall.lazy_vs_zoo", (-0.3, -0.1), {"direction": "decrease"}),
        ("wall.lazy_vs_zoo", (-0.3, 0.0), {"direction": "undetermined"}),  # 0 on an end: not excluded
        ("updates.lazy_vs_zoo", (0.01, 0.2), {"direction": "increase"}),
        ("final.lazy_vs_zoo", (0.1, 0.45), {"direction": "decrease"}),  # about 0.5, not 0
        ("final.lazy_vs_rate", (0.2, 0.6), {"direction": "undetermined"}),
        ("final.lazy_vs_rate", (0.55, 0.9), {"direction": "increase"}),
        ("rate_match", (-0.05, 0.08), {"direction": "undetermined", "match": "matched"}),
        ("rate_match", (-0.2, -0.12), {"direction": "decrease", "match": "not matched"}),
        ("rate_match", (-0.15, 0.02), {"direction": "undetermined", "match": "undetermined"}),
        ("rate_match", (math.nan, 0.02), {"direction": "undetermined", "match": "undetermined"}),
    ],
)
def test_labels_come_from_where_the_interval_lies(comp: str, ci: tuple[float, float], want: dict) -> None:
    claim = sb3_claims(["CartPole-v1"])[f"sb3.{comp}.CartPole-v1"]
    assert sb3_labels(claim, ci) == want


def test_match_reads_the_tolerance_band_with_its_ends() -> None:
    assert verdicts.match((-0.1, 0.1), 0.1) == "matched"
    assert verdicts.match((0.11, 0.3), 0.1) == "not matched"
    assert verdicts.match((0.46, 0.55), 0.05, target=0.5) == "matched"
    with pytest.raises(ValueError, match="tol"):
        verdicts.match((0, 1), -1)


# -- the rate arm's schedule --------------------------------------------------------------------
@needs_sb3
@pytest.mark.parametrize("rate", [1.0, 0.7675, 0.5, 0.333333, 0.245, 0.01])
@pytest.mark.parametrize("c3", [0, 7, 1000])
def test_next_rate_step_is_the_rules_next_step(rate: float, c3: int) -> None:
    from paper_repro.integrations.sb3 import next_rate_step

    rule = Rate(rate=rate, learning_starts=c3)
    steps = [s for s in range(c3 + 2000) if rule.should_train(s)]
    got, step = [], 0
    while True:
        step = next_rate_step(rule, step)
        if step >= c3 + 2000:
            break
        got.append(step)
    assert got == steps
    assert len(steps) == math.floor(rate * 1999)  # exactly floor(r k) updates by step c3 + k


@needs_sb3
def test_zoo_entries_are_read_from_the_installed_release() -> None:
    from paper_repro.study.sb3_runs import intervals, zoo_hyperparams

    cp = zoo_hyperparams("CartPole-v1")
    assert cp["n_timesteps"] == 50_000 and cp["train_freq"] == 256 and cp["gradient_steps"] == 128
    assert cp["policy_kwargs"] == {"net_arch": [256, 256]} and cp["learning_rate"] == pytest.approx(2.3e-3)
    assert intervals(cp) == (2, 6)
    assert intervals(zoo_hyperparams("Acrobot-v1")) == (1, 3)  # gradient_steps -1: one per env step
    assert intervals(zoo_hyperparams("MountainCar-v0")) == (2, 6)
    with pytest.raises(ValueError, match="no entry"):
        zoo_hyperparams("NoSuchEnv-v0")


@needs_sb3
def test_the_rate_callback_trains_at_its_rate_with_the_translated_target() -> None:
    import torch
    from stable_baselines3 import DQN

    from paper_repro.integrations.sb3 import RateTrainFreq

    torch.set_num_threads(1)
    model = DQN("MlpPolicy", "CartPole-v1", learning_starts=100, train_freq=4, gradient_steps=2,
                target_update_interval=40, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")  # fmt: skip
    cb = RateTrainFreq(0.3, keep_log=True)
    model.learn(600, callback=cb)
    rule = Rate(rate=0.3, learning_starts=100)
    assert model.lazy_log["step"] == [s for s in range(1, 601) if rule.should_train(s)]
    assert model._n_updates == math.floor(0.3 * 500)
    assert model.lazy_state["target_period"] == 20  # 40 env steps x 2 / 4
    assert model.lazy_state["target_copies"] == model._n_updates // 20
    assert (model.train_freq.frequency, model.gradient_steps) == (4, 2)  # put back


# -- the experiment's measures on made-up records ----------------------------------------------
sb3 = load_experiment("beyond_sb3")


def _rec(seed: int, arm: str, updates: int, train_s: float, returns: list[float]) -> RunResult:
    """A made-up SB3 run as sb3_runs.run records one."""
    n = len(returns)
    config = SB3Config("CartPole-v1", arm, threshold=0.5 if arm == "lazy" else None, rate=0.5 if arm == "rate" else None)
    counters = {"updates": updates, "env_steps": 1000, "learning_starts": 100, "train_s": train_s, "target_period": 10}
    evals = {"eval_step": list(np.linspace(0, 1000, n)), "eval_updates": list(np.linspace(0, updates, n)),
             "eval_train_s": list(np.linspace(0, train_s, n)), "eval_return": returns}
    episodes = {"signal": [math.nan, 2.0, 1.0, 0.5, 0.4], "end_step": [100, 300, 500, 700, 900]}
    return RunResult(config, seed, counters, episodes, evals)  # type: ignore[arg-type]  # an SB3Config


@needs_sb3
def test_measures_and_labels_of_one_env() -> None:
    rng = np.random.default_rng(0)
    runs = {
        "zoo": [_rec(s, "zoo", 900, 10.0 + rng.random(), [0, 100, 500]) for s in range(6)],
        "lazy": [_rec(s, "lazy", 450 + s, 6.0 + rng.random(), [0, 50, 300 + 10 * s]) for s in range(6)],
        "rate": [_rec(s, "rate", 455, 6.0 + rng.random(), [0, 60, 310]) for s in range(6)],
    }
    scale = SB3_SCALES["quick"]
    m = sb3.env_numbers("CartPole-v1", {"T": 0.5, "rate": 0.5, "threshold": 475.0}, runs, scale, 1)
    c = m["claims"]
    assert c["sb3.updates.lazy_vs_zoo.CartPole-v1"]["direction"] == "decrease"
    assert c["sb3.wall.lazy_vs_zoo.CartPole-v1"]["direction"] == "decrease"
    assert c["sb3.final.lazy_vs_zoo.CartPole-v1"]["direction"] == "decrease"  # lazy's returns all lower
    assert c["sb3.final.lazy_vs_zoo.CartPole-v1"]["estimate"] == 0.0
    match = c["sb3.rate_match.CartPole-v1"]
    assert match["match"] == "matched" and match["details"]["rate_ratio"] == pytest.approx(455 / 452.5)
    assert m["arms"]["zoo"]["solved"] == 6 and m["arms"]["lazy"]["solved"] == 0
    for v in c.values():  # every label is the one its interval gives
        claim = sb3_claims(["CartPole-v1"])[next(k for k in c if c[k] is v)]
        assert {k: v[k] for k in ("direction", "match") if k in v} == sb3_labels(claim, tuple(v["ci"]))
    values, censored = transfer.time_to_threshold(runs["zoo"] + runs["lazy"], "eval_train_s", 475.0)
    assert list(censored) == [False] * 6 + [True] * 6
    assert values[0] == pytest.approx(runs["zoo"][0].train_s) and values[6] == runs["lazy"][0].train_s
    grid, vals = transfer.on_grid(runs["zoo"], "eval_updates", 5)
    assert grid[-1] == 900 and vals.shape == (6, 5) and vals[0, 0] == 0 and vals[0, -1] == 500
    zoo_us = np.mean([1e6 * r.train_s / 900 for r in runs["zoo"]])
    assert m["arms"]["zoo"]["train_us_per_update"] == pytest.approx(zoo_us)
    cal = sb3._for_calibration(runs["zoo"][0], 475.0)
    assert cal.counters["solved_episode"] == 5  # solved at the last evaluation, env step 1000
    from paper_repro.study.measures import SIGNAL_COLUMN

    assert np.isnan(cal.episodes[SIGNAL_COLUMN["td_loss"]][0])


# -- a tiny end-to-end run ------------------------------------------------------------------
@needs_sb3
def test_tiny_end_to_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from dataclasses import replace

    from paper_repro.study import sb3_runs

    zoo = sb3_runs.zoo_hyperparams

    def small(env_id: str) -> dict:  # the zoo's entry with a short warm-up and rounds
        return {**zoo(env_id), "learning_starts": 100, "train_freq": 50, "gradient_steps": 25}

    monkeypatch.setattr(sb3_runs, "zoo_hyperparams", small)  # the forked workers see it too
    tiny = replace(SB3_SCALES["quick"], envs=("CartPole-v1",), n_timesteps=400, net_arch=(8, 8),
                   eval_points=2, eval_episodes=2, reps=50, n_resamples=99, grid=4)  # fmt: skip
    monkeypatch.setitem(sb3.SB3_SCALES, "quick", tiny)
    results = tmp_path / "results"
    argv = ["--scale", "quick", "--workers", "2", "--results-dir", str(results), "--no-progress"]
    assert sb3.cli_main(sb3, argv) == 0
    record = json.loads((results / "beyond_sb3.json").read_text())
    m = record["measured"]["CartPole-v1"]
    assert set(m["arms"]) == {"zoo", "lazy", "rate"} and all(a["n"] == 2 for a in m["arms"].values())
    assert m["arms"]["zoo"]["updates_mean"] == 150  # 6 rounds of 25 after step 100 (400 steps)
    store = ResultStore(results / sb3.RUNS_DIR, writable=False)
    runs = list(store.iter_results())  # the one run store: RunResults, checksummed
    assert len(runs) == 2 + 6  # calibration zoo + lazy, then 3 arms x 2 seeds
    for r in runs:  # counts beside every time; one torch thread
        e = r.final_state
        assert len(e["eval_train_s"]) == len(e["eval_updates"]) == len(e["eval_step"]) == len(e["eval_return"]) == 3
        assert r.torch_threads == 1 and e["eval_step"][-1] == r.env_steps
        assert isinstance(r.config, SB3Config) and len(r.episodes["signal"]) == len(r.episodes["end_step"])
    # seed blocks in seed order, every arm of a seed in a randomised order within its block
    assert [s for _, _, s in sb3.sweep_order(tiny.envs, tiny.seeds)] == [0, 0, 0, 1, 1, 1]
    assert record["claims_registry"] and record["provenance"]["git_revision"] is not None
    assert (results / "figures" / "beyond_sb3_curves.png").is_file()
    # --expect against itself passes; a moved number fails
    assert sb3.cli_main(sb3, [*argv, "--expect", str(results / "beyond_sb3.json")]) == 0
    record["expect"]["envs"]["CartPole-v1"]["arms"]["zoo"]["updates_mean"] = 1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(record))
    assert sb3.cli_main(sb3, [*argv, "--expect", str(bad)]) == 1
    # the stopping rule: a seed whose block is not whole is left out, and --stored-only runs nothing
    cut = next(r for r in runs if r.seed == 1 and r.config.arm == "rate")
    from paper_repro.store.cache import run_key
    from paper_repro.study.sb3_runs import sb3_code_version

    store.path_for(run_key(cut.config, cut.seed, sb3_code_version())).unlink()
    assert sb3.cli_main(sb3, [*argv, "--stored-only"]) == 0
    again = json.loads((results / "beyond_sb3.json").read_text())
    assert again["seeds"] == {"CartPole-v1": [0]} and again["seeds_declared"] == [0, 1]
    assert len(list(store.iter_results())) == 7
    # an env without stored calibration runs is left out under --stored-only, and nothing runs
    assert sb3.cli_main(sb3, [*argv, "--stored-only", "--envs", "CartPole-v1,Acrobot-v1"]) == 0
    again = json.loads((results / "beyond_sb3.json").read_text())
    assert again["not_run"] == ["Acrobot-v1"] and list(again["measured"]) == ["CartPole-v1"]
    assert len(list(store.iter_results())) == 7


def test_a_maze_only_scale_is_one_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        sb3.cli_main(sb3, ["--scale", "powered", "--results-dir", str(tmp_path)])
    assert e.value.code == 2 and "the SB3 study has the scales full, quick" in capsys.readouterr().err


def test_the_report_block_shows_every_label_with_its_interval(tmp_path: Path) -> None:
    from paper_repro.report.blocks import block_beyond_sb3, render

    assert "is not committed yet" in block_beyond_sb3(tmp_path)
    claims = {
        f"sb3.{comp}.CartPole-v1": {"estimate": 0.5 if comp.startswith("final") else -0.4,
                                    "ci": [0.3, 0.7] if comp.startswith("final") else [-0.5, -0.3],
                                    "level": 1 - 0.05 / 3, "direction": "undetermined" if comp.startswith("final") else "decrease",
                                    **({"match": "not matched"} if comp == "rate_match" else {})}
        for comp in SB3_COMPARISONS
    }  # fmt: skip
    arms = {a: {"updates_mean": u} for a, u in (("zoo", 24704), ("lazy", 10920), ("rate", 10116))}
    record = {"seeds": {"CartPole-v1": [0, 1, 2]}, "not_run": ["Acrobot-v1"], "claims_registry": "abc",
              "measured": {"CartPole-v1": {"arms": arms, "claims": claims}}, "provenance": {}}  # fmt: skip
    (tmp_path / "expectations").mkdir()
    (tmp_path / "expectations" / "beyond_sb3_full.json").write_text(json.dumps(record))
    text = render(tmp_path, "beyond-sb3")
    row = next(line for line in text.splitlines() if line.startswith("| CartPole-v1"))
    assert "| 24704 / 10920 / 10116 |" in row and row.count("decrease") == 4 and row.count("undetermined") == 2
    assert "-40 [-50, -30] % decrease, not matched" in row and "0.50 [0.30, 0.70] undetermined" in row
    assert "98.33 % level" in text and "CartPole-v1 3" in text and "Acrobot-v1." in text


def test_the_report_block_lists_the_labels_that_change_with_the_level(tmp_path: Path) -> None:
    from paper_repro.report.blocks import render

    def record(level: float, direction: str) -> dict[str, Any]:
        c = {"estimate": -0.1, "ci": [-0.2, 0.01], "level": level, "direction": direction}
        m = {"arms": {"zoo": {"updates_mean": 10}}, "claims": {"sb3.updates.lazy_vs_zoo.CartPole-v1": c}}
        return {"seeds": {"CartPole-v1": [0]}, "measured": {"CartPole-v1": m}, "provenance": {}}

    (tmp_path / "expectations").mkdir()
    for name, level, direction in (("full", 1 - 0.05 / 4, "undetermined"), ("full_3envs", 1 - 0.05 / 3, "decrease")):
        (tmp_path / "expectations" / f"beyond_sb3_{name}.json").write_text(json.dumps(record(level, direction)))
    text = render(tmp_path, "beyond-sb3")
    assert "At the three-env level (98.33 %" in text
    assert "every label of those envs is the same except: `sb3.updates.lazy_vs_zoo.CartPole-v1` direction decrease → undetermined." in text
    # at one level there is nothing to compare
    (tmp_path / "expectations" / "beyond_sb3_full.json").write_text(json.dumps(record(1 - 0.05 / 3, "decrease")))
    assert "three-env level" not in render(tmp_path, "beyond-sb3")
