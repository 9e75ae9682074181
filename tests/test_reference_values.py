"""Absolute values of the paper's chains, committed with their provenance.

Every other friction test compares the integrators with each other; an error
they share (the physics is written once) passes those.  These compare both
against values computed once (tests/data/paper_cases.json: CVODE at rtol
1e-12 restarted at every switch, cross-checked against the central
difference at dt = 2.5e-9 s; regenerate with tests/data/make_paper_cases.py
only for a deliberate change of the model, and say so).
"""

import json
import math
import os

import numpy as np
import pytest

import chainode as cn

DATA = json.load(open(os.path.join(os.path.dirname(__file__), "data", "paper_cases.json")))
CASES = list(DATA["cases"])

# measured against the committed values (max over the three cases):
#   CVODE rtol 1e-10: dissipated 8.9e-9 rel, peaks 1.5e-8 m/s, onsets 1.1e-11 s, speed 9.6e-8
#   CD dt 2e-8: dissipated 1.8e-8 rel, peaks 7.1e-8 m/s, onsets 1.5e-10 s, speed 6.9e-8
# bounds ~3x those; one wall instead of two moves the dissipated fraction by 10 %
BOUNDS = {"cvode": dict(df=3e-8, pv=5e-8, slip=1e-10, ws=3e-7),
          "central_difference": dict(df=6e-8, pv=2.5e-7, slip=5e-10, ws=2e-7)}


@pytest.fixture(scope="module", params=CASES)
def case(request):
    v = DATA["cases"][request.param]
    chain = cn.Chain(**v["chain"])
    runs = {"cvode": cn.simulate(chain, v["t_end"], rtol=1e-10, n_out=3),
            "central_difference": cn.simulate(chain, v["t_end"], "central_difference",
                                              dt=2e-8, n_out=3)}
    return v["cvode"], v["cd"], runs


def test_the_committed_values_agree_with_each_other(case):
    ref, cd, _ = case
    # the two integrators at their finest, against each other: 3e-10 measured
    assert ref["dissipated_fraction"] == pytest.approx(cd["dissipated_fraction"], rel=1e-8)
    assert ref["depth"] == cd["depth"]


@pytest.mark.parametrize("method", ["cvode", "central_difference"])
def test_both_integrators_reproduce_the_committed_values(case, method):
    ref, _, runs = case
    r, b = runs[method], BOUNDS[method]
    assert r.depth == ref["depth"]
    d = ref["dissipated_fraction"]
    assert abs(r.dissipated_fraction - d) <= b["df"] * max(d, 1e-300)
    for s, v in ref["peak_velocity"].items():
        assert abs(r.peak_velocity[int(s) - 1] - v) <= b["pv"], s
    for s, t in ref["first_slip_time"].items():
        if t is None:
            assert not r.slipped[int(s) - 1], s
        else:
            assert abs(r.first_slip_time[int(s) - 1] - t) <= b["slip"], s
    if ref["wave_speed_10_70"] is None:  # the wave died before sphere 70
        assert math.isnan(r.wave_speed(10, 70))
    else:
        assert r.wave_speed(10, 70) == pytest.approx(ref["wave_speed_10_70"], rel=b["ws"])
    if method == "cvode":
        assert r.events.size == ref["events"]


def test_central_difference_interpolates_every_switch_time():
    # stick -> slip where s reaches the cap, slip -> stick where v changes
    # sign, both inside the step: measured against CVODE at rtol 1e-12,
    # 5.1e-11 s at dt = 2e-8 and 1.3e-11 s at 1e-8 (order 2, all 131
    # switches); without the interpolation the error is up to dt
    c = cn.Chain(n=40, mu=0.3, normal_force=4.0)
    ref = cn.simulate(c, 1e-3, rtol=1e-12, n_out=2)
    keys = ["sphere", "from_mode", "to_mode"]
    errs = []
    for dt in (2e-8, 1e-8):
        r = cn.simulate(c, 1e-3, "central_difference", dt=dt, n_out=2)
        k = 0
        while k < min(ref.events.size, r.events.size) and \
                ref.events[keys][k] == r.events[keys][k]:
            k += 1
        assert k >= 40  # the first switches of both kinds match one to one
        back = ref.events["from_mode"][:k] != 0
        assert back.sum() >= 10  # slip -> stick switches among them
        errs.append(np.abs(r.events["t"][:k] - ref.events["t"][:k]).max())
    assert errs[1] < 4e-11 and errs[0] < 1.5e-10
    assert errs[0] / errs[1] > 3.0  # second order
