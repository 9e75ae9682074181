"""Generalised chains against results known independently of chainode.

Each tolerance is set from the value measured on this machine (given in the
comment) with a margin for other platforms; none is an order of magnitude
looser than what the integrator promises at that setting.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import beta

import chainode as cn

#: Hertz's collision-time constant, t_c = HERTZ_C delta_max / v, from the
#: energy integral: t_c = 2 int_0^dmax dd / sqrt(v^2 - (4 K / 5 m) d^2.5)
#: = (2 dmax / v) int_0^1 du / sqrt(1 - u^2.5) = (4/5) B(2/5, 1/2) dmax / v
HERTZ_C = 0.8 * beta(0.4, 0.5)


def _crossings(t, d):
    """Times where ``d`` changes sign (linear interpolation between frames).

    Near a contact's opening or closing the Hertz force ~ d^1.5 vanishes, so
    d is linear in t there and the interpolation error is far below 1e-8.
    """
    k = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    return t[k] + (t[k + 1] - t[k]) * d[k] / (d[k] - d[k + 1])


def test_hertz_constant():
    assert HERTZ_C == pytest.approx(2.943, abs=5e-4)  # the constant the literature rounds


# ----------------------------------------------------- two-sphere collision
@pytest.mark.parametrize("method, kw, tol", [
    # CVODE at rtol 1e-10: measured 9e-9 (velocities), 2e-12 (peak), 6e-11 (t_c)
    ("cvode", dict(rtol=1e-10), dict(v=1e-7, peak=1e-9, tc=1e-8)),
    # central difference, dt = t_c / 20000: second order, measured 5e-15, 1e-9, 1.3e-9
    ("central_difference", None, dict(v=1e-10, peak=2e-8, tc=2e-8)),
], ids=["cvode", "central_difference"])
def test_two_unequal_spheres_collide_elastically(method, kw, tol):
    ch = cn.Chain(n=2, mu=0.0, density=(2200.0, 7800.0), v0=0.5)
    m1, m2 = ch.masses
    m_eff = m1 * m2 / (m1 + m2)
    d_max = (5 * m_eff * ch.v0**2 / (4 * ch.kn_contacts[0])) ** 0.4
    tc = HERTZ_C * d_max / ch.v0
    kw = kw or dict(dt=tc / 20000)
    r = cn.simulate(ch, 3 * tc, method, t_eval=np.linspace(0, 3 * tc, 3001), **kw)
    v1, v2 = r.v[-1]
    assert v1 == pytest.approx((m1 - m2) / (m1 + m2) * ch.v0, rel=tol["v"])
    assert v2 == pytest.approx(2 * m1 / (m1 + m2) * ch.v0, rel=tol["v"])
    assert r.max_overlap[0] == pytest.approx(d_max, rel=tol["peak"])
    assert 2 * r.max_overlap_time[0] == pytest.approx(tc, rel=tol["peak"])  # symmetric
    end = _crossings(r.t, r.x[:, 0] - r.x[:, 1])[-1]  # (the first is the touch at t = 0)
    assert end == pytest.approx(tc, rel=tol["tc"])


# ---------------------------------------------------------- wall rebound
@pytest.mark.parametrize("method", ["cvode", "central_difference"])
def test_sphere_rebounds_from_the_end_wall(method):
    gap = 1e-3
    ch = cn.Chain(n=2, mu=0.0, v0=0.5, far_end="wall", end_gap=gap)
    m, v0 = ch.mass, ch.v0
    d_max = (5 * m * v0**2 / (4 * ch.end_kn)) ** 0.4  # sphere on plane: m_eff = m
    tc = HERTZ_C * d_max / v0
    t_end = gap / v0 + 3 * tc  # the sphere is back before the striker is reached
    kw = dict(rtol=1e-10) if method == "cvode" else dict(dt=tc / 5000)
    r = cn.simulate(ch, t_end, method, t_eval=np.linspace(0, t_end, 20001), **kw)
    # sphere 2 left the (stopped) striker at v0 and comes back at -v0:
    # measured 8e-9 (CVODE), 1e-10 (central difference)
    assert r.v[-1, 1] == pytest.approx(-v0, rel=1e-7)
    # the wall took twice the momentum: measured 4e-8 and 6e-11
    assert r.momentum["end_impulse"][-1] == pytest.approx(-2 * m * v0, rel=5e-7)
    start, end = _crossings(r.t, r.x[:, 1] - gap)[:2]
    assert end - start == pytest.approx(tc, rel=1e-6)  # measured 3e-10 and 2e-8
    assert r.energy_residual < 1e-6 and r.momentum_residual < 1e-6


def test_end_wall_stiffness_is_sphere_on_plane():
    ch = cn.Chain(n=3, far_end="wall", wall_youngs_modulus=72e9, wall_poisson_ratio=0.17)
    # a wall of the spheres' material: R_eff = R (plane) against R / 2 (sphere);
    # the same formula evaluated two ways: rounding only (1e-14)
    assert ch.end_kn == pytest.approx(math.sqrt(2) * cn.hertz_kn(9e-3, 72e9, 0.17), rel=1e-14)


# ------------------------------------------------- precompressed sound speed
def test_precompressed_chain_carries_sound_at_the_long_wave_speed():
    f0 = 10.0
    ch = cn.Chain(n=80, mu=0.0, v0=0.002, precompression=f0, far_end="wall")
    k = 1.5 * ch.kn ** (2 / 3) * f0 ** (1 / 3)
    c0 = 2 * ch.radius * math.sqrt(k / ch.mass)
    r = cn.simulate(ch, 0.85 * 160 * ch.radius / c0, "cvode", rtol=1e-10, n_out=11)
    j = np.arange(10, 61)
    t = r.peak_time[j - 1]
    # the front's peak lags c0: a straight line through the peak times gives a
    # speed 2.1 % below c0 (measured) ...
    naive = 2 * ch.radius / np.polyfit(j, t, 1)[0]
    assert naive / c0 - 1 < -0.01
    # ... because a dispersive lattice's front is an Airy front whose peak
    # falls behind c0 t by a j^(1/3) term; with it, t_j = t_0 + j (2R) / c +
    # a j^(1/3), the speed is c0 within 0.42 % (measured; 0.71 % at v0 = 0.01:
    # the rest is the wave's nonlinearity)
    fit = np.linalg.lstsq(np.column_stack([np.ones(j.size), j, j ** (1 / 3)]), t, rcond=None)[0]
    assert 2 * ch.radius / fit[1] == pytest.approx(c0, rel=0.01)
    assert r.energy_residual < 1e-7 and r.momentum_residual < 1e-7  # measured 1e-9, 3e-11


def test_precompression_starts_in_equilibrium():
    ch = cn.Chain(n=12, mu=0.3, precompression=5.0, far_end="wall")
    d = ch.static_overlaps
    # (F_0 / Kn)^(2/3) back through Kn d^1.5: rounding only (1e-14)
    assert np.allclose(ch.kn_contacts[1:] * d[1:-1] ** 1.5, 5.0, rtol=1e-14)
    assert ch.end_kn * d[-1] ** 1.5 == pytest.approx(5.0, rel=1e-14)
    # without the striker's motion nothing moves: forces balance to rounding,
    # ~1e-16 of F_0 = 5 N on 7e-3 kg for 1e-4 s is ~1e-17 m/s; 1e-9 m/s is the
    # speed a 1e-3 imbalance of the overlaps would give (a check that can fail)
    r = cn.simulate(ch.replace(v0=1e-12), 1e-4, "cvode", n_out=3)
    assert np.abs(r.v[-1, 2:]).max() < 1e-9
    assert r.events.size == 0 and np.all(r.s[-1] == 0.0)


# ---------------------------------------------------- heterogeneous chains
HETERO = {
    "dimer": cn.Chain.dimer(40, radius=(9e-3, 6e-3)),
    "tapered": cn.Chain.tapered(40, 0.97),
    "patchy_walls": cn.Chain(n=40, mu=[0.3] * 15 + [0.0] * 10 + [0.5] * 15,
                             normal_force=[4.0] * 30 + [0.0] * 10),
}


@pytest.fixture(scope="module", params=sorted(HETERO))
def hetero_pair(request):
    ch = HETERO[request.param]
    return (request.param, cn.simulate(ch, 1.5e-3, "cvode", rtol=1e-10, n_out=151),
            cn.simulate(ch, 1.5e-3, "central_difference", n_out=151))


def test_heterogeneous_chains_agree_between_integrators(hetero_pair):
    name, a, b = hetero_pair
    assert a.depth == b.depth
    # measured differences 2.4e-8 (dimer), 2.7e-8 (tapered): the central
    # difference's O(dt^2) error at dt = 2e-8
    assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, abs=1e-6)
    assert a.peak_velocity == pytest.approx(b.peak_velocity, rel=1e-5, abs=1e-9)


def test_heterogeneous_chains_close_both_ledgers(hetero_pair):
    name, a, b = hetero_pair
    assert a.energy_residual < 1e-7  # CVODE at rtol 1e-10: measured 2.5e-9 .. 5e-9
    assert b.energy_residual < 1e-6  # dt = 2e-8: measured 1.3e-7 .. 1.9e-7
    assert a.momentum_residual < 1e-6  # measured 5e-8
    assert b.momentum_residual < 1e-12  # the scheme's momentum is exact: measured 2e-14


def test_unwalled_spheres_never_switch():
    name = "patchy_walls"
    r = cn.simulate(HETERO[name], 1.5e-3, "cvode", n_out=11)
    free = ~HETERO[name].walled
    assert not np.isin(r.events["index"], np.flatnonzero(free)).any()
    assert np.all(r.s[:, free] == 0.0) and np.all(r.friction_work_sphere[free] == 0.0)


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_tapered_chain_mitigates_the_far_end_force(mu):
    # Melo, Job, Santibanez & Tapia, Phys Rev E 73, 041305 (2006), and Doney &
    # Sen, Phys Rev Lett 97, 155502 (2006): a forward-tapered chain lowers the
    # force the pulse puts on the far-end wall.  Measured (30 spheres, q =
    # 0.95): 213 N against 375 N frictionless, 114 N against 227 N at mu = 0.3.
    peaks, impulse = {}, {}
    for name, ch in (("uniform", cn.Chain(n=30, mu=mu, far_end="wall")),
                     ("tapered", cn.Chain.tapered(30, 0.95, mu=mu, far_end="wall"))):
        r = cn.simulate(ch, 1.5e-3, "cvode", rtol=1e-10, n_out=3001)
        d = (r.energy["end_wall"] / (0.4 * ch.end_kn)) ** 0.4
        peaks[name] = (ch.end_kn * d**1.5).max()
        impulse[name] = -r.momentum["end_impulse"][-1] / ch.momentum_in
    assert peaks["tapered"] < 0.7 * peaks["uniform"]
    if mu > 0.0:
        # with friction it also takes less momentum from the wall within 1.5 ms
        # (measured 1.29 p0 against 1.67 p0).  Frictionless it takes more
        # (3.04 against 2.37 p0): the shorter tapered chain sends its pulses
        # back and forth more often in the same time, none is lost
        assert impulse["tapered"] < 0.85 * impulse["uniform"]


# ----------------------------------------------------------------- damping
def _first_order_restitution(ch):
    """1 - e to first order in the damping: the undamped collision's damping work.

    dE = 2 int_0^dmax 1.5 A K d^0.5 |d'| dd with d'^2 = v^2 - (4 K / 5 m_eff)
    d^2.5, and 1 - e = dE / (2 E) (e^2 = 1 - dE / E).
    """
    m_eff, k, v, a = ch.mass / 2, ch.kn, ch.v0, ch.damping
    d_max = (5 * m_eff * v**2 / (4 * k)) ** 0.4
    c = 4 * k / (5 * m_eff)
    de = 3 * a * k * quad(lambda d: math.sqrt(d) * math.sqrt(max(v**2 - c * d**2.5, 0.0)),
                          0.0, d_max)[0]
    return de / (m_eff * v**2)


def test_restitution_follows_the_viscoelastic_law():
    a = 2e-8
    rows = []
    for v0 in (0.1, 0.3, 1.0, 3.0):
        ch = cn.Chain(n=2, mu=0.0, v0=v0, damping=a)
        tc = ch.contact_time
        r = cn.simulate(ch, 3 * tc, "cvode", rtol=1e-10, n_out=3)
        loss = 1 - (r.v[-1, 1] - r.v[-1, 0]) / v0
        first = _first_order_restitution(ch)
        # the second-order term (Ramirez et al. 1999) is ~0.7 (1 - e) of the
        # first: measured -0.09 % .. -0.17 %
        assert loss == pytest.approx(first, rel=3e-3)
        # the ledger closes with the damping work: measured 6e-10 .. 4e-9
        assert r.energy_residual < 5e-8
        # the collision loses (1 - e^2) of its relative kinetic energy, E0 / 2
        assert r.energy["damping"][-1] / ch.energy_in == pytest.approx((1 - (1 - loss) ** 2) / 2,
                                                                       rel=1e-3)
        rows.append((v0, loss))
    v, loss = np.array(rows).T
    # 1 - e ~ v^(1/5) (Schwager & Poeschel, Phys Rev E 57, 650, 1998): slope 0.1998
    assert np.polyfit(np.log(v), np.log(loss), 1)[0] == pytest.approx(0.2, abs=2e-3)
    # and the constant: 1 - e = C1 (3/2) A (Kn / m_eff)^(2/5) v^(1/5) with the
    # literature's C1 = 1.15344 (Ramirez, Poeschel, Brilliantov & Schwager,
    # Phys Rev E 60, 4465, 1999), from the independent integral above
    ch = cn.Chain(n=2, mu=0.0, v0=1.0, damping=a)
    c1 = _first_order_restitution(ch) / (1.5 * a * (ch.kn / (ch.mass / 2)) ** 0.4)
    assert c1 == pytest.approx(1.15344, rel=1e-4)


def test_damped_chain_agrees_between_integrators():
    ch = cn.Chain(n=30, damping=1e-7)
    a = cn.simulate(ch, 1e-3, "cvode", rtol=1e-10, n_out=11)
    b = cn.simulate(ch, 1e-3, "central_difference", n_out=11)
    assert a.depth == b.depth
    da, db = a.energy["damping"][-1], b.energy["damping"][-1]
    assert da > 0 and da == pytest.approx(db, rel=1e-4)
    assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, abs=1e-5)
    assert a.energy_residual < 1e-6 and b.energy_residual < 1e-5


# --------------------------------------- the stick-regime band (paper Fig. 9)
def _band_fractions(mu):
    """Power of sphere 20's and 40's velocity below and above the linear band."""
    f0 = 10.0
    ch = cn.Chain(n=120, mu=mu, normal_force=4.0, v0=1e-3, precompression=f0,
                  far_end="wall")
    m, k_t = ch.mass, ch.kt_ratio * ch.kn * math.sqrt((4.0 / ch.kn) ** (2 / 3))
    k = 1.5 * ch.kn ** (2 / 3) * f0 ** (1 / 3)
    # omega^2 = 2 k_t / m + (4 k / m) sin^2(q R): from omega_min at q = 0 to omega_max
    w_min, w_max = math.sqrt(2 * k_t / m), math.sqrt(2 * k_t / m + 4 * k / m)
    t_end, frames = 2e-3, 8001
    r = cn.simulate(ch, t_end, "cvode", rtol=1e-10, t_eval=np.linspace(0, t_end, frames))
    w = 2 * math.pi * np.fft.rfftfreq(frames, t_end / (frames - 1))
    out = []
    for j in (20, 40):
        p = np.abs(np.fft.rfft(r.v[:, j - 1] * np.hanning(frames))) ** 2
        out.append((p[w < 0.97 * w_min].sum() / p.sum(), p[w > 1.03 * w_max].sum() / p.sum()))
    return r, out


def test_stick_regime_waves_stay_in_the_linear_band():
    r, ((below20, above20), (below40, above40)) = _band_fractions(mu=5.0)
    assert r.events.size == 0  # walls in stick throughout: the linearised chain applies
    # nothing propagates above omega_max (measured 4e-8 and 3e-7 of the power) ...
    assert above20 < 1e-5 and above40 < 1e-5
    # ... and below omega_min only an evanescent part, fading with distance
    # (measured 5.3 % at sphere 20, 0.8 % at sphere 40)
    assert below40 < 0.02 and below40 < below20 / 3
    # without the walls' springs (mu = 0) most of the power lies below omega_min
    # (measured 84 % and 87 %): the check can fail
    _, ((free20, _), (free40, _)) = _band_fractions(mu=0.0)
    assert free20 > 0.5 and free40 > 0.5


def test_heavy_striker_and_hertz_side_walls():
    ch = cn.Chain(n=30).with_striker(mass=4 * cn.Chain().mass)
    # density from the mass and back: rounding only (1e-14)
    assert ch.masses[0] == pytest.approx(4 * ch.masses[1], rel=1e-14)
    assert ch.energy_in == pytest.approx(4 * cn.Chain().energy_in, rel=1e-14)
    # sphere-on-plane side walls (steel) against the paper's shared Kn
    hz = ch.replace(side_walls="hertz")
    kw = math.sqrt(9e-3) / (ch.thetas[1] + hz.wall_theta)
    assert hz.wall_kn[1] == pytest.approx(kw, rel=1e-14)
    assert hz.k_t_spheres[1] == pytest.approx(
        (2 / 7) * kw * math.sqrt((4.0 / kw) ** (2 / 3)), rel=1e-14)
    for c in (ch, hz):
        a = cn.simulate(c, 1e-3, "cvode", rtol=1e-10, n_out=11)
        b = cn.simulate(c, 1e-3, "central_difference", n_out=11)
        assert a.depth == b.depth
        # measured: dissipated fractions 2.7e-9 and 2.1e-9 apart (the central
        # difference's O(dt^2)), CVODE residual 3.9e-9 and 2.4e-9, the scheme's
        # momentum 4.7e-13 (rounding); bounds as for the chains above
        assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, abs=1e-6)
        assert a.energy_residual < 1e-7 and b.momentum_residual < 1e-12
