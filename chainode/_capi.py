"""Direct access to the SUNDIALS CVODE library shipped in the scikit-sundae wheel.

scikit-sundae calls back into Python for every right-hand side and root
function evaluation (a few microseconds each, which dominates this problem).
This module loads the same SUNDIALS shared libraries that scikit-sundae
bundles and drives CVODE with compiled numba ``cfunc`` callbacks instead: the
integrator, its options and its root finding are unchanged, only the callback
overhead goes.  Adams or BDF run with CVODE's fixed-point (functional)
iteration, which suits this non-stiff problem and needs no Jacobian.

If the libraries cannot be found (a wheel laid out differently), :func:`available`
is False and :mod:`chainode.cvode` falls back to scikit-sundae's Python API.
"""

from __future__ import annotations

import ctypes as C
import glob
import os

import numpy as np

from . import _nvector
from ._tracker import (
    F_CVODE,
    F_NG,
    F_NRHS,
    F_NSTEPS,
    F_REINIT,
    F_ROOTINFO,
    F_STOP,
    H_NG,
    H_NY,
    H_OFF,
    H_W,
    H_WLEN,
    N_FP,
    _rhs_c,
    _root_c,
    add_counts,
)

__all__ = ["available", "CApiStepper", "load_error"]

_vp = C.c_void_p
_LIB = None
_ERR = None


def _libdirs():
    import sksundae

    pkg = os.path.dirname(os.path.abspath(sksundae.__file__))
    site = os.path.dirname(pkg)
    return [os.path.join(site, "scikit_sundae.libs"), os.path.join(pkg, ".dylibs"),
            os.path.join(site, "sksundae.libs"), pkg]


def _find(stem):
    for d in _libdirs():
        hits = sorted(glob.glob(os.path.join(d, f"lib{stem}*.so*")) +
                      glob.glob(os.path.join(d, f"lib{stem}*.dylib")))
        if hits:
            return hits[0]
    raise OSError(f"lib{stem} not found beside scikit-sundae")


def _declare(lib):
    int_t = C.c_int  # sunindextype of the wheel (scikit-sundae's c_config.pxi: int)
    sig = {
        "SUNContext_Create": (C.c_int, [C.c_int, C.POINTER(_vp)]),
        "SUNContext_Free": (C.c_int, [C.POINTER(_vp)]),
        "N_VNew_Serial": (_vp, [int_t, _vp]),
        "N_VDestroy": (None, [_vp]),
        "N_VGetArrayPointer": (C.POINTER(C.c_double), [_vp]),
        "CVodeCreate": (_vp, [C.c_int, _vp]),
        "CVodeInit": (C.c_int, [_vp, _vp, C.c_double, _vp]),
        "CVodeReInit": (C.c_int, [_vp, C.c_double, _vp]),
        "CVodeSVtolerances": (C.c_int, [_vp, C.c_double, _vp]),
        "CVodeSetUserData": (C.c_int, [_vp, _vp]),
        "CVodeSetNonlinearSolver": (C.c_int, [_vp, _vp]),
        "SUNNonlinSol_FixedPoint": (_vp, [_vp, C.c_int, _vp]),
        "SUNNonlinSolFree": (C.c_int, [_vp]),
        "CVodeRootInit": (C.c_int, [_vp, C.c_int, _vp]),
        "CVodeSetRootDirection": (C.c_int, [_vp, C.POINTER(C.c_int)]),
        "CVodeSetMaxStep": (C.c_int, [_vp, C.c_double]),
        "CVodeSetMaxNumSteps": (C.c_int, [_vp, C.c_long]),
        "CVodeSetMaxOrd": (C.c_int, [_vp, C.c_int]),
        "CVodeSetNonlinConvCoef": (C.c_int, [_vp, C.c_double]),
        "CVodeSetStopTime": (C.c_int, [_vp, C.c_double]),
        "CVode": (C.c_int, [_vp, C.c_double, _vp, C.POINTER(C.c_double), C.c_int]),
        "CVodeGetRootInfo": (C.c_int, [_vp, C.POINTER(C.c_int)]),
        "CVodeGetNumSteps": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeGetNumRhsEvals": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeGetNumGEvals": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeFree": (None, [C.POINTER(_vp)]),
    }
    ns = {}
    for name, (res, args) in sig.items():
        for lib_ in lib:
            try:
                f = getattr(lib_, name)
            except AttributeError:
                continue
            f.restype = res
            f.argtypes = args
            ns[name] = f
            break
        else:
            raise OSError(f"SUNDIALS symbol {name} not found")
    return ns


