"""Inputs that gave wrong numbers with no warning (issue 16), each at its cause."""

import json
import math

import numpy as np
import pytest

import chainode as cn
from chainode import central
from chainode.store import Store, canonical, key_of
from chainode.sweep import case_key

# ---------------------------------------------------------------- damping


def test_damped_chain_outside_its_stable_step_is_refused_and_inside_it_agrees():
    ch = cn.Chain(n=20, damping=1e-3)
    undamped = cn.stability_limit(cn.Chain(n=20))
    # the input: 0.1 x the undamped limit passed and blew up
    with pytest.raises(ValueError, match="stability limit.*damping=0.001"):
        cn.simulate(ch, 5e-4, "central_difference", dt=0.1 * undamped)
    limit = cn.stability_limit(ch)
    ref = cn.simulate(ch, 5e-4, rtol=1e-10)
    r = cn.simulate(ch, 5e-4, "central_difference", dt=0.9 * limit)
    assert r.depth == ref.depth == 16
    # measured 1.7e-5 relative at 0.9 x the limit (the scheme's
    # damping error at this very large A); 1e-4 is ~6x that
    assert r.dissipated_fraction == pytest.approx(ref.dissipated_fraction, rel=1e-4)


def test_damped_stability_limit_against_the_undamped_bound_and_its_asymptote():
    # the linearised stiffest mode, from the formulas written here: omega^2 =
    # 4 k_c / m with k_c = 1.5 Kn sqrt(2 delta_0), delta_0 the head-on
    # collision overlap (5/4 m_eff v0^2 / Kn)^(2/5); contact damping A k_c
    # gives the mode a damping rate c = A omega^2.  Undamped: 2 / omega.  The
    # scheme takes damping explicitly (a truncated series in b = c dt / 2),
    # stable only while b is of order 1: dt ~ 2 / (A omega^2) for A omega >> 1.
    base = cn.Chain(n=20, mu=0.0)  # no wall spring in the mode
    m = 2200 * 4 / 3 * math.pi * 9e-3**3
    d0 = (1.25 * (m / 2) * 0.88**2 / 3.3e9) ** 0.4
    omega = math.sqrt(4 * 1.5 * 3.3e9 * math.sqrt(2 * d0) / m)
    assert cn.stability_limit(base) == pytest.approx(2 / omega, rel=1e-12)
    for a in (1e-3, 1e-4):
        lim = cn.stability_limit(cn.Chain(n=20, mu=0.0, damping=a))
        # measured 0.993 for both; the asymptote is an order-of-magnitude law
        assert 0.5 < lim / (2 / (a * omega**2)) < 2.0
    assert cn.stability_limit(cn.Chain(n=20, damping=1e-3)) == pytest.approx(
        0.1 * cn.stability_limit(cn.Chain(n=20, damping=1e-4)), rel=2e-3)  # measured equal
    # light damping (A omega << 1) leaves the undamped limit
    assert cn.stability_limit(cn.Chain(n=20, mu=0.0, damping=1e-8)) == \
        cn.stability_limit(base)


def test_damped_chain_beyond_the_limit_does_blow_up(monkeypatch):
    # the limit is not needlessly small by orders of magnitude: 20x past it
    # the scheme does blow up (measured: stable to 5x, Hertz energy 600 E0 at 8x)
    ch = cn.Chain(n=20, damping=1e-3)
    limit = cn.stability_limit(ch)
    monkeypatch.setattr(central, "stability_limit", lambda chain, force_scale=2.0: 1.0)
    r = cn.simulate(ch, 5e-4, "central_difference", dt=20 * limit, n_out=11)
    assert np.max(np.abs(r.energy["hertz"])) > 10 * ch.energy_in


# ---------------------------------------------------------------- store keys


def test_keys_see_every_value_of_an_array_and_numbers_not_their_type():
    a = np.full(2001, 9e-3)
    b = a.copy()
    b[1000] = 9.0000001e-3  # in the middle: numpy's text abbreviates it away
    assert key_of({"radius": a}) != key_of({"radius": b})
    assert key_of({"radius": a}) == key_of({"radius": list(a)})
    c = a.copy()
    c[7] = np.nextafter(c[7], 1.0)  # one ulp, beyond any printing precision
    assert key_of({"radius": a}) != key_of({"radius": c})
    assert key_of({"v0": 1}) == key_of({"v0": 1.0}) == key_of({"v0": np.float64(1.0)})
    assert key_of({"n": np.int64(40)}) == key_of({"n": 40})
    with pytest.raises(TypeError, match="type object"):
        key_of({"x": object()})


def test_sweep_of_two_chains_differing_in_the_middle_runs_both(tmp_path):
    n = 1201
    a = np.full(n, 9e-3)
    b = a.copy()
    b[600:] = 6e-3
    cases = [{"n": n, "t_end": 2e-5, "radius": a, "n_out": 3, "rtol": 1e-6},
             {"n": n, "t_end": 2e-5, "radius": b, "n_out": 3, "rtol": 1e-6}]
    res = cn.sweep(cases, tmp_path / "s", jobs=1, quiet=True)
    assert res.computed == 2 and res.records[0]["key"] != res.records[1]["key"]


