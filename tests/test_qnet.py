"""Tests for paper_repro.agent.qnet: the compiled DQN step against hand values, torch autograd + torch.optim,
and the numpy oracle (bit for bit, on any CPU)."""

from __future__ import annotations

import functools
import inspect
import itertools
import math

import numpy as np
import pytest
import torch
from numba import literally, njit, types
from numba.extending import intrinsic
from torch import nn

from paper_repro.agent import numerics, qnet
from paper_repro.agent.oracle import DQNLearner, chain_matmul
from paper_repro.agent.qnet import build_mlp

GAMMA = 0.9
LR = 0.01


def flatten(module: nn.Sequential) -> np.ndarray:
    """weight (out, in) row-major then bias, layer by layer: the flat parameter order."""
    parts = []
    for m in module:
        if isinstance(m, nn.Linear):
            parts += [m.weight.detach().numpy().ravel(), m.bias.detach().numpy().ravel()]
    return np.concatenate(parts)


class Learner:
    """The compiled learner's arrays, as trainer.train holds them."""

    def __init__(self, hidden=(10, 10), optimizer="rmsprop", init="torch", terminal_mask=True, seed=0):
        self.sizes = qnet.layer_sizes(hidden)
        self.eval = qnet.init_params(hidden, init, torch.Generator().manual_seed(seed))
        self.target = self.eval.copy()
        self.opt = qnet.new_optimizer_state(self.eval.size)
        self.optimizer = qnet.OPTIMIZERS[optimizer]
        self.terminal_mask = terminal_mask
        self.steps = 0
        self.scratch: dict[int, np.ndarray] = {}

    def update(self, obs, actions, rewards, next_obs, terminated) -> float:
        rows = np.column_stack([obs, next_obs, rewards, terminated]).astype(np.float64)
        n = len(rows)
        if n not in self.scratch:
            self.scratch[n] = qnet.update_workspace(self.sizes, n)
        self.steps += 1
        rule = qnet.UpdateRule(GAMMA, self.terminal_mask, self.optimizer, LR)
        return qnet.dqn_update(
            self.eval, self.target, self.sizes, rows, np.asarray(actions, dtype=np.int64), rule, self.opt,
            self.steps, self.scratch[n],
        )  # fmt: skip

    def q(self, x: np.ndarray, params: np.ndarray | None = None) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        work = np.empty(qnet.work_size(self.sizes, len(x)))
        return qnet.forward(self.eval if params is None else params, self.sizes, x, work).T.copy()


# --------------------------------------------------------------------------- construction


@pytest.mark.parametrize("hidden", [(10, 10), (10,), (3, 5, 7)])
def test_flat_layout_is_torch_linear_order(hidden) -> None:
    gen_a, gen_b = torch.Generator().manual_seed(4), torch.Generator().manual_seed(4)
    flat = qnet.init_params(hidden, "torch", gen_a)
    module = build_mlp(hidden, "torch", gen_b)
    np.testing.assert_array_equal(flat, flatten(module))
    sizes = (2, *hidden, 4)
    assert flat.shape == (sum(i * o + o for i, o in itertools.pairwise(sizes)),)
    x = np.random.default_rng(0).uniform(-1, 0, size=(7, 2))
    with torch.no_grad():
        expected = module(torch.from_numpy(x)).numpy()
    learner = Learner(hidden)
    np.testing.assert_allclose(learner.q(x, flat), expected, rtol=1e-13, atol=1e-14)
    assert learner.q(np.zeros(2), flat).shape == (1, 4)


def test_torch_init_bounds_and_morvan_init() -> None:
    flat = qnet.init_params((10, 10), "torch", torch.Generator().manual_seed(0))
    off = 0
    for fan_in, fan_out in itertools.pairwise((2, 10, 10, 4)):
        block = flat[off : off + fan_in * fan_out + fan_out]
        off += block.size
        bound = 1.0 / math.sqrt(fan_in)
        assert np.all(np.abs(block) <= bound) and np.abs(block).max() > 0.5 * bound
    flat = qnet.init_params((10, 10), "morvan", torch.Generator().manual_seed(0))
    biases = np.concatenate([flat[20:30], flat[130:140], flat[180:184]])
    np.testing.assert_array_equal(biases, 0.1)  # built directly in float64: exactly 0.1
    weights = np.concatenate([flat[:20], flat[30:130], flat[140:180]])
    assert 0.2 < weights.std() < 0.4  # N(0, 0.3), 160 draws
    with pytest.raises(ValueError):
        build_mlp((10,), "xavier", torch.Generator())


