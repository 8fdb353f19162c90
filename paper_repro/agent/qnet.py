"""The evaluate and target Q-networks (Fig 3) and their gradient step, compiled with numba.

A network is one flat float64 vector of parameters in ``torch.nn.Linear`` order (layer by layer:
weight (out, in) row-major, then bias) plus its layer sizes ``(2, *hidden, 4)`` on the maze
(``(obs size, *hidden, actions)`` on a Gymnasium env). The initial
weights come from a torch ``nn.Sequential`` drawn from a ``torch.Generator`` (:func:`build_mlp`,
:func:`init_params`); everything after that is numba: :func:`forward` and :func:`dqn_update`
(hand-written back-propagation and torch's RMSprop / Adam / SGD, or TF1's RMSProp, in place).

The same bits on every CPU: every product is a chain of correctly rounded multiplications and
additions in a fixed order, with nothing fused (the order is written out above :func:`_affine`),
so a maze run's numbers do not depend on the CPU, its SIMD width or a BLAS kernel.
``tests/test_qnet.py`` checks the update against torch autograd + ``torch.optim`` (to 1e-12) and
against the numpy oracle (``paper_repro/agent/oracle.py``, the same chains: bit for bit).
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Callable, Iterator
from typing import NamedTuple

import numpy as np
import torch
from numba import literally, njit, types
from torch import nn

from paper_repro.agent import numerics

__all__ = [
    "ADAM",
    "LOSSES",
    "MORVAN",
    "MSE",
    "OPTIMIZERS",
    "RMSPROP",
    "SGD",
    "TF1_RMSPROP",
    "UpdateRule",
    "build_mlp",
    "column_argmax",
    "copy_into",
    "dqn_update",
    "flush_subnormals",
    "forward",
    "greedy_action",
    "init_params",
    "layer_sizes",
    "new_optimizer_state",
    "one_blas_thread",
    "q_table",
    "update_workspace",
    "work_size",
]

#: Optimiser codes of :func:`dqn_update` (torch semantics: RMSprop alpha 0.99, eps 1e-8; Adam betas
#: 0.9, 0.999, eps 1e-8; no weight decay, momentum or amsgrad), and TF1's RMSPropOptimizer with
#: its defaults (decay 0.9, momentum 0, eps 1e-10 inside the square root, accumulator from ones:
#: ``tensorflow/python/training/rmsprop.py`` ``_create_slots`` uses ``ones_initializer`` for the
#: "rms" slot; the CPU kernel ``ApplyRMSProp`` in ``training_ops.cc`` computes
#: ``ms += (g^2 - ms) (1 - rho); mom = mom momentum + g lr / sqrt(ms + eps); var -= mom``).
SGD, RMSPROP, ADAM, TF1_RMSPROP = 0, 1, 2, 3
OPTIMIZERS: dict[str, int] = {"sgd": SGD, "rmsprop": RMSPROP, "adam": ADAM, "tf1_rmsprop": TF1_RMSPROP}
_ALPHA, _EPS, _BETA1, _BETA2 = 0.99, 1e-8, 0.9, 0.999
_TF1_RHO, _TF1_EPS = 0.9, 1e-10
#: Loss codes of :func:`dqn_update`: the per-sample MSE at the taken action, or Morvan's mean over
#: batch x actions of squared_difference(q_target, q_eval) (q_target = q_eval off the taken
#: action, so it is the MSE / n_actions).
MSE, MORVAN = 0, 1
LOSSES: dict[str, int] = {"mse": MSE, "morvan": MORVAN}


class UpdateRule(NamedTuple):
    """The settings of :func:`dqn_update`'s gradient step."""

    gamma: float
    terminal_mask: bool  # y = r at a terminal transition
    optimizer: int  # SGD / RMSPROP / ADAM / TF1_RMSPROP
    learning_rate: float
    loss_kind: int = MSE  # MSE / MORVAN


def build_mlp(
    hidden: tuple[int, ...], init: str, generator: torch.Generator, n_in: int = 2, n_out: int = 4
) -> nn.Sequential:
    """n_in -> hidden... -> n_out with ReLU (the maze: 2 -> ... -> 4); ``init`` is ``torch``
    (Linear default) or ``morvan``."""
    sizes = (n_in, *hidden, n_out)
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
        lin = nn.Linear(fan_in, fan_out, dtype=torch.float64)
        with torch.no_grad():
            if init == "torch":  # what nn.Linear.reset_parameters does, from our generator
                bound = 1.0 / math.sqrt(fan_in)
                lin.weight.uniform_(-bound, bound, generator=generator)
                lin.bias.uniform_(-bound, bound, generator=generator)
            elif init == "morvan":  # tf.random_normal_initializer(0, 0.3), constant 0.1
                lin.weight.normal_(0.0, 0.3, generator=generator)
                lin.bias.fill_(0.1)
            else:
                raise ValueError(f"unknown init {init!r}")
        layers.append(lin)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def layer_sizes(hidden: tuple[int, ...], n_in: int = 2, n_out: int = 4) -> np.ndarray:
    """``(n_in, *hidden, n_out)`` as the int64 array the kernels take (the maze: 2 inputs, 4
    actions; a Gymnasium env: its observation size and action count)."""
    return np.array((n_in, *hidden, n_out), dtype=np.int64)


