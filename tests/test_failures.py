"""Failure is never silent and loses nothing: errors name time, sphere and mode, carry .partial."""

import json
import subprocess
import sys

import numpy as np
import pytest

import chainode as cn
from chainode import _cvode_loop as loop
from chainode.cvode import CVODE_FLAGS, CvodeIntegrator

CHAIN = cn.Chain(n=40)


@pytest.mark.parametrize("method", cn.METHODS)
def test_too_many_switches_carry_the_result_so_far(method):
    with pytest.raises(cn.ChatteringError, match=r"max_events=5 .*t=.*sphere \d+, .*(stick|slip)"):
        cn.simulate(CHAIN, 2e-3, method, max_events=5, n_out=201)
    try:
        cn.simulate(CHAIN, 2e-3, method, max_events=5, n_out=201)
    except cn.ChatteringError as e:
        p = e.partial
    assert isinstance(p, cn.Result) and 0.0 < p.t_end < 2e-3
    assert p.t.size >= 2 and p.t[-1] <= p.t_end and p.x.shape == (p.t.size, CHAIN.n)
    assert p.events.size == 6 and np.all(p.events["t"] <= p.t_end)  # the one too many
    # the same run as far as it went: its frames equal the complete run's
    full = cn.simulate(CHAIN, 2e-3, method, n_out=201)
    np.testing.assert_array_equal(p.x, full.x[:p.t.size])
    # and its ledger is the complete run's (the same arithmetic in this
    # process: a bound on its size would be a single sample of a residual
    # that moves with rounding, measured 2.5e-8 .. 1.9e-7 at nearby rtols)
    np.testing.assert_array_equal(p.energy["residual"], full.energy["residual"][:p.t.size])


def test_a_hang_like_run_stops_with_its_partial_result():
    with pytest.raises(cn.IntegrationError, match="max_steps=300.*hang-like") as info:
        cn.simulate(CHAIN, 2e-3, max_steps=300)
    e = info.value
    # CVODE's count also has the steps past a root that a restart or a
    # rebuild discarded
    st = e.partial.stats
    assert st.steps <= 300 + st.restarts + st.rebuilds
    assert 0.0 < e.partial.t_end == e.t < 2e-3
    assert e.sphere is not None and e.mode in ("stick", "slip+", "slip-")


@pytest.mark.parametrize("flag", sorted(CVODE_FLAGS))
def test_every_cvode_flag_has_a_message(flag):
    integ = CvodeIntegrator(CHAIN, 1e-4, np.array([0.0, 1e-4]), cn.CvodeOptions())
    integ.hs = cn.cvode.new_hybrid_state(np.zeros(CHAIN.n), CHAIN.s_max_spheres, 16)
    d = np.zeros(1, loop.DRIVER)[0]
    d["t"], d["flag"], d["window"] = 3.5e-5, flag, 14
    e = integ._failure(loop.EXIT_CVODE_FAILED, d, integ.hs, np.zeros(28))
    name, what = CVODE_FLAGS[flag]
    assert isinstance(e, cn.IntegrationError) and name in str(e) and what in str(e)
    assert "t=3.5" in str(e) and "sphere" in str(e) and e.mode == "stick"


INTERRUPT = """
import json, signal, chainode as cn
method = {method!r}
chain = cn.Chain(n=600, mu=0.3, normal_force=4.0)
opts = {{"central_difference": dict(dt=2e-9), "scipy": dict(rtol=1e-10)}}.get(
    method, dict(rtol=1e-12, window=False))
cn.simulate(chain.replace(n=20), 1e-4, method, **opts)  # compiled before the clock starts
armed = []


def progress(t):  # the first report: the run is under way (compiled, caches loaded), and
    if not armed:  # a Ctrl-C arrives 0.2 s later, inside the compiled loop: SIGALRM from
        armed.append(t)  # the kernel, handled as SIGINT is (no thread: a timer thread needs
        signal.signal(signal.SIGALRM, signal.default_int_handler)  # the GIL to fire, and
        signal.setitimer(signal.ITIMER_REAL, 0.2)  # in a loaded full suite it came too late)


try:  # about 2.7 s (CVODE) and 13 s (central difference) uninterrupted
    cn.simulate(chain, 10e-3, method, n_out=3001, progress=progress, **opts)
    print(json.dumps({{"finished": True, "armed_at": armed}}))
except cn.SimulationInterrupted as e:
    p = e.partial
    print(json.dumps({{"t": e.t, "t_end": p.t_end, "frames": int(p.t.size),
                      "last_frame": float(p.t[-1]), "steps": p.stats.steps}}))
"""


