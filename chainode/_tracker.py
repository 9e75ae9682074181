"""Compiled bookkeeping for CVODE: guards, peaks, maxima and the ledger.

CVODE evaluates the root functions once at the end of every accepted step (and
at interior points while it locates a root).  :func:`ws_guards` is that root
function: besides the switching guards it evaluates the ledger residual at
every new step end and, once at least ``T_SDT`` (by default
:data:`SAMPLE_FRACTION` of the contact time) has passed since the last
sample, takes a new *pending* sample and *commits* the segment between the
previous and the old pending one: velocity and overlap maxima inside it are
found on the quintic Hermite interpolant built from value, first and second
derivative at both ends (acceleration and jerk are exact functions of the
state), so peaks are resolved between samples, not on the output grid.  At a
root return (:func:`ws_close`) a pending sample before the root is committed
first, and one past it (taken at the end of the step in which the root lies)
is replaced by the root point.

Everything lives in one float64 *workspace* array so that a compiled C
callback receives it as a single pointer; :func:`views` splits it.

All CVODE-side compiled code (right-hand side, Jacobian, guards, tracker and
the C callbacks of :mod:`chainode._capi`) sits in this one module on purpose:
numba's on-disk cache is invalidated only when the defining file changes, so
callbacks and the kernels they inline must share a file (the vector kernels
of :mod:`chainode._nvector` share nothing with it).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from .physics import N_PARAMS, P_E0, P_F2, P_GH, P_K2, P_KN, P_M, P_SMAX, P_W0


@njit(cache=True)
def rhs_interleaved(y, mode, anchor, p, yp):
    """CVODE right-hand side on the interleaved state [x_i, v_i].

    Wall force per walled sphere: ``-2 k_t (x_i - anchor_i)`` in stick,
    ``-+2 mu F_y`` in slip+/slip-.  One pass over the spheres.
    """
    n = y.size // 2
    kn_m = p[P_KN] / p[P_M]
    k2m = p[P_K2] / p[P_M]
    f2m = p[P_F2] / p[P_M]
    w0 = int(p[P_W0])
    carry = 0.0  # force of the contact behind sphere i, per unit mass
    for i in range(n):
        x = y[2 * i]
        a = carry
        carry = 0.0
        if i < n - 1:
            d = x - y[2 * i + 2]
            if d > 0.0:
                f = kn_m * d * math.sqrt(d)
                a -= f
                carry = f
        if i >= w0:
            m = mode[i]
            if m == 0:
                a -= k2m * (x - anchor[i])
            else:
                a -= m * f2m
        yp[2 * i] = y[2 * i + 1]
        yp[2 * i + 1] = a


@njit(cache=True)
def jac_band_interleaved(y, mode, anchor, p, jj):
    """Analytic Jacobian of :func:`rhs_interleaved` (within lband 3, uband 1)."""
    n = y.size // 2
    kn = p[P_KN]
    k2 = p[P_K2]
    inv_m = 1.0 / p[P_M]
    w0 = int(p[P_W0])
    for i in range(n):
        r = 2 * i
        jj[r, r + 1] = 1.0
        jj[r + 1, r] = 0.0
        if i > 0:
            jj[r + 1, r - 2] = 0.0
        if i < n - 1:
            jj[r + 1, r + 2] = 0.0
    for i in range(n - 1):
        d = y[2 * i] - y[2 * i + 2]
        if d > 0.0:
            g = 1.5 * kn * math.sqrt(d) * inv_m
            a, b = 2 * i, 2 * i + 2
            jj[a + 1, a] -= g
            jj[a + 1, b] += g
            jj[b + 1, a] += g
            jj[b + 1, b] -= g
    for i in range(w0, n):
        if mode[i] == 0:
            jj[2 * i + 1, 2 * i] -= k2 * inv_m


#: the active window grows when a sphere EDGE_LAG before its end moves by more
#: than EDGE_X.  Hertz coupling makes the precursor ahead of a wave decay
#: super-exponentially (x_{j+1} ~ 50 x_j^1.5 here), so the spheres left out
#: then move by less than ~1e-100 m.
EDGE_X = 1e-30
EDGE_LAG = 4


@njit(cache=True)
def last_moving(y):
    """Index of the last sphere displaced by more than EDGE_X (0 if none)."""
    for i in range(y.size // 2 - 1, -1, -1):
        if abs(y[2 * i]) > EDGE_X:
            return i
    return 0


#: default interval of the peak-tracking samples, as a fraction of the contact
#: time.  The quintic Hermite through two samples ``h`` apart misses a pulse
#: of angular frequency ``omega`` by at most ``(h omega)^6 / (720 * 64)`` of
#: its amplitude: for ``h = T_c / 100`` and ``omega = 2 pi / T_c`` that is
#: ~1e-12, below every CVODE tolerance used here.  Steps longer than this are
#: sampled at every step end.
SAMPLE_FRACTION = 1.0 / 100.0

# scalar slots of the tracker array ``ts``: times of the previous and the
# pending sample, whether there is a pending one, counters, the running
# residual maximum, which buffer is current, the last step end seen and the
# sampling interval
T_PREV, T_PEND, HAS_PEND, MAX_RES, T_CUR, T_LAST, N_ENDS, T_SDT = range(8)
N_TS = 8


@njit(cache=True)
def _hermite_max(f0, d0, c0, f1, d1, c1, h):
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


@njit(cache=True)
def set_point(t, y, mode, anchor, p, pt, xstart, wsph, ts, slot):
    """Fill sample ``pt`` (rows: v, a, jerk, overlap, its rate, its 2nd derivative).

    One pass over the spheres (this runs at every step); also updates the
    running maximum of the ledger residual.
    """
    n = y.size // 2
    kn = p[P_KN]
    inv_m = 1.0 / p[P_M]
    k2m = p[P_K2] * inv_m
    f2 = p[P_F2]
    f2m = f2 * inv_m
    smax = p[P_SMAX]
    w0 = int(p[P_W0])
    ke = 0.0
    he = 0.0
    se = 0.0
    work = 0.0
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
            pt[3, i] = d
            pt[4, i] = dd
            if d > 0.0:
                sq = math.sqrt(d)
                f = kn * d * sq * inv_m
                df = 1.5 * kn * sq * inv_m * dd
                a -= f
                jk -= df
                carry_a = f
                carry_j = df
                he += d * d * sq
        if i >= w0:
            m = mode[i]
            if m == 0:
                s = x - anchor[i]
                a -= k2m * s
                jk -= k2m * v
            else:
                s = m * smax
                a -= m * f2m
                work += f2 * m * (x - xstart[i])
            se += s * s
            work += wsph[i]
        pt[0, i] = v
        pt[1, i] = a
        pt[2, i] = jk
        if i > 0:
            pt[5, i - 1] = a_prev - a
        a_prev = a
        ke += v * v
    ts[slot] = t
    e0 = p[P_E0]
    res = abs((0.5 * p[P_M] * ke + 0.4 * kn * he + 0.5 * p[P_K2] * se + work - e0) / e0)
    if res > ts[MAX_RES]:
        ts[MAX_RES] = res


@njit(cache=True)
def _guards_and_wall_energy(y, mode, anchor, p, xstart, wsph, g):
    """The stick/slip guards into ``g``, and the shear energy plus friction work.

    One pass: the guards read the same displacements as the wall's share of
    the ledger (the residual at every step end is :func:`_moving_energy` plus
    this, against E0; at root-finding points the sums go unused).
    """
    gh = p[P_GH]
    smax = p[P_SMAX]
    f2 = p[P_F2]
    se = 0.0
    work = 0.0
    for i in range(1, y.size // 2):
        g[i - 1] = guard(i, y, mode, anchor, gh)
        m = mode[i]
        x = y[2 * i]
        if m == 0.0:
            s = x - anchor[i]
        else:
            s = m * smax
            work += f2 * m * (x - xstart[i])
        se += s * s
        work += wsph[i]
    return 0.5 * p[P_K2] * se + work


@njit(cache=True, fastmath={"reassoc", "nsz"})
def _moving_energy(y, p):
    """Kinetic plus Hertz energy of state ``y``."""
    n = y.size // 2
    ke = 0.0
    for i in range(n):
        v = y[2 * i + 1]
        ke += v * v
    he = 0.0
    for k in range(n - 1):
        d = max(y[2 * k] - y[2 * k + 2], 0.0)
        he += d * d * math.sqrt(d)
    return 0.5 * p[P_M] * ke + 0.4 * p[P_KN] * he


@njit(cache=True)
def commit(ts, prev, pend, vmax, tvmax, dmax, tdmax, n):
    """Update the maxima of the first ``n`` spheres with the segment between the samples."""
    t0 = ts[T_PREV]
    t1 = ts[T_PEND]
    h = t1 - t0
    for i in range(n):
        # a strict sign change: an acceleration that drops to exactly 0 is a
        # free sphere (all its contacts open, no wall force) whose velocity
        # has levelled off, a maximum at the segment's end; the interpolant
        # across the contact's opening (where a ~ (t0 - t)^1.5) would overshoot
        if prev[1, i] > 0.0 and pend[1, i] < 0.0 and h > 0.0:
            off, val = _hermite_max(prev[0, i], prev[1, i], prev[2, i],
                                    pend[0, i], pend[1, i], pend[2, i], h)
            if val > vmax[i]:
                vmax[i] = val
                tvmax[i] = t0 + off
        if pend[0, i] > vmax[i]:
            vmax[i] = pend[0, i]
            tvmax[i] = t1
    for i in range(n - 1):
        if prev[4, i] > 0.0 and pend[4, i] <= 0.0 and h > 0.0 and pend[3, i] > 0.0:
            off, val = _hermite_max(prev[3, i], prev[4, i], prev[5, i],
                                    pend[3, i], pend[4, i], pend[5, i], h)
            if val > dmax[i]:
                dmax[i] = val
                tdmax[i] = t0 + off
        if pend[3, i] > dmax[i]:
            dmax[i] = pend[3, i]
            tdmax[i] = t1


# ---------------------------------------------------------------- workspace
# Layout for n spheres:
#   [0, N_PARAMS)   parameters (physics.pack_params)
#   n               mode (0 stick, +1 slip+, -1 slip-), as floats
#   n               anchor (stick: s = x - anchor)
#   N_TS            tracker scalars (T_PREV, T_PEND, ...)
#   6 n, 6 n        the two sample buffers (previous / pending, see T_CUR)
#   n, n, n, n      vmax, tvmax, dmax, tdmax (d* use the first n - 1)
#   n, n            xstart (where the current slip began), wsph (closed
#                   friction work per sphere)
#   2               n, spare


def workspace_size(n):
    """Length of the workspace array for ``n`` spheres."""
    return N_PARAMS + 2 * n + N_TS + 12 * n + 6 * n + 2


@njit(cache=True)
def views(w):
    """Split the workspace into its named arrays (views, no copies)."""
    n = int(w[w.size - 2])
    o = N_PARAMS
    p = w[:o]
    mode = w[o:o + n]
    anchor = w[o + n:o + 2 * n]
    o += 2 * n
    ts = w[o:o + N_TS]
    o += N_TS
    buf_a = w[o:o + 6 * n].reshape((6, n))
    o += 6 * n
    buf_b = w[o:o + 6 * n].reshape((6, n))
    o += 6 * n
    # double buffer: ts[T_CUR] says which of the two holds the previous sample
    prev, pend = (buf_a, buf_b) if ts[T_CUR] == 0.0 else (buf_b, buf_a)
    vmax = w[o:o + n]
    tvmax = w[o + n:o + 2 * n]
    dmax = w[o + 2 * n:o + 3 * n - 1]
    tdmax = w[o + 3 * n:o + 4 * n - 1]
    o += 4 * n
    xstart = w[o:o + n]
    wsph = w[o + n:o + 2 * n]
    return p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph


@njit(cache=True)
def n_total(w):
    """Number of spheres of the whole chain."""
    return int(w[w.size - 2])


@njit(cache=True)
def ws_rhs(y, w, yp):
    """Right-hand side reading modes, anchors and parameters from the workspace."""
    n = int(w[w.size - 2])
    o = N_PARAMS
    rhs_interleaved(y, w[o:o + n], w[o + n:o + 2 * n], w[:o], yp)


@njit(cache=True)
def ws_jac(y, w, jj):
    """Band Jacobian reading modes, anchors and parameters from the workspace."""
    n = int(w[w.size - 2])
    o = N_PARAMS
    jac_band_interleaved(y, w[o:o + n], w[o + n:o + 2 * n], w[:o], jj)


@njit(cache=True)
def guard(i, y, mode, anchor, gh):
    """Switching function of walled sphere ``i``, positive while its mode holds.

    Stick: ``s_max (1 + GUARD_BAND) - |x - anchor|`` (``gh`` is the banded
    cap); slip+: ``v``; slip-: ``-v``.
    """
    m = mode[i]
    if m == 0:
        return gh - abs(y[2 * i] - anchor[i])
    return m * y[2 * i + 1]


@njit(cache=True)
def ws_guards(t, y, w, g):
    """CVODE root function: guards into ``g`` and, at a new step end, a sample.

    ``y`` holds the active spheres only (see :mod:`chainode.cvode`).
    ``g[k]`` is the stick/slip guard of sphere ``k + 1`` (one constant guard
    when the chain is frictionless, which keeps the per-step callback); when
    the active window is shorter than the chain, the last guard is the edge
    guard ``EDGE_X - |x|`` of the sphere ``EDGE_LAG`` before the window's end.
    """
    nt = int(w[w.size - 2])
    n = y.size // 2
    o = N_PARAMS
    # plain slices here; the full views only when a sample is due (this runs
    # at every step end and at every root-finding point)
    mode = w[o:o + nt]
    anchor = w[o + nt:o + 2 * nt]
    ts = w[o + 2 * nt:o + 2 * nt + N_TS]
    new_end = t > ts[T_LAST]  # a new step end (root finding looks inside the last step)
    frictional = int(w[P_W0]) < nt
    wall = 0.0
    if not frictional:
        g[0] = 1.0
        ne = 1
    else:
        ne = n - 1
        o_x = o + 2 * nt + N_TS + 16 * nt  # xstart, then wsph (see views)
        wall = _guards_and_wall_energy(y, mode, anchor, w[:o], w[o_x:o_x + nt],
                                       w[o_x + nt:o_x + 2 * nt], g)
    if g.size > ne:
        g[ne] = EDGE_X - abs(y[2 * (n - EDGE_LAG)])
    if new_end:
        ts[T_LAST] = t
        ts[N_ENDS] += 1.0
        res = abs((_moving_energy(y, w[:o]) + wall - w[P_E0]) / w[P_E0])
        if res > ts[MAX_RES]:
            ts[MAX_RES] = res
        if ts[HAS_PEND] == 0.0 or t - ts[T_PEND] >= ts[T_SDT]:
            _sample(t, y, w)


@njit(cache=True)
def _sample(t, y, w):
    """Take a sample at ``t`` (committing the pending segment, if any)."""
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = views(w)
    if ts[HAS_PEND] > 0.0:
        _shift(ts, prev, pend, vmax, tvmax, dmax, tdmax, y.size // 2)
        prev, pend = pend, prev
    set_point(t, y, mode, anchor, p, pend, xstart, wsph, ts, T_PEND)
    ts[HAS_PEND] = 1.0


@njit(cache=True)
def _shift(ts, prev, pend, vmax, tvmax, dmax, tdmax, n):
    """Commit the pending segment; the pending sample becomes the previous one."""
    commit(ts, prev, pend, vmax, tvmax, dmax, tdmax, n)
    ts[T_PREV] = ts[T_PEND]
    ts[T_CUR] = 1.0 - ts[T_CUR]


@njit(cache=True)
def ws_close(t, y, w):
    """End the current segment exactly at ``t`` (a root or the final time).

    A pending sample before ``t`` is committed first; one past it (taken at
    the end of the step in which the root lies) is replaced by ``t``.
    """
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = views(w)
    if ts[HAS_PEND] > 0.0 and ts[T_PEND] < t:
        _shift(ts, prev, pend, vmax, tvmax, dmax, tdmax, y.size // 2)
        prev, pend = pend, prev
    set_point(t, y, mode, anchor, p, pend, xstart, wsph, ts, T_PEND)
    commit(ts, prev, pend, vmax, tvmax, dmax, tdmax, y.size // 2)
    ts[HAS_PEND] = 0.0


@njit(cache=True)
def ws_open(t, y, w):
    """Start a new segment at ``t`` with the current modes."""
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = views(w)
    set_point(t, y, mode, anchor, p, prev, xstart, wsph, ts, T_PREV)
    ts[HAS_PEND] = 0.0
    ts[T_LAST] = t


def new_workspace(p, n, sample_dt=0.0):
    """A fresh workspace for ``n`` spheres with parameters ``p``.

    ``sample_dt``: least time between two peak-tracking samples (0: a sample
    at every step end).
    """
    w = np.zeros(workspace_size(n))
    w[:N_PARAMS] = p
    w[w.size - 2] = n
    v = views(w)
    v[3][T_SDT] = sample_dt
    v[6][:] = -np.inf  # vmax
    v[8][:] = -np.inf  # dmax
    return w


# ------------------------------------------------------------- C callbacks
@intrinsic
def _ptr(typingctx, addr):
    """int64 address -> void pointer (for :func:`numba.carray`)."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))

    return sig, codegen


