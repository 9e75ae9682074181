import numpy as np
import pytest

import chainode as cn

C = cn.Chain(n=10)


@pytest.mark.parametrize(
    "args, kw, exc, name",
    [
        ((C, -1.0), {}, ValueError, "t_end"),
        ((C, float("nan")), {}, ValueError, "t_end"),
        ((C, "1ms"), {}, TypeError, "t_end"),
        (("chain", 1e-4), {}, TypeError, "chain"),
        ((C, 1e-4, "rk4"), {}, ValueError, "method"),
        ((C, 1e-4), dict(dt=1e-8), TypeError, "dt"),  # dt is not a cvode option
        ((C, 1e-4, "central_difference"), dict(rtol=1e-8), TypeError, "rtol"),
        ((C, 1e-4, "central_difference"), dict(dt=-1e-8), ValueError, "dt"),
        ((C, 1e-4, "central_difference"), dict(dt=1e-3), ValueError, "dt"),
        ((C, 1e-3, "central_difference"), dict(dt=5e-5), ValueError, "stability"),
        ((C, 1e-4), dict(rtol=0.5), ValueError, "rtol"),
        ((C, 1e-4), dict(rtol=0.0), ValueError, "rtol"),
        ((C, 1e-4), dict(atol=np.ones(3)), ValueError, "atol"),
        ((C, 1e-4), dict(atol=-1.0), ValueError, "atol"),
        ((C, 1e-4), dict(integrator="rk45"), ValueError, "integrator"),
        ((C, 1e-4), dict(backend="gpu"), ValueError, "backend"),
        ((C, 1e-4), dict(restart="never"), ValueError, "restart"),
        ((C, 1e-4), dict(vector_ops="avx"), ValueError, "vector_ops"),
        ((C, 1e-4), dict(nonlin_conv_coef=0.0), ValueError, "nonlin_conv_coef"),
        ((C, 1e-4), dict(nonlin_conv_coef="big"), TypeError, "nonlin_conv_coef"),
        ((C, 1e-4), dict(max_order=13), ValueError, "max_order"),
        ((C, 1e-4), dict(max_events=0), ValueError, "max_events"),
        ((C, 1e-4), dict(t_eval=[0.0, 2e-4]), ValueError, "t_eval"),
        ((C, 1e-4), dict(t_eval=[1e-5, 1e-5]), ValueError, "t_eval"),
        ((C, 1e-4), dict(n_out=1), ValueError, "n_out"),
    ],
)
def test_bad_arguments_name_the_parameter(args, kw, exc, name):
    with pytest.raises(exc, match=rf"\b{name}\b"):  # "mu" must not match "must"
        cn.simulate(*args, **kw)


def test_result_shapes_are_the_same_for_both_methods():
    t_eval = np.linspace(0.0, 1e-4, 5)
    for method in cn.METHODS:
        r = cn.simulate(C, 1e-4, method, t_eval=t_eval)
        assert r.x.shape == r.v.shape == r.s.shape == r.mode.shape == (5, 10)
        assert r.peak_velocity.shape == r.peak_time.shape == (10,)
        assert r.max_contact_force.shape == (9,)
        assert set(r.energy) == {"kinetic", "hertz", "end_wall", "shear", "friction",
                                 "microslip", "plastic", "damping", "load", "residual"}
        assert set(r.momentum) == {"momentum", "wall_impulse", "end_impulse", "load_impulse",
                                   "residual"}
        assert r.stats.method == method and r.stats.steps > 0 and r.stats.wall_time > 0
        np.testing.assert_allclose(r.t, t_eval, rtol=0, atol=1e-15)
        # the initial state: striker at v0, all else at rest, ledger = E0
        assert r.v[0, 0] == C.v0 and not np.any(r.v[0, 1:])
        # the same product m v0^2 / 2 computed twice: equal to rounding
        assert r.energy["kinetic"][0] == pytest.approx(C.energy_in, rel=1e-15)


def test_wave_speed_arguments():
    r = cn.simulate(C, 1e-4)
    with pytest.raises(ValueError, match="first"):
        r.wave_speed(5, 20)
