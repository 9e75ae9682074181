"""The CVODE window costs no accuracy: growth by resizing CVODE's history."""

import numpy as np
import pytest

import chainode as cn

CASES = {  # the three chains (3 ms)
    "frictionless N=80 V0=0.88": cn.Chain(n=80, mu=0.0, v0=0.88),
    "frictionless N=90 V0=0.6": cn.Chain(n=90, mu=0.0, v0=0.6),
    "mu=0.3 F_y=4 N=80": cn.Chain(n=80, mu=0.3, normal_force=4.0),
}


@pytest.mark.parametrize("rtol", [1e-8, 1e-10, 1e-12])
@pytest.mark.parametrize("name", list(CASES))
def test_window_residual_within_1p5x_of_the_whole_chain(name, rtol):
    # the bound: window growth may not make the energy residual
    # worse than window=False by more than 1.5x.  Measured ratios (this
    # tree): frictionless 1.24 / 0.36 / 1.11 (N=80) and 1.07 / 1.23 / 1.22
    # (N=90), frictional 0.87 / 0.80 / 0.17.  Growth by restart (order 1,
    # window_growth="restart") measured 2.9 / 3.6 / 0.64 and 2.0 / 8.1 / 0.53.
    chain = CASES[name]
    a = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)
    b = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2, window=False)
    assert a.stats.settings["final_window"] == chain.n  # the window did grow to the end
    assert a.energy_residual <= 1.5 * b.energy_residual


def test_frictionless_growth_resizes_and_frictional_growth_restarts():
    fl = cn.simulate(CASES["frictionless N=90 V0=0.6"], 3e-3, rtol=1e-10, n_out=2)
    st = fl.stats.settings
    assert st["window_growth"] == "resize" and st["window_resizes"] >= 5
    assert fl.stats.restarts == 0  # no restart at all: one CVODE run from impact to end
    old = cn.simulate(CASES["frictionless N=90 V0=0.6"], 3e-3, rtol=1e-10, n_out=2,
                      window_growth="restart")
    assert old.stats.settings["window_growth"] == "restart" and old.stats.restarts >= 5
    assert old.energy_residual > 3 * fl.energy_residual  # what the resize fixed (measured 6.6x)
    fr = cn.simulate(CASES["mu=0.3 F_y=4 N=80"], 1e-3, rtol=1e-8, n_out=2)
    assert fr.stats.settings["window_growth"] == "restart"


def test_resize_where_it_cannot_be_done_is_named():
    with pytest.raises(ValueError, match="window_growth='resize' is not possible here: the "
                                         "chain is frictional"):
        cn.simulate(cn.Chain(n=20, mu=0.3), 1e-4, window_growth="resize")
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
