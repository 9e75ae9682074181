"""Property tests over random valid chains (hypothesis, derandomized: the same examples in CI).

Small chains and short times, so that the examples stay fast.  What every
valid chain must satisfy: the energy ledger closes within what the
integrator promises, CVODE and the central difference agree, nothing is
printed.
"""

import numpy as np
import pytest

import chainode as cn

hyp = pytest.importorskip("hypothesis")
st = hyp.strategies

CHAINS = st.builds(
    cn.Chain,
    n=st.integers(3, 16),
    mu=st.sampled_from([0.0, 0.05, 0.3, 0.7]),
    normal_force=st.floats(0.5, 10.0),
    v0=st.floats(0.1, 2.0),
    radius=st.floats(3e-3, 15e-3),
    density=st.floats(1000.0, 8000.0),
    youngs_modulus=st.floats(10e9, 200e9),
    poisson_ratio=st.floats(0.1, 0.45),
)


@st.composite
def hetero_chains(draw):
    """Chains with per-sphere materials, sizes and wall forces, end walls, precompression
    and damping."""
    n = draw(st.integers(3, 16))

    def per_sphere(lo, hi):
        return draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n))

    far_end = draw(st.sampled_from(["free", "wall"]))
    return cn.Chain(
        n=n, mu=draw(st.sampled_from([0.0, 0.05, 0.3, 0.7])),
        normal_force=per_sphere(0.5, 10.0), v0=draw(st.floats(0.1, 2.0)),
        radius=per_sphere(3e-3, 15e-3), density=per_sphere(1000.0, 8000.0),
        youngs_modulus=per_sphere(10e9, 200e9), poisson_ratio=per_sphere(0.1, 0.45),
        far_end=far_end,
        precompression=draw(st.sampled_from([0.0, 0.5, 3.0])) if far_end == "wall" else 0.0,
        damping=draw(st.sampled_from([None, 1e-8, 1e-7])))


SETTINGS = hyp.settings(max_examples=12, deadline=None, derandomize=True,
                        suppress_health_check=list(hyp.HealthCheck))


def _t_end(chain):
    # long enough for the wave to cross the chain: ~3 contact times per sphere
    return 3.0 * chain.n * chain.contact_time


@SETTINGS
@hyp.given(CHAINS)
def test_both_integrators_close_the_ledger_and_agree(chain):
    t_end = _t_end(chain)
    a = cn.simulate(chain, t_end, rtol=1e-10, n_out=5)
    dt = cn.stability_limit(chain) / 100  # the paper's 2e-8 is 1/750 of its limit
    b = cn.simulate(chain, t_end, "central_difference", dt=dt, n_out=5)
    # measured over 150 random chains of this strategy (not derandomized):
    # CVODE residual <= 4.0e-8, CD residual <= 6.2e-6, dissipated fractions
    # apart by <= 8.1e-5 relative, depths always equal; bounds 5-8x those
    assert a.energy_residual < 2e-7
    assert b.energy_residual < 5e-5
    assert a.depth == b.depth
    assert abs(a.dissipated_fraction - b.dissipated_fraction) <= \
        5e-4 * max(a.dissipated_fraction, b.dissipated_fraction) + 1e-9
    assert np.all(a.friction_work_sphere >= 0.0) and np.all(b.friction_work_sphere >= 0.0)
    if chain.mu == 0.0:
        assert a.events.size == b.events.size == 0
    # the momentum ledger: measured <= 2.1e-6 (CVODE: slip -> stick switches
    # without a restart, see docs/chains.md) and <= 1.8e-12 (the central
    # difference conserves it to rounding)
    assert a.momentum_residual < 1e-5
    assert b.momentum_residual < 1e-11


@SETTINGS
@hyp.given(hetero_chains())
def test_heterogeneous_chains_close_both_ledgers_and_agree(chain):
    t_end = _t_end(chain)
    a = cn.simulate(chain, t_end, rtol=1e-10, n_out=5)
    b = cn.simulate(chain, t_end, "central_difference", dt=cn.stability_limit(chain) / 100,
                    n_out=5)
    # measured over 150 random chains of this strategy (not derandomized):
    # energy residual <= 1.5e-6 (CVODE; damped chains: the damping-work
    # quadrature) and <= 6.7e-6 (CD), momentum <= 3.3e-6 and <= 3.0e-12,
    # dissipated fractions apart by <= 1.3e-4 relative, depths always equal
    assert a.energy_residual < 1e-5
    assert b.energy_residual < 5e-5
    assert a.momentum_residual < 2e-5
    assert b.momentum_residual < 1e-11
    assert a.depth == b.depth
    assert abs(a.dissipated_fraction - b.dissipated_fraction) <= \
        5e-4 * max(a.dissipated_fraction, b.dissipated_fraction) + 1e-9


@SETTINGS
@hyp.given(chain=CHAINS)
def test_a_run_prints_nothing(capfd, chain):
    # at the file-descriptor level: CVODE's own warnings would go to C's stderr
    capfd.readouterr()
    cn.simulate(chain, _t_end(chain) / 3, rtol=1e-8, n_out=3)
    cn.simulate(chain, _t_end(chain) / 3, "central_difference",
                dt=cn.stability_limit(chain) / 100, n_out=3)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
