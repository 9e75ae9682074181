"""Peers: the paper's case through chainode and through what a user would write instead.

N = 80, mu = 0.3, F_y = 4 and 8 N, V0 = 0.88 m/s, 3 ms.  The same hybrid
model (``../shared/MODEL.md``: Hertz contacts, two Mindlin/Coulomb walls per
sphere, stick while |s| < s_max, slip until the velocity reverses) written
straight from the equations, each with its own event loop, as a careful user
would:

* ``scipy``: ``solve_ivp`` (DOP853), one terminal event per walled sphere,
  restarted after every switch.
* ``assimulo``: Assimulo's CVode (SUNDIALS; Adams, fixed-point iteration,
  ``maxh`` = contact time / 20 as chainode's), the guards as state events,
  the switches in ``handle_event``, the right-hand side and guards compiled
  by numba (``assimulo-np``: the same with the numpy model).
* ``diffrax``: Tsit5 with a PID controller (JAX, jit-compiled; ``dtmax`` =
  contact time / 20 as chainode's), a terminal boolean event when a guard
  reaches zero, the crossing bisected on the dense output inside the same
  compiled function; restarted after every switch from a Python loop (a
  segment is one compiled call).  ``diffrax-jit``: the whole run, segments
  and switches, in one compiled ``lax.while_loop``.  Their compiles (once
  per process) are not timed.

Each peer runs only where its package is installed
(``pip install -e ".[peers]"``: assimulo-testing, the only Assimulo with a
wheel for this Python, and diffrax with jax); the others are skipped.  Each
runs in a process of its own: Assimulo's SUNDIALS and the scikit-sundae
wheel's (which chainode loads) crash in one process.

Measured (``python benchmarks/bench_peers.py --repeats 5``, this machine
kind, 2 cores; x chainode's default at the same rtol, F_y 4 / 8 N):

=============  ==============  ==============
peer           rtol 1e-8       rtol 1e-10
=============  ==============  ==============
diffrax-jit    2.9 / 2.6x      2.2 / 2.3x
diffrax        9.2 / 7.6x      5.4 / 5.8x
assimulo       15.5 / 15.0x    14.5 / 13.7x
assimulo-np    43.1 / 42.3x    39.4 / 36.9x
scipy          39.7 / 42.6x    40.3 / 39.7x
=============  ==============  ==============

Every peer gives chainode's switch count and depth (325 / 80, 267 / 56).
diffrax's fraction error at rtol 1e-10 is 3.0e-9 / 1.2e-8 against
chainode's 3.8e-9 / 3.2e-9.  At equal accuracy (``--rtols --target 1e-9``:
each at the loosest rtol of a half-decade scan with an error <= 1e-9;
chainode 3e-11 at both forces): diffrax-jit 2.2 / 2.6x (rtol 3e-11 /
3e-12), diffrax 4.4 / 4.9x, Assimulo with numba callbacks 19.0 / 11.7x
(3e-12 / 1e-10).

Re-measured in session 17 (``--repeats 5 --target 1e-9 --peers chainode
diffrax-jit assimulo``; jax 0.10.2, diffrax 0.7.2, assimulo-testing 3.9.0b2),
x chainode at F_y 4 / 8 N: diffrax-jit 3.2 / 3.3x at rtol 1e-8, 3.3 / 2.5x at
1e-10, 2.4 / 2.6x at equal accuracy (rtol 3e-11 / 3e-12); Assimulo 17.3 /
16.7x, 16.5 / 15.5x and 22.1 / 11.6x (3e-12 / 1e-10); chainode at 3e-11 for
both (errors 4.5e-10 / 1.6e-10).  Session 18 (the same command, a quieter
host, after CVODE's error weights vectorised): diffrax-jit 3.7 / 3.3x, 2.7 /
2.7x and 2.9 / 3.2x at equal accuracy (3e-11 / 3e-12); Assimulo 19.7 /
18.5x, 18.5 / 17.2x and 24.7 / 14.9x (3e-12 / 1e-10); chainode at 3e-11
(errors 4.5e-10 / 1.6e-10), 52 / 48 ms.  The issue's must-reach at equal
accuracy (5x diffrax-jit, 30x Assimulo) is not met.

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


def _njit_model():
    """The right-hand side and the guards compiled by numba (Assimulo's numba peer)."""
    from numba import njit

    @njit(cache=False)
    def rhs(y, mode, anchor, m, kt, f_slip, out):
        x, v = y[:N], y[N:]
        for i in range(N):
            out[i] = v[i]
            out[N + i] = 0.0
        for i in range(N - 1):
            d = x[i] - x[i + 1]
            if d > 0.0:
                f = KN * d * np.sqrt(d)
                out[N + i] -= f / m
                out[N + i + 1] += f / m
        for i in range(1, N):
            w = -2 * kt * (x[i] - anchor[i]) if mode[i] == 0 else -mode[i] * f_slip
            out[N + i] += w / m

    @njit(cache=False)
    def guards(y, mode, anchor, limit, out):
        for i in range(1, N):
            out[i - 1] = (limit - abs(y[i] - anchor[i]) if mode[i] == 0
                          else mode[i] * y[N + i])

    return rhs, guards


_NJIT = None


def run_assimulo(fy, rtol, compiled=True):
    global _NJIT
    from assimulo.problem import Explicit_Problem
    from assimulo.solvers import CVode

    model = Model(fy)
    if compiled and _NJIT is None:
        _NJIT = _njit_model()
    buf, gbuf = np.zeros(2 * N), np.zeros(N - 1)

    if compiled:
        rhs_c, guards_c = _NJIT

        def rhs(t, y):
            rhs_c(y, model.mode, model.anchor, model.m, model.kt, model.f_slip, buf)
            return buf.copy()

        def state_events(t, y, sw):
            guards_c(y, model.mode, model.anchor, model.limit, gbuf)
            return gbuf.copy()
    else:
        def rhs(t, y):
            return model.rhs(t, y)

        def state_events(t, y, sw):
            return np.array([model.guard(i, y) for i in range(1, N)])

    def handle_event(solver, info):
        state = info[0]
        model.switch(solver.y, [i + 1 for i, s in enumerate(state) if s != 0])

    prob = Explicit_Problem(lambda t, y: rhs(t, y), model.y0(), 0.0)
    prob.state_events = state_events
    prob.handle_event = handle_event
    sim = CVode(prob)
    sim.discr, sim.iter = "Adams", "FixedPoint"
    sim.rtol = rtol
    sim.atol = np.concatenate([np.full(N, 1e-2 * rtol * model.smax),
                               np.full(N, 1e-2 * rtol * V0)])
    sim.maxh = cn.Chain(n=N, mu=MU, normal_force=fy).contact_time / 20
    sim.maxsteps = 10**7
    sim.verbosity = 50
    sim.store_event_points = False
    t, y = sim.simulate(T_END, 1)
    return model.result(y[-1])


_DIFFRAX = {}
#: steps of one diffrax segment at most (then it goes on from where it stopped)
#: (a restart there starts the step controller afresh; 256 gave the same fractions as 2048
#: at rtol 1e-8 in 0.4x the time: the dense output's buffers are max_steps long)
SEGMENT_STEPS = 256


def _jax_model(fy):
    """The model in JAX (both diffrax peers): the numbers, the vector field, the guards."""
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    model = Model(fy)
    m, kt, f_slip, limit = model.m, model.kt, model.f_slip, model.limit
    walled = jnp.arange(N) > 0

    def field(t, y, args):
        mode, anchor = args
        x, v = y[:N], y[N:]
        d = jnp.maximum(x[:-1] - x[1:], 0.0)
        f = KN * d * jnp.sqrt(d)
        a = jnp.zeros(N).at[:-1].add(-f).at[1:].add(f)
        wall = jnp.where(mode == 0, -2 * kt * (x - anchor), -mode * f_slip)
        return jnp.concatenate([v, (a + jnp.where(walled, wall, 0.0)) / m])

    def guards(y, mode, anchor):
        g = jnp.where(mode == 0, limit - jnp.abs(y[:N] - anchor), mode * y[N:])
        return jnp.where(walled, g, jnp.inf)

    return model, field, guards, cn.Chain(n=N, mu=MU, normal_force=fy).contact_time


def _diffrax_segment(fy):
    """A jit-compiled segment: from (t0, y0) in the given modes to the first guard <= 0."""
    import diffrax
    import jax
    import jax.numpy as jnp

    _, field, guards, model_tc = _jax_model(fy)

    def cond(t, y, args, **kw):
        return jnp.min(guards(y, *args)) <= 0.0

    @jax.jit
    def segment(t0, y0, mode, anchor, rtol, atol):
        args = (mode, anchor)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(field), diffrax.Tsit5(), t0, T_END, None, y0, args=args,
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol,
                                                      dtmax=model_tc / 20),
            saveat=diffrax.SaveAt(t1=True, dense=True), event=diffrax.Event(cond),
            max_steps=SEGMENT_STEPS, throw=False)  # (dense output: buffers of max_steps)
        t1 = sol.ts[-1]

        def body(c):
            lo, hi = c
            mid = 0.5 * (lo + hi)
            bad = jnp.min(guards(sol.evaluate(mid), *args)) <= 0.0
            return jnp.where(bad, lo, mid), jnp.where(bad, mid, hi)

        def more(c):
            lo, hi = c
            return hi - lo > 4e-16 * jnp.maximum(jnp.abs(hi), 1e-300)

        hit = (jnp.min(guards(sol.ys[-1], *args)) <= 0.0) & (sol.result ==
                                                             diffrax.RESULTS.event_occurred)
        lo, hi = jax.lax.while_loop(more, body, (jnp.maximum(t0, t1 - model_tc / 20), t1))
        t_root = jnp.where(hit, hi, t1)
        done = ~hit & (sol.result == diffrax.RESULTS.successful)
        return t_root, jnp.where(hit, sol.evaluate(t_root), sol.ys[-1]), hit, done

    return segment


