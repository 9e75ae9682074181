"""Compiled kernels for CVODE's hottest serial N_Vector operations.

At the 160 unknowns of an 80-sphere chain CVODE spends about two thirds of
every step in N_Vector operations (the Adams predictor alone is ``q (q+1)/2``
calls of ``N_VLinearSum``), and the serial N_Vector of the scikit-sundae
wheel is built for baseline x86-64 (SSE2).  SUNDIALS lets any vector carry its
own operation table, which ``N_VClone`` copies to every vector CVODE makes
from it; :func:`install` replaces the entries of a template vector's table by
the numba ``cfunc`` kernels below, compiled for this CPU.  The algorithms of
CVODE are untouched: each kernel computes what the SUNDIALS documentation
specifies for the operation (the norms sum in a different order, so they
differ in the last bits).

The table entries are found by their value (the address of the library's own
``N_V*_Serial`` function), not by their position in the struct, so a
differently laid out SUNDIALS build is never patched wrongly: an operation
that cannot be matched keeps the library's kernel.

Compiled with chainode's cache (:mod:`chainode._compile`).
"""

from __future__ import annotations

import ctypes as C
import math

import numpy as np
from numba import carray, types

from ._cinterop import as_pointer as _ptr
from ._compile import callback, inline, kernel

__all__ = ["install", "KERNELS", "DATA_OFFSET"]

#: byte offset of the data pointer in the serial content struct that the
#: kernels assume (``{sunindextype length; sunbooleantype own_data; sunrealtype *data}``);
#: :func:`install` refuses a library where it is elsewhere.
DATA_OFFSET = 8


@inline
def _raw(nv):
    """(data address, length) of a serial N_Vector.

    The length is read as int32: right for a 32-bit ``sunindextype`` and, on a
    little-endian machine, for a 64-bit one below 2**31 entries.
    """
    content = carray(nv, (1,), np.int64)[0]
    n = carray(_ptr(content), (1,), np.int32)[0]
    data = carray(_ptr(content + DATA_OFFSET), (1,), np.int64)[0]
    return data, n


@inline
def _arr(addr, n):
    return carray(_ptr(addr), (n,), np.float64)


# Loops are written per aliasing case: with the output known to be one of the
# inputs, LLVM vectorises them; with three possibly overlapping arrays its
# run-time overlap check sends the in-place calls CVODE makes to scalar code.
@kernel(internal=True)
def _axpby_inplace(a, x, b, y):  # x <- a x + b y
    for i in range(x.size):
        x[i] = a * x[i] + b * y[i]


@kernel(internal=True)
def _axpby(a, x, b, y, z):  # z <- a x + b y
    for i in range(x.size):
        z[i] = a * x[i] + b * y[i]


@callback(types.void(types.float64, types.voidptr, types.float64, types.voidptr, types.voidptr))
def _linear_sum(a, xv, b, yv, zv):
    xd, n = _raw(xv)
    yd = _raw(yv)[0]
    zd = _raw(zv)[0]
    if zd == xd:
        _axpby_inplace(a, _arr(xd, n), b, _arr(yd, n))
    elif zd == yd:
        _axpby_inplace(b, _arr(yd, n), a, _arr(xd, n))
    else:
        _axpby(a, _arr(xd, n), b, _arr(yd, n), _arr(zd, n))


@kernel(internal=True)
def _scale_inplace(c, x):
    for i in range(x.size):
        x[i] = c * x[i]


@kernel(internal=True)
def _scale_to(c, x, z):
    for i in range(x.size):
        z[i] = c * x[i]


@callback(types.void(types.float64, types.voidptr, types.voidptr))
def _scale(c, xv, zv):
    xd, n = _raw(xv)
    zd = _raw(zv)[0]
    if zd == xd:
        _scale_inplace(c, _arr(xd, n))
    else:
        _scale_to(c, _arr(xd, n), _arr(zd, n))


@kernel(internal=True)
def _abs_to(x, z):
    for i in range(x.size):
        z[i] = abs(x[i])


@callback(types.void(types.voidptr, types.voidptr))
def _abs(xv, zv):
    xd, n = _raw(xv)
    _abs_to(_arr(xd, n), _arr(_raw(zv)[0], n))


@kernel(internal=True)
def _inv_to(x, z):
    for i in range(x.size):
        z[i] = 1.0 / x[i]


@callback(types.void(types.voidptr, types.voidptr))
def _inv(xv, zv):
    xd, n = _raw(xv)
    _inv_to(_arr(xd, n), _arr(_raw(zv)[0], n))


# reassociation lets the sum vectorise (SUNDIALS sums left to right: the
# results differ in the last bits, as between any two BLAS builds)
@kernel(fastmath={"reassoc", "nsz"}, internal=True)
def _wsqrsum(x, w):
    s = 0.0
    for i in range(x.size):
        p = x[i] * w[i]
        s += p * p
    return s


@callback(types.float64(types.voidptr, types.voidptr))
def _wsqrsum_local(xv, wv):
    xd, n = _raw(xv)
    return _wsqrsum(_arr(xd, n), _arr(_raw(wv)[0], n))


@callback(types.float64(types.voidptr, types.voidptr))
def _wrms_norm(xv, wv):
    xd, n = _raw(xv)
    return math.sqrt(_wsqrsum(_arr(xd, n), _arr(_raw(wv)[0], n)) / n)


@inline
def _raw_at(addr):
    """:func:`_raw` of an N_Vector given as an int64 address."""
    return _raw(_ptr(addr))


