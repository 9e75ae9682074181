"""The paper's wall law: a linear Mindlin spring capped by Coulomb's limit (stick/slip).

A wall-tangential sub-model (see :mod:`chainode.laws`) without memory: in
stick the force of both walls is ``-k s`` (``k = 2 k_t``, ``s = x -
anchor``), in slip the Coulomb force ``-+f`` (``f = 2 mu F_y``); MODEL.md
eqs. (2)-(4).  The classic functions (``wall_force``, ``wall_stiffness``,
``shear``, ``shear_energy``, ``guard``, ``stick_limit``) are re-exported by
:mod:`chainode.physics`; :data:`OPS` is what the engine calls, through the
dispatchers of :mod:`chainode.laws`.  Nothing is dissipated below full slip.
"""

from __future__ import annotations

import numpy as np

from .._compile import inline
from .hertz import c_arrays, from_c  # noqa: F401  (no state, as Hertz: none through C)

__all__ = ["STATE", "OPS", "state_for", "describe", "GUARD_BAND", "GUARD_ULPS", "shear",
           "shear_spring_force", "wall_force", "wall_stiffness", "shear_energy", "stick_limit",
           "guard", "clip"]

#: no memory: the law's state is None
STATE = None

#: relative width of the stick band beyond s_max: a sphere that re-sticks at
#: ``s = s_max`` starts with a stick guard of about ``GUARD_BAND * s_max > 0``
#: instead of an exact zero (which CVODE reports as "root functions
#: identically 0").  1e-12 of s_max is far below any tolerance reached.
GUARD_BAND = 1e-12
#: ... but never narrower than GUARD_ULPS units in the last place of the
#: sphere's displacement.  At a re-stick ``anchor = x -+ s_max`` is rounded
#: (half an ulp of x) and so is ``x - anchor`` (at most another half), so
#: ``|x - anchor|`` is s_max to within one ulp of x; for a tiny s_max (F_y or
#: mu -> 0) 1e-12 of it falls below that, the guard of a sphere that just
#: re-stuck could come out <= 0 and the switch would never settle.  Two ulps
#: are a factor 2 above the rounding and, on the paper's chains (x < 3e-3 m,
#: s_max ~ 1e-6 m), below 1e-12 s_max, which then decides as before.
GUARD_ULPS = 2.0


@inline
def shear(x, mode, anchor, s_max):
    """Wall shear displacement: ``x - anchor`` in stick, ``+-s_max`` in slip."""
    if mode == 0:
        return x - anchor
    return mode * s_max


@inline
def shear_spring_force(s, k):
    """Force of both walls' stick springs (2): ``-k s`` (``k = 2 k_t``)."""
    return -(k * s)


@inline
def wall_force(x, mode, anchor, k, f):
    """Force of both walls: the stick spring, or the Coulomb force ``-+f`` in slip (3)."""
    if mode == 0:
        return shear_spring_force(x - anchor, k)
    return -(mode * f)


@inline
def wall_stiffness(mode, k):
    """-d(wall force)/dx: ``k`` in stick, 0 in slip."""
    if mode == 0:
        return k
    return 0.0


@inline
def shear_energy(s, k):
    """Elastic energy of both walls' stick springs: ``k s^2 / 2``."""
    return 0.5 * k * (s * s)


@inline
def stick_limit(x, s_max):
    """Where the stick guard of a sphere at ``x`` fires: s_max plus the band."""
    return max(s_max * (1.0 + GUARD_BAND), s_max + GUARD_ULPS * np.spacing(abs(x)))


@inline
def guard(x, v, mode, anchor, limit):
    """Switching function of a walled sphere, positive while its mode holds.

    Stick: ``limit - |x - anchor|`` (:func:`stick_limit`); slip+: ``v``;
    slip-: ``-v`` (slip ends when the velocity reverses).
    """
    if mode == 0:
        return limit - abs(x - anchor)
    return mode * v


@inline
def clip(s, dx, smax):
    """Shear increment of rule (4): (new shear, new mode, distance slid)."""
    s_new = s + dx
    if s_new > smax:
        return smax, 1, s_new - smax
    if s_new < -smax:
        return -smax, -1, -smax - s_new
    return s_new, 0, 0.0


# ---------------------------------------------- what the engine asks of a law
def state_for(chain):
    """The law's state for a run of ``chain``: none."""
    return None


def describe(state):
    """The end state for ``Result.wall_state``: none."""
    return None


@inline
def _force(w, i, x, mode, anchor, k, f, s_max):
    return wall_force(x, mode, anchor, k, f)


@inline
def _stiffness(w, i, x, mode, k, s_max):
    return wall_stiffness(mode, k)


@inline
def _guard(w, i, x, v, mode, anchor, limit, s_max):
    return guard(x, v, mode, anchor, limit)


@inline
def _sample(w, i, x, mode, anchor, k, f, km, fm, s_max):
    return (wall_force(x, mode, anchor, km, fm), wall_stiffness(mode, km),
            shear(x, mode, anchor, s_max), 0.0)


@inline
def _switch(w, i, x, v, mode, f, s_max):
    return 0  # (no memory: the engine switches stick/slip itself, _hybrid._switch_one)


@inline
def _step(w, i, s, dx, x_old, x_new, mode, s_max, f, k):
    s_new, new, slid = clip(s, dx, s_max)
    return s_new, new, slid, shear_spring_force(s_new, k), shear_energy(s_new, k)


#: the law's operations, by the names of :data:`chainode.laws.WALL_OPS`
OPS = {"force": _force, "stiffness": _stiffness, "guard": _guard, "sample": _sample,
       "switch": _switch, "step": _step}
