"""Small compiled numeric helpers of the kernels: numpy's argmax and numpy's pairwise summation,
bit for bit, IEEE 754's square root as a SIMD-friendly intrinsic, a dense layer's chains and a
division in explicit SIMD registers (forward :func:`affine_chains`, dL/d(input)
:func:`input_chains`, dL/dW and dL/db :func:`layer_chains`, :func:`divide`, and the bench's
floor probe :func:`multiply_add`),
``time.perf_counter``'s clock (:func:`perf_counter`), in nopython mode, and a kernel's records
without numba's reference counting (:func:`borrowed`).

The explicit-SIMD helpers are LLVM IR written with llvmlite's builder. Each vector lane computes one
scalar chain in the order the readable loops in ``paper_repro.agent.qnet`` write it, so the bits do
not depend on the lane count, the CPU or its SIMD width: ``tests/test_qnet.py`` ties each to those
loops and to numpy.

They live apart from the trainer so that ``trainer.py`` reads as Algorithm 3 and nothing else.
"""

from __future__ import annotations

import time

import numpy as np
from llvmlite import ir
from numba import njit, objmode, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = [
    "LANE_REGISTERS",
    "ROW_LANES",
    "affine_chains",
    "argmax",
    "borrowed",
    "divide",
    "input_chains",
    "layer_chains",
    "multiply_add",
    "pairwise_sum",
    "perf_counter",
    "sqrt",
]

_F64, _I64 = ir.DoubleType(), ir.IntType(64)
_VEC = ir.VectorType(_F64, 4)  # 4 float64 lanes: one AVX2 register (two SSE2 ones)


def _i64(value: int) -> ir.Constant:
    """An int64 constant of the generated IR."""
    return ir.Constant(_I64, value)


def _element(builder: ir.IRBuilder, ptr: ir.Value, *terms: ir.Value) -> ir.Value:
    """&ptr[sum of terms] in the generated IR."""
    index = terms[0]
    for t in terms[1:]:
        index = builder.add(index, t)
    return builder.gep(ptr, [index], inbounds=True)


def _splat(builder: ir.IRBuilder, x: ir.Value, lanes: int) -> ir.Value:
    """``x`` in every lane of a vector of ``lanes`` (``x`` itself for one lane)."""
    if lanes == 1:
        return x
    vec = ir.VectorType(x.type, lanes)
    one = builder.insert_element(ir.Constant(vec, None), x, _i64(0))
    return builder.shuffle_vector(one, ir.Constant(vec, None), ir.Constant(ir.VectorType(ir.IntType(32), lanes), [0] * lanes))


def _lanes_of(lanes: int) -> ir.Type:
    """float64 in ``lanes`` lanes: a vector type, or float64 itself for one lane."""
    return ir.VectorType(_F64, lanes) if lanes > 1 else _F64


def _compiled_cpu_features() -> list[str]:
    """The CPU features numba compiles for, as numba reads them (``NUMBA_CPU_FEATURES``, else the
    host's), e.g. ``["+avx2", "-avx512f", ...]``."""
    from numba.core import codegen, config

    features = config.CPU_FEATURES if config.CPU_FEATURES is not None else codegen.get_host_cpu_features()
    return features.split(",")


#: float64 lanes of :func:`affine_chains`' and :func:`input_chains`' vectors: 8 (one AVX-512
#: register) where numba compiles for a CPU with AVX-512F, else 4 (one AVX2 register, two SSE2
#: ones). A choice of speed only: every lane is one scalar chain, so the bits do not depend on it.
ROW_LANES = 8 if "+avx512f" in _compiled_cpu_features() else 4


@intrinsic
def sqrt(typingctx, x):  # pragma: no cover - compiled
    """IEEE 754's correctly rounded square root of a float64, as LLVM's ``llvm.sqrt.f64``: the same
    value as ``math.sqrt`` (libm's ``sqrt``, correctly rounded too), but numba calls libm's as a
    function with an errno branch, which keeps a loop scalar, where the intrinsic runs in SIMD lanes.
    ``tests/test_qnet.py`` checks the two agree bit for bit."""
    if not (isinstance(x, types.Float) and x.bitwidth == 64):
        return None

    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(_F64, [_F64]), "llvm.sqrt.f64")
        return builder.call(fn, args)

    return types.float64(types.float64), codegen