def init_params(
    hidden: tuple[int, ...], init: str, generator: torch.Generator, n_in: int = 2, n_out: int = 4
) -> np.ndarray:
    """A fresh network's parameters as one flat float64 vector in ``nn.Linear`` order."""
    module = build_mlp(hidden, init, generator, n_in, n_out)
    parts = []
    for m in module:
        if isinstance(m, nn.Linear):
            parts += [m.weight.detach().numpy().ravel(), m.bias.detach().numpy().ravel()]
    return np.concatenate(parts)


def new_optimizer_state(n_params: int, optimizer: str = "rmsprop") -> np.ndarray:
    """Rows: gradient, square average (RMSprop) / second moment (Adam), first moment (Adam), and the
    step's square roots (a workspace: nothing carries over in it). TF1's RMSProp starts its square
    average ("rms" slot) at ones, the others at zeros."""
    opt = np.zeros((4, n_params))
    if optimizer == "tf1_rmsprop":
        opt[1] = 1.0
    return opt


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit BLAS to one thread (one thread per worker) while the block runs: the wide layers'
    ``np.dot`` calls scipy's OpenBLAS (numba takes its gemm from ``scipy.linalg.cython_blas``),
    which otherwise starts a thread per core."""
    import scipy.linalg  # noqa: F401  - loads the BLAS that numba calls, so the limit reaches it
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@contextlib.contextmanager
def flush_subnormals() -> Iterator[None]:
    """Flush subnormal floats to zero (x86 FTZ/DAZ, ``torch.set_flush_denormal``) on this thread
    while the block runs; the compiled kernels and BLAS run on it (register A50). Why: an
    optimiser's running average of a parameter whose gradient stays 0 (a dead ReLU unit) decays
    geometrically into the subnormals (RMSprop's square average by 0.99, Adam's first moment by
    0.9 a step), where x * 0.99 rounds back to x, so it never reaches 0, and every operation on it
    runs in microcode, far slower. At the end of a 300,000-step 20x20 run 118 of the maze
    net's 184 square averages were stuck there and the run's training clock was 1.8-2x longer;
    on the zoo's CartPole-v1 net every update ran 6x slower. TensorFlow, the paper's framework,
    also runs its CPU kernels with denormals flushed. Flushing changes only values below 2.2e-308;
    the maze runs compared came out bit-identical (A50)."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)  # IEEE subnormals again (torch's and the CPU's default)


# ------------------------------------------------------------------------ compiled pieces
#
# The arithmetic, the same on every CPU. Nothing is fused (the kernels compile without fastmath,
# so LLVM emits no fused multiply-add) and every sum is one chain in a fixed order:
#
#   forward    h[o]     = b[o] + w[o, 0] x[0] + w[o, 1] x[1] + ...     from the bias, over the inputs
#   backward   dW[o, i] = 0 + d[o, 0] a[i, 0] + d[o, 1] a[i, 1] + ...   over the batch rows, in order
#              db[o]    = 0 + d[o, 0] + d[o, 1] + ...                  over the batch rows, in order
#              dh[i, r] = 0 + w[0, i] d[0, r] + w[1, i] d[1, r] + ...   over the outputs, in order
#
# IEEE 754 rounds every product and every sum correctly, so each chain gives the same bits on any
# CPU and SIMD width: the compiler may vectorise across chains (the batch rows of the forward
# pass), never within one. The numpy oracle (``paper_repro/agent/oracle.py``) computes the same
# chains with elementwise numpy operations, so the two agree bit for bit on every machine. Only a
# layer of at least :data:`BLAS_MIN_WEIGHTS` weights (the zoo's 256 x 256 nets, never the maze)
# multiplies through BLAS, whose summation order depends on the CPU's kernel.
#
# Layout, and why it is fast. Activations are feature-major, (width, rows), in one flat workspace
# (activation j of m rows at ``work[m * sum(sizes[:j]):]``, unit o's m values contiguous): the
# forward and dL/dh chains of the m rows are independent and side by side in memory, so they run
# in SIMD lanes: for the paper's layers (:data:`CONSTANT_WEIGHT_SHAPES`) in explicit vectors of
# :data:`numerics.ROW_LANES` rows (:func:`numerics.affine_chains`, :func:`numerics.input_chains`:
# 8 on AVX-512, where LLVM's own vectoriser stops at 4), else as LLVM vectorises the loops.
# dL/dW and dL/db chain over the rows, so their chains run side by side over the units instead: for
# the paper's layers in explicit SIMD registers, four units to a vector
# (:func:`numerics.layer_chains`), else four weight chains at a time, interleaved, and every unit's
# bias chain side by side. Table I's batch of 32 is a compile-time constant of the whole update
# (:data:`CONSTANT_BATCH`), so LLVM knows every row loop's length. The kernels index the flat
# parameter vector, workspaces and gradient with offsets, never through 2-D views: numba's
# reshape calls a C helper (about 20 ns; an update made about 25 of them), and a computed index
# goes through :func:`_u` (unsigned), which drops numba's negative-index test that otherwise keeps
# LLVM from vectorising the row loops (forward 1.6x faster).


