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
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from numba import literally, njit, types
from numba.core import cgutils
from numba.extending import NativeValue, models, overload, register_model, typeof_impl, unbox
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
    "NetPlan",
    "UpdateRule",
    "build_mlp",
    "column_argmax",
    "copy_into",
    "dispatch_source",
    "dqn_update",
    "flush_subnormals",
    "forward",
    "greedy_action",
    "init_params",
    "layer_path",
    "layer_sizes",
    "net_plan",
    "new_optimizer_state",
    "one_blas_thread",
    "planned_forward",
    "planned_greedy",
    "planned_update",
    "q_table",
    "update_workspace",
    "work_size",
    "write_dispatch",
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
# constant only where the constant is spelled out at the call (numba.literally), so the dispatchers
# are written out from these tables as if-chains by :func:`dispatch_source` into the committed file
# ``paper_repro/agent/qnet_dispatch.py`` (``nox -s dispatch`` rewrites it; ``tests/test_qnet.py``
# checks it is current): adding a shape, a net or a batch size is one entry here. numba compiles
# every branch of an if-chain, so a run's kernels come from the unrolled net of
# :data:`CONSTANT_NETS` its :class:`NetPlan` names (chosen while compiling, by
# :func:`planned_update` and :func:`planned_forward`): only the paths that run are compiled.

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
#: The nets (layer sizes) whose forward pass and update are written out layer by layer, every
#: shape and offset a constant, each layer's path chosen from the tables above when the file is
#: generated: the paper's net. A trainer's run of such a net compiles only its own layers' paths
#: (:class:`NetPlan`); any other net runs the dispatchers' if-chains (every path compiled).
CONSTANT_NETS = ((2, 10, 10, 4),)

#: How a dispatched layer ran, the value :func:`_dense`, :func:`_param_grads` and
#: :func:`_input_grads` return (the kernels ignore it; ``tests/test_qnet.py`` reads it): both
#: lengths constant in explicit SIMD registers (:data:`CONSTANT_WEIGHT_SHAPES`), one length
#: constant (:data:`CONSTANT_INNER`, :data:`CONSTANT_OUTER`), run-time lengths, or BLAS.
SIMD, CONSTANT_LENGTH, RUN_TIME, BLAS = 0, 1, 2, 3
_PATH_NAMES = {SIMD: "SIMD", CONSTANT_LENGTH: "CONSTANT_LENGTH", RUN_TIME: "RUN_TIME", BLAS: "BLAS"}


class _Case(NamedTuple):
    """One branch of a layer dispatcher: taken for a layer (n_in, n_out) where ``applies``; the
    call's function and arguments (names of the dispatcher's arguments, or constants)."""

    condition: str
    applies: Callable[[int, int], bool]
    function: str
    args: tuple[str, ...]
    path: int


#: The layer dispatchers' arguments, in order.
_LAYER_ARGS = {
    "_dense": ("params", "w", "n_in", "n_out", "work", "x", "out", "m", "relu"),
    "_param_grads": ("deltas", "out", "acts", "inp", "grad", "w", "n_in", "n_out", "m"),
    "_input_grads": ("params", "w", "n_in", "n_out", "deltas", "out", "acts", "inp", "m"),
}


def _layer_cases(name: str) -> list[_Case]:
    """The branches of layer dispatcher ``name`` in order, from the tables (the last always applies)."""
    args = _LAYER_ARGS[name]
    blas, simd, constant, rest = {
        "_dense": ("qnet._dense_blas", "numerics.affine_chains", "qnet._affine_constant", "qnet._affine_any"),
        "_param_grads": ("qnet._param_grads_blas", "numerics.layer_chains", None, "qnet._param_grads_rows"),
        "_input_grads": ("qnet._input_grads_blas", "numerics.input_chains", "qnet._input_chains_constant",
                         "qnet._input_rows"),
    }[name]  # fmt: skip
    cases = [_Case("n_out * n_in >= qnet.BLAS_MIN_WEIGHTS", lambda i, o: i * o >= BLAS_MIN_WEIGHTS, blas, args, BLAS)]
    for i, o in CONSTANT_WEIGHT_SHAPES:
        if name == "_dense":
            simd_args = ("params", "w", "work", "x", "out", "m", "relu", str(i), str(o))
        elif name == "_input_grads":
            simd_args = ("params", "w", "deltas", "out", "acts", "inp", "m", str(i), str(o))
        else:
            simd_args = ("deltas", "out", "acts", "inp", "grad", "w", "m", str(i), str(o))
        cases.append(_Case(f"n_in == {i} and n_out == {o}", lambda a, b, i=i, o=o: (a, b) == (i, o), simd,
                           simd_args, SIMD))  # fmt: skip
    if name == "_dense":
        for n in CONSTANT_INNER:
            cases.append(_Case(f"n_in == {n}", lambda a, b, n=n: a == n, constant,
                               tuple(str(n) if a == "n_in" else a for a in args), CONSTANT_LENGTH))  # fmt: skip
    if name == "_input_grads":
        for n in CONSTANT_OUTER:
            cases.append(_Case(f"n_out == {n}", lambda a, b, n=n: b == n, constant,
                               tuple(str(n) if a == "n_out" else a for a in args), CONSTANT_LENGTH))  # fmt: skip
    return [*cases, _Case("", lambda i, o: True, rest, args, RUN_TIME)]


