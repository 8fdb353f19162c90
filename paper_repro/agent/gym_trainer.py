"""Algorithm 3 on any Gymnasium env with a ``Box`` observation and a ``Discrete`` action space.

A Gymnasium env is a Python object, so its episode loop cannot live in the maze's compiled kernel
(``trainer.run_episodes``). :func:`train_gym` is that loop in plain Python, top to bottom, and it
calls the SAME compiled pieces the maze kernel calls: ``qnet.greedy_action`` (the greedy action),
``replay.store`` / ``replay.sample`` (memory D), ``schedules.should_train`` on the schedule
``schedules.from_config`` builds (when to learn) and ``qnet.dqn_update`` (the gradient step). There
is no second copy of the numerics. It imports nothing of ``trainer`` (which dispatches here):
the shared pieces are warmed by ``paper_repro.agent.warm``.

What differs from the maze, each as SB3's DQN does it (the zoo's protocol):

- ε falls linearly from ``env.exploration_initial_eps`` to ``env.exploration_final_eps`` over
  ``env.exploration_fraction`` of the budget (:meth:`~paper_repro.core.config.EnvConfig.epsilon`); before
  ``learning_starts`` env steps every action is random (``random_before_learning``).
- The target net is copied every ``env.target_update_interval`` ENV steps.
- ``traditional`` is the zoo's schedule: every ``env.train_freq`` env steps (once more than
  ``learning_starts`` are stored), ``env.gradient_steps`` gradient steps. ``lazy`` is Algorithm 1:
  one gradient step every C1 env steps while the latest TD loss is above T, every C2 at or below
  (A40 maps C1 / C2 to the zoo's ratio). A matched fixed-N arm is ``traditional`` with
  ``env.train_freq = N`` and ``env.gradient_steps = 1``; the rate-matched arm (A51) is
  ``traditional`` with ``env.train_rate`` = r in (0, 1]: one gradient step whenever floor(r k)
  grows, k env steps after ``learning_starts`` (``schedules.Rate``), whatever ``train_freq`` says.
- Evaluation: at step 0 and every ``env.eval_every`` env steps, the greedy policy's
  mean return over ``env.eval_episodes`` episodes on its own env, seeded from the run's seed, off
  the training clock. ``solved`` = the first evaluation whose mean return reaches the threshold
  (``env.reward_threshold``, else the spec's); the maze's path check does not apply.
- Repetition removal (§3.2) needs a transition model, so ``norep`` / ``combined`` are rejected
  when the config is built (``GymConfig.__post_init__``), as is the maze's ``net_diff`` signal.

Streams: ``SeedSequence(seed).spawn(5)``: env resets, ε coin and random actions, mini-batch
indices, network init (the first four are ``trainer.seed_streams``'), and the eval env.
The loss is the package's mean squared TD error with Adam (A41: SB3 uses Huber and clips the
gradient norm at 10).
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from paper_repro.agent import qnet, replay, schedules
from paper_repro.agent.warm import warm_shared
from paper_repro.core.config import ConfigError, GymConfig, check_seed
from paper_repro.store.result import RunResult

__all__ = ["EVAL_FIELDS", "evaluate_policy", "make_env", "reward_threshold", "train_gym"]

#: The evaluation curve a gym run records in ``final_state`` (one entry per evaluation).
EVAL_FIELDS: tuple[str, ...] = ("eval_step", "eval_updates", "eval_wall_s", "eval_return")
#: A Gymnasium run's per-episode records: the maze's (``result.EPISODE_FIELDS``) without the solved
#: check's path and signals.
GYM_EPISODE_FIELDS: tuple[str, ...] = ("steps", "return", "loss", "updates", "env_steps", "random_actions")


def make_env(env_id: str) -> gym.Env:
    """``gymnasium.make(env_id)``, checked: a ``Box`` observation and a ``Discrete`` action space."""
    try:
        env = gym.make(env_id)
    except gym.error.Error as e:
        raise ConfigError(f"unknown Gymnasium env {env_id!r}: {e}") from None
    if not isinstance(env.observation_space, gym.spaces.Box) or len(env.observation_space.shape) != 1:
        raise ConfigError(f"{env_id} needs a 1-D Box observation space, has {env.observation_space}")
    if not isinstance(env.action_space, gym.spaces.Discrete):
        raise ConfigError(f"{env_id} needs a Discrete action space, has {env.action_space}")
    return env


def reward_threshold(config: GymConfig) -> float:
    """The solved level: ``env.reward_threshold`` if set, else the env spec's (A42)."""
    if config.env.reward_threshold is not None:
        return float(config.env.reward_threshold)
    t = gym.spec(config.env.id).reward_threshold
    if t is None:
        raise ConfigError(f"{config.env.id} has no reward_threshold in its spec; set env.reward_threshold")
    return float(t)


