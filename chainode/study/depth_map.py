"""Depth over a dense (mu F_y, V0) map: does it collapse on one combination of them.

Only a sweep makes this study possible: 40 Coulomb limits mu F_y from 0.2
to 6 N (five friction coefficients taking turns, F_y = C / mu) times 6
impact velocities from 0.1 to 5 m/s, 240 chains, each long enough that the
wave never reaches its end (checked), run through :func:`chainode.sweep`
(its store lives in the study cache; a killed study resumes).

Each chain's length, duration and frame spacing are planned from a rough
law (``D ~ 425 (V0 / 0.88)^1.2 (0.2 / C)`` spheres, from three trial runs;
it only sizes the runs); a case whose main wave is still alive at its end
is run again for twice as long.  The frames are 0.4 sphere transits apart
(``2 R / c``, ``c`` the trial wave speed); on chains deeper than 300
spheres every k-th sphere is kept (``record=k``), so depths are known to
within k - 1 spheres: that resolution is reported with the depths.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..analysis import power_law_fit, pulse_depth
from ..chain import Chain
from ..plotting import new_figure
from ..sweep import sweep
from ._output import StudyOutput

DESCRIPTION = "depth on a dense (mu F_y, V0) map: fits, collapse, readings of the criterion"

MUS = (0.2, 0.3, 0.5, 0.7, 1.0)
FLOOR = 1e-3
DOMINANCE = (0.5, 0.75, 1.0, 1.5, 2.0)  # readings of "the second wave reaches the main wave"
RADIUS = Chain().radius


def grid(quick: bool):
    """(C values, their (mu, F_y), V0 values)."""
    if quick:
        cs, v0s = np.geomspace(0.8, 6.0, 5), np.array([0.3, 0.88])
    else:
        cs, v0s = np.geomspace(0.2, 6.0, 40), np.geomspace(0.1, 5.0, 6)
    pairs = [(MUS[k % len(MUS)], float(c) / MUS[k % len(MUS)]) for k, c in enumerate(cs)]
    return cs, pairs, v0s


def plan_case(mu, fy, v0, rtol, stretch=1.0):
    """A case sized by the planning law (``stretch``: times longer, for a second try)."""
    c_lim = mu * fy
    depth = 425.0 * (v0 / 0.88) ** 1.2 * (0.2 / c_lim)
    speed = 588.0 * (v0 / 0.88) ** 0.2
    transit = 2 * RADIUS / speed
    t_end = stretch * (1.25 * depth * transit + 1e-3)
    n = int(stretch * 1.4 * depth + 150)
    stride = max(1, math.ceil(depth / 300))
    return {"n": n, "mu": mu, "normal_force": fy, "v0": float(v0), "t_end": t_end,
            "n_out": int(t_end / (0.4 * transit)) + 1, "rtol": rtol, "record": stride}


def _run(ctx, cases):
    store = os.path.join(ctx.runner.cache_dir, "depth_map")
    res = sweep(cases, store, jobs=ctx.runner.jobs, quiet=ctx.runner.quiet)
    ctx.runner.computed += res.computed
    ctx.runner.cached += res.reused
    return res


def _depths(rec, dominance):
    """The main-wave depth of a record under one reading (None: the floor alone)."""
    n = rec["case"]["n"]
    amp, amp2, tim = (np.full(n, np.nan) for _ in range(3))
    idx = np.array(rec["pulse_spheres"], int)
    for arr, key in ((amp, "pulse_amplitude"), (amp2, "pulse_second_amplitude"),
                     (tim, "pulse_time")):
        arr[idx] = [np.nan if x is None else x for x in rec[key]]
    t0, t1 = rec["frame_span"]
    return pulse_depth(amp, amp2, tim, t0, t1, dominance, idx)


def _slip_at(rec, t):
    fs = np.array([np.inf if x is None else x for x in rec["first_slip_time"]])
    k = np.flatnonzero(fs <= t)
    return int(k[-1] + 1) if k.size else 0


def _column(rec, key):
    return np.array([np.nan if x is None else x for x in rec[key]], float)


def _crest_gap(rec, depth):
    """(t2 - t1) / width over spheres 10 .. depth: (smallest, median, sphere of the smallest)."""
    idx = np.array(rec["pulse_spheres"], int)
    t1, t2, w = (_column(rec, k) for k in ("pulse_time", "pulse_second_time", "pulse_width"))
    ok = (idx + 1 >= 10) & (idx + 1 <= depth) & np.isfinite(t2) & np.isfinite(w) & (w > 0)
    if not ok.any():
        return math.nan, math.nan, 0
    g = (t2[ok] - t1[ok]) / w[ok]
    return float(g.min()), float(np.median(g)), int(idx[ok][np.argmin(g)] + 1)


def _floor_depth_by(rec, t):
    """The floor-alone depth counting only leading crests that passed by ``t``."""
    idx = np.array(rec["pulse_spheres"], int)
    a, tim = _column(rec, "pulse_amplitude"), _column(rec, "pulse_time")
    depth = 1
    for k, i in enumerate(idx):
        if not (np.isfinite(a[k]) and tim[k] <= t):
            break
        depth = int(i) + 1
    return depth


def _global_fit(c, v, d):
    """Fit log d = log a + b log C + g log V0 (least squares): b, g, their errors, R^2."""
    ok = (d > 0) & np.isfinite(d)
    A = np.column_stack([np.ones(ok.sum()), np.log(c[ok]), np.log(v[ok])])
    y = np.log(d[ok])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    dof = max(1, y.size - 3)
    cov = float(r @ r) / dof * np.linalg.inv(A.T @ A)
    return {"prefactor": float(np.exp(coef[0])), "exponent_c": float(coef[1]),
            "exponent_c_stderr": float(np.sqrt(cov[1, 1])), "exponent_v0": float(coef[2]),
            "exponent_v0_stderr": float(np.sqrt(cov[2, 2])),
            "r2": float(1 - r @ r / np.sum((y - y.mean()) ** 2)),
            "scatter": float(np.std(r)), "points": int(y.size)}


def collapse(c, v, d, fit):
    """The one-variable collapse of a global fit: ``X = V0^(g/|b|) / C``.

    ``fit``: :func:`_global_fit`'s ``d = a C^b V0^g`` (b < 0).  Returns the
    ratio ``g / |b|``, ``X`` and the power-law fit of ``d`` against ``X``
    (exponent ``|b|`` where the global fit holds).
    """
    ratio = fit["exponent_v0"] / -fit["exponent_c"]
    x = np.asarray(v, float) ** ratio / np.asarray(c, float)
    return ratio, x, power_law_fit(x, d)


def run(ctx):
    """Run the study; returns its summary."""
    if ctx.method != "cvode":
        raise ValueError("depth_map runs CVODE only (its deepest chains take 10^5 steps of "
                         "10^3 spheres: hours with the fixed-step scheme)")
    out = StudyOutput(ctx.out, "depth_map")
    cs, pairs, v0s = grid(ctx.quick)
    rtol = 1e-8
    recs = _records(ctx, pairs, v0s, rtol)
    failed = [r for r in recs.values() if r["status"] != "ok"]
    rows = [_map_row(r, pairs[i], float(v0s[j])) for (i, j), r in sorted(recs.items())]
    ok = [r for r in rows if r["status"] == "ok"]
    keys = list(dict.fromkeys(k for r in rows for k in r))
    out.csv("depth_map.csv", {k: [r.get(k, "") for r in rows] for k in keys})
    f = _fits(ok, v0s)
    figs = (_collapse_figure(out, ok, v0s, f), _map_figure(out, ok, cs, pairs, v0s))
    headline = _headline(rows, failed, ok, f)
    report = _report(rows, failed, ok, cs, v0s, rtol, f, headline, figs)
    params = {"coulomb_limits": cs.tolist(), "pairs": pairs, "v0": v0s.tolist(),
              "rtol": rtol, "floor_v0": FLOOR, "dominance": list(DOMINANCE),
              "quick": ctx.quick, "planning_law": "D = 425 (V0/0.88)^1.2 (0.2/C)"}
    return out.finish(params, headline, report, ctx.runner)


def _records(ctx, pairs, v0s, rtol) -> dict:
    """The sweep's records by (pair, V0) index, a twice longer try where the wave outlived a run."""
    plan = [(i, j, plan_case(mu, fy, v0, rtol)) for i, (mu, fy) in enumerate(pairs)
            for j, v0 in enumerate(v0s)]
    recs = dict(zip([(i, j) for i, j, _ in plan], _run(ctx, [c for *_, c in plan]).records))
    again = [(i, j, plan_case(*pairs[i], v0s[j], rtol, stretch=2.0)) for (i, j), r in
             recs.items() if r["status"] == "ok" and r["main_wave_end"] == "alive at t_end"]
    if again:
        recs.update(zip([(i, j) for i, j, _ in again],
                        _run(ctx, [c for *_, c in again]).records))
    return recs


