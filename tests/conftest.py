"""Suite-wide switches: the rounding-sensitive tests, and CVODE's vector operations.

Tests marked ``rounding`` assert a method's behaviour through a quantity that
moves with the last bits of the arithmetic (an energy residual near the
tolerance, a ratio of two): each bounds a statistic over perturbed runs whose
spread was measured.  CI runs them twice more, so that a second instruction
mix is exercised on every machine::

    NUMBA_CPU_NAME=generic python -m pytest -q -m rounding
    python -m pytest -q -m rounding --vector-ops sundials
"""

import os
import subprocess
import sys

import pytest

#: The kernels every worker would compile at its start, compiled once before
#: the workers start, in two processes (one core each), into the cache they
#: then load from.  Without this both workers compiled the same CVODE and
#: central-difference kernels at the same time.  Measured with numba's
#: compile events (CPU s, empty cache, both groups at once): a CVODE kind
#: 23-30 s (its loop 16-21 s, the set-up's kernels the rest: uniform 23,
#: general 33, Thornton 28, Mindlin-Deresiewicz 28), the central difference
#: 5.5 s (paper's laws), 8.4 s (Thornton), 11.3 s (MD); the groups 73.9 and
#: 74.8 s (83 and 87 s on a loaded host, 2026-12-18; 67.9 and 69.1 s, 75 s
#: of wall, once kernels lost the wrappers nobody calls).  (A damped chain
#: takes the general path, one kind with the heterogeneous chains: before,
#: the damped uniform and damped general kinds cost the suite another ~65 s
#: of CPU.)  Each group compiles without
#: the compile-ahead helper (CHAINODE_COMPILE_AHEAD=0): two processes for
#: two cores, where with their helpers four compiled at once (measured: 252
#: s of CPU and 137 s of wall for both groups, against 190 s of CPU one after
#: the other without helpers).
WARM_GROUPS = (
    "c = cn.Chain(n=12, mu=0.3, normal_force=4.0); g = cn.Chain.dimer(n=12, mu=0.3, "
    "normal_force=4.0); cn.simulate(c, 5e-5, rtol=1e-8); "
    "cn.simulate(c, 5e-5, 'central_difference'); cn.simulate(g, 5e-5, 'central_difference'); "
    "cn.simulate(c, 5e-5, rtol=1e-8, backend='sksundae'); "
    # the contact laws' kinds (tests/test_contact_laws.py, the contact_laws study)
    "t = cn.Chain(n=12, contact='thornton', yield_pressure=1e9); "
    "cn.simulate(t, 5e-5, rtol=1e-8); cn.simulate(t, 5e-5, 'central_difference')",
    "g = cn.Chain.dimer(n=12, mu=0.3, normal_force=4.0); cn.simulate(g, 5e-5, rtol=1e-8); "
    "m = cn.Chain(n=12, wall_friction='mindlin_deresiewicz'); "
    "cn.simulate(m, 5e-5, rtol=1e-8); cn.simulate(m, 5e-5, 'central_difference')",
)


def _warm_kernels(config):
    """Compile the common kernels once (see WARM_GROUPS) before pytest-xdist's workers start.

    Only on the controller of a whole-suite run on several workers (a run of
    a few tests, or one marked subset, compiles what it needs as before); a
    warm-up that fails changes nothing (the tests compile, and report, as
    they would have).
    """
    workers = getattr(config.option, "numprocesses", None)
    if hasattr(config, "workerinput") or not workers or workers == "0":
        return
    if config.option.markexpr or config.option.keyword or os.environ.get("CHAINODE_NO_WARM"):
        return
    env = {**os.environ, "CHAINODE_COMPILE_AHEAD": "0"}
    procs = [subprocess.Popen([sys.executable, "-c", "import chainode as cn; " + code],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
             for code in WARM_GROUPS]
    for p in procs:
        p.wait()


def pytest_addoption(parser):
    parser.addoption("--vector-ops", choices=("numba", "sundials"), default=None,
                     help="CVODE's default vector operations for this run (capi backend)")


def pytest_configure(config):
    config.addinivalue_line("markers", "rounding: asserts a statistic of a quantity that "
                                       "moves with rounding (also run by CI with "
                                       "NUMBA_CPU_NAME=generic and --vector-ops sundials)")
    _warm_kernels(config)


@pytest.fixture(autouse=True)
def _vector_ops(request, monkeypatch):
    choice = request.config.getoption("--vector-ops")
    if choice is not None:
        import chainode.options

        monkeypatch.setattr(chainode.options, "DEFAULT_VECTOR_OPS", choice)


# The files that take longest, first (each runs in one worker, pytest-xdist
# --dist loadfile): a long file started last would leave the other cores idle
# at the end.  Durations in a fresh clone, 2 workers (s): compile_cache 55-60,
# studies 37-60, engine 75-80, run_command 25, lost_runs 21, sweep 19,
# failures 11; every other file under 10.  The studies before the compile
# cache: by the time that file copies the suite's cache, the two first files
# have compiled the kernels into it (first, its warm-up compiled them a
# third time, in a process of its own).
LONGEST_FIRST = ["test_engine.py", "test_studies.py", "test_contact_laws.py",
                 "test_compile_cache.py", "test_run_command.py", "test_lost_runs.py",
                 "test_sweep.py", "test_failures.py"]


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)
    items.sort(key=rank)  # stable: the order inside a file, and of the rest, kept
