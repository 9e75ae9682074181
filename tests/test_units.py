"""Unit tests: the physics functions against formulas written here, the store, the pool, a case.

Each physics function is called on its own (numba compiles it for Python
callers) and compared with the equation of ``docs/model.md`` typed in the
test.  The store and the pool are checked without a simulation.
"""

import json
import math
import os
import signal

import numpy as np
import pytest

import chainode as cn
from chainode import physics as ph
from chainode._pool import WorkerDied, run_all
from chainode.case import Case, CaseError, summary
from chainode.store import Store, atomic_write, canonical, key_of, remove_stale_temporaries

K, D = 3.7e9, 2.5e-6  # a stiffness (N/m^1.5) and an overlap (m)


# ------------------------------------------------------------------ physics
def test_hertz_force_energy_and_stiffness():
    f, e = ph.contact(D, K)
    assert f == pytest.approx(K * D**1.5, rel=1e-15)
    assert e == pytest.approx(0.4 * K * D**2.5, rel=1e-15)
    # the energy is the force's integral, the stiffness its derivative
    h = 1e-6 * D
    assert (ph.contact_energy(D + h, K) - ph.contact_energy(D - h, K)) / (2 * h) == \
        pytest.approx(f, rel=1e-8)
    assert ph.contact_stiffness(D, K) == pytest.approx(1.5 * K * math.sqrt(D), rel=1e-15)
    # no tension: an open contact exerts nothing and stores nothing
    assert ph.contact(-D, K) == (0.0, 0.0) and ph.contact_stiffness(-D, K) == 0.0
    assert not ph.in_contact(0.0) and ph.in_contact(1e-300)


def test_viscoelastic_damping_force():
    a, rate = 2e-7, 0.3  # the dissipative constant (s) and the overlap rate (m/s)
    fe = K * D**1.5
    assert ph.damping_force(D, rate, K, a, fe) == \
        pytest.approx(1.5 * a * K * math.sqrt(D) * rate, rel=1e-15)
    # the total force is never tensile: the dissipative part is clipped at -fe
    assert ph.damping_force(D, -1e6, K, a, fe) == -fe
    assert ph.damping_force(-D, rate, K, a, fe) == 0.0


def test_wall_spring_coulomb_and_guards():
    k, f, s_max, anchor = 2.0e5, 3.2, 1.6e-5, 1e-6
    x = anchor + 0.4 * s_max
    assert ph.shear(x, 0, anchor, s_max) == pytest.approx(0.4 * s_max, rel=1e-12)
    assert ph.shear(x, -1, anchor, s_max) == -s_max
    assert ph.wall_force(x, 0, anchor, k, f) == pytest.approx(-k * 0.4 * s_max, rel=1e-12)
    assert ph.wall_force(x, 1, anchor, k, f) == -f and ph.wall_force(x, -1, anchor, k, f) == f
    assert ph.wall_stiffness(0, k) == k and ph.wall_stiffness(1, k) == 0.0
    assert ph.shear_energy(0.4 * s_max, k) == pytest.approx(0.5 * k * (0.4 * s_max) ** 2)
    assert ph.open_slip_work(x, 1, x - 2e-6, f) == pytest.approx(f * 2e-6, rel=1e-9)
    assert ph.open_slip_work(x - 2e-6, -1, x, f) == pytest.approx(f * 2e-6, rel=1e-9)
    assert ph.open_slip_work(x, 0, 0.0, f) == 0.0
    # the stick guard fires just beyond the cap: a band of 1e-12 s_max
    lim = ph.stick_limit(x, s_max)
    assert s_max < lim <= s_max * (1 + 1e-12) + 4 * np.spacing(x)
    assert ph.guard(x, 0.1, 0, anchor, lim) == pytest.approx(lim - 0.4 * s_max, rel=1e-12)
    assert ph.guard(x, 0.1, 1, anchor, lim) == 0.1 and ph.guard(x, 0.1, -1, anchor, lim) == -0.1


def test_packed_model_is_the_chain_s_formulas():
    c = cn.Chain(n=6, mu=0.3, normal_force=4.0)
    par, sp = ph.pack_model(c)
    m = 2200.0 * 4.0 / 3.0 * math.pi * 0.009**3  # rho 4/3 pi R^3
    np.testing.assert_allclose(sp["mass"], m, rtol=1e-15)
    np.testing.assert_allclose(sp["wall_f"][1:], 2 * 0.3 * 4.0, rtol=1e-15)  # both walls
    assert sp["wall_f"][0] == 0.0 and sp["wall_k"][0] == 0.0  # the striker has none
    # at the cap the two springs' force equals the Coulomb force
    np.testing.assert_allclose(sp["wall_k"][1:] * sp["s_max"][1:], sp["wall_f"][1:], rtol=1e-14)
    np.testing.assert_allclose(sp["kf"][:-1], sp["kn"][:-1] / m, rtol=1e-15)
    assert par[0]["e0"] == pytest.approx(0.5 * m * 0.88**2, rel=1e-15)


