"""Results in an open format: ``Result.to_xarray()``, ``Result.save()``, ``chainode.load()``.

A result becomes an :class:`xarray.Dataset` with the dimensions ``time``
(output frames), ``sphere``, ``contact`` and ``event`` (and
``recorded_sphere`` for the trajectories when ``record=`` kept a subset), units and long names
as attributes; the chain, the statistics with the integrator settings, the
notes and the versions are JSON attributes; a contact or wall law with a
state adds its end state (``Result.contact_state``, ``wall_state``) as
``contact_state_<key>`` and ``wall_state_<key>`` variables.  Files are NetCDF-4 written by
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

import numpy as np

from ._dataset import (
    _CONTACTS,
    _ENERGY,
    _EVENTS,
    _FRAMES,
    _MOMENTUM,
    _SPHERES,
    FORMAT,
    _xr,
    save,
    to_xarray,
)
from .chain import Chain
from .result import EVENT_DTYPE, Result, SolverStats

__all__ = ["to_xarray", "from_xarray", "save", "load", "ResultFileError", "FORMAT"]

#: formats read (2: every trajectory on the ``sphere`` dimension; 3 adds
#: ``recorded_sphere`` when ``record=`` kept a subset; 4 the contact and wall
#: laws' end states, ``contact_state_*`` and ``wall_state_*``)
READABLE = ("chainode-result-2", "chainode-result-3", FORMAT)


def _law_state(ds, prefix):
    """A law's end state from the variables ``prefix + key`` (None: none saved)."""
    out = {k[len(prefix):]: ds[k].values for k in ds.data_vars if k.startswith(prefix)}
    return out or None


class ResultFileError(ValueError):
    """A file that is not a complete chainode result (the message names the file)."""


def from_xarray(ds):
    """The :class:`~chainode.Result` of a dataset made by :func:`to_xarray`."""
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
        energy={k: ds[f"energy_{k}"].values for k in _ENERGY if f"energy_{k}" in ds},
        energy_residual=float(meta["energy_residual"]),
        momentum={k: ds[f"momentum_{k}"].values for k in _MOMENTUM},
        momentum_residual=float(meta["momentum_residual"]),
        friction_work=float(meta["friction_work"]),
        **{k: ds[k].values for k in (*_SPHERES, *_CONTACTS)}, events=events,
        stats=SolverStats(**json.loads(meta["stats"])), notes=json.loads(meta["notes"]),
        error_estimate=json.loads(meta.get("error_estimate", "null")),
        recorded=(ds["recorded_sphere"].values - 1 if "recorded_sphere" in ds.dims
                  else np.arange(ds.sizes["sphere"])),
        contact_state=_law_state(ds, "contact_state_"), wall_state=_law_state(ds, "wall_state_"))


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
