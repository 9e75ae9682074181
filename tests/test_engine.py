"""The engine room: option records, the Jacobian, small wall forces, an independent model."""

import os
import subprocess
import sys

import numpy as np
import pytest

import chainode as cn
from chainode import _hybrid
from chainode.physics import pack_model

SHORT = cn.Chain(n=12, mu=0.3, normal_force=4.0)


# ------------------------------------------------------------------ options
def test_options_reject_unknown_keys_by_name_and_check_types_first():
    with pytest.raises(TypeError, match="rtoll"):
        cn.CvodeOptions(rtoll=1e-8)
    with pytest.raises(TypeError, match="rtol must be a real number"):
        cn.CvodeOptions(rtol="1e-8")  # the type, before any range check
    with pytest.raises(TypeError, match="window must be True or False"):
        cn.CvodeOptions(window=1)
    with pytest.raises(TypeError, match="ledger_every"):
        cn.CentralDifferenceOptions(ledger_every=1.5)
    with pytest.raises(AttributeError, match="frozen"):
        cn.CvodeOptions().rtol = 1e-3
    assert cn.CvodeOptions(rtol=1e-9) == cn.CvodeOptions().replace(rtol=1e-9)


@pytest.mark.parametrize("opt", [{"vector_ops": "numba"}, {"nonlin_conv_coef": 0.8}])
def test_capi_only_options_are_an_error_with_sksundae(opt):
    # before: silently ignored
    with pytest.raises(ValueError, match=next(iter(opt))):
        cn.simulate(SHORT, 1e-4, backend="sksundae", **opt)


def test_settings_come_from_the_record():
    r = cn.simulate(SHORT, 1e-4, rtol=1e-9, nonlin_conv_coef=0.5, sample_dt=0.0)
    for f in cn.CvodeOptions.FIELDS:
        assert f.name in r.stats.settings, f.name
    s = r.stats.settings
    assert (s["rtol"], s["nonlin_conv_coef"], s["sample_dt"]) == (1e-9, 0.5, 0.0)
    # the same product computed twice (MAX_STEP_FRACTION * contact_time): rounding only
    assert s["max_step"] == pytest.approx(SHORT.contact_time / 20, rel=1e-15)
    d = cn.simulate(SHORT, 1e-4, "central_difference", dt=1e-8).stats.settings
    assert d == {"dt": 1e-8, "max_events": 1_000_000, "ledger_every": 1, "window": True,
                 "final_window": d["final_window"]}
    assert 2 <= d["final_window"] <= SHORT.n


@pytest.mark.parametrize("method", cn.METHODS)
def test_max_events_means_the_same_for_both_integrators(method):
    # before: an error for CVODE, a silently truncated log for the central difference
    with pytest.raises(cn.ChatteringError, match="max_events=5"):
        cn.simulate(cn.Chain(n=40), 2e-3, method, max_events=5)


def test_options_record_and_keywords_combine():
    rec = cn.CvodeOptions(rtol=1e-9, window=False)
    r = cn.simulate(SHORT, 1e-4, options=rec, max_order=4)
    assert r.stats.settings["window"] is False and r.stats.settings["max_order"] == 4
    with pytest.raises(TypeError, match="CentralDifferenceOptions"):
        cn.simulate(SHORT, 1e-4, "central_difference", options=rec)


# ----------------------------------------------------------------- Jacobian
@pytest.mark.parametrize("chain", [
    cn.Chain(n=8, mu=0.3, normal_force=4.0),
    cn.Chain.dimer(8, radius=(9e-3, 5e-3), density=(2200.0, 7800.0), mu=0.3, far_end="wall"),
], ids=["uniform", "dimer_end_wall"])
def test_band_jacobian_matches_finite_differences(chain):
    rng = np.random.default_rng(3)
    params, sp = pack_model(chain)
    par = params[0]
    hs = _hybrid.new_hybrid_state(np.zeros(8), chain.s_max_spheres, 4)
    hs.mode[:] = [0, 0, 1, 0, -1, 0, 0, 1]
    hs.anchor[:] = rng.normal(0, 1e-7, 8)
    y = np.zeros(16)
    y[0::2] = np.cumsum(rng.uniform(-2e-6, 3e-6, 8))[::-1]  # some contacts closed, some open
    y[1::2] = rng.normal(0, 0.1, 8)
    jj = np.zeros((16, 16))
    _hybrid.jacobian(y, par, sp, hs, jj)
    fd = np.zeros((16, 16))
    f0, f1 = np.zeros(16), np.zeros(16)
    for k in range(16):
        h = 1e-12 if k % 2 == 0 else 1e-6  # small against the overlaps and speeds
        yp, ym = y.copy(), y.copy()
        yp[k] += h
        ym[k] -= h
        _hybrid.rhs(yp, par, sp, hs, f1)
        _hybrid.rhs(ym, par, sp, hs, f0)
        fd[:, k] = (f1 - f0) / (2 * h)
    # central differences: truncation ~h^2 f''' / 6 relative to the entries
    # (the Hertz stiffness at overlaps of ~1e-6 m varies on that scale):
    # 1e-5 of the largest entry; a wrong wall or contact term is O(1) off
    np.testing.assert_allclose(jj, fd, rtol=0, atol=1e-5 * np.abs(jj).max())


