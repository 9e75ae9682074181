"""Long chains: wall time and memory against the chain's length, both methods.

    python benchmarks/bench_scale.py [--n 400 10000 100000] [--repeats 5] [--t-end 8e-3]

The paper's friction case (mu = 0.3, F_y = 4 N, V0 = 0.88 m/s, default
options and recording) on chains of each length.  Every (method, N) runs in
a worker process of its own (compiled and warmed up first); the runs are
timed alternately over the lengths (N1, N2, N3, N1, ...) so that machine
noise hits all alike, and the ratio of medians to the shortest chain is
printed.  Memory: the peak of the run's own allocations (``tracemalloc``,
in one untimed run: numpy's arrays included) and the worker process's peak resident size
(``ru_maxrss``, which includes the compiler and the libraries).

Must reach (issue 10): N = 100,000 in at most 1.3x the time of N = 400,
same depth and dissipated fraction, peak memory under 1 GiB.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys


def worker(conn, n, method, t_end):
    import resource
    import time
    import tracemalloc

    import chainode as cn

    chain = cn.Chain(n=n, mu=0.3, normal_force=4.0)
    cn.simulate(chain, t_end / 20, method)  # compile, warm up
    tracemalloc.start()  # one run for the memory (tracing slows the run down)
    cn.simulate(chain, t_end, method)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    while conn.recv():
        t0 = time.perf_counter()
        r = cn.simulate(chain, t_end, method)
        wall = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        conn.send((wall, r.depth, r.dissipated_fraction, peak, rss, r.x.shape))
    conn.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[400, 10_000, 100_000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--t-end", type=float, default=8e-3)
    ap.add_argument("--methods", nargs="+", default=["cvode", "central_difference"])
    a = ap.parse_args(argv)
    ctx = mp.get_context("spawn")
    for method in a.methods:
        procs = {}
        for n in a.n:
            here, there = ctx.Pipe()
            p = ctx.Process(target=worker, args=(there, n, method, a.t_end), daemon=True)
            p.start()
            procs[n] = (p, here)
        out = {n: [] for n in a.n}
        for _ in range(a.repeats):
            for n in a.n:
                procs[n][1].send(True)
                out[n].append(procs[n][1].recv())
        for p, c in procs.values():
            c.send(False)
            p.join()
        base = statistics.median(o[0] for o in out[a.n[0]])
        print(f"{method} (t_end = {a.t_end:g} s, {a.repeats} runs each, medians)")
        print(f"{'N':>8} {'wall s':>8} {'ratio':>6} {'depth':>6} {'dissipated':>12} "
              f"{'traced MiB':>10} {'RSS MiB':>8} frames")
        for n in a.n:
            wall = statistics.median(o[0] for o in out[n])
            _, depth, frac, peak, rss, shape = out[n][-1]
            print(f"{n:>8} {wall:8.3f} {wall / base:6.2f} {depth:6d} {frac:12.9f} "
                  f"{max(o[3] for o in out[n]) / 2**20:10.1f} {rss / 2**20:8.0f} "
                  f"{shape[0]}x{shape[1]}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
