"""``train(config, seed) -> RunResult``: DQN on the maze with the paper's two ideas (Algorithm 3).

The loop reads top to bottom like Algorithm 3. The two ideas are pieces the loop asks a question
of: the *schedule* (``EveryN`` or ``Lazy``) says whether this step trains, and the *explorer*
(``RandomActionPolicy`` or ``NoRepetition``) draws the random action.

Every random draw comes from generators derived from the one ``seed`` with
``numpy.random.SeedSequence``: the layout and the exploring starts (the env's ``np_random``), the
ε coin and random actions, the mini-batch indices, and the network initialisation (a
``torch.Generator``). The layout stream is the same for every method, so runs with one seed are
paired on one maze.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import torch

from paper_repro.config import TrainConfig
from paper_repro.exploration import NoRepetition, RandomActionPolicy
from paper_repro.maze import Layout, MazeEnv
from paper_repro.qnet import DQNLearner, QNetwork
from paper_repro.replay import ReplayMemory
from paper_repro.result import EPISODE_FIELDS, RunResult
from paper_repro.schedules import EveryN, Lazy

__all__ = ["greedy_path_length", "seed_streams", "train"]


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """The independent streams of one run, all derived from ``seed``."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    names = ("layout", "explore", "replay", "init")
    return dict(zip(names, np.random.SeedSequence(int(seed)).spawn(len(names)), strict=True))


def greedy_path_length(layout: Layout, q_all: np.ndarray) -> int:
    """Steps the greedy policy takes from the start to the goal, or -1 if it never arrives
    (hits an obstacle, bumps a wall, or loops). ``q_all`` holds Q for every cell."""
    greedy = q_all.argmax(axis=1)
    cell, goal = layout.start_cell, layout.goal_cell
    seen = {cell}
    for steps in range(1, layout.size * layout.size + 1):
        nxt = int(layout.next_cell[cell, greedy[cell]])
        if nxt == goal:
            return steps
        if nxt == cell or layout.obstacles.flat[nxt] or nxt in seen:
            return -1
        seen.add(nxt)
        cell = nxt
    return -1


def _net_diff(learner: DQNLearner, obs_free: np.ndarray) -> float:
    """Mean |Q_eval - Q_target| over all free cells and actions (the ``net_diff`` signal, A2)."""
    return float(np.abs(learner.eval_net.forward(obs_free) - learner.target_net.forward(obs_free)).mean())


