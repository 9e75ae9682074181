"""Thornton's elastic-perfectly-plastic sphere contact (Thornton, J Appl Mech 64, 383, 1997).

A normal sub-model (see :mod:`chainode.laws`).  In the chain's units, with
``Kn = 4/3 E* sqrt(R*)`` the contact's Hertz stiffness (the one the
dynamics use; ``E*`` is the one it implies) and ``p_y`` the limiting
contact pressure:

* **loading, elastic** (Hertz) up to the yield overlap
  ``d_y = (pi p_y / (2 E*))^2 R*`` (Thornton's eq. 8), where the force is
  ``F_y = Kn d_y^1.5``;
* **loading, plastic**: ``F = F_y + pi p_y R* (d - d_y)`` (eq. 9); its
  slope ``pi p_y R* = 1.5 Kn sqrt(d_y)`` is Hertz's at ``d_y``;
* **unloading and reloading** from the largest overlap ``d_max`` (force
  ``F_max``): elastic, Hertz with the enlarged radius
  ``R_p = 4 E* / (3 F_max) ((2 F_max + F_y) / (2 pi p_y))^1.5`` (eq. 15)
  about the permanent overlap ``d_p = d_max - (3 F_max / (4 E* sqrt(R_p)))^(2/3)``
  (eq. 16): ``F = 4/3 E* sqrt(R_p) (d - d_p)^1.5``, back on the plastic
  line once ``d`` passes ``d_max`` again.

In units of ``Kn`` (``phi = F / Kn``) all of it depends on ``d_y`` alone:
``k_p = sqrt(R_p / R*) = ((2 phi_max + phi_y) / (3 sqrt(d_y)))^0.75 / sqrt(phi_max)``.

The history of contact ``j`` (:class:`ThorntonContacts`) is its branch
(``mode``) and, once it has unloaded, ``d_max``, ``k_p``, ``d_p`` and the
plastic work done.  For CVODE each branch change is a root of
:func:`guard` (yield: ``d = d_y``; unloading: ``dd = 0``; reloading:
``d = d_max``) and :func:`switch` makes it; the central difference calls
:func:`step` once per step instead (the branch from ``d`` and the
largest overlap so far).  The energy stored in a contact is what the
unloading branch through its present state gives back, the plastic work
what the loading took in beyond that (:func:`energy`, :func:`plastic_work`):
both closed forms of the state, so the ledger closes without a time integral.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import carray

from .._cinterop import as_pointer
from .._compile import inline
from . import hertz

__all__ = ["ThorntonContacts", "ELASTIC", "PLASTIC", "UNLOADED", "BRANCH_NAMES", "new_state",
           "yield_overlap", "force", "contact", "stiffness", "energy", "plastic_work",
           "loading_force", "guard", "switch", "step", "unloading", "STATE", "OPS"]

ELASTIC, PLASTIC, UNLOADED = 0, 1, 2
BRANCH_NAMES = {ELASTIC: "elastic", PLASTIC: "plastic", UNLOADED: "unloaded"}

#: The contacts' constants and history, one entry per contact (``j`` joins
#: spheres ``j`` and ``j + 1``).
ThorntonContacts = namedtuple("ThorntonContacts", [
    "d_y",     # yield overlap (m), a constant
    "mode",    # int8 branch: ELASTIC (never yielded), PLASTIC (on the plastic line), UNLOADED
    "d_max",   # the largest overlap (m): where the unloading branch began
    "kp",      # k_p / Kn = sqrt(R_p / R*) of the unloading branch
    "d_p",     # permanent overlap (m) of the unloading branch
    "w_p",     # plastic work done (J / Kn, m^2.5) up to d_max
    "limit",   # UNLOADED: where the reloading guard fires (d_max plus a band)
])
#: the state class the registry dispatches on
STATE = ThorntonContacts

#: relative band of the reloading guard beyond d_max (as the stick guard's,
#: :data:`chainode.physics.GUARD_BAND`): a contact that just unloaded starts
#: with a guard of ~1e-12 d_max > 0, not an exact zero ("root functions
#: identically 0").  The force there differs from the plastic line's by
#: ~1e-12 of F_max, far below any tolerance reached.
GUARD_BAND = 1e-12
GUARD_ULPS = 2.0


def yield_overlap(kn, r_eff, p_y):
    """Thornton's yield overlap ``(pi p_y / (2 E*))^2 R*``, ``E* = 3 Kn / (4 sqrt(R*))``."""
    kn, r_eff, p_y = (np.asarray(a, float) for a in (kn, r_eff, p_y))
    return (2.0 * math.pi * p_y * r_eff / (3.0 * kn)) ** 2