# ---------------------------------------------------- small wall forces, mu -> 0
@pytest.mark.parametrize("fy", np.geomspace(1e-12, 1e-2, 11))
def test_any_small_wall_force_runs(fy):
    # before: "guards did not settle" for 14 of 41 such F_y (the guard band
    # fell below the rounding of x - anchor)
    r = cn.simulate(cn.Chain(n=80, mu=0.3, normal_force=fy), 3e-3, n_out=3)
    assert r.stats.events > 0 and 0.0 < r.dissipated_fraction < 1.0


@pytest.mark.rounding
def test_vanishing_friction_approaches_the_frictionless_chain():
    # friction force 2 mu F_y against a contact force ~100 N: the peaks
    # approach the frictionless ones in proportion to F_y, down to CVODE's own
    # error at rtol 1e-10 (~4e-9 of v0 on these peaks).  Measured (of v0):
    # 7.36e-4, 7.29e-5, 7.22e-6 at F_y 1e-2, 1e-3, 1e-4 N (10.1x a decade; 5x
    # to 20x is asked: a friction term of another order falls 100x or 1x),
    # 3.8e-9 at 1e-10 N (4.5e-11 at rtol 1e-12: CVODE's error, not friction;
    # the bound 1e-7 says the limit is reached).  The last sphere is left
    # out: its peak is the plateau it flies off with (test_window), which in
    # this limit moves by ~2e-7 of v0 with rounding (2.3e-7 at 1e-10 N and
    # 7e-9 at 1e-7 N on one version, 6.6e-9 and 2.7e-7 on the one before:
    # the earlier form of this test, a monotone fall through 1e-7 and 1e-10
    # N, compared two such samples).  The differences move with rounding, so
    # the bounds are on medians over three rtols about 1e-10 (1e-10 / 1.2,
    # 1e-10, 1.2e-10), each pair of runs at the same rtol.  Over 5 rtols from
    # 1e-10 / 1.5 to 1.5e-10: the decade ratios 10.087-10.095, the 1e-10 N
    # difference 1.6e-9-3.8e-9.
    def off(fy, free, rtol):
        r = cn.simulate(cn.Chain(n=40, mu=0.3, normal_force=fy), 1.5e-3, rtol=rtol, n_out=3)
        return np.max(np.abs(r.peak_velocity - free.peak_velocity)[:-1]) / free.chain.v0

    ratios, limit = [], []
    for rtol in (1e-10 / 1.2, 1e-10, 1.2e-10):
        free = cn.simulate(cn.Chain(n=40, mu=0.0), 1.5e-3, rtol=rtol, n_out=3)
        d = [off(fy, free, rtol) for fy in (1e-2, 1e-3, 1e-4)]
        ratios.append([a / b for a, b in zip(d, d[1:])])
        limit.append(off(1e-10, free, rtol))
    ratios = np.median(ratios, axis=0)
    assert np.all((5.0 < ratios) & (ratios < 20.0)), ratios
    assert np.median(limit) < 1e-7, limit


def test_small_wall_force_agrees_with_the_central_difference():
    chain = cn.Chain(n=30, mu=0.3, normal_force=1e-6)
    a = cn.simulate(chain, 1e-3, rtol=1e-10, n_out=3)
    b = cn.simulate(chain, 1e-3, "central_difference", dt=1e-8, n_out=3)
    # CD at dt 1e-8: dissipation error ~1e-8 relative on the paper's chains;
    # the tiny-cap chain has no stronger non-smoothness per sphere
    assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, rel=1e-5)
    assert a.depth == b.depth


