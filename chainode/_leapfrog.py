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
from .laws import (
    contact_law,
    contact_law_force,
    contact_law_step,
    contact_law_work,
    wall_law_sample,
    wall_law_step,
    wall_memory_count,
)
from .physics import (
    LEDGER_ROW,
    at,
    contact,
    contact_force,
    damping_force,
    end_overlap,
    in_contact,
    kinetic_energy,
    ledger_residual,
    ledger_row,
    shear_spring_force,
)
from .recording import widened

__all__ = ["LeapfrogState", "LeapfrogFrames", "Peaks", "PROGRESS", "new_state", "leapfrog",
           "final_samples", "new_leapfrog_frames", "grown"]

#: The scheme's state: positions, whole-step velocities, shear, modes,
#: accelerations, and what the peak parabolas need (the last two samples).
LeapfrogState = namedtuple("LeapfrogState", [
    "x", "v", "s", "mode", "acc", "v_half", "v_back", "v_now", "d_back", "d_now",
    "work_sphere", "first_slip", "f_damp", "v_pred",
    "contacts",  # the contact law's state (chainode.laws; None: Hertz)
    "walls"])    # the wall law's memory (None: the paper's linear spring)
#: Recorded steps and the frames at them: the spheres ``cols`` (widened by
#: :func:`grown` once the wave reaches ``grow_at``; 0: fixed), the ledger of each frame
#: (``rows``: :func:`chainode.physics.ledger_row`, damping work included) and
#: the walls' impulses ``wall_j``, ``end_j``.
LeapfrogFrames = namedtuple("LeapfrogFrames", ["steps", "x", "v", "s", "mode", "wall_j",
                                               "end_j", "rows", "cols", "grow_at"])
#: Running maxima: velocity and overlap, with their times.
Peaks = namedtuple("Peaks", ["vmax", "tvmax", "dmax", "tdmax"])
#: the momentum ledger's residual is checked every this many ledger steps (a
#: pass of its own over the spheres: in the kick loop its sum measured 2-3 %
#: of the step's time)
MOMENTUM_EVERY = 8
#: How far a run in chunks has come (one record).
PROGRESS = np.dtype([("step", "i8"), ("frames", "i8"), ("events", "i8"), ("work", "f8"),
                     ("max_residual", "f8"), ("active", "i8"),
                     ("wall_j", "f8"), ("end_j", "f8"),    # impulses of side and far-end wall
                     ("f_wall", "f8"), ("f_end", "f8"),    # their forces at the last step
                     ("damp", "f8"),                       # damping work
                     ("p_damp", "f8"),                     # damping power at the last step
                     ("max_p_residual", "f8")])            # of the momentum ledger


def new_state(x0, v0: float, contacts=None, walls=None) -> LeapfrogState:
    """The chain at the impact: striker at ``v0``, all else at rest at ``x0``, all in stick.

    ``contacts``: the contact law's state (None: Hertz); ``walls``: the wall
    law's memory (None: the paper's).
    """
    n = x0.size
    v = np.zeros(n)
    v[0] = v0
    d = np.zeros(n)
    d[:-1] = x0[:-1] - x0[1:]
    z = np.zeros
    return LeapfrogState(x=np.array(x0, float), v=v, s=z(n), mode=z(n, np.int8), acc=z(n),
                         v_half=z(n), v_back=v.copy(), v_now=v.copy(), d_back=d.copy(),
                         d_now=d, work_sphere=z(n), first_slip=np.full(n, np.nan),
                         f_damp=z(n), v_pred=z(n), contacts=contacts, walls=walls)


def new_leapfrog_frames(steps, st, width: int, cols=None, cap: int = 0):
    """Room for the frames at ``steps``.

    ``cols`` None: columns that follow the wave, covering the spheres
    ``0 .. width-1`` with at most ``cap`` columns (:func:`grown` widens
    them); else the spheres ``cols`` (fixed).
    """
    if cols is None:
        return _leapfrog_frames(steps, st, widened(np.arange(0), width, cap)[0], width)
    return _leapfrog_frames(steps, st, np.asarray(cols, np.int64), 0)


