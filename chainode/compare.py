"""Integrator accuracy against a reference: :func:`compare` and its metrics."""

from __future__ import annotations

import math

import numpy as np

from .registry import INTEGRATORS, integrator_class
from .simulate import simulate

__all__ = ["compare", "reference", "errors", "QUANTITIES", "fit_order"]

#: the error quantities of :func:`errors` (all relative unless noted)
QUANTITIES = ("dissipated_fraction", "energy_residual", "depth", "farthest_onset",
              "wave_speed", "peak_velocity", "max_contact_force", "switch_times")

_KEYS = ["sphere", "from_mode", "to_mode"]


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


def compare(chain, t_end, *, rtols=(1e-4, 1e-6, 1e-8, 1e-10), variants=None,
            dts=(1e-7, 5e-8, 2e-8, 1e-8), methods=("cvode", "central_difference"), ref=None,
            first=10, last=70, n_out=31, progress=None, run=None) -> list[dict]:
    """Run integrators over a sweep of their accuracy settings and measure their errors.

    Parameters
    ----------
    chain : Chain
        The chain to study.
    t_end : float
        Final time (s).
    rtols : sequence of float
        The settings of the methods whose accuracy is a relative tolerance
        (``Integrator.accuracy_option == "rtol"``: CVODE, scipy).
    variants : mapping of str to option record, optional
        Option records by label, of any registered method (the record's
        class says which); each runs at every setting of its method, its
        own value of that setting replaced.
    dts : sequence of float
        The settings of the fixed-step methods (``accuracy_option == "dt"``).
    methods : sequence of str
        The methods compared (:data:`chainode.registry.METHODS`); one that
        has no variant runs with its default record, labelled with its
        class's ``label``.
    ref : Result, optional
        Reference run; default :func:`reference` (CVODE at rtol 1e-12).
    first, last : int
        Spheres for the wave speed.
    n_out : int
        Output frames per run (only the ledger uses them).
    progress : callable, optional
        Called with a short label after each run.
    run : callable, optional
        ``run(label, method, options) -> Result`` runs one case (``options``:
        an option record); default :func:`chainode.simulate`.  The studies
        pass one that goes through their cache.

    Returns
    -------
    list of dict
        One row per run: ``method``, ``integrator`` (the variant's label),
        ``setting`` (rtol or dt), ``options`` (the record's fields), the
        errors of :func:`errors`, and the cost (``wall_time``, ``rhs_evals``,
        ``steps``, ``events``, ``restarts``).
    """
    by_options = {cls.Options: name for name, cls in INTEGRATORS.items()}
    specs = {}
    for label, v in (variants or {}).items():
        if type(v) not in by_options:
            raise TypeError(f"variants[{label!r}] must be an option record of a registered "
                            f"method, got {type(v).__name__}")
        specs[label] = (by_options[type(v)], v)
    for m in methods:
        cls = integrator_class(m)
        if cls.name not in (name for name, _ in specs.values()):
            specs[cls.label or cls.name] = (cls.name, cls.Options())
    t_eval = np.linspace(0.0, t_end, n_out)
    if run is None:
        def run(label, method, options):
            return simulate(chain, t_end, method, t_eval=t_eval, options=options)
    if ref is None:
        ref, _ = reference(chain, t_end, n_out=n_out)
    rows = []
    for label, (method, v) in specs.items():
        knob = INTEGRATORS[method].accuracy_option
        for setting in (rtols if knob == "rtol" else dts):
            opts = v.replace(**{knob: setting})
            rows.append(row(run(f"{label} {setting:g}", method, opts), ref, method, label,
                            setting, opts, first, last))
            if progress:
                progress(f"{method} {label} {setting:g}")
    return rows


def row(r, ref, method, label, setting, opts, first=10, last=70) -> dict:
    """The sweep row of one run: its errors against ``ref`` and its cost."""
    return {"method": method, "integrator": label, "setting": float(setting),
            "options": {k: v for k, v in opts.as_dict().items() if v is not None},
            **errors(r, ref, first, last), "wall_time": r.stats.wall_time,
            "rhs_evals": r.stats.rhs_evals, "steps": r.stats.steps,
            "events": r.stats.events, "restarts": r.stats.restarts,
            "dissipated_value": r.dissipated_fraction, "depth_value": r.depth}


def fit_order(h, err) -> float:
    """Slope of log(err) against log(h) by least squares (finite, positive errors only)."""
    h = np.asarray(h, float)
    e = np.asarray(err, float)
    ok = np.isfinite(e) & (e > 0) & np.isfinite(h) & (h > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(h[ok]), np.log(e[ok]), 1)[0])
