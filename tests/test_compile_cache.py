"""The model is written once, and compiled kernels never outlive the sources they came from.

A copy of the package, given a copy of this package's compile cache, must
load its kernels from it (the cache is keyed on the sources, not on where
they live).  Then the copy gets a variant force law, edited in one place
(``laws/hertz.py``: a linear term added to the Hertz contact, with its energy
and stiffness); with the compile cache of the unedited sources still on
disk, both integrators must change, agree with each other, and close their
ledger.

(The unedited copy loads the kernels this suite has compiled instead of
compiling them a second time: one full compile of the package less, about
a minute of the suite.)
"""

import json
import os
import shutil
import subprocess
import sys

import pytest

import chainode
from chainode import _compile

RUN = """
import json, chainode as cn
from chainode import _ahead, _capi, _cvode_loop, _leapfrog
c = cn.Chain(n=30, mu=0.3, normal_force=4.0)
a = cn.simulate(c, 1e-3, rtol=1e-10, n_out=3)
b = cn.simulate(c, 1e-3, "central_difference", dt=1e-8, n_out=3)
loop = _cvode_loop.run_hybrid.stats
print(json.dumps({"cvode": a.dissipated_fraction, "cd": b.dissipated_fraction,
                  "res_cvode": a.energy_residual, "res_cd": b.energy_residual,
                  "speed": a.wave_speed(5, 25), "file": cn.__file__,
                  "loop_hits": sum(loop.cache_hits.values()),
                  "loop_misses": sum(loop.cache_misses.values()),
                  "cd_hits": sum(_leapfrog.leapfrog.stats.cache_hits.values()),
                  "callback_hits": _capi._rhs_uniform_c.cfunc.cache_hits
                  + _capi._root_uniform_c.cfunc.cache_hits,
                  "ahead": _ahead.enabled(), "ahead_failure": _ahead.last_failure}))
"""

# the variant: F = k (d^1.5 + C d), energy k (0.4 d^2.5 + C d^2 / 2), stiffness k (1.5 d^0.5 + C)
EDITS = [
    ("        return k * d * sq, 0.4 * k * (d * d * sq)\n",
     "        return k * d * (sq + 1e-3), k * (0.4 * d * d * sq + 0.5e-3 * d * d)\n"),
    ("        return 1.5 * k * math.sqrt(d)\n",
     "        return k * (1.5 * math.sqrt(d) + 1e-3)\n"),
]


def _run(pkg_parent, cache):
    env = {**os.environ, "PYTHONPATH": str(pkg_parent), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True,
                         timeout=900, env=env, cwd=str(pkg_parent))
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
    return json.loads(out.stdout)


def _warm_cache():
    """This package's compile-cache directory with the kernels RUN needs (None: no cache)."""
    if _compile.CACHE_DIR is None:
        return None
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = os.path.dirname(os.path.dirname(chainode.__file__))
    out = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True,
                         timeout=900, env=env)
    assert out.returncode == 0, out.stderr
    return _compile.CACHE_DIR


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("pkg")
    src = os.path.dirname(chainode.__file__)
    dst = root / "chainode"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    cache = root / "cache"
    warm = _warm_cache()
    if warm is not None:  # the copy's cache: NUMBA_CACHE_DIR/chainode (see _compile)
        shutil.copytree(warm, cache / "chainode")
    base = _run(root, cache)  # with a copy of the warm cache: loaded from it
    again = _run(root, cache)  # (a second process: the loaded kernels give the same numbers)
    phys = dst / "laws" / "hertz.py"  # (the Hertz law's own module)
    text = phys.read_text()
    for old, new in EDITS:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    phys.write_text(text)
    variant = _run(root, cache)
    return base, variant, again, str(dst)


def test_the_copy_was_run(runs):
    base, variant, again, dst = runs
    assert all(r["file"].startswith(dst) for r in runs[:3])


def test_a_force_law_edited_in_one_place_changes_both_integrators(runs):
    base, variant, _, _ = runs
    # a stiffer contact: a faster wave, another dissipation, in both
    assert variant["speed"] > base["speed"] * 1.01
    for k in ("cvode", "cd"):
        assert abs(variant[k] - base[k]) > 1e-3 * base[k], k
    # the two integrators still agree (CD's O(dt^2) error at 1e-8 s: ~1e-8;
    # measured 1.8e-8 relative; 1e-5 is the bound of test_friction's pairs)
    assert variant["cvode"] == pytest.approx(variant["cd"], rel=1e-5)
    # and the ledger closes with the variant's energy: force and energy changed
    # together (measured 2.5e-9 and 2.3e-8; an energy left at the Hertz law
    # would leave the linear term's share, ~1e-1, in the residual)
    assert variant["res_cvode"] < 1e-7 and variant["res_cd"] < 1e-6


def test_an_unchanged_package_loads_its_kernels_from_the_cache(runs):
    base, variant, again, _ = runs
    # unchanged sources: both loops and CVODE's C callbacks loaded from the cache
    # (the callbacks were once compiled again in every process: see docs/engine.md)
    assert again["loop_hits"] == 1 and again["cd_hits"] == 1 and again["callback_hits"] == 2
    assert variant["cd_hits"] == 0  # the edit to laws/hertz.py recompiled the central difference
    assert again["cvode"] == base["cvode"] and again["cd"] == base["cd"]


def test_the_changed_package_compiled_its_loop_ahead(runs):
    """The variant's CVODE loop was compiled by a helper process (chainode._ahead) and
    loaded by the run; without compiling ahead, by the run itself."""
    variant = runs[1]
    assert variant["ahead_failure"] is None
    if variant["ahead"]:
        assert (variant["loop_hits"], variant["loop_misses"]) == (1, 0)
    else:  # (one core, or compiling ahead switched off)
        assert (variant["loop_hits"], variant["loop_misses"]) == (0, 1)
