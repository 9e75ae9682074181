"""The cheapest run for a requested accuracy: ``simulate(chain, t_end, accuracy=1e-6)``.

The accuracy is the error of the dissipated fraction (of the impact
energy), with the depth exact.  The package ships a work-precision model
(:mod:`chainode._work_precision_data`, measured by
``tools/fit_work_precision.py``): for each integrator and each setting of a
grid (CVODE's ``rtol``; the central difference's ``dt`` as a fraction of the
contact time) the largest error and the largest energy residual over the
training cases (the paper's chain at F_y 4 and 8 N, mu 0.1 and 0.5, a
dimer; 3 ms; errors against CVODE at rtol 1e-13, ``restart="always"``),
whether the depth was right in all of them, and the median cost as a ratio
to CVODE at rtol 1e-8 on the same case.

A run's error is estimated from the run itself: its energy ledger's
residual times :data:`RESIDUAL_FACTOR`, the largest ratio of the dissipated
fraction's error to the residual over every training run (1.03 for CVODE,
whose residual follows its error closely; 4.1 for the central difference,
whose error scatters from 0.004 to 4 times its residual: its clipped
stick/slip steps add an error of erratic sign).  :func:`choose` takes, for
each method, the loosest setting at which that estimate would meet the
request on every training case (log-log interpolation between grid points,
the depth right there and at every tighter setting), its cost interpolated
the same way, and the cheaper method.  Where the run's estimate still
exceeds the request, the run is repeated once or twice at a setting
tightened by the method's measured order (:func:`run_for_accuracy`).  The result's
``error_estimate`` holds the request, the setting, the estimate, the
model's envelope there and the runs it took.  Neither is a bound for every
chain: ``tests/test_accuracy_choice.py`` checks both on cases the model was
not fitted to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._work_precision_data import CASES, RESIDUAL_FACTOR, TABLE

__all__ = ["Choice", "choose", "accuracy_choice", "run_for_accuracy", "RESIDUAL_FACTOR",
           "ORDER", "RETRIES"]

#: runs repeated (tighter) at most this many times when the estimate exceeds the request
RETRIES = 2
#: a repeated run aims this far below the request (the estimate's own scatter)
AIM = 0.5
#: the first run aims this far below the request (the envelope is interpolated
#: between grid points; a run whose residual is the training's largest would
#: otherwise land on the request, either side)
FIRST_AIM = 0.8


@dataclass(frozen=True)
class Choice:
    """A method and its accuracy setting for a requested accuracy.

    ``option`` / ``value``: the setting (``rtol``, or ``dt`` in s);
    ``estimate``: the model's error of the dissipated fraction there;
    ``cost``: the model's cost as a ratio to CVODE at rtol 1e-8.
    """

    method: str
    option: str
    value: float
    estimate: float
    cost: float

    def tightened(self, by: float) -> Choice:
        """The same method, its setting tightened for an error ``by`` times smaller.

        (Its cost is not modelled there: NaN.)
        """
        scale = by ** (1.0 / ORDER[self.method])
        return Choice(self.method, self.option, self.value / scale, self.estimate / by,
                      math.nan)


def _order(method):
    """The estimate's order in its setting: the least-squares slope of log residual."""
    pts = [(math.log(t), math.log(r)) for t, _, _, _, r in TABLE[method] if r > 0]
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)


#: the estimate's measured order in each method's setting (rtol; dt)
ORDER = {m: _order(m) for m in TABLE}


def _rows(method):
    """(tol, envelope, cost), loose to tight, where every depth there and tighter is right.

    The envelope: the estimate a run would give there at most (the largest
    residual over the training cases times :data:`RESIDUAL_FACTOR`, which
    is at least the largest error), made non-increasing toward tighter
    settings.
    """
    rows = sorted(TABLE[method], key=lambda r: r[0])  # tight to loose
    out = []
    worst = 0.0
    for tol, err, depth_ok, cost, residual in rows:
        if not depth_ok:
            break
        worst = max(worst, err, RESIDUAL_FACTOR[method] * residual)
        out.append((tol, worst, cost))
    return out[::-1]


def _dividing(t_end, dt):
    """The largest step <= ``dt`` that divides ``t_end`` (the run ends on it exactly)."""
    return t_end / math.ceil(t_end / dt * (1 - 1e-12))


def _interp(x, x0, x1, y0, y1):
    """log-log interpolation of y at x between (x0, y0) and (x1, y1)."""
    if x0 == x1 or y0 <= 0 or y1 <= 0:
        return y0
    f = (math.log(x) - math.log(x0)) / (math.log(x1) - math.log(x0))
    return math.exp(math.log(y0) + f * (math.log(y1) - math.log(y0)))