def layer_path(name: str, n_in: int, n_out: int) -> int:
    """The path (:data:`SIMD`, ...) layer dispatcher ``name`` takes for a layer of this shape."""
    return next(c.path for c in _layer_cases(name) if c.applies(n_in, n_out))


def _call(case: _Case, env: dict[str, str]) -> str:
    return f"{case.function}({', '.join(env.get(a, a) for a in case.args)})"


def _layer_dispatcher_source(name: str) -> str:
    args = ", ".join(_LAYER_ARGS[name])
    lines = ["@njit(cache=True)", f"def {name}({args}):  # pragma: no cover - compiled",
             f'    """{_DISPATCH_DOCS[name]}"""']  # fmt: skip
    for case in _layer_cases(name):
        body = [f"    {_call(case, {})}", f"    return qnet.{_PATH_NAMES[case.path]}"]
        if case.condition:
            lines += [f"    if {case.condition}:", *("    " + b for b in body)]
        else:
            lines += body
    return "\n".join(lines)


_DISPATCH_DOCS = {
    "_dense": "One layer forward on m rows, feature-major in the flat ``work`` (qnet._affine's chains); "
    "returns the path taken (qnet.SIMD, ...).",
    "_param_grads": "A layer's dL/dW and dL/db into ``grad[w:]`` (qnet._weight_rows' and the bias chains); "
    "returns the path taken.",
    "_input_grads": "dL/d(input) of a hidden layer into ``deltas[inp:]`` (qnet._input_chains' chains, times "
    "the ReLU derivative); returns the path taken.",
}

_BATCH_ARGS = "eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch"


def _net_tag(sizes: tuple[int, ...]) -> str:
    return "_".join(map(str, sizes))


def _forward_source(sizes: tuple[int, ...], m: str, suffix: str) -> list[str]:
    """The forward pass of net ``sizes`` on ``m`` rows (a name or a constant), layer by layer."""
    tag = _net_tag(sizes)
    args = "params, x, work" + (", m" if m == "m" else "")
    lines = ["@njit(cache=True)", f"def _forward_{tag}{suffix}({args}):  # pragma: no cover - compiled",
             f'    """qnet._forward_flat for the {"-".join(map(str, sizes))} net on {m} rows."""',
             f"    for i in range({sizes[0]}):", f"        for r in range({m}):",
             f"            work[qnet._u(i * {m} + r)] = x[r, i]"]  # fmt: skip
    w, rows = 0, 0
    n_layers = len(sizes) - 1
    for k, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        env = {"params": "params", "w": str(w), "n_in": str(n_in), "n_out": str(n_out), "work": "work",
               "x": _times(rows, m), "out": _times(rows + n_in, m), "m": m, "relu": str(k < n_layers - 1)}  # fmt: skip
        case = next(c for c in _layer_cases("_dense") if c.applies(n_in, n_out))
        lines.append(f"    {_call(case, env)}")
        w, rows = w + n_out * n_in + n_out, rows + n_in
    lines.append(f"    return {_times(rows, m)}")
    return lines


def _times(c: int, m: str) -> str:
    return "0" if c == 0 else f"{c} * {m}"


