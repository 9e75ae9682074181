"""The accuracy study and chainode.compare: orders, monotone errors, references."""

import json

import numpy as np
import pytest

import chainode as cn
from chainode.study.__main__ import main


@pytest.fixture(scope="module")
def acc(tmp_path_factory):
    d = tmp_path_factory.mktemp("acc")
    assert main(["accuracy", "--quick", "--out", str(d), "--quiet"]) == 0
    return json.loads((d / "accuracy" / "summary.json").read_text())


def test_orders_of_the_central_difference(acc):
    o = acc["orders"]
    # whole-step ledger: order 2 (measured 1.99 everywhere); a half-step
    # ledger would give 1 and fail
    for case in o.values():
        assert case["cd_energy_residual"] == pytest.approx(2.0, abs=0.1)
    # with slip clipping the dissipated fraction converges at a measured
    # 1.9-2.1 (quick case); below 1.7 would mean the clipping lost an order
    assert 1.7 < o["mu0.3_F4"]["cd_dissipated_fraction"] < 2.6


def test_cvode_error_falls_with_rtol(acc):
    rows = [r for r in acc["runs"] if r["case"] == "mu0.3_F4" and r["integrator"] == "adams"]
    rows.sort(key=lambda r: -r["setting"])
    errs = [r["dissipated_fraction"] for r in rows]  # rtol 1e-4, 1e-6, 1e-8, 1e-10
    # from 1e-6 on, each 100x in rtol lowers the error ~70x (4.8e-6, 6.9e-8,
    # 9.8e-10); at 1e-4 CVODE's step is bounded by max_step (the contact
    # time / 20) for most of the run (494 steps; 415 at max_step all the
    # way), at 1e-6 for about half of it (810), so those two errors are of a
    # size and their order is rounding: over 7 rtols from
    # r / 1.5 to 1.5 r, geometric mean 6.0e-6 at 1e-4 (samples 1.3e-6 ..
    # 1.7e-5) against 4.9e-6 at 1e-6 (3.7e-6 .. 7.3e-6).  (Growth by restart
    # had hidden that with an error of 3.5e-4 at 1e-4.)  So 1e-4 is only
    # asked to be above 1e-8, where the margin is ~40x.
    assert errs[1] > errs[2] > errs[3], errs
    assert errs[0] > errs[2], errs
    res = [r["energy_residual"] for r in rows]
    assert res[0] > 100 * res[-1]


def test_reference_is_self_consistent(acc):
    for name, ref in acc["references"].items():
        # rtol 1e-11 against 1e-12: measured <= 1e-9; the Richardson value of
        # the two finest CD runs agrees to ~1e-8 at the quick sweep's dt
        assert ref["self_check_errors"]["dissipated_fraction"] < 1e-8, name
        assert ref["richardson_difference"] < 1e-6, name
        assert ref["energy_residual"] < 1e-9, name


def test_compare_library_function():
    chain = cn.Chain(n=30, mu=0.5, normal_force=6.0)
    rows = cn.compare(chain, 1e-3, rtols=(1e-5, 1e-8), dts=(4e-8, 2e-8), first=5, last=25)
    assert [r["method"] for r in rows] == ["cvode"] * 2 + ["central_difference"] * 2
    for r in rows:
        for q in cn.compare.__globals__["QUANTITIES"]:
            assert q in r
        assert r["wall_time"] > 0 and r["rhs_evals"] > 0
    cv, cd = rows[:2], rows[2:]
    assert cv[0]["dissipated_fraction"] > cv[1]["dissipated_fraction"]
    # CD halves dt: order 2 means ~4x smaller error (3-5 allowed for the clipping)
    ratio = cd[0]["dissipated_fraction"] / cd[1]["dissipated_fraction"]
    assert 3.0 < ratio < 5.5
    assert np.isfinite(cd[1]["switch_times"])


def test_compare_takes_option_records():
    with pytest.raises(TypeError, match=r"variants\['fast'\]"):
        cn.compare(cn.Chain(n=10), 1e-4, variants={"fast": {"rtol": 1e-3}}, dts=())
    with pytest.raises(TypeError, match="nonlin_conv"):
        cn.CvodeOptions(nonlin_conv=0.8)  # unknown field, named


@pytest.mark.rounding
def test_compare_runs_the_loose_corrector():
    chain = cn.Chain(n=30, mu=0.5, normal_force=6.0)
    loose = cn.CvodeOptions(nonlin_conv_coef=0.8)
    gaps = []
    # the right-hand sides per step are counts that move with rounding: the
    # bound is on the median over three rtols about 1e-8 (1e-8 / 1.2, 1e-8,
    # 1.2e-8); over five from 1e-8 / 1.5 to 1.5e-8 the gap was 0.536-0.575
    # (1.83-1.86 per step against 1.28-1.30)
    for rtol in (1e-8 / 1.2, 1e-8, 1.2e-8):
        rows = cn.compare(chain, 1e-3, rtols=(rtol,), dts=(),
                          variants={"adams": cn.CvodeOptions(), "adams_c0.8": loose})
        a, b = rows
        assert (a["integrator"], b["integrator"]) == ("adams", "adams_c0.8")
        # both still accurate to well within the rtol 1e-8 error level
        assert a["dissipated_fraction"] < 1e-5 and b["dissipated_fraction"] < 1e-5
        gaps.append(a["rhs_evals"] / a["steps"] - b["rhs_evals"] / b["steps"])
    # one corrector pass instead of about two: fewer right-hand sides per step
    assert np.median(gaps) > 0.3, gaps


def test_headline_picks_do_not_depend_on_timings():
    # each variant: the loosest setting reaching the target, whatever the times
    from chainode.study._accuracy_tables import best_cvode, cheapest

    def row(integ, setting, res, wall, rhs):
        return {"method": "cvode", "integrator": integ, "setting": setting,
                "energy_residual": res, "wall_time": wall, "rhs_evals": rhs}

    rows = [row("adams", 1e-10, 2e-9, 0.040, 30000), row("adams", 1.5e-11, 8e-10, 0.090, 42000),
            row("adams", 1e-11, 5e-10, 0.050, 50000),  # a lucky fast timing: not picked
            row("adams_c0.8", 1e-10, 7e-10, 0.047, 25000)]
    b = cheapest(rows, "energy_residual", 1e-9)
    assert b["cvode-adams"]["setting"] == 1.5e-11 and b["cvode-adams_c0.8"]["setting"] == 1e-10
    # variants within 10 % of the fastest median are tied: fewest right-hand sides wins
    b["cvode-adams"] = {**b["cvode-adams"], "wall_time": 0.045}
    assert best_cvode(b)["integrator"] == "adams_c0.8"  # 25000 < 42000 rhs
    b["cvode-adams"] = {**b["cvode-adams"], "wall_time": 0.030, "rhs_evals": 42000}
    assert best_cvode(b)["integrator"] == "adams"  # clearly faster: the timing decides
