"""The paper's fixed-step central-difference scheme (compiled reference)."""

from __future__ import annotations

import time

import numpy as np

from ._cd_kernel import cd_loop
from .physics import pack_params
from .result import Result, SolverStats, energy_series, event_log

__all__ = ["run_central_difference", "DEFAULT_DT"]

DEFAULT_DT = 2e-8  # the paper's step (s)


def run_central_difference(chain, t_end, t_eval, *, dt=DEFAULT_DT, max_events=1_000_000,
                           ledger_every=1):
    """Run the leapfrog scheme of the paper; see :func:`chainode.simulate`.

    Output times are rounded to the nearest whole step (``Result.t`` holds the
    times actually recorded).
    """
    t0 = time.perf_counter()
    n = chain.n
    nsteps = int(round(t_end / dt))
    rec_steps = np.unique(np.clip(np.rint(np.asarray(t_eval) / dt), 0, nsteps).astype(np.int64))
    k = rec_steps.size
    p = pack_params(chain)
    x = np.zeros(n)
    v = np.zeros(n)
    v[0] = chain.v0
    s = np.zeros(n)
    mode = np.zeros(n, np.int8)
    rec_x = np.empty((k, n))
    rec_v = np.empty((k, n))
    rec_s = np.empty((k, n))
    rec_mode = np.empty((k, n), np.int8)
    rec_led = np.empty((k, 4))
    vmax = v.copy()
    tvmax = np.zeros(n)
    dmax = np.zeros(n - 1)
    tdmax = np.zeros(n - 1)
    work_sphere = np.zeros(n)
    first_slip = np.full(n, -1.0)
    cap = int(max_events)
    ev_t = np.empty(cap)
    ev_i = np.empty(cap, np.int32)
    ev_from = np.empty(cap, np.int8)
    ev_to = np.empty(cap, np.int8)
    nev, max_res, work = cd_loop(
        x, v, s, p, float(dt), nsteps, rec_steps, rec_x, rec_v, rec_s, rec_mode, rec_led,
        vmax, tvmax, dmax, tdmax, mode, work_sphere, first_slip, ev_t, ev_i, ev_from, ev_to,
        int(ledger_every),
    )
    notes = []
    if nev > cap:
        notes.append(f"event log truncated: {nev} switches, {cap} kept (raise max_events)")
    kept = min(nev, cap)
    events = event_log(ev_t[:kept], ev_i[:kept], ev_from[:kept], ev_to[:kept])
    energy = energy_series(rec_led, chain.energy_in)
    first_slip[first_slip < 0] = np.nan
    stats = SolverStats(
        method="central_difference", steps=nsteps, rhs_evals=nsteps + 1, jac_evals=0,
        events=int(nev), restarts=0, wall_time=time.perf_counter() - t0,
        settings={"dt": float(dt), "ledger_every": int(ledger_every)},
    )
    return Result(
        chain=chain, t_end=nsteps * dt, t=rec_steps * dt, x=rec_x, v=rec_v, s=rec_s,
        mode=rec_mode, energy=energy, energy_residual=float(max_res), friction_work=float(work),
        friction_work_sphere=work_sphere, peak_velocity=vmax, peak_time=tvmax, max_overlap=dmax,
        max_overlap_time=tdmax, first_slip_time=first_slip, events=events, stats=stats,
        notes=notes,
    )