@kernel(internal=True)
def _scale_add(a, x, y, z):  # z <- a x + y (z may be y)
    for i in range(x.size):
        z[i] = a * x[i] + y[i]


@callback(types.int32(types.int32, types.CPointer(types.float64), types.voidptr,
                   types.CPointer(types.int64), types.CPointer(types.int64)))
def _scale_add_multi(nvec, a, xv, yvs, zvs):
    """Z[j] = a[j] x + Y[j] for j < nvec (fused: one call instead of nvec)."""
    xd, n = _raw(xv)
    x = _arr(xd, n)
    for j in range(nvec):
        yd = _raw_at(yvs[j])[0]
        zd = _raw_at(zvs[j])[0]
        if zd == yd:
            _axpby_inplace(1.0, _arr(yd, n), a[j], x)
        else:
            _scale_add(a[j], x, _arr(yd, n), _arr(zd, n))
    return 0


@callback(types.int32(types.int32, types.CPointer(types.float64), types.CPointer(types.int64),
                   types.voidptr))
def _linear_combination(nvec, c, xvs, zv):
    """Linear combination z = sum_j c[j] X[j] (z may be X[0], as SUNDIALS allows)."""
    zd, n = _raw(zv)
    z = _arr(zd, n)
    x0 = _raw_at(xvs[0])[0]
    if zd == x0:
        _scale_inplace(c[0], z)
    else:
        _scale_to(c[0], _arr(x0, n), z)
    for j in range(1, nvec):
        _axpby_inplace(1.0, z, c[j], _arr(_raw_at(xvs[j])[0], n))
    return 0


#: library function replaced -> compiled kernel
KERNELS = {
    "N_VLinearSum_Serial": _linear_sum,
    "N_VScale_Serial": _scale,
    "N_VAbs_Serial": _abs,
    "N_VInv_Serial": _inv,
    "N_VWSqrSumLocal_Serial": _wsqrsum_local,
    "N_VWrmsNorm_Serial": _wrms_norm,
}

#: fused operations, off in a new serial vector (their table entries are
#: NULL and SUNDIALS loops over N_VLinearSum instead): entry found by
#: switching them on in a scratch vector -> compiled kernel
FUSED = {
    ("N_VScaleAddMulti_Serial", "N_VEnableScaleAddMulti_Serial"): _scale_add_multi,
    ("N_VLinearCombination_Serial", "N_VEnableLinearCombination_Serial"): _linear_combination,
}

# the generic N_Vector struct: {void *content; N_Vector_Ops ops; SUNContext sunctx}
_OPS_FIELD = 1
# the serial table starts with N_VGetVectorID_Serial and ends with
# N_VPrintFile_Serial (SUNDIALS 6 and 7); entries are looked for only between
_FIRST, _LAST = "N_VGetVectorID_Serial", "N_VPrintFile_Serial"
_MAX_SLOTS = 128


def _address(lib, name):
    return C.cast(getattr(lib, name), C.c_void_p).value


_SLOTS = {}  # id(library) -> [(slot index, kernel address)], found once


def _plan(nvec_lib, slots, new_vector):
    """Which table entries to replace, by matching the library's addresses."""
    try:
        first, last = _address(nvec_lib, _FIRST), _address(nvec_lib, _LAST)
        targets = {_address(nvec_lib, name): k.address for name, k in KERNELS.items()}
    except AttributeError:
        return []
    if slots[0] != first:
        return []
    end = next((k for k in range(_MAX_SLOTS) if slots[k] == last), None)
    if end is None:
        return []
    plan = [(k, targets[slots[k]]) for k in range(end) if slots[k] in targets]
    for (name, enable), fused in FUSED.items():
        k = _fused_slot(nvec_lib, name, enable, end, new_vector)
        if k is not None and slots[k] is None:
            plan.append((k, fused.address))
    return plan


def _fused_slot(nvec_lib, name, enable, end, new_vector):
    """Table index of a fused operation: switch it on in a scratch vector, look."""
    try:
        target = _address(nvec_lib, name)
        on = getattr(nvec_lib, enable)
    except AttributeError:
        return None
    on.restype, on.argtypes = C.c_int, [C.c_void_p, C.c_int]
    v, destroy = new_vector()
    try:
        if on(v, 1) != 0:
            return None
        slots = C.cast(C.cast(v, C.POINTER(C.c_void_p))[_OPS_FIELD], C.POINTER(C.c_void_p))
        return next((k for k in range(end) if slots[k] == target), None)
    finally:
        destroy(v)


def install(nvec_lib, vector, data_offset, new_vector) -> int:
    """Point ``vector``'s operation table at the compiled kernels.

    ``nvec_lib`` is the loaded serial N_Vector library, ``vector`` the address
    of an ``N_Vector`` made by it, ``data_offset`` the measured offset of the
    data pointer in its content, ``new_vector()`` returns a scratch vector
    and the function that frees it.  Returns the number of table entries
    replaced: 0 (and nothing touched) unless the layout is the one the
    kernels assume.
    """
    if data_offset != DATA_OFFSET:
        return 0
    ops = C.cast(vector, C.POINTER(C.c_void_p))[_OPS_FIELD]
    slots = C.cast(ops, C.POINTER(C.c_void_p))
    key = id(nvec_lib)
    if key not in _SLOTS:
        _SLOTS[key] = _plan(nvec_lib, slots, new_vector)
    plan = _SLOTS[key]
    for k, address in plan:
        slots[k] = address
    return len(plan)
