"""Contact laws as sub-models: Thornton's elastoplastic contact against its closed forms.

Every expected value here is computed in the test from Thornton's published
equations (C. Thornton, "Coefficient of restitution for collinear collisions
of elastic-perfectly plastic spheres", J Appl Mech 64, 383-386, 1997):

* the yield overlap and velocity (eqs. 8, 12): ``d_y = (pi p_y / (2 E*))^2 R*``,
  ``1/2 m* V_y^2 = 8/15 E* sqrt(R*) d_y^2.5``;
* the loading curve (eq. 9) ``F = F_y + pi p_y R* (d - d_y)``;
* the unloading radius and permanent overlap (eqs. 15, 16);
* the coefficient of restitution (eq. 24):
  ``e = sqrt(6 sqrt(3) / 5) sqrt(1 - (V_y/V)^2 / 6)
  [(V_y/V) / (V_y/V + 2 sqrt(6/5 - (V_y/V)^2 / 5))]^(1/4)``.

``E*`` is the modulus the chain's Kn implies, ``Kn = 4/3 E* sqrt(R*)`` (the
dynamics use Kn); two identical spheres, ``R* = R / 2``, ``m* = m / 2``.
"""

import math

import numpy as np
import pytest

import chainode as cn
from chainode.chain import PAPER_KN

R = 9e-3
RHO = 2200.0
KN = PAPER_KN
M_EFF = RHO * 4.0 / 3.0 * math.pi * R**3 / 2.0
R_EFF = R / 2.0
E_EFF = 3.0 * KN / (4.0 * math.sqrt(R_EFF))
V0 = 0.88


def yield_velocity(p_y):
    """Thornton's V_y of two identical spheres (eqs. 8 and 12)."""
    d_y = (math.pi * p_y / (2.0 * E_EFF)) ** 2 * R_EFF
    return math.sqrt(2.0 * (8.0 / 15.0) * E_EFF * math.sqrt(R_EFF) * d_y**2.5 / M_EFF)


def pressure_for(ratio):
    """The yield pressure at which the striker's V0 is ``ratio`` V_y (V_y ~ p_y^2.5)."""
    return 1e9 * (V0 / ratio / yield_velocity(1e9)) ** 0.4


def thornton_e(ratio):
    """Thornton's closed-form coefficient of restitution (eq. 24) at V / V_y = ratio."""
    q = 1.0 / ratio
    return math.sqrt(6.0 * math.sqrt(3.0) / 5.0) * math.sqrt(1.0 - q * q / 6.0) \
        * (q / (q + 2.0 * math.sqrt(6.0 / 5.0 - q * q / 5.0))) ** 0.25


def thornton_overlaps(p_y):
    """(d_max, d_p): the largest overlap from the energy of the impact on the loading
    curve (eqs. 8-9), the permanent overlap of its unloading (eqs. 15-16)."""
    d_y = (math.pi * p_y / (2.0 * E_EFF)) ** 2 * R_EFF
    f_y = 4.0 / 3.0 * E_EFF * math.sqrt(R_EFF) * d_y**1.5
    slope = math.pi * p_y * R_EFF
    w = 0.5 * M_EFF * V0**2 - 0.4 * f_y * d_y  # the work done on the plastic line
    # f_y e + slope e^2 / 2 = w, e = d_max - d_y
    e = (-f_y + math.sqrt(f_y * f_y + 2.0 * slope * w)) / slope
    d_max = d_y + e
    f_max = f_y + slope * e
    r_p = 4.0 * E_EFF / (3.0 * f_max) * ((2.0 * f_max + f_y) / (2.0 * math.pi * p_y)) ** 1.5
    d_p = d_max - (3.0 * f_max / (4.0 * E_EFF * math.sqrt(r_p))) ** (2.0 / 3.0)
    return d_max, d_p


