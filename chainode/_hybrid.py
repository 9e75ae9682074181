"""The chain as a hybrid ODE for CVODE: right-hand side, Jacobian, guards and switches.

This is the *problem* (in Assimulo's sense), kept apart from the solver loop
of :mod:`chainode._cvode_loop`: the continuous state is interleaved per
sphere, ``y = [x_0, v_0, x_1, v_1, ...]`` (band Jacobian: lower 3, upper 1),
and the discrete state is a :class:`HybridState`.  CVODE may see only the
first ``K`` spheres (the *active window*, the rest being exactly at rest), so
every function takes its sphere count from ``y``.  The physics comes from
:mod:`chainode.physics`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import types
from numba.extending import overload

from ._compile import inline, kernel
from .laws import (
    contact_guard_count,
    contact_law_force,
    contact_law_guard,
    contact_law_stiffness,
    contact_law_switch,
    wall_law_force,
    wall_law_guard,
    wall_law_stiffness,
    wall_law_switch,
)
from .physics import (
    at,
    contact_force,
    contact_stiffness,
    damping_force,
    end_overlap,
    in_contact,
    stick_limit,
)

__all__ = ["HybridState", "EventLog", "new_hybrid_state", "new_event_log", "rhs",
           "jacobian", "guards", "sphere_guards", "GROUPS", "SPHERE_ROOTS", "edge_guard",
           "switch_modes", "switch_contacts", "window_size", "SWITCH_OK", "SWITCH_ZENO",
           "SWITCH_UNSETTLED", "SWITCH_LOG_FULL", "EDGE_X", "EDGE_LAG"]

#: The discrete state of the walled spheres, one entry per sphere.
HybridState = namedtuple("HybridState", [
    "mode",         # int8: 0 stick, +1 slip+, -1 slip-
    "anchor",       # stick: s = x - anchor
    "limit",        # stick: where the guard fires (physics.stick_limit)
    "slip_start",   # slip: where the slip under way began
    "closed_work",  # friction work of the slips already ended (J)
    "first_slip",   # time of the first slip (NaN: never)
    "recent",       # (n, zeno_switches): times of the last switches (storm detection)
    "contacts",     # the contact law's state (chainode.laws; None: Hertz, no history)
    "walls",        # the wall law's memory (chainode.laws; None: the paper's linear spring)
])

#: The switch log (grown by the caller, see :data:`SWITCH_LOG_FULL`).
EventLog = namedtuple("EventLog", ["t", "index", "from_mode", "to_mode"])

SWITCH_OK, SWITCH_ZENO, SWITCH_UNSETTLED, SWITCH_LOG_FULL = range(4)

#: the active window grows when a sphere EDGE_LAG before its end moves by more
#: than EDGE_X.  Hertz coupling makes the precursor ahead of a wave decay
#: super-exponentially (x_{j+1} ~ 50 x_j^1.5 here), so the spheres left out
#: then move by less than ~1e-100 m.
EDGE_X = 1e-30
EDGE_LAG = 4


def new_hybrid_state(x0, s_max, zeno_switches: int, contacts=None,
                     walls=None) -> HybridState:
    """All spheres in stick at zero shear at ``x0``, no slip yet (``s_max`` per sphere).

    ``contacts``: the contact law's state (None: Hertz); ``walls``: the wall
    law's (None: the paper's).
    """
    anchor = np.array(x0, float)  # (a copy: the anchors move, x0 does not)
    n = anchor.size
    limit = np.empty(n)
    _stick_limits(anchor, np.asarray(s_max, float), limit)
    return HybridState(mode=np.zeros(n, np.int8), anchor=anchor, limit=limit,
                       slip_start=np.zeros(n), closed_work=np.zeros(n),
                       first_slip=np.full(n, np.nan),
                       recent=np.full((n, zeno_switches), -np.inf), contacts=contacts,
                       walls=walls)


@kernel
def _stick_limits(x, s_max, out):
    """:func:`chainode.physics.stick_limit` of every sphere into ``out`` (one call, not n)."""
    for i in range(x.size):
        out[i] = stick_limit(x[i], s_max[i])


def new_event_log(capacity: int) -> EventLog:
    """An empty switch log with room for ``capacity`` switches."""
    return EventLog(np.empty(capacity), np.empty(capacity, np.int32),
                    np.empty(capacity, np.int8), np.empty(capacity, np.int8))


def grow_event_log(log: EventLog, extra: int) -> EventLog:
    """The same log with room for ``extra`` more switches."""
    return EventLog(*(np.concatenate([a, np.empty(extra, a.dtype)]) for a in log))


@inline
def rhs(y, par, sp, hs, yp):
    """``dy/dt``: Hertz contacts (1) and both walls (2)-(3), per unit mass (5)-(6).

    Plus, where the chain has them, contact damping, the far-end wall (on
    the last sphere, once the window holds it) and the load on sphere 2.
    """
    n = y.size // 2
    w0 = par.first_wall
    damp = par.damping
    mode, anchor, law = hs.mode, hs.anchor, hs.contacts
    carry = 0.0  # force of the contact behind sphere i, per unit stiffness
    for i in range(n):
        x = y[2 * i]
        a = at(sp.kb, i) * carry
        carry = 0.0
        if i < n - 1:
            d = x - y[2 * i + 2]
            if in_contact(d):
                f = contact_law_force(law, i, d, 1.0)
                if damp > 0.0:
                    f += damping_force(d, y[2 * i + 1] - y[2 * i + 3], 1.0, damp, f)
                a -= at(sp.kf, i) * f
                carry = f
        if i >= w0:
            a += wall_law_force(hs.walls, i, x, mode[i], anchor[i], at(sp.wall_km, i),
                                at(sp.wall_fm, i), at(sp.s_max, i))
        yp[2 * i] = y[2 * i + 1]
        yp[2 * i + 1] = a
    if n == par.n:
        if par.end_k > 0.0:
            yp[2 * n - 1] -= contact_force(end_overlap(y[2 * n - 2], par), par.end_k) \
                * at(sp.inv_m, n - 1)
        if par.load != 0.0:
            yp[3] += par.load * at(sp.inv_m, 1)


@kernel
def jacobian(y, par, sp, hs, jj):
    """Analytic Jacobian of :func:`rhs` into the dense-indexed band ``jj``.

    With damping, only its elastic part: the damping's coupling of
    velocities lies outside the band (upper 1) and a modified Newton
    iteration converges without it.
    """
    n = y.size // 2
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
        g = contact_law_stiffness(hs.contacts, i, d, 1.0)
        a, b = 2 * i, 2 * i + 2
        jj[a + 1, a] -= g * at(sp.kf, i)
        jj[a + 1, b] += g * at(sp.kf, i)
        jj[b + 1, a] += g * at(sp.kb, i + 1)
        jj[b + 1, b] -= g * at(sp.kb, i + 1)
    for i in range(par.first_wall, n):
        jj[2 * i + 1, 2 * i] -= wall_law_stiffness(hs.walls, i, y[2 * i], hs.mode[i],
                                                   at(sp.wall_km, i), at(sp.s_max, i))
    if n == par.n and par.end_k > 0.0:
        jj[2 * n - 1, 2 * n - 2] -= contact_stiffness(end_overlap(y[2 * n - 2], par),
                                                      par.end_k) * at(sp.inv_m, n - 1)


@inline
def sphere_guard(i, y, sp, hs):
    """:func:`chainode.physics.guard` of sphere ``i`` of the interleaved state (1 if unwalled).

    (One return: with an early one, inlined into the C root callback, the
    edge guard after the loop of :func:`guards` was never written.)
    """
    g = 1.0
    if at(sp.walled, i) != 0:
        g = wall_law_guard(hs.walls, i, y[2 * i], y[2 * i + 1], hs.mode[i], hs.anchor[i],
                           hs.limit[i], at(sp.s_max, i))
    return g


@inline
def edge_guard(y):
    """The window's edge guard: ``EDGE_X - |x|`` of the sphere EDGE_LAG before its end."""
    return EDGE_X - abs(y[2 * (y.size // 2 - EDGE_LAG)])


#: the spheres' guards are taken in this many groups, sphere ``i`` in group
#: ``i % GROUPS`` (neighbours, which switch at nearby times, in different ones)
GROUPS = 4
#: root functions for the spheres' guards: per group, the least guard of its
#: spheres in stick (a wall law's mode 0) and of those in slip (see guards)
SPHERE_ROOTS = 2 * GROUPS


@inline
def guards(y, par, sp, hs, g, room):
    """The root functions: per group of spheres, the least guard in stick, in slip.

    ``g[2 k]`` is the least guard of the spheres of group ``k`` (see
    :data:`GROUPS`) in a wall law's mode 0 (stick), ``g[2 k + 1]`` of those
    in slip; 1 where a group has none (a frictionless chain: every one,
    and CVODE still calls back once per step).  The least of a set of guards
    is continuous, and it turns negative exactly when the first of them does
    (each fires going + -> -, and every guard is > 0 once a root's switches
    have settled); the switch at a root looks at every sphere's own guard
    (:func:`switch_modes`).  So CVODE's root check after each step reads 8
    entries, not one per sphere (that check was 8 % of a run's time on the
    paper's chain), and a window can grow to the whole chain in one CVODE
    instance.  Why groups, and stick apart from slip: CVODE locates a root
    by Illinois' secant, which a least of many guards slows down where
    another guard is the least at the bracket's other end (most of all a
    distance beside a velocity).  Measured per switch, evaluations beyond
    one a step (rtol 1e-9, N 700, mu 0.002, 14 ms): one guard per sphere
    11.7, these 8 functions 16.0, stick and slip only 20.9, one least of
    all (stick guards scaled to velocities) 31.  A contact law with branches
    (:mod:`chainode.laws`) adds the guards of the contacts next, as many
    entries as ``room + 1`` spheres have contacts (``g[SPHERE_ROOTS + j]``,
    contact ``j``; 1 beyond the window's, so that a window can grow within
    them by a resize, :mod:`chainode.cvode`).  When ``g`` has one more entry
    than these, the last one is the edge guard of the active window, ``EDGE_X
    - |x|`` of the sphere ``EDGE_LAG`` before the window's end.
    """
    n = y.size // 2
    ncr = contact_guard_count(hs.contacts, room + 1)
    # the edge guard first: written after the loop, numba's IR inlining into
    # the C root callback dropped it (the callback then left gout[ns] unset)
    if g.size > SPHERE_ROOTS + ncr:
        g[SPHERE_ROOTS + ncr] = edge_guard(y)
    for k in range(SPHERE_ROOTS):
        g[k] = 1.0
    if par.first_wall < hs.mode.size:  # (frictional)
        for i in range(1, n):  # (an unwalled sphere: in stick, its guard 1 changes nothing)
            k = 2 * (i % GROUPS) + (1 if hs.mode[i] != 0 else 0)
            g[k] = min(g[k], sphere_guard(i, y, sp, hs))
    nc = contact_guard_count(hs.contacts, n)
    for j in range(nc):
        g[SPHERE_ROOTS + j] = contact_law_guard(hs.contacts, j, y[2 * j] - y[2 * j + 2],
                                                y[2 * j + 1] - y[2 * j + 3])
    for j in range(nc, ncr):
        g[SPHERE_ROOTS + j] = 1.0


@kernel
def sphere_guards(y, sp, hs, out):
    """Every sphere's own guard: ``out[i - 1]`` of sphere ``i`` (for a failure's message)."""
    for i in range(1, y.size // 2):
        out[i - 1] = sphere_guard(i, y, sp, hs)


@kernel(internal=True)
def switch_contacts(y, hs, rounds):
    """At a root: every contact whose guard is <= 0 to its next branch, until none is.

    Returns (contacts switched, the first contact still unsettled + 1 or 0).
    A law without branches (Hertz) switches nothing.
    """
    n = y.size // 2
    nc = contact_guard_count(hs.contacts, n)
    switched = 0
    for _ in range(rounds):
        any_switch = False
        for j in range(nc):
            d = y[2 * j] - y[2 * j + 2]
            if contact_law_guard(hs.contacts, j, d, y[2 * j + 1] - y[2 * j + 3]) <= 0.0:
                contact_law_switch(hs.contacts, j, d)
                switched += 1
                any_switch = True
        if not any_switch:
            return switched, 0
    for j in range(nc):
        if contact_law_guard(hs.contacts, j, y[2 * j] - y[2 * j + 2],
                             y[2 * j + 1] - y[2 * j + 3]) <= 0.0:
            return switched, j + 1
    return switched, 0


@kernel
def _switch_one(t, i, y, sp, hs, log, nev):
    """Switch sphere ``i`` (its guard is <= 0) and log it; returns (new mode, logged).

    A stick guard that fires while the velocity already points back from the
    cap is a *grazing*: the shear touched the cap at a turning point, so the
    slip would end where it begins (zero distance, zero work).  The sphere
    stays in stick, re-anchored at the cap, and nothing is logged; otherwise
    whether a grazing shows in the log would depend on the tolerance.
    """
    m = hs.mode[i]
    x = y[2 * i]
    if m == 0:
        new = 1 if x - hs.anchor[i] > 0.0 else -1
        if new * y[2 * i + 1] <= 0.0:
            hs.anchor[i] = x - new * at(sp.s_max, i)
            hs.limit[i] = stick_limit(x, at(sp.s_max, i))
            return 0, False
        hs.slip_start[i] = x
        if math.isnan(hs.first_slip[i]):
            hs.first_slip[i] = t
    else:
        new = 0
        hs.closed_work[i] += at(sp.wall_f, i) * m * (x - hs.slip_start[i])
        hs.anchor[i] = x - m * at(sp.s_max, i)  # s = +-s_max exactly where it re-sticks
        hs.limit[i] = stick_limit(x, at(sp.s_max, i))
    _log_mode(t, i, m, new, hs, log, nev)
    return new, True


@inline
def _log_mode(t, i, old, new, hs, log, nev):
    """Sphere ``i`` changes mode ``old`` -> ``new`` at ``t``: the log's entry ``nev``."""
    log.t[nev] = t
    log.index[nev] = i
    log.from_mode[nev] = old
    log.to_mode[nev] = new
    hs.mode[i] = new


@kernel
def _switch_memory(t, i, y, sp, hs, log, nev):
    """:func:`_switch_one` for a wall law with memory (its ``switch``: Mindlin-Deresiewicz's).

    Returns (new mode, logged, restart).  Every change of branch (reversal,
    memory point, full slip) restarts CVODE, or rebuilds its history: the
    force's stiffness jumps there.  The end of a slip (at ``v = 0``, where
    the force's time derivative is continuous) does not, as for the paper's
    walls.  Only the mode changes (stick -> slip at full slip, slip -> stick)
    are logged.
    """
    m = hs.mode[i]
    x = y[2 * i]
    f = at(sp.wall_f, i)
    if m != 0:
        hs.closed_work[i] += f * m * (x - hs.slip_start[i])
    new = wall_law_switch(hs.walls, i, x, y[2 * i + 1], m, f, at(sp.s_max, i))
    if new == m:  # a reversal or a memory point: no mode change
        return new, False, True
    if new != 0:
        hs.slip_start[i] = x
        if math.isnan(hs.first_slip[i]):
            hs.first_slip[i] = t
    _log_mode(t, i, m, new, hs, log, nev)
    return new, True, new != 0


def _switch(walls, t, i, y, sp, hs, log, nev):
    """(new mode, logged, restart) of switching sphere ``i``, by the wall law (``hs.walls``)."""
    if walls is None:
        new, logged = _switch_one(t, i, y, sp, hs, log, nev)
        return new, logged, new != 0
    return _switch_memory(t, i, y, sp, hs, log, nev)


@overload(_switch, inline="always")
def _switch_nb(walls, t, i, y, sp, hs, log, nev):
    if isinstance(walls, types.NoneType):
        def paper(walls, t, i, y, sp, hs, log, nev):
            new, logged = _switch_one(t, i, y, sp, hs, log, nev)
            return new, logged, new != 0
        return paper
    return lambda walls, t, i, y, sp, hs, log, nev: _switch_memory(t, i, y, sp, hs, log, nev)


@kernel(internal=True)
def switch_modes(t, y, sp, hs, log, nev, zeno_window, rounds):
    """At a root: switch every sphere whose guard is <= 0, re-evaluating until none is.

    (A guard CVODE reports as fired is <= 0 at the root it returns: both are
    evaluated on the same interpolated state.)  Stick -> slip records where
    the slip began; slip -> stick closes its friction work and sets the
    anchor so that ``s = +-s_max`` exactly.

    Returns ``(status, n_events, new_slip, sphere)``: ``new_slip`` is True if
    a sphere began to slip (CVODE must restart); ``sphere`` names the culprit
    of a status other than SWITCH_OK (array index + 1).
    """
    n = y.size // 2
    depth = hs.recent.shape[1]
    new_slip = False
    for _ in range(rounds):
        any_switch = False
        for i in range(1, n):
            if sphere_guard(i, y, sp, hs) > 0.0:
                continue
            if nev >= log.t.size:
                return SWITCH_LOG_FULL, nev, new_slip, i + 1
            any_switch = True
            new, logged, restart = _switch(hs.walls, t, i, y, sp, hs, log, nev)
            new_slip = new_slip or restart
            if not logged:
                continue
            nev += 1
            for k in range(depth - 1):
                hs.recent[i, k] = hs.recent[i, k + 1]
            hs.recent[i, depth - 1] = t
            if t - hs.recent[i, 0] < zeno_window:
                return SWITCH_ZENO, nev, new_slip, i + 1
        if not any_switch:
            return SWITCH_OK, nev, new_slip, 0
    return SWITCH_UNSETTLED, nev, new_slip, _first_unsettled(y, sp, hs) + 1


@kernel(internal=True)
def _first_unsettled(y, sp, hs):
    for i in range(1, y.size // 2):
        if sphere_guard(i, y, sp, hs) <= 0.0:
            return i
    return 0


@kernel(internal=True)
def last_moving(y):
    """Index of the last sphere displaced by more than EDGE_X (0 if none)."""
    for i in range(y.size // 2 - 1, -1, -1):
        if abs(y[2 * i]) > EDGE_X:
            return i
    return 0


@kernel
def window_size(y, k, n, grow, margin, slack):
    """The active window after a restart: ``k`` or more.

    ``margin`` spheres beyond the last one that moves; it grows only when
    fewer than ``slack`` of them are left, or (``grow``) when the edge guard
    fired.
    """
    k_new = min(n, max(last_moving(y) + 1 + margin, 2 + margin))
    if grow:
        k_new = max(k_new, min(n, k + margin))
    if k_new > k and (grow or k_new > k + margin - slack or k_new == n):
        return k_new
    return k
