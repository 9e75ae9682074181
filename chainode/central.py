"""The paper's fixed-step central-difference scheme: :class:`CentralDifferenceIntegrator`."""

from __future__ import annotations

import math

import numpy as np

from ._hybrid import grow_event_log, new_event_log
from ._leapfrog import (
    DAMP_PASSES,
    PROGRESS,
    Peaks,
    final_samples,
    grown,
    leapfrog,
    new_leapfrog_frames,
    new_state,
)
from .integrators import (
    EVENT_LOG_START,
    FRAME_ROOM,
    ChatteringError,
    Integrator,
    RunCost,
    RunLedgers,
    RunRecord,
    SimulationInterrupted,
    SphereRecords,
    recorded_frames,
)
from .laws import NORMAL_LAWS
from .options import DEFAULT_DT, CentralDifferenceOptions
from .physics import MODE_NAMES
from .recording import frame_columns

__all__ = ["CentralDifferenceIntegrator", "DEFAULT_DT", "stability_limit", "CHUNK"]

#: sphere-steps per call of the compiled loop (~0.3 s): between calls Python
#: acts on a KeyboardInterrupt and shows progress
CHUNK_WORK = 1 << 26
#: steps per call (None: CHUNK_WORK / the frames' width)
CHUNK = None


def _step_matrices(w2, c, h, passes):
    """The scheme's step on one linear mode, as matrices on (x, v, a), batched.

    ``w2``: omega^2 (elastic), ``c``: the damping rate (force / mass per
    unit velocity), ``h``: the step; broadcast together.  The step is
    :func:`chainode._leapfrog.leapfrog`'s: half kick, drift, elastic force,
    ``passes`` fixed-point passes for the damping force with the end-of-step
    velocity (:func:`chainode._leapfrog._damping`), half kick.
    """
    w2, c, h = np.broadcast_arrays(*(np.asarray(q, float) for q in (w2, c, h)))
    state = np.zeros(w2.shape + (3, 3))
    for j in range(3):  # the image of each unit vector is a column
        x, v, a = (np.full(w2.shape, float(j == i)) for i in range(3))
        vh = v + 0.5 * h * a
        x1 = x + h * vh
        ae = -w2 * x1
        vp = vh
        for it in range(passes):
            f = c * vp
            if it < passes - 1:
                vp = vh + 0.5 * h * (ae - f)
        a1 = ae - f
        state[..., 0, j], state[..., 1, j], state[..., 2, j] = x1, vh + 0.5 * h * a1, a1
    return state


def _stable_step(w2_spring, w2_wall, damping, h0, passes):
    """The largest step below ``h0`` at which every linear mode is stable.

    Modes: Hertz stiffness ``f w2_spring`` for ``f`` in (0, 1] plus the wall's
    ``w2_wall``, damped at ``c = damping f w2_spring`` (the contact damping
    is proportional to the contact stiffness, so the chain's modes are the
    undamped ones).  Stable: spectral radius of the step at most 1 (+1e-9).
    The steps below ``h0`` are scanned (20 per decade, down to 1e-12 h0)
    from the smallest up, so that the step returned has every smaller one
    stable too; then bisected to 1e-5 and rounded down to three digits.
    """
    f = np.concatenate([np.geomspace(1e-8, 1e-2, 13), np.linspace(0.02, 1.0, 50)])
    w2, c = f * w2_spring + w2_wall, damping * f * w2_spring

    def stable(h):
        h = np.atleast_1d(h)[:, None]
        rho = np.abs(np.linalg.eigvals(_step_matrices(w2, c, h, passes))).max(axis=-1)
        return np.all(rho <= 1.0 + 1e-9, axis=1)

    grid = h0 * 10.0 ** (-np.arange(240, -1, -1) / 20.0)
    ok = stable(grid)
    if ok.all():
        return h0
    bad = int(np.argmin(ok))  # the first unstable step from below
    if bad == 0:
        return 0.0
    lo, hi = grid[bad - 1], grid[bad]
    while hi - lo > 1e-5 * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid)[0] else (lo, mid)
    # rounded down to three significant digits: the same number on every
    # machine (an eigenvalue's last bits may move the bisection by 1e-5)
    scale = 10.0 ** (math.floor(math.log10(lo)) - 2)
    return math.floor(lo / scale) * scale


