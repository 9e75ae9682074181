"""Restart policy: CVODE's history rebuilt at every switch ('rebuild', the default),
restarted at every switch ('always') or only where a slip begins ('stick_to_slip').

The paper's case (N = 80, mu = 0.3, F_y = 4 N, 3 ms) and F_y = 8 N, at
rtol 1e-8, 1e-10 and 1e-12: steps, median wall time over interleaved
repeats (as the ratio to the first policy, 'always', taken in the same run),
energy and momentum residuals, and the dissipated fraction against the
'always' run at rtol 1e-13 (which independent implementations agree with,
issue 16).

    python benchmarks/bench_restart.py [--repeats 7] [--policies ...] [--rtols ...]
"""

from __future__ import annotations

import argparse
import statistics
import time

import chainode as cn

T_END = 3e-3


def run(chain, rtol, restart):
    t0 = time.perf_counter()
    r = cn.simulate(chain, T_END, rtol=rtol, n_out=31, restart=restart)
    return time.perf_counter() - t0, r


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--policies", nargs="+",
                    default=["always", "rebuild", "stick_to_slip"])
    ap.add_argument("--rtols", nargs="+", type=float, default=[1e-6, 1e-8, 1e-10, 1e-12])
    args = ap.parse_args()
    for fy in (4.0, 8.0):
        chain = cn.Chain(n=80, mu=0.3, normal_force=fy)
        best = run(chain, 1e-13, "always")[1].dissipated_fraction
        print(f"F_y = {fy:g} N; reference (always, rtol 1e-13) dissipated fraction {best:.13f}")
        print(f"{'rtol':>7} {'restart':>13} {'steps':>6} {'restarts':>8} {'rebuilds':>8} "
              f"{'median s':>9} {'ratio':>6} {'energy res':>10} {'momentum res':>12} "
              f"{'fraction err':>12}")
        for rtol in args.rtols:
            times = {p: [] for p in args.policies}
            res = {}
            run(chain, rtol, "always")  # warm
            for _ in range(args.repeats):
                for restart in times:  # interleaved: the same load on both
                    dt, r = run(chain, rtol, restart)
                    times[restart].append(dt)
                    res[restart] = r
            base = statistics.median(times[args.policies[0]])
            for restart, ts in times.items():
                r = res[restart]
                med = statistics.median(ts)
                print(f"{rtol:7.0e} {restart:>13} {r.stats.steps:6d} {r.stats.restarts:8d} "
                      f"{r.stats.rebuilds:8d} {med:9.4f} {med / base:6.3f} "
                      f"{r.energy_residual:10.2e} {r.momentum_residual:12.2e} "
                      f"{r.dissipated_fraction - best:12.2e}")


if __name__ == "__main__":
    main()
