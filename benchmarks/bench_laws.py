"""Cost of the contact laws' sub-models on the paper's chain, as ratios to Hertz in one run.

    python benchmarks/bench_laws.py [--repeats 7] [--yield-pressure 1e9]

The paper's case (N = 80, mu = 0.3, F_y = 4 N, 3 ms) with the paper's laws,
with Thornton's contacts at the given yield pressure, with
Mindlin-Deresiewicz walls, and with both, for CVODE (rtol 1e-8, 1e-10) and
the central difference (dt 2e-8), timed alternately.  Prints medians, the
ratio to the paper's laws, and what each run took (steps, plastic and
microslip work, energy residual): the issue's bound is 2x.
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
              "thornton": cn.Chain(contact="thornton", yield_pressure=a.yield_pressure),
              "mindlin_deresiewicz": cn.Chain(wall_friction="mindlin_deresiewicz"),
              "both": cn.Chain(contact="thornton", yield_pressure=a.yield_pressure,
                               wall_friction="mindlin_deresiewicz")}
    print(f"paper's chain, 3 ms (hertz: the paper's laws); Thornton at p_y = "
          f"{a.yield_pressure:.3g} Pa; medians of {a.repeats} interleaved repeats")
    print(f"{'run':30s} {'law':20s} {'time (s)':>9s} {'/ paper':>8s} {'steps':>8s} "
          f"{'plastic/E0':>10s} {'microslip/E0':>12s} {'residual':>9s}")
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
        base = statistics.median(times["hertz"])
        for k, ch in chains.items():
            r, t = last[k], statistics.median(times[k])
            print(f"{name:30s} {k:20s} {t:9.4f} {t / base:8.2f} {r.stats.steps:>8d} "
                  f"{r.plastic_work / ch.energy_in:10.4f} "
                  f"{r.microslip_work / ch.energy_in:12.4f} {r.energy_residual:9.1e}")


if __name__ == "__main__":
    main()
