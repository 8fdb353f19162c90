"""Tests for paper_repro.integrations.sb3.LazyDQN: Algorithm 1's schedule inside SB3's loop, audited from its log,
and learning on CartPole-v1 (skipped if Stable-Baselines3 is not installed). The callback it is
built on, ``LazyTrainFreq``, has its own tests in ``test_sb3_callback.py``.

The rule is restated here from Algorithm 1 (``step > C3 and step % N == 0``, N = C1 if loss > T
else C2, no loss yet = high side) as the oracle, independent of ``schedules.Lazy`` which LazyDQN
calls. The CartPole run takes about 6 s on one core (5,000 env steps, ~1,000 gradient steps).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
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

ENV_ID = "CartPole-v1"
BUDGET = 5_000  # env steps; ~5 s on one core
SEED = 0
EVAL_SEED = 10_000  # evaluation episodes i = 0..9 reset with seed EVAL_SEED + i
# T near the median Huber loss of pilot runs, so that the run spends time on both sides of it
# (seed 0 with T = 0.2: median 0.17, 43 % of the updates above T).
THRESHOLD = 0.2
KWARGS: dict[str, Any] = {
    "learning_rate": 1e-3,
    "batch_size": 64,
    "buffer_size": BUDGET,
    "learning_starts": 1_000,  # C3
    # gradient steps (register A52): about the 250 env steps this test used when LazyDQN counted env
    # steps (~2.6 env steps per update); 250 gradient steps copy the target twice in the run and the
    # greedy return stays below random's.
    "target_update_interval": 100,
    "exploration_fraction": 0.2,
    "exploration_final_eps": 0.04,
    "policy_kwargs": {"net_arch": [64, 64]},
}


def algorithm1_train_steps(
    log: dict[str, list[Any]],
    env_steps: range,
    threshold: float,
    learning_starts: int = KWARGS["learning_starts"],
    c1: int = 2,
    c2: int = 6,
    signal: float = math.inf,
) -> list[int]:
    """The env steps Algorithm 1 trains at among ``env_steps``, given the losses the run logged at
    its updates and the signal before the first of those steps (none yet: ``inf``)."""
    loss_at = dict(zip(log["step"], log["loss"], strict=True))
    steps = []
    for step in env_steps:
        n = c1 if signal > threshold else c2
        if step > learning_starts and step % n == 0:
            steps.append(step)
            if step not in loss_at:  # the run did not train where the rule says; the lists differ
                break
            signal = loss_at[step]
    return steps


def _model(seed: int = SEED, **overrides: Any) -> Any:
    import torch

    from paper_repro.integrations.sb3 import LazyDQN

    torch.set_num_threads(1)
    kwargs = {**KWARGS, **overrides}
    return LazyDQN(
        "MlpPolicy", ENV_ID, threshold=kwargs.pop("threshold", THRESHOLD), c1=2, c2=6, seed=seed, **kwargs
    )


def _mean_return(act: Any, episodes: int = 10) -> float:
    import gymnasium as gym

    env = gym.make(ENV_ID)
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


@pytest.fixture(scope="module")
def trained() -> Any:
    return _model().learn(total_timesteps=BUDGET)


@needs_sb3
def test_gradient_steps_follow_algorithm1_given_the_logged_losses(trained: Any) -> None:
    log = trained.lazy_log
    expected = algorithm1_train_steps(log, range(1, BUDGET + 1), THRESHOLD)
    assert log["step"] == expected
    assert len(log["loss"]) == len(expected) == trained._n_updates
    assert trained.lazy_state["signal"] == log["loss"][-1]
    # the run exercised both sides of T, and so both intervals
    losses = np.array(log["loss"])
    assert (losses > THRESHOLD).any() and (losses <= THRESHOLD).any()
    gaps = set(np.diff(log["step"]).tolist())
    assert {2, 6} <= gaps
    assert log["step"][0] == KWARGS["learning_starts"] + 2  # no loss yet: the high side, C1


@needs_sb3
def test_it_learns_beyond_a_random_policy(trained: Any) -> None:
    rng = np.random.default_rng(SEED)
    random_return = _mean_return(lambda obs: int(rng.integers(2)))
    lazy_return = _mean_return(lambda obs: int(trained.predict(obs, deterministic=True)[0]))
    assert lazy_return > random_return, (lazy_return, random_return)


@needs_sb3
def test_the_next_update_step_agrees_with_algorithm1_on_a_grid() -> None:
    """``next_update_step`` (which sets the callback's ``train_freq``) is the first step after the
    current one at which the paper's rule trains, for signals below, at and above T, before and
    after C3."""
    from paper_repro.agent.schedules import Lazy
    from paper_repro.integrations.sb3 import next_update_step

    for learning_starts in (0, 64, 65):
        for threshold in (0.1, 0.2, 0.3):
            schedule = Lazy(learning_starts=learning_starts, threshold=threshold, c1=2, c2=6)
            for signal in (0.0, 0.1, 0.2, 0.3, math.inf):
                n = 2 if signal > threshold else 6
                for step in range(0, 90):
                    expected = next(s for s in range(step + 1, 200) if s > learning_starts and s % n == 0)
                    assert next_update_step(schedule, step, signal) == expected, (schedule, signal, step)


@needs_sb3
def test_same_seed_same_schedule() -> None:
    a = _model(seed=3).learn(total_timesteps=1_600).lazy_log
    b = _model(seed=3).learn(total_timesteps=1_600).lazy_log
    assert len(a["step"]) > 100 and a == b


@needs_sb3
def test_save_load_keeps_the_schedule_and_its_state(trained: Any, tmp_path: Path) -> None:
    from paper_repro.integrations.sb3 import LazyDQN

    trained.save(tmp_path / "lazy")
    import gymnasium as gym

    loaded = LazyDQN.load(tmp_path / "lazy", env=gym.make(ENV_ID))
    assert (loaded.threshold, loaded.c1, loaded.c2) == (THRESHOLD, 2, 6)
    assert loaded.lazy_log == trained.lazy_log and loaded.lazy_state == trained.lazy_state
    loaded.learn(total_timesteps=300, reset_num_timesteps=False)
    n = len(trained.lazy_log["step"])
    assert loaded.lazy_log["step"][:n] == trained.lazy_log["step"]
    new = {key: values[n:] for key, values in loaded.lazy_log.items()}
    # the continued run follows the rule from the restored signal
    steps = range(BUDGET + 1, BUDGET + 301)
    assert new["step"] == algorithm1_train_steps(new, steps, THRESHOLD, signal=trained.lazy_state["signal"]) != []


@needs_sb3
@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"train_freq": 4}, "does not take train_freq"),
        ({"gradient_steps": 2}, "does not take gradient_steps"),
        ({"threshold": None}, "needs a numeric threshold"),
        ({"threshold": float("nan")}, "NaN"),
        ({"c1": 0}, "c1 must be an integer >= 1"),
        ({"c2": 2.5}, "c2 must be an integer >= 1"),
    ],
)
def test_bad_arguments_raise_one_clear_error(overrides: dict[str, Any], message: str) -> None:
    from paper_repro.integrations.sb3 import LazyDQN

    kwargs = {"threshold": 0.1, **overrides}
    with pytest.raises(ValueError, match=message):
        LazyDQN("MlpPolicy", ENV_ID, **kwargs)


@needs_sb3
def test_more_than_one_env_is_refused() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    from paper_repro.integrations.sb3 import LazyDQN

    model = LazyDQN("MlpPolicy", make_vec_env(ENV_ID, n_envs=2, seed=0), threshold=0.1)
    with pytest.raises(ValueError, match="n_envs=2"):
        model.learn(total_timesteps=10)


def test_without_sb3_the_import_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # makes `import stable_baselines3` fail
    monkeypatch.delitem(sys.modules, "paper_repro.integrations.sb3", raising=False)
    with pytest.raises(ImportError, match=r"pip install 'paper_repro\[sb3\]'"):
        importlib.import_module("paper_repro.integrations.sb3")


def test_the_core_does_not_import_sb3() -> None:
    code = (
        "import sys, paper_repro, paper_repro.agent.schedules, paper_repro.core.config; "
        "print('stable_baselines3' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "False"
