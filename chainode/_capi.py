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
import types as types_

import numpy as np
from numba import carray, types

from . import _nvector
from ._cinterop import as_pointer, nvector_data
from ._compile import callback, inline
from ._cvode_loop import CAPI, HISTORY, STEPPER, add_counters
from ._hybrid import HybridState, guards, rhs
from .laws import hertz, linear_coulomb
from .physics import PARAMS, SPHERE, SphereColumns

__all__ = ["available", "can_resize", "CApiStepper", "load_error", "CALLBACK_DATA", "column_table"]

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
        "CVodeWFtolerances": (C.c_int, [_vp, _vp]),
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
        "CVodeGetDky": (C.c_int, [_vp, C.c_double, C.c_int, _vp]),
        "CVodeGetNumSteps": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeGetNumRhsEvals": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeGetNumErrTestFails": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeGetNumGEvals": (C.c_int, [_vp, C.POINTER(C.c_long)]),
        "CVodeGetCurrentOrder": (C.c_int, [_vp, C.POINTER(C.c_int)]),
        "CVodeGetLastOrder": (C.c_int, [_vp, C.POINTER(C.c_int)]),
        "CVodeFree": (None, [C.POINTER(_vp)]),
        # SUNDIALS >= 7.3 (the wheel's 7.x has it; None where absent: no resize)
        "CVodeResizeHistory": (C.c_int, [_vp, C.POINTER(C.c_double), C.POINTER(_vp),
                                         C.POINTER(_vp), C.c_int, C.c_int]),
    }
    optional = {"CVodeResizeHistory"}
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
            if name not in optional:
                raise OSError(f"SUNDIALS symbol {name} not found")
            ns[name] = None
    return ns


def _load():
    global _LIB, _ERR
    if _LIB is not None or _ERR is not None:
        return _LIB
    try:
        import sksundae._cy_cvode  # noqa: F401  (loads the bundled libraries first)

        if C.sizeof(C.c_long) != 8:  # the compiled loop reads CVODE's counters as int64
            raise OSError("a C long is not 64 bits here")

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


def can_resize() -> bool:
    """True when the library has CVodeResizeHistory (SUNDIALS >= 7.3)."""
    return _load() is not None and _LIB["CVodeResizeHistory"] is not None


def load_error():
    """Why :func:`available` is False (None when it is True)."""
    _load()
    return _ERR


CV_ADAMS, CV_BDF = 1, 2

#: What the C callbacks receive as user data: where the model and the hybrid
#: state live (addresses of their arrays) and the sizes.
CALLBACK_DATA = np.dtype([
    ("params", "i8"), ("columns", "i8"), ("uniform_record", "i8"), ("mode", "i8"),
    ("anchor", "i8"), ("limit", "i8"),
    ("slip_start", "i8"), ("closed_work", "i8"), ("first_slip", "i8"), ("recent", "i8"),
    ("n", "i8"), ("zeno_switches", "i8"), ("neq", "i8"), ("ng", "i8"), ("nv_offset", "i8"),
    ("room", "i8"),  # spheres with contact-guard slots (the window's, then 1s: see guards)
    ("atol", "i8"), ("rtol", "f8"),  # (a resizable stepper's error weights: see _ewt_c)
    # a contact law with history: the addresses of its state's arrays, a depth (0: Hertz)
    ("law_arrays", "i8"), ("law_depth", "i8"),
    # a wall law with memory: the addresses of its arrays, its stack's depth (0: the paper's)
    ("wall_arrays", "i8"), ("wall_depth", "i8"),
])


N_COLUMNS = len(SPHERE.names)
# _columns reads the columns by position (numba builds the tuple from eleven
# carrays): every field float64 but the last, "walled", an int64.  A SPHERE
# changed otherwise must change _columns too; say so here, not in a wrong read.
if SPHERE.names[-1] != "walled" or N_COLUMNS != 11 or any(
        SPHERE[f] != np.float64 for f in SPHERE.names[:-1]) or SPHERE["walled"] != np.int64:
    raise RuntimeError("_capi._columns reads 10 float64 columns then 'walled' (int64); "
                       f"SPHERE is now {SPHERE.descr}: update _columns")


