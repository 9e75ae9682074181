"""The contact laws' sub-models on the paper's friction case and the depth law's series.

Part A: the paper's friction case (mu = 0.3, F_y = 4 N, V0 = 0.88 m/s,
N = 80, 3 ms) under each combination of laws: Hertz (the paper) or
Thornton's elastoplastic contact (three yield pressures), the paper's wall
spring or Mindlin-Deresiewicz microslip; depth, each dissipation channel's
share of E0.  Part B: the depth study's (mu, F_y) series under the four
combinations (Thornton at 1 GPa): the main wave's depth and its fitted
power law in mu F_y.
"""

from __future__ import annotations

import numpy as np

from ..analysis import leading_pulse, power_law_fit
from ..case import Case
from ..chain import Chain
from ..plotting import new_figure
from ._output import StudyOutput
from .depth import FLOOR, _pairs, long_chain_cases

DESCRIPTION = ("contact laws: the friction case and the depth law's series under Hertz or "
               "Thornton contacts and linear-Coulomb or Mindlin-Deresiewicz walls")

#: the laws of part A: label -> Chain keyword arguments
LAWS = {
    "hertz": {},
    "thornton_1.5GPa": {"contact": "thornton", "yield_pressure": 1.5e9},
    "thornton_1GPa": {"contact": "thornton", "yield_pressure": 1e9},
    "thornton_0.5GPa": {"contact": "thornton", "yield_pressure": 0.5e9},
    "mindlin_deresiewicz": {"wall_friction": "mindlin_deresiewicz"},
    "thornton_1GPa+md": {"contact": "thornton", "yield_pressure": 1e9,
                         "wall_friction": "mindlin_deresiewicz"},
}
#: the combinations of part B (besides the paper's laws, "hertz")
SERIES_LAWS = ("thornton_1GPa", "mindlin_deresiewicz", "thornton_1GPa+md")
#: left out of ``--quick`` (the test suite's size): the combination of both laws
#: is a kernel of its own, ~50 s of compiling for what the two others test
QUICK_SKIPS = ("thornton_1GPa+md",)


def _yield_ratio(chain):
    """The striker's V0 over Thornton's yield velocity of its contact (0 for Hertz)."""
    if chain.contact == "hertz":
        return 0.0
    m_eff = chain.masses[0] * chain.masses[1] / (chain.masses[0] + chain.masses[1])
    d_y = float(chain.yield_overlaps[0])
    w_y = 0.4 * float(chain.kn_contacts[0]) * d_y**2.5  # Hertz's work up to d_y
    return chain.v0 / float(np.sqrt(2.0 * w_y / m_eff))