@njit(cache=True, inline="always")
def _u(j):  # pragma: no cover - compiled
    """An index as unsigned: numba then skips its negative-index test (which keeps LLVM from
    vectorising a loop over computed offsets)."""
    return types.uint64(j)


@njit(cache=True)
def _affine(params, w, n_in, n_out, work, x, out, m, relu):  # pragma: no cover - compiled
    """work[out + o m + r] = b[o] + W[o, 0] work[x + r] + W[o, 1] work[x + m + r] + ..., the
    forward chain from the bias over the inputs in order, for every unit o and row r < m; W
    (n_out, n_in) row-major at ``params[w:]``, b right after it; then ``relu``: a negative value
    becomes 0 (np.maximum(h, 0): NaN and -0.0 stay). Compiled for a constant ``n_in``
    (:func:`_affine_constant`), LLVM unrolls the chain and runs the rows in SIMD lanes, the chain
    in registers (the same chains as :func:`_affine_any`: ``tests/test_qnet.py``)."""
    bias = w + n_out * n_in
    for o in range(n_out):
        s0 = params[bias + o]
        wo, row = w + o * n_in, out + o * m
        for r in range(m):
            s = s0
            for i in range(n_in):
                s += params[_u(wo + i)] * work[_u(x + i * m + r)]
            if relu and s < 0.0:
                s = 0.0
            work[_u(row + r)] = s


@njit(cache=True)
def _affine_constant(params, w, n_in, n_out, work, x, out, m, relu):  # pragma: no cover - compiled
    """:func:`_affine` compiled for this value of ``n_in`` (numba.literally)."""
    _affine(params, w, literally(n_in), n_out, work, x, out, m, relu)


@njit(cache=True)
def _affine_any(params, w, n_in, n_out, work, x, out, m, relu):  # pragma: no cover - compiled
    """:func:`_affine` for a run-time ``n_in``: each chain advances one input at a time over a
    unit's whole row of m values (rows innermost: contiguous, SIMD)."""
    bias = w + n_out * n_in
    for o in range(n_out):
        row = out + o * m
        s0 = params[bias + o]
        for r in range(m):
            work[_u(row + r)] = s0
        for i in range(n_in):
            wi, xi = params[w + o * n_in + i], x + i * m
            for r in range(m):
                work[_u(row + r)] += wi * work[_u(xi + r)]
        if relu:
            for r in range(m):
                if work[row + r] < 0.0:
                    work[row + r] = 0.0


@njit(cache=True)
def copy_into(dst, src):  # pragma: no cover - compiled
    """dst[:n] = src (n = src.size) as a loop: numba's array-to-array assignment compiles a
    shape-error message (string formatting), seconds of compile time for a copy."""
    for j in range(src.shape[0]):
        dst[j] = src[j]


#: A layer with at least this many weights multiplies through BLAS (``np.dot``, OpenBLAS's gemm, one
#: thread per worker: ``runner``) instead of the chains above: the zoo's 256 x 256 layers (65,536
#: weights) run about 10x faster that way, in a summation order BLAS picks for the CPU, so such a
#: run's last bits can differ between machines. Every maze net stays below it (the largest, A20's
#: 64 x 64, has 4,096), so a maze run computes the same bits on every CPU.
BLAS_MIN_WEIGHTS = 16384


# The fast path's dispatch, from one table. numba compiles a kernel for a length as a compile-time
# constant only where the constant is spelled out at the call (numba.literally), so each dispatcher
# below is generated from these tables as one if-chain: adding a shape (or a batch size) is one
# entry here. ``DISPATCH_SOURCE[name]`` holds each generated source (print it to read it).

#: The layer shapes (n_in, n_out) whose chains run in explicit SIMD registers, both lengths
#: compile-time constants: the paper's 2 -> 10 -> 10 -> 4 net. Forward (:func:`_dense`:
#: :func:`numerics.affine_chains`), dL/d(input) (:func:`_input_grads`:
#: :func:`numerics.input_chains`) and dL/dW, dL/db (:func:`_param_grads`:
#: :func:`numerics.layer_chains`). Any other layer runs :func:`_affine`, :func:`_input_chains` or
#: :func:`_input_rows`, and :func:`_weight_rows` (the same chains). Each shape costs compile time
#: (once per machine).
CONSTANT_WEIGHT_SHAPES = ((2, 10), (10, 10), (10, 4))
#: The inputs :func:`_dense` runs :func:`_affine` for as a compile-time constant (any output
#: width): the paper's net's 2 inputs and 10 hidden units. Any other runs :func:`_affine_any`.
CONSTANT_INNER = (2, 10)
#: The output widths :func:`_input_grads` runs :func:`_input_chains` for as a compile-time constant
#: (any input width): the paper's net's 10 hidden units and 4 actions. Any other runs
#: :func:`_input_rows`.
CONSTANT_OUTER = (4, 10)
#: The batch sizes :func:`dqn_update` compiles :func:`_update` for as a compile-time constant:
#: Table I's 32. LLVM then knows every row loop's trip count (no remainder loops or run-time
#: checks). Any other batch runs the same code with a run-time size (the same bits).
CONSTANT_BATCH = (32,)