def test_init_is_a_function_of_the_generator_seed() -> None:
    a, b, c = (qnet.init_params((10, 10), "morvan", torch.Generator().manual_seed(s)) for s in (3, 3, 4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_forward_matches_hand_computation() -> None:
    learner = Learner((2,))
    p = np.zeros(learner.eval.size)
    p[0:4] = [1.0, 2.0, -1.0, 0.5]  # W0 (out, in) = [[1, 2], [-1, 0.5]]
    p[4:6] = [0.0, -1.0]  # b0
    p[6:14] = [1.0, 0.0, 0.0, 1.0, -1.0, 1.0, 2.0, 0.0]  # W1 (4, 2)
    p[14:18] = [0.5, 0.0, 0.0, 0.0]
    x = np.array([[1.0, 1.0], [0.0, -1.0]])
    # row 0: h = relu([1 + 2, -1 + 0.5 - 1]) = [3, 0]; q = [3.5, 0, -3, 6]
    # row 1: h = relu([-2, -0.5 - 1]) = [0, 0]; q = [0.5, 0, 0, 0]
    np.testing.assert_allclose(learner.q(x, p), [[3.5, 0, -3, 6], [0.5, 0, 0, 0]])


# --------------------------------------------------------------------------- the update by hand

REWARD = np.array([0.0, -1.0, 5.0, 0.0])
TERMINATED = np.array([0.0, 1.0, 1.0, 0.0])
NEXT_OBS = np.array([[-0.5, -0.3], [0.0, -0.1], [0.0, 0.0], [-0.9, -0.9]])
OBS = np.array([[-0.5, -0.5], [-0.2, -0.8], [-0.1, 0.0], [-1.0, -0.3]])


def hand_learner(terminal_mask: bool, optimizer: str = "rmsprop") -> Learner:
    learner = Learner(terminal_mask=terminal_mask, optimizer=optimizer)
    learner.target[:] = 0.0
    learner.target[-4:] = [1.0, 2.0, 3.0, 4.0]  # Q_target(s', .) = [1, 2, 3, 4] for every s'
    learner.eval[:] = 0.0  # Q_eval = 0 everywhere
    return learner


@pytest.mark.parametrize(
    ("terminal_mask", "y"), [(True, [3.6, -1.0, 5.0, 3.6]), (False, [3.6, 2.6, 8.6, 3.6])]
)
def test_td_target_through_the_loss(terminal_mask: bool, y: list[float]) -> None:
    learner = hand_learner(terminal_mask)
    loss = learner.update(OBS, [0, 1, 2, 3], REWARD, NEXT_OBS, TERMINATED)
    assert loss == pytest.approx(float(np.mean(np.square(y))), rel=1e-12)  # Q_eval = 0: loss = mean y^2


@pytest.mark.parametrize(("optimizer", "step"), [("rmsprop", 0.1), ("adam", 0.01)])
def test_first_update_hand_computed(optimizer: str, step: float) -> None:
    learner = hand_learner(True, optimizer)
    loss = learner.update(OBS, [0, 1, 2, 3], REWARD, NEXT_OBS, TERMINATED)
    assert loss == pytest.approx(12.98, rel=1e-12)  # (2 * 12.96 + 1 + 25) / 4
    # only the last bias has a gradient: dL/db_a = 2 (0 - y_a) / 4 = [-1.8, 0.5, -2.5, -1.8]
    np.testing.assert_allclose(learner.opt[0][-4:], [-1.8, 0.5, -2.5, -1.8], rtol=1e-12)
    np.testing.assert_array_equal(learner.opt[0][:-4], 0.0)
    # RMSProp: v = 0.01 g^2, step lr g / (0.1 |g|) = 0.1 sign g; Adam: lr m_hat / sqrt(v_hat) = 0.01
    np.testing.assert_allclose(learner.eval[-4:], [step, -step, step, step], rtol=1e-6)
    np.testing.assert_array_equal(learner.eval[:-4], 0.0)
    np.testing.assert_array_equal(learner.target[-4:], [1.0, 2.0, 3.0, 4.0])  # untouched


# --------------------------------------------------------------------------- torch equivalence


def random_batches(n_updates: int, batch: int = 32):
    rng = np.random.default_rng(2024)
    for _ in range(n_updates):
        yield (
            rng.uniform(-1.0, 0.0, size=(batch, 2)),
            rng.integers(0, 4, size=batch),
            rng.choice([-1.0, 0.0, 5.0], size=batch),
            rng.uniform(-1.0, 0.0, size=(batch, 2)),
            (rng.random(batch) < 0.3).astype(np.float64),
        )


def run_equivalence(hidden, optimizer: str, init: str, terminal_mask: bool = True, n_updates: int = 300):
    learner = Learner(hidden, optimizer=optimizer, init=init, terminal_mask=terminal_mask, seed=11)
    ref_eval = build_mlp(hidden, init, torch.Generator().manual_seed(11))
    ref_target = build_mlp(hidden, init, torch.Generator())
    ref_target.load_state_dict(ref_eval.state_dict())
    np.testing.assert_array_equal(flatten(ref_eval), learner.eval)
    opt: torch.optim.Optimizer
    if optimizer == "rmsprop":
        opt = torch.optim.RMSprop(ref_eval.parameters(), lr=LR)
    else:
        opt = torch.optim.Adam(ref_eval.parameters(), lr=LR)
    losses, losses_ref = [], []
    for k, (obs, actions, rewards, next_obs, terminated) in enumerate(random_batches(n_updates), start=1):
        losses.append(learner.update(obs, actions, rewards, next_obs, terminated))
        with torch.no_grad():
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
            learner.target[:] = learner.eval
            ref_target.load_state_dict(ref_eval.state_dict())
    return learner, ref_eval, np.array(losses), np.array(losses_ref)


@pytest.mark.parametrize("hidden", [(10, 10), (10,)])
@pytest.mark.parametrize("init", ["torch", "morvan"])
@pytest.mark.parametrize("optimizer", ["rmsprop", "adam"])
def test_compiled_update_equals_torch_autograd(hidden, optimizer: str, init: str) -> None:
    learner, ref_eval, losses, losses_ref = run_equivalence(hidden, optimizer, init)
    start = qnet.init_params(hidden, init, torch.Generator().manual_seed(11))
    assert np.abs(learner.eval - start).max() > 0.05  # the weights did move
    np.testing.assert_allclose(losses, losses_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(learner.eval, flatten(ref_eval), rtol=1e-12, atol=1e-12)
    assert learner.steps == 300


def test_compiled_update_equals_torch_autograd_unmasked() -> None:
    learner, ref_eval, losses, losses_ref = run_equivalence((10, 10), "rmsprop", "torch", terminal_mask=False)
    np.testing.assert_allclose(losses, losses_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(learner.eval, flatten(ref_eval), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("optimizer", ["rmsprop", "adam", "sgd"])
@pytest.mark.parametrize("hidden", [(10, 10), (3, 5, 7)])
def test_compiled_update_equals_the_numpy_oracle_bit_for_bit(optimizer: str, hidden) -> None:
    """Same weights and losses after 300 updates, to the last bit, on any CPU: the oracle computes
    the kernel's fixed-order chains with elementwise numpy operations (no BLAS)."""
    learner = Learner(hidden, optimizer=optimizer, init="morvan", seed=5)
    oracle = DQNLearner(
        hidden, init="morvan", optimizer=optimizer, learning_rate=LR, gamma=GAMMA, terminal_mask=True,
        generator=torch.Generator().manual_seed(5),
    )  # fmt: skip
    np.testing.assert_array_equal(oracle.eval_net.flat, learner.eval)
    x = np.random.default_rng(1).uniform(-1, 0, size=(100, 2))
    for k, batch in enumerate(random_batches(300), start=1):
        loss = learner.update(*batch)
        loss_oracle = oracle.update(*batch)
        assert loss == loss_oracle
        if k % 50 == 0:
            learner.target[:] = learner.eval
            oracle.sync_target()
    np.testing.assert_array_equal(learner.eval, oracle.eval_net.flat)
    np.testing.assert_array_equal(learner.q(x), oracle.eval_net.forward(x))


def _dense(kernel, w: np.ndarray, bias: np.ndarray, x: np.ndarray, relu: bool, fill: float) -> np.ndarray:
    """One layer through a flat-offset kernel (qnet._dense or qnet._affine_any): the parameters
    as the flat vector holds them, x and the output in one workspace, feature-major."""
    (n_out, n_in), rows = w.shape, x.shape[1]
    params = np.concatenate([np.full(3, 5.0), w.ravel(), bias])  # the layer at offset 3
    work = np.concatenate([np.full(2, 5.0), x.ravel(), np.full(n_out * rows, fill)])  # x at 2
    kernel(params, 3, n_in, n_out, work, 2, 2 + n_in * rows, rows, relu)
    return work[2 + n_in * rows :].reshape(n_out, rows)


@njit
def _affine_chains(params, w, n_in, n_out, work, x, out, m, relu):  # pragma: no cover - compiled
    """numerics.affine_chains compiled for the shape it is called with, in _affine's argument order."""
    numerics.affine_chains(params, w, work, x, out, m, relu, literally(n_in), literally(n_out))


@njit
def _input_chains_simd(params, w, n_in, n_out, deltas, out, acts, inp, m):  # pragma: no cover - compiled
    """numerics.input_chains compiled for the shape it is called with, in _input_grads' argument order."""
    numerics.input_chains(params, w, deltas, out, acts, inp, m, literally(n_in), literally(n_out))


#: Shapes (n_in, n_out) the forward and dL/d(input) tests run: the paper's layers (explicit SIMD
#: registers), the other constant lengths and run-time ones.
KERNEL_SHAPES = [*qnet.CONSTANT_WEIGHT_SHAPES, *((i, 7) for i in (*qnet.CONSTANT_INNER, 4, 5)), (3, 1)]


@pytest.mark.parametrize(("n_in", "n_out"), KERNEL_SHAPES)
@pytest.mark.parametrize("rows", [32, 37, 5])
@pytest.mark.parametrize("relu", [False, True])
def test_the_forward_kernels_agree_bit_for_bit(n_in: int, n_out: int, rows: int, relu: bool) -> None:
    """_dense runs numerics.affine_chains (explicit SIMD vectors of numerics.ROW_LANES rows, then the
    rest one by one) for the shapes of qnet.CONSTANT_WEIGHT_SHAPES, _affine compiled for the
    constant inner lengths, and _affine_any (the run-time loop) otherwise; affine_chains runs for any
    shape it is called with. Same chains, so the same bits, signed zeros, infinities and NaNs
    included; and all are the oracle's elementwise chains (no BLAS), so the same on every CPU."""
    rng = np.random.default_rng(100 * n_in + n_out + rows)
    w = rng.standard_normal((n_out, n_in))
    bias = rng.standard_normal(n_out)
    x = rng.standard_normal((n_in, rows))
    x[:, :2] = 0.0
    x[0, 2], x[-1, 3], x[0, 4] = -0.0, math.inf, math.nan
    w_neg0 = w.copy()
    w_neg0[0, :] = -0.0
    for weights, start in ((w, bias), (w_neg0, bias), (w, np.zeros(n_out)), (w_neg0, np.full(n_out, -0.0))):
        ref = _dense(qnet._affine_any, weights, start, x, relu, 9.0)
        with np.errstate(invalid="ignore"):  # inf * 0
            oracle = chain_matmul(x.T, weights.T, start, np.empty((rows, n_out))).T
        if relu:
            oracle = np.where(oracle < 0.0, 0.0, oracle)  # np.maximum(h, 0) keeps NaN and -0.0
        np.testing.assert_array_equal(ref, oracle)
        assert np.array_equal(np.signbit(ref), np.signbit(oracle))
        for kernel in (qnet._dense, _affine_chains):
            got = _dense(kernel, weights, start, x, relu, 7.0)
            np.testing.assert_array_equal(got, ref)
            assert np.array_equal(np.signbit(got), np.signbit(ref))


@pytest.mark.parametrize(("n_in", "n_out"), [(10, 10), (10, 4), *((6, o) for o in (*qnet.CONSTANT_OUTER, 3, 5)), (1, 3)])
@pytest.mark.parametrize("rows", [32, 37, 5])
def test_the_input_gradient_kernels_agree_bit_for_bit(n_in: int, n_out: int, rows: int) -> None:
    """_input_grads runs numerics.input_chains (explicit SIMD vectors) for the hidden layers of
    qnet.CONSTANT_WEIGHT_SHAPES, _input_chains compiled for the constant output widths and
    _input_rows for the others: the same chains, one (input, row) at a time, a vector of rows at a
    time or a whole row at a time. All equal the chain advanced over whole rows in numpy (0 + W[0, i]
    d[0] + W[1, i] d[1] + ..., each product rounded, then times the ReLU derivative), signed zeros,
    infinities and NaNs included, so no BLAS and the same bits on every CPU; nothing else in the
    workspace is written."""
    rng = np.random.default_rng(100 * n_in + n_out + rows)
    w = rng.standard_normal((n_out, n_in))
    w[0, -1] = -0.0
    d = rng.standard_normal((n_out, rows))
    d[:, :2] = 0.0
    d[0, 2], d[-1, 3], d[0, 4] = -0.0, math.inf, math.nan
    a = rng.standard_normal((n_in, rows))  # the layer's input: the ReLU derivative reads its sign
    a[:, min(rows - 1, 6)] = 0.0
    expected = np.zeros((n_in, rows))
    for o in range(n_out):
        expected = expected + w[o][:, None] * d[o]
    with np.errstate(invalid="ignore"):  # inf * 0
        expected = expected * np.where(a > 0.0, 1.0, 0.0)
    params = np.concatenate([np.full(3, 5.0), w.ravel()])  # the weights at offset 3
    for kernel in (qnet._input_grads, qnet._input_chains, qnet._input_rows, _input_chains_simd):
        deltas = np.concatenate([np.full(2, 7.0), np.full(n_in * rows, 9.0), d.ravel(), np.full(3, 7.0)])  # below at 2
        acts = np.concatenate([np.full(2, 7.0), a.ravel(), np.full(n_out * rows, 7.0)])
        kernel(params, 3, n_in, n_out, deltas, 2 + n_in * rows, acts, 2, rows)
        got = deltas[2 : 2 + n_in * rows].reshape(n_in, rows)
        np.testing.assert_array_equal(got, expected)
        assert np.array_equal(np.signbit(got), np.signbit(expected))
        rest = deltas[2 + n_in * rows : -3]
        assert np.all(deltas[:2] == 7.0) and np.all(deltas[-3:] == 7.0)
        assert np.array_equal(rest, d.ravel(), equal_nan=True)


@pytest.mark.parametrize(("n_in", "n_out", "rows"), [*((i, o, 32) for i, o in qnet.CONSTANT_WEIGHT_SHAPES), (10, 7, 32),
                                                    (3, 5, 7), (13, 1, 9)])  # fmt: skip
def test_the_weight_gradient_kernels_agree_bit_for_bit(n_in: int, n_out: int, rows: int) -> None:
    """_param_grads runs _layer_chains (explicit SIMD registers, compiled for the shape) for the
    shapes of qnet.CONSTANT_WEIGHT_SHAPES, and _weight_rows (four chains interleaved) plus the bias
    chains otherwise; _layer_chains runs for any shape it is called with. All give dW[o, i] = 0 +
    d[o, 0] a[i, 0] + d[o, 1] a[i, 1] + ... advanced one row at a time in numpy (each product
    rounded, then added), and db[o] = 0 + d[o, 0] + d[o, 1] + ..., signed zeros, infinities and
    NaNs included; nothing is written outside the layer."""
    rng = np.random.default_rng(100 * n_out + n_in)
    d = rng.standard_normal((n_out, rows))
    d[:, :2] = 0.0
    d[0, 2], d[-1, 3], d[0, 4] = -0.0, math.inf, math.nan
    a = rng.standard_normal((n_in, rows))
    a[:, 5] = 0.0
    a[-1, 6] = -0.0
    dw, db = np.zeros((n_out, n_in)), np.zeros(n_out)
    with np.errstate(invalid="ignore"):  # inf * 0
        for r in range(rows):
            dw = dw + d[:, r][:, None] * a[:, r][None, :]
            db = db + d[:, r]
    for kernel in ("_param_grads", "_layer_chains", "_param_grads_rows", "_weight_rows"):
        deltas = np.concatenate([np.full(2, 7.0), d.ravel(), np.full(3, 8.0)])  # d at 2
        acts = np.concatenate([np.full(3, 7.0), a.ravel(), np.full(3, 8.0)])  # a at 3
        grad = np.full(5 + n_out * n_in + n_out + 4, 6.0)  # the layer at 5
        getattr(qnet, kernel)(deltas, 2, acts, 3, grad, 5, n_in, n_out, rows)
        got = grad[5 : 5 + n_out * n_in].reshape(n_out, n_in)
        np.testing.assert_array_equal(got, dw, err_msg=kernel)
        assert np.array_equal(np.signbit(got), np.signbit(dw)), kernel
        if kernel != "_weight_rows":
            got_db = grad[5 + n_out * n_in : 5 + n_out * n_in + n_out]
            np.testing.assert_array_equal(got_db, db, err_msg=kernel)
            assert np.array_equal(np.signbit(got_db), np.signbit(db)), kernel
        assert np.all(grad[:5] == 6.0) and np.all(grad[5 + n_out * n_in + n_out :] == 6.0), kernel


def _path(kernel: str, n_in: int, n_out: int, rows: int = 32) -> int:
    """The path (qnet.SIMD, ...) one of the layer dispatchers takes for a layer of this shape."""
    params = np.zeros(n_in * n_out + n_out)
    work = np.zeros(rows * (n_in + n_out))
    if kernel == "_dense":
        return qnet._dense(params, 0, n_in, n_out, work, 0, n_in * rows, rows, True)
    if kernel == "_param_grads":
        return qnet._param_grads(work, n_in * rows, work.copy(), 0, params.copy(), 0, n_in, n_out, rows)
    return qnet._input_grads(params, 0, n_in, n_out, work, n_in * rows, work.copy(), 0, rows)


@pytest.mark.parametrize("kernel", ["_dense", "_param_grads", "_input_grads"])
def test_the_papers_layers_take_the_simd_path(kernel: str) -> None:
    """The dispatchers generated from qnet.CONSTANT_WEIGHT_SHAPES send every layer of the paper's
    2 -> 10 -> 10 -> 4 net to the explicit SIMD chains (the fallbacks give the same bits, so only
    the returned path tells which ran); a layer of one constant length to its compiled constant,
    any other to the run-time loops, a 128 x 128 layer to BLAS."""
    sizes = qnet.layer_sizes((10, 10))
    paper = list(itertools.pairwise(int(n) for n in sizes))
    assert paper == list(qnet.CONSTANT_WEIGHT_SHAPES)
    for n_in, n_out in paper:
        assert _path(kernel, n_in, n_out) == qnet.SIMD, (n_in, n_out)
        assert _path(kernel, n_in, n_out, rows=7) == qnet.SIMD, (n_in, n_out)
    assert _path(kernel, 128, 128) == qnet.BLAS
    assert _path(kernel, 3, 7) == qnet.RUN_TIME
    if kernel == "_dense":
        assert [_path(kernel, i, 7) for i in qnet.CONSTANT_INNER] == [qnet.CONSTANT_LENGTH] * 2
    if kernel == "_input_grads":
        assert [_path(kernel, 3, o) for o in qnet.CONSTANT_OUTER] == [qnet.CONSTANT_LENGTH] * 2
    if kernel == "_param_grads":  # no one-constant path: any other shape runs the rows
        assert _path(kernel, 2, 7) == qnet.RUN_TIME


def test_the_batch_dispatch_compiles_table_is_batch_as_a_constant() -> None:
    """qnet._update_batch, generated from qnet.CONSTANT_BATCH, calls _update_constant with Table I's
    32 spelled out, so numba compiles the update for the literal 32 (a fresh compile of the
    dispatcher's source registers that signature)."""
    learner = Learner(seed=1)
    rows = np.zeros((32, 6))
    fresh = njit(qnet._update_batch.py_func)
    fresh(learner.eval, learner.target, learner.sizes, rows, np.zeros(32, dtype=np.int64),
          qnet.UpdateRule(GAMMA, True, learner.optimizer, LR), learner.opt, 1, qnet.update_workspace(learner.sizes, 32),
          32)  # fmt: skip
    literal = [sig[-1] for sig in qnet._update_constant.signatures]
    assert [b for b in qnet.CONSTANT_BATCH] == [t.literal_value for t in literal if isinstance(t, types.IntegerLiteral)]
    assert "n == 32" in inspect.getsource(qnet._update_batch.py_func)


@pytest.mark.parametrize("optimizer", ["rmsprop", "adam"])
def test_the_constant_batch_update_is_the_run_time_one(optimizer: str) -> None:
    """dqn_update compiles _update for Table I's batch of 32 as a constant (qnet.CONSTANT_BATCH);
    called from Python, _update takes the batch size at run time: 40 updates on random batches give
    the same parameters, optimiser state and losses, bit for bit."""
    runs = []
    for constant in (True, False):
        learner = Learner(optimizer=optimizer, seed=3)
        scratch = qnet.update_workspace(learner.sizes, 32)
        rule = qnet.UpdateRule(GAMMA, True, learner.optimizer, LR)
        losses = []
        for step in range(1, 41):
            batch = np.random.default_rng(step)
            rows = np.column_stack([batch.integers(0, 10, (32, 4)) / 10, batch.choice([-1.0, 0.0, 1.0], 32),
                                    batch.random(32) < 0.1]).astype(np.float64)  # fmt: skip
            actions = batch.integers(0, 4, 32)
            update = qnet.dqn_update if constant else functools.partial(qnet._update, n=32)
            losses.append(update(learner.eval, learner.target, learner.sizes, rows, actions, rule, learner.opt,
                                 step, scratch))  # fmt: skip
            if step % 10 == 0:
                learner.target[:] = learner.eval
        runs.append((learner.eval, learner.opt, np.array(losses)))
    for a, b in zip(runs[0], runs[1], strict=True):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))



def test_the_committed_dispatch_is_current() -> None:
    """paper_repro/agent/qnet_dispatch.py is what qnet.dispatch_source() writes from the tables
    (``nox -s dispatch`` rewrites it)."""
    assert qnet.DISPATCH_FILE.read_text() == qnet.dispatch_source()


def test_a_constant_net_is_written_out_with_its_layers_paths_only() -> None:
    """The paper's net's forward pass and update (qnet.CONSTANT_NETS) call one kernel per layer, the
    explicit SIMD chains of its shapes, and nothing of the other paths (so nothing else compiles)."""
    from paper_repro.agent import qnet_dispatch

    for fn in (qnet_dispatch.FORWARD[(2, 10, 10, 4)], *qnet_dispatch.UPDATE.values()):
        text = inspect.getsource(fn.py_func)
        assert "_affine_any" not in text and "_blas" not in text and "_rows" not in text
        assert "if " not in text.split('"""')[-1]
    text = inspect.getsource(qnet_dispatch.UPDATE[(2, 10, 10, 4), 32].py_func)
    assert text.count("numerics.layer_chains(") == 3 and text.count("numerics.input_chains(") == 2
    assert [qnet.layer_path("_dense", i, o) for i, o in qnet.CONSTANT_WEIGHT_SHAPES] == [qnet.SIMD] * 3


@njit
def _planned(plan, eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, x, work, buf):
    loss = qnet.planned_update(plan, eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch)
    return loss, qnet.planned_forward(plan, eval_params, sizes, x, work).copy(), qnet.planned_greedy(
        plan, eval_params, sizes, x[0], buf)


@pytest.mark.parametrize(("hidden", "batch"), [((10, 10), 32), ((10, 10), 5), ((6, 3), 32)])
def test_the_planned_kernels_are_the_generic_ones(hidden: tuple[int, ...], batch: int) -> None:
    """qnet.planned_update / planned_forward / planned_greedy (the trainer's, chosen while compiling
    from the NetPlan: the written-out net for a constant batch, for any batch, or a net outside the
    table) give dqn_update's, forward's and greedy_action's bits: 20 updates on random batches."""
    runs = []
    for planned in (True, False):
        learner = Learner(hidden, optimizer="adam", seed=4)
        plan = qnet.net_plan(learner.sizes, batch)
        scratch = qnet.update_workspace(learner.sizes, batch)
        rule = qnet.UpdateRule(GAMMA, True, learner.optimizer, LR)
        x = np.random.default_rng(0).random((7, 2))
        work, buf = np.empty(qnet.work_size(learner.sizes, 7)), np.empty((2, int(learner.sizes.max())))
        out = []
        for step in range(1, 21):
            batch_rng = np.random.default_rng(step)
            rows = np.column_stack([batch_rng.integers(0, 10, (batch, 4)) / 10, batch_rng.choice([-1.0, 0.0, 1.0], batch),
                                    batch_rng.random(batch) < 0.1]).astype(np.float64)  # fmt: skip
            actions = batch_rng.integers(0, 4, batch)
            args = (learner.eval, learner.target, learner.sizes, rows, actions, rule, learner.opt, step, scratch)
            if planned:
                loss, q, a = _planned(plan, *args, x, work, buf)
            else:
                loss = qnet.dqn_update(*args)
                q = qnet.forward(learner.eval, learner.sizes, x, work).copy()
                a = qnet.greedy_action(learner.eval, learner.sizes, x[0], buf)
            out += [np.array([loss]), q.ravel(), np.array([float(a)])]
        runs.append([learner.eval, learner.opt, *out])
    for a, b in zip(runs[0], runs[1], strict=True):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))


def test_the_planned_update_checks_the_batch() -> None:
    """The written-out update indexes without bounds checks, so it refuses a batch other than its plan's."""
    learner = Learner(seed=1)
    plan = qnet.net_plan(learner.sizes, 32)
    rows = np.zeros((8, 6))
    with pytest.raises(ValueError, match="plan's batch"):
        _planned(plan, learner.eval, learner.target, learner.sizes, rows, np.zeros(8, dtype=np.int64),
                 qnet.UpdateRule(GAMMA, True, learner.optimizer, LR), learner.opt, 1,
                 qnet.update_workspace(learner.sizes, 8), np.zeros((1, 2)), np.empty(20), np.empty((2, 10)))  # fmt: skip

def test_the_sqrt_intrinsic_is_libms_sqrt() -> None:
    """numerics.sqrt (LLVM's llvm.sqrt.f64, which the optimiser's loops vectorise) gives math.sqrt's
    bits: on random magnitudes across the exponent range, subnormals, zeros of both signs,
    infinity, NaN and a negative number (NaN)."""
    rng = np.random.default_rng(11)
    x = np.concatenate([np.exp(rng.uniform(-700.0, 700.0, 2000)), rng.random(2000),
                        [0.0, -0.0, 5e-324, 2.2e-308, 1.0, 2.0, math.inf, math.nan, -1.0]])  # fmt: skip
    got = _sqrts(x)
    expected = np.array([math.sqrt(v) if v >= 0.0 or math.isnan(v) else math.nan for v in x])
    assert np.array_equal(np.isnan(got), np.isnan(expected))
    keep = ~np.isnan(expected)
    assert np.array_equal(got[keep].view(np.int64), expected[keep].view(np.int64))


@njit
def _sqrts(x):  # pragma: no cover - compiled
    out = np.empty_like(x)
    for j in range(x.shape[0]):
        out[j] = numerics.sqrt(x[j])
    return out


@pytest.mark.parametrize("n", [0, 1, 3, 4, 7, 184, 4003])
def test_the_simd_division_is_numpys_division(n: int) -> None:
    """numerics.divide (four quotients at a time in a vector division, the rest one by one) gives
    numpy's quotients bit for bit, zeros, subnormals, infinities and NaNs included, writes nothing
    past n, and may write over its denominator (as RMSprop's step does)."""
    rng = np.random.default_rng(n)
    specials = [0.0, -0.0, 5e-324, -2.2e-308, 1.0, math.inf, -math.inf, math.nan, 3.0]
    num = np.concatenate([rng.standard_normal(n) * np.exp(rng.uniform(-300, 300, n)), specials])
    den = np.concatenate([rng.standard_normal(n) * np.exp(rng.uniform(-300, 300, n)), specials[::-1]])
    with np.errstate(all="ignore"):
        expected = num[:n] / den[:n]
    out = np.full(n + 9, 4.0)
    numerics_divide(num, den, out, n)
    assert np.array_equal(out[:n].view(np.int64), expected.view(np.int64)) and np.all(out[n:] == 4.0)
    numerics_divide(num, den, den, n)  # in place, over the denominator
    assert np.array_equal(den[:n].view(np.int64), expected.view(np.int64))


@njit
def numerics_divide(num, den, out, n):  # pragma: no cover - compiled
    numerics.divide(num, den, out, n)


def test_a_short_workspace_or_optimiser_state_is_refused() -> None:
    """The kernels index without bounds checks, so dqn_update checks what it is given: a workspace
    of 2 rows or too short, or an optimiser state of 3 rows (the layout before the optimisers' row
    of square roots), is a ValueError, not a write past the array."""
    learner = Learner()
    rows = np.zeros((32, 6))
    actions = np.zeros(32, dtype=np.int64)
    rule = qnet.UpdateRule(GAMMA, True, learner.optimizer, LR)
    good = qnet.update_workspace(learner.sizes, 32)
    for scratch, opt in ((good[:2], learner.opt), (good[:, :-1], learner.opt), (good, learner.opt[:3])):
        with pytest.raises(ValueError, match=r"update_workspace|new_optimizer_state"):
            qnet.dqn_update(learner.eval, learner.target, learner.sizes, rows, actions, rule, np.ascontiguousarray(opt),
                            1, np.ascontiguousarray(scratch))  # fmt: skip
    assert np.isfinite(qnet.dqn_update(learner.eval, learner.target, learner.sizes, rows, actions, rule, learner.opt,
                                       1, good))  # fmt: skip


def test_the_chains_are_not_fused() -> None:
    """Each product is rounded before it is added (no fused multiply-add, which a CPU without FMA
    units computes differently): with e = 2**-30, -1 + (1 + e)(1 - e) is -1 + 1.0 = 0 when the
    product 1 - 2**-60 is rounded first, and -2**-60 when fused."""
    e = 2.0**-30
    w, x, start = np.array([[1.0 + e]]), np.array([[1.0 - e]]), np.array([-1.0])
    for kernel in (qnet._dense, qnet._affine_any):
        assert _dense(kernel, w, start, x, False, 7.0)[0, 0] == 0.0
    sizes = np.array([1, 1], dtype=np.int64)  # a 1 -> 1 net: q = b + w x
    params = np.array([1.0 + e, -1.0])
    assert _one_row(params, sizes, np.array([1.0 - e]), np.empty((2, 1)))[0] == 0.0
    assert qnet.forward(params, sizes, np.array([[1.0 - e]] * 3), np.empty(6))[0, 2] == 0.0


def _one_row(params: np.ndarray, sizes: np.ndarray, x: np.ndarray, buf: np.ndarray) -> np.ndarray:
    """The Q-values greedy_action's one-row forward pass (qnet._forward_one) leaves in ``buf``."""
    return buf[qnet._forward_one(params, sizes, x, buf), : sizes[-1]]


def test_the_greedy_actions_one_row_pass_is_forward_on_one_row() -> None:
    for hidden in ((10, 10), (3, 5, 7)):
        learner = Learner(hidden, init="morvan", seed=2)
        for _ in range(5):
            learner.update(*next(random_batches(1)))
        buf = np.empty((2, int(learner.sizes.max())))
        for x in np.random.default_rng(3).uniform(-1, 0, size=(50, 2)):
            np.testing.assert_array_equal(
                _one_row(learner.eval, learner.sizes, x, buf), learner.q(x)[0]
            )
            assert qnet.greedy_action(learner.eval, learner.sizes, x, buf) == np.argmax(learner.q(x)[0])


def test_the_row_argmax_is_numpys_argmax() -> None:
    """numerics.argmax(a, row, n), the greedy action's argmax without a view, is np.argmax(a[row, :n]):
    the first of tied maxima, the first NaN, -inf and a single entry."""
    cases = [[1.0, 3.0, 3.0, 2.0], [0.0, -0.0, 0.0, -1.0], [1.0, math.nan, 5.0, math.nan], [-math.inf] * 4,
             [2.0, 1.0, math.inf, math.inf], [7.0]]  # fmt: skip
    for case in cases:
        a = np.full((3, 6), 9.0)  # the other rows and the tail hold larger values
        a[1, : len(case)] = case
        assert numerics_argmax(a, 1, len(case)) == np.argmax(np.array(case)), case


@njit
def numerics_argmax(a, row, n):  # pragma: no cover - compiled
    return numerics.argmax(a, row, n)


def test_wide_layers_go_through_blas_and_still_equal_torch_autograd() -> None:
    """A 128 x 128 layer (16,384 weights) takes the BLAS path (qnet.BLAS_MIN_WEIGHTS); the update
    still agrees with torch autograd + RMSprop, to BLAS's different but exact summation order."""
    hidden = (128, 128)
    assert hidden[0] * hidden[1] >= qnet.BLAS_MIN_WEIGHTS > 64 * 64  # every maze net stays on the loops
    with qnet.one_blas_thread():
        learner, ref_eval, losses, losses_ref = run_equivalence(hidden, "rmsprop", "torch", n_updates=60)
    np.testing.assert_allclose(losses, losses_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(learner.eval, flatten(ref_eval), rtol=1e-9, atol=1e-12)


def test_one_blas_thread_limits_the_blas_numba_calls() -> None:
    from threadpoolctl import threadpool_info

    with qnet.one_blas_thread():
        blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
        assert blas and all(i["num_threads"] == 1 for i in blas)


def test_flush_subnormals_zeroes_adams_stuck_first_moment_and_restores_ieee() -> None:
    """Adam's m of a parameter with gradient 0 decays by 0.9 a step; at the smallest subnormal
    x * 0.9 rounds back to x (stuck), unless subnormals are flushed (qnet.flush_subnormals)."""
    sizes = qnet.layer_sizes((1,), 1, 1)
    p = np.zeros(4)  # w1, b1, w2, b2: all zero, so every gradient is 0
    opt = qnet.new_optimizer_state(p.size, "adam")
    rows = np.array([[1.0, 1.0, 0.0, 0.0]])  # obs, next obs, reward 0, not terminated
    tiny = 5e-324  # the smallest subnormal

    def one_step() -> float:
        opt[2, 0] = tiny
        qnet.dqn_update(p, p.copy(), sizes, rows, np.zeros(1, dtype=np.int64), qnet.UpdateRule(0.9, True, qnet.ADAM,
                        1e-3), opt, 1, qnet.update_workspace(sizes, 1))  # fmt: skip
        return float(opt[2, 0])

    assert one_step() == tiny  # IEEE: 0.9 * tiny rounds back to tiny
    with qnet.flush_subnormals():
        assert one_step() == 0.0
    assert one_step() == tiny  # restored


def test_the_one_row_pass_of_a_wide_net_is_forward_on_one_row() -> None:
    """The one-row pass's BLAS branch (a 128 x 128 layer) gives forward's numbers to rounding."""
    hidden = (128, 128)
    sizes = qnet.layer_sizes(hidden, 3, 2)
    p = qnet.init_params(hidden, "torch", torch.Generator().manual_seed(4), 3, 2)
    x = np.random.default_rng(4).standard_normal((5, 3))
    q_all = qnet.forward(p, sizes, x, np.empty(qnet.work_size(sizes, 5)))
    buf = np.empty((2, 128))
    for r in range(5):
        np.testing.assert_allclose(_one_row(p, sizes, x[r], buf), q_all[:, r], rtol=1e-12, atol=1e-14)


@intrinsic
def _meminfo_address(typingctx, a):  # pragma: no cover - compiled
    """The address of array ``a``'s meminfo (numba's reference count), 0 for none."""

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.ptrtoint(ary.meminfo, context.get_value_type(types.intp))

    return types.intp(a), codegen


@njit
def _borrow_and_write(record):  # pragma: no cover - compiled
    """Writes through numerics.borrowed's copy of ``record`` = (a, (b, n)); returns the meminfo
    addresses before and after, and the borrowed arrays' sums."""
    before = (_meminfo_address(record[0]), _meminfo_address(record[1][0]))
    a, (b, n) = numerics.borrowed(record)
    a[0] = 5.0
    b[1, 2] = n
    view = b[1]  # a view of a borrowed array: no reference count either
    view[0] += 1.0
    return before, (_meminfo_address(a), _meminfo_address(b), _meminfo_address(view)), a.sum() + b.sum()


def test_borrowed_records_share_the_arrays_without_reference_counts() -> None:
    """numerics.borrowed keeps an array's data, shape and type and drops its meminfo (NULL), in
    nested tuples too; scalars pass through; writes reach the caller's arrays."""
    a, b = np.zeros(3), np.zeros((2, 4))
    before, after, total = _borrow_and_write((a, (b, 7)))
    assert all(address != 0 for address in before) and after == (0, 0, 0)
    assert a[0] == 5.0 and b[1, 2] == 7.0 and b[1, 0] == 1.0 and total == 13.0
    assert np.count_nonzero(a) == 1 and np.count_nonzero(b) == 2
