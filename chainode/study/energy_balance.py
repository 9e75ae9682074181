"""Fig. 12 and 13: where the impact energy goes (N = 80, F_y = 6 N, mu = 0.3)."""

from __future__ import annotations

import numpy as np

from ..analysis import wave_energy_track
from ..case import Case
from ..chain import Chain
from ..plotting import energy_shares, new_figure
from ._output import StudyOutput

DESCRIPTION = "Fig 12-13: energy shares against time, main-wave energy and friction cut-off"

SETTLE = 1e-4  # friction work counts as settled once it changes by < SETTLE * E0


KNEE = 1e-2  # main dissipation ends where friction work per length < KNEE x sphere 2's


def _knee(res, per_len):
    low = np.flatnonzero(per_len[1:] < KNEE * per_len[1]) + 1
    return int(low[0] + 1) if low.size else res.chain.n


def _settle_time(r):
    w = r.energy["friction"] / r.chain.energy_in
    moving = np.flatnonzero(np.abs(w[-1] - w) > SETTLE)
    return float(r.t[moving[-1] + 1]) if moving.size else 0.0


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "energy_balance")
    q = ctx.quick
    main = Chain(n=30 if q else 80, mu=0.3, normal_force=6.0)
    long = Chain(n=60 if q else 250, mu=0.3, normal_force=6.0)
    t_end = 3e-3 if q else 20e-3
    n_out = 601 if q else 2001
    opts = ctx.options(rtol=1e-10)
    cases = [Case(main, t_end, ctx.method, opts, n_out, label=f"N={main.n}"),
             Case(long, t_end, ctx.method, opts, n_out, label=f"N={long.n}")]
    r, rl = ctx.runner.run(cases, "energy_balance")
    en = {k: v / main.energy_in for k, v in r.energy.items() if k != "residual"}
    out.csv("energy_shares.csv", {"t_s": r.t, **{f"{k}_share": v for k, v in en.items()},
                                  "residual": r.energy["residual"]})
    fig12 = _fig12(out, r)
    rows = _wave_and_work(out, {"main": r, "long": rl})
    fig13 = _fig13(out, rows, main.energy_in)
    knee = {tag: _knee(v[0], v[4]) for tag, v in rows.items()}
    headline = {
        "dissipated_fraction": r.dissipated_fraction,
        "energy_residual": r.energy_residual,
        "cutoff_sphere": r.depth,
        "cutoff_sphere_long_chain": rl.depth,
        "main_dissipation_end_sphere": knee["main"],
        "main_dissipation_end_sphere_long_chain": knee["long"],
        "dissipated_fraction_long_chain": rl.dissipated_fraction,
        "final_shares": {k: float(v[-1]) for k, v in en.items()},
        "friction_settle_time_s": _settle_time(r),
        "last_slip_time_s": float(r.events["t"][-1]) if r.events.size else 0.0,
    }
    params = {"chain": main.as_dict(), "long_chain_n": long.n, "t_end": t_end,
              "n_out": n_out, "method": ctx.method, "options": dict(opts), "quick": q}
    report = _report(ctx.method, opts, t_end, r, rl, headline, fig12, fig13)
    return out.finish(params, headline, report, ctx.runner, [r, rl])


def _fig12(out, r):
    """Fig. 12: the energy shares over time and the ledger's residual."""
    fig, (ax, ax2) = new_figure(2, 1, 6.4, 6.0, sharex=True,
                                gridspec_kw={"height_ratios": [3, 1]})
    energy_shares(ax, r)
    ax.set_title(f"Fig. 12: energy shares, N={r.chain.n}, F_y=6 N, mu=0.3")
    ax2.semilogy(r.t * 1e3, np.abs(r.energy["residual"]) + 1e-18)
    ax2.set_ylabel("|ledger residual| / E0")
    ax2.set_xlabel("time (ms)")
    return out.figure(fig, "fig12_energy_shares")