#: How a dispatched layer ran, the value :func:`_dense`, :func:`_param_grads` and
#: :func:`_input_grads` return (the kernels ignore it; ``tests/test_qnet.py`` reads it): both
#: lengths constant in explicit SIMD registers (:data:`CONSTANT_WEIGHT_SHAPES`), one length
#: constant (:data:`CONSTANT_INNER`, :data:`CONSTANT_OUTER`), run-time lengths, or BLAS.
SIMD, CONSTANT_LENGTH, RUN_TIME, BLAS = 0, 1, 2, 3

DISPATCH_SOURCE: dict[str, str] = {}


def _dispatcher(name: str, args: str, doc: str, cases: list[tuple[str, str, str]], otherwise: tuple[str, str]) -> Callable:
    """``name(args)``, compiled: for the first of ``cases`` (condition, call, returned value) whose
    condition holds, the call, then the value; else ``otherwise`` (call, value). Compiled as if
    written in this file (numba's cache keys it on this file)."""
    lines = [f"def {name}({args}):"]
    for condition, call, value in cases:
        lines += [f"    if {condition}:", f"        {call}", f"        return {value}"]
    lines += [f"    {otherwise[0]}", f"    return {otherwise[1]}", ""]
    DISPATCH_SOURCE[name] = "\n".join(lines)
    exec(compile(DISPATCH_SOURCE[name], __file__, "exec"), globals())
    function = globals()[name]
    function.__doc__ = doc
    return njit(cache=True)(function)


def _layer_dispatcher(
    name: str, args: str, doc: str, *, blas: str, simd: str, constant: tuple[str, str, tuple[int, ...]] | None, rest: str
) -> Callable:
    """A layer's dispatcher (:func:`_dispatcher`): ``blas`` for a layer of >= BLAS_MIN_WEIGHTS
    weights; ``simd`` (a template of ``{i}``, ``{o}``) for each shape of
    :data:`CONSTANT_WEIGHT_SHAPES`; ``constant`` = (condition, call, lengths), templates of ``{n}``,
    for each of its lengths; else ``rest``. Each call takes the layer's ``args``."""
    cases = [("n_out * n_in >= BLAS_MIN_WEIGHTS", f"{blas}({args})", "BLAS")]
    cases += [(f"n_in == {i} and n_out == {o}", simd.format(i=i, o=o), "SIMD") for i, o in CONSTANT_WEIGHT_SHAPES]
    if constant is not None:
        test, call, lengths = constant
        cases += [(test.format(n=n), call.format(n=n), "CONSTANT_LENGTH") for n in lengths]
    return _dispatcher(name, args, doc, cases, (f"{rest}({args})", "RUN_TIME"))


_dense = _layer_dispatcher(
    "_dense", "params, w, n_in, n_out, work, x, out, m, relu",
    """One layer forward on m rows, feature-major in the flat ``work``: :func:`_affine`'s chains, in
    explicit SIMD vectors for the shapes of :data:`CONSTANT_WEIGHT_SHAPES`
    (:func:`numerics.affine_chains`), else with the inner length a constant where it is one of
    :data:`CONSTANT_INNER`; or BLAS's product plus the bias for a layer of >= BLAS_MIN_WEIGHTS
    weights (:func:`_dense_blas`). Returns the path taken (:data:`SIMD`, ...).""",
    blas="_dense_blas",
    simd="numerics.affine_chains(params, w, work, x, out, m, relu, {i}, {o})",
    constant=("n_in == {n}", "_affine_constant(params, w, {n}, n_out, work, x, out, m, relu)", CONSTANT_INNER),
    rest="_affine_any",
)  # fmt: skip

_param_grads = _layer_dispatcher(
    "_param_grads", "deltas, out, acts, inp, grad, w, n_in, n_out, m",
    """A layer's dL/dW and dL/db into ``grad[w:]`` (the parameter layout): dW[o, i] = 0 + d[o, 0]
    a[i, 0] + d[o, 1] a[i, 1] + ... and db[o] = 0 + d[o, 0] + d[o, 1] + ..., chains over the rows
    in order; d = dL/d(output) at ``deltas[out:]``, a = the input at ``acts[inp:]``, both
    feature-major. :func:`_layer_chains` for the shapes of :data:`CONSTANT_WEIGHT_SHAPES`; else dW
    by :func:`_weight_rows` (BLAS for a layer of >= BLAS_MIN_WEIGHTS weights) and db by the units'
    chains side by side, over the rows. Returns the path taken.""",
    blas="_param_grads_blas",
    simd="_layer_chains(deltas, out, acts, inp, grad, w, {i}, {o}, m)",
    constant=None,
    rest="_param_grads_rows",
)  # fmt: skip