@intrinsic
def divide(typingctx, num, den, out, n):  # pragma: no cover - compiled
    """out[j] = num[j] / den[j] for j < n, each quotient correctly rounded (IEEE 754), four at a time
    in an explicit ``<4 x double>`` division, the last n % 4 one by one; 1-D C-contiguous float64
    arrays, indexed without bounds checks (``out`` may be ``num`` or ``den``). The same bits as
    the scalar loop, but LLVM's vectoriser leaves a loop with a division scalar on CPUs whose
    vector division it prices high, where a vector division of four still costs about two scalar
    ones (``tests/test_qnet.py``)."""
    sig = types.void(num, den, out, types.intp)

    def codegen(context, builder, signature, args):
        num_ptr, den_ptr, out_ptr = (context.make_array(signature.args[j])(context, builder, args[j]).data
                                     for j in range(3))  # fmt: skip

        def quotients(lanes, j):  # out[j : j + lanes] = num / den
            num, den = (builder.load(_rows(builder, ptr, lanes, j), align=8) for ptr in (num_ptr, den_ptr))
            builder.store(builder.fdiv(num, den), _rows(builder, out_ptr, lanes, j), align=8)

        _row_loops(builder, args[3], 4, quotients)
        return context.get_dummy_value()

    return sig, codegen


#: How many 4-lane sums :func:`layer_chains` keeps in registers in one pass over the rows: 12,
#: with the pass's vectors of d and a broadcast input, fills AVX2's 16 vector registers.
LANE_REGISTERS = 12


