"""One description of a case: a chain, a final time, an integrator and what to keep.

A :class:`Case` is what ``python -m chainode run`` runs, what a sweep's
cases are and what a study computes: one validation, one way to run it, one
summary of its result.  It reads from and writes back to *flat keys*, the
form of a TOML file, the run command's flags and a sweep's axes: every
:class:`~chainode.Chain` parameter (``n``, ``mu``, ``normal_force``, ...),
``t_end``, ``method``, ``n_out``, ``record`` and every field of the chosen
method's option record (:mod:`chainode.registry`).  An unknown key, a key
of another method and a bad value are refused by name (:class:`CaseError`).

    >>> case = Case.from_keys({"n": 40, "mu": 0.3, "t_end": 1e-3, "rtol": 1e-9})
    >>> case.keys()["rtol"]
    1e-09
    >>> r = case.run()                                    # doctest: +SKIP
    >>> summary(r)["depth"]                               # doctest: +SKIP
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, fields

import numpy as np

from .chain import Chain
from .options import positive
from .recording import check_record
from .registry import (
    METHODS,
    all_option_keys,
    integrator_class,
    method_name,
    option_keys,
    options_for,
)

__all__ = ["Case", "CaseError", "summary", "load_toml", "CHAIN_KEYS", "RUN_KEYS", "ALL_KEYS",
           "FRAMES"]

#: the Chain parameters, as flat keys
CHAIN_KEYS = [f.name for f in fields(Chain) if f.init]
#: the keys of a run that are neither the chain's nor the integrator's
RUN_KEYS = ["t_end", "method", "n_out", "record", "accuracy"]
#: every flat key of any registered method
ALL_KEYS = CHAIN_KEYS + RUN_KEYS + all_option_keys()
#: the frames a result may keep (the others are dropped after the run)
FRAMES = ("x", "v", "s", "mode")


class CaseError(ValueError):
    """A bad case: the message names the key (and the value) at fault."""


@dataclass(frozen=True)
class Case:
    """One simulation, validated at construction.

    Parameters
    ----------
    chain : Chain
    t_end : float
        Final time (s).
    method : str or Integrator subclass, optional
        A name of :data:`chainode.registry.METHODS`; default ``"cvode"``, or
        with ``accuracy`` the cheaper method for it (then None).
    options : option record or dict, optional
        The method's option record, or a dict of its fields (checked).
    n_out : int
        Equally spaced output times in ``[0, t_end]``.
    record : str, int or sequence of int
        Whose frames the run keeps (see :func:`chainode.simulate`).
    frames : tuple of str
        Which of the recorded frames (``x``, ``v``, ``s``, ``mode``) the
        result keeps; the others are dropped after the run (studies that
        need only the ledgers keep none).
    label : str
        A name for progress lines and reports (not part of the case).
    accuracy : float, optional
        The error of the dissipated fraction wanted: the method (unless
        given) and its ``rtol`` or ``dt`` are chosen at the run
        (``simulate(accuracy=)``, :mod:`chainode.work_precision`).
    """

    chain: Chain
    t_end: float
    method: object = None
    options: object = None
    n_out: int = 301
    record: object = "auto"
    frames: tuple = FRAMES
    label: str = ""
    accuracy: float | None = None

    def __post_init__(self):
        try:
            if not isinstance(self.chain, Chain):
                raise TypeError(f"chain must be a chainode.Chain, got {type(self.chain).__name__}")
            positive("t_end", self.t_end)
            method = self.method
            if self.accuracy is not None:
                method = self._check_accuracy()
            elif method is None:
                method = "cvode"
            cls = integrator_class(method)
            opts = options_for(cls, self.options)
            n_out = self.n_out
            if isinstance(n_out, bool) or not isinstance(n_out, numbers.Integral) or n_out < 2:
                raise ValueError(f"n_out must be an int >= 2, got {n_out!r}")
            check_record(self.record, self.chain.n)
            frames = tuple(self.frames)
            bad = [f for f in frames if f not in FRAMES]
            if bad:
                raise ValueError(f"frames must be among {FRAMES}, got {', '.join(map(repr, bad))}")
        except (TypeError, ValueError) as exc:
            raise CaseError(str(exc)) from None
        record = self.record
        if not isinstance(record, (str, slice, numbers.Integral)):  # indices: a tuple
            record = tuple(int(i) for i in record)  # (so that cases compare and hash)
        object.__setattr__(self, "record", record)
        object.__setattr__(self, "t_end", float(self.t_end))
        if self.accuracy is None:
            object.__setattr__(self, "method", method)
        else:
            object.__setattr__(self, "accuracy", float(self.accuracy))
        object.__setattr__(self, "options", opts)
        object.__setattr__(self, "frames", frames)

    def _check_accuracy(self):
        """The method the accuracy's choice runs (chainode.work_precision); its conflicts."""
        from .work_precision import accuracy_choice

        choice, given = accuracy_choice(self.chain, self.t_end, self.accuracy, self.method,
                                        self.options)
        if self.method is None and given:
            raise ValueError(f"accuracy without method: the method is chosen, so no option of "
                             f"one may be set (got {', '.join(sorted(given))}); give method too")
        return choice.method

    # ---------------------------------------------------------- flat keys
    @classmethod
    def from_keys(cls, values: dict, **extra) -> Case:
        """The case of a flat dict of keys (see the module docstring); ``extra``: frames, label."""
        if not isinstance(values, dict):
            raise CaseError(f"a case must be a dict of keys, got {type(values).__name__}")
        method = values.get("method", None if values.get("accuracy") is not None else "cvode")
        if method is not None and method not in METHODS:
            raise CaseError(f"method must be one of {METHODS}, got {method!r}")
        allowed = set(CHAIN_KEYS) | set(RUN_KEYS) | set(option_keys(method or "cvode"))
        unknown = sorted(set(values) - allowed)
        if unknown:
            raise CaseError(f"unknown key(s) for method {method or 'cvode'!r}: "
                            f"{', '.join(unknown)}")
        if "t_end" not in values:
            raise CaseError("t_end is required (seconds), e.g. --t-end 3e-3")
        try:
            chain = Chain(**{k: values[k] for k in CHAIN_KEYS if k in values})
        except (TypeError, ValueError) as exc:
            raise CaseError(str(exc)) from None
        record = values.get("record", "auto")
        return cls(chain, values["t_end"], method,
                   {k: values[k] for k in option_keys(method or "cvode") if k in values},
                   values.get("n_out", 301), "none" if record is None else record,
                   accuracy=values.get("accuracy"), **extra)

    def keys(self) -> dict:
        """The case as flat keys: every chain parameter, the run's keys, the options set.

        Options at their defaults are left out; ``Case.from_keys(case.keys())``
        is the same case.
        """
        out = self.chain.as_dict()
        rec = self.record
        if isinstance(rec, (np.ndarray, tuple, range)):
            rec = [int(i) for i in rec]
        out.update(t_end=self.t_end, n_out=int(self.n_out), record=rec)
        if self.method is not None:
            out["method"] = self.method_name
        if self.accuracy is not None:
            out["accuracy"] = self.accuracy
        out.update(self.options.changed())
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}

    @property
    def method_name(self) -> str:
        """The method's registered name (``"auto"``: chosen for ``accuracy`` at the run)."""
        return "auto" if self.method is None else method_name(self.method)

    def params(self) -> dict:
        """Everything that determines the result (JSON-friendly; for cache keys)."""
        return {"keys": self.keys(), "frames": list(self.frames)}

    # ---------------------------------------------------------------- run
    def run(self, progress=False):
        """Simulate the case (:func:`chainode.simulate`); frames not in ``frames`` dropped."""
        from .simulate import simulate

        opts = None if self.method is None else self.options  # (with accuracy alone: none)
        r = simulate(self.chain, self.t_end, self.method, n_out=self.n_out, options=opts,
                     record=self.record, progress=progress, accuracy=self.accuracy)
        for name in FRAMES:
            if name not in self.frames:
                a = getattr(r, name)
                setattr(r, name, np.zeros((0, a.shape[1]), a.dtype))
        return r

    def replace(self, **changes) -> Case:
        """A copy with some fields changed (validated again)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(changes)
        return Case(**d)


def load_toml(path) -> dict:
    """A TOML file as a dict; :class:`CaseError` (one line) if unreadable or invalid."""
    try:
        import tomllib
    except ImportError:  # pragma: no cover - Python 3.10
        raise CaseError("reading a TOML file needs Python 3.11 (tomllib)") from None
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise CaseError(f"config: cannot read {path!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"config: {path!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise CaseError(f"config: {path!r} is not UTF-8 text (byte {exc.start}): not a "
                        "TOML file") from None


def summary(r) -> dict:
    """The headline numbers of a result (the run command's and the sweeps' summary)."""
    n = r.chain.n
    first, last = (10, 70) if n >= 70 else (max(1, n // 8), max(2, n - n // 8))
    speed = r.wave_speed(first, last)
    return {"method": r.stats.method, "t_end": r.t_end, "depth": r.depth,
            "depth_is_lower_bound": bool(r.chain.frictional and r.depth == n),
            "dissipated_fraction": r.dissipated_fraction, "energy_residual": r.energy_residual,
            "momentum_residual": r.momentum_residual,
            "wave_speed": None if speed != speed else speed, "wave_speed_spheres": [first, last],
            "events": int(r.events.size), "steps": r.stats.steps,
            "wall_time": r.stats.wall_time, "notes": list(r.notes),
            **({"error_estimate": r.error_estimate} if r.error_estimate else {}),
            # a contact law that yields: its share of the input energy
            **({"plastic_fraction": r.plastic_work / r.chain.energy_in}
               if r.chain.contact != "hertz" else {}),
            **({"microslip_fraction": r.microslip_work / r.chain.energy_in}
               if r.chain.wall_friction != "linear_coulomb" else {})}