def _diffrax_loop(fy):
    """The whole run in one jit-compiled ``lax.while_loop``: segments and switches in JAX."""
    import diffrax
    import jax
    import jax.numpy as jnp

    model, field, guards, tc = _jax_model(fy)
    f_slip, smax = model.f_slip, model.smax

    def switch(y, st):  # Model.switch, vectorised (a re-anchored guard is off zero)
        mode, anchor, start, work, slipped, count = st
        x, v = y[:N], y[N:]
        hit = guards(y, mode, anchor) <= 0.0
        new = jnp.where(x - anchor > 0, 1, -1).astype(mode.dtype)
        stick = hit & (mode == 0)
        graze = stick & (new * v <= 0.0)
        slip_on = stick & ~graze
        slip_off = hit & (mode != 0)
        work = work + jnp.sum(jnp.where(slip_off, f_slip * jnp.abs(x - start), 0.0))
        anchor = jnp.where(graze, x - new * smax,
                           jnp.where(slip_off, x - mode * smax, anchor))
        start = jnp.where(slip_on, x, start)
        slipped = slipped | slip_on
        mode = jnp.where(slip_on, new, jnp.where(slip_off, 0, mode))
        count = count + jnp.sum(slip_on) + jnp.sum(slip_off)
        return mode, anchor, start, work, slipped, count

    @jax.jit
    def run(rtol, atol):
        def segment(c):
            t0, y0, st, _ = c
            mode, anchor = st[0], st[1]
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(field), diffrax.Tsit5(), t0, T_END, None, y0,
                args=(mode, anchor),
                stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol,
                                                          dtmax=tc / 20),
                saveat=diffrax.SaveAt(t1=True, dense=True),
                event=diffrax.Event(lambda t, y, a, **k: jnp.min(guards(y, *a)) <= 0.0),
                max_steps=SEGMENT_STEPS, throw=False)
            t1, y1 = sol.ts[-1], sol.ys[-1]
            hit = (jnp.min(guards(y1, mode, anchor)) <= 0.0) & (
                sol.result == diffrax.RESULTS.event_occurred)

            def body(b):
                lo, hi = b
                mid = 0.5 * (lo + hi)
                bad = jnp.min(guards(sol.evaluate(mid), mode, anchor)) <= 0.0
                return jnp.where(bad, lo, mid), jnp.where(bad, mid, hi)

            lo, hi = jax.lax.while_loop(
                lambda b: b[1] - b[0] > 4e-16 * jnp.abs(b[1]), body,
                (jnp.maximum(t0, t1 - tc / 20), t1))
            t_new = jnp.where(hit, hi, t1)
            y_new = jnp.where(hit, sol.evaluate(t_new), y1)
            st = jax.lax.cond(hit, lambda s: switch(y_new, s), lambda s: s, st)
            done = ~hit & (sol.result == diffrax.RESULTS.successful)
            return t_new, y_new, st, done

        y0 = jnp.asarray(model.y0())
        st0 = (jnp.zeros(N, jnp.int32), jnp.zeros(N), jnp.zeros(N), 0.0,
               jnp.zeros(N, bool), 0)
        t, y, st, _ = jax.lax.while_loop(lambda c: ~c[3], segment, (0.0, y0, st0, False))
        return y, st

    return run


