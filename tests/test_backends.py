"""The two CVODE backends integrate the same model with the same CVODE."""

import numpy as np
import pytest

import chainode as cn
from chainode import _capi

pytestmark = pytest.mark.skipif(not _capi.available(), reason="CVODE C API not found")

CHAIN = cn.Chain(n=50, mu=0.5, normal_force=6.0)


@pytest.mark.parametrize("integrator", ["adams", "bdf"])
def test_capi_and_sksundae_agree(integrator):
    a = cn.simulate(CHAIN, 2e-3, rtol=1e-10, backend="capi", integrator=integrator)
    b = cn.simulate(CHAIN, 2e-3, rtol=1e-10, backend="sksundae", integrator=integrator)
    assert a.stats.settings["backend"] == "capi" and b.stats.settings["backend"] == "sksundae"
    keys = ["sphere", "from_mode", "to_mode"]
    assert np.array_equal(a.events[keys], b.events[keys])
    # fixed-point vs Newton iterations: different roundoff paths, both within
    # ~1e-9 of the converged answer at rtol 1e-10
    assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, rel=1e-7)
    np.testing.assert_allclose(a.events["t"], b.events["t"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.peak_velocity, b.peak_velocity, rtol=0, atol=1e-7)
    assert a.stats.steps > 0 and b.stats.steps > 0


def test_cvode_error_falls_with_rtol():
    ref = cn.simulate(CHAIN, 2e-3, rtol=1e-12)
    errs = [abs(cn.simulate(CHAIN, 2e-3, rtol=r).dissipated_fraction - ref.dissipated_fraction)
            for r in (1e-6, 1e-8, 1e-10)]
    assert errs[0] > errs[1] > errs[2]


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_output_grid_does_not_change_the_integration(mu):
    # the loop takes one CVODE step at a time and writes frames by dense
    # output, so the output times cannot steer the steps or the root search:
    # identical events, peaks and residual, bit for bit
    chain = CHAIN.replace(mu=mu)
    a = cn.simulate(chain, 2e-3, t_eval=np.linspace(0.0, 2e-3, 21), rtol=1e-9)
    b = cn.simulate(chain, 2e-3, t_eval=[0.0, 2e-3], rtol=1e-9)
    assert np.array_equal(a.events, b.events)
    assert np.array_equal(a.x[[0, -1]], b.x) and np.array_equal(a.v[[0, -1]], b.v)
    assert np.array_equal(a.peak_velocity, b.peak_velocity)
    assert a.energy_residual == b.energy_residual
    assert (a.stats.steps, a.stats.rhs_evals, a.stats.restarts) == \
        (b.stats.steps, b.stats.rhs_evals, b.stats.restarts)


def test_loop_grows_event_log_and_window():
    # n = 600: the event log (4096 to start) must grow before the first root
    # (room for 8 switching rounds of every sphere), and the window grows;
    # the result is that of the whole chain integrated from the start
    chain = cn.Chain(n=600, mu=0.3, normal_force=4.0)
    t_eval = np.linspace(0.0, 1.5e-3, 7)
    a = cn.simulate(chain, 1.5e-3, t_eval=t_eval, rtol=1e-8)
    b = cn.simulate(chain, 1.5e-3, t_eval=t_eval, rtol=1e-8, window=False)
    assert a.stats.events > 0 and 30 < a.stats.settings["final_window"] < 600
    assert b.stats.settings["final_window"] == 600
    keys = ["sphere", "from_mode", "to_mode"]
    assert np.array_equal(a.events[keys], b.events[keys])
    # different CVODE instances (restarted at each growth): agreement to the
    # integration error at rtol 1e-8 (switch times ~1e-9 s, see test_events)
    np.testing.assert_allclose(a.events["t"], b.events["t"], rtol=0, atol=1e-8)