def _leapfrog_frames(steps, st, cols, grow_at):
    k, w = steps.size, cols.size
    # every column starts in its sphere's state now: the rest state of those
    # the wave has not reached (frames are then written up to the first of them)
    rec = LeapfrogFrames(steps, np.empty((k, w)), np.empty((k, w)), np.empty((k, w)),
                    np.empty((k, w), np.int8), np.empty(k), np.empty(k),
                    np.empty((k, LEDGER_ROW)), cols, np.int64(grow_at))
    for a, now in ((rec.x, st.x), (rec.v, st.v), (rec.s, st.s), (rec.mode, st.mode)):
        a[:] = now[cols]
    return rec


def grown(rec: LeapfrogFrames, st, frames: int, limit: int, cap: int) -> LeapfrogFrames:
    """``rec`` covering the spheres ``0 .. limit-1`` (at most ``cap`` columns).

    The ``frames`` written so far keep the columns that stay; the new
    columns hold what those spheres had then: their rest state, which is
    their state now (they have not moved yet).
    """
    cols, keep, pos = widened(rec.cols, limit, cap)
    new = _leapfrog_frames(rec.steps, st, cols, limit)
    for a, b in ((rec.x, new.x), (rec.v, new.v), (rec.s, new.s), (rec.mode, new.mode)):
        b[:frames, pos] = a[:frames, keep]
    for name in ("wall_j", "end_j", "rows"):
        getattr(new, name)[:frames] = getattr(rec, name)[:frames]
    return new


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
def _microslip(st, par, sp, na):
    """The walls' microslip work over the spheres ``[0, na)`` (0 for the paper's law)."""
    w = 0.0
    if wall_memory_count(st.walls) != 0:
        for i in range(par.first_wall, na):
            if at(sp.walled, i):
                k, f = at(sp.wall_k, i), at(sp.wall_f, i)
                w += wall_law_sample(st.walls, i, st.x[i], st.mode[i], 0.0, k, f, k, f,
                                     at(sp.s_max, i))[3]
    return w


@inline
def _switch_time(old, new, s, smax, dx, v_old, v_half, t, dt):
    """When inside the step a mode switch happened (linear interpolation)."""
    if new != 0 and old == 0:  # stick -> slip: where s reached the cap
        return t - dt + (new * smax - s) / dx * dt
    if v_old != v_half:  # slip -> stick (or a reversal): where v changed sign
        return t - dt + 0.5 * dt * v_old / (v_old - v_half)
    return t - dt


@kernel(internal=True)
def _forces(st, par, sp):
    """Forces at the current positions into ``st.acc`` (the start of the run).

    Returns the side walls' and the far-end wall's force.
    """
    n = st.x.size
    for i in range(n):
        st.acc[i] = 0.0
    for i in range(n - 1):
        f = contact_law_force(st.contacts, i, st.x[i] - st.x[i + 1], at(sp.kn, i))
        st.acc[i] -= f
        st.acc[i + 1] += f
    fw = 0.0
    for i in range(par.first_wall, n):
        f = shear_spring_force(st.s[i], at(sp.wall_k, i))
        st.acc[i] += f
        fw += f
    fe = -contact_force(end_overlap(st.x[n - 1], par), par.end_k)
    st.acc[n - 1] += fe
    st.acc[1] += par.load
    return fw, fe


@kernel(internal=True)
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


@kernel(internal=True)
def _save_frame(k, st, rec, par, sp, na, dwork):
    """Frame ``k``: the recorded spheres' state and the whole chain's ledger.

    The ledger (:func:`chainode.physics.ledger_row`) over the ``na``
    spheres integrated: the rest are at rest, with nothing to add.
    """
    for c in range(rec.cols.size):  # element loops: kernels allocate nothing
        i = rec.cols[c]
        if i >= na:  # (cols ascend; the rest are at rest, as the frames were made)
            break
        rec.x[k, c] = st.x[i]
        rec.v[k, c] = st.v[i]
        rec.s[k, c] = st.s[i]
        rec.mode[k, c] = st.mode[i]
    ledger_row(rec.rows[k], st.x[:na], st.v[:na], st.s[:na], st.work_sphere[:na], par, sp,
               _microslip(st, par, sp, na), dwork, st.contacts)


#: fixed-point passes for the damping force at the new step: the velocity it
#: needs is the one the kick is about to produce.  One pass (the half-step
#: velocity) makes the scheme first order in the damping work (measured:
#: the ledger residual fell 3x per 3x smaller dt); each further pass gains
#: an order in dt of the force, so two give the scheme's second order.
DAMP_PASSES = 2


