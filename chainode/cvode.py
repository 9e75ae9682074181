"""The hybrid stick/slip chain on SUNDIALS CVODE.

The continuous state is interleaved per sphere, ``y = [x_0, v_0, x_1, v_1, ...]``
(banded Jacobian: lower 3, upper 1).  Each walled sphere carries a discrete
mode (stick, slip+, slip-) with its anchor, and one root function, positive
while the mode holds (:func:`chainode.physics.guards`).  At a root return the
modes are switched at the exact switch time and the guards re-evaluated until
they agree.  A stick -> slip switch restarts CVODE there (the time derivative
of the wall force jumps by ``2 k_t v``).  A slip -> stick switch happens at
``v = 0``, where force and force rate are both continuous: the solution is
smooth to third order, the integrator's history remains valid (the neglected
term is ``O(h^4 2 k_t a / m)``, about 1e-19 m at the steps used here, well
below every absolute tolerance), so integration continues without a restart.
``restart="always"`` restarts at every switch, for comparison.

Two backends drive the same CVODE (both from the scikit-sundae wheel):

``"capi"`` (default when available)
    compiled callbacks through :mod:`chainode._capi`, fixed-point iteration;
``"sksundae"``
    scikit-sundae's Python API, Newton iteration with the analytic band
    Jacobian.  Slower (each callback costs a few microseconds of Python), kept
    as the portable fallback and as a cross-check.

Pitfalls handled (scikit-sundae 1.2): its defaults (BDF, dense, rtol 1e-5,
scalar atol, 500 steps) are replaced; the events callable's history is built
fresh per run and emptied after every root; a guard that just fired is never
left at exactly zero at a restart (:data:`chainode.physics.GUARD_BAND`), so
CVODE never prints "root functions identically 0"; the step is bounded by a
fraction of the shortest contact time so that no guard changes sign twice
inside one step.
"""

from __future__ import annotations

import time

import numpy as np

from . import _capi
from . import _tracker as trk
from .physics import P_F2, ledger, pack_params, shear
from .result import Result, SolverStats, energy_series, event_log

__all__ = ["run_cvode", "ChatteringError", "IntegrationError", "default_atol",
           "ATOL_FACTOR", "MAX_STEP_FRACTION", "NONLIN_CONV_COEF"]

_CV_ROOT = 2
_SETTLE_ROUNDS = 8  # rounds of guard re-evaluation after a switch before giving up
_WINDOW_MARGIN = 12  # spheres kept beyond the farthest one that moves
_WINDOW_SLACK = 4  # the window grows (at a restart) once fewer than this many are left

#: default ``max_step`` as a fraction of :attr:`Chain.contact_time`
MAX_STEP_FRACTION = 1.0 / 20.0

#: absolute tolerance = ATOL_FACTOR * rtol * natural scale of the component
ATOL_FACTOR = 1e-2

#: CVODE's nonlinear convergence coefficient for the fixed-point corrector
#: (CVODE's own default).  A looser 0.8 (about 1.35 instead of 1.9
#: right-hand sides per step: mostly one corrector pass) was measured on the
#: accuracy study's five cases: at rtol 1e-8 it gives smaller energy-residual,
#: dissipated-fraction and peak errors in all five, but its errors fall with
#: rtol less regularly (lucky cancellations), so it is an option, not the
#: default; the accuracy study sweeps both.
NONLIN_CONV_COEF = 0.1


class IntegrationError(RuntimeError):
    """CVODE failed (the message carries its flag and the time)."""


class ChatteringError(IntegrationError):
    """An event storm: one sphere switching mode without time advancing."""


def default_atol(chain, rtol: float) -> np.ndarray:
    """Per-component absolute tolerances, interleaved like the state.

    ``ATOL_FACTOR * rtol`` times the natural scale of each component: the
    head-on Hertz overlap for displacements (the shear displacement is a
    difference of displacements, ``s_max`` being smaller than the overlap
    scale), ``v0`` for velocities.
    """
    n = chain.n
    a = ATOL_FACTOR * rtol
    x_scale = chain.overlap_scale
    if chain.frictional:
        x_scale = min(x_scale, chain.s_max)
    atol = np.empty(2 * n)
    atol[0::2] = a * x_scale
    atol[1::2] = a * chain.v0
    return atol


