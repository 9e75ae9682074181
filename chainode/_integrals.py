"""The time integrals of the ledgers, advanced at every step end of the CVODE loop.

The momentum ledger needs the impulses of the side walls and of the far-end
wall, the energy ledger with contact damping the damping work: integrals
over time, which CVODE (the SUNDIALS of the scikit-sundae wheel has no
quadratures; only CVODES has) does not carry.  They are advanced from step
end to step end with the modes of the step (modes change only at roots,
where a step ends), and evaluated inside the last step for output frames.
The values at the last two step ends live in the tracker's ``clock``
(``t_qa``, ``j_qa``, ... and ``t_qb``, ``j_qb``, ...) and, per contact, in
``tracker.damp``.
"""

from __future__ import annotations

import numpy as np

from ._compile import inline, kernel
from ._hybrid import rhs
from .physics import (
    at,
    contact_energy,
    contact_force,
    contact_stiffness,
    damping_force,
    end_overlap,
    in_contact,
)

__all__ = ["advance_integrals", "restart_integrals", "integrals_at", "damping_work_at",
           "end_wall_force",
           "END_A", "END_B", "END_F", "D_OVERLAP", "D_MARGIN", "D_POWER", "D_RATE", "D_SPEED",
           "SMOOTH_OVERLAP"]

#: ends of ``tracker.damp``: the last two step ends, and a frame's time inside
END_A, END_B, END_F = 0, 1, 2
#: fields of ``tracker.damp``: overlap, margin (unclipped total force), power,
#: its rate, overlap rate
D_OVERLAP, D_MARGIN, D_POWER, D_RATE, D_SPEED = range(5)


@inline
def end_wall_force(y, par):
    """The far-end wall's force on the last sphere and its rate (0 inside a window)."""
    n = y.size // 2
    if n == par.n and par.end_k > 0.0:
        d = end_overlap(y[2 * n - 2], par)
        return -contact_force(d, par.end_k), -contact_stiffness(d, par.end_k) * y[2 * n - 1]
    return 0.0, 0.0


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
def _step_work(a, b, i, c, k, h):
    """Damping work of contact ``i`` over a step of length ``h`` (see :func:`_damping_power`).

    ``a``, ``b``: the two ends' rows (``tr.damp[END_*]``); per end: overlap
    ``d``, margin ``g`` (> 0: the damping is not clipped), power ``p``, its
    rate ``dp``, overlap rate ``v``; ``c = 1.5 A Kn``.
    """
    da, ga, pa, dpa, va = a[D_OVERLAP, i], a[D_MARGIN, i], a[D_POWER, i], a[D_RATE, i], \
        a[D_SPEED, i]
    d, g, p, dp, v = b[D_OVERLAP, i], b[D_MARGIN, i], b[D_POWER, i], b[D_RATE, i], \
        b[D_SPEED, i]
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


@kernel(internal=True)
def _damping_ends(y, par, sp, hs, tr, e):
    """What the damping-work rule needs at the state ``y``, per contact, into ``tr.damp[e]``."""
    n = y.size // 2
    yp = tr.acc  # dy/dt of the interleaved state: accelerations at odd entries
    rhs(y, par, sp, hs, yp)
    out = tr.damp[e]
    for i in range(n - 1):
        d = y[2 * i] - y[2 * i + 2]
        dd = y[2 * i + 1] - y[2 * i + 3]
        k = at(sp.kn, i)
        c = 1.5 * par.damping * k
        p = 0.0
        dp = 0.0
        g = 1.0
        if in_contact(d):
            sq = np.sqrt(d)  # (the damping's own sqrt(d); the elastic force is the law's)
            fe = contact_force(d, k)
            g = fe + c * sq * dd  # the unclipped total force: the margin
            p = damping_force(d, dd, k, par.damping, fe) * dd
            if g > 0.0:
                dp = c * (0.5 * dd * dd * dd / sq + 2.0 * sq * dd * (yp[2 * i + 1] - yp[2 * i + 3]))
        out[D_OVERLAP, i] = d
        out[D_MARGIN, i] = g
        out[D_POWER, i] = p
        out[D_RATE, i] = dp
        out[D_SPEED, i] = dd


@kernel(internal=True)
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


@kernel(internal=True)
def damping_power(damp, y, par, sp, hs, tr, h):
    """:func:`_damping_power`; 0 where the chain has no damping.

    ``damp`` is ``tr.damp``, None for a chain without damping
    (:func:`chainode._observer.new_tracker`): numba then prunes the call,
    and none of the damping-work rule is compiled (about a tenth of the
    CVODE loop's compile time).
    """
    if damp is None:
        return 0.0
    return _damping_power(y, par, sp, hs, tr, h)