# header array passed as user data: [workspace address, workspace length,
# offset of the data pointer inside an N_Vector's content, state length,
# number of root functions]
H_W, H_WLEN, H_OFF, H_NY, H_NG = range(5)


@njit(cache=True)
def _nv_data(nv, off, size):
    content = carray(nv, (1,), np.int64)[0]
    data = carray(_ptr(content + off), (1,), np.int64)[0]
    return carray(_ptr(data), (size,), np.float64)


@cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr), cache=True)
def _rhs_c(t, yv, ypv, ud):
    h = carray(ud, (5,), np.int64)
    w = carray(_ptr(h[H_W]), (h[H_WLEN],), np.float64)
    y = _nv_data(yv, h[H_OFF], h[H_NY])
    yp = _nv_data(ypv, h[H_OFF], h[H_NY])
    ws_rhs(y, w, yp)
    return 0


@cfunc(types.int32(types.float64, types.voidptr, types.CPointer(types.float64), types.voidptr),
       cache=True)
def _root_c(t, yv, gout, ud):
    h = carray(ud, (5,), np.int64)
    w = carray(_ptr(h[H_W]), (h[H_WLEN],), np.float64)
    y = _nv_data(yv, h[H_OFF], h[H_NY])
    g = carray(gout, (h[H_NG],))
    ws_guards(t, y, w, g)
    return 0




