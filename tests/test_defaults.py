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