def run_diffrax_jit(fy, rtol):
    import jax.numpy as jnp

    if ("jit", fy) not in _DIFFRAX:
        _DIFFRAX["jit", fy] = _diffrax_loop(fy)
    model = Model(fy)
    atol = jnp.concatenate([jnp.full(N, 1e-2 * rtol * model.smax),
                            jnp.full(N, 1e-2 * rtol * V0)])
    y, (mode, anchor, start, work, slipped, count) = _DIFFRAX["jit", fy](rtol, atol)
    y = np.asarray(y)
    model.mode, model.slip_start = np.asarray(mode), np.asarray(start)
    model.work, model.slipped, model.switches = float(work), np.asarray(slipped), int(count)
    return model.result(y)


def run_diffrax(fy, rtol):
    import jax.numpy as jnp

    if fy not in _DIFFRAX:
        _DIFFRAX[fy] = _diffrax_segment(fy)
    segment = _DIFFRAX[fy]
    model = Model(fy)
    atol = jnp.concatenate([jnp.full(N, 1e-2 * rtol * model.smax),
                            jnp.full(N, 1e-2 * rtol * V0)])
    t, y = 0.0, jnp.asarray(model.y0())
    done = False
    while not done:
        t_new, y, hit, done = segment(t, y, jnp.asarray(model.mode),
                                      jnp.asarray(model.anchor), rtol, atol)
        t, done = float(t_new), bool(done)
        if bool(hit):
            yn = np.asarray(y)
            model.switch(yn)
            y = jnp.asarray(yn)
    return model.result(np.asarray(y))


