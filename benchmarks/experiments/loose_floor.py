"""What sets CVODE's time at loose tolerances (session 17; docs/integrators.md).

Three measurements on the paper's chain (N 80, mu 0.3, 3 ms; medians of
``--repeats`` after a warm run):

* ``switches``: the paper's chain (F_y 4 N, 325 switches) against the same
  chain frictionless and with walls that never slip (mu 30), which switch
  never: what the switches cost.
* ``max_step``: CVODE's step bound at the contact time / 20 (the default), /
  10, / 5, / 3, at rtol 1e-4 .. 1e-6, F_y 4 and 8 N: time, steps, the
  dissipated-fraction error against rtol 1e-13 ``restart="always"``, and
  whether the switch sequence is the reference's.
* ``growth``: the Python time of the window's growths (``_grow``) per run,
  and the time with the window growing by 12 (the default), 24 or 40
  spheres.

    python benchmarks/experiments/loose_floor.py [switches max_step growth] [--repeats 5]

What it showed (session 17, AMD EPYC, 2 cores): 10.9 ms for the paper's
chain at rtol 1e-4 and 3e-5 (10.4-10.5 ms once the peak tracker's segment
bound was in), 5.4-5.9 ms frictionless, 5.7-6.6 ms with walls that never
slip: 14-17 us a switch.  A looser max_step saves at most 10 %
(F_y 8 N, rtol 1e-4: 8.4 ms at / 3 against 9.7 ms at / 20) and at rtol 1e-4
and 3e-5 changes the switch sequence; 6 growths cost 0.9-1.0 ms of Python at
rtol 3e-5 (1.25-1.46 ms at 1e-10), and growing by 24 or 40 spheres leaves the
time as it was.  Since then the loop grows the window itself where it can
(``_cvode_loop.grow_window``): ``growth`` then times the one growth of 6
left to Python (0.27 ms at rtol 3e-5).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import chainode as cn
from chainode import cvode as cv

KEYS = ["sphere", "from_mode", "to_mode"]


def _median_time(chain, t_end, repeats, **kw):
    r = cn.simulate(chain, t_end, n_out=2, **kw)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cn.simulate(chain, t_end, n_out=2, **kw)
        ts.append(time.perf_counter() - t0)
    return r, float(np.median(ts))


def switches(repeats):
    chains = (("paper, F_y 4 N", cn.Chain(n=80, mu=0.3, normal_force=4.0)),
              ("frictionless", cn.Chain(n=80, mu=0.0)),
              ("walls never slip", cn.Chain(n=80, mu=30.0, normal_force=8.0)))
    for name, c in chains:
        for rtol in (1e-4, 3e-5):
            r, t = _median_time(c, 3e-3, repeats, rtol=rtol)
            s = r.stats
            print(f"{name:17s} rtol {rtol:6.0e} steps {s.steps:5d} rhs {s.rhs_evals:5d} "
                  f"root evals {s.root_evals:5d} switches {s.events:4d} {t * 1e3:6.2f} ms",
                  flush=True)


def max_step(repeats):
    for fy in (4.0, 8.0):
        c = cn.Chain(n=80, mu=0.3, normal_force=fy)
        ref = cn.simulate(c, 3e-3, rtol=1e-13, restart="always", window=False, n_out=2)
        for frac in (20, 10, 5, 3):
            for rtol in (1e-4, 3e-5, 1e-5, 3e-6, 1e-6):
                r, t = _median_time(c, 3e-3, repeats, rtol=rtol,
                                    max_step=c.contact_time / frac)
                same = r.events.size == ref.events.size and \
                    np.array_equal(r.events[KEYS], ref.events[KEYS])
                err = abs(r.dissipated_fraction - ref.dissipated_fraction)
                print(f"F_y {fy:g} N  max_step t_c/{frac:<2d} rtol {rtol:6.0e} "
                      f"steps {r.stats.steps:5d} switches {r.stats.events:4d} "
                      f"same sequence {same!s:5s} error {err:.2e} {t * 1e3:6.2f} ms",
                      flush=True)


def growth(repeats):
    cls = cv.CvodeIntegrator
    grow, acc = cls._grow, {"t": 0.0, "n": 0}

    def timed(self, run, d):
        t0 = time.perf_counter()
        grow(self, run, d)
        acc["t"] += time.perf_counter() - t0
        acc["n"] += 1

    c = cn.Chain(n=80, mu=0.3, normal_force=4.0)
    cls._grow = timed
    try:
        for rtol in (3e-5, 1e-10):
            cn.simulate(c, 3e-3, rtol=rtol, n_out=2)
            acc.update(t=0.0, n=0)
            _, t = _median_time(c, 3e-3, repeats, rtol=rtol)
            runs = repeats + 1
            print(f"rtol {rtol:6.0e}: {t * 1e3:6.2f} ms a run, {acc['n'] / runs:.0f} growths "
                  f"taking {acc['t'] / runs * 1e3:.3f} ms of Python", flush=True)
    finally:
        cls._grow = grow
    margin = cv.WINDOW_MARGIN
    try:
        for rtol in (3e-5, 1e-10):
            times = {m: [] for m in (12, 24, 40)}
            for _ in range(repeats):  # interleaved
                for m in times:
                    cv.WINDOW_MARGIN = m
                    t0 = time.perf_counter()
                    cn.simulate(c, 3e-3, rtol=rtol, n_out=2)
                    times[m].append(time.perf_counter() - t0)
            print(f"rtol {rtol:6.0e}, window grown by " + ", ".join(
                f"{m}: {np.median(v) * 1e3:.2f} ms" for m, v in times.items()), flush=True)
    finally:
        cv.WINDOW_MARGIN = margin


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", default=["switches", "max_step", "growth"],
                    choices=["switches", "max_step", "growth"])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    for p in a.parts:
        print(f"-- {p}")
        globals()[p](a.repeats)


if __name__ == "__main__":
    main()
