"""Compiled loop of the central-difference (leapfrog / velocity-Verlet) scheme.

One function, :func:`cd_loop`, runs the paper's fixed-step scheme and does all
per-step bookkeeping inside the loop: the energy ledger with whole-step
velocities ``v_n = (v_{n-1/2} + v_{n+1/2}) / 2`` (a ledger on half-step
velocities shows a spurious first-order error), running maxima of velocities
and overlaps refined by a parabola through three steps, mode switches with
interpolated times, and the recording of requested steps.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .physics import P_E0, P_F2, P_K2, P_KN, P_M, P_SMAX, P_W0, ledger


@njit(cache=True)
def _parabola(ym, y0, yp):
    """Offset (in steps) and value of the vertex of the parabola through 3 samples."""
    den = ym - 2.0 * y0 + yp
    if den >= 0.0:
        return 0.0, y0
    off = 0.5 * (ym - yp) / den
    return off, y0 - 0.25 * (ym - yp) * off


@njit(cache=True)
def cd_loop(x, v, s, p, dt, nsteps, rec_steps, rec_x, rec_v, rec_s, rec_mode, rec_led,
            vmax, tvmax, dmax, tdmax, mode, work_sphere, first_slip, ev_t, ev_i, ev_from,
            ev_to, led_every):
    """Advance ``nsteps`` steps in place; returns (n_events, max_residual, work)."""
    n = x.size
    kn = p[P_KN]
    m = p[P_M]
    inv_m = 1.0 / m
    k2 = p[P_K2]
    f2 = p[P_F2]
    smax = p[P_SMAX]
    e0 = p[P_E0]
    w0 = int(p[P_W0])
    acc = np.zeros(n)
    vh = np.zeros(n)
    v_m1 = v.copy()  # velocities one step back (for the parabola)
    v_0 = v.copy()
    d_m1 = np.zeros(n)
    d_0 = np.zeros(n)
    for i in range(n - 1):
        d_0[i] = x[i] - x[i + 1]
        d_m1[i] = d_0[i]
    # initial forces
    for i in range(n - 1):
        d = x[i] - x[i + 1]
        if d > 0.0:
            f = kn * d * math.sqrt(d)
            acc[i] -= f
            acc[i + 1] += f
    for i in range(w0, n):
        acc[i] -= k2 * s[i]
    for i in range(n):
        acc[i] *= inv_m
    work = 0.0
    max_res = 0.0
    nev = 0
    cap = ev_t.size
    krec = 0
    nrec = rec_steps.size
    # record step 0 if asked
    while krec < nrec and rec_steps[krec] == 0:
        _record(krec, x, v, s, mode, rec_x, rec_v, rec_s, rec_mode, rec_led, p, work, w0)
        krec += 1
    for step in range(1, nsteps + 1):
        t = step * dt
        # half kick and drift; shear increment with clipping
        for i in range(n):
            vh[i] = v[i] + 0.5 * dt * acc[i]
            dx = vh[i] * dt
            x[i] += dx
            if i >= w0:
                st = s[i] + dx
                new_mode = 0
                if st > smax:
                    slid = st - smax
                    st = smax
                    new_mode = 1
                elif st < -smax:
                    slid = -smax - st
                    st = -smax
                    new_mode = -1
                else:
                    slid = 0.0
                if slid > 0.0:
                    work_sphere[i] += f2 * slid
                    work += f2 * slid
                if new_mode != mode[i]:
                    if new_mode != 0 and mode[i] == 0:
                        # stick -> slip: when s reached the cap inside the step
                        frac = (new_mode * smax - s[i]) / dx
                        tev = t - dt + frac * dt
                    else:
                        # slip -> stick (or reversal): velocity sign change
                        vb = v[i]
                        tev = t - dt
                        if vb != vh[i]:
                            tev = t - dt + 0.5 * dt * vb / (vb - vh[i])
                    if nev < cap:
                        ev_t[nev] = tev
                        ev_i[nev] = i
                        ev_from[nev] = mode[i]
                        ev_to[nev] = new_mode
                    nev += 1
                    if new_mode != 0 and first_slip[i] < 0.0:
                        first_slip[i] = tev
                    mode[i] = new_mode
                s[i] = st
        # forces at the new positions
        for i in range(n):
            acc[i] = 0.0
        he = 0.0
        for i in range(n - 1):
            d = x[i] - x[i + 1]
            if d > 0.0:
                sq = math.sqrt(d)
                f = kn * d * sq
                acc[i] -= f
                acc[i + 1] += f
                he += d * d * sq
            # overlap maximum (parabola through the last three steps)
            dm = d_0[i]
            if dm > dmax[i] and dm >= d_m1[i] and dm >= d:
                off, val = _parabola(d_m1[i], dm, d)
                if val > dmax[i]:
                    dmax[i] = val
                    tdmax[i] = t - dt + off * dt
            d_m1[i] = dm
            d_0[i] = d
        se = 0.0
        for i in range(w0, n):
            acc[i] -= k2 * s[i]
            se += s[i] * s[i]
        ke = 0.0
        for i in range(n):
            acc[i] *= inv_m
            v[i] = vh[i] + 0.5 * dt * acc[i]
            ke += v[i] * v[i]
            vm = v_0[i]
            if vm > vmax[i] and vm >= v_m1[i] and vm >= v[i]:
                off, val = _parabola(v_m1[i], vm, v[i])
                if val > vmax[i]:
                    vmax[i] = val
                    tvmax[i] = t - dt + off * dt
            v_m1[i] = vm
            v_0[i] = v[i]
        if step % led_every == 0 or step == nsteps:
            res = abs((0.5 * m * ke + 0.4 * kn * he + 0.5 * k2 * se + work - e0) / e0)
            if res > max_res:
                max_res = res
        while krec < nrec and rec_steps[krec] == step:
            _record(krec, x, v, s, mode, rec_x, rec_v, rec_s, rec_mode, rec_led, p, work, w0)
            krec += 1
    # samples at the last step can still be the maximum
    for i in range(n):
        if v[i] > vmax[i]:
            vmax[i] = v[i]
            tvmax[i] = nsteps * dt
    for i in range(n - 1):
        if d_0[i] > dmax[i]:
            dmax[i] = d_0[i]
            tdmax[i] = nsteps * dt
    return nev, max_res, work


@njit(cache=True)
def _record(k, x, v, s, mode, rec_x, rec_v, rec_s, rec_mode, rec_led, p, work, w0):
    n = x.size
    for i in range(n):
        rec_x[k, i] = x[i]
        rec_v[k, i] = v[i]
        rec_s[k, i] = s[i]
        rec_mode[k, i] = mode[i]
    ke, he, se, w, _ = ledger(x, v, s, p, work)
    rec_led[k, 0] = ke
    rec_led[k, 1] = he
    rec_led[k, 2] = se
    rec_led[k, 3] = w
