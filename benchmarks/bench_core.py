"""Core benchmark: CVODE and central difference on N = 80, mu = 0.3, F_y = 4 N, 3 ms.

Prints the median wall time over interleaved repeats (the machines are shared
and noisy), each as a ratio to the central-difference run at dt = 2e-8 measured
in the same run, with the energy residual and the dissipated fraction; then
the accuracy issue's must-reach: the cost of an energy residual of at most
1e-9 with each integrator (the central difference at dt = 3 ms / 1.56e6 = 1.923e-9, CVODE with
its default corrector at rtol 1.5e-11 and with the loose one at rtol 1e-10), the
central difference also without its window (every sphere at every step, as in 0.2.0).

    python benchmarks/bench_core.py [--repeats 7] [--backend capi|sksundae] [--ablation]

``--ablation`` also times CVODE at rtol 1.5e-11 with each speed measure of
0.2.0 switched off in turn (the library's vector kernels, peak samples at every
step end), as ratios to the default in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import chainode as cn

CHAIN = cn.Chain(n=80, mu=0.3, normal_force=4.0)
T_END = 3e-3
T_EVAL = np.linspace(0.0, T_END, 31)
# a whole number of steps in T_END (the central difference stops at the nearest
# whole step); its energy residual is just below 1e-9
CD_DT = T_END / 1_560_000


def configs(backend):
    out = [(f"cvode rtol={r:g}", dict(rtol=r, backend=backend)) for r in (1e-6, 1e-8, 1e-10)]
    out += [(f"central_difference dt={dt:g}", dict(method="central_difference", dt=dt))
            for dt in (1e-7, 2e-8, 5e-9)]
    out += [("cvode rtol=1.5e-11", dict(rtol=1.5e-11, backend=backend)),
            ("cvode rtol=1e-10 coef=0.8", dict(rtol=1e-10, nonlin_conv_coef=0.8, backend=backend)),
            (f"central_difference dt={CD_DT:.4g}", dict(method="central_difference", dt=CD_DT)),
            ("central_difference no window", dict(method="central_difference", dt=CD_DT,
                                                  window=False))]
    return out


def run(opts):
    opts = dict(opts)
    method = opts.pop("method", "cvode")
    if opts.get("backend") is None:
        opts.pop("backend", None)
    t0 = time.perf_counter()
    r = cn.simulate(CHAIN, T_END, method, t_eval=T_EVAL, **opts)
    return time.perf_counter() - t0, r


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--backend", default=None, choices=[None, "capi", "sksundae"])
    ap.add_argument("--ablation", action="store_true")
    a = ap.parse_args()
    cfg = configs(a.backend)
    for _, o in cfg:  # compile and warm up
        run(o)
    times = {name: [] for name, _ in cfg}
    last = {}
    for _ in range(a.repeats):
        for name, o in cfg:
            dt, r = run(o)
            times[name].append(dt)
            last[name] = r
    ref = statistics.median(times["central_difference dt=2e-08"])
    print(f"case: N={CHAIN.n}, mu={CHAIN.mu}, F_y={CHAIN.normal_force} N, t_end={T_END * 1e3:g} ms;"
          f" median of {a.repeats} interleaved repeats")
    print(f"{'run':32s} {'time (s)':>9s} {'ratio':>7s} {'residual':>9s} {'dissipated':>12s}"
          f" {'steps':>8s} {'rhs':>8s} {'restarts':>8s}")
    for name, _ in cfg:
        r = last[name]
        t = statistics.median(times[name])
        print(f"{name:32s} {t:9.4f} {t / ref:7.2f} {r.energy_residual:9.2e} "
              f"{r.dissipated_fraction:12.9f} {r.stats.steps:8d} {r.stats.rhs_evals:8d} "
              f"{r.stats.restarts:8d}")
    cd = last["central_difference dt=2e-08"]
    print(f"central difference: {ref / (cd.stats.steps * CHAIN.n) * 1e9:.1f} ns per sphere per "
          f"step (recording, ledger and peak tracking included)")
    r = last["cvode rtol=1e-10"]
    print(f"cvode rtol=1e-10 backend: {r.stats.settings['backend']}; ratio to CD dt=2e-8: "
          f"{statistics.median(times['cvode rtol=1e-10']) / ref:.2f}")
    cd_name = f"central_difference dt={CD_DT:.4g}"
    cd9 = statistics.median(times[cd_name])
    print(f"must-reach (energy residual <= 1e-9): central difference dt={CD_DT:.4g} "
          f"{cd9:.3f} s (residual {last[cd_name].energy_residual:.2e})")
    cd9_full = statistics.median(times["central_difference no window"])
    for name in ("cvode rtol=1.5e-11", "cvode rtol=1e-10 coef=0.8"):
        t = statistics.median(times[name])
        print(f"  {name}: {t:.4f} s, residual {last[name].energy_residual:.2e}: "
              f"central difference / CVODE = {cd9 / t:.1f} ({cd9_full / t:.1f} against the "
              "central difference without its window, 0.2.0's)")
    if a.ablation:
        ablation(a.repeats)


def ablation(repeats):
    cfg = {"default": {}, "vector_ops=sundials": {"vector_ops": "sundials"},
           "sample every step": {"sample_dt": 0.0},
           "both": {"vector_ops": "sundials", "sample_dt": 0.0}}
    for o in cfg.values():
        cn.simulate(CHAIN, T_END, t_eval=T_EVAL, rtol=1.5e-11, **o)
    times = {k: [] for k in cfg}
    for _ in range(repeats):
        for k, o in cfg.items():
            t0 = time.perf_counter()
            cn.simulate(CHAIN, T_END, t_eval=T_EVAL, rtol=1.5e-11, **o)
            times[k].append(time.perf_counter() - t0)
    base = statistics.median(times["default"])
    print(f"ablation, cvode rtol=1.5e-11 (median of {repeats}):")
    for k in cfg:
        t = statistics.median(times[k])
        print(f"  {k:22s} {t:.4f} s  {t / base:.2f}x the default")


if __name__ == "__main__":
    main()
