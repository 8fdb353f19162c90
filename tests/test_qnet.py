"""Tests for paper_repro.qnet: the numpy DQN step against hand values and against torch autograd."""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
import torch
from torch import nn

from paper_repro.qnet import DQNLearner, build_mlp

GAMMA = 0.9
LR = 0.01


def make_learner(
    hidden=(10, 10), optimizer="rmsprop", init="torch", terminal_mask=True, seed=0
) -> DQNLearner:
    return DQNLearner(
        hidden,
        init=init,
        optimizer=optimizer,
        learning_rate=LR,
        gamma=GAMMA,
        terminal_mask=terminal_mask,
        generator=torch.Generator().manual_seed(seed),
    )


def flatten(module: nn.Sequential) -> np.ndarray:
    """weight (out, in) row-major then bias, layer by layer: the QNetwork.flat order."""
    parts = []
    for m in module:
        if isinstance(m, nn.Linear):
            parts += [m.weight.detach().numpy().ravel(), m.bias.detach().numpy().ravel()]
    return np.concatenate(parts)


# --------------------------------------------------------------------------- construction


@pytest.mark.parametrize("hidden", [(10, 10), (10,), (3, 5, 7)])
def test_shapes_and_flat_layout(hidden) -> None:
    learner = make_learner(hidden)
    sizes = (2, *hidden, 4)
    n_params = sum(i * o + o for i, o in itertools.pairwise(sizes))
    assert learner.eval_net.flat.shape == (n_params,)
    assert [w.shape for w in learner.eval_net.W] == list(itertools.pairwise(sizes))
    np.testing.assert_array_equal(flatten(learner.eval_net.module), learner.eval_net.flat)
    np.testing.assert_array_equal(learner.target_net.flat, learner.eval_net.flat)  # synced at start
    assert learner.eval_net.forward(np.zeros((5, 2))).shape == (5, 4)
    assert learner.eval_net.forward(np.zeros(2)).shape == (4,)


def test_torch_init_bounds_and_morvan_init() -> None:
    learner = make_learner((10, 10), init="torch")
    for w, b in zip(learner.eval_net.W, learner.eval_net.b, strict=True):
        bound = 1.0 / math.sqrt(w.shape[0])  # fan_in
        assert np.all(np.abs(w) <= bound) and np.all(np.abs(b) <= bound)
        assert np.abs(w).max() > 0.5 * bound  # actually spread over the range
    learner = make_learner((10, 10), init="morvan")
    for b in learner.eval_net.b:
        # nn.Linear is built directly in float64: the bias is exactly 0.1
        np.testing.assert_array_equal(b, 0.1)
    w_all = np.concatenate([w.ravel() for w in learner.eval_net.W])
    assert 0.2 < w_all.std() < 0.4  # N(0, 0.3), 160 draws
    with pytest.raises(ValueError):
        build_mlp((10,), "xavier", torch.Generator())


def test_init_is_a_function_of_the_generator_seed() -> None:
    a, b, c = make_learner(seed=3), make_learner(seed=3), make_learner(seed=4)
    np.testing.assert_array_equal(a.eval_net.flat, b.eval_net.flat)
    assert not np.array_equal(a.eval_net.flat, c.eval_net.flat)


def test_forward_matches_hand_computation() -> None:
    learner = make_learner((2,))
    net = learner.eval_net
    net.flat[:] = 0.0
    net.W[0][:] = [[1.0, -1.0], [2.0, 0.5]]  # (in, out)
    net.b[0][:] = [0.0, -1.0]
    net.W[1][:] = [[1.0, 0.0, -1.0, 2.0], [0.0, 1.0, 1.0, 0.0]]
    net.b[1][:] = [0.5, 0.0, 0.0, 0.0]
    x = np.array([[1.0, 1.0], [0.0, -1.0]])
    # row 0: h = relu([1 + 2, -1 + 0.5 - 1]) = [3, 0]; q = [3.5, 0, -3, 6]
    # row 1: h = relu([-2, -0.5 - 1]) = [0, 0]; q = [0.5, 0, 0, 0]
    np.testing.assert_allclose(net.forward(x), [[3.5, 0, -3, 6], [0.5, 0, 0, 0]])
    # the torch module reads the same memory
    with torch.no_grad():
        np.testing.assert_allclose(net.module(torch.from_numpy(x)).numpy(), net.forward(x))


