"""Fig. 8: penetration depth against the Coulomb limit mu F_y (15 pairs)."""

from __future__ import annotations

import numpy as np

from ..analysis import leading_pulse, power_law_fit, pulse_depth
from ..case import Case
from ..chain import Chain
from ..plotting import new_figure
from ._output import StudyOutput

DESCRIPTION = "Fig 8: penetration depth against mu F_y for 15 (mu, F_y) pairs, power-law fit"

MUS = (0.1, 0.3, 0.5, 0.7)
FYS = (2.0, 4.0, 6.0, 8.0)
FLOOR = 1e-3  # amplitude floor of the main wave, in units of V0
#: readings of criterion (2): a later wave at least this many times the leading peak
DOMINANCE = (0.5, 0.75, 1.0, 1.5, 2.0)


def _pairs(quick):
    pairs = [(mu, fy) for mu in MUS for fy in FYS if not (mu == 0.1 and fy == 2.0)]
    return [(0.3, 4.0), (0.5, 6.0), (0.7, 8.0)] if quick else pairs


def long_chain_cases(ctx, pairs):
    """The long-chain cases (also used by the wave_law study: one cache entry each)."""
    q = ctx.quick
    n = 120 if q else 500
    t_end = 3e-3 if q else 12e-3
    n_out = 601 if q else 2401
    opts = ctx.options(rtol=1e-8)
    cases = [Case(Chain(n=n, mu=mu, normal_force=fy), t_end, ctx.method, opts, n_out,
                  frames=("v",), label=f"mu={mu:g} F_y={fy:g} N") for mu, fy in pairs]
    return cases, {"n": n, "t_end": t_end, "n_out": n_out, "method": ctx.method,
                   "options": dict(opts), "quick": q}


def _crests(lp) -> dict:
    """Leading crest to the largest later one, in pulse widths, over spheres 10 .. depth."""
    idx = np.arange(lp["amplitude"].size)
    gap = (lp["second_time"] - lp["time"]) / lp["width"]
    ok = (idx + 1 >= 10) & (idx + 1 <= lp["depth"]) & np.isfinite(gap)
    if not ok.any():
        return {"crest_gap_min": float("nan"), "crest_gap_median": float("nan")}
    return {"crest_gap_min": float(gap[ok].min()), "crest_gap_median": float(np.median(gap[ok]))}


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "depth")
    pairs = _pairs(ctx.quick)
    cases, common = long_chain_cases(ctx, pairs)
    res = ctx.runner.run(cases, "depth")
    rows = [_case_row(mu, fy, r, common["n"], common["t_end"])
            for (mu, fy), r in zip(pairs, res)]
    lim = np.array([c["coulomb_limit"] for c in rows])
    fits = {key: power_law_fit(lim, [c[key] for c in rows])
            for key in ("depth_main_wave", "depth_main_wave_floor",
                        "depth_slip_at_main_wave_death", "depth_slip")}
    dom = {f"{q:g}": power_law_fit(lim, [c[f"depth_dominance_{q:g}"] for c in rows])
           for q in DOMINANCE}
    out.csv("depth.csv", {k: [c[k] for c in rows] for k in rows[0]})
    fig8 = _figure(out, rows, lim, fits, common["t_end"])
    e = fits["depth_main_wave"]
    headline = {
        "cases": rows, "exponent": e["exponent"], "exponent_stderr": e["exponent_stderr"],
        "exponent_floor": fits["depth_main_wave_floor"]["exponent"],
        "exponent_floor_stderr": fits["depth_main_wave_floor"]["exponent_stderr"],
        "exponent_dominance_spread": [min(f["exponent"] for f in dom.values()),
                                      max(f["exponent"] for f in dom.values())],
        "exponent_dominance": dom,
        "floor_alive_at_t_end": sum(c["main_wave_floor_end"] == "alive at t_end" for c in rows),
        "crest_gap_min_widths": float(np.nanmin([c["crest_gap_min"] for c in rows])),
        "fits": fits,
        "roughly_inverse": bool(abs(e["exponent"] + 1.0) <= max(2 * e["exponent_stderr"], 0.15)),
        "end_reached_any": any(c["end_reached"] for c in rows),
    }
    params = {**common, "floor_v0": FLOOR, "pairs": pairs}
    report = _report(common, ctx.method, rows, fits, headline, fig8)
    return out.finish(params, headline, report, ctx.runner, res)


