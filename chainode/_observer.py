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
from ._integrals import advance_integrals, end_wall_force, restart_integrals
from .laws import (
    contact_law,
    contact_law_energy,
    contact_law_stiffness,
    contact_law_work,
    wall_law_sample,
)
from .options import SAMPLE_FRACTION
from .physics import (
    at,
    contact,
    contact_energy,
    contact_force,
    contact_stiffness,
    damping_force,
    end_overlap,
    in_contact,
    kinetic_energy,
    ledger_residual,
    open_slip_work,
    shear_energy,
)

__all__ = ["PeakTracker", "Sample", "CLOCK", "SAMPLE_FRACTION", "new_tracker",
           "observe_step_end", "close_segment", "open_segment", "hermite_max",
           "hermite_bound"]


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
    ("max_p_residual", "f8"),  # running maximum of |momentum ledger residual|
    # the time integrals, at the last two quadrature points (a: before, b: now)
    # of the side walls' force (f, df, j), the far-end wall's (fe, dfe, je) and the damping
    ("t_qa", "f8"), ("f_qa", "f8"), ("df_qa", "f8"), ("j_qa", "f8"), ("w_qa", "f8"),
    ("fe_qa", "f8"), ("dfe_qa", "f8"), ("je_qa", "f8"),
    ("t_qb", "f8"), ("f_qb", "f8"), ("df_qb", "f8"), ("j_qb", "f8"), ("w_qb", "f8"),
    ("fe_qb", "f8"), ("dfe_qb", "f8"), ("je_qb", "f8"),
])

#: entries of the tracker's ``sums`` (what :func:`fill_sample` adds up)
SUM_TOTAL, SUM_LOAD, SUM_MOMENTUM, SUM_WALL, SUM_WALL_RATE = range(5)

#: The peak tracker: its clock, two sample buffers, the running maxima, and
#: per contact what the damping-work rule needs at the last two quadrature
#: points (``damp[e, f, i]``: end ``e``, field ``f``, contact ``i``, see
#: :mod:`chainode._integrals`; ``acc``: scratch for ``dy/dt``, 2 n).
PeakTracker = namedtuple("PeakTracker", ["clock", "a", "b", "vmax", "tvmax", "dmax", "tdmax",
                                         "acc", "damp", "sums"])


def new_tracker(n: int, sample_dt: float, damped: bool) -> PeakTracker:
    """A tracker for ``n`` spheres with no maxima yet.

    ``damped``: the run may have contact damping (every chain of the general
    path: a damped chain takes it, ``chainode.physics.pack_model``);
    without, ``damp`` is None and the kernels compile none of the damping's
    code (see :func:`chainode._integrals.damping_power`): the paper's
    uniform chain.  A general chain without damping skips the rule at run
    time (``par.damping == 0``).  (Tried: ``damp`` present for the uniform
    chain too, one kind for all: the README's first run took 37-47 s of
    wall against 25-33 s, compiling the damping's code into the paper's
    kernels.  Damped chains as a kind of their own, uniform or general,
    cost the test suite two compiled kinds, ~65 s of CPU.)
    """
    clock = np.zeros(1, CLOCK)
    clock[0]["sample_dt"] = sample_dt
    return PeakTracker(clock, Sample(*np.zeros((6, n))), Sample(*np.zeros((6, n))),
                       np.full(n, -np.inf), np.zeros(n), np.full(n, -np.inf), np.zeros(n),
                       np.zeros(2 * n), np.zeros((3, 5, n)) if damped else None, np.zeros(5))