# ------------------------------------------------------- an independent model
def _numpy_leapfrog(n, mu, fy, v0, t_end, dt, R=9e-3, rho=2200.0, kn=3.3e9):
    """The paper's scheme written straight from MODEL.md, in plain numpy."""
    m = rho * 4 / 3 * np.pi * R**3
    dw = (fy / kn) ** (2 / 3)  # F_y = Kn dw^1.5
    kt = 2 / 7 * kn * np.sqrt(dw)  # per wall
    smax = mu * fy / kt
    x, v, s = np.zeros(n), np.zeros(n), np.zeros(n)
    v[0] = v0
    work = 0.0

    def acc(x, s):
        d = np.clip(x[:-1] - x[1:], 0, None)
        f = kn * d**1.5
        a = np.zeros(n)
        a[:-1] -= f
        a[1:] += f
        a[1:] -= 2 * kt * s[1:]  # two walls, sphere 1 has none
        return a / m

    a = acc(x, s)
    first_slip = np.full(n, np.nan)
    for k in range(1, int(round(t_end / dt)) + 1):
        vh = v + 0.5 * dt * a
        dx = vh * dt
        x = x + dx
        st = s + dx
        st[0] = 0.0
        over = np.abs(st) > smax
        slid = np.where(over, np.abs(st) - smax, 0.0)
        work += np.sum(2 * mu * fy * slid)
        first_slip[over & np.isnan(first_slip)] = k * dt
        s = np.clip(st, -smax, smax)
        a = acc(x, s)
        v = vh + 0.5 * dt * a
    return work / (0.5 * m * v0**2), first_slip


def test_both_integrators_against_an_independent_model():
    # catches an error both integrators would share (e.g. one wall instead of
    # two in the wall terms: the dissipated fraction moves by ~10 %)
    t_end, dt = 3e-4, 1e-8
    df, first = _numpy_leapfrog(12, 0.3, 4.0, 0.88, t_end, dt)
    cd = cn.simulate(SHORT, t_end, "central_difference", dt=dt, n_out=2)
    cv = cn.simulate(SHORT, t_end, rtol=1e-10, n_out=2)
    # the same scheme and step: equal up to the order of the sums (1e-12)
    assert cd.dissipated_fraction == pytest.approx(df, rel=1e-12)
    # CVODE against the scheme: its O(dt^2) error, ~1e-8 relative at 1e-8 s
    # (test_frictionless measures order 1.9 on the dissipation); 1e-6 bound
    assert cv.dissipated_fraction == pytest.approx(df, rel=1e-6)
    assert 0.05 < df < 1.0
    s = np.isfinite(first)
    assert np.array_equal(s, cv.slipped)
    # onsets: the numpy model flags the step after the cap is crossed (<= dt)
    np.testing.assert_allclose(cv.first_slip_time[s], first[s], rtol=0, atol=1.5 * dt)


