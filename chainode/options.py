"""Integrator options as validated, frozen records: one defaults table, one check.

Each integrator has one record class (:class:`CvodeOptions`,
:class:`CentralDifferenceOptions`).  Its fields, defaults, checks and
documentation are written once, in the table at the top of the class;
construction checks every field (the type before the value) and rejects an
unknown key by name.  A record is carried whole to the integrator and its
settings are written into :attr:`chainode.SolverStats.settings` from it.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

__all__ = ["CvodeOptions", "CentralDifferenceOptions", "NONLIN_CONV_COEF", "SAMPLE_FRACTION",
           "default_step_budget", "DEFAULT_VECTOR_OPS",
           "MAX_STEP_FRACTION", "DEFAULT_DT", "OptionField"]

#: CVODE's own nonlinear convergence coefficient (used when none is given).
#: A looser 0.8 (about 1.35 instead of 1.9 right-hand sides per step: mostly
#: one corrector pass) was measured on the accuracy study's five cases: at
#: rtol 1e-8 it gives smaller energy-residual, dissipated-fraction and peak
#: errors in all five, but its errors fall with rtol less regularly, so it is
#: an option, not the default; the accuracy study sweeps both.
NONLIN_CONV_COEF = 0.1
#: default ``max_step`` as a fraction of :attr:`Chain.contact_time`: no guard
#: can change sign twice inside one step (CVODE would miss both crossings)
MAX_STEP_FRACTION = 1.0 / 20.0
#: the paper's central-difference step (s)
DEFAULT_DT = 2e-8
#: default interval of the peak-tracking samples (:mod:`chainode._observer`),
#: as a fraction of the contact time.  The quintic Hermite through two
#: samples ``h`` apart misses a pulse of angular frequency ``omega`` by at
#: most ``(h omega)^6 / (720 * 64)`` of its amplitude: for ``h = T_c / 100``
#: and ``omega = 2 pi / T_c`` that is ~1e-12, below every CVODE tolerance used
#: here.  Steps longer than this are sampled at every step end.
SAMPLE_FRACTION = 1.0 / 100.0


def default_step_budget(t_end: float, max_step: float) -> int:
    """Accepted steps allowed to ``t_end`` at ``max_step``: 10 times the fewest, plus 100000."""
    return int(10 * t_end / max_step) + 100_000


# ------------------------------------------------------------------ checks
def _real(name, v):
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def positive(name, v):
    """A finite real number > 0."""
    v = _real(name, v)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {v}")
    return v


def non_negative(name, v):
    """A finite real number >= 0."""
    v = _real(name, v)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {v}")
    return v


def integer(lo, hi=None):
    """An int in [lo, hi]."""
    def check(name, v):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise TypeError(f"{name} must be an int, got {type(v).__name__}")
        v = int(v)
        if v < lo or (hi is not None and v > hi):
            rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise ValueError(f"{name} must be an int {rng}, got {v}")
        return v
    return check


def choice(*values):
    """One of ``values`` (strings)."""
    def check(name, v):
        if not isinstance(v, str):
            raise TypeError(f"{name} must be a str, got {type(v).__name__}")
        if v not in values:
            raise ValueError(f"{name} must be one of {values}, got {v!r}")
        return v
    return check


def boolean(name, v):
    """True or False."""
    if not isinstance(v, bool):
        raise TypeError(f"{name} must be True or False, got {type(v).__name__}")
    return v


def optional(check):
    """None, or what ``check`` accepts."""
    def opt(name, v):
        return None if v is None else check(name, v)
    return opt


def rtol_range(name, v):
    """A relative tolerance in [1e-14, 1e-2]."""
    v = positive(name, v)
    if not 1e-14 <= v <= 1e-2:
        raise ValueError(f"{name} must be within [1e-14, 1e-2], got {v}")
    return v


def tolerances(name, v):
    """A positive scalar or a sequence of them (checked against the chain later)."""
    if isinstance(v, (str, bytes)):
        raise TypeError(f"{name} must be a number or a sequence of numbers, got str")
    if isinstance(v, numbers.Real) and not isinstance(v, bool):
        return positive(name, v)
    try:
        vals = tuple(positive(f"{name}[{k}]", x) for k, x in enumerate(v))
    except TypeError as exc:
        if "must be" in str(exc):
            raise
        raise TypeError(f"{name} must be a number or a sequence of numbers, "
                        f"got {type(v).__name__}") from None
    if not vals:
        raise ValueError(f"{name} must not be empty")
    return vals


@dataclass(frozen=True)
class OptionField:
    """One row of an options table: name, default, check and documentation."""

    name: str
    default: object
    check: object
    doc: str


def _remade(cls, fields: dict):
    """An option record made again from its fields (unpickling)."""
    return cls(**fields)


class _Options:
    """Base of the option records: construction from the class's ``FIELDS`` table."""

    FIELDS: tuple = ()
    __slots__ = ()

    def __init__(self, **options):
        names = [f.name for f in self.FIELDS]
        unknown = [k for k in options if k not in names]
        if unknown:
            raise TypeError(f"unknown option(s) for {type(self).__name__}: "
                            f"{', '.join(sorted(unknown))} (allowed: {', '.join(names)})")
        for f in self.FIELDS:
            object.__setattr__(self, f.name, f.check(f.name, options.get(f.name, f.default)))
        self._check_together()

    def _check_together(self):
        """Checks across fields (subclasses)."""

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is frozen; use .replace({name}=...)")

    def __reduce__(self):
        # pickled by its fields and made again by the constructor (a frozen
        # record cannot have its slots set one by one, as pickle would):
        # records go to the worker processes inside study cases
        return (_remade, (type(self), self.as_dict()))

    def replace(self, **changes):
        """A copy with some options changed (validated again)."""
        return type(self)(**{**self.as_dict(), **changes})

    def as_dict(self) -> dict:
        """The options as a plain dict."""
        return {f.name: getattr(self, f.name) for f in self.FIELDS}

    def changed(self) -> dict:
        """The options set away from their defaults (as ``as_dict``)."""
        blank = type(self)()
        return {k: v for k, v in self.as_dict().items() if v != getattr(blank, k)}

    def __eq__(self, other):
        return type(other) is type(self) and other.as_dict() == self.as_dict()

    def __hash__(self):
        return hash((type(self).__name__, tuple(self.as_dict().items())))

    def __repr__(self):
        changed = [f"{f.name}={getattr(self, f.name)!r}" for f in self.FIELDS
                   if getattr(self, f.name) != f.default]
        return f"{type(self).__name__}({', '.join(changed)})"

    @classmethod
    def documentation(cls) -> str:
        """The options table as text (name, default, meaning)."""
        return "\n".join(f"{f.name} (default {f.default!r}): {f.doc}" for f in cls.FIELDS)


