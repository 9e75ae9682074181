"""Calling C from compiled code: pointers from addresses and SUNDIALS calls by address.

The CVODE library of the scikit-sundae wheel is loaded with ctypes
(:mod:`chainode._capi`); compiled code calls its functions through these
intrinsics, every pointer argument passed as an int64 address.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.extending import intrinsic

from ._compile import inline

__all__ = ["as_pointer", "f64_array", "i64_array", "nvector_data", "c_cvode", "c_get_dky",
           "c_reinit", "c_set_stop_time", "c_resize_history",
           "set_length", "c_fixed_point", "c_call_pp",
           "c_call_p", "c_rhs"]

_I8P = ir.IntType(8).as_pointer()


@intrinsic
def as_pointer(typingctx, addr):
    """int64 address -> void pointer (for :func:`numba.carray`)."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))

    return sig, codegen


@inline
def f64_array(addr, n):
    """The ``n`` doubles at ``addr`` as an array (no copy)."""
    return carray(as_pointer(addr), (n,), np.float64)


@inline
def i64_array(addr, n):
    """The ``n`` int64 at ``addr`` as an array (no copy)."""
    return carray(as_pointer(addr), (n,), np.int64)


@inline
def nvector_data(nv, offset, n):
    """The data of a serial N_Vector (``offset``: of the data pointer in its content)."""
    content = carray(nv, (1,), np.int64)[0]
    data = carray(as_pointer(content + offset), (1,), np.int64)[0]
    return f64_array(data, n)


@inline
def set_length(vector, n, wide):
    """The length of the serial N_Vector at the address ``vector`` set to ``n``.

    The length is the first field of the content struct: an int64 where
    ``wide`` (a 64-bit ``sunindextype``), else an int32.
    """
    content = carray(as_pointer(vector), (1,), np.int64)[0]
    if wide:
        carray(as_pointer(content), (1,), np.int64)[0] = n
    else:
        carray(as_pointer(content), (1,), np.int32)[0] = n


def _fn(builder, addr, ret, params):
    return builder.inttoptr(addr, ir.FunctionType(ret, params).as_pointer())


@intrinsic
def c_cvode(typingctx, fn, mem, tout, yout, tret, itask):
    """``CVode(mem, tout, yout, &tret, itask)``."""
    sig = types.int32(types.int64, types.int64, types.float64, types.int64, types.int64,
                      types.int32)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32),
                [_I8P, ir.DoubleType(), _I8P, _I8P, ir.IntType(32)])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2],
                                builder.inttoptr(args[3], _I8P),
                                builder.inttoptr(args[4], _I8P), args[5]])

    return sig, codegen


@intrinsic
def c_get_dky(typingctx, fn, mem, t, k, dky):
    """``CVodeGetDky(mem, t, k, dky)``: the k-th derivative of the interpolant at t."""
    sig = types.int32(types.int64, types.int64, types.float64, types.int32, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32),
                [_I8P, ir.DoubleType(), ir.IntType(32), _I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2], args[3],
                                builder.inttoptr(args[4], _I8P)])

    return sig, codegen


@intrinsic
def c_call_pp(typingctx, fn, a, b):
    """``int f(void *a, void *b)``: CVodeGetNumSteps (``long *out``), CVodeSetNonlinearSolver."""
    sig = types.int32(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P, _I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P),
                                builder.inttoptr(args[2], _I8P)])

    return sig, codegen


@intrinsic
def c_reinit(typingctx, fn, mem, t, y):
    """``CVodeReInit(mem, t, y)``."""
    sig = types.int32(types.int64, types.int64, types.float64, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P, ir.DoubleType(), _I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2],
                                builder.inttoptr(args[3], _I8P)])

    return sig, codegen


@intrinsic
def c_set_stop_time(typingctx, fn, mem, t):
    """``CVodeSetStopTime(mem, t)``."""
    sig = types.int32(types.int64, types.int64, types.float64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P, ir.DoubleType()])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2]])

    return sig, codegen


@intrinsic
def c_resize_history(typingctx, fn, mem, t_hist, y_hist, f_hist, num_y, num_f):
    """``CVodeResizeHistory(mem, t_hist, y_hist, f_hist, num_y, num_f)`` (arrays by address)."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64,
                      types.int32, types.int32)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32),
                [_I8P, _I8P, _I8P, _I8P, ir.IntType(32), ir.IntType(32)])
        return builder.call(f, [builder.inttoptr(a, _I8P) for a in args[1:5]] +
                            [args[5], args[6]])

    return sig, codegen


@intrinsic
def c_fixed_point(typingctx, fn, y, m, ctx):
    """``SUNNonlinSol_FixedPoint(y, m, ctx)``: a new fixed-point solver's address."""
    sig = types.int64(types.int64, types.int64, types.int32, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], _I8P, [_I8P, ir.IntType(32), _I8P])
        p = builder.call(f, [builder.inttoptr(args[1], _I8P), args[2],
                             builder.inttoptr(args[3], _I8P)])
        return builder.ptrtoint(p, ir.IntType(64))

    return sig, codegen


@intrinsic
def c_call_p(typingctx, fn, a):
    """``int f(void *a)``: SUNNonlinSolFree and the like."""
    sig = types.int32(types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P)])

    return sig, codegen


@intrinsic
def c_rhs(typingctx, fn, t, y, ydot, user_data):
    """``int f(double t, N_Vector y, N_Vector ydot, void *user_data)``: a right-hand side."""
    sig = types.int32(types.int64, types.float64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [ir.DoubleType(), _I8P, _I8P, _I8P])
        return builder.call(f, [args[1]] + [builder.inttoptr(a, _I8P) for a in args[2:]])

    return sig, codegen