def _map_row(r, pair, v0):
    """One case's row: its depths under each reading, the crests, the ledger."""
    mu, fy = pair
    row = {"mu": mu, "normal_force": fy, "coulomb_limit": mu * fy, "v0": v0,
           "e0": 0.5 * Chain(v0=v0).mass * v0 ** 2, "status": r["status"]}
    if r["status"] != "ok":
        return row
    d1, why = _depths(r, 1.0)
    d0, why0 = _depths(r, None)
    t_death = next((t for i_, t in zip(r["pulse_spheres"], r["pulse_time"])
                    if i_ + 1 == d1), 0.0) or 0.0
    row.update(depth_main_wave=d1, main_wave_end=why, depth_main_wave_floor=d0,
               main_wave_floor_end=why0,
               **{f"depth_dominance_{q:g}": _depths(r, q)[0] for q in DOMINANCE},
               depth_slip_at_death=_slip_at(r, t_death), depth_slip=r["depth_slip"],
               stride=r["case"]["record"], n=r["case"]["n"],
               t_end=r["case"]["t_end"],
               end_reached=bool(r["depth_slip"] >= r["case"]["n"] - 1),
               depth_main_wave_floor_half_time=_floor_depth_by(r, 0.5 * r["case"]["t_end"]),
               **dict(zip(("crest_gap_min", "crest_gap_median", "crest_gap_sphere"),
                          _crest_gap(r, d1))),
               dissipated_fraction=r["dissipated_fraction"],
               energy_residual=r["energy_residual"], wall_time=r["wall_time"])
    return row


