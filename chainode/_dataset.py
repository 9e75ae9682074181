"""A result as an :class:`xarray.Dataset`, and its file: the writing half of :mod:`chainode.netcdf`.

Kept apart from the reading half so that :class:`chainode.Result`'s
``to_xarray`` and ``save`` import this module, and the reader (which makes
a ``Result``) imports ``result``: no module imports the other back.  The
format is described in :mod:`chainode.netcdf`.
"""

from __future__ import annotations

import json
import os
import tempfile

import numpy as np

from ._version import versions
from .physics import ENERGY_TERMS, MOMENTUM_TERMS
from .store import file_mode

__all__ = ["to_xarray", "save", "FORMAT"]

#: the format's name and version, written into every file
FORMAT = "chainode-result-4"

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
# the ledgers' terms as physics.py names them, with units
_ENERGY = {**{k: "J" for k in ENERGY_TERMS}, "residual": "1"}
_MOMENTUM = {**{k: "kg m/s" if k == "momentum" else "N s" for k in MOMENTUM_TERMS},
             "residual": "1"}
_EVENTS = {"t": ("switch time", "s"), "index": ("array index (striker = 0)", "1"),
           "sphere": ("sphere number (striker = 1)", "1"),
           "from_mode": ("mode before", "1"), "to_mode": ("mode after", "1")}


def _xr():
    try:
        import xarray
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("saving and loading results needs xarray and h5netcdf: "
                          "pip install 'chainode[io]'") from exc
    return xarray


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
    # the contact and wall laws' end states (None for the paper's laws): per
    # contact and per sphere, one variable per entry of the law's ``describe``
    for prefix, state, dim in (("contact_state_", result.contact_state, "contact"),
                               ("wall_state_", result.wall_state, "sphere")):
        for k, a in (state or {}).items():
            data[prefix + k] = ((dim,), np.asarray(a),
                                {"long_name": f"{prefix[:-1].replace('_', ' ')} at the end: {k}"})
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
             "error_estimate": json.dumps(result.error_estimate),
             "versions": json.dumps(versions()), "complete": 1}
    return xr.Dataset(data, coords=coords, attrs=attrs)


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