def stability_limit(chain, force_scale: float = 2.0) -> float:
    """Estimated stability limit of the central-difference step (s).

    Leapfrog is stable for ``dt < 2 / omega_max``.  The stiffest mode is a
    sphere between two compressed contacts, ``omega_max^2 = 4 k_c / m``, with
    the linearised Hertz stiffness ``k_c = 1.5 Kn delta^0.5`` at an overlap
    ``force_scale`` times the head-on collision overlap (the contact force in
    the chain stays below that).  In a heterogeneous chain the stiffest
    contact, the stiffest wall and the lightest sphere are combined (a
    bound); a precompressed chain adds its static overlap.  A contact law
    with a stiffer branch says how stiff it gets (Thornton's unloading:
    :func:`chainode.laws.thornton.stiffness_bound`, each law's ``stiffest``).

    Contact damping (``Chain(damping=A)``) shortens the stable step: its
    force is ``A k_c`` times the overlap rate, a damping rate ``A omega^2``
    in each mode, and the scheme takes it explicitly (fixed-point passes
    from the half-step velocity).  The limit is then the largest step at
    which the scheme's own step matrix is stable on every mode up to
    ``omega_max`` (:func:`_stable_step`); roughly ``2 / (A omega_max^2)``
    once ``A omega_max >> 1``.
    """
    delta = force_scale * chain.overlap_scale + float(chain.static_overlaps.max())
    wall = float(np.max(2.0 * chain.k_t_spheres)) if chain.frictional else 0.0
    kn = max(float(chain.kn_contacts.max()), chain.end_kn)
    k_hertz = 1.5 * kn * math.sqrt(delta)
    # a law with a stiffer branch (Thornton's unloading) says how stiff it gets
    k_hertz = max(k_hertz, kn * NORMAL_LAWS[chain.contact].stiffest(chain, delta))
    m = float(chain.masses.min())
    omega = math.sqrt(4.0 * (k_hertz + wall) / m)
    limit = 2.0 / omega
    damping = chain.damping or 0.0
    if damping > 0.0:
        limit = _stable_step(4.0 * k_hertz / m, 4.0 * wall / m, damping, limit, DAMP_PASSES)
    return limit


