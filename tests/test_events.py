"""Switch detection: nothing missed, exact times, storms caught, nothing printed."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from eventlog import without_marginal_slips as _without_marginal_slips

import chainode as cn

CHAIN = cn.Chain(n=80, mu=0.3, normal_force=4.0)
KEYS = ["sphere", "from_mode", "to_mode"]


@pytest.fixture(scope="module")
def base():
    return cn.simulate(CHAIN, 3e-3, rtol=1e-10, n_out=11)


def test_no_switch_missed_with_a_much_smaller_step_bound(base):
    # 100x smaller max_step leaves no room for two sign changes inside a step:
    # the event sequence must be identical, times equal to the root tolerance.
    # Marginal slips aside (see _without_marginal_slips): with the history
    # rebuilt at the switches, the fine run finds sphere 2 slipping for
    # 1.1e-10 s at t = 0.429 ms, right at its cap (restart="always" finds it
    # in neither run).  One pair measured; whether such a slip shows is
    # rounding, so up to two pairs (four events) are allowed on any CPU
    fine = cn.simulate(CHAIN, 3e-3, rtol=1e-10, n_out=11, max_step=CHAIN.contact_time / 2000)
    a, b = _without_marginal_slips(base.events), _without_marginal_slips(fine.events)
    assert base.events.size - a.size <= 4 and fine.events.size - b.size <= 4
    assert np.array_equal(a[KEYS], b[KEYS])
    np.testing.assert_allclose(a["t"], b["t"], rtol=0, atol=1e-9)


def test_switch_times_converge_with_rtol(base):
    # measured: |t(1e-10) - t(1e-12)| <= 1.0e-10 s, |t(1e-8) - t(1e-10)| <= 1.2e-9 s
    tight = cn.simulate(CHAIN, 3e-3, rtol=1e-12, n_out=11)
    loose = cn.simulate(CHAIN, 3e-3, rtol=1e-8, n_out=11)
    assert tight.events.size - _without_marginal_slips(tight.events).size <= 2
    tight = dataclasses.replace(tight, events=_without_marginal_slips(tight.events))
    assert np.array_equal(base.events[KEYS], tight.events[KEYS])
    assert np.array_equal(base.events[KEYS], loose.events[KEYS])
    e_base = np.max(np.abs(base.events["t"] - tight.events["t"]))
    e_loose = np.max(np.abs(loose.events["t"] - tight.events["t"]))
    assert e_base < 1e-9 and e_loose < 1e-8 and e_base < e_loose


def test_event_log_is_consistent(base):
    ev = base.events
    assert np.all(np.diff(ev["t"]) >= 0.0)
    assert np.all(ev["sphere"] == ev["index"] + 1) and np.all(ev["index"] >= 1)
    for i in np.unique(ev["index"]):
        e = ev[ev["index"] == i]
        # modes alternate stick <-> slip, starting from stick
        assert e["from_mode"][0] == 0
        assert np.all(e["to_mode"][:-1] == e["from_mode"][1:])
        assert np.all((e["from_mode"] == 0) != (e["to_mode"] == 0))
    first = {int(i): ev["t"][ev["index"] == i][0] for i in np.unique(ev["index"])}
    for i, t in first.items():
        assert base.first_slip_time[i] == t
    assert base.depth == max(first) + 1
    table = base.event_table()
    assert table[0]["from"] == "stick" and table[0]["to"] in ("slip+", "slip-")


@pytest.mark.parametrize("restart", ["always", "stick_to_slip"])
def test_restart_policy_does_not_change_the_answer(base, restart):
    # restarting at every switch, or only where a slip begins (a slip ->
    # stick switch leaves force and force rate continuous), must agree with
    # the default (the history rebuilt at every switch) to ~rtol (the bias of
    # stick_to_slip measured 7.7e-10)
    other = cn.simulate(CHAIN, 3e-3, rtol=1e-10, n_out=11, restart=restart)
    assert np.array_equal(base.events[KEYS], other.events[KEYS])
    assert other.stats.restarts > base.stats.restarts and other.stats.rebuilds == 0
    assert other.dissipated_fraction == pytest.approx(base.dissipated_fraction, rel=1e-7)
    np.testing.assert_allclose(other.peak_velocity, base.peak_velocity, rtol=0, atol=1e-7)


@pytest.mark.rounding
def test_a_rebuild_leaves_one_root_evaluation_per_step(base):
    # CVODE evaluates the switching functions once per step, plus ~10 times
    # to locate each switch.  A rebuild sets CVODE's time back to the root,
    # which left its "root found" flag set: every later step then paid one
    # more evaluation (measured 2.1 per step, 1.1 extra; clear_root_flag:
    # 0.22 extra, ~12 a switch, on this run 0.26).  0.5 is 2x from both.
    # The spheres' guards are 8 root functions, the least of 4 groups' stick
    # and slip guards (_hybrid.guards): locating a switch takes 11.9
    # evaluations on this run; one function per sphere took 11.6, one least
    # of all, stick guards (distances) unscaled beside slip guards
    # (velocities), 31 (the secant steps of CVODE's Illinois search lean on
    # the 1e-7 m end of the bracket).  20 a switch is 1.5x from either.
    # Both counts move with rounding (a few evaluations a switch), so the
    # bounds are on medians over three rtols about 1e-10 (1e-10 / 1.2, 1e-10,
    # 1.2e-10); over 7 rtols from 1e-10 / 1.5 to 1.5e-10 the evaluations per
    # switch ranged 11.76-12.02.
    runs = [base] + [cn.simulate(CHAIN, 3e-3, rtol=rtol, n_out=11)
                     for rtol in (1e-10 / 1.2, 1.2e-10)]
    st = [r.stats for r in runs]
    assert all(s.rebuilds > 100 and s.root_evals > s.steps for s in st)
    per_step = np.median([(s.root_evals - s.steps) / s.steps for s in st])
    per_switch = np.median([(s.root_evals - s.steps) / s.events for s in st])
    assert per_step < 0.5 and per_switch < 20, (per_step, per_switch)
    assert all(s.error_test_failures > 0 for s in st)  # counted (the contacts' onsets fail some)


def test_window_does_not_change_the_answer(base):
    # integrating only the moving spheres: the left-out ones move < 1e-100 m
    full = cn.simulate(CHAIN, 3e-3, t_eval=np.linspace(0, 3e-3, 11), rtol=1e-10, window=False)
    assert np.array_equal(base.events[KEYS], full.events[KEYS])
    assert full.dissipated_fraction == pytest.approx(base.dissipated_fraction, rel=1e-7)
    np.testing.assert_allclose(full.peak_velocity, base.peak_velocity, rtol=0, atol=1e-7)


def test_event_storm_raises_with_time_and_sphere():
    # sphere 2 switches 4 times in this run; allowing 3 switches per second
    # turns that into a storm, which must name the sphere and the time
    with pytest.raises(cn.ChatteringError, match=r"sphere 2 .*t=|t=.*sphere 2"):
        cn.simulate(CHAIN, 3e-3, t_eval=[0.0], rtol=1e-8, zeno_switches=3, zeno_window=1.0)


def test_event_cap_raises():
    with pytest.raises(cn.ChatteringError, match="max_events"):
        cn.simulate(CHAIN, 3e-3, rtol=1e-8, max_events=10)


def test_normal_run_prints_nothing():
    code = ("import chainode as cn\n"
            "c = cn.Chain(n=40)\n"
            "cn.simulate(c, 2e-3, rtol=1e-10)\n"
            "cn.simulate(c, 2e-3, rtol=1e-6, backend='sksundae')\n"
            "cn.simulate(c.replace(mu=0.0), 1e-3, rtol=1e-9)\n"
            "cn.simulate(c, 1e-3, 'central_difference')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "" and out.stderr == ""


def test_default_zeno_window_is_a_millionth_of_the_hertz_contact_time():
    # Hertz's head-on contact time of two of the paper's spheres, written
    # here: 2.943 (m_eff^2 / (Kn^2 v0))^(1/5) (Johnson 1985, 11.24)
    import math

    m = 2200 * 4 / 3 * math.pi * 9e-3**3
    t_c = 2.943 * ((m / 2) ** 2 / (3.3e9**2 * 0.88)) ** 0.2
    chain = cn.Chain(n=80, mu=0.3, normal_force=2.0)
    r = cn.simulate(chain, 3e-3, rtol=1e-8, n_out=2)
    assert r.stats.settings["zeno_window"] == pytest.approx(1e-6 * t_c, rel=1e-3)
    # a window that two switches of one sphere fall in is a storm.  (The
    # closest two switches of one sphere are not a machine-independent
    # number: 3.6e-4 t_c natively, 0.13 t_c with NUMBA_CPU_NAME=generic, a
    # near-grazing stick; 0.5 t_c holds a pair on both)
    with pytest.raises(cn.ChatteringError, match="event storm"):
        cn.simulate(chain, 3e-3, rtol=1e-8, n_out=2, zeno_switches=2, zeno_window=0.5 * t_c)
