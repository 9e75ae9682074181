"""Parameter sweeps: many chains, on every core or on a Dask cluster, resumable.

    >>> import chainode as cn
    >>> plan = cn.sweep_grid(fixed={"n": 400, "t_end": 8e-3, "rtol": 1e-8},
    ...                      axes={"mu": [0.1, 0.3], "normal_force": [2.0, 4.0]})
    >>> table = cn.sweep(plan, out="my-sweep")          # doctest: +SKIP

A *case* is a flat dict of the keys of a :class:`chainode.case.Case` (those
of ``python -m chainode run``): every :class:`~chainode.Chain` parameter,
``t_end``, ``method``, ``n_out``, ``record`` and every field of the method's
option record.  A plan is the
product of its ``axes`` (one dimension each), times its ``paired`` axes
(equal lengths, zipped: one dimension together), over the ``fixed`` keys.

The store (``out``): ``cases/<key>.json``, one record per case, its key a
hash of the case, the chainode version and the package sources, written
atomically; ``table.csv`` (one row per case) and, for a plan, ``table.nc``
(xarray; the swept axes as dimensions, per-sphere arrays along ``sphere``).
A sweep that is run again (after a SIGKILL, or with more cases) computes
only the cases without a record.  A case that fails (bad parameters, a
solver failure, chattering) is recorded with its error; the sweep goes on.

Runs in local worker processes by default (all cores); ``client=`` (a
:class:`distributed.Client`) or ``scheduler="tcp://host:port"`` sends the
cases to a Dask cluster.  The command line is ``python -m chainode.sweep
CONFIG.toml`` (:mod:`chainode.sweep.__main__`; schema in ``docs/sweeps.md``).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._compile import SOURCE_HASH
from .._pool import run_all
from .._version import __version__
from ..case import ALL_KEYS, Case, CaseError, summary
from ..store import Store, atomic_write, canonical, key_of, remove_stale_temporaries

__all__ = ["sweep", "sweep_grid", "Plan", "SweepResult", "run_case", "case_key", "METRICS",
           "load_table"]

#: the scalar numbers of every case (the table's columns after the parameters)
METRICS = ("depth_slip", "depth_main_wave", "main_wave_end", "depth_main_wave_floor",
           "main_wave_floor_end", "dissipated_fraction",
           "energy_residual", "momentum_residual", "wave_speed", "events", "steps",
           "wall_time")
#: per-sphere arrays of every case (the leading pulse's only where frames were recorded)
PER_SPHERE = ("peak_velocity", "max_contact_force")
PULSE = ("amplitude", "time", "second_amplitude", "second_time", "width")
FLOOR = 1e-3  # the main wave's amplitude floor (units of V0), as in the depth study


@dataclass
class Plan:
    """Cases from a product of axes (see the module docstring)."""

    fixed: dict = field(default_factory=dict)
    axes: dict = field(default_factory=dict)
    paired: dict = field(default_factory=dict)

    def __post_init__(self):
        for part in ("fixed", "axes", "paired"):
            d = getattr(self, part)
            if not isinstance(d, dict):
                raise TypeError(f"{part} must be a dict of keys, got {type(d).__name__}")
            unknown = sorted(set(d) - set(ALL_KEYS))
            if unknown:
                raise ValueError(f"{part}: unknown key(s) {', '.join(unknown)} (keys are those "
                                 "of python -m chainode run)")
            if part != "fixed":
                for k, v in d.items():
                    if not isinstance(v, (list, tuple)) or not v:
                        raise ValueError(f"{part}.{k} must be a non-empty list of values")
        both = sorted((set(self.fixed) | set(self.axes)) & set(self.paired)
                      | set(self.fixed) & set(self.axes))
        if both:
            raise ValueError(f"key(s) given in more than one of fixed/axes/paired: "
                             f"{', '.join(both)}")
        lengths = {k: len(v) for k, v in self.paired.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"paired axes must have equal lengths, got {lengths}")

    @property
    def dims(self) -> list[tuple[str, int]]:
        """The table's dimensions: each axis, then ``paired`` (if any)."""
        d = [(k, len(v)) for k, v in self.axes.items()]
        if self.paired:
            d.append(("paired", len(next(iter(self.paired.values())))))
        return d

    def cases(self) -> list[dict]:
        """Every case, the last dimension varying fastest."""
        names = list(self.axes)
        ranges = [self.axes[k] for k in names]
        pk = list(self.paired)
        pairs = list(zip(*(self.paired[k] for k in pk))) if pk else [()]
        out = []
        for combo in itertools.product(*ranges, pairs):
            case = dict(self.fixed)
            case.update(zip(names, combo[:-1]))
            case.update(zip(pk, combo[-1]))
            out.append(case)
        return out


