"""The step-end observer of the CVODE loop: ledger residual and peak tracking.

The event loop (:mod:`chainode._cvode_loop`) calls :func:`observe_step_end`
after every accepted step.  It evaluates the energy ledger's residual there
(so ``Result.energy_residual`` is a maximum over every step end and root
point) and, once at least ``sample_dt`` (by default :data:`SAMPLE_FRACTION`
of the contact time) has passed since the last sample, takes a new *pending*
sample and *commits* the segment between the previous and the old pending
one: velocity and overlap maxima inside it are found on the quintic Hermite
interpolant built from value, first and second derivative at both ends
(acceleration and jerk are exact functions of the state), so peaks are
resolved between samples, not on the output grid.  At a root
(:func:`close_segment`) the pending segment is committed and the root point
ends it; :func:`open_segment` starts the next one with the new modes.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ._compile import inline, kernel
from .physics import (
    contact,
    contact_energy,
    contact_stiffness,
    in_contact,
    kinetic_energy,
    open_slip_work,
    relative_residual,
    shear,
    shear_energy,
    wall_force,
    wall_stiffness,
)

__all__ = ["PeakTracker", "Sample", "CLOCK", "SAMPLE_FRACTION", "new_tracker",
           "observe_step_end", "close_segment", "open_segment", "hermite_max"]

#: default interval of the peak-tracking samples, as a fraction of the contact
#: time.  The quintic Hermite through two samples ``h`` apart misses a pulse
#: of angular frequency ``omega`` by at most ``(h omega)^6 / (720 * 64)`` of
#: its amplitude: for ``h = T_c / 100`` and ``omega = 2 pi / T_c`` that is
#: ~1e-12, below every CVODE tolerance used here.  Steps longer than this are
#: sampled at every step end.
SAMPLE_FRACTION = 1.0 / 100.0

#: One sample of the chain: per sphere velocity, acceleration and jerk; per
#: contact overlap and its first and second time derivatives.
Sample = namedtuple("Sample", ["v", "a", "jerk", "d", "d_rate", "d_accel"])

#: The observer's scalars (one record).
CLOCK = np.dtype([
    ("t_prev", "f8"),         # time of the previous (committed) sample
    ("t_pending", "f8"),      # time of the pending sample
    ("has_pending", "i8"),    # 1 if there is a pending sample
    ("pending_is_b", "i8"),   # which of the two sample buffers is the pending one
    ("max_residual", "f8"),   # running maximum of |ledger residual|
    ("sample_dt", "f8"),      # least time between two samples (0: every step end)
])

#: The peak tracker: its clock, two sample buffers and the running maxima.
PeakTracker = namedtuple("PeakTracker", ["clock", "a", "b", "vmax", "tvmax", "dmax", "tdmax"])


def new_tracker(n: int, sample_dt: float) -> PeakTracker:
    """A tracker for ``n`` spheres with no maxima yet."""
    clock = np.zeros(1, CLOCK)
    clock[0]["sample_dt"] = sample_dt
    return PeakTracker(clock, Sample(*np.zeros((6, n))), Sample(*np.zeros((6, n))),
                       np.full(n, -np.inf), np.zeros(n), np.full(n, -np.inf), np.zeros(n))


@kernel
def fill_sample(y, par, hs, smp):
    """Fill ``smp`` (:data:`Sample`) from the interleaved state; returns |ledger residual|."""
    n = y.size // 2
    inv_m = 1.0 / par.mass
    k_m = par.wall_k * inv_m
    f_m = par.wall_f * inv_m
    w0 = par.first_wall
    kn, wall_k, wall_f, s_max, mass = par.kn, par.wall_k, par.wall_f, par.s_max, par.mass
    mode, anchor, slip_start, closed = hs.mode, hs.anchor, hs.slip_start, hs.closed_work
    ke = he = se = work = 0.0
    carry_a = 0.0  # contribution of the contact behind sphere i
    carry_j = 0.0
    a_prev = 0.0
    for i in range(n):
        x = y[2 * i]
        v = y[2 * i + 1]
        a = carry_a
        jk = carry_j
        carry_a = 0.0
        carry_j = 0.0
        if i < n - 1:
            d = x - y[2 * i + 2]
            dd = v - y[2 * i + 3]
            smp.d[i] = d
            smp.d_rate[i] = dd
            if in_contact(d):
                fc, ec = contact(d, kn)
                f = fc * inv_m
                df = contact_stiffness(d, kn) * inv_m * dd
                a -= f
                jk -= df
                carry_a = f
                carry_j = df
                he += ec
        if i >= w0:
            m = mode[i]
            a += wall_force(x, m, anchor[i], k_m, f_m)
            jk -= wall_stiffness(m, k_m) * v
            se += shear_energy(shear(x, m, anchor[i], s_max), wall_k)
            work += open_slip_work(x, m, slip_start[i], wall_f) + closed[i]
        smp.v[i] = v
        smp.a[i] = a
        smp.jerk[i] = jk
        if i > 0:
            smp.d_accel[i - 1] = a_prev - a
        a_prev = a
        ke += kinetic_energy(v, mass)
    return abs(relative_residual(ke + he + se + work, par.e0))


@kernel(fastmath={"reassoc", "nsz"})
def _moving_energy(y, par):
    """Kinetic plus Hertz energy of the interleaved state."""
    n = y.size // 2
    m, kn = par.mass, par.kn
    ke = 0.0
    for i in range(n):
        ke += kinetic_energy(y[2 * i + 1], m)
    he = 0.0
    for k in range(n - 1):
        he += contact_energy(y[2 * k] - y[2 * k + 2], kn)
    return ke + he


@kernel(fastmath={"reassoc", "nsz"})
def _wall_energy(y, par, hs):
    """Wall shear energy plus friction work (closed and under way).

    (Reassociated sums, as in :func:`_moving_energy`: they vectorise; the
    residual changes in its last bits only.)
    """
    se = 0.0
    work = 0.0
    wall_k, wall_f, s_max = par.wall_k, par.wall_f, par.s_max
    mode, anchor, slip_start, closed = hs.mode, hs.anchor, hs.slip_start, hs.closed_work
    for i in range(par.first_wall, y.size // 2):
        x = y[2 * i]
        m = mode[i]
        se += shear_energy(shear(x, m, anchor[i], s_max), wall_k)
        work += open_slip_work(x, m, slip_start[i], wall_f) + closed[i]
    return se + work


@inline
def _buffers(tr):
    """(previous, pending) sample buffers."""
    if tr.clock[0].pending_is_b:
        return tr.a, tr.b
    return tr.b, tr.a


@inline
def _note_residual(tr, res):
    c = tr.clock[0]
    if res > c.max_residual:
        c.max_residual = res


@inline
def observe_step_end(t, y, par, hs, tr):
    """After an accepted step: the ledger residual and, when due, a peak sample."""
    c = tr.clock[0]
    if c.has_pending == 0 or t - c.t_pending >= c.sample_dt:
        _take_sample(t, y, par, hs, tr)
    else:
        total = _moving_energy(y, par) + _wall_energy(y, par, hs)
        _note_residual(tr, abs(relative_residual(total, par.e0)))


@inline
def _take_sample(t, y, par, hs, tr):
    """A new pending sample at ``t`` (committing the pending segment first)."""
    c = tr.clock[0]
    if c.has_pending:
        _shift(tr, y.size // 2)
    prev, pend = _buffers(tr)
    _note_residual(tr, fill_sample(y, par, hs, pend))
    c.t_pending = t
    c.has_pending = 1


@inline
def _shift(tr, n):
    """Commit the pending segment; the pending sample becomes the previous one."""
    prev, pend = _buffers(tr)
    c = tr.clock[0]
    commit(c.t_prev, c.t_pending, prev, pend, tr, n)
    c.t_prev = c.t_pending
    c.pending_is_b = 1 - c.pending_is_b


@kernel
def close_segment(t, y, par, hs, tr):
    """End the current segment exactly at ``t`` (a root, or the end of the run)."""
    c = tr.clock[0]
    if c.has_pending and c.t_pending < t:
        _shift(tr, y.size // 2)
    prev, pend = _buffers(tr)
    _note_residual(tr, fill_sample(y, par, hs, pend))
    c.t_pending = t
    commit(c.t_prev, t, prev, pend, tr, y.size // 2)
    c.has_pending = 0


@kernel
def open_segment(t, y, par, hs, tr):
    """Start a new segment at ``t`` with the current modes."""
    prev, _ = _buffers(tr)
    c = tr.clock[0]
    _note_residual(tr, fill_sample(y, par, hs, prev))
    c.t_prev = t
    c.has_pending = 0


@kernel
def hermite_max(f0, d0, c0, f1, d1, c1, h):
    """Max of the quintic Hermite on [0, h] between a +/- sign change of f'.

    ``f, d, c`` are value, first and second derivative at each end; requires
    ``d0 > 0 >= d1``.  Returns (offset, value).
    """
    a0 = f0
    a1 = h * d0
    a2 = 0.5 * h * h * c0
    A = f1 - a0 - a1 - a2
    B = h * d1 - a1 - 2.0 * a2
    C = h * h * c1 - 2.0 * a2
    a3 = 10.0 * A - 4.0 * B + 0.5 * C
    a4 = -15.0 * A + 7.0 * B - C
    a5 = 6.0 * A - 3.0 * B + 0.5 * C
    lo = 0.0
    hi = 1.0
    for _ in range(60):  # bisection on p'(tau), which goes from + to -
        mid = 0.5 * (lo + hi)
        dp = a1 + mid * (2.0 * a2 + mid * (3.0 * a3 + mid * (4.0 * a4 + mid * 5.0 * a5)))
        if dp > 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    tau = 0.5 * (lo + hi)
    val = a0 + tau * (a1 + tau * (a2 + tau * (a3 + tau * (a4 + tau * a5))))
    return tau * h, val


@inline
def _segment_max(turned, f0, d0, c0, f1, d1, c1, t0, t1, best, t_best):
    """The running maximum (value, time) after the segment [t0, t1].

    ``turned``: the derivative changed sign from + to - inside, so the
    maximum may lie there (on the quintic Hermite); else only the end counts.
    """
    if turned and t1 > t0:
        off, val = hermite_max(f0, d0, c0, f1, d1, c1, t1 - t0)
        if val > best:
            best, t_best = val, t0 + off
    if f1 > best:
        best, t_best = f1, t1
    return best, t_best


@kernel
def commit(t0, t1, prev, pend, tr, n):
    """Update the maxima of the first ``n`` spheres with the segment [t0, t1]."""
    for i in range(n):
        # a strict sign change: an acceleration that drops to exactly 0 is a
        # free sphere (all its contacts open, no wall force) whose velocity
        # has levelled off, a maximum at the segment's end; the interpolant
        # across the contact's opening (where a ~ (t0 - t)^1.5) would overshoot
        tr.vmax[i], tr.tvmax[i] = _segment_max(
            prev.a[i] > 0.0 and pend.a[i] < 0.0, prev.v[i], prev.a[i], prev.jerk[i],
            pend.v[i], pend.a[i], pend.jerk[i], t0, t1, tr.vmax[i], tr.tvmax[i])
    for i in range(n - 1):
        tr.dmax[i], tr.tdmax[i] = _segment_max(
            prev.d_rate[i] > 0.0 and pend.d_rate[i] <= 0.0 and pend.d[i] > 0.0, prev.d[i],
            prev.d_rate[i], prev.d_accel[i], pend.d[i], pend.d_rate[i], pend.d_accel[i], t0, t1,
            tr.dmax[i], tr.tdmax[i])
