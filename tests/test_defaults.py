"""The default CVODE run is exact: both ledgers close to its tolerance (issue 16)."""

import numpy as np
import pytest

import chainode as cn


@pytest.mark.rounding
def test_default_run_closes_the_momentum_ledger_to_its_tolerance():
    # the paper's case at rtol ~1e-10: momentum residual measured 4.7e-11
    # (restart at every switch, the default); 2.75e-7 with
    # restart="stick_to_slip".  The median over five tolerances around 1e-10
    # (the residual moves with rounding) must be below 1e-9
    chain = cn.Chain(n=80, mu=0.3, normal_force=4.0)
    res = [cn.simulate(chain, 3e-3, rtol=r, n_out=2)
           for r in 1e-10 * np.geomspace(0.8, 1.25, 5)]
    assert np.median([r.momentum_residual for r in res]) <= 1e-9
    assert np.median([r.energy_residual for r in res]) <= 2e-8  # measured 5.3e-9


@pytest.mark.rounding
def test_default_run_converges_to_the_answer_independent_codes_give():
    # F_y = 8 N: dissipated fraction at rtol 1e-13 (restart at every switch)
    # 0.9397988836895, which Assimulo, LSODA and diffrax implementations
    # agree with to 2e-11 .. 2e-10 (issue 16); the default at rtol ~1e-12
    # measured 3e-11 from it (stick_to_slip: 7.7e-10, a bias).  Median over
    # three tolerances within 1e-10
    chain = cn.Chain(n=80, mu=0.3, normal_force=8.0)
    best = 0.9397988836895
    got = [cn.simulate(chain, 3e-3, rtol=r, n_out=2).dissipated_fraction
           for r in 1e-12 * np.array([0.8, 1.0, 1.25])]
    assert abs(np.median(got) - best) <= 1e-10, np.array(got) - best


@pytest.mark.rounding
def test_switches_rebuild_the_history_instead_of_restarting_at_order_1():
    # restart="rebuild" (the default) goes on through every switch with
    # CVODE's order and step: restarts happen only where the window grows
    # (5-6 per run against 267-324 rebuilds), and it reaches the accuracy of
    # restart="always" (which independent codes agree with, issue 16) in
    # fewer steps.  Measured over five tolerances around 1e-8, F_y = 4 and
    # 8 N: steps 0.67-0.74 x; the geometric mean of |fraction error| ratios
    # 0.67 / 0.85 (one sample's ratio 0.54 .. 1.19, so a single pair is not
    # bounded; the mean of ten log-ratios has a spread of about 0.15, and
    # the bound 2 is about four of them above the measured 0.76).  The
    # reference is the rtol-1e-13 run restarted at every switch.
    ratios, steps = [], []
    for fy, best in ((4.0, 0.9537788897527), (8.0, 0.9397988836895)):
        chain = cn.Chain(n=80, mu=0.3, normal_force=fy)
        for rtol in 1e-8 * np.geomspace(0.8, 1.25, 5):
            a = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2, restart="always")
            b = cn.simulate(chain, 3e-3, rtol=rtol, n_out=2)
            assert b.stats.settings["restart"] == "rebuild"
            assert b.stats.restarts < 0.05 * b.stats.events  # only the window's growth
            assert b.stats.rebuilds > 0.5 * b.stats.events
            assert b.depth == a.depth
            ratios.append(abs(b.dissipated_fraction - best) / abs(a.dissipated_fraction - best))
            steps.append(b.stats.steps / a.stats.steps)
    assert np.exp(np.mean(np.log(ratios))) < 2.0, ratios
    assert np.median(steps) < 0.9, steps  # measured 0.67-0.74


def test_a_backend_that_cannot_rebuild_restarts_and_says_so():
    # scikit-sundae's API has no CVodeResizeHistory: every switch restarts,
    # and the run's settings name what was done
    chain = cn.Chain(n=12, mu=0.3, normal_force=4.0)
    r = cn.simulate(chain, 2e-4, rtol=1e-8, n_out=2, backend="sksundae")
    assert r.stats.settings["restart"] == "always"
    assert r.stats.rebuilds == 0 and r.stats.restarts > 0 and r.stats.events > 0
