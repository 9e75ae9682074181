"""A/B benchmark: this checkout against another git revision, interleaved in one process.

The other revision's ``chainode/`` is extracted (``git archive``) into a
temporary directory as the package ``chainode_base``; each side runs in a
worker process of its own, and every configuration is timed alternately
(A, B, A, B, ...): machine noise hits both alike.  Prints medians and the
ratio this / base.

    python benchmarks/bench_ab.py [--base d5ca8b1] [--repeats 9] [--only TEXT] [--normal-force 4]

One worker per side, not both packages in one process: the two copies then
share the SUNDIALS library of the wheel, and CVODE runs came out skewed (this
checkout against 61057b4: 0.66..0.94 in one process, where separate
processes measured 1.02..1.17).
``--same-process`` keeps the old way, for comparison.

The configurations are those of ``bench_core.py`` (N = 80, mu = 0.3,
F_y = 4 N, 3 ms, 31 output frames).
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CONFIGS = {
    "cvode rtol=1e-5": dict(rtol=1e-5),
    "cvode rtol=1e-6": dict(rtol=1e-6),
    "cvode rtol=1e-8": dict(rtol=1e-8),
    "cvode rtol=1e-10": dict(rtol=1e-10),
    "cvode rtol=1.5e-11": dict(rtol=1.5e-11),
    "cvode rtol=1e-10 coef=0.8": dict(rtol=1e-10, nonlin_conv_coef=0.8),
    "central_difference dt=2e-8": dict(method="central_difference", dt=2e-8),
    "central_difference dt=1.923e-9": dict(method="central_difference", dt=3e-3 / 1_560_000),
}


def extract(rev: str) -> str:
    """``chainode/`` of ``rev`` as the package ``chainode_base`` in a temporary directory."""
    tmp = tempfile.mkdtemp(prefix="chainode-ab-")
    tar = subprocess.run(["git", "-C", ROOT, "archive", rev, "chainode"], check=True,
                         capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", tmp], input=tar, check=True)
    os.rename(os.path.join(tmp, "chainode"), os.path.join(tmp, "chainode_base"))
    return tmp


def timed(mod, opts, t_eval, normal_force=4.0):
    o = dict(opts)
    method = o.pop("method", "cvode")
    chain = mod.Chain(n=80, mu=0.3, normal_force=normal_force)
    t0 = time.perf_counter()
    mod.simulate(chain, 3e-3, method, t_eval=t_eval, **o)
    return time.perf_counter() - t0


WORKER = """
import importlib, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
mod = importlib.import_module(sys.argv[2])
sys.path.insert(0, sys.argv[3])
from bench_ab import CONFIGS, timed
te = np.linspace(0.0, 3e-3, 31)
fy = float(sys.argv[4])
for line in sys.stdin:
    print(repr(timed(mod, CONFIGS[line.strip()], te, fy)), flush=True)
"""


class Worker:
    """A process that times configurations of one package on request."""

    def __init__(self, path, package, normal_force):
        # without compile-ahead helpers: up to ae3c2e5 a helper imported the package
        # by the name "chainode", not the base's "chainode_base", failed, and the
        # base's every run started one again (0.7 s of waiting per run)
        env = {**os.environ, "CHAINODE_COMPILE_AHEAD": "0"}
        self.p = subprocess.Popen([sys.executable, "-c", WORKER, path, package, HERE,
                                   repr(normal_force)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                  env=env)

    def time(self, name):
        self.p.stdin.write(name + "\n")
        self.p.stdin.flush()
        return float(self.p.stdout.readline())

    def close(self):
        self.p.stdin.close()
        self.p.wait()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="d5ca8b1", help="git revision to compare against")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--only", default="", help="run only the configurations containing this")
    ap.add_argument("--normal-force", type=float, default=4.0, help="F_y of the chain (N)")
    ap.add_argument("--same-process", action="store_true",
                    help="both packages in this process (see the module docstring)")
    a = ap.parse_args()
    base_dir = extract(a.base)
    if a.same_process:
        sys.path.insert(0, base_dir)
        sys.path.insert(0, ROOT)
        new = importlib.import_module("chainode")
        base = importlib.import_module("chainode_base")
        te = np.linspace(0.0, 3e-3, 31)
        run_new = lambda name: timed(new, CONFIGS[name], te, a.normal_force)  # noqa: E731
        run_base = lambda name: timed(base, CONFIGS[name], te, a.normal_force)  # noqa: E731
        workers = []
    else:
        workers = [Worker(ROOT, "chainode", a.normal_force),
                   Worker(base_dir, "chainode_base", a.normal_force)]
        run_new, run_base = workers[0].time, workers[1].time
    where = "one process" if a.same_process else "one worker process each"
    print(f"this checkout vs {a.base}, F_y {a.normal_force:g} N: medians of {a.repeats} "
          f"interleaved repeats ({where}); 'fastest': the ratio of each side's fastest run "
          "(machine noise only slows a run down: on a busy host it is the steadier one)")
    print(f"{'run':32s} {'this (ms)':>10s} {'base (ms)':>10s} {'ratio':>7s} {'fastest':>8s}")
    for name in (k for k in CONFIGS if a.only in k):
        run_new(name), run_base(name)  # compile / warm up
        ta, tb = [], []
        for k in range(a.repeats):  # (A B, B A, ...: neither side always runs first)
            for run, out in ((run_new, ta), (run_base, tb))[::1 if k % 2 == 0 else -1]:
                out.append(run(name))
        ma, mb = statistics.median(ta), statistics.median(tb)
        print(f"{name:32s} {1e3 * ma:10.1f} {1e3 * mb:10.1f} {ma / mb:7.3f}"
              f" {min(ta) / min(tb):8.3f}", flush=True)
    for w in workers:
        w.close()


if __name__ == "__main__":
    main()