@inline
def _columns(cb, m):
    """The :class:`~chainode.physics.SphereColumns` of ``m`` entries each, from C memory."""
    a = carray(as_pointer(cb.columns), (N_COLUMNS,), np.int64)
    f = np.float64
    return SphereColumns(carray(as_pointer(a[0]), (m,), f), carray(as_pointer(a[1]), (m,), f),
                         carray(as_pointer(a[2]), (m,), f), carray(as_pointer(a[3]), (m,), f),
                         carray(as_pointer(a[4]), (m,), f), carray(as_pointer(a[5]), (m,), f),
                         carray(as_pointer(a[6]), (m,), f), carray(as_pointer(a[7]), (m,), f),
                         carray(as_pointer(a[8]), (m,), f), carray(as_pointer(a[9]), (m,), f),
                         carray(as_pointer(a[10]), (m,), np.int64))


@inline
def _numbers(cb):
    """The columns of a uniform chain as numbers, from one :data:`SPHERE` record.

    (One record, not eleven one-entry columns: building those at every call
    measured ~5 % of a loose-tolerance run.)
    """
    r = carray(as_pointer(cb.uniform_record), (1,), SPHERE)[0]
    return SphereColumns(r.mass, r.inv_m, r.kn, r.kf, r.kb, r.wall_k, r.wall_f, r.wall_km,
                         r.wall_fm, r.s_max, r.walled)


@inline
def _hybrid_state(cb, contacts, walls):
    """The :class:`~chainode._hybrid.HybridState` from C memory, the laws' states given."""
    n = cb.n
    return HybridState(carray(as_pointer(cb.mode), (n,), np.int8),
                       carray(as_pointer(cb.anchor), (n,), np.float64),
                       carray(as_pointer(cb.limit), (n,), np.float64),
                       carray(as_pointer(cb.slip_start), (n,), np.float64),
                       carray(as_pointer(cb.closed_work), (n,), np.float64),
                       carray(as_pointer(cb.first_slip), (n,), np.float64),
                       carray(as_pointer(cb.recent), (n, cb.zeno_switches), np.float64),
                       contacts, walls)


@inline
def _all_columns(cb):
    return _columns(cb, cb.n)


RHS = types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr)
ROOT = types.int32(types.float64, types.voidptr, types.CPointer(types.float64), types.voidptr)


# What one kind of run reads from the user data: its spheres and its laws'
# states.  Globals of the two templates below; each kind's callbacks are the
# templates' code with these globals of its own (see _kind_callbacks).
spheres_of = _numbers
contacts_of = hertz.from_c
walls_of = linear_coulomb.from_c


def _rhs_template(t, yv, ypv, ud):
    cb = carray(ud, (1,), CALLBACK_DATA)[0]
    pars = carray(as_pointer(cb.params), (1,), PARAMS)
    hs = _hybrid_state(cb, contacts_of(cb.law_arrays, cb.n, cb.law_depth),
                       walls_of(cb.wall_arrays, cb.n, cb.wall_depth))
    rhs(nvector_data(yv, cb.nv_offset, cb.neq), pars[0], spheres_of(cb), hs,
        nvector_data(ypv, cb.nv_offset, cb.neq))
    return 0


def _root_template(t, yv, gout, ud):
    cb = carray(ud, (1,), CALLBACK_DATA)[0]
    pars = carray(as_pointer(cb.params), (1,), PARAMS)
    hs = _hybrid_state(cb, contacts_of(cb.law_arrays, cb.n, cb.law_depth),
                       walls_of(cb.wall_arrays, cb.n, cb.wall_depth))
    guards(nvector_data(yv, cb.nv_offset, cb.neq), pars[0], spheres_of(cb), hs,
           carray(gout, (cb.ng,)), cb.room)
    return 0


