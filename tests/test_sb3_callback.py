"""Tests for paper_repro.integrations.sb3.LazyTrainFreq, Algorithm 1's schedule as a callback that drives SB3's
``train_freq`` / ``gradient_steps`` (skipped without Stable-Baselines3; QR-DQN without sb3-contrib;
the RL Zoo run without rl-zoo3).

Most schedule tests use ``ScriptedDQN``: SB3's DQN whose ``train()`` takes no gradient step and
reports a loss that is a fixed function of the env step, so the losses above / below T are forced
and the whole schedule is known in advance. The rule is restated here as the oracle
(``step > C3 and step % N == 0``, N = C1 if the last loss > T else C2, none yet = C1).
"""

from __future__ import annotations

import copy
import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="stable-baselines3 not installed"
)
needs_contrib = pytest.mark.skipif(
    importlib.util.find_spec("sb3_contrib") is None, reason="sb3-contrib not installed"
)
needs_zoo = pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl-zoo3 not installed")

ENV_ID = "CartPole-v1"
T = 0.5
LEARNING_STARTS = 100


def scripted_loss(step: int) -> float:
    """Above T for 150 env steps, then below for 150, and so on."""
    return 1.0 if (step // 150) % 2 == 0 else 0.1


def oracle(env_steps: range, signal: float = math.inf, c1: int = 2, c2: int = 6) -> list[int]:
    steps = []
    for step in env_steps:
        n = c1 if signal > T else c2
        if step > LEARNING_STARTS and step % n == 0:
            steps.append(step)
            signal = scripted_loss(step)
    return steps


def _torch_one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def _scripted(**kwargs: Any) -> Any:
    from stable_baselines3 import DQN

    class ScriptedDQN(DQN):
        calls: list[tuple[int, int]]

        def train(self, gradient_steps: int, batch_size: int = 100) -> None:
            self.calls.append((self.num_timesteps, gradient_steps))
            self._n_updates += gradient_steps
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            self.logger.record("train/loss", scripted_loss(self.num_timesteps))

    _torch_one_thread()
    model = ScriptedDQN(
        "MlpPolicy",
        ENV_ID,
        learning_starts=LEARNING_STARTS,
        policy_kwargs={"net_arch": [8]},
        seed=0,
        **kwargs,
    )
    model.calls = []
    return model


class _Probe:
    """A callback that records, at every rollout start, SB3's train_freq and what was logged."""

    def __new__(cls) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback

        class Probe(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.seen: list[tuple[int, int, Any, Any]] = []

            def _on_rollout_start(self) -> None:
                values = self.logger.name_to_value  # the test may look; the callback does not
                self.seen.append(
                    (
                        self.num_timesteps,
                        self.model.train_freq.frequency,
                        values.get("train/lazy_mode"),
                        values.get("train/lazy_interval"),
                    )
                )

            def _on_step(self) -> bool:
                return True

        return Probe()


@needs_sb3
def test_gradient_steps_follow_the_rule_given_forced_losses() -> None:
    from stable_baselines3.common.callbacks import CallbackList

    from paper_repro.integrations.sb3 import LazyTrainFreq

    model = _scripted(train_freq=4, gradient_steps=3)
    lazy, probe = LazyTrainFreq(T, 2, 6, keep_log=True), _Probe()
    model.learn(1_000, callback=CallbackList([lazy, probe]), log_interval=1_000_000)
    expected = oracle(range(1, 1_001))
    assert model.lazy_log["step"] == expected
    assert [step for step, _ in model.calls] == expected  # train() called exactly there...
    assert {n for _, n in model.calls} == {1}  # ...with one gradient step each time
    assert model.lazy_state["n_updates"] == model._n_updates == len(expected)
    assert set(np.diff(expected).tolist()) >= {2, 6}
    assert expected[0] == LEARNING_STARTS + 2 and max(expected) <= 1_000
    assert model.num_timesteps == 1_000  # the last rollout is cut at the budget, without training
    # train_freq was the gap to the next update; the logged mode and interval follow the loss
    for (t0, gap, mode, interval), (t1, *_) in zip(probe.seen, probe.seen[1:], strict=False):
        assert t0 + gap == t1
        if mode is not None:
            assert interval == (2 if mode == 1 else 6) and mode == int(scripted_loss(t0) > T)
    # learn() ends with the model's own schedule back
    assert (model.train_freq.frequency, model.gradient_steps) == (4, 3)


@needs_sb3
def test_a_model_saved_mid_training_resumes_the_same_schedule(tmp_path: Path) -> None:
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from paper_repro.integrations.sb3 import LazyTrainFreq, restore_schedule

    save_at = 501  # odd: never an update step (C1, C2 even), so nothing is lost at the cut
    saved: dict[str, Any] = {}

    class SaveAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == save_at:
                self.model.save(tmp_path / "mid")
                saved.update(copy.deepcopy(self.model.lazy_state))
            return True

    whole = _scripted()
    whole.learn(1_000, callback=CallbackList([LazyTrainFreq(T, keep_log=True), SaveAt()]))
    assert saved["n_updates"] > 0 and saved["signal"] < math.inf

    loaded = type(whole).load(tmp_path / "mid", env=whole.get_env())
    loaded.calls = []
    assert loaded.lazy_state == saved  # signal, mode, counters, the base schedule
    assert loaded.num_timesteps == save_at
    # a mid-training checkpoint holds the callback's train_freq; the base is in lazy_state
    assert loaded.lazy_state["base"] == {
        "train_freq": [4, "step"],
        "gradient_steps": 1,
        "target_update_interval": 10_000,
    }
    loaded.learn(1_000 - save_at, callback=LazyTrainFreq(T, keep_log=True), reset_num_timesteps=False)
    n_before = saved["n_updates"]
    assert loaded.lazy_log["step"] == whole.lazy_log["step"]
    assert [step for step, _ in loaded.calls] == whole.lazy_log["step"][n_before:]
    assert loaded.lazy_state["n_updates"] == whole.lazy_state["n_updates"]
    assert loaded.lazy_state["signal"] == whole.lazy_state["signal"]

    again = type(whole).load(tmp_path / "mid")
    restore_schedule(again)
    assert (again.train_freq.frequency, again.gradient_steps, again.target_update_interval) == (4, 1, 10_000)


@needs_sb3
def test_a_dqn_with_the_callback_is_lazydqn() -> None:
    """LazyDQN is the callback on DQN(train_freq=1, gradient_steps=1): same seed, same run."""
    from stable_baselines3 import DQN

    from paper_repro.integrations.sb3 import LazyDQN, LazyTrainFreq

    _torch_one_thread()
    kwargs: dict[str, Any] = {
        "learning_starts": 500,
        "batch_size": 32,
        "target_update_interval": 50,
        "policy_kwargs": {"net_arch": [32, 32]},
        "seed": 1,
    }
    lazy = LazyDQN("MlpPolicy", ENV_ID, threshold=0.05, **kwargs).learn(1_500)
    plain = DQN("MlpPolicy", ENV_ID, train_freq=1, gradient_steps=1, **kwargs)
    plain.learn(1_500, callback=LazyTrainFreq(0.05, keep_log=True))
    assert len(lazy.lazy_log["step"]) > 100
    assert plain.lazy_log == lazy.lazy_log
    assert plain.lazy_state["target_copies"] == len(lazy.lazy_log["step"]) // 50


ZOO_PERIODS = {"CartPole-v1": 128, "Acrobot-v1": 250, "MountainCar-v0": 300}


def _zoo_hyperparams(env_id: str) -> dict[str, Any]:
    import rl_zoo3
    import yaml

    path = Path(rl_zoo3.__file__).parent / "hyperparams" / "dqn.yml"
    params = dict(yaml.safe_load(path.read_text())[env_id])
    params.pop("n_timesteps"), params.pop("policy")
    params["policy_kwargs"] = eval(params["policy_kwargs"])  # the zoo's own reading of this field
    return params


@needs_sb3
@needs_zoo
@pytest.mark.parametrize("env_id", list(ZOO_PERIODS))
def test_the_zoo_target_period_is_translated_to_gradient_steps(
    env_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """On RL Zoo's tuned configs the target is copied every P gradient steps, P the gradient steps
    between copies in the zoo's own schedule, and SB3's env-step copy never fires."""
    import stable_baselines3.dqn.dqn as sb3_dqn
    from stable_baselines3 import DQN

    from paper_repro.integrations.sb3 import LazyTrainFreq, target_period_in_updates

    params = _zoo_hyperparams(env_id)
    period = target_period_in_updates(
        params["train_freq"], params["gradient_steps"], params["target_update_interval"]
    )
    assert period == ZOO_PERIODS[env_id]

    sb3_copies = []
    real = sb3_dqn.polyak_update
    monkeypatch.setattr(sb3_dqn, "polyak_update", lambda *a: (sb3_copies.append(1), real(*a)))
    _torch_one_thread()
    c1 = round(
        params["train_freq"]
        / (params["gradient_steps"] if params["gradient_steps"] > 0 else params["train_freq"])
    )
    params.update(learning_starts=50, seed=0)
    model = DQN("MlpPolicy", env_id, **params)
    steps = 50 + c1 * (2 * period + 20)  # two copies and a bit
    model.learn(steps, callback=LazyTrainFreq(-1.0, c1=c1, c2=3 * c1))  # T < 0: always C1
    state = model.lazy_state
    assert state["target_period"] == period
    assert state["n_updates"] == model._n_updates >= 2 * period
    assert state["target_copies"] == state["n_updates"] // period >= 2
    assert sb3_copies == []
    # the zoo's own values are back after learn()
    assert model.target_update_interval == params["target_update_interval"]
    assert (model.train_freq.frequency, model.gradient_steps) == (
        params["train_freq"],
        params["gradient_steps"],
    )


@needs_sb3
def test_target_update_keep_and_int() -> None:
    from paper_repro.integrations.sb3 import LazyTrainFreq

    model = _scripted(target_update_interval=7)
    model.learn(400, callback=LazyTrainFreq(T, target_update="keep"))
    assert model.lazy_state["target_period"] is None and model.lazy_state["target_copies"] == 0
    model = _scripted(target_update_interval=7)
    model.learn(400, callback=LazyTrainFreq(T, target_update=5))
    assert model.lazy_state["target_copies"] == model.lazy_state["n_updates"] // 5 > 0


@needs_sb3
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"threshold": None}, "needs a numeric threshold"),
        ({"threshold": float("nan")}, "NaN"),
        ({"threshold": 0.1, "c1": 0}, "c1 must be an integer >= 1"),
        ({"threshold": 0.1, "target_update": "often"}, "target_update must be"),
    ],
)
def test_bad_arguments_raise_one_clear_error(kwargs: dict[str, Any], message: str) -> None:
    from paper_repro.integrations.sb3 import LazyTrainFreq

    with pytest.raises(ValueError, match=message):
        LazyTrainFreq(**kwargs)


