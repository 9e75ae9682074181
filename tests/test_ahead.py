"""Compile ahead (chainode._ahead): the plan's types are the run's; nothing changes a result.

The end-to-end check (a package whose sources changed: its loop compiled by
the helper, loaded by the run) is in test_compile_cache.py, which compiles
a changed package anyway.
"""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from numba import typeof

import chainode as cn
from chainode import _ahead, _compile, cvode

# (chain, options, record=)
CHAINS = {
    "paper": (cn.Chain(n=30, mu=0.3, normal_force=4.0), {}, "auto"),
    "dimer": (cn.Chain.dimer(n=20, mu=0.3, normal_force=4.0), {}, "auto"),
    "damped": (cn.Chain(n=20, mu=0.3, normal_force=4.0, damping=1e-7), {}, "auto"),
    "precompressed": (cn.Chain(n=20, mu=0.3, normal_force=4.0, precompression=5.0,
                                far_end="wall"), {},
                      "auto"),
    "window, columns": (cn.Chain(n=150, mu=0.3, normal_force=6.0), {}, [0, 5, 9]),
    "frictionless": (cn.Chain(n=20, mu=0.0, normal_force=4.0), {}, "auto"),
    "restart always": (cn.Chain(n=20, mu=0.3, normal_force=4.0), {"restart": "always"},
                       "auto"),
}


def _types(args):
    return tuple(typeof(a) for a in args)


@pytest.mark.parametrize("name", list(CHAINS))
def test_the_plan_has_the_types_of_the_run(name, monkeypatch):
    chain, kw, record = CHAINS[name]
    opts = cn.CvodeOptions(rtol=1e-8, **kw)
    integ = cn.CvodeIntegrator(chain, 2e-4, np.linspace(0, 2e-4, 5), opts, record=record)
    (kern, args), = integ.compile_plan().helper
    assert kern is cvode.run_hybrid
    seen = []

    def spy(*args):
        seen.append(_types(args))
        return kern(*args)

    monkeypatch.setattr(cvode, "run_hybrid", spy)
    monkeypatch.setattr(_ahead, "enabled", lambda: False)  # (the run itself compiles nothing ahead)
    cn.simulate(chain, 2e-4, rtol=1e-8, n_out=5, record=record, **kw)
    assert seen and all(s == _types(args) for s in seen)  # every loop call, growths too


@pytest.mark.parametrize("name", ["paper", "dimer", "restart always"])
def test_the_here_kernels_have_the_types_the_run_calls_them_with(name, monkeypatch):
    # the kernels compiled here while the helper compiles the loop: those the
    # loop shares with the set-up, and what the run calls from Python later
    # (a growth that needs wider arrays; the friction work); the run calls
    # each with the plan's types, or compiling it ahead was for nothing
    from chainode import _capi

    chain, kw, _ = CHAINS[name]
    integ = cn.CvodeIntegrator(chain, 1e-4, np.linspace(0, 1e-4, 3), cn.CvodeOptions(**kw))
    plan = integ.compile_plan()
    want = [cvode.grow_window_at, cvode.write_frame, cvode.open_segment, cvode.friction_work]
    assert [k for k, _ in plan.here] == want
    seen = {k: [] for k in want}
    for kern in want:
        def spy(*args, _kern=kern):
            seen[_kern].append(_types(args))
            return _kern(*args)
        monkeypatch.setattr(cvode, kern.py_func.__name__, spy)
    make = _capi.CApiStepper._make_record

    def python_growth(self, *a):  # (every growth through Python: see test_window)
        make(self, *a)
        self.record[0]["grow_room"] = 0

    monkeypatch.setattr(_capi.CApiStepper, "_make_record", python_growth)
    monkeypatch.setattr(_ahead, "enabled", lambda: False)
    cn.simulate(chain, 1e-3, n_out=3, **kw)
    for kern, args in plan.here:
        assert seen[kern] and all(s == _types(args) for s in seen[kern]), kern


def test_sksundae_has_no_plan():
    integ = cn.CvodeIntegrator(CHAINS["paper"][0], 1e-4, np.linspace(0, 1e-4, 3),
                               cn.CvodeOptions(backend="sksundae"))
    assert integ.compile_plan() is None