class SksundaeStepper:
    """CVODE through scikit-sundae's Python API (Newton + analytic band Jacobian)."""

    name = "sksundae"

    def __init__(self, w, neq, ng, rootdir, *, rtol, atol, method, max_step, max_order,
                 max_num_steps, t_end):
        import sksundae as sun

        def rhs(t, y, yp):
            trk.ws_rhs(y, w, yp)

        def jac(t, y, yp, jj):
            trk.ws_jac(y, w, jj)

        def events(t, y, g):
            trk.ws_guards(t, y, w, g)

        events.direction = list(rootdir)
        self._events = events  # fresh per run: scikit-sundae keeps history on it
        opts = dict(method="Adams" if method == "adams" else "BDF", rtol=rtol, atol=atol,
                    linsolver="band", lband=3, uband=1, jacfn=jac, eventsfn=events,
                    num_events=ng, max_step=max_step, max_num_steps=int(max_num_steps))
        if max_order is not None:
            opts["max_order"] = int(max_order)
        self._solver = sun.cvode.CVODE(rhs, **opts)
        self._t_end = t_end
        self._nfev = self._njev = 0
        self._last = None
        self._roots = np.zeros(ng, np.intc)
        self.t = 0.0  # the last time reached (set by the event loop)

    def reinit(self, t, y):
        if self._last is not None:
            self._nfev += int(self._last.nfev)
            self._njev += int(self._last.njev)
            self._last = None
        self._solver.init_step(t, np.asarray(y, float))

    def advance(self, tout):
        r = self._solver.step(tout, tstop=self._t_end)
        self._last = r
        ev = self._events
        if r.status == _CV_ROOT:
            self._roots[:] = ev._i[-1]
        ev._i.clear()
        ev._t.clear()
        ev._y.clear()
        ev._i_cnt[:] = 0
        return r.status, float(r.t), r.y

    def roots(self):
        return self._roots

    def counters(self):
        f, j = self._nfev, self._njev
        if self._last is not None:
            f += int(self._last.nfev)
            j += int(self._last.njev)
        return np.array([0, f, j], np.int64)

    def close(self):
        self._solver = None


