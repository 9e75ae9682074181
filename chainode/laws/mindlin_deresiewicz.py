"""Mindlin-Deresiewicz microslip at the walls: a wall-tangential sub-model.

Under the constant normal force ``N`` of a wall, a tangential displacement
``delta`` below full slip already slips in an annulus of the contact
(Mindlin and Deresiewicz, J Appl Mech 20, 327, 1953; Johnson, Contact
Mechanics, 1985, section 7.2).  For both walls of a sphere together (``f =
2 mu N``, the paper's Coulomb force; ``k = 2 k_t``, Mindlin's initial
stiffness, the paper's stick stiffness) the tangential load ``T`` follows

* the virgin ("skeleton") curve ``T = f [1 - (1 - delta / delta_s)^1.5]``
  (Johnson eq. 7.50) up to full slip at ``delta_s = 1.5 f / k`` (so that
  the initial slope is ``k``), symmetric in ``delta``;
* after a reversal at ``(x_r, T_r)``, Masing's branch (the skeleton doubled):
  ``T = T_r + s 2 f [1 - (1 - s (x - x_r) / (2 delta_s))^1.5]`` in the new
  direction ``s`` (Johnson eq. 7.56);
* memory (Masing's extended rules): a branch that reaches the reversal
  point before its own goes on as the branch that was followed before those
  two reversals; the first branch off the skeleton rejoins the skeleton at
  the mirror point ``(2 x_c - x_1, -T_1)``; the skeleton ends in full slip;
* full slip: the Coulomb force, as in the paper, until the velocity
  reverses; the branch from there starts a new loop about the centre
  ``x_c = x - mode delta_s`` (its far end is full slip the other way).

The state of sphere ``i`` (:class:`WallMemory`) is its centre, the stack of
its reversal points and the work done in partial slip.  The energy stored
is defined as an equivalent spring's, ``T^2 / (2 k)`` (the paper's ``k s^2
/ 2`` with ``s = T / k``: the ledger's ``shear`` term, continuous through a
slip), the *microslip* work (the ledger's own term) the partial-slip work
done beyond it: over a closed cycle it is the loop's area, Johnson's eq.
7.60, ``(24/5) (f/2) delta_s [1 - (1 - t)^(5/3) - (5 t / 6) (1 + (1 - t)^(2/3))]``
per wall for the amplitude ``t = T* / (mu N)``.  Full slip's work stays the
ledger's ``friction``.

For CVODE each reversal, each memory point and full slip is a root of
:func:`guard` (the velocity's sign and the branch's limit in one function,
their minimum) and :func:`switch` changes the branch; the central difference
calls :func:`step` once per step (a reversal resolved to the step, first
order, as at the paper's stick/slip switch).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import carray

from .._cinterop import as_pointer
from .._compile import inline, kernel

__all__ = ["WallMemory", "STATE", "MEMORY_DEPTH", "new_state", "state_for", "load",
           "stiffness", "guard", "switch", "step", "microslip", "segment_work", "load_work",
           "describe",
           "SWITCH_REVERSAL", "SWITCH_MEMORY", "SWITCH_FULL_SLIP", "SWITCH_STICK",
           "full_slip_displacement", "OPS"]

#: reversal points kept per sphere (a decaying oscillation pushes one per
#: half cycle); a run that needs more stops with an error naming this
MEMORY_DEPTH = 64

#: What the wall memory of every sphere holds (arrays of n; ``rx``, ``rt``: n x depth).
WallMemory = namedtuple("WallMemory", [
    "xc",      # centre of the skeleton (its T = 0), m
    "depth",   # int64: reversal points on the stack (0: on the skeleton)
    "sigma",   # int8: direction of the branch under way (depth >= 1)
    "rx",      # reversal points: displacement (m) ...
    "rt",      # ... and load there, in units of the Coulomb force: T / f
    "seg_x",   # where the partial-slip segment under way began (m) ...
    "seg_gi",  # ... and the antiderivative of its branch there (see _u, _gi)
    "w_closed",  # partial-slip work of the closed segments (J)
    "overflow",  # int64: times the stack was full at a reversal (its memory then restarted)
])
STATE = WallMemory

#: what a switch was (the second value :func:`switch` returns)
SWITCH_REVERSAL, SWITCH_MEMORY, SWITCH_FULL_SLIP, SWITCH_STICK = range(4)
#: the reversal guards are ``d v + TINY`` (skeleton) and ``sigma v + TINY``: a
#: sphere at rest (at its centre, or where CVODE put a root at exactly ``v =
#: 0``) has a guard > 0, not an exact zero that would switch again and again
TINY = 1e-300


@inline
def full_slip_displacement(s_max):
    """``delta_s = 1.5 f / k``: 1.5 times the paper's stick limit ``s_max = f / k``."""
    return 1.5 * s_max


