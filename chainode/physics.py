"""The model's constants and the shared kernels (shear displacement, energy ledger).

The continuous state of sphere ``i`` (array index, striker = 0) is its
displacement ``x_i`` from the touching start position and its velocity
``v_i``.  The wall contacts add a discrete state: the mode (stick, slip+,
slip-) and, in stick, the *anchor* ``a_i``, the position at which the shear
displacement would be zero: ``s_i = x_i - a_i`` while sticking, ``+-s_max``
while slipping (MODEL.md rule (4): ``ds = dx`` below the cap).  The wall force
is ``-2 k_t s_i``; in slip this is the Coulomb force ``-+2 mu F_y``.

Keeping ``s`` out of the ODE state matters: the force is continuous at every
switch, and at slip -> stick (where ``v = 0``) even its time derivative is, so
the integrator's history stays valid there and no restart is needed.

Parameters travel as one float array ``p`` (see :func:`pack_params`) so the
kernels take few arguments and stay cheap to call.  The CVODE-side kernels
(right-hand side, Jacobian, guards, peak tracking) are in
:mod:`chainode._tracker`, the central-difference loop in
:mod:`chainode._cd_kernel`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["STICK", "SLIP_POS", "SLIP_NEG", "MODE_NAMES", "pack_params"]

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
MODE_NAMES = {STICK: "stick", SLIP_POS: "slip+", SLIP_NEG: "slip-"}

# indices into the parameter array
P_KN, P_M, P_K2, P_F2, P_SMAX, P_E0, P_GH, P_W0 = range(8)
N_PARAMS = 8

#: relative width of the stick band beyond s_max: the stick guard is
#: ``s_max (1 + GUARD_BAND) - |s|``.  A sphere that re-sticks at ``s = s_max``
#: then starts with a guard of ``GUARD_BAND * s_max > 0`` instead of an exact
#: zero (which CVODE would report as "root functions identically 0").  1e-12 of
#: s_max (~1e-18 m) is far below any tolerance the solvers reach, and far above
#: the rounding of ``x - anchor`` (an ulp of the displacement, ~1e-21 m).
GUARD_BAND = 1e-12



def pack_params(chain) -> np.ndarray:
    """Pack the derived constants of a :class:`~chainode.Chain` for the kernels."""
    p = np.zeros(N_PARAMS)
    p[P_KN] = chain.kn
    p[P_M] = chain.mass
    p[P_K2] = 2.0 * chain.k_t if chain.frictional else 0.0
    p[P_F2] = 2.0 * chain.mu * chain.normal_force if chain.frictional else 0.0
    p[P_SMAX] = chain.s_max
    p[P_E0] = chain.energy_in
    p[P_GH] = chain.s_max * (1.0 + GUARD_BAND)
    p[P_W0] = 1.0 if chain.frictional else float(chain.n)  # first walled index
    return p


@njit(cache=True)
def shear(x, mode, anchor, p, s):
    """Wall shear displacement: ``x - anchor`` in stick, ``+-s_max`` in slip."""
    n = x.size
    smax = p[P_SMAX]
    for i in range(n):
        s[i] = 0.0
    for i in range(int(p[P_W0]), n):
        m = mode[i]
        s[i] = x[i] - anchor[i] if m == 0 else m * smax


@njit(cache=True)
def ledger(x, v, s, p, work):
    """Energy ledger (kinetic, Hertz elastic, wall-shear elastic, friction work).

    ``work`` is the friction work so far; returns the four terms and the
    residual ``(sum - E0) / E0``.
    """
    n = x.size
    kn = p[P_KN]
    k2 = p[P_K2]
    ke = 0.0
    for i in range(n):
        ke += v[i] * v[i]
    ke *= 0.5 * p[P_M]
    he = 0.0
    for i in range(n - 1):
        d = x[i] - x[i + 1]
        if d > 0.0:
            he += d * d * math.sqrt(d)
    he *= 0.4 * kn
    se = 0.0
    for i in range(int(p[P_W0]), n):
        se += s[i] * s[i]
    se *= 0.5 * k2
    e0 = p[P_E0]
    return ke, he, se, work, (ke + he + se + work - e0) / e0
