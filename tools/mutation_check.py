"""Mutation check: small realistic bugs, one at a time, each in a scratch copy.

Each mutation is applied to a fresh copy of the repository (``git archive
HEAD``), with a fresh numba cache, and the tests named beside it are run
(``pytest -x -q``).  A mutation is *caught* when they fail.  Prints one line
per mutation and a summary; exits 1 if any mutation survives.

    python tools/mutation_check.py [--jobs 2] [--only NAME ...]

Run from the repository root; it takes a few minutes (every copy compiles
the kernels afresh).  Left out as equivalent (checked bit for bit): the
joining spheres' right-hand sides zeroed in a window resize (they are at
rest and touch nothing at every stored time); the ring of step ends not
emptied at a restart inside the loop (that restart follows only a rebuild
with too little history, which the paper's cases at F_y 4 and 8 N, rtol
1e-6 .. 1e-10, never meet; and the older step ends are points of the same
motion, as valid for the next rebuild).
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
        "chainode/study/_runner.py", 'ok = str(z["__checksum__"]) == _checksum(arrays, text)',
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
    # issue 16: the heterogeneous paths, the store, the damping step, the defaults
    'Kn: R_eff = (R1 + R2) / 4': (
        'chainode/chain.py', 'r_eff = r[:-1] * r[1:] / (r[:-1] + r[1:])',
        'r_eff = (r[:-1] + r[1:]) / 4', ['tests/test_heterogeneous.py']),
    'Kn: R_eff = R1 / 2': (
        'chainode/chain.py', 'r_eff = r[:-1] * r[1:] / (r[:-1] + r[1:])',
        'r_eff = r[:-1] / 2', ['tests/test_heterogeneous.py']),
    "Kn: sphere i's material on both sides": (
        'chainode/chain.py', 'np.sqrt(r_eff) / (th[:-1] + th[1:])',
        'np.sqrt(r_eff) / (th[:-1] + th[:-1])', ['tests/test_heterogeneous.py']),
    'theta without nu squared': (
        'chainode/chain.py', '3.0 * (1.0 - np.asarray(poisson_ratio) ** 2)',
        '3.0 * (1.0 - np.asarray(poisson_ratio))', ['tests/test_heterogeneous.py']),
    'tapered radii shifted by one': (
        'chainode/chain.py', 'radius * q ** np.arange(n)',
        'radius * q ** np.arange(1, n + 1)', ['tests/test_heterogeneous.py']),
    'dimer starts on the second kind': (
        'chainode/chain.py', 'value = [value[i % 2] for i in range(n)]',
        'value = [value[(i + 1) % 2] for i in range(n)]', ['tests/test_heterogeneous.py']),
    'centres spaced 2 R_(i+1)': (
        'chainode/chain.py', 'np.cumsum(r[:-1] + r[1:])',
        'np.cumsum(2 * r[1:])', ['tests/test_heterogeneous.py']),
    'mass from R^2': (
        'chainode/chain.py', '* self.values("radius") ** 3)',
        '* self.values("radius") ** 2 * 9e-3)', ['tests/test_heterogeneous.py']),
    'store key: 1 and 1.0 differ': (
        'chainode/store.py', 'return float(i) if abs(i) <= 2**53 else f"int:{i}"',
        'return i', ['tests/test_silent_answers.py']),
    'store key: first 1000 values only': (
        'chainode/store.py', 'return [canonical(v) for v in obj.tolist()]',
        'return [canonical(v) for v in obj.tolist()[:1000]]', ['tests/test_silent_answers.py']),
    'store: record checksum ignored': (
        'chainode/store.py', 'if rec.get("checksum") != digest(body):',
        'if False:', ['tests/test_silent_answers.py']),
    "sweep: record's case not checked": (
        'chainode/sweep/__init__.py', 'if rec is not None and canonical(rec.get("case")) != canonical(cases[i]):',
        'if False:', ['tests/test_silent_answers.py']),
    'CD damping: one fixed-point pass': (
        'chainode/_leapfrog.py', 'DAMP_PASSES = 2',
        'DAMP_PASSES = 1', ['tests/test_damping.py']),
    'CD damping work by the rectangle rule': (
        'chainode/_leapfrog.py', 'dwork += 0.5 * dt * (p_damp + pd)',
        'dwork += dt * pd', ['tests/test_damping.py', 'tests/test_known_results.py']),
    'damping coefficient 1 instead of 1.5': (
        'chainode/physics.py', 'return max(1.5 * a * k * math.sqrt(d) * dd, -fe)',
        'return max(1.0 * a * k * math.sqrt(d) * dd, -fe)', ['tests/test_damping.py']),
    'damping force not clipped': (
        'chainode/physics.py', 'return max(1.5 * a * k * math.sqrt(d) * dd, -fe)',
        'return 1.5 * a * k * math.sqrt(d) * dd', ['tests/test_damping.py']),
    'stability limit: damping 100x too small': (
        'chainode/central.py', 'w2, c = f * w2_spring + w2_wall, damping * f * w2_spring',
        'w2, c = f * w2_spring + w2_wall, 0.01 * damping * f * w2_spring', ['tests/test_silent_answers.py']),
    'Hertz force 0.1 % too large': (
        'chainode/physics.py', 'return k * d * sq, 0.4 * k * (d * d * sq)',
        'return k * d * sq * 1.001, 0.4 * k * (d * d * sq)', ['tests/test_heterogeneous.py']),
    "with_striker keeps the paper's Kn": (
        'chainode/chain.py', 'if kw["kn"] is None and name in PAPER_MATERIALS:',
        'if False:', ['tests/test_silent_answers.py']),
    "tapered keeps the paper's Kn": (
        'chainode/chain.py', 'is continuous in ``q`` and ``radius`` through ``q = 1`` (where\n        ``Chain()`` has the paper\'s rounded Kn, 0.48 % below the formula).\n        """\n        n = _check_n(n)\n        params.setdefault("kn", "hertz")',
        'is continuous in ``q`` and ``radius`` through ``q = 1`` (where\n        ``Chain()`` has the paper\'s rounded Kn, 0.48 % below the formula).\n        """\n        n = _check_n(n)', ['tests/test_silent_answers.py']),
    't_eval past t_end not clipped': (
        'chainode/simulate.py', '    if t_eval[-1] > t_end:  # a rounding',
        '    if False:  # a rounding', ['tests/test_silent_answers.py']),
    'record= slice left unsorted': (
        'chainode/recording.py', 'return np.unique(np.arange(n, dtype=np.int64)[record])',
        'return np.arange(n, dtype=np.int64)[record]', ['tests/test_silent_answers.py']),
    'default Zeno window 10x': (
        'chainode/options.py', 'zeno_window=self.zeno_window or 1e-6 * chain.contact_time',
        'zeno_window=self.zeno_window or 1e-5 * chain.contact_time', ['tests/test_events.py']),
    'default restart back to stick_to_slip': (
        'chainode/options.py', 'OptionField("restart", "rebuild", choice(',
        'OptionField("restart", "stick_to_slip", choice(', ['tests/test_defaults.py']),
    'rebuild: history from the step end before the root (not the root)': (
        'chainode/_cvode_loop.py', '            th[0] = t\n            yv[:] = ya\n',
        '            th[0] = hist.t[head]\n            yv[:] = hist.y[head, :n]\n',
        ['tests/test_defaults.py']),
    'rebuild: history rows oldest first': (
        'chainode/_cvode_loop.py', 'r = (head - (j - 1 + skip) + size) % size',
        'r = (head - (need - 1 - j + skip) + size) % size', ['tests/test_defaults.py']),
    'rebuild: one step end fewer than the order needs': (
        'chainode/_cvode_loop.py', '    need = q + 1  # CVODE asks',
        '    need = q  # CVODE asks', ['tests/test_defaults.py']),
    'load: arrays not checked against n': (
        'chainode/netcdf.py', '        if ds[k].shape != (n,):\n',
        '        if False:\n', ['tests/test_lost_runs.py']),
    'stability limit ignores damping': (
        'chainode/central.py', '    if damping > 0.0:\n        from ._leapfrog',
        '    if False:\n        from ._leapfrog', ['tests/test_silent_answers.py']),
    'killed worker aborts the sweep': (
        'chainode/_pool.py', '                out = on_crash(items[i], msg)\n',
        '                raise WorkerDied(msg) from None\n', ['tests/test_lost_runs.py']),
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
