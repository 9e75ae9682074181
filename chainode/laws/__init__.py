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

__all__ = ["WALL_LAWS", "wall_law_force", "wall_law_sample", "wall_law_stiffness", "wall_law_shear",
           "wall_law_microslip", "wall_law_guard", "wall_memory_count", "NORMAL_LAWS",
           "law_module", "contact_law_force", "contact_law",
           "contact_law_energy",
           "contact_law_stiffness", "contact_law_work", "contact_law_guard",
           "contact_law_switch", "contact_law_step", "contact_guard_count", "wall_law_module"]

#: the normal sub-models by name (``Chain(contact=...)``)
NORMAL_LAWS = {"hertz": hertz, "thornton": thornton}


def _module_of_state(registry, state, kind):
    """The module of ``registry`` whose ``STATE`` is the class of ``state`` (None: no state)."""
    for mod in registry.values():
        if (state is None and mod.STATE is None) or \
                (mod.STATE is not None and type(state) is mod.STATE):
            return mod
    raise TypeError(f"no {kind} law has the state {type(state).__name__}")


def law_module(state):
    """The sub-model module of a contact state (None: Hertz)."""
    return _module_of_state(NORMAL_LAWS, state, "contact")


def _module_of_type(t):
    for mod in NORMAL_LAWS.values():
        if mod.STATE is None and isinstance(t, types.NoneType):
            return mod
        if mod.STATE is not None and isinstance(t, types.BaseNamedTuple) \
                and t.instance_class is mod.STATE:
            return mod
    return None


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


# ------------------------------------------------------- wall-tangential laws
from . import linear_coulomb, mindlin_deresiewicz  # noqa: E402


class _Physics:
    """``chainode.physics``, imported when first used (it imports this module)."""

    def __getattr__(self, name):
        from .. import physics
        return getattr(physics, name)


_ph = _Physics()

#: the wall-tangential sub-models by name (``Chain(wall_friction=...)``)
WALL_LAWS = {"linear_coulomb": linear_coulomb, "mindlin_deresiewicz": mindlin_deresiewicz}
_MD = mindlin_deresiewicz


def wall_law_module(state):
    """The wall sub-model module of a wall state (None: the paper's linear spring)."""
    return _module_of_state(WALL_LAWS, state, "wall")


def _is_md(t):
    return isinstance(t, types.BaseNamedTuple) and t.instance_class is _MD.STATE


def wall_law_force(walls, i, x, mode, anchor, k, f, s_max):
    """Force of both walls on sphere ``i`` (``k``, ``f``: stick stiffness, Coulomb force)."""
    if walls is None:
        return _ph.wall_force(x, mode, anchor, k, f)
    if mode != 0:
        return -(mode * f)
    return -_MD.load(walls, i, x, f, _MD.full_slip_displacement(s_max))


@overload(wall_law_force, inline="always")
def _wall_law_force(walls, i, x, mode, anchor, k, f, s_max):
    if isinstance(walls, types.NoneType):
        wf = _ph.wall_force
        return lambda walls, i, x, mode, anchor, k, f, s_max: wf(x, mode, anchor, k, f)
    if _is_md(walls):
        def impl(walls, i, x, mode, anchor, k, f, s_max):
            if mode != 0:
                return -(mode * f)
            return -_MD.load(walls, i, x, f, 1.5 * s_max)
        return impl
    return None


def wall_law_stiffness(walls, i, x, mode, k, s_max):
    """-d(wall force)/dx of sphere ``i``."""
    if walls is None or mode != 0:
        return _ph.wall_stiffness(mode, k)
    return _MD.stiffness(walls, i, x, k, 1.5 * s_max)


@overload(wall_law_stiffness, inline="always")
def _wall_law_stiffness(walls, i, x, mode, k, s_max):
    if isinstance(walls, types.NoneType):
        ws = _ph.wall_stiffness
        return lambda walls, i, x, mode, k, s_max: ws(mode, k)
    if _is_md(walls):
        def impl(walls, i, x, mode, k, s_max):
            if mode != 0:
                return 0.0
            return _MD.stiffness(walls, i, x, k, 1.5 * s_max)
        return impl
    return None


