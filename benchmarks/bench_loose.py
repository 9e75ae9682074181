"""Issue 18, item 2: CVODE against the central difference at a dissipated-fraction error of 1e-5.

The paper's case (N 80, mu 0.3, 3 ms) at F_y 4 and 8 N.  The error is
|dissipated fraction - that of CVODE at rtol 1e-13 with ``restart="always"``
over the whole chain|; each run's time is the median of ``--repeats`` after
a warm run.  Prints every setting, then each method's cheapest run whose
error is at most ``--target``, and their ratio (the item asks CVODE / CD <= 1).

    python benchmarks/bench_loose.py [--target 1e-5] [--repeats 7]

CVODE's error at loose tolerances does not follow rtol (its steps are bounded
by max_step for much of the run; where the switches fall then decides it), so
its cheapest run is found over a grid of rtols, not extrapolated.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import chainode as cn

RTOLS = (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7)
DTS = (1e-6, 7e-7, 5e-7, 4e-7, 3e-7, 2e-7, 1e-7)


def _cost(chain, repeats, **kw):
    r = cn.simulate(chain, 3e-3, n_out=2, **kw)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cn.simulate(chain, 3e-3, n_out=2, **kw)
        ts.append(time.perf_counter() - t0)
    return r, float(np.median(ts))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", type=float, default=1e-5)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    for fy in (4.0, 8.0):
        chain = cn.Chain(n=80, mu=0.3, normal_force=fy)
        ref = cn.simulate(chain, 3e-3, rtol=1e-13, restart="always", window=False,
                          n_out=2).dissipated_fraction
        print(f"F_y {fy:g} N (reference dissipated fraction {ref:.10f})")
        best = {}
        runs = [("cvode", "rtol", v, dict(rtol=v)) for v in RTOLS] + \
            [("central_difference", "dt", v, dict(method="central_difference", dt=v))
             for v in DTS]
        for method, name, value, kw in runs:
            r, t = _cost(chain, a.repeats, **kw)
            err = abs(r.dissipated_fraction - ref)
            print(f"  {method:18s} {name} {value:7.1e}  error {err:8.2e}  {t * 1e3:7.2f} ms")
            if err <= a.target and (method not in best or t < best[method][1]):
                best[method] = (f"{name} {value:.1e}", t, err)
        for method, (setting, t, err) in best.items():
            print(f"  cheapest {method} at error <= {a.target:g}: {setting}, {t * 1e3:.2f} ms "
                  f"(error {err:.2e})")
        if len(best) == 2:
            print(f"  CVODE / central difference: "
                  f"{best['cvode'][1] / best['central_difference'][1]:.2f}")


if __name__ == "__main__":
    main()