def _fits(ok, v0s) -> dict:
    """Every fit of the study (per V0 and global, each reading; the collapse) by name."""
    c = np.array([r["coulomb_limit"] for r in ok])
    v = np.array([r["v0"] for r in ok])

    def arr(key):
        return np.array([r[key] for r in ok], float)

    per_v0 = {}
    for v0 in v0s:
        sel = v == v0
        per_v0[f"{v0:.3g}"] = {
            "main_wave": power_law_fit(c[sel], arr("depth_main_wave")[sel]),
            "floor": power_law_fit(c[sel], arr("depth_main_wave_floor")[sel]),
            "dominance": {f"{q:g}": power_law_fit(c[sel], arr(f"depth_dominance_{q:g}")[sel])
                          ["exponent"] for q in DOMINANCE}}
    g1 = _global_fit(c, v, arr("depth_main_wave"))
    gq = {f"{q:g}": _global_fit(c, v, arr(f"depth_dominance_{q:g}")) for q in DOMINANCE}
    # the collapse: one variable X = V0^(g/|b|) / C; against E0 / C (g/|b| = 2)
    ratio, x_best, f_best = collapse(c, v, arr("depth_main_wave"), g1)
    return {"c": c, "v": v, "depth": arr("depth_main_wave"),
            "depth_floor": arr("depth_main_wave_floor"), "per_v0": per_v0, "g1": g1,
            "g0": _global_fit(c, v, arr("depth_main_wave_floor")), "gq": gq,
            "spread_c": [gq[k]["exponent_c"] for k in gq],
            "spread_v": [gq[k]["exponent_v0"] for k in gq],
            "ratio": ratio, "x_best": x_best, "f_best": f_best,
            "f_e0": power_law_fit(arr("e0") / c, arr("depth_main_wave")),
            "gaps": arr("crest_gap_min"), "gap_med": arr("crest_gap_median"),
            "floor_growth": arr("depth_main_wave_floor")
            / arr("depth_main_wave_floor_half_time")}