# every key of a case: a changed value must change the key (a case that
# differs only there must never share a record)
CASE = {"n": 20, "t_end": 1e-4, "method": "cvode", "n_out": 11, "record": "auto"}
CHANGES = {
    "n": 21, "t_end": 2e-4, "n_out": 12, "record": "none", "method": "central_difference",
    "v0": 0.5, "mu": 0.2, "normal_force": 3.0, "radius": 8e-3, "density": 2000.0,
    "youngs_modulus": 70e9, "poisson_ratio": 0.2, "kn": 3e9, "kt_ratio": 0.3,
    "far_end": "wall", "precompression": 1.0, "damping": 1e-8, "side_walls": "hertz",
    "rtol": 1e-10, "atol": 1e-12, "integrator": "bdf", "max_step": 1e-7, "max_order": 5,
    "backend": "sksundae", "restart": "stick_to_slip", "max_events": 10,
    "vector_ops": "sundials", "nonlin_conv_coef": 0.5, "window": False,
    "window_growth": "restart", "sample_dt": 0.0, "zeno_switches": 4, "zeno_window": 1e-9,
    "settle_rounds": 3, "max_steps": 1000, "dt": 1e-9, "end_gap": 1e-7, "ledger_every": 7,
    "wall_poisson_ratio": 0.3, "wall_youngs_modulus": 200e9, "peak_samples": 8,
    "accuracy": 1e-6,
    # a law and its parameter come together (Thornton needs its yield pressure)
    "contact": {"contact": "thornton", "yield_pressure": 1e9},
    "yield_pressure": {"contact": "thornton", "yield_pressure": 2e9},
    "wall_friction": "mindlin_deresiewicz",
}
#: what a change in JOINT is measured against (the same law, another parameter)
JOINT_BASE = {"yield_pressure": {"contact": "thornton", "yield_pressure": 1e9}}


def test_every_case_parameter_changes_the_key():
    from chainode.case import ALL_KEYS

    # the list above is every key a case has (a new key must be added there)
    assert sorted(ALL_KEYS) == sorted(CHANGES)
    base = case_key(CASE)
    for k, v in CHANGES.items():
        change = v if isinstance(v, dict) else {k: v}
        assert case_key(dict(CASE, **change)) != case_key(dict(CASE, **JOINT_BASE.get(k, {}))), k
    assert case_key(dict(CASE, **JOINT_BASE["yield_pressure"])) != base


# ---------------------------------------------------------------- records


def test_a_record_is_used_only_under_its_own_key_for_its_own_case(tmp_path):
    c1 = {"n": 10, "t_end": 5e-5, "n_out": 3, "mu": 0.3}
    c2 = dict(c1, mu=0.5)
    out = tmp_path / "s"
    first = cn.sweep([c1, c2], out, jobs=1, quiet=True)
    k1, k2 = (r["key"] for r in first.records)
    folder = out / "cases"
    # a record copied over another's key: not that case's, recomputed
    (folder / f"{k2}.json").write_text((folder / f"{k1}.json").read_text())
    again = cn.sweep([c1, c2], out, jobs=1, quiet=True)
    assert again.computed == 1 and again.records[1]["case"]["mu"] == 0.5
    # ... even a well-formed one: c1's record re-keyed as c2's, checksum and all
    rec = json.loads((folder / f"{k1}.json").read_text())
    rec.pop("checksum")
    rec["key"] = k2
    Store(folder).put(k2, rec)
    assert cn.sweep([c1, c2], out, jobs=1, quiet=True).records[1]["case"]["mu"] == 0.5
    # a record with an edited number: its checksum fails, recomputed
    rec = json.loads((folder / f"{k1}.json").read_text())
    true = rec["dissipated_fraction"]
    rec["dissipated_fraction"] = 0.5
    (folder / f"{k1}.json").write_text(json.dumps(rec))
    third = cn.sweep([c1, c2], out, jobs=1, quiet=True)
    assert third.computed == 1 and third.records[0]["dissipated_fraction"] == true


def test_store_round_trip_keeps_the_record_and_checks_it(tmp_path):
    st = Store(tmp_path)
    st.put("k", {"key": "k", "a": [1.0, 2.5], "b": None, "c": np.arange(3)})
    assert st.get("k") == {"key": "k", "a": [1.0, 2.5], "b": None, "c": [0, 1, 2]}
    st.put("other", {"key": "k"})  # a record that names another key than its file's
    assert st.get("other") is None


def test_study_cache_detects_an_edited_metadata_value(tmp_path):
    from chainode.study._runner import Case, Runner

    case = Case(cn.Chain(n=10, mu=0.3), 5e-5, n_out=3, label="c")
    run = Runner(str(tmp_path), jobs=1, quiet=True)
    true = run.run([case])[0].friction_work
    path = run.path(case)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["__meta__"]))
    meta["friction_work"] = 123.0
    arrays["__meta__"] = np.array(json.dumps(meta))
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    again = Runner(str(tmp_path), jobs=1, quiet=True)
    assert again.run([case])[0].friction_work == true and again.damaged == 1


