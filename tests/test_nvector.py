"""The compiled N_Vector kernels compute what SUNDIALS' own serial kernels compute."""

import ctypes as C

import numpy as np
import pytest

import chainode as cn
from chainode import _capi, _nvector

pytestmark = pytest.mark.skipif(not _capi.available(), reason="CVODE C API not found")

_vp = C.c_void_p
_d = C.c_double


@pytest.fixture(scope="module")
def lib():
    L = _capi._load()
    core = L["_core"]
    sig = {"N_VLinearSum": (None, [_d, _vp, _d, _vp, _vp]), "N_VScale": (None, [_d, _vp, _vp]),
           "N_VAbs": (None, [_vp, _vp]), "N_VInv": (None, [_vp, _vp]),
           "N_VWrmsNorm": (_d, [_vp, _vp]), "N_VWSqrSumLocal": (_d, [_vp, _vp]),
           "N_VScaleAddMulti": (C.c_int, [C.c_int, C.POINTER(_d), _vp, C.POINTER(_vp),
                                          C.POINTER(_vp)]),
           "N_VLinearCombination": (C.c_int, [C.c_int, C.POINTER(_d), C.POINTER(_vp), _vp])}
    fns = {}
    for name, (res, args) in sig.items():
        f = getattr(core, name)
        f.restype, f.argtypes = res, args
        fns[name] = f
    ctx = _vp()
    assert L["SUNContext_Create"](0, C.byref(ctx)) == 0
    yield L, fns, ctx
    L["SUNContext_Free"](C.byref(ctx))


def _vectors(L, ctx, n, patched, rng):
    out = []
    for _ in range(3):
        v = L["N_VNew_Serial"](n, ctx)
        if patched:
            n_ops = len(_nvector.KERNELS) + len(_nvector.FUSED)
            assert _nvector.install(L["_nvec"], v, L["_offset"],
                                    _capi.scratch_vector(L, ctx)) == n_ops
        a = np.ctypeslib.as_array(L["N_VGetArrayPointer"](v), (n,))
        a[:] = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 2, n)
        out.append((v, a))
    return out


# n = 161: odd, so the vector loops' remainder iterations are exercised too
@pytest.mark.parametrize("n", [1, 7, 161])
def test_kernels_match_library(lib, n):
    L, f, ctx = lib
    coefs = [(0.37, -2.1), (1.0, 1.0), (1.0, -1.0), (-0.5, 0.25), (0.0, 3.0)]
    for alias in ("none", "x", "y"):
        for a, b in coefs:
            res = []
            for patched in (False, True):
                rng = np.random.default_rng(n)
                (x, xa), (y, ya), (z, za) = _vectors(L, ctx, n, patched, rng)
                target = {"none": z, "x": x, "y": y}[alias]
                f["N_VLinearSum"](a, x, b, y, target)
                out = {"none": za, "x": xa, "y": ya}[alias].copy()
                res.append(out)
                for v in (x, y, z):
                    L["N_VDestroy"](v)
            # the library takes shortcuts for special coefficients (a = b:
            # c (x + y) instead of a x + b y), which round differently: equal
            # to a few ulps of the operands' magnitude
            scale = np.abs(res[0]).max() + 1.0
            np.testing.assert_allclose(res[1], res[0], rtol=4e-16, atol=4e-16 * scale,
                                       err_msg=f"LinearSum a={a} b={b} alias={alias}")
    got = []
    for patched in (False, True):
        rng = np.random.default_rng(n + 1)
        (x, xa), (w, wa), (z, za) = _vectors(L, ctx, n, patched, rng)
        wa[:] = np.abs(wa) + 0.1
        vals = [f["N_VWrmsNorm"](x, w), f["N_VWSqrSumLocal"](x, w)]
        f["N_VScale"](-3.5, x, z)
        vals.append(za.copy())
        f["N_VAbs"](x, z)
        vals.append(za.copy())
        f["N_VInv"](w, z)
        vals.append(za.copy())
        f["N_VScale"](2.0, x, x)  # in place
        vals.append(xa.copy())
        got.append(vals)
        for v in (x, w, z):
            L["N_VDestroy"](v)
    lib_vals, ours = got
    # the norms: summation order differs (the kernel's sum is vectorised),
    # relative rounding ~ n ulp at worst
    assert ours[0] == pytest.approx(lib_vals[0], rel=n * 2.3e-16)
    assert ours[1] == pytest.approx(lib_vals[1], rel=n * 2.3e-16)
    for k in range(2, 6):  # elementwise: the same IEEE operation, bit for bit
        assert np.array_equal(ours[k], lib_vals[k]), k


