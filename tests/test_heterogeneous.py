"""The heterogeneous-chain paths against values computed here, not by chainode.

Every expected value comes from the textbook formula written in the test:
Hertz's law for two unlike spheres (Johnson, Contact Mechanics, 1985, ch. 4
and 11: ``F = 4/3 E* sqrt(R*) delta^1.5``, the head-on collision's peak
overlap and contact time), elastic collision of two free masses, the
definitions of the dimer and tapered chains, the centres of touching spheres.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

import chainode as cn

#: two unlike spheres: glass-like and steel-like
GLASS = dict(radius=9e-3, density=2200.0, youngs_modulus=72e9, poisson_ratio=0.17)
STEEL = dict(radius=6e-3, density=7800.0, youngs_modulus=200e9, poisson_ratio=0.29)


def _pair(a, b):
    """E*, R*, m* of two spheres (Johnson's reduced modulus, radius and mass)."""
    e_star = 1.0 / ((1 - a["poisson_ratio"]**2) / a["youngs_modulus"]
                    + (1 - b["poisson_ratio"]**2) / b["youngs_modulus"])
    r_star = a["radius"] * b["radius"] / (a["radius"] + b["radius"])
    m = [s["density"] * 4 / 3 * math.pi * s["radius"]**3 for s in (a, b)]
    return e_star, r_star, m[0] * m[1] / (m[0] + m[1]), m


def _chain(spheres, **kw):
    arrays = {k: tuple(s[k] for s in spheres) for k in GLASS}
    return cn.Chain(n=len(spheres), mu=0.0, **arrays, **kw)


def test_contact_stiffness_of_unlike_spheres_is_hertz():
    spheres = [GLASS, STEEL, STEEL, GLASS, dict(GLASS, radius=4e-3)]
    ch = _chain(spheres)
    want = []
    for a, b in zip(spheres[:-1], spheres[1:]):
        e_star, r_star, _, _ = _pair(a, b)
        want.append(4 / 3 * e_star * math.sqrt(r_star))
    np.testing.assert_allclose(ch.kn_contacts, want, rtol=1e-12)
    # (not symmetric in what it reads: contact 0 is glass-steel, 1 steel-steel)
    assert ch.kn_contacts[0] != ch.kn_contacts[1]


@pytest.mark.parametrize("first, second", [(GLASS, STEEL), (STEEL, GLASS)])
def test_head_on_collision_of_unlike_spheres(first, second):
    e_star, r_star, m_star, m = _pair(first, second)
    v0 = 0.7
    # Hertz: delta_max = (15 m* v0^2 / (16 E* sqrt(R*)))^(2/5), duration
    # t_c = 2 (delta_max / v0) int_0^1 dx / sqrt(1 - x^(5/2))
    d_max = (15 * m_star * v0**2 / (16 * e_star * math.sqrt(r_star))) ** 0.4
    t_c = 2 * d_max / v0 * quad(lambda x: 1 / math.sqrt(1 - x**2.5), 0, 1)[0]
    f_max = 4 / 3 * e_star * math.sqrt(r_star) * d_max**1.5
    ch = _chain([first, second], v0=v0)
    near = np.linspace(0.999 * t_c, 1.001 * t_c, 200)  # 1e-5 t_c apart, none at t_c
    r = cn.simulate(ch, 1.5 * t_c, rtol=1e-12, t_eval=np.r_[0.0, near, 1.5 * t_c])
    # the peak force is tracked inside the steps, to the integration error
    # (rtol 1e-12 on the overlap: ~1e-10 on the force); 1e-8 bounds it
    assert r.max_contact_force[0] == pytest.approx(f_max, rel=1e-8)
    # the contact opens at t_c: the last frame in contact is within one frame
    overlap = r.x[1:-1, 0] - r.x[1:-1, 1]
    t_open = near[np.flatnonzero(overlap > 0)[-1]]
    assert abs(t_open - t_c) <= 1.5e-5 * t_c  # (measured: the frame just before t_c)
    # elastic collision of two free masses
    v1 = (m[0] - m[1]) / (m[0] + m[1]) * v0
    v2 = 2 * m[0] / (m[0] + m[1]) * v0
    np.testing.assert_allclose(r.v[-1], [v1, v2], rtol=0, atol=1e-9 * v0)
    # the central difference on the same pair (dt = t_c / 4000: force error
    # ~ (pi dt / t_c)^2 ~ 1e-6, measured below that)
    b = cn.simulate(ch, 1.5 * t_c, "central_difference", dt=t_c / 4000, n_out=3)
    assert b.max_contact_force[0] == pytest.approx(f_max, rel=1e-5)
    np.testing.assert_allclose(b.v[-1], [v1, v2], rtol=0, atol=1e-5 * v0)


def test_dimer_and_tapered_are_their_definitions():
    d = cn.Chain.dimer(7, radius=(9e-3, 6e-3), density=(2200.0, 7800.0),
                       youngs_modulus=(72e9, 200e9), poisson_ratio=(0.17, 0.29))
    # the striker (index 0) is of the first kind, then they alternate
    np.testing.assert_array_equal(d.values("radius"), [9e-3, 6e-3] * 3 + [9e-3])
    np.testing.assert_array_equal(d.values("density"), [2200.0, 7800.0] * 3 + [2200.0])
    np.testing.assert_array_equal(d.values("youngs_modulus"), [72e9, 200e9] * 3 + [72e9])
    np.testing.assert_array_equal(d.values("poisson_ratio"), [0.17, 0.29] * 3 + [0.17])
    e_star, r_star, _, m = _pair(GLASS, STEEL)
    np.testing.assert_allclose(d.kn_contacts, 4 / 3 * e_star * math.sqrt(r_star), rtol=1e-12)
    np.testing.assert_allclose(d.masses, [m[0], m[1]] * 3 + [m[0]], rtol=1e-12)
    t = cn.Chain.tapered(6, 0.9, radius=8e-3)
    np.testing.assert_allclose(t.values("radius"), [8e-3 * 0.9**i for i in range(6)],
                               rtol=1e-15)
    assert t.values("radius")[0] == 8e-3  # the striker has the given radius
    r = t.values("radius")
    theta = 3 * (1 - 0.17**2) / (4 * 72e9)
    want = [math.sqrt(r[i] * r[i + 1] / (r[i] + r[i + 1])) / (2 * theta) for i in range(5)]
    np.testing.assert_allclose(t.kn_contacts, want, rtol=1e-12)


def test_centres_and_wave_speed_of_an_unequal_chain():
    radii = [9e-3, 6e-3, 7e-3, 5e-3, 8e-3, 6.5e-3]
    ch = cn.Chain(n=6, mu=0.0, radius=tuple(radii))
    centres = [radii[0]]
    for a, b in zip(radii[:-1], radii[1:]):
        centres.append(centres[-1] + a + b)  # touching spheres
    np.testing.assert_allclose(ch.centres, centres, rtol=1e-15)
    r = cn.simulate(ch, 4e-4, rtol=1e-10, n_out=3)
    for first, last in ((2, 5), (3, 6)):  # paper numbering: index + 1
        want = (centres[last - 1] - centres[first - 1]) / (
            r.peak_time[last - 1] - r.peak_time[first - 1])
        assert r.wave_speed(first, last) == pytest.approx(want, rel=1e-14)


def test_initial_positions_are_displacements_with_touching_spheres_at_rest():
    ch = cn.Chain.dimer(5, radius=(9e-3, 6e-3))
    r = cn.simulate(ch, 1e-6, rtol=1e-8, n_out=2)
    # the striker is at v0, the rest at rest, nothing overlaps yet
    assert r.v[0, 0] == ch.v0 and not np.any(r.v[0, 1:])
    np.testing.assert_array_equal(r.x[0], 0.0)
