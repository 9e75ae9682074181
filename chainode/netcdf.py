"""Results in an open format: ``Result.to_xarray()``, ``Result.save()``, ``chainode.load()``.

A result becomes an :class:`xarray.Dataset` with the dimensions ``time``
(output frames), ``sphere``, ``contact`` and ``event`` (and
``recorded_sphere`` for the trajectories when ``record=`` kept a subset), units and long names
as attributes; the chain, the statistics with the integrator settings, the
notes and the versions are JSON attributes.  Files are NetCDF-4 written by
xarray with the ``h5netcdf`` engine (NetCDF-4 on h5py's HDF5 wheel, no
netCDF-C library needed; any NetCDF-4 reader opens them).  A save goes to a
temporary file in the same directory, renamed into place when complete, so
an interrupted save never leaves a file that loads as if it were whole; a
file without the completion mark, truncated or not a chainode result raises
:class:`ResultFileError`.

xarray, h5netcdf and h5py are an optional extra: ``pip install chainode[io]``.
"""

from __future__ import annotations

import json
import os
import tempfile

import numpy as np

from .result import ENERGY_TERMS, MOMENTUM_TERMS
from .store import file_mode

__all__ = ["to_xarray", "from_xarray", "save", "load", "ResultFileError", "FORMAT"]

#: the format's name and version, written into every file
FORMAT = "chainode-result-3"
#: formats read (2: every trajectory on the ``sphere`` dimension; 3 adds
#: ``recorded_sphere`` when ``record=`` kept a subset)
READABLE = ("chainode-result-2", FORMAT)

_FRAMES = {  # name: (long name, units)
    "x": ("displacement from the touching start position", "m"),
    "v": ("velocity", "m/s"),
    "s": ("wall shear displacement", "m"),
    "mode": ("wall contact mode (0 stick, +1 slip+, -1 slip-)", "1"),
}
_SPHERES = {
    "peak_velocity": ("maximum velocity over the run", "m/s"),
    "peak_time": ("time of the maximum velocity", "s"),
    "first_slip_time": ("time of the first slip (NaN: never)", "s"),
    "friction_work_sphere": ("friction work at the end of the run", "J"),
}
_CONTACTS = {
    "max_overlap": ("maximum Hertz overlap", "m"),
    "max_overlap_time": ("time of the maximum overlap", "s"),
}
# the ledgers' terms as result.py names them, with units
_ENERGY = {**{k: "J" for k in ENERGY_TERMS}, "residual": "1"}
_MOMENTUM = {**{k: "kg m/s" if k == "momentum" else "N s" for k in MOMENTUM_TERMS},
             "residual": "1"}
_EVENTS = {"t": ("switch time", "s"), "index": ("array index (striker = 0)", "1"),
           "sphere": ("sphere number (striker = 1)", "1"),
           "from_mode": ("mode before", "1"), "to_mode": ("mode after", "1")}


class ResultFileError(ValueError):
    """A file that is not a complete chainode result (the message names the file)."""


def _xr():
    try:
        import xarray
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("saving and loading results needs xarray and h5netcdf: "
                          "pip install 'chainode[io]'") from exc
    return xarray


def _versions() -> dict:
    import numba
    import scipy
    import sksundae

    from . import __version__
    return {"chainode": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "scikit-sundae": sksundae.__version__}