# ------------------------------------------------------------ mode switches
SW_OK, SW_ZENO, SW_UNSETTLED, SW_FULL = 0, 1, 2, 3


@njit(cache=True)
def ws_switch(t, y, w, fired, gbuf, first_slip, ev_t, ev_i, ev_from, ev_to, nev, recent,
              zeno_window, rounds):
    """Switch every sphere whose guard fired, re-evaluating until all agree.

    ``fired`` (CVODE's root info) and the guards evaluated at the root point
    both count: a guard at or below zero switches its sphere.  Stick -> slip
    records where the slip began; slip -> stick closes the friction work of
    that slip and sets the anchor so that ``s = +-s_max`` exactly.

    Returns ``(status, n_events, new_slip, sphere)``: ``new_slip`` is True if
    some sphere began to slip (CVODE must restart); ``sphere`` names the
    culprit of a non-OK status.
    """
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = views(w)
    n = y.size // 2
    smax = p[P_SMAX]
    f2 = p[P_F2]
    gh = p[P_GH]
    cap = ev_t.size
    depth = recent.shape[1]
    new_slip = False
    use_fired = True
    for _ in range(rounds):
        any_switch = False
        for i in range(1, n):
            m = mode[i]
            g = guard(i, y, mode, anchor, gh)
            gbuf[i - 1] = g
            if not (g <= 0.0 or (use_fired and fired[i - 1] != 0)):
                continue
            any_switch = True
            x = y[2 * i]
            if m == 0:
                new = 1.0 if x - anchor[i] > 0.0 else -1.0
                xstart[i] = x
                new_slip = True
                if first_slip[i] != first_slip[i]:  # NaN: first slip of this sphere
                    first_slip[i] = t
            else:
                new = 0.0
                wsph[i] += f2 * m * (x - xstart[i])
                anchor[i] = x - m * smax
            if nev >= cap:
                return SW_FULL, nev, new_slip, i + 1
            ev_t[nev] = t
            ev_i[nev] = i
            ev_from[nev] = int(m)
            ev_to[nev] = int(new)
            nev += 1
            mode[i] = new
            for k in range(depth - 1):
                recent[i, k] = recent[i, k + 1]
            recent[i, depth - 1] = t
            if t - recent[i, 0] < zeno_window:
                return SW_ZENO, nev, new_slip, i + 1
        use_fired = False
        if not any_switch:
            return SW_OK, nev, new_slip, 0
    return SW_UNSETTLED, nev, new_slip, 0


