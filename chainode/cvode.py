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

import math
import time

import numpy as np

from . import _capi
from . import _tracker as trk
from .physics import P_F2, P_SMAX, STICK, guards, ledger, pack_params, shear
from .result import EVENT_DTYPE, Result, SolverStats

__all__ = ["run_cvode", "ChatteringError", "IntegrationError", "default_atol",
           "ATOL_FACTOR", "MAX_STEP_FRACTION"]

_CV_ROOT = 2

#: default ``max_step`` as a fraction of :attr:`Chain.contact_time`
MAX_STEP_FRACTION = 1.0 / 20.0

#: absolute tolerance = ATOL_FACTOR * rtol * natural scale of the component
ATOL_FACTOR = 1e-2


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
        return None, f, j

    def close(self):
        self._solver = None


def run_cvode(chain, t_end, t_eval, *, rtol=1e-8, atol=None, method="adams", max_step=None,
              max_order=None, backend=None, restart="stick_to_slip", max_events=1_000_000,
              zeno_switches=16, zeno_window=None):
    """Integrate the hybrid ODE with CVODE; see :func:`chainode.simulate`."""
    wall0 = time.perf_counter()
    n = chain.n
    p = pack_params(chain)
    nw = n - 1 if chain.frictional else 0
    ng = max(nw, 1)
    if atol is None:
        atol = default_atol(chain, rtol)
    atol = np.broadcast_to(np.asarray(atol, float), (2 * n)).copy()
    if max_step is None:
        max_step = MAX_STEP_FRACTION * chain.contact_time
    if zeno_window is None:
        zeno_window = 1e-6 * chain.contact_time
    if backend is None:
        backend = "capi" if _capi.available() else "sksundae"
    w = trk.new_workspace(p, n)
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = trk.views(w)

    y = np.zeros(2 * n)
    y[1] = chain.v0
    first_slip = np.full(n, np.nan)
    gbuf = np.zeros(ng)
    recent = np.full((n, zeno_switches), -np.inf)  # last switch times per sphere
    stepper_cls = _capi.CApiStepper if backend == "capi" else SksundaeStepper
    stepper = stepper_cls(
        w, 2 * n, ng, [-1] * ng, rtol=rtol, atol=atol, method=method, max_step=max_step,
        max_order=max_order, max_num_steps=int(10 * t_end / max_step) + 100_000, t_end=t_end)

    t_out = np.asarray(t_eval, float)
    k = t_out.size
    rec_y = np.empty((k, 2 * n))
    rec_s = np.empty((k, n))
    rec_mode = np.empty((k, n), np.int8)
    rec_led = np.empty((k, 4))
    ev_rows = []
    restarts = 0
    always = restart == "always"
    trk.ws_open(0.0, y, w)
    stepper.reinit(0.0, y)

    def record(j, yy):
        rec_y[j] = yy
        rec_mode[j] = mode
        xs, vs = yy[0::2], yy[1::2]
        ss = rec_s[j]
        shear(xs, mode, anchor, p, ss)
        work = wsph.sum() + np.sum(np.where(mode != 0, p[P_F2] * mode * (xs - xstart), 0.0))
        rec_led[j] = ledger(xs, vs, ss, p, float(work))[:4]

    j = 0
    while j < k and t_out[j] <= 0.0:
        record(j, y)
        j += 1
    targets = [(float(tt), True) for tt in t_out[j:]]
    if not targets or targets[-1][0] < t_end:
        targets.append((float(t_end), False))
    t = 0.0
    try:
        ti = 0
        while ti < len(targets):
            target, is_output = targets[ti]
            flag, t, yv = stepper.advance(target)
            if flag < 0:
                raise IntegrationError(f"CVODE failed with flag {flag} at t={t:.6e} s")
            y = np.array(yv)
            if flag == _CV_ROOT:
                fired = stepper.roots()[:ng].copy()
                trk.ws_close(t, y, w)
                new_slip = _switch(t, y, mode, anchor, p, gbuf, fired if nw else None, xstart,
                                   wsph, first_slip, ev_rows, recent, zeno_window, max_events)
                trk.ws_open(t, y, w)
                if new_slip or always:
                    stepper.reinit(t, y)
                    restarts += 1
                continue
            if is_output:
                record(j, y)
                j += 1
            ti += 1
        trk.ws_close(t, y, w)
        steps, nfev, njev = stepper.counters()
    finally:
        stepper.close()
    if steps is None:  # scikit-sundae does not report steps: count step-end samples
        steps = max(int(ts[trk.N_SAMPLES]) - k, 0)
    mode_i = mode.astype(np.int8)
    work_sphere = wsph.copy()
    work_sphere += np.where(mode_i != 0, p[P_F2] * mode * (y[0::2] - xstart), 0.0)
    events_arr = np.array(ev_rows, EVENT_DTYPE) if ev_rows else np.empty(0, EVENT_DTYPE)
    e0 = chain.energy_in
    energy = {"kinetic": rec_led[:, 0].copy(), "hertz": rec_led[:, 1].copy(),
              "shear": rec_led[:, 2].copy(), "friction": rec_led[:, 3].copy()}
    energy["residual"] = (rec_led.sum(axis=1) - e0) / e0
    stats = SolverStats(
        method="cvode", steps=int(steps), rhs_evals=int(nfev), jac_evals=int(njev),
        events=len(ev_rows), restarts=restarts, wall_time=time.perf_counter() - wall0,
        settings={"rtol": float(rtol), "atol_min": float(atol.min()),
                  "atol_max": float(atol.max()), "method": method, "backend": backend,
                  "max_step": float(max_step), "max_order": max_order, "restart": restart},
    )
    return Result(
        chain=chain, t_end=float(t), t=t_out.copy(), x=rec_y[:, 0::2].copy(),
        v=rec_y[:, 1::2].copy(), s=rec_s, mode=rec_mode, energy=energy,
        energy_residual=float(ts[trk.MAX_RES]), friction_work=float(work_sphere.sum()),
        friction_work_sphere=work_sphere, peak_velocity=vmax.copy(), peak_time=tvmax.copy(),
        max_overlap=dmax.copy(), max_overlap_time=tdmax.copy(), first_slip_time=first_slip,
        events=events_arr, stats=stats,
    )