def new_state(d_y) -> ThorntonContacts:
    """Every contact elastic, never loaded (``d_y``: yield overlap per contact)."""
    d_y = np.array(d_y, float)
    m = d_y.size
    return ThorntonContacts(d_y=d_y, mode=np.zeros(m, np.int8), d_max=np.zeros(m),
                            kp=np.ones(m), d_p=np.zeros(m), w_p=np.zeros(m), limit=np.zeros(m))


# ------------------------------------------------------------ the branches
@inline
def _plastic(d, d_y):
    """The plastic line in Kn units: ``phi_y + 1.5 sqrt(d_y) (d - d_y)``."""
    sy = math.sqrt(d_y)
    return d_y * sy + 1.5 * sy * (d - d_y)


@inline
def unloading(d_max, d_y):
    """(k_p / Kn, d_p, phi_max) of the unloading branch from the plastic line at ``d_max``."""
    phi = _plastic(d_max, d_y)
    sy = math.sqrt(d_y)
    kp = ((2.0 * phi + d_y * sy) / (3.0 * sy)) ** 0.75 / math.sqrt(phi)
    return kp, d_max - (phi / kp) ** (2.0 / 3.0), phi


@inline
def _work_to(d_max, d_y):
    """Plastic work (Kn units) of loading to ``d_max`` on the plastic line and unloading."""
    kp, d_p, phi = unloading(d_max, d_y)
    e = d_max - d_y
    phi_y = d_y * math.sqrt(d_y)
    return 0.4 * phi_y * d_y + phi_y * e + 0.75 * math.sqrt(d_y) * (e * e) \
        - 0.4 * phi * (d_max - d_p)


@inline
def contact(c, j, d, k):
    """(force, stored elastic energy) of contact ``j`` at overlap ``d`` (``k``: Kn)."""
    m = c.mode[j]
    if m == PLASTIC:
        kp, d_p, phi = unloading(d, c.d_y[j])
        return k * phi, k * (0.4 * phi * (d - d_p))
    if m == UNLOADED:
        e = d - c.d_p[j]
        if e > 0.0:
            sq = math.sqrt(e)
            return k * (c.kp[j] * e * sq), k * (0.4 * c.kp[j] * (e * e * sq))
        return 0.0, 0.0
    return hertz.contact(d, k)  # (elastic: Hertz's own arithmetic, bit for bit)


@inline
def force(c, j, d, k):
    """The force of contact ``j`` (``k``: Kn, or Kn / m for an acceleration)."""
    m = c.mode[j]
    if m == PLASTIC:
        return k * _plastic(d, c.d_y[j])
    if m == UNLOADED:
        e = d - c.d_p[j]
        if e > 0.0:
            return k * (c.kp[j] * e * math.sqrt(e))
        return 0.0
    return hertz.contact_force(d, k)


@inline
def energy(c, j, d, k):
    """The elastic energy stored in contact ``j``: what its unloading branch gives back."""
    return contact(c, j, d, k)[1]