def new_state(x0, depth: int = MEMORY_DEPTH) -> WallMemory:
    """Every sphere on its skeleton, centred where it starts (``x0``), no work done."""
    x0 = np.array(x0, float)
    n = x0.size
    return WallMemory(xc=x0.copy(), depth=np.zeros(n, np.int64), sigma=np.zeros(n, np.int8),
                      rx=np.zeros((n, depth)), rt=np.zeros((n, depth)), seg_x=x0.copy(),
                      seg_gi=np.full(n, 0.4),
                      w_closed=np.zeros(n), overflow=np.zeros(n, np.int64))


def state_for(chain) -> WallMemory:
    """The state for a run of ``chain`` (every sphere at its start position)."""
    return new_state(chain.initial_positions)


def describe(state) -> dict:
    """The state at the end of a run, for ``Result.wall_state`` (copies)."""
    return {"reversal_depth": state.depth.copy(), "centre": state.xc.copy(),
            "partial_slip_work": state.w_closed.copy(),
            "memory_overflows": state.overflow.copy()}


# ---------------------------------------------------------------- the curves
@inline
def _g(a):
    """``1 - (1 - a)^1.5`` for ``a`` clipped to [0, 1]."""
    a = min(max(a, 0.0), 1.0)
    b = 1.0 - a
    return 1.0 - b * math.sqrt(b)


@inline
def _gi(a):
    """An antiderivative of :func:`_g`: ``a + 0.4 (1 - a)^2.5`` (``a`` in [0, 1])."""
    a = min(max(a, 0.0), 1.0)
    b = 1.0 - a
    return a + 0.4 * (b * b * math.sqrt(b))


@inline
def _sign(d):
    return 1.0 if d > 0.0 else (-1.0 if d < 0.0 else 0.0)


@inline
def load(w, i, x, f, ds):
    """The load ``T`` of both walls in partial slip at ``x`` (``f``: their Coulomb force)."""
    k = w.depth[i]
    if k == 0:
        d = x - w.xc[i]
        return _sign(d) * f * _g(abs(d) * (1.0 / ds))
    s = float(w.sigma[i])
    return f * (w.rt[i, k - 1] + s * 2.0 * _g(s * (x - w.rx[i, k - 1]) * (0.5 / ds)))


@inline
def stiffness(w, i, x, k_lin, ds):
    """``dT/dx`` in partial slip (``k_lin``: the initial stiffness, 1.5 f / delta_s)."""
    k = w.depth[i]
    if k == 0:
        a = min(abs(x - w.xc[i]) * (1.0 / ds), 1.0)
    else:
        a = min(max(float(w.sigma[i]) * (x - w.rx[i, k - 1]) * (0.5 / ds), 0.0), 1.0)
    return k_lin * math.sqrt(1.0 - a)


@inline
def _u(w, i, x, ds):
    """The branch's argument at ``x`` (unclipped).

    ``|x - x_c| / delta_s`` on the skeleton, ``sigma (x - x_r) / (2 delta_s)``
    on a branch.
    """
    k = w.depth[i]
    if k == 0:
        return abs(x - w.xc[i]) * (1.0 / ds)
    return float(w.sigma[i]) * (x - w.rx[i, k - 1]) * (0.5 / ds)


@inline
def _begin_segment(w, i, x, ds):
    """A partial-slip segment starts at ``x`` on the branch now under way."""
    w.seg_x[i] = x
    w.seg_gi[i] = _gi(_u(w, i, x, ds))