def run_cvode(chain, t_end, t_eval, *, rtol=1e-8, atol=None, method="adams", max_step=None,
              max_order=None, backend=None, restart="stick_to_slip", window=True,
              max_events=1_000_000, zeno_switches=16, zeno_window=None, vector_ops="numba",
              sample_dt=None, nonlin_conv_coef=NONLIN_CONV_COEF, compiled_loop=True):
    """Integrate the hybrid ODE with CVODE; see :func:`chainode.simulate`.

    With ``window=True`` only the spheres that move are integrated: CVODE sees
    the first ``K`` spheres, the rest being exactly at rest, and ``K`` grows
    (at a restart) when the edge guard reports motion near the window's end
    (see :data:`chainode._tracker.EDGE_X`).  ``vector_ops="numba"`` runs the
    ``capi`` backend's hottest N_Vector operations on :mod:`chainode._nvector`
    (``"sundials"``: the library's own kernels).  Peaks and maxima are
    tracked on samples at least ``sample_dt`` apart (default
    :data:`chainode._tracker.SAMPLE_FRACTION` of the contact time; 0 samples
    every step end); the energy residual is evaluated at every step end.
    ``nonlin_conv_coef`` (``capi`` backend) sets CVODE's nonlinear
    convergence coefficient (:data:`NONLIN_CONV_COEF`).  The ``capi`` backend's
    event loop runs compiled (:func:`chainode._tracker.drive`); with
    ``compiled_loop=False`` it runs the same loop in Python (as the
    ``sksundae`` backend always does), for comparison.
    """
    wall0 = time.perf_counter()
    n = chain.n
    p = pack_params(chain)
    frictional = chain.frictional
    if atol is None:
        atol = default_atol(chain, rtol)
    atol = np.broadcast_to(np.asarray(atol, float), (2 * n)).copy()
    if max_step is None:
        max_step = MAX_STEP_FRACTION * chain.contact_time
    if zeno_window is None:
        zeno_window = 1e-6 * chain.contact_time
    if backend is None:
        backend = "capi" if _capi.available() else "sksundae"
    if sample_dt is None:
        sample_dt = trk.SAMPLE_FRACTION * chain.contact_time
    w = trk.new_workspace(p, n, float(sample_dt))
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = trk.views(w)

    y = np.zeros(2 * n)  # the full state; CVODE integrates y[:2 K]
    y[1] = chain.v0
    first_slip = np.full(n, np.nan)
    gbuf = np.zeros(max(n - 1, 1))
    recent = np.full((n, zeno_switches), -np.inf)  # last switch times per sphere
    cap = 4096
    ev = [np.empty(cap), np.empty(cap, np.int32), np.empty(cap, np.int8), np.empty(cap, np.int8)]
    nev = 0
    stepper_cls = _capi.CApiStepper if backend == "capi" else SksundaeStepper
    extra = {"vector_ops": vector_ops, "nonlin_conv_coef": nonlin_conv_coef} \
        if backend == "capi" else {}
    max_num_steps = int(10 * t_end / max_step) + 100_000
    acc = np.zeros(3, np.int64)  # counters of the steppers already closed

    def make_stepper(K):
        ns = K - 1 if frictional else 1  # switching guards (or one constant guard)
        ng = ns + (1 if K < n else 0)  # plus the edge guard
        st = stepper_cls(w, 2 * K, ng, [-1] * ng, rtol=rtol, atol=atol[:2 * K], method=method,
                         max_step=max_step, max_order=max_order, max_num_steps=max_num_steps,
                         t_end=t_end, **extra)
        return st, ns, ng

    # the first window: as after a restart, from no window at all
    K = trk.window_size(y, 0, n, False, _WINDOW_MARGIN, _WINDOW_SLACK) if window else n
    stepper, ns, ng = make_stepper(K)
    kernels = getattr(stepper, "vector_kernels", 0)

    t_out = np.asarray(t_eval, float)
    k = t_out.size
    # output frames: the state and what its ledger needs (computed after the run)
    rec_y = np.zeros((k, 2 * n))
    rec_mode = np.zeros((k, n), np.int8)
    rec_anchor, rec_xstart, rec_wsph = (np.zeros((k, n)) for _ in range(3))
    frames = (rec_y, rec_mode, rec_anchor, rec_xstart, rec_wsph)
    always = restart == "always"
    trk.ws_open(0.0, y[:2 * K], w)
    stepper.reinit(0.0, y[:2 * K])

    j = 0
    while j < k and t_out[j] <= 0.0:
        trk.snapshot(j, y, w, *frames)
        j += 1
    targets = [(float(tt), True) for tt in t_out[j:]]
    if not targets or targets[-1][0] < t_end:
        targets.append((float(t_end), False))
    st = np.zeros(trk.N_ST, np.int64)
    st[trk.S_J] = j
    tgt = np.array([tt for tt, _ in targets])
    outs = np.array([o for _, o in targets])
    args = (gbuf, first_slip, ev, recent, zeno_window, frictional, always, window, max_events)
    t = 0.0
    try:
        while True:
            loop = _drive if backend == "capi" and compiled_loop else _python_loop
            loop(stepper, t_end, tgt, outs, st, y, K, n, ns, ng, w, *args, frames)
            code = st[trk.S_EXIT]
            t = stepper.t if loop is _python_loop else float(stepper.tret[0])
            if code == trk.EXIT_DONE:
                break
            if code == trk.EXIT_FAIL:
                raise IntegrationError(f"CVODE failed with flag {st[trk.S_STATUS]} at "
                                       f"t={t:.6e} s")
            if code == trk.EXIT_SWITCH:
                _check_switch(st[trk.S_STATUS], t, st[trk.S_WHO], zeno_switches, zeno_window)
            if code == trk.EXIT_EVENTS:
                raise ChatteringError(f"more than max_events={max_events} switches by "
                                      f"t={t:.6e} s")
            if code == trk.EXIT_ROOM:  # room for any switching round
                ev = [np.concatenate([a, np.empty(max(a.size, n * _SETTLE_ROUNDS), a.dtype)])
                      for a in ev]
                args = (gbuf, first_slip, ev, recent, zeno_window, frictional, always, window,
                        max_events)
            if code == trk.EXIT_WINDOW:  # a longer window: a new CVODE instance
                acc += stepper.counters()
                stepper.close()
                K = int(st[trk.S_KNEW])
                stepper, ns, ng = make_stepper(K)
                trk.ws_open(t, y[:2 * K], w)
                stepper.reinit(t, y[:2 * K])
                st[trk.S_RESTARTS] += 1
        trk.ws_close(t, y[:2 * K], w)
        acc += stepper.counters()
        steps, nfev, njev = (int(v) for v in acc)
    finally:
        stepper.close()
    nev, restarts = int(st[trk.S_NEV]), int(st[trk.S_RESTARTS])
    rec_s, rec_led = _frame_ledgers(frames, p)
    if backend == "sksundae":  # it does not report steps: count step-end samples
        steps = max(int(ts[trk.N_ENDS]) - k, 0)
    # spheres never reached by the window never moved (by more than ~1e-100 m)
    never = ~np.isfinite(vmax)
    vmax[never] = 0.0
    dmax[~np.isfinite(dmax)] = 0.0
    work_sphere = _work_per_sphere(y[0::2], mode, xstart, wsph, p)
    events_arr = event_log(ev[0][:nev], ev[1][:nev], ev[2][:nev], ev[3][:nev])
    energy = energy_series(rec_led, chain.energy_in)
    stats = SolverStats(
        method="cvode", steps=int(steps), rhs_evals=int(nfev), jac_evals=int(njev),
        events=int(nev), restarts=restarts, wall_time=time.perf_counter() - wall0,
        settings={"rtol": float(rtol), "atol_min": float(atol.min()),
                  "atol_max": float(atol.max()), "method": method, "backend": backend,
                  "max_step": float(max_step), "max_order": max_order, "restart": restart,
                  "window": bool(window), "final_window": int(K),
                  "vector_ops": "numba" if kernels else "sundials",
                  "sample_dt": float(sample_dt),
                  "nonlin_conv_coef": float(nonlin_conv_coef) if backend == "capi" else None},
    )
    return Result(
        chain=chain, t_end=float(t), t=t_out.copy(), x=rec_y[:, 0::2].copy(),
        v=rec_y[:, 1::2].copy(), s=rec_s, mode=rec_mode, energy=energy,
        energy_residual=float(ts[trk.MAX_RES]), friction_work=float(work_sphere.sum()),
        friction_work_sphere=work_sphere, peak_velocity=vmax.copy(), peak_time=tvmax.copy(),
        max_overlap=dmax.copy(), max_overlap_time=tdmax.copy(), first_slip_time=first_slip,
        events=events_arr, stats=stats,
    )