def _installed(name):
    import importlib.util

    return importlib.util.find_spec(name) is not None


def timed(f, *a):
    t0 = time.perf_counter()
    out = f(*a)
    return time.perf_counter() - t0, out


PEERS = {"chainode": None, "scipy": None, "assimulo": "assimulo", "assimulo-np": "assimulo",
         "diffrax": "diffrax", "diffrax-jit": "diffrax"}


def _run_peer(peer, fy, rtol):
    if peer == "chainode":
        return _chainode(cn.Chain(n=N, mu=MU, normal_force=fy), rtol)
    if peer == "scipy":
        return run_scipy(fy, rtol)
    if peer == "assimulo":
        return run_assimulo(fy, rtol)
    if peer == "assimulo-np":
        return run_assimulo(fy, rtol, compiled=False)
    if peer == "diffrax-jit":
        return run_diffrax_jit(fy, rtol)
    return run_diffrax(fy, rtol)


def _worker(peer, conn):
    """One peer in a process of its own (Assimulo's SUNDIALS and scikit-sundae's, which
    chainode loads, crash in one process): (fy, rtol) in, (seconds, result) out."""
    while True:
        job = conn.recv()
        if job is None:
            return
        fy, rtol, warm = job
        if warm:
            _run_peer(peer, fy, rtol)  # (numba's and JAX's compiles are not timed)
        t0 = time.perf_counter()
        out = _run_peer(peer, fy, rtol)
        conn.send((time.perf_counter() - t0, tuple(float(x) for x in out)))


