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
    contact_force,
    contact_stiffness,
    damping_force,
    end_overlap,
    in_contact,
    kinetic_energy,
    ledger_residual,
    open_slip_work,
    shear,
    shear_energy,
    wall_force,
    wall_stiffness,
)

__all__ = ["PeakTracker", "Sample", "CLOCK", "SAMPLE_FRACTION", "new_tracker",
           "observe_step_end", "close_segment", "open_segment", "hermite_max",
           "quadrature_step", "integrals_at", "damping_work_at"]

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
    ("max_p_residual", "f8"),  # running maximum of |momentum ledger residual|
    # the time integrals, at the last two quadrature points (a: before, b: now)
    # of the side walls' force (f, df, j), the far-end wall's (fe, dfe, je) and the damping
    ("t_qa", "f8"), ("f_qa", "f8"), ("df_qa", "f8"), ("j_qa", "f8"), ("w_qa", "f8"),
    ("fe_qa", "f8"), ("dfe_qa", "f8"), ("je_qa", "f8"),
    ("t_qb", "f8"), ("f_qb", "f8"), ("df_qb", "f8"), ("j_qb", "f8"), ("w_qb", "f8"),
    ("fe_qb", "f8"), ("dfe_qb", "f8"), ("je_qb", "f8"),
])

#: The peak tracker: its clock, two sample buffers, the running maxima, and
#: per contact what the damping-work rule needs at the last two quadrature
#: points (``damp[e, f, i]``: end ``e`` (:data:`END_A`, :data:`END_B`, or a
#: frame's time inside, :data:`END_F`), field
#: ``f`` (:data:`D_OVERLAP` ...), contact ``i``; ``acc``: scratch accelerations).
END_A, END_B, END_F = 0, 1, 2
D_OVERLAP, D_MARGIN, D_POWER, D_RATE, D_SPEED = range(5)
PeakTracker = namedtuple("PeakTracker", ["clock", "a", "b", "vmax", "tvmax", "dmax", "tdmax",
                                         "acc", "damp"])


def new_tracker(n: int, sample_dt: float) -> PeakTracker:
    """A tracker for ``n`` spheres with no maxima yet."""
    clock = np.zeros(1, CLOCK)
    clock[0]["sample_dt"] = sample_dt
    return PeakTracker(clock, Sample(*np.zeros((6, n))), Sample(*np.zeros((6, n))),
                       np.full(n, -np.inf), np.zeros(n), np.full(n, -np.inf), np.zeros(n),
                       np.zeros(n), np.zeros((3, 5, n)))


@kernel
def fill_sample(y, par, sp, hs, tr, smp):
    """Fill ``smp`` (:data:`Sample`) from the interleaved state; returns |ledger residual|.

    (With damping, the jerk holds the elastic part only: peaks are then
    interpolated with a less accurate third derivative.)
    """
    n = y.size // 2
    w0 = par.first_wall
    damp = par.damping
    mode, anchor, slip_start, closed = hs.mode, hs.anchor, hs.slip_start, hs.closed_work
    ke = he = se = work = 0.0
    carry_a = 0.0  # contribution of the contact behind sphere i, per unit stiffness
    carry_j = 0.0
    a_prev = 0.0
    for i in range(n):
        x = y[2 * i]
        v = y[2 * i + 1]
        a = sp[i].kb * carry_a
        jk = sp[i].kb * carry_j
        carry_a = 0.0
        carry_j = 0.0
        if i < n - 1:
            d = x - y[2 * i + 2]
            dd = v - y[2 * i + 3]
            smp.d[i] = d
            smp.d_rate[i] = dd
            if in_contact(d):
                fc, ec = contact(d, 1.0)
                if damp > 0.0:
                    fc += damping_force(d, dd, 1.0, damp, fc)
                df = contact_stiffness(d, 1.0) * dd
                a -= sp[i].kf * fc
                jk -= sp[i].kf * df
                carry_a = fc
                carry_j = df
                he += sp[i].kn * ec
        if i >= w0:
            m = mode[i]
            a += wall_force(x, m, anchor[i], sp[i].wall_km, sp[i].wall_fm)
            jk -= wall_stiffness(m, sp[i].wall_km) * v
            se += shear_energy(shear(x, m, anchor[i], sp[i].s_max), sp[i].wall_k)
            work += open_slip_work(x, m, slip_start[i], sp[i].wall_f) + closed[i]
        if n == par.n and i == n - 1 and par.end_k > 0.0:
            de = end_overlap(x, par)
            fe, ee = contact(de, par.end_k)
            a -= fe * sp[i].inv_m
            jk -= contact_stiffness(de, par.end_k) * v * sp[i].inv_m
            he += ee
        if i == 1 and n == par.n:
            a += par.load * sp[i].inv_m
        smp.v[i] = v
        smp.a[i] = a
        smp.jerk[i] = jk
        if i > 0:
            smp.d_accel[i - 1] = a_prev - a
        a_prev = a
        ke += kinetic_energy(v, sp[i].mass)
    c = tr.clock[0]
    lw = par.load * (y[2] - par.load_x0) if n == par.n else 0.0
    return abs(ledger_residual(ke + he + se + work + c.w_qb, lw, par))


