"""Results saved in NetCDF-4 and loaded back: everything, exactly, atomically."""

import os
import subprocess
import sys

import numpy as np
import pytest

import chainode as cn

pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

ARRAYS = ("t", "x", "v", "s", "mode", "peak_velocity", "peak_time", "max_overlap",
          "max_overlap_time", "first_slip_time", "friction_work_sphere", "events")


@pytest.fixture(scope="module", params=cn.METHODS)
def saved(request, tmp_path_factory):
    chain = cn.Chain(n=20, mu=0.3, normal_force=4.0)
    opts = {"dt": 2e-8} if request.param == "central_difference" else {"rtol": 1e-9}
    r = cn.simulate(chain, 5e-4, request.param, n_out=11, **opts)
    path = tmp_path_factory.mktemp("nc") / "run.nc"
    assert r.save(path) == str(path)
    return r, path


def _same(a, b):
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
        assert getattr(a, k).dtype == getattr(b, k).dtype, k
    for k in a.energy:
        np.testing.assert_array_equal(a.energy[k], b.energy[k], err_msg=k)
    assert set(a.momentum) == set(b.momentum)
    for k in a.momentum:
        np.testing.assert_array_equal(a.momentum[k], b.momentum[k], err_msg=k)
    assert (a.t_end, a.energy_residual, a.friction_work, a.momentum_residual) == \
        (b.t_end, b.energy_residual, b.friction_work, b.momentum_residual)
    assert a.chain == b.chain and a.stats.as_dict() == b.stats.as_dict() and a.notes == b.notes


def test_round_trip_in_this_process(saved):
    r, path = saved
    _same(r, cn.load(path))


def test_round_trip_in_another_process(saved, tmp_path):
    # the loaded result, pickled by a fresh interpreter, equals the saved one
    r, path = saved
    out = tmp_path / "loaded.npz"
    code = ("import sys, numpy as np, chainode as cn\n"
            "r = cn.load(sys.argv[1])\n"
            "np.savez(sys.argv[2], **{k: getattr(r, k) for k in %r},\n"
            "         **{'energy_' + k: v for k, v in r.energy.items()},\n"
            "         **{'momentum_' + k: v for k, v in r.momentum.items()},\n"
            "         meta=np.array(repr((r.t_end, r.energy_residual, r.chain,\n"
            "                             r.stats.settings))))\n"
            % (ARRAYS,))
    p = subprocess.run([sys.executable, "-c", code, str(path), str(out)], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    with np.load(out, allow_pickle=False) as z:
        for k in ARRAYS:
            np.testing.assert_array_equal(z[k], getattr(r, k), err_msg=k)
        for k in r.energy:
            np.testing.assert_array_equal(z["energy_" + k], r.energy[k], err_msg=k)
        for k in r.momentum:
            np.testing.assert_array_equal(z["momentum_" + k], r.momentum[k], err_msg=k)
        assert str(z["meta"]) == repr((r.t_end, r.energy_residual, r.chain, r.stats.settings))


def test_units_and_names_are_attributes(saved):
    r, _ = saved
    ds = r.to_xarray()
    assert dict(ds.sizes) == {"time": r.t.size, "sphere": 20, "contact": 19,
                              "event": r.events.size}
    assert ds["x"].attrs["units"] == "m" and ds["time"].attrs["units"] == "s"
    assert "long_name" in ds["peak_velocity"].attrs and "versions" in ds.attrs


def test_truncated_or_foreign_files_fail_clearly(saved, tmp_path):
    _, path = saved
    cut = tmp_path / "cut.nc"
    cut.write_bytes(path.read_bytes()[: os.path.getsize(path) // 2])
    with pytest.raises(cn.ResultFileError, match="cut.nc"):
        cn.load(cut)
    other = tmp_path / "other.nc"
    import xarray as xr
    xr.Dataset({"a": ("x", np.arange(3))}).to_netcdf(other, engine="h5netcdf")
    with pytest.raises(cn.ResultFileError, match="not a complete chainode result"):
        cn.load(other)
    with pytest.raises(FileNotFoundError, match="path"):
        cn.load(tmp_path / "missing.nc")


def test_a_failed_save_leaves_nothing(saved, tmp_path, monkeypatch):
    r, _ = saved
    import xarray as xr

    def boom(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(OSError, match="disk full"):
        r.save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []  # no file, no temporary left behind
    with pytest.raises(FileNotFoundError, match="path"):
        r.save(tmp_path / "no" / "such" / "dir.nc")