@pytest.mark.parametrize("method", cn.METHODS)
def test_keyboard_interrupt_stops_cleanly_with_the_partial_result(method):
    out = subprocess.run([sys.executable, "-c", INTERRUPT.format(method=method)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert "finished" not in r, f"the run ended before the interrupt: {r}"
    assert 0.0 < r["t"] == r["t_end"] < 10e-3 and r["frames"] >= 1
    assert r["last_frame"] <= r["t_end"] and r["steps"] > 0


def test_found_by_a_new_user():
    # numpy scalars are numbers (before: TypeError for n=np.int64(80), mu=np.float32(0.3))
    c = cn.Chain(n=np.int64(30), mu=np.float32(0.3), normal_force=np.float64(4.0))
    assert type(c.n) is int and type(c.mu) is float
    # a huge max_events is a limit, not an allocation (before: MemoryError)
    a = cn.simulate(c, 5e-4, "central_difference", max_events=10**12, n_out=3)
    b = cn.simulate(c, 5e-4, "central_difference", n_out=3)
    assert np.array_equal(a.events, b.events) and a.events.size > 0
    # the parameter is named
    with pytest.raises(TypeError, match="atol"):
        cn.simulate(c, 1e-4, atol="abc")
    with pytest.raises(TypeError, match="t_eval"):
        cn.simulate(c, 1e-4, t_eval="abc")


def test_central_difference_log_grows_losslessly(monkeypatch):
    # a log that starts with room for 1 + n switches must grow, between chunks,
    # to the same log as one with room for everything from the start
    from chainode import central

    chain = cn.Chain(n=20, mu=0.3, normal_force=4.0)
    full = cn.simulate(chain, 3e-3, "central_difference", n_out=3)
    assert full.events.size > 3 * chain.n
    monkeypatch.setattr(central, "EVENT_LOG_START", 1)
    monkeypatch.setattr(central, "CHUNK", 1000)  # many chunks: many chances to grow
    small = cn.simulate(chain, 3e-3, "central_difference", n_out=3)
    assert np.array_equal(small.events, full.events)
    np.testing.assert_array_equal(small.x, full.x)
    with pytest.raises(cn.ChatteringError):
        cn.simulate(chain, 3e-3, "central_difference", n_out=3, max_events=full.events.size - 1)


@pytest.mark.parametrize("method", cn.METHODS)
def test_progress_reports_simulated_time(method, monkeypatch):
    from chainode import central, cvode

    monkeypatch.setattr(cvode, "YIELD_WORK", 1 << 14)  # report often on a short run
    monkeypatch.setattr(central, "CHUNK", 2000)
    seen = []
    r = cn.simulate(CHAIN, 1e-3, method, progress=seen.append, n_out=3)
    assert len(seen) >= 5 and all(0.0 < t <= 1e-3 * (1 + 1e-12) for t in seen)
    assert seen == sorted(seen)
    # reporting changes nothing
    q = cn.simulate(CHAIN, 1e-3, method, n_out=3)
    np.testing.assert_array_equal(r.x, q.x)
    assert r.energy_residual == q.energy_residual
    with pytest.raises(TypeError, match="progress"):
        cn.simulate(CHAIN, 1e-4, method, progress="yes")


def test_progress_bar_is_silent_off_a_terminal():
    code = ("import chainode as cn\n"
            "cn.simulate(cn.Chain(n=300), 3e-3, rtol=1e-12, window=False, progress=True)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0 and out.stdout == "" and out.stderr == ""


@pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
def test_progress_bar_on_a_terminal():
    import fcntl
    import os
    import pty
    import struct
    import termios

    code = ("import chainode as cn\n"
            "cn.simulate(cn.Chain(n=600), 6e-3, rtol=1e-12, window=False, progress=True)\n")
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen([sys.executable, "-c", code], stdout=slave, stderr=slave,
                         close_fds=True)
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    assert p.wait(timeout=600) == 0
    lines = out.decode(errors="replace").replace("\r", "\n").split("\n")
    bars = [ln for ln in lines if "cvode (simulated)" in ln and "ms/s" in ln]
    assert len(bars) >= 3  # updated as it goes: simulated ms, rate, time left
    assert "/6 ms" in bars[-1]


@pytest.mark.parametrize("method", cn.METHODS)
def test_an_absurdly_long_run_is_warned_about(method):
    # (built, not run: the estimate is made before the integration starts)
    from chainode.simulate import INTEGRATORS

    cls = INTEGRATORS[method]
    with pytest.warns(cn.LongRunWarning, match=r"t_end=1000 s.*at least [\d.]+ h"):
        cls(cn.Chain(), 1e3, np.array([0.0, 1e3]), cls.Options())
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the paper's runs: no warning
        cls(cn.Chain(), 3e-3, np.array([0.0, 3e-3]), cls.Options())