# k: 1 to 13 terms (CVODE's dense output at order q combines q + 1 vectors)
@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 6, 7, 9, 13])
@pytest.mark.parametrize("in_place", [False, True])
def test_fused_kernels_match_library(lib, in_place, k):
    """ScaleAddMulti (Z_j = a_j x + Y_j) and LinearCombination (z = sum c_j X_j)."""
    L, f, ctx = lib
    n = 161
    coef = (_d * k)(*[0.3, -1.7, 2.5, 1.0, -0.04, 7.0, -0.5, 1e-3, 3.0, -2.0, 0.1, 9.0, -4.0][:k])
    outs = []
    for patched in (False, True):
        rng = np.random.default_rng(7)
        vecs = [_vectors(L, ctx, n, patched, rng) for _ in range((2 * k + 3) // 3)]
        flat = [p for group in vecs for p in group][:2 * k + 1]
        x, xa = flat[0]
        ys = [v for v, _ in flat[1:k + 1]]
        zs = ys if in_place else [v for v, _ in flat[k + 1:2 * k + 1]]
        assert f["N_VScaleAddMulti"](k, coef, x, (_vp * k)(*ys), (_vp * k)(*zs)) == 0
        arrays = {v: a for v, a in flat}
        got = [arrays[z].copy() for z in zs]
        target = ys[0] if in_place else zs[-1]
        terms = [arrays[y].copy() for y in ys]  # (before: in place, ys[0] is the target)
        assert f["N_VLinearCombination"](k, coef, (_vp * k)(*ys), target) == 0
        got.append(arrays[target].copy())
        if patched:  # SUNDIALS' order, c0 X0 + c1 X1 + ... left to right: bit for bit
            want = coef[0] * terms[0]
            for j in range(1, k):
                want = want + coef[j] * terms[j]
            assert np.array_equal(arrays[target], want)
        outs.append(got)
        for group in vecs:
            for v, _ in group:
                L["N_VDestroy"](v)
    for ref, ours in zip(*outs):
        # a_j x + Y_j: the same operations as the library's fallback (a loop
        # of N_VLinearSum); the combination sums in the same order too, but
        # starts from c_0 X_0 where the library's may start from a pair
        np.testing.assert_allclose(ours, ref, rtol=1e-15, atol=1e-15 * np.abs(ref).max())


def test_install_refuses_unknown_layout(lib):
    L, _, ctx = lib
    v = L["N_VNew_Serial"](3, ctx)
    try:
        assert _nvector.install(L["_nvec"], v, L["_offset"] + 8,
                                _capi.scratch_vector(L, ctx)) == 0
    finally:
        L["N_VDestroy"](v)


def test_simulation_same_with_library_kernels():
    chain = cn.Chain(n=40, mu=0.3, normal_force=4.0)
    a = cn.simulate(chain, 1.5e-3, rtol=1e-10, vector_ops="numba")
    b = cn.simulate(chain, 1.5e-3, rtol=1e-10, vector_ops="sundials")
    assert a.stats.settings["vector_ops"] == "numba"
    assert b.stats.settings["vector_ops"] == "sundials"
    keys = ["sphere", "from_mode", "to_mode"]
    assert np.array_equal(a.events[keys], b.events[keys])
    # only the norms' last bits differ, which moves CVODE's step choices a
    # little: the two runs agree to well within the rtol 1e-10 error
    assert a.dissipated_fraction == pytest.approx(b.dissipated_fraction, rel=1e-8)
    np.testing.assert_allclose(a.events["t"], b.events["t"], rtol=0, atol=1e-10)
