"""Accuracy and cost of both integrators on the quantities that matter."""

from __future__ import annotations

from ..case import Case
from ..chain import Chain
from ..options import CvodeOptions
from ..simulate import simulate, stability_limit
from ._accuracy_report import report as accuracy_report
from ._accuracy_report import tables as report_tables
from ._accuracy_sweep import REF_RTOL, sweep_case
from ._accuracy_tables import (
    MAIN,
    clipping_cost,
    conclusions,
    convergence_orders,
    figures,
    main_rows,
    must_reach,
    steps_per_restart,
)
from ._output import StudyOutput

DESCRIPTION = "work-precision and convergence of CVODE (Adams, BDF) and central difference"

TARGETS = (1e-3, 1e-6, 1e-9)
#: the loose-corrector CVODE variant swept (see chainode.options.NONLIN_CONV_COEF)
LOOSE_COEF = 0.8
LOOSE = f"adams_c{LOOSE_COEF:g}"  # a label only; the options are VARIANTS[LOOSE]
#: the CVODE variants swept, by label
VARIANTS = {"adams": CvodeOptions(), "bdf": CvodeOptions(integrator="bdf"),
            LOOSE: CvodeOptions(nonlin_conv_coef=LOOSE_COEF)}
#: an extra central-difference step on the main case, where its residual
#: reaches 1e-9 (order-2 estimate 9.8e-10), so the must-reach is measured on
#: both sides; a whole number of steps in 3 ms (the central difference ends at
#: the nearest whole step: with dt = 1.9e-9 it would stop 0.7 ns early, which
#: alone is a 2e-8 error in the dissipated fraction)
MUST_REACH_DT = 3e-3 / 1_560_000
RELATIVE = ("dissipated_fraction", "energy_residual", "wave_speed", "peak_velocity",
            "max_contact_force")


def _cases(quick):
    if quick:
        return {"frictionless": (Chain(n=30, mu=0.0), 1e-3, (5, 25)),
                "mu0.3_F4": (Chain(n=30, mu=0.3, normal_force=4.0), 1e-3, (5, 25))}
    return {
        "frictionless": (Chain(n=80, mu=0.0), 3e-3, (10, 70)),
        "mu0.3_F4": (Chain(n=80, mu=0.3, normal_force=4.0), 3e-3, (10, 70)),
        "mu0.3_F8": (Chain(n=80, mu=0.3, normal_force=8.0), 3e-3, (10, 70)),
        # the depth study's chain (N = 500), over the main wave's life
        "long_mu0.3_F4": (Chain(n=500, mu=0.3, normal_force=4.0), 6e-3, (10, 70)),
    }


