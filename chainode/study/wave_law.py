"""Fig. 10 and 11: wave speed against maximum contact force as the wave decays."""

from __future__ import annotations

import numpy as np

from ..analysis import leading_pulse, nesterenko_speed
from ..plotting import new_figure
from ._output import StudyOutput
from .depth import FLOOR, long_chain_cases

DESCRIPTION = "Fig 10-11: log wave speed against log max contact force, three stages"

STAGE1_TOL = 0.03  # stage 1: within 3 % of formula (7)
STAGE3_TOL = 0.02  # stage 3: within 2 % of the straight line fitted to the last points
STAGE3_FIT = 0.25  # the last quarter of the main wave's reach defines that line


def law_points(r, span=2):
    """(sphere, force, speed) along the main wave's reach.

    Speed is centred over ``2 span`` spheres from the exact peak times; the
    force is the maximum force of the contact ahead of the sphere.
    """
    lp = leading_pulse(r, FLOOR)
    last = lp["depth"]  # paper numbering; indices 0 .. last-1 are reached
    i = np.arange(1 + span, last - span)
    if i.size < 5:
        return np.array([]), np.array([]), np.array([])
    t = r.peak_time
    speed = 2.0 * r.chain.radius * 2 * span / (t[i + span] - t[i - span])
    force = r.max_contact_force[i]
    ok = np.isfinite(speed) & (speed > 0) & (force > 0)
    return (i + 1)[ok], force[ok], speed[ok]