@kernel(fastmath={"reassoc", "nsz"})
def _moving_energy(y, par, sp):
    """Kinetic plus Hertz energy (far-end wall included) and momentum of the interleaved state."""
    n = y.size // 2
    ke = 0.0
    p = 0.0
    for i in range(n):
        v = y[2 * i + 1]
        ke += kinetic_energy(v, sp[i].mass)
        p += sp[i].mass * v
    he = 0.0
    for k in range(n - 1):
        he += contact_energy(y[2 * k] - y[2 * k + 2], sp[k].kn)
    if n == par.n:
        he += contact_energy(end_overlap(y[2 * n - 2], par), par.end_k)
    return ke + he, p


@kernel(fastmath={"reassoc", "nsz"})
def _wall_energy(y, par, sp, hs):
    """Wall shear energy plus friction work (closed and under way).

    (Reassociated sums, as in :func:`_moving_energy`: they vectorise; the
    residual changes in its last bits only.)
    """
    se = 0.0
    work = 0.0
    mode, anchor, slip_start, closed = hs.mode, hs.anchor, hs.slip_start, hs.closed_work
    for i in range(par.first_wall, y.size // 2):
        x = y[2 * i]
        m = mode[i]
        se += shear_energy(shear(x, m, anchor[i], sp[i].s_max), sp[i].wall_k)
        work += open_slip_work(x, m, slip_start[i], sp[i].wall_f) + closed[i]
    return se + work


@kernel(fastmath={"reassoc", "nsz"})
def _external(y, par, sp, hs):
    """Force of the side walls on the active spheres, of the far-end wall, and their rates."""
    n = y.size // 2
    f = 0.0
    df = 0.0
    mode, anchor = hs.mode, hs.anchor
    for i in range(par.first_wall, n):
        f += wall_force(y[2 * i], mode[i], anchor[i], sp[i].wall_k, sp[i].wall_f)
        df -= wall_stiffness(mode[i], sp[i].wall_k) * y[2 * i + 1]
    fe = 0.0
    dfe = 0.0
    if n == par.n and par.end_k > 0.0:
        d = end_overlap(y[2 * n - 2], par)
        fe = -contact_force(d, par.end_k)
        dfe = -contact_stiffness(d, par.end_k) * y[2 * n - 1]
    return f, df, fe, dfe


@inline
def _hermite_area(fa, dfa, fb, dfb, h, s):
    """Integral over ``[0, s h]`` of the cubic Hermite through (fa, dfa) at 0 and (fb, dfb) at h."""
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    return h * (fa * (s - s3 + 0.5 * s4) + h * dfa * (0.5 * s2 - 2.0 * s3 / 3.0 + 0.25 * s4)
                + fb * (s3 - 0.5 * s4) + h * dfb * (-s3 / 3.0 + 0.25 * s4))


@inline
def _sqrt_product(da, db, qa, qb, h):
    """``int_0^h sqrt(d) q dt`` for ``d`` and ``q`` linear in t between the ends.

    Where ``da <= 0`` the contact closes inside the step (at ``d = 0``) and
    the integral starts there: exact for the ``sqrt(t - t0)`` onset of the
    damping power, which a trapezoid misses by a quarter of its first step.
    """
    if abs(db - da) <= 1e-9 * max(abs(da), abs(db)):
        return 0.5 * h * (np.sqrt(max(da, 0.0)) * qa + np.sqrt(max(db, 0.0)) * qb)
    slope = (qb - qa) / (db - da)
    u0 = max(da, 0.0)
    i1 = (2.0 / 3.0) * (db * np.sqrt(db) - u0 * np.sqrt(u0))
    i2 = 0.4 * (db * db * np.sqrt(db) - u0 * u0 * np.sqrt(u0))
    return h / (db - da) * ((qa - slope * da) * i1 + slope * i2)


#: the end-corrected trapezoid is used where the overlap changes by less than
#: this fraction of itself within the step at both ends (sqrt(d) is then
#: smooth over the step); elsewhere the product rule
SMOOTH_OVERLAP = 0.1


@inline
def _step_work(da, ga, pa, dpa, va, d, g, p, dp, v, c, k, h):
    """Damping work of one contact over a step of length ``h`` (see :func:`_damping_power`).

    Per end: overlap ``d``, margin ``g`` (> 0: the damping is not clipped),
    power ``p``, its rate ``dp``, overlap rate ``v``; ``c = 1.5 A Kn``.
    """
    if da <= 0.0 and d <= 0.0:
        return 0.0  # open throughout
    clip_a = da > 0.0 and ga <= 0.0
    clip_b = d > 0.0 and g <= 0.0
    if (clip_a or da <= 0.0) and (clip_b or d <= 0.0):
        # clipped (the total force is zero): P = -fe d' = -dE/dt, exactly
        return contact_energy(da, k) - contact_energy(d, k)
    qa = c * va * va
    q = c * v * v
    if clip_a != clip_b:  # the clipping begins or ends inside: split where g = 0
        s = ga / (ga - g)
        dm = da + s * (d - da)
        qm = qa + s * (q - qa)
        if clip_b:  # unclipped, then clipped
            return _sqrt_product(da, dm, qa, qm, s * h) + contact_energy(dm, k) \
                - contact_energy(d, k)
        return contact_energy(da, k) - contact_energy(dm, k) + \
            _sqrt_product(dm, d, qm, q, (1.0 - s) * h)
    if d <= 0.0:
        return 0.5 * h * (pa + p)  # opened unclipped (a damping too weak to clip)
    if da > 0.0 and h * abs(va) <= SMOOTH_OVERLAP * da and h * abs(v) <= SMOOTH_OVERLAP * d:
        return 0.5 * h * (pa + p) + h * h / 12.0 * (dpa - dp)  # the end-corrected trapezoid
    return _sqrt_product(da, d, qa, q, h)  # near the closing, P ~ sqrt(t - t0)


@kernel
def _damping_ends(y, par, sp, hs, tr, e):
    """What the damping-work rule needs at the state ``y``, per contact, into ``tr.damp[e]``."""
    n = y.size // 2
    a = tr.acc
    carry = 0.0
    for i in range(n):  # accelerations (the rhs)
        acc = sp[i].kb * carry
        carry = 0.0
        if i < n - 1:
            d = y[2 * i] - y[2 * i + 2]
            if in_contact(d):
                f = contact_force(d, 1.0)
                f += damping_force(d, y[2 * i + 1] - y[2 * i + 3], 1.0, par.damping, f)
                acc -= sp[i].kf * f
                carry = f
        if i >= par.first_wall:
            acc += wall_force(y[2 * i], hs.mode[i], hs.anchor[i], sp[i].wall_km, sp[i].wall_fm)
        a[i] = acc
    if n == par.n:
        if par.end_k > 0.0:
            a[n - 1] -= contact_force(end_overlap(y[2 * n - 2], par), par.end_k) * sp[n - 1].inv_m
        a[1] += par.load * sp[1].inv_m
    out = tr.damp[e]
    for i in range(n - 1):
        d = y[2 * i] - y[2 * i + 2]
        dd = y[2 * i + 1] - y[2 * i + 3]
        k = sp[i].kn
        c = 1.5 * par.damping * k
        p = 0.0
        dp = 0.0
        g = 1.0
        if in_contact(d):
            sq = np.sqrt(d)
            fe = k * d * sq
            g = fe + c * sq * dd  # the unclipped total force: the margin
            p = damping_force(d, dd, k, par.damping, fe) * dd
            if g > 0.0:
                dp = c * (0.5 * dd * dd * dd / sq + 2.0 * sq * dd * (a[i] - a[i + 1]))
        out[D_OVERLAP, i] = d
        out[D_MARGIN, i] = g
        out[D_POWER, i] = p
        out[D_RATE, i] = dp
        out[D_SPEED, i] = dd


@kernel
def _damping_power(y, par, sp, hs, tr, h):
    """Damping work over the last ``h``; the new end's values kept in ``tr.damp``.

    Unclipped, the power is ``P = f_d d' = sqrt(d) q`` (``q = 1.5 A Kn
    d'^2``): where it is smooth over the step the trapezoid with its end
    correction ``h^2 / 12 (P'_a - P'_b)`` (exact for cubics; the rate from
    the accelerations), elsewhere (near the contact's closing ``P ~ sqrt(t -
    t0)``, ``P'`` unbounded) the product rule :func:`_sqrt_product`, exact
    for the onset.  Smooth: the overlap changes by less than
    :data:`SMOOTH_OVERLAP` of itself within the step.  Clipped (the
    total force zero, the contact about to open) ``P = -fe d'`` is the
    elastic energy's decrease, taken exactly; a step where the clipping
    begins is split where the margin ``g = f_e + f_d`` crosses zero (linear
    interpolation).  ``h = 0`` only sets the values.
    """
    m = y.size // 2 - 1
    for f in range(5):  # element loops: kernels allocate nothing
        for i in range(m):
            tr.damp[END_A, f, i] = tr.damp[END_B, f, i]
    _damping_ends(y, par, sp, hs, tr, END_B)
    if h <= 0.0:
        return 0.0
    return _damping_work_k(tr, par, sp, END_B, m, h)


@kernel
def damping_work_at(t, y, par, sp, hs, tr):
    """The damping work at ``t`` inside the last quadrature interval (state ``y`` there).

    The rule of :func:`_damping_power` from the interval's start to ``t``:
    the frames' ledger closes like the step ends'.
    """
    c = tr.clock[0]
    if t >= c.t_qb or c.t_qb <= c.t_qa:
        return c.w_qb
    _damping_ends(y, par, sp, hs, tr, END_F)
    return c.w_qa + _damping_work_k(tr, par, sp, END_F, y.size // 2 - 1, t - c.t_qa)


@kernel
def _damping_work_k(tr, par, sp, e, m, h):
    """Damping work of the first ``m`` contacts from END_A to end ``e``, ``h`` later."""
    a = tr.damp[END_A]
    b = tr.damp[e]
    w = 0.0
    for i in range(m):
        k = sp[i].kn
        w += _step_work(a[D_OVERLAP, i], a[D_MARGIN, i], a[D_POWER, i], a[D_RATE, i],
                        a[D_SPEED, i], b[D_OVERLAP, i], b[D_MARGIN, i], b[D_POWER, i],
                        b[D_RATE, i], b[D_SPEED, i], 1.5 * par.damping * k, k, h)
    return w


@kernel
def quadrature_step(t, y, par, sp, hs, tr):
    """Advance the time integrals to ``t`` (after a step, with the modes of the step).

    The impulses of the side walls and of the far-end wall (the momentum
    ledger) by the trapezoid with end corrections ``h^2 / 12 (F'_a - F'_b)``:
    exact for a cubic, and the wall force is smooth inside a step (modes
    change only at roots, where a step ends); the damping work by
    :func:`_damping_power`.
    """
    c = tr.clock[0]
    h = t - c.t_qb
    f, df, fe, dfe = _external(y, par, sp, hs)
    c.t_qa, c.f_qa, c.df_qa, c.j_qa, c.w_qa = c.t_qb, c.f_qb, c.df_qb, c.j_qb, c.w_qb
    c.fe_qa, c.dfe_qa, c.je_qa = c.fe_qb, c.dfe_qb, c.je_qb
    c.j_qb += _hermite_area(c.f_qb, c.df_qb, f, df, h, 1.0)
    c.je_qb += _hermite_area(c.fe_qb, c.dfe_qb, fe, dfe, h, 1.0)
    if par.damping > 0.0:
        c.w_qb += _damping_power(y, par, sp, hs, tr, h)
    c.t_qb, c.f_qb, c.df_qb, c.fe_qb, c.dfe_qb = t, f, df, fe, dfe


@kernel
def restart_quadrature(t, y, par, sp, hs, tr):
    """At ``t`` the modes changed: the integrands start again from their new values."""
    c = tr.clock[0]
    c.f_qb, c.df_qb, c.fe_qb, c.dfe_qb = _external(y, par, sp, hs)
    c.t_qb = t
    if par.damping > 0.0:
        _damping_power(y, par, sp, hs, tr, 0.0)


@kernel
def integrals_at(t, tr):
    """(side-wall impulse, far-end impulse, damping work) at ``t`` in the last interval.

    The impulses on the cubic Hermite of the force through both ends (the
    rule of :func:`quadrature_step`); the damping work interpolated linearly.
    """
    c = tr.clock[0]
    h = c.t_qb - c.t_qa
    if h <= 0.0 or t >= c.t_qb:
        return c.j_qb, c.je_qb, c.w_qb
    s = (t - c.t_qa) / h
    return (c.j_qa + _hermite_area(c.f_qa, c.df_qa, c.f_qb, c.df_qb, h, s),
            c.je_qa + _hermite_area(c.fe_qa, c.dfe_qa, c.fe_qb, c.dfe_qb, h, s),
            c.w_qa + s * (c.w_qb - c.w_qa))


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
    """After an accepted step: the ledgers' residuals and, when due, a peak sample."""
    c = tr.clock[0]
    if c.has_pending == 0 or t - c.t_pending >= c.sample_dt:
        _take_sample(t, y, par, sp, hs, tr)
    else:
        e, p = _moving_energy(y, par, sp)
        lw = par.load * (y[2] - par.load_x0) if y.size == 2 * par.n else 0.0
        _note_residual(tr, abs(ledger_residual(e + _wall_energy(y, par, sp, hs) + c.w_qb, lw,
                                               par)))
        _note_momentum(tr, p, par)


@inline
def _note_momentum(tr, p, par):
    c = tr.clock[0]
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
    _note_residual(tr, fill_sample(y, par, sp, hs, tr, pend))
    _note_momentum(tr, _moving_energy(y, par, sp)[1], par)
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
    """End the current segment exactly at ``t`` (a root, or the end of the run)."""
    c = tr.clock[0]
    if c.has_pending and c.t_pending < t:
        _shift(tr, y.size // 2)
    prev, pend = _buffers(tr)
    _note_residual(tr, fill_sample(y, par, sp, hs, tr, pend))
    _note_momentum(tr, _moving_energy(y, par, sp)[1], par)
    c.t_pending = t
    commit(c.t_prev, t, prev, pend, tr, y.size // 2)
    c.has_pending = 0


@kernel
def open_segment(t, y, par, sp, hs, tr):
    """Start a new segment at ``t`` with the current modes."""
    prev, _ = _buffers(tr)
    c = tr.clock[0]
    restart_quadrature(t, y, par, sp, hs, tr)
    _note_residual(tr, fill_sample(y, par, sp, hs, tr, prev))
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