def _drive(stepper, t_end, tgt, outs, st, y, K, n, ns, ng, w, gbuf, first_slip, ev, recent,
           zeno_window, frictional, always, window, max_events, frames):
    """The event loop, compiled (:func:`chainode._tracker.drive`)."""
    trk.drive(stepper.fp, stepper.mem_addr, stepper.yv_addr, stepper.y, stepper.tret,
              stepper.rootsfound, stepper.cnt, stepper.acc, float(t_end), tgt, outs, st, y, K,
              n, ns, ng, w, gbuf, first_slip, ev[0], ev[1], ev[2], ev[3], recent,
              zeno_window, _SETTLE_ROUNDS, frictional, always, bool(window), max_events,
              _WINDOW_MARGIN, _WINDOW_SLACK, *frames)


def _python_loop(stepper, t_end, tgt, outs, st, y, K, n, ns, ng, w, gbuf, first_slip, ev,
                 recent, zeno_window, frictional, always, window, max_events, frames):
    """The event loop of :func:`_drive` in Python, for the scikit-sundae backend.

    Same exits and state array; ``stepper.t`` holds the last time.
    """
    ti, j, nev, restarts = (int(st[q]) for q in (trk.S_TI, trk.S_J, trk.S_NEV,
                                                   trk.S_RESTARTS))
    st[trk.S_EXIT] = trk.EXIT_DONE
    while ti < tgt.size:
        if ev[0].size - nev < n * _SETTLE_ROUNDS:
            st[trk.S_EXIT] = trk.EXIT_ROOM
            break
        flag, t, yv = stepper.advance(tgt[ti])
        stepper.t = t
        if flag < 0:
            st[trk.S_EXIT], st[trk.S_STATUS] = trk.EXIT_FAIL, flag
            break
        y[:2 * K] = yv
        ya = y[:2 * K]
        if flag == _CV_ROOT:
            fired = stepper.roots()
            status, nev, new_slip, who = trk.ws_root(
                t, ya, w, fired, gbuf, first_slip, ev[0], ev[1], ev[2], ev[3], nev, recent,
                zeno_window, _SETTLE_ROUNDS, frictional)
            if status != trk.SW_OK:
                st[trk.S_EXIT], st[trk.S_STATUS], st[trk.S_WHO] = trk.EXIT_SWITCH, status, who
                break
            if nev > max_events:
                st[trk.S_EXIT] = trk.EXIT_EVENTS
                break
            grow = ng > ns and fired[ns] != 0
            restart = new_slip or always or grow
            if restart and window and K < n:
                k_new = trk.window_size(y, K, n, grow, _WINDOW_MARGIN, _WINDOW_SLACK)
                if k_new > K:
                    st[trk.S_EXIT], st[trk.S_KNEW] = trk.EXIT_WINDOW, k_new
                    break
            if restart:
                stepper.reinit(t, ya)
                restarts += 1
            continue
        if outs[ti]:
            trk.snapshot(j, y, w, *frames)
            j += 1
        ti += 1
    st[trk.S_TI], st[trk.S_J], st[trk.S_NEV], st[trk.S_RESTARTS] = ti, j, nev, restarts