@inline
def _curve(w, i, x, f, ds):
    """(``T / f``, ``integral T dx`` over the segment under way, ``sqrt(1 - a)``) at ``x``.

    One square root gives the load ``1 - (1 - a)^1.5``, the stiffness's
    ``sqrt(1 - a)`` and the work.  Skeleton: ``f delta_s [G(a) - G(a_0)]``;
    branch: ``f t_r (x - x_0) + 4 f delta_s [G(u) - G(u_0)]``, with ``G(a) =
    a + 0.4 (1 - a)^2.5`` the antiderivative of ``1 - (1 - a)^1.5`` (a
    segment never changes its branch, and a skeleton segment runs outward).
    """
    k = w.depth[i]
    a = min(max(_u(w, i, x, ds), 0.0), 1.0)
    b = 1.0 - a
    sb = math.sqrt(b)
    g = 1.0 - b * sb
    gi = a + 0.4 * (b * b * sb)
    if k == 0:
        return _sign(x - w.xc[i]) * g, f * ds * (gi - w.seg_gi[i]), sb
    s = float(w.sigma[i])
    rt = w.rt[i, k - 1]
    return rt + s * 2.0 * g, f * rt * (x - w.seg_x[i]) + 4.0 * f * ds * (gi - w.seg_gi[i]), sb


@inline
def load_work(w, i, x, f, ds):
    """(``T`` at ``x``, ``integral T dx`` over the segment under way): :func:`_curve`."""
    c, work, _ = _curve(w, i, x, f, ds)
    return f * c, work


@inline
def segment_work(w, i, xb, f, ds):
    """``integral T dx`` from the segment's start to ``xb`` on the branch under way."""
    return load_work(w, i, xb, f, ds)[1]


@inline
def _limit(w, i, x, ds):
    """Where the branch under way ends (full slip, the skeleton, a memory point)."""
    k = w.depth[i]
    if k == 0:
        return w.xc[i] + _sign(x - w.xc[i]) * ds
    if k == 1:
        return 2.0 * w.xc[i] - w.rx[i, 0]
    return w.rx[i, k - 2]


@inline
def _parts(w, i, x, v, ds):
    """(reversal guard, limit guard) in partial slip."""
    k = w.depth[i]
    if k == 0:
        d = x - w.xc[i]
        return d * v + TINY, ds - abs(d)
    s = float(w.sigma[i])
    return s * v + TINY, s * (_limit(w, i, x, ds) - x)


@inline
def guard(w, i, x, v, mode, ds):
    """Positive while sphere ``i``'s branch (or full slip) holds.

    Full slip: ``mode v`` (it ends when the velocity reverses); partial slip:
    the smaller of the reversal guard (``sigma v + TINY``; on the skeleton
    ``(x - x_c) v + TINY``) and the distance left to the branch's end.
    """
    if mode != 0:
        return mode * v
    a, b = _parts(w, i, x, v, ds)
    return min(a, b)


@kernel(internal=True)  # (rare; see switch)
def _push(w, i, x, t, sigma, f, ds):
    """A reversal at ``(x, t)`` (``t``: the load, N), the branch under way now ``sigma``.

    With the stack full (:data:`MEMORY_DEPTH`), the memory restarts: the
    skeleton is re-centred through ``(x, t)`` and the reversal is its first
    (the force stays continuous; only loops larger than this one are
    forgotten), counted in ``overflow``.
    """
    k = w.depth[i]
    if k >= w.rx.shape[1]:
        a = min(abs(t) / f, 1.0)
        w.xc[i] = x - _sign(t) * ds * (1.0 - (1.0 - a) ** (2.0 / 3.0))
        w.overflow[i] += 1
        k = 0
    w.rx[i, k] = x
    w.rt[i, k] = t / f
    w.depth[i] = k + 1
    w.sigma[i] = sigma


@kernel  # (rare: at a reversal, a memory point, full slip; a call, not inlined)
def switch(w, i, x, v, mode, f, ds):
    """At a root of :func:`guard` (<= 0): sphere ``i``'s next branch.

    Returns (new mode, what: SWITCH_*).  Closes the partial-slip work of the
    segment that ends.  The caller closes a slip's friction work and logs
    the mode changes (stick -> slip at full slip, slip -> stick at the
    reversal that ends it).
    """
    if mode != 0:  # full slip ends: a new loop from the Coulomb force
        w.depth[i] = 0
        _push(w, i, x, mode * f, -mode, f, ds)
        w.xc[i] = x - mode * ds
        _begin_segment(w, i, x, ds)
        return 0, SWITCH_STICK
    a, b = _parts(w, i, x, v, ds)
    t, work = load_work(w, i, x, f, ds)
    w.w_closed[i] += work
    k = w.depth[i]
    if a <= 0.0 and (b > 0.0 or k == 0):  # a reversal: Masing's branch from here
        # (at a memory point the memory goes first: then the reversal, same loop)
        s = -_sign(x - w.xc[i]) if k == 0 else -float(w.sigma[i])
        _push(w, i, x, t, np.int8(s), f, ds)
        _begin_segment(w, i, x, ds)
        return 0, SWITCH_REVERSAL
    if k == 0:  # the skeleton's end: full slip
        _begin_segment(w, i, x, ds)
        return int(_sign(x - w.xc[i])), SWITCH_FULL_SLIP
    w.depth[i] = k - 1 if k == 1 else k - 2  # memory: the branch before those reversals
    _begin_segment(w, i, x, ds)
    return 0, SWITCH_MEMORY