@kernel(internal=True)
def fill_sample(y, par, sp, hs, smp, sums):
    """Fill ``smp`` (:data:`Sample`) from the interleaved state.

    Into ``sums[SUM_TOTAL]``: the ledger's total but the damping work (the
    rest of ``sums`` and the rarer models: :func:`_fill`).  (An array, not a
    returned value: a returned tuple measured 20 % of the call.  With
    damping, the jerk holds the elastic part only: peaks are then
    interpolated with a less accurate third derivative.)
    """
    n = y.size // 2
    w0 = par.first_wall
    mode, anchor, slip_start, closed = hs.mode, hs.anchor, hs.slip_start, hs.closed_work
    law, walls = hs.contacts, hs.walls
    ke = he = se = work = pw = 0.0  # (pw: the laws' dissipated work, plastic and microslip)
    carry_a = 0.0  # acceleration from the contact behind sphere i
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
                kn = at(sp.kn, i)
                fc, ec = contact_law(law, i, d, kn)
                df = contact_law_stiffness(law, i, d, kn) * dd
                a -= fc * at(sp.inv_m, i)
                jk -= df * at(sp.inv_m, i)
                carry_a = fc * at(sp.inv_m, i + 1)
                carry_j = df * at(sp.inv_m, i + 1)
                he += ec
            pw += contact_law_work(law, i, d, at(sp.kn, i))  # (done, whether open or not)
        if i >= w0:
            m = mode[i]
            wk, wf = at(sp.wall_k, i), at(sp.wall_f, i)
            fw, kw, sw, mw = wall_law_sample(walls, i, x, m, anchor[i], wk, wf,
                                             at(sp.wall_km, i), at(sp.wall_fm, i),
                                             at(sp.s_max, i))
            a += fw
            jk -= kw * v
            se += shear_energy(sw, wk)
            work += open_slip_work(x, m, slip_start[i], wf) + closed[i]
            pw += mw
        smp.v[i] = v
        smp.a[i] = a
        smp.jerk[i] = jk
        if i > 0:
            smp.d_accel[i - 1] = a_prev - a
        a_prev = a
        ke += kinetic_energy(v, at(sp.mass, i))
    sums[SUM_TOTAL] = ke + he + se + work + pw


@kernel(fastmath={"reassoc", "nsz"}, internal=True)
def _mass_sums(smp, sp, n):
    """``sum m v``, ``sum m a``, ``sum m jerk`` of a sample (reassociated: it vectorises)."""
    p = 0.0
    f = 0.0
    df = 0.0
    for i in range(n):
        m = at(sp.mass, i)
        p += m * smp.v[i]
        f += m * smp.a[i]
        df += m * smp.jerk[i]
    return p, f, df


@kernel(internal=True)
def _fill_extras(y, par, sp, smp, he, damped):
    """What :func:`fill_sample` adds for damping, the far-end wall and the load.

    (A kernel of its own: inside the sample loop's kernel these measured
    +80 % of the call even where unused.)  Returns (Hertz energy, load work).
    ``damped``: the tracker's ``damp`` (None: no damping, none of its code
    compiled).
    """
    n = y.size // 2
    damp = par.damping
    if damped is not None and damp > 0.0:  # (a pass of its own: the elastic loop stays tight)
        for i in range(n - 1):
            d = y[2 * i] - y[2 * i + 2]
            if in_contact(d):
                fd = damping_force(d, smp.d_rate[i], 1.0, damp, contact_force(d, 1.0))
                smp.a[i] -= at(sp.kf, i) * fd
                smp.a[i + 1] += at(sp.kb, i + 1) * fd
        for i in range(1, n):
            smp.d_accel[i - 1] = smp.a[i - 1] - smp.a[i]
    lw = 0.0
    if n == par.n:  # the far-end wall and the load act once the window is the chain
        last = n - 1
        if par.end_k > 0.0:
            de = end_overlap(y[2 * last], par)
            fe, ee = contact(de, par.end_k)
            ae = fe * at(sp.inv_m, last)
            smp.a[last] -= ae
            smp.jerk[last] -= contact_stiffness(de, par.end_k) * y[2 * last + 1] \
                * at(sp.inv_m, last)
            smp.d_accel[last - 1] += ae
            he += ee
        if par.load != 0.0:
            al = par.load * at(sp.inv_m, 1)
            smp.a[1] += al
            smp.d_accel[0] -= al
            if n > 2:
                smp.d_accel[1] += al
            lw = par.load * (y[2] - par.load_x0)
    return he, lw


@kernel(fastmath={"reassoc", "nsz"}, internal=True)
def _moving_energy(y, par, sp, law):
    """Kinetic plus contact energy (far-end wall and plastic work included), and momentum.

    (Of the interleaved state; ``law``: the contact law's state, None: Hertz.)
    """
    n = y.size // 2
    ke = 0.0
    p = 0.0
    for i in range(n):
        v = y[2 * i + 1]
        ke += kinetic_energy(v, at(sp.mass, i))
        p += at(sp.mass, i) * v
    he = 0.0
    for k in range(n - 1):
        d = y[2 * k] - y[2 * k + 2]
        he += contact_law_energy(law, k, d, at(sp.kn, k)) + \
            contact_law_work(law, k, d, at(sp.kn, k))
    if n == par.n:
        he += contact_energy(end_overlap(y[2 * n - 2], par), par.end_k)
    return ke + he, p