# --------------------------------------------------------------------------- TD target


def hand_target_learner(terminal_mask: bool, optimizer: str = "rmsprop") -> DQNLearner:
    learner = make_learner(terminal_mask=terminal_mask, optimizer=optimizer)
    learner.target_net.flat[:] = 0.0
    learner.target_net.b[-1][:] = [1.0, 2.0, 3.0, 4.0]  # Q_target(s', .) = [1, 2, 3, 4] for every s'
    return learner


REWARD = np.array([0.0, -1.0, 5.0, 0.0])
TERMINATED = np.array([0.0, 1.0, 1.0, 0.0])
NEXT_OBS = np.array([[-0.5, -0.3], [0.0, -0.1], [0.0, 0.0], [-0.9, -0.9]])


def test_td_target_masked() -> None:
    learner = hand_target_learner(terminal_mask=True)
    y = learner.td_target(REWARD, NEXT_OBS, TERMINATED)
    np.testing.assert_allclose(y, [0.0 + 0.9 * 4, -1.0, 5.0, 0.0 + 0.9 * 4], rtol=0, atol=1e-12)


def test_td_target_unmasked() -> None:
    learner = hand_target_learner(terminal_mask=False)
    y = learner.td_target(REWARD, NEXT_OBS, TERMINATED)
    np.testing.assert_allclose(y, [3.6, -1.0 + 3.6, 5.0 + 3.6, 3.6], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("optimizer", "step"),
    [("rmsprop", 0.1), ("adam", 0.01)],  # first step: RMSProp lr/sqrt(1-alpha), Adam lr (x sign g)
)
def test_first_update_hand_computed(optimizer: str, step: float) -> None:
    learner = hand_target_learner(terminal_mask=True, optimizer=optimizer)
    learner.eval_net.flat[:] = 0.0  # Q_eval = 0 everywhere
    obs = np.array([[-0.5, -0.5], [-0.2, -0.8], [-0.1, 0.0], [-1.0, -0.3]])
    actions = np.array([0, 1, 2, 3])
    y = np.array([3.6, -1.0, 5.0, 3.6])
    loss = learner.update(obs, actions, REWARD, NEXT_OBS, TERMINATED)
    assert loss == pytest.approx(float(np.mean(y**2)), rel=1e-12)  # (2 * 12.96 + 1 + 25) / 4 = 12.98
    assert loss == pytest.approx(12.98, rel=1e-12)
    # only the last bias has a gradient: dL/db_a = 2 (0 - y_a) / 4 = [-1.8, 0.5, -2.5, -1.8]
    np.testing.assert_allclose(learner.grad[-4:], [-1.8, 0.5, -2.5, -1.8], rtol=1e-12)
    np.testing.assert_array_equal(learner.grad[:-4], 0.0)
    # RMSProp: v = 0.01 g^2, step lr * g / (0.1 |g|) = 0.1 sign g; Adam: lr * m_hat / sqrt(v_hat) = 0.01
    np.testing.assert_allclose(learner.eval_net.b[-1], [step, -step, step, step], rtol=1e-6)
    np.testing.assert_array_equal(learner.eval_net.flat[:-4], 0.0)
    assert learner.steps == 1
    # the target net is untouched until sync_target
    np.testing.assert_array_equal(learner.target_net.b[-1], [1.0, 2.0, 3.0, 4.0])
    learner.sync_target()
    np.testing.assert_array_equal(learner.target_net.flat, learner.eval_net.flat)


# --------------------------------------------------------------------------- torch equivalence


