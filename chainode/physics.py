"""The model, written once: forces, energies, switching guards and the ledger terms.

Every integrator and every ledger calls these small compiled functions; to
change the physics, edit them here (and nowhere else), or, for a contact
law, its own module in :mod:`chainode.laws` (Hertz's and the paper's wall
law are re-exported here).  MODEL.md gives the equations; the names below
follow it.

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
from collections import namedtuple

import numpy as np
from numba import types
from numba.extending import overload

from ._compile import inline, kernel
from .laws import contact_law, contact_law_work, wall_law_sample
from .laws.hertz import contact, contact_energy, contact_force, contact_stiffness, in_contact
from .laws.linear_coulomb import (
    GUARD_BAND,  # (the paper's wall law, its own module)
    GUARD_ULPS,
    guard,
    shear,
    shear_energy,
    shear_spring_force,
    stick_limit,
    wall_force,
    wall_stiffness,
)

__all__ = ["STICK", "SLIP_POS", "SLIP_NEG", "MODE_NAMES", "ENERGY_TERMS", "MOMENTUM_TERMS",
           "PARAMS", "SPHERE", "pack_model",
           "SphereColumns", "columns", "at", "ledger_row", "LEDGER_ROW", "LEDGER_COLUMNS",
           "ROW_DAMPING", "ROW_LOAD", "ROW_RESIDUAL", "ROW_MOMENTUM", "row_residual",
           "damping_force", "end_overlap", "ledger_residual",
           "GUARD_BAND", "GUARD_ULPS", "in_contact", "contact", "contact_force",
           "contact_stiffness", "contact_energy", "wall_force", "wall_stiffness", "shear",
           "shear_spring_force", "shear_energy", "open_slip_work", "friction_work", "shears",
           "guard", "stick_limit", "kinetic_energy", "relative_residual", "ledger"]

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
MODE_NAMES = {STICK: "stick", SLIP_POS: "slip+", SLIP_NEG: "slip-"}

#: the energy ledger's terms, in the order of :func:`ledger`'s row
#: (``hertz``: the elastic energy stored in the neighbour contacts, whatever
#: their law; ``plastic``: the work their law dissipated, 0 for Hertz;
#: ``shear``: the walls' stored energy ``k s^2 / 2``; ``friction``: the work of
#: full slip; ``microslip``: the work a wall law dissipates below full slip,
#: 0 for the paper's linear spring)
ENERGY_TERMS = ("kinetic", "hertz", "end_wall", "shear", "friction", "microslip", "plastic",
                "damping", "load")
#: the momentum ledger's terms
MOMENTUM_TERMS = ("momentum", "wall_impulse", "end_impulse", "load_impulse")

#: The model's constants of the whole chain, one record (``pack_model(chain)[0]``).
PARAMS = np.dtype([
    ("n", "i8"),           # spheres in the chain
    ("e0", "f8"),          # input energy E0 (J): the striker's kinetic energy
    ("e_ref", "f8"),       # the ledger's total at the start, E0 plus the static elastic energy
    ("p0", "f8"),          # input momentum p0 (kg m/s)
    ("first_wall", "i8"),  # index of the first walled sphere (n if frictionless)
    ("end_k", "f8"),       # Hertz stiffness of the far-end wall (0: a free end)
    ("end_x", "f8"),       # where the last sphere touches the far-end wall (displacement, m)
    ("load", "f8"),        # the precompression F_0 (N), a constant force on sphere 2
    ("load_x0", "f8"),     # sphere 2's displacement at the start (load work from there)
    ("damping", "f8"),     # dissipative constant A of the contacts (s); 0: elastic
    ("uniform", "i8"),     # 1: all spheres alike, all walled but the striker (a fast path)
])

#: The per-sphere constants, one record per sphere (``pack_model(chain)[1]``).
#: Contact ``i`` joins spheres ``i`` and ``i + 1``; its stiffness is kept on
#: sphere ``i`` (``kn``) and, per unit mass, on both spheres (``kf`` on
#: ``i``, ``kb`` on ``i + 1``), so that a contact costs one power and two
#: multiplications in the right-hand side.
SPHERE = np.dtype([
    ("mass", "f8"),        # m_i (kg)
    ("inv_m", "f8"),       # 1 / m_i
    ("kn", "f8"),          # Kn of contact i (to sphere i + 1); 0 for the last sphere
    ("kf", "f8"),          # Kn of contact i / m_i
    ("kb", "f8"),          # Kn of contact i - 1 / m_i; 0 for the striker
    ("wall_k", "f8"),      # stick stiffness of both walls, 2 k_t (N/m); 0 without friction
    ("wall_f", "f8"),      # Coulomb force of both walls, 2 mu F_y (N); 0 without friction
    ("wall_km", "f8"),     # wall_k / m_i
    ("wall_fm", "f8"),     # wall_f / m_i
    ("s_max", "f8"),       # shear displacement at the Coulomb cap (m)
    ("walled", "i8"),      # 1 if the sphere switches between stick and slip
])



#: The :data:`SPHERE` array as columns, for the central-difference loop: each
#: field an array, or (:func:`columns` of a uniform chain) one number, read by
#: :func:`at`.  numba compiles the loop once for each kind, so a uniform chain
#: keeps its constants in registers: loads from the columns inside the loop
#: measured 1.3x the time of the whole step (N = 80, mu = 0.3).
SphereColumns = namedtuple("SphereColumns", SPHERE.names)


def column_arrays(sp, uniform: bool) -> list:
    """The columns as arrays: of n entries, or (``uniform``) of one, the common value.

    Uniform: every sphere but the striker alike; the striker's own mass
    must then equal the others' (its wall fields are never read).  The
    contact fields come from the first contact (``kb``: the second sphere).
    """
    if not uniform:
        return [np.ascontiguousarray(sp[f]) for f in SPHERE.names]
    src = {"kn": 0, "kf": 0, "kb": 1}
    return [np.array([sp[src.get(f, -1)][f]], SPHERE[f]) for f in SPHERE.names]


def columns(sp, uniform: bool) -> SphereColumns:
    """The fields of a :data:`SPHERE` array: contiguous arrays, or (``uniform``) numbers."""
    cols = column_arrays(sp, uniform)
    if uniform:
        return SphereColumns(*(c[0].item() for c in cols))
    return SphereColumns(*cols)


def at(column, i):
    """Entry ``i`` of a :class:`SphereColumns` field (the number itself if uniform)."""
    if isinstance(column, np.ndarray):
        return column[i]
    return column


@overload(at, inline="always")
def _at(column, i):
    if isinstance(column, types.Array):
        return lambda column, i: column[i]
    return lambda column, i: column


def pack_model(chain):
    """The constants of a :class:`~chainode.Chain`.

    Returns (a :data:`PARAMS` array of one, a :data:`SPHERE` array of n).
    """
    n = chain.n
    p = np.zeros(1, PARAMS)
    r = p[0]
    walled = chain.walled
    r["n"] = n
    r["e0"] = chain.energy_in
    r["e_ref"] = chain.energy_in + chain.static_energy
    r["p0"] = chain.momentum_in
    r["first_wall"] = int(np.argmax(walled)) if walled.any() else n
    r["end_k"] = chain.end_kn
    r["end_x"] = chain.end_gap
    r["load"] = chain.precompression
    r["load_x0"] = chain.initial_positions[1]
    r["damping"] = chain.damping or 0.0
    # (a damped chain takes the general path, which carries the damping-work
    # rule: one compiled kind for both, see chainode._observer.new_tracker)
    r["uniform"] = chain.uniform and not chain.damping and (walled[1:].all() or not walled.any())
    sp = np.zeros(n, SPHERE)
    m = chain.masses
    kn = chain.kn_contacts
    sp["mass"] = m
    sp["inv_m"] = 1.0 / m
    sp["kn"][:-1] = kn
    sp["kf"][:-1] = kn / m[:-1]
    sp["kb"][1:] = kn / m[1:]
    sp["wall_k"] = np.where(walled, 2.0 * chain.k_t_spheres, 0.0)
    sp["wall_f"] = np.where(walled, 2.0 * chain.values("mu") * chain.values("normal_force"), 0.0)
    sp["wall_km"] = sp["wall_k"] / m
    sp["wall_fm"] = sp["wall_f"] / m
    sp["s_max"] = chain.s_max_spheres
    sp["walled"] = walled
    return p, sp


# ------------------------------------------------------------ contact (Hertz)
# The normal law is a sub-model (chainode.laws): Hertz's functions live in
# chainode.laws.hertz (re-exported here: the far-end wall and the damping use
# them too), every other law in its own module, dispatched on its state.


@inline
def damping_force(d, dd, k, a, fe):
    """Dissipative part of a viscoelastic contact (Brilliantov et al. 1996): ``1.5 a k d^0.5 dd``.

    ``dd`` is the overlap rate, ``a`` the dissipative constant (s), ``fe``
    the elastic force ``k d^1.5``; the total ``fe + damping_force`` is never
    tensile (the dissipative part is clipped at ``-fe``).  0 when open.
    """
    if in_contact(d):
        return max(1.5 * a * k * math.sqrt(d) * dd, -fe)
    return 0.0


@inline
def end_overlap(x_last, par):
    """Overlap of the last sphere with the far-end wall (<= 0: no contact or a free end)."""
    if par.end_k > 0.0:
        return x_last - par.end_x
    return 0.0


# ------------------------------------------ friction work (the slip modes)
@inline
def open_slip_work(x, mode, slip_start, f):
    """Friction work of the slip under way (0 in stick): ``f`` times the distance slid."""
    if mode == 0:
        return 0.0
    return f * mode * (x - slip_start)


# ----------------------------------------------------------------- the ledger
@inline
def kinetic_energy(v, m):
    """``m v^2 / 2``."""
    return 0.5 * m * (v * v)


@inline
def relative_residual(total, e0):
    """The ledger's residual ``(total - E0) / E0``."""
    return (total - e0) / e0


