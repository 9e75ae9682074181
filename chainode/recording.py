"""Which spheres' trajectories a result keeps: the ``record=`` option of :func:`~chainode.simulate`.

The integrators record the output frames only for the spheres the wave has
reached (the active window, growing with it): ahead of it every sphere is
exactly at rest in its start position, so those columns are known without
storing them.  A stride, a subset or "none" is recorded as such during the
run.  The run's memory and cost then grow with the wave's reach at most,
not with the chain's length; the ledger of every frame is summed in the
run over every sphere.  ``record`` chooses the columns the
:class:`~chainode.Result` keeps (``Result.recorded`` lists them):

``"auto"`` (default)
    every sphere while the frames hold at most :data:`RECORD_BUDGET` values
    per array (``n * frames``), otherwise every k-th sphere, k the smallest
    stride that keeps within it (a note says so);
``"all"``
    every sphere (those never reached filled in with their rest state);
``"reached"``
    spheres ``0 .. m-1``, ``m`` the final active window (the wave's reach plus
    a margin, or all of them once it reached the far end);
``"none"``
    no trajectories (ledgers, per-sphere maxima and the event log stay);
an int ``k``
    every ``k``-th sphere, the striker first (``0, k, 2k, ...``);
a slice or a sequence of indices
    those spheres (index 0 the striker).

The ledgers (energy, momentum), the per-sphere records (peak velocity,
maximum overlap, first slip, friction work) and the event log are complete
whatever ``record`` is.  The frame-based depth reading
(:func:`chainode.analysis.leading_pulse`) needs the spheres the wave reached
recorded contiguously from the striker ("auto", "all", "reached"); with a
stride or a subset the depth is read from the per-sphere peaks alone.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["RECORD_BUDGET", "RECORD_CHOICES", "check_record", "recorded_spheres",
           "select_columns", "frame_columns"]

#: "auto" records every sphere while ``n * frames`` is at most this (32 MB per array)
RECORD_BUDGET = 1 << 22
RECORD_CHOICES = ("auto", "all", "reached", "none")


def check_record(record, n: int):
    """Validate ``record`` for a chain of ``n`` spheres; returns it normalised.

    A string stays a string; an int stride, a slice or indices become a
    sorted array of unique indices.
    """
    if isinstance(record, str):
        if record not in RECORD_CHOICES:
            raise ValueError(f"record must be one of {RECORD_CHOICES}, an int stride, a slice "
                             f"or sphere indices, got {record!r}")
        return record
    if isinstance(record, bool):
        raise TypeError("record must be a string, an int stride, a slice or sphere indices, "
                        "got a bool")
    if isinstance(record, numbers.Integral):
        if record < 1:
            raise ValueError(f"record (a stride) must be >= 1, got {record}")
        return np.arange(0, n, int(record))
    if isinstance(record, slice):
        return np.arange(n)[record]
    try:
        idx = np.asarray(record)
    except Exception:  # pragma: no cover - asarray takes nearly anything
        idx = None
    if idx is None or idx.ndim != 1 or not (idx.size == 0 or np.issubdtype(idx.dtype, np.integer)):
        raise TypeError("record must be a string, an int stride, a slice or a sequence of "
                        f"int sphere indices, got {record!r}")
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise ValueError(f"record: sphere indices must lie in [0, n-1 = {n - 1}], got "
                         f"{int(idx.min())} .. {int(idx.max())}")
    return np.unique(idx.astype(np.int64))


def recorded_spheres(record, n: int, frames: int, reached: int) -> tuple[np.ndarray, str | None]:
    """The indices kept for a normalised ``record``, and a note (or None).

    ``reached``: columns the integrator recorded (the final active window).
    """
    if isinstance(record, np.ndarray):
        return record, None
    if record == "auto":
        if n * frames <= RECORD_BUDGET:
            return np.arange(n), None
        return np.arange(reached), (
            f"record='auto': {n} spheres x {frames} frames is over {RECORD_BUDGET} values, so "
            f"the trajectories hold the {reached} spheres the wave reached (the rest never "
            "moved); record='all' keeps every sphere")
    if record == "all":
        return np.arange(n), None
    if record == "reached":
        return np.arange(reached), None
    return np.arange(0), None


def frame_columns(record, n: int, frames: int) -> tuple[np.ndarray | None, str | None]:
    """The columns a run records in its frames, and a note (or None).

    None: the prefix of spheres the wave reaches ("all", "reached", and
    "auto" within the budget: chosen from at the end).  Otherwise fixed
    indices: a stride, a slice, indices, "none" (no columns) and "auto"
    beyond :data:`RECORD_BUDGET`, which takes every k-th sphere with
    ``ceil(n * frames / RECORD_BUDGET)`` as k.
    """
    if isinstance(record, np.ndarray):
        return record, None
    if record == "none":
        return np.arange(0), None
    if record == "auto" and n * frames > RECORD_BUDGET:
        k = -(-n * frames // RECORD_BUDGET)
        return np.arange(0, n, k), (
            f"record='auto': {n} spheres x {frames} frames is over {RECORD_BUDGET} values, so "
            f"the trajectories hold every {k}-th sphere (record='all' or 'reached' keeps "
            "every one)")
    return None, None


def select_columns(frames: np.ndarray, idx: np.ndarray, rest) -> np.ndarray:
    """Columns ``idx`` of ``frames`` (shape (k, m)); columns >= m are the rest state ``rest[i]``."""
    k, m = frames.shape
    if idx.size == m and (m == 0 or idx[-1] == m - 1):
        return frames  # the recorded prefix itself: no copy
    out = np.empty((k, idx.size), frames.dtype)
    inside = idx < m
    out[:, inside] = frames[:, idx[inside]]
    out[:, ~inside] = np.asarray(rest)[idx[~inside]]
    return out