@njit(cache=True)
def ws_root(t, y, w, fired, gbuf, first_slip, ev_t, ev_i, ev_from, ev_to, nev, recent,
            zeno_window, rounds, frictional):
    """Everything at a root return, in one call: close the segment, switch, reopen.

    Returns the tuple of :func:`ws_switch` (``(SW_OK, nev, False, 0)`` when the
    chain is frictionless).  On a non-OK status the segment is left closed.
    """
    ws_close(t, y, w)
    if frictional:
        out = ws_switch(t, y, w, fired, gbuf, first_slip, ev_t, ev_i, ev_from, ev_to, nev,
                        recent, zeno_window, rounds)
        if out[0] != SW_OK:
            return out
    else:
        out = (SW_OK, nev, False, 0)
    ws_open(t, y, w)
    return out


# ------------------------------------------------ the compiled CVODE driver
# C functions of the CVODE library called from compiled code by address (all
# pointer arguments as int64 addresses): the event loop of :mod:`chainode.cvode`
# runs here for the ``capi`` backend, so a root return costs no Python.
F_CVODE, F_ROOTINFO, F_REINIT, F_STOP, F_NSTEPS, F_NRHS, F_NG = range(7)
N_FP = 7
CV_ROOT_RETURN = 2
# exits of :func:`drive`
EXIT_DONE, EXIT_FAIL, EXIT_SWITCH, EXIT_EVENTS, EXIT_ROOM, EXIT_WINDOW = range(6)
# slots of the driver's int64 state array
S_TI, S_J, S_NEV, S_RESTARTS, S_EXIT, S_STATUS, S_WHO, S_KNEW = range(8)
N_ST = 8