@needs_sb3
def test_an_algorithm_that_reports_no_loss_is_named() -> None:
    from stable_baselines3 import DQN

    from paper_repro.integrations.sb3 import LazyTrainFreq

    _torch_one_thread()
    model = DQN("MlpPolicy", ENV_ID, learning_starts=20, batch_size=8, policy_kwargs={"net_arch": [8]})
    with pytest.raises(RuntimeError, match="did not record 'train/q_loss'"):
        model.learn(60, callback=LazyTrainFreq(T, loss_key="train/q_loss"))


@needs_sb3
@needs_contrib
def test_qrdqn_follows_the_rule_with_its_own_loss() -> None:
    from sb3_contrib import QRDQN

    from paper_repro.integrations.sb3 import LazyTrainFreq

    _torch_one_thread()
    model = QRDQN(
        "MlpPolicy",
        ENV_ID,
        learning_rate=1e-3,
        learning_starts=200,
        batch_size=32,
        target_update_interval=40,
        train_freq=2,
        gradient_steps=1,
        policy_kwargs={"net_arch": [32, 32], "n_quantiles": 10},
        seed=0,
    )
    threshold = 2.5  # QR-DQN's quantile Huber loss: it starts near 2.7, dips below 2.5, then grows
    model.learn(1_200, callback=LazyTrainFreq(threshold, keep_log=True))
    log = model.lazy_log
    loss_at = dict(zip(log["step"], log["loss"], strict=True))
    signal, expected = math.inf, []
    for step in range(1, 1_201):
        n = 2 if signal > threshold else 6
        if step > 200 and step % n == 0:
            expected.append(step)
            signal = loss_at.get(step, math.nan)
    assert log["step"] == expected and len(expected) == model._n_updates > 80
    losses = np.array(log["loss"])
    assert (losses > threshold).any() and (losses <= threshold).any()
    # train_freq 2, gradient_steps 1, target every 40 env steps: 20 gradient steps
    assert model.lazy_state["target_period"] == 20
    assert model.lazy_state["target_copies"] == len(expected) // 20


