"""The compiled dispatch of ``paper_repro.agent.qnet``, generated from its tables
(``CONSTANT_WEIGHT_SHAPES``, ``CONSTANT_INNER``, ``CONSTANT_OUTER``, ``CONSTANT_BATCH``,
``CONSTANT_NETS``) by ``qnet.dispatch_source()``: do not edit; ``nox -s dispatch`` rewrites it and
``tests/test_qnet.py`` checks that it is current.

The layer dispatchers (``_dense``, ``_param_grads``, ``_input_grads``) and ``_update_batch`` choose
a path at run time (numba compiles every branch); ``FORWARD`` and ``UPDATE`` hold each constant
net's forward pass and update written out layer by layer (one path per layer, every shape and
offset a constant), which ``qnet.planned_forward`` and ``qnet.planned_update`` pick while compiling."""

from typing import Any

from numba import njit

from paper_repro.agent import numerics

#: ``paper_repro.agent.qnet``, whose kernels these call (numba reads it when it compiles them): set
#: by qnet when it loads, as it imports this module (so the two do not import each other).
qnet: Any = None


@njit(cache=True)
def _dense(params, w, n_in, n_out, work, x, out, m, relu):  # pragma: no cover - compiled
    """One layer forward on m rows, feature-major in the flat ``work`` (qnet._affine's chains); returns the path taken (qnet.SIMD, ...)."""
    if n_out * n_in >= qnet.BLAS_MIN_WEIGHTS:
        qnet._dense_blas(params, w, n_in, n_out, work, x, out, m, relu)
        return qnet.BLAS
    if n_in == 2 and n_out == 10:
        numerics.affine_chains(params, w, work, x, out, m, relu, 2, 10)
        return qnet.SIMD
    if n_in == 10 and n_out == 10:
        numerics.affine_chains(params, w, work, x, out, m, relu, 10, 10)
        return qnet.SIMD
    if n_in == 10 and n_out == 4:
        numerics.affine_chains(params, w, work, x, out, m, relu, 10, 4)
        return qnet.SIMD
    if n_in == 2:
        qnet._affine_constant(params, w, 2, n_out, work, x, out, m, relu)
        return qnet.CONSTANT_LENGTH
    if n_in == 10:
        qnet._affine_constant(params, w, 10, n_out, work, x, out, m, relu)
        return qnet.CONSTANT_LENGTH
    qnet._affine_any(params, w, n_in, n_out, work, x, out, m, relu)
    return qnet.RUN_TIME


@njit(cache=True)
def _param_grads(deltas, out, acts, inp, grad, w, n_in, n_out, m):  # pragma: no cover - compiled
    """A layer's dL/dW and dL/db into ``grad[w:]`` (qnet._weight_rows' and the bias chains); returns the path taken."""
    if n_out * n_in >= qnet.BLAS_MIN_WEIGHTS:
        qnet._param_grads_blas(deltas, out, acts, inp, grad, w, n_in, n_out, m)
        return qnet.BLAS
    if n_in == 2 and n_out == 10:
        numerics.layer_chains(deltas, out, acts, inp, grad, w, m, 2, 10)
        return qnet.SIMD
    if n_in == 10 and n_out == 10:
        numerics.layer_chains(deltas, out, acts, inp, grad, w, m, 10, 10)
        return qnet.SIMD
    if n_in == 10 and n_out == 4:
        numerics.layer_chains(deltas, out, acts, inp, grad, w, m, 10, 4)
        return qnet.SIMD
    qnet._param_grads_rows(deltas, out, acts, inp, grad, w, n_in, n_out, m)
    return qnet.RUN_TIME


@njit(cache=True)
def _input_grads(params, w, n_in, n_out, deltas, out, acts, inp, m):  # pragma: no cover - compiled
    """dL/d(input) of a hidden layer into ``deltas[inp:]`` (qnet._input_chains' chains, times the ReLU derivative); returns the path taken."""
    if n_out * n_in >= qnet.BLAS_MIN_WEIGHTS:
        qnet._input_grads_blas(params, w, n_in, n_out, deltas, out, acts, inp, m)
        return qnet.BLAS
    if n_in == 2 and n_out == 10:
        numerics.input_chains(params, w, deltas, out, acts, inp, m, 2, 10)
        return qnet.SIMD
    if n_in == 10 and n_out == 10:
        numerics.input_chains(params, w, deltas, out, acts, inp, m, 10, 10)
        return qnet.SIMD
    if n_in == 10 and n_out == 4:
        numerics.input_chains(params, w, deltas, out, acts, inp, m, 10, 4)
        return qnet.SIMD
    if n_out == 4:
        qnet._input_chains_constant(params, w, n_in, 4, deltas, out, acts, inp, m)
        return qnet.CONSTANT_LENGTH
    if n_out == 10:
        qnet._input_chains_constant(params, w, n_in, 10, deltas, out, acts, inp, m)
        return qnet.CONSTANT_LENGTH
    qnet._input_rows(params, w, n_in, n_out, deltas, out, acts, inp, m)
    return qnet.RUN_TIME