_I8P = ir.IntType(8).as_pointer()


def _fn(builder, addr, ret, params):
    return builder.inttoptr(addr, ir.FunctionType(ret, params).as_pointer())


@intrinsic
def _c_cvode(typingctx, fn, mem, tout, yv, tret, itask):
    """CVode(mem, tout, yout, &tret, itask)."""
    sig = types.int32(types.int64, types.int64, types.float64, types.int64, types.int64,
                      types.int32)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32),
                [_I8P, ir.DoubleType(), _I8P, _I8P, ir.IntType(32)])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2],
                                builder.inttoptr(args[3], _I8P),
                                builder.inttoptr(args[4], _I8P), args[5]])

    return sig, codegen


@intrinsic
def _c_pp(typingctx, fn, a, b):
    """Call ``int f(void *, void *)``: CVodeGetRootInfo, CVodeGetNum*."""
    sig = types.int32(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P, _I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P),
                                builder.inttoptr(args[2], _I8P)])

    return sig, codegen


@intrinsic
def _c_pdp(typingctx, fn, a, d, b):
    """Call ``int f(void *, double, void *)``: CVodeReInit."""
    sig = types.int32(types.int64, types.int64, types.float64, types.int64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P, ir.DoubleType(), _I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2],
                                builder.inttoptr(args[3], _I8P)])

    return sig, codegen


