"""Suite-wide switches: the rounding-sensitive tests, and CVODE's vector operations.

Tests marked ``rounding`` assert a method's behaviour through a quantity that
moves with the last bits of the arithmetic (an energy residual near the
tolerance, a ratio of two): each bounds a statistic over perturbed runs whose
spread was measured.  CI runs them twice more, so that a second instruction
mix is exercised on every machine::

    NUMBA_CPU_NAME=generic python -m pytest -q -m rounding
    python -m pytest -q -m rounding --vector-ops sundials
"""

import pytest


def pytest_addoption(parser):
    parser.addoption("--vector-ops", choices=("numba", "sundials"), default=None,
                     help="CVODE's default vector operations for this run (capi backend)")


def pytest_configure(config):
    config.addinivalue_line("markers", "rounding: asserts a statistic of a quantity that "
                                       "moves with rounding (also run by CI with "
                                       "NUMBA_CPU_NAME=generic and --vector-ops sundials)")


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
LONGEST_FIRST = ["test_engine.py", "test_studies.py", "test_compile_cache.py",
                 "test_run_command.py", "test_lost_runs.py", "test_sweep.py",
                 "test_failures.py"]


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)
    items.sort(key=rank)  # stable: the order inside a file, and of the rest, kept