def _collapse_figure(out, ok, v0s, f):
    """Depth against mu F_y per V0, and against the collapse variable X."""
    c, v, ratio, x_best, f_best = f["c"], f["v"], f["ratio"], f["x_best"], f["f_best"]

    def arr(key):
        return f["depth"] if key == "depth_main_wave" else f["depth_floor"]

    fig, axes = new_figure(1, 2, 11.0, 4.4)
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    for j, v0 in enumerate(v0s):
        sel = v == v0
        col = cmap(j / max(1, len(v0s) - 1))
        axes[0].loglog(c[sel], arr("depth_main_wave")[sel], "o", ms=3.5, color=col,
                       label=f"V0 = {v0:.3g} m/s")
        axes[0].loglog(c[sel], arr("depth_main_wave_floor")[sel], "x", ms=3.5, color=col)
        axes[1].loglog(x_best[sel], arr("depth_main_wave")[sel], "o", ms=3.5, color=col)
    xs = np.geomspace(x_best.min(), x_best.max(), 50)
    axes[1].loglog(xs, f_best["prefactor"] * xs ** f_best["exponent"], "k-", lw=0.8,
                   label=f"depth = {f_best['prefactor']:.3g} X^{f_best['exponent']:.3f}")
    axes[0].set_xlabel("Coulomb limit mu F_y (N)")
    axes[0].set_ylabel("main-wave depth (spheres)")
    axes[0].set_title("o: leading pulse largest; x: amplitude floor alone", fontsize=8)
    axes[0].legend(fontsize=6)
    axes[1].set_xlabel(f"X = V0^{ratio:.2f} / (mu F_y)")
    axes[1].set_ylabel("main-wave depth (spheres)")
    axes[1].set_title("collapse on one combination", fontsize=8)
    axes[1].legend(fontsize=7)
    return out.figure(fig, "depth_map_collapse")


