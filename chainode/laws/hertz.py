"""Hertz's elastic sphere contact: the paper's normal law (MODEL.md eq. 1).

A normal sub-model (see :mod:`chainode.laws`) without history: force
``k d^1.5`` and energy ``2/5 k d^2.5`` for an overlap ``d > 0`` (no
tension), ``k`` the contact's Kn (or Kn / m for an acceleration).  The
classic two-argument functions (``contact(d, k)`` ...) are also what the
far-end wall (sphere on plane) and the viscoelastic damping use;
:mod:`chainode.physics` re-exports them.
"""

from __future__ import annotations

import math

from .._compile import inline

__all__ = ["in_contact", "contact", "contact_force", "contact_energy", "contact_stiffness",
           "STATE", "BRANCH_NAMES", "OPS"]

#: no history: the law's state is None
STATE = None
BRANCH_NAMES = {0: "elastic"}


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


# ---------------------------------------------- what the engine asks of a law
def state_for(chain):
    """The law's state for a run of ``chain``: none (no history)."""
    return None


def loading_force_of(chain, d):
    """The contacts' force at overlaps ``d`` >= 0 (N): ``Kn d^1.5``."""
    return chain.kn_contacts * d**1.5


def stiffest(chain, delta):
    """The stiffest a contact gets (Kn units) at forces up to Hertz's at ``delta``."""
    return 1.5 * math.sqrt(delta)


def describe(state):
    """The law's state at the end of a run, for ``Result.contact_state``: none."""
    return None


@inline
def _force(c, j, d, k):
    return contact_force(d, k)


@inline
def _contact(c, j, d, k):
    return contact(d, k)


@inline
def _energy(c, j, d, k):
    return contact_energy(d, k)


@inline
def _stiffness(c, j, d, k):
    return contact_stiffness(d, k)


@inline
def _plastic_work(c, j, d, k):
    return 0.0


@inline
def _guard(c, j, d, dd):
    return 1.0


@inline
def _switch(c, j, d):
    return 0


@inline
def _step(c, j, d, d_prev):
    return None


@inline
def from_c(addresses, n, depth):
    """The state in a C callback: none."""
    return None


def c_arrays(state):
    """No arrays to pass to the C callbacks."""
    return None, 0


#: the law's operations, by the names of :data:`chainode.laws.NORMAL_OPS`
OPS = {"force": _force, "contact": _contact, "energy": _energy, "stiffness": _stiffness,
       "plastic_work": _plastic_work, "guard": _guard, "switch": _switch, "step": _step}
