"""Tables and figures of the accuracy study: cheapest settings, crossovers, re-timing.

Pure functions of the sweep rows (dicts of :func:`chainode.compare.errors`
plus cost) so that :mod:`chainode.study.accuracy` only runs and reports.
"""

from __future__ import annotations

import math

import numpy as np

from ..compare import QUANTITIES, fit_order
from ..plotting import new_figure
from ..simulate import simulate

#: the case the conclusions, figures and the must-reach are about
MAIN = "mu0.3_F4"

__all__ = ["MAIN", "cheapest", "best_cvode", "crossover", "cd_time_at", "opts", "main_rows",
           "retime", "figures", "convergence_orders", "steps_per_restart", "clipping_cost",
           "conclusions", "must_reach", "TIE"]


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


def convergence_orders(rows, names):
    """Measured orders per case: CD (dt <= 1e-7) on three errors, CVODE's residual vs rtol."""
    orders = {}
    for name in names:
        fine = [r for r in rows if r["case"] == name and r["method"] == "central_difference"
                and r["setting"] <= 1e-7]
        h = [r["setting"] for r in fine]
        ad = [r for r in rows if r["case"] == name and r["integrator"] == "adams"]
        orders[name] = {
            "cd_energy_residual": fit_order(h, [r["energy_residual"] for r in fine]),
            "cd_dissipated_fraction": fit_order(h, [r["dissipated_fraction"] for r in fine]),
            "cd_peak_velocity": fit_order(h, [r["peak_velocity"] for r in fine]),
            "cvode_energy_residual_vs_rtol": fit_order([r["setting"] for r in ad],
                                                       [r["energy_residual"] for r in ad]),
        }
    return orders


def steps_per_restart(rows, ref, ref_rtol):
    """What a CVODE restart costs in steps.

    The reference (restarted at every switch) against the sweep's run at the
    same rtol (the default: the history rebuilt at the switches, restarts
    only where the window grows).
    """
    same = next((r for r in main_rows(rows) if r["integrator"] == "adams"
                 and r["setting"] == ref_rtol), None)
    if same and ref["restarts"] > same["restarts"]:
        return (ref["steps"] - same["steps"]) / (ref["restarts"] - same["restarts"])
    return None


def clipping_cost(rows, dts):
    """The central difference's residual with friction over without, dt by dt (1: no cost).

    Returns (ratios by dt, (min, max) over dt <= 1e-7).
    """
    def res(name):
        return {r["setting"]: r["energy_residual"] for r in rows
                if r["case"] == name and r["method"] == "central_difference"}
    with_f, without_f = res(MAIN), res("frictionless")
    ratio = {f"{dt:g}": with_f[dt] / without_f[dt] for dt in dts
             if dt in with_f and dt in without_f and without_f[dt] > 0}
    fine = [v for k, v in ratio.items() if float(k) <= 1e-7]
    return ratio, ((min(fine), max(fine)) if fine else (float("nan"),) * 2)


def conclusions(rows_m, quantities, targets):
    """Per quantity and error target: each variant's pick (setting, time), and the crossover."""
    concl = {}
    for qn in quantities:
        concl[qn] = {}
        for tg in targets:
            b = cheapest(rows_m, qn, tg)
            concl[qn][f"{tg:g}"] = {k: {"setting": v["setting"], "wall_time": v["wall_time"]}
                                    for k, v in b.items()}
        concl[qn]["crossover"] = crossover(rows_m, qn)
    return concl


def must_reach(rows_m, case, say, repeats=5):
    """The energy residual 1e-9: each variant's pick by rule, the cheapest by re-timed medians.

    ``case``: (chain, t_end) of the main case.  Returns a dict with the
    chosen CVODE row (``cvode``), the default corrector's (``adams``), the
    central difference's time and step, whether that step was measured, and
    the timings (None when nothing was re-timed).
    """
    b9 = cheapest(rows_m, "energy_residual", 1e-9)
    cd_time, cd_dt, measured = cd_time_at(rows_m, 1e-9)
    out = {"cvode": best_cvode(b9), "adams": b9.get("cvode-adams"), "cd_time": cd_time,
           "cd_dt": cd_dt, "measured": measured, "timing": None}
    if not (measured and out["cvode"] is not None and out["adams"] is not None):
        return out
    cd_row = next(r for r in rows_m if r["method"] == "central_difference"
                  and r["setting"] == cd_dt)
    say(f"[accuracy] re-timing the 1e-9 runs ({repeats} interleaved repeats)")
    keys = [k for k in b9 if k.startswith("cvode-")]
    t_cd, *t_cv = retime(case[0], case[1], [cd_row] + [b9[k] for k in keys], repeats)
    b9 = {**b9, **{k: {**b9[k], "wall_time": t} for k, t in zip(keys, t_cv)}}
    out.update(cvode=best_cvode(b9), adams=b9["cvode-adams"], cd_time=t_cd)
    out["timing"] = {"repeats": repeats, "cd_s": t_cd, "cvode_s": out["cvode"]["wall_time"],
                     "cvode_default_s": out["adams"]["wall_time"],
                     "medians_s": {k: b9[k]["wall_time"] for k in keys},
                     "tie_rule": f"variants within {TIE:.0%} of the fastest median are tied; "
                                 "the fewest right-hand-side evaluations wins"}
    return out