def run_equivalence(hidden, optimizer: str, init: str, terminal_mask: bool = True, n_updates: int = 300):
    learner = make_learner(hidden, optimizer=optimizer, init=init, terminal_mask=terminal_mask, seed=11)
    ref_eval = copy.deepcopy(learner.eval_net.module).to(torch.float64)
    ref_target = copy.deepcopy(learner.target_net.module).to(torch.float64)
    np.testing.assert_array_equal(flatten(ref_eval), learner.eval_net.flat)
    opt: torch.optim.Optimizer
    if optimizer == "rmsprop":
        opt = torch.optim.RMSprop(ref_eval.parameters(), lr=LR)
    else:
        opt = torch.optim.Adam(ref_eval.parameters(), lr=LR)
    rng = np.random.default_rng(2024)
    losses_np, losses_ref = [], []
    for k in range(1, n_updates + 1):
        obs = rng.uniform(-1.0, 0.0, size=(32, 2))
        actions = rng.integers(0, 4, size=32)
        rewards = rng.choice([-1.0, 0.0, 5.0], size=32)
        next_obs = rng.uniform(-1.0, 0.0, size=(32, 2))
        terminated = (rng.random(32) < 0.3).astype(np.float64)
        losses_np.append(learner.update(obs, actions, rewards, next_obs, terminated))

        with torch.no_grad():
            # amax, not max(dim=1): the latter (values + indices) is ~8 ms a call with 2 threads here
            q_next = ref_target(torch.from_numpy(next_obs)).amax(dim=1)
            if terminal_mask:
                q_next = q_next * (1.0 - torch.from_numpy(terminated))
            y = torch.from_numpy(rewards) + GAMMA * q_next
        q = ref_eval(torch.from_numpy(obs)).gather(1, torch.from_numpy(actions)[:, None]).squeeze(1)
        loss = ((y - q) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses_ref.append(loss.item())

        if k % 50 == 0:
            learner.sync_target()
            ref_target.load_state_dict(ref_eval.state_dict())
    return learner, ref_eval, ref_target, np.array(losses_np), np.array(losses_ref)


@pytest.mark.parametrize("hidden", [(10, 10), (10,)])
@pytest.mark.parametrize("init", ["torch", "morvan"])
@pytest.mark.parametrize("optimizer", ["rmsprop", "adam"])
def test_numpy_update_equals_torch_autograd(hidden, optimizer: str, init: str) -> None:
    learner, ref_eval, ref_target, l_np, l_ref = run_equivalence(hidden, optimizer, init)
    start = make_learner(hidden, optimizer=optimizer, init=init, seed=11).eval_net.flat
    assert not np.allclose(learner.eval_net.flat, start)  # the weights did move
    np.testing.assert_allclose(l_np, l_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(learner.eval_net.flat, flatten(ref_eval), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(learner.target_net.flat, flatten(ref_target), rtol=1e-7, atol=1e-9)
    assert learner.steps == 300


def test_numpy_update_equals_torch_autograd_unmasked() -> None:
    learner, ref_eval, _, l_np, l_ref = run_equivalence((10, 10), "rmsprop", "torch", terminal_mask=False)
    np.testing.assert_allclose(l_np, l_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(learner.eval_net.flat, flatten(ref_eval), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("hidden", [(10, 10), (10,)])
def test_torch_module_view_sees_numpy_updates(hidden) -> None:
    learner, *_ = run_equivalence(hidden, "adam", "torch", n_updates=20)
    x = np.random.default_rng(0).uniform(-1, 0, size=(64, 2))
    with torch.no_grad():
        out = learner.eval_net.module(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(out, learner.eval_net.forward(x), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(flatten(learner.eval_net.module), learner.eval_net.flat)
    # and a write through the numpy view is seen by the module at once
    learner.eval_net.b[-1][:] += 1.0
    with torch.no_grad():
        out2 = learner.eval_net.module(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(out2, out + 1.0, rtol=1e-12, atol=1e-12)