#: the vector operations of ``vector_ops=None`` on the capi backend (the test
#: suite's ``--vector-ops sundials`` runs the rounding-sensitive tests with
#: the library's own, a second instruction mix on every machine)
DEFAULT_VECTOR_OPS = "numba"


class CvodeOptions(_Options):
    """Options of the CVODE integrator (``simulate(..., "cvode", **options)``).

    Every field, its default and meaning: :attr:`FIELDS` (also
    ``print(CvodeOptions.documentation())``).
    """

    FIELDS = (
        OptionField("rtol", 1e-8, rtol_range,
                    "relative tolerance; alone it sets the accuracy (absolute tolerances "
                    "follow from it, see chainode.default_atol)"),
        OptionField("atol", None, optional(tolerances),
                    "absolute tolerance overriding the derived ones: a scalar, or one per "
                    "state component [x_0, v_0, x_1, ...] (2 n entries)"),
        OptionField("integrator", "adams", choice("adams", "bdf"),
                    "CVODE's linear multistep family"),
        OptionField("max_step", None, optional(positive),
                    "largest step (s); default MAX_STEP_FRACTION of the contact time, so that "
                    "no guard changes sign twice within one step"),
        OptionField("max_order", None, optional(integer(1, 12)),
                    "highest order (Adams 1..12, BDF 1..5); default CVODE's (12, 5)"),
        OptionField("backend", None, optional(choice("capi", "sksundae")),
                    "'capi': compiled callbacks and a compiled loop on CVODE's C API "
                    "(default when available); 'sksundae': scikit-sundae's Python API with "
                    "Newton iteration and the analytic band Jacobian"),
        OptionField("restart", "rebuild", choice("rebuild", "always", "stick_to_slip"),
                    "what CVODE does at a switch: 'rebuild' (default) goes on with its "
                    "order and step, its history rebuilt in the new modes "
                    "(CVodeResizeHistory; capi backend; elsewhere 'always'); 'always' "
                    "restarts it at order 1 (CVodeReInit); 'stick_to_slip' restarts only "
                    "where a slip begins and steps on through slip -> stick (a momentum "
                    "residual ~1e3 x rtol and a bias of ~1e-9 in the dissipated fraction "
                    "that no tolerance removes)"),
        OptionField("max_events", 1_000_000, integer(1),
                    "more mode switches than this raise ChatteringError"),
        OptionField("vector_ops", None, optional(choice("numba", "sundials")),
                    "capi only: CVODE's hottest vector operations compiled for this CPU "
                    "('numba', the default) or the library's own ('sundials')"),
        OptionField("nonlin_conv_coef", None, optional(positive),
                    "capi only: CVODE's nonlinear convergence coefficient (default CVODE's "
                    "own, NONLIN_CONV_COEF = 0.1)"),
        OptionField("window", True, boolean,
                    "integrate only the spheres the wave has reached (the rest are exactly "
                    "at rest); False integrates the whole chain from the start"),
        OptionField("window_growth", "auto", choice("auto", "resize", "restart"),
                    "how the window grows: 'resize' keeps CVODE's order and step "
                    "(CVodeResizeHistory; capi backend, frictionless chains), 'restart' "
                    "starts a new instance at order 1; 'auto' resizes where it can"),
        OptionField("sample_dt", None, optional(non_negative),
                    "least time between two peak-tracking samples (s); default "
                    "SAMPLE_FRACTION (1/100) of the contact time; 0 samples every step"),
        OptionField("zeno_switches", 16, integer(2),
                    "an event storm is this many switches of one sphere ..."),
        OptionField("zeno_window", None, optional(positive),
                    "... within this time (s); default 1e-6 of the contact time"),
        OptionField("settle_rounds", 8, integer(1),
                    "rounds of guard re-evaluation at one root before ChatteringError"),
        OptionField("max_steps", None, optional(integer(1)),
                    "more accepted steps than this raise IntegrationError (a hang-like run); "
                    "default 10 t_end / max_step + 100000"),
    )
    __slots__ = tuple(f.name for f in FIELDS)

    def _check_together(self):
        if self.max_order is not None and self.integrator == "bdf" and self.max_order > 5:
            raise ValueError(f"max_order must be an int in [1, 5] for bdf, got {self.max_order}")
        if self.backend == "sksundae":
            given = [k for k in ("vector_ops", "nonlin_conv_coef") if getattr(self, k) is not None]
            if given:
                raise ValueError(f"{', '.join(given)} apply to backend='capi' only "
                                 "(scikit-sundae runs Newton iteration on its own vectors)")

    def resolved(self, chain) -> dict:
        """Every setting with its default for ``chain`` filled in (for SolverStats.settings).

        What depends on the machine (``backend`` None: capi where it loads;
        then ``vector_ops`` and ``nonlin_conv_coef``) is the integrator's
        decision (:meth:`chainode.CvodeIntegrator.check`), not a default.
        """
        d = self.as_dict()
        d.update(
            max_step=self.max_step or MAX_STEP_FRACTION * chain.contact_time,
            sample_dt=(SAMPLE_FRACTION * chain.contact_time if self.sample_dt is None
                       else self.sample_dt),
            zeno_window=self.zeno_window or 1e-6 * chain.contact_time,
        )
        return d

    def step_budget(self, settings, t_end) -> int:
        """``max_steps``, or its default for ``t_end`` with the resolved ``max_step``."""
        if self.max_steps is not None:
            return self.max_steps
        return default_step_budget(t_end, settings["max_step"])


class CentralDifferenceOptions(_Options):
    """Options of the central-difference integrator (``simulate(..., "central_difference")``)."""

    FIELDS = (
        OptionField("dt", DEFAULT_DT, positive,
                    "fixed step (s), below the stability limit (chainode.stability_limit)"),
        OptionField("max_events", 1_000_000, integer(1),
                    "more mode switches than this raise ChatteringError"),
        OptionField("ledger_every", 1, integer(1),
                    "evaluate the energy ledger's residual every this many steps"),
        OptionField("window", True, boolean,
                    "integrate only the spheres the wave has reached (those ahead are exactly "
                    "at rest: the result is the same bit for bit); False: every sphere at "
                    "every step"),
    )
    __slots__ = tuple(f.name for f in FIELDS)

    def resolved(self, chain) -> dict:
        """Every setting (nothing depends on the chain)."""
        return self.as_dict()
