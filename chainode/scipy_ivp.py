"""An independent cross-check: the hybrid ODE on scipy's explicit solvers (``method="scipy"``).

:class:`ScipyIntegrator` was written against the checklist of
:class:`chainode.Integrator` alone, in numpy: the force law, the ledgers,
the guards, the root search and the switches are its own (no compiled
kernel of chainode runs in it), so where it agrees with ``"cvode"`` and
``"central_difference"`` the agreement is not that of shared code.  It is
slow (numpy per right-hand side, Python per step: 49-64x CVODE's time on
the paper's case, ``docs/integrators.md``) and integrates the whole chain.

The state is ``[x_0 .. x_{n-1}, v_0 .. v_{n-1}, W_d, J_w, J_e]``: positions,
velocities and three integrals the ledgers need (contact damping work, the
side walls' and the far-end wall's impulses), all under the solver's error
control.  A step is one ``step()`` of a :class:`scipy.integrate.OdeSolver`
(``integrator="DOP853"`` by default, any of ``solve_ivp``'s explicit or
implicit methods by name); after it every guard of
:meth:`chainode.Integrator` item 4 is evaluated at the step end, and a
guard below zero is located on the step's dense output by bisection to a
few ulps of time.  At the earliest root the spheres whose guards have
crossed switch, and the solver starts again from the root (order and step
of a new start: the right-hand side is not smooth there).  ``max_step``
(default contact time / 20) keeps any guard from crossing twice inside one
step.  Frames are the dense output at the output times; the peaks are the
largest of ``peak_samples`` points of the dense output per step and its step
ends, refined by a parabola through the three samples around the largest.
"""

from __future__ import annotations

import math

import numpy as np

from .cvode import default_atol
from .integrators import (
    ChatteringError,
    IntegrationError,
    Integrator,
    RunCost,
    RunLedgers,
    RunRecord,
    SimulationInterrupted,
    SphereRecords,
    recorded_frames,
)
from .options import (
    MAX_STEP_FRACTION,
    OptionField,
    _Options,
    choice,
    integer,
    optional,
    positive,
    rtol_range,
    tolerances,
)
from .physics import LEDGER_ROW, MODE_NAMES
from .recording import frame_columns

__all__ = ["ScipyIntegrator", "ScipyOptions"]

#: bisection of a guard's root stops when the bracket is this many ulps of t wide
ROOT_ULPS = 4.0
#: steps between two progress reports (about 0.01-0.1 s)
REPORT_STEPS = 32


class ScipyOptions(_Options):
    """Options of the scipy cross-check (``simulate(chain, t_end, "scipy", **options)``)."""

    FIELDS = (
        OptionField("rtol", 1e-8, rtol_range, "relative tolerance of the scipy solver"),
        OptionField("atol", None, optional(tolerances),
                    "absolute tolerance of positions and velocities: a scalar, or one per "
                    "component [x_0, v_0, x_1, ...] (2 n entries); default as CVODE's "
                    "(chainode.default_atol)"),
        OptionField("integrator", "DOP853",
                    choice("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"),
                    "the scipy.integrate solver (solve_ivp's method names)"),
        OptionField("max_step", None, optional(positive),
                    "largest step (s); default MAX_STEP_FRACTION of the contact time"),
        OptionField("max_events", 1_000_000, integer(1),
                    "more mode switches than this raise ChatteringError"),
        OptionField("settle_rounds", 8, integer(1),
                    "rounds of guard re-evaluation at one root before ChatteringError"),
        OptionField("peak_samples", 4, integer(0, 64),
                    "points of the dense output inside each step where the peaks are sought"),
    )
    __slots__ = tuple(f.name for f in FIELDS)

    def resolved(self, chain) -> dict:
        """Every setting with ``max_step`` filled in for ``chain``."""
        d = self.as_dict()
        d["max_step"] = self.max_step or MAX_STEP_FRACTION * chain.contact_time
        return d