@kernel(internal=True)
def damping_work_at(damp, t, y, par, sp, hs, tr):
    """:func:`_damping_work_at`; 0 where the chain has no damping (see :func:`damping_power`)."""
    if damp is None:
        return 0.0
    return _damping_work_at(t, y, par, sp, hs, tr)


@kernel(internal=True)
def _damping_work_at(t, y, par, sp, hs, tr):
    """The damping work at ``t`` inside the last quadrature interval (state ``y`` there).

    The rule of :func:`_damping_power` from the interval's start to ``t``:
    the frames' ledger closes like the step ends'.
    """
    c = tr.clock[0]
    if t >= c.t_qb or c.t_qb <= c.t_qa:
        return c.w_qb
    _damping_ends(y, par, sp, hs, tr, END_F)
    return c.w_qa + _damping_work_k(tr, par, sp, END_F, y.size // 2 - 1, t - c.t_qa)


@kernel(internal=True)
def _damping_work_k(tr, par, sp, e, m, h):
    """Damping work of the first ``m`` contacts from END_A to end ``e``, ``h`` later."""
    a = tr.damp[END_A]
    b = tr.damp[e]
    w = 0.0
    for i in range(m):
        k = at(sp.kn, i)
        w += _step_work(a, b, i, 1.5 * par.damping * k, k, h)
    return w


@inline
def advance_integrals(t, y, par, sp, hs, tr, f, df):
    """Advance the time integrals to the step end ``t`` (with the modes of the step).

    ``f``, ``df``: the side walls' force there and its rate (the caller has
    them from its own pass over the walls).  The impulses by the trapezoid
    with end corrections ``h^2 / 12 (F'_a - F'_b)``: exact for a cubic, and
    the wall force is smooth inside a step; the damping work by
    :func:`_damping_power`.  (Inlined, and the impulses in a kernel that
    takes the clock alone: a call that passes the tracker's dozen arrays
    measured ~15 % of a loose-tolerance CVODE step.)
    """
    fe, dfe = end_wall_force(y, par)
    h = _advance_impulses(tr.clock, t, f, df, fe, dfe)
    if par.damping > 0.0:
        tr.clock[0].w_qb += damping_power(tr.damp, y, par, sp, hs, tr, h)


@kernel(internal=True)
def _advance_impulses(clock, t, f, df, fe, dfe):
    """The impulses to ``t`` (the forces and rates there); returns the step."""
    c = clock[0]
    h = t - c.t_qb
    c.t_qa, c.f_qa, c.df_qa, c.j_qa, c.w_qa = c.t_qb, c.f_qb, c.df_qb, c.j_qb, c.w_qb
    c.fe_qa, c.dfe_qa, c.je_qa = c.fe_qb, c.dfe_qb, c.je_qb
    c.j_qb += _hermite_area(c.f_qb, c.df_qb, f, df, h, 1.0)
    c.je_qb += _hermite_area(c.fe_qb, c.dfe_qb, fe, dfe, h, 1.0)
    c.t_qb, c.f_qb, c.df_qb, c.fe_qb, c.dfe_qb = t, f, df, fe, dfe
    return h


@kernel(internal=True)
def restart_integrals(t, y, par, sp, hs, tr, f, df):
    """At ``t`` the modes changed: the integrands start again from their new values."""
    c = tr.clock[0]
    c.f_qb, c.df_qb = f, df
    c.fe_qb, c.dfe_qb = end_wall_force(y, par)
    c.t_qb = t
    if par.damping > 0.0:
        damping_power(tr.damp, y, par, sp, hs, tr, 0.0)


@kernel(internal=True)
def integrals_at(t, tr):
    """(side-wall impulse, far-end impulse) at ``t`` in the last interval.

    On the cubic Hermite of the force through both ends (the rule of
    :func:`advance_integrals`).  (The frames' damping work: :func:`damping_work_at`.)
    """
    c = tr.clock[0]
    h = c.t_qb - c.t_qa
    if h <= 0.0 or t >= c.t_qb:
        return c.j_qb, c.je_qb
    s = (t - c.t_qa) / h
    return (c.j_qa + _hermite_area(c.f_qa, c.df_qa, c.f_qb, c.df_qb, h, s),
            c.je_qa + _hermite_area(c.fe_qa, c.dfe_qa, c.fe_qb, c.dfe_qb, h, s))
