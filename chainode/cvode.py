"""The hybrid stick/slip chain on SUNDIALS CVODE: :class:`CvodeIntegrator`.

The problem (right-hand side, guards, switches) is :mod:`chainode._hybrid`;
the event loop :mod:`chainode._cvode_loop`; the step-end observer (ledger
residual, peaks) :mod:`chainode._observer`; the two backends
:mod:`chainode._capi` (compiled callbacks on CVODE's C API, fixed-point
iteration) and :mod:`chainode._sksundae` (scikit-sundae's Python API,
Newton with the band Jacobian), both on the SUNDIALS of the scikit-sundae
wheel.  This module sets the run up, grows the event log and the active
window between loop calls, and turns the loop's exits into errors.

At a switch CVODE has already stepped past the root in the old modes.  By
default (``restart="rebuild"``) it goes on from the root with its order and
step, its history rebuilt there by CVodeResizeHistory from the last step
ends, their right-hand sides evaluated in the new modes
(:func:`chainode._cvode_loop.rebuild_history`); ``restart="always"``
restarts it at order 1 instead (CVodeReInit), and ``"stick_to_slip"``
restarts only where a slip begins and steps on through slip -> stick from
the end of the step it took (a momentum residual ~1e3 x rtol:
docs/chains.md).
With ``window=True`` CVODE sees only the first ``K`` spheres, the rest being
exactly at rest; ``K`` grows at a restart when the edge guard reports motion
near the window's end.

Pitfalls handled: a guard that just fired is never left at exactly zero
(:func:`chainode.physics.stick_limit`), so CVODE never prints "root functions
identically 0"; the step is bounded by a fraction of the contact time so
that no guard changes sign twice inside one step; scikit-sundae's event
history is never touched (its events callable is built fresh per stepper).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _ahead, _capi
from . import options as _options
from ._cvode_loop import (
    DRIVER,
    EXIT_CVODE_FAILED,
    EXIT_DONE,
    EXIT_LOG_FULL,
    EXIT_TOO_MANY_EVENTS,
    EXIT_TOO_MANY_STEPS,
    EXIT_WINDOW,
    EXIT_YIELD,
    GROW_RESIZE,
    LOOP,
    STEPPER,
    grow_window_at,
    new_frames,
    new_history,
    push_history,
    reinit,
    run_hybrid,
    write_frame,
)
from ._hybrid import (
    SPHERE_ROOTS,
    SWITCH_LOG_FULL,
    SWITCH_UNSETTLED,
    SWITCH_ZENO,
    grow_event_log,
    new_event_log,
    new_hybrid_state,
    sphere_guards,
    window_size,
)
from ._observer import close_segment, new_tracker, open_segment
from ._sksundae import SksundaeStepper
from .integrators import (
    EVENT_LOG_START,
    FRAME_ROOM,
    ChatteringError,
    IntegrationError,
    Integrator,
    RunCost,
    RunLedgers,
    RunRecord,
    SimulationInterrupted,
    SphereRecords,
    recorded_frames,
)
from .options import NONLIN_CONV_COEF, CvodeOptions, default_step_budget
from .physics import MODE_NAMES, friction_work
from .recording import frame_columns

__all__ = ["CvodeIntegrator", "default_atol", "ATOL_FACTOR", "CVODE_FLAGS",
           "WINDOW_MARGIN", "WINDOW_SLACK"]

#: absolute tolerance = ATOL_FACTOR * rtol * natural scale of the component
ATOL_FACTOR = 1e-2
#: spheres kept beyond the farthest one that moves
WINDOW_MARGIN = 12
#: the window grows (at a restart) once fewer than this many are left
WINDOW_SLACK = 4
#: a resized window of a contact law with branches keeps slots for the
#: guards of the contacts of at least this many spheres (of the whole chain
#: up to it; beyond, twice the window's: a wider window than that starts a
#: new CVODE instance).  The spheres' guards are 8 root functions whatever
#: the window (``_hybrid.guards``), so a Hertz chain's window never needs one.
ROOT_ROOM = 512
#: the compiled loop returns to Python after this many unknowns times steps
#: (~0.1 s whatever the window), where a pending KeyboardInterrupt is raised,
#: progress is shown, and the run resumes
YIELD_WORK = 1 << 22

#: CVODE's return flags: name and meaning (SUNDIALS' cvode.h and its guide)
CVODE_FLAGS = {
    -1: ("CV_TOO_MUCH_WORK", "too many steps before reaching the next output time"),
    -2: ("CV_TOO_MUCH_ACC", "the accuracy asked for is beyond what double precision gives"),
    -3: ("CV_ERR_FAILURE", "error test failures repeatedly or with |h| = hmin"),
    -4: ("CV_CONV_FAILURE", "corrector convergence failures repeatedly or with |h| = hmin"),
    -5: ("CV_LINIT_FAIL", "the linear solver's initialisation failed"),
    -6: ("CV_LSETUP_FAIL", "the linear solver's setup failed"),
    -7: ("CV_LSOLVE_FAIL", "the linear solver's solve failed"),
    -8: ("CV_RHSFUNC_FAIL", "the right-hand side failed unrecoverably"),
    -9: ("CV_FIRST_RHSFUNC_ERR", "the right-hand side failed at the first call"),
    -10: ("CV_REPTD_RHSFUNC_ERR", "recoverable right-hand-side errors repeatedly"),
    -11: ("CV_UNREC_RHSFUNC_ERR", "the right-hand side failed and could not recover"),
    -12: ("CV_RTFUNC_FAIL", "the root function failed"),
    -13: ("CV_NLS_INIT_FAIL", "the nonlinear solver's initialisation failed"),
    -14: ("CV_NLS_SETUP_FAIL", "the nonlinear solver's setup failed"),
    -15: ("CV_CONSTR_FAIL", "inequality constraints could not be met"),
    -16: ("CV_NLS_FAIL", "the nonlinear solver failed unrecoverably"),
    -20: ("CV_MEM_FAIL", "a memory allocation failed"),
    -21: ("CV_MEM_NULL", "no CVODE memory"),
    -22: ("CV_ILL_INPUT", "an input to CVODE was illegal"),
    -23: ("CV_NO_MALLOC", "CVODE was not initialised"),
    -24: ("CV_BAD_K", "bad derivative order for dense output"),
    -25: ("CV_BAD_T", "dense output asked outside the last step"),
    -26: ("CV_BAD_DKY", "no vector for dense output"),
    -27: ("CV_TOO_CLOSE", "the output time is too close to the start"),
}


def default_atol(chain, rtol: float) -> np.ndarray:
    """Per-component absolute tolerances, interleaved like the state.

    ``ATOL_FACTOR * rtol`` times the natural scale of each component: the
    head-on Hertz overlap for displacements (the shear displacement is a
    difference of displacements, ``s_max`` being smaller than the overlap
    scale), ``v0`` for velocities.
    """
    a = ATOL_FACTOR * rtol
    x_scale = chain.overlap_scale
    if chain.frictional:
        x_scale = min(x_scale, float(chain.s_max_spheres[chain.walled].min()))
    atol = np.empty(2 * chain.n)
    atol[0::2] = a * x_scale
    atol[1::2] = a * chain.v0
    return atol


@dataclass
class _Run:
    """The state of one CVODE run between its set-up, its loop and its finish.

    ``y``: the whole chain's state; ``k``: the window (spheres CVODE
    integrates); ``ya``: the state CVODE works on; ``counts``: steps,
    right-hand sides and Jacobians of the instances already closed.
    """

    y: np.ndarray
    k: int
    frames: object
    cap: int
    log: object
    drv: np.ndarray
    loop: np.ndarray
    targets: np.ndarray
    outputs: np.ndarray
    atol: np.ndarray
    ya: np.ndarray = None
    stepper: object = None
    hist: object = None
    t: float = 0.0
    counts: np.ndarray = field(default_factory=lambda: np.zeros(5, np.int64))


class CvodeIntegrator(Integrator):
    """The hybrid ODE on CVODE (``simulate(chain, t_end, "cvode", **options)``)."""

    name = "cvode"
    Options = CvodeOptions
    accuracy_option = "rtol"
    label = "adams"
    _table = None  # the spheres for the C callbacks (made at the first stepper)

    def check(self):
        """The backend this machine gives; the atol array's length; a finite max_step."""
        self._decide_backend()
        self.check_step_count("max_step", self.settings["max_step"])
        self._can_resize()  # window_growth='resize' where it cannot: say so now
        atol = self.options.atol
        if isinstance(atol, tuple) and len(atol) != 2 * self.chain.n:
            raise ValueError(f"atol must be a scalar or have 2 n = {2 * self.chain.n} entries, "
                             f"got {len(atol)}")

    def _decide_backend(self):
        """``backend`` None: capi where it loads; then the capi-only defaults (decided)."""
        st = self.settings
        backend = st["backend"]
        if backend is None:
            backend = "capi" if _capi.available() else "sksundae"
            if backend == "sksundae" and (st["vector_ops"] or st["nonlin_conv_coef"]):
                raise ValueError("vector_ops and nonlin_conv_coef need backend 'capi', which "
                                 f"is unavailable here: {_capi.load_error()}")
        elif backend == "capi" and not _capi.available():
            raise ValueError(f"backend 'capi' unavailable here: {_capi.load_error()}")
        if backend != "capi" and self.chain.contact != "hertz":
            raise ValueError(f"contact={self.chain.contact!r} needs backend 'capi' (the "
                             f"compiled callbacks); backend {backend!r} runs Hertz contacts "
                             "only")
        if backend != "capi" and self.chain.wall_friction != "linear_coulomb":
            raise ValueError(f"wall_friction={self.chain.wall_friction!r} needs backend 'capi' "
                             f"(the compiled callbacks); backend {backend!r} runs the paper's "
                             "walls only")
        capi = backend == "capi"
        self.decided.update(
            backend=backend,
            vector_ops=(st["vector_ops"] or _options.DEFAULT_VECTOR_OPS) if capi else None,
            nonlin_conv_coef=(st["nonlin_conv_coef"] or NONLIN_CONV_COEF) if capi else None)

    def estimated_seconds(self) -> float:
        """At least t_end / max_step steps at ~1.5 us per step for 80 spheres (a floor)."""
        return self.t_end / self.settings["max_step"] * 1.5e-6 * max(1.0, self.reach() / 80)

    def _stepper(self, k, atol):
        """A new CVODE instance for a window of ``k`` spheres.

        A resized window keeps its root functions' count as it grows: slots
        for the contact guards of ``room`` spheres (see ``_hybrid.guards``).
        """
        n, st = self.chain.n, self.effective()
        branches = self.chain.contact != "hertz"  # a contact law's branches: a guard each
        room = k - 1  # (spheres whose contacts have guard slots)
        if self._resize:
            room = min(n - 1, max(ROOT_ROOM, 2 * k)) if branches else n - 1
        ns = SPHERE_ROOTS + (room if branches else 0)  # the spheres' least guards, the contacts'
        # plus the edge guard (a resized window grows at a step end instead)
        ng = ns + (1 if k < n and not self._resize else 0)
        cls = _capi.CApiStepper if st["backend"] == "capi" else SksundaeStepper
        max_num_steps = default_step_budget(self.t_end, st["max_step"])  # (per CVODE call)
        if self._table is None:
            self._table = _capi.column_table(self.sphere_columns)
        if self._resize or self._rebuild:  # (error weights from a callback: see _capi)
            return cls(self.params, (self.spheres, self._table), self.hs, 2 * k, ng, st, atol,
                       max_num_steps, self.t_end, resizable=True,
                       rebuild=self._rebuild, room=room)
        return cls(self.params, (self.spheres, self._table), self.hs, 2 * k, ng, st,
                   atol[:2 * k],
                   max_num_steps, self.t_end)

    def _start(self, stepper, t, y, k):
        """Start ``stepper`` at ``t`` from ``y[:2 k]``: a new segment, CVODE (re)initialised.

        Returns the active state the loop works on (see ``state_view``).
        """
        open_segment(t, y[:2 * k], self.params[0], self.spheres, self.hs, self.tracker)
        ya = stepper.state_view(y[:2 * k])
        reinit(stepper.record[0], t, ya, self.t_end)
        return ya

    def integrate(self) -> RunRecord:
        """Integrate the hybrid ODE (see the module docstring): set up, loop, finish.

        (On a machine where this kind of run has not been compiled yet, the
        loop is compiled in a helper process meanwhile: :mod:`chainode._ahead`.)
        """
        ahead = _ahead.compile_ahead(self)
        try:
            run = self._set_up()
        except BaseException:
            ahead.cancel()
            raise
        ahead.wait()
        failure = None
        try:
            failure = self._loop(run)
        except KeyboardInterrupt:
            run.t = float(run.drv[0]["t"])
            failure = SimulationInterrupted(f"simulation interrupted at t={run.t:.9e} s",
                                            t=run.t)
        rec = self._finish(run)
        if failure is not None:  # the result up to the failure goes with the error
            failure.partial = self._result(rec, float("nan"))
            raise failure
        return rec

    def _set_up(self) -> _Run:
        """The run's decisions, start state, frames, targets and first CVODE instance."""
        run = self._prepared()
        run.stepper = self._stepper(run.k, run.atol)
        run.ya = self._start(run.stepper, 0.0, run.y, run.k)
        run.hist = self._ring(run.drv[0], 0.0, run.ya, run.k)
        return run

    def _prepared(self, dry: bool = False) -> _Run:
        """The run's decisions and arrays, no CVODE instance yet.

        ``dry``: without running a kernel (the window is the whole chain, no
        frame is written): arrays of the types the run's will have, for
        :meth:`compile_plan`.
        """
        chain, st, n = self.chain, self.settings, self.chain.n
        par = self.params[0]
        atol = self.options.atol
        atol = default_atol(chain, st["rtol"]) if atol is None else \
            np.broadcast_to(np.asarray(atol, float), (2 * n)).copy()
        if chain.precompression > 0.0:  # nothing ahead of the wave is at rest at zero overlap
            self.decided["window"] = False
        self._resize = self.setting("window") and self._can_resize()
        self.decided["window_growth"] = "resize" if self._resize else "restart"
        self._rebuild = self._rebuild_mode()
        if st["restart"] == "rebuild" and chain.frictional and not self._rebuild:
            self.decided["restart"] = "always"  # (what this backend or SUNDIALS does instead)
        x0 = chain.initial_positions
        self.hs = hs = new_hybrid_state(x0, chain.s_max_spheres, st["zeno_switches"],
                                        chain.contact_state(), chain.wall_state())
        self.tracker = new_tracker(n, st["sample_dt"], not par["uniform"])
        y = np.zeros(2 * n)  # the full state; CVODE integrates y[:2 K]
        y[0::2] = x0
        y[1] = chain.v0
        drv = np.zeros(1, DRIVER)
        t_out = self.t_eval
        k = window_size(y, 0, n, False, WINDOW_MARGIN, WINDOW_SLACK) \
            if self.setting("window") and not dry else n
        # frames of the window only (the rest are at rest): they widen with it;
        # or of the fixed columns that record= asks for
        cols, cap = frame_columns(self.record, n, t_out.size)
        frames = new_frames(t_out.size, min(n, max(FRAME_ROOM, 2 * k)), y, hs, cols=cols,
                            cap=cap)
        j = 0
        while not dry and j < t_out.size and t_out[j] <= 0.0:  # frames at the start
            write_frame(j, y[:2 * k], par, self.spheres, hs, frames)
            j += 1
        targets = list(t_out[j:])
        outputs = [True] * len(targets)
        if not targets or targets[-1] < self.t_end:
            targets.append(self.t_end)
            outputs.append(False)
        drv[0]["frame"] = j
        drv[0]["window"] = k
        return _Run(y=y, k=k, frames=frames, cap=cap, log=new_event_log(EVENT_LOG_START),
                    drv=drv, loop=self._loop_record(), targets=np.array(targets, float),
                    outputs=np.array(outputs), atol=atol)

    def _loop_arguments(self, run: _Run, stepper_record) -> tuple:
        """The compiled loop's arguments (one list for the run and :meth:`compile_plan`)."""
        return (stepper_record, run.loop, run.drv, self.params, self.spheres, self.hs,
                self.tracker, run.log, run.ya, (run.targets, run.outputs, run.y), run.frames,
                run.hist)

    def plan_key(self):
        """The plan's key without a set-up: the model's arrays, the chain's laws and kind.

        Also its size, the record, and the settings that are not numbers
        (``rtol`` and the like change no type).
        """
        chain = self.chain
        named = tuple(sorted((k, v) for k, v in self.settings.items()
                             if v is None or isinstance(v, (str, bool))))
        return (type(self).__name__, named, repr(self.record), chain.n, chain.contact,
                chain.wall_friction, chain.precompression > 0.0, chain.frictional,
                _ahead.fingerprint_of((self.params, self.spheres)))

    def compile_plan(self):
        """The loop for a helper process; here, meanwhile, what the run calls from Python.

        ``here``: a growth that needs wider arrays (first: it also compiles
        segment kernels the loop shares, before the helper reaches them;
        first run 20.0 -> 19.2 s), the set-up's kernels the loop shares, the
        friction work.  With the capi backend only (scikit-sundae's few
        kernels compile in seconds).  See :mod:`chainode._ahead`.
        """
        if self.setting("backend") != "capi":
            return None
        run = self._prepared(dry=True)
        run.ya, run.hist = run.y, new_history(1)  # (the types of the run's)
        par, sp, hs = self.params[0], self.spheres, self.hs
        args = self._loop_arguments(run, np.zeros(1, STEPPER))
        here = []
        if self._resize:  # (only a resized window grows through grow_window_at)
            here.append((grow_window_at, (args[0], run.drv, 0.0, run.y[:2], 1, run.y, run.hist,
                                          self.params, sp, hs, self.tracker)))
        here += [(write_frame, (0, run.y, par, sp, hs, run.frames)),
                 (open_segment, (0.0, run.y, par, sp, hs, self.tracker)),
                 (friction_work, (run.y[0::2].copy(), hs.mode, hs.slip_start, hs.closed_work,
                                  sp, np.zeros(self.chain.n)))]
        return _ahead.CompilePlan(
            helper=[(run_hybrid, args)], here=here,
            tag=f"{self.setting('vector_ops')} {self._resize} {self._rebuild}")

    def _loop(self, run: _Run):
        """The compiled loop, re-entered after each exit it can handle; None or the error."""
        n = self.chain.n
        while True:
            try:
                run_hybrid(*self._loop_arguments(run, run.stepper.record))
            finally:
                k = int(run.drv[0]["window"])
                if k != run.k:  # grown inside the loop (_cvode_loop.grow_window)
                    run.k, run.ya = k, run.stepper.grown(2 * k)
                run.y[:2 * run.k] = run.ya  # (a no-op where the loop worked on y itself)
            d = run.drv[0]
            run.t, code = float(d["t"]), int(d["exit"])
            if code == EXIT_DONE:
                return None
            if code == EXIT_YIELD:  # a KeyboardInterrupt is raised here, if pending
                self.report(run.t)
            elif code == EXIT_LOG_FULL:
                run.log = grow_event_log(run.log, max(run.log.t.size,
                                                      n * self.settings["settle_rounds"]))
            elif code == EXIT_WINDOW:
                self._grow(run, d)
            else:
                return self._failure(code, d, self.hs, run.y[:2 * run.k])

    def _grow(self, run: _Run, d):
        """A longer window at ``run.t``: wider frames, then CVODE resized or restarted."""
        n, t = self.chain.n, run.t
        k_old, run.k = run.k, int(d["new_window"])
        d["window"] = run.k
        edge = int(run.frames.grow_at)
        if edge and run.k > edge:  # the columns follow the window
            run.frames = new_frames(self.t_eval.size, min(n, max(run.k, 2 * edge)), run.y,
                                    self.hs, run.frames, int(d["frame"]), cap=run.cap)
        if int(d["flag"]) == GROW_RESIZE and run.k - 1 <= run.stepper.room:
            # the same instance, resized
            run.hist, run.ya = self._resized(run, k_old)
        else:  # a new CVODE instance (at a restart)
            run.counts += run.stepper.counters()
            run.stepper.close()
            run.stepper = self._stepper(run.k, run.atol)
            run.ya = self._start(run.stepper, t, run.y, run.k)
            d["restarts"] += 1
            run.hist = self._ring(d, t, run.ya, run.k)  # (at the new width)

    def _finish(self, run: _Run) -> RunRecord:
        """Close the last segment and the CVODE instance; the run's record."""
        try:
            close_segment(run.t, run.y[:2 * run.k], self.params[0], self.spheres, self.hs,
                          self.tracker)
            run.counts += run.stepper.counters()
            self.decided.update(atol_min=float(run.atol.min()), atol_max=float(run.atol.max()),
                                final_window=run.k,
                                window_resizes=int(run.drv[0]["resizes"]))
            if self.setting("backend") == "capi" and not run.stepper.vector_kernels:
                self.decided["vector_ops"] = "sundials"  # none of the library's kernels matched
        finally:
            run.stepper.close()
        return self._run_record(run.t, run.y, self.hs, self.tracker, run.log, run.drv[0],
                            run.frames, run.counts)

    def _can_resize(self) -> bool:
        """Whether the window grows by resizing CVODE (see ``window_growth``)."""
        st = self.settings
        want = st["window_growth"]
        if want == "restart":
            return False
        why = ("the backend is scikit-sundae" if self.setting("backend") != "capi" else
               "this SUNDIALS has no CVodeResizeHistory" if not _capi.can_resize() else None)
        if why and want == "resize":
            raise ValueError(f"window_growth='resize' is not possible here: {why}")
        return why is None

    def _resized(self, run: _Run, k_old: int):
        """CVODE grown from ``k_old`` to ``run.k`` spheres at the step end ``run.t``.

        Where the loop could not (``_cvode_loop._grows_here``): the ring of
        step ends widened here if it must, then the growth the loop makes
        (``_cvode_loop.grow_window``).  Returns (the ring; the new active state).
        """
        hist, k = run.hist, run.k
        if hist.y.shape[1] < 2 * k:
            wide = new_history(2 * min(self.chain.n, 2 * k))
            wide.t[:] = hist.t
            wide.y[:, :hist.y.shape[1]] = hist.y
            hist = wide
        flag = grow_window_at(run.stepper.record, run.drv, run.t, run.y[:2 * k_old], k, run.y,
                              hist, self.params, self.spheres, self.hs, self.tracker)
        if flag < 0:
            raise RuntimeError(f"growing the window failed with CVODE flag {flag}")
        ya = run.stepper.grown(2 * k)
        run.y[:2 * k] = ya
        return hist, ya

    def _ring(self, d, t, ya, k):
        """A new ring of step ends holding (``t``, ``ya``), where a resize or rebuild needs one."""
        d["hist_n"] = 0
        if not (self._resize or self._rebuild):
            return new_history(1)
        hist = new_history(2 * min(self.chain.n, max(FRAME_ROOM, 2 * k)))
        push_history(hist, d, t, ya)
        return hist

    def _rebuild_mode(self) -> bool:
        """Whether switches rebuild CVODE's history (``restart="rebuild"`` where it can)."""
        if not (self.setting("backend") == "capi" and _capi.can_resize()
                and self.chain.frictional):
            return False
        return self.settings["restart"] == "rebuild"

    def _loop_record(self):
        st, chain = self.settings, self.chain
        loop = np.zeros(1, LOOP)
        r = loop[0]
        r["n"], r["t_end"], r["frictional"] = chain.n, self.t_end, chain.frictional
        r["window"] = self.setting("window")
        r["window_margin"], r["window_slack"] = WINDOW_MARGIN, WINDOW_SLACK
        r["max_events"], r["zeno_window"] = st["max_events"], st["zeno_window"]
        r["settle_rounds"] = st["settle_rounds"]
        r["max_steps"] = self.options.step_budget(st, self.t_end)
        r["yield_work"] = YIELD_WORK
        r["resize"] = self._resize
        r["rebuild"] = self._rebuild
        r["restart_always"] = self.setting("restart") != "stick_to_slip"
        return loop

    def _failure(self, code, d, hs, y):
        """The error of a failed loop exit (see CVODE_FLAGS), naming time, sphere and mode."""
        t, flag, sphere = float(d["t"]), int(d["flag"]), int(d["sphere"])
        st = self.settings
        if not sphere and self.chain.frictional:  # the sphere nearest a switch
            g = np.zeros(y.size // 2 - 1)
            sphere_guards(y, self.spheres, hs, g)
            sphere = int(np.argmin(g)) + 2
        mode = MODE_NAMES[int(hs.mode[sphere - 1])] if sphere else None
        where = (f" (window {int(d['window'])} spheres; nearest a switch: sphere {sphere}, "
                 f"{mode})" if sphere else f" (window {int(d['window'])} spheres)")
        kw = dict(t=t, sphere=sphere or None, mode=mode)
        if code == EXIT_CVODE_FAILED:
            name, what = CVODE_FLAGS.get(flag, (f"flag {flag}", "unknown failure"))
            return IntegrationError(f"CVODE failed at t={t:.9e} s: {name} ({what}){where}", **kw)
        if code == EXIT_TOO_MANY_STEPS:
            return IntegrationError(
                f"more than max_steps={self.options.step_budget(st, self.t_end)} steps by "
                f"t={t:.9e} s of t_end={self.t_end:.3e} s (a hang-like run){where}", **kw)
        if code == EXIT_TOO_MANY_EVENTS:
            return ChatteringError(f"more than max_events={st['max_events']} switches by "
                                   f"t={t:.9e} s (the one too many: sphere {sphere}, now {mode})",
                                   **kw)
        if flag == SWITCH_ZENO:
            return ChatteringError(
                f"event storm at t={t:.9e} s: sphere {sphere} switched mode "
                f"{st['zeno_switches']} times within {st['zeno_window']:.3e} s (now {mode}; "
                "chattering / Zeno)", **kw)
        if flag == SWITCH_UNSETTLED:
            return ChatteringError(
                f"guards did not settle after {st['settle_rounds']} rounds of switching at "
                f"t={t:.9e} s (sphere {sphere}, now {mode})", **kw)
        assert flag == SWITCH_LOG_FULL  # cannot happen: room is made before every root
        return IntegrationError(f"event log overflow at t={t:.9e} s", t=t)

    def _run_record(self, t, y, hs, tr, log, d, frames, counts) -> RunRecord:
        n = self.chain.n
        sp = self.spheres
        steps, nfev, njev, netf, nge = (int(v) for v in counts)
        if self.setting("backend") == "sksundae":  # it does not report steps
            steps = int(d["steps"])
        nev = int(d["events"])
        k = int(d["frame"])  # the frames written (all of them unless the run failed)
        # the columns of the spheres the window reached (the rest never moved), or the fixed
        w = int(np.searchsorted(frames.cols, int(d["window"]))) if frames.grow_at \
            else frames.cols.size
        work_sphere = np.zeros(n)
        friction_work(y[0::2].copy(), hs.mode, hs.slip_start, hs.closed_work, sp, work_sphere)
        # spheres never reached by the window never moved (by more than ~1e-100 m)
        vmax, dmax = tr.vmax.copy(), tr.dmax.copy()
        vmax[~np.isfinite(vmax)] = 0.0
        dmax[~np.isfinite(dmax)] = 0.0
        return RunRecord(
            t_end=t,
            frames=recorded_frames(self.t_eval, frames.y[:, 0::2], frames.y[:, 1::2], frames.s,
                                   frames.mode, frames.cols, k, w),
            ledgers=RunLedgers(frames.rows[:k].copy(), frames.wall_impulse[:k].copy(),
                               frames.end_impulse[:k].copy(),
                               float(tr.clock[0]["max_residual"]),
                               float(tr.clock[0]["max_p_residual"])),
            spheres=SphereRecords(work_sphere, vmax, tr.tvmax.copy(), dmax[:n - 1],
                                  tr.tdmax[:n - 1].copy(), hs.first_slip.copy()),
            events=tuple(a[:nev].copy() for a in log),
            cost=RunCost(steps, nfev, njev, int(d["restarts"]), int(d["rebuilds"]), netf, nge),
            contacts=hs.contacts, walls=hs.walls)