def _row(name, r):
    ch = r.chain
    e0 = ch.energy_in
    return {
        "law": name, "yield_pressure_Pa": float(ch.yield_pressure or 0.0),
        "v0_over_v_yield": _yield_ratio(ch), "depth": r.depth,
        "friction_fraction": r.dissipated_fraction,
        "plastic_fraction": r.plastic_work / e0,
        "microslip_fraction": r.microslip_work / e0,
        "dissipated_total": r.dissipated_fraction + (r.plastic_work + r.microslip_work) / e0,
        "remaining_fraction": 1.0 - r.dissipated_fraction
        - (r.plastic_work + r.microslip_work) / e0,
        "max_contact_force_1_N": float(r.max_contact_force[0]),
        "yielded_contacts": int(np.sum(r.contact_state["branch"] > 0))
        if r.contact_state is not None else 0,
        "energy_residual": r.energy_residual, "momentum_residual": r.momentum_residual,
        "steps": r.stats.steps, "wall_time_s": r.stats.wall_time,
    }


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "contact_laws")
    q = ctx.quick
    n = 30 if q else 80
    t_end = 1.5e-3 if q else 3e-3
    opts = ctx.options(rtol=1e-10)
    laws = {k: v for k, v in LAWS.items() if not (q and k in QUICK_SKIPS)}
    series_laws = tuple(k for k in SERIES_LAWS if not (q and k in QUICK_SKIPS))
    cases = [Case(Chain(n=n, mu=0.3, normal_force=4.0, v0=0.88, **kw), t_end, ctx.method,
                  opts, 301, frames=("v",), label=name) for name, kw in laws.items()]
    res_a = dict(zip(laws, ctx.runner.run(cases, "contact_laws")))
    rows = [_row(name, r) for name, r in res_a.items()]
    out.csv("friction_case.csv", {k: [row[k] for row in rows] for k in rows[0]})
    cols = {"sphere": np.arange(1, n + 1)}
    for name, r in res_a.items():
        cols[f"{name}_peak_velocity"] = r.peak_velocity
        cols[f"{name}_max_contact_force"] = np.append(r.max_contact_force, np.nan)
        cols[f"{name}_friction_work"] = r.friction_work_sphere
    out.csv("along_chain.csv", cols)

    pairs = _pairs(q)
    hertz_cases, common = long_chain_cases(ctx, pairs)
    law_cases = [Case(Chain(**{**c.chain.as_dict(), **LAWS[law]}), c.t_end, c.method,
                      c.options, c.n_out, frames=c.frames, label=f"{c.label} {law}")
                 for law in series_laws for c in hertz_cases]
    res_b = ctx.runner.run(hertz_cases + law_cases, "contact_laws")
    lim = np.array([mu * fy for mu, fy in pairs])
    series = {}
    m = len(pairs)
    for j, law in enumerate(("hertz",) + series_laws):
        part = res_b[j * m:(j + 1) * m]
        depth = [leading_pulse(r, FLOOR)["depth"] for r in part]
        series[law] = {"depth_main_wave": depth,
                       "depth_slip": [r.depth for r in part],
                       "friction_fraction": [r.dissipated_fraction for r in part],
                       "plastic_fraction": [r.plastic_work / r.chain.energy_in for r in part],
                       "microslip_fraction": [r.microslip_work / r.chain.energy_in
                                              for r in part],
                       "fit": power_law_fit(lim, depth)}
    out.csv("depth_series.csv", {"mu": [p[0] for p in pairs], "normal_force": [p[1] for p in pairs],
                                 "coulomb_limit": lim,
                                 **{f"{law}_{k}": v for law, s in series.items()
                                    for k, v in s.items() if k != "fit"}})
    fig = _figure(out, rows, res_a, lim, series, t_end)
    fits = {law: s["fit"] for law, s in series.items()}
    headline = {"friction_case": rows, "series_laws": ["hertz", *series_laws],
                "exponent": {law: f["exponent"] for law, f in fits.items()},
                "exponent_stderr": {law: f["exponent_stderr"] for law, f in fits.items()},
                "exponent_change": {law: fits[law]["exponent"] - fits["hertz"]["exponent"]
                                    for law in series_laws}}
    params = {"n": n, "t_end": t_end, "method": ctx.method, "options": dict(opts),
              "laws": laws, "series": common, "pairs": pairs, "quick": q}
    report = _report(n, t_end, ctx.method, opts, rows, common, pairs, series, fig)
    return out.finish(params, headline, report, ctx.runner, list(res_a.values()) + res_b)


def _figure(out, rows, res_a, lim, series, t_end):
    """(a) peak velocity along the chain per law; (b) the energy's fate; (c) depth law."""
    fig, axes = new_figure(1, 3, 13.5, 4.2)
    for name, r in res_a.items():
        k = np.arange(1, r.chain.n + 1)
        axes[0].semilogy(k, np.clip(r.peak_velocity, 1e-9, None), ".-", ms=2, lw=0.8,
                         label=name)
    axes[0].set_xlabel("sphere")
    axes[0].set_ylabel("peak velocity (m/s)")
    axes[0].set_title("(a) the pulse along the chain")
    axes[0].legend(fontsize=7)
    x = np.arange(len(rows))
    fr = np.array([r["friction_fraction"] for r in rows])
    ms = np.array([r["microslip_fraction"] for r in rows])
    pl = np.array([r["plastic_fraction"] for r in rows])
    axes[1].bar(x, fr, 0.6, label="full slip (walls)")
    axes[1].bar(x, ms, 0.6, bottom=fr, label="microslip (walls)")
    axes[1].bar(x, pl, 0.6, bottom=fr + ms, label="plastic (contacts)")
    axes[1].set_xticks(x, [r["law"] for r in rows], rotation=20, fontsize=7)
    axes[1].set_ylabel(f"work / E0 at {t_end * 1e3:g} ms")
    axes[1].set_title("(b) where the input energy went")
    axes[1].legend(fontsize=7)
    xs = np.geomspace(lim.min() * 0.9, lim.max() * 1.1, 50)
    for law, s in series.items():
        f = s["fit"]
        line = axes[2].loglog(lim, s["depth_main_wave"], "o", ms=4,
                              label=f"{law}: exponent {f['exponent']:.2f} +- "
                              f"{f['exponent_stderr']:.2f}")[0]
        if np.isfinite(f["exponent"]):
            axes[2].loglog(xs, f["prefactor"] * xs ** f["exponent"], "-", lw=0.8,
                           color=line.get_color())
    axes[2].set_xlabel("Coulomb limit mu F_y (N)")
    axes[2].set_ylabel("main-wave depth (spheres)")
    axes[2].set_title("(c) the depth law under each contact law")
    axes[2].legend(fontsize=7)
    return out.figure(fig, "contact_laws")