_input_grads = _layer_dispatcher(
    "_input_grads", "params, w, n_in, n_out, deltas, out, acts, inp, m",
    """dL/d(input) of a hidden layer into ``deltas[inp:]``: dh[i, r] = (0 + W[o=0, i] d[0, r] +
    W[1, i] d[1, r] + ...) times the ReLU derivative (1 where the input a[i, r] > 0, else 0), the
    chains over the outputs in order (:func:`_input_chains`: in explicit SIMD vectors for the shapes
    of :data:`CONSTANT_WEIGHT_SHAPES`, :func:`numerics.input_chains`, else with the output width a
    constant where it is one of :data:`CONSTANT_OUTER`); BLAS's W.T @ d (plus 0) for a layer of >=
    BLAS_MIN_WEIGHTS weights (:func:`_input_grads_blas`). Returns the path taken.""",
    blas="_input_grads_blas",
    simd="numerics.input_chains(params, w, deltas, out, acts, inp, m, {i}, {o})",
    constant=("n_out == {n}", "_input_chains_constant(params, w, n_in, {n}, deltas, out, acts, inp, m)", CONSTANT_OUTER),
    rest="_input_rows",
)  # fmt: skip

_BATCH = "eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch"
_update_batch = _dispatcher(
    "_update_batch", f"{_BATCH}, n",
    """:func:`_update` on a batch of ``n`` rows, compiled for ``n`` as a constant where it is one of
    :data:`CONSTANT_BATCH` (:func:`_update_constant`); returns the loss.""",
    [(f"n == {b}", f"loss = _update_constant({_BATCH}, {b})", "loss") for b in CONSTANT_BATCH],
    (f"loss = _update({_BATCH}, n)", "loss"),
)  # fmt: skip


@njit(cache=True)
def _dense_blas(params, w, n_in, n_out, work, x, out, m, relu):  # pragma: no cover - compiled
    """:func:`_dense` through BLAS's product, then the bias (and the ReLU): a layer of >=
    BLAS_MIN_WEIGHTS weights."""
    bias = w + n_out * n_in
    h = work[out : out + n_out * m].reshape(n_out, m)
    np.dot(params[w:bias].reshape(n_out, n_in), work[x : x + n_in * m].reshape(n_in, m), h)
    for o in range(n_out):
        b = params[bias + o]
        for r in range(m):
            v = h[o, r] + b
            h[o, r] = 0.0 if relu and v < 0.0 else v


@njit(cache=True)
def greedy_action(params, sizes, x, buf):  # pragma: no cover - compiled
    """np.argmax of the Q-values of one observation ``x`` (d,), the greedy action of most env steps
    (``buf`` is (2, >= max width)): :func:`forward`'s numbers on one row, without its workspace or
    a view of ``buf`` (a view and a reshape cost more than the arithmetic)."""
    return numerics.argmax(buf, _forward_one(params, sizes, x, buf), sizes[sizes.shape[0] - 1])


@njit(cache=True)
def _forward_one(params, sizes, x, buf):  # pragma: no cover - compiled
    """:func:`greedy_action`'s forward pass, the layers' outputs alternating between the two rows
    of ``buf`` (indexed in place, no views); returns the row holding the Q-values."""
    n_layers = sizes.shape[0] - 1
    for i in range(x.shape[0]):
        buf[0, _u(i)] = x[i]
    src, offset = 0, 0
    for k in range(n_layers):
        n_in, n_out = sizes[k], sizes[k + 1]
        dst, bias = 1 - src, offset + n_out * n_in
        relu = k < n_layers - 1
        if n_out * n_in >= BLAS_MIN_WEIGHTS:  # the zoo's 256 x 256 layer: BLAS is 10x faster
            _gemv_one(params, offset, n_in, n_out, buf, src, relu)
        else:
            for o in range(n_out):  # the chain of _affine: from the bias, over the inputs in order
                v = params[_u(bias + o)]
                w = offset + o * n_in
                for i in range(n_in):
                    v += params[_u(w + i)] * buf[_u(src), _u(i)]
                buf[_u(dst), _u(o)] = 0.0 if relu and v < 0.0 else v
        offset = bias + n_out
        src = dst
    return src


@njit(cache=True)
def _gemv_one(params, w, n_in, n_out, buf, src, relu):  # pragma: no cover - compiled
    """:func:`_forward_one`'s layer through BLAS's gemv, then the bias (and the ReLU), from row
    ``src`` of ``buf`` into the other row: a function of its own, so that its views and reshape
    stay out of the loops' path."""
    bias, dst = w + n_out * n_in, 1 - src
    np.dot(params[w:bias].reshape(n_out, n_in), buf[src, :n_in], buf[dst, :n_out])
    for o in range(n_out):
        v = buf[dst, o] + params[bias + o]
        buf[dst, o] = 0.0 if relu and v < 0.0 else v


def work_size(sizes: np.ndarray, rows: int) -> int:
    """Length of the 1-D workspace :func:`forward` needs for ``rows`` inputs: the input and
    every layer's output, feature-major."""
    return rows * int(sizes.sum())


@njit(cache=True)
def _forward_flat(params, sizes, x, work, m):  # pragma: no cover - compiled
    """The forward pass of :func:`forward` on the m rows of ``x``; returns where the Q-values start
    in ``work`` (activation j of the m rows at ``work[m * sum(sizes[:j]):]``, unit o's row at
    ``+ o m``). ``m`` is ``x.shape[0]``, passed on its own so that it can be a compile-time
    constant (:data:`CONSTANT_BATCH`)."""
    for i in range(sizes[0]):
        for r in range(m):
            work[_u(i * m + r)] = x[r, i]
    n_layers = sizes.shape[0] - 1
    w, inp = 0, 0
    for k in range(n_layers):
        n_in, n_out = sizes[k], sizes[k + 1]
        out = inp + m * n_in
        _dense(params, w, n_in, n_out, work, inp, out, m, k < n_layers - 1)
        w, inp = w + n_out * n_in + n_out, out
    return inp