def _update_source(sizes: tuple[int, ...], batch: int | None) -> list[list[str]]:
    """:func:`_update` for net ``sizes`` on a batch of ``batch`` rows (None: run-time), its layers
    written out (forward, then backward last layer first)."""
    tag, m = _net_tag(sizes), "n" if batch is None else str(batch)
    suffix = "" if batch is None else f"_b{batch}"
    d, n_actions = sizes[0], sizes[-1]
    blocks = [_forward_source(sizes, m, suffix)] if batch is not None else []
    fwd = f"_forward_{tag}{suffix}"
    fwd_m = "" if batch is not None else ", n"
    lines = ["@njit(cache=True)", f"def _update_{tag}{suffix}({_BATCH_ARGS}):  # pragma: no cover",
              f'    """qnet._update for the {"-".join(map(str, sizes))} net on a batch of {m} rows."""']  # fmt: skip
    if batch is None:
        lines.append("    n = rows.shape[0]")
    lines += ["    _, _, optimizer, lr, _ = rule",
              "    acts, target_acts, deltas = scratch[0], scratch[1], scratch[2]",
              f"    top = {fwd}(eval_params, rows[:, 0:{d}], acts{fwd_m})",
              f"    {fwd}(target_params, rows[:, {d}:{2 * d}], target_acts{fwd_m})",
              f"    loss = qnet._td_error(rows, actions, rule, acts, target_acts, deltas, top, {m}, {n_actions}, {d})",
              "    grad = opt[0]"]  # fmt: skip
    offsets, w, rows = [], 0, 0
    for n_in, n_out in itertools.pairwise(sizes):
        offsets.append((w, rows, n_in, n_out))
        w, rows = w + n_out * n_in + n_out, rows + n_in
    for k in range(len(offsets) - 1, -1, -1):
        w, rows, n_in, n_out = offsets[k]
        env = {"w": str(w), "n_in": str(n_in), "n_out": str(n_out), "out": _times(rows + n_in, m),
               "inp": _times(rows, m), "m": m, "params": "eval_params"}  # fmt: skip
        case = next(c for c in _layer_cases("_param_grads") if c.applies(n_in, n_out))
        lines.append(f"    {_call(case, env)}")
        if k > 0:
            case = next(c for c in _layer_cases("_input_grads") if c.applies(n_in, n_out))
            lines.append(f"    {_call(case, env)}")
    lines += ["    qnet._optimizer_step(eval_params, opt, optimizer, lr, step)", "    return loss"]
    return [*blocks, lines]


def dispatch_source() -> str:
    """The text of ``paper_repro/agent/qnet_dispatch.py``, from the tables above."""
    head = [
        '"""The compiled dispatch of ``paper_repro.agent.qnet``, generated from its tables',
        "(``CONSTANT_WEIGHT_SHAPES``, ``CONSTANT_INNER``, ``CONSTANT_OUTER``, ``CONSTANT_BATCH``,",
        "``CONSTANT_NETS``) by ``qnet.dispatch_source()``: do not edit; ``nox -s dispatch`` rewrites it and",
        "``tests/test_qnet.py`` checks that it is current.",
        "",
        "The layer dispatchers (``_dense``, ``_param_grads``, ``_input_grads``) and ``_update_batch`` choose",
        "a path at run time (numba compiles every branch); ``FORWARD`` and ``UPDATE`` hold each constant",
        "net's forward pass and update written out layer by layer (one path per layer, every shape and",
        'offset a constant), which ``qnet.planned_forward`` and ``qnet.planned_update`` pick while compiling."""',
        "",
        "from typing import Any",
        "",
        "from numba import njit",
        "",
        "from paper_repro.agent import numerics",
        "",
        "#: ``paper_repro.agent.qnet``, whose kernels these call (numba reads it when it compiles them): set",
        "#: by qnet when it loads, as it imports this module (so the two do not import each other).",
        "qnet: Any = None",
    ]
    parts = [_layer_dispatcher_source(name) for name in _LAYER_ARGS]
    batch_lines = ["@njit(cache=True)", f"def _update_batch({_BATCH_ARGS}, n):  # pragma: no cover - compiled",
                   '    """qnet._update on a batch of ``n`` rows, compiled for ``n`` as a constant where it is one of',
                   '    qnet.CONSTANT_BATCH (qnet._update_constant); returns the loss."""']  # fmt: skip
    for b in CONSTANT_BATCH:
        batch_lines += [f"    if n == {b}:", f"        return qnet._update_constant({_BATCH_ARGS}, {b})"]
    batch_lines.append(f"    return qnet._update({_BATCH_ARGS}, n)")
    parts.append("\n".join(batch_lines))
    for sizes in CONSTANT_NETS:
        blocks = [_forward_source(sizes, "m", "")]
        for b in CONSTANT_BATCH:
            blocks += _update_source(sizes, b)
        blocks += _update_source(sizes, None)
        parts += ["\n".join(lines) for lines in blocks]
    forward = ", ".join(f"{s!r}: _forward_{_net_tag(s)}" for s in CONSTANT_NETS)
    update = ", ".join(
        [f"({s!r}, {b}): _update_{_net_tag(s)}_b{b}" for s in CONSTANT_NETS for b in CONSTANT_BATCH]
        + [f"({s!r}, None): _update_{_net_tag(s)}" for s in CONSTANT_NETS]
    )
    tail = ["#: Each constant net's forward pass: (params, x, work, m) -> where the Q-values start in work.",
            f"FORWARD = {{{forward}}}",
            "#: Each constant net's update for a constant batch (or None: any batch), qnet.dqn_update's arguments.",
            f"UPDATE = {{{update}}}", ""]  # fmt: skip
    return "\n\n\n".join(["\n".join(head), *parts, "\n".join(tail)])