def _case_row(mu, fy, r, n, t_end):
    """The depths of one (mu, F_y) case under each reading, and what the run says about them."""
    lp = leading_pulse(r, FLOOR)
    fs = r.first_slip_time
    t_death = lp["time"][lp["depth"] - 1] if lp["depth"] > 1 else 0.0

    def slip_front(t):
        idx = np.flatnonzero(fs <= t)
        return int(idx[-1] + 1) if idx.size else 0

    def reading(q):
        return pulse_depth(lp["amplitude"], lp["second_amplitude"], lp["time"], r.t[0],
                           r.t[-1], q, lp["spheres"])

    return {
        "mu": mu, "normal_force": fy, "coulomb_limit": mu * fy,
        "depth_main_wave": lp["depth"], "main_wave_end": lp["reason"],
        "depth_main_wave_floor": reading(None)[0], "main_wave_floor_end": reading(None)[1],
        **{f"depth_dominance_{q:g}": reading(q)[0] for q in DOMINANCE},
        "main_wave_death_time_s": float(t_death),
        "depth_slip_at_main_wave_death": slip_front(t_death),
        "depth_slip_half": slip_front(0.5 * t_end), "depth_slip": r.depth,
        "creep_second_half": r.depth - slip_front(0.5 * t_end),
        "last_slip_time_s": float(r.events["t"][-1]) if r.events.size else 0.0,
        "dissipated_fraction": r.dissipated_fraction,
        "end_reached": bool(r.stats.settings.get("final_window", n) >= n),
        "energy_residual": r.energy_residual,
        **_crests(lp),
    }


def _figure(out, rows, lim, fits, t_end):
    """Fig. 8: the three depths against the Coulomb limit, with their power laws."""
    fig, ax = new_figure(1, 1, 6.0, 4.4)
    xs = np.geomspace(lim.min() * 0.9, lim.max() * 1.1, 50)
    styles = {"depth_main_wave": ("o", "main wave (amplitude / caught up)"),
              "depth_slip_at_main_wave_death": ("s", "farthest slip when the main wave dies"),
              "depth_slip": ("^", f"farthest slip by {t_end * 1e3:.0f} ms")}
    for key, (mk, lab) in styles.items():
        y = np.array([c[key] for c in rows], float)
        f = fits[key]
        hollow = {"mfc": "none", "ms": 9} if mk == "o" else {"ms": 4}  # may coincide
        line = ax.loglog(lim, y, mk, **hollow, label=f"{lab}: exponent {f['exponent']:.2f} "
                         f"+- {f['exponent_stderr']:.2f}")[0]
        if np.isfinite(f["exponent"]):
            ax.loglog(xs, f["prefactor"] * xs ** f["exponent"], "-", lw=0.8,
                      color=line.get_color())
    ax.loglog(xs, rows[0]["depth_main_wave"] * lim[0] / xs, "k:", lw=0.8, label="slope -1")
    ax.set_xlabel("Coulomb limit mu F_y (N)")
    ax.set_ylabel("penetration depth (spheres)")
    ax.set_title("Fig. 8: depth against the Coulomb limit")
    ax.legend(fontsize=6.5)
    fig8 = out.figure(fig, "fig8_depth")
    return fig8