ZOO_FILE = ROOT / "experiments" / "zoo" / "dqn_lazy.yml"


@needs_sb3
@needs_zoo
def test_rl_zoo_trains_with_the_lazy_callback(tmp_path: Path) -> None:
    """The README's command, shortened: ``python -m rl_zoo3.train`` with the repo's yml."""
    from stable_baselines3 import DQN

    command = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "dqn",
        "--env",
        ENV_ID,
        "-conf",
        str(ZOO_FILE),
        "-f",
        str(tmp_path),
        "--n-timesteps",
        "500",
        "--eval-freq",
        "-1",
        "--seed",
        "0",
        "--num-threads",
        "1",
        "--log-interval",
        "-2",
        "--verbose",
        "0",
        "-params",
        "learning_starts:100",
    ]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    (saved,) = tmp_path.glob(f"dqn/{ENV_ID}_*/{ENV_ID}.zip")
    model = DQN.load(saved)
    state = model.lazy_state
    assert state["target_period"] == 128  # the zoo's CartPole schedule, translated
    assert 400 // 6 <= state["n_updates"] == model._n_updates <= 400 // 2
    assert (model.train_freq.frequency, model.gradient_steps, model.target_update_interval) == (256, 128, 10)


@needs_sb3
def test_the_readmes_maze_example_trains_a_64x64_sb3_dqn_on_the_lazy_schedule(tmp_path: Path) -> None:
    """README's extension path, run as written in a fresh interpreter (so that nothing imported
    before it registers the maze env for it): SB3's DQN with a 64 x 64 net on the maze env, put on
    Algorithm 1's schedule by LazyTrainFreq. Its net is 2 -> 64 -> 64 -> 4, and its gradient steps
    start after learning_starts (C3) and come every 2 or 6 env steps (C1, C2), no more, no fewer."""
    import json
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    code = re.search(r"<!-- sb3-maze-example -->\n```python\n(.*?)```", text, re.S)
    assert code is not None, "README's maze example is gone"
    probe = (
        "\nimport json\n"
        "print(json.dumps({'layers': [list(m.weight.shape) for m in model.q_net.q_net if hasattr(m, 'weight')],"
        " 'after_c3': model.num_timesteps - model.learning_starts,"
        " 'n_updates': model.lazy_state['n_updates'], 'sb3_updates': model._n_updates}))\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(
        [sys.executable, "-c", code.group(1) + probe], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300
    )
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["layers"] == [[64, 2], [64, 64], [4, 64]]
    assert got["after_c3"] // 6 <= got["n_updates"] <= got["after_c3"] // 2 + 1
    assert got["n_updates"] == got["sb3_updates"] > 0
