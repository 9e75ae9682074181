"""simulate(accuracy=): the cheapest run for a requested error of the dissipated fraction.

The work-precision model (chainode._work_precision_data) was measured by
tools/fit_work_precision.py on five training cases; here it is checked on
cases it was not fitted to, against CVODE at rtol 1e-13 with
restart="always" (which Assimulo, LSODA and diffrax implementations agree
with to 2e-11 .. 2e-10, issue 16: far below the accuracies asked here).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

import chainode as cn
from chainode import work_precision as wp
from chainode._work_precision_data import CASES
from chainode.case import CaseError

T_END = 3e-3
#: not among the training cases (CASES): other N, mu, F_y; a tapered chain
HELD_OUT = {
    "N 100, mu 0.3, F_y 6": cn.Chain(n=100, mu=0.3, normal_force=6.0),
    "N 100, mu 0.2, F_y 3": cn.Chain(n=100, mu=0.2, normal_force=3.0),
    "tapered 0.99": cn.Chain.tapered(n=50, q=0.99, mu=0.3, normal_force=4.0),
}
ACCURACIES = [1e-4, 1e-6, 1e-8]
#: each request also made 0.8 .. 1.25 times as large: an error moves with rounding
#: (on another CPU, by up to its own size), so the bounds below are on medians
PERTURB = [0.8, 0.9, 1.0, 1.1, 1.25]


@pytest.fixture(scope="module")
def held_out():
    out = {}
    for name, chain in HELD_OUT.items():
        ref = cn.simulate(chain, T_END, rtol=1e-13, restart="always", n_out=11)
        for acc in ACCURACIES:
            out[name, acc] = (ref, [cn.simulate(chain, T_END, accuracy=acc * f, n_out=11)
                                    for f in PERTURB])
    return out


def test_the_held_out_cases_are_not_training_cases():
    assert not set(HELD_OUT) & set(CASES)


@pytest.mark.parametrize("acc", ACCURACIES)
@pytest.mark.parametrize("name", list(HELD_OUT))
def test_the_requested_accuracy_is_reached_on_cases_the_model_has_not_seen(held_out, name,
                                                                           acc):
    ref, runs = held_out[name, acc]
    to_request, to_estimate = [], []
    for f, r in zip(PERTURB, runs):
        est = r.error_estimate
        actual = abs(r.dissipated_fraction - ref.dissipated_fraction)
        assert r.depth == ref.depth  # exact (the depth is the same on every machine)
        # the run's estimate: below the request by construction (a rerun, or a note says not)
        assert est["estimate"] <= acc * f
        assert not [n for n in r.notes if n.startswith(("accuracy", "partial", "dt="))]
        assert est["requested"] == acc * f and est["runs"] >= 1
        assert est["method"] in ("cvode", "central_difference")
        to_request.append(actual / (acc * f))
        to_estimate.append(actual / est["estimate"])
    # measured over these nine groups of five (model refitted in session 16): medians
    # of actual / request 0.003-0.56 (single runs up to 0.71; 0.003-0.44 and 0.62
    # with the first fit): the bound is the promise itself
    assert np.median(to_request) <= 1.0
    # the estimate is an upper estimate of the error: medians of actual / estimate
    # 0.011-0.95 (single runs up to 1.00; 0.011-0.89 and 0.95 with the first fit);
    # 1.5 leaves room for other CPUs
    assert np.median(to_estimate) <= 1.5


def test_loose_accuracy_goes_to_the_central_difference_and_tight_to_cvode(held_out):
    """Where the model says each is cheaper (tools/fit_work_precision.py's table)."""
    name, plain = "N 100, mu 0.3, F_y 6", PERTURB.index(1.0)
    assert held_out[name, 1e-4][1][plain].error_estimate["method"] == "central_difference"
    assert held_out[name, 1e-8][1][plain].error_estimate["method"] == "cvode"
    assert held_out[name, 1e-8][1][plain].stats.method == "cvode"


def _table(cd_cost):
    """A made-up model: CVODE error = rtol, cost 1; CD error = (dt/t_c)^2, cost cd_cost."""
    return {"cvode": [(t, t, True, 1.0, t) for t in (1e-4, 1e-6, 1e-8)],
            "central_difference": [(f, f * f, True, cd_cost, f * f) for f in (1e-1, 1e-2, 1e-3)]}


def test_choose_takes_the_cheaper_method_and_interpolates(monkeypatch):
    monkeypatch.setattr(wp, "RESIDUAL_FACTOR", {"cvode": 1.0, "central_difference": 1.0})
    chain = cn.Chain(n=20)
    monkeypatch.setattr(wp, "TABLE", _table(0.5))
    c = wp.choose(chain, 1e-3, 1e-5 / wp.FIRST_AIM)
    assert c.method == "central_difference"
    # error (dt / t_c)^2 = 1e-5 between the grid's 1e-4 and 1e-6: dt = t_c sqrt(1e-5),
    # made a divisor of t_end (1e-3 s: a step smaller by at most dt / t_end)
    dt = chain.contact_time * 1e-5 ** 0.5
    assert dt * (1 - dt / 1e-3) <= c.value <= dt
    assert 1e-3 / c.value == pytest.approx(round(1e-3 / c.value), abs=1e-6)
    monkeypatch.setattr(wp, "TABLE", _table(2.0))
    c = wp.choose(chain, 1e-3, 1e-5 / wp.FIRST_AIM)
    assert (c.method, c.option) == ("cvode", "rtol") and c.value == pytest.approx(1e-5)
    c = wp.choose(chain, 1e-3, 1e-5 / wp.FIRST_AIM, method="central_difference")
    assert c.method == "central_difference"  # (method= restricts the choice)


def test_a_setting_whose_depth_was_wrong_is_never_chosen(monkeypatch):
    monkeypatch.setattr(wp, "RESIDUAL_FACTOR", {"cvode": 1.0, "central_difference": 1.0})
    table = _table(0.5)
    table["central_difference"][0] = (1e-1, 1e-2, False, 0.5, 1e-2)  # depth wrong at t_c/10
    monkeypatch.setattr(wp, "TABLE", table)
    c = wp.choose(cn.Chain(n=20), 1e-3, 1.0, method="central_difference")
    dt = cn.Chain(n=20).contact_time * 1e-2  # the next one (made a divisor of t_end)
    assert dt * (1 - dt / 1e-3) <= c.value <= dt


def test_bad_accuracies_are_refused_by_name():
    chain = cn.Chain(n=20)
    for bad in (0.0, -1e-6, float("nan"), "1e-6", True):
        with pytest.raises(ValueError, match="accuracy"):
            cn.simulate(chain, 1e-4, accuracy=bad)
    with pytest.raises(ValueError, match="accuracy=1e-14 is tighter"):
        cn.simulate(chain, 1e-4, accuracy=1e-14)
    with pytest.raises(ValueError, match="do not set rtol"):
        cn.simulate(chain, 1e-4, accuracy=1e-6, rtol=1e-8)
    with pytest.raises(ValueError, match="do not set dt"):
        cn.simulate(chain, 1e-4, "central_difference", accuracy=1e-4,
                    options={"dt": 1e-8})
    with pytest.raises(ValueError, match="no data for method='scipy'"):
        cn.simulate(chain, 1e-4, "scipy", accuracy=1e-6)


class _Run:
    """A stand-in for simulate: residual rtol x ``gain`` (an estimate the model did not
    expect), at least ``floor``."""

    def __init__(self, gain, floor=0.0):
        self.gain, self.floor, self.rtols = gain, floor, []

    def __call__(self, choice):
        self.rtols.append(choice.value)
        r = type("R", (), {})()
        r.energy_residual = max(choice.value * self.gain, self.floor)
        r.notes, r.error_estimate = [], None
        return r


def test_a_run_short_of_the_request_is_repeated_tighter_then_noted():
    choice = wp.Choice("cvode", "rtol", 1e-8, 1e-7, 1.0)
    run = _Run(gain=100.0)  # estimate 1.1e-6 at rtol 1e-8, for a request of 1e-7
    r = wp.run_for_accuracy(run, choice, 1e-7)
    est = r.error_estimate
    assert est["runs"] == len(run.rtols) == 2  # tightened once, by the measured order
    est1 = wp.RESIDUAL_FACTOR["cvode"] * 100.0 * 1e-8  # the first run's estimate
    # (the same arithmetic as run_for_accuracy's: rel 1e-12 is rounding only)
    assert run.rtols[1] == pytest.approx(
        1e-8 / (est1 / (wp.AIM * 1e-7)) ** (1 / wp.ORDER["cvode"]), rel=1e-12)
    assert est["estimate"] <= 1e-7 and not r.notes and est["rtol"] == run.rtols[-1]
    run = _Run(gain=100.0, floor=1e-6)  # never reached: RETRIES more runs, then a note
    r = wp.run_for_accuracy(run, choice, 1e-7)
    assert len(run.rtols) == wp.RETRIES + 1 and r.error_estimate["estimate"] > 1e-7
    assert r.notes and r.notes[0].startswith("accuracy=1e-07 not reached")


def test_a_case_with_accuracy_round_trips_and_runs():
    case = cn.Case.from_keys({"n": 30, "mu": 0.3, "normal_force": 4.0, "t_end": 5e-4,
                              "accuracy": 1e-7})
    assert case.method is None and case.method_name == "auto"
    assert cn.Case.from_keys(case.keys()) == case
    assert "method" not in case.keys() and case.keys()["accuracy"] == 1e-7
    r = case.run()
    assert r.error_estimate["requested"] == 1e-7
    with pytest.raises(CaseError, match="accuracy without method"):
        cn.Case.from_keys({"n": 30, "t_end": 5e-4, "accuracy": 1e-7, "max_events": 10})
    with pytest.raises(CaseError, match="do not set rtol"):
        cn.Case.from_keys({"n": 30, "t_end": 5e-4, "accuracy": 1e-7, "method": "cvode",
                           "rtol": 1e-9})
    with pytest.raises(CaseError, match="accuracy"):
        cn.Case.from_keys({"n": 30, "t_end": 5e-4, "accuracy": -1.0})


def test_the_estimate_is_kept_by_netcdf_and_the_run_command(tmp_path):
    path = tmp_path / "r.nc"
    out = subprocess.run([sys.executable, "-m", "chainode", "run", "--n", "30", "--mu", "0.3",
                          "--normal-force", "4", "--t-end", "5e-4", "--accuracy", "1e-6",
                          "--json", "--save", str(path)], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    est = summary["error_estimate"]
    assert est["requested"] == 1e-6 and est["estimate"] <= 1e-6
    back = cn.load(path)
    assert back.error_estimate == est
    assert np.isfinite(back.dissipated_fraction)


def test_a_step_that_does_not_divide_t_end_is_not_called_a_partial_result():
    """The central difference ends at its step nearest t_end: said so, not "partial"."""
    chain = cn.Chain(n=20, mu=0.3, normal_force=4.0)
    for dt, steps in ((2.78e-8, 3597), (2.79e-8, 3584)):  # 1e-4 / dt = 3597.1 / 3584.2
        r = cn.simulate(chain, 1e-4, "central_difference", dt=dt, n_out=3)
        assert r.stats.steps == steps and r.t_end == steps * dt
        assert not [n for n in r.notes if n.startswith("partial")]
        assert [n for n in r.notes if n.startswith(f"dt={dt:.6g} s does not divide t_end")]
    r = cn.simulate(chain, 1e-4, "central_difference", dt=1e-8, n_out=3)  # divides: no note
    assert r.t_end == 1e-4 and not r.notes
    # accuracy= picks a dt that divides t_end
    r = cn.simulate(cn.Chain(n=60, mu=0.3, normal_force=6.0), 3e-3, accuracy=1e-4, n_out=3)
    # (t_end / n steps x n: equal to t_end but for the rounding of one division)
    assert r.stats.method == "central_difference" and r.t_end == pytest.approx(3e-3, rel=1e-12)


def test_the_run_command_says_what_the_accuracy_chose():
    out = subprocess.run([sys.executable, "-m", "chainode", "run", "--n", "30", "--mu", "0.3",
                          "--normal-force", "4", "--t-end", "5e-4", "--accuracy", "1e-7"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("accuracy 1.0e-07 asked: ")]
    assert line and "estimated error of the dissipated fraction" in line[0], out.stdout


def test_a_sweep_takes_accuracy_as_an_axis(tmp_path):
    cases = [{"n": 20, "mu": 0.3, "normal_force": 4.0, "t_end": 2e-4, "accuracy": a}
             for a in (1e-4, 1e-8)]
    out = cn.sweep(cases, tmp_path / "s", jobs=1, quiet=True)
    recs = out.records
    assert [r["status"] for r in recs] == ["ok", "ok"]
    assert len({r["key"] for r in recs}) == 2  # the accuracy is part of the case's key
    # each within its accuracy of the true value: within their sum of each other
    assert abs(recs[0]["dissipated_fraction"] - recs[1]["dissipated_fraction"]) <= 1e-4 + 1e-8