@inline
def stiffness(c, j, d, k):
    """d(force)/d(overlap) of contact ``j`` on its branch."""
    m = c.mode[j]
    if m == PLASTIC:
        return k * (1.5 * math.sqrt(c.d_y[j]))
    if m == UNLOADED:
        e = d - c.d_p[j]
        if e > 0.0:
            return k * (1.5 * c.kp[j] * math.sqrt(e))
        return 0.0
    return hertz.contact_stiffness(d, k)


@inline
def plastic_work(c, j, d, k):
    """The plastic work contact ``j`` has done (J with ``k`` = Kn): a closed form of its state."""
    m = c.mode[j]
    if m == PLASTIC:
        return k * _work_to(d, c.d_y[j])
    if m == UNLOADED:
        return k * c.w_p[j]
    return 0.0


def loading_force(d, d_y, k):
    """The loading curve (elastic, then plastic) at overlaps ``d`` (numpy; the largest force)."""
    d = np.clip(np.asarray(d, float), 0.0, None)
    d_y = np.broadcast_to(np.asarray(d_y, float), d.shape)
    plastic = d_y * np.sqrt(d_y) + 1.5 * np.sqrt(d_y) * (d - d_y)
    return np.asarray(k) * np.where(d > d_y, plastic, d**1.5)


# ------------------------------------------------------- CVODE: roots, switches
@inline
def guard(c, j, d, dd):
    """Positive while contact ``j``'s branch holds.

    Elastic ``d_y - d``; plastic ``dd`` (loading); unloaded ``limit - d``
    (reloading reaches ``d_max``).
    """
    m = c.mode[j]
    if m == PLASTIC:
        return dd
    if m == UNLOADED:
        return c.limit[j] - d
    return c.d_y[j] - d


@inline
def _unload(c, j, d):
    """Contact ``j`` leaves the plastic line at ``d``: its unloading branch."""
    kp, d_p, phi = unloading(d, c.d_y[j])
    c.d_max[j] = d
    c.kp[j] = kp
    c.d_p[j] = d_p
    c.w_p[j] = _work_to(d, c.d_y[j])
    c.limit[j] = max(d * (1.0 + GUARD_BAND), d + GUARD_ULPS * np.spacing(abs(d)))
    c.mode[j] = UNLOADED


@inline
def switch(c, j, d):
    """At a root of :func:`guard` (<= 0): contact ``j``'s next branch. Returns it."""
    m = c.mode[j]
    if m == PLASTIC:
        _unload(c, j, d)
    else:  # ELASTIC reaches d_y, UNLOADED reaches d_max: onto the plastic line
        c.mode[j] = PLASTIC
    return c.mode[j]


# ------------------------------------------------ the central difference's rule
@inline
def step(c, j, d, d_prev):
    """The branch of contact ``j`` at the step's new overlap ``d`` (``d_prev``: the last one).

    Loading beyond the largest overlap so far and beyond ``d_y``: the plastic
    line; a plastic contact whose overlap fell: the unloading branch from the
    last plastic overlap ``d_prev`` (the switch is resolved to the step, a
    first-order error in the switch time, as at the walls).
    """
    m = c.mode[j]
    if m == PLASTIC:
        if d < d_prev:
            _unload(c, j, d_prev)
    elif m == UNLOADED:
        if d > c.d_max[j]:
            c.mode[j] = PLASTIC
    elif d > c.d_y[j]:
        c.mode[j] = PLASTIC


def stiffness_bound(delta, d_y):
    """The stiffest a contact gets (in Kn units) while its force stays below Hertz's at ``delta``.

    For the central difference's stability limit.  Below yield, Hertz's
    ``1.5 sqrt(delta)``; beyond, the unloading branch from the force
    ``phi = delta^1.5`` is the stiffest, ``1.5 k_p^(2/3) phi^(1/3)`` at its top
    (Thornton's plastic line lies below Hertz's curve, so a contact reaches
    that force, if at all, on it).
    """
    d_y = float(np.min(d_y))
    phi = delta ** 1.5
    if delta <= d_y:
        return 1.5 * math.sqrt(delta)
    sy = math.sqrt(d_y)
    kp = ((2.0 * phi + d_y * sy) / (3.0 * sy)) ** 0.75 / math.sqrt(phi)
    return 1.5 * kp ** (2.0 / 3.0) * phi ** (1.0 / 3.0)