def test_stick_period_is_the_two_springs_oscillation():
    c = cn.Chain(n=5, mu=0.3, normal_force=4.0)
    m, k_t = c.masses[1], c.k_t_spheres[1]
    assert c.stick_period == pytest.approx(2 * math.pi * math.sqrt(m / (2 * k_t)), rel=1e-14)
    assert cn.Chain(n=5, mu=0.0).stick_period == math.inf


def test_ledger_of_a_state():
    c = cn.Chain(n=4, mu=0.3, normal_force=4.0)
    par, sp = ph.pack_model(c)
    sc = ph.columns(sp, bool(par[0]["uniform"]))
    x = np.array([3e-6, 1e-6, 0.5e-6, 0.0])
    v = np.array([0.5, 0.2, -0.1, 0.0])
    s = np.array([0.0, 2e-6, -1e-6, 0.0])
    work, damp = 1e-5, 0.0
    terms = ph.ledger(x, v, s, par[0], sc, work, 0.0, damp, None)
    m, kn, kw = sp["mass"][0], sp["kn"][0], sp["wall_k"][1]
    ke = 0.5 * m * np.sum(v**2)
    he = 0.4 * kn * ((2e-6) ** 2.5 + (0.5e-6) ** 2.5 + (0.5e-6) ** 2.5)
    se = 0.5 * kw * (2e-6**2 + 1e-6**2)
    e0 = 0.5 * m * 0.88**2
    expect = (ke, he, 0.0, se, work, 0.0, 0.0, damp, 0.0, (ke + he + se + work - e0) / e0)
    np.testing.assert_allclose(terms, expect, rtol=1e-12, atol=1e-300)


# -------------------------------------------------------------------- store
def test_store_keys_are_canonical_and_records_checked(tmp_path):
    # one key per value: 1 == 1.0, numpy scalars, dict order
    assert key_of({"a": 1, "b": np.float64(0.5)}) == key_of({"b": 0.5, "a": 1.0})
    assert key_of({"a": [1, 2]}) != key_of({"a": [2, 1]})
    with pytest.raises(TypeError, match="object"):
        canonical(object())
    st = Store(tmp_path / "s")
    path = st.put("k1", {"key": "k1", "x": np.arange(3), "y": math.nan})
    assert st.keys() == {"k1"} and st.get("k1")["x"] == [0, 1, 2]
    rec = json.loads(open(path).read())
    rec["x"] = [0, 1, 5]  # an edited value: its checksum fails
    open(path, "w").write(json.dumps(rec))
    assert st.get("k1") is None and st.get("absent") is None
    with pytest.raises(ValueError, match="is a file"):
        Store(path)


def test_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path):
    p = tmp_path / "f.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(str(p), "w") as fh:
            fh.write("half")
            raise RuntimeError("killed mid-write")
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["f.txt"]
    with atomic_write(str(p), "w") as fh:
        fh.write("new")
    assert p.read_text() == "new"
    # a temporary of a writer that no longer runs is removed; one of a live one kept
    dead = 2**22 + 12345  # above the default pid_max (2^22): no such process
    (tmp_path / f"g.json.{dead}.tmp").write_text("x")
    (tmp_path / f"h.json.{os.getpid()}.tmp").write_text("x")
    assert remove_stale_temporaries(str(tmp_path)) == 1
    assert sorted(os.listdir(tmp_path)) == ["f.txt", f"h.json.{os.getpid()}.tmp"]


# ------------------------------------------------------------ compile cache
def test_stale_cache_files_are_never_read_and_pruned_when_old(tmp_path):
    from chainode import _compile

    # the sources' hash is in every cache file's name (an index of other
    # sources is never unpickled: a renamed class made that raise once)
    loc = _compile._PackageLocator(_compile.source_files, _compile.__file__)
    assert loc.get_disambiguator().endswith(_compile.SOURCE_HASH[:_compile.STAMP_CHARS])
    tag = _compile.SOURCE_HASH[:_compile.STAMP_CHARS]
    names = {"old": "_leapfrog.leapfrog-263.py311.nbi",            # the scheme before
             "other": "_leapfrog.leapfrog-263-0123456789abcdef.py311.1.nbc",
             "ours": f"_leapfrog.leapfrog-263-{tag}.py311.nbi",
             "young": "_hybrid.rhs-90-fedcba9876543210.py311.nbi",
             "not_cache": "notes.txt"}
    for key, name in names.items():
        p = tmp_path / name
        p.write_text("x")
        age = 10.0 if key == "young" else 2 * _compile.STALE_AGE
        os.utime(p, (p.stat().st_atime - age, p.stat().st_mtime - age))
    assert _compile.prune_stale(str(tmp_path)) == 2
    assert sorted(os.listdir(tmp_path)) == sorted(names[k] for k in ("ours", "young",
                                                                     "not_cache"))


