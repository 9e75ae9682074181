"""Experiment (session 16, left out): Hertz contact transitions treated analytically.

``contact_transitions.patch`` beside this file (a prototype made on commit 1436e17:
``git worktree add /tmp/proto 1436e17 && git -C /tmp/proto apply <this dir>/
contact_transitions.patch``) has two treatments, switched by environment
variables that numba freezes at compile time, so give each variant a compile
cache of its own::

    CN_OPEN=0 CN_CLOSE=0 NUMBA_CACHE_DIR=/tmp/nc0 PYTHONPATH=<copy> python transitions_prototype.py
    CN_OPEN=1 CN_CLOSE=0 NUMBA_CACHE_DIR=/tmp/nc1 PYTHONPATH=<copy> python transitions_prototype.py
    CN_OPEN=0 CN_CLOSE=1 NUMBA_CACHE_DIR=/tmp/nc2 PYTHONPATH=<copy> python transitions_prototype.py

(``CN_LEAD=0`` / ``CN_NEXT=0`` drop the leading / second term of the expansions,
``CN_FAKE=k`` rebuilds CVODE's history every k-th step end to time a rebuild,
``CN_REBUILD_CLOSE=0`` switches to the shifted state at a closing without one.)

**Openings** (``CN_OPEN=1``): one more root function per contact, ``d + 1e-18 m``;
at such a root CVODE's history is rebuilt (as at a wall switch) with the opening's
force ``K (w (t0 - t))^1.5 (1 + 3 a (t0 - t) / (4 w))`` and its integrals taken out
of every node before t0 (``w``, ``a``: opening speed and relative acceleration).

**Closings** (``CN_CLOSE=1``): no root function.  At a step end where a contact has
closed (overlap above 1e-13 m, below it at the last one), t0 comes from the state
there (``d = w0 s + a0 s^2 / 2``, ``a0`` without the contact's own force) and from
t0 on CVODE integrates the state less the closing's singular part ``P(t)`` (the
first and second integrals of ``K (w0 s)^1.5 (1 + 3 a0 s / (4 w0))``, s = t - t0):
the right-hand side and root callbacks add ``P(t)`` back before evaluating the
model and subtract ``P'(t)``, the loop adds it to every state CVODE returns (so
that the observer, frames, switches and ledgers see the true state), and the
history is rebuilt at that step end with ``P`` taken out of its nodes.  A shift is
folded back (another rebuild) at the next rebuild that happens anyway once it is
older than 2 us and than the history's last 7 step ends, at the latest 30 us after
it; cleared at a resize or a restart.

Measured (AMD EPYC, 2 cores, shared: fastest of 7 in one process, two processes
per variant alternated; N 80, 3 ms):

| chain, rtol | variant | steps | time | dissipated-fraction error | energy residual |
| --- | --- | --- | --- | --- | --- |
| paper F_y 8 N, 1e-10 | main | 14524 | 44.9-46.2 ms | 1.87e-9 | 3.1e-9 |
| | closings | 10768 | 42.7-45.6 ms | 1.69e-9 | 2.2e-9 |
| | openings | 13288 | 50.7 ms | 6.3e-9 | 8.3e-9 |
| paper F_y 8 N, 1e-8 | main | 6455 | 23.7-24.7 ms | 2.0e-7 | 2.6e-7 |
| | closings | 5178 | 24.8-25.7 ms | 3.6e-7 | 4.8e-7 |
| paper F_y 4 N, 1e-10 | main | 14809 | 47.6-56.7 ms | 3.8e-9 | 4.5e-9 |
| | closings | 11001 | 53.0-54.9 ms | 5.4e-9 | 5.8e-9 |
| paper F_y 4 N, 1e-8 | main | 6118 | 25.4-30.2 ms | 1.9e-7 | 2.0e-7 |
| | closings | 5101 | 30.9-31.0 ms | 2.4e-7 | 2.7e-7 |
| walls never slip (mu 30), 1e-10 | main | 19148 | 49.1-56.7 ms | | 1.3e-8 |
| | closings | 13709 | 52.5 ms | | 1.3e-8 |
| | openings | 17605 | 57.9 ms | | 7.1e-8 |

The closings' treatment takes 17-28 % fewer steps at the same accuracy (within a
factor 1.4 either way), but no less time: at rtol 1e-10 0.96-0.98x, at 1e-8 1.05x,
at 1e-6 1.11x, at rtol 3e-5 1.14x (F_y 8 N: 2152 steps instead of 2489 at 1e-6,
and 504 rebuilds instead of 267).  Each rebuild costs ~7 us (``CN_FAKE=20``: 916
rebuilds, +6.5 ms): CVodeResizeHistory builds the Nordsieck array twice from the
nodes (~90 in-place linear sums and ~20 scalings of the whole state at order 6,
about 4 us) and clones and frees ~25 vectors (~1.5 us), and the history's rates
take ~7 right-hand sides.  Switching to the shifted state at the step end
without a rebuild (``CN_REBUILD_CLOSE=0``; the shift and its first three
derivatives are ~0 there) is not enough: CVODE's corrector has already spread
the kink over every column of its Nordsieck array (F_y 8 N, rtol 1e-10: 12246
steps, but a dissipated-fraction error of 8.2e-9 against 1.9e-9).  So this
treatment pays only with a rebuild far cheaper than CVodeResizeHistory's, which
SUNDIALS' API does not offer.
"""

import time

import chainode as cn


def main():
    for kw in (dict(mu=0.3, normal_force=8.0), dict(mu=0.3, normal_force=4.0),
               dict(mu=30.0, normal_force=8.0)):
        chain = cn.Chain(n=80, **kw)
        for rtol in (1e-8, 1e-10):
            cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)  # (compiled, warm)
            times = []
            for _ in range(7):
                t0 = time.perf_counter()
                r = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)
                times.append(time.perf_counter() - t0)
            s = r.stats
            print(f"{kw} rtol {rtol:g}: {min(times) * 1e3:.1f} ms, steps {s.steps}, "
                  f"error-test failures {s.error_test_failures}, rebuilds {s.rebuilds}, "
                  f"residual {r.energy_residual:.2e}, dissipated {r.dissipated_fraction:.10f}",
                  flush=True)


if __name__ == "__main__":
    main()
