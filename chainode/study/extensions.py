"""Beyond the paper: dimer, tapered, precompressed, walled and damped chains.

The paper's friction case (mu = 0.3, F_y = 4 N, V0 = 0.88 m/s, N = 80,
3 ms), changed one thing at a time, with both ledgers of every run.
"""

from __future__ import annotations

import numpy as np

from ..case import Case
from ..chain import Chain
from ..plotting import new_figure
from ._output import StudyOutput

DESCRIPTION = "beyond the paper: dimer, tapered, precompressed, end-wall and damped chains"

#: the variants: label -> (what changes, Chain keyword arguments or constructor)
VARIANTS = {
    "paper": ("the paper's chain", {}),
    "dimer": ("dimer: R = 9 / 6 mm alternating (striker 9 mm)", {"dimer": (9e-3, 6e-3)}),
    "tapered": ("tapered: R_i = 9 mm x 0.99^i", {"tapered": 0.99}),
    "end_wall": ("rigid steel wall at the far end", {"far_end": "wall"}),
    "precompressed": ("precompression F_0 = 5 N (far-end wall)",
                      {"far_end": "wall", "precompression": 5.0}),
    "damped": ("viscoelastic contacts, A = 1e-7 s", {"damping": 1e-7}),
}


def _chain(n, spec):
    kw = dict(spec)
    base = dict(n=n, mu=0.3, normal_force=4.0, v0=0.88)
    if "dimer" in kw:
        return Chain.dimer(radius=kw.pop("dimer"), **base, **kw)
    if "tapered" in kw:
        return Chain.tapered(q=kw.pop("tapered"), **base, **kw)
    return Chain(**base, **kw)


def _decay_length(r):
    """Spheres over which the peak momentum m_i v_i falls by e (fit over spheres 5 .. depth).

    Momentum, not velocity: in a tapered chain the velocity of the shrinking
    spheres grows while what they carry falls.
    """
    k = np.arange(1, r.chain.n + 1)
    pm = r.chain.masses * r.peak_velocity
    ok = (k >= 5) & (k <= max(r.depth, 6)) & (pm > 0)
    if ok.sum() < 3:
        return float("nan")
    slope = np.polyfit(k[ok], np.log(pm[ok]), 1)[0]
    return float(-1.0 / slope) if slope < 0 else float("inf")


def _comparison(rows) -> str:
    """One measured sentence per variant, against the paper's chain."""
    p = rows["paper"]
    lines = []
    for v, r in rows.items():
        if v == "paper":
            continue
        df = r["dissipated_fraction"] - p["dissipated_fraction"]
        extra = (f", damping {r['damping_fraction']:.4f} of E0" if r["damping_fraction"] > 0
                 else "")
        wall = (f", the far-end wall took {r['end_wall_impulse_over_p0']:.2f} p0"
                if r["end_wall_impulse_over_p0"] > 0 else "")
        lines.append(f"- {v}: friction work {df:+.4f} of E0{extra}, decay length "
                     f"{r['decay_length_spheres']:.1f} spheres, depth {r['depth']}{wall}.")
    return "\n".join(lines)


def run(ctx):
    """Run the study; returns its summary."""
    out = StudyOutput(ctx.out, "extensions")
    q = ctx.quick
    n = 30 if q else 80
    t_end = 1.5e-3 if q else 3e-3
    opts = ctx.options(rtol=1e-10)
    chains = {k: _chain(n, spec) for k, (_, spec) in VARIANTS.items()}
    cases = [Case(ch, t_end, ctx.method, opts, 301, frames=("v",), label=k)
             for k, ch in chains.items()]
    results = dict(zip(chains, ctx.runner.run(cases, "extensions")))
    rows = {name: _row(name, r) for name, r in results.items()}
    k = np.arange(1, n + 1)
    cols = {"sphere": k}
    for name, r in results.items():
        cols[f"{name}_peak_velocity"] = r.peak_velocity
        cols[f"{name}_mass"] = r.chain.masses
        cols[f"{name}_max_contact_force"] = np.append(r.max_contact_force, np.nan)
        cols[f"{name}_friction_work"] = r.friction_work_sphere
    out.csv("along_chain.csv", cols)
    out.csv("variants.csv", {key: [rows[v][key] for v in rows] for key in
                             ("depth", "dissipated_fraction", "damping_fraction",
                              "end_wall_impulse_over_p0", "decay_length_spheres",
                              "energy_residual", "momentum_residual")} | {"variant": list(rows)})
    fig_png = _figure(out, results, rows, t_end)
    report = _report(n, t_end, ctx.method, opts, rows, fig_png)
    params = {"n": n, "t_end": t_end, "method": ctx.method, "options": dict(opts),
              "variants": {k: v[0] for k, v in VARIANTS.items()}, "quick": q}
    return out.finish(params, {"variants": rows}, report, ctx.runner,
                      list(results.values()))


