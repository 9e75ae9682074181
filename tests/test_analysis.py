"""Wave metrics on hand-made results: numbering, depth, speeds, pulses, fits, stages."""

import dataclasses
import math

import numpy as np
import pytest

import chainode as cn
from chainode import analysis
from chainode.study import wave_law

N = 6
BASE = cn.simulate(cn.Chain(n=N, mu=0.3), 1e-5, n_out=2)  # the shapes; values replaced


def fake(**fields):
    return dataclasses.replace(BASE, **fields)


def test_depth_is_the_paper_number_of_the_farthest_slipping_sphere():
    nan = math.nan
    r = fake(first_slip_time=np.array([nan, 1e-5, nan, 2e-5, nan, nan]))
    assert list(r.slipped) == [False, True, False, True, False, False]
    assert r.depth == 4  # array index 3 is sphere 4 (striker = 1)
    assert fake(first_slip_time=np.full(N, nan)).depth == 0


def test_wave_speed_numbering():
    # peaks 1e-4 s apart per sphere: 2 R per 1e-4 s = 180 m/s
    pt = np.arange(N) * 1e-4
    r = fake(peak_time=pt, peak_velocity=np.full(N, 0.5))
    # exact up to the rounding of the peak times' difference (1e-12: ample)
    assert r.wave_speed(2, 5) == pytest.approx(2 * 9e-3 * 3 / 3e-4, rel=1e-12)
    # sphere 5 never reached (no positive peak): no speed
    pv = np.array([0.9, 0.5, 0.4, 0.3, 0.0, 0.0])
    assert math.isnan(fake(peak_time=pt, peak_velocity=pv).wave_speed(2, 5))
    with pytest.raises(ValueError, match="first"):
        r.wave_speed(5, 2)


def test_main_wave_stops_at_the_floor_or_when_overtaken():
    pt = np.arange(N) * 1e-4
    pv = np.array([0.88, 0.6, 0.4, 0.2, 1e-4, 1e-5])  # below 1e-3 v0 from sphere 5
    mw = analysis.main_wave(fake(peak_time=pt, peak_velocity=pv))
    assert (mw["depth"], mw["reason"]) == (4, "amplitude")
    pt2 = pt.copy()
    pt2[3] = pt2[2] - 1e-6  # sphere 4 peaks before sphere 3: a later wave took over
    mw = analysis.main_wave(fake(peak_time=pt2, peak_velocity=np.full(N, 0.5)))
    assert (mw["depth"], mw["reason"]) == (3, "overtaken")


def test_local_wave_speed_of_a_uniform_wave():
    pt = np.arange(N) * 2e-5
    k, v = analysis.local_wave_speed(fake(peak_time=pt, peak_velocity=np.full(N, 0.5)), span=1)
    # centred over 2 spheres: 2 R 2 / (2 * 2e-5) = 2 R / 2e-5 = 900 m/s at spheres 3..5
    assert list(k) == [3.0, 4.0, 5.0]
    np.testing.assert_allclose(v, 2 * 9e-3 / 2e-5, rtol=1e-12)  # rounding only


def test_leading_pulse_is_caught_up_by_a_larger_second_wave():
    # sphere i (array index >= 1): main pulse at 0.1 i of amplitude 1 / i, then a
    # second pulse of 0.3 at t = 0.9; from sphere 5 (index 4, 1/4 < 0.3) the
    # second wave is the larger: the main wave lives to sphere 4
    t = np.linspace(0.0, 1.0, 2001)
    v = np.zeros((t.size, N))
    for i in range(1, N):
        v[:, i] = np.exp(-((t - 0.1 * i) / 0.01) ** 2) / i + 0.3 * np.exp(-((t - 0.9) / 0.01) ** 2)
    lp = analysis.leading_pulse(fake(t=t, v=v))
    assert (lp["depth"], lp["reason"]) == (4, "caught up")
    # frames 5e-4 apart: a peak is found on the grid, at most 2.5e-4 off (1e-3
    # in time), where a Gaussian of width 0.01 is lower by <= (2.5e-4/0.01)^2
    # = 6e-4 (1e-3 relative); the second pulse adds < 1e-300 there
    np.testing.assert_allclose(lp["amplitude"][1:4], [1.0, 0.5, 1 / 3], rtol=1e-3)
    np.testing.assert_allclose(lp["time"][1:4], [0.1, 0.2, 0.3], atol=1e-3)


def test_power_law_fit_recovers_an_exact_law():
    x = np.geomspace(1.0, 100.0, 7)
    f = analysis.power_law_fit(x, 3.0 * x ** -0.7)  # exact data: rounding only (1e-12)
    assert f["exponent"] == pytest.approx(-0.7, abs=1e-12)
    assert f["prefactor"] == pytest.approx(3.0, rel=1e-12)
    assert f["exponent_stderr"] < 1e-12 and f["points"] == 7
    # 1 % multiplicative noise over two decades: the slope moves by about
    # 0.01 / log(100) ~ 2e-3, and so does its standard error (both < 0.01)
    noisy = analysis.power_law_fit(x, 3.0 * x ** -0.7 * (1 + 0.01 * np.sin(np.arange(7))))
    assert 0.0 < noisy["exponent_stderr"] < 0.01 and abs(noisy["exponent"] + 0.7) < 0.01
    assert math.isnan(analysis.power_law_fit([1.0, 2.0], [1.0, 2.0])["exponent"])


def test_wave_law_stages_without_a_stage_3():
    chain = cn.Chain()
    f = np.geomspace(50.0, 200.0, 10)
    v = np.array([cn.nesterenko_speed(chain, x) for x in f])  # all on formula (7): stage 1
    st = wave_law.stages(chain, np.arange(2, 12), f, v)  # before: IndexError
    assert st["stage1_end_sphere"] == 11 and st["stage3_start_sphere"] is None
    assert wave_law.stages(chain, np.arange(2, 4), f[:2], v[:2])["stage3_slope"] is None


def test_wave_law_stages_finds_a_new_line():
    chain = cn.Chain()
    f = np.geomspace(200.0, 1.0, 40)
    v = np.array([cn.nesterenko_speed(chain, x) for x in f])
    v[20:] = v[20] * (f[20:] / f[20]) ** 0.4  # a steeper law from point 20 on
    st = wave_law.stages(chain, np.arange(2, 42), f, v)
    # the fit is over exact power-law points (rounding only); the start may
    # sit a point or two off the kink, where the two laws are within the
    # stage tolerance of each other
    assert st["stage3_slope"] == pytest.approx(0.4, abs=1e-9)
    assert 20 <= st["stage3_start_sphere"] - 2 <= 22
