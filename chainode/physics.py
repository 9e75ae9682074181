"""The model, written once: forces, energies, switching guards and the ledger terms.

Every integrator and every ledger calls these small compiled functions; to
change the physics, edit them here (and nowhere else).  MODEL.md gives the
equations; the names below follow it.

State of sphere ``i`` (array index, striker = 0): displacement ``x_i`` from
the touching start position and velocity ``v_i``.  Each walled sphere adds a
discrete mode (stick 0, slip+ +1, slip- -1) and, in stick, an *anchor*
``a_i``: the shear displacement is ``s_i = x_i - a_i`` in stick and
``+-s_max`` in slip (rule (4): ``ds = dx`` below the cap).  Keeping ``s``
out of the ODE state makes the wall force continuous at every switch, and at
slip -> stick (``v = 0``) its time derivative too.

Force laws take their stiffness as an argument (``k`` = Kn, or Kn / m for an
acceleration), so that callers keep one multiplication per contact.
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import inline, kernel

__all__ = ["STICK", "SLIP_POS", "SLIP_NEG", "MODE_NAMES", "PARAMS", "pack_params",
           "GUARD_BAND", "GUARD_ULPS", "in_contact", "contact", "contact_force",
           "contact_stiffness", "contact_energy", "wall_force", "wall_stiffness", "shear",
           "shear_spring_force", "shear_energy", "open_slip_work", "friction_work", "shears",
           "guard", "stick_limit", "kinetic_energy", "relative_residual", "ledger"]

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
MODE_NAMES = {STICK: "stick", SLIP_POS: "slip+", SLIP_NEG: "slip-"}

#: The model's derived constants, one record (``pack_params(chain)[0]``).
PARAMS = np.dtype([
    ("kn", "f8"),          # Hertz stiffness Kn (N/m^1.5)
    ("mass", "f8"),        # sphere mass m (kg)
    ("wall_k", "f8"),      # stick stiffness of both walls, 2 k_t (N/m); 0 if frictionless
    ("wall_f", "f8"),      # Coulomb force of both walls, 2 mu F_y (N); 0 if frictionless
    ("s_max", "f8"),       # shear displacement at the Coulomb cap (m)
    ("e0", "f8"),          # input energy E0 (J)
    ("first_wall", "i8"),  # index of the first walled sphere (n if frictionless)
])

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


def pack_params(chain) -> np.ndarray:
    """The derived constants of a :class:`~chainode.Chain` as a :data:`PARAMS` array of one."""
    p = np.zeros(1, PARAMS)
    r = p[0]
    r["kn"] = chain.kn
    r["mass"] = chain.mass
    r["wall_k"] = 2.0 * chain.k_t if chain.frictional else 0.0
    r["wall_f"] = 2.0 * chain.mu * chain.normal_force if chain.frictional else 0.0
    r["s_max"] = chain.s_max
    r["e0"] = chain.energy_in
    r["first_wall"] = 1 if chain.frictional else chain.n
    return p


# ------------------------------------------------------------ contact (Hertz)
@inline
def in_contact(d):
    """Whether a contact with overlap ``d`` is closed (no tension: force only for d > 0)."""
    return d > 0.0


@inline
def contact(d, k):
    """Hertz contact with overlap ``d`` (1): (force ``k d^1.5``, energy ``2/5 k d^2.5``).

    The force law and its energy, together (one square root); 0 when open.
    """
    if in_contact(d):
        sq = math.sqrt(d)
        return k * d * sq, 0.4 * k * (d * d * sq)
    return 0.0, 0.0


@inline
def contact_force(d, k):
    """The force of :func:`contact`."""
    return contact(d, k)[0]


@inline
def contact_energy(d, k):
    """The elastic energy of :func:`contact`."""
    return contact(d, k)[1]


@inline
def contact_stiffness(d, k):
    """d(force)/d(overlap) of :func:`contact`: ``1.5 k d^0.5``."""
    if in_contact(d):
        return 1.5 * k * math.sqrt(d)
    return 0.0


# ------------------------------------------------------- wall (Mindlin, Coulomb)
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
def open_slip_work(x, mode, slip_start, f):
    """Friction work of the slip under way (0 in stick): ``f`` times the distance slid."""
    if mode == 0:
        return 0.0
    return f * mode * (x - slip_start)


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


# ----------------------------------------------------------------- the ledger
@inline
def kinetic_energy(v, m):
    """``m v^2 / 2``."""
    return 0.5 * m * (v * v)


@inline
def relative_residual(total, e0):
    """The ledger's residual ``(total - E0) / E0``."""
    return (total - e0) / e0


@kernel
def ledger(x, v, s, par, work):
    """Energy ledger of a state: (kinetic, Hertz, wall shear, friction work, residual).

    ``x``, ``v``, ``s``: displacements, velocities, shear displacements;
    ``par``: a :data:`PARAMS` record; ``work``: friction work so far.
    """
    n = x.size
    ke = 0.0
    for i in range(n):
        ke += kinetic_energy(v[i], par.mass)
    he = 0.0
    for i in range(n - 1):
        he += contact_energy(x[i] - x[i + 1], par.kn)
    se = 0.0
    for i in range(par.first_wall, n):
        se += shear_energy(s[i], par.wall_k)
    return ke, he, se, work, relative_residual(ke + he + se + work, par.e0)


@kernel
def friction_work(x, mode, slip_start, closed_work, wall_f, out):
    """Friction work per sphere into ``out``: the closed slips plus the slip under way."""
    for i in range(x.size):
        out[i] = closed_work[i] + open_slip_work(x[i], mode[i], slip_start[i], wall_f)


@kernel
def shears(x, mode, anchor, par, out):
    """Shear displacement of every sphere into ``out`` (0 where there is no wall)."""
    for i in range(x.size):
        out[i] = shear(x[i], mode[i], anchor[i], par.s_max) if i >= par.first_wall else 0.0
