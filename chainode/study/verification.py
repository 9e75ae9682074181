"""Fig. 3: the frictionless chain against Nesterenko's solitary-wave speed."""

from __future__ import annotations

import numpy as np

from ..analysis import wave_speed_check
from ..case import Case
from ..chain import Chain
from ..plotting import new_figure, spacetime
from ._output import StudyOutput

DESCRIPTION = "Fig 3: frictionless chain, wave speed 10 -> 70 against Nesterenko's formula (7)"

PAPER = {"numerical": 694.6, "theory": 686.3}


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "verification")
    q = ctx.quick
    chain = Chain(n=30 if q else 80, mu=0.0)
    first, last = (5, 25) if q else (10, 70)
    t_end = 1.2e-3 if q else 2.5e-3
    n_out = 601 if q else 2501
    opts = ctx.options(rtol=1e-10)
    (r,) = ctx.runner.run([Case(chain, t_end, ctx.method, opts, n_out, label="frictionless")],
                          "verification")
    chk = wave_speed_check(r, first, last)

    out.csv("velocity_time.csv", {"t_s": r.t, f"v_sphere_{first}": r.v[:, first - 1],
                                  f"v_sphere_{last}": r.v[:, last - 1]})
    every = max(1, (r.t.size - 1) // 500)  # the map's data at up to ~500 frames
    tt, vv = r.t[::every], r.v[::every]
    out.csv("spacetime_velocity.csv", {"t_s": np.repeat(tt, chain.n),
                                       "sphere": np.tile(np.arange(1, chain.n + 1), tt.size),
                                       "v": vv.ravel()})
    out.csv("peaks.csv", {"sphere": np.arange(1, chain.n + 1), "peak_velocity": r.peak_velocity,
                          "peak_time_s": r.peak_time})
    fig, (a, b) = new_figure(1, 2, 10, 3.8)
    for k in (first, last):
        a.plot(r.t * 1e3, r.v[:, k - 1], label=f"sphere {k}")
        a.axvline(r.peak_time[k - 1] * 1e3, ls=":", lw=0.8)
    a.set_xlabel("time (ms)")
    a.set_ylabel("velocity (m/s)")
    T = (r.peak_time[last - 1] - r.peak_time[first - 1]) * 1e3
    a.set_title(f"(a) T = {T:.4f} ms over D = {2 * (last - first)}R")
    a.legend()
    im = spacetime(b, r, "(b) velocity map")
    fig.colorbar(im, ax=b, label="velocity (m/s)")
    fig3 = out.figure(fig, "fig3_verification")

    headline = {"wave_speed_numerical": chk["numerical"], "wave_speed_theory": chk["theory"],
                "relative_difference": chk["relative_difference"], "max_contact_force": chk["f_max"],
                "energy_residual": r.energy_residual,
                "paper": {"wave_speed_numerical": PAPER["numerical"],
                          "wave_speed_theory": PAPER["theory"]}}
    params = {"chain": chain.as_dict(), "t_end": t_end, "spheres": [first, last],
              "method": ctx.method, "options": dict(opts), "quick": q}
    report = f"""# Verification: the frictionless chain (paper Fig. 3)

N = {chain.n}, V0 = {chain.v0} m/s, no friction; {ctx.method} ({', '.join(f'{k}={v}' for k, v in opts.items())}).
The speed is {2 * (last - first)}R over the time between the velocity peaks of
spheres {first} and {last} (peaks located inside the integration steps).

| | chainode | paper |
| --- | --- | --- |
| numerical wave speed (m/s) | {chk['numerical']:.1f} | {PAPER['numerical']} |
| formula (7) with the run's F_m (m/s) | {chk['theory']:.1f} | {PAPER['theory']} |
| difference | {100 * chk['relative_difference']:.2f} % | {100 * (PAPER['numerical'] / PAPER['theory'] - 1):.2f} % |
| maximum contact force F_m (N) | {chk['f_max']:.2f} | - |
| energy residual | {r.energy_residual:.1e} | - |

F_m is the largest contact force between spheres {first} and {last}.  Our
speed is {100 * (chk['numerical'] / PAPER['numerical'] - 1):+.2f} % from the paper's; the
difference to formula (7) is the same size as the paper's (the formula is the
long-wave approximation of the solitary wave).

![Fig 3]({fig3})
"""
    return out.finish(params, headline, report, ctx.runner, [r])