def _report(n, t_end, method, opts, rows, common, pairs, series, fig):
    table = "\n".join(
        f"| {r['law']} | {r['yield_pressure_Pa'] / 1e9:g} | {r['v0_over_v_yield']:.2f} | "
        f"{r['depth']} | {r['friction_fraction']:.4f} | {r['microslip_fraction']:.4f} | "
        f"{r['plastic_fraction']:.4f} | {r['remaining_fraction']:.4f} | "
        f"{r['max_contact_force_1_N']:.1f} | {r['yielded_contacts']} | "
        f"{r['energy_residual']:.1e} |" for r in rows)
    laws = list(series)
    head = " | ".join(f"depth, {law}" for law in laws)
    lines = "\n".join(
        f"| {mu} | {fy:g} | {mu * fy:.2f} | "
        + " | ".join(str(series[law]["depth_main_wave"][i]) for law in laws) + " |"
        for i, (mu, fy) in enumerate(pairs))
    fits = "\n".join(
        f"| {law} | {series[law]['fit']['exponent']:.3f} | "
        f"{series[law]['fit']['exponent_stderr']:.3f} | "
        f"{series[law]['fit']['exponent'] - series['hertz']['fit']['exponent']:+.3f} |"
        for law in laws)
    shares = "\n".join(
        f"| {law} | {np.mean(series[law]['friction_fraction']):.4f} | "
        f"{np.mean(series[law]['microslip_fraction']):.4f} | "
        f"{np.mean(series[law]['plastic_fraction']):.4f} |" for law in laws)
    return f"""# Contact laws: Hertz or Thornton contacts, linear-Coulomb or Mindlin-Deresiewicz walls

**A. The paper's friction case** (N = {n}, mu = 0.3, F_y = 4 N, V0 = 0.88 m/s,
Table 1 quartz) to {t_end * 1e3:g} ms with {method}
({', '.join(f'{a}={b}' for a, b in opts.items())}): the neighbour contacts
Hertz's (the paper) or Thornton's (J Appl Mech 64, 383, 1997) at three yield
pressures p_y, the walls the paper's linear spring with Coulomb's cap or
Mindlin-Deresiewicz microslip (`md`); V0 / V_y is the striker's speed over
the yield velocity of its first contact.  Depth: the farthest sphere that
slipped in full.

| laws | p_y (GPa) | V0 / V_y | depth | full slip / E0 | microslip / E0 | plastic / E0 | left in the chain / E0 | max force, contact 1 (N) | contacts yielded | energy residual |
| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |
{table}

![contact laws]({fig})

Every dissipation channel is a term of the ledger (`Result.energy`:
`friction`, `microslip`, `plastic`), which closes to the residual in the last
column: the shares are the physics of the laws, not integration error.
Plastic work is done where the force is largest, at the striker's end;
microslip where the walls are loaded below full slip, all along the chain.

**B. The depth law under each combination.**  The depth study's {len(pairs)}
(mu, F_y) pairs (N = {common['n']}, {common['t_end'] * 1e3:g} ms,
{common['method']} {', '.join(f'{a}={b}' for a, b in common['options'].items())}),
main-wave depth as in the depth study (the leading pulse under {FLOOR:g} V0
or caught up by a later wave):

| mu | F_y (N) | mu F_y (N) | {head} |
| --- | --- | --- | {' | '.join('---' for _ in laws)} |
{lines}

Power law depth = a (mu F_y)^b (standard errors: the fits'):

| laws | b | std. error | change from Hertz |
| --- | --- | --- | --- |
{fits}

Mean shares of E0 over the series:

| laws | full slip | microslip | plastic |
| --- | --- | --- | --- |
{shares}

Data: `friction_case.csv`, `along_chain.csv` (per sphere and law),
`depth_series.csv`.
"""
