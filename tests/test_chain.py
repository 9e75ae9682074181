import math

import pytest

from chainode import Chain, hertz_kn


def test_defaults_are_the_papers_table_1():
    c = Chain()
    assert (c.n, c.mu, c.normal_force, c.v0) == (80, 0.3, 4.0, 0.88)
    assert (c.radius, c.density, c.youngs_modulus, c.poisson_ratio) == (9e-3, 2200.0, 72e9, 0.17)
    assert c.kn == 3.3e9


def test_kn_from_materials_matches_model_md():
    # MODEL.md: the table values give 3.32e9 (rounded to 3.3e9 in the paper)
    # 3.3158e9 is the formula evaluated by hand to 5 digits: 1e-4 is that rounding
    assert hertz_kn(9e-3, 72e9, 0.17) == pytest.approx(3.3158e9, rel=1e-4)
    assert Chain(kn="hertz").kn == pytest.approx(hertz_kn(9e-3, 72e9, 0.17), rel=1e-15)


def test_coulomb_cap_is_consistent():
    c = Chain(mu=0.5, normal_force=6.0)
    # F_y = Kn delta_w^1.5, s_max = 7 mu delta_w / 2 and k_t s_max = mu F_y (rounding only)
    assert c.kn * c.wall_overlap**1.5 == pytest.approx(6.0, rel=1e-14)
    assert c.s_max == pytest.approx(3.5 * 0.5 * c.wall_overlap, rel=1e-14)
    assert c.k_t * c.s_max == pytest.approx(0.5 * 6.0, rel=1e-14)
    assert c.mass == pytest.approx(2200 * 4 / 3 * math.pi * 9e-3**3, rel=1e-15)


@pytest.mark.parametrize("kw", [dict(mu=0.0), dict(normal_force=0.0)])
def test_frictionless_limits(kw):
    c = Chain(**kw)
    assert not c.frictional
    assert c.s_max == 0.0


@pytest.mark.parametrize(
    "kw, exc, name",
    [
        (dict(n=1), ValueError, "n"),
        (dict(n=2.0), TypeError, "n"),
        (dict(n=True), TypeError, "n"),
        (dict(mu=-0.1), ValueError, "mu"),
        (dict(mu=float("nan")), ValueError, "mu"),
        (dict(normal_force=-1.0), ValueError, "normal_force"),
        (dict(normal_force=float("inf")), ValueError, "normal_force"),
        (dict(v0=0.0), ValueError, "v0"),
        (dict(v0="fast"), TypeError, "v0"),
        (dict(radius=-1e-3), ValueError, "radius"),
        (dict(density=0.0), ValueError, "density"),
        (dict(youngs_modulus=-1.0), ValueError, "youngs_modulus"),
        (dict(poisson_ratio=0.6), ValueError, "poisson_ratio"),
        (dict(kn=-3.3e9), ValueError, "kn"),
        (dict(kt_ratio=0.0), ValueError, "kt_ratio"),
        (dict(friction=0.3), TypeError, "friction"),
    ],
)
def test_bad_values_name_the_parameter(kw, exc, name):
    with pytest.raises(exc, match=rf"\b{name}\b"):  # "mu" must not match "must"
        Chain(**kw)


def test_replace_validates_and_rejects_unknown():
    c = Chain().replace(mu=0.7)
    assert c.mu == 0.7 and c.n == 80
    with pytest.raises(ValueError, match=r"\bmu\b"):
        Chain().replace(mu=-1.0)
    with pytest.raises(TypeError, match="nonsense"):
        Chain().replace(nonsense=1)
    # the laws too, from the paper's (whose record leaves them out) and back
    t = Chain().replace(contact="thornton", yield_pressure=2e9, wall_friction="mindlin_deresiewicz")
    assert t == Chain(contact="thornton", yield_pressure=2e9, wall_friction="mindlin_deresiewicz")
    back = t.replace(contact="hertz", yield_pressure=None, wall_friction="linear_coulomb")
    assert back == Chain()


def test_kn_follows_the_materials_unless_given():
    import warnings

    import chainode as cn

    # the paper's chain exactly: its rounded 3.3e9 while the materials are the paper's
    assert Chain().kn == 3.3e9 and Chain().notes == ()
    soft = Chain(youngs_modulus=7.2e9)  # before: kn stayed 3.3e9, silently
    # the same formula on the same numbers: rounding only
    assert soft.kn == pytest.approx(hertz_kn(9e-3, 7.2e9, 0.17), rel=1e-15)
    assert Chain().replace(youngs_modulus=7.2e9).kn == soft.kn  # a derived Kn follows
    # the paper's own pair (3.3e9 with Table 1, 0.48 % apart) is no contradiction
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Chain(kn=3.3e9).notes == ()
    # a given Kn that contradicts given materials is warned about and recorded
    with pytest.warns(cn.KnMismatchWarning, match="kn=3.3e"):
        odd = Chain(youngs_modulus=7.2e9, kn=3.3e9)
    assert odd.kn == 3.3e9 and "youngs_modulus" in odd.notes[0]
    with pytest.warns(cn.KnMismatchWarning):
        assert Chain(kn=3.3e9).replace(youngs_modulus=7.2e9).kn == 3.3e9  # a given Kn stays
    with pytest.warns(cn.KnMismatchWarning):
        r = cn.simulate(odd.replace(n=10), 1e-5, n_out=2)
    assert r.notes and "kn=" in r.notes[0]  # carried into the result
    # the model is consistent again: formula (7) against the numerical wave
    # (a 10x softer chain: the wave at ~280 m/s needs 6 ms to pass sphere 70)
    chk = cn.wave_speed_check(cn.simulate(soft.replace(mu=0.0), 6e-3, rtol=1e-9), 10, 70)
    assert abs(chk["relative_difference"]) < 0.02  # measured 1.2 % (as the paper's); 118 % before
    with pytest.raises(ValueError, match=r"\bkn\b"):
        Chain(kn="rounded")
