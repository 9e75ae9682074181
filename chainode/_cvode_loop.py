"""The hybrid event loop, written once and compiled, for both CVODE backends.

:func:`run_hybrid` asks the stepper for one internal step at a time
(``CV_ONE_STEP``), writes the output frames that step passed (dense output),
calls the step-end observer (:mod:`chainode._observer`) after every accepted
step, and at a root return switches modes (:mod:`chainode._hybrid`) and
goes on from the switch with CVODE's history rebuilt in the new modes
(:func:`rebuild_history`, ``restart="rebuild"``) or restarts CVODE (at every
switch with ``restart="always"``, where a slip began with
``restart="stick_to_slip"``).  It leaves (with ``DRIVER.exit``) when it
is done, when the integration failed, when the event log needs more room,
when the active window must grow and cannot in place (a new CVODE instance,
or wider arrays, made in Python; else :func:`grow_window` grows it here), or
after ``yield_work`` unknown-steps (~0.1 s: Python acts on a KeyboardInterrupt
and shows progress; the loop resumes where it left).

The stepper is a :data:`STEPPER` record: for the ``capi`` backend the
addresses of CVODE's functions and objects, called directly; for
``sksundae`` a key into :data:`PYTHON_STEPPERS`, whose Python object is
called in object mode (that backend pays Python per step anyway).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import objmode

from ._cinterop import (
    as_pointer,
    c_call_p,
    c_call_pp,
    c_cvode,
    c_fixed_point,
    c_get_dky,
    c_reinit,
    c_resize_history,
    c_rhs,
    c_set_stop_time,
    f64_array,
    i64_array,
    nvector_data,
    set_length,
)
from ._compile import kernel
from ._hybrid import (
    SWITCH_OK,
    SWITCH_UNSETTLED,
    edge_guard,
    rhs,
    switch_contacts,
    switch_modes,
    window_size,
)
from ._integrals import damping_work_at, integrals_at
from ._observer import close_segment, observe_step_end, open_segment
from .physics import (
    LEDGER_ROW,
    ROW_DAMPING,
    ROW_RESIDUAL,
    friction_work,
    ledger_row,
    row_residual,
    shears,
)
from .recording import widened

__all__ = ["STEPPER", "LOOP", "DRIVER", "Frames", "run_hybrid", "PYTHON_STEPPERS",
           "EXIT_DONE", "EXIT_CVODE_FAILED", "EXIT_SWITCH_FAILED", "EXIT_TOO_MANY_EVENTS",
           "EXIT_LOG_FULL", "EXIT_WINDOW", "EXIT_TOO_MANY_STEPS", "EXIT_YIELD", "CAPI", "PYTHON",
           "new_frames", "write_frame", "History", "HISTORY", "GROW_RESIZE",
           "new_history", "push_history", "grow_window_at"]

CAPI, PYTHON = 0, 1
CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 0, 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2

#: A stepper as the compiled loop sees it.
STEPPER = np.dtype([
    ("kind", "i8"),         # CAPI or PYTHON
    ("key", "i8"),          # PYTHON: key into PYTHON_STEPPERS
    ("mem", "i8"),          # CAPI: the CVODE memory, ...
    ("yout", "i8"),         # ... the output N_Vector, ...
    ("dky", "i8"),          # ... an N_Vector for dense output, ...
    ("nv_offset", "i8"),    # ... where a serial N_Vector's content keeps its data pointer
    ("tret", "i8"),         # address of one double: the time CVode returned
    ("counter", "i8"),      # address of one C long: a counter read from CVODE
    ("f_cvode", "i8"),      # addresses of the CVODE functions called
    ("f_get_dky", "i8"),
    ("f_reinit", "i8"),
    ("f_set_stop_time", "i8"),
    ("f_num_steps", "i8"),
    ("f_num_rhs", "i8"),
    ("f_num_err_fails", "i8"),
    ("f_num_g", "i8"),
    ("steps", "i8"),        # counters of CVODE instances already restarted
    ("rhs_evals", "i8"),
    ("err_fails", "i8"),    # ... error-test failures, root-function evaluations
    ("root_evals", "i8"),
    ("f_resize", "i8"),     # CVodeResizeHistory (0: none), CVodeGetCurrentOrder, ...
    ("f_order", "i8"),
    ("f_last_order", "i8"),  # ... CVodeGetLastOrder
    ("hist_t", "i8"),       # address of HISTORY doubles: the times of a rebuilt history
    ("hist_y", "i8"),       # addresses of HISTORY N_Vector pointers: its states, ...
    ("hist_f", "i8"),       # ... and their right-hand sides
    ("hist_room", "i8"),    # entries in those (0: this stepper cannot rebuild)
    # the window grown inside the loop (grow_window; f_fixed_point 0: in Python instead)
    ("f_fixed_point", "i8"),  # SUNNonlinSol_FixedPoint, CVodeSetNonlinearSolver, ...
    ("f_set_nls", "i8"),
    ("f_nls_free", "i8"),     # ... SUNNonlinSolFree
    ("ctx", "i8"),          # the SUNContext
    ("nls", "i8"),          # the fixed-point solver attached now (grow_window replaces it)
    ("neq_at", "i8"),       # address of the int64 the C callbacks read the state length from
    ("grow_room", "i8"),    # the window may grow in place to this many spheres + 1
    ("f_rhs", "i8"),        # the C right-hand side CVODE calls, and its user data
    ("user_data", "i8"),
])

#: The loop's settings (one record, from :class:`chainode.CvodeOptions`).
LOOP = np.dtype([
    ("n", "i8"),               # spheres in the chain
    ("t_end", "f8"),
    ("frictional", "i8"),
    ("restart_always", "i8"),  # restart at every switch not rebuilt, not only stick -> slip
    ("window", "i8"),          # integrate only the spheres that move
    ("window_margin", "i8"),
    ("window_slack", "i8"),
    ("max_events", "i8"),
    ("zeno_window", "f8"),
    ("settle_rounds", "i8"),
    ("max_steps", "i8"),       # more accepted steps than this: EXIT_TOO_MANY_STEPS
    ("yield_work", "i8"),      # return to Python (EXIT_YIELD) after this many unknown-steps
    ("resize", "i8"),          # grow the window at a step end by resizing CVODE's history
    ("rebuild", "i8"),         # at a switch, rebuild CVODE's history instead of a restart
])

#: The loop's status, carried over between calls (one record).
DRIVER = np.dtype([
    ("target", "i8"),       # next entry of ``targets``
    ("frame", "i8"),        # next output frame
    ("events", "i8"),       # switches logged
    ("restarts", "i8"),
    ("steps", "i8"),        # accepted steps seen by the observer
    ("window", "i8"),       # spheres integrated (K)
    ("exit", "i8"),         # why the loop returned (EXIT_*)
    ("flag", "i8"),         # CVODE's flag or the switch status behind the exit
    ("sphere", "i8"),       # the sphere behind the exit (striker = 1), 0 if none
    ("new_window", "i8"),   # EXIT_WINDOW: the window wanted
    ("work", "i8"),         # unknowns times steps since the last return to Python
    ("t", "f8"),            # the last time reached
    ("hist_n", "i8"),       # (resize, rebuild) step ends held in the history ring, ...
    ("hist_head", "i8"),    # ... and where the latest is
    ("rebuilds", "i8"),     # switches at which CVODE's history was rebuilt (no restart)
    ("contact_switches", "i8"),  # branch changes of a contact law with history (chainode.laws)
    ("resizes", "i8"),      # growths of the window inside the loop (grow_window)
])

EXIT_DONE, EXIT_CVODE_FAILED, EXIT_SWITCH_FAILED, EXIT_TOO_MANY_EVENTS, EXIT_LOG_FULL, \
    EXIT_WINDOW, EXIT_TOO_MANY_STEPS, EXIT_YIELD = range(8)

#: Output frames: the recorded spheres' state (``cols``; widened with the
#: window once it passes ``grow_at``, 0: fixed), the ledger of every frame over
#: the whole window (``rows``: :func:`chainode.physics.ledger_row`), the walls'
#: impulses, and scratch room for one state.
Frames = namedtuple("Frames", ["y", "mode", "s", "rows", "wall_impulse", "end_impulse",
                               "t_frame", "cols", "grow_at", "z", "zs", "zw"])

#: The last step ends (a ring, ``DRIVER.hist_head`` the latest), what CVODE
#: needs to rebuild its history at a new size (:func:`grow_window`) or at a
#: switch (:func:`rebuild_history`).
History = namedtuple("History", ["t", "y"])
#: step ends kept: the highest Adams order (12) plus one
HISTORY = 13
#: DRIVER.flag of an EXIT_WINDOW that asks for a resize (not a new instance)
GROW_RESIZE = 1
#: a step end closer to the switch than this fraction of the step before it is
#: left out of a rebuilt history (its divided differences would lose digits)
REBUILD_GAP = 1e-3
#: :func:`rebuild_history`: too few step ends in the ring (the caller restarts)
TOO_LITTLE_HISTORY = 1


def new_history(width: int) -> History:
    """Room for :data:`HISTORY` states of ``width`` unknowns."""
    return History(np.zeros(HISTORY), np.zeros((HISTORY, width)))


@kernel
def push_history(h, drv, t, ya):
    """Keep the step end (``t``, ``ya``) in the ring."""
    j = (drv.hist_head + 1) % h.t.size
    h.t[j] = t
    for q in range(ya.size):
        h.y[j, q] = ya[q]
    drv.hist_head = j
    drv.hist_n = min(drv.hist_n + 1, h.t.size)


#: Python steppers (``kind == PYTHON``) by key.
PYTHON_STEPPERS: dict = {}


def new_frames(k: int, width: int, y, hs, old: Frames | None = None, written: int = 0,
               cols=None, cap: int = 0) -> Frames:
    """Room for ``k`` frames: of fixed ``cols``, or (None) columns that follow the window.

    Those cover the spheres ``0 .. width-1`` with at most ``cap`` columns
    (:func:`chainode.recording.widened`).  Every column starts as the state
    its sphere has now in ``y`` and ``hs`` (outside the window: its rest
    state, all it ever had); with ``old``, its ``written`` frames are copied
    into the columns that stay (a wider window).
    """
    n = hs.mode.size
    keep = pos = None
    if cols is not None:
        cols, grow_at = np.asarray(cols, np.int64), 0
    else:
        cols, keep, pos = widened(np.arange(0) if old is None else old.cols, width, cap)
        grow_at = width
    w = cols.size
    f = Frames(np.empty((k, 2 * w)), np.empty((k, w), np.int8), np.zeros((k, w)),
               np.zeros((k, LEDGER_ROW)), np.zeros(k), np.zeros(k), np.zeros(k), cols,
               np.int64(grow_at), np.zeros(2 * n), np.zeros(n), np.zeros(n))
    f.y[:, 0::2] = y[2 * cols]
    f.y[:, 1::2] = y[2 * cols + 1]
    f.mode[:] = hs.mode[cols]
    if old is not None:
        f.y[:written, 2 * pos] = old.y[:written, 2 * keep]
        f.y[:written, 2 * pos + 1] = old.y[:written, 2 * keep + 1]
        f.mode[:written, pos] = old.mode[:written, keep]
        f.s[:written, pos] = old.s[:written, keep]
        for name in ("rows", "wall_impulse", "end_impulse", "t_frame"):
            getattr(f, name)[:written] = getattr(old, name)[:written]
    return f


@kernel
def write_frame(j, z, par, sp, hs, frames):
    """Frame ``j`` from the window's state ``z`` at its time (damping work: 0 here).

    The recorded spheres' columns, and the ledger summed over the window
    (the spheres beyond are at rest: nothing to add), from the physics'
    own ``shears``, ``friction_work`` and ``ledger_row``.
    """
    k = z.size // 2
    x = z[0::2]
    sk = frames.zs[:k]
    wk = frames.zw[:k]
    micro = shears(x, hs.mode, hs.anchor, sp, sk, hs.walls)
    friction_work(x, hs.mode, hs.slip_start, hs.closed_work, sp, wk)
    ledger_row(frames.rows[j], x, z[1::2], sk, wk, par, sp, micro, 0.0, hs.contacts)
    for c in range(frames.cols.size):  # element loops: kernels allocate nothing
        i = frames.cols[c]
        if i >= k:  # (cols ascend; beyond the window: the rest state the frames were made with)
            break
        frames.y[j, 2 * c] = z[2 * i]
        frames.y[j, 2 * c + 1] = z[2 * i + 1]
        frames.mode[j, c] = hs.mode[i]
        frames.s[j, c] = sk[i]


# ------------------------------------------------------------ stepper primitives
@kernel(nrt=True, internal=True)  # carray (views of C memory) needs numba's runtime
def advance(stp, y, t_stop):
    """One internal step (not beyond ``t_stop``); the state into ``y``. Returns (flag, t)."""
    if stp.kind == CAPI:
        flag = c_cvode(stp.f_cvode, stp.mem, t_stop, stp.yout, stp.tret, CV_ONE_STEP)
        t = f64_array(stp.tret, 1)[0]
        yd = nvector_data(as_pointer(stp.yout), stp.nv_offset, y.size)
        if yd.ctypes.data != y.ctypes.data:  # (the loop works on CVODE's vector itself)
            for q in range(y.size):
                y[q] = yd[q]
        return np.int64(flag), t
    key = stp.key
    with objmode(flag="int64", t="float64"):
        flag, t = PYTHON_STEPPERS[key].advance(t_stop, y)
    return flag, t


@kernel(nrt=True)  # carray (views of C memory) needs numba's runtime
def dense_output(stp, t, y_now, t_now, out):
    """The state at ``t`` (within the last step) into ``out``; returns CVODE's flag."""
    if stp.kind == CAPI:
        flag = c_get_dky(stp.f_get_dky, stp.mem, t, 0, stp.dky)
        yd = nvector_data(as_pointer(stp.dky), stp.nv_offset, out.size)
        for q in range(out.size):
            out[q] = yd[q]
        return np.int64(flag)
    if t != t_now:  # a Python stepper stops at every output time (see stop_time)
        return np.int64(-25)  # CV_BAD_T
    for q in range(out.size):
        out[q] = y_now[q]
    return np.int64(0)


