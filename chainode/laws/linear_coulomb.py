"""The paper's wall law: a linear Mindlin spring capped by Coulomb's limit (stick/slip).

A wall-tangential sub-model (see :mod:`chainode.laws`) without memory: in
stick the force of both walls is ``-k s`` (``k = 2 k_t``, ``s = x -
anchor``), in slip the Coulomb force ``-+f`` (``f = 2 mu F_y``); MODEL.md
eqs. (2)-(4).  Its functions live in :mod:`chainode.physics`
(``wall_force``, ``wall_stiffness``, ``shear``, ``shear_energy``, ``guard``,
``stick_limit``), which the engine has called since the paper's model;
nothing is dissipated below full slip.
"""

from __future__ import annotations

__all__ = ["STATE", "state_for", "describe"]

#: no memory: the law's state is None
STATE = None


def state_for(chain):
    """The law's state for a run of ``chain``: none."""
    return None


def describe(state):
    """The end state for ``Result.wall_state``: none."""
    return None
