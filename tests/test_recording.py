"""record=: which trajectories a result keeps; the frames grow with the wave, not with N."""

import numpy as np
import pytest

import chainode as cn

METHODS = [("cvode", {"rtol": 1e-8}), ("central_difference", {"dt": 1e-8})]
# the paper's friction case: the wave dies near sphere 117 (by 3 ms it is near 97),
# far from the end of 400
LONG = cn.Chain(n=400, mu=0.3, normal_force=4.0)
T_END = 3e-3


@pytest.fixture(scope="module", params=METHODS, ids=[m for m, _ in METHODS])
def runs(request):
    method, opts = request.param
    out = {rec: cn.simulate(LONG, T_END, method, n_out=31, record=rec, **opts)
           for rec in ("all", "reached", "none", 7)}
    return method, out


def test_reached_is_a_prefix_of_all(runs):
    _, r = runs
    full, reached = r["all"], r["reached"]
    m = reached.recorded.size
    assert full.depth < m < LONG.n  # the wave's reach (plus the window's margin), not N
    np.testing.assert_array_equal(reached.recorded, np.arange(m))
    for name in ("x", "v", "s", "mode"):
        np.testing.assert_array_equal(getattr(reached, name), getattr(full, name)[:, :m])
        # beyond the reach every sphere is exactly in its rest state
        rest = getattr(full, name)[:, m:]
        np.testing.assert_array_equal(rest, 0)


def test_ledgers_and_records_do_not_depend_on_record(runs):
    _, r = runs
    full = r["all"]
    for rec, res in r.items():
        for k in full.energy:  # the ledger sums over the spheres reached: the same bits
            np.testing.assert_array_equal(res.energy[k], full.energy[k], err_msg=f"{rec} {k}")
        for k in full.momentum:
            np.testing.assert_array_equal(res.momentum[k], full.momentum[k],
                                          err_msg=f"{rec} {k}")
        for name in ("peak_velocity", "peak_time", "max_overlap", "first_slip_time",
                     "friction_work_sphere"):
            np.testing.assert_array_equal(getattr(res, name), getattr(full, name))
        assert res.energy_residual == full.energy_residual


def test_stride_and_none(runs):
    _, r = runs
    full, every7, none = r["all"], r[7], r["none"]
    np.testing.assert_array_equal(every7.recorded, np.arange(0, LONG.n, 7))
    np.testing.assert_array_equal(every7.v, full.v[:, ::7])
    assert none.v.shape == (31, 0) and none.recorded.size == 0
    # Result.depth is the slip front, read from first_slip_time, which record=
    # does not touch: measured 81 for all four on both integrators.  The
    # 3-sphere bound is what a frame-based reading (main_wave with frames
    # against peaks only) would need; here any difference at all is a bug
    assert r["reached"].depth == full.depth
    assert abs(every7.depth - full.depth) <= 3 and abs(none.depth - full.depth) <= 3


def test_auto_keeps_everything_while_small(runs):
    method, r = runs
    small = cn.simulate(cn.Chain(n=50, mu=0.3, normal_force=4.0), 1e-4, method, n_out=11)
    assert small.recorded.size == 50 and not any("record=" in s for s in small.notes)


@pytest.mark.parametrize("method, opts", METHODS, ids=[m for m, _ in METHODS])
def test_auto_beyond_the_budget_follows_the_wave_and_thins(monkeypatch, method, opts):
    # a budget of 8 columns x 31 frames: the wave reaches ~100 spheres by
    # 3 ms, so the columns thin to every 16th of them (a power of two)
    import chainode.recording as recording

    full = cn.simulate(LONG, T_END, method, n_out=31, record="all", **opts)
    monkeypatch.setattr(recording, "RECORD_BUDGET", 8 * 31)
    r = cn.simulate(LONG, T_END, method, n_out=31, **opts)
    stride = int(r.recorded[1] - r.recorded[0])
    assert r.recorded.size <= 8 and stride in (16, 32)
    np.testing.assert_array_equal(r.recorded, np.arange(0, r.recorded[-1] + 1, stride))
    assert r.recorded[-1] + stride >= full.depth  # the columns cover what moved
    np.testing.assert_array_equal(r.v, full.v[:, r.recorded])  # the same run, thinned
    for k in full.energy:
        np.testing.assert_array_equal(r.energy[k], full.energy[k])
    assert any(f"every {stride}-th of the" in s for s in r.notes)


@pytest.mark.parametrize("method, opts", METHODS, ids=[m for m, _ in METHODS])
def test_a_longer_chain_changes_nothing_the_wave_never_reached(method, opts):
    # 400 and 20,000 spheres: the wave dies near 117; the cost and the
    # answer must not depend on what lies beyond
    a = cn.simulate(LONG, T_END, method, n_out=31, **opts)
    b = cn.simulate(cn.Chain(n=20_000, mu=0.3, normal_force=4.0), T_END, method, n_out=31,
                    record="reached", **opts)
    m = b.recorded.size
    assert m < 400
    np.testing.assert_array_equal(a.v[:, :m], b.v)
    np.testing.assert_array_equal(a.peak_velocity, b.peak_velocity[:400])
    np.testing.assert_array_equal(b.peak_velocity[400:], 0.0)
    assert a.depth == b.depth and a.dissipated_fraction == b.dissipated_fraction
    for k in a.energy:
        np.testing.assert_array_equal(a.energy[k], b.energy[k], err_msg=k)


@pytest.mark.parametrize("bad, err, text", [
    ("some", ValueError, "record must be one of"), (0, ValueError, "stride"),
    (True, TypeError, "bool"), ([0, 400], ValueError, r"\[0, n-1 = 399\]"),
    ([0.5], TypeError, "int sphere indices"), ([[1, 2]], TypeError, "record must be")])
def test_bad_record_is_named(bad, err, text):
    with pytest.raises(err, match=text):
        cn.simulate(LONG, 1e-5, record=bad)


def test_subset_round_trips_through_netcdf(tmp_path, runs):
    _, r = runs
    res = r[7]
    path = res.save(tmp_path / "r.nc")
    back = cn.load(path)
    np.testing.assert_array_equal(back.recorded, res.recorded)
    np.testing.assert_array_equal(back.v, res.v)
    import xarray as xr
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["v"].dims == ("time", "recorded_sphere")
        np.testing.assert_array_equal(ds["recorded_sphere"].values, res.recorded + 1)


def test_spacetime_map_puts_recorded_spheres_where_they_are(runs):
    import matplotlib

    matplotlib.use("Agg")
    from chainode import plotting

    _, r = runs
    fig, ax = plotting.new_figure()
    assert plotting.spacetime(ax, r[7], "stride") is not None
    lo, hi = ax.get_xlim()  # spheres 1, 8, ..., 400 (every 7th from the striker)
    assert lo == pytest.approx(1 - 3.5) and hi == pytest.approx(r[7].recorded[-1] + 1 + 3.5)
    fig2, ax2 = plotting.new_figure()
    assert plotting.spacetime(ax2, r["none"], "none") is None  # says so on the axes
    plotting.plt.close("all")


def test_run_command_records_none_and_still_plots(tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "chainode", "run", "--n", "20", "--t-end",
                          "2e-4", "--record", "none", "--plot", str(tmp_path), "--quiet"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "along_chain.png", "energy_ledger.png", "spacetime_velocity.png"]