@inline
def sample(w, i, x, mode, k_lin, f, km, fm, s_max):
    """(force, stiffness, shear, microslip work) of sphere ``i`` from one square root.

    The force ``-T`` and stiffness ``dT/dx`` with ``fm``, ``km`` (``f``,
    ``k_lin`` scaled alike), the shear ``T / k`` and the microslip work with
    ``f``, ``k_lin``: :func:`load`, :func:`stiffness` and :func:`microslip`
    at once (``1 - (1 - a)^1.5``, ``sqrt(1 - a)`` and ``G(a)`` share
    ``sqrt(1 - a)``).
    """
    if mode != 0:
        t = mode * f
        return -(mode * fm), 0.0, mode * s_max, w.w_closed[i] - 0.5 * t * t / k_lin
    c, work, sb = _curve(w, i, x, f, full_slip_displacement(s_max))
    t = f * c
    return -(fm * c), km * sb, t * (1.0 / k_lin), w.w_closed[i] + work - 0.5 * t * t / k_lin


@inline
def microslip(w, i, x, mode, f, k_lin, ds):
    """The microslip work of sphere ``i`` (J): its partial-slip work beyond ``T^2 / (2 k)``."""
    if mode != 0:
        t = mode * f
        return w.w_closed[i] - 0.5 * t * t / k_lin
    t, work = load_work(w, i, x, f, ds)
    return w.w_closed[i] + work - 0.5 * t * t / k_lin


# ------------------------------------------------ the central difference's rule
@inline
def step(w, i, x_old, x_new, mode, f, ds, k_lin):
    """Sphere ``i`` moves from ``x_old`` to ``x_new`` in one step.

    Returns (mode, distance slid, T, microslip work): :func:`step_work`, its
    work less the stored ``T^2 / (2 k)``.
    """
    mode, slid, t, work = step_work(w, i, x_old, x_new, mode, f, ds)
    return mode, slid, t, work - 0.5 * t * t / k_lin


@inline
def step_work(w, i, x_old, x_new, mode, f, ds):
    """Sphere ``i`` moves from ``x_old`` to ``x_new`` in one step.

    Returns (mode, distance slid, T, partial-slip work so far: ``w_closed``
    plus the open segment's).  A reversal is where the step's displacement
    turns against the branch's direction (at ``x_old``); a branch's end
    inside the step is crossed there (memory, the skeleton, full slip with
    the rest of the step slid).  Most steps do neither, and are done here;
    the others in :func:`_step_across` (a call: its loop and stack compiled
    once, not into every step).  (Every curve multiplies by ``1 / ds``:
    hoisted out of the sphere loop where ``ds`` is the chain's; a division
    per sphere and step measured ~5 % of the run.)
    """
    dx = x_new - x_old
    if mode != 0:
        if dx * mode >= 0.0:
            return mode, abs(dx), mode * f, w.w_closed[i]
        return _step_across(w, i, x_old, x_new, mode, f, ds)
    k = w.depth[i]
    s = (_sign(x_old - w.xc[i]) if x_old != w.xc[i] else _sign(dx)) if k == 0 \
        else float(w.sigma[i])
    if dx * s < 0.0:  # a reversal at x_old
        return _step_across(w, i, x_old, x_new, mode, f, ds)
    e = s * (x_new - (w.xc[i] + s * ds if k == 0 else _limit(w, i, x_new, ds)))
    if e > 0.0 or (k != 0 and e == 0.0):  # the branch's end (see _step_across)
        return _step_across(w, i, x_old, x_new, mode, f, ds)
    t, work = load_work(w, i, x_new, f, ds)
    return 0, 0.0, t, w.w_closed[i] + work