@kernel(internal=True)
def stop_time(stp, next_target, t_end):
    """Where the next step must stop: ``t_end``, or the next output for a Python stepper."""
    if stp.kind == CAPI:
        return t_end
    return next_target


@kernel(nrt=True)  # carray (views of C memory) needs numba's runtime
def reinit(stp, t, y, t_end):
    """Restart CVODE at ``t`` from ``y`` (order 1, new history)."""
    if stp.kind == CAPI:
        add_counters(stp)
        yd = nvector_data(as_pointer(stp.yout), stp.nv_offset, y.size)
        if yd.ctypes.data != y.ctypes.data:
            for q in range(y.size):
                yd[q] = y[q]
        c_reinit(stp.f_reinit, stp.mem, t, stp.yout)
        c_set_stop_time(stp.f_set_stop_time, stp.mem, t_end)
        return
    key = stp.key
    with objmode():
        PYTHON_STEPPERS[key].reinit(t, y)


@kernel(nrt=True)  # carray (views of C memory) needs numba's runtime
def add_counters(stp):
    """Add CVODE's counters to the record (before CVodeReInit zeroes them).

    Steps, right-hand sides, error-test failures, root-function evaluations.
    """
    cnt = i64_array(stp.counter, 1)  # a C long: 64 bits on the platforms of the wheel
    c_call_pp(stp.f_num_steps, stp.mem, stp.counter)
    stp.steps += cnt[0]
    c_call_pp(stp.f_num_rhs, stp.mem, stp.counter)
    stp.rhs_evals += cnt[0]
    c_call_pp(stp.f_num_err_fails, stp.mem, stp.counter)
    stp.err_fails += cnt[0]
    c_call_pp(stp.f_num_g, stp.mem, stp.counter)
    stp.root_evals += cnt[0]