@inline
def ledger_residual(total, load_work, par):
    """The ledger's residual: ``(total - load work - E_ref) / E0`` (:data:`PARAMS`)."""
    return relative_residual(total - load_work - (par.e_ref - par.e0), par.e0)


@kernel
def ledger(x, v, s, par, sp, work, micro, damp_work, contacts):
    """Energy ledger of a state (``sp``: :class:`SphereColumns`).

    Returns (kinetic, Hertz, far-end wall, wall shear, friction work,
    microslip work, plastic work, damping work, load work, residual); ``x``,
    ``v``, ``s``: displacements, velocities, shear displacements; ``par``,
    ``sp``: :data:`PARAMS` record and :data:`SPHERE` array; ``work``,
    ``micro``, ``damp_work``: friction, microslip and damping work so far;
    ``contacts``: the contact law's state (None: Hertz).  The load work
    ``F_0 (x_2 - x_2(0))`` is the energy the precompression puts in.
    """
    n = x.size
    ke = 0.0
    for i in range(n):
        ke += kinetic_energy(v[i], at(sp.mass, i))
    he = 0.0
    pw = 0.0
    for i in range(n - 1):
        d = x[i] - x[i + 1]
        he += contact_law(contacts, i, d, at(sp.kn, i))[1]
        pw += contact_law_work(contacts, i, d, at(sp.kn, i))
    # (a prefix of the chain: the spheres beyond it are at rest, the end wall open)
    ee = contact_energy(end_overlap(x[n - 1], par), par.end_k) if n == par.n else 0.0
    se = 0.0
    for i in range(par.first_wall, n):
        se += shear_energy(s[i], at(sp.wall_k, i))
    lw = par.load * (x[1] - par.load_x0)
    res = ledger_residual(ke + he + ee + se + work + micro + pw + damp_work, lw, par)
    return ke, he, ee, se, work, micro, pw, damp_work, lw, res


