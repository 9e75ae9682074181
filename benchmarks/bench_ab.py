"""A/B benchmark: this checkout against another git revision, interleaved in one process.

The other revision's ``chainode/`` is extracted (``git archive``) into a
temporary directory as the package ``chainode_base``, so both are imported
side by side and every configuration is timed alternately (A, B, A, B, ...):
machine noise hits both alike.  Prints medians and the ratio this / base.

    python benchmarks/bench_ab.py [--base d5ca8b1] [--repeats 9]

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


def timed(mod, opts, t_eval):
    o = dict(opts)
    method = o.pop("method", "cvode")
    chain = mod.Chain(n=80, mu=0.3, normal_force=4.0)
    t0 = time.perf_counter()
    mod.simulate(chain, 3e-3, method, t_eval=t_eval, **o)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="d5ca8b1", help="git revision to compare against")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--only", default="", help="run only the configurations containing this")
    a = ap.parse_args()
    sys.path.insert(0, extract(a.base))
    sys.path.insert(0, ROOT)
    new = importlib.import_module("chainode")
    base = importlib.import_module("chainode_base")
    te = np.linspace(0.0, 3e-3, 31)
    print(f"this checkout vs {a.base}: medians of {a.repeats} interleaved repeats")
    print(f"{'run':32s} {'this (ms)':>10s} {'base (ms)':>10s} {'ratio':>7s}")
    for name, opts in ((k, v) for k, v in CONFIGS.items() if a.only in k):
        timed(new, opts, te), timed(base, opts, te)  # compile / warm up
        ta, tb = [], []
        for _ in range(a.repeats):
            ta.append(timed(new, opts, te))
            tb.append(timed(base, opts, te))
        ma, mb = statistics.median(ta), statistics.median(tb)
        print(f"{name:32s} {1e3 * ma:10.1f} {1e3 * mb:10.1f} {ma / mb:7.3f}", flush=True)


if __name__ == "__main__":
    main()
