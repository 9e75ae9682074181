"""Contact laws as sub-models: each law one module, chosen by name on the chain.

A *normal* sub-model (the force between neighbouring spheres) is a module
with, in one place:

* ``STATE``: the class of its per-contact state (constants and history),
  or None for a law without history (Hertz);
* ``force(c, j, d, k)``, ``contact(c, j, d, k)`` (force, stored energy),
  ``energy``, ``stiffness`` (for the Jacobian and the jerk) and
  ``plastic_work(c, j, d, k)`` (the work it has dissipated, a closed form of
  its state), for contact ``j`` at overlap ``d`` with stiffness ``k`` (Kn);
* ``guard(c, j, d, dd)`` and ``switch(c, j, d)``: its branch changes as
  roots for CVODE; ``step(c, j, d, d_prev)``: the central difference's rule;
* ``BRANCH_NAMES``.

The engine calls only the dispatchers below (``contact_law_force`` ...):
numba picks the module from the type of the state it is given, so the
choice compiles away (the Hertz chain's kernels are the same code as
before sub-models).  A third law: its module here plus its line in
:data:`NORMAL_LAWS`, see ``docs/engine.md``.
"""

from __future__ import annotations

from numba import types
from numba.extending import overload

from . import hertz, thornton

__all__ = ["NORMAL_LAWS", "law_module", "contact_law_force", "contact_law", "contact_law_energy",
           "contact_law_stiffness", "contact_law_work", "contact_law_guard",
           "contact_law_switch", "contact_law_step", "contact_guard_count", "has_history"]

#: the normal sub-models by name (``Chain(contact=...)``)
NORMAL_LAWS = {"hertz": hertz, "thornton": thornton}


def law_module(state):
    """The sub-model module of a contact state (None: Hertz)."""
    for mod in NORMAL_LAWS.values():
        if (state is None and mod.STATE is None) or \
                (mod.STATE is not None and type(state) is mod.STATE):
            return mod
    raise TypeError(f"no contact law has the state {type(state).__name__}")


def _module_of_type(t):
    for mod in NORMAL_LAWS.values():
        if mod.STATE is None and isinstance(t, types.NoneType):
            return mod
        if mod.STATE is not None and isinstance(t, types.BaseNamedTuple) \
                and t.instance_class is mod.STATE:
            return mod
    return None


def has_history(state) -> bool:
    """Whether the law of ``state`` has branches (roots for CVODE)."""
    return state is not None


def _hertz_force(c, j, d, k):
    return hertz.contact_force(d, k)


def _hertz_contact(c, j, d, k):
    return hertz.contact(d, k)


def _hertz_energy(c, j, d, k):
    return hertz.contact_energy(d, k)


def _hertz_stiffness(c, j, d, k):
    return hertz.contact_stiffness(d, k)


def _zero4(c, j, d, k):
    return 0.0


def _one4(c, j, d, dd):
    return 1.0


def _keep3(c, j, d):
    return 0


def _nothing4(c, j, d, d_prev):
    return None


#: what Hertz (no state) does for each operation
_HERTZ = {"force": _hertz_force, "contact": _hertz_contact, "energy": _hertz_energy,
          "stiffness": _hertz_stiffness, "plastic_work": _zero4, "guard": _one4,
          "switch": _keep3, "step": _nothing4}


def _dispatcher(op: str, nargs: int):
    """A function ``f(state, ...)`` that calls the sub-model's ``op``, in Python and in numba."""
    def python(state, *args):
        mod = law_module(state)
        if mod.STATE is None:
            return _HERTZ[op](state, *args)
        return getattr(mod, op)(state, *args)

    python.__name__ = f"contact_law_{op}"
    python.__doc__ = f"The contact law's ``{op}`` (dispatched on the state's type)."

    def impl_for(state):
        mod = _module_of_type(state)
        if mod is None:
            return None
        return _njit_hertz[op] if mod.STATE is None else getattr(mod, op)

    if nargs == 3:
        def typer(state, a, b):
            impl = impl_for(state)
            return None if impl is None else (lambda state, a, b: impl(state, a, b))
    else:
        def typer(state, a, b, c):
            impl = impl_for(state)
            return None if impl is None else (lambda state, a, b, c: impl(state, a, b, c))

    overload(python, inline="always")(typer)
    return python


from .._compile import inline as _inline  # noqa: E402

_njit_hertz = {k: _inline(f) for k, f in _HERTZ.items()}

contact_law_force = _dispatcher("force", 4)
contact_law = _dispatcher("contact", 4)
contact_law_energy = _dispatcher("energy", 4)
contact_law_stiffness = _dispatcher("stiffness", 4)
contact_law_work = _dispatcher("plastic_work", 4)
contact_law_guard = _dispatcher("guard", 4)
contact_law_switch = _dispatcher("switch", 3)
contact_law_step = _dispatcher("step", 4)


def contact_guard_count(state, n):
    """Root functions the contact law needs for ``n`` spheres: one per contact, 0 for Hertz."""
    return 0 if state is None else n - 1


@overload(contact_guard_count, inline="always")
def _contact_guard_count(state, n):
    if isinstance(state, types.NoneType):
        return lambda state, n: 0
    return lambda state, n: n - 1