@njit(cache=True)
def forward(params, sizes, x, work):  # pragma: no cover - compiled
    """Q-values of the rows of ``x`` (m, d): returns them feature-major, shape (actions, m), a view of
    the 1-D ``work`` (length :func:`work_size`) that keeps every layer's output (activation j at
    ``work[m * sum(sizes[:j]):]``, unit o's m values contiguous)."""
    m, n_actions = x.shape[0], sizes[sizes.shape[0] - 1]
    q = _forward_flat(params, sizes, x, work, m)
    return work[q : q + n_actions * m].reshape(n_actions, m)


@njit(cache=True)
def column_argmax(q, b):  # pragma: no cover - compiled
    """np.argmax over the actions of row b of a feature-major Q: the first maximum (the first
    NaN if there is one)."""
    best = 0
    for j in range(q.shape[0]):
        v = q[j, b]
        if v != v:
            return j
        if v > q[best, b]:
            best = j
    return best


@njit(cache=True)
def dqn_update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):  # pragma: no cover
    """One gradient step of Algorithm 3 on a mini-batch; returns the batch loss before the step.

    ``rows`` (B, 2d + 2) holds the batch as the replay memory stores it: [obs | next_obs | reward |
    terminated], d = ``sizes[0]`` the observation size (2 on the maze). ``rule`` is an
    :class:`UpdateRule`. Loss (``rule.loss_kind``): :data:`MSE` = mean over the batch of
    (y - Q(s, a))^2, y = r + gamma max_a' Q_target(s', a') (times 1 - terminated when
    ``terminal_mask``); :data:`MORVAN` = the same sum over B x n_actions (the off-action terms are
    0), i.e. MSE / n_actions, and its gradient. ``opt`` is :func:`new_optimizer_state`, ``step``
    the 1-based optimiser step (Adam's bias correction), ``scratch`` the workspaces of
    :func:`update_workspace` (B) as rows of one array: the evaluate net's activations, the target
    net's and dL/d(activation), each at the same offsets.
    """
    n = rows.shape[0]
    if scratch.shape[0] < 3 or scratch.shape[1] < n * sizes.sum():
        raise ValueError("scratch must be update_workspace(sizes, batch size)")
    return _update_batch(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n)


@njit(cache=True)
def _update_constant(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n):  # pragma: no cover
    """:func:`_update` compiled for this batch size (numba.literally)."""
    return _update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, literally(n))


@njit(cache=True)
def _update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n):  # pragma: no cover
    """:func:`dqn_update` on its batch of n = ``rows.shape[0]`` rows."""
    gamma, terminal_mask, optimizer, lr, loss_kind = rule
    n_layers = sizes.shape[0] - 1
    n_actions = sizes[n_layers]
    acts, target_acts, deltas = scratch[0], scratch[1], scratch[2]
    d = sizes[0]  # observation size
    # Q(s, .) and Q_target(s', .), (actions, n) from ``top`` in both workspaces (the same offsets)
    top = _forward_flat(eval_params, sizes, rows[:, 0:d], acts, n)
    _forward_flat(target_params, sizes, rows[:, d : 2 * d], target_acts, n)
    # TD error at the taken actions, in this order: y = ((max q' [* (1 - t)]) * gamma) + r. The max
    # over the actions as np.maximum.reduce (NaN propagates), for all rows at once (a
    # select in SIMD lanes, no branch), into the target workspace's input slot (s', already used)
    best = target_acts
    for b in range(n):
        best[_u(b)] = target_acts[_u(top + b)]
    for j in range(1, n_actions):
        for b in range(n):
            y, v = best[_u(b)], target_acts[_u(top + j * n + b)]
            best[_u(b)] = v if y == y and (v > y or v != v) else y
    for j in range(top, top + n_actions * n):
        deltas[j] = 0.0
    loss = 0.0
    denominator = n if loss_kind == MSE else n * n_actions  # Morvan: batch x actions
    scale = 2.0 / denominator
    for b in range(n):
        y = best[b]
        if terminal_mask:
            y *= 1.0 - rows[b, 2 * d + 1]
        y *= gamma
        y += rows[b, 2 * d]
        at = top + actions[b] * n + b
        err = acts[at] - y
        loss += err * err
        deltas[at] = err * scale  # dL/dq: 2 err / B (MSE) at the taken action
    loss /= denominator
    # backward, last layer first; the gradient lands in opt[0] in the parameter layout
    grad = opt[0]
    w, out = grad.shape[0], top
    for k in range(n_layers - 1, -1, -1):
        n_in, n_out = sizes[k], sizes[k + 1]
        w -= n_out * n_in + n_out
        inp = out - n_in * n
        _param_grads(deltas, out, acts, inp, grad, w, n_in, n_out, n)
        if k > 0:
            _input_grads(eval_params, w, n_in, n_out, deltas, out, acts, inp, n)
        out = inp
    _optimizer_step(eval_params, opt, optimizer, lr, step)
    return loss