def sweep_grid(fixed: dict | None = None, axes: dict | None = None,
               paired: dict | None = None) -> Plan:
    """A :class:`Plan`: the product of ``axes`` (and the zipped ``paired``) over ``fixed``."""
    return Plan(dict(fixed or {}), dict(axes or {}), dict(paired or {}))


def case_key(case: dict) -> str:
    """The store key of a case: a hash of it, the chainode version and the sources."""
    return key_of({"case": case, "version": __version__, "source": SOURCE_HASH})


def _number(x):
    x = float(x)
    return x if math.isfinite(x) else None


def run_case(case: dict) -> dict:
    """Run one case; its record (metrics, per-sphere arrays, or the error).

    The leading pulse (:func:`chainode.analysis.leading_pulse`, when frames
    were recorded) is kept per walked sphere (``pulse_spheres``,
    ``pulse_amplitude``, ``pulse_time``, ``pulse_second_amplitude``,
    ``pulse_second_time``, ``pulse_width``) so that its depth can be read
    again under other criteria without rerunning.

    Never raises for a bad case: the error is in the record (``status``
    ``"failed"``).  Warnings are kept in the record, not printed.
    """
    from ..analysis import leading_pulse, pulse_depth
    t0 = time.perf_counter()
    rec = {"case": case, "key": case_key(case), "version": __version__, "status": "ok",
           "error": None, "warnings": []}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            r = Case.from_keys(dict(case)).run()
            s = summary(r)
            lp = leading_pulse(r, FLOOR) if r.t.size > 2 and r.recorded.size > 1 else None
            if lp is not None:  # the main wave under the amplitude floor alone, too
                floor_depth = pulse_depth(lp["amplitude"], lp["second_amplitude"], lp["time"],
                                          r.t[0], r.t[-1], None, lp["spheres"])
                rec.update(depth_main_wave_floor=floor_depth[0],
                           main_wave_floor_end=floor_depth[1],
                           frame_span=[float(r.t[0]), float(r.t[-1])],
                           pulse_spheres=[int(i) for i in lp["spheres"]],
                           **{f"pulse_{k}": [_number(lp[k][i]) for i in lp["spheres"]]
                              for k in PULSE})
            rec.update(
                depth_slip=r.depth, depth_main_wave=None if lp is None else lp["depth"],
                main_wave_end=None if lp is None else lp["reason"],
                dissipated_fraction=_number(r.dissipated_fraction),
                energy_residual=_number(r.energy_residual),
                momentum_residual=_number(r.momentum_residual),
                wave_speed=s["wave_speed"], events=int(r.events.size), steps=r.stats.steps,
                peak_velocity=[_number(v) for v in r.peak_velocity],
                max_contact_force=[_number(v) for v in r.max_contact_force],
                first_slip_time=[_number(v) for v in r.first_slip_time],
                peak_time=[_number(v) for v in r.peak_time], notes=list(r.notes))
            for extra in ("plastic_fraction", "microslip_fraction"):  # (laws that dissipate)
                if extra in s:
                    rec[extra] = _number(s[extra])
        except CaseError as exc:
            rec.update(status="failed", error=f"bad parameters: {exc}")
        except Exception as exc:  # noqa: BLE001 - a failing case is recorded, not raised
            rec.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    rec["warnings"] = [str(w.message) for w in caught]
    rec["wall_time"] = time.perf_counter() - t0
    return rec