DISPATCH_FILE = Path(__file__).with_name("qnet_dispatch.py")


def write_dispatch() -> Path:
    """Rewrite ``qnet_dispatch.py`` from the tables (``nox -s dispatch``)."""
    DISPATCH_FILE.write_text(dispatch_source())
    return DISPATCH_FILE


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
        relu = k < n_layers - 1
        if n_out * n_in >= BLAS_MIN_WEIGHTS:  # the zoo's 256 x 256 layer: BLAS is 10x faster
            _gemv_one(params, offset, n_in, n_out, buf, src, relu)
        else:
            _chains_one(params, offset, n_in, n_out, buf, src, relu)
        offset += n_out * n_in + n_out
        src = 1 - src
    return src


@njit(cache=True)
def _forward_one_chains(params, sizes, x, buf):  # pragma: no cover - compiled
    """:func:`_forward_one` for a net with no layer of >= BLAS_MIN_WEIGHTS weights (no BLAS path
    compiled: :func:`planned_greedy`)."""
    n_layers = sizes.shape[0] - 1
    for i in range(x.shape[0]):
        buf[0, _u(i)] = x[i]
    src, offset = 0, 0
    for k in range(n_layers):
        n_in, n_out = sizes[k], sizes[k + 1]
        _chains_one(params, offset, n_in, n_out, buf, src, k < n_layers - 1)
        offset += n_out * n_in + n_out
        src = 1 - src
    return src


@njit(cache=True, inline="always")
def _chains_one(params, offset, n_in, n_out, buf, src, relu):  # pragma: no cover - compiled
    """:func:`_forward_one`'s layer as chains (those of :func:`_affine`: from the bias, over the
    inputs in order), from row ``src`` of ``buf`` into the other row."""
    dst, bias = 1 - src, offset + n_out * n_in
    for o in range(n_out):
        v = params[_u(bias + o)]
        w = offset + o * n_in
        for i in range(n_in):
            v += params[_u(w + i)] * buf[_u(src), _u(i)]
        buf[_u(dst), _u(o)] = 0.0 if relu and v < 0.0 else v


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


# ----------------------------------------------------------- the run's net, chosen while compiling


@dataclass(frozen=True)
class NetPlan:
    """A run's layer sizes and batch, as a type: numba compiles a kernel that takes one (the trainer's
    ``Learner.plan``) for these values, and :func:`planned_update` and :func:`planned_forward` pick
    the net's written-out kernels (:data:`CONSTANT_NETS`, ``qnet_dispatch``) while compiling, so that
    no other path is compiled; a net outside the table gets :func:`dqn_update` and :func:`forward`.
    Not a tuple: numba's dispatcher would type a tuple by its elements' types, not their values."""

    sizes: tuple[int, ...]
    batch: int


def net_plan(sizes: np.ndarray | tuple[int, ...], batch: int) -> NetPlan:
    """The :class:`NetPlan` of a net of these layer sizes trained on batches of ``batch`` rows."""
    return NetPlan(tuple(int(s) for s in sizes), int(batch))


class NetPlanType(types.Dummy):
    """numba's type of a :class:`NetPlan`: its values are part of the type (no data at run time)."""

    def __init__(self, sizes: tuple[int, ...], batch: int) -> None:
        self.sizes, self.batch = sizes, batch
        super().__init__(f"NetPlan({'-'.join(map(str, sizes))}, batch {batch})")


@typeof_impl.register(NetPlan)
def _typeof_plan(value: NetPlan, context: object) -> NetPlanType:
    return NetPlanType(value.sizes, value.batch)


register_model(NetPlanType)(models.OpaqueModel)


@unbox(NetPlanType)
def _unbox_plan(typ: NetPlanType, obj: object, c: object) -> NativeValue:
    return NativeValue(c.context.get_dummy_value(), is_error=cgutils.false_bit)


