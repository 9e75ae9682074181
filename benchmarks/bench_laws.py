"""Cost of the contact laws' sub-models on the paper's chain, as ratios to Hertz in one run.

    python benchmarks/bench_laws.py [--repeats 7] [--yield-pressure 1e9]

The paper's case (N = 80, mu = 0.3, F_y = 4 N, 3 ms) with Hertz contacts
and with Thornton's at the given yield pressure, for CVODE (rtol 1e-8,
1e-10) and the central difference (dt 2e-8), timed alternately (Hertz,
Thornton, Hertz, ...).  Prints medians, the ratio Thornton / Hertz, and
what each run took (steps, plastic work): the issue's bound is 2x.
"""

from __future__ import annotations

import argparse
import statistics
import time

import chainode as cn

CONFIGS = {"cvode rtol=1e-8": dict(rtol=1e-8), "cvode rtol=1e-10": dict(rtol=1e-10),
           "central_difference dt=2e-8": dict(method="central_difference", dt=2e-8)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--yield-pressure", type=float, default=1e9)
    a = ap.parse_args(argv)
    chains = {"hertz": cn.Chain(),
              "thornton": cn.Chain(contact="thornton", yield_pressure=a.yield_pressure)}
    print(f"paper's chain, 3 ms; Thornton at p_y = {a.yield_pressure:.3g} Pa; medians of "
          f"{a.repeats} interleaved repeats")
    print(f"{'run':30s} {'hertz (s)':>10s} {'thornton (s)':>12s} {'ratio':>6s} "
          f"{'steps H/T':>13s} {'plastic/E0':>10s}")
    for name, kw in CONFIGS.items():
        times = {k: [] for k in chains}
        last = {}
        for k, ch in chains.items():  # compile (or load) first
            cn.simulate(ch, 3e-3, **kw)
        for _ in range(a.repeats):
            for k, ch in chains.items():
                t0 = time.perf_counter()
                last[k] = cn.simulate(ch, 3e-3, **kw)
                times[k].append(time.perf_counter() - t0)
        h, t = (statistics.median(times[k]) for k in chains)
        pw = last["thornton"].plastic_work / chains["thornton"].energy_in
        print(f"{name:30s} {h:10.4f} {t:12.4f} {t / h:6.2f} "
              f"{last['hertz'].stats.steps:>6d}/{last['thornton'].stats.steps:<6d} {pw:10.4f}")


if __name__ == "__main__":
    main()
