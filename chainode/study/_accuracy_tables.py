"""Tables and figures of the accuracy study: cheapest settings, crossovers, re-timing.

Pure functions of the sweep rows (dicts of :func:`chainode.compare.errors`
plus cost) so that :mod:`chainode.study.accuracy` only runs and reports.
"""

from __future__ import annotations

import math

import numpy as np

from ..compare import QUANTITIES
from ..plotting import new_figure
from ..simulate import simulate

#: the case the conclusions, figures and the must-reach are about
MAIN = "mu0.3_F4"

__all__ = ["MAIN", "cheapest", "best_cvode", "crossover", "cd_time_at", "opts", "main_rows", "retime",
           "figures"]


def cheapest(rows, quantity, target):
    """Per integrator variant, the loosest setting (largest rtol or dt) reaching ``target``.

    Chosen by the setting, not by the measured time, so that the choice is the
    same in every run (within one variant a looser setting is the cheaper).
    """
    best = {}
    for r in rows:
        e = r[quantity]
        if not (isinstance(e, float) and math.isfinite(e)) or e > target:
            continue
        key = r["method"] if r["method"] == "central_difference" else f"cvode-{r['integrator']}"
        if key not in best or r["setting"] > best[key]["setting"]:
            best[key] = r
    return best


#: two timings closer than this (relative) count as a tie, broken by RHS evaluations
TIE = 0.10


def best_cvode(b):
    """The cheapest CVODE variant of a :func:`cheapest` result (or None).

    By wall time; variants within :data:`TIE` of the fastest count as tied
    and the one with the fewest right-hand-side evaluations wins (a count,
    the same in every run).
    """
    cv = [v for k, v in b.items() if k.startswith("cvode-")]
    if not cv:
        return None
    fastest = min(r["wall_time"] for r in cv)
    tied = [r for r in cv if r["wall_time"] <= fastest * (1.0 + TIE)]
    return min(tied, key=lambda r: (r["rhs_evals"], r["integrator"]))


def crossover(rows, quantity):
    """Largest error level below which CVODE (its cheapest variant) is always cheaper.

    Levels that CVODE does not reach are skipped; where only CVODE reaches a
    level it counts as cheaper.
    """
    levels = np.geomspace(1e-1, 1e-12, 45)
    cross = None
    for e in levels:
        b = cheapest(rows, quantity, e)
        cv, cd = best_cvode(b), b.get("central_difference")
        if cv is None:
            continue
        if cd is None or cv["wall_time"] < cd["wall_time"]:
            if cross is None:
                cross = float(e)
        else:
            cross = None
    return cross


def cd_time_at(rows, target):
    """Central-difference cost at an energy residual ``target``, from its order-2 law.

    Uses the finest run of the sweep: ``dt_needed = dt (target / residual)^(1/2)``
    and a cost proportional to ``1 / dt``.  Returns (time, dt_needed, measured).
    """
    cd = sorted((r for r in rows if r["method"] == "central_difference"),
                key=lambda r: r["setting"])
    ok = [r for r in cd if r["energy_residual"] <= target]
    if ok:
        r = max(ok, key=lambda r: r["setting"])
        return r["wall_time"], r["setting"], True
    r = cd[0]
    dt = r["setting"] * math.sqrt(target / r["energy_residual"])
    return r["wall_time"] * r["setting"] / dt, dt, False


def opts(row):
    """simulate() options of a sweep row (its option record's fields)."""
    if row["method"] == "central_difference":
        return {"dt": row["setting"]}
    return dict(row["options"])


def main_rows(rows):
    """The sweep rows of the main case."""
    return [r for r in rows if r["case"] == MAIN]


def retime(chain, t_end, rows, repeats):
    """Median wall times of ``rows`` re-run ``repeats`` times, interleaved.

    The sweep times every run once; the headline ratio is worth more than one
    sample on a shared machine.  The caller has warmed the compiled kernels up.
    """
    te = np.linspace(0.0, t_end, 31)
    times = [[] for _ in rows]
    for _ in range(repeats):
        for k, r in enumerate(rows):
            times[k].append(simulate(chain, t_end, r["method"], t_eval=te,
                                     **opts(r)).stats.wall_time)
    return [float(np.median(t)) for t in times]


def figures(out, rows_m, all_rows, names, orders, loose):
    """Work-precision diagrams (main case) and convergence plots (all cases).

    Returns the figure paths of :meth:`StudyOutput.figure`.
    """
    figs = []
    fig, axes = new_figure(2, 4, 14, 6.5)
    for ax, qn in zip(axes.ravel(), QUANTITIES):
        for (method, integ), mk in ((("cvode", "adams"), "o-"), (("cvode", "bdf"), "s-"),
                                    (("cvode", loose), "d:"),
                                    (("central_difference", "leapfrog"), "^-")):
            rr = [r for r in rows_m if r["method"] == method and r["integrator"] == integ]
            x = [r["wall_time"] for r in rr]
            y = [abs(r[qn]) if qn != "depth" else abs(r[qn]) + 1e-1 for r in rr]
            ax.loglog(x, y, mk, ms=3, label=f"{method} {integ}" if method == "cvode" else
                      "central difference")
        ax.set_title(qn + (" (|error| + 0.1)" if qn == "depth" else ""))
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("error")
    axes.ravel()[0].legend(fontsize=7)
    figs.append(out.figure(fig, "work_precision"))
    fig, (a, b) = new_figure(1, 2, 10, 4)
    for name in names:
        cd = [r for r in all_rows if r["case"] == name and r["method"] == "central_difference"]
        a.loglog([r["setting"] for r in cd], [r["energy_residual"] for r in cd], ".-",
                 label=f"{name} residual (order {orders[name]['cd_energy_residual']:.2f})")
        if name != "frictionless":
            a.loglog([r["setting"] for r in cd], [r["dissipated_fraction"] for r in cd], "x--",
                     label=f"{name} dissipated (order {orders[name]['cd_dissipated_fraction']:.2f})")
        ad = [r for r in all_rows if r["case"] == name and r["integrator"] == "adams"]
        b.loglog([r["setting"] for r in ad], [r["energy_residual"] for r in ad], ".-",
                 label=f"{name} residual")
        b.loglog([r["setting"] for r in ad], [max(r["dissipated_fraction"], 1e-17) for r in ad],
                 "x--", label=f"{name} dissipated")
    a.set_xlabel("dt (s)")
    a.set_ylabel("error")
    a.set_title("central difference")
    b.set_xlabel("rtol")
    b.set_title("CVODE Adams")
    a.legend(fontsize=6)
    b.legend(fontsize=6)
    figs.append(out.figure(fig, "convergence"))

    return figs