@kernel(fastmath={"reassoc", "nsz"}, internal=True)
def _wall_energy(y, par, sp, hs):
    """Wall shear energy plus friction work (closed and under way); the walls' force, its rate.

    (Reassociated sums, as in :func:`_moving_energy`: they vectorise; the
    residual changes in its last bits only.)
    """
    se = 0.0
    work = 0.0
    f = 0.0
    df = 0.0
    mode, anchor, slip_start, closed = hs.mode, hs.anchor, hs.slip_start, hs.closed_work
    walls = hs.walls
    for i in range(par.first_wall, y.size // 2):
        x = y[2 * i]
        m = mode[i]
        k = at(sp.wall_k, i)
        wf = at(sp.wall_f, i)
        smax = at(sp.s_max, i)
        fw, kw, s, mw = wall_law_sample(walls, i, x, m, anchor[i], k, wf, k, wf, smax)
        se += shear_energy(s, k)
        work += open_slip_work(x, m, slip_start[i], wf) + closed[i] + mw
        f += fw
        df -= kw * y[2 * i + 1]
    return se + work, f, df


@inline
def _fill(y, par, sp, hs, tr, smp):
    """:func:`fill_sample` into ``smp``, its sums into ``tr.sums``.

    What the rarer models add (damping, far-end wall, load) and the sums of
    the momentum ledger in kernels of their own: in the loop of
    :func:`fill_sample`, or even after it, they measured +80 % of its time.
    """
    n = y.size // 2
    sums = tr.sums
    fill_sample(y, par, sp, hs, smp, sums)
    lw = 0.0
    if par.damping > 0.0 or (n == par.n and (par.end_k > 0.0 or par.load != 0.0)):
        he, lw = _fill_extras(y, par, sp, smp, 0.0, tr.damp)
        sums[SUM_TOTAL] += he
    p, fw, dfw = _mass_sums(smp, sp, n)
    fe, dfe = end_wall_force(y, par)
    sums[SUM_LOAD] = lw
    sums[SUM_MOMENTUM] = p
    sums[SUM_WALL] = fw - fe - (par.load if n == par.n else 0.0)
    sums[SUM_WALL_RATE] = dfw - dfe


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
def observe_step_end(t, y, par, sp, hs, tr):
    """After an accepted step: the time integrals, the ledgers' residuals, a peak sample if due."""
    c = tr.clock[0]
    if c.has_pending == 0 or t - c.t_pending >= c.sample_dt:
        _take_sample(t, y, par, sp, hs, tr)
    else:
        e, p = _moving_energy(y, par, sp, hs.contacts)
        w, f, df = _wall_energy(y, par, sp, hs)
        advance_integrals(t, y, par, sp, hs, tr, f, df)
        lw = par.load * (y[2] - par.load_x0) if y.size == 2 * par.n else 0.0
        _note_ledgers(tr, e + w, lw, p, par)


@inline
def _note_ledgers(tr, total, lw, p, par):
    """Note the energy and momentum residuals (``total``: the energy but the damping work)."""
    c = tr.clock[0]
    _note_residual(tr, abs(ledger_residual(total + c.w_qb, lw, par)))
    res = abs(p - par.p0 - c.j_qb - c.je_qb - par.load * c.t_qb) / par.p0
    if res > c.max_p_residual:
        c.max_p_residual = res


@inline
def _take_sample(t, y, par, sp, hs, tr):
    """A new pending sample at ``t`` (committing the pending segment first)."""
    c = tr.clock[0]
    if c.has_pending:
        _shift(tr, y.size // 2)
    prev, pend = _buffers(tr)
    _fill(y, par, sp, hs, tr, pend)
    sm = tr.sums
    advance_integrals(t, y, par, sp, hs, tr, sm[SUM_WALL], sm[SUM_WALL_RATE])
    _note_ledgers(tr, sm[SUM_TOTAL], sm[SUM_LOAD], sm[SUM_MOMENTUM], par)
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
def close_segment(t, y, par, sp, hs, tr):
    """End the current segment exactly at ``t`` (a root, or the end of the run).

    The time integrals are advanced to ``t`` with the modes of the segment.
    """
    c = tr.clock[0]
    if c.has_pending and c.t_pending < t:
        _shift(tr, y.size // 2)
    prev, pend = _buffers(tr)
    _fill(y, par, sp, hs, tr, pend)
    sm = tr.sums
    advance_integrals(t, y, par, sp, hs, tr, sm[SUM_WALL], sm[SUM_WALL_RATE])
    _note_ledgers(tr, sm[SUM_TOTAL], sm[SUM_LOAD], sm[SUM_MOMENTUM], par)
    c.t_pending = t
    commit(c.t_prev, t, prev, pend, tr, y.size // 2)
    c.has_pending = 0


@kernel
def open_segment(t, y, par, sp, hs, tr):
    """Start a new segment at ``t`` with the current modes."""
    prev, _ = _buffers(tr)
    c = tr.clock[0]
    _fill(y, par, sp, hs, tr, prev)
    sm = tr.sums
    restart_integrals(t, y, par, sp, hs, tr, sm[SUM_WALL], sm[SUM_WALL_RATE])
    _note_ledgers(tr, sm[SUM_TOTAL], sm[SUM_LOAD], sm[SUM_MOMENTUM], par)
    c.t_prev = t
    c.has_pending = 0


@inline
def _hermite_coefficients(f0, d0, c0, f1, d1, c1, h):
    """The quintic Hermite on [0, h] as ``a0 + a1 tau + ... + a5 tau^5``, tau in [0, 1]."""
    a0 = f0
    a1 = h * d0
    a2 = 0.5 * h * h * c0
    A = f1 - a0 - a1 - a2
    B = h * d1 - a1 - 2.0 * a2
    C = h * h * c1 - 2.0 * a2
    a3 = 10.0 * A - 4.0 * B + 0.5 * C
    a4 = -15.0 * A + 7.0 * B - C
    a5 = 6.0 * A - 3.0 * B + 0.5 * C
    return a0, a1, a2, a3, a4, a5


@inline
def _argmax(a0, a1, a2, a3, a4, a5):
    """(tau, value) of the quintic's maximum on [0, 1], where its slope goes from + to -."""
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
    return tau, a0 + tau * (a1 + tau * (a2 + tau * (a3 + tau * (a4 + tau * a5))))


@inline
def _bound(a0, a1, a2, a3, a4, a5):
    """``a0 + sum of the positive a_k``: an upper bound on [0, 1] (every tau^k is in it)."""
    return a0 + max(a1, 0.0) + max(a2, 0.0) + max(a3, 0.0) + max(a4, 0.0) + max(a5, 0.0)


@kernel
def hermite_max(f0, d0, c0, f1, d1, c1, h):
    """Max of the quintic Hermite on [0, h] between a +/- sign change of f'.

    ``f, d, c`` are value, first and second derivative at each end; requires
    ``d0 > 0 >= d1``.  Returns (offset, value).
    """
    a0, a1, a2, a3, a4, a5 = _hermite_coefficients(f0, d0, c0, f1, d1, c1, h)
    tau, val = _argmax(a0, a1, a2, a3, a4, a5)
    return tau * h, val


@kernel
def hermite_bound(f0, d0, c0, f1, d1, c1, h):
    """An upper bound of the quintic Hermite of :func:`hermite_max` on [0, h]."""
    a0, a1, a2, a3, a4, a5 = _hermite_coefficients(f0, d0, c0, f1, d1, c1, h)
    return _bound(a0, a1, a2, a3, a4, a5)


#: a segment's maximum is searched for (bisection, :func:`hermite_max`) unless
#: the :func:`hermite_bound` of its interpolant lies below the running
#: maximum by more than this fraction of it (far more than the bound's
#: rounding, so that the search is left out only where it could not have
#: changed the maximum: the result is the same to the bit)
BOUND_MARGIN = 1e-12


@inline
def _segment_max(turned, f0, d0, c0, f1, d1, c1, t0, t1, best, t_best):
    """The running maximum (value, time) after the segment [t0, t1].

    ``turned``: the derivative changed sign from + to - inside, so the
    maximum may lie there (on the quintic Hermite); else only the end counts.
    Most such maxima are a vibration's, far below the running maximum (the
    wave's peak): :func:`hermite_bound` leaves their search out (at rtol
    3e-5 on the paper's chain the search was 12 % of a run).
    """
    if turned and t1 > t0:
        h = t1 - t0
        a0, a1, a2, a3, a4, a5 = _hermite_coefficients(f0, d0, c0, f1, d1, c1, h)  # (once)
        if _bound(a0, a1, a2, a3, a4, a5) >= best - BOUND_MARGIN * abs(best):
            tau, val = _argmax(a0, a1, a2, a3, a4, a5)
            if val > best:
                best, t_best = val, t0 + tau * h
    if f1 > best:
        best, t_best = f1, t1
    return best, t_best


@kernel(internal=True)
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
