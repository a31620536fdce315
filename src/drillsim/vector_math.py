"""exp and log over whole arrays in SIMD lanes, for the compiled kernels: glibc's vector math
library (libmvec) called from numba.

A cell and stage of the solver takes 22 exponentials and logarithms (the friction law 12, the
face pressures 8, the momentum fluxes 2); the C library's scalar exp and log cost ≈ 5 ns each
on the benchmark machine, libmvec's 8-lane AVX-512 versions ≈ 0.7 ns per element. numba itself
vectorises such loops only with Intel's SVML, which PyPI's llvmlite is not built with, so the
kernels gather the arguments of one function into a row of a 2-D array and call `exp_row` /
`log_row` on it.

What is chosen, once per process at import:

* `LANES = 8`: `_ZGVeN8v_exp` / `_ZGVeN8v_log` (AVX-512F);
* `LANES = 4`: `_ZGVdN4v_exp` / `_ZGVdN4v_log` (AVX2);
* `LANES = 0`: no libmvec or neither instruction set: the C library's scalar exp and log.

libmvec's results are within 4 ulp of the exact value (glibc's manual; measured ≤ 2 ulp from
the C library's exp and log, `tests/test_vector_math.py`) and depend on the argument alone, not
on its lane or its position in the row: a row's tail shorter than a vector is computed in a full
vector whose spare lanes repeat the row's last element. So the same number gives the same result
wherever it sits, which is what lets the plain-numpy solver (`drillsim.solver.vectorised`)
reproduce the compiled one bit for bit by calling `exp` / `log` below.

Compiled kernels that call these functions hold a reference to libmvec's symbols. numba's cache
keys them by the CPU and its features, which decide `LANES` wherever glibc (≥ 2.22 on x86-64)
ships libmvec; a cache folder shared with a system without it (musl, say) on the same CPU would
not be told apart.
"""

import ctypes.util
import math

import llvmlite.binding as llvm
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from drillsim.jit import jit


def _choose_lanes():
    """(lanes, libmvec's name suffix letter) for this CPU; (0, "") without libmvec."""
    features = llvm.get_host_cpu_features()
    if features.get("avx512f", False):
        lanes, isa = 8, "e"
    elif features.get("avx2", False):
        lanes, isa = 4, "d"
    else:
        return 0, ""
    # glibc's soname first: ctypes.util.find_library runs ldconfig or a compiler (≈ 10–50 ms of
    # every FMU's start-up)
    for find in (lambda: "libmvec.so.1", lambda: ctypes.util.find_library("mvec")):
        name = find()
        if name is None:
            continue
        try:
            llvm.load_library_permanently(name)
        except RuntimeError:
            continue
        return lanes, isa
    return 0, ""


LANES, _ISA = _choose_lanes()


def _row_intrinsic(function, lanes, isa):
    """A numba intrinsic `f(a, row)`: a[row, :] ← function(a[row, :]) in place for a 2-D float64
    C array, by libmvec's vector function: full vectors, then the row's last, partial vector
    (lanes past the end load the last element again and store its result over it, so they
    rewrite it with the same value). Generated inline, with no call and no reference count."""
    vector = ir.VectorType(ir.DoubleType(), lanes)
    symbol = f"_ZGV{isa}N{lanes}v_{function}"

    @intrinsic
    def row_inplace(typingctx, arr, row):
        if not (isinstance(arr, types.Array) and arr.ndim == 2 and arr.layout == "C"
                and arr.dtype == types.float64 and arr.mutable and isinstance(row, types.Integer)):
            return None

        def codegen(context, builder, signature, args):
            a = context.make_array(signature.args[0])(context, builder, args[0])
            r = context.cast(builder, args[1], signature.args[1], types.intp)
            _rows, length = cgutils.unpack_tuple(builder, a.shape, 2)
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vector, [vector]),
                                                symbol)
            base = builder.gep(a.data, [builder.mul(r, length)])
            width = ir.Constant(length.type, lanes)
            full = builder.udiv(length, width)
            with cgutils.for_range(builder, full) as loop:
                ptr = builder.bitcast(builder.gep(base, [builder.mul(loop.index, width)]),
                                      vector.as_pointer())
                builder.store(builder.call(fn, [builder.load(ptr, align=8)]), ptr, align=8)
            start = builder.mul(full, width)
            with builder.if_then(builder.icmp_signed("<", start, length)):
                last = builder.sub(length, ir.Constant(length.type, 1))
                value = ir.Constant(vector, ir.Undefined)
                pointers = []
                for k in range(lanes):
                    index = builder.add(start, ir.Constant(length.type, k))
                    index = builder.select(builder.icmp_signed("<=", index, last), index, last)
                    ptr = builder.gep(base, [index])
                    pointers.append(ptr)
                    value = builder.insert_element(value, builder.load(ptr, align=8),
                                                   ir.Constant(ir.IntType(32), k))
                result = builder.call(fn, [value])
                for k in reversed(range(lanes)):
                    builder.store(builder.extract_element(result, ir.Constant(ir.IntType(32), k)),
                                  pointers[k], align=8)
            return context.get_dummy_value()

        return types.void(arr, row), codegen

    return row_inplace


if LANES:
    exp_row = _row_intrinsic("exp", LANES, _ISA)
    log_row = _row_intrinsic("log", LANES, _ISA)
else:
    @jit
    def exp_row(a, row):
        """a[row, :] ← exp(a[row, :]), the C library's scalar exp (no libmvec here)."""
        for j in range(a.shape[1]):
            a[row, j] = math.exp(a[row, j])

    @jit
    def log_row(a, row):
        """a[row, :] ← log(a[row, :]), the C library's scalar log (no libmvec here)."""
        for j in range(a.shape[1]):
            a[row, j] = math.log(a[row, j])


@jit
def _exp_rows(a):
    for r in range(a.shape[0]):
        exp_row(a, r)


@jit
def _log_rows(a):
    for r in range(a.shape[0]):
        log_row(a, r)


def _apply(rows, values):
    out = np.array(values, dtype=np.float64, order="C", copy=True)
    if out.size:
        rows(out.reshape(1, -1))
    return out


def exp(values):
    """exp of an array (a new array) with exactly the kernels' exp_row."""
    return _apply(_exp_rows, values)


def log(values):
    """log of an array (a new array) with exactly the kernels' log_row."""
    return _apply(_log_rows, values)