def _switch(t, y, mode, anchor, p, gbuf, fired, xstart, wsph, first_slip, ev_rows, recent,
            zeno_window, max_events):
    """Switch the modes whose guards fired, re-evaluating until all agree.

    Returns True when some sphere went from stick to slip (CVODE must then be
    restarted).  Raises :class:`ChatteringError` on an event storm.
    """
    if fired is None:
        return False
    x, v = y[0::2], y[1::2]
    smax = p[P_SMAX]
    f2 = p[P_F2]
    new_slip = False
    todo = set((np.flatnonzero(fired) + 1).tolist())
    for _ in range(8):
        guards(x, v, mode, anchor, p, gbuf)
        todo.update((np.flatnonzero(gbuf <= 0.0) + 1).tolist())
        if not todo:
            return new_slip
        for i in sorted(todo):
            old = int(mode[i])
            if old == STICK:
                new = 1 if x[i] - anchor[i] > 0.0 else -1
                xstart[i] = x[i]
                new_slip = True
                if math.isnan(first_slip[i]):
                    first_slip[i] = t
            else:
                new = STICK
                wsph[i] += f2 * old * (x[i] - xstart[i])
                anchor[i] = x[i] - old * smax
            mode[i] = new
            ev_rows.append((t, i, i + 1, old, new))
            rec = recent[i]
            rec[:-1] = rec[1:]
            rec[-1] = t
            if t - rec[0] < zeno_window:
                raise ChatteringError(
                    f"event storm at t={t:.9e} s: sphere {i + 1} switched mode "
                    f"{rec.size} times within {t - rec[0]:.3e} s (chattering / Zeno)")
        if len(ev_rows) > max_events:
            raise ChatteringError(f"more than max_events={max_events} switches by t={t:.6e} s")
        todo = set()
    raise ChatteringError(f"guards did not settle after 8 rounds of switching at t={t:.9e} s")