@kernel(nrt=True)  # carray (views of C memory) needs numba's runtime
def _order(stp, f):
    """An order CVODE reports (CVodeGetCurrentOrder or CVodeGetLastOrder)."""
    cnt = i64_array(stp.counter, 1)
    cnt[0] = 0  # (an int is written into the low half of this C long)
    c_call_pp(f, stp.mem, stp.counter)
    return cnt[0]


@kernel(nrt=True, internal=True)  # carray (views of C memory) needs numba's runtime
def rebuild_history(stp, hist, drv, t, ya, par, sp, hs):
    """CVODE continued from a switch at ``t`` with its order and step (no restart).

    CVodeResizeHistory at the same size: the history is the state at ``t``
    and the last step ends before it (from ``hist``), their right-hand sides
    evaluated in the modes after the switch, so that CVODE's Nordsieck
    array interpolates the motion that follows the switch, not the part of
    the step it took past the root in the old modes.  Returns CVODE's flag,
    or TOO_LITTLE_HISTORY where the ring holds fewer step ends than the
    order needs (the caller restarts instead).
    """
    if stp.hist_room == 0:
        return np.int64(TOO_LITTLE_HISTORY)
    q = max(_order(stp, stp.f_order), _order(stp, stp.f_last_order))
    need = q + 1  # CVODE asks for min(q + 1, q_max) right-hand sides
    m, head, size = drv.hist_n, drv.hist_head, hist.t.size
    skip = 0
    if m >= 2:
        t1 = hist.t[head]
        if t - t1 < REBUILD_GAP * (t1 - hist.t[(head - 1 + size) % size]):
            skip = 1  # (a step end all but at the switch)
    if need > stp.hist_room or 1 + m - skip < need:
        return np.int64(TOO_LITTLE_HISTORY)
    th = f64_array(stp.hist_t, need)
    yp = i64_array(stp.hist_y, need)
    fp = i64_array(stp.hist_f, need)
    n = ya.size
    for j in range(need):
        yv = nvector_data(as_pointer(yp[j]), stp.nv_offset, n)
        if j == 0:
            th[0] = t
            for i in range(n):  # (element loops: a slice copy compiles numba's shape-error path)
                yv[i] = ya[i]
        else:
            r = (head - (j - 1 + skip) + size) % size
            th[j] = hist.t[r]
            for i in range(n):
                yv[i] = hist.y[r, i]
        rhs(yv, par, sp, hs, nvector_data(as_pointer(fp[j]), stp.nv_offset, n))
    return np.int64(c_resize_history(stp.f_resize, stp.mem, stp.hist_t, stp.hist_y, stp.hist_f,
                                     np.int32(need), np.int32(need)))


