"""The third integrator (``method="scipy"``) and the registry it was added through.

``chainode.scipy_ivp`` was written against the checklist of
``chainode.Integrator`` alone, in numpy (no compiled kernel of chainode runs
in it).  Here it is checked against closed forms written in the test, against
CVODE at a tight tolerance, and the registry is checked to hand every
registered method to everything that offers a choice of method.  (The
contract tests parametrised over ``cn.METHODS`` elsewhere, on failures,
partial results, progress, shapes and NetCDF, run it too.)
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

import chainode as cn
from chainode import registry
from chainode.case import ALL_KEYS, Case

PAPER = cn.Chain(n=80, mu=0.3, normal_force=8.0)


@pytest.fixture(scope="module")
def paper_pair():
    """The paper's case, 3 ms: CVODE's tight reference and the scipy integrator at rtol 1e-10."""
    ref = cn.simulate(PAPER, 3e-3, "cvode", rtol=1e-12, restart="always", n_out=31)
    sc = cn.simulate(PAPER, 3e-3, "scipy", rtol=1e-10, n_out=31)
    return ref, sc


def test_head_on_collision_is_hertz():
    # two equal spheres, no walls: velocities exchange; Hertz's closed forms
    # d_max = (5 m_eff v^2 / (4 k))^(2/5), reached at t = (d_max / v) I with
    # I = int_0^1 dx / sqrt(1 - x^(5/2)) (Johnson, Contact Mechanics, 11.2)
    c = cn.Chain(n=2, mu=0.0)
    m, k, v = c.masses, float(c.kn_contacts[0]), c.v0
    m_eff = m[0] * m[1] / (m[0] + m[1])
    d_max = (5.0 * m_eff * v**2 / (4.0 * k)) ** 0.4
    i_half = quad(lambda x: 1.0 / math.sqrt(1.0 - x**2.5), 0.0, 1.0)[0]
    r = cn.simulate(c, 3 * c.contact_time, "scipy", rtol=1e-10, n_out=3)
    # measured 5.7e-10 v0 at rtol 1e-10 (DOP853's global error); 20x that
    assert abs(r.v[-1, 0]) < 1e-8 * v and abs(r.v[-1, 1] - v) < 1e-8 * v
    # the peak is found on the dense output (4 samples per step and a
    # parabola): measured 5e-9 relative in d_max, 3e-9 in its time
    assert r.max_overlap[0] == pytest.approx(d_max, rel=1e-7)
    assert r.max_overlap_time[0] == pytest.approx(i_half * d_max / v, rel=1e-6)
    assert r.events.size == 0 and r.energy_residual < 1e-8  # measured 1.1e-9


def test_paper_case_agrees_with_cvode(paper_pair):
    ref, sc = paper_pair
    # the same switches, in the same order, at the same times
    keys = ["index", "from_mode", "to_mode"]
    assert sc.events.size == ref.events.size > 200
    assert np.array_equal(sc.events[keys], ref.events[keys])
    # switch times: measured 1e-10 s apart at most (4 ulps of bisection on a
    # dense output whose error is ~rtol); 1e-8 s is 2e-4 of a contact time
    assert np.max(np.abs(sc.events["t"] - ref.events["t"])) < 1e-8
    assert sc.depth == ref.depth == 56
    # dissipated fraction: measured 1.3e-8 at rtol 1e-10 (2.4e-7 at 1e-9,
    # 6.5e-9 at 1e-11: the scipy solver's error, falling with rtol); 1e-7
    assert abs(sc.dissipated_fraction - ref.dissipated_fraction) < 1e-7
    # frames: measured 6.6e-8 v0 at most
    assert np.max(np.abs(sc.v - ref.v)) < 1e-6 * PAPER.v0
    # peaks on 4 samples per step + a parabola: measured 1.7e-5 v0
    assert np.max(np.abs(sc.peak_velocity - ref.peak_velocity)) < 1e-4 * PAPER.v0


def test_both_ledgers_close(paper_pair):
    _, sc = paper_pair
    # energy: measured 1.9e-8 at rtol 1e-10 (the ledger's terms are exact
    # functions of a state whose error is ~rtol: 50x margin for other CPUs)
    assert sc.energy_residual < 1e-6
    # momentum: the impulses are integrated with the state; measured 4e-15
    assert sc.momentum_residual < 1e-10
    assert np.all(np.abs(sc.momentum["residual"]) <= sc.momentum_residual)
    # the friction work is 2 mu F_y times the distance slid, per slip: the
    # ledger's friction term at the end equals the per-sphere sum
    assert sc.energy["friction"][-1] == pytest.approx(sc.friction_work, rel=1e-12)


def test_every_scipy_solver_runs_the_same_switches():
    c = cn.Chain(n=12, mu=0.3, normal_force=4.0)
    base = cn.simulate(c, 3e-4, "scipy", rtol=1e-9, n_out=3)
    for solver in ("RK45", "Radau", "LSODA"):
        r = cn.simulate(c, 3e-4, "scipy", rtol=1e-9, integrator=solver, n_out=3)
        assert np.array_equal(r.events[["index", "to_mode"]], base.events[["index", "to_mode"]])
        # (each its own error ~1e-8 at rtol 1e-9; measured 6.1e-9 apart at most)
        assert abs(r.dissipated_fraction - base.dissipated_fraction) < 1e-6
        assert r.stats.settings["integrator"] == solver


def test_registry_hands_each_method_to_everything_that_offers_a_choice():
    import subprocess
    import sys

    assert registry.METHODS == cn.METHODS == ("cvode", "central_difference", "scipy")
    for name, cls in registry.INTEGRATORS.items():
        assert cls.name == name and issubclass(cls, cn.Integrator)
        fields = [f.name for f in cls.Options.FIELDS]
        assert cls.accuracy_option in fields and cls.label
        assert set(fields) <= set(ALL_KEYS)  # flat keys of the run command and the sweeps
        case = Case.from_keys({"n": 10, "t_end": 1e-5, "method": name})
        assert type(case.options) is cls.Options
    out = subprocess.run([sys.executable, "-m", "chainode.study", "--help"],
                         capture_output=True, text=True)
    assert "{cvode,central_difference,scipy}" in out.stdout
    # compare runs every method asked for at its own accuracy setting
    rows = cn.compare(cn.Chain(n=10, mu=0.3), 1e-4, rtols=(1e-8,), dts=(2e-8,),
                      methods=cn.METHODS)
    assert [(r["method"], r["integrator"]) for r in rows] == [
        ("cvode", "adams"), ("central_difference", "leapfrog"), ("scipy", "scipy")]
    assert all(r["depth"] == 0 for r in rows)  # (the depth's error: all agree)


def test_an_unregistered_integrator_class_runs_as_a_method():
    class Quiet(cn.ScipyIntegrator):  # a new integrator, not (yet) registered
        name = "quiet"

    c = cn.Chain(n=8, mu=0.3)
    r = cn.simulate(c, 5e-5, Quiet, n_out=3)
    assert r.stats.method == "quiet"
    with pytest.raises(ValueError, match=r"method must be one of .* or an Integrator subclass"):
        cn.simulate(c, 5e-5, "quiet")
    with pytest.raises(TypeError, match="ScipyOptions"):
        cn.simulate(c, 5e-5, Quiet, options=cn.CvodeOptions())