def collide(ratio, method, **kw):
    """Striker on one sphere at rest (no walls), long enough to separate: (e, result)."""
    chain = cn.Chain(n=2, mu=0.0, v0=V0, contact="thornton", yield_pressure=pressure_for(ratio))
    r = cn.simulate(chain, 2e-4, method=method, t_eval=np.array([0.0, 2e-4]), **kw)
    return (r.v[-1, 1] - r.v[-1, 0]) / V0, r


# the bound (1e-6); measured 2e-10 .. 1.1e-9 at rtol 1e-10 on this grid
@pytest.mark.parametrize("ratio", [1.01, 1.5, 3.0, 10.0, 30.0, 100.0])
def test_restitution_cvode_is_thorntons(ratio):
    e, r = collide(ratio, "cvode", rtol=1e-10)
    assert abs(e - thornton_e(ratio)) < 1e-6
    # the plastic work is 1 - e^2 of the relative motion's energy, half of E0 (a
    # striker on an equal sphere at rest).  (e within 1e-6 above makes 1 - e^2
    # within 2e-6, half of it within 1e-6: the bound follows from the
    # restitution's, not from what was measured, ~1e-9)
    assert r.plastic_work / r.chain.energy_in == pytest.approx(
        0.5 * (1.0 - thornton_e(ratio) ** 2), abs=2e-6)


#: three tolerances about rtol 1e-10: a CVODE residual moves with rounding, so
#: the tests below bound the median of the three runs, not one run's
TOLERANCES = 1e-10 * np.array([0.8, 1.0, 1.25])


@pytest.mark.rounding
@pytest.mark.parametrize("ratio", [1.5, 10.0, 100.0])
def test_collision_ledger_closes_with_the_plastic_work(ratio):
    # measured at seven tolerances 1e-10 x 0.7 .. 1.4: 6.5e-10 .. 1.8e-9
    # (medians 0.9e-9 .. 1.3e-9); 5e-9 is 2.7x the largest single run
    res = [collide(ratio, "cvode", rtol=r)[1].energy_residual for r in TOLERANCES]
    assert np.median(res) < 5e-9, res


# the central difference resolves each branch change to its step (first order in
# dt): measured |error| <= 5e-11 at dt = 1e-9 (t_c ~ 5e-5 s); 1e-8 leaves 200x
@pytest.mark.parametrize("ratio", [1.5, 10.0, 100.0])
def test_restitution_central_difference_is_thorntons(ratio):
    e, r = collide(ratio, "central_difference", dt=1e-9)
    assert abs(e - thornton_e(ratio)) < 1e-8
    assert r.energy_residual < 1e-8  # (measured <= 2.7e-10)


@pytest.mark.parametrize("method,kw", [("cvode", {"rtol": 1e-10}),
                                       ("central_difference", {"dt": 1e-9})])
def test_permanent_overlap_is_thorntons(method, kw):
    ratio = 10.0
    _, r = collide(ratio, method, **kw)
    d_max, d_p = thornton_overlaps(pressure_for(ratio))
    cs = r.contact_state
    assert cs["branch"][0] == 2  # unloaded
    # CVODE: the root at the turning point to rtol; CD: d_max of the last plastic
    # step, within (v dt)^2-ish of the peak (measured 4e-9 relative at dt 1e-9)
    assert r.max_overlap[0] == pytest.approx(d_max, rel=1e-7)
    assert cs["permanent_overlap"][0] == pytest.approx(d_p, rel=1e-6)


def test_thornton_tends_to_hertz_as_the_yield_pressure_grows():
    """No contact of the paper's chain reaches a yield overlap of ~1 m: Hertz's run exactly."""
    hertz = cn.Chain(n=30, normal_force=8.0)
    hard = cn.Chain(n=30, normal_force=8.0, contact="thornton", yield_pressure=1e14)
    assert np.all(hard.yield_overlaps > 1e-2)
    for method, kw in (("cvode", {"rtol": 1e-8}), ("central_difference", {"dt": 2e-8})):
        a = cn.simulate(hertz, 5e-4, method=method, **kw)
        b = cn.simulate(hard, 5e-4, method=method, **kw)
        assert b.plastic_work == 0.0
        # the same arithmetic on the elastic branch; CVODE's extra (never firing) roots
        # change nothing in its steps
        assert b.friction_work == a.friction_work
        assert b.events.tobytes() == a.events.tobytes()
        assert np.array_equal(b.max_contact_force, a.max_contact_force)