#: CVODE's flags for a failed allocation (a fixed-point solver not made) and
#: a failed right-hand side
CV_MEM_FAIL, CV_RHSFUNC_FAIL = -20, -8


@kernel(internal=True)
def _grows_here(stp, frames, hist, k_new):
    """Whether :func:`grow_window` can grow the window to ``k_new`` spheres in the loop.

    Not where the stepper cannot (not resizable: no solver functions), the
    root functions have no slot for the new spheres' contact guards, the
    frames' columns or the ring of step ends must widen (new arrays: Python,
    which then calls :func:`grow_window_at`).
    """
    return (stp.f_fixed_point != 0 and k_new - 1 <= stp.grow_room
            and (frames.grow_at == 0 or k_new <= frames.grow_at)
            and hist.y.shape[1] >= 2 * k_new)


@kernel(nrt=True, internal=True)  # carray (views of C memory) needs numba's runtime
def grow_window(stp, drv, t, ya, k_new, rest, hist, par, sp, hs, tr):
    """The window grown to ``k_new`` spheres at the step end ``t``, in the loop.

    The one way a capi stepper's window grows without a restart (from the
    loop, or from Python after it made wider arrays: :func:`grow_window_at`):
    the segment closed in the old window; the vectors' lengths set in place
    (they have room for the whole chain) and the callbacks' length; the
    history (the last step ends, as many as CVODE's order + 2, the spheres
    that join at rest there: ``rest``) with its rates at the new size handed
    to CVodeResizeHistory; a fixed-point solver made at the new size; the
    ring's new columns set to the joiners' rest; the segment opened in the
    new window.  Returns (CVODE's flag, < 0: failed; the active state's view
    at the new size).  (Grown from Python, with a ctypes call for each step
    of this, a growth cost ~150-240 us.)
    """
    n_old, n_new = ya.size, 2 * k_new
    off, wide = stp.nv_offset, stp.nv_offset == 16
    close_segment(t, ya, par, sp, hs, tr)
    q = max(_order(stp, stp.f_order), _order(stp, stp.f_last_order))
    m = min(drv.hist_n, q + 2)
    vec = i64_array(stp.hist_y, 2 * HISTORY)  # the history's state vectors, then its rates'
    for j in range(2 * HISTORY):
        set_length(vec[j], n_new, wide)  # (they have room for the whole chain)
    set_length(stp.yout, n_new, wide)
    set_length(stp.dky, n_new, wide)
    i64_array(stp.neq_at, 1)[0] = n_new
    th = f64_array(stp.hist_t, m)
    size = hist.t.size
    for j in range(m):
        r = (drv.hist_head - j + size) % size
        th[j] = hist.t[r]
        yv = nvector_data(as_pointer(vec[j]), off, n_new)
        for i in range(n_old):
            yv[i] = hist.y[r, i]
        for i in range(n_old, n_new):
            yv[i] = rest[i]  # (at rest, all the time)
        # (CVODE's own callback: not another compile of the model)
        flag = c_rhs(stp.f_rhs, th[j], vec[j], vec[HISTORY + j], stp.user_data)
        if flag != 0:
            return np.int64(CV_RHSFUNC_FAIL), ya
    flag = c_resize_history(stp.f_resize, stp.mem, stp.hist_t, stp.hist_y, stp.hist_f,
                            np.int32(m), np.int32(m))
    if flag < 0:
        return np.int64(flag), ya
    nls = c_fixed_point(stp.f_fixed_point, stp.yout, np.int32(0), stp.ctx)
    if nls == 0:
        return np.int64(CV_MEM_FAIL), ya
    flag = c_call_pp(stp.f_set_nls, stp.mem, nls)
    if flag < 0:
        c_call_p(stp.f_nls_free, nls)
        return np.int64(flag), ya
    c_call_p(stp.f_nls_free, stp.nls)
    stp.nls = nls
    y_new = nvector_data(as_pointer(stp.yout), off, n_new)
    y0 = nvector_data(as_pointer(vec[0]), off, n_new)
    for i in range(n_new):
        y_new[i] = y0[i]
    open_segment(t, y_new, par, sp, hs, tr)
    for r in range(size):
        for i in range(n_old, n_new):
            hist.y[r, i] = y_new[i]  # (joiners at rest: a rebuild reads them)
    drv.window = k_new
    drv.resizes += 1
    return np.int64(0), y_new


