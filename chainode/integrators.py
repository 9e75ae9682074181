"""The integrator contract: what an integrator receives, returns, and how it fails.

An integrator is a subclass of :class:`Integrator`.  It is built from a
:class:`~chainode.Chain`, a final time, the output times and its option
record (:mod:`chainode.options`), and implements :meth:`Integrator.integrate`,
which returns a :class:`RunRecord`: the raw outcome in the integrator's own
terms.  :meth:`Integrator.run` turns that into a :class:`~chainode.Result`,
in this one place for every integrator: the ledger of every output frame,
the event log, the per-sphere records and the statistics.

Failure: an integrator raises :class:`IntegrationError` (CVODE failed, a
switch did not settle, far too many steps) or its subclass
:class:`ChatteringError` (an event storm, more than ``max_events``
switches).  The message names the time and, where one is to blame, the
sphere and its mode; the same facts are attributes of the exception, and
``partial`` is the :class:`~chainode.Result` up to that time.  A
KeyboardInterrupt during a run becomes :class:`SimulationInterrupted` (a
KeyboardInterrupt) with the same ``partial``.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from .physics import ROW_MOMENTUM, ROW_RESIDUAL, column_arrays, columns, pack_model
from .recording import RECORD_BUDGET, check_record, recorded_spheres, select_columns
from .result import Result, SolverStats, energy_series, event_log

__all__ = ["Integrator", "RunRecord", "RunFrames", "RunLedgers", "SphereRecords", "RunCost",
           "recorded_frames", "IntegrationError", "ChatteringError",
           "SimulationInterrupted", "LongRunWarning", "LargeResultWarning", "LONG_RUN"]


class IntegrationError(RuntimeError):
    """The integration failed; ``t`` (s), ``sphere`` (striker = 1) and ``mode`` say where."""

    def __init__(self, message, *, t=None, sphere=None, mode=None):
        super().__init__(message)
        self.t, self.sphere, self.mode = t, sphere, mode
        #: the Result up to ``t`` (set by the integrator that raised)
        self.partial = None


class ChatteringError(IntegrationError):
    """An event storm: a sphere switching mode without time advancing, or too many switches."""


class LongRunWarning(UserWarning):
    """A run estimated to take far longer than usual (the message gives the estimate)."""


#: warn when a run is estimated to take longer than this (s)
LONG_RUN = 600.0
#: frames start with room for this many spheres (widened as the wave moves on)
FRAME_ROOM = 64
#: initial room in the event log (it grows as needed)
EVENT_LOG_START = 4096
#: spheres a wave front passes per shortest contact time, at most: measured
#: about 1.3 on the paper's chain (80 spheres in 3 ms, t_c = 48 us) and on
#: precompressed and heterogeneous chains below 2; the estimates take 4
REACH_PER_CONTACT = 4.0
#: bytes of one recorded value of a frame (x, v, s as float64, mode as int8)
FRAME_VALUE_BYTES = 25
#: the frames of a run may take at most this share of the machine's memory
#: (refused beyond it, naming n_out / t_eval and record)
FRAME_MEMORY_SHARE = 0.5
#: frames larger than this are warned about (LargeResultWarning) before the run
FRAME_MEMORY_WARN = 2 * 2**30
#: a run that asks for more steps than this to t_end (its dt or max_step) is refused
MAX_STEP_COUNT = 1e12


class LargeResultWarning(UserWarning):
    """The frames a run will keep are large (more than FRAME_MEMORY_WARN bytes)."""


def physical_memory() -> int:
    """Bytes of physical memory (0 when the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 0


class SimulationInterrupted(KeyboardInterrupt):
    """A KeyboardInterrupt during a run; ``partial`` holds the result up to ``t``."""

    def __init__(self, message, *, t=None):
        super().__init__(message)
        self.t, self.partial = t, None


@dataclass
class RunFrames:
    """The output frames of a run: ``x``, ``v``, ``s``, ``mode`` (shape ``(k, m)``).

    At the times ``t`` (the first ``k`` output times) of the spheres
    ``columns`` (``m`` of them, see :func:`chainode.recording.frame_columns`).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    s: np.ndarray
    mode: np.ndarray
    columns: np.ndarray


def recorded_frames(t, x, v, s, mode, columns, k: int, w: int) -> RunFrames:
    """The first ``k`` frames of the first ``w`` columns of an integrator's buffers.

    Contiguous arrays (copied where a buffer is wider or strided), so that
    every integrator's Result holds the same kind of arrays.
    """
    c = np.ascontiguousarray
    return RunFrames(c(t[:k]), c(x[:k, :w]), c(v[:k, :w]), c(s[:k, :w]),
                     c(mode[:k, :w], np.int8), c(columns[:w], np.int64))


@dataclass
class RunLedgers:
    """Both ledgers of a run.

    ``rows`` (shape ``(k, LEDGER_ROW)``): each frame's energy terms,
    residual and momentum over the whole chain, by
    :data:`chainode.physics.LEDGER_COLUMNS`; per frame the walls' impulses,
    ``wall_impulse`` (side walls) and ``end_impulse`` (far-end wall); the
    largest residuals of each ledger over the run (every step, not only the
    frames).
    """

    rows: np.ndarray
    wall_impulse: np.ndarray
    end_impulse: np.ndarray
    energy_residual: float
    momentum_residual: float


@dataclass
class SphereRecords:
    """What a run records per sphere and per contact.

    Per sphere: friction ``work`` at the end, the velocity peak and when,
    the first slip (NaN: never); per contact: the largest overlap and when.
    """

    work: np.ndarray
    peak_velocity: np.ndarray
    peak_time: np.ndarray
    max_overlap: np.ndarray
    max_overlap_time: np.ndarray
    first_slip_time: np.ndarray


@dataclass
class RunCost:
    """What a run cost: steps, right-hand sides, Jacobians, restarts, rebuilds, and more.

    (CVODE also reports its error-test failures and root-function evaluations.)
    """

    steps: int
    rhs_evals: int
    jac_evals: int = 0
    restarts: int = 0
    rebuilds: int = 0
    error_test_failures: int = 0
    root_evals: int = 0


@dataclass
class RunRecord:
    """The raw outcome of :meth:`Integrator.integrate`, in named parts.

    ``t_end``: where the run stopped; ``frames`` (:class:`RunFrames`),
    ``ledgers`` (:class:`RunLedgers`), ``spheres`` (:class:`SphereRecords`),
    ``events``: the switch log's columns (t, index from 0, from-mode,
    to-mode), ``cost`` (:class:`RunCost`) and ``notes`` for the Result.
    """

    t_end: float
    frames: RunFrames
    ledgers: RunLedgers
    spheres: SphereRecords
    events: tuple
    cost: RunCost
    notes: list = field(default_factory=list)
    contacts: object = None  # the contact law's state at the end (None: Hertz)
    walls: object = None  # the wall law's memory at the end (None: the paper's)


class Integrator(ABC):
    """Base of the integrators; an integrator is written against this checklist alone.

    1. **Name and options.**  Set ``name`` (the ``method`` of
       :func:`chainode.simulate`) and ``Options``, an option record class
       (a :class:`chainode.options._Options` with a ``FIELDS`` table and a
       ``resolved(chain)`` giving every setting with its default filled in;
       it becomes ``SolverStats.settings``).  Set ``accuracy_option`` (the
       field that sets the accuracy: ``"rtol"`` or a step ``"dt"``) and
       ``label`` (the default record's name in :func:`chainode.compare.compare`).
    2. **Construction is done here.**  ``__init__`` stores ``chain``,
       ``t_end``, ``t_eval`` (the output times, checked), ``options``,
       ``record`` (checked) and ``settings``; then calls :meth:`check`
       (override it for checks that need the chain and the options together:
       raise ``ValueError`` naming the option), the memory check and
       :meth:`estimated_seconds` (override it to warn of very long runs).
    3. **Start state.**  Positions ``chain.initial_positions``, velocities
       zero but the striker's ``chain.v0``; every walled sphere
       (``chain.walled``) in stick (mode 0) with its anchor at its start
       position.  The model is :mod:`chainode.physics`'s (its equations in
       ``docs/model.md``); an integrator may compute it its own way.
    4. **Switches** (:data:`chainode.physics.MODE_NAMES`): stick -> slip
       (sign of the shear) when ``|x - anchor|`` reaches the sphere's
       ``chain.s_max_spheres``; slip -> stick when the velocity reaches zero,
       the anchor then set so that the spring force equals the Coulomb force
       (``x - anchor = mode * s_max``).  A stick guard that fires while the
       velocity already points back from the cap is a grazing: the sphere
       stays in stick, re-anchored at the cap, and nothing is logged.  The
       friction work of a slip is ``2 mu F_y`` times the distance slid.
       Log each switch (time, sphere index
       from 0, from-mode, to-mode) in time order; more than
       ``options.max_events`` switches raise :class:`ChatteringError`.
    5. **Return a** :class:`RunRecord` from :meth:`integrate`: frames at
       ``t_eval`` of the spheres ``columns`` (all of them, or those
       :func:`chainode.recording.frame_columns` asks for), one ledger row
       per frame over the whole chain in the order of
       :data:`chainode.physics.ENERGY_TERMS` then the residual and the
       momentum (:data:`chainode.physics.LEDGER_ROW` entries), the walls'
       impulses per frame, the ledgers' largest residuals over the run,
       the per-sphere records and the cost.  :meth:`run` makes the
       :class:`~chainode.Result` from it, the same for every integrator.
    6. **Progress and failure.**  Call :meth:`report` with the simulated
       time now and then (about every 0.1-0.3 s).  On failure raise
       :class:`IntegrationError` (or :class:`ChatteringError`) naming the
       time, sphere and mode, its ``partial`` the Result so far; turn a
       KeyboardInterrupt into :class:`SimulationInterrupted` the same way.
    7. **Register** the class in :data:`chainode.registry.INTEGRATORS` (one
       line); the run command, the sweeps, the studies' ``--method`` and
       ``compare`` take it from there.  Unregistered, it runs as
       ``simulate(chain, t_end, method=TheClass)``.
    """

    #: the ``method`` name of :func:`chainode.simulate`
    name: str = ""
    #: the option record class
    Options: type = type(None)
    #: the option that sets the accuracy (``"rtol"``, or a fixed step ``"dt"``)
    accuracy_option: str = "rtol"
    #: the default option record's label in :func:`chainode.compare.compare`
    label: str = ""

    #: called with the simulated time now and then during a run (see :meth:`report`)
    progress = None

    def __init__(self, chain, t_end: float, t_eval: np.ndarray, options, record="auto"):
        if not isinstance(options, self.Options):
            raise TypeError(f"options must be a {self.Options.__name__}, "
                            f"got {type(options).__name__}")
        self.chain = chain
        self.t_end = float(t_end)
        self.t_eval = np.asarray(t_eval, float)
        self.options = options
        self.record = check_record(record, chain.n)
        #: every setting with its default filled in (read only: what was asked)
        self.settings = MappingProxyType(options.resolved(chain))
        #: what the run decided from the settings, the chain and the machine
        #: (a window that cannot grow by resize, the smallest atol, the final
        #: window, ...): reported in SolverStats.settings over ``settings``
        self.decided = {}
        self.params, self.sphere_records, self.spheres, self.sphere_columns = _model(chain)
        self.check()
        self.check_memory()
        self.warn_if_long()

    def check(self):
        """Checks that need the chain and the options together (subclasses)."""

    def final_time(self) -> float:
        """Where a complete run ends: ``t_end`` (a fixed-step scheme: its step nearest it)."""
        return self.t_end

    def plan_key(self):
        """What decides :meth:`compile_plan`'s types, cheaply (no set-up made); None: unknown.

        Two integrators with equal keys must have plans of equal
        fingerprints (``tests/test_ahead.py``): a process that found one plan
        compiled then skips making the other (:func:`chainode._ahead.compile_ahead`).
        """
        return None

    def compile_plan(self):
        """Kernels a helper process may compile while this one sets the run up.

        None (the default): none.  An integrator whose first run compiles
        for long returns a :class:`chainode._ahead.CompilePlan` and calls
        :func:`chainode._ahead.compile_ahead` at the start of :meth:`integrate`.
        """
        return None

    def setting(self, name):
        """A setting as the run uses it: its decided value, else the resolved one."""
        return self.decided.get(name, self.settings[name])

    def effective(self) -> dict:
        """Every setting as the run uses it (``settings`` updated by ``decided``), a copy."""
        return {**self.settings, **self.decided}

    def reach(self) -> int:
        """How many spheres the run may set moving (an upper estimate).

        The whole chain without the window; with it, the wave front passes
        at most :data:`REACH_PER_CONTACT` spheres per shortest contact time.
        """
        if "window" in self.settings and not self.setting("window"):
            return self.chain.n
        front = REACH_PER_CONTACT * self.t_end / self.chain.contact_time + 16
        return int(min(self.chain.n, front))

    def frame_columns_estimate(self) -> int:
        """Spheres the frames will hold at the end (``record`` and the reach)."""
        n, rec, frames = self.chain.n, self.record, self.t_eval.size
        if isinstance(rec, str):
            if rec == "none":
                return 0
            if rec == "all" or (rec == "auto" and n * frames <= RECORD_BUDGET):
                return n
            if rec == "auto":
                return min(self.reach(), max(1, RECORD_BUDGET // frames))
            return self.reach()  # "reached"
        return int(len(rec))

    def check_memory(self):
        """Refuse frames larger than :data:`FRAME_MEMORY_SHARE` of the memory, before the run."""
        cols = self.frame_columns_estimate()
        need = self.t_eval.size * cols * FRAME_VALUE_BYTES
        have = physical_memory()
        size = f"{need / 2**30:.1f} GiB ({self.t_eval.size} output times x {cols} spheres"
        if have and need > FRAME_MEMORY_SHARE * have:
            raise ValueError(
                f"the frames would take {size}), more than {FRAME_MEMORY_SHARE:.0%} of this "
                f"machine's {have / 2**30:.1f} GiB: fewer output times (n_out, t_eval) or "
                "fewer spheres (record=, e.g. 'auto' or a stride)")
        if need > FRAME_MEMORY_WARN:
            warnings.warn(f"the frames will take {size}; record= or n_out make them smaller)",
                          LargeResultWarning, stacklevel=4)

    def check_step_count(self, name: str, step: float):
        """Refuse a step (``dt`` or ``max_step``) that needs more than MAX_STEP_COUNT steps."""
        steps = self.t_end / step
        if steps > MAX_STEP_COUNT:
            raise ValueError(f"{name}={step:.3g} s asks for {steps:.3g} steps to "
                             f"t_end={self.t_end:g} s (more than {MAX_STEP_COUNT:.0e}): a "
                             f"larger {name}")

    def estimated_seconds(self) -> float:
        """A rough lower bound of the run's cost (subclasses; 0: no estimate)."""
        return 0.0

    def warn_if_long(self):
        """Warn (:class:`LongRunWarning`) when the run will take longer than LONG_RUN."""
        est = self.estimated_seconds()
        if est > LONG_RUN:
            warnings.warn(f"t_end={self.t_end:g} s: this {self.name} run is estimated to take "
                          f"at least {est / 3600:.1f} h (progress=True shows the time left)",
                          LongRunWarning, stacklevel=4)

    def report(self, t: float):
        """Tell the progress callback (if any) that the run has reached ``t``."""
        if self.progress is not None:
            self.progress(float(t))

    @abstractmethod
    def integrate(self) -> RunRecord:
        """Integrate from the impact to ``t_end``."""

    def run(self) -> Result:
        """Integrate and build the :class:`~chainode.Result`."""
        t0 = time.perf_counter()
        rec = self.integrate()
        wall = time.perf_counter() - t0
        return self._result(rec, wall)

    def _result(self, rec: RunRecord, wall: float) -> Result:
        """The Result of a run record: its ledgers, and the columns ``record`` keeps."""
        par, chain = self.params[0], self.chain
        fr, led, sph, cost = rec.frames, rec.ledgers, rec.spheres, rec.cost
        rows = led.rows[:, :ROW_RESIDUAL + 1]
        p = led.rows[:, ROW_MOMENTUM].copy()
        j_load = chain.precompression * fr.t
        mom = {"momentum": p, "wall_impulse": led.wall_impulse, "end_impulse": led.end_impulse,
               "load_impulse": j_load,
               "residual": (p - float(par["p0"]) - led.wall_impulse - led.end_impulse - j_load)
               / float(par["p0"])}
        cols = np.asarray(fr.columns, np.int64)
        reached = int(self.decided.get("final_window", chain.n))
        idx, note = recorded_spheres(self.record, chain.n, fr.t.size, cols, reached)
        if idx is cols:  # kept as the run recorded them
            x, v, s, mode = fr.x, fr.v, fr.s, fr.mode
        else:  # every sphere: the run's columns (a prefix) and the rest state after them
            zeros_n = np.zeros(chain.n)
            x = select_columns(fr.x, idx, chain.initial_positions)
            v = select_columns(fr.v, idx, zeros_n)
            s = select_columns(fr.s, idx, zeros_n)
            mode = select_columns(fr.mode, idx, np.zeros(chain.n, np.int8))
        stats = SolverStats(
            method=self.name, steps=int(cost.steps), rhs_evals=int(cost.rhs_evals),
            jac_evals=int(cost.jac_evals), events=int(rec.events[0].size),
            restarts=int(cost.restarts), rebuilds=int(cost.rebuilds), wall_time=wall,
            error_test_failures=int(cost.error_test_failures), root_evals=int(cost.root_evals),
            settings=_plain(self.effective()))
        notes = list(chain.notes) + list(rec.notes) + ([note] if note else [])
        if float(rec.t_end) < self.final_time() * (1 - 1e-12):
            notes.append(f"partial result: the run stopped at t = {float(rec.t_end):.9g} s, "
                         f"before t_end = {self.t_end:.9g} s (the error it came with says why)")
        res = Result(
            chain=chain, t_end=float(rec.t_end), t=fr.t, x=x, v=v, s=s,
            mode=mode, energy=energy_series(rows),
            energy_residual=float(led.energy_residual), momentum=mom,
            momentum_residual=float(led.momentum_residual),
            # exactly rounded: the same total whatever the chain's length beyond the wave
            friction_work=math.fsum(sph.work), friction_work_sphere=sph.work,
            peak_velocity=sph.peak_velocity, peak_time=sph.peak_time,
            max_overlap=sph.max_overlap, max_overlap_time=sph.max_overlap_time,
            first_slip_time=sph.first_slip_time, events=event_log(*rec.events),
            stats=stats, notes=notes, recorded=idx, contact_state=contact_state(rec.contacts),
            wall_state=wall_state(rec.walls))
        over = None if res.wall_state is None else res.wall_state["memory_overflows"]
        if over is not None and over.any():
            res.notes.append(
                f"the wall memory of sphere {int(np.argmax(over)) + 1} (and "
                f"{int(np.sum(over > 0)) - 1} others) overflowed (more than "
                f"{rec.walls.rx.shape[1]} nested reversals): loops larger than the newest "
                "were forgotten there")
        if chain.frictional and res.depth == chain.n:
            res.notes.append(f"the slip front reached the far end (depth = n = {chain.n}): the "
                             "depth is a lower bound; a longer chain gives the true depth")
        return res


def contact_state(state) -> dict | None:
    """The contact law's state at the end, as its module describes it (None: Hertz)."""
    from .laws import law_module
    return law_module(state).describe(state)


def wall_state(state) -> dict | None:
    """The wall law's memory at the end, as its module describes it (None: the paper's)."""
    from .laws import wall_law_module
    return wall_law_module(state).describe(state)


def _model(chain):
    """The chain's constants for the kernels, made once per chain (a Chain is immutable).

    (params, SPHERE records, the columns as the kernels read them (numbers
    when uniform), the same as arrays (of one entry when uniform) for the C
    callbacks); packing measured 2 % of a short run.
    """
    def make():
        params, records = pack_model(chain)
        uniform = bool(params[0]["uniform"])
        return params, records, columns(records, uniform), column_arrays(records, uniform)
    return chain._cached("model", make)


def _plain(settings: dict) -> dict:
    out = {}
    for k, v in settings.items():
        if isinstance(v, tuple):
            v = [float(a) for a in v]
        out[k] = v
    return out