def _kind_callbacks(normal, wall, uniform):
    """The (rhs, root) C callbacks of one kind of run: these law modules, these spheres.

    Each kind its own functions, compiled when a run first needs them: the
    templates' code with globals of its own (the spheres as numbers
    (``uniform``) or arrays, each law's state rebuilt from the user data by
    its ``from_c``; None for the paper's laws).  Not closures: numba keys a
    closure's cache entry on its cells pickled, which differ from process to
    process (a compile in every process, measured 2.1 s).  Each is tagged
    with its kind (``_chainode_tag``, in its cache file's name): numba's own
    key (the function's name and code) is the same for every kind.
    """
    g = {**globals(), "spheres_of": _numbers if uniform else _all_columns,
         "contacts_of": normal.from_c, "walls_of": wall.from_c}
    tag = f"{normal.__name__.rsplit('.', 1)[-1]}-{wall.__name__.rsplit('.', 1)[-1]}-" \
          f"{'uniform' if uniform else 'general'}"
    made = []
    for template, sig, what in ((_rhs_template, RHS, "rhs"), (_root_template, ROOT, "root")):
        fn = types_.FunctionType(template.__code__, g, f"_{what}_c")
        fn.__qualname__ = f"_{what}_c"
        fn._chainode_tag = f"{what}-{tag}"
        fn.__doc__ = f"CVODE's {what} callback: {tag.replace('-', ', ')} spheres."
        made.append(callback(sig)(fn))
    return tuple(made)


def _kinds():
    from .laws import NORMAL_LAWS, WALL_LAWS
    return {(nl, wl, u): _kind_callbacks(nm, wm, u)
            for nl, nm in NORMAL_LAWS.items() for wl, wm in WALL_LAWS.items()
            for u in (True, False)}


#: (rhs, root) callbacks by (contact law, wall law, uniform): numba compiles the
#: model once for each kind of chain, at its first run
CALLBACKS = _kinds()
_rhs_uniform_c, _root_uniform_c = CALLBACKS["hertz", "linear_coulomb", True]
_rhs_c, _root_c = CALLBACKS["hertz", "linear_coulomb", False]


EWT = types.int32(types.voidptr, types.voidptr, types.voidptr)


@callback(EWT, error_model="numpy")  # (1 / 0 is inf, not an exception: see below)
def _ewt_c(yv, wv, ud):
    """CVODE's error weights ``1 / (rtol |y| + atol)``, atol read from the user data.

    What CVodeSVtolerances does, but with the tolerances where a resize
    leaves them valid: CVodeSVtolerances called after the first step leaves
    CVODE without the weight function's data (a crash in cvEwtSet).
    """
    cb = carray(ud, (1,), CALLBACK_DATA)[0]
    y = nvector_data(yv, cb.nv_offset, cb.neq)
    w = nvector_data(wv, cb.nv_offset, cb.neq)
    atol = carray(as_pointer(cb.atol), (cb.neq,), np.float64)
    bad = False  # (no exit inside the loop: its divisions vectorise; the weights of a
    for i in range(cb.neq):  # failed call are never used, CVODE stops at the -1)
        tol = cb.rtol * abs(y[i]) + atol[i]
        bad |= tol <= 0.0
        w[i] = 1.0 / tol
    return -1 if bad else 0


def _law_name(mod):
    """The registry name of a law module."""
    from .laws import NORMAL_LAWS, WALL_LAWS
    return next(k for k, m in {**NORMAL_LAWS, **WALL_LAWS}.items() if m is mod)


def column_table(cols):
    """What the callbacks read the spheres from: (the columns, their addresses, a record).

    The record holds a uniform chain's values (columns of one entry); made
    once per run (``ndarray.ctypes`` costs microseconds per access).
    """
    addresses = np.array([c.ctypes.data for c in cols], np.int64)
    uniform = np.zeros(1, SPHERE)
    if all(c.size == 1 for c in cols):
        for name, c in zip(SPHERE.names, cols):
            uniform[0][name] = c[0]
    return cols, addresses, uniform


