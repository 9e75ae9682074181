"""Contact laws as sub-models: each law one module, chosen by name on the chain.

A law's module holds, in one place:

* ``STATE``: the class of its state (constants and history; a named tuple
  of arrays), or None for the paper's laws (no history);
* ``OPS``: its operations by the names of :data:`NORMAL_OPS` (a normal law:
  the force between neighbouring spheres) or :data:`WALL_OPS` (a
  wall-tangential law), with those signatures: force, stored energy,
  stiffness (Jacobian, jerk), dissipated work (a closed form of the state),
  the guards CVODE finds as roots and the switch at one, the central
  difference's step rule;
* ``state_for(chain)``, ``describe(state)``, ``stiffest(chain, delta)``
  (normal laws: for the stability limit) and, for CVODE, ``from_c(addresses,
  n, depth)`` and ``c_arrays(state)`` (the state through the C callbacks'
  user data, :mod:`chainode._capi`).

The engine calls only the dispatchers made here (``contact_law_force``,
``wall_law_force`` ...): numba picks the module from the type of the state
it is given, so the choice compiles away (the paper's chain runs the same
code as before sub-models).  A third law: its module plus its line in
:data:`NORMAL_LAWS` or :data:`WALL_LAWS` (see ``docs/engine.md``).
"""

from __future__ import annotations

from numba import types
from numba.extending import overload

__all__ = ["WALL_LAWS", "wall_law_force", "wall_law_sample", "wall_law_stiffness",
           "wall_law_guard", "wall_memory_count", "NORMAL_LAWS",
           "law_module", "contact_law_force", "contact_law",
           "contact_law_energy",
           "contact_law_stiffness", "contact_law_work", "contact_law_guard",
           "contact_law_switch", "contact_law_step", "contact_guard_count", "wall_law_module",
           "wall_law_switch", "wall_law_step", "NORMAL_OPS", "WALL_OPS"]

#: what the engine asks of a normal law: operation -> its arguments (``c`` the
#: law's state, ``j`` the contact, ``d`` its overlap, ``k`` its stiffness Kn)
NORMAL_OPS = {"force": "c, j, d, k", "contact": "c, j, d, k", "energy": "c, j, d, k",
              "stiffness": "c, j, d, k", "plastic_work": "c, j, d, k",
              "guard": "c, j, d, dd", "switch": "c, j, d", "step": "c, j, d, d_prev"}
#: ... and of a wall law (``w`` its state, ``i`` the sphere, ``k``, ``f`` the
#: walls' stick stiffness and Coulomb force, ``s_max = f / k``, ``km``, ``fm``
#: the same per unit mass); ``step`` is the central difference's rule
WALL_OPS = {"force": "w, i, x, mode, anchor, k, f, s_max",
            "stiffness": "w, i, x, mode, k, s_max",
            "guard": "w, i, x, v, mode, anchor, limit, s_max",
            "sample": "w, i, x, mode, anchor, k, f, km, fm, s_max",
            "switch": "w, i, x, v, mode, f, s_max",
            "step": "w, i, s, dx, x_old, x_new, mode, s_max, f, k"}

from . import hertz, linear_coulomb, mindlin_deresiewicz, thornton  # noqa: E402

#: the normal sub-models by name (``Chain(contact=...)``)
NORMAL_LAWS = {"hertz": hertz, "thornton": thornton}
#: the wall-tangential sub-models by name (``Chain(wall_friction=...)``)
WALL_LAWS = {"linear_coulomb": linear_coulomb, "mindlin_deresiewicz": mindlin_deresiewicz}


#: what else a law's module must have (besides STATE and OPS): its state for a
#: run and at the end, its state through the C callbacks, and (normal laws)
#: what the stability limit and the largest force felt need
HOOKS = {"contact": ("state_for", "describe", "from_c", "c_arrays", "stiffest",
                     "loading_force_of"),
         "wall": ("state_for", "describe", "from_c", "c_arrays")}


def _check_registry(registry, ops, kind):
    """Every law names its state and has every operation (a newcomer's law, checked at import)."""
    for name, mod in registry.items():
        missing = [op for op in ops if op not in getattr(mod, "OPS", {})]
        missing += [h for h in ("STATE", *HOOKS[kind]) if not hasattr(mod, h)]
        if missing:
            raise TypeError(f"{kind} law {name!r} ({mod.__name__}) lacks {', '.join(missing)}")
    if sum(mod.STATE is None for mod in registry.values()) > 1:
        raise TypeError(f"only one {kind} law may have no state (it is told apart by its type)")


