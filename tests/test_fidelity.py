"""The TensorFlow-lineage options against hand-computed values: TF1's RMSProp, Morvan's
loss, the target period in env steps, the skip-store reading of §3.2, the step-cadence solved
check, and the first-step random-action counter (Table II's other denominator)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from paper_repro.agent import exploration, qnet, replay, schedules
from paper_repro.agent.trainer import (
    Column,
    Count,
    Hyper,
    Learner,
    Maze,
    Memory,
    Run,
    Streams,
    run_episode,
    seed_streams,
    train,
)
from paper_repro.core.config import ConfigError, make_config
from paper_repro.env.maze import GOAL, MOVE, WALL

# ------------------------------------------------------------------------------ TF1 RMSProp


def test_tf1_rmsprop_steps_by_hand() -> None:
    """ms starts at 1; ms += (g^2 - ms) * 0.1; p -= lr g / sqrt(ms + 1e-10) (momentum 0)."""
    p = np.array([1.0, -2.0, 0.5])
    g = np.array([0.5, -0.1, 0.0])
    opt = qnet.new_optimizer_state(3, "tf1_rmsprop")
    assert opt[1].tolist() == [1.0, 1.0, 1.0] and not opt[0].any() and not opt[2].any()
    lr = 0.01
    opt[0] = g
    qnet._optimizer_step(p, opt, qnet.TF1_RMSPROP, lr, 1)
    # step 1: ms = 1 + (0.25 - 1) 0.1 = 0.925 and 1 + (0.01 - 1) 0.1 = 0.901; a zero gradient
    # still decays its accumulator: 1 + (0 - 1) 0.1 = 0.9
    np.testing.assert_allclose(opt[1], [0.925, 0.901, 0.9], rtol=1e-15)
    np.testing.assert_allclose(
        p, [1.0 - 0.005 / math.sqrt(0.925 + 1e-10), -2.0 + 0.001 / math.sqrt(0.901 + 1e-10), 0.5], rtol=1e-15
    )
    np.testing.assert_allclose(p[:2], [0.994801248, -1.998946493], rtol=1e-9)  # to 9 digits, by hand
    # the epsilon is inside the square root: outside it (torch's place) the step differs by 3e-13
    assert abs(p[0] - (1.0 - 0.005 / (math.sqrt(0.925) + 1e-10))) > 1e-13
    # step 2, the same gradient: ms = 0.925 + (0.25 - 0.925) 0.1 = 0.8575
    before = p.copy()
    qnet._optimizer_step(p, opt, qnet.TF1_RMSPROP, lr, 2)
    assert opt[1][0] == pytest.approx(0.8575, rel=1e-15)
    assert before[0] - p[0] == pytest.approx(0.005 / math.sqrt(0.8575), rel=1e-12)
    # epsilon is inside the square root: with ms = 0 and g = 0 the step is 0 / sqrt(1e-10) = 0
    q = np.zeros(1)
    opt0 = qnet.new_optimizer_state(1)  # zeros (rmsprop's start)
    qnet._optimizer_step(q, opt0, qnet.TF1_RMSPROP, lr, 1)
    assert q[0] == 0.0


def test_tf1_first_step_is_small_where_torchs_is_ten_times_lr() -> None:
    """The issue's point: torch's zero-initialised RMSprop moves each parameter by about
    lr / sqrt(0.01) = 10 lr on its first step, TF1's by lr |g| / sqrt(0.9 + 0.1 g^2 + 1e-10), about lr |g|."""
    g = np.array([0.3, -0.02])
    moves = {}
    for name in ("rmsprop", "tf1_rmsprop"):
        p = np.zeros(2)
        opt = qnet.new_optimizer_state(2, name)
        opt[0] = g
        qnet._optimizer_step(p, opt, qnet.OPTIMIZERS[name], 0.01, 1)
        moves[name] = -p
    np.testing.assert_allclose(moves["rmsprop"], 0.01 * g / (np.sqrt(0.01 * g * g) + 1e-8), rtol=1e-14)
    np.testing.assert_allclose(moves["rmsprop"], 0.1 * np.sign(g), rtol=1e-5)  # 10 x lr
    np.testing.assert_allclose(
        moves["tf1_rmsprop"], 0.01 * g / np.sqrt(0.9 + 0.1 * g * g + 1e-10), rtol=1e-14
    )


def test_tf1_rmsprop_matches_tensorflows_formula_over_many_steps() -> None:
    """Ten steps of the kernel against the TF1 recurrence written out in numpy."""
    rng = np.random.default_rng(3)
    p = rng.standard_normal(5)
    ref_p, ref_ms = p.copy(), np.ones(5)
    opt = qnet.new_optimizer_state(5, "tf1_rmsprop")
    for t in range(1, 11):
        g = rng.standard_normal(5)
        opt[0] = g
        qnet._optimizer_step(p, opt, qnet.TF1_RMSPROP, 0.01, t)
        ref_ms = 0.9 * ref_ms + 0.1 * g**2
        ref_p = ref_p - 0.01 * g / np.sqrt(ref_ms + 1e-10)
    np.testing.assert_allclose(p, ref_p, rtol=1e-13)
    np.testing.assert_allclose(opt[1], ref_ms, rtol=1e-13)


