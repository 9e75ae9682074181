"""The frictionless chain: Nesterenko's solitary wave and energy conservation."""

import numpy as np
import pytest

import chainode as cn

CHAIN = cn.Chain(n=80, mu=0.0, v0=0.88)


@pytest.fixture(scope="module")
def runs():
    return {
        "cvode": cn.simulate(CHAIN, 3e-3, rtol=1e-10, n_out=31),
        "cd": cn.simulate(CHAIN, 3e-3, "central_difference", dt=2e-8, n_out=31),
    }


@pytest.mark.parametrize("key", ["cvode", "cd"])
def test_wave_speed_matches_nesterenko(runs, key):
    chk = cn.wave_speed_check(runs[key], 10, 70)
    # the paper: 694.6 numerical vs 686.3 theory (1.2 %); the issue asks for 2 %
    assert abs(chk["relative_difference"]) < 0.02
    # and the absolute value is the paper's within 1.5 % (a different F_m rounding)
    assert chk["numerical"] == pytest.approx(694.6, rel=0.015)


def test_integrators_agree_on_the_wave(runs):
    a, b = runs["cvode"], runs["cd"]
    # CD at dt 2e-8 carries a relative error ~ (omega dt)^2 ~ 1e-7 in the pulse;
    # 1e-6 leaves a factor 10 of margin while catching any real disagreement
    np.testing.assert_allclose(a.peak_velocity, b.peak_velocity, rtol=0, atol=1e-6 * CHAIN.v0)
    fa, fb = a.max_contact_force, b.max_contact_force
    np.testing.assert_allclose(fa, fb, rtol=0, atol=1e-6 * fb.max())
    # peak times differ by ~1e-10 s over ~0.15 ms between the two integrators
    assert a.wave_speed() == pytest.approx(b.wave_speed(), rel=1e-6)


def test_no_friction_means_no_events_and_no_dissipation(runs):
    for r in runs.values():
        assert r.events.size == 0 and r.depth == 0
        assert r.dissipated_fraction == 0.0
        assert not np.any(r.s)


def test_energy_residual_bounds(runs):
    # CD at dt 2e-8: 1.05e-7 (order 2, see the convergence test), bound 1.5x.
    # CVODE (Adams) at rtol 1e-10 drifts steadily while the wave travels, at a
    # rate that depends on the order/step path it settles into: measured
    # 4.9e-9 with the window grown by resizing CVODE (no restart), 1.4e-8
    # with window=False (the whole chain: the error norm over 160 unknowns,
    # most at rest, is looser), 5e-8 when each growth restarted CVODE at
    # order 1 (window_growth="restart").  The bound is 2x the whole chain's.
    # (the CVODE bound is 6x the measured value, which moves with rounding
    # by up to ~2x at nearby tolerances: a single sample suffices here)
    assert runs["cvode"].energy_residual < 3e-8
    assert runs["cd"].energy_residual < 1.6e-7
    # the ledger time series carries the same information
    for r in runs.values():
        assert np.max(np.abs(r.energy["residual"])) <= r.energy_residual * (1 + 1e-9)


def _slope(h, err):
    return np.polyfit(np.log(h), np.log(err), 1)[0]


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_central_difference_energy_order_is_two(mu):
    # whole-step velocities (mean of the half steps) in the ledger: order 2,
    # with and without slip clipping (measured slopes 1.993 and 1.993).  A
    # ledger on half-step velocities would show order 1 and fail this.
    chain = cn.Chain(n=40, mu=mu)
    dts = np.array([4e-8, 2e-8, 1e-8])
    res = [cn.simulate(chain, 1e-3, "central_difference", dt=dt).energy_residual for dt in dts]
    assert _slope(dts, res) == pytest.approx(2.0, abs=0.1)


def test_central_difference_dissipation_order_with_clipping():
    # against CVODE at rtol 1e-12 (its own error ~1e-10, far below the CD
    # errors of 1e-8..1e-7 measured here); measured slope 1.89: clipping
    # inside a step costs a little of the second order
    chain = cn.Chain(n=40, mu=0.3)
    ref = cn.simulate(chain, 1e-3, rtol=1e-12).dissipated_fraction
    dts = np.array([8e-8, 4e-8, 2e-8, 1e-8])
    err = [abs(cn.simulate(chain, 1e-3, "central_difference", dt=dt).dissipated_fraction - ref)
           for dt in dts]
    assert 1.7 < _slope(dts, err) < 2.1