_check_registry(NORMAL_LAWS, NORMAL_OPS, "contact")
_check_registry(WALL_LAWS, WALL_OPS, "wall")


def _module_of_state(registry, state, kind):
    """The module of ``registry`` whose ``STATE`` is the class of ``state`` (None: no state)."""
    for mod in registry.values():
        if (state is None and mod.STATE is None) or \
                (mod.STATE is not None and type(state) is mod.STATE):
            return mod
    raise TypeError(f"no {kind} law has the state {type(state).__name__}")


def _module_of_type(registry, t):
    """The module of ``registry`` whose ``STATE`` numba types as ``t`` (None: not one)."""
    for mod in registry.values():
        if mod.STATE is None and isinstance(t, types.NoneType):
            return mod
        if mod.STATE is not None and isinstance(t, types.BaseNamedTuple) \
                and t.instance_class is mod.STATE:
            return mod
    return None


def law_module(state):
    """The sub-model module of a contact state (None: Hertz)."""
    return _module_of_state(NORMAL_LAWS, state, "contact")


def wall_law_module(state):
    """The wall sub-model module of a wall state (None: the paper's linear spring)."""
    return _module_of_state(WALL_LAWS, state, "wall")


def _dispatcher(registry, kind, op, args, name):
    """``name(state, ...)``: the ``op`` of the law whose state it is given, in Python and numba.

    (Made from the signature in NORMAL_OPS or WALL_OPS: the overload's
    implementation must take the same arguments as the function.)
    """
    def lookup(state):  # (in Python: the law of this state)
        return _module_of_state(registry, state, kind).OPS[op]

    def impl_of(t):  # (in numba, at typing: the law of this type, None if not a law's)
        mod = _module_of_type(registry, t)
        return None if mod is None else mod.OPS[op]

    first = args.split(",")[0]
    ns = {"__name__": __name__, "lookup": lookup, "impl_of": impl_of}
    src = (f"def {name}({args}):\n"
           f"    return lookup({first})({args})\n"
           f"def typer({args}):\n"
           f"    impl = impl_of({first})\n"
           f"    if impl is None:\n"
           f"        return None\n"
           f"    return lambda {args}: impl({args})\n")
    exec(compile(src, __file__, "exec"), ns)
    python = ns[name]
    python.__doc__ = f"The {kind} law's ``{op}({args})`` (dispatched on the state's type)."
    overload(python, inline="always")(ns["typer"])
    return python


def _normal(op):
    return _dispatcher(NORMAL_LAWS, "contact", op, NORMAL_OPS[op],
                       "contact_law" if op == "contact" else f"contact_law_{op}")


def _wall(op):
    return _dispatcher(WALL_LAWS, "wall", op, WALL_OPS[op], f"wall_law_{op}")


contact_law_force = _normal("force")
contact_law = _normal("contact")
contact_law_energy = _normal("energy")
contact_law_stiffness = _normal("stiffness")
contact_law_work = _normal("plastic_work")
contact_law_guard = _normal("guard")
contact_law_switch = _normal("switch")
contact_law_step = _normal("step")

wall_law_force = _wall("force")
wall_law_stiffness = _wall("stiffness")
wall_law_guard = _wall("guard")
#: (force, stiffness, shear, microslip work) of a sphere's walls at once: the
#: force and stiffness with ``km``, ``fm``, the shear and microslip with ``k``,
#: ``f`` (Mindlin-Deresiewicz: one square root, not four)
wall_law_sample = _wall("sample")
wall_law_switch = _wall("switch")
wall_law_step = _wall("step")


def contact_guard_count(state, n):
    """Root functions the contact law needs for ``n`` spheres: one per contact, 0 for Hertz."""
    return 0 if state is None else n - 1


@overload(contact_guard_count, inline="always")
def _contact_guard_count(state, n):
    if isinstance(state, types.NoneType):
        return lambda state, n: 0
    return lambda state, n: n - 1


def wall_memory_count(walls):
    """1 if the wall law has a memory (its own switch rule), 0 for the paper's."""
    return 0 if walls is None else 1


@overload(wall_memory_count, inline="always")
def _wall_memory_count(walls):
    if isinstance(walls, types.NoneType):
        return lambda walls: 0
    return lambda walls: 1