def planned_update(plan, eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):
    """:func:`dqn_update` through the kernels of ``plan`` (a :class:`NetPlan`): in compiled code its
    net's written-out update (``qnet_dispatch.UPDATE``), for its batch as a constant where it is one
    of :data:`CONSTANT_BATCH`; the same bits as :func:`dqn_update`."""
    return dqn_update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch)


def planned_forward(plan, params, sizes, x, work):
    """:func:`forward` through the kernels of ``plan`` (a :class:`NetPlan`): in compiled code its
    net's written-out forward pass (``qnet_dispatch.FORWARD``); the same bits as :func:`forward`."""
    return forward(params, sizes, x, work)


def planned_greedy(plan, params, sizes, x, buf):
    """:func:`greedy_action` for the net of ``plan`` (a :class:`NetPlan`): in compiled code, for a net
    with no layer of >= BLAS_MIN_WEIGHTS weights, without the BLAS path; the same action."""
    return greedy_action(params, sizes, x, buf)


@overload(planned_greedy)
def _planned_greedy(plan, params, sizes, x, buf):
    if not isinstance(plan, NetPlanType):
        return None
    n_actions = plan.sizes[-1]
    if any(i * o >= BLAS_MIN_WEIGHTS for i, o in itertools.pairwise(plan.sizes)):

        def generic(plan, params, sizes, x, buf):
            return greedy_action(params, sizes, x, buf)

        return generic

    def impl(plan, params, sizes, x, buf):
        return numerics.argmax(buf, _forward_one_chains(params, sizes, x, buf), n_actions)

    return impl


@overload(planned_update)
def _planned_update(plan, eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):
    if not isinstance(plan, NetPlanType):
        return None
    kernel = _dispatch.UPDATE.get((plan.sizes, plan.batch), _dispatch.UPDATE.get((plan.sizes, None)))
    if kernel is None:  # a net outside CONSTANT_NETS: the run-time dispatch

        def generic(plan, eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):
            return dqn_update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch)

        return generic
    batch, work = plan.batch, plan.batch * sum(plan.sizes)

    def impl(plan, eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):
        if rows.shape[0] != batch or scratch.shape[0] < 3 or scratch.shape[1] < work:
            raise ValueError("rows and scratch must hold the plan's batch (update_workspace)")
        return kernel(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch)

    return impl


@overload(planned_forward)
def _planned_forward(plan, params, sizes, x, work):
    if not isinstance(plan, NetPlanType):
        return None
    kernel = _dispatch.FORWARD.get(plan.sizes)
    if kernel is None:

        def generic(plan, params, sizes, x, work):
            return forward(params, sizes, x, work)

        return generic
    n_actions = plan.sizes[-1]

    def impl(plan, params, sizes, x, work):
        m = x.shape[0]
        q = kernel(params, x, work, m)
        return work[q : q + n_actions * m].reshape(n_actions, m)

    return impl


@njit(cache=True)
def _update_constant(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n):  # pragma: no cover
    """:func:`_update` compiled for this batch size (numba.literally)."""
    return _update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, literally(n))


@njit(cache=True)
def _update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n):  # pragma: no cover
    """:func:`dqn_update` on its batch of n = ``rows.shape[0]`` rows."""
    _, _, optimizer, lr, _ = rule
    n_layers = sizes.shape[0] - 1
    n_actions = sizes[n_layers]
    acts, target_acts, deltas = scratch[0], scratch[1], scratch[2]
    d = sizes[0]  # observation size
    # Q(s, .) and Q_target(s', .), (actions, n) from ``top`` in both workspaces (the same offsets)
    top = _forward_flat(eval_params, sizes, rows[:, 0:d], acts, n)
    _forward_flat(target_params, sizes, rows[:, d : 2 * d], target_acts, n)
    loss = _td_error(rows, actions, rule, acts, target_acts, deltas, top, n, n_actions, d)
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


@njit(cache=True)
def _td_error(rows, actions, rule, acts, target_acts, deltas, top, n, n_actions, d):  # pragma: no cover
    """:func:`_update`'s loss on its batch of n rows from both nets' Q-values (at ``top`` in ``acts`` and
    ``target_acts``), and dL/dq at the taken actions into ``deltas`` (0 elsewhere); returns the loss."""
    gamma, terminal_mask, _, _, loss_kind = rule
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


from paper_repro.agent import qnet_dispatch as _dispatch  # noqa: E402  - its kernels call this module's

_dispatch.qnet = sys.modules[__name__]

_dense, _param_grads, _input_grads = _dispatch._dense, _dispatch._param_grads, _dispatch._input_grads
_update_batch = _dispatch._update_batch