@kernel(nrt=True)
def grow_window_at(stepper, driver, t, ya, k_new, rest, hist, params, sp, hs, tr):
    """:func:`grow_window` from Python (the records as arrays of one); CVODE's flag."""
    flag, _ = grow_window(stepper[0], driver[0], t, ya, k_new, rest, hist, params[0], sp, hs,
                          tr)
    return flag


#: :func:`clear_root_flag` asks CVODE for the state this fraction of ``t``
#: before the switch at ``t`` (10^4 times CVODE's time roundoff there)
CLEAR_BACK = 1e-10


@kernel(nrt=True, internal=True)  # carray (views of C memory) needs numba's runtime
def clear_root_flag(stp, t, t_prev):
    """After a rebuild at the switch ``t``: CVODE's "a root was found here" flag cleared.

    CVODE clears it only when a call finds no root between the last root
    and a later current time; a rebuild sets its time back to the root, so
    the flag stays set, and every later call evaluated the root functions
    once more at the last step end (with a dense output): 2.1 root
    evaluations per step instead of 1 (CVodeGetNumGEvals, paper case, rtol
    1e-10).  Two calls clear it: one that returns the state ``CLEAR_BACK t``
    before ``t`` (CV_NORMAL: interpolated, no step), then one that finds no
    root between ``t`` and ``t`` and returns ``t`` (CV_ONE_STEP: no step
    either).  Both write to the dense-output vector, not the state.  Only
    where that time lies inside CVODE's last step (it began at ``t_prev``,
    the step end before the switch); else the flag stays.
    """
    back = CLEAR_BACK * abs(t)
    if 2.0 * back >= t - t_prev:
        return np.int64(0)
    flag = c_cvode(stp.f_cvode, stp.mem, t - back, stp.dky, stp.tret, CV_NORMAL)
    if flag < 0:
        return np.int64(flag)
    return np.int64(c_cvode(stp.f_cvode, stp.mem, t, stp.dky, stp.tret, CV_ONE_STEP))