def wall_law_shear(walls, i, x, mode, anchor, k, f, s_max):
    """The shear of sphere ``i``: the paper's ``s``, or (microslip) ``T / k``.

    (``T / k``: the equivalent spring's, whose energy ``k s^2 / 2`` is the
    ledger's ``shear`` term either way.)
    """
    if walls is None:
        return _ph.shear(x, mode, anchor, s_max)
    return -wall_law_force(walls, i, x, mode, anchor, k, f, s_max) / k


@overload(wall_law_shear, inline="always")
def _wall_law_shear(walls, i, x, mode, anchor, k, f, s_max):
    if isinstance(walls, types.NoneType):
        sh = _ph.shear
        return lambda walls, i, x, mode, anchor, k, f, s_max: sh(x, mode, anchor, s_max)
    if _is_md(walls):
        def impl(walls, i, x, mode, anchor, k, f, s_max):
            if mode != 0:
                return mode * s_max
            return _MD.load(walls, i, x, f, 1.5 * s_max) / k
        return impl
    return None


def wall_law_microslip(walls, i, x, mode, k, f, s_max):
    """Microslip work of sphere ``i`` (J; 0 for the paper's linear spring)."""
    if walls is None:
        return 0.0
    return _MD.microslip(walls, i, x, mode, f, k, 1.5 * s_max)


@overload(wall_law_microslip, inline="always")
def _wall_law_microslip(walls, i, x, mode, k, f, s_max):
    if isinstance(walls, types.NoneType):
        return lambda walls, i, x, mode, k, f, s_max: 0.0
    if _is_md(walls):
        return lambda walls, i, x, mode, k, f, s_max: _MD.microslip(walls, i, x, mode, f, k,
                                                                    1.5 * s_max)
    return None


def wall_law_guard(walls, i, x, v, mode, anchor, limit, s_max):
    """Switching function of walled sphere ``i``, positive while its branch (mode) holds."""
    if walls is None:
        return _ph.guard(x, v, mode, anchor, limit)
    return _MD.guard(walls, i, x, v, mode, 1.5 * s_max)


@overload(wall_law_guard, inline="always")
def _wall_law_guard(walls, i, x, v, mode, anchor, limit, s_max):
    if isinstance(walls, types.NoneType):
        gd = _ph.guard
        return lambda walls, i, x, v, mode, anchor, limit, s_max: gd(x, v, mode, anchor, limit)
    if _is_md(walls):
        return lambda walls, i, x, v, mode, anchor, limit, s_max: _MD.guard(walls, i, x, v, mode,
                                                                            1.5 * s_max)
    return None


def wall_law_sample(walls, i, x, mode, anchor, k, f, km, fm, s_max):
    """Sphere ``i``'s walls at once: (force, stiffness, shear, microslip work).

    The force and stiffness with ``km``, ``fm`` (the observers' per-mass
    constants, or ``k``, ``f`` again), the shear and microslip with ``k``,
    ``f``: what :func:`wall_law_force`, :func:`wall_law_stiffness`,
    :func:`wall_law_shear` and :func:`wall_law_microslip` give, from one
    evaluation of the law's curve (Mindlin-Deresiewicz: one square root,
    not four).
    """
    sample = _paper_sample if walls is None else _md_sample
    return sample(walls, i, x, mode, anchor, k, f, km, fm, s_max)


def _paper_sample(walls, i, x, mode, anchor, k, f, km, fm, s_max):
    return (wall_law_force(walls, i, x, mode, anchor, km, fm, s_max),
            wall_law_stiffness(walls, i, x, mode, km, s_max),
            wall_law_shear(walls, i, x, mode, anchor, k, f, s_max), 0.0)


def _md_sample(walls, i, x, mode, anchor, k, f, km, fm, s_max):
    return _MD.sample(walls, i, x, mode, k, f, km, fm, s_max)


@overload(wall_law_sample, inline="always")
def _wall_law_sample(walls, i, x, mode, anchor, k, f, km, fm, s_max):
    if isinstance(walls, types.NoneType):
        return _paper_sample
    return _md_sample if _is_md(walls) else None


def wall_memory_count(walls):
    """1 if the wall law has a memory (its own switch rule), 0 for the paper's."""
    return 0 if walls is None else 1


@overload(wall_memory_count, inline="always")
def _wall_memory_count(walls):
    if isinstance(walls, types.NoneType):
        return lambda walls: 0
    return lambda walls: 1
