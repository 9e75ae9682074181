"""Peak tracking on sparse samples: the same maxima as sampling every step."""

import numpy as np
import pytest

import chainode as cn
from chainode import _observer as obs

T_EVAL = np.linspace(0.0, 2e-3, 11)


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_sparse_samples_match_every_step(mu):
    chain = cn.Chain(n=50, mu=mu, normal_force=4.0)
    every = cn.simulate(chain, 2e-3, t_eval=T_EVAL, rtol=1e-11, sample_dt=0.0)
    sparse = cn.simulate(chain, 2e-3, t_eval=T_EVAL, rtol=1e-11)
    assert sparse.stats.settings["sample_dt"] == pytest.approx(
        obs.SAMPLE_FRACTION * chain.contact_time)
    # the samples do not feed back into the integration: identical trajectory
    assert np.array_equal(every.events, sparse.events)
    assert np.array_equal(every.x, sparse.x)
    # interpolation error ~1e-12 of the amplitude at contact_time/100 (see
    # SAMPLE_FRACTION); measured here <= 3e-11: bound 1e-9, far below the
    # integration error at this rtol (~1e-8 on peaks)
    moved = every.peak_velocity > 1e-3 * every.peak_velocity.max()
    np.testing.assert_allclose(sparse.peak_velocity[moved], every.peak_velocity[moved],
                               rtol=1e-9)
    hit = every.max_overlap > 1e-3 * every.max_overlap.max()
    np.testing.assert_allclose(sparse.max_overlap[hit], every.max_overlap[hit], rtol=1e-9)
    # the residual is taken at every step end either way (its sums are
    # ordered differently in the sparse path: last bits)
    assert sparse.energy_residual == pytest.approx(every.energy_residual, rel=1e-6)


@pytest.mark.parametrize("n", [10, 20, 50])
def test_free_end_sphere_peak_is_its_plateau(n):
    # the last sphere is pushed, then flies off at constant speed: its maximum
    # is the final velocity, not an overshoot of the interpolant across the
    # contact's opening
    # (with a non-strict sign test the peak of the last sphere comes out
    # 5.8e-7 and 3.8e-7 too high for n = 10 and 50; n = 20 happens not to show it)
    chain = cn.Chain(n=n, mu=0.0)
    r = cn.simulate(chain, 1.5e-3, t_eval=np.linspace(0.0, 1.5e-3, 4), rtol=1e-11)
    assert r.x[-1, -1] - r.x[-1, -2] > 0.0  # the last contact is open at the end
    assert r.peak_velocity[-1] == pytest.approx(r.v[-1, -1], rel=1e-12)