@kernel(internal=True)
def _damping(x, vh, acc, f_damp, vp, sp, damp, na, dt):
    """Contact damping at the new positions into ``f_damp`` and ``acc`` (forces).

    The relative velocity is the end-of-step one, found by
    :data:`DAMP_PASSES` fixed-point passes from the half-step velocity.
    """
    nc = min(na, x.size - 1)
    for i in range(na):
        vp[i] = vh[i]
    for it in range(DAMP_PASSES):
        for i in range(nc):
            d = x[i] - x[i + 1]
            k = at(sp.kn, i)
            f_damp[i] = damping_force(d, vp[i] - vp[i + 1], k, damp, contact_force(d, k))
        if it < DAMP_PASSES - 1:
            for i in range(na):
                fi = acc[i]
                if i > 0:
                    fi += f_damp[i - 1]
                if i < nc:
                    fi -= f_damp[i]
                vp[i] = vh[i] + 0.5 * dt * fi * at(sp.inv_m, i)
    for i in range(nc):
        acc[i] -= f_damp[i]
        acc[i + 1] += f_damp[i]


@kernel(internal=True)
def _record_integrals(k, wall_j, end_j, rec):
    rec.wall_j[k] = wall_j
    rec.end_j[k] = end_j


@kernel
def leapfrog(st, par, sp, dt, nsteps, rec, pk, log, ledger_every, progress, chunk):
    """Advance in place towards step ``nsteps``, at most ``chunk`` steps per call.

    ``par``: a :data:`~chainode.physics.PARAMS` record; ``sp``: the spheres as
    :class:`~chainode.physics.SphereColumns`.

    ``progress`` (a :data:`PROGRESS` record) carries the step, the frames
    recorded, the switches, the friction work and the residual maximum
    between calls, so that a run in chunks is the same run (Python sees a
    KeyboardInterrupt between them).  Stops early (after the step in which
    it happened) when ``log`` might not hold the next step's switches.

    Only the spheres the wave has reached are integrated (``progress.active``):
    ahead of it every sphere is exactly at rest with zero overlap and feels
    no force, so leaving it out changes no bit of the result; a sphere joins
    when the contact behind it closes (checked after every drift).

    Contact damping acts with the end-of-step relative velocity (a few
    fixed-point passes, :func:`_damping`); its work is the trapezoid rule on
    the power at whole steps.  The impulses of the walls are summed by the trapezoid rule
    on whole steps, which is what the scheme's whole-step velocities obey:
    the momentum ledger closes to rounding.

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
    f_damp = st.f_damp
    law, walls_law = st.contacts, st.walls
    kn, inv_m, mass, wall_k, wall_f, s_max, walled = sp.kn, sp.inv_m, sp.mass, sp.wall_k, \
        sp.wall_f, sp.s_max, sp.walled

    vmax, tvmax, dmax, tdmax = pk
    w0, damp, end_k, load = par.first_wall, par.damping, par.end_k, par.load
    p0 = par.p0
    pg = progress[0]
    max_res, work, nev, krec, first = pg.max_residual, pg.work, pg.events, pg.frames, pg.step
    max_pres, wall_j, end_j, f_wall, f_end, dwork = pg.max_p_residual, pg.wall_j, pg.end_j, \
        pg.f_wall, pg.f_end, pg.damp
    p_damp = pg.p_damp
    na = pg.active  # spheres [0, na) are integrated; the rest are exactly at rest
    if first == 0:
        f_wall, f_end = _forces(st, par, sp)
        for i in range(n):
            acc[i] *= at(inv_m, i)
        while krec < rec.steps.size and rec.steps[krec] == 0:
            _save_frame(krec, st, rec, par, sp, na, dwork)
            _record_integrals(krec, wall_j, end_j, rec)
            krec += 1
    step = first
    for step in range(first + 1, min(nsteps, first + chunk) + 1):
        t = step * dt
        se = 0.0
        fw = 0.0
        for i in range(na):  # half kick, drift, shear increment clipped (rule 4), wall force
            vh[i] = v[i] + 0.5 * dt * acc[i]
            dx = vh[i] * dt
            x_old = x[i]
            x[i] += dx
            acc[i] = 0.0  # (the new forces accumulate from here)
            if i >= w0 and at(walled, i):
                smax = at(s_max, i)
                s_new, new, slid, fs, es = wall_law_step(walls_law, i, s[i], dx, x_old, x[i],
                                                         mode[i], smax, at(wall_f, i),
                                                         at(wall_k, i))
                if slid > 0.0:
                    wf = at(wall_f, i) * slid
                    work_sphere[i] += wf
                    work += wf
                if new != mode[i]:
                    nev = _log_switch(st, log, nev, i, mode[i], new, _switch_time(
                        mode[i], new, s[i], smax, dx, v[i], vh[i], t, dt))
                s[i] = s_new
                acc[i] = fs
                fw += fs
                se += es
        while na < n and x[na - 1] > 0.0:  # the wave closes the contact to a sphere at rest
            acc[na] = 0.0
            na += 1
        he = 0.0
        pw = 0.0
        for i in range(min(na, n - 1)):  # contact forces and energy, overlap maxima
            d = x[i] - x[i + 1]
            contact_law_step(law, i, d, d_now[i])  # (the law's branch: nothing for Hertz)
            if in_contact(d):  # most contacts are open: skip their zero force
                f, e = contact_law(law, i, d, at(kn, i))
                acc[i] -= f
                acc[i + 1] += f
                he += e
            pw += contact_law_work(law, i, d, at(kn, i))
            dm = d_now[i]
            if dm > dmax[i] and dm >= d_back[i] and dm >= d:
                dmax[i], tdmax[i] = _peak(d_back[i], dm, d, t, dt)
            d_back[i] = dm
            d_now[i] = d
        fe = 0.0
        ee = 0.0
        if na == n and end_k > 0.0:
            fc, ee = contact(end_overlap(x[n - 1], par), end_k)
            fe = -fc
            acc[n - 1] += fe
        if load != 0.0:
            acc[1] += load
        if damp > 0.0:
            _damping(x, vh, acc, f_damp, st.v_pred, sp, damp, na, dt)
        ke = 0.0
        for i in range(na):  # second half kick, velocity maxima
            acc[i] *= at(inv_m, i)
            v[i] = vh[i] + 0.5 * dt * acc[i]
            mi = at(mass, i)
            ke += kinetic_energy(v[i], mi)
            vm = v_now[i]
            if vm > vmax[i] and vm >= v_back[i] and vm >= v[i]:
                vmax[i], tvmax[i] = _peak(v_back[i], vm, v[i], t, dt)
            v_back[i] = vm
            v_now[i] = v[i]
        if damp > 0.0:
            pd = 0.0
            for i in range(min(na, n - 1)):
                pd += f_damp[i] * (v[i] - v[i + 1])
            dwork += 0.5 * dt * (p_damp + pd)
            p_damp = pd
        wall_j += 0.5 * dt * (f_wall + fw)
        end_j += 0.5 * dt * (f_end + fe)
        f_wall, f_end = fw, fe
        if step % ledger_every == 0 or step == nsteps:
            lw = load * (x[1] - par.load_x0)
            if step % MOMENTUM_EVERY == 0 or step == nsteps:
                p = 0.0
                for i in range(na):
                    p += at(mass, i) * v[i]
                max_pres = max(max_pres, abs(p - p0 - wall_j - end_j - load * t) / p0)
            max_res = max(max_res, abs(ledger_residual(ke + he + ee + se + work + pw + dwork,
                                                       lw, par)))
        while krec < rec.steps.size and rec.steps[krec] == step:
            _save_frame(krec, st, rec, par, sp, na, dwork)
            _record_integrals(krec, wall_j, end_j, rec)
            krec += 1
        if log.t.size - nev < n:  # maybe no room for the next step's switches: the
            break  # caller grows the log (or stops: more than max_events)
        if rec.grow_at > 0 and na >= rec.grow_at and na < n:  # the next sphere to join
            break  # is beyond the columns: the caller widens them
    pg.max_residual, pg.work, pg.events, pg.frames, pg.step = max_res, work, nev, krec, step
    pg.active = na
    pg.max_p_residual, pg.wall_j, pg.end_j, pg.f_wall, pg.f_end, pg.damp = max_pres, wall_j, \
        end_j, f_wall, f_end, dwork
    pg.p_damp = p_damp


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

