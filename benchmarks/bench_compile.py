"""First-compile cost: CPU seconds to compile each kind of chain with an empty cache.

Each repeat runs a fresh process per side with an empty ``NUMBA_CACHE_DIR``
and compiling ahead off (``CHAINODE_COMPILE_AHEAD=0``: all of it in one
process, so its CPU time is the whole compile), and times the first run
of each kind in turn (a CVODE run, then the central difference, of a
12-sphere chain over 50 us: the run itself takes milliseconds).  With
``--base REV`` the same in the ``chainode/`` of that revision (``git
archive``), the two sides alternating: machine noise hits both alike.

    python benchmarks/bench_compile.py [--base REV] [--repeats 3] [--kinds uniform,general]

Kinds: ``uniform`` (the paper's chain), ``general`` (a dimer: per-sphere
arrays), ``thornton`` (elastoplastic contacts), ``md`` (Mindlin-Deresiewicz
walls).  Each kind compiles its own CVODE loop and central difference; a
kind after the first shares only the few kernels whose types do not
depend on it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

CHAINS = {
    "uniform": "cn.Chain(n=12, mu=0.3, normal_force=4.0)",
    "general": "cn.Chain.dimer(n=12, mu=0.3, normal_force=4.0)",
    "thornton": "cn.Chain(n=12, contact='thornton', yield_pressure=1e9)",
    "md": "cn.Chain(n=12, wall_friction='mindlin_deresiewicz')",
}

WORKER = """
import json, sys, time
import chainode as cn
out = {}
for kind, chain in json.loads(sys.argv[1]):
    c = eval(chain)
    for method in ("cvode", "central_difference"):
        t0 = time.process_time()
        cn.simulate(c, 5e-5, method)
        out[f"{method} {kind}"] = time.process_time() - t0
print(json.dumps(out))
"""


def extract(rev: str) -> str:
    """A temporary directory holding ``chainode/`` of ``rev``."""
    tmp = tempfile.mkdtemp(prefix="chainode-compile-")
    tar = subprocess.run(["git", "-C", ROOT, "archive", rev, "chainode"], check=True,
                         capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", tmp], input=tar, check=True)
    return tmp


def one(path: str, kinds) -> dict:
    """CPU seconds of each first run, in a fresh process with an empty cache."""
    cache = tempfile.mkdtemp(prefix="chainode-compile-cache-")
    try:
        env = {**os.environ, "PYTHONPATH": path, "NUMBA_CACHE_DIR": cache,
               "CHAINODE_COMPILE_AHEAD": "0"}
        arg = json.dumps([(k, CHAINS[k]) for k in kinds])
        out = subprocess.run([sys.executable, "-c", WORKER, arg], capture_output=True,
                             text=True, env=env, cwd=tempfile.gettempdir(), check=True)
        return json.loads(out.stdout)
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", help="git revision to compare against")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kinds", default="uniform,general",
                    help=f"comma-separated, of {', '.join(CHAINS)}")
    a = ap.parse_args()
    kinds = a.kinds.split(",")
    unknown = set(kinds) - set(CHAINS)
    if unknown:
        ap.error(f"--kinds: unknown {', '.join(sorted(unknown))}; known: {', '.join(CHAINS)}")
    sides = {"this": ROOT}
    if a.base:
        sides["base"] = extract(a.base)
    runs = {s: [] for s in sides}
    try:
        for r in range(a.repeats):
            for s, path in sides.items():
                res = one(path, kinds)
                runs[s].append(res)
                print(f"repeat {r + 1} {s:4s} " + "  ".join(f"{k} {v:5.1f}" for k, v in res.items())
                      + f"  total {sum(res.values()):5.1f} s CPU", flush=True)
    finally:
        if a.base:
            shutil.rmtree(sides["base"], ignore_errors=True)
    print(f"\nmedians of {a.repeats} (s CPU, empty cache, one process)"
          + (f"; this / {a.base}" if a.base else ""))
    for k in list(runs["this"][0]) + ["total"]:
        med = {s: statistics.median(sum(x.values()) if k == "total" else x[k] for x in v)
               for s, v in runs.items()}
        line = f"{k:30s} {med['this']:6.1f}"
        if a.base:
            line += f" {med['base']:6.1f}  {med['this'] / med['base']:.3f}"
        print(line)


if __name__ == "__main__":
    main()