def _crashed(case: dict, message: str) -> dict:
    """The record of a case whose worker process died (run_all's ``on_crash``)."""
    return {"case": case, "key": case_key(case), "version": __version__, "status": "failed",
            "error": f"WorkerDied: {message}", "warnings": [], "wall_time": None}


@dataclass
class SweepResult:
    """What :func:`sweep` did and where the table is."""

    records: list
    computed: int
    reused: int
    failed: int
    out: str
    table_csv: str
    table_nc: str | None

    def rows(self) -> list[dict]:
        """The table's rows (parameters and metrics of every case)."""
        return [_row(r) for r in self.records]

    def summary(self) -> str:
        """One line: cases, computed, reused, failed, where the table is."""
        return (f"{len(self.records)} cases: {self.computed} computed, {self.reused} from the "
                f"store, {self.failed} failed; table {self.table_csv}")


def _row(rec: dict) -> dict:
    row = {k: (json.dumps(v) if isinstance(v, (list, dict)) else v)
           for k, v in rec["case"].items()}
    row.update({"key": rec["key"], "status": rec["status"], "error": rec["error"]})
    row.update({k: rec.get(k) for k in METRICS})
    return row


def _cases_of(cases_or_grid):
    if isinstance(cases_or_grid, Plan):
        return cases_or_grid, cases_or_grid.cases()
    if isinstance(cases_or_grid, dict):  # the TOML structure: fixed / axes / paired
        extra = sorted(set(cases_or_grid) - {"fixed", "axes", "paired"})
        if extra:
            raise ValueError(f"a sweep plan has the tables fixed, axes and paired; got "
                             f"{', '.join(extra)}")
        plan = sweep_grid(**cases_or_grid)
        return plan, plan.cases()
    cases = list(cases_or_grid)
    if not all(isinstance(c, dict) for c in cases):
        raise TypeError("cases must be a Plan, a dict of fixed/axes/paired or a list of dicts")
    return None, [dict(c) for c in cases]


def sweep(cases_or_grid, out: str = "chainode-sweep", *, jobs: int | None = None, client=None,
          scheduler: str | None = None, quiet: bool = False, retry_failed: bool = False
          ) -> SweepResult:
    """Run every case that the store ``out`` does not hold yet; write the table.

    Parameters
    ----------
    cases_or_grid : Plan, dict or list of dict
        A :func:`sweep_grid` plan, its dict form (``fixed``, ``axes``,
        ``paired``) or a list of cases (flat dicts).
    out : str
        The store directory (created if absent).
    jobs : int, optional
        Local worker processes (default: every core); 1 runs in this process.
    client : distributed.Client, optional
        Run the cases on this Dask cluster.
    scheduler : str, optional
        The address of a Dask scheduler (``tcp://host:port``) to connect to.
    quiet : bool
        No progress bar (there is none when stderr is not a terminal).
    retry_failed : bool
        Run again the cases recorded as failed.

    Returns
    -------
    SweepResult
    """
    plan, cases = _cases_of(cases_or_grid)
    out = os.fspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"out: {out!r} is a file, not a directory")
    store = Store(os.path.join(out, "cases"), "out")
    remove_stale_temporaries(out)  # table.csv / table.nc writes killed before their rename
    keys = [case_key(c) for c in cases]
    records: list = [None] * len(cases)
    have = store.keys()
    todo = []
    for i, k in enumerate(keys):
        rec = store.get(k) if k in have else None
        if rec is not None and canonical(rec.get("case")) != canonical(cases[i]):
            rec = None  # a record of another case under this key: recomputed
        if rec is None or (retry_failed and rec["status"] != "ok"):
            todo.append(i)
        else:
            records[i] = rec
    seen = {}
    unique = []  # a case listed twice runs once
    for i in todo:
        if keys[i] not in seen:
            seen[keys[i]] = i
            unique.append(i)
    jobs = (os.cpu_count() or 1) if jobs is None else max(1, int(jobs))
    from tqdm import tqdm

    with tqdm(total=len(unique), desc="sweep", unit="case", disable=True if quiet else None,
              leave=False, file=sys.stderr) as bar:
        failed_now = 0
        for j, rec in run_all(run_case, [cases[i] for i in unique], jobs, client, scheduler,
                              on_crash=_crashed):
            store.put(rec["key"], rec)
            records[unique[j]] = rec
            failed_now += rec["status"] != "ok"
            bar.update(1)
            bar.set_postfix(failed=failed_now, refresh=False)
    for i in todo:
        if records[i] is None:
            records[i] = records[seen[keys[i]]]
    failed = sum(r["status"] != "ok" for r in records)
    csv_path, nc_path = write_table(records, plan, out)
    return SweepResult(records, len(unique), len(cases) - len(todo), failed, out, csv_path,
                       nc_path)