def _wave_and_work(out, results):
    """Per chain: the main wave's energy track and the friction work per length (CSV too)."""
    rows = {}
    for tag, res in results.items():
        e0 = res.chain.energy_in
        tw, pw, ew = wave_energy_track(res)
        k = np.arange(1, res.chain.n + 1)
        per_len = res.friction_work_sphere / (2 * res.chain.radius)
        out.csv(f"wave_energy_{tag}.csv", {"t_s": tw, "sphere": pw, "energy_J": ew,
                                           "energy_share": ew / e0})
        out.csv(f"friction_work_{tag}.csv", {
            "sphere": k, "position_m": (2 * k - 1) * res.chain.radius,
            "friction_work_J": res.friction_work_sphere, "friction_work_per_m": per_len,
            "first_slip_s": res.first_slip_time})
        rows[tag] = (res, tw, pw, ew, per_len)
    return rows


def _fig13(out, rows, e0):
    """Fig. 13: the main wave's energy against its position; friction work per length."""
    fig, axes = new_figure(1, 2, 9.6, 3.8)
    for tag, (res, tw, pw, ew, per_len) in rows.items():
        lab = f"N={res.chain.n}"
        axes[0].semilogy(pw, ew / e0, ".-", ms=2, label=lab)
        k = np.arange(1, res.chain.n + 1)
        axes[1].semilogy(k[per_len > 0], per_len[per_len > 0], ".-", ms=2, label=lab)
        for ax in axes:
            ax.axvline(res.depth, ls="--", lw=0.8, color=axes[1].lines[-1].get_color())
    axes[0].set_xlabel("position of the main wave (sphere)")
    axes[0].set_ylabel("main-wave energy / E0")
    axes[0].set_title("(a) energy of the main wave")
    axes[1].set_xlabel("sphere")
    axes[1].set_ylabel("friction work per unit length (J/m)")
    axes[1].set_title("(b) friction work; dashed: cut-off (farthest slip)")
    for ax in axes:
        ax.legend(fontsize=7)
    return out.figure(fig, "fig13_wave_energy")


def _report(method, opts, t_end, r, rl, h, fig12, fig13):
    """The report's text from the numbers (``h``: the headline)."""
    main_n, long_n = r.chain.n, rl.chain.n
    final, knee_long = h["final_shares"], h["main_dissipation_end_sphere_long_chain"]
    settle, last_slip = h["friction_settle_time_s"], h["last_slip_time_s"]
    return f"""# Energy balance (paper Fig. 12 and 13)

N = {main_n}, F_y = 6 N, mu = 0.3, V0 = 0.88 m/s, run to {t_end * 1e3:.0f} ms with
{method} ({', '.join(f'{k}={v}' for k, v in opts.items())}).

![Fig 12]({fig12})

| quantity | chainode | paper |
| --- | --- | --- |
| friction work / E0 at {t_end * 1e3:.0f} ms | {r.dissipated_fraction:.4f} | "most of the input" |
| kinetic / Hertz / wall-shear share at the end | {final['kinetic']:.4f} / {final['hertz']:.2e} / {final['shear']:.4f} | rest stays as kinetic and elastic energy |
| max ledger residual (all steps) | {r.energy_residual:.2e} | - |
| friction work settled (within {SETTLE:g} E0) after | {settle * 1e3:.2f} ms | - |
| last slip event | {last_slip * 1e3:.2f} ms | - |
| cut-off sphere (farthest that slipped), N = {main_n} | {r.depth} | - |
| cut-off sphere, N = {long_n} | {rl.depth} | - |
| end of the main dissipation (friction work per length < {KNEE:g} of sphere 2's), N = {long_n} | {knee_long} | - |

The ledger is kinetic + Hertz elastic + wall-shear elastic energy + friction
work; its residual is the integrator's energy error.  Slip does not stop
abruptly: after the main wave a weak disturbance keeps making a few spheres
slip (events in the last ms: {int(np.sum(r.events['t'] > t_end - 1e-3))}), which
is why the dissipated fraction creeps up slowly after the wave has died.
In the N = {main_n} chain the main wave reaches the free end before it dies,
so the cut-off equals the chain length; the N = {long_n} chain shows where
slip stops when there is no end to reach (within {t_end * 1e3:.0f} ms): the
friction work per unit length falls by two orders of magnitude near sphere
{knee_long}, where the main wave has lost almost all of its energy; what is
left travels on as a weak wave in the stick regime (the paper's stage 3) and
makes a sphere slip now and then, out to sphere {rl.depth}.

![Fig 13]({fig13})

Data: `energy_shares.csv`, `wave_energy_*.csv`, `friction_work_*.csv`.
"""
