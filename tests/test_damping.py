"""Contact damping against a reference integration written here (scipy DOP853).

The restitution coefficient of two equal viscoelastic spheres (Brilliantov et
al. 1996: ``F = Kn (delta^1.5 + 1.5 A delta^0.5 delta')``, never tensile),
integrated as one ODE in the overlap by scipy with the contact's opening as a
terminal event: a reference that shares no code with chainode.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import chainode as cn

# A = 1e-6 s: strong enough that the damping dominates the scheme's error
# (at 2e-8 s the elastic part does, and one fixed-point pass instead of two
# converged as well: slope 1.64 against 1.62)
A, V0, KN = 1e-6, 0.88, 3.3e9
M_EFF = 2200 * 4 / 3 * math.pi * 9e-3**3 / 2


def _reference_restitution(a=A, v0=V0):
    def rhs(t, y):
        d, dd = y
        if d <= 0.0:
            return [dd, 0.0]
        return [dd, -max(KN * (d**1.5 + 1.5 * a * math.sqrt(d) * dd), 0.0) / M_EFF]

    def opens(t, y):
        return y[0] if t > 0.0 else 1.0

    opens.terminal, opens.direction = True, -1
    sol = solve_ivp(rhs, [0.0, 1e-3], [0.0, v0], method="DOP853", rtol=1e-13, atol=1e-20,
                    events=opens)
    return -sol.y_events[0][0][1] / v0


@pytest.fixture(scope="module")
def pair():
    ch = cn.Chain(n=2, mu=0.0, v0=V0, damping=A)
    return ch, _reference_restitution()


def _restitution(r):
    return (r.v[-1, 1] - r.v[-1, 0]) / V0


@pytest.mark.rounding
def test_cvode_restitution_equals_the_reference(pair):
    ch, e_ref = pair
    # measured -5.8e-11, 2.4e-11, 1.4e-11 at rtol 1e-12, 0.8e-12, 1.25e-12
    # (the error moves with the step sequence): the median of the three
    # within 2e-10
    errs = [_restitution(cn.simulate(ch, 3 * ch.contact_time, rtol=r, n_out=3)) - e_ref
            for r in (0.8e-12, 1e-12, 1.25e-12)]
    assert abs(np.median(errs)) < 2e-10, errs
    assert 0.9 < e_ref < 1.0


def test_central_difference_damping_converges_at_order_1p5_on_the_restitution(pair):
    # measured errors 9.2e-7, 1.18e-7, 1.49e-8 at t_c/2000, /8000, /32000:
    # slope 1.49.  The order is 1.5, not 2: the damping force grows like
    # sqrt(delta) from the contact's closing and is clipped to zero before it
    # opens, two kinks that a fixed step straddles (docs/chains.md).  One
    # fixed-point pass instead of two: 5.7e-7, 2.6e-7, 7.9e-8, slope 0.72.
    ch, e_ref = pair
    dts = ch.contact_time / np.array([2000.0, 8000.0, 32000.0])
    errs = [abs(_restitution(cn.simulate(ch, 3 * ch.contact_time, "central_difference",
                                         dt=dt, n_out=3)) - e_ref) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 1.3 < slope < 1.8, (slope, errs)
    assert errs[-1] < 3e-8


def test_central_difference_damping_work_is_second_order_and_the_references(pair):
    # the work the damping did: (1 - e^2) of the relative kinetic energy
    # m_eff v0^2 / 2 (the reference's e); the ledger closes with it at second
    # order (trapezoid rule on whole-step powers: measured 2.47e-6, 1.56e-7,
    # 9.83e-9 at t_c/500, /2000, /8000, slope 1.99; a rectangle rule would
    # leave first order)
    ch, e_ref = pair
    lost = (1 - e_ref**2) * M_EFF * V0**2 / 2
    ks = np.array([500.0, 2000.0, 8000.0])
    runs = [cn.simulate(ch, 3 * ch.contact_time, "central_difference",
                        dt=ch.contact_time / k, n_out=3) for k in ks]
    res = [r.energy_residual for r in runs]
    slope = -np.polyfit(np.log(ks), np.log(res), 1)[0]
    assert 1.8 < slope < 2.2, (slope, res)
    # the damping work at t_c/8000 against the reference's loss: the
    # restitution error there (1.2e-7) over 1 - e (~0.1): ~1e-6 relative
    assert runs[-1].energy["damping"][-1] == pytest.approx(lost, rel=1e-5)