def evaluate_policy(env: gym.Env, net: np.ndarray, sizes: np.ndarray, episodes: int, buf: np.ndarray) -> float:
    """Mean undiscounted return of the greedy policy of ``net`` over ``episodes`` episodes of
    ``env`` (already seeded: each reset continues its generator)."""
    total = 0.0
    for _ in range(episodes):
        obs, _ = env.reset()
        done = False
        while not done:
            action = int(qnet.greedy_action(net, sizes, np.asarray(obs, dtype=np.float64), buf))
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
    return total / episodes


def _gradient_steps(c: GymConfig, schedule: schedules.EveryN | schedules.Lazy | schedules.Rate) -> int:
    """Gradient steps per training event: the zoo's ``env.gradient_steps`` on its every-N
    schedule, one on Algorithm 1's and on the fixed rate's."""
    return c.env.gradient_steps if type(schedule) is schedules.EveryN else 1


def train_gym(config: GymConfig, seed: int) -> RunResult:
    """Train one DQN run on ``config.env`` for ``config.max_env_steps`` env steps (Algorithm 3)."""
    if not isinstance(config, GymConfig):
        raise ConfigError("train_gym needs a GymConfig (make_env_config)")
    c, e, seed = config, config.env, check_seed(seed)
    compile_s = warm_shared()  # the compiled pieces it shares with the maze
    t_start = time.perf_counter()
    env_ss, explore_ss, replay_ss, init_ss, eval_ss = np.random.SeedSequence(seed).spawn(5)
    env, eval_env = make_env(e.id), make_env(e.id)
    threshold = reward_threshold(c)
    obs_dim, n_actions = int(env.observation_space.shape[0]), int(env.action_space.n)

    # -- learner, memory, schedule ------------------------------------------------------------
    gen = torch.Generator().manual_seed(int(init_ss.generate_state(1)[0]))
    eval_net = qnet.init_params(c.hidden, c.init, gen, obs_dim, n_actions)
    target_net = eval_net.copy()
    sizes = qnet.layer_sizes(c.hidden, obs_dim, n_actions)
    opt = qnet.new_optimizer_state(eval_net.size)
    scratch = qnet.update_workspace(sizes, c.batch_size)
    act_buf = np.empty((2, int(sizes.max())))
    rows = np.empty((c.batch_size, 2 * obs_dim + 2))
    batch_actions = np.empty(c.batch_size, dtype=np.int64)
    memory = replay.ReplayMemory(c.memory_size, obs_dim)
    schedule = schedules.from_config(c)  # the one schedule source (Alg. 1, the zoo's train_freq, A51)
    steps_per_event, compiled_schedule = _gradient_steps(c, schedule), schedules.compiled(schedule)
    rule = qnet.UpdateRule(float(c.gamma), c.terminal_mask, qnet.OPTIMIZERS[c.optimizer], float(c.learning_rate))
    rng = np.random.default_rng(explore_ss)
    replay_rng = np.random.default_rng(replay_ss)

    result = RunResult.empty(c, seed, -1)
    ep: dict[str, list] = {k: [] for k in GYM_EPISODE_FIELDS}
    curve: dict[str, list] = {k: [] for k in EVAL_FIELDS}
    step = updates = greedy = random_actions = 0
    signal = math.inf  # no loss yet: the high-loss side
    t_eval = 0.0
    solved_at: dict[str, Any] = {}
    eval_env.reset(seed=int(eval_ss.generate_state(1)[0]))

    def evaluate_now() -> None:  # off the training clock
        nonlocal t_eval
        t0 = time.perf_counter()
        mean = evaluate_policy(eval_env, eval_net, sizes, e.eval_episodes, act_buf)
        t1 = time.perf_counter()
        t_eval += t1 - t0
        wall = t1 - t_loop - t_eval
        for k, v in zip(EVAL_FIELDS, (step, updates, wall, mean), strict=True):
            curve[k].append(v)
        if not solved_at and mean >= threshold:
            solved_at.update(solved=True, solved_step=step, solved_updates=updates, solved_time_s=wall,
                             solved_eval_time_s=t_eval, solved_episode=len(ep["steps"]))  # fmt: skip

    t_loop = time.perf_counter()
    evaluate_now()
    obs, _ = env.reset(seed=int(env_ss.generate_state(1)[0]))
    obs = np.asarray(obs, dtype=np.float64)
    ep_steps, ep_return, ep_loss, ep_updates = 0, 0.0, 0.0, 0
    while step < c.max_env_steps:
        # -- act: ε-greedy on the linear schedule; random before learning starts (SB3) ----------
        eps = e.epsilon(step, c.max_env_steps)
        if rng.random() < eps or (c.random_before_learning and step < c.learning_starts):
            action = int(rng.integers(0, n_actions))
            random_actions += 1
        else:
            action = int(qnet.greedy_action(eval_net, sizes, obs, act_buf))
            greedy += 1
        next_obs, reward, terminated, truncated, _ = env.step(action)
        next_obs = np.asarray(next_obs, dtype=np.float64)
        # -- store; the done flag is `terminated` only (A14: a truncated episode bootstraps) ------
        replay.store(memory.table, memory.actions, memory.state, obs, action, float(reward), next_obs, terminated)
        step += 1
        ep_steps += 1
        ep_return += float(reward)
        if step % e.target_update_interval == 0:  # SB3 counts the target period in env steps
            target_net[:] = eval_net
        # -- learn when the schedule says so (Alg. 1 / the zoo's train_freq) ----------------------
        if schedules.should_train(compiled_schedule, step, signal):
            for _ in range(steps_per_event):
                replay.sample(replay_rng, memory.table, memory.actions, memory.state[1], rows, batch_actions)
                updates += 1
                loss = qnet.dqn_update(eval_net, target_net, sizes, rows, batch_actions, rule, opt, updates, scratch)
                ep_updates += 1
                ep_loss += loss
                signal = loss
        obs = next_obs
        if terminated or truncated or step >= c.max_env_steps:
            for k, v in (("steps", ep_steps), ("return", ep_return),
                         ("loss", ep_loss / ep_updates if ep_updates else math.nan),
                         ("updates", updates), ("env_steps", step), ("random_actions", random_actions)):  # fmt: skip
                ep[k].append(v)
            ep_steps, ep_return, ep_loss, ep_updates = 0, 0.0, 0.0, 0
            obs = np.asarray(env.reset()[0], dtype=np.float64)
        if step % e.eval_every == 0:
            evaluate_now()
    wall = time.perf_counter() - t_loop - t_eval
    env.close()
    eval_env.close()

    n_episodes = len(ep["steps"])
    result.episodes = ep
    result.counters.update(solved_at)
    result.counters.update(
        env=e.id,
        reward_threshold=threshold,
        episodes=n_episodes,
        env_steps=step,
        updates=updates,
        forward_passes=greedy + 2 * updates,
        greedy_forwards=greedy,
        random_actions=random_actions,
        repetitions_back=0,
        repetitions_stay=0,
        resamples_rejected=0,
        dead_ends=0,
        eval_checks=len(curve["eval_step"]),
        final_eval_return=curve["eval_return"][-1],
        final_path_length=-1,
        wall_time_s=wall,
        eval_time_s=t_eval,
        setup_time_s=t_loop - t_start,
        compile_time_s=compile_s,
    )
    result.final_state = {"eval_net": eval_net.tolist(), **curve}
    return result