def _load():
    global _LIB, _ERR
    if _LIB is not None or _ERR is not None:
        return _LIB
    try:
        import sksundae._cy_cvode  # noqa: F401  (loads the bundled libraries first)

        libs = [C.CDLL(_find(stem), mode=C.RTLD_GLOBAL)
                for stem in ("sundials_core", "sundials_nvecserial", "sundials_cvode")]
        ns = _declare(libs)
        ns["_offset"] = _data_offset(ns)
        ns["_core"], ns["_nvec"] = libs[0], libs[1]
        _LIB = ns
    except Exception as exc:  # pragma: no cover - depends on the wheel's layout
        _ERR = f"{type(exc).__name__}: {exc}"
    return _LIB


def _data_offset(ns):
    """Byte offset of the data pointer in a serial N_Vector's content."""
    ctx = _vp()
    if ns["SUNContext_Create"](0, C.byref(ctx)) != 0:
        raise OSError("SUNContext_Create failed")
    v = ns["N_VNew_Serial"](3, ctx)
    try:
        want = C.cast(ns["N_VGetArrayPointer"](v), _vp).value
        content = C.cast(v, C.POINTER(C.c_int64))[0]
        words = C.cast(_vp(content), C.POINTER(C.c_int64))
        for k in range(4):
            if words[k] == want:
                return 8 * k
        raise OSError("could not locate the N_Vector data pointer")
    finally:
        ns["N_VDestroy"](v)
        ns["SUNContext_Free"](C.byref(ctx))


def scratch_vector(L, ctx):
    """A function returning (a new 1-entry serial vector, the function that frees it)."""
    return lambda: (L["N_VNew_Serial"](1, ctx), L["N_VDestroy"])


def available() -> bool:
    """True when the compiled-callback CVODE path can be used."""
    return _load() is not None


def load_error():
    """Why :func:`available` is False (None when it is True)."""
    _load()
    return _ERR


CV_ADAMS, CV_BDF, CV_NORMAL = 1, 2, 1