@pytest.mark.rounding
def test_frictional_chain_both_integrators_and_ledgers():
    """The paper's chain (shortened) with yielding contacts: plastic and friction work
    both there, both ledgers closed, the two integrators agreeing."""
    chain = cn.Chain(n=30, normal_force=8.0, contact="thornton", yield_pressure=2e8)
    runs = [cn.simulate(chain, 5e-4, rtol=r) for r in TOLERANCES]
    a = runs[1]
    b = cn.simulate(chain, 5e-4, method="central_difference", dt=2e-9)
    e0 = chain.energy_in
    assert a.plastic_work / e0 > 0.01 and a.friction_work / e0 > 0.01
    # CVODE's residual moves with rounding: measured at seven tolerances 1e-10 x
    # 0.7 .. 1.4, 1.1e-9 .. 2.4e-9; the median of three below 1e-8 (4x the
    # largest run).  The central difference's is its truncation error at dt 2e-9
    # (measured 2.8e-10, 3600x below its bound)
    assert np.median([r.energy_residual for r in runs]) < 1e-8
    assert b.energy_residual < 1e-6
    # first order in dt at the branch changes and the stick/slip switches:
    # measured |difference| 2.3e-6 (plastic) and 8.6e-6 (friction) of E0 at dt 2e-9
    assert abs(a.plastic_work - b.plastic_work) / e0 < 1e-4
    assert abs(a.friction_work - b.friction_work) / e0 < 1e-4
    assert a.depth == b.depth
    # the largest force is the loading curve's at the largest overlap: below Hertz's
    assert np.all(a.max_contact_force <= chain.kn_contacts * a.max_overlap**1.5 * (1 + 1e-12))


@pytest.mark.parametrize("kw,match", [
    ({"contact": "thornton"}, "needs yield_pressure"),
    ({"yield_pressure": 1e8}, "needs contact='thornton'"),
    ({"contact": "plastic"}, "contact must be one of"),
    ({"contact": "thornton", "yield_pressure": -1.0}, "yield_pressure must be > 0"),
    ({"contact": "thornton", "yield_pressure": 1e8, "damping": 1e-7}, "damping"),
])
def test_bad_contact_parameters_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        cn.Chain(n=5, **kw)


def test_thornton_is_refused_where_the_model_is_hertz_only():
    chain = cn.Chain(n=5, contact="thornton", yield_pressure=1e8)
    with pytest.raises(ValueError, match="contact='thornton'"):
        cn.simulate(chain, 1e-5, method="scipy")
    with pytest.raises(ValueError, match="contact='thornton'"):
        cn.simulate(chain, 1e-5, backend="sksundae")


def test_a_hertz_chain_keeps_its_record():
    """The law's fields are left out of a Hertz chain's record (studies' keys unchanged)."""
    assert "contact" not in cn.Chain().as_dict()
    d = cn.Chain(contact="thornton", yield_pressure=1e8).as_dict()
    assert d["contact"] == "thornton" and cn.Chain(**d).yield_pressure == 1e8


