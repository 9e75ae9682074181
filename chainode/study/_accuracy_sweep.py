"""The accuracy study's sweep: references and every run, on :func:`chainode.compare`.

Each run goes through the study's case cache (:class:`~chainode.study._runner.Runner`)
one at a time (its wall time is part of the result).
"""

from __future__ import annotations

from ..case import Case
from ..compare import compare, errors
from ..options import CvodeOptions

__all__ = ["sweep_case", "REF_RTOL", "CHECK_RTOL"]

REF_RTOL, CHECK_RTOL = 1e-12, 1e-11


def sweep_case(ctx, name, chain, t_end, spheres, sweeps, variants, loose):
    """References and sweep rows of one case.

    ``sweeps``: (rtols by variant label, central-difference steps);
    ``variants``: the CVODE option records by label; ``loose``: the label of
    the loose-corrector variant (its own reference is checked too).
    Returns (reference summary, rows).
    """
    first, last = spheres
    rtols_by_variant, dts = sweeps

    def run(label, method, options):
        case = Case(chain, t_end, method, options, 31, frames=(), label=f"{name} {label}")
        return ctx.runner.run([case], "accuracy", jobs=1)[0]

    ref_opts = CvodeOptions(rtol=REF_RTOL, restart="always")
    ref = run("reference", "cvode", ref_opts)
    chk = run("self-check", "cvode", ref_opts.replace(rtol=CHECK_RTOL))
    chk_loose = run("reference loose", "cvode",
                    ref_opts.replace(nonlin_conv_coef=variants[loose].nonlin_conv_coef))
    rows = []
    for label, rtols in rtols_by_variant.items():
        rows += compare(chain, t_end, rtols=rtols, variants={label: variants[label]}, dts=(),
                        ref=ref, first=first, last=last, run=run)
    rows += compare(chain, t_end, rtols=(), dts=dts, ref=ref, first=first, last=last, run=run)
    for r in rows:
        r["case"] = name
    # Richardson extrapolation of the two finest steps of the sweep (order 2, ratio 2)
    by_dt = {r["setting"]: r for r in rows if r["method"] == "central_difference"}
    fine = sorted(by_dt)[:2]
    d1, d2 = (by_dt[dt]["dissipated_value"] for dt in (fine[1], fine[0]))
    rich = d2 + (d2 - d1) / 3
    d_ref = ref.dissipated_fraction
    summary = {
        "chain": chain.as_dict(), "t_end": t_end, "rtol": REF_RTOL,
        "dissipated_fraction": d_ref, "depth": ref.depth,
        "energy_residual": ref.energy_residual, "wall_time": ref.stats.wall_time,
        "steps": ref.stats.steps, "restarts": ref.stats.restarts,
        "self_check_rtol": CHECK_RTOL, "self_check_errors": errors(chk, ref, first, last),
        "loose_corrector_reference_errors": errors(chk_loose, ref, first, last),
        "richardson_dissipated_fraction": rich,
        "richardson_difference": abs(rich - d_ref) / d_ref if d_ref else abs(rich - d_ref),
    }
    return summary, rows