# ------------------------------------------------------------------- the loop
@kernel(internal=True)
def _emit_frames(stp, t, y_now, targets, outputs, frames, par, sp, hs, drv):
    """Write the output frames at every target up to ``t``; False on a failure.

    (Their time integrals come once the step's are known: :func:`_frame_integrals`.)
    """
    while drv.target < targets.size and targets[drv.target] <= t:
        if outputs[drv.target]:
            j = drv.frame
            z = frames.z[:y_now.size]
            flag = dense_output(stp, targets[drv.target], y_now, t, z)
            if flag < 0:
                drv.exit = EXIT_CVODE_FAILED
                drv.flag = flag
                return False
            write_frame(j, z, par, sp, hs, frames)
            frames.t_frame[j] = targets[drv.target]
            drv.frame += 1
        drv.target += 1
    return True


@kernel(internal=True)
def _frame_integrals(stp, y_now, t, first, par, sp, hs, tr, frames, drv):
    """The time integrals of the frames ``first ..`` written in the last step.

    The damping work needs the frame's state: dense output again (the frame
    lies in the last step); it joins the frame's ledger row.
    """
    for j in range(first, drv.frame):
        tf = frames.t_frame[j]
        frames.wall_impulse[j], frames.end_impulse[j] = integrals_at(tf, tr)
        if par.damping > 0.0:
            z = frames.z[:y_now.size]
            dense_output(stp, tf, y_now, t, z)
            w = damping_work_at(tr.damp, tf, z, par, sp, hs, tr)
            frames.rows[j, ROW_DAMPING] = w
            frames.rows[j, ROW_RESIDUAL] = row_residual(frames.rows, j, par)


