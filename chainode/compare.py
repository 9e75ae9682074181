"""Integrator accuracy against a reference: :func:`compare` and its metrics."""

from __future__ import annotations

import math

import numpy as np

from .simulate import simulate

__all__ = ["compare", "reference", "errors", "QUANTITIES", "fit_order", "cvode_options"]

#: the error quantities of :func:`errors` (all relative unless noted)
QUANTITIES = ("dissipated_fraction", "energy_residual", "depth", "farthest_onset",
              "wave_speed", "peak_velocity", "max_contact_force", "switch_times")

_KEYS = ["sphere", "from_mode", "to_mode"]


def cvode_options(integrator: str) -> dict:
    """simulate() options of a CVODE variant name of :func:`compare`.

    ``"adams"``, ``"bdf"``, or ``"adams_c<coef>"`` / ``"bdf_c<coef>"``: that
    integrator with CVODE's nonlinear convergence coefficient set to
    ``coef`` (e.g. ``"adams_c0.8"``, the loose corrector of the accuracy study).
    """
    if not isinstance(integrator, str):
        raise TypeError(f"integrator must be a str, got {type(integrator).__name__}")
    base, sep, rest = integrator.partition("_c")
    if base not in ("adams", "bdf") or (sep and not rest):
        raise ValueError(f"integrator must be 'adams', 'bdf' or e.g. 'adams_c0.8', "
                         f"got {integrator!r}")
    opts = {"integrator": base}
    if sep:
        try:
            opts["nonlin_conv_coef"] = float(rest)
        except ValueError:
            raise ValueError(f"bad convergence coefficient in integrator {integrator!r}") \
                from None
    return opts


def reference(chain, t_end, *, rtol=1e-12, check_rtol=1e-11, n_out=31):
    """CVODE reference run and its self-check at the next tolerance.

    Returns
    -------
    (Result, dict)
        The reference and its estimated error: the :func:`errors` of the
        run at ``check_rtol`` measured against it.
    """
    t_eval = np.linspace(0.0, t_end, n_out)
    ref = simulate(chain, t_end, rtol=rtol, t_eval=t_eval, restart="always")
    chk = simulate(chain, t_end, rtol=check_rtol, t_eval=t_eval, restart="always")
    return ref, errors(chk, ref)


def _rel(a, b):
    if b == 0.0:
        return abs(a - b)
    return abs(a - b) / abs(b)


def errors(run, ref, first=10, last=70, n_switch=20, floor=1e-3) -> dict:
    """Errors of ``run`` against ``ref`` on the quantities that matter.

    ``dissipated_fraction``, ``wave_speed`` (between spheres ``first`` and
    ``last``): relative errors.  ``energy_residual``: the run's own ledger
    residual.  ``depth``: integer difference.  ``farthest_onset``: error of the
    slip onset time of the reference's farthest slipping sphere (s).
    ``peak_velocity`` / ``max_contact_force``: maximum relative error over
    the spheres (contacts) whose reference value is above ``floor`` times its
    largest.  ``switch_times``: maximum error (s) of the first ``n_switch``
    switch times (NaN if the first switches differ in sphere or kind).
    """
    out = {"energy_residual": run.energy_residual,
           "dissipated_fraction": _rel(run.dissipated_fraction, ref.dissipated_fraction),
           "depth": int(run.depth - ref.depth)}
    d = ref.depth
    if d > 0:
        out["farthest_onset"] = abs(run.first_slip_time[d - 1] - ref.first_slip_time[d - 1])
    else:
        out["farthest_onset"] = 0.0
    n = ref.chain.n
    last = min(last, n)
    first = min(first, last - 1)
    out["wave_speed"] = _rel(run.wave_speed(first, last), ref.wave_speed(first, last))
    pv, pr = run.peak_velocity, ref.peak_velocity
    sel = np.abs(pr) > floor * np.max(np.abs(pr))
    out["peak_velocity"] = float(np.max(np.abs(pv[sel] - pr[sel]) / np.abs(pr[sel])))
    fv, fr = run.max_contact_force, ref.max_contact_force
    sel = fr > floor * np.max(fr)
    out["max_contact_force"] = float(np.max(np.abs(fv[sel] - fr[sel]) / fr[sel]))
    k = min(n_switch, ref.events.size, run.events.size)
    if k == 0:
        out["switch_times"] = 0.0 if ref.events.size == run.events.size == 0 else math.nan
    elif np.array_equal(run.events[_KEYS][:k], ref.events[_KEYS][:k]):
        out["switch_times"] = float(np.max(np.abs(run.events["t"][:k] - ref.events["t"][:k])))
    else:
        out["switch_times"] = math.nan
    return out


def compare(chain, t_end, *, rtols=(1e-4, 1e-6, 1e-8, 1e-10), integrators=("adams",),
            dts=(1e-7, 5e-8, 2e-8, 1e-8), ref=None, first=10, last=70, n_out=31,
            progress=None) -> list[dict]:
    """Run both integrators over a sweep and measure their errors.

    Parameters
    ----------
    chain : Chain
        The chain to study.
    t_end : float
        Final time (s).
    rtols, integrators : sequence
        CVODE settings: each integrator ("adams", "bdf", or a variant such as
        "adams_c0.8", see :func:`cvode_options`) at each ``rtol`` (absolute
        tolerances follow from ``rtol``, see :func:`chainode.default_atol`).
    dts : sequence of float
        Central-difference steps.
    ref : Result, optional
        Reference run; default :func:`reference` (CVODE at rtol 1e-12).
    first, last : int
        Spheres for the wave speed.
    n_out : int
        Output frames per run (only the ledger uses them).
    progress : callable, optional
        Called with a short label after each run.

    Returns
    -------
    list of dict
        One row per run: ``method``, ``integrator``, ``setting`` (rtol or
        dt), the errors of :func:`errors`, and the cost (``wall_time``,
        ``rhs_evals``, ``steps``, ``events``).
    """
    if ref is None:
        ref, _ = reference(chain, t_end, n_out=n_out)
    opts = {integ: cvode_options(integ) for integ in integrators}  # names checked first
    t_eval = np.linspace(0.0, t_end, n_out)
    rows = []
    runs = [("cvode", integ, r) for integ in integrators for r in rtols]
    runs += [("central_difference", "leapfrog", dt) for dt in dts]
    for method, integ, setting in runs:
        if method == "cvode":
            r = simulate(chain, t_end, rtol=setting, t_eval=t_eval, **opts[integ])
        else:
            r = simulate(chain, t_end, "central_difference", dt=setting, t_eval=t_eval)
        row = {"method": method, "integrator": integ, "setting": float(setting),
               **errors(r, ref, first, last),
               "wall_time": r.stats.wall_time, "rhs_evals": r.stats.rhs_evals,
               "steps": r.stats.steps, "events": r.stats.events,
               "dissipated_value": r.dissipated_fraction, "depth_value": r.depth}
        rows.append(row)
        if progress:
            progress(f"{method} {integ} {setting:g}")
    return rows


def fit_order(h, err) -> float:
    """Slope of log(err) against log(h) by least squares (finite, positive errors only)."""
    h = np.asarray(h, float)
    e = np.asarray(err, float)
    ok = np.isfinite(e) & (e > 0) & np.isfinite(h) & (h > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(h[ok]), np.log(e[ok]), 1)[0])
