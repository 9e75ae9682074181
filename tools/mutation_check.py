"""Mutation check: one small bug at a time, in a copy of the package, against the tests meant to catch it.

Each mutation replaces one exact text of a source file; the copy (package
and tests, no compile cache) runs the named test files with ``-x``.  A
mutation is CAUGHT when they fail, SURVIVED when they pass; a survivor is a
missing test or an equivalent mutation (say which).  Each run compiles the
kernels afresh (about 1-2 min).

    python tools/mutation_check.py [ID ...]      # all, or the ones named

The list is that of issue 16 (the heterogeneous paths, the store, the
damping step, the constructors, the sweep's records, the defaults).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
H = "tests/test_heterogeneous.py"
S = "tests/test_silent_answers.py"
D = "tests/test_damping.py"

M = [
 ("reff_sum4", "chainode/chain.py", "r_eff = r[:-1] * r[1:] / (r[:-1] + r[1:])", "r_eff = (r[:-1] + r[1:]) / 4", H),
 ("reff_r1half", "chainode/chain.py", "r_eff = r[:-1] * r[1:] / (r[:-1] + r[1:])", "r_eff = r[:-1] / 2", H),
 ("theta_same_side", "chainode/chain.py", "np.sqrt(r_eff) / (th[:-1] + th[1:])", "np.sqrt(r_eff) / (th[:-1] + th[:-1])", H),
 ("theta_nu", "chainode/chain.py", "3.0 * (1.0 - np.asarray(poisson_ratio) ** 2)", "3.0 * (1.0 - np.asarray(poisson_ratio))", H),
 ("tapered_shift", "chainode/chain.py", "radius * q ** np.arange(n)", "radius * q ** np.arange(1, n + 1)", H),
 ("dimer_second", "chainode/chain.py", "value = [value[i % 2] for i in range(n)]", "value = [value[(i + 1) % 2] for i in range(n)]", H),
 ("centres_2r", "chainode/chain.py", "np.cumsum(r[:-1] + r[1:])", "np.cumsum(2 * r[1:])", H),
 ("mass_r2", "chainode/chain.py", "* self.values(\"radius\") ** 3)", "* self.values(\"radius\") ** 2 * 9e-3)", H),
 ("key_int", "chainode/store.py", "return float(i) if abs(i) <= 2**53 else f\"int:{i}\"", "return i", S),
 ("key_array_head", "chainode/store.py", "return [canonical(v) for v in obj.tolist()]", "return [canonical(v) for v in obj.tolist()[:1000]]", S),
 ("store_no_checksum", "chainode/store.py", "if rec.get(\"checksum\") != digest(body):", "if False:", S),
 ("sweep_no_case_check", "chainode/sweep/__init__.py", "if rec is not None and canonical(rec.get(\"case\")) != canonical(cases[i]):", "if False:", S),
 ("damp_one_pass", "chainode/_leapfrog.py", "DAMP_PASSES = 2", "DAMP_PASSES = 1", D),
 ("damp_work_rect", "chainode/_leapfrog.py", "dwork += 0.5 * dt * (p_damp + pd)", "dwork += dt * pd", D + " tests/test_known_results.py"),
 ("damp_coef", "chainode/physics.py", "return max(1.5 * a * k * math.sqrt(d) * dd, -fe)", "return max(1.0 * a * k * math.sqrt(d) * dd, -fe)", D),
 ("damp_no_clip", "chainode/physics.py", "return max(1.5 * a * k * math.sqrt(d) * dd, -fe)", "return 1.5 * a * k * math.sqrt(d) * dd", D),
 ("stab_damping_small", "chainode/central.py", "w2, c = f * w2_spring + w2_wall, damping * f * w2_spring", "w2, c = f * w2_spring + w2_wall, 0.01 * damping * f * w2_spring", S),
 ("hertz_exp", "chainode/physics.py", "return k * d * sq, 0.4 * k * (d * d * sq)", "return k * d * sq * 1.001, 0.4 * k * (d * d * sq)", H),
 ("striker_kn", "chainode/chain.py", "if kw[\"kn\"] is None and name in PAPER_MATERIALS:", "if False:", S),
 ("tapered_kn", "chainode/chain.py", "is continuous in ``q`` and ``radius`` through ``q = 1`` (where\n        ``Chain()`` has the paper's rounded Kn, 0.48 % below the formula).\n        \"\"\"\n        n = _check_n(n)\n        params.setdefault(\"kn\", \"hertz\")", "is continuous in ``q`` and ``radius`` through ``q = 1`` (where\n        ``Chain()`` has the paper's rounded Kn, 0.48 % below the formula).\n        \"\"\"\n        n = _check_n(n)", S),
 ("teval_noclip", "chainode/simulate.py", "    if t_eval[-1] > t_end:  # a rounding", "    if False:  # a rounding", S),
 ("slice_unsorted", "chainode/recording.py", "return np.unique(np.arange(n, dtype=np.int64)[record])", "return np.arange(n, dtype=np.int64)[record]", S),
]
# issue 16, second round
M2 = [
 ("resize_rhs_zero", "chainode/cvode.py", "            rhs(yh[r], par, sp, hs, fh[r])\n", "            rhs(yh[r], par, sp, hs, fh[r])\n            fh[r, 2 * k_old:] = 0.0\n", "tests/test_window.py tests/test_engine.py"),
 ("zeno_10x", "chainode/options.py", "zeno_window=self.zeno_window or 1e-6 * chain.contact_time", "zeno_window=self.zeno_window or 1e-5 * chain.contact_time", "tests/test_events.py"),
 ("restart_default_back", "chainode/options.py", 'OptionField("restart", "always", choice("always", "stick_to_slip"),', 'OptionField("restart", "stick_to_slip", choice("always", "stick_to_slip"),', "tests/test_defaults.py"),
 ("netcdf_no_shape_check", "chainode/netcdf.py", "        if ds[k].shape != (n,):\n", "        if False:\n", "tests/test_lost_runs.py"),
 ("damped_limit_ignored", "chainode/central.py", "    if damping > 0.0:\n        from ._leapfrog", "    if False:\n        from ._leapfrog", "tests/test_silent_answers.py"),
]
M3 = [
 ("pool_crash_raises", "chainode/_pool.py", "                out = on_crash(items[i], msg)\n", "                raise WorkerDied(msg) from None\n", "tests/test_lost_runs.py"),
]


MUTATIONS = M + M2 + M3


def main(argv):
    """Run the mutations named in ``argv`` (all when empty); one line per mutation."""
    only = set(argv)
    for mid, path, old, new, tests in MUTATIONS:
        if only and mid not in only:
            continue
        with tempfile.TemporaryDirectory(prefix=f"mut-{mid}-") as d:
            for part in ("chainode", "tests"):
                shutil.copytree(os.path.join(ROOT, part), os.path.join(d, part),
                                ignore=shutil.ignore_patterns("__pycache__"))
            target = os.path.join(d, path)
            with open(target) as fh:
                text = fh.read()
            if text.count(old) != 1:
                print(f"{mid}: PATTERN found {text.count(old)} times (the source moved on)")
                continue
            with open(target, "w") as fh:
                fh.write(text.replace(old, new))
            t0 = time.time()
            r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p",
                                "no:cacheprovider", *tests.split()], cwd=d,
                               env=dict(os.environ, PYTHONPATH=d), capture_output=True,
                               text=True)
            last = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-200:]
            verdict = "CAUGHT" if r.returncode else "SURVIVED"
            print(f"{mid}: {verdict} ({last}) {time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
