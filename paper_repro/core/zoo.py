"""RL Baselines3 Zoo's tuned DQN entries for the classic-control tasks, transcribed.

Source: RL Baselines3 Zoo 2.9.2, ``rl_zoo3/hyperparams/dqn.yml`` (``pip download --no-deps
rl-zoo3==2.9.2``), copied by hand: the table is not read at run time, so the core does not need
rl-zoo3. ``config.make_env_config`` lays an entry over a :class:`~paper_repro.core.config.GymConfig`.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ZOO_DQN", "ZOO_SOURCE"]

#: Where the zoo's values come from (cited by the fields of ``config.EnvConfig``).
ZOO_SOURCE = "RL Baselines3 Zoo 2.9.2, rl_zoo3/hyperparams/dqn.yml (transcribed)"

#: The zoo's tuned DQN entries (ZOO_SOURCE): the zoo key -> our field (``env.*`` =
#: ``config.EnvConfig``). Every entry: policy 'MlpPolicy', policy_kwargs "dict(net_arch=[256, 256])"
#: -> hidden (256, 256). ``n_timesteps`` -> max_env_steps, ``buffer_size`` -> memory_size.
#: Acrobot-v1's ``gradient_steps: -1`` is written out as its train_freq (SB3: -1 = as many gradient
#: steps as env steps collected). ``lazy.c1`` / ``lazy.c2`` are not the zoo's: A40 maps them to the
#: zoo's ratio gradient_steps / train_freq.
ZOO_DQN: dict[str, dict[str, Any]] = {
    "CartPole-v1": {
        "max_env_steps": 50_000, "learning_rate": 2.3e-3, "batch_size": 64, "memory_size": 100_000,
        "learning_starts": 1000, "gamma": 0.99, "env.target_update_interval": 10, "env.train_freq": 256,
        "env.gradient_steps": 128, "env.exploration_fraction": 0.16, "env.exploration_final_eps": 0.04,
        "env.eval_every": 1000, "lazy.c1": 2, "lazy.c2": 6,
    },
    "Acrobot-v1": {
        "max_env_steps": 100_000, "learning_rate": 6.3e-4, "batch_size": 128, "memory_size": 50_000,
        "learning_starts": 0, "gamma": 0.99, "env.target_update_interval": 250, "env.train_freq": 4,
        "env.gradient_steps": 4, "env.exploration_fraction": 0.12, "env.exploration_final_eps": 0.1,
        "env.eval_every": 2000, "lazy.c1": 1, "lazy.c2": 3,
    },
    "MountainCar-v0": {
        "max_env_steps": 120_000, "learning_rate": 4e-3, "batch_size": 128, "memory_size": 10_000,
        "learning_starts": 1000, "gamma": 0.98, "env.target_update_interval": 600, "env.train_freq": 16,
        "env.gradient_steps": 8, "env.exploration_fraction": 0.2, "env.exploration_final_eps": 0.07,
        "env.eval_every": 2400, "lazy.c1": 2, "lazy.c2": 6,
    },
}  # fmt: skip
