"""The accuracy study's report (Markdown), from the values of its sweep and tables."""

from __future__ import annotations

__all__ = ["report", "tables"]


def tables(concl, refs, orders, targets, loose):
    """The report's Markdown tables: conclusions, references, orders."""
    def cell(qn, tg):
        d = concl[qn][f"{tg:g}"]

        def one(k, unit):
            if k not in d:
                return "not reached"
            return f"{unit}={d[k]['setting']:g} ({1e3 * d[k]['wall_time']:.1f} ms)"
        return (f"{one('cvode-adams', 'rtol')}; {one(f'cvode-{loose}', 'rtol')}; "
                f"{one('central_difference', 'dt')}")

    table = "\n".join(
        f"| {qn} | " + " | ".join(cell(qn, tg) for tg in targets)
        + (f" | {concl[qn]['crossover']:.1e} |" if concl[qn]["crossover"] else " | - |")
        for qn in concl)
    ref_rows = "\n".join(
        f"| {k} | {v['dissipated_fraction']:.12f} | {v['depth']} | {v['energy_residual']:.1e} "
        f"| {v['self_check_errors']['dissipated_fraction']:.1e} | "
        f"{v['loose_corrector_reference_errors']['dissipated_fraction']:.1e} | "
        f"{v['richardson_difference']:.1e} |" for k, v in refs.items())
    ord_rows = "\n".join(
        f"| {k} | {o['cd_energy_residual']:.2f} | {o['cd_dissipated_fraction']:.2f} | "
        f"{o['cd_peak_velocity']:.2f} | {o['cvode_energy_residual_vs_rtol']:.2f} |"
        for k, o in orders.items())
    return table, ref_rows, ord_rows


def report(headline: dict, params: dict, tables: tuple, figs: list, loose: str,
           clip_span) -> str:
    """The text of ``accuracy/report.md``: from the study's headline and parameters.

    ``tables``: (conclusions, references, orders) of :func:`tables`;
    ``loose``: the loose-corrector variant's label; ``clip_span``: the range
    of the central difference's residual with over without friction.
    """
    from ._accuracy_sweep import CHECK_RTOL, REF_RTOL

    table, ref_rows, ord_rows = tables
    LOOSE, LOOSE_COEF = loose, params["loose_nonlin_conv_coef"]
    rtols, bdf_rtols, dts = params["rtols_adams"], params["rtols_bdf"], params["dts"]
    loose_rtols = params[f"rtols_{loose}"]
    est_limit = headline["stability_limit_estimate_s"]
    largest_stable = headline["largest_stable_dt_in_sweep_s"]
    restart_cost = headline["cvode_steps_per_restart"]
    ratio9 = headline["residual_1e-9_cd_over_cvode_time"]
    r9 = headline["residual_1e-9"]
    adams9, ratio9_default = r9["cvode_default_corrector"], \
        r9["cvode_default_corrector"]["cd_over_cvode_time"]
    reached9 = r9["cvode_rtol"] is not None
    cd9_dt, cd9_time, cd9_measured, timing9 = r9["cd_dt"], r9["cd_time_s"], \
        r9["cd_measured"], r9["timing"]
    loose_line = ""
    if reached9 and r9["cvode_integrator"] != "adams" and ratio9_default:
        loose_line = (f"  With CVODE's default corrector (nonlinear convergence coefficient "
                      f"0.1) the cheapest run at 1e-9 is rtol {adams9['rtol']:g} in "
                      f"{1e3 * adams9['time_s']:.1f} ms: {ratio9_default:.1f} times cheaper "
                      f"than the central difference.")
    nan = float("nan")
    return REPORT.format(
        REF_RTOL=REF_RTOL, CHECK_RTOL=CHECK_RTOL, LOOSE_COEF=LOOSE_COEF, LOOSE=LOOSE,
        ref_rows=ref_rows, ord_rows=ord_rows, table=table, rtols=rtols, bdf_rtols=bdf_rtols,
        loose_rtols=loose_rtols, dts=dts, rtols_last=rtols[-1], bdf_rtols_last=bdf_rtols[-1],
        loose_rtols_last=loose_rtols[-1], dts_last=dts[-1], est_limit=est_limit, figs=figs, clip_span=clip_span,
        largest_stable=nan if largest_stable is None else largest_stable,
        restart_cost=restart_cost or nan, ratio9=ratio9 or nan, loose_line=loose_line,
        cv9_integrator=r9["cvode_integrator"] if reached9 else "-",
        cv9_rtol=r9["cvode_rtol"] if reached9 else nan,
        cv9_ms=1e3 * (r9["cvode_time_s"] if reached9 else nan), cd9_dt=cd9_dt,
        cd9_ms=1e3 * cd9_time,
        how_cd9="measured" if cd9_measured else
        "extrapolated from the finest run with its order-2 law",
        medians=f" (medians of {timing9['repeats']} interleaved repeats)" if timing9 else "")