def update_workspace(sizes: np.ndarray, rows: int) -> np.ndarray:
    """The workspaces :func:`dqn_update` takes for a batch of ``rows``, as the rows of one array: the
    evaluate net's activations, the target net's and dL/d(activation), each laid out as
    :func:`work_size` says."""
    return np.zeros((3, work_size(sizes, rows)))


@njit(cache=True)
def _param_grads_blas(deltas, out, acts, inp, grad, w, n_in, n_out, m):  # pragma: no cover - compiled
    """:func:`_param_grads` through BLAS's d @ a.T, then the bias chains: a layer of >=
    BLAS_MIN_WEIGHTS weights."""
    bias = w + n_out * n_in
    delta = deltas[out : out + n_out * m].reshape(n_out, m)
    a = acts[inp : inp + n_in * m].reshape(n_in, m)
    np.dot(delta, a.T, grad[w:bias].reshape(n_out, n_in))
    _bias_grads(deltas, out, grad, bias, n_out, m)


@njit(cache=True)
def _param_grads_rows(deltas, out, acts, inp, grad, w, n_in, n_out, m):  # pragma: no cover - compiled
    """:func:`_param_grads` for any shape: dW by :func:`_weight_rows`, then the bias chains."""
    _weight_rows(deltas, out, acts, inp, grad, w, n_in, n_out, m)
    _bias_grads(deltas, out, grad, w + n_out * n_in, n_out, m)


@njit(cache=True)
def _bias_grads(deltas, out, grad, bias, n_out, m):  # pragma: no cover - compiled
    """db[o] = 0 + d[o, 0] + d[o, 1] + ... into ``grad[bias:]``, the units' chains side by side over
    the rows."""
    for o in range(n_out):
        grad[bias + o] = 0.0
    for r in range(m):
        for o in range(n_out):
            grad[_u(bias + o)] += deltas[_u(out + o * m + r)]


@njit(cache=True)
def _layer_chains(deltas, out, acts, inp, grad, w, n_in, n_out, m):  # pragma: no cover - compiled
    """:func:`_param_grads` for a compile-time constant shape (numba.literally): the weights' and
    biases' chains in explicit SIMD registers, :func:`numerics.layer_chains` (the same bits as
    :func:`_weight_rows` and the bias chains: ``tests/test_qnet.py``)."""
    numerics.layer_chains(deltas, out, acts, inp, grad, w, m, literally(n_in), literally(n_out))


@njit(cache=True)
def _weight_rows(deltas, out, acts, inp, grad, w, n_in, n_out, m):  # pragma: no cover - compiled
    """:func:`_param_grads_rows`' dW for any shape: four weight chains interleaved (one chain alone waits
    on its additions), each over the rows in order."""
    for o in range(n_out):
        do, go = out + o * m, w + o * n_in
        i = 0
        while i + 4 <= n_in:
            a0, a1, a2, a3 = inp + i * m, inp + (i + 1) * m, inp + (i + 2) * m, inp + (i + 3) * m
            s0 = s1 = s2 = s3 = 0.0
            for r in range(m):
                v = deltas[_u(do + r)]
                s0 += v * acts[_u(a0 + r)]
                s1 += v * acts[_u(a1 + r)]
                s2 += v * acts[_u(a2 + r)]
                s3 += v * acts[_u(a3 + r)]
            grad[go + i], grad[go + i + 1], grad[go + i + 2], grad[go + i + 3] = s0, s1, s2, s3
            i += 4
        while i < n_in:
            s, ai = 0.0, inp + i * m
            for r in range(m):
                s += deltas[_u(do + r)] * acts[_u(ai + r)]
            grad[go + i] = s
            i += 1


@njit(cache=True)
def _input_grads_blas(params, w, n_in, n_out, deltas, out, acts, inp, m):  # pragma: no cover - compiled
    """:func:`_input_grads` through BLAS's W.T @ d (plus 0), then the ReLU derivative: a layer of >=
    BLAS_MIN_WEIGHTS weights."""
    below = deltas[inp : inp + n_in * m].reshape(n_in, m)
    np.dot(params[w : w + n_out * n_in].reshape(n_out, n_in).T, deltas[out : out + n_out * m].reshape(n_out, m),
           below)  # fmt: skip
    for i in range(n_in):
        for r in range(m):
            below[i, r] += 0.0
    _relu_derivative(deltas, acts, inp, inp + n_in * m)


@njit(cache=True)
def _input_rows(params, w, n_in, n_out, deltas, out, acts, inp, m):  # pragma: no cover - compiled
    """:func:`_input_grads`' chains for a run-time ``n_out``: each chain advances one output at a time
    over an input's whole row of m values (rows innermost: contiguous, SIMD), then the ReLU derivative."""
    for i in range(n_in):
        row = inp + i * m
        for r in range(m):
            deltas[_u(row + r)] = 0.0
        for o in range(n_out):
            wi, do = params[w + o * n_in + i], out + o * m
            for r in range(m):
                deltas[_u(row + r)] += wi * deltas[_u(do + r)]
    _relu_derivative(deltas, acts, inp, inp + n_in * m)