@kernel(internal=True)
def _on_root(stp, lp, drv, ya, par, sp, hs, tr, log, frames, first, hist):
    """A root at ``t = drv.t``: switch, decide on a restart or a longer window. False: leave.

    The next segment is opened only where this loop goes on (a longer window
    opens it in the caller, with the new window).
    """
    t = drv.t
    close_segment(t, ya, par, sp, hs, tr)
    _frame_integrals(stp, ya, t, first, par, sp, hs, tr, frames, drv)  # (before the modes change)
    new_slip = False
    if lp.frictional:
        status, nev, new_slip, who = switch_modes(t, ya, sp, hs, log, drv.events,
                                                  lp.zeno_window, lp.settle_rounds)
        drv.events = nev
        if status != SWITCH_OK:
            drv.exit = EXIT_SWITCH_FAILED
            drv.flag = status
            drv.sphere = who
            return False
    changed, unsettled = switch_contacts(ya, hs, lp.settle_rounds)  # (none for Hertz)
    if unsettled:
        drv.exit = EXIT_SWITCH_FAILED
        drv.flag = SWITCH_UNSETTLED
        drv.sphere = unsettled  # (the contact behind that sphere + 1: array index of it + 1)
        return False
    if changed:
        drv.contact_switches += changed
    if drv.events > lp.max_events:
        drv.exit = EXIT_TOO_MANY_EVENTS
        drv.sphere = log.index[drv.events - 1] + 1  # the one too many
        return False
    k = drv.window
    # the window's edge guard fired (a resized window grows at the next step end)
    grow = k < lp.n and not lp.resize and edge_guard(ya) <= 0.0
    restart = new_slip or changed > 0 or lp.restart_always or grow
    if restart and lp.window and k < lp.n and not lp.resize:
        k_new = window_size(ya, k, lp.n, grow, lp.window_margin, lp.window_slack)
        if k_new > k:
            drv.exit = EXIT_WINDOW
            drv.flag = 0  # (a new instance: the restart happens anyway)
            drv.new_window = k_new
            return False
    open_segment(t, ya, par, sp, hs, tr)
    if lp.rebuild and not grow:
        flag = rebuild_history(stp, hist, drv, t, ya, par, sp, hs)
        if flag < 0:
            drv.exit = EXIT_CVODE_FAILED
            drv.flag = flag
            return False
        if flag != TOO_LITTLE_HISTORY:
            drv.rebuilds += 1
            flag = clear_root_flag(stp, t, hist.t[drv.hist_head])
            if flag < 0:
                drv.exit = EXIT_CVODE_FAILED
                drv.flag = flag
                return False
            push_history(hist, drv, t, ya)
            return True
    if restart:
        reinit(stp, t, ya, lp.t_end)
        drv.restarts += 1
        if lp.rebuild:  # the history starts again here
            drv.hist_n = 0
            push_history(hist, drv, t, ya)
    return True