@intrinsic
def _c_pd(typingctx, fn, a, d):
    """Call ``int f(void *, double)``: CVodeSetStopTime."""
    sig = types.int32(types.int64, types.int64, types.float64)

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.IntType(32), [_I8P, ir.DoubleType()])
        return builder.call(f, [builder.inttoptr(args[1], _I8P), args[2]])

    return sig, codegen


@njit(cache=True)
def add_counts(fp, mem, cnt, acc):
    """Add CVODE's step, right-hand-side and root-function counters to ``acc``.

    (Before every CVodeReInit, which zeroes them.)  ``cnt``: one C long.
    """
    for k, f in enumerate((F_NSTEPS, F_NRHS, F_NG)):
        _c_pp(fp[f], mem, cnt.ctypes.data)
        acc[k] += cnt[0]


@njit(cache=True)
def snapshot(j, y, w, rec_y, rec_mode, rec_anchor, rec_xstart, rec_wsph):
    """Store output frame ``j``: the state and what its ledger needs."""
    p, mode, anchor, ts, prev, pend, vmax, tvmax, dmax, tdmax, xstart, wsph = views(w)
    rec_y[j, :] = y
    for i in range(mode.size):
        rec_mode[j, i] = int(mode[i])
    rec_anchor[j, :] = anchor
    rec_xstart[j, :] = xstart
    rec_wsph[j, :] = wsph