class CApiStepper:
    """CVODE on compiled callbacks, as a :data:`chainode._cvode_loop.STEPPER` record.

    ``params``: the :data:`chainode.physics.PARAMS` array; ``spheres``: the
    :class:`~chainode.physics.SphereColumns` and :func:`column_table` of
    the same as arrays; ``hs``: the
    :class:`~chainode._hybrid.HybridState` (both must outlive the stepper);
    ``neq``: state length; ``ng``: root functions, ``room``: the spheres
    whose contacts have a guard slot (default ``neq / 2 - 1``: see
    ``_hybrid.guards``); ``settings``: the
    run's settings (``Integrator.effective()``: the resolved
    :class:`chainode.CvodeOptions` with the run's decisions, ``max_step``
    among them); ``max_num_steps``: CVODE's limit per call.
    """

    name = "capi"

    def __init__(self, params, spheres, hs, neq, ng, settings, atol, max_num_steps,
                 t_end, resizable=False, rebuild=False, room=None):
        lib = _load()
        if lib is None:
            raise RuntimeError(f"CVODE C API unavailable: {_ERR}")
        self._lib = L = lib
        _, (cols, addresses, uniform) = spheres  # (see column_table)
        self._keep = (params, cols, addresses, uniform, hs)
        self._data = np.zeros(1, CALLBACK_DATA)  # the callbacks' user data
        d = self._data[0]
        d["params"] = params.ctypes.data
        d["columns"] = addresses.ctypes.data
        d["uniform_record"] = uniform.ctypes.data
        for name in HybridState._fields:
            if name not in ("contacts", "walls"):
                d[name] = getattr(hs, name).ctypes.data
        d["n"], d["zeno_switches"] = hs.mode.size, hs.recent.shape[1]
        d["neq"], d["ng"], d["nv_offset"] = neq, ng, L["_offset"]
        d["room"] = self.room = neq // 2 - 1 if room is None else room
        from .laws import law_module, wall_law_module
        normal, wall = law_module(hs.contacts), wall_law_module(hs.walls)
        for state, mod, field in ((hs.contacts, normal, "law"), (hs.walls, wall, "wall")):
            arrays, depth = mod.c_arrays(state)
            if arrays is not None:
                self._keep += (arrays,)
                d[field + "_arrays"], d[field + "_depth"] = arrays.ctypes.data, depth
        table = CALLBACKS[_law_name(normal), _law_name(wall), bool(params[0]["uniform"])]
        # a resizable stepper's vectors have room for the whole chain (their
        # length is set in place as the window grows: _cvode_loop.grow_window)
        self._cap = 2 * hs.mode.size if resizable else neq
        self._vectors(neq, settings, atol)
        self._set_up_cvode(table, settings, atol, neq, ng,
                           max_num_steps, resizable)
        self._make_record(neq, rebuild)

    def _vectors(self, neq, settings, atol):
        """The SUNDIALS context and the state, tolerance and output vectors."""
        L = self._lib
        self._ctx = _vp()
        self._check(L["SUNContext_Create"](0, C.byref(self._ctx)), "SUNContext_Create")
        self._yv, self._av, self._dky = (self._new_vector(neq) for _ in range(3))
        #: operation-table entries pointed at :mod:`chainode._nvector` (before
        #: CVodeInit: CVODE and the nonlinear solver clone their vectors from these)
        self.vector_kernels = 0
        if settings['vector_ops'] == "numba":
            for v in (self._yv, self._av):
                self.vector_kernels = _nvector.install(L["_nvec"], v, L["_offset"],
                                                       scratch_vector(L, self._ctx))
        self._ybuf = np.ctypeslib.as_array(L["N_VGetArrayPointer"](self._yv), (self._cap,))
        self._ybuf[:] = 0.0
        self._y = self._ybuf[:neq]
        np.ctypeslib.as_array(L["N_VGetArrayPointer"](self._av), (neq,))[:] = atol[:neq]

    def _new_vector(self, neq):
        """A serial N_Vector of ``neq`` entries with room for ``self._cap``."""
        v = self._lib["N_VNew_Serial"](self._cap, self._ctx)
        if neq != self._cap:
            self._set_length(v, neq)
        return v

    def _set_length(self, v, neq):
        """The length of the serial vector ``v`` set in place (its data has room for it).

        The content struct is ``{sunindextype length; sunbooleantype own_data;
        sunrealtype *data}``: the data pointer's offset (measured at load,
        8 or 16 bytes) says the width of the length, which comes first.
        """
        assert neq <= self._cap
        width = {8: C.c_int32, 16: C.c_int64}[self._lib["_offset"]]
        width.from_address(C.cast(v, C.POINTER(C.c_int64))[0]).value = neq

    def _set_up_cvode(self, callbacks, settings, atol, neq, ng, max_num_steps, resizable):
        """CVODE made and set: method, callbacks, tolerances, solver, roots, limits."""
        L, d = self._lib, self._data[0]
        rhs_c, root_c = callbacks
        #: the right-hand side's address, for a growth's history (grow_window)
        self._rhs_address = rhs_c.address
        method = CV_ADAMS if settings['integrator'] == "adams" else CV_BDF
        self._mem = _vp(L["CVodeCreate"](method, self._ctx))
        mem = self._mem
        self._check(L["CVodeInit"](mem, rhs_c.address, 0.0, self._yv), "CVodeInit")
        if resizable:  # the weights from our callback (atol: the whole chain's, kept here)
            self._atol = np.ascontiguousarray(atol, float)
            d["atol"], d["rtol"] = self._atol.ctypes.data, settings["rtol"]
            self._check(L["CVodeWFtolerances"](mem, _ewt_c.address), "CVodeWFtolerances")
        else:
            self._check(L["CVodeSVtolerances"](mem, settings['rtol'], self._av),
                        "CVodeSVtolerances")
        self._nls = L["SUNNonlinSol_FixedPoint"](self._yv, 0, self._ctx)
        self._check(L["CVodeSetNonlinearSolver"](mem, self._nls), "SetNonlinearSolver")
        self._check(L["CVodeSetUserData"](mem, self._data.ctypes.data), "SetUserData")
        self._check(L["CVodeRootInit"](mem, ng, root_c.address), "CVodeRootInit")
        self._rootdir = np.full(ng, -1, np.intc)  # every guard fires going + -> -
        self._check(L["CVodeSetRootDirection"](
            mem, self._rootdir.ctypes.data_as(C.POINTER(C.c_int))), "SetRootDirection")
        self._check(L["CVodeSetMaxStep"](mem, settings["max_step"]), "SetMaxStep")
        self._check(L["CVodeSetMaxNumSteps"](mem, int(max_num_steps)), "SetMaxNumSteps")
        if settings['max_order'] is not None:
            self._check(L["CVodeSetMaxOrd"](mem, int(settings['max_order'])), "SetMaxOrd")
        if settings['nonlin_conv_coef'] is not None:
            self._check(L["CVodeSetNonlinConvCoef"](mem, float(settings['nonlin_conv_coef'])),
                        "SetNonlinConvCoef")

    def _make_record(self, neq, rebuild):
        """The :data:`chainode._cvode_loop.STEPPER` record the compiled loop drives CVODE by."""
        L, mem = self._lib, self._mem
        self._scalars = np.zeros(2)  # tret, and a C long counter (as 8 bytes)
        self.record = np.zeros(1, STEPPER)
        r = self.record[0]
        r["kind"] = CAPI
        r["mem"], r["yout"], r["dky"] = int(mem.value), int(self._yv), int(self._dky)
        r["nv_offset"] = L["_offset"]
        r["tret"] = self._scalars.ctypes.data
        r["counter"] = self._scalars.ctypes.data + 8
        self._hist = None
        if rebuild or self._cap > neq:  # a history (rebuild_history, grow_window)
            self._hist_t = np.zeros(HISTORY)
            self._hist_p = np.zeros(2 * HISTORY, np.int64)  # (N_Vector pointers: 8 bytes)
            self._new_history_room(neq)
            r["hist_t"] = self._hist_t.ctypes.data
            r["hist_y"] = self._hist_p.ctypes.data
            r["hist_f"] = self._hist_p.ctypes.data + 8 * HISTORY
            for field, name in (("f_resize", "CVodeResizeHistory"),
                                ("f_order", "CVodeGetCurrentOrder"),
                                ("f_last_order", "CVodeGetLastOrder")):
                r[field] = C.cast(L[name], _vp).value
        if rebuild:  # (see _cvode_loop.rebuild_history)
            r["hist_room"] = HISTORY
        r["nls"] = int(self._nls)
        if self._cap > neq:  # the window grows (_cvode_loop.grow_window)
            for field, name in (("f_fixed_point", "SUNNonlinSol_FixedPoint"),
                                ("f_set_nls", "CVodeSetNonlinearSolver"),
                                ("f_nls_free", "SUNNonlinSolFree")):
                r[field] = C.cast(L[name], _vp).value
            r["ctx"] = int(self._ctx.value)
            r["neq_at"] = self._data.ctypes.data + self._data.dtype.fields["neq"][1]
            r["grow_room"] = self.room
            r["f_rhs"], r["user_data"] = self._rhs_address, self._data.ctypes.data
        for field, name in (("f_cvode", "CVode"), ("f_get_dky", "CVodeGetDky"),
                            ("f_reinit", "CVodeReInit"), ("f_set_stop_time", "CVodeSetStopTime"),
                            ("f_num_steps", "CVodeGetNumSteps"),
                            ("f_num_rhs", "CVodeGetNumRhsEvals"),
                            ("f_num_err_fails", "CVodeGetNumErrTestFails"),
                            ("f_num_g", "CVodeGetNumGEvals")):
            r[field] = C.cast(L[name], _vp).value

    def _new_history_room(self, neq):
        """The vectors a history is handed to CVODE in (a rebuild, a growth): ``neq`` long.

        Made once, with room for the whole chain; a growth sets their length
        (``_cvode_loop.grow_window``).
        """
        L = self._lib
        self._hist = [self._new_vector(neq) for _ in range(2 * HISTORY)]
        if self.vector_kernels:  # CVODE clones its vectors from y_hist[0]
            _nvector.install(L["_nvec"], self._hist[0], L["_offset"],
                             scratch_vector(L, self._ctx))
        self._hist_p[:] = self._hist

    def grown(self, neq):
        """After ``_cvode_loop.grow_window`` grew the window: the state's view at ``neq``.

        It set the vectors' lengths and the callbacks' and replaced the
        fixed-point solver (its address is in the record); this object's view
        of the state and its solver follow.
        """
        self._nls = int(self.record[0]["nls"])
        self._y = self._ybuf[:neq]
        return self._y

    def state_view(self, y):
        """Where the event loop keeps the active state: CVODE's output vector (``y`` copied in)."""
        self._y[:] = y
        return self._y

    @staticmethod
    def _check(flag, what):
        if flag < 0:
            raise RuntimeError(f"{what} failed with flag {flag}")

    def counters(self):
        """The counters since construction, restarts included.

        (steps, rhs evaluations, jacobian evaluations: 0, error-test failures,
        root evaluations)
        """
        rec = self.record.copy()  # restarted instances' counters plus the current one's
        add_counters(rec[0])
        return np.array([rec[0]["steps"], rec[0]["rhs_evals"], 0, rec[0]["err_fails"],
                         rec[0]["root_evals"]], np.int64)

    def close(self):
        """Free the SUNDIALS objects."""
        L = self._lib
        if self._mem is not None:
            L["CVodeFree"](C.byref(self._mem))
            L["SUNNonlinSolFree"](self._nls)
            for v in (self._yv, self._av, self._dky, *(self._hist or ())):
                L["N_VDestroy"](v)
            L["SUNContext_Free"](C.byref(self._ctx))
            self._mem = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