# ---------------------------------------------------------------- record= slices


@pytest.mark.parametrize("method, opts", [("cvode", {"rtol": 1e-8}),
                                          ("central_difference", {"dt": 2e-8})])
@pytest.mark.parametrize("sl", [slice(None, None, -1), slice(30, 0, -3), slice(3, 27, 4)])
def test_record_slices_in_any_order_equal_all_for_those_spheres(method, opts, sl):
    ch = cn.Chain(n=40, mu=0.3, normal_force=4.0)
    full = cn.simulate(ch, 3e-4, method, n_out=31, **opts)
    part = cn.simulate(ch, 3e-4, method, n_out=31, record=sl, **opts)
    want = np.unique(np.arange(40)[sl])
    np.testing.assert_array_equal(part.recorded, want)
    for name in ("x", "v", "s", "mode"):
        np.testing.assert_array_equal(getattr(part, name), getattr(full, name)[:, want],
                                      err_msg=name)


# ---------------------------------------------------------------- t_eval past t_end


@pytest.mark.parametrize("method", ["cvode", "central_difference"])
def test_output_times_a_rounding_past_t_end_stop_at_t_end(method):
    T = 1e-4
    k = next(k for k in range(3, 200) if (np.arange(k) * (T / (k - 1)))[-1] > T)
    t_eval = np.arange(k) * (T / (k - 1))
    assert t_eval[-1] > T  # the input of the issue: 1 ulp past
    ch = cn.Chain(n=10, mu=0.3)
    r = cn.simulate(ch, T, method, t_eval=t_eval)
    assert r.t_end == T and r.t[-1] == T
    exact = cn.simulate(ch, T, method, t_eval=np.linspace(0.0, T, k))
    assert r.dissipated_fraction == exact.dissipated_fraction


# ---------------------------------------------------------------- continuity


def _hertz_kn(r1, r2, y=72e9, nu=0.17):
    theta = 3 * (1 - nu**2) / (4 * y)
    return math.sqrt(r1 * r2 / (r1 + r2)) / (2 * theta)


def test_constructors_are_continuous_through_the_papers_values():
    q1 = cn.Chain.tapered(10, 1.0).kn_contacts
    q_near = cn.Chain.tapered(10, 0.9999999).kn_contacts
    np.testing.assert_allclose(q_near, q1, rtol=1e-6)
    np.testing.assert_allclose(q1, _hertz_kn(9e-3, 9e-3), rtol=1e-12)
    d1 = cn.Chain.dimer(10, radius=(9e-3, 9e-3)).kn_contacts
    d_near = cn.Chain.dimer(10, radius=(9e-3, 9.000001e-3)).kn_contacts
    np.testing.assert_allclose(d_near, d1, rtol=1e-6)
    s1 = cn.Chain(n=10).with_striker(radius=9e-3).kn_contacts
    s_near = cn.Chain(n=10).with_striker(radius=9.000001e-3).kn_contacts
    np.testing.assert_allclose(s_near, s1, rtol=1e-6)
    # the paper's chain alone keeps the paper's rounded Kn
    assert cn.Chain().kn == cn.PAPER_KN == 3.3e9
    assert canonical(cn.Chain.tapered(4, 1.0).as_dict()["kn"]) == "hertz"


# ---------------------------------------------------------------- depth_map fits


def test_depth_map_fits_recover_known_exponents_from_synthetic_depths():
    from chainode.study.depth_map import _global_fit, collapse

    rng = np.random.default_rng(7)
    c = np.repeat(np.geomspace(0.05, 5.0, 12), 4)
    v = np.tile([0.3, 0.6, 1.2, 2.4], 12)
    b, g, a = -0.95, 1.17, 40.0
    noise = np.exp(rng.normal(0.0, 0.01, c.size))  # 1 % scatter
    d = a * c**b * v**g * noise
    fit = _global_fit(c, v, d)
    # the least-squares standard error at 1 % scatter over 48 points is ~3e-3
    assert fit["exponent_c"] == pytest.approx(b, abs=0.01)
    assert fit["exponent_v0"] == pytest.approx(g, abs=0.01)
    assert fit["prefactor"] == pytest.approx(a, rel=0.05)
    assert fit["r2"] > 0.999 and fit["points"] == 48
    # its standard error: sigma / sqrt(sum (log C - mean)^2) (the design is
    # balanced, log C and log V0 uncorrelated); the estimate of sigma from 45
    # residual degrees of freedom is within ~10 % (one sigma) of 0.01
    lc = np.log(c)
    want = 0.01 / math.sqrt(np.sum((lc - lc.mean()) ** 2))
    assert fit["exponent_c_stderr"] == pytest.approx(want, rel=0.35)
    ratio, x, f = collapse(c, v, d, fit)
    assert ratio == pytest.approx(g / -b, rel=0.02)
    np.testing.assert_allclose(x, v**ratio / c)
    assert f["exponent"] == pytest.approx(-b, abs=0.01) and f["r2"] > 0.999
