"""CVODE against the central-difference reference on frictional chains."""

import numpy as np
import pytest

import chainode as cn

CASES = [
    cn.Chain(n=80, mu=0.3, normal_force=4.0),
    cn.Chain(n=60, mu=0.5, normal_force=8.0),
    cn.Chain(n=50, mu=0.1, normal_force=6.0, v0=0.5),
]


@pytest.fixture(scope="module", params=range(len(CASES)), ids=["mu.3F4", "mu.5F8", "mu.1F6"])
def pair(request):
    c = CASES[request.param]
    return (c, cn.simulate(c, 3e-3, rtol=1e-10, n_out=31),
            cn.simulate(c, 3e-3, "central_difference", dt=2e-8, n_out=31))


def test_same_depth(pair):
    _, a, b = pair
    assert a.depth == b.depth > 0


def test_dissipated_fraction_agrees(pair):
    _, a, b = pair
    # CD at dt 2e-8 has a dissipation error ~2e-8 relative (order 1.9, see
    # test_frictionless); CVODE at rtol 1e-10 is better; 1e-5 is the issue's
    # requirement and is met with a margin of ~100
    assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, rel=1e-5)
    assert 0.0 < a.dissipated_fraction < 1.0


@pytest.mark.rounding
def test_energy_residual(pair):
    c, a, b = pair
    # CVODE's residual near its tolerance moves with rounding: measured at
    # seven tolerances 1e-10 x 0.7 .. 1.4 on these cases 2.2e-9 .. 7.2e-9
    # (max / median up to 2.3); the median of five is bounded, 3x its
    # largest measured value (5.1e-9)
    res = [a.energy_residual] + [cn.simulate(c, 3e-3, rtol=r, n_out=2).energy_residual
                                 for r in 1e-10 * np.array([0.8, 0.9, 1.1, 1.25])]
    assert np.median(res) < 1.5e-8, res
    # the central difference's fixed step: its truncation error, not
    # rounding (measured ~1e-7 at dt 2e-8; order 2, test_frictionless)
    assert b.energy_residual < 2e-7


def test_same_slipped_spheres_and_onsets(pair):
    c, a, b = pair
    assert np.array_equal(a.slipped, b.slipped)
    s = a.slipped
    # CD detects the onset inside the step it occurs in and interpolates:
    # measured 1.5e-10 s at dt 2e-8 on the paper's chains (order 2, see
    # test_reference_values); 1e-9 s is 6x that and 20x below dt
    np.testing.assert_allclose(a.first_slip_time[s], b.first_slip_time[s], rtol=0, atol=1e-9)


def test_wave_metrics_agree(pair):
    c, a, b = pair
    reached = a.peak_velocity > 1e-3 * c.v0
    # CD's O(dt^2) error on peak velocities at dt 2e-8 is up to 3e-7 v0 here
    # (it shrinks towards the CVODE values as dt -> 2.5e-9); 1e-6 v0 is 3x that
    np.testing.assert_allclose(a.peak_velocity, b.peak_velocity, rtol=0, atol=1e-6 * c.v0)
    # peak times: parabola through CD steps vs Hermite on CVODE steps
    np.testing.assert_allclose(a.peak_time[reached], b.peak_time[reached], rtol=0, atol=1e-8)
    f = b.max_contact_force
    np.testing.assert_allclose(a.max_contact_force, f, rtol=0, atol=1e-5 * f.max())


def test_friction_work_is_the_sum_per_sphere(pair):
    _, a, b = pair
    for r in (a, b):
        # the same sums in another order (1e-12), and the last ledger frame is
        # taken at t_end where the open slips are closed the same way (1e-9)
        assert r.friction_work == pytest.approx(r.friction_work_sphere.sum(), rel=1e-12)
        assert r.energy["friction"][-1] == pytest.approx(r.friction_work, rel=1e-9)
        assert np.all(r.friction_work_sphere >= 0.0)
        # a sphere that never slipped did no friction work
        assert not np.any(r.friction_work_sphere[~r.slipped])


def test_shear_never_exceeds_the_cap(pair):
    c, a, b = pair
    for r in (a, b):
        # the stick guard fires at s_max (1 + 1e-12) plus the root tolerance: 1e-9
        # is ample; a slipping sphere holds s = +-s_max exactly (to rounding)
        assert np.max(np.abs(r.s)) <= c.s_max * (1 + 1e-9)
        slipping = r.mode != 0
        np.testing.assert_allclose(np.abs(r.s[slipping]), c.s_max, rtol=1e-12)