def _sweeps(quick):
    """(Adams rtols, BDF rtols, dts, rtols of Adams with the loose corrector)."""
    if quick:
        return (1e-4, 1e-6, 1e-8, 1e-10), (1e-4, 1e-7), (1e-7, 4e-8, 2e-8, 1e-8), (1e-6, 1e-9)
    rt = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 3e-11, 1.5e-11, 1e-11, 3e-12, 1e-12)
    bdf = (1e-4, 1e-6, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
    # from just below the stability limit (1.5e-5 s estimated; 1.4e-5 still ran)
    dts = (1.2e-5, 8e-6, 4e-6, 2e-6, 1e-6, 5e-7, 2e-7, 1e-7, 5e-8, 2e-8, 1e-8, 5e-9, 2.5e-9)
    loose = (1e-6, 1e-7, 1e-8, 1e-9, 3e-10, 1e-10, 3e-11, 1e-11)
    return rt, bdf, dts, loose


def _sensitive_case(quick, runner):
    """Find a mu where the slip depth is about to change (the wave dies at a boundary)."""
    n, t_end = (30, 1e-3) if quick else (60, 2.5e-3)
    base = Chain(n=n, mu=0.7, normal_force=8.0)

    def depth(mu):
        c = Case(base.replace(mu=mu), t_end, "cvode", {"rtol": 1e-10}, 2, frames=(),
                 label=f"bisect mu={mu:.8f}")
        return runner.run([c], "accuracy")[0].depth

    lo, hi = 0.70, 0.80
    dlo, dhi = depth(lo), depth(hi)
    if dlo == dhi:
        return base, t_end, None
    for _ in range(8 if quick else 14):
        mid = 0.5 * (lo + hi)
        dm = depth(mid)
        if dm == dlo:
            lo = mid
        else:
            hi = mid
    runner.say(f"[accuracy] depth jumps {dlo} -> {dhi} between mu={lo:.8f} and {hi:.8f}")
    return base.replace(mu=lo), t_end, {"mu_low": lo, "mu_high": hi, "depth_low": dlo,
                                        "depth_high": dhi}


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "accuracy")
    q = ctx.quick
    say = ctx.runner.say
    rtols, bdf_rtols, dts, loose_rtols = _sweeps(q)
    cases = _cases(q)
    # load every compiled kernel before anything is timed (the first call in a
    # process costs ~0.3 s)
    warm = Chain(n=10, mu=0.3)
    for variant in VARIANTS.values():
        simulate(warm, 1e-4, "cvode", options=variant)
    simulate(warm, 1e-4, "central_difference")
    chain_s, t_s, sens = _sensitive_case(q, ctx.runner)
    cases["sensitive_depth"] = (chain_s, t_s, (5, min(25, chain_s.n)))
    all_rows, refs = [], {}
    for name, (chain, t_end, spheres) in cases.items():
        steps = dts + ((MUST_REACH_DT,) if name == MAIN and not q else ())
        sweeps = ({"adams": rtols, "bdf": bdf_rtols, LOOSE: loose_rtols}, steps)
        refs[name], rows = sweep_case(ctx, name, chain, t_end, spheres, sweeps, VARIANTS, LOOSE)
        all_rows += rows
        say(f"[accuracy] {name}: {len(rows)} runs against the rtol={REF_RTOL:g} reference")
    keys = [k for k in all_rows[0] if k != "options"]  # the record: in summary.json
    out.csv("runs.csv", {k: [r[k] for r in all_rows] for k in keys})

    orders = convergence_orders(all_rows, list(cases))
    restart_cost = steps_per_restart(all_rows, refs[MAIN], REF_RTOL)
    clip_ratio, clip_span = clipping_cost(all_rows, dts)
    # stability: the largest dt whose run stayed bounded
    stable = [r["setting"] for r in main_rows(all_rows) if r["method"] == "central_difference"
              and r["energy_residual"] < 1.0]
    est_limit = stability_limit(cases[MAIN][0])
    rows_m = main_rows(all_rows)
    figs = figures(out, rows_m, all_rows, list(cases), orders, LOOSE)
    concl = conclusions(rows_m, RELATIVE + ("switch_times", "farthest_onset"), TARGETS)
    m9 = must_reach(rows_m, cases[MAIN][:2], say)
    cv9, adams9 = m9["cvode"], m9["adams"]
    cd9_time, cd9_dt, cd9_measured, timing9 = m9["cd_time"], m9["cd_dt"], m9["measured"], \
        m9["timing"]
    ratio9 = cd9_time / cv9["wall_time"] if cv9 else None
    ratio9_default = cd9_time / adams9["wall_time"] if adams9 else None
    headline = {"references": refs, "orders": orders, "conclusions": concl,
                "crossover": {qn: concl[qn]["crossover"] for qn in concl},
                "residual_1e-9_cd_over_cvode_time": ratio9,
                "residual_1e-9": {"cvode_rtol": cv9["setting"] if cv9 else None,
                                  "cvode_integrator": cv9["integrator"] if cv9 else None,
                                  "cvode_time_s": cv9["wall_time"] if cv9 else None,
                                  "cvode_default_corrector": {
                                      "rtol": adams9["setting"] if adams9 else None,
                                      "time_s": adams9["wall_time"] if adams9 else None,
                                      "cd_over_cvode_time": ratio9_default},
                                  "cd_dt": cd9_dt, "cd_time_s": cd9_time,
                                  "cd_measured": cd9_measured,
                                  "timing": timing9},
                "cd_residual_with_over_without_friction": clip_ratio,
                "cvode_steps_per_restart": restart_cost,
                "stability_limit_estimate_s": est_limit,
                "largest_stable_dt_in_sweep_s": max(stable) if stable else None,
                "sensitive_case": sens, "runs": all_rows}
    params = {"cases": {k: {"chain": v[0].as_dict(), "t_end": v[1], "spheres": v[2]}
                        for k, v in cases.items()},
              "rtols_adams": rtols, "rtols_bdf": bdf_rtols, "dts": dts,
              f"rtols_{LOOSE}": loose_rtols, "loose_nonlin_conv_coef": LOOSE_COEF,
              "atol": "default_atol(chain, rtol): ATOL_FACTOR * rtol * natural scale",
              "quick": q}
    report = accuracy_report(headline, params,
                             report_tables(concl, refs, orders, TARGETS, LOOSE), figs, LOOSE,
                             clip_span)
    return out.finish(params, headline, report, ctx.runner, [])