class _Model:
    """The chain's forces, guards and ledgers in numpy (the checklist's model, item 3)."""

    def __init__(self, chain):
        n = self.n = chain.n
        self.m = chain.masses
        self.kn = chain.kn_contacts
        self.walled = chain.walled.copy()
        self.kw = np.where(self.walled, 2.0 * chain.k_t_spheres, 0.0)  # both walls
        self.fc = np.where(self.walled, 2.0 * chain.values("mu") * chain.values("normal_force"),
                           0.0)
        self.s_max = chain.s_max_spheres
        self.a = chain.damping or 0.0
        self.end_k, self.end_gap = chain.end_kn, chain.end_gap
        self.load = chain.precompression
        self.x0 = chain.initial_positions.copy()
        self.e0, self.p0 = chain.energy_in, chain.momentum_in
        self.e_static = chain.static_energy
        self.v_in = chain.v0
        self.size = 2 * n + 3

    def forces(self, x, v, mode, anchor):
        """(acceleration, damping power, side walls' force, far-end wall's force)."""
        d = x[:-1] - x[1:]
        dc = np.maximum(d, 0.0)
        root = np.sqrt(dc)
        f = self.kn * dc * root
        power = 0.0
        if self.a > 0.0:
            rate = v[:-1] - v[1:]
            fd = np.where(d > 0.0, np.maximum(1.5 * self.a * self.kn * root * rate, -f), 0.0)
            f = f + fd
            power = float(fd @ rate)
        total = np.zeros(self.n)
        total[:-1] -= f
        total[1:] += f
        fw = np.where(self.walled, np.where(mode == 0, -self.kw * (x - anchor),
                                            -mode * self.fc), 0.0)
        total += fw
        f_end = 0.0
        if self.end_k > 0.0:
            de = max(x[-1] - self.end_gap, 0.0)
            f_end = -self.end_k * de * math.sqrt(de)
            total[-1] += f_end
        if self.load != 0.0:
            total[1] += self.load
        return total / self.m, power, float(fw.sum()), f_end

    def shear(self, x, mode, anchor):
        """Shear displacement per sphere (0 where there is no wall)."""
        return np.where(self.walled, np.where(mode == 0, x - anchor, mode * self.s_max), 0.0)

    def guards(self, x, v, mode, anchor):
        """Per sphere, positive while its mode holds (+inf where there is no wall)."""
        g = np.where(mode == 0, self.s_max - np.abs(x - anchor), mode * v)
        return np.where(self.walled, g, np.inf)

    def friction_work(self, x, mode, slip_start, closed):
        """Per sphere: the closed slips' work plus the slip under way's."""
        return closed + np.where(mode != 0, self.fc * mode * (x - slip_start), 0.0)

    def ledger(self, t, y, s, work):
        """(the energy terms of chainode.physics.ENERGY_TERMS, residual, momentum, p residual)."""
        n = self.n
        x, v = y[:n], y[n:2 * n]
        ke = 0.5 * float(self.m @ (v * v))
        d = np.maximum(x[:-1] - x[1:], 0.0)
        he = 0.4 * float(self.kn @ (d * d * np.sqrt(d)))
        de = max(x[-1] - self.end_gap, 0.0) if self.end_k > 0.0 else 0.0
        ee = 0.4 * self.end_k * de * de * math.sqrt(de)
        se = 0.5 * float(self.kw @ (s * s))
        lw = self.load * (x[1] - self.x0[1])
        wd = y[2 * n]
        res = (ke + he + ee + se + work + wd - lw - self.e_static - self.e0) / self.e0
        p = float(self.m @ v)
        p_res = (p - self.p0 - y[2 * n + 1] - y[2 * n + 2] - self.load * t) / self.p0
        return (ke, he, ee, se, work, 0.0, 0.0, wd, lw, res, p), p_res  # (Hertz, linear walls)