def _work_per_sphere(xs, mode, xstart, wsph, p):
    """Friction work per sphere: closed slips plus the slips still under way."""
    return wsph + np.where(mode != 0, p[P_F2] * mode * (xs - xstart), 0.0)


def _frame_ledgers(frames, p):
    """Shear displacements and ledger rows (kinetic, Hertz, shear, friction) of the frames."""
    rec_y, rec_mode, rec_anchor, rec_xstart, rec_wsph = frames
    k, n = rec_mode.shape
    rec_s = np.zeros((k, n))
    rec_led = np.empty((k, 4))
    for j in range(k):
        xs, vs = rec_y[j, 0::2], rec_y[j, 1::2]
        mode = rec_mode[j].astype(float)
        shear(xs, mode, rec_anchor[j], p, rec_s[j])
        work = _work_per_sphere(xs, mode, rec_xstart[j], rec_wsph[j], p)
        rec_led[j] = ledger(xs, vs, rec_s[j], p, float(work.sum()))[:4]
    return rec_s, rec_led


def _check_switch(status, t, sphere, zeno_switches, zeno_window):
    """Turn a non-OK status of :func:`chainode._tracker.ws_switch` into an error."""
    if status == trk.SW_ZENO:
        raise ChatteringError(
            f"event storm at t={t:.9e} s: sphere {sphere} switched mode {zeno_switches} "
            f"times within {zeno_window:.3e} s (chattering / Zeno)")
    if status == trk.SW_FULL:  # cannot happen: room is made before every call
        raise IntegrationError(f"event log overflow at t={t:.9e} s")
    if status == trk.SW_UNSETTLED:
        raise ChatteringError(
            f"guards did not settle after {_SETTLE_ROUNDS} rounds of switching at t={t:.9e} s")
