"""Measure chainode's work-precision data and write the model ``simulate(accuracy=)`` uses.

For every training case (the paper's chain and neighbours of it: N, mu,
F_y, a dimer) and every integrator setting on a grid (CVODE rtol; the
central difference's dt as a fraction of the contact time): the dissipated
fraction's error against CVODE at rtol 1e-13 with ``restart="always"``
(which independent codes agree with to 2e-10, issue 16), whether the depth
is the reference's, the ledger residual, and the wall time (median of
``--repeats`` interleaved runs) as a ratio to the CVODE rtol-1e-8 run of the
same case in the same round.  Writes ``chainode/_work_precision_data.py``
(``--write``) and prints the table.

    python tools/fit_work_precision.py [--repeats 3] [--write]

Takes about 10 minutes on 2 cores; run it on a quiet machine (the costs are
ratios taken in one run, but a busy host still blurs them).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import chainode as cn

T_END = 3e-3
#: the training cases (the held-out ones are in tests/test_accuracy_choice.py)
TRAIN = {
    "paper F_y 4": lambda: cn.Chain(n=80, mu=0.3, normal_force=4.0),
    "paper F_y 8": lambda: cn.Chain(n=80, mu=0.3, normal_force=8.0),
    "mu 0.1 F_y 6": lambda: cn.Chain(n=80, mu=0.1, normal_force=6.0),
    "mu 0.5 F_y 2": lambda: cn.Chain(n=60, mu=0.5, normal_force=2.0),
    "dimer": lambda: cn.Chain.dimer(n=60, mu=0.3, normal_force=4.0),
}
RTOLS = [1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10,
         3e-11, 1e-11, 3e-12, 1e-12]
#: central-difference steps, as fractions of the contact time
DT_FRACTIONS = [1 / 10, 1 / 14, 1 / 20, 1 / 28, 1 / 40, 1 / 56, 1 / 80, 1 / 113, 1 / 160,
                1 / 226, 1 / 320, 1 / 452, 1 / 640, 1 / 905, 1 / 1280]
BASE_RTOL = 1e-8


def _timed(chain, method, **kw):
    t0 = time.perf_counter()
    r = cn.simulate(chain, T_END, method, n_out=11, **kw)
    return time.perf_counter() - t0, r


def measure(name, make, repeats):
    """Every setting of the grid on one case: its error, depth, residual and cost."""
    chain = make()
    ref = cn.simulate(chain, T_END, rtol=1e-13, restart="always", n_out=11)
    limit = cn.central.stability_limit(chain)
    settings = [("cvode", {"rtol": r}, r) for r in RTOLS]
    settings += [("central_difference", {"dt": f * chain.contact_time}, f)
                 for f in DT_FRACTIONS if f * chain.contact_time < limit]
    times = {i: [] for i in range(len(settings))}
    base = []
    results = {}
    _timed(chain, "cvode", rtol=BASE_RTOL)
    _timed(chain, "central_difference", dt=DT_FRACTIONS[0] * chain.contact_time)  # (warm)
    for _ in range(repeats):
        base.append(_timed(chain, "cvode", rtol=BASE_RTOL)[0])
        for i, (method, kw, _) in enumerate(settings):
            dt, r = _timed(chain, method, **kw)
            times[i].append(dt)
            results[i] = r
    b = statistics.median(base)
    rows = []
    for i, (method, kw, tol) in enumerate(settings):
        r = results[i]
        rows.append({"case": name, "method": method, "tol": tol,
                     "error": r.dissipated_fraction - ref.dissipated_fraction,
                     "depth_ok": r.depth == ref.depth, "residual": r.energy_residual,
                     "cost": statistics.median(times[i]) / b})
    return rows


def envelope(rows, method):
    """Per tolerance: the largest |error| over the cases, the median cost, all depths right."""
    out = []
    for tol in sorted({r["tol"] for r in rows if r["method"] == method}, reverse=True):
        at = [r for r in rows if r["method"] == method and r["tol"] == tol]
        if len(at) < len(TRAIN):  # (above some case's stability limit)
            continue
        out.append({"tol": tol, "error": max(abs(r["error"]) for r in at),
                    "residual": max(r["residual"] for r in at),
                    "depth_ok": all(r["depth_ok"] for r in at),
                    "cost": statistics.median(r["cost"] for r in at),
                    "residual_ratio": max(abs(r["error"]) / max(r["residual"], 1e-300)
                                          for r in at)})
    return out


def main():
    """Measure, print, and with --write write the model."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--raw", default=None, help="also write every measurement (JSON) here")
    ap.add_argument("--from-raw", default=None, help="fit the measurements of an earlier --raw")
    args = ap.parse_args()
    if args.from_raw:
        with open(args.from_raw) as fh:
            rows = json.load(fh)
    else:
        rows = []
        for name, make in TRAIN.items():
            rows += measure(name, make, args.repeats)
            print(f"measured {name}", flush=True)
    if args.raw:
        with open(args.raw, "w") as fh:
            json.dump(rows, fh, indent=1)
    model = {m: envelope(rows, m) for m in ("cvode", "central_difference")}
    factor = {m: max(e["residual_ratio"] for e in t) for m, t in model.items()}
    for m, table in model.items():
        print(f"{m}: tol, max |error|, depth right in every case, median cost / CVODE 1e-8")
        for e in table:
            print(f"  {e['tol']:9.3g} {e['error']:9.2e} {e['depth_ok']!s:5} {e['cost']:7.3f}"
                  f"  error/residual <= {e['residual_ratio']:.3g}")
    if args.write:
        path = os.path.join(os.path.dirname(cn.__file__), "_work_precision_data.py")
        with open(path, "w") as fh:
            fh.write('"""Generated by tools/fit_work_precision.py: do not edit by hand.\n\n'
                     "Per method and setting (CVODE rtol; central difference dt / contact\n"
                     "time): the largest dissipated-fraction error over the training cases,\n"
                     "whether every depth was right, the median cost as a ratio to CVODE\n"
                     f"at rtol {BASE_RTOL:g} on the same case, and the largest energy\n"
                     'residual.\n"""\n\n')
            fh.write(f"CASES = {sorted(TRAIN)!r}\n")
            fh.write(f"T_END = {T_END!r}\n")
            fh.write("#: the largest |error| / energy residual over every run of a method\n")
            fh.write("RESIDUAL_FACTOR = {"
                     + ", ".join(f"{m!r}: {f:.6g}" for m, f in factor.items()) + "}\n")
            fh.write("TABLE = {\n")
            for m, table in model.items():
                fh.write(f"    {m!r}: [\n")
                for e in table:
                    fh.write(f"        ({e['tol']:.6g}, {e['error']:.6g}, {e['depth_ok']!r}, "
                             f"{e['cost']:.4g}, {e['residual']:.6g}),\n")
                fh.write("    ],\n")
            fh.write("}\n")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