# --------------------------------------------- the run command, sweeps, NetCDF
def test_run_command_sweep_and_netcdf_take_the_law(tmp_path):
    import json
    import subprocess
    import sys

    args = ["--n", "12", "--t-end", "2e-4", "--contact", "thornton", "--yield-pressure", "2e8",
            "--json", "--save", str(tmp_path / "r.nc")]
    out = subprocess.run([sys.executable, "-m", "chainode", "run", *args], capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert 0.0 < s["plastic_fraction"] < 1.0
    r = cn.load(tmp_path / "r.nc")
    assert r.chain.contact == "thornton" and r.chain.yield_pressure == 2e8
    assert r.plastic_work / r.chain.energy_in == pytest.approx(s["plastic_fraction"], rel=1e-12)
    # a sweep over the yield pressure: the plastic share falls as the contacts harden
    cases = [{"n": 12, "t_end": 2e-4, "contact": "thornton", "yield_pressure": p}
             for p in (2e8, 1e9)]
    res = cn.sweep(cases, tmp_path / "s", jobs=1, quiet=True)
    soft, hard = (rec["plastic_fraction"] for rec in res.records)
    assert soft > hard > 0.0


# ======================================= Mindlin-Deresiewicz microslip at the walls
# Expected values from Johnson, Contact Mechanics (1985), section 7.2, for
# both walls together (Coulomb force f = 2 mu N, initial stiffness k = 2 k_t,
# full slip at delta_s = 1.5 f / k): the loading curve (eq. 7.50)
# T = f [1 - (1 - delta / delta_s)^1.5]; the unloading branch from (delta*, T*)
# (eq. 7.56) T = T* - 2 f [1 - (1 - (delta* - delta) / (2 delta_s))^1.5]; the
# energy lost per cycle of amplitude T* (eq. 7.60, with Mindlin's
# 3 mu N (2 - nu) / (16 G a) = delta_s):
# (24/5) f delta_s [1 - (1 - t)^(5/3) - (5 t / 6) (1 + (1 - t)^(2/3))], t = T* / f.
from chainode.laws import mindlin_deresiewicz as md  # noqa: E402

F_W = 2.4      # f = 2 mu N (mu 0.3, N 4 N)
S_MAX = 5.5e-6  # the paper's stick limit f / k (m)
K_W = F_W / S_MAX
DS = 1.5 * S_MAX


def johnson_loss(t):
    return 24.0 / 5.0 * F_W * DS * (1.0 - (1.0 - t) ** (5.0 / 3.0)
                                    - 5.0 * t / 6.0 * (1.0 + (1.0 - t) ** (2.0 / 3.0)))


def drive(path, use_switch=False):
    """One sphere's wall memory driven along ``path``: (load, microslip work) at each point.

    ``use_switch``: the CVODE route (a root and :func:`switch` at each turning
    point and branch end, the load read between them); else the central
    difference's ``step``.
    """
    w = md.new_state(np.zeros(1))
    mode = 0
    loads, micro = [], []
    for a, b in zip(path[:-1], path[1:]):
        if use_switch:
            v = b - a  # (the velocity's sign)
            while md.guard(w, 0, a, v, mode, DS) <= 0.0:
                mode = md.switch(w, 0, a, v, mode, F_W, DS)[0]
            if mode == 0:
                lim = md._limit(w, 0, b, DS)
                if w.depth[0] > 0 and float(w.sigma[0]) * (b - lim) > 0.0:
                    raise AssertionError("a prescribed path must stop at branch ends")
            t = md.load(w, 0, b, F_W, DS) if mode == 0 else mode * F_W
            loads.append(t)
            micro.append(md.microslip(w, 0, b, mode, F_W, K_W, DS))
        else:
            mode, _, t, m = md.step(w, 0, a, b, mode, F_W, DS, K_W)
            loads.append(t)
            micro.append(m)
    return np.array(loads), np.array(micro), w


@pytest.mark.parametrize("use_switch", [False, True])
def test_md_loading_curve_and_masing_branch_are_johnsons(use_switch):
    t_star = 0.7
    d_star = DS * (1.0 - (1.0 - t_star) ** (2.0 / 3.0))
    up = np.linspace(0.0, d_star, 401)
    down = np.linspace(d_star, -0.5 * d_star, 401)
    loads, _, _ = drive(np.concatenate([up, down[1:]]), use_switch)
    expect_up = F_W * (1.0 - (1.0 - up[1:] / DS) ** 1.5)
    t_rev = F_W * t_star
    expect_down = t_rev - 2.0 * F_W * (1.0 - (1.0 - (d_star - down[1:]) / (2.0 * DS)) ** 1.5)
    # closed forms evaluated two ways: rounding only
    np.testing.assert_allclose(loads[:400], expect_up, rtol=1e-12, atol=1e-12 * F_W)
    np.testing.assert_allclose(loads[400:], expect_down, rtol=1e-12, atol=1e-12 * F_W)


@pytest.mark.parametrize("use_switch", [False, True])
@pytest.mark.parametrize("t_star", [0.1, 0.5, 0.9])
def test_md_energy_per_cycle_is_johnsons(t_star, use_switch):
    """A prescribed cycle between -T* and T* (after the virgin quarter): its microslip
    work is the loop's area, eq. 7.60 (the issue asks 1e-6 relative)."""
    d_star = DS * (1.0 - (1.0 - t_star) ** (2.0 / 3.0))
    quarter = np.linspace(0.0, d_star, 51)
    cycle = np.concatenate([np.linspace(d_star, -d_star, 101)[1:],
                            np.linspace(-d_star, d_star, 101)[1:]])
    loads, micro, w = drive(np.concatenate([quarter, cycle, cycle]), use_switch)
    first, second = micro[49 + 200] - micro[49], micro[49 + 400] - micro[49 + 200]
    # (the work is a closed form of the state: exact for any number of points)
    assert first == pytest.approx(johnson_loss(t_star), rel=1e-9)
    assert second == pytest.approx(johnson_loss(t_star), rel=1e-9)
    # Masing's memory: back at T* each cycle, the same two reversal points
    assert loads[49 + 400] == pytest.approx(F_W * t_star, rel=1e-12)
    assert w.depth[0] <= 2


def test_md_dissipation_tends_to_the_papers_beyond_full_slip():
    """Cycles of amplitude A >> delta_s: the loop's area (microslip and sliding) tends
    to the linear spring's with Coulomb's cap, 4 f (A - s_max), as O(s_max / A)."""
    gaps = []
    for a in (10.0, 100.0, 1000.0):
        amp = a * S_MAX
        path = np.concatenate([np.linspace(0.0, amp, 2001),
                               np.linspace(amp, -amp, 4001)[1:], np.linspace(-amp, amp, 4001)[1:]])
        w = md.new_state(np.zeros(1))
        mode, slid, total = 0, 0.0, []
        for x0, x1 in zip(path[:-1], path[1:]):
            mode, s, t, m = md.step(w, 0, x0, x1, mode, F_W, DS, K_W)
            slid += s
            total.append(m + F_W * slid)
        loss = total[-1] - total[1999]
        gaps.append(abs(loss / (4.0 * F_W * (amp - S_MAX)) - 1.0))
    # measured 0.038, 0.0038, 0.00038: within 0.5 s_max / A and falling as 1 / A
    assert all(g < 0.5 / a for g, a in zip(gaps, (10.0, 100.0, 1000.0)))
    assert gaps[0] > gaps[1] > gaps[2]


@pytest.mark.rounding
@pytest.mark.parametrize("n,fy", [(3, 4.0), (5, 40.0)])
def test_md_chain_both_integrators_and_ledgers(n, fy):
    """Microslip and full slip both there, both ledgers closed, CVODE and the central
    difference agreeing (the law's work is a closed form of the state in both)."""
    chain = cn.Chain(n=n, normal_force=fy, wall_friction="mindlin_deresiewicz")
    runs = [cn.simulate(chain, 3e-4, rtol=r) for r in TOLERANCES]
    a = runs[1]
    b = cn.simulate(chain, 3e-4, method="central_difference", dt=1e-9)
    e0 = chain.energy_in
    assert a.microslip_work > 0.0 and a.friction_work > 0.0
    # CVODE's residual moves with rounding: measured at seven tolerances 1e-10 x
    # 0.7 .. 1.4, 2.0e-9 .. 4.8e-9 (3 spheres) and 1.3e-8 .. 2.3e-8 (5); the
    # median of three below 1e-7 (4x the largest run).  The central
    # difference's is its truncation error (measured 2.6e-10)
    assert np.median([r.energy_residual for r in runs]) < 1e-7
    assert b.energy_residual < 1e-8
    # measured |difference| <= 6.2e-10 (microslip) and 2.3e-8 (friction) of E0 over
    # the seven tolerances (CD's truncation error at dt 1e-9 most of it)
    assert abs(a.microslip_work - b.microslip_work) / e0 < 1e-7
    assert abs(a.friction_work - b.friction_work) / e0 < 1e-6
    assert a.events.size == b.events.size


def test_md_bad_input_and_refusals():
    with pytest.raises(ValueError, match="wall_friction must be one of"):
        cn.Chain(n=5, wall_friction="mindlin")
    chain = cn.Chain(n=5, wall_friction="mindlin_deresiewicz")
    with pytest.raises(ValueError, match="wall_friction='mindlin_deresiewicz'"):
        cn.simulate(chain, 1e-5, method="scipy")
    with pytest.raises(ValueError, match="wall_friction='mindlin_deresiewicz'"):
        cn.simulate(chain, 1e-5, backend="sksundae")
    assert "wall_friction" not in cn.Chain().as_dict()
    assert cn.Chain(**chain.as_dict()).wall_friction == "mindlin_deresiewicz"


# ====================================================== the laws' registry
def test_the_laws_end_states_survive_netcdf_and_the_study_cache(tmp_path):
    from chainode.result import result_from_arrays, result_to_arrays

    runs = [cn.simulate(cn.Chain(n=8, contact="thornton", yield_pressure=2e8), 1e-4, rtol=1e-8),
            cn.simulate(cn.Chain(n=5, normal_force=4.0, wall_friction="mindlin_deresiewicz"),
                        1e-4, method="central_difference", dt=1e-8)]
    for r, name in zip(runs, ("contact_state", "wall_state")):
        want = getattr(r, name)
        assert want and all(np.asarray(v).size > 0 for v in want.values())
        back = [cn.load(r.save(tmp_path / f"{name}.nc")), result_from_arrays(*result_to_arrays(r))]
        for b in back:
            got = getattr(b, name)
            assert set(got) == set(want)
            for k in want:
                np.testing.assert_array_equal(got[k], want[k], err_msg=k)
            assert (b.contact_state is None) == (r.contact_state is None)
            assert (b.wall_state is None) == (r.wall_state is None)


def test_a_registered_law_lacking_an_operation_is_named():
    import types

    from chainode import laws

    half = types.SimpleNamespace(__name__="mylaw", STATE=None, OPS={"force": None})
    with pytest.raises(TypeError, match="'mine' .*lacks contact, energy, stiffness"):
        laws._check_registry({"mine": half}, laws.NORMAL_OPS, "contact")
    no_hooks = types.SimpleNamespace(__name__="mylaw", OPS=dict.fromkeys(laws.WALL_OPS))
    with pytest.raises(TypeError, match="lacks STATE, state_for, describe, from_c, c_arrays$"):
        laws._check_registry({"mine": no_hooks}, laws.WALL_OPS, "wall")
    hooks = dict.fromkeys(laws.HOOKS["wall"])
    two_without_state = {k: types.SimpleNamespace(__name__=k, STATE=None, **hooks,
                                                  OPS=dict.fromkeys(laws.WALL_OPS))
                         for k in ("a", "b")}
    with pytest.raises(TypeError, match="only one wall law may have no state"):
        laws._check_registry(two_without_state, laws.WALL_OPS, "wall")


# A third normal law, written as a newcomer would: its own module and one line
# in the registry, nothing else edited.  It is Hertz's law with a state of its
# own (so the engine takes the path of laws with history: a root function per
# contact, the state through the kernels), so its run must give Hertz's
# numbers bit for bit: the same arithmetic.
TWIN = '''
"""Hertz's law with a state: a third law for the test."""
from collections import namedtuple

import numpy as np
from numba import carray

from .._cinterop import as_pointer
from .._compile import inline
from . import hertz

TwinState = namedtuple("TwinState", ["calls"])
STATE = TwinState
OPS = dict(hertz.OPS)
loading_force_of = hertz.loading_force_of
stiffest = hertz.stiffest


def state_for(chain):
    return TwinState(np.zeros(chain.n - 1))


def describe(state):
    return {"calls": state.calls.copy()}


@inline
def from_c(addresses, n, depth):
    a = carray(as_pointer(addresses), (1,), np.int64)
    return TwinState(carray(as_pointer(a[0]), (n - 1,), np.float64))


def c_arrays(state):
    return np.array([state.calls.ctypes.data], np.int64), 0
'''

THIRD = """
import json, sys, numpy as np, chainode as cn
from chainode import _capi
twin = cn.simulate(cn.Chain(n=20, contact="hertz_twin"), 2e-4, "central_difference")
np.savez(sys.argv[1], **{k: getattr(twin, k) for k in FIELDS},
         **{"energy_" + k: v for k, v in twin.energy.items()})
print(json.dumps({"state": sorted(twin.contact_state),
                  "callbacks": [k for k in _capi.CALLBACKS if k[0] == "hertz_twin"]}))
"""
#: the arrays of the twin's run that must equal Hertz's bit for bit
FIELDS = ("x", "v", "s", "peak_velocity", "max_overlap")


def test_a_third_law_is_its_module_and_one_registry_line(tmp_path):
    import json
    import os
    import shutil
    import subprocess
    import sys

    src = os.path.dirname(cn.__file__)
    dst = tmp_path / "chainode"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    (dst / "laws" / "hertz_twin.py").write_text(TWIN)
    reg = dst / "laws" / "__init__.py"
    text = reg.read_text()
    for old, new in [("from . import hertz, linear_coulomb, mindlin_deresiewicz, thornton",
                      "from . import hertz, hertz_twin, linear_coulomb, mindlin_deresiewicz, "
                      "thornton"),
                     ('NORMAL_LAWS = {"hertz": hertz, "thornton": thornton}',
                      'NORMAL_LAWS = {"hertz": hertz, "thornton": thornton, '
                      '"hertz_twin": hertz_twin}')]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    reg.write_text(text)
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "CHAINODE_COMPILE_AHEAD": "0"}
    # the twin runs in the copy; Hertz's run, the same compiled arithmetic, in
    # this process (from the suite's cache: the copy compiles only the twin)
    arrays = tmp_path / "twin.npz"
    out = subprocess.run([sys.executable, "-c", f"FIELDS = {FIELDS!r}\n" + THIRD, str(arrays)],
                         capture_output=True, text=True, timeout=900, env=env,
                         cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    twin = np.load(arrays)
    hertz = cn.simulate(cn.Chain(n=20), 2e-4, "central_difference")
    for k in FIELDS:
        assert np.array_equal(twin[k], getattr(hertz, k)), k
    assert set(hertz.energy) == {k[len("energy_"):] for k in twin.files if
                                 k.startswith("energy_")}
    for k, v in hertz.energy.items():
        assert np.array_equal(twin["energy_" + k], v), k
    assert r["state"] == ["calls"]
    # CVODE's C callbacks for the new law were made by the registry too (two kinds
    # of spheres times two wall laws; compiled at a run's first use, not here)
    assert len(r["callbacks"]) == 4
