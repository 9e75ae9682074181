"""Peers: the paper's case through chainode and through what a user would write instead.

N = 80, mu = 0.3, F_y = 4 and 8 N, V0 = 0.88 m/s, 3 ms.  The same hybrid
model (``../shared/MODEL.md``: Hertz contacts, two Mindlin/Coulomb walls per
sphere, stick while |s| < s_max, slip until the velocity reverses) written
straight from the equations, each with its own event loop, as a careful user
would:

* ``scipy``: ``solve_ivp`` (DOP853), one terminal event per walled sphere,
  restarted after every switch.

Left for later (issue 18, item 5): diffrax, whose event root find (Bisection
or Newton of optimistix 0.1.0 on the smallest guard) stopped with "maximum
number of steps reached in the nonlinear solver" at the first switches in
the version tried, and Assimulo, which has no wheel on PyPI for this Python.

Each peer must reproduce chainode's switch count and depth; its dissipated
fraction is compared with chainode at rtol 1e-13 (``restart="always"``,
which independent codes agree with, issue 16).  Times are medians over
interleaved repeats, as ratios to chainode's default at the same rtol in the
same run.

    python benchmarks/bench_peers.py [--repeats 3] [--rtols 1e-8 1e-10] [--forces 4 8]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import chainode as cn

N, MU, V0, T_END = 80, 0.3, 0.88, 3e-3
R, RHO, KN = 9e-3, 2200.0, 3.3e9  # Table 1 (the paper's rounded Kn)
BAND = 1e-12  # the stick guard fires at s_max (1 + BAND): off an exact zero after re-sticking


class Model:
    """The paper's chain in plain numpy, state ``[x_1..x_N, v_1..v_N]`` (MODEL.md)."""

    def __init__(self, fy):
        self.m = RHO * 4 / 3 * np.pi * R**3
        dw = (fy / KN) ** (2 / 3)  # F_y = Kn dw^1.5
        self.kt = 2 / 7 * KN * np.sqrt(dw)  # per wall
        self.smax = MU * fy / self.kt
        self.f_slip = 2 * MU * fy  # both walls
        self.limit = self.smax * (1 + BAND)
        self.mode = np.zeros(N, np.int8)  # 0 stick, +-1 slip
        self.anchor = np.zeros(N)
        self.slip_start = np.zeros(N)
        self.work = 0.0
        self.slipped = np.zeros(N, bool)
        self.switches = 0

    def y0(self):
        y = np.zeros(2 * N)
        y[N] = V0
        return y

    def rhs(self, t, y):
        x, v = y[:N], y[N:]
        d = np.clip(x[:-1] - x[1:], 0.0, None)
        f = KN * d**1.5
        a = np.zeros(N)
        a[:-1] -= f
        a[1:] += f
        wall = np.where(self.mode == 0, -2 * self.kt * (x - self.anchor),
                        -self.mode * self.f_slip)
        a[1:] += wall[1:]  # sphere 1 (the striker) touches no wall
        return np.concatenate([v, a / self.m])

    def guard(self, i, y):
        if self.mode[i] == 0:
            return self.limit - abs(y[i] - self.anchor[i])
        return self.mode[i] * y[N + i]

    def switch(self, y, fired=()):
        """Switch every sphere whose guard is <= 0 at ``y`` (the state at an event).

        ``fired``: spheres whose event the solver reported; their guard may be
        a rounding above zero at the located time, and they switch anyway.
        """
        fired = set(fired)
        for _ in range(8):
            hit = [i for i in range(1, N) if i in fired or self.guard(i, y) <= 0.0]
            fired = set()
            if not hit:
                return
            for i in hit:
                x, v = y[i], y[N + i]
                if self.mode[i] == 0:
                    new = 1 if x - self.anchor[i] > 0 else -1
                    if new * v <= 0.0:  # touched the cap at a turning point: no slip
                        self.anchor[i] = x - new * self.smax
                        continue
                    self.mode[i], self.slip_start[i], self.slipped[i] = new, x, True
                else:
                    self.work += self.f_slip * abs(x - self.slip_start[i])
                    self.anchor[i] = x - self.mode[i] * self.smax
                    self.mode[i] = 0
                self.switches += 1
        raise RuntimeError("switches did not settle")

    def result(self, y):
        """(dissipated fraction, depth, switches) at the final state ``y``."""
        open_work = sum(self.f_slip * abs(y[i] - self.slip_start[i])
                        for i in range(1, N) if self.mode[i] != 0)
        depth = int(np.flatnonzero(self.slipped).max()) + 1 if self.slipped.any() else 0
        return (self.work + open_work) / (0.5 * self.m * V0**2), depth, self.switches


def run_scipy(fy, rtol):
    from scipy.integrate import solve_ivp

    model = Model(fy)
    events = []
    for i in range(1, N):
        def g(t, y, i=i):
            return model.guard(i, y)
        g.terminal, g.direction = True, -1
        events.append(g)
    atol = np.concatenate([np.full(N, 1e-2 * rtol * model.smax), np.full(N, 1e-2 * rtol * V0)])
    t, y = 0.0, model.y0()
    while t < T_END:
        sol = solve_ivp(model.rhs, (t, T_END), y, method="DOP853", rtol=rtol, atol=atol,
                        events=events)
        if sol.status < 0:
            raise RuntimeError(sol.message)
        t, y = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            model.switch(y, [i + 1 for i, te in enumerate(sol.t_events) if te.size])
    return model.result(y)


def timed(f, *a):
    t0 = time.perf_counter()
    out = f(*a)
    return time.perf_counter() - t0, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rtols", nargs="+", type=float, default=[1e-8, 1e-10])
    ap.add_argument("--forces", nargs="+", type=float, default=[4.0, 8.0])
    args = ap.parse_args()
    for fy in args.forces:
        chain = cn.Chain(n=N, mu=MU, normal_force=fy)
        best = cn.simulate(chain, T_END, rtol=1e-13, restart="always",
                           n_out=2).dissipated_fraction
        print(f"F_y = {fy:g} N: reference dissipated fraction {best:.13f} "
              "(chainode, rtol 1e-13, restart='always')")
        print(f"{'peer':>9} {'rtol':>7} {'median s':>9} {'x chainode':>10} {'switches':>8} "
              f"{'depth':>5} {'fraction err':>12}")
        for rtol in args.rtols:
            peers = {"chainode": lambda f, r=rtol, c=chain: _chainode(c, r),
                     "scipy": lambda f, r=rtol: run_scipy(f, r)}
            times = {p: [] for p in peers}
            outs = {}
            for _ in range(args.repeats):
                for p, f in peers.items():  # interleaved: the same load on all
                    dt, outs[p] = timed(f, fy)
                    times[p].append(dt)
            base = statistics.median(times["chainode"])
            for p, ts in times.items():
                frac, depth, nsw = outs[p]
                med = statistics.median(ts)
                print(f"{p:>9} {rtol:7.0e} {med:9.3f} {med / base:10.1f} {nsw:8d} {depth:5d} "
                      f"{frac - best:12.2e}")


def _chainode(chain, rtol):
    r = cn.simulate(chain, T_END, rtol=rtol, n_out=2)
    return r.dissipated_fraction, r.depth, r.stats.events


if __name__ == "__main__":
    main()
