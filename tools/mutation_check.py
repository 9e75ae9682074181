"""Mutation check: small realistic bugs, one at a time, each in a scratch copy.

Each mutation is applied to a fresh copy of the repository (``git archive
HEAD``), with a fresh numba cache, and the tests named beside it are run
(``pytest -x -q``).  A mutation is *caught* when they fail.  Prints one line
per mutation and a summary; exits 1 if any mutation survives.

    python tools/mutation_check.py [--jobs 2] [--only NAME ...]

Run from the repository root; it takes a few minutes (every copy compiles
the kernels afresh).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PHYS = "tests/test_reference_values.py"
INDEP = "tests/test_engine.py::test_both_integrators_against_an_independent_model"

# name: (file, old text, new text, tests)
MUTATIONS = {
    "one wall instead of two (both integrators)": (
        "chainode/physics.py", 'r["wall_k"] = 2.0 * chain.k_t', 'r["wall_k"] = chain.k_t',
        [PHYS, INDEP]),
    "Coulomb force of one wall": (
        "chainode/physics.py", 'r["wall_f"] = 2.0 * chain.mu', 'r["wall_f"] = 1.0 * chain.mu',
        [PHYS, INDEP]),
    "Hertz exponent 1 instead of 1.5 in the force": (
        "chainode/physics.py", "return k * d * sq, 0.4", "return k * d, 0.4", [PHYS, INDEP]),
    "Hertz energy 1/2 instead of 2/5": (
        "chainode/physics.py", "0.4 * k * (d * d * sq)", "0.5 * k * (d * d * sq)",
        ["tests/test_frictionless.py", PHYS]),
    "stick limit without the ulp floor": (
        "chainode/physics.py", "GUARD_ULPS = 2.0", "GUARD_ULPS = 0.0",
        ["tests/test_engine.py::test_any_small_wall_force_runs"]),
    "CD: stick -> slip time not interpolated": (
        "chainode/_leapfrog.py", "return t - dt + (new * smax - s) / dx * dt", "return t - dt",
        [PHYS]),
    "CD: slip -> stick time not interpolated": (
        "chainode/_leapfrog.py", "return t - dt + 0.5 * dt * v_old / (v_old - v_half)",
        "return t - dt", [PHYS]),
    "CVODE: re-stick anchor on the wrong side": (
        "chainode/_hybrid.py", "hs.anchor[i] = x - m * par.s_max  #",
        "hs.anchor[i] = x + m * par.s_max  #", [PHYS]),
    "Jacobian: wall stiffness with the wrong sign": (
        "chainode/_hybrid.py", "jj[2 * i + 1, 2 * i] -= wall_stiffness",
        "jj[2 * i + 1, 2 * i] += wall_stiffness", ["tests/test_engine.py -k jacobian"]),
    "peaks: velocity maxima on a non-strict sign change": (
        "chainode/_observer.py", "if prev.a[i] > 0.0 and pend.a[i] < 0.0 and h > 0.0:",
        "if prev.a[i] > 0.0 and pend.a[i] <= 0.0 and h > 0.0:", ["tests/test_tracking.py"]),
    "depth numbered from 0": (
        "chainode/result.py", "return int(idx[-1] + 1) if idx.size else 0",
        "return int(idx[-1]) if idx.size else 0", ["tests/test_analysis.py"]),
    "wave speed over one sphere too many": (
        "chainode/result.py", "2.0 * self.chain.radius * (last - first) / dt",
        "2.0 * self.chain.radius * (last - first + 1) / dt", ["tests/test_analysis.py"]),
    "power-law fit: prefactor from log10": (
        "chainode/analysis.py", '"prefactor": float(math.exp(coef[1]))',
        '"prefactor": float(10 ** coef[1])', ["tests/test_analysis.py"]),
    "main wave: no amplitude criterion": (
        "chainode/analysis.py", "        if v[i] < floor_v:\n", "        if v[i] < 0.0:\n",
        ["tests/test_analysis.py"]),
    "study cache: checksum ignored": (
        "chainode/study/_runner.py", 'ok = str(z["__checksum__"]) == _checksum(arrays)',
        "ok = True", ["tests/test_studies.py -k cache"]),
    "compile cache keyed on a constant": (
        "chainode/_compile.py", "        return SOURCE_HASH\n", '        return "stale"\n',
        ["tests/test_compile_cache.py"]),
    "rtol range not checked": (
        "chainode/options.py", "    if not 1e-14 <= v <= 1e-2:", "    if False:",
        ["tests/test_inputs.py"]),
    "capi-only options silently accepted by sksundae": (
        "chainode/options.py", "            if given:\n", "            if False:\n",
        ["tests/test_engine.py -k capi_only"]),
}


def run_one(name):
    """Apply mutation ``name`` in a scratch copy and run its tests: (name, verdict, s)."""
    path, old, new, tests = MUTATIONS[name]
    tmp = tempfile.mkdtemp(prefix="chainode-mut-")
    try:
        tar = subprocess.run(["git", "-C", ROOT, "archive", "HEAD"], check=True,
                             capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=tar, check=True)
        f = os.path.join(tmp, path)
        text = open(f).read()
        if text.count(old) != 1:
            return name, "not applied (text not found once)", 0.0
        with open(f, "w") as fh:
            fh.write(text.replace(old, new))
        env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(tmp, ".numba"),
               "PYTHONPATH": tmp}
        args = []
        for t in tests:
            args += t.split()
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                            *args], cwd=tmp, env=env, capture_output=True, text=True,
                           timeout=1800)
        verdict = "caught" if p.returncode != 0 else "SURVIVED"
        return name, verdict, time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main():
    """Run the mutations (two at a time) and print the verdicts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None)
    a = ap.parse_args()
    names = a.only or list(MUTATIONS)
    with ThreadPoolExecutor(a.jobs) as ex:
        results = list(ex.map(run_one, names))
    for name, verdict, dt in results:
        print(f"{verdict:8s} {dt:6.0f} s  {name}", flush=True)
    caught = sum(v == "caught" for _, v, _ in results)
    print(f"{caught} of {len(results)} mutations caught")
    return 0 if caught == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
