"""What sets CVODE's step count on the paper's chain: Hertz contacts opening and closing.

For the paper's case (N 80, mu 0.3, 3 ms, F_y 4 and 8 N) and two controls --
the chain frictionless (mu 0: no wall switch; the wave leaves the spheres at
rest) and with walls that never slip (mu 30: no wall switch; the spheres go
on ringing on the wall springs) -- prints CVODE's accepted steps, its
error-test failures, root-function evaluations per step, the wall switches,
and the contact openings and closings ("transitions") counted between output
frames on two grids (100 ns and 50 ns; a contact that opens and closes again
between two frames is missed, so the finer count is the better one and the
difference is the count's uncertainty).

    python benchmarks/bench_floor.py [--rtol 1e-8 1e-10] [--t-end 3e-3]

What it showed (session 14, AMD EPYC): at rtol 1e-10, 15-21 steps per
transition in every chain, whether its walls switch 267 times or never (6.6-12
at rtol 1e-8), and 2.6-3.6 error-test failures per transition in the
frictional ones.  The Hertz force F = K d^1.5 has an infinite second
derivative at d = 0: an Adams step across an opening or a closing fails its
error test, and the steps shrink towards the transition by a factor ~100
(a trace of the step ends, mu 30, rtol 1e-10: from ~500 ns to ~6 ns within
~2 us before it) and grow back after it.  So at tight tolerances CVODE's
cost on this model is set by the contacts, not by the wall switches: the
frictional chain takes 4x the frictionless chain's steps because its spheres
keep vibrating on the walls after the wave has passed and their contacts keep
opening and closing (~700-1000 transitions against ~200).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import chainode as cn

CHAINS = {
    "paper, F_y 8 N": dict(mu=0.3, normal_force=8.0),
    "paper, F_y 4 N": dict(mu=0.3, normal_force=4.0),
    "frictionless": dict(mu=0.0),
    "walls never slip (mu 30)": dict(mu=30.0, normal_force=8.0),
}


def transitions(chain, t_end, rtol, spacing):
    """Contact openings and closings between output frames ``spacing`` apart."""
    r = cn.simulate(chain, t_end, rtol=rtol, n_out=int(round(t_end / spacing)) + 1, record="all")
    x = r.x - chain.initial_positions  # displacements
    closed = (x[:, :-1] - x[:, 1:]) > 0.0  # overlap > 0 (the spheres start just touching)
    return int(np.sum(closed[1:] != closed[:-1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-8, 1e-10])
    ap.add_argument("--t-end", type=float, default=3e-3)
    a = ap.parse_args()
    print(f"N 80, {a.t_end * 1e3:g} ms; transitions counted between frames 100 / 50 ns apart")
    print(f"{'chain':26s} {'rtol':>7s} {'steps':>6s} {'err fails':>9s} {'root ev/step':>12s} "
          f"{'switches':>8s} {'transitions':>11s} {'steps/trans':>11s} {'time s':>7s}")
    for name, kw in CHAINS.items():
        chain = cn.Chain(n=80, **kw)
        for rtol in a.rtol:
            cn.simulate(chain, a.t_end, rtol=rtol, n_out=2)  # (compiled, warm)
            t0 = time.perf_counter()
            r = cn.simulate(chain, a.t_end, rtol=rtol, n_out=2)
            wall = time.perf_counter() - t0  # (one run: for scale only)
            st = r.stats
            coarse, fine = (transitions(chain, a.t_end, rtol, s) for s in (1e-7, 5e-8))
            print(f"{name:26s} {rtol:7.0e} {st.steps:6d} {st.error_test_failures:9d} "
                  f"{st.root_evals / st.steps:12.2f} {st.events:8d} {coarse:5d} / {fine:<5d}"
                  f"{st.steps / max(fine, 1):11.1f} {wall:7.3f}")


if __name__ == "__main__":
    main()
