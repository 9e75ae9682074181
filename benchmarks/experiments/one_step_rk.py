"""A one-step method instead of CVODE? Explicit Runge-Kutta, compiled, on the contact-driven chain.

Session 16 found that a CVODE history rebuild costs ~7 us, which eats what an
analytic treatment of the contact transitions saves in steps; a one-step
method has no history, so its switches and shifts would be free.  Is a
compiled explicit Runge-Kutta competitive to begin with?  This script
integrates the chain whose walls never slip (mu 30, F_y 8 N, N 80, 3 ms: no
wall switch, the cost is the contacts opening and closing; the model of
``transition_steps.py``) with scipy's tableaux of Dormand-Prince 5(4)
(``RK45``) and DOP853, compiled by numba with scipy's step-size controller
(safety 0.9, factors 0.2-10, no growth after a rejection), chainode's atol
and max_step (contact time / 20), every sphere integrated, nothing else
per step (no observer, no frames).  The measure of accuracy is the relative
energy error at 3 ms (the chain conserves energy; the same formula on
chainode's last frame).  Times are medians of 5 after a warm run.

    python benchmarks/experiments/one_step_rk.py [rk45 dop853]

What it showed (session 17, AMD EPYC, 2 cores):

=========  =======  ======  =====  =========  ==============
method     rtol     steps   rej.   time (ms)  energy error
=========  =======  ======  =====  =========  ==============
RK45       1e-6     1250    0      6.1        3.0e-5
RK45       1e-8     2099    622    13.1       2.0e-5
RK45       1e-10    5829    1632   35.9       2.1e-7
RK45       1e-12    14504   3177   81.1       2.0e-9
DOP853     1e-8     1869    986    31.3       1.3e-5
DOP853     1e-10    3594    2385   63.3       3.2e-7
DOP853     1e-12    6591    4200   118        6.4e-9
CVODE      1e-6     3300           11.5       1.0e-4
CVODE      1e-8     8686           24.3       2.0e-6
CVODE      1e-10    19148          51.2       4.5e-9
CVODE      1e-12    37735          102        2.6e-10
=========  =======  ======  =====  =========  ==============

(An earlier run, fastest of 5 instead of the median, gave times 3-9 % lower.)

At an energy error of a few 1e-9 CVODE (chainode's whole run, observer and
frames included) takes 51 ms, RK45 81 ms (1.6x) and DOP853 118 ms (2.3x).
The energy error of both Runge-Kutta methods stalls near 1e-5 from rtol 1e-6
to 1e-8 (their embedded estimates miss the error of a step across a
transition).  The contacts' transitions (F = K d^1.5, singular at d = 0) defeat the
high-order method: 64 % of DOP853's steps at rtol 1e-12 are rejected, and
per unit of energy error RK45's 5th order does better.  At loose tolerances
the picture turns: both are held at max_step (1250 steps, none rejected) and
RK45 takes 6.1 ms for an energy error of 3e-5 where CVODE takes 11.5 ms for
1e-4, but that is a floor of 1250 steps x 6 right-hand sides, as many
right-hand sides as the central difference spends at dt 4e-7.  So a plain
one-step method would not reach issue 18's must-reach (CVODE at rtol 1e-10
in 0.4x the central difference); it would need the transitions treated
(free for a one-step method, ~17-28 % fewer steps in CVODE's case) and
still start 1.6x behind.  Not pursued.
"""
import sys
import time

import numba as nb
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as D
from scipy.integrate._ivp.rk import RK45
from transition_steps import _rhs  # (beside this file: the stuck-wall model)

import chainode as cn
from chainode.cvode import default_atol


@nb.njit(cache=True)
def energy(y, kn, m, kw):
    n = y.size // 2
    e = 0.0
    for i in range(n):
        e += 0.5 * m * y[2 * i + 1] ** 2
        if i > 0:
            e += 0.5 * kw * y[2 * i] ** 2
    for i in range(n - 1):
        d = y[2 * i] - y[2 * i + 2]
        if d > 0.0:
            e += 0.4 * kn * d * d * np.sqrt(d)
    return e