@njit(cache=True)
def window_size(y, K, n, grow, margin, slack):
    """The active window after a restart: ``K`` or more (see :mod:`chainode.cvode`)."""
    k_new = min(n, max(last_moving(y) + 1 + margin, 2 + margin))
    if grow:
        k_new = max(k_new, min(n, K + margin))
    if k_new > K and (grow or k_new > K + margin - slack or k_new == n):
        return k_new
    return K


@njit(cache=True)
def drive(fp, mem, yv, ydata, tret, roots, cnt, acc, t_end, targets, outputs, st, y, K, n,
          ns, ng, w, gbuf, first_slip, ev_t, ev_i, ev_from, ev_to, recent, zeno_window,
          rounds, frictional, always, window, max_events, margin, slack,
          rec_y, rec_mode, rec_anchor, rec_xstart, rec_wsph):
    """The event loop of :func:`chainode.cvode.run_cvode` on the C API, compiled.

    Integrates to ``targets[st[S_TI]:]`` (snapshots at those flagged in
    ``outputs``), handling every root return (switches, restarts) here; exits
    with ``st[S_EXIT]`` when done, on a failure, when the event log needs more
    room, or when the active window must grow (which needs a new CVODE
    instance, made in Python).  The counters in ``st`` carry over between calls.
    """
    ti = st[S_TI]
    j = st[S_J]
    nev = st[S_NEV]
    restarts = st[S_RESTARTS]
    st[S_EXIT] = EXIT_DONE
    m = 2 * K
    while ti < targets.size:
        if ev_t.size - nev < n * rounds:  # room for any switching round
            st[S_EXIT] = EXIT_ROOM
            break
        flag = _c_cvode(fp[F_CVODE], mem, targets[ti], yv, tret.ctypes.data, 1)
        if flag < 0:
            st[S_EXIT] = EXIT_FAIL
            st[S_STATUS] = flag
            break
        t = tret[0]
        for q in range(m):
            y[q] = ydata[q]
        if flag == CV_ROOT_RETURN:
            _c_pp(fp[F_ROOTINFO], mem, roots.ctypes.data)
            ya = y[:m]
            status, nev, new_slip, who = ws_root(
                t, ya, w, roots, gbuf, first_slip, ev_t, ev_i, ev_from, ev_to, nev, recent,
                zeno_window, rounds, frictional)
            if status != SW_OK:
                st[S_EXIT] = EXIT_SWITCH
                st[S_STATUS] = status
                st[S_WHO] = who
                break
            if nev > max_events:
                st[S_EXIT] = EXIT_EVENTS
                break
            grow = ng > ns and roots[ns] != 0
            restart = new_slip or always or grow
            if restart and window and K < n:
                k_new = window_size(y, K, n, grow, margin, slack)
                if k_new > K:
                    st[S_EXIT] = EXIT_WINDOW
                    st[S_KNEW] = k_new
                    break
            if restart:
                add_counts(fp, mem, cnt, acc)
                _c_pdp(fp[F_REINIT], mem, t, yv)
                _c_pd(fp[F_STOP], mem, t_end)
                restarts += 1
            continue
        if outputs[ti]:
            snapshot(j, y, w, rec_y, rec_mode, rec_anchor, rec_xstart, rec_wsph)
            j += 1
        ti += 1
    st[S_TI] = ti
    st[S_J] = j
    st[S_NEV] = nev
    st[S_RESTARTS] = restarts
