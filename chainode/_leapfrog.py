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
    contact_energy,
    contact_force,
    kinetic_energy,
    relative_residual,
    shear_energy,
    shear_spring_force,
)

__all__ = ["LeapfrogState", "Recording", "Peaks", "new_state", "leapfrog"]

#: The scheme's state: positions, whole-step velocities, shear, modes,
#: accelerations, and what the peak parabolas need (the last two samples).
LeapfrogState = namedtuple("LeapfrogState", [
    "x", "v", "s", "mode", "acc", "v_half", "v_back", "v_now", "d_back", "d_now",
    "work_sphere", "first_slip"])
#: Recorded steps and the frames at them (``work``: friction work per frame).
Recording = namedtuple("Recording", ["steps", "x", "v", "s", "mode", "work"])
#: Running maxima: velocity and overlap, with their times.
Peaks = namedtuple("Peaks", ["vmax", "tvmax", "dmax", "tdmax"])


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
def _track(back, now, i, new, vmax, tvmax, t, dt):
    """Running maximum of a sample series from its values back, now and new (refined)."""
    vm = now[i]
    if vm > vmax[i] and vm >= back[i] and vm >= new:
        off, val = _parabola(back[i], vm, new)
        if val > vmax[i]:
            vmax[i] = val
            tvmax[i] = t - dt + off * dt
    back[i] = vm
    now[i] = new


@kernel
def _accelerations(st, par):
    """Forces at the current positions into ``st.acc`` (per unit mass)."""
    n = st.x.size
    for i in range(n):
        st.acc[i] = 0.0
    for i in range(n - 1):
        f = contact_force(st.x[i] - st.x[i + 1], par.kn)
        st.acc[i] -= f
        st.acc[i + 1] += f
    for i in range(par.first_wall, n):
        st.acc[i] += shear_spring_force(st.s[i], par.wall_k)
    inv_m = 1.0 / par.mass
    for i in range(n):
        st.acc[i] *= inv_m


@kernel
def _drift(st, par, i, t, dt, log, nev):
    """Half kick and drift of sphere ``i``; its shear increment, clipped.

    Returns (n_events, friction work done in this step).
    """
    st.v_half[i] = st.v[i] + 0.5 * dt * st.acc[i]
    dx = st.v_half[i] * dt
    st.x[i] += dx
    if i < par.first_wall:
        return nev, 0.0
    smax = par.s_max
    s_new = st.s[i] + dx
    new_mode = 0
    slid = 0.0
    if s_new > smax:
        slid, s_new, new_mode = s_new - smax, smax, 1
    elif s_new < -smax:
        slid, s_new, new_mode = -smax - s_new, -smax, -1
    work = 0.0
    if slid > 0.0:
        work = par.wall_f * slid
        st.work_sphere[i] += work
    old = st.mode[i]
    if new_mode != old:
        if new_mode != 0 and old == 0:  # stick -> slip: where s reached the cap
            tev = t - dt + (new_mode * smax - st.s[i]) / dx * dt
        else:  # slip -> stick (or a reversal): where the velocity changed sign
            vb = st.v[i]
            tev = t - dt
            if vb != st.v_half[i]:
                tev = t - dt + 0.5 * dt * vb / (vb - st.v_half[i])
        if nev < log.t.size:
            log.t[nev] = tev
            log.index[nev] = i
            log.from_mode[nev] = old
            log.to_mode[nev] = new_mode
        nev += 1
        if new_mode != 0 and np.isnan(st.first_slip[i]):
            st.first_slip[i] = tev
        st.mode[i] = new_mode
    st.s[i] = s_new
    return nev, work


@kernel
def _record(k, st, rec):
    rec.x[k, :] = st.x
    rec.v[k, :] = st.v
    rec.s[k, :] = st.s
    rec.mode[k, :] = st.mode
    rec.work[k] = st.work_sphere.sum()


@kernel
def leapfrog(st, par, dt, nsteps, rec, pk, log, ledger_every):
    """Advance ``nsteps`` steps in place.

    Returns ``(steps_done, n_events, max_residual, friction_work)``; stops early (after the
    step in which it happened) when the switches overflow ``log``.
    """
    n = st.x.size
    _accelerations(st, par)
    max_res = 0.0
    work = 0.0  # friction work so far
    nev = 0
    krec = 0
    while krec < rec.steps.size and rec.steps[krec] == 0:
        _record(krec, st, rec)
        krec += 1
    step = 0
    for step in range(1, nsteps + 1):
        t = step * dt
        for i in range(n):
            nev, w = _drift(st, par, i, t, dt, log, nev)
            work += w
        _accelerations(st, par)
        he = 0.0
        for i in range(n - 1):
            d = st.x[i] - st.x[i + 1]
            he += contact_energy(d, par.kn)
            _track(st.d_back, st.d_now, i, d, pk.dmax, pk.tdmax, t, dt)
        ke = 0.0
        for i in range(n):
            st.v[i] = st.v_half[i] + 0.5 * dt * st.acc[i]
            ke += kinetic_energy(st.v[i], par.mass)
            _track(st.v_back, st.v_now, i, st.v[i], pk.vmax, pk.tvmax, t, dt)
        if step % ledger_every == 0 or step == nsteps:
            se = 0.0
            for i in range(par.first_wall, n):
                se += shear_energy(st.s[i], par.wall_k)
            total = ke + he + se + work
            max_res = max(max_res, abs(relative_residual(total, par.e0)))
        while krec < rec.steps.size and rec.steps[krec] == step:
            _record(krec, st, rec)
            krec += 1
        if nev > log.t.size:
            break
    _final_samples(st, pk, step * dt)
    return step, nev, max_res, work


@kernel
def _final_samples(st, pk, t):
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

