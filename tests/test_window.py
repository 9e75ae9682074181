"""The CVODE window costs no accuracy: growth by resizing CVODE's history."""

import numpy as np
import pytest
from eventlog import without_marginal_slips

import chainode as cn
import chainode.cvode as cvode_module

CASES = {  # the three chains (3 ms)
    "frictionless N=80 V0=0.88": cn.Chain(n=80, mu=0.0, v0=0.88),
    "frictionless N=90 V0=0.6": cn.Chain(n=90, mu=0.0, v0=0.6),
    "mu=0.3 F_y=4 N=80": cn.Chain(n=80, mu=0.3, normal_force=4.0),
}


#: seven tolerances around each decade (r / 1.5 .. 1.5 r): the residual near
#: the tolerance is a noisy function of rounding (one sample's window /
#: whole-chain ratio measured 0.09 .. 3.2 across them), so the bounds below
#: are on the geometric mean over all 21 runs of a chain
RTOLS = [r * f for r in (1e-8, 1e-10, 1e-12) for f in np.geomspace(1 / 1.5, 1.5, 7)]


def _gmean(values):
    return float(np.exp(np.mean(np.log(values))))


@pytest.mark.rounding
@pytest.mark.parametrize("name", list(CASES))
def test_window_residual_within_1p5x_of_the_whole_chain(name):
    # the bound: window growth may not make the energy residual
    # worse than window=False by more than 1.5x, on average over the
    # tolerances.  Geometric means measured (AMD EPYC; numba / sundials
    # vector ops): N=80 0.87 / 0.92, N=90 0.59 / 0.76, frictional 0.70 /
    # 0.70; one sample's log-ratio has a spread of ~0.65, the mean of 21
    # ~0.14, so 1.5 (log 0.41) is ~3 spreads above the worst mean measured.
    # Growth by restart (window_growth="restart") measured 2.0 .. 8.1 on
    # single samples (issue 10).
    chain = CASES[name]
    ratios = []
    for rtol in RTOLS:
        a = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)
        b = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2, window=False)
        assert a.stats.settings["final_window"] == chain.n  # the window did grow to the end
        ratios.append(a.energy_residual / b.energy_residual)
    assert _gmean(ratios) <= 1.5, np.round(ratios, 2)


def test_growth_resizes_frictionless_and_frictional_chains():
    fl = cn.simulate(CASES["frictionless N=90 V0=0.6"], 3e-3, rtol=1e-10, n_out=2)
    st = fl.stats.settings
    assert st["window_growth"] == "resize" and st["window_resizes"] >= 5
    assert fl.stats.restarts == 0  # no restart at all: one CVODE run from impact to end
    old = cn.simulate(CASES["frictionless N=90 V0=0.6"], 3e-3, rtol=1e-10, n_out=2,
                      window_growth="restart")
    assert old.stats.settings["window_growth"] == "restart" and old.stats.restarts >= 5
    # a frictional chain too: its root functions have a slot for every sphere's
    # guard from the start (1 beyond the window), so their count stays
    fr = cn.simulate(CASES["mu=0.3 F_y=4 N=80"], 3e-3, rtol=1e-8, n_out=2)
    st = fr.stats.settings
    assert st["window_growth"] == "resize" and st["window_resizes"] >= 3
    assert fr.stats.restarts == 0 and fr.stats.rebuilds == fr.stats.events
    assert st["final_window"] == 80
    old = cn.simulate(CASES["mu=0.3 F_y=4 N=80"], 3e-3, rtol=1e-8, n_out=2,
                      window_growth="restart")
    assert old.stats.restarts >= 3
    # the same switches (sphere, modes) either way, marginal slips aside (a
    # slip of < 1 ns at the cap shows or not with rounding: test_events)
    keys = ["sphere", "from_mode", "to_mode"]
    a, b = without_marginal_slips(fr.events), without_marginal_slips(old.events)
    assert fr.events.size - a.size <= 4 and old.events.size - b.size <= 4
    assert np.array_equal(a[keys], b[keys])


@pytest.mark.rounding
def test_growth_by_restart_costs_accuracy_that_the_resize_keeps():
    # what the resize fixed: each restart at order 1 adds residual.  Over
    # seven tolerances around 1e-10 the geometric mean of restart / resize
    # measured 7.4 / 6.6 (numba / sundials vector ops; single samples 2.6 ..
    # 11.7, log spread ~0.45, of the mean ~0.17): 3 is ~4.6 spreads below
    chain = CASES["frictionless N=90 V0=0.6"]
    ratios = []
    for rtol in RTOLS[7:14]:
        fl = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)
        old = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2, window_growth="restart")
        ratios.append(old.energy_residual / fl.energy_residual)
    assert _gmean(ratios) > 3.0, np.round(ratios, 2)


def test_resize_where_it_cannot_be_done_is_named():
    with pytest.raises(ValueError, match="window_growth='resize' is not possible here: the "
                                         "backend is scikit-sundae"):
        cn.simulate(cn.Chain(n=20, mu=0.3), 1e-4, window_growth="resize", backend="sksundae")
    with pytest.raises(ValueError, match="window_growth must be one of"):
        cn.simulate(cn.Chain(n=20), 1e-4, window_growth="grow")