def stages(chain, k, f, v):
    """Split the points into the paper's three stages.

    Returns a dict with the last sphere of stage 1, the first of stage 3, the
    stage-3 slope d log v / d log F and its intercept (None where a stage has
    no point).
    """
    none = {"stage1_end_sphere": None, "stage1_end_force": None, "stage3_start_sphere": None,
            "stage3_start_force": None, "stage3_slope": None, "stage3_intercept": None,
            "formula7_slope": 1.0 / 6.0}
    if k.size < 3:  # nothing to fit
        return none
    dev = v / np.array([nesterenko_speed(chain, x) for x in f]) - 1.0
    s1 = 0
    while s1 < k.size and abs(dev[s1]) < STAGE1_TOL:
        s1 += 1
    m = max(5, int(STAGE3_FIT * k.size))
    lf, lv = np.log(f), np.log(v)
    slope, icpt = np.polyfit(lf[-m:], lv[-m:], 1)
    off = np.abs(np.exp(lv - (slope * lf + icpt)) - 1.0)
    s3 = max(k.size - m, s1)
    while s3 > s1 and off[s3 - 1] < STAGE3_TOL:
        s3 -= 1
    if s3 >= k.size:  # every point is in stage 1: no stage 3 (before: IndexError)
        return {**none, "stage1_end_sphere": int(k[s1 - 1]), "stage1_end_force": float(f[s1 - 1])}
    return {"stage1_end_sphere": int(k[s1 - 1]) if s1 else None,
            "stage1_end_force": float(f[s1 - 1]) if s1 else None,
            "stage3_start_sphere": int(k[s3]), "stage3_start_force": float(f[s3]),
            "stage3_slope": float(slope), "stage3_intercept": float(icpt),
            "formula7_slope": 1.0 / 6.0}


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "wave_law")
    q = ctx.quick
    series = {"normal_force": [(0.3, fy) for fy in ((4.0, 8.0) if q else (2.0, 4.0, 6.0, 8.0))],
              "friction_coefficient": [(mu, 4.0) for mu in ((0.3, 0.7) if q else
                                                           (0.1, 0.3, 0.5, 0.7))]}
    pairs = sorted({p for ps in series.values() for p in ps})
    cases, common = long_chain_cases(ctx, pairs)  # the very cases of the depth study
    res = dict(zip(pairs, ctx.runner.run(cases, "wave_law")))

    fig, axes = new_figure(1, 2, 10.0, 4.2)
    results = {}
    for ax, (sname, ps), fno in zip(axes, series.items(), (10, 11)):
        allf = []
        for mu, fy in ps:
            r = res[(mu, fy)]
            k, f, v = law_points(r)
            lab = f"F_y={fy:g} N" if sname == "normal_force" else f"mu={mu:g}"
            tag = f"mu{mu:g}_Fy{fy:g}"
            out.csv(f"law_{tag}.csv", {"sphere": k, "max_force_N": f, "speed_m_s": v})
            if k.size < 8:
                continue
            st = stages(r.chain, k, f, v)
            results[tag] = {"mu": mu, "normal_force": fy, **st}
            line = ax.loglog(f, v, ".", ms=3, label=lab)[0]
            if st["stage3_start_sphere"] is not None:
                ff = np.array([f.min(), f[k >= st["stage3_start_sphere"]].max()])
                ax.loglog(ff, np.exp(st["stage3_intercept"]) * ff ** st["stage3_slope"], "-",
                          lw=1.0, color=line.get_color())
            allf.append(f)
        if allf:
            fs = np.geomspace(min(a.min() for a in allf), max(a.max() for a in allf), 50)
            ax.loglog(fs, [nesterenko_speed(res[ps[0]].chain, x) for x in fs], "k--", lw=0.8,
                      label="formula (7)")
        ax.set_xlabel("maximum contact force (N)")
        ax.set_ylabel("wave speed (m/s)")
        ax.set_title(f"Fig. {fno}: {'F_y series, mu = 0.3' if fno == 10 else 'mu series, F_y = 4 N'}")
        ax.legend(fontsize=7)
    fig1011 = out.figure(fig, "fig10_11_wave_law")

    slopes_fy = {r["normal_force"]: r["stage3_slope"] for r in results.values()
                 if r["mu"] == 0.3}
    slopes_mu = {r["mu"]: r["stage3_slope"] for r in results.values()
                 if r["normal_force"] == 4.0}
    rows = "\n".join(
        f"| {r['mu']} | {r['normal_force']:g} | {r['stage1_end_sphere']} | "
        f"{(r['stage1_end_force'] or float('nan')):.1f} | {r['stage3_start_sphere']} | "
        f"{(r['stage3_start_force'] or float('nan')):.2f} | "
        f"{(r['stage3_slope'] or float('nan')):.3f} |" for r in results.values())
    headline = {"cases": list(results.values()), "stage3_slope_by_normal_force": slopes_fy,
                "stage3_slope_by_mu": slopes_mu}
    params = {**common, "series": series, "stage1_tol": STAGE1_TOL, "stage3_tol": STAGE3_TOL}
    report = f"""# Wave speed against maximum contact force (paper Fig. 10 and 11)

Along the main wave's reach (see the depth study; the same runs), the local
speed (over 4 spheres, from the exact peak times) against the maximum contact
force, on log axes, with Nesterenko's formula (7) (slope 1/6) dashed.

![Fig 10-11]({fig1011})

Stages: **1** while the speed is within {100 * STAGE1_TOL:g} % of formula (7);
**3** the final stretch that stays within {100 * STAGE3_TOL:g} % of the straight line
fitted to the last {100 * STAGE3_FIT:g} % of the reach; **2** (transition) in between.

| mu | F_y (N) | stage 1 ends at sphere | at force (N) | stage 3 starts at sphere | at force (N) | stage-3 slope |
| --- | --- | --- | --- | --- | --- | --- |
{rows}

The paper: the stage-3 line depends on F_y but not on mu.  Stage-3 slopes
here, F_y series: {', '.join(f'{k:g} N: {v:.3f}' for k, v in slopes_fy.items())};
mu series at 4 N: {', '.join(f'{k:g}: {v:.3f}' for k, v in slopes_mu.items())}.
"""
    return out.finish(params, headline, report, ctx.runner, list(res.values()))