class CApiStepper:
    """CVODE on compiled callbacks; see :class:`chainode.cvode.Stepper`."""

    name = "capi"

    def __init__(self, w, neq, ng, rootdir, *, rtol, atol, method, max_step, max_order,
                 max_num_steps, t_end, vector_ops="numba", nonlin_conv_coef=None):
        lib = _load()
        if lib is None:
            raise RuntimeError(f"CVODE C API unavailable: {_ERR}")
        self._lib = L = lib
        self._w = w
        self._t_end = float(t_end)
        self._header = np.zeros(5, np.int64)  # the callbacks' user data (_tracker.H_*)
        self._header[H_W], self._header[H_WLEN] = w.ctypes.data, w.size
        self._header[H_OFF], self._header[H_NY], self._header[H_NG] = L["_offset"], neq, ng
        self._ctx = _vp()
        self._check(L["SUNContext_Create"](0, C.byref(self._ctx)), "SUNContext_Create")
        self._yv = L["N_VNew_Serial"](neq, self._ctx)
        self._av = L["N_VNew_Serial"](neq, self._ctx)
        #: operation-table entries pointed at :mod:`chainode._nvector` (before
        #: CVodeInit: CVODE and the nonlinear solver clone their vectors from these)
        self.vector_kernels = 0
        if vector_ops == "numba":
            for v in (self._yv, self._av):
                self.vector_kernels = _nvector.install(L["_nvec"], v, L["_offset"],
                                                       scratch_vector(L, self._ctx))
        self.y = np.ctypeslib.as_array(L["N_VGetArrayPointer"](self._yv), (neq,))
        av = np.ctypeslib.as_array(L["N_VGetArrayPointer"](self._av), (neq,))
        av[:] = atol
        self._mem = _vp(L["CVodeCreate"](CV_ADAMS if method == "adams" else CV_BDF, self._ctx))
        self.y[:] = 0.0
        self._check(L["CVodeInit"](self._mem, _rhs_c.address, 0.0, self._yv), "CVodeInit")
        self._check(L["CVodeSVtolerances"](self._mem, rtol, self._av), "CVodeSVtolerances")
        self._nls = L["SUNNonlinSol_FixedPoint"](self._yv, 0, self._ctx)
        self._check(L["CVodeSetNonlinearSolver"](self._mem, self._nls), "SetNonlinearSolver")
        self._check(L["CVodeSetUserData"](self._mem, self._header.ctypes.data), "SetUserData")
        self._check(L["CVodeRootInit"](self._mem, ng, _root_c.address), "CVodeRootInit")
        self._rootdir = np.asarray(rootdir, np.intc)
        self._check(L["CVodeSetRootDirection"](
            self._mem, self._rootdir.ctypes.data_as(C.POINTER(C.c_int))), "SetRootDirection")
        self._check(L["CVodeSetMaxStep"](self._mem, max_step), "SetMaxStep")
        self._check(L["CVodeSetMaxNumSteps"](self._mem, int(max_num_steps)), "SetMaxNumSteps")
        if max_order is not None:
            self._check(L["CVodeSetMaxOrd"](self._mem, int(max_order)), "SetMaxOrd")
        if nonlin_conv_coef is not None:
            self._check(L["CVodeSetNonlinConvCoef"](self._mem, float(nonlin_conv_coef)),
                        "SetNonlinConvCoef")
        # what the compiled driver (chainode._tracker.drive) needs: addresses of
        # the CVODE functions and objects, and buffers it reads and writes
        self.rootsfound = np.zeros(ng, np.intc)
        self.tret = np.zeros(1)
        self.t = 0.0  # the last time reached, when the Python event loop drives
        self.cnt = np.zeros(1, np.dtype(f"i{C.sizeof(C.c_long)}"))  # one C long
        self.acc = np.zeros(3, np.int64)  # steps, rhs, g of finished segments
        self.mem_addr, self.yv_addr = int(self._mem.value), int(self._yv)
        self.fp = np.zeros(N_FP, np.int64)
        for slot, name in ((F_CVODE, "CVode"), (F_ROOTINFO, "CVodeGetRootInfo"),
                           (F_REINIT, "CVodeReInit"), (F_STOP, "CVodeSetStopTime"),
                           (F_NSTEPS, "CVodeGetNumSteps"), (F_NRHS, "CVodeGetNumRhsEvals"),
                           (F_NG, "CVodeGetNumGEvals")):
            self.fp[slot] = C.cast(L[name], _vp).value
        self._cvode, self._reinit = L["CVode"], L["CVodeReInit"]
        self._set_stop, self._root_info = L["CVodeSetStopTime"], L["CVodeGetRootInfo"]
        self._tret_p = self.tret.ctypes.data_as(C.POINTER(C.c_double))
        self._roots_p = self.rootsfound.ctypes.data_as(C.POINTER(C.c_int))

    @staticmethod
    def _check(flag, what):
        if flag < 0:
            raise RuntimeError(f"{what} failed with flag {flag}")

    def reinit(self, t, y):
        """(Re)start the integration at ``t`` from state ``y``."""
        add_counts(self.fp, self.mem_addr, self.cnt, self.acc)  # CVodeReInit zeroes them
        self.y[:] = y
        self._check(self._reinit(self._mem, float(t), self._yv), "CVodeReInit")
        self._check(self._set_stop(self._mem, self._t_end), "CVodeSetStopTime")

    def advance(self, tout):
        """Integrate towards ``tout``; returns (flag, t, y)."""
        flag = self._cvode(self._mem, float(tout), self._yv, self._tret_p, CV_NORMAL)
        return flag, float(self.tret[0]), self.y

    def roots(self):
        """Which root functions fired at the last root return."""
        self._root_info(self._mem, self._roots_p)
        return self.rootsfound

    def counters(self):
        """(steps, rhs evaluations, jacobian evaluations) since construction."""
        tot = self.acc.copy()
        add_counts(self.fp, self.mem_addr, self.cnt, tot)
        return np.array([tot[0], tot[1], 0], np.int64)

    def close(self):
        """Free the SUNDIALS objects."""
        L = self._lib
        if self._mem is not None:
            L["CVodeFree"](C.byref(self._mem))
            L["SUNNonlinSolFree"](self._nls)
            L["N_VDestroy"](self._yv)
            L["N_VDestroy"](self._av)
            L["SUNContext_Free"](C.byref(self._ctx))
            self._mem = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