def test_resized_run_agrees_with_the_whole_chain():
    # the same physics: peaks, times and final state agree to the integration error
    chain = CASES["frictionless N=80 V0=0.88"]
    a = cn.simulate(chain, 3e-3, rtol=1e-12, n_out=31)
    b = cn.simulate(chain, 3e-3, rtol=1e-12, n_out=31, window=False)
    # rtol 1e-12 with atol 1e-14 of the scales: measured 3e-11 (velocities
    # relative to v0) and 2e-10 (peak times relative to the contact time);
    # the last sphere flies off at a constant speed after the wave has left
    # (its "peak" is a plateau, its time ill-defined: 7e-3 of a contact time)
    assert np.max(np.abs(a.v - b.v)) / chain.v0 < 1e-9
    assert np.max(np.abs(a.peak_time - b.peak_time)[:-1]) / chain.contact_time < 1e-8


def test_a_window_past_its_root_room_starts_a_new_instance(monkeypatch):
    # A contact law with branches has a guard per contact: the instance has
    # slots for the contacts of ROOT_ROOM spheres (or twice the window); a
    # window that outgrows them is a new CVODE instance (a restart) with more
    # room.  With the room cut to 16, a frictional Thornton chain takes that
    # path; the answer must stay that of the default room (the whole chain):
    # the same switches, the dissipated fraction to ~rtol (restart policies
    # measured 7.7e-10 apart at this rtol on the Hertz chain, test_events).
    # A Hertz chain's spheres have 8 root functions whatever the window
    # (_hybrid.guards): with the same small room it stays one instance.
    keys = ["sphere", "from_mode", "to_mode"]
    hertz = CASES["mu=0.3 F_y=4 N=80"]
    thornton = cn.Chain(n=80, mu=0.3, normal_force=4.0, contact="thornton", yield_pressure=2e9)
    whole = cn.simulate(thornton, 3e-3, rtol=1e-10, n_out=2)
    monkeypatch.setattr(cvode_module, "ROOT_ROOM", 16)
    small = cn.simulate(thornton, 3e-3, rtol=1e-10, n_out=2)
    assert whole.stats.restarts == 0 and small.stats.restarts >= 1
    assert small.stats.settings["final_window"] > 2 * 16
    a, b = without_marginal_slips(whole.events), without_marginal_slips(small.events)
    assert whole.events.size - a.size <= 4 and small.events.size - b.size <= 4
    assert np.array_equal(a[keys], b[keys])
    assert small.dissipated_fraction == pytest.approx(whole.dissipated_fraction, rel=1e-7)
    assert cn.simulate(hertz, 3e-3, rtol=1e-10, n_out=2).stats.restarts == 0


@pytest.mark.parametrize("chain, kw", [
    (CASES["mu=0.3 F_y=4 N=80"], {"rtol": 1e-8}),
    (cn.Chain(n=300, mu=0.05, normal_force=4.0), {"rtol": 1e-9, "record": [0, 5, 9]}),
    (cn.Chain.dimer(n=60, mu=0.3, normal_force=4.0), {"rtol": 1e-10}),
], ids=["paper", "long, columns", "dimer"])
def test_growth_inside_the_loop_is_the_python_growth(chain, kw, monkeypatch):
    # the compiled loop grows the window itself (_cvode_loop.grow_window)
    # where it can; where new arrays are needed it exits, Python makes them
    # and calls the same growth.  The reference is every growth through
    # Python (the record says the root functions have no slot in the loop):
    # leaving and re-entering the loop must not change the run, to the bit
    from chainode import _capi

    def run():
        return cn.simulate(chain, 3e-3, n_out=7, **kw)

    fast = run()
    grown = []
    grow = cvode_module.CvodeIntegrator._grow
    monkeypatch.setattr(cvode_module.CvodeIntegrator, "_grow",
                        lambda self, r, d: (grown.append(1), grow(self, r, d))[1])
    make = _capi.CApiStepper._make_record

    def python_growth(self, *a):
        make(self, *a)
        self.record[0]["grow_room"] = 0

    again = run()
    inside = fast.stats.settings["window_resizes"] - len(grown)
    monkeypatch.setattr(_capi.CApiStepper, "_make_record", python_growth)
    grown.clear()
    slow = run()
    # all of them in Python now; before, most in the loop (measured 5 of 6, 9 of 10, 4 of 4)
    assert slow.stats.settings["window_resizes"] == len(grown)
    assert inside >= 3
    for r in (again, slow):
        assert np.array_equal(r.events, fast.events)
        for name in ("x", "v", "s", "peak_velocity", "peak_time", "max_overlap"):
            assert np.array_equal(getattr(r, name), getattr(fast, name)), name
        assert r.energy_residual == fast.energy_residual
        assert r.stats.steps == fast.stats.steps
        assert r.stats.settings["final_window"] == fast.stats.settings["final_window"]