def test_the_key_follows_the_types_and_the_tag():
    mk = lambda chain, **kw: cn.CvodeIntegrator(chain, 1e-4, np.linspace(0, 1e-4, 3),  # noqa
                                                cn.CvodeOptions(**kw)).compile_plan().key()
    paper, dimer = CHAINS["paper"][0], CHAINS["dimer"][0]
    assert mk(paper) == mk(paper, rtol=1e-6)  # (a tolerance is a run-time value)
    assert mk(paper) == mk(cn.Chain(n=80, mu=0.3, normal_force=8.0))
    assert mk(paper) != mk(dimer)  # other types of the spheres' columns
    assert mk(paper) != mk(paper, vector_ops="sundials")  # the tag


@pytest.fixture
def fresh(tmp_path, monkeypatch):
    """An empty directory as the compile cache, compiling ahead on."""
    monkeypatch.setattr(_compile, "CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_ahead, "last_failure", None)
    monkeypatch.setattr(_ahead, "_DONE", set())  # (what this process found compiled)
    monkeypatch.setattr(_ahead, "_DONE_KEYS", set())
    monkeypatch.setenv("CHAINODE_COMPILE_AHEAD", "1")
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    return tmp_path


def _integ():
    return cn.CvodeIntegrator(CHAINS["paper"][0], 1e-4, np.linspace(0, 1e-4, 3),
                              cn.CvodeOptions())


def test_a_failing_helper_leaves_no_marker_and_says_why(fresh, monkeypatch):
    def failing(integ, stem):
        p = subprocess.Popen([sys.executable, "-c", "import sys; sys.exit('boom')"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        return p, None

    monkeypatch.setattr(_ahead, "_start_helper", failing)
    _ahead.compile_ahead(_integ()).wait()
    assert "boom" in _ahead.last_failure
    assert not [f for f in os.listdir(fresh) if f.endswith(".ahead")]


def test_a_marker_means_nothing_to_do(fresh, monkeypatch):
    started = []
    monkeypatch.setattr(_ahead, "_start_helper", lambda *a: started.append(a))
    stem = _ahead.plan_stem(_integ().compile_plan())
    assert stem.startswith(str(fresh))
    open(stem + ".ahead", "w").close()
    _ahead.compile_ahead(_integ()).wait()
    assert started == [] and _ahead.last_failure is None


def test_off_means_no_helper(fresh, monkeypatch):
    started = []
    monkeypatch.setattr(_ahead, "_start_helper", lambda *a: started.append(a))
    monkeypatch.setenv("CHAINODE_COMPILE_AHEAD", "0")
    _ahead.compile_ahead(_integ()).wait()
    monkeypatch.setenv("CHAINODE_COMPILE_AHEAD", "1")
    monkeypatch.setattr(os, "cpu_count", lambda: 1)  # one core: nothing to gain
    _ahead.compile_ahead(_integ()).wait()
    assert started == []


def test_a_second_process_waits_for_the_first_then_compiles_nothing(fresh, monkeypatch):
    """The lock: while one process compiles a plan, another waits, then finds it done."""
    import fcntl

    started = []
    monkeypatch.setattr(_ahead, "_start_helper", lambda *a: started.append(a))
    stem = _ahead.plan_stem(_integ().compile_plan())
    assert stem.startswith(str(fresh))
    holder = open(stem + ".lock", "a")  # the other process (flock: per open file)
    fcntl.flock(holder, fcntl.LOCK_EX)
    done = threading.Event()
    t = threading.Thread(target=lambda: (_ahead.compile_ahead(_integ()).wait(), done.set()))
    t.start()
    time.sleep(0.5)
    assert not done.is_set()  # waiting on the lock
    open(stem + ".ahead", "w").close()  # the other process's helper finished
    holder.close()
    t.join(10)
    assert done.is_set() and started == []


def test_an_interrupted_set_up_stops_the_helper(fresh, monkeypatch):
    procs = []

    def sleeper(integ, stem):
        p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        procs.append(p)
        return p, None

    monkeypatch.setattr(_ahead, "_start_helper", sleeper)

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(cvode.CvodeIntegrator, "_set_up", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _integ().integrate()
    assert procs and procs[0].poll() is not None  # killed, not left running


def test_a_helper_ends_with_the_process_it_compiles_for(tmp_path):
    """A process killed while its helper compiles (a study's worker ended by Ctrl-C)
    leaves no helper running."""
    import pickle

    code = ("import os, sys, time; sys.argv = ['-c', sys.argv[1]]; "
            "import chainode._ahead as a; a._compile_all = lambda jobs: time.sleep(60); "
            "a._helper()")
    template = tmp_path / "template"
    with open(template, "wb") as fh:  # (a valid description: the helper gets to its work)
        pickle.dump({"source": _compile.SOURCE_HASH, "vector_ops": None,
                     "cls": cn.CvodeIntegrator, "chain": CHAINS["paper"][0], "t_end": 1e-4,
                     "t_eval": np.linspace(0, 1e-4, 3), "options": cn.CvodeOptions(),
                     "record": "auto"}, fh)
    job = tmp_path / "job"
    parent = subprocess.Popen(  # writes the job with its own pid, as _start_helper does
        [sys.executable, "-c", "import os, pickle, subprocess, sys, time; "
         f"j = pickle.load(open({str(template)!r}, 'rb')); j['parent'] = os.getpid(); "
         f"pickle.dump(j, open({str(job)!r}, 'wb')); "
         f"p = subprocess.Popen([sys.executable, '-c', {code!r}, {str(job)!r}]); "
         "print(p.pid, flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    pid = int(parent.stdout.readline())
    time.sleep(2.0)  # the helper is importing or sleeping in its "compile"
    assert _alive(pid)
    parent.kill()
    parent.wait()
    deadline = time.time() + 10
    while _alive(pid) and time.time() < deadline:
        time.sleep(0.1)
    assert not _alive(pid)


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_the_fingerprint_tells_plans_apart_as_the_key_does():
    """A process remembers the plans it found compiled by fingerprint (no numba typing):
    two plans share one exactly when they share a key."""
    plans = []
    for chain, kw, record in CHAINS.values():
        for vector_ops in (None, "sundials"):
            opts = cn.CvodeOptions(vector_ops=vector_ops, **kw)
            integ = cn.CvodeIntegrator(chain, 1e-4, np.linspace(0, 1e-4, 3), opts,
                                       record=record)
            plans.append(integ.compile_plan())
    keys = [p.key() for p in plans]
    fps = [p.fingerprint() for p in plans]
    assert len(set(keys)) > 4  # (several kinds among them)
    for i in range(len(plans)):
        for j in range(len(plans)):
            assert (fps[i] == fps[j]) == (keys[i] == keys[j]), (i, j)


def test_equal_plan_keys_mean_equal_plans():
    """A process skips making a plan whose integrator's plan_key it has seen compiled:
    equal keys must mean equal fingerprints (a wrong skip would leave a new kind's
    loop to compile without its helper)."""
    integs = []
    for chain, kw, record in CHAINS.values():
        for vector_ops in (None, "sundials"):
            for rtol in (1e-6, 1e-9):  # (a number: the same key)
                opts = cn.CvodeOptions(vector_ops=vector_ops, rtol=rtol, **kw)
                integs.append(cn.CvodeIntegrator(chain, 1e-4, np.linspace(0, 1e-4, 3), opts,
                                                 record=record))
    keys = [i.plan_key() for i in integs]
    fps = [i.compile_plan().fingerprint() for i in integs]
    assert len(set(keys)) > 4 and len(set(keys)) < len(keys)
    for i in range(len(integs)):
        for j in range(len(integs)):
            if keys[i] == keys[j]:
                assert fps[i] == fps[j], (i, j)


def test_a_key_seen_compiled_makes_no_plan(fresh, monkeypatch):
    made = []
    plan = cvode.CvodeIntegrator.compile_plan
    monkeypatch.setattr(cvode.CvodeIntegrator, "compile_plan",
                        lambda self: made.append(1) or plan(self))
    monkeypatch.setattr(_ahead, "_start_helper", lambda *a: pytest.fail("no helper wanted"))
    open(_ahead.plan_stem(plan(_integ())) + ".ahead", "w").close()  # compiled already
    _ahead.compile_ahead(_integ()).wait()
    assert len(made) == 1  # the marker found, the key remembered
    _ahead.compile_ahead(_integ()).wait()
    assert len(made) == 1  # no plan made the second time
