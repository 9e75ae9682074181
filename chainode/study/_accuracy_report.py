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


def report(*, REF_RTOL, CHECK_RTOL, LOOSE_COEF, ref_rows, rtols, bdf_rtols, LOOSE, loose_rtols, dts, est_limit, stable, figs, ord_rows, clip_span, restart_cost, ratio9, cv9, cd9_dt, cd9_time, cd9_measured, timing9, table, adams9, ratio9_default) -> str:
    """The text of ``accuracy/report.md``."""
    loose_line = ""
    if cv9 is not None and cv9["integrator"] != "adams" and ratio9_default:
        loose_line = (f"  With CVODE's default corrector (nonlinear convergence coefficient "
                      f"0.1) the cheapest run at 1e-9 is rtol {adams9['setting']:g} in "
                      f"{1e3 * adams9['wall_time']:.1f} ms: {ratio9_default:.1f} times cheaper "
                      f"than the central difference.")
    return f"""# Accuracy: how wrong is each integrator, on what, at what cost

References: CVODE (Adams) at rtol {REF_RTOL:g}, restarted at every switch,
checked against itself at rtol {CHECK_RTOL:g}, against the same reference with
the loose corrector (nonlinear convergence coefficient {LOOSE_COEF:g}) and
against the Richardson extrapolation (order 2) of the two finest
central-difference runs (columns: relative differences of the dissipated
fraction):

| case | dissipated fraction | depth | its residual | self-check | loose-corrector reference | Richardson |
| --- | --- | --- | --- | --- | --- | --- |
{ref_rows}

Sweeps: CVODE Adams rtol {rtols[0]:g} .. {rtols[-1]:g}, BDF {bdf_rtols[0]:g} ..
{bdf_rtols[-1]:g}, Adams with the loose corrector (`{LOOSE}`:
`nonlin_conv_coef={LOOSE_COEF:g}`, CVODE's default is 0.1) {loose_rtols[0]:g} ..
{loose_rtols[-1]:g} (absolute tolerances tied to rtol: `ATOL_FACTOR * rtol` times
the natural scale of each component, see `chainode.default_atol`); central
difference dt {dts[0]:g} .. {dts[-1]:g} s.  The stability limit estimated from the
stiffest contact (2 / omega_max, omega_max^2 = 4 * 1.5 Kn delta^0.5 / m at twice the
head-on overlap) is {est_limit:.2e} s; the largest dt of the sweep that stayed
bounded was {max(stable) if stable else float('nan'):.1e} s (far too coarse to be accurate).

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
{restart_cost if restart_cost else float('nan'):.1f} steps each: the reference, restarted at every switch,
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
{ratio9 if ratio9 else float('nan'):.1f} times as much as CVODE: CVODE (`{cv9['integrator'] if cv9 else '-'}`) reaches it at rtol
{cv9['setting'] if cv9 else float('nan'):g} in {1e3 * (cv9['wall_time'] if cv9 else float('nan')):.1f} ms; the central difference needs dt =
{cd9_dt:.3e} s, {1e3 * cd9_time:.0f} ms ({'measured' if cd9_measured else 'extrapolated from the finest run with its order-2 law'}){' (medians of ' + str(timing9['repeats']) + ' interleaved repeats)' if timing9 else ''}.{loose_line}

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