@njit(cache=True)
def _update_batch(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n):  # pragma: no cover - compiled
    """qnet._update on a batch of ``n`` rows, compiled for ``n`` as a constant where it is one of
    qnet.CONSTANT_BATCH (qnet._update_constant); returns the loss."""
    if n == 32:
        return qnet._update_constant(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, 32)
    return qnet._update(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch, n)


@njit(cache=True)
def _forward_2_10_10_4(params, x, work, m):  # pragma: no cover - compiled
    """qnet._forward_flat for the 2-10-10-4 net on m rows."""
    for i in range(2):
        for r in range(m):
            work[qnet._u(i * m + r)] = x[r, i]
    numerics.affine_chains(params, 0, work, 0, 2 * m, m, True, 2, 10)
    numerics.affine_chains(params, 30, work, 2 * m, 12 * m, m, True, 10, 10)
    numerics.affine_chains(params, 140, work, 12 * m, 22 * m, m, False, 10, 4)
    return 22 * m


@njit(cache=True)
def _forward_2_10_10_4_b32(params, x, work):  # pragma: no cover - compiled
    """qnet._forward_flat for the 2-10-10-4 net on 32 rows."""
    for i in range(2):
        for r in range(32):
            work[qnet._u(i * 32 + r)] = x[r, i]
    numerics.affine_chains(params, 0, work, 0, 2 * 32, 32, True, 2, 10)
    numerics.affine_chains(params, 30, work, 2 * 32, 12 * 32, 32, True, 10, 10)
    numerics.affine_chains(params, 140, work, 12 * 32, 22 * 32, 32, False, 10, 4)
    return 22 * 32


@njit(cache=True)
def _update_2_10_10_4_b32(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):  # pragma: no cover
    """qnet._update for the 2-10-10-4 net on a batch of 32 rows."""
    _, _, optimizer, lr, _ = rule
    acts, target_acts, deltas = scratch[0], scratch[1], scratch[2]
    top = _forward_2_10_10_4_b32(eval_params, rows[:, 0:2], acts)
    _forward_2_10_10_4_b32(target_params, rows[:, 2:4], target_acts)
    loss = qnet._td_error(rows, actions, rule, acts, target_acts, deltas, top, 32, 4, 2)
    grad = opt[0]
    numerics.layer_chains(deltas, 22 * 32, acts, 12 * 32, grad, 140, 32, 10, 4)
    numerics.input_chains(eval_params, 140, deltas, 22 * 32, acts, 12 * 32, 32, 10, 4)
    numerics.layer_chains(deltas, 12 * 32, acts, 2 * 32, grad, 30, 32, 10, 10)
    numerics.input_chains(eval_params, 30, deltas, 12 * 32, acts, 2 * 32, 32, 10, 10)
    numerics.layer_chains(deltas, 2 * 32, acts, 0, grad, 0, 32, 2, 10)
    qnet._optimizer_step(eval_params, opt, optimizer, lr, step)
    return loss


@njit(cache=True)
def _update_2_10_10_4(eval_params, target_params, sizes, rows, actions, rule, opt, step, scratch):  # pragma: no cover
    """qnet._update for the 2-10-10-4 net on a batch of n rows."""
    n = rows.shape[0]
    _, _, optimizer, lr, _ = rule
    acts, target_acts, deltas = scratch[0], scratch[1], scratch[2]
    top = _forward_2_10_10_4(eval_params, rows[:, 0:2], acts, n)
    _forward_2_10_10_4(target_params, rows[:, 2:4], target_acts, n)
    loss = qnet._td_error(rows, actions, rule, acts, target_acts, deltas, top, n, 4, 2)
    grad = opt[0]
    numerics.layer_chains(deltas, 22 * n, acts, 12 * n, grad, 140, n, 10, 4)
    numerics.input_chains(eval_params, 140, deltas, 22 * n, acts, 12 * n, n, 10, 4)
    numerics.layer_chains(deltas, 12 * n, acts, 2 * n, grad, 30, n, 10, 10)
    numerics.input_chains(eval_params, 30, deltas, 12 * n, acts, 2 * n, n, 10, 10)
    numerics.layer_chains(deltas, 2 * n, acts, 0, grad, 0, n, 2, 10)
    qnet._optimizer_step(eval_params, opt, optimizer, lr, step)
    return loss


#: Each constant net's forward pass: (params, x, work, m) -> where the Q-values start in work.
FORWARD = {(2, 10, 10, 4): _forward_2_10_10_4}
#: Each constant net's update for a constant batch (or None: any batch), qnet.dqn_update's arguments.
UPDATE = {((2, 10, 10, 4), 32): _update_2_10_10_4_b32, ((2, 10, 10, 4), None): _update_2_10_10_4}