def _map_figure(out, ok, cs, pairs, v0s):
    """The main-wave depth over the (mu F_y, V0) grid."""
    fig, ax = new_figure(1, 1, 6.4, 4.6)
    grid_d = np.full((len(pairs), len(v0s)), np.nan)
    for r in ok:
        i = int(np.argmin(np.abs(cs - r["coulomb_limit"])))
        j = int(np.argmin(np.abs(v0s - r["v0"])))
        grid_d[i, j] = r["depth_main_wave"]
    im = ax.pcolormesh(np.arange(len(v0s) + 1), np.arange(len(cs) + 1), np.log10(grid_d),
                       shading="flat")
    ax.set_xticks(np.arange(len(v0s)) + 0.5, [f"{x:.2g}" for x in v0s])
    ax.set_yticks(np.arange(0, len(cs), max(1, len(cs) // 8)) + 0.5,
                  [f"{x:.2g}" for x in cs[::max(1, len(cs) // 8)]])
    ax.set_xlabel("V0 (m/s)")
    ax.set_ylabel("mu F_y (N)")
    fig.colorbar(im, ax=ax, label="log10 main-wave depth")
    ax.set_title("main-wave depth over the map", fontsize=9)
    return out.figure(fig, "depth_map")


def _headline(rows, failed, ok, f) -> dict:
    """The study's numbers (summary.json)."""
    g1, g0, spread_c, spread_v = f["g1"], f["g0"], f["spread_c"], f["spread_v"]
    gaps, gap_med, floor_growth = f["gaps"], f["gap_med"], f["floor_growth"]
    return {
        "cases": len(rows), "failed": len(failed),
        "end_reached_any": any(r["end_reached"] for r in ok),
        "alive_at_t_end": sum(r["main_wave_end"] == "alive at t_end" for r in ok),
        "exponent": g1["exponent_c"], "exponent_stderr": g1["exponent_c_stderr"],
        "exponent_floor": g0["exponent_c"], "exponent_floor_stderr": g0["exponent_c_stderr"],
        "exponent_dominance_spread": [min(spread_c), max(spread_c)],
        "velocity_exponent": g1["exponent_v0"],
        "velocity_exponent_stderr": g1["exponent_v0_stderr"],
        "velocity_exponent_floor": g0["exponent_v0"],
        "velocity_exponent_dominance_spread": [min(spread_v), max(spread_v)],
        "collapse_variable": f"V0^{f['ratio']:.3f} / (mu F_y)", "collapse_fit": f["f_best"],
        "collapse_e0_fit": f["f_e0"], "fits": {"main_wave": g1, "floor": g0, "dominance": f["gq"]},
        "per_v0": f["per_v0"], "inverse_at_each_v0": _inverse_each(f["per_v0"]),
        "crest_gap_min_widths": float(np.nanmin(gaps)) if np.isfinite(gaps).any() else None,
        "crest_gap_median_widths": float(np.nanmedian(gap_med))
        if np.isfinite(gap_med).any() else None,
        "floor_alive_at_t_end": int(sum(r["main_wave_floor_end"] == "alive at t_end"
                                        for r in ok)),
        "floor_depth_growth_half_to_full": [float(np.nanmin(floor_growth)),
                                            float(np.nanmax(floor_growth))],
        "depth_resolution_strides": sorted({r["stride"] for r in ok}),
    }


def _inverse_each(per_v0):
    """Per V0: whether the exponent in mu F_y is -1 within two standard errors or 0.15."""
    return [abs(p["main_wave"]["exponent"] + 1) <= max(2 * p["main_wave"]["exponent_stderr"],
                                                        0.15) for p in per_v0.values()]


def _fit_row(name, f):
    return (f"| {name} | {f['exponent_c']:.3f} +- {f['exponent_c_stderr']:.3f} | "
            f"{f['exponent_v0']:.3f} +- {f['exponent_v0_stderr']:.3f} | {f['r2']:.4f} | "
            f"{f['scatter']:.3f} |")


def _report(rows, failed, ok, cs, v0s, rtol, f, headline, figs):
    """The report's text from the rows, the fits and the headline."""
    g1, g0, gq, spread_c, spread_v = f["g1"], f["g0"], f["gq"], f["spread_c"], f["spread_v"]
    ratio, f_best, f_e0, floor_growth = f["ratio"], f["f_best"], f["f_e0"], f["floor_growth"]
    per_rows = "\n".join(
        f"| {k} | {p['main_wave']['exponent']:.3f} +- {p['main_wave']['exponent_stderr']:.3f} | "
        f"{p['floor']['exponent']:.3f} +- {p['floor']['exponent_stderr']:.3f} | "
        f"{min(p['dominance'].values()):.3f} .. {max(p['dominance'].values()):.3f} |"
        for k, p in f["per_v0"].items())
    strides = headline["depth_resolution_strides"]
    inverse_each = headline["inverse_at_each_v0"]
    collapse_better = f_best["r2"] >= f_e0["r2"]
    any_end, floor_alive = headline["end_reached_any"], headline["floor_alive_at_t_end"]
    alive = [r for r in ok if r["main_wave_end"] == "alive at t_end"]
    v = dict(rows=rows, failed=failed, ok=ok, cs=cs, v0s=v0s, rtol=rtol, g1=g1, g0=g0, gq=gq,
             spread_c=spread_c, spread_v=spread_v, per_rows=per_rows, strides=strides,
             any_end=any_end, alive=alive, figs=figs, ratio=ratio, f_best=f_best, f_e0=f_e0,
             collapse_better=collapse_better, inverse_each=inverse_each,
             floor_alive=floor_alive, floor_growth=floor_growth, headline=headline)
    return _text_map_and_fits(**v) + _text_findings(**v)


def _text_map_and_fits(*, rows, failed, ok, cs, v0s, rtol, g1, g0, gq, spread_c, spread_v,
                       per_rows, strides, any_end, alive, figs, **_):
    """The report up to its fits (keywords: the values of :func:`_report`)."""
    fig_collapse, fig_map = figs
    fit_row = _fit_row
    return f"""# Depth over the (mu F_y, V0) map

{len(rows)} chains: {len(cs)} Coulomb limits mu F_y from {cs[0]:.2g} to {cs[-1]:.2g} N (mu
taking the values {', '.join(f'{m:g}' for m in MUS)} in turn, F_y = C / mu) times
{len(v0s)} impact velocities V0 from {v0s[0]:.2g} to {v0s[-1]:.2g} m/s; CVODE at rtol
{rtol:g}, run by `chainode.sweep` ({len(failed)} failed).  No chain's slip front reached
its far end: {'checked' if not any_end else 'NOT met for some case'}.  Main wave still
alive at the end of its run (after the second, twice longer try): {len(alive)}.
Depths are known to within the recorded stride minus one (strides used:
{', '.join(map(str, strides))}).

![collapse]({fig_collapse})

![map]({fig_map})

## Fits

`log depth = log a + b log(mu F_y) + g log V0` over all cases, for each reading of the
paper's criterion (2):

| reading | b (mu F_y) | g (V0) | R^2 | scatter (ln) |
| --- | --- | --- | --- | --- |
{fit_row('leading pulse no longer the largest (depth_main_wave)', g1)}
{fit_row('amplitude floor alone (depth_main_wave_floor)', g0)}
""" + "\n".join(fit_row(f"a later wave >= {q:g} x the leading peak", gq[f'{q:g}'])
                for q in DOMINANCE) + f"""

Systematic uncertainty from the reading: b moves over {min(spread_c):.3f} .. {max(spread_c):.3f}
and g over {min(spread_v):.3f} .. {max(spread_v):.3f} as the dominance threshold goes from
0.5 to 2 (against standard errors of {g1['exponent_c_stderr']:.3f} and
{g1['exponent_v0_stderr']:.3f}); the floor alone gives b = {g0['exponent_c']:.3f}.

At each V0 separately, depth against mu F_y:

| V0 (m/s) | b, main wave | b, floor alone | b over dominance 0.5 .. 2 |
| --- | --- | --- | --- |
{per_rows}

"""


def _text_findings(*, ok, ratio, f_best, f_e0, collapse_better, inverse_each, g1, floor_alive,
                   floor_growth, headline, **_):
    """The report's findings: the collapse, the floor, the two crests (keywords as above)."""
    return f"""## Does the depth collapse on one combination?

With b and g from the main-wave fit, X = V0^{ratio:.3f} / (mu F_y) puts every case on one
line: depth = {f_best['prefactor']:.3g} X^{f_best['exponent']:.3f} (R^2 {f_best['r2']:.4f}).
The input energy over the Coulomb limit, E0 / (mu F_y) (that is V0^2 / (mu F_y)), does
{'worse' if collapse_better else 'better'}: R^2 {f_e0['r2']:.4f}, exponent
{f_e0['exponent']:.3f}.  The depth is therefore not set by the energy budget alone
(E0 / (mu F_y) would need g = -2 b).

**What "roughly inverse" becomes once V0 varies.**  At fixed V0 the depth is close
to inverse in mu F_y at {sum(inverse_each)} of {len(inverse_each)} velocities (|b + 1| within
two standard errors or 0.15); across the map it is depth ~ (mu F_y)^{g1['exponent_c']:.2f}
V0^{g1['exponent_v0']:.2f}: the inverse law in mu F_y holds with a prefactor that grows
about as V0^{g1['exponent_v0']:.1f}.

## The floor alone does not converge

Read with the amplitude floor alone, the main wave ends at the floor ({FLOOR:g} V0) in
only {len(ok) - floor_alive} of {len(ok)} cases; in the others a weak disturbance above
the floor was still moving on when the run ended, and the floor-alone depth grew by a
factor {np.nanmin(floor_growth):.2f} .. {np.nanmax(floor_growth):.2f} between half the run
and its end.  Like the slip front, it is a depth by a time (given with each case in
`depth_map.csv`), not a property of the wave; its fit above is for these run lengths.

## The two crests

Over spheres 10 .. depth, the time from the leading crest to the largest later one,
in units of the leading pulse's full width at half its peak (frames 0.4 transits
apart), is at least {headline['crest_gap_min_widths'] if headline['crest_gap_min_widths'] is None else f"{headline['crest_gap_min_widths']:.2f}"}
and typically {headline['crest_gap_median_widths'] if headline['crest_gap_median_widths'] is None else f"{headline['crest_gap_median_widths']:.2f}"}
(median of the per-case medians); per case and sphere in `depth_map.csv`
(`crest_gap_min`, `crest_gap_median`, `crest_gap_sphere`).  The main wave ends where the
leading pulse has shrunk below a later wave at the same sphere, with the later crest
{'more than' if (headline['crest_gap_min_widths'] or 0) > 1 else 'at times less than'} one pulse width behind it.
"""
