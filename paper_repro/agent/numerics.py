"""Small compiled numeric helpers of the kernels: numpy's argmax and numpy's pairwise summation,
bit for bit, and IEEE 754's square root as a SIMD-friendly intrinsic, in nopython mode.

They live apart from the trainer so that ``trainer.py`` reads as Algorithm 3 and nothing else.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["argmax", "pairwise_sum", "sqrt"]


@intrinsic
def sqrt(typingctx, x):  # pragma: no cover - compiled
    """IEEE 754's correctly rounded square root of a float64, as LLVM's ``llvm.sqrt.f64``: the same
    value as ``math.sqrt`` (libm's ``sqrt``, correctly rounded too), but numba calls libm's as a
    function with an errno branch, which keeps a loop scalar, where the intrinsic runs in SIMD lanes.
    ``tests/test_qnet.py`` checks the two agree bit for bit."""
    if not (isinstance(x, types.Float) and x.bitwidth == 64):
        return None

    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.DoubleType(), [ir.DoubleType()]),
                                            "llvm.sqrt.f64")  # fmt: skip
        return builder.call(fn, args)

    return types.float64(types.float64), codegen


@njit(cache=True)
def argmax(q):  # pragma: no cover - compiled
    """np.argmax of a vector: the first maximum (the first NaN if there is one)."""
    best = 0
    for j in range(q.shape[0]):
        if q[j] != q[j]:
            return j
        if q[j] > q[best]:
            best = j
    return best


@njit(cache=True)
def _pairwise_block(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise-summation leaf: n <= 128 elements, eight running sums."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = a[lo : lo + 8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def pairwise_sum(a):  # pragma: no cover - compiled
    """np.sum(a) of a 1-D array, bit for bit: numpy's pairwise summation (split in halves rounded
    down to a multiple of 8 until <= 128 elements), as a post-order walk with explicit stacks
    (numba cannot cache a recursive function)."""
    nodes = np.empty((64, 3), dtype=np.int64)  # (lo, n, children pushed?)
    values = np.empty(64)
    nodes[0, 0], nodes[0, 1], nodes[0, 2] = 0, a.size, 0
    top, n_values = 0, 0
    while top >= 0:
        lo, n, expanded = nodes[top, 0], nodes[top, 1], nodes[top, 2]
        top -= 1
        if n <= 128:
            values[n_values] = _pairwise_block(a, lo, n)
            n_values += 1
        elif expanded:
            n_values -= 1
            values[n_values - 1] = values[n_values - 1] + values[n_values]  # left + right
        else:
            n2 = n // 2
            n2 -= n2 % 8
            for row in ((lo, n, 1), (lo + n2, n - n2, 0), (lo, n2, 0)):  # the left half on top
                top += 1
                nodes[top, 0], nodes[top, 1], nodes[top, 2] = row
    return values[0]
