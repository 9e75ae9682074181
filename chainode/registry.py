"""The integrators by ``method`` name: the one list a new integrator is added to.

Everything that offers a choice of integrator reads it from here:
:func:`chainode.simulate`, the flat keys of a case (:mod:`chainode.case`:
``python -m chainode run``, the sweeps), the studies' ``--method`` and
:func:`chainode.compare.compare`.  As in scipy's ``solve_ivp``, a method
is a registered name or an :class:`~chainode.Integrator` subclass itself
(an integrator being written need not be registered to be run).

To add an integrator: write its module against the contract of
:class:`chainode.Integrator` (a numbered checklist), and add its class to
:data:`INTEGRATORS` below.
"""

from __future__ import annotations

from .central import CentralDifferenceIntegrator
from .cvode import CvodeIntegrator
from .integrators import Integrator
from .scipy_ivp import ScipyIntegrator

__all__ = ["INTEGRATORS", "METHODS", "integrator_class", "options_for", "option_keys",
           "all_option_keys"]

#: the integrators by ``method`` name, the default first
INTEGRATORS = {cls.name: cls for cls in (CvodeIntegrator, CentralDifferenceIntegrator,
                                         ScipyIntegrator)}
#: the registered ``method`` names
METHODS = tuple(INTEGRATORS)


def integrator_class(method) -> type:
    """The integrator class of ``method`` (a registered name or an Integrator subclass)."""
    if isinstance(method, type) and issubclass(method, Integrator):
        return method
    if not isinstance(method, str) or method not in INTEGRATORS:
        raise ValueError(f"method must be one of {METHODS} or an Integrator subclass, "
                         f"got {method!r}")
    return INTEGRATORS[method]


def options_for(method, options=None, **kwargs):
    """The option record of ``method``: ``options`` (a record or a dict) updated by ``kwargs``."""
    cls = integrator_class(method).Options
    if options is None:
        return cls(**kwargs)
    if isinstance(options, dict):
        return cls(**{**options, **kwargs})
    if not isinstance(options, cls):
        raise TypeError(f"options must be a {cls.__name__} for method={method_name(method)!r}, "
                        f"got {type(options).__name__}")
    return options.replace(**kwargs) if kwargs else options


def method_name(method) -> str:
    """The ``method`` name of a registered name or an Integrator subclass."""
    return integrator_class(method).name


def option_keys(method) -> list:
    """The option keys (field names) of ``method``'s record, in its table's order."""
    return [f.name for f in integrator_class(method).Options.FIELDS]


def all_option_keys() -> list:
    """Every registered method's option keys, sorted (a key may belong to several)."""
    return sorted({k for m in METHODS for k in option_keys(m)})