class CentralDifferenceIntegrator(Integrator):
    """The leapfrog scheme of the paper (``simulate(chain, t_end, "central_difference")``).

    Output times are rounded to the nearest whole step (``Result.t`` holds
    the times actually recorded).
    """

    name = "central_difference"
    Options = CentralDifferenceOptions
    accuracy_option = "dt"
    label = "leapfrog"

    def check(self):
        """``dt`` must not exceed ``t_end`` nor the stability limit."""
        dt = self.options.dt
        if dt > self.t_end:
            raise ValueError(f"dt={dt} must not exceed t_end={self.t_end}")
        self.check_step_count("dt", dt)
        limit = stability_limit(self.chain)
        if dt >= limit:
            why = (f"of the stiffest Hertz contact with damping={self.chain.damping} s (the "
                   "scheme's damping is explicit; CVODE has no such limit)"
                   if self.chain.damping else "of the stiffest Hertz contact")
            raise ValueError(f"dt={dt:.3e} s is beyond the stability limit {limit:.3e} s "
                             + why)

    def estimated_seconds(self) -> float:
        """Steps times spheres at ~4 ns per sphere-step, over the spheres the wave may reach."""
        return self.t_end / self.options.dt * self.reach() * 4e-9

    def _steps(self) -> int:
        """The steps of a complete run: to the step nearest ``t_end``."""
        return int(round(self.t_end / self.options.dt))

    def final_time(self) -> float:
        """The step nearest ``t_end`` (``dt`` need not divide it)."""
        return self._steps() * self.options.dt

    def integrate(self) -> RunRecord:
        """Run the fixed-step scheme (see :mod:`chainode._leapfrog`)."""
        chain, opt, n = self.chain, self.options, self.chain.n
        dt = opt.dt
        nsteps = self._steps()
        steps = np.unique(np.clip(np.rint(self.t_eval / dt), 0, nsteps).astype(np.int64))
        k = steps.size
        st = new_state(chain.initial_positions, chain.v0, chain.contact_state(),
                       chain.wall_state())
        pk = Peaks(st.v.copy(), np.zeros(n), np.zeros(n - 1), np.zeros(n - 1))
        # the log grows between calls (a step logs at most one switch per sphere)
        log = new_event_log(min(opt.max_events, EVENT_LOG_START) + n)
        progress = np.zeros(1, PROGRESS)
        pg = progress[0]
        # the striker moves; the rest join as reached (all at once when precompressed)
        pg["active"] = 1 if opt.window and chain.precompression == 0.0 else n
        # frames of the spheres reached only (the rest are at rest): room grows with the wave
        # fixed columns, or (None) columns that follow the wave, at most ``cap``
        cols, cap = frame_columns(self.record, n, k)
        rec = new_leapfrog_frames(steps, st, min(n, max(FRAME_ROOM, 2 * int(pg["active"]))),
                                  cols, cap)
        interrupted = None
        try:
            while pg["step"] < nsteps and pg["events"] <= opt.max_events:
                if log.t.size - pg["events"] < n:
                    log = grow_event_log(log, min(log.t.size, opt.max_events + n - log.t.size))
                edge = int(rec.grow_at)
                if edge and pg["active"] >= edge and edge < n:  # the wave reached the edge
                    rec = grown(rec, st, int(pg["frames"]), min(n, 2 * edge), cap)
                leapfrog(st, self.params[0], self.spheres, float(dt), nsteps, rec, pk, log,
                         opt.ledger_every,
                         progress, CHUNK or max(1, CHUNK_WORK // max(64, int(pg["active"]))))
                self.report(pg["step"] * dt)
        except KeyboardInterrupt:  # between two chunks: the state is that of a whole step
            interrupted = SimulationInterrupted(
                f"simulation interrupted at t={pg['step'] * dt:.9e} s", t=pg["step"] * dt)
        done, nev, max_res = int(pg["step"]), int(pg["events"]), float(pg["max_residual"])
        final_samples(st, pk, done * dt)
        k = int(pg["frames"])  # the frames recorded
        # the columns of the spheres reached (the rest never moved), or the fixed ones
        w = int(np.searchsorted(rec.cols, int(pg["active"]))) if rec.grow_at else rec.cols.size
        out = RunRecord(
            t_end=done * dt,
            frames=recorded_frames(steps * dt, rec.x, rec.v, rec.s, rec.mode, rec.cols, k, w),
            ledgers=RunLedgers(rec.rows[:k], rec.wall_j[:k], rec.end_j[:k], max_res,
                               float(pg["max_p_residual"])),
            spheres=SphereRecords(st.work_sphere, pk.vmax, pk.tvmax, pk.dmax, pk.tdmax,
                                  st.first_slip),
            events=tuple(a[:min(nev, log.t.size)] for a in log),
            cost=RunCost(steps=done, rhs_evals=done + 1), contacts=st.contacts,
            walls=st.walls)
        if done == nsteps and abs(nsteps * dt - self.t_end) > 1e-12 * self.t_end:
            out.notes.append(f"dt={dt:.6g} s does not divide t_end: the run ends at the step "
                             f"nearest it, t = {nsteps * dt:.9g} s")
        self.decided["final_window"] = int(pg["active"])
        if interrupted is not None:
            interrupted.partial = self._result(out, float("nan"))
            raise interrupted
        if nev > opt.max_events:
            i = int(log.index[opt.max_events])  # the one too many
            mode = MODE_NAMES[int(st.mode[i])]
            err = ChatteringError(f"more than max_events={opt.max_events} switches by "
                                  f"t={done * dt:.9e} s (the one too many: sphere {i + 1}, "
                                  f"now {mode})",
                                  t=done * dt, sphere=i + 1, mode=mode)
            err.partial = self._result(out, float("nan"))
            raise err
        return out
