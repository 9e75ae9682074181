"""Where CVODE's steps fall around Hertz contact transitions (session 16).

The chain with walls that never slip (mu 30, F_y 8 N, N 80, 3 ms) is a smooth
ODE except where a contact opens or closes (the walls are linear springs: no
switch).  This script integrates it with scikit-sundae's CVODE (Adams, rtol
1e-10, chainode's default atol and max_step, one step at a time, its own
right-hand side: the paper's equations (1), (5), (6) with a stuck wall), keeps
every step end, finds the contacts' transitions between step ends, and counts
the steps by their distance to the nearest transition, before and after,
closings apart from openings.

    python benchmarks/experiments/transition_steps.py

A contact "episode" counts only if its overlap exceeds 1e-12 m: ahead of the
wave the spheres move by amounts near 1e-300 m and their contacts open and
close at almost every step (7405 such episodes against 389 real ones here),
which costs CVODE nothing (the force is ~K d^1.5).

What it showed (18386 steps, 389 closings and 389 openings: 23.6 steps per
transition): 5945 steps lie within 2 us after a closing and 2143 within 2 us
before one; 4382 within 2 us after an opening and 2884 before one.  So most
of the cost follows the transition: after a closing the force grows as
(t - t0)^1.5 (no history can anticipate it); after an opening the history
still holds the kink.  ``transitions_prototype.py`` beside this file treats both
(fewer steps, no less time: see there).
"""

import numba as nb
import numpy as np
import sksundae as sun

import chainode as cn
from chainode.cvode import default_atol

THRESHOLD = 1e-12  # m: an episode of smaller peak overlap is not counted
BINS = np.array([-np.inf, -4e-6, -2e-6, -1e-6, -5e-7, -2e-7, -5e-8, 0.0,
                 5e-8, 2e-7, 5e-7, 1e-6, 2e-6, 4e-6, np.inf])


@nb.njit(cache=True)
def _rhs(y, yp, kn, m, kw):
    n = y.size // 2
    for i in range(n):
        yp[2 * i] = y[2 * i + 1]
        yp[2 * i + 1] = -kw * y[2 * i] / m if i > 0 else 0.0  # both walls stuck: springs
    for i in range(n - 1):
        d = y[2 * i] - y[2 * i + 2]
        if d > 0.0:
            f = kn * d * np.sqrt(d) / m
            yp[2 * i + 1] -= f
            yp[2 * i + 3] += f


def trace(chain, t_end, rtol):
    """Every step end of CVODE on the chain (walls stuck)."""
    kn, m, kw = chain.kn, chain.mass, 2.0 * chain.k_t

    def rhs(t, y, yp):
        _rhs(y, yp, kn, m, kw)

    y0 = np.zeros(2 * chain.n)
    y0[1] = chain.v0
    s = sun.cvode.CVODE(rhs, method="Adams", rtol=rtol, atol=default_atol(chain, rtol),
                        max_step=chain.contact_time / 20, max_num_steps=10**7,
                        linsolver="band", lband=3, uband=1)
    s.init_step(0.0, y0)
    ts, ys, t = [0.0], [y0], 0.0
    while t < t_end:
        r = s.step(t_end, method="onestep", tstop=t_end)
        t = float(r.t)
        ts.append(t)
        ys.append(np.array(r.y))
    return np.array(ts), np.array(ys)


def transitions(t, y):
    """(times, +1 closing / -1 opening) of the episodes above THRESHOLD."""
    d = y[:, 0:-2:2] - y[:, 2::2]
    closed = d > 0.0
    times, kinds = [], []
    for j in range(d.shape[1]):
        ch = np.nonzero(closed[1:, j] != closed[:-1, j])[0] + 1
        for a, b in zip(ch[:-1], ch[1:]):
            if closed[a, j] and d[a:b, j].max() > THRESHOLD:
                for k, kind in ((a, 1), (b, -1)):
                    d0, d1 = d[k - 1, j], d[k, j]
                    times.append(t[k - 1] + (t[k] - t[k - 1]) * d0 / (d0 - d1))
                    kinds.append(kind)
    o = np.argsort(times)
    return np.array(times)[o], np.array(kinds)[o]


def main():
    chain = cn.Chain(n=80, mu=30.0, normal_force=8.0)
    t, y = trace(chain, 3e-3, 1e-10)
    tt, kinds = transitions(t, y)
    mid = 0.5 * (t[1:] + t[:-1])
    i = np.searchsorted(tt, mid)
    prev, nxt = np.clip(i - 1, 0, tt.size - 1), np.clip(i, 0, tt.size - 1)
    after, before = mid - tt[prev], tt[nxt] - mid
    near = np.where(before < after, nxt, prev)
    dist = np.where(before < after, -before, after)  # < 0: before the transition
    print(f"{t.size - 1} steps, {tt.size} transitions above {THRESHOLD:g} m: "
          f"{(t.size - 1) / tt.size:.1f} steps each")
    for kind, name in ((1, "closings"), (-1, "openings")):
        c, _ = np.histogram(dist[kinds[near] == kind], BINS)
        print(f"{name} ({(kinds == kind).sum()}), steps by distance to the nearest (us):")
        print("  " + "  ".join(f"[{a * 1e6:g}, {b * 1e6:g}): {k}"
                              for a, b, k in zip(BINS[:-1], BINS[1:], c)))


if __name__ == "__main__":
    main()