def train(
    config: TrainConfig,
    seed: int,
    *,
    on_episode: Callable[[int, RunResult], None] | None = None,
) -> RunResult:
    """Train one DQN run; stop when solved (``config.stop_when_solved``) or at the budget.

    ``on_episode(episode, partial_result)`` is called after every episode (for progress bars).
    """
    streams = seed_streams(seed)
    c = config
    t_start = time.perf_counter()

    # -- environment (one layout per seed) ------------------------------------------------
    env = MazeEnv(config=c.maze)
    env.reset(seed=int(streams["layout"].generate_state(1)[0]))
    layout = env.layout
    obs_all = env.obs_table.astype(np.float64)
    free = layout.free_cells
    obs_free = obs_all[free]
    reset_options = {"random_start": c.exploring_starts}

    # -- learner, memory, schedule, explorer -----------------------------------------------
    gen = torch.Generator().manual_seed(int(streams["init"].generate_state(1)[0]))
    learner = DQNLearner(
        c.hidden,
        init=c.init,
        optimizer=c.optimizer,
        learning_rate=c.learning_rate,
        gamma=c.gamma,
        terminal_mask=c.terminal_mask,
        generator=gen,
    )
    net: QNetwork = learner.eval_net
    memory = ReplayMemory(c.memory_size)
    if c.uses_lazy:
        lz = c.lazy
        schedule: EveryN = Lazy(
            n=1,
            learning_starts=c.learning_starts,
            threshold=lz.threshold,
            c1=lz.c1,
            c2=lz.c2,
            reverse=lz.reverse,
        )
    else:
        schedule = EveryN(n=c.train_every, learning_starts=c.learning_starts)
    explorer = NoRepetition(layout.next_cell, c.norep_rule) if c.uses_norep else RandomActionPolicy()
    rng = np.random.default_rng(streams["explore"])
    replay_rng = np.random.default_rng(streams["replay"])

    result = RunResult.empty(c, seed, layout.shortest_path_length)
    counters = result.counters
    ep_rec: dict[str, list] = {k: [] for k in EPISODE_FIELDS}
    result.episodes = ep_rec

    step = updates = greedy_forwards = signal_forwards = 0
    random_actions = rep_back = rep_stay = 0
    t_act = t_learn = t_env = t_eval = 0.0
    signal = math.inf  # the lazy schedule's loss signal; inf until the first update
    streak = 0
    solved_episode = -1
    eps, bsz, target_period, max_steps = c.epsilon, c.batch_size, c.target_update, c.max_env_steps
    # The hot loop's callables and constants as locals: at a few tens of µs a step, attribute
    # look-ups and per-step allocations are a visible share of the cost.
    env_step, remember, should_train = env.step, memory.add, schedule.should_train
    coin, draw = rng.random, explorer.draw
    sample_indices, gather, update = memory.sample_indices, memory.gather, learner.update
    greedy_q, act_buffers = net.forward_into, net.buffers(None)  # greedy forward, no allocation
    all_buffers, free_buffers = net.buffers(len(obs_all)), net.buffers(len(obs_free))  # episode ends
    uses_lazy, td_signal = c.uses_lazy, c.lazy.signal == "td_loss"
    random_early, learning_starts = c.random_before_learning, c.learning_starts
    perf = time.perf_counter
    t_loop = perf()
    record_every, policy_episodes, policy_greedy = c.record_policy_every, [], []  # animation only

    for episode in range(c.max_episodes):
        obs, _ = env.reset(options=reset_options)
        cell, prev_cell = env.cell, -1
        ep_return, ep_steps, ep_loss_sum, ep_updates = 0.0, 0, 0.0, 0
        while True:
            # -- act: ε-greedy; a random action may be redrawn by the explorer (Alg. 2) ----
            t0 = perf()
            explore = coin() < eps or (random_early and step < learning_starts)
            if explore:
                action = draw(rng, cell, prev_cell)
                random_actions += 1
            else:
                action = int(greedy_q(obs, act_buffers).argmax())
                greedy_forwards += 1
            t1 = perf()
            next_obs, reward, terminated, truncated, _ = env_step(action)
            next_cell = env.cell
            t2 = perf()
            t_act += t1 - t0
            t_env += t2 - t1
            if explore:
                rep_back += next_cell == prev_cell  # A13 definition 1: straight back
                rep_stay += next_cell == cell  # A13 definition 2: bumped, stayed put
            # -- store the transition; the done flag is `terminated` only (A14) -------------
            remember(obs, action, reward, next_obs, terminated)
            step += 1
            ep_return += reward
            ep_steps += 1
            # -- learn when the schedule says so (Alg. 1) -----------------------------------
            if should_train(step, signal):
                batch = gather(sample_indices(replay_rng, bsz))  # views of reused buffers
                loss = update(batch.obs, batch.actions, batch.rewards, batch.next_obs, batch.terminated)
                updates += 1
                ep_updates += 1
                ep_loss_sum += loss
                if updates % target_period == 0:
                    learner.sync_target()
                if uses_lazy:
                    if td_signal:
                        signal = loss
                    else:
                        signal = _net_diff(learner, obs_free)
                        signal_forwards += 2
                t_learn += perf() - t2
            prev_cell, cell, obs = cell, next_cell, next_obs
            if terminated or truncated or step >= max_steps:
                break

        # -- episode end: the solved check (A12) and the Fig 4/9 signals -----------------
        t3 = perf()
        q_all = net.forward_into(obs_all, all_buffers)
        path = greedy_path_length(layout, q_all)
        if record_every and (episode + 1) % record_every == 0:
            policy_episodes.append(episode + 1)
            policy_greedy.append(q_all.argmax(axis=1).tolist())
        optimal = path == layout.shortest_path_length
        streak = streak + 1 if optimal else 0
        q_free = q_all[free]
        q_target_free = learner.target_net.forward_into(obs_free, free_buffers)
        t_eval += perf() - t3
        wall = perf() - t_loop
        ep_rec["steps"].append(ep_steps)
        ep_rec["return"].append(ep_return)
        ep_rec["loss"].append(ep_loss_sum / ep_updates if ep_updates else math.nan)
        ep_rec["signal"].append(signal if c.uses_lazy else math.nan)
        ep_rec["qsum"].append(float(q_free.sum()))
        ep_rec["net_diff"].append(float(np.abs(q_free - q_target_free).mean()))
        ep_rec["path_length"].append(path)
        ep_rec["updates"].append(updates)
        ep_rec["env_steps"].append(step)
        ep_rec["wall_time_s"].append(wall)
        if solved_episode < 0 and streak >= c.solved_k:
            solved_episode = episode + 1
            counters.update(
                solved=True,
                solved_episode=solved_episode,
                solved_step=step,
                solved_updates=updates,
                solved_time_s=wall,
            )
        if c.min_episodes and episode + 1 == c.min_episodes:
            counters.update(budget_time_s=wall, budget_updates=updates, budget_env_steps=step)
        if on_episode is not None:
            on_episode(episode + 1, result)
        if solved_episode > 0 and c.stop_when_solved and episode + 1 >= c.min_episodes:
            break
        if step >= max_steps:
            break

    counters.update(
        episodes=len(ep_rec["steps"]),
        env_steps=step,
        updates=updates,
        forward_passes=greedy_forwards + 2 * updates + 2 * len(ep_rec["steps"]) + signal_forwards,
        greedy_forwards=greedy_forwards,
        random_actions=random_actions,
        repetitions=rep_back,
        repetitions_back=rep_back,
        repetitions_stay=rep_stay,
        resamples_rejected=explorer.rejected,
        dead_ends=getattr(explorer, "dead_ends", 0),
        final_path_length=ep_rec["path_length"][-1] if ep_rec["path_length"] else -1,
        wall_time_s=perf() - t_loop,
        setup_time_s=t_loop - t_start,
        act_time_s=t_act,
        env_time_s=t_env,
        learn_time_s=t_learn,
        eval_time_s=t_eval,
    )
    result.final_state = {"eval_net": net.flat.tolist()}
    if record_every:
        result.final_state.update(policy_episodes=policy_episodes, policy_greedy=policy_greedy)
    return result