def _setting(method, accuracy):
    """(tol, estimate, cost) of ``method`` for ``accuracy``, or None if beyond its grid."""
    rows = _rows(method)
    if not rows or rows[-1][1] > accuracy:
        return None
    if rows[0][1] <= accuracy:  # the loosest setting is good enough
        return rows[0]
    for (t0, e0, c0), (t1, e1, c1) in zip(rows, rows[1:]):  # e0 > accuracy >= e1
        if e1 <= accuracy < e0:
            if e1 == 0.0:
                return t1, e1, c1
            tol = _interp(accuracy, e0, e1, t0, t1)  # (the setting, log-log in the error)
            return tol, accuracy, _interp(tol, t0, t1, c0, c1)
    return rows[-1]  # pragma: no cover - (the envelope is monotone)


def choose(chain, t_end: float, accuracy: float, method: str | None = None) -> Choice:
    """The cheapest method (or ``method``'s setting) for ``accuracy`` (see the module docstring).

    Raises ValueError naming ``accuracy`` when it is tighter than the model
    covers (for ``method``, or for every method).
    """
    if isinstance(accuracy, bool) or not isinstance(accuracy, (int, float)) \
            or not math.isfinite(accuracy) or accuracy <= 0:
        raise ValueError(f"accuracy must be a positive number (the error of the dissipated "
                         f"fraction), got {accuracy!r}")
    methods = [method] if method is not None else list(TABLE)
    unknown = [m for m in methods if m not in TABLE]
    if unknown:
        raise ValueError(f"accuracy= chooses among {sorted(TABLE)}; the work-precision model "
                         f"has no data for method={unknown[0]!r}")
    best = None
    for m in methods:
        s = _setting(m, FIRST_AIM * float(accuracy))
        if s is None:
            continue
        tol, est, cost = s
        option, value = ("rtol", tol) if m == "cvode" else \
            ("dt", _dividing(t_end, tol * chain.contact_time))
        if m == "central_difference":
            from .central import stability_limit

            if value >= stability_limit(chain):
                continue
        c = Choice(m, option, value, est, cost)
        if best is None or c.cost < best.cost:
            best = c
    if best is None:
        lo = min(_rows(m)[-1][1] for m in methods if _rows(m))
        raise ValueError(f"accuracy={accuracy:g} is tighter than the work-precision model covers "
                         f"(down to {lo:.1e}" + (f" for method={method!r}" if method else "")
                         + "); set rtol or dt yourself")
    return best


def accuracy_choice(chain, t_end, accuracy, method=None, options=None, kwargs=()):
    """The :func:`choose` of a request, and the fields its options set.

    ``options`` (a record or a dict) and ``kwargs`` (option names) may not
    set ``rtol`` or ``dt`` too (ValueError naming it); a record must be the
    chosen method's (TypeError).  Returns ``(choice, fields the options set)``.
    """
    from .registry import integrator_class, method_name

    choice = choose(chain, t_end, accuracy, None if method is None else method_name(method))
    if options is None or isinstance(options, dict):
        given = set(options or {})
    else:
        if not isinstance(options, integrator_class(choice.method).Options):
            raise TypeError(f"accuracy={accuracy!r} chose method={choice.method!r}, whose "
                            f"options are not a {type(options).__name__}; pass a dict, or "
                            "method= too")
        given = set(options.changed())
    clash = sorted((given | set(kwargs)) & {"rtol", "dt"})
    if clash:
        raise ValueError(f"accuracy={accuracy!r} sets the {choice.option} itself; "
                         f"do not set {clash[0]} too")
    return choice, given


def run_for_accuracy(run, choice: Choice, accuracy: float):
    """``run(choice)`` -> Result, repeated tighter while the estimate exceeds ``accuracy``.

    Sets ``Result.error_estimate``; a note where the last run's estimate
    still exceeds the request.
    """
    factor = RESIDUAL_FACTOR[choice.method]
    model = choice.estimate
    for attempt in range(RETRIES + 1):
        result = run(choice)
        estimate = factor * result.energy_residual
        if estimate <= accuracy or attempt == RETRIES:
            break
        choice = choice.tightened(estimate / (AIM * accuracy))
    result.error_estimate = {
        "requested": accuracy, "estimate": estimate, "method": choice.method,
        choice.option: choice.value, "runs": attempt + 1, "model_envelope": model,
        "basis": f"energy residual x {factor:.3g} (the largest dissipated-fraction error / "
                 f"residual over the {len(CASES)} training cases; chainode.work_precision)"}
    if estimate > accuracy:
        result.notes.append(f"accuracy={accuracy:g} not reached: the error estimate is "
                            f"{estimate:.2g} after {attempt + 1} runs (set rtol or dt yourself)")
    return result
