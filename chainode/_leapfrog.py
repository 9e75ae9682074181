"""The compiled loop of the paper's central-difference (leapfrog / velocity-Verlet) scheme.

:func:`leapfrog` advances the chain by fixed steps and does all per-step
bookkeeping inside the loop: the shear increment clipped at ``s_max`` (the
paper's rule (4)) with interpolated switch times, the energy ledger with
whole-step velocities ``v_n = (v_{n-1/2} + v_{n+1/2}) / 2`` (a ledger on
half-step velocities shows a spurious first-order error), running maxima of
velocities and overlaps refined by a parabola through three steps, and the
recording of requested steps.  Forces and energies come from
:mod:`chainode.physics`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ._compile import inline, kernel
from .physics import (
    contact,
    contact_force,
    in_contact,
    kinetic_energy,
    relative_residual,
    shear_energy,
    shear_spring_force,
)

__all__ = ["LeapfrogState", "Recording", "Peaks", "PROGRESS", "new_state", "leapfrog",
           "final_samples"]

#: The scheme's state: positions, whole-step velocities, shear, modes,
#: accelerations, and what the peak parabolas need (the last two samples).
LeapfrogState = namedtuple("LeapfrogState", [
    "x", "v", "s", "mode", "acc", "v_half", "v_back", "v_now", "d_back", "d_now",
    "work_sphere", "first_slip"])
#: Recorded steps and the frames at them (``work``: friction work per frame).
Recording = namedtuple("Recording", ["steps", "x", "v", "s", "mode", "work"])
#: Running maxima: velocity and overlap, with their times.
Peaks = namedtuple("Peaks", ["vmax", "tvmax", "dmax", "tdmax"])
#: How far a run in chunks has come (one record).
PROGRESS = np.dtype([("step", "i8"), ("frames", "i8"), ("events", "i8"), ("work", "f8"),
                     ("max_residual", "f8"), ("active", "i8")])


def new_state(n: int, v0: float) -> LeapfrogState:
    """The chain at the impact: striker at ``v0``, all else at rest, all in stick."""
    v = np.zeros(n)
    v[0] = v0
    return LeapfrogState(np.zeros(n), v, np.zeros(n), np.zeros(n, np.int8), np.zeros(n),
                         np.zeros(n), v.copy(), v.copy(), np.zeros(n), np.zeros(n),
                         np.zeros(n), np.full(n, np.nan))


@inline
def _parabola(ym, y0, yp):
    """Offset (in steps) and value of the vertex of the parabola through 3 samples."""
    den = ym - 2.0 * y0 + yp
    if den >= 0.0:
        return 0.0, y0
    off = 0.5 * (ym - yp) / den
    return off, y0 - 0.25 * (ym - yp) * off


@inline
def _peak(back, now, new, t, dt):
    """The maximum at the sample ``now`` (between ``back`` and ``new``), refined.

    Returns the new (maximum, its time); the caller checks ``now > best``
    first (the vertex of a parabola through a local maximum is >= it).
    Scalars only: an inlined function that takes arrays costs reference
    counting in the innermost loop.
    """
    off, val = _parabola(back, now, new)
    return val, t - dt + off * dt


@inline
def _clip(s, dx, smax):
    """Shear increment of rule (4): (new shear, new mode, distance slid)."""
    s_new = s + dx
    if s_new > smax:
        return smax, 1, s_new - smax
    if s_new < -smax:
        return -smax, -1, -smax - s_new
    return s_new, 0, 0.0


@inline
def _switch_time(old, new, s, smax, dx, v_old, v_half, t, dt):
    """When inside the step a mode switch happened (linear interpolation)."""
    if new != 0 and old == 0:  # stick -> slip: where s reached the cap
        return t - dt + (new * smax - s) / dx * dt
    if v_old != v_half:  # slip -> stick (or a reversal): where v changed sign
        return t - dt + 0.5 * dt * v_old / (v_old - v_half)
    return t - dt


@kernel
def _forces(st, par):
    """Forces at the current positions into ``st.acc`` (the start of the run)."""
    n = st.x.size
    for i in range(n):
        st.acc[i] = 0.0
    for i in range(n - 1):
        f = contact_force(st.x[i] - st.x[i + 1], par.kn)
        st.acc[i] -= f
        st.acc[i + 1] += f
    for i in range(par.first_wall, n):
        st.acc[i] += shear_spring_force(st.s[i], par.wall_k)


@kernel
def _log_switch(st, log, nev, i, old, new, tev):
    """Sphere ``i`` switches mode at ``tev``: log it (while there is room)."""
    if nev < log.t.size:
        log.t[nev] = tev
        log.index[nev] = i
        log.from_mode[nev] = old
        log.to_mode[nev] = new
    if new != 0 and np.isnan(st.first_slip[i]):
        st.first_slip[i] = tev
    st.mode[i] = new
    return nev + 1


@kernel
def _record(k, st, rec):
    for i in range(st.x.size):  # element loops: kernels allocate nothing
        rec.x[k, i] = st.x[i]
        rec.v[k, i] = st.v[i]
        rec.s[k, i] = st.s[i]
        rec.mode[k, i] = st.mode[i]
    rec.work[k] = st.work_sphere.sum()


@kernel
def leapfrog(st, par, dt, nsteps, rec, pk, log, ledger_every, progress, chunk):
    """Advance in place towards step ``nsteps``, at most ``chunk`` steps per call.

    ``progress`` (a :data:`PROGRESS` record) carries the step, the frames
    recorded, the switches, the friction work and the residual maximum
    between calls, so that a run in chunks is the same run (Python sees a
    KeyboardInterrupt between them).  Stops early (after the step in which
    it happened) when ``log`` might not hold the next step's switches.

    Only the spheres the wave has reached are integrated (``progress.active``):
    ahead of it every sphere is exactly at rest with zero overlap and feels
    no force, so leaving it out changes no bit of the result; a sphere joins
    when the contact behind it closes (checked after every drift).

    One function on purpose (about 70 lines of loop): numba optimises each
    kernel before it links the kernels it calls, so the step split into
    kernels (drift, forces, kick) measured 1.6x the time of this fused loop
    (8.1 against 5.0 ns per sphere and step, N = 80, mu = 0.3).  The model
    is still only called: every force and energy is a physics function.
    """
    n = st.x.size
    x, v, s, mode, acc, vh = st.x, st.v, st.s, st.mode, st.acc, st.v_half
    d_back, d_now, v_back, v_now, work_sphere = st.d_back, st.d_now, st.v_back, st.v_now, \
        st.work_sphere
    vmax, tvmax, dmax, tdmax = pk
    kn, wall_k, wall_f, smax, w0 = par.kn, par.wall_k, par.wall_f, par.s_max, par.first_wall
    m, e0 = par.mass, par.e0
    inv_m = 1.0 / m
    pg = progress[0]
    max_res, work, nev, krec, first = pg.max_residual, pg.work, pg.events, pg.frames, pg.step
    na = pg.active  # spheres [0, na) are integrated; the rest are exactly at rest
    if first == 0:
        _forces(st, par)
        for i in range(n):
            acc[i] *= inv_m
        while krec < rec.steps.size and rec.steps[krec] == 0:
            _record(krec, st, rec)
            krec += 1
    step = first
    for step in range(first + 1, min(nsteps, first + chunk) + 1):
        t = step * dt
        for i in range(na):  # half kick, drift, shear increment clipped (rule 4)
            vh[i] = v[i] + 0.5 * dt * acc[i]
            dx = vh[i] * dt
            x[i] += dx
            if i >= w0:
                s_new, new, slid = _clip(s[i], dx, smax)
                if slid > 0.0:
                    work_sphere[i] += wall_f * slid
                    work += wall_f * slid
                if new != mode[i]:
                    nev = _log_switch(st, log, nev, i, mode[i], new, _switch_time(
                        mode[i], new, s[i], smax, dx, v[i], vh[i], t, dt))
                s[i] = s_new
        while na < n and x[na - 1] > 0.0:  # the wave closes the contact to a sphere at rest
            na += 1
        for i in range(na):
            acc[i] = 0.0
        he = 0.0
        for i in range(min(na, n - 1)):  # contact forces and energy, overlap maxima
            d = x[i] - x[i + 1]
            if in_contact(d):  # most contacts are open: skip their zero force
                f, e = contact(d, kn)
                acc[i] -= f
                acc[i + 1] += f
                he += e
            dm = d_now[i]
            if dm > dmax[i] and dm >= d_back[i] and dm >= d:
                dmax[i], tdmax[i] = _peak(d_back[i], dm, d, t, dt)
            d_back[i] = dm
            d_now[i] = d
        se = 0.0
        for i in range(w0, na):
            acc[i] += shear_spring_force(s[i], wall_k)
            se += shear_energy(s[i], wall_k)
        ke = 0.0
        for i in range(na):  # second half kick, velocity maxima
            acc[i] *= inv_m
            v[i] = vh[i] + 0.5 * dt * acc[i]
            ke += kinetic_energy(v[i], m)
            vm = v_now[i]
            if vm > vmax[i] and vm >= v_back[i] and vm >= v[i]:
                vmax[i], tvmax[i] = _peak(v_back[i], vm, v[i], t, dt)
            v_back[i] = vm
            v_now[i] = v[i]
        if step % ledger_every == 0 or step == nsteps:
            max_res = max(max_res, abs(relative_residual(ke + he + se + work, e0)))
        while krec < rec.steps.size and rec.steps[krec] == step:
            _record(krec, st, rec)
            krec += 1
        if log.t.size - nev < n:  # maybe no room for the next step's switches: the
            break  # caller grows the log (or stops: more than max_events)
    pg.max_residual, pg.work, pg.events, pg.frames, pg.step = max_res, work, nev, krec, step
    pg.active = na


@kernel
def final_samples(st, pk, t):
    """Samples at the last step can still be the maximum."""
    n = st.x.size
    for i in range(n):
        if st.v_now[i] > pk.vmax[i]:
            pk.vmax[i] = st.v_now[i]
            pk.tvmax[i] = t
    for i in range(n - 1):
        if st.d_now[i] > pk.dmax[i]:
            pk.dmax[i] = st.d_now[i]
            pk.tdmax[i] = t

