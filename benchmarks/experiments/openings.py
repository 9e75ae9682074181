"""Experiment (session 16, left out): Hertz contact openings as roots, their singular part
taken out of CVODE's rebuilt history.

Apply ``openings.patch`` beside this file to a copy of the package (``git apply``),
then run this script against the copy, once per variant, each with a compile cache
of its own (the switches are module constants that numba freezes)::

    CN_OPEN=0 NUMBA_CACHE_DIR=/tmp/nc0 PYTHONPATH=<copy> python openings.py     # as main
    CN_OPEN=1 CN_LEAD=0 CN_NEXT=0 NUMBA_CACHE_DIR=/tmp/nc1 PYTHONPATH=<copy> python openings.py
    CN_OPEN=1 CN_LEAD=1 CN_NEXT=0 NUMBA_CACHE_DIR=/tmp/nc2 PYTHONPATH=<copy> python openings.py
    CN_OPEN=1 NUMBA_CACHE_DIR=/tmp/nc3 PYTHONPATH=<copy> python openings.py   # both terms

What the patch does: one more root function per contact, ``d + 1e-18 m`` (fires as
a contact opens); at such a root the history is rebuilt (as at a wall switch) with
the leading terms of the opening's force, ``K (w (t0 - t))^1.5 (1 + 3 a (t0 - t) /
(4 w))`` for t < t0, and their first and second integrals taken out of every node
before t0 (``w``, ``a``: the opening speed and relative acceleration at t0), so that
the motion CVODE interpolates is smooth through t0 to two more orders.

What it measured (walls that never slip, mu 30, F_y 8 N, N 80, 3 ms, rtol 1e-10;
389 openings; fastest of 3):

| variant | steps | time | energy residual |
| --- | --- | --- | --- |
| main (no root at openings) | 19148 | 49.1 ms | 1.3e-8 |
| roots and rebuilds at openings, nothing taken out | 19394 | 61.3 ms | 2.6e-8 |
| the leading term taken out | 17808 | 58.6 ms | 5.7e-8 |
| both terms taken out | 17605 | 57.9 ms | 7.1e-8 |

8 % fewer steps, 1.18x the time (79 more root functions), a residual 5x larger.
Why so little: the history can only remove what lies behind the root.  Before
an opening the force ahead, ``(t0 - t)^1.5``, already has derivatives that grow
without bound, and CVODE's steps shrink on the way to it (about ten steps from
~500 ns down, h ~ (t0 - t)^0.6 at order 5); those steps are the transition's
cost, and no change of the past removes them.  For a closing the singular part
lies after the root, so it would have to come out of the right-hand side
(a time-dependent shift of the state that every reader of it would have to
undo); not tried.
"""

import sys
import time

import chainode as cn


def main():
    for kw in (dict(mu=30.0, normal_force=8.0), dict(mu=0.3, normal_force=8.0)):
        chain = cn.Chain(n=80, **kw)
        for rtol in (1e-8, 1e-10):
            cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)  # (compiled, warm)
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                r = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)
                times.append(time.perf_counter() - t0)
            s = r.stats
            print(f"{kw} rtol {rtol:g}: {min(times) * 1e3:.1f} ms, steps {s.steps}, "
                  f"error-test failures {s.error_test_failures}, rebuilds {s.rebuilds}, "
                  f"residual {r.energy_residual:.2e}, dissipated {r.dissipated_fraction:.10f}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
