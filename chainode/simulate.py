"""The public entry point: :func:`simulate`."""

from __future__ import annotations

import numbers

import numpy as np

from .central import stability_limit
from .chain import Chain
from .options import positive
from .registry import INTEGRATORS, METHODS, integrator_class, options_for

__all__ = ["simulate", "METHODS", "INTEGRATORS", "stability_limit"]


#: the most output times a run takes (the times alone are 0.8 GB)
MAX_OUTPUTS = 10**8


def output_times(t_end: float, t_eval=None, n_out: int = 301) -> np.ndarray:
    """The output times: ``t_eval`` checked, or ``n_out`` equally spaced in [0, t_end]."""
    if t_eval is None:
        if isinstance(n_out, bool) or not isinstance(n_out, numbers.Integral) or n_out < 2:
            raise ValueError(f"n_out must be an int >= 2, got {n_out!r}")
        if n_out > MAX_OUTPUTS:
            raise ValueError(f"n_out must be at most {MAX_OUTPUTS:,} (frames of every sphere "
                             f"at each output time), got {n_out:,}")
        return np.linspace(0.0, t_end, int(n_out))
    try:
        t_eval = np.asarray(t_eval, dtype=float).ravel()
    except (TypeError, ValueError):
        raise TypeError("t_eval must be an array of times") from None
    if t_eval.size == 0 or not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval must be a non-empty array of finite times")
    if np.any(np.diff(t_eval) <= 0.0):
        raise ValueError("t_eval must be strictly increasing")
    if t_eval[0] < 0.0 or t_eval[-1] > t_end * (1 + 1e-12):
        raise ValueError(f"t_eval must lie within [0, t_end={t_end}]")
    if t_eval[-1] > t_end:  # a rounding past t_end (np.arange(k) * (T / (k - 1))): t_end
        t_eval = t_eval.copy()
        t_eval[-1] = t_end
        if t_eval.size > 1 and t_eval[-2] >= t_end:
            raise ValueError(f"t_eval must be strictly increasing within [0, t_end={t_end}]")
    return t_eval


def simulate(chain: Chain, t_end: float, method=None, *, t_eval=None,
             n_out: int = 301, record="auto", options=None, progress=False, accuracy=None,
             **kwargs):
    """Simulate the impact on a chain.

    Parameters
    ----------
    chain : Chain
        The chain (see :class:`chainode.Chain`).
    t_end : float
        Final time in seconds.
    method : {"cvode", "central_difference", "scipy"} or Integrator subclass
        Default ``"cvode"`` (with ``accuracy``: the cheaper of CVODE and the
        central difference).  ``"cvode"``: the hybrid stick/slip ODE on SUNDIALS CVODE with exact
        switch times.  ``"central_difference"``: the paper's fixed-step
        leapfrog scheme (shear increment clipped at ``s_max``).  ``"scipy"``:
        an independent, slow cross-check on scipy's solvers
        (:mod:`chainode.scipy_ivp`).  Any :class:`chainode.Integrator`
        subclass runs too (:mod:`chainode.registry`).
    t_eval : array_like, optional
        Output times (increasing, within ``[0, t_end]``); default
        ``n_out`` equally spaced times.
    n_out : int
        Number of output times when ``t_eval`` is not given.
    record : {"auto", "all", "reached", "none"}, int, slice or sequence of int
        Whose trajectories the result keeps (``Result.recorded``): every
        sphere while that stays small (``"auto"``), every sphere, the spheres
        the wave reached, none, every k-th sphere, or the spheres listed
        (index 0 the striker).  The ledgers and per-sphere maxima are
        complete whatever it is; see :mod:`chainode.recording`.
    options : option record or dict, optional
        The integrator's option record (``CvodeOptions``,
        ``CentralDifferenceOptions``, ``ScipyOptions``) or a dict of its
        fields; ``**kwargs`` override its fields.
    progress : bool or callable
        ``True``: a progress bar on stderr (simulated time, rate, time left;
        tqdm, silent when stderr is not a terminal).  A callable is called
        with the simulated time about every 0.1-0.3 s of computing.
    accuracy : float, optional
        The error of the dissipated fraction wanted (for example ``1e-6``),
        with the depth exact: the method (unless ``method`` is given) and
        its ``rtol`` or ``dt`` are chosen for it at least cost from the
        package's work-precision model (:mod:`chainode.work_precision`);
        ``Result.error_estimate`` says what was chosen and the model's error
        there.  Not with ``rtol`` / ``dt`` set too.
    **kwargs
        Fields of the option record of ``method``: see
        :class:`chainode.CvodeOptions` (``rtol``, ``atol``, ``integrator``,
        ``max_step``, ``max_order``, ``backend``, ``restart``, ``max_events``,
        ``vector_ops``, ``nonlin_conv_coef``, ``window``, ``sample_dt``,
        ``zeno_switches``, ``zeno_window``, ``settle_rounds``),
        :class:`chainode.CentralDifferenceOptions` (``dt``, ``max_events``,
        ``ledger_every``) and :class:`chainode.ScipyOptions`.

    Returns
    -------
    Result
        Trajectories, the energy ledger, wave metrics, the event log and
        solver statistics.

    Raises
    ------
    TypeError
        Wrong argument type or an unknown option (named).
    ValueError
        A value out of range (named).
    IntegrationError, ChatteringError
        The integration failed (the message says when and where).
    """
    if not isinstance(chain, Chain):
        raise TypeError(f"chain must be a chainode.Chain, got {type(chain).__name__}")
    t_end = positive("t_end", t_end)
    if progress is not True and progress is not False and progress is not None \
            and not callable(progress):
        raise TypeError(f"progress must be True, False or a callable, "
                        f"got {type(progress).__name__}")
    t_out = output_times(t_end, t_eval, n_out)

    def run(method, kwargs):
        cls = integrator_class("cvode" if method is None else method)
        integ = cls(chain, t_end, t_out, options_for(cls, options, **kwargs), record=record)
        if progress is True:
            return _with_bar(integ, t_end)
        if callable(progress):
            integ.progress = progress
        return integ.run()

    if accuracy is None:
        return run(method, kwargs)
    from .work_precision import accuracy_choice, run_for_accuracy

    choice, _ = accuracy_choice(chain, t_end, accuracy, method, options, kwargs)
    return run_for_accuracy(lambda c: run(c.method, {**kwargs, c.option: c.value}), choice,
                            float(accuracy))


def _with_bar(integ, t_end):
    """Run ``integ`` with a tqdm bar of simulated time (in ms)."""
    from tqdm import tqdm

    with tqdm(total=round(t_end * 1e3, 9), unit="ms", desc=f"{integ.name} (simulated)",
              disable=None, leave=False,
              bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} ms "
                         "[{elapsed}<{remaining}, {rate_fmt}]") as bar:
        def update(t):
            bar.update(max(0.0, t * 1e3 - bar.n))
        integ.progress = update
        result = integ.run()
        update(t_end)
    return result