# --------------------------------------------------------------------- pool
def _square(x):
    return x * x


def _die_on_three(x):
    if x == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def test_pool_runs_everything_once_here_or_in_workers():
    for jobs in (1, 2):
        got = dict(run_all(_square, range(7), jobs))
        assert got == {i: i * i for i in range(7)}


def test_pool_survives_a_killed_worker():
    got = dict(run_all(_die_on_three, range(6), 2, on_crash=lambda item, msg: ("died", item)))
    assert got == {0: 0, 1: 1, 2: 2, 3: ("died", 3), 4: 4, 5: 5}
    with pytest.raises(WorkerDied):
        dict(run_all(_die_on_three, range(6), 2))


# --------------------------------------------------------------------- case
def test_case_from_keys_and_back():
    c = Case.from_keys({"n": 12, "mu": 0.3, "t_end": 1e-4, "rtol": 1e-9, "record": None})
    assert c.chain == cn.Chain(n=12, mu=0.3) and c.options == cn.CvodeOptions(rtol=1e-9)
    assert c.record == "none" and Case.from_keys(c.keys()) == c
    d = Case.from_keys({"t_end": 1e-4, "method": "central_difference", "dt": 1e-8})
    assert d.keys()["dt"] == 1e-8 and "rtol" not in d.keys()
    for bad, match in (({"t_end": 1e-4, "dt": 1e-8}, "unknown key.*cvode.*dt"),
                       ({"n": 3}, "t_end is required"),
                       ({"t_end": -1.0}, "t_end must be > 0"),
                       ({"t_end": 1e-4, "mu": "high"}, "mu"),
                       ({"t_end": 1e-4, "method": "rk4"}, "method must be one of"),
                       ({"t_end": 1e-4, "n_out": 1}, "n_out"),
                       ({"t_end": 1e-4, "record": "some"}, "record")):
        with pytest.raises(CaseError, match=match):
            Case.from_keys(bad)
    with pytest.raises(CaseError, match="frames"):
        Case(cn.Chain(), 1e-4, frames=("q",))
    # sphere indices (a list, an array) are kept as a tuple: cases compare and hash
    a = Case(cn.Chain(n=12), 1e-4, record=[0, 3, 5])
    b = Case(cn.Chain(n=12), 1e-4, record=np.array([0, 3, 5]))
    assert a == b and hash(a) == hash(b) and a.record == (0, 3, 5)
    assert Case.from_keys(a.keys()) == a


def test_a_case_goes_to_worker_processes_and_back(tmp_path):
    # (a study's cases run in a process pool: a case and its option record
    # must pickle; a frozen record once could not be unpickled, and the
    # README's main job died in its workers)
    import pickle

    from chainode.study._runner import Runner

    for method, opts in (("cvode", {"rtol": 1e-9}), ("central_difference", {"dt": 2e-8}),
                         ("scipy", {"rtol": 1e-7})):
        c = Case(cn.Chain(n=8, mu=0.3), 5e-5, method, opts, n_out=3)
        assert pickle.loads(pickle.dumps(c)) == c
    cases = [Case(cn.Chain(n=8, mu=mu), 5e-5, "central_difference", n_out=3, label=str(mu))
             for mu in (0.2, 0.4)]
    pooled = Runner(str(tmp_path / "a"), jobs=2, quiet=True).run(cases)
    here = Runner(str(tmp_path / "b"), jobs=1, quiet=True).run(cases)
    assert [r.friction_work for r in pooled] == [r.friction_work for r in here]


def test_case_runs_and_keeps_the_frames_asked_for():
    c = Case(cn.Chain(n=10, mu=0.3), 5e-5, "central_difference", {"dt": 2e-8}, n_out=3,
             frames=("v",))
    r = c.run()
    assert r.v.shape == (3, 10) and r.x.shape == (0, 10)
    s = summary(r)
    assert s["method"] == "central_difference" and s["events"] == r.events.size