@kernel(internal=True)  # (rare; see step)
def _step_across(w, i, x_old, x_new, mode, f, ds):
    """:func:`step_work` where the step reverses, ends a slide or crosses a branch's end."""
    dx = x_new - x_old
    if mode != 0:  # (here the step turns against the slide: step_work goes on with it)
        switch(w, i, x_old, 0.0, mode, f, ds)  # the slide ended at x_old
        mode = 0
    k = w.depth[i]
    s = (_sign(x_old - w.xc[i]) if x_old != w.xc[i] else _sign(dx)) if k == 0 \
        else float(w.sigma[i])
    if dx * s < 0.0:  # a reversal at x_old
        t, work = load_work(w, i, x_old, f, ds)
        w.w_closed[i] += work
        _push(w, i, x_old, t, np.int8(-s), f, ds)
        _begin_segment(w, i, x_old, ds)
        s = -s
    for _ in range(w.rx.shape[1] + 2):
        k = w.depth[i]
        lim = w.xc[i] + s * ds if k == 0 else _limit(w, i, x_new, ds)
        if s * (x_new - lim) < 0.0 or (k == 0 and s * (x_new - lim) == 0.0):
            break  # (a memory point reached exactly is passed, as CVODE's root does)
        w.w_closed[i] += segment_work(w, i, lim, f, ds)
        if k == 0:  # full slip for the rest of the step
            _begin_segment(w, i, lim, ds)
            return int(s), abs(x_new - lim), s * f, w.w_closed[i]
        w.depth[i] = k - 1 if k == 1 else k - 2
        _begin_segment(w, i, lim, ds)
    t, work = load_work(w, i, x_new, f, ds)
    return 0, 0.0, t, w.w_closed[i] + work


# ---------------------------------------------- what the engine asks of a law
# (the engine's signatures, chainode.laws.WALL_OPS: ``k``, ``f`` the stick
# stiffness and Coulomb force of both walls, ``s_max = f / k``; in full slip
# the Coulomb force, as the paper's)
@inline
def _force(w, i, x, mode, anchor, k, f, s_max):
    if mode != 0:
        return -(mode * f)
    return -load(w, i, x, f, full_slip_displacement(s_max))


@inline
def _stiffness(w, i, x, mode, k, s_max):
    if mode != 0:
        return 0.0
    return stiffness(w, i, x, k, full_slip_displacement(s_max))


@inline
def _guard(w, i, x, v, mode, anchor, limit, s_max):
    return guard(w, i, x, v, mode, full_slip_displacement(s_max))


@inline
def _sample(w, i, x, mode, anchor, k, f, km, fm, s_max):
    return sample(w, i, x, mode, k, f, km, fm, s_max)


@inline
def _switch(w, i, x, v, mode, f, s_max):
    return switch(w, i, x, v, mode, f, full_slip_displacement(s_max))[0]


@inline
def _step(w, i, s, dx, x_old, x_new, mode, s_max, f, k):
    new, slid, t, work = step_work(w, i, x_old, x_new, mode, f, full_slip_displacement(s_max))
    return t * (1.0 / k), new, slid, -t, work  # (1 / k hoisted out of the loop)


@inline
def from_c(addresses, n, depth):
    """The state from the addresses of its arrays (:func:`c_arrays`), in a C callback."""
    a = carray(as_pointer(addresses), (9,), np.int64)
    f = np.float64
    return WallMemory(carray(as_pointer(a[0]), (n,), f), carray(as_pointer(a[1]), (n,), np.int64),
                      carray(as_pointer(a[2]), (n,), np.int8),
                      carray(as_pointer(a[3]), (n, depth), f),
                      carray(as_pointer(a[4]), (n, depth), f),
                      carray(as_pointer(a[5]), (n,), f), carray(as_pointer(a[6]), (n,), f),
                      carray(as_pointer(a[7]), (n,), f), carray(as_pointer(a[8]), (n,), np.int64))


def c_arrays(state):
    """(the addresses of the state's arrays, the depth of its stack for :func:`from_c`)."""
    return np.array([a.ctypes.data for a in state], np.int64), state.rx.shape[1]


#: the law's operations, by the names of :data:`chainode.laws.WALL_OPS`
OPS = {"force": _force, "stiffness": _stiffness, "guard": _guard, "sample": _sample,
       "switch": _switch, "step": _step}