@intrinsic
def layer_chains(typingctx, d, d_at, a, a_at, grad, w, m, n_in, n_out):  # pragma: no cover - compiled
    """A dense layer's gradient from its m rows, into ``grad`` in the parameter layout (W (n_out,
    n_in) row-major at ``grad[w:]``, then b): dW[o, i] = 0 + d[o, 0] a[i, 0] + d[o, 1] a[i, 1] + ...
    and db[o] = 0 + d[o, 0] + d[o, 1] + ..., one chain per weight and bias from 0 over the rows in
    order, each product rounded, then added (nothing fused). d = dL/d(output) (n_out rows of m values
    at ``d[d_at:]``) and a = the input (n_in rows of m at ``a[a_at:]``) are feature-major; all three
    arrays 1-D C-contiguous float64, indexed without bounds checks.

    The chains run in explicit 4-lane vectors (LLVM's ``<4 x double>``), four units to a vector
    (the last one padded with zeros): per row, each vector of d (gathered from its units' rows)
    times the broadcast a[i, r] is added to its (i, vector) sum, and d itself to the bias sums, up
    to :data:`LANE_REGISTERS` sums in registers in one pass over the rows (the inputs in groups).
    Why written in LLVM IR: numba's loop vectoriser leaves chains this short scalar, and LLVM's SLP
    vectoriser, which would pack them, is off in numba (known miscompilations). Each lane is the
    scalar chain, so the bits do not depend on the CPU or its SIMD width (``tests/test_qnet.py``
    ties them to numpy's chain). ``n_in`` and ``n_out`` must be compile-time constants
    (``numba.literally``): the generated code unrolls over them."""
    if not (isinstance(n_in, types.IntegerLiteral) and isinstance(n_out, types.IntegerLiteral)):
        return None
    inputs, units = n_in.literal_value, n_out.literal_value
    vectors = -(-units // 4)
    group = max(1, LANE_REGISTERS // vectors)
    sig = types.void(d, types.intp, a, types.intp, grad, types.intp, types.intp, n_in, n_out)

    def codegen(context, builder, signature, args):
        d_ptr, a_ptr, g_ptr = (context.make_array(signature.args[j])(context, builder, args[j]).data for j in (0, 2, 4))
        d_at, a_at, w, m = args[1], args[3], args[5], args[6]
        zero = ir.Constant(_VEC, [0.0] * 4)

        def element(ptr, *terms):  # &ptr[sum of terms]
            return _element(builder, ptr, *terms)

        # the chains' inputs: 0..n_in-1 the weights' (times a[i, r]), n_in the bias's (times 1)
        for first in range(0, inputs + 1, group):  # one pass over the rows per group of inputs
            group_inputs = range(first, min(inputs + 1, first + group))
            chains = [(i, v) for i in group_inputs for v in range(vectors)]
            before = builder.basic_block
            loop, done = builder.append_basic_block("chains"), builder.append_basic_block("chains.done")
            builder.cbranch(builder.icmp_signed(">", m, _i64(0)), loop, done)
            builder.position_at_end(loop)
            r = builder.phi(_I64)
            sums = {key: builder.phi(_VEC) for key in chains}
            d_r = []  # d[4v : 4v + 4, r]
            for v in range(vectors):
                vec = zero
                for lane in range(min(4, units - 4 * v)):
                    x = builder.load(element(d_ptr, d_at, builder.mul(_i64(4 * v + lane), m), r))
                    vec = builder.insert_element(vec, x, _i64(lane))
                d_r.append(vec)
            added = {}
            for i in group_inputs:
                if i == inputs:  # the bias: 0 + d[o, 0] + d[o, 1] + ...
                    for v in range(vectors):
                        added[i, v] = builder.fadd(sums[i, v], d_r[v])
                    continue
                x = builder.load(element(a_ptr, a_at, builder.mul(_i64(i), m), r))
                x4 = _splat(builder, x, 4)
                for v in range(vectors):
                    added[i, v] = builder.fadd(sums[i, v], builder.fmul(d_r[v], x4))
            r_next = builder.add(r, _i64(1))
            r.add_incoming(_i64(0), before)
            r.add_incoming(r_next, loop)
            for key in chains:
                sums[key].add_incoming(zero, before)
                sums[key].add_incoming(added[key], loop)
            builder.cbranch(builder.icmp_signed("<", r_next, m), loop, done)
            builder.position_at_end(done)
            final = {key: builder.phi(_VEC) for key in chains}
            for (i, v), value in final.items():
                value.add_incoming(zero, before)
                value.add_incoming(added[i, v], loop)
                for lane in range(min(4, units - 4 * v)):  # the padding lanes are dropped
                    o = 4 * v + lane
                    at = units * inputs + o if i == inputs else o * inputs + i
                    builder.store(builder.extract_element(value, _i64(lane)), element(g_ptr, w, _i64(at)))
        return context.get_dummy_value()

    return sig, codegen


def _row_loops(builder: ir.IRBuilder, m: ir.Value, lanes: int, body) -> None:
    """``body(lanes, r)`` for the rows r < m: ``lanes`` rows at a time, then the last m % lanes one by
    one (``body(1, r)``); ``lanes`` a power of two."""
    blocks = builder.and_(m, _i64(-lanes))
    for step, start, stop in ((lanes, _i64(0), blocks), (1, blocks, m)):
        before = builder.basic_block
        loop, done = builder.append_basic_block(f"rows.{step}"), builder.append_basic_block(f"rows.{step}.done")
        builder.cbranch(builder.icmp_signed("<", start, stop), loop, done)
        builder.position_at_end(loop)
        r = builder.phi(_I64)
        r.add_incoming(start, before)
        body(step, r)
        r_next = builder.add(r, _i64(step))
        r.add_incoming(r_next, builder.basic_block)
        builder.cbranch(builder.icmp_signed("<", r_next, stop), loop, done)
        builder.position_at_end(done)


def _rows(builder: ir.IRBuilder, ptr: ir.Value, lanes: int, *terms: ir.Value) -> ir.Value:
    """The address of ``ptr[sum of terms :]`` as a pointer to ``lanes`` float64 (a vector, or one)."""
    return builder.bitcast(_element(builder, ptr, *terms), _lanes_of(lanes).as_pointer())


def _literal_shape(n_in, n_out) -> tuple[int, int] | None:
    if isinstance(n_in, types.IntegerLiteral) and isinstance(n_out, types.IntegerLiteral):
        return n_in.literal_value, n_out.literal_value
    return None


@intrinsic
def affine_chains(typingctx, p, w, work, x, out, m, relu, n_in, n_out):  # pragma: no cover - compiled
    """A dense layer forward on m rows, feature-major in ``work``: work[out + o m + r] = b[o] + W[o, 0]
    work[x + r] + W[o, 1] work[x + m + r] + ..., one chain per unit and row from the bias over the
    inputs in order, each product rounded, then added (nothing fused); then, if ``relu``, a value
    below 0 becomes 0 (NaN and -0.0 stay). W (n_out, n_in) row-major at ``p[w:]``, b right after
    it; ``p`` and ``work`` 1-D C-contiguous float64 arrays, indexed without bounds checks; the
    input and output rows must not overlap.

    The rows run in explicit vectors of :data:`ROW_LANES` (LLVM's ``<8 x double>`` on AVX-512: numba's
    loop vectoriser stays at 4 lanes there), the inputs of a block of rows loaded once and every
    unit's chain unrolled in registers; the last m % ROW_LANES rows one by one. Each lane is the
    scalar chain of ``qnet._affine`` (``tests/test_qnet.py``). ``n_in`` and ``n_out`` must be
    compile-time constants (``numba.literally``): the generated code unrolls over them."""
    shape = _literal_shape(n_in, n_out)
    if shape is None:
        return None
    inputs, units = shape
    sig = types.void(p, types.intp, work, types.intp, types.intp, types.intp, types.boolean, n_in, n_out)

    def codegen(context, builder, signature, args):
        p_ptr, work_ptr = (context.make_array(signature.args[j])(context, builder, args[j]).data for j in (0, 2))
        w, x, out, m, relu = args[1], args[3], args[4], args[5], args[6]

        def rows(lanes, r):
            zero = ir.Constant(_lanes_of(lanes), None)
            xs = [builder.load(_rows(builder, work_ptr, lanes, x, builder.mul(_i64(i), m), r), align=8)
                  for i in range(inputs)]  # fmt: skip
            relu_lanes = _splat(builder, relu, lanes)
            for o in range(units):
                s = _splat(builder, builder.load(_element(builder, p_ptr, w, _i64(units * inputs + o))), lanes)
                for i in range(inputs):
                    weight = builder.load(_element(builder, p_ptr, w, _i64(o * inputs + i)))
                    s = builder.fadd(s, builder.fmul(_splat(builder, weight, lanes), xs[i]))
                s = builder.select(builder.and_(builder.fcmp_ordered("<", s, zero), relu_lanes), zero, s)
                builder.store(s, _rows(builder, work_ptr, lanes, out, builder.mul(_i64(o), m), r), align=8)

        _row_loops(builder, m, ROW_LANES, rows)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def input_chains(typingctx, p, w, deltas, d_at, acts, a_at, m, n_in, n_out):  # pragma: no cover - compiled
    """A hidden layer's dL/d(input) on m rows, feature-major: deltas[a_at + i m + r] = (0 + W[0, i]
    deltas[d_at + r] + W[1, i] deltas[d_at + m + r] + ...) times the ReLU derivative (1 where
    acts[a_at + i m + r] > 0, else 0: a NaN or infinite sum there becomes NaN), one chain per input
    and row from 0 over the outputs in order, each product rounded, then added (nothing fused). W
    (n_out, n_in) row-major at ``p[w:]``; ``deltas[d_at:]`` holds dL/d(output) (n_out rows of m);
    all 1-D C-contiguous float64 arrays, indexed without bounds checks; the two ranges of
    ``deltas`` must not overlap.

    The rows run in explicit vectors of :data:`ROW_LANES`, as in :func:`affine_chains`. Each lane
    is the scalar chain of ``qnet._input_chains`` (``tests/test_qnet.py``). ``n_in`` and ``n_out``
    must be compile-time constants (``numba.literally``)."""
    shape = _literal_shape(n_in, n_out)
    if shape is None:
        return None
    inputs, units = shape
    sig = types.void(p, types.intp, deltas, types.intp, acts, types.intp, types.intp, n_in, n_out)

    def codegen(context, builder, signature, args):
        p_ptr, d_ptr, a_ptr = (context.make_array(signature.args[j])(context, builder, args[j]).data for j in (0, 2, 4))
        w, d_at, a_at, m = args[1], args[3], args[5], args[6]

        def rows(lanes, r):
            zero, one = ir.Constant(_lanes_of(lanes), None), _splat(builder, ir.Constant(_F64, 1.0), lanes)
            ds = [builder.load(_rows(builder, d_ptr, lanes, d_at, builder.mul(_i64(o), m), r), align=8)
                  for o in range(units)]  # fmt: skip
            for i in range(inputs):
                s = zero
                for o in range(units):
                    weight = builder.load(_element(builder, p_ptr, w, _i64(o * inputs + i)))
                    s = builder.fadd(s, builder.fmul(_splat(builder, weight, lanes), ds[o]))
                at = (a_at, builder.mul(_i64(i), m), r)
                active = builder.fcmp_ordered(">", builder.load(_rows(builder, a_ptr, lanes, *at), align=8), zero)
                builder.store(builder.fmul(s, builder.select(active, one, zero)), _rows(builder, d_ptr, lanes, *at), align=8)

        _row_loops(builder, m, ROW_LANES, rows)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def multiply_add(typingctx, y, a, b):  # pragma: no cover - compiled
    """y[i] = y[i] * a + b for every i of a 1-D C-contiguous float64 array (unfused), in explicit
    vectors of :data:`ROW_LANES` float64, four at a time (the widest the update's kernels use: 8
    lanes on AVX-512, where LLVM's own vectoriser would stop at 4), the rest one by one: the
    bench's floor probe (``paper_repro.bench.probe_gflops``)."""
    sig = types.void(y, types.float64, types.float64)
    lanes = ROW_LANES

    def codegen(context, builder, signature, args):
        y_ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr, n = y_ary.data, builder.extract_value(y_ary.shape, 0)

        def block(width, i):  # four vectors of `lanes`, or one element
            for k in range(4 if width > 1 else 1):
                step = lanes if width > 1 else 1
                at = _rows(builder, ptr, step, i, ir.Constant(i.type, k * step))
                x = builder.fmul(builder.load(at, align=8), _splat(builder, args[1], step))
                builder.store(builder.fadd(x, _splat(builder, args[2], step)), at, align=8)

        _row_loops(builder, n, 4 * lanes, block)
        return context.get_dummy_value()

    return sig, codegen


def _borrow(context, builder, ty: types.Type, value: ir.Value) -> ir.Value:
    """``value`` (of numba type ``ty``) with every array's meminfo and parent NULL, in (named)
    tuples too, nested or not; anything else as it is."""
    if isinstance(ty, types.Array):
        ary = context.make_array(ty)(context, builder, value)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(ty, types.BaseTuple):
        for k, member in enumerate(ty.types):
            value = builder.insert_value(value, _borrow(context, builder, member, builder.extract_value(value, k)), k)
    return value


@intrinsic
def borrowed(typingctx, record):  # pragma: no cover - compiled
    """``record`` (an array, or a tuple or named tuple holding arrays) with no reference counting:
    each array's meminfo (numba's reference count) and parent set to NULL, the same data, shape,
    strides and type. numba increments and decrements an array's count around every call of a
    function that can fail (allocate, raise, call one that can) and does not get inlined: an atomic
    add each, for every array of every record passed, dozens per env step. On NULL it does
    nothing. The kernels entered from Python borrow their records first (``trainer.run_episodes``):
    the caller's arrays stay alive until the kernel returns, and a borrowed array must not be
    returned or kept past that. Arrays allocated inside (a mini-batch's indices) are counted as
    usual."""
    if not isinstance(record, types.Array | types.BaseTuple):
        return None

    def codegen(context, builder, signature, args):
        return _borrow(context, builder, signature.args[0], args[0])

    return record(record), codegen


@njit(cache=True)
def argmax(a, row, n):  # pragma: no cover - compiled
    """np.argmax(a[row, :n]) of a 2-D array, without the view (about 40 ns a call on the greedy
    action's path): the first maximum (the first NaN if there is one)."""
    best = 0
    for j in range(n):
        v = a[row, j]
        if v != v:
            return j
        if v > a[row, best]:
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


#: Whether ``time.perf_counter`` reads ``clock_gettime(CLOCK_MONOTONIC)`` (Linux), which compiled
#: code can then call itself (:func:`perf_counter`).
PERF_COUNTER_IS_MONOTONIC = time.get_clock_info("perf_counter").implementation == "clock_gettime(CLOCK_MONOTONIC)"


@intrinsic
def _monotonic_seconds(typingctx):  # pragma: no cover - compiled
    """libc's ``clock_gettime(CLOCK_MONOTONIC)`` in seconds, as CPython's perf_counter converts it
    (the nanoseconds as a double, divided by 1e9)."""
    i32 = ir.IntType(32)

    def codegen(context, builder, signature, args):
        timespec = ir.LiteralStructType([_I64, _I64])  # (tv_sec, tv_nsec): two 64-bit fields on LP64
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(i32, [i32, timespec.as_pointer()]),
                                            "clock_gettime")  # fmt: skip
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(i32, time.CLOCK_MONOTONIC), ts])
        sec, nsec = (builder.load(builder.gep(ts, [ir.Constant(i32, 0), ir.Constant(i32, k)])) for k in (0, 1))
        ns = builder.add(builder.mul(sec, ir.Constant(_I64, 10**9)), nsec)
        return builder.fdiv(builder.sitofp(ns, _F64), ir.Constant(_F64, 1e9))

    return types.float64(), codegen


if PERF_COUNTER_IS_MONOTONIC:

    @njit(cache=True)
    def perf_counter():  # pragma: no cover - compiled
        """``time.perf_counter()`` from compiled code: the same clock, read by calling
        ``clock_gettime`` directly (about 0.03 µs, where an ``objmode`` block costs about 0.4)."""
        return _monotonic_seconds()

else:

    @njit(cache=True)
    def perf_counter():  # pragma: no cover - compiled
        """``time.perf_counter()`` from compiled code, through an ``objmode`` block (about 0.4 µs)."""
        with objmode(t="float64"):
            t = time.perf_counter()
        return t