#: the report's text; its values come from :func:`report`
REPORT = """# Accuracy: how wrong is each integrator, on what, at what cost

References: CVODE (Adams) at rtol {REF_RTOL:g}, restarted at every switch,
checked against itself at rtol {CHECK_RTOL:g}, against the same reference with
the loose corrector (nonlinear convergence coefficient {LOOSE_COEF:g}) and
against the Richardson extrapolation (order 2) of the two finest
central-difference runs (columns: relative differences of the dissipated
fraction):

| case | dissipated fraction | depth | its residual | self-check | loose-corrector reference | Richardson |
| --- | --- | --- | --- | --- | --- | --- |
{ref_rows}

Sweeps: CVODE Adams rtol {rtols[0]:g} .. {rtols_last:g}, BDF {bdf_rtols[0]:g} ..
{bdf_rtols_last:g}, Adams with the loose corrector (`{LOOSE}`:
`nonlin_conv_coef={LOOSE_COEF:g}`, CVODE's default is 0.1) {loose_rtols[0]:g} ..
{loose_rtols_last:g} (absolute tolerances tied to rtol: `ATOL_FACTOR * rtol` times
the natural scale of each component, see `chainode.default_atol`); central
difference dt {dts[0]:g} .. {dts_last:g} s.  The stability limit estimated from the
stiffest contact (2 / omega_max, omega_max^2 = 4 * 1.5 Kn delta^0.5 / m at twice the
head-on overlap) is {est_limit:.2e} s; the largest dt of the sweep that stayed
bounded was {largest_stable:.1e} s (far too coarse to be accurate).

![work-precision]({figs[0]})

![convergence]({figs[1]})

Measured orders (central difference from dt <= 1e-7; CVODE: slope of the
residual against rtol):

| case | CD residual | CD dissipated fraction | CD peak velocity | CVODE residual vs rtol |
| --- | --- | --- | --- | --- |
{ord_rows}

What limits each integrator: the central difference is second order for the
energy with whole-step velocities in the ledger, and its residual is set by
the Hertz dynamics of the impact, not by the friction: with friction
(mu = 0.3, F_y = 4 N) it is {clip_span[0]:.4f} to {clip_span[1]:.4f} times the
frictionless chain's at every dt <= 1e-7 (`cd_residual_with_over_without_friction`
in summary.json).  The clipping of the shear increment inside a step shows
only in the dissipated fraction, still at order about 2 and below the
residual.  A variant that locates the switches inside the step was therefore
not built: it could not move the residual at all, and on the dissipated
fraction it would change the constant of a term that is already second order
and smaller.  CVODE does not restart at the switches: it goes on with
its order and step, its history rebuilt at the root in the new modes (a
restart at order 1 would cost about
{restart_cost:.1f} steps each: the reference, restarted at every switch,
against the run at the same rtol).  It is limited by the
weak non-smoothness of the Hertz force where contacts open and close, which
keeps its steps small in the vibrating tail; its energy error is a drift
that depends on the step/order path.  Its cost per step (about 2.7 us on 160
unknowns) is CVODE's vector operations (compiled for this CPU by
`chainode._nvector`), the right-hand side and the root function (guards,
the ledger residual at every step end, peak samples every contact_time/100).
The loose corrector stops the fixed-point iteration after about one pass
(1.35 instead of 1.9 right-hand sides per step); on this problem that makes
the energy drift smaller, not larger, though less regularly in rtol.

At an energy residual of 1e-9 on this case the central difference costs
{ratio9:.1f} times as much as CVODE: CVODE (`{cv9_integrator}`) reaches it at rtol
{cv9_rtol:g} in {cv9_ms:.1f} ms; the central difference needs dt =
{cd9_dt:.3e} s, {cd9_ms:.0f} ms ({how_cd9}){medians}.{loose_line}

## Conclusions (case mu = 0.3, F_y = 4 N, N = 80, 3 ms)

Cheapest setting reaching each relative error (time in ms): CVODE Adams;
CVODE Adams with the loose corrector; central difference.  Crossover: the
error level below which CVODE (its cheapest variant) is the cheaper one.

| quantity | 1e-3 | 1e-6 | 1e-9 | crossover |
| --- | --- | --- | --- | --- |
{table}

`switch_times` and `farthest_onset` are absolute errors in seconds; the rest
are relative.  All runs: `runs.csv`.
"""