# ------------------------------------------------------------------------------ Morvan's loss


def _update(loss_kind: int, rows: np.ndarray, actions: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    sizes = qnet.layer_sizes((10, 10))
    params = qnet.init_params((10, 10), "morvan", torch.Generator().manual_seed(1))
    target = params.copy()
    target[:8] += 0.05  # a target net that differs from the evaluate net
    opt = qnet.new_optimizer_state(params.size, "sgd")
    scratch = qnet.update_workspace(sizes, len(rows))
    before = params.copy()
    loss = qnet.dqn_update(
        params, target, sizes, rows, actions, qnet.UpdateRule(0.9, True, qnet.SGD, 0.01, loss_kind), opt, 1, scratch
    )
    return loss, opt[0].copy(), before


def test_morvan_loss_is_mse_over_four_and_its_gradient_a_quarter() -> None:
    rng = np.random.default_rng(0)
    n = 8
    rows = np.column_stack(
        [
            rng.uniform(-1, 0, (n, 2)),
            rng.uniform(-1, 0, (n, 2)),
            rng.choice([0.0, -1.0, 5.0], n),
            rng.random(n) < 0.3,
        ]
    ).astype(np.float64)
    actions = rng.integers(0, 4, n)
    loss_mse, grad_mse, params = _update(qnet.MSE, rows, actions)
    loss_m, grad_m, _ = _update(qnet.MORVAN, rows, actions)
    # Morvan's graph by hand: q_target = q_eval, except y at the taken action; the loss is the
    # mean over batch x actions of (q_target - q_eval)^2
    sizes = qnet.layer_sizes((10, 10))
    target = params.copy()
    target[:8] += 0.05
    q = qnet.forward(params, sizes, rows[:, :2], np.empty(qnet.work_size(sizes, n))).T.copy()
    q_next = qnet.forward(target, sizes, rows[:, 2:4], np.empty(qnet.work_size(sizes, n))).T.copy()
    y = rows[:, 4] + 0.9 * q_next.max(axis=1) * (1.0 - rows[:, 5])
    q_target = q.copy()
    q_target[np.arange(n), actions] = y
    morvan = np.mean((q_target - q) ** 2)
    assert loss_m == pytest.approx(morvan, rel=1e-12)
    assert loss_mse == pytest.approx(np.mean((y - q[np.arange(n), actions]) ** 2), rel=1e-12)
    assert loss_m == pytest.approx(loss_mse / 4, rel=1e-15)
    np.testing.assert_array_equal(grad_m, grad_mse / 4)  # a power of two: exact
    assert np.abs(grad_mse).max() > 0


# --------------------------------------------------------------------------- target period


def _net_diff_zero_at_episode_ends(**overrides) -> tuple[list[int], list[int], list[bool]]:
    cfg = make_config(
        "5x5:2", "traditional", max_episodes=60, stop_when_solved=False, learning_starts=20, record_signals=True,
        **overrides,
    )
    r = train(cfg, 0)
    zero = [d == 0.0 for d in r.episodes["net_diff"]]
    return r.episodes["env_steps"], r.episodes["updates"], zero


def test_target_copied_every_p_env_steps_after_c3() -> None:
    """Unit env_steps, train every step: the target equals the evaluate net at an episode end
    (mean |Q_eval - Q_target| exactly 0) iff the episode ended at step <= C3 or C3 + k P."""
    steps, _, zero = _net_diff_zero_at_episode_ends(target_update=3, target_update_unit="env_steps")
    want = [s <= 20 or (s - 20) % 3 == 0 for s in steps]
    assert zero == want
    assert sum(want) > 5 and not all(want)


def test_target_copied_every_p_updates_by_default() -> None:
    """Unit updates, train every 2nd step: the target is the evaluate net at an episode end iff
    the updates so far are a multiple of P (0 included), whatever the env step."""
    steps, updates, zero = _net_diff_zero_at_episode_ends(target_update=3, train_every=2)
    assert zero == [u % 3 == 0 for u in updates]
    assert any(z and (s - 20) % 3 for z, s in zip(zero, steps, strict=True))  # not on env steps


def test_target_in_env_steps_with_lazy_cadence() -> None:
    """Unit env_steps, train every 2nd step: a copy at C3 + k P, then no update until the
    episode end (the update steps are the even ones)."""
    steps, _, zero = _net_diff_zero_at_episode_ends(
        target_update=5, target_update_unit="env_steps", train_every=2
    )

    def clean(s: int) -> bool:
        if s <= 20:
            return True
        last_copy = 20 + 5 * ((s - 20) // 5)
        return last_copy > 20 and not any(t % 2 == 0 for t in range(last_copy + 1, s + 1))

    assert zero == [clean(s) for s in steps]


# ------------------------------------------------------------------------------ skip-store


def _corridor() -> tuple[np.ndarray, np.ndarray]:
    """A hand-made 1 x 4 corridor: actions 0 up, 1 down bump the wall; 2 left, 3 right move
    (bumping at the ends); no goal reachable, so episodes end by truncation."""
    n = 4
    next_cell = np.zeros((n, 4), dtype=np.int64)
    outcome = np.full((n, 4), WALL, dtype=np.int64)
    for c in range(n):
        next_cell[c] = [c, c, max(c - 1, 0), min(c + 1, n - 1)]
        if c > 0:
            outcome[c, 2] = MOVE
        if c < n - 1:
            outcome[c, 3] = MOVE
    return next_cell, outcome


@pytest.mark.parametrize("skip", [False, True])
def test_skip_store_on_a_hand_made_corridor(skip: bool) -> None:
    """ε = 1 and no training: every action is a uniform draw (no redraw), and with skip-store
    exactly the moves straight back to the previous cell are missing from the replay memory."""
    next_cell, outcome = _corridor()
    obs_table = np.column_stack([np.arange(4) / 4.0, np.zeros(4)])
    reward_of = np.array([0.0, -1.0, -1.0, 5.0])
    terminal_of = np.array([False, False, True, True])
    sizes = qnet.layer_sizes((3,))
    net = qnet.init_params((3,), "morvan", torch.Generator().manual_seed(0))
    target = net.copy()
    memory = replay.ReplayMemory(100)
    sched = schedules.EveryN(n=1, learning_starts=10**6)
    hyper = Hyper(
        epsilon=1.0, batch_size=2, target_update=200, max_env_steps=10**6, max_episode_steps=30,
        learning_starts=10**6, random_before_learning=False, signal_kind=0, target_in_env_steps=False,
        skip_back_store=skip, check_every=0, max_cost=0.0, cost_weights=(0.0, 0.0, 0.0, 0.0),
    )  # fmt: skip
    maze = Maze(
        obs_table=obs_table, obs_free=obs_table, free=np.arange(4), next_cell=next_cell, outcome=outcome,
        reward_of=reward_of, terminal_of=terminal_of, obstacles=np.zeros(4, dtype=np.bool_), starts=np.arange(3),
        start_cell=1, goal_cell=3, shortest=2,
    )  # fmt: skip
    learner = Learner(
        eval_net=net, target_net=target, sizes=sizes, update=qnet.UpdateRule(0.9, True, qnet.RMSPROP, 0.01),
        opt=qnet.new_optimizer_state(net.size), scratch=qnet.update_workspace(sizes, 2),
        rows=np.empty((2, replay.ROW)), batch_actions=np.empty(2, dtype=np.int64), act_buf=np.empty((2, 4)),
        all_buf=np.empty((2, qnet.work_size(sizes, 4))), diff_buf=np.empty((2, qnet.work_size(sizes, 4))),
        plan=qnet.net_plan(sizes, 2),
    )  # fmt: skip
    run = Run(
        counts=np.zeros(len(Count), dtype=np.int64), clocks=np.array([0.0, 0.0, math.inf]),
        walk=np.array([1, -1, 0], dtype=np.int64), tally=np.zeros(4), latest=np.zeros(3),
        greedy=np.zeros(4, dtype=np.int64), visited=np.full(4, -1, dtype=np.int64),
        records=np.zeros((1, len(Column))), policy_episodes=np.zeros(1, dtype=np.int64),
        policy_greedy=np.zeros((1, 4), dtype=np.int64), solved_at=np.full(5, -1.0), budget_at=np.full(5, -1.0),
    )  # fmt: skip
    streams = Streams(np.random.default_rng(7), np.random.default_rng(8), np.random.default_rng(9))
    ended = run_episode(
        hyper, maze, learner, Memory(memory.table, memory.actions, memory.state), schedules.compiled(sched),
        exploration.RandomActionPolicy().compiled(), run, streams,
    )  # fmt: skip
    counts, signal, walk = run.counts, run.clocks[2], run.walk
    assert ended and signal == math.inf
    # the walk by hand, from the same stream: a coin (always < 1), then the action
    hand = np.random.default_rng(7)
    cell, prev, stored, backs = 1, -1, [], 0
    for _ in range(30):
        hand.random()
        a = int(hand.integers(0, 4))
        new = cell if outcome[cell, a] == WALL else int(next_cell[cell, a])
        back = new == prev
        backs += back
        if not (skip and back):
            stored.append((cell, a, new))
        prev, cell = cell, new
    assert counts[0] == 30 and counts[3] == 30  # STEP, RANDOM: every step happened, all random
    assert counts[4] == backs  # REP_BACK: the moves straight back
    assert counts[10] == (backs if skip else 0)  # SKIPPED_STORES
    assert counts[11] == 1  # FIRST_STEP_RANDOM: one episode, its first action random
    assert backs >= 3
    assert memory.size == len(stored) == 30 - (backs if skip else 0)
    got = [
        (round(float(memory.obs[i, 0]) * 4), int(memory.actions[i]), round(float(memory.next_obs[i, 0]) * 4))
        for i in range(memory.size)
    ]
    assert got == stored
    assert walk.tolist() == [cell, prev, 30]
    assert GOAL == 3


def test_skip_store_in_train_counts_and_never_redraws() -> None:
    cfg = make_config("6x6:3", "norep", norep_rule="skip_store", max_episodes=30, stop_when_solved=False)
    r = train(cfg, 0).counters
    assert r["skipped_stores"] == r["repetitions_back"] > 0
    assert r["resamples_rejected"] == 0  # the action is never redrawn: it is acted, then not stored
    plain = train(cfg.replace(method="traditional"), 0).counters
    assert plain["skipped_stores"] == 0  # the rule only acts in the norep arms
    back = train(cfg.replace(norep_rule="back"), 0).counters
    assert back["repetitions_back"] == 0 and back["skipped_stores"] == 0


# ------------------------------------------------------------------------------ check cadence


def test_check_every_m_env_steps() -> None:
    """Not stopping: floor(steps / M) checks, none at episode ends; the episode records carry
    the latest check's path (-1 before the first one)."""
    cfg = make_config("6x6:3", "traditional", check_every=50, max_env_steps=1234, stop_when_solved=False,
                      record_signals=True)  # fmt: skip
    r = train(cfg, 1)
    assert r.counters["env_steps"] == 1234 and r.counters["eval_checks"] == 1234 // 50
    ends = r.episodes["env_steps"]
    first = next(i for i, s in enumerate(ends) if s >= 50)
    assert all(p == -1 for p in r.episodes["path_length"][:first])
    assert all(math.isnan(q) for q in r.episodes["qsum"][:first])
    assert not math.isnan(r.episodes["qsum"][-1])
    default = train(cfg.replace(check_every=0), 1).counters
    assert default["eval_checks"] == default["episodes"]  # 0: one check per episode end


def test_check_every_solved_streak_stops_mid_episode() -> None:
    """Stopping when solved: the streak of K checks ends at a check step, the run stops there."""
    cfg = make_config("6x6:3", "traditional", check_every=25, solved_k=3)
    r = train(cfg, 0).counters
    assert r["solved"]
    assert r["solved_step"] % 25 == 0 and r["env_steps"] == r["solved_step"]
    assert r["eval_checks"] == r["solved_step"] // 25 and r["eval_checks"] >= 3
    assert r["solved_episode"] == r["episodes"]


# ------------------------------------------------------------------------------ counters, config


def test_table2_percentage_without_first_steps_by_hand() -> None:
    """A49: 30 repetitions among 100 random actions of which 10 were first steps: 30 % and 33.3 %."""
    from paper_repro.experiments import load_experiment

    table2 = load_experiment("table2_repetition")
    c = {"random": np.array([100.0, 50.0]), "back": np.array([30.0, 10.0]), "first": np.array([10.0, 0.0])}
    np.testing.assert_allclose(table2.pct_after_first_step(c), [30 / 90, 10 / 50])


def test_first_step_random_actions_counts_random_first_actions() -> None:
    cfg = make_config("5x5:2", "traditional", epsilon=1.0, max_episodes=25, stop_when_solved=False)
    r = train(cfg, 0).counters
    assert r["first_step_random_actions"] == r["episodes"] == 25  # ε = 1: every first action random
    r = train(cfg.replace(epsilon=0.0), 0).counters
    assert r["first_step_random_actions"] == 0 == r["random_actions"]


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("optimizer", "tf2_rmsprop"),
        ("loss", "huber"),
        ("target_update_unit", "episodes"),
        ("norep_rule", "skip"),
        ("check_every", -1),
        ("check_every", 2.5),
    ],
)
def test_new_options_are_validated(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=key if key != "optimizer" else "optimizer"):
        make_config("10x10", "norep", **{key: value})


def test_defaults_are_unchanged() -> None:
    c = make_config("10x10")
    assert (c.optimizer, c.loss, c.target_update_unit, c.norep_rule, c.check_every) == (
        "rmsprop",
        "mse",
        "updates",
        "back",
        0,
    )
    assert seed_streams(0).keys() == {"layout", "explore", "replay", "init"}