class ScipyIntegrator(Integrator):
    """The hybrid ODE on a scipy OdeSolver with chainode's switching rules (see the module)."""

    name = "scipy"
    Options = ScipyOptions
    accuracy_option = "rtol"
    label = "scipy"

    def check(self):
        """The atol array must match the state; max_step must leave a finite run."""
        if self.chain.contact != "hertz":
            raise ValueError(f"contact={self.chain.contact!r} is not in method 'scipy' (its "
                             "numpy model is Hertz's); use method 'cvode' or "
                             "'central_difference'")
        if self.chain.wall_friction != "linear_coulomb":
            raise ValueError(f"wall_friction={self.chain.wall_friction!r} is not in method "
                             "'scipy' (its numpy model is the paper's); use method 'cvode' or "
                             "'central_difference'")
        self.check_step_count("max_step", self.settings["max_step"])
        atol = self.options.atol
        if isinstance(atol, tuple) and len(atol) != 2 * self.chain.n:
            raise ValueError(f"atol must be a scalar or have 2 n = {2 * self.chain.n} entries, "
                             f"got {len(atol)}")

    def estimated_seconds(self) -> float:
        """At least t_end / max_step steps at ~30 us per step for 80 spheres (a floor)."""
        return self.t_end / self.settings["max_step"] * 3e-5 * max(1.0, self.chain.n / 80)

    # ---------------------------------------------------------------- set-up
    def _atol(self, md):
        """Absolute tolerances of the whole state, the three integrals' on their scales."""
        n, rtol, atol = md.n, self.settings["rtol"], self.options.atol
        xv = default_atol(self.chain, rtol) if atol is None else \
            np.broadcast_to(np.asarray(atol, float), (2 * n,))
        out = np.empty(md.size)
        out[:n], out[n:2 * n] = xv[0::2], xv[1::2]
        a = 1e-2 * rtol
        out[2 * n:] = a * md.e0, a * md.p0, a * md.p0
        return out

    def _solver(self, md, t, y, mode, anchor):
        from scipy import integrate

        n = md.n

        def fun(_t, yy):
            acc, power, fw, fe = md.forces(yy[:n], yy[n:2 * n], mode, anchor)
            return np.concatenate([yy[n:2 * n], acc, (power, fw, fe)])

        cls = getattr(integrate, self.settings["integrator"])
        return cls(fun, t, y, self.t_end, rtol=self.settings["rtol"], atol=self._atol_all,
                   max_step=self.settings["max_step"])

    # ------------------------------------------------------------------ loop
    def integrate(self) -> RunRecord:
        """Integrate step by step, switching at the guards' roots (see the module)."""
        chain, st = self.chain, self.settings
        md = self._md = _Model(chain)
        n = md.n
        self._atol_all = self._atol(md)
        y = np.zeros(md.size)
        y[:n] = md.x0
        y[n] = md.v_in
        self.mode = np.zeros(n, np.int8)
        self.anchor = md.x0.copy()
        self.slip_start = np.zeros(n)
        self.closed = np.zeros(n)
        self.first_slip = np.full(n, np.nan)
        self.log = []
        cols, cap = frame_columns(self.record, n, self.t_eval.size)
        if cols is None:  # every sphere, thinned to the cap (a stride) if there are too many
            cols = np.arange(0, n, max(1, -(-n // max(cap, 1))), dtype=np.int64)
        self.cols = cols
        self._frames = []
        self._rows, self._jw, self._je = [], [], []
        self.max_res = self.max_p_res = 0.0
        self.vmax, self.tvmax = y[n:2 * n].copy(), np.zeros(n)
        self.dmax = np.maximum(md.x0[:-1] - md.x0[1:], 0.0)
        self.tdmax = np.zeros(n - 1)
        self.cost = {"steps": 0, "rhs": 0, "jac": 0, "restarts": 0}
        t = 0.0
        self._j = int(np.searchsorted(self.t_eval, 0.0, side="right"))
        self._frames_at(self.t_eval[:self._j], [y] * self._j)  # the frames at the start
        self._check(t, y)
        solver = self._solver(md, t, y, self.mode, self.anchor)
        failure = None
        try:
            while t < self.t_end:
                msg = solver.step()
                if solver.status == "failed":
                    failure = IntegrationError(f"scipy {st['integrator']} failed at t={t:.9e} s:"
                                               f" {msg}", t=t)
                    break
                t1 = solver.t
                sol = solver.dense_output()
                self.cost["steps"] += 1
                g1 = md.guards(solver.y[:n], solver.y[n:2 * n], self.mode, self.anchor)
                fired = np.flatnonzero(g1 < 0.0)
                if fired.size:
                    te = min(self._root(sol, i, t, t1) for i in fired)
                    ye = sol(te)
                    self._peaks(sol, t, te)
                    self._output(te, sol)
                    self._check(te, ye)
                    failure = self._switch(te, ye)
                    if failure is not None:
                        t, y = te, ye
                        break
                    self._count(solver)
                    t, y = te, ye
                    solver = self._solver(md, t, y, self.mode, self.anchor)
                    self.cost["restarts"] += 1
                else:
                    self._peaks(sol, t, t1)
                    self._output(t1, sol)
                    t, y = t1, solver.y.copy()
                    self._check(t, y)
                if self.cost["steps"] % REPORT_STEPS == 0:
                    self.report(t)
        except KeyboardInterrupt:
            failure = SimulationInterrupted(f"simulation interrupted at t={t:.9e} s", t=t)
        self._count(solver)
        rec = self._run_record(t, y)
        if failure is not None:
            failure.partial = self._result(rec, float("nan"))
            raise failure
        return rec

    def _count(self, solver):
        """Add a retired solver's evaluations to the cost."""
        self.cost["rhs"] += int(solver.nfev)
        self.cost["jac"] += int(getattr(solver, "njev", 0))

    def _root(self, sol, i, a, b):
        """Where sphere ``i``'s guard crosses zero in ``[a, b]`` (on the dense output).

        Bisection keeping ``g(a) >= 0 > g(b)``, to ROOT_ULPS ulps of ``b``;
        returns the crossed end, so that the guard is below zero there.
        """
        md, n = self._md, self._md.n

        mode, anchor, s_max = int(self.mode[i]), self.anchor[i], md.s_max[i]

        def g(t):  # (md.guards of sphere i alone)
            yy = sol(t)
            return s_max - abs(yy[i] - anchor) if mode == 0 else mode * yy[n + i]

        tol = ROOT_ULPS * np.spacing(abs(b))
        while b - a > tol:
            mid = 0.5 * (a + b)
            if mid <= a or mid >= b:
                break
            if g(mid) < 0.0:
                b = mid
            else:
                a = mid
        return b

    def _switch(self, t, y):
        """Switch every sphere whose guard is below zero at the root (item 4); an error or None."""
        md, n, st = self._md, self._md.n, self.settings
        x, v = y[:n], y[n:2 * n]
        for _ in range(st["settle_rounds"]):
            fired = np.flatnonzero(md.guards(x, v, self.mode, self.anchor) < 0.0)
            if not fired.size:
                return None
            for i in fired:
                m = int(self.mode[i])
                if m == 0:
                    new = 1 if x[i] - self.anchor[i] > 0.0 else -1
                    if new * v[i] <= 0.0:  # grazing: the shear turned at the cap
                        self._anchor_at_cap(i, x[i], new)
                        continue
                    self.slip_start[i] = x[i]
                    if math.isnan(self.first_slip[i]):
                        self.first_slip[i] = t
                else:
                    new = 0
                    self.closed[i] += md.fc[i] * m * (x[i] - self.slip_start[i])
                    self._anchor_at_cap(i, x[i], m)
                self.mode[i] = new
                self.log.append((t, int(i), m, new))
                if len(self.log) > st["max_events"]:
                    return ChatteringError(
                        f"more than max_events={st['max_events']} switches by t={t:.9e} s (the "
                        f"one too many: sphere {i + 1}, now {MODE_NAMES[new]})", t=t,
                        sphere=int(i) + 1, mode=MODE_NAMES[new])
        i = int(np.argmin(md.guards(x, v, self.mode, self.anchor)))
        return ChatteringError(
            f"guards did not settle after {st['settle_rounds']} rounds of switching at "
            f"t={t:.9e} s (sphere {i + 1}, {MODE_NAMES[int(self.mode[i])]})", t=t,
            sphere=i + 1, mode=MODE_NAMES[int(self.mode[i])])

    def _anchor_at_cap(self, i, x, side):
        """Anchor sphere ``i`` so that its shear is ``side * s_max``, not beyond in rounding.

        (Beyond by an ulp, its stick guard would be below zero at once.)
        """
        s_max = self._md.s_max[i]
        a = x - side * s_max
        while abs(x - a) > s_max:
            a = np.nextafter(a, x)
        self.anchor[i] = a

    # --------------------------------------------------------- observations
    def _check(self, t, y):
        """Both ledgers' residuals at a step end or a root (their maxima over the run)."""
        md, n = self._md, self._md.n
        x = y[:n]
        s = md.shear(x, self.mode, self.anchor)
        work = float(np.sum(md.friction_work(x, self.mode, self.slip_start, self.closed)))
        row, p_res = md.ledger(t, y, s, work)
        self.max_res = max(self.max_res, abs(row[7]))
        self.max_p_res = max(self.max_p_res, abs(p_res))

    def _output(self, t1, sol):
        """The frames of the output times up to ``t1`` not yet written (on ``sol``)."""
        te, j0 = self.t_eval, self._j
        j1 = int(np.searchsorted(te, t1, side="right"))
        if j1 > j0:
            self._frames_at(te[j0:j1], np.atleast_2d(sol(te[j0:j1]).T))
            self._j = j1

    def _frames_at(self, times, ys):
        """One frame and its ledger row per (time, state) in the present modes."""
        md, n, c = self._md, self._md.n, self.cols
        for t, yy in zip(times, ys):
            x, v = yy[:n], yy[n:2 * n]
            s = md.shear(x, self.mode, self.anchor)
            work = md.friction_work(x, self.mode, self.slip_start, self.closed)
            row, _ = md.ledger(t, yy, s, float(np.sum(work)))
            self._frames.append((x[c].copy(), v[c].copy(), s[c].copy(), self.mode[c].copy()))
            self._rows.append(row)
            self._jw.append(yy[2 * n + 1])
            self._je.append(yy[2 * n + 2])

    def _peaks(self, sol, t0, t1):
        """Velocity and overlap maxima inside ``[t0, t1]`` (samples, refined by a parabola)."""
        n, k = self._md.n, self.settings["peak_samples"]
        ts = np.linspace(t0, t1, k + 2)
        ys = sol(ts)
        for vals, best, when in ((ys[n:2 * n], self.vmax, self.tvmax),
                                 (ys[:n - 1] - ys[1:n], self.dmax, self.tdmax)):
            top = np.argmax(vals, axis=1)
            rows = np.arange(vals.shape[0])
            val, at = vals[rows, top], ts[top]
            inner = (top > 0) & (top < ts.size - 1)
            if inner.any():  # the vertex of the parabola through the three samples
                r, q = rows[inner], top[inner]
                lo, mid, hi = vals[r, q - 1], vals[r, q], vals[r, q + 1]
                curv = lo - 2.0 * mid + hi
                h = ts[1] - ts[0]
                off = np.where(curv < 0.0, 0.5 * (lo - hi) / np.where(curv < 0.0, curv, 1.0),
                               0.0)
                val[inner] = mid - 0.25 * (lo - hi) * off
                at[inner] = ts[q] + off * h
            better = val > best
            best[better], when[better] = val[better], at[better]
        np.maximum(self.dmax, 0.0, out=self.dmax)

    def _run_record(self, t, y) -> RunRecord:
        md, n = self._md, self._md.n
        k, w = len(self._frames), self.cols.size
        x, v, s, mode = (np.array([f[q] for f in self._frames]).reshape(k, w) for q in range(4))
        ev = self.log
        return RunRecord(
            t_end=float(t),
            frames=recorded_frames(self.t_eval, x, v, s, mode, self.cols, k, w),
            ledgers=RunLedgers(np.array(self._rows).reshape(k, LEDGER_ROW), np.array(self._jw),
                               np.array(self._je), self.max_res, self.max_p_res),
            spheres=SphereRecords(
                md.friction_work(y[:n], self.mode, self.slip_start, self.closed), self.vmax,
                self.tvmax, self.dmax, self.tdmax, self.first_slip),
            events=(np.array([e[0] for e in ev], float), np.array([e[1] for e in ev], np.int32),
                    np.array([e[2] for e in ev], np.int8), np.array([e[3] for e in ev], np.int8)),
            cost=RunCost(self.cost["steps"], self.cost["rhs"], self.cost["jac"],
                         self.cost["restarts"]))