def _row(name, r):
    """The numbers of one variant's run."""
    ch, n = r.chain, r.chain.n
    return {
        "what": VARIANTS[name][0], "depth": r.depth,
        "dissipated_fraction": r.dissipated_fraction,
        "damping_fraction": float(r.energy["damping"][-1] / ch.energy_in),
        # the far-end wall's impulse beyond holding the static load F_0 t
        "end_wall_impulse_over_p0": float(-(r.momentum["end_impulse"][-1]
                                            + r.momentum["load_impulse"][-1])
                                          / ch.momentum_in) + 0.0,
        "wall_impulse_over_p0": float(-r.momentum["wall_impulse"][-1] / ch.momentum_in),
        "decay_length_spheres": _decay_length(r),
        "peak_velocity_sphere_20": float(r.peak_velocity[min(19, n - 1)]),
        "energy_residual": r.energy_residual, "momentum_residual": r.momentum_residual,
        "events": int(r.events.size), "wall_time_s": r.stats.wall_time,
    }


def _figure(out, results, rows, t_end):
    """Peak momentum, contact force and friction work along the chain; the energy's fate."""
    fig, axes = new_figure(2, 2, 9.6, 7.0)
    for name, r in results.items():
        k = np.arange(1, r.chain.n + 1)
        axes[0, 0].semilogy(k, np.clip(r.chain.masses * r.peak_velocity, 1e-9, None), ".-",
                            ms=2, lw=0.8, label=name)
        axes[0, 1].semilogy(k[:-1], np.clip(r.max_contact_force, 1e-3, None), ".-", ms=2,
                            lw=0.8, label=name)
        axes[1, 0].semilogy(k[1:], np.clip(r.friction_work_sphere[1:], 1e-12, None), ".-",
                            ms=2, lw=0.8, label=name)
    axes[0, 0].set_ylabel("peak momentum m v (kg m/s)")
    axes[0, 0].set_title("(a) decay of the pulse's momentum")
    axes[0, 1].set_ylabel("maximum contact force (N)")
    axes[0, 1].set_title("(b) maximum contact force")
    axes[1, 0].set_ylabel("friction work (J)")
    axes[1, 0].set_title("(c) friction work per sphere")
    for ax in (axes[0, 0], axes[0, 1], axes[1, 0]):
        ax.set_xlabel("sphere")
        ax.legend(fontsize=7)
    names = list(rows)
    x = np.arange(len(names))
    ax = axes[1, 1]
    ax.bar(x - 0.2, [rows[v]["dissipated_fraction"] for v in names], 0.4, label="friction")
    ax.bar(x + 0.2, [rows[v]["damping_fraction"] for v in names], 0.4, label="damping")
    ax.set_xticks(x, names, rotation=30, fontsize=7)
    ax.set_ylabel(f"work / E0 at {t_end * 1e3:g} ms")
    ax.set_title("(d) where the input energy went")
    ax.legend(fontsize=7)
    return out.figure(fig, "extensions")


def _report(n, t_end, method, opts, rows, fig_png):
    """The report's text from the variants' numbers."""
    table = "\n".join(
        f"| {v} | {rows[v]['what']} | {rows[v]['depth']} | {rows[v]['dissipated_fraction']:.4f}"
        f" | {rows[v]['damping_fraction']:.4f} | {rows[v]['decay_length_spheres']:.1f} | "
        f"{rows[v]['end_wall_impulse_over_p0']:.3f} | {rows[v]['energy_residual']:.1e} | "
        f"{rows[v]['momentum_residual']:.1e} |" for v in rows)
    p = rows["paper"]
    return f"""# Beyond the paper: one change at a time

The paper's friction case (N = {n}, mu = 0.3, F_y = 4 N, V0 = 0.88 m/s, Table 1
quartz) run to {t_end * 1e3:g} ms with {method} ({', '.join(f'{a}={b}' for a, b in opts.items())}),
and five variants of it.  Depth: the farthest sphere that slipped (at N = 80
the paper's chain slips out to its end within 3 ms); decay length: spheres
over which the peak momentum falls by a factor e (a fit of log peak momentum m_i v_i over spheres 5 to the depth: in a tapered chain the
shrinking spheres speed up while what they carry falls); the far-end wall's
impulse beyond holding the static load (F_0 t) over the striker's momentum p0.

| variant | change | depth | friction work / E0 | damping work / E0 | decay length (spheres) | far-end wall impulse / p0 | energy residual | momentum residual |
| --- | --- | --- | --- | --- | --- | --- | --- | --- |
{table}

![variants]({fig_png})

How to read it.  Every variant closes both ledgers (energy: kinetic, Hertz,
far-end wall, wall shear, friction, damping, load work; momentum: side walls'
friction impulse, far-end wall's impulse, load impulse: the last two columns),
so the differences between the rows are physics, not integration error.
Against the paper's chain ({p['dissipated_fraction']:.4f} of E0 taken by
friction, decay length {p['decay_length_spheres']:.1f} spheres):
{_comparison(rows)}

Data: `along_chain.csv` (peak velocity, maximum contact force and friction
work per sphere for each variant), `variants.csv`.
"""