# ---------------------------------------------- what the engine asks of a law
#: the law's own parameters (fields of :class:`~chainode.Chain`)
PARAMETERS = ("yield_pressure",)


def check_parameters(chain, vals):
    """The law's parameters of ``chain``, validated (``vals``: the chain's others, checked)."""
    from ..chain import _check_values

    if chain.yield_pressure is None:
        raise ValueError("contact='thornton' needs yield_pressure (the limiting contact "
                         "pressure p_y, Pa)")
    out = {"yield_pressure": _check_values("yield_pressure", chain.yield_pressure, chain.n,
                                           positive=True)}
    if vals.get("damping"):
        raise ValueError(f"damping={vals['damping']} with contact='thornton': the "
                         "viscoelastic damping is a law of Hertz contacts; use one or "
                         "the other")
    return out


def check_chain(chain):
    """A precompressed chain must not start yielded (its static overlaps below ``d_y``)."""
    if chain.precompression > 0.0:
        over = chain.static_overlaps >= chain.yield_overlaps
        if over.any():
            j = int(np.argmax(over))
            raise ValueError(f"precompression={chain.precompression} with yield_pressure="
                             f"{chain.yield_pressure!r}: the static overlap of contact {j} "
                             "already exceeds the yield overlap (the chain would start "
                             "yielded); lower the precompression or raise the yield pressure")


def yield_overlaps_of(chain):
    """The yield overlap of each contact of ``chain`` (m), shape (n - 1,).

    :func:`yield_overlap` with the smaller of the two spheres' ``yield_pressure``.
    """
    p = np.broadcast_to(np.asarray(chain.yield_pressure, float), (chain.n,))
    return yield_overlap(chain.kn_contacts, chain.contact_radii, np.minimum(p[:-1], p[1:]))


def loading_force_of(chain, d):
    """The contacts' force on the loading curve at overlaps ``d`` >= 0 (N)."""
    return loading_force(d, chain.yield_overlaps, chain.kn_contacts)


def state_for(chain) -> ThorntonContacts:
    """The law's state for a run of ``chain`` (its yield overlaps, see Chain.yield_overlaps)."""
    return new_state(chain.yield_overlaps)


def stiffest(chain, delta):
    """:func:`stiffness_bound` for the chain's softest-yielding contact."""
    return stiffness_bound(delta, chain.yield_overlaps)


def describe(state) -> dict:
    """The state at the end of a run, for ``Result.contact_state`` (copies)."""
    return {"branch": state.mode.copy(), "unload_overlap": state.d_max.copy(),
            "permanent_overlap": state.d_p.copy()}


@inline
def from_c(addresses, n, depth):
    """The state from the addresses of its arrays (:func:`c_arrays`), in a C callback."""
    a = carray(as_pointer(addresses), (7,), np.int64)
    m = n - 1
    f = np.float64
    return ThorntonContacts(carray(as_pointer(a[0]), (m,), f),
                            carray(as_pointer(a[1]), (m,), np.int8),
                            carray(as_pointer(a[2]), (m,), f), carray(as_pointer(a[3]), (m,), f),
                            carray(as_pointer(a[4]), (m,), f), carray(as_pointer(a[5]), (m,), f),
                            carray(as_pointer(a[6]), (m,), f))


def c_arrays(state):
    """(the addresses of the state's arrays, the depth :func:`from_c` takes: none)."""
    return np.array([a.ctypes.data for a in state], np.int64), 0


#: the law's operations, by the names of :data:`chainode.laws.NORMAL_OPS`
OPS = {"force": force, "contact": contact, "energy": energy, "stiffness": stiffness,
       "plastic_work": plastic_work, "guard": guard, "switch": switch, "step": step}
