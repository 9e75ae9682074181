"""Sweep throughput: cases per second on 1 and 2 local processes and a 2-worker LocalCluster.

    python benchmarks/bench_sweep.py [--cases 128] [--repeats 3]

128 cases of the paper's chain (N = 80, F_y = 4 N, V0 = 0.88 m/s, 3 ms,
CVODE rtol 1e-9), mu from 0.05 to 1.0.  Every sweep writes a fresh store.
The kernels are compiled (loaded from the disk cache) before anything is
timed: in this process (the local workers are forked from it) and on the
cluster's workers (a warm-up map).  The three set-ups take turns, repeats
times; medians and the ratios to 1 process are printed.

Must reach (issue 10): 2 processes >= 1.8x the cases per second of 1; the
2-worker LocalCluster within 1.25x of 2 processes.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)

    import chainode as cn
    from chainode.sweep import run_case

    fixed = {"n": 80, "normal_force": 4.0, "t_end": 3e-3, "rtol": 1e-9, "n_out": 31}
    cases = [dict(fixed, mu=float(mu)) for mu in np.linspace(0.05, 1.0, a.cases)]
    run_case(cases[0])  # compile here (forked local workers inherit it)

    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    client.gather(client.map(run_case, cases[:4], pure=False))  # warm the workers

    def timed(**kw):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            res = cn.sweep(cases, d, quiet=True, **kw)
            wall = time.perf_counter() - t0
        assert res.computed == len(cases) and res.failed == 0
        return len(cases) / wall

    setups = {"1 process": dict(jobs=1), "2 processes": dict(jobs=2),
              "LocalCluster 2 workers": dict(client=client)}
    rates = {k: [] for k in setups}
    for _ in range(a.repeats):
        for k, kw in setups.items():
            rates[k].append(timed(**kw))
    client.close()
    cluster.close()
    base = statistics.median(rates["1 process"])
    two = statistics.median(rates["2 processes"])
    print(f"{a.cases} cases (N = 80, 3 ms, rtol 1e-9), {a.repeats} sweeps each, medians")
    print(f"{'set-up':>24} {'cases/s':>8} {'vs 1':>6} {'vs 2 proc':>9}")
    for k, r in rates.items():
        m = statistics.median(r)
        print(f"{k:>24} {m:8.1f} {m / base:6.2f} {m / two:9.2f}   "
              f"(runs: {', '.join(f'{x:.1f}' for x in r)})")


if __name__ == "__main__":
    main()