def write_table(records: list, plan: Plan | None, out: str) -> tuple[str, str | None]:
    """``table.csv`` (and ``table.nc`` for a plan, when xarray is installed), atomically."""
    rows = [_row(r) for r in records]
    cols = list(dict.fromkeys(k for row in rows for k in row))
    csv_path = os.path.join(out, "table.csv")
    with atomic_write(csv_path, "w") as fh:
        w = csv.DictWriter(fh, cols, lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: "" if row.get(k) is None else row.get(k) for k in cols})
    nc_path = None
    if plan is not None:
        try:
            ds = to_dataset(records, plan)
        except ImportError:
            ds = None
        if ds is not None:
            nc_path = os.path.join(out, "table.nc")
            tmp = f"{nc_path}.{os.getpid()}.tmp"
            try:
                ds.to_netcdf(tmp, engine="h5netcdf")
                os.replace(tmp, nc_path)
            finally:
                if os.path.exists(tmp):
                    os.remove(tmp)
    return csv_path, nc_path


def to_dataset(records: list, plan: Plan):
    """The records of a plan as an :class:`xarray.Dataset` on the plan's dimensions."""
    import xarray as xr

    dims = plan.dims
    shape = tuple(s for _, s in dims)
    names = tuple(d for d, _ in dims)
    coords = {k: (k, np.asarray(v)) for k, v in plan.axes.items()
              if all(isinstance(x, (int, float, str)) for x in v)}
    for k, v in plan.paired.items():
        if all(isinstance(x, (int, float, str)) for x in v):
            coords[k] = ("paired", np.asarray(v))
    data = {}
    for m in METRICS + ("status", "error"):
        vals = [r.get(m) for r in records]
        if m in ("main_wave_end", "main_wave_floor_end", "status", "error"):
            arr = np.array(["" if v is None else str(v) for v in vals], dtype=object)
        else:
            arr = np.array([np.nan if v is None else float(v) for v in vals])
        data[m] = (names, arr.reshape(shape))
    n = max((len(r.get("peak_velocity") or []) for r in records), default=0)
    for m in PER_SPHERE:
        arr = np.full((len(records), n), np.nan)
        for i, r in enumerate(records):
            v = r.get(m) or []
            arr[i, :len(v)] = [np.nan if x is None else x for x in v]
        data[m] = (names + ("sphere",), arr.reshape(shape + (n,)))
    coords["sphere"] = ("sphere", np.arange(1, n + 1))
    attrs = {"fixed": json.dumps(plan.fixed), "chainode_version": __version__}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def load_table(out: str) -> list[dict]:
    """The rows of ``<out>/table.csv`` (strings, as written)."""
    with open(os.path.join(out, "table.csv"), newline="") as fh:
        return list(csv.DictReader(fh))