def main():
    import multiprocessing as mp

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rtols", nargs="*", type=float, default=[1e-8, 1e-10])
    ap.add_argument("--forces", nargs="+", type=float, default=[4.0, 8.0])
    ap.add_argument("--peers", nargs="+", default=list(PEERS), choices=list(PEERS))
    ap.add_argument("--target", type=float, default=None,
                    help="also compare at equal accuracy: each peer at the loosest rtol of "
                         "1e-8 .. 1e-13 (half decades) whose dissipated-fraction error is "
                         "at most this (the issue's must-reach: 1e-9)")
    args = ap.parse_args()
    peers = [p for p in args.peers if PEERS[p] is None or _installed(PEERS[p])]
    skipped = [p for p in args.peers if p not in peers]
    if skipped:
        print(f"not installed, skipped: {', '.join(skipped)} (pip install -e '.[peers]')")
    ctx = mp.get_context("spawn")
    workers = {}
    for p in peers:
        a, b = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(p, b), daemon=True)
        proc.start()
        workers[p] = (proc, a)
    try:
        for fy in args.forces:
            chain = cn.Chain(n=N, mu=MU, normal_force=fy)
            best = cn.simulate(chain, T_END, rtol=1e-13, restart="always",
                               n_out=2).dissipated_fraction
            print(f"F_y = {fy:g} N: reference dissipated fraction {best:.13f} "
                  "(chainode, rtol 1e-13, restart='always')")
            print(f"{'peer':>11} {'rtol':>7} {'median s':>9} {'x chainode':>10} "
                  f"{'switches':>8} {'depth':>5} {'fraction err':>12}")
            for rtol in args.rtols:
                _compare(workers, peers, {p: rtol for p in peers}, fy, best, args.repeats)
            if args.target:
                rtols = {p: _loosest(workers[p][1], fy, best, args.target) for p in peers}
                print(f"at equal accuracy (dissipated-fraction error <= {args.target:g}):")
                _compare(workers, [p for p in peers if rtols[p]], rtols, fy, best,
                         args.repeats)
    finally:
        for proc, conn in workers.values():
            conn.send(None)
            proc.join(timeout=10)


#: the rtols an equal-accuracy comparison tries, loose to tight
SCAN = [1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11, 1e-11, 3e-12, 1e-12, 3e-13, 1e-13]


def _loosest(conn, fy, best, target):
    """The loosest rtol of SCAN at which the peer's error is at most ``target`` (or None)."""
    for rtol in SCAN:
        conn.send((fy, rtol, False))
        _, (frac, _, _) = conn.recv()
        if abs(frac - best) <= target:
            return rtol
    return None


def _compare(workers, peers, rtols, fy, best, repeats):
    """Each peer at its rtol: median time (interleaved repeats), ratio to chainode's."""
    times = {p: [] for p in peers}
    outs = {}
    for rep in range(repeats):
        for p in peers:  # interleaved: the same load on all
            workers[p][1].send((fy, rtols[p], rep == 0))
            dt, outs[p] = workers[p][1].recv()
            times[p].append(dt)
    base = statistics.median(times["chainode"]) if "chainode" in times else None
    for p, ts in times.items():
        frac, depth, nsw = outs[p]
        med = statistics.median(ts)
        ratio = f"{med / base:10.1f}" if base else f"{'-':>10}"
        print(f"{p:>11} {rtols[p]:7.0e} {med:9.3f} {ratio} {int(nsw):8d} "
              f"{int(depth):5d} {frac - best:12.2e}", flush=True)


def _chainode(chain, rtol):
    r = cn.simulate(chain, T_END, rtol=rtol, n_out=2)
    return r.dissipated_fraction, r.depth, r.stats.events


if __name__ == "__main__":
    main()