@nb.njit(cache=True)
def integrate(A, B, C, E, E3, kind, err_order, y0, t_end, rtol, atol, max_step, kn, m, kw, h0):
    n = y0.size
    s = B.size
    K = np.zeros((s + 1, n))
    y = y0.copy()
    yn = np.zeros(n)
    ys = np.zeros(n)
    t = 0.0
    _rhs(y, K[0], kn, m, kw)
    nfev = 1
    h = h0
    steps = 0
    rej = 0
    expo = -1.0 / (err_order + 1.0)
    while t < t_end:
        if h > max_step:
            h = max_step
        if t + h > t_end:
            h = t_end - t
        rejected = False
        while True:
            for j in range(1, s):
                for q in range(n):
                    acc = 0.0
                    for p in range(j):
                        acc += A[j, p] * K[p, q]
                    ys[q] = y[q] + h * acc
                _rhs(ys, K[j], kn, m, kw)
            for q in range(n):
                acc = 0.0
                for p in range(s):
                    acc += B[p] * K[p, q]
                yn[q] = y[q] + h * acc
            _rhs(yn, K[s], kn, m, kw)
            nfev += s
            if kind == 0:
                e2 = 0.0
                for q in range(n):
                    acc = 0.0
                    for p in range(s + 1):
                        acc += E[p] * K[p, q]
                    sc = atol[q] + rtol * max(abs(y[q]), abs(yn[q]))
                    e2 += (h * acc / sc) ** 2
                en = np.sqrt(e2 / n)
            else:
                e5 = 0.0
                e3 = 0.0
                for q in range(n):
                    a5 = 0.0
                    a3 = 0.0
                    for p in range(s + 1):
                        a5 += E[p] * K[p, q]
                        a3 += E3[p] * K[p, q]
                    sc = atol[q] + rtol * max(abs(y[q]), abs(yn[q]))
                    e5 += (a5 / sc) ** 2
                    e3 += (a3 / sc) ** 2
                if e5 == 0.0 and e3 == 0.0:
                    en = 0.0
                else:
                    en = h * e5 / np.sqrt((e5 + 0.01 * e3) * n)
            if en < 1.0:
                if en == 0.0:
                    f = 10.0
                else:
                    f = min(10.0, 0.9 * en ** expo)
                if rejected:
                    f = min(1.0, f)
                t += h
                h *= f
                for q in range(n):
                    y[q] = yn[q]
                    K[0, q] = K[s, q]
                steps += 1
                break
            else:
                h *= max(0.2, 0.9 * en ** expo)
                rejected = True
                rej += 1
    return y, steps, rej, nfev


def tableau(name):
    if name == "dop853":
        s = D.N_STAGES
        A = np.ascontiguousarray(D.A[:s, :s])
        B, C = D.B.copy(), D.C[:s].copy()
        return A, B, C, D.E5.copy(), D.E3.copy(), 1, 7
    A, B, C, E = RK45.A, RK45.B, RK45.C, RK45.E
    return A.copy(), B.copy(), C.copy(), E.copy(), E.copy(), 0, 4


def main():
    chain = cn.Chain(n=80, mu=30.0, normal_force=8.0)
    kn, m, kw = chain.kn, chain.mass, 2.0 * chain.k_t
    T = 3e-3
    y0 = np.zeros(2 * chain.n)
    y0[1] = chain.v0
    e0 = energy(y0, kn, m, kw)
    for name in sys.argv[1:] or ["dop853", "rk45"]:
        tab = tableau(name)
        for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
            atol = np.asarray(default_atol(chain, rtol), float)
            if atol.size == 1:
                atol = np.full(y0.size, float(atol))
            args = (*tab, y0, T, rtol, atol, chain.contact_time / 20, kn, m, kw, 1e-9)
            y, st, rej, nf = integrate(*args)
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                integrate(*args)
                ts.append(time.perf_counter() - t0)
            res = abs(energy(y, kn, m, kw) - e0) / e0
            print(f"{name:7s} rtol {rtol:7.0e} steps {st:6d} rej {rej:5d} nfev {nf:7d} "
                  f"time {np.median(ts) * 1e3:7.2f} ms  energy residual {res:.2e}")
    for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
        r = cn.simulate(chain, T, rtol=rtol, n_out=2, record="all")
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            cn.simulate(chain, T, rtol=rtol, n_out=2)
            ts.append(time.perf_counter() - t0)
        y = np.zeros(2 * chain.n)
        y[0::2] = r.x[-1] - chain.initial_positions
        y[1::2] = r.v[-1]
        res = abs(energy(y, kn, m, kw) - e0) / e0
        print(f"cvode   rtol {rtol:7.0e} steps {r.stats.steps:6d} "
              f"time {np.median(ts) * 1e3:7.2f} ms  energy residual {res:.2e}")


if __name__ == "__main__":
    main()