@njit(cache=True)
def _relu_derivative(deltas, acts, start, stop):  # pragma: no cover - compiled
    """deltas[j] times the ReLU derivative at the layer's input, for start <= j < stop: 1 where
    acts[j] > 0, else 0 (so a NaN or infinite delta there becomes NaN, as numpy's product)."""
    for j in range(start, stop):
        deltas[_u(j)] *= 1.0 if acts[_u(j)] > 0.0 else 0.0


@njit(cache=True)
def _input_chains(params, w, n_in, n_out, deltas, out, acts, inp, m):  # pragma: no cover - compiled
    """:func:`_input_grads`' chains for a constant ``n_out`` (:func:`_input_chains_constant`): for each
    input i and row r, one chain from 0 over the outputs in order, then the ReLU derivative; LLVM
    unrolls the chain and runs the rows in SIMD lanes, the chain in registers (the same bits as
    :func:`_input_rows`: ``tests/test_qnet.py``)."""
    for i in range(n_in):
        row = inp + i * m
        for r in range(m):
            s = 0.0
            for o in range(n_out):
                s += params[_u(w + o * n_in + i)] * deltas[_u(out + o * m + r)]
            deltas[_u(row + r)] = s * (1.0 if acts[_u(row + r)] > 0.0 else 0.0)  # ReLU derivative


@njit(cache=True)
def _input_chains_constant(params, w, n_in, n_out, deltas, out, acts, inp, m):  # pragma: no cover - compiled
    """:func:`_input_chains` compiled for this value of ``n_out`` (numba.literally)."""
    _input_chains(params, w, n_in, literally(n_out), deltas, out, acts, inp, m)


@njit(cache=True)
def _optimizer_step(p, opt, optimizer, lr, step):  # pragma: no cover - compiled
    """torch.optim's SGD / RMSprop / Adam, each operation rounded as the numpy oracle rounds it,
    and TF1's RMSPropOptimizer (:data:`TF1_RMSPROP`) as its CPU kernel rounds it. A first loop
    updates the averages and takes the square roots (SIMD), a second divides (LLVM leaves a loop
    with a division scalar on some CPUs, so the roots are not made to wait for it; Table I's
    RMSprop divides in SIMD, :func:`numerics.divide`); the roots pass through ``opt[3]``."""
    if opt.shape[0] < 4 or opt.shape[1] < p.shape[0]:
        raise ValueError("opt must be new_optimizer_state(n_params): 4 rows of n_params")
    g, sq, m, root = opt[0], opt[1], opt[2], opt[3]
    if optimizer == SGD:
        for j in range(p.shape[0]):
            p[j] -= g[j] * lr
    elif optimizer == RMSPROP:  # v = a v + (1-a) g^2; p -= lr g / (sqrt(v) + eps)
        for j in range(p.shape[0]):
            sq[j] = sq[j] * _ALPHA + (g[j] * g[j]) * (1.0 - _ALPHA)
            root[j] = numerics.sqrt(sq[j]) + _EPS
        numerics.divide(g, root, root, p.shape[0])  # g / (sqrt(v) + eps), in SIMD
        for j in range(p.shape[0]):
            p[j] -= root[j] * lr
    elif optimizer == TF1_RMSPROP:  # TF1's ApplyRMSProp, momentum 0: ms += (g^2 - ms)(1 - rho)
        for j in range(p.shape[0]):
            sq[j] += (g[j] * g[j] - sq[j]) * (1.0 - _TF1_RHO)
            root[j] = numerics.sqrt(sq[j] + _TF1_EPS)
        for j in range(p.shape[0]):
            p[j] -= (g[j] * lr) / root[j]
    else:  # Adam
        bc1 = 1.0 - _BETA1 ** float(step)
        bc2 = 1.0 - _BETA2 ** float(step)
        root_bc2 = math.sqrt(bc2)
        step_size = lr / bc1
        for j in range(p.shape[0]):
            m[j] = m[j] * _BETA1 + (1.0 - _BETA1) * g[j]
            sq[j] = sq[j] * _BETA2 + (g[j] * g[j]) * (1.0 - _BETA2)
            root[j] = numerics.sqrt(sq[j])
        for j in range(p.shape[0]):
            p[j] -= (m[j] / (root[j] / root_bc2 + _EPS)) * step_size


def q_table(flat: np.ndarray | list[float], hidden: tuple[int, ...], obs: np.ndarray) -> np.ndarray:
    """Q-values of ``obs`` (shape (n, 2)), shape (n, 4), from a stored flat parameter vector:
    ``RunResult.final_state["eval_net"]`` (layer by layer the ``nn.Linear`` weight (out, in)
    row-major, then its bias), through the trainer's own :func:`forward`."""
    params = np.ascontiguousarray(flat, dtype=np.float64)
    sizes = layer_sizes(hidden)
    expected = int(sum(o * i + o for i, o in itertools.pairwise(sizes)))
    if params.shape != (expected,):
        raise ValueError(f"a {'-'.join(map(str, sizes))} net has {expected} parameters, got {params.shape}")
    x = np.ascontiguousarray(obs, dtype=np.float64)
    return forward(params, sizes, x, np.empty(work_size(sizes, len(x)))).T.copy()
