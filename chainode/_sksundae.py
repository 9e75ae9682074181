"""CVODE through scikit-sundae's Python API: the portable backend and a cross-check.

Newton iteration with the analytic band Jacobian (lower 3, upper 1).  Every
right-hand side, Jacobian and root-function call goes through Python (a few
microseconds each), so this backend is slower than ``capi``; the hybrid
event loop is the same compiled one (:mod:`chainode._cvode_loop`), calling
:meth:`SksundaeStepper.advance` in object mode.  Only scikit-sundae's public
API is used (``CVODE``, ``init_step``, ``step(..., method="onestep")``).
"""

from __future__ import annotations

import itertools

import numpy as np

from ._cvode_loop import PYTHON, PYTHON_STEPPERS, STEPPER
from ._hybrid import guards, jacobian, rhs

__all__ = ["SksundaeStepper"]

_KEYS = itertools.count(1)


class SksundaeStepper:
    """CVODE on scikit-sundae, as a :data:`chainode._cvode_loop.STEPPER` record.

    Same arguments as :class:`chainode._capi.CApiStepper`.  The step stops
    at every output time (scikit-sundae has no dense output).
    """

    name = "sksundae"

    def __init__(self, params, spheres, hs, neq, ng, settings, atol, max_num_steps,
                 t_end):
        import sksundae as sun

        par = params[0]
        spheres = spheres[0]  # the kernels' columns (the arrays are for C callbacks)

        def rhs_fn(t, y, yp):
            rhs(y, par, spheres, hs, yp)

        def jac_fn(t, y, yp, jj):
            jacobian(y, par, spheres, hs, jj)

        def events(t, y, g):
            guards(y, par, spheres, hs, g, y.size // 2 - 1)

        events.direction = [-1] * ng  # every guard fires going + -> -
        events.terminal = [False] * ng  # the loop decides what a root means
        opts = dict(method="Adams" if settings['integrator'] == "adams" else "BDF",
                    rtol=settings['rtol'], atol=atol, linsolver="band", lband=3, uband=1,
                    jacfn=jac_fn, eventsfn=events, num_events=ng,
                    max_step=settings["max_step"],
                    max_num_steps=int(max_num_steps))
        if settings['max_order'] is not None:
            opts["max_order"] = int(settings['max_order'])
        self._keep = (params, spheres, hs)
        self._solver = sun.cvode.CVODE(rhs_fn, **opts)
        self._nfev = self._njev = 0
        self._last = None
        self.key = next(_KEYS)
        PYTHON_STEPPERS[self.key] = self
        self.record = np.zeros(1, STEPPER)
        self.record[0]["kind"] = PYTHON
        self.record[0]["key"] = self.key

    def state_view(self, y):
        """Where the event loop keeps the active state: ``y`` itself."""
        return y

    def advance(self, t_stop, y):
        """One internal step towards (and not beyond) ``t_stop``; the state into ``y``."""
        r = self._solver.step(t_stop, method="onestep", tstop=t_stop)
        self._last = r
        y[:] = r.y
        return int(r.status), float(r.t)

    def reinit(self, t, y):
        """(Re)start at ``t`` from ``y``."""
        self._collect()
        self._solver.init_step(float(t), np.asarray(y, float))

    def _collect(self):
        if self._last is not None:
            self._nfev += int(self._last.nfev)
            self._njev += int(self._last.njev)
            self._last = None

    def counters(self):
        """(steps: 0, the loop counts them; rhs evaluations; jacobian evaluations; 0; 0).

        (Error-test failures and root evaluations: not reported by this backend.)
        """
        f, j = self._nfev, self._njev
        if self._last is not None:
            f += int(self._last.nfev)
            j += int(self._last.njev)
        return np.array([0, f, j, 0, 0], np.int64)

    def close(self):
        """Forget the solver."""
        PYTHON_STEPPERS.pop(self.key, None)
        self._solver = None
