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
    per array (``n * frames``); otherwise the spheres the wave reaches, every
    one while they fit in that budget, then every 2nd, 4th, ... of them (a
    note says so): within the budget, however long the chain and however far
    the wave;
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
           "select_columns", "frame_columns", "widened", "growing_note"]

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
    if isinstance(record, slice):  # in any order: the spheres it selects, ascending
        return np.unique(np.arange(n, dtype=np.int64)[record])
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


def recorded_spheres(record, n: int, frames: int, cols, reached: int):
    """The spheres a result keeps, and a note (or None).

    ``cols``: the columns the run recorded (see :func:`frame_columns`),
    ``reached``: the spheres the wave reached.  "all", and "auto" within the
    budget, keep every sphere (the run recorded those reached, the rest are
    filled in with their rest state); the others keep what was recorded.
    """
    if isinstance(record, str) and (record == "all" or (
            record == "auto" and n * frames <= RECORD_BUDGET)):
        return np.arange(n), None
    auto = isinstance(record, str) and record == "auto"
    return cols, growing_note(cols, reached) if auto else None


def frame_columns(record, n: int, frames: int) -> tuple[np.ndarray | None, int]:
    """The columns a run records in its frames: (fixed indices or None, cap).

    Fixed indices for a stride, a slice, indices and "none".  None: the
    columns follow the wave (:func:`widened`): "all" and "reached" every
    sphere it reaches (cap: no limit); "auto" those too while they fit in
    :data:`RECORD_BUDGET` values (``cap = RECORD_BUDGET // frames`` columns),
    then every 2nd, 4th, ... of them: the memory of the frames stays within
    the budget whatever the chain and however far the wave goes.
    """
    if isinstance(record, np.ndarray):
        return record, 0
    if record == "none":
        return np.arange(0), 0
    cap = max(1, RECORD_BUDGET // max(1, frames)) if record == "auto" else n
    return None, cap


def widened(cols, limit: int, cap: int):
    """Columns covering the spheres ``0 .. limit-1``, at most ``cap`` of them.

    ``cols``: the present columns (every s-th sphere below the previous
    limit).  The stride doubles until the columns fit.  Returns (the new
    columns, positions of the present columns kept, their positions in the
    new ones).
    """
    s = int(cols[1] - cols[0]) if cols.size > 1 else 1
    while -(-limit // s) > cap:
        s *= 2
    new = np.arange(0, limit, s, dtype=np.int64)
    keep = np.flatnonzero(cols % s == 0)
    return new, keep, cols[keep] // s


def growing_note(cols, reached: int) -> str | None:
    """The note of an "auto" recording that thinned its columns (None if it did not)."""
    if cols.size < 2 or cols[1] - cols[0] == 1:
        return None
    return (f"record='auto': the trajectories hold every {int(cols[1] - cols[0])}-th of the "
            f"{reached} spheres the wave reached (within {RECORD_BUDGET} values per array); "
            "record='reached' or 'all' keeps every one")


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
