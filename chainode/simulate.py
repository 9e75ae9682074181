"""The public entry point: :func:`simulate`."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .central import DEFAULT_DT, run_central_difference
from .chain import Chain
from .cvode import NONLIN_CONV_COEF, run_cvode

__all__ = ["simulate", "METHODS"]

METHODS = ("cvode", "central_difference")

_CVODE_OPTS = {"rtol", "atol", "integrator", "max_step", "max_order", "backend", "restart",
               "max_events", "vector_ops", "nonlin_conv_coef"}
_CD_OPTS = {"dt", "max_events"}


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return value


def simulate(chain: Chain, t_end: float, method: str = "cvode", *, t_eval=None,
             n_out: int = 301, **options):
    """Simulate the impact on a chain.

    Parameters
    ----------
    chain : Chain
        The chain (see :class:`chainode.Chain`).
    t_end : float
        Final time in seconds.
    method : {"cvode", "central_difference"}
        ``"cvode"``: the hybrid stick/slip ODE on SUNDIALS CVODE with exact
        switch times.  ``"central_difference"``: the paper's fixed-step
        leapfrog scheme (shear increment clipped at ``s_max``).
    t_eval : array_like, optional
        Output times (increasing, within ``[0, t_end]``); default
        ``n_out`` equally spaced times.
    n_out : int
        Number of output times when ``t_eval`` is not given.
    **options
        For ``"cvode"``: ``rtol`` (default 1e-8) alone sets the accuracy,
        ``atol`` overrides the derived absolute tolerances (scalar or one per
        state component ``[x_0, v_0, x_1, ...]``), ``integrator`` ("adams" or
        "bdf"), ``max_step``, ``max_order``, ``backend`` ("capi" or
        "sksundae"), ``restart`` ("stick_to_slip" or "always"),
        ``max_events``, ``vector_ops`` ("numba", default: CVODE's hottest
        vector operations compiled for this CPU, or "sundials": the
        library's own; ``capi`` backend only), ``nonlin_conv_coef`` (CVODE's
        nonlinear convergence coefficient, default
        :data:`chainode.cvode.NONLIN_CONV_COEF`; ``capi`` only).  For ``"central_difference"``:
        ``dt`` (default 2e-8 s), ``max_events``.

    Returns
    -------
    Result
        Trajectories, the energy ledger, wave metrics, the event log and
        solver statistics.

    Raises
    ------
    TypeError
        Wrong argument type or an unknown option (named).
    ValueError
        A value out of range (named).
    """
    if not isinstance(chain, Chain):
        raise TypeError(f"chain must be a chainode.Chain, got {type(chain).__name__}")
    t_end = _positive("t_end", t_end)
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    allowed = _CVODE_OPTS if method == "cvode" else _CD_OPTS
    unknown = set(options) - allowed
    if unknown:
        raise TypeError(f"unknown option(s) for method={method!r}: {', '.join(sorted(unknown))}"
                        f" (allowed: {', '.join(sorted(allowed))})")
    if t_eval is None:
        if isinstance(n_out, bool) or not isinstance(n_out, numbers.Integral) or n_out < 2:
            raise ValueError(f"n_out must be an int >= 2, got {n_out!r}")
        t_eval = np.linspace(0.0, t_end, int(n_out))
    else:
        t_eval = np.asarray(t_eval, dtype=float).ravel()
        if t_eval.size == 0 or not np.all(np.isfinite(t_eval)):
            raise ValueError("t_eval must be a non-empty array of finite times")
        if np.any(np.diff(t_eval) <= 0.0):
            raise ValueError("t_eval must be strictly increasing")
        if t_eval[0] < 0.0 or t_eval[-1] > t_end * (1 + 1e-12):
            raise ValueError(f"t_eval must lie within [0, t_end={t_end}]")
    if "max_events" in options:
        me = options["max_events"]
        if isinstance(me, bool) or not isinstance(me, numbers.Integral) or me < 1:
            raise ValueError(f"max_events must be an int >= 1, got {me!r}")
    if method == "central_difference":
        dt = _positive("dt", options.get("dt", DEFAULT_DT))
        if dt > t_end:
            raise ValueError(f"dt={dt} must not exceed t_end={t_end}")
        limit = stability_limit(chain)
        if dt >= limit:
            raise ValueError(f"dt={dt:.3e} s is beyond the stability limit {limit:.3e} s "
                             "of the stiffest Hertz contact")
        return run_central_difference(chain, t_end, t_eval, dt=dt,
                                      max_events=options.get("max_events", 1_000_000))
    rtol = _positive("rtol", options.get("rtol", 1e-8))
    if not 1e-14 <= rtol <= 1e-2:
        raise ValueError(f"rtol must be within [1e-14, 1e-2], got {rtol}")
    atol = options.get("atol")
    if atol is not None:
        a = np.asarray(atol, dtype=float)
        if a.ndim > 1 or (a.ndim == 1 and a.size != 2 * chain.n):
            raise ValueError(f"atol must be a scalar or have 2 n = {2 * chain.n} entries")
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ValueError("atol must be finite and > 0")
    integrator = options.get("integrator", "adams")
    if integrator not in ("adams", "bdf"):
        raise ValueError(f"integrator must be 'adams' or 'bdf', got {integrator!r}")
    backend = options.get("backend")
    if backend not in (None, "capi", "sksundae"):
        raise ValueError(f"backend must be 'capi' or 'sksundae', got {backend!r}")
    if backend == "capi":
        from . import _capi

        if not _capi.available():
            raise ValueError(f"backend 'capi' unavailable here: {_capi.load_error()}")
    restart = options.get("restart", "stick_to_slip")
    if restart not in ("stick_to_slip", "always"):
        raise ValueError(f"restart must be 'stick_to_slip' or 'always', got {restart!r}")
    vector_ops = options.get("vector_ops", "numba")
    if vector_ops not in ("numba", "sundials"):
        raise ValueError(f"vector_ops must be 'numba' or 'sundials', got {vector_ops!r}")
    coef = _positive("nonlin_conv_coef", options.get("nonlin_conv_coef", NONLIN_CONV_COEF))
    max_step = options.get("max_step")
    if max_step is not None:
        max_step = _positive("max_step", max_step)
    max_order = options.get("max_order")
    if max_order is not None:
        hi = 12 if integrator == "adams" else 5
        if isinstance(max_order, bool) or not isinstance(max_order, numbers.Integral) \
                or not 1 <= max_order <= hi:
            raise ValueError(f"max_order must be an int in [1, {hi}] for {integrator}")
    return run_cvode(chain, t_end, t_eval, rtol=rtol, atol=atol, method=integrator,
                     max_step=max_step, max_order=max_order, backend=backend, restart=restart,
                     max_events=options.get("max_events", 1_000_000), vector_ops=vector_ops,
                     nonlin_conv_coef=coef)


def stability_limit(chain: Chain, force_scale: float = 2.0) -> float:
    """Estimated stability limit of the central-difference step (s).

    Leapfrog is stable for ``dt < 2 / omega_max``.  The stiffest mode is a
    sphere between two compressed contacts, ``omega_max^2 = 4 k_c / m``, with
    the linearised Hertz stiffness ``k_c = 1.5 Kn delta^0.5`` at an overlap
    ``force_scale`` times the head-on collision overlap (the contact force in
    the chain stays below that).
    """
    delta = force_scale * chain.overlap_scale
    k_c = 1.5 * chain.kn * math.sqrt(delta) + (2.0 * chain.k_t if chain.frictional else 0.0)
    omega = math.sqrt(4.0 * k_c / chain.mass)
    return 2.0 / omega
