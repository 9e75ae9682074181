"""Shared body of the normal_force (Fig 4-5) and friction_coefficient (Fig 6-7) studies."""

from __future__ import annotations

import numpy as np

from ..analysis import local_wave_speed, main_wave
from ..case import Case
from ..chain import Chain
from ..plotting import along_chain, new_figure, spacetime
from ._output import StudyOutput


def run_series(ctx, name, title, figs, pairs, label):
    """Run one series of chains; ``pairs`` is a list of (mu, F_y)."""
    out = StudyOutput(ctx.out, name)
    q = ctx.quick
    n = 30 if q else 80
    t_end = 1.5e-3 if q else 4e-3
    n_out = 301 if q else 801
    if q:
        pairs = pairs[::3]
    opts = ctx.options(rtol=1e-9)
    chains = [Chain(n=n, mu=mu, normal_force=fy) for mu, fy in pairs]
    cases = [Case(c, t_end, ctx.method, opts, n_out, label=label(c)) for c in chains]
    res = ctx.runner.run(cases, name)
    labels = [label(c) for c in chains]

    fig, axes = new_figure(1, len(res), 3.0 * len(res), 3.6, sharey=True)
    axes = np.atleast_1d(axes)
    vmax = max(float(np.max(r.v[:, 1:])) for r in res)
    for ax, r, lab in zip(axes, res, labels):
        im = spacetime(ax, r, lab, vmax=vmax)
    fig.colorbar(im, ax=list(axes), label="velocity (m/s)")
    fa = out.figure(fig, f"fig{figs[0]}_spacetime")
    fig, axes = new_figure(2, 2, 9.0, 7.0)
    along_chain(axes.ravel(), res, labels)
    fb = out.figure(fig, f"fig{figs[1]}_along_chain")

    cases_out = []
    for r, lab, (mu, fy) in zip(res, labels, pairs):
        k = np.arange(1, n + 1)
        tag = lab.replace(" ", "").replace("=", "").replace(",", "_")
        f = np.append(r.max_contact_force, np.nan)
        out.csv(f"along_chain_{tag}.csv", {"sphere": k, "peak_time_s": r.peak_time,
                                           "peak_velocity": r.peak_velocity,
                                           "max_contact_force_right_N": f,
                                           "friction_work_J": r.friction_work_sphere})
        ks, vs = local_wave_speed(r)
        out.csv(f"wave_speed_{tag}.csv", {"sphere": ks, "speed_m_s": vs})
        mw = main_wave(r)
        cases_out.append({"mu": mu, "normal_force": fy, "depth_slip": r.depth,
                          "main_wave_depth": mw["depth"], "main_wave_end": mw["reason"],
                          "dissipated_fraction": r.dissipated_fraction,
                          "peak_velocity_last": float(r.peak_velocity[-1]),
                          "max_contact_force_last": float(r.max_contact_force[-1]),
                          "energy_residual": r.energy_residual})
    rows = "\n".join(
        f"| {c['mu']} | {c['normal_force']} | {c['dissipated_fraction']:.4f} | {c['depth_slip']} "
        f"| {c['main_wave_depth']} ({c['main_wave_end']}) | {c['peak_velocity_last']:.3g} "
        f"| {c['max_contact_force_last']:.3g} |" for c in cases_out)
    decays = all(a["peak_velocity_last"] > b["peak_velocity_last"]
                 for a, b in zip(cases_out, cases_out[1:]))
    headline = {"cases": cases_out, "decay_grows_with_friction": decays}
    params = {"n": n, "t_end": t_end, "pairs": pairs, "method": ctx.method,
              "options": dict(opts), "quick": q}
    report = f"""# {title}

N = {n}, V0 = 0.88 m/s, run to {t_end * 1e3:.1f} ms with {ctx.method}
({', '.join(f'{k}={v}' for k, v in opts.items())}).

![space-time maps]({fa})

![along the chain]({fb})

| mu | F_y (N) | friction work / E0 | farthest slip | main wave reaches (why it ends) | peak v at sphere {n} (m/s) | max force at the last contact (N) |
| --- | --- | --- | --- | --- | --- | --- |
{rows}

The paper: all of these decay faster for a larger Coulomb limit.  Here the
wave arriving at the far end is {'weaker for every step up in friction' if decays else 'not monotone in the friction'}.
The main wave is followed sphere by sphere while its peak times increase and
its peak velocity stays above 1e-3 V0.
"""
    return out.finish(params, headline, report, ctx.runner, res)