def _report(common, method, rows, fits, headline, fig8):
    """The report's text from the rows, the fits and the headline."""
    n, t_end, n_out, opts = common["n"], common["t_end"], common["n_out"], common["options"]
    e = fits["depth_main_wave"]
    spread, floor_alive = headline["exponent_dominance_spread"], headline["floor_alive_at_t_end"]
    inverse = headline["roughly_inverse"]
    table = "\n".join(
        f"| {c['mu']} | {c['normal_force']:g} | {c['coulomb_limit']:.2f} | {c['depth_main_wave']} "
        f"({c['main_wave_end']}) | {c['depth_slip_at_main_wave_death']} | {c['depth_slip_half']} "
        f"| {c['depth_slip']} | {c['dissipated_fraction']:.4f} |" for c in rows)
    return f"""# Penetration depth (paper Fig. 8)

{len(rows)} (mu, F_y) pairs, N = {n} (the wave front never reaches the far end:
{'checked' if not headline['end_reached_any'] else 'NOT met for some case'}), run to
{t_end * 1e3:.0f} ms with {method} ({', '.join(f'{k}={v}' for k, v in opts.items())}).

Three depths, because they measure different things:

* **main wave** (the paper's definition): the leading pulse, followed sphere by
  sphere in frames every {t_end / (n_out - 1) * 1e6:.0f} us, is gone at the first sphere where (1) its
  peak falls below {FLOOR:g} V0 or (2) a later wave is at least as large there
  (the second wave has caught up).
* **farthest slip when the main wave dies**: the slip front at the time the
  main wave's last peak passes.
* **farthest slip by the end of the run**: this one is not a converged number.
  After the main wave has died a weak, slow disturbance keeps creeping forward
  and making spheres slip now and then: the slip front moved on by the
  'creep' column below over the second half of the run.  It is reported with
  its time window ({t_end * 1e3:.0f} ms) and only as an upper envelope.

![Fig 8]({fig8})

| mu | F_y (N) | mu F_y (N) | main wave (why it ends) | slip at main-wave death | slip by {t_end * 500:.0f} ms | slip by {t_end * 1e3:.0f} ms | friction work / E0 |
| --- | --- | --- | --- | --- | --- | --- | --- |
{table}

Power-law fits depth = a (mu F_y)^b:

| depth | exponent b | std. error | R^2 |
| --- | --- | --- | --- |
""" + "\n".join(f"| {k} | {f['exponent']:.3f} | {f['exponent_stderr']:.3f} | {f.get('r2', float('nan')):.3f} |"
               for k, f in fits.items()) + f"""

**How the reading of criterion (2) moves the exponent.**  "The second wave reaches
the main wave" is read above as "a later wave at the same sphere is at least as
large as the leading pulse" (`depth_main_wave`).  With a threshold of 0.5 to 2
times the leading peak instead, the exponent goes over {spread[0]:.3f} .. {spread[1]:.3f}
(a systematic uncertainty beside the standard error {e['exponent_stderr']:.3f}).  With the
amplitude floor alone (`depth_main_wave_floor`) it is
{fits['depth_main_wave_floor']['exponent']:.3f} +- {fits['depth_main_wave_floor']['exponent_stderr']:.3f}; in {floor_alive} of
{len(rows)} cases a weak disturbance above the floor was still moving on at
{t_end * 1e3:.0f} ms, so that depth is one by a time, like the slip front
(`python -m chainode.study depth_map` shows it growing with the run).

**The two crests.**  Over spheres 10 .. depth the time from the leading crest to
the largest later one is at least {headline['crest_gap_min_widths']:.2f} widths of the
leading pulse (full width at half its peak; per pair in `depth.csv`,
`crest_gap_min`, `crest_gap_median`): the later wave does not run into the main
one; the main wave ends where it has shrunk below the later wave at the same
sphere.

**Is the paper's "roughly inverse" relation borne out?**  For the main-wave
depth the fitted exponent is {e['exponent']:.2f} +- {e['exponent_stderr']:.2f}:
{'consistent with -1 (within two standard errors or 0.15)' if inverse else 'not -1: the relation is a power law, but not an inverse one'}.
"""
