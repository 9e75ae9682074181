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


def _hermite_numpy(f0, d0, c0, f1, d1, c1, h):
    """The quintic through the values, slopes and curvatures at 0 and h (numpy's solve)."""
    rows = []
    for t in (0.0, h):
        rows += [[t ** k for k in range(6)],
                 [k * t ** (k - 1) if k else 0.0 for k in range(6)],
                 [k * (k - 1) * t ** (k - 2) if k > 1 else 0.0 for k in range(6)]]
    return np.polynomial.Polynomial(np.linalg.solve(np.array(rows), [f0, d0, c0, f1, d1, c1]))


def test_segment_maximum_and_its_bound_against_numpy():
    # random segments with a +/- turn of the slope inside (what commit asks
    # about): hermite_max must find the quintic's maximum (the same quintic
    # built by numpy, its maximum on a grid of 2001 points refined by a second
    # grid of 2001 over the best cell's neighbours: the grid's own error is
    # ~(h / 2000^2)^2 |f''| / 8 < 1e-12 here, rel 1e-9 is far above it and far
    # below a wrong quintic's error), and hermite_bound must never lie below
    # it (it lets commit skip the search)
    rng = np.random.default_rng(7)
    h = 5e-7
    for _ in range(200):
        f0, f1 = rng.normal(0.0, 1.0, 2)
        d0, d1 = rng.uniform(0.0, 4e6), -rng.uniform(0.0, 4e6)
        c0, c1 = rng.normal(0.0, 1e13, 2)
        p = _hermite_numpy(f0, d0, c0, f1, d1, c1, h)
        grid = np.linspace(0.0, h, 2001)
        k = int(np.argmax(p(grid)))
        fine = np.linspace(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)], 2001)
        top = max(p(grid).max(), p(fine).max())
        off, val = obs.hermite_max(f0, d0, c0, f1, d1, c1, h)
        bound = obs.hermite_bound(f0, d0, c0, f1, d1, c1, h)
        assert 0.0 <= off <= h
        assert val == pytest.approx(p(off), rel=1e-9, abs=1e-12)
        assert bound >= top - 1e-12 * abs(top)
        if p.deriv()(grid).min() < 0 < p.deriv()(grid).max() and \
                np.sum(np.diff(np.sign(p.deriv()(grid))) != 0) == 1:
            # one turn of the slope: the bisection's maximum is the quintic's
            assert val == pytest.approx(top, rel=1e-9, abs=1e-9 * (abs(f0) + abs(f1)))