def to_xarray(result):
    """The result as an :class:`xarray.Dataset` (everything in it; see the module docstring)."""
    xr = _xr()
    n = result.chain.n
    data = {}
    everyone = result.recorded.size == n and result.recorded_prefix == n
    frame_dim = "sphere" if everyone else "recorded_sphere"  # (record= kept a subset)
    for k, (name, unit) in _FRAMES.items():
        data[k] = (("time", frame_dim), getattr(result, k), {"long_name": name, "units": unit})
    for k, (name, unit) in _SPHERES.items():
        data[k] = (("sphere",), getattr(result, k), {"long_name": name, "units": unit})
    for k, (name, unit) in _CONTACTS.items():
        data[k] = (("contact",), getattr(result, k), {"long_name": name, "units": unit})
    for k, unit in _ENERGY.items():
        data[f"energy_{k}"] = (("time",), result.energy[k],
                               {"long_name": f"energy ledger: {k}", "units": unit})
    for k, unit in _MOMENTUM.items():
        data[f"momentum_{k}"] = (("time",), result.momentum[k],
                                 {"long_name": f"momentum ledger: {k}", "units": unit})
    for k, (name, unit) in _EVENTS.items():
        data[f"event_{k}"] = (("event",), result.events[k], {"long_name": name, "units": unit})
    coords = {"time": ("time", result.t, {"long_name": "output time", "units": "s"}),
              "sphere": ("sphere", np.arange(1, n + 1), {"long_name": "sphere (striker = 1)"}),
              "contact": ("contact", np.arange(1, n), {"long_name": "contact between "
                                                       "spheres k and k + 1"})}
    if not everyone:
        coords["recorded_sphere"] = ("recorded_sphere", result.recorded + 1,
                                     {"long_name": "sphere of the recorded trajectories "
                                                   "(striker = 1)"})
    attrs = {"format": FORMAT, "t_end": result.t_end,
             "energy_residual": result.energy_residual, "friction_work": result.friction_work,
             "momentum_residual": result.momentum_residual,
             "chain": json.dumps(result.chain.as_dict()),
             "stats": json.dumps(result.stats.as_dict()), "notes": json.dumps(result.notes),
             "versions": json.dumps(_versions()), "complete": 1}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def from_xarray(ds):
    """The :class:`~chainode.Result` of a dataset made by :func:`to_xarray`."""
    from .chain import Chain
    from .result import EVENT_DTYPE, Result, SolverStats

    events = np.empty(ds.sizes["event"], EVENT_DTYPE)
    for k in _EVENTS:
        events[k] = ds[f"event_{k}"].values
    meta = ds.attrs
    chain = Chain(**json.loads(meta["chain"]))
    n = chain.n
    for k in _SPHERES:  # the arrays must be the chain's (a file edited or mixed up)
        if ds[k].shape != (n,):
            raise ValueError(f"{k} has shape {ds[k].shape}, but the chain has n = {n} spheres")
    for k in _CONTACTS:
        if ds[k].shape != (n - 1,):
            raise ValueError(f"{k} has shape {ds[k].shape}, but the chain has {n - 1} contacts")
    return Result(
        chain=chain, t_end=float(meta["t_end"]),
        t=ds["time"].values, **{k: ds[k].values for k in _FRAMES},
        energy={k: ds[f"energy_{k}"].values for k in _ENERGY},
        energy_residual=float(meta["energy_residual"]),
        momentum={k: ds[f"momentum_{k}"].values for k in _MOMENTUM},
        momentum_residual=float(meta["momentum_residual"]),
        friction_work=float(meta["friction_work"]),
        **{k: ds[k].values for k in (*_SPHERES, *_CONTACTS)}, events=events,
        stats=SolverStats(**json.loads(meta["stats"])), notes=json.loads(meta["notes"]),
        recorded=(ds["recorded_sphere"].values - 1 if "recorded_sphere" in ds.dims
                  else np.arange(ds.sizes["sphere"])))


def save(result, path) -> str:
    """Write the result to ``path`` (NetCDF-4), atomically; returns the path."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"path: the directory {folder!r} does not exist")
    ds = to_xarray(result)
    fd, tmp = tempfile.mkstemp(prefix=os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="h5netcdf")
        os.chmod(tmp, file_mode())  # mkstemp's 0600 -> what open() would give
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def load(path):
    """Read a result saved by :meth:`Result.save` (:class:`ResultFileError` if incomplete)."""
    xr = _xr()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"path: no such file {path!r}")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds.load()
            if ds.attrs.get("format") not in READABLE or ds.attrs.get("complete") != 1:
                raise ResultFileError(f"{path!r} is not a complete chainode result "
                                      f"(format {ds.attrs.get('format')!r})")
            return from_xarray(ds)
    except ResultFileError:
        raise
    except Exception as exc:
        raise ResultFileError(f"{path!r} is not a readable chainode result file "
                              f"({type(exc).__name__}: {exc})") from None