@kernel
def run_hybrid(stepper, loop, driver, params, sp, hs, tr, log, ya, goals, frames, hist):
    """Integrate until every target is passed (or an exit); see the module docstring.

    The records (``stepper``, ``loop``, ``driver``, ``params``) come as
    arrays of one; ``sp`` is the :data:`chainode.physics.SPHERE` array.
    ``ya``: the active interleaved state ``y[:2 K]`` (for the capi backend
    CVODE's output vector itself: see ``state_view`` of the steppers, no
    copy per step); ``goals``: (``targets``, ``outputs``, ``rest``), the
    times to reach, whether each is an output frame, and the whole chain's
    state (beyond the window: at rest, what a growth adds).

    With ``loop.resize`` every accepted step end goes into ``hist`` and the
    window grows at the first step end where its edge sphere has moved
    (EXIT_WINDOW with ``flag = GROW_RESIZE``): the caller resizes CVODE's
    history, keeping its order and step (no restart; a restart at order 1
    measured 5e-9 of energy residual per growth at rtol 1e-10).
    """
    stp = stepper[0]
    lp = loop[0]
    drv = driver[0]
    par = params[0]
    targets, outputs, rest = goals
    drv.exit = EXIT_DONE
    while drv.target < targets.size:
        if log.t.size - drv.events < lp.n * lp.settle_rounds:  # room for any switching round
            drv.exit = EXIT_LOG_FULL
            break
        flag, t = advance(stp, ya, stop_time(stp, targets[drv.target], lp.t_end))
        if flag < 0:
            drv.exit = EXIT_CVODE_FAILED
            drv.flag = flag
            break
        drv.t = t
        first = drv.frame
        if targets[drv.target] <= t and not _emit_frames(stp, t, ya, targets, outputs, frames,
                                                       par, sp, hs, drv):
            break
        if flag == CV_ROOT_RETURN:
            if not _on_root(stp, lp, drv, ya, par, sp, hs, tr, log, frames, first, hist):
                break
            continue
        drv.steps += 1
        observe_step_end(t, ya, par, sp, hs, tr)
        if drv.frame > first:
            _frame_integrals(stp, ya, t, first, par, sp, hs, tr, frames, drv)
        if lp.resize or lp.rebuild:
            push_history(hist, drv, t, ya)
            # the wave nears the window's edge
            if lp.resize and drv.window < lp.n and edge_guard(ya) <= 0.0:
                k_new = window_size(ya, drv.window, lp.n, True, lp.window_margin,
                                    lp.window_slack)
                if _grows_here(stp, frames, hist, k_new):
                    flag, ya = grow_window(stp, drv, t, ya, k_new, rest, hist, par, sp, hs, tr)
                    if flag < 0:
                        drv.exit = EXIT_CVODE_FAILED
                        drv.flag = flag
                        break
                    continue
                drv.exit = EXIT_WINDOW
                drv.flag = GROW_RESIZE
                drv.new_window = k_new
                break
        if drv.steps >= lp.max_steps:
            drv.exit = EXIT_TOO_MANY_STEPS
            break
        drv.work += ya.size
        if drv.work >= lp.yield_work:  # let Python see a KeyboardInterrupt, show progress
            drv.work = 0
            drv.exit = EXIT_YIELD
            break