# ----------------------------------------------------- read-only installations
def test_no_writable_cache_directory_compiles_in_memory():
    # Every decorator of _compile without a cache: two C callbacks
    # (``callback``; the right-hand side inlines the whole model) and a
    # ``kernel`` that calls an ``inline`` function and ``at``.  (The CVODE
    # loop and the central difference are made by the same decorators;
    # compiling the central difference here too cost 8 s of the suite, the
    # CVODE loop a minute.)  The kernel's numbers are checked against numpy:
    # the same products, so equal to rounding (rtol 1e-15).
    code = ("import tempfile\n"
            "def no(*a, **k):\n"
            "    raise OSError('read-only file system')\n"
            "tempfile.TemporaryFile = no\n"
            "import numpy as np\n"
            "import chainode as cn\n"
            "from chainode import _compile, _capi, physics\n"
            "assert _compile.CACHE_DIR is None\n"
            "assert _capi._rhs_uniform_c.address and _capi._root_c.address\n"
            "_, sph = physics.pack_model(cn.Chain(n=10, mu=0.3, normal_force=4.0))\n"
            "rng = np.random.default_rng(1)\n"
            "x, start, closed = rng.normal(size=10), rng.normal(size=10), rng.random(10)\n"
            "mode = np.array([0, 1, -1, 1, 0, -1, 1, 1, 0, -1], np.int8)\n"
            "out = np.zeros(10)\n"
            "physics.friction_work(x, mode, start, closed, physics.columns(sph, False), out)\n"
            "want = closed + sph['wall_f'] * mode * (x - start)\n"
            "print(np.allclose(out, want, rtol=1e-15, atol=0)\n"
            "      and np.all((out != closed) == (mode != 0)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True" and out.stderr == ""


def test_a_kernel_numba_cannot_cache_is_compiled_in_memory(tmp_path):
    # numba declines to cache a function with dynamic globals (at NUMBA_OPT=0
    # _ewt_c has them) and warns naming its file: chainode's cache locator
    # must carry that file (it did not: AttributeError where it was compiled)
    env = {**os.environ, "NUMBA_OPT": "0", "NUMBA_CACHE_DIR": str(tmp_path)}
    code = "import chainode\nprint(chainode._capi._ewt_c.address != 0)\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"
    assert "Cannot cache compiled function" in out.stderr  # the path this test is about


# ------------------------------------------------ kernels for compiled callers only
_COMPILED = {"kernel", "inline", "callback", "njit", "cfunc", "overload", "register_jitable"}


def _internal_kernels():
    """{name: dispatcher} of every ``@kernel(internal=True)`` in the package."""
    import importlib
    import pkgutil

    from chainode._compile import _InternalDispatcher

    found = {}
    for m in pkgutil.walk_packages(cn.__path__, "chainode."):
        mod = importlib.import_module(m.name)
        for name, obj in vars(mod).items():
            if isinstance(obj, _InternalDispatcher) and obj.py_func.__module__ == m.name:
                found[name] = obj
    return found


def _python_references(names):
    """``file:line name`` of each reference to ``names`` outside a compiled function's body."""
    import ast

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def compiled(fd):
        return any(isinstance(n, ast.Name) and n.id in _COMPILED
                   or isinstance(n, ast.Attribute) and n.attr in _COMPILED
                   for d in fd.decorator_list for n in [d.func if isinstance(d, ast.Call) else d])

    hits = []

    def visit(node, inside, path):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside = compiled(node)
        name = node.id if isinstance(node, ast.Name) else \
            node.attr if isinstance(node, ast.Attribute) else None
        if name in names and not inside:
            hits.append(f"{path}:{node.lineno} {name}")
        for child in ast.iter_child_nodes(node):
            visit(child, inside, path)

    for top in ("chainode", "tests", "benchmarks", "tools"):
        for dirpath, _, files in os.walk(os.path.join(root, top)):
            for f in files:
                path = os.path.join(dirpath, f)
                if f.endswith(".py") and path != os.path.abspath(__file__):
                    with open(path) as fh:
                        visit(ast.parse(fh.read()), False, os.path.relpath(path, root))
    return hits


def test_no_python_code_calls_a_kernel_compiled_without_its_python_wrapper():
    # an internal kernel has no Python wrapper (numba would call a null
    # pointer): only compiled functions may name it.  Any other mention, in
    # the package, its tests, benchmarks or tools, fails here (a kernel that
    # Python must call is a plain @kernel)
    kernels = _internal_kernels()
    assert {"_on_root", "commit", "grow_window", "_axpby_inplace"} <= set(kernels)
    assert _python_references(set(kernels)) == []
    # (and the check finds such a mention: run_hybrid's own, from cvode.py)
    assert any(h.startswith("chainode/cvode.py:") for h in _python_references({"run_hybrid"}))


def test_an_internal_kernel_called_from_python_raises_not_crashes():
    from chainode import _observer
    from chainode._compile import InternalKernelCalled

    with pytest.raises(InternalKernelCalled, match="_observer.commit"):
        _observer.commit(0.0, 1.0, None, None, None, 0)


# ------------------------------------------------ central difference: what moves
@pytest.mark.parametrize("mu, n, t_end", [(0.0, 60, 2e-4), (0.3, 60, 2e-4),  # front inside
                                          (0.0, 15, 1e-3), (0.3, 15, 1e-3)])  # end reached
def test_central_difference_window_changes_no_bit(mu, n, t_end):
    # ahead of the wave every sphere is exactly at rest and feels no force:
    # leaving those out of the loop must give the full loop's result exactly
    chain = cn.Chain(n=n, mu=mu)
    a = cn.simulate(chain, t_end, "central_difference", dt=1e-8, n_out=41)
    b = cn.simulate(chain, t_end, "central_difference", dt=1e-8, n_out=41, window=False)
    assert b.stats.settings["final_window"] == n
    if n == 60:
        assert a.stats.settings["final_window"] < n  # the front did not reach the end
    else:
        assert a.stats.settings["final_window"] == n
    for name in ("x", "v", "s", "mode", "peak_velocity", "peak_time", "max_overlap",
                 "max_overlap_time", "first_slip_time", "friction_work_sphere", "events"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for k in a.energy:
        np.testing.assert_array_equal(a.energy[k], b.energy[k], err_msg=k)
    assert a.energy_residual == b.energy_residual


@pytest.mark.parametrize("method, options", [
    ("cvode", {}), ("cvode", {"backend": "sksundae"}), ("central_difference", {})],
    ids=["capi", "sksundae", "central_difference"])
def test_uniform_and_general_code_paths_agree_bit_for_bit(method, options):
    # the paper's chain runs on numbers (SphereColumns of a uniform chain),
    # the same chain given as arrays on the general path (its own compiled
    # kernels and C callbacks): the same arithmetic, so the same bits.  (This
    # catches a path running the other's code, as cached closures once did.)
    uniform = cn.Chain(n=40)
    general = cn.Chain(n=40, radius=[9e-3] * 40)
    assert uniform.uniform and not general.uniform
    a = cn.simulate(uniform, 1e-3, method, n_out=11, **options)
    b = cn.simulate(general, 1e-3, method, n_out=11, **options)
    for name in ("x", "v", "s", "peak_velocity", "max_overlap", "friction_work_sphere"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.events, b.events)
