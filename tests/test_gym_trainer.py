"""The generic Gymnasium loop: counts against hand-computed values, determinism,
repetition removal rejected, the zoo's transcribed values."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from paper_repro.agent.trainer import train
from paper_repro.cli import main
from paper_repro.core.config import (
    ConfigError,
    DQNConfig,
    EnvConfig,
    GymConfig,
    TrainConfig,
    check_seed,
    config_from_dict,
    config_hash,
    make_config,
    make_env_config,
)
from paper_repro.core.zoo import ZOO_DQN
from paper_repro.study.runner import RunSpec

SMALL = {"hidden": (16, 16), "max_env_steps": 400, "learning_starts": 100, "env.eval_every": 200,
         "env.eval_episodes": 2}  # fmt: skip


def _run(method: str = "traditional", seed: int = 0, **overrides):
    return train(make_env_config("CartPole-v1", method, **{**SMALL, **overrides}), seed)


def test_zoo_schedule_counts():
    # trains at env steps 128, 192, ..., 384 (a multiple of 64 and > 100): 5 rounds of 3 steps
    r = _run(**{"env.train_freq": 64, "env.gradient_steps": 3})
    assert r.counters["env_steps"] == 400
    assert r.counters["updates"] == 5 * 3
    assert r.counters["eval_checks"] == 3  # steps 0, 200, 400
    assert r.final_state["eval_step"] == [0, 200, 400]
    assert r.final_state["eval_updates"] == [0, 6, 15]
    assert sum(r.episodes["steps"]) == 400
    assert r.episodes["env_steps"][-1] == 400
    # every action before learning_starts is random (SB3); each action is random or greedy
    assert r.counters["random_actions"] + r.counters["greedy_forwards"] == 400
    assert r.counters["random_actions"] >= 100


def test_lazy_counts_follow_algorithm_1():
    # T = 0: the TD loss is always above it, so one update every C1 = 2 steps after step 100
    assert _run("lazy", **{"lazy.threshold": 0.0}).counters["updates"] == len(range(102, 401, 2))
    # T huge: C1 until the first update (no signal yet = the high side), then every C2 = 6
    r = _run("lazy", **{"lazy.threshold": 1e9})
    assert r.counters["updates"] == 1 + len(range(108, 401, 6))


def test_rate_control_counts():
    # A51: 0.6 updates per env step after step 100, one gradient step at a time: floor(0.6 * 300)
    r = _run(**{"env.train_rate": 0.6, "env.gradient_steps": 8})
    assert r.counters["updates"] == 180
    assert r.final_state["eval_updates"] == [0, 60, 180]  # floor(0.6 * 100) by step 200
    with pytest.raises(ConfigError, match=r"env\.train_rate must be in \[0, 1\]"):
        make_env_config("CartPole-v1", **{"env.train_rate": 1.5})


def test_deterministic_with_a_seed():
    a, b, c = _run(seed=3), _run(seed=3), _run(seed=4)
    assert a.final_state["eval_return"] == b.final_state["eval_return"]
    assert a.episodes["return"] == b.episodes["return"] and a.episodes["loss"] == b.episodes["loss"]
    assert a.final_state["eval_net"] == b.final_state["eval_net"]
    assert a.episodes["return"] != c.episodes["return"]


def test_norep_rejected_in_one_line(capsys):
    for method in ("norep", "combined"):
        assert main(["train", "--env", "CartPole-v1", "--method", method]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "transition model" in err
    with pytest.raises(ConfigError, match="transition model"):
        make_env_config("CartPole-v1", "norep")


def test_unsupported_env_rejected(capsys):
    assert main(["train", "--env", "FrozenLake-v1"]) == 2  # Discrete observation space
    assert "Box observation" in capsys.readouterr().err


def test_cli_json(capsys):
    argv = ["train", "--env", "CartPole-v1", "--method", "lazy", "--seed", "0", "--json"]
    argv += ["--set", "max_env_steps=300", "--set", "hidden=[8]", "--set", "env.eval_episodes=1"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["env"] == "CartPole-v1" and s["method"] == "lazy" and s["env_steps"] == 300
    assert s["reward_threshold"] == 475.0


def test_zoo_config_fields():
    c = make_env_config("CartPole-v1")
    assert c.env == EnvConfig(id="CartPole-v1")
    assert (c.max_env_steps, c.learning_rate, c.batch_size, c.memory_size, c.learning_starts, c.gamma) == (
        50_000, 2.3e-3, 64, 100_000, 1000, 0.99)  # fmt: skip
    assert (c.env.train_freq, c.env.gradient_steps, c.env.target_update_interval) == (256, 128, 10)
    assert (c.hidden, c.optimizer, c.init, c.random_before_learning) == ((256, 256), "adam", "torch", True)
    a = make_env_config("Acrobot-v1")
    assert (a.env.train_freq, a.env.gradient_steps, a.learning_starts, a.env.exploration_final_eps) == (4, 4, 0, 0.1)
    m = make_env_config("MountainCar-v0", "lazy")
    assert (m.max_env_steps, m.gamma, m.memory_size, m.env.target_update_interval) == (120_000, 0.98, 10_000, 600)
    # A40: C1 = train_freq / gradient_steps (the zoo's replay ratio), C2 = 3 C1 (the paper's 6 / 2)
    for env_id, zoo in ZOO_DQN.items():
        assert zoo["lazy.c1"] == max(1, round(zoo["env.train_freq"] / zoo["env.gradient_steps"])), env_id
        assert zoo["lazy.c2"] == 3 * zoo["lazy.c1"], env_id


def test_linear_epsilon_schedule():
    e = EnvConfig(exploration_initial_eps=1.0, exploration_final_eps=0.04, exploration_fraction=0.16)
    assert e.epsilon(0, 50_000) == 1.0
    assert e.epsilon(4000, 50_000) == pytest.approx(1.0 - 0.5 * 0.96)
    assert e.epsilon(8000, 50_000) == pytest.approx(0.04)
    assert e.epsilon(40_000, 50_000) == pytest.approx(0.04)


def test_env_config_round_trip():
    c = make_env_config("Acrobot-v1", "lazy", **{"env.eval_every": 500})
    assert isinstance(c, GymConfig)
    assert GymConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    assert config_from_dict(json.loads(json.dumps(c.to_dict()))) == c
    maze = make_config("10x10", "lazy")
    assert config_from_dict(json.loads(json.dumps(maze.to_dict()))) == maze
    assert "env" not in maze.to_dict()
    with pytest.raises(ConfigError, match=r"env\.eval_every"):
        make_env_config("CartPole-v1", **{"env.eval_every": 0})


def test_maze_config_hash_unchanged_by_the_split():
    # config_hash(config, seed, "") of maze configs as they were when TrainConfig also held `env`
    assert config_hash(make_config("10x10"), 0) == "6596cd0e44f642f1f7f3"
    cost = make_config("10x10", "lazy", max_cost=100.0, cost_weights=(1.0, 2.0, 0.0, 0.0))
    assert config_hash(cost, 0) == "459c6062112d66ede8bd"
    fid = {"optimizer": "tf1_rmsprop", "loss": "morvan", "target_update_unit": "env_steps", "hidden": [16, 8]}
    assert config_hash(make_config("10x10", "combined", **fid), 0) == "d62b017e4e4c8c65fe2a"


#: The maze's own fields: none is a field of a Gymnasium task (its loop reads none of them).
MAZE_ONLY = ("maze", "epsilon", "train_every", "train_rate", "loss", "target_update", "target_update_unit",
             "exploring_starts", "norep_rule", "solved_k", "check_every", "max_episodes", "stop_when_solved",
             "min_episodes", "record_policy_every", "max_cost", "cost_weights")  # fmt: skip


def test_a_field_that_does_not_apply_cannot_be_set():
    gym_fields = set(make_env_config("CartPole-v1").to_dict())
    assert gym_fields.isdisjoint(MAZE_ONLY) and "env" in gym_fields
    maze_fields = set(make_config("10x10").to_dict()) | {"train_rate", "max_cost", "cost_weights"}
    assert set(MAZE_ONLY) <= maze_fields and "env" not in maze_fields
    assert gym_fields - {"env"} <= maze_fields  # the rest is the shared DQNConfig
    for name in MAZE_ONLY:
        kw = {name: getattr(make_config("10x10"), name)}
        for build in (functools.partial(make_env_config, "CartPole-v1", **kw), functools.partial(GymConfig, **kw)):
            with pytest.raises(ConfigError, match=rf"^{name} does not apply to a Gymnasium task") as e:
                build()
            assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"^env does not apply to the maze"):
        TrainConfig(env=EnvConfig())
    with pytest.raises(ConfigError, match=r"^env\.train_freq does not apply to the maze"):
        make_config("10x10").replace(**{"env.train_freq": 4})
    with pytest.raises(ConfigError, match=r"^maze\.size does not apply to a Gymnasium task"):
        make_env_config("CartPole-v1", **{"maze.size": 5})
    with pytest.raises(ConfigError, match=r"^epsilon does not apply to a Gymnasium task"):
        GymConfig.from_dict({**make_env_config("CartPole-v1").to_dict(), "epsilon": 0.1})
    with pytest.raises(ConfigError, match="unknown config key 'nope'"):
        make_env_config("CartPole-v1", nope=1)
    with pytest.raises(ConfigError, match="shared base"):
        DQNConfig()
    with pytest.raises(ConfigError, match="net_diff signal needs the maze"):
        make_env_config("CartPole-v1", "lazy", **{"lazy.signal": "net_diff"})


def test_one_seed_check_everywhere():
    assert check_seed(np.int64(3)) == 3 and type(check_seed(np.int64(3))) is int
    for bad in (-1, True, 1.0, "1", None):
        with pytest.raises(ConfigError, match=r"^seed must be an integer >= 0"):
            check_seed(bad)
    with pytest.raises(ConfigError, match=r"^seed must be an integer >= 0"):
        train(make_env_config("CartPole-v1", **SMALL), -1)
    with pytest.raises(ConfigError, match=r"^seed must be an integer >= 0"):
        train(make_config("5x5:2", max_env_steps=10), True)
    assert RunSpec(make_env_config("CartPole-v1"), np.int64(2)).seed == 2


def test_solved_is_first_eval_at_threshold():
    r = _run(**{"env.reward_threshold": 9.0})  # a random CartPole policy lasts about 9-10 steps
    returns = np.array(r.final_state["eval_return"])
    first = int(np.argmax(returns >= 9.0))
    assert r.counters["solved"] is bool(returns.max() >= 9.0)
    if r.counters["solved"]:
        assert r.counters["solved_step"] == r.final_state["eval_step"][first]