#: a frame's ledger row by name: the energy terms, the residual, the momentum
LEDGER_COLUMNS = ENERGY_TERMS + ("residual", "momentum")
#: its length, and where its columns are (the kernels index rows by these)
LEDGER_ROW = len(LEDGER_COLUMNS)
ROW_DAMPING = LEDGER_COLUMNS.index("damping")
ROW_LOAD = LEDGER_COLUMNS.index("load")
ROW_RESIDUAL = LEDGER_COLUMNS.index("residual")
ROW_MOMENTUM = LEDGER_COLUMNS.index("momentum")
if ENERGY_TERMS[-2:] != ("damping", "load") or ROW_RESIDUAL != len(ENERGY_TERMS):
    raise RuntimeError("physics: ledger() returns the energy terms in ENERGY_TERMS order with "
                       "the damping and load works last, then the residual; keep them so")


@inline
def row_residual(rows, j, par):
    """The residual of ledger row ``j`` of ``rows`` from its terms (as :func:`ledger` sums them)."""
    total = 0.0
    for q in range(ROW_LOAD):
        total += rows[j, q]
    return ledger_residual(total, rows[j, ROW_LOAD], par)


@kernel(internal=True)
def ledger_row(row, x, v, s, work_sphere, par, sp, micro, damp_work, contacts):
    """A frame's ledger into ``row`` (:data:`LEDGER_ROW` entries).

    :func:`ledger` with the friction work summed over ``work_sphere``, then
    the momentum ``sum m v``; ``x`` .. ``work_sphere`` may be a prefix of the
    chain (the spheres beyond at rest add nothing); ``micro``: the microslip
    work; ``contacts``: the contact law's state (None: Hertz).
    """
    w = 0.0
    p = 0.0
    for i in range(x.size):
        w += work_sphere[i]
        p += at(sp.mass, i) * v[i]
    terms = ledger(x, v, s, par, sp, w, micro, damp_work, contacts)
    for q in range(ROW_RESIDUAL + 1):
        row[q] = terms[q]
    row[ROW_MOMENTUM] = p


@kernel
def friction_work(x, mode, slip_start, closed_work, sp, out):
    """Friction work per sphere into ``out``: the closed slips plus the slip under way."""
    for i in range(x.size):
        out[i] = closed_work[i] + open_slip_work(x[i], mode[i], slip_start[i], at(sp.wall_f, i))


@kernel(internal=True)
def shears(x, mode, anchor, sp, out, walls):
    """Shear displacement of every sphere into ``out`` (0 where there is no wall).

    ``walls``: the wall law's memory (None: the paper's ``x - anchor`` or
    ``+-s_max``; microslip: the equivalent ``T / k``).  Returns the
    microslip work of the spheres (0 for the paper's law).
    """
    micro = 0.0
    for i in range(x.size):
        if i > 0 and at(sp.walled, i):  # (the striker has no walls)
            k, f = at(sp.wall_k, i), at(sp.wall_f, i)
            out[i], mw = wall_law_sample(walls, i, x[i], mode[i], anchor[i], k, f, k, f,
                                         at(sp.s_max, i))[2:]
            micro += mw
        else:
            out[i] = 0.0
    return micro
