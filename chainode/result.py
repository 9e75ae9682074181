"""The result of a simulation, the same for every integrator."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .chain import Chain
from .physics import ENERGY_TERMS, MODE_NAMES, MOMENTUM_TERMS

__all__ = ["Result", "SolverStats", "EVENT_DTYPE", "ENERGY_TERMS", "MOMENTUM_TERMS"]

#: dtype of the event log: time, array index (striker = 0), sphere number
#: (striker = 1, the paper's numbering), mode before and after (0 stick,
#: +1 slip+, -1 slip-).
EVENT_DTYPE = np.dtype(
    [("t", "f8"), ("index", "i4"), ("sphere", "i4"), ("from_mode", "i1"), ("to_mode", "i1")]
)


@dataclass
class SolverStats:
    """Cost of a run.

    Attributes
    ----------
    method : str
        ``"cvode"`` or ``"central_difference"``.
    steps : int
        Accepted integration steps.
    rhs_evals : int
        Right-hand-side (force) evaluations.
    jac_evals : int
        Jacobian evaluations (CVODE only).
    events : int
        Mode switches.
    restarts : int
        Integrator restarts (CVODE only: at order 1, with a new history).
    wall_time : float
        Seconds spent in :func:`~chainode.simulate`.
    rebuilds : int
        Switches at which CVODE went on with its order and step, its history
        rebuilt in the new modes (``restart="rebuild"``; CVODE only).
    settings : dict
        The integrator settings used (``rtol``/``atol``/``max_step`` or ``dt``).
    error_test_failures : int
        Steps CVODE rejected by its local error test and took again smaller
        (CVODE on the capi backend only; 0 otherwise).
    root_evals : int
        Evaluations of the switching functions by CVODE: one per step, plus
        those that locate each switch (capi backend only; 0 otherwise).
    """

    method: str
    steps: int
    rhs_evals: int
    jac_evals: int
    events: int
    restarts: int
    wall_time: float
    rebuilds: int = 0
    settings: dict = field(default_factory=dict)
    error_test_failures: int = 0
    root_evals: int = 0

    def as_dict(self) -> dict:
        """Plain-dict view (JSON-friendly)."""
        d = dict(self.__dict__)
        d["settings"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                         for k, v in self.settings.items()}
        return d


@dataclass
class Result:
    """Outcome of :func:`~chainode.simulate`.

    Array conventions: index 0 is the striker (sphere 1 in the paper's
    numbering); contact ``i`` joins indices ``i`` and ``i + 1``.  Peaks and
    maxima are tracked inside the integration, not sampled on the output grid.

    Attributes
    ----------
    chain : Chain
        The simulated chain.
    t_end : float
        Final time (s).
    t : ndarray, shape (k,)
        Output times.
    x, v, s : ndarray, shape (k, len(recorded))
        Displacements, velocities and wall shear displacements at ``t`` of
        the spheres ``recorded`` (every sphere by default; see
        :mod:`chainode.recording`).
    mode : ndarray of int8, shape (k, len(recorded))
        Contact mode at ``t`` (0 stick, +1 slip+, -1 slip-; 0 for the striker).
    recorded : ndarray of int
        The sphere indices (striker = 0) of the columns of ``x``, ``v``,
        ``s``, ``mode`` (the ``record=`` option of :func:`~chainode.simulate`).
    energy : dict of ndarray
        The ledger at ``t``: ``kinetic``, ``hertz`` (neighbour contacts),
        ``end_wall`` (the far-end wall's Hertz energy), ``shear`` (side walls'
        stick springs), ``friction`` (friction work), ``damping`` (damping
        work), ``load`` (work done by the precompression load on sphere 2)
        and ``residual``, ``(sum - load - E_ref) / E0`` with ``E_ref`` the
        total at the start (E0 plus the static elastic energy).
    energy_residual : float
        Max over the run (every step, not only ``t``) of ``|residual|``.
    momentum : dict of ndarray
        The momentum ledger at ``t``: ``momentum`` (sum m v),
        ``wall_impulse`` (side walls' friction impulse), ``end_impulse``
        (far-end wall's), ``load_impulse`` (F_0 t) and ``residual``,
        ``(momentum - p0 - impulses) / p0``.
    momentum_residual : float
        Max over the run of ``|residual|`` of the momentum ledger.
    friction_work : float
        Friction work at ``t_end`` (J).
    friction_work_sphere : ndarray, shape (n,)
        Friction work per sphere at ``t_end`` (J).
    peak_velocity, peak_time : ndarray, shape (n,)
        Signed maximum over time of each sphere's velocity and when it occurs.
    max_overlap, max_overlap_time : ndarray, shape (n - 1,)
        Maximum Hertz overlap of each contact and when it occurs.
    first_slip_time : ndarray, shape (n,)
        Time each sphere first slipped (NaN if never).
    events : ndarray of EVENT_DTYPE
        The mode-switch log.
    stats : SolverStats
        Cost of the run.
    notes : list of str
        What the run wants its user to know (a recording cut short, ...).
    error_estimate : dict or None
        For a run given ``accuracy=``: the accuracy requested, what was
        chosen (``method`` and its ``rtol`` or ``dt``) and the model's error
        of the dissipated fraction there (``estimate``; how it is made:
        ``basis``, :mod:`chainode.work_precision`).
    contact_state : dict or None
        A contact law with history (``Chain(contact="thornton")``): per
        contact at ``t_end``, its ``branch`` (0 elastic, 1 plastic, 2
        unloaded), ``unload_overlap`` (the overlap its last unloading began
        at) and ``permanent_overlap`` (m).  None for Hertz.
    wall_state : dict or None
        A wall law with memory (``Chain(wall_friction="mindlin_deresiewicz")``):
        per sphere at ``t_end``, ``reversal_depth`` (reversal points held),
        ``centre`` (of the loop under way), ``partial_slip_work`` (closed
        segments, J) and ``memory_overflows``.  None for the paper's walls.
    """

    chain: Chain
    t_end: float
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    s: np.ndarray
    mode: np.ndarray
    energy: dict
    energy_residual: float
    friction_work: float
    friction_work_sphere: np.ndarray
    peak_velocity: np.ndarray
    peak_time: np.ndarray
    max_overlap: np.ndarray
    max_overlap_time: np.ndarray
    first_slip_time: np.ndarray
    events: np.ndarray
    stats: SolverStats
    notes: list = field(default_factory=list)
    error_estimate: dict | None = None
    momentum: dict = field(default_factory=dict)
    momentum_residual: float = float("nan")
    recorded: np.ndarray = None
    contact_state: dict | None = None
    wall_state: dict | None = None

    def __post_init__(self):
        if self.recorded is None:
            self.recorded = np.arange(np.shape(self.x)[1])
        self.recorded = np.asarray(self.recorded, np.int64)

    @property
    def recorded_prefix(self) -> int:
        """How many spheres from the striker on are recorded without a gap."""
        r = self.recorded
        gaps = np.flatnonzero(r != np.arange(r.size))
        return int(gaps[0]) if gaps.size else int(r.size)

    # ------------------------------------------------------------ metrics
    @property
    def dissipated_fraction(self) -> float:
        """Friction work at ``t_end`` over the input energy E0."""
        return self.friction_work / self.chain.energy_in

    @property
    def plastic_work(self) -> float:
        """Plastic work of the contacts at the last frame (J; 0 for Hertz)."""
        w = self.energy.get("plastic")
        return float(w[-1]) if w is not None and len(w) else 0.0

    @property
    def microslip_work(self) -> float:
        """Microslip work of the walls at the last frame (J; 0 for the paper's walls)."""
        w = self.energy.get("microslip")
        return float(w[-1]) if w is not None and len(w) else 0.0

    @property
    def max_contact_force(self) -> np.ndarray:
        """Maximum force of each contact: its law's loading curve at the largest overlap (N).

        Hertz: ``Kn max_overlap^1.5``; with damping, the elastic part.
        """
        return self.chain.loading_force(self.max_overlap)

    @property
    def slipped(self) -> np.ndarray:
        """Boolean per sphere: True if it ever slipped."""
        return np.isfinite(self.first_slip_time)

    @property
    def depth(self) -> int:
        """Number (striker = 1) of the farthest sphere that ever slipped; 0 if none."""
        idx = np.flatnonzero(self.slipped)
        return int(idx[-1] + 1) if idx.size else 0

    def wave_speed(self, first: int = 10, last: int = 70) -> float:
        """Wave speed between two spheres (paper numbering, striker = 1).

        The distance between their centres (``2 R (last - first)`` in a
        uniform chain) over the time between their velocity peaks;
        NaN when the wave did not reach both (no positive velocity peak).
        """
        n = self.chain.n
        if not (1 <= first < last <= n):
            raise ValueError(f"need 1 <= first < last <= n={n}, got first={first}, last={last}")
        if not (self.peak_velocity[first - 1] > 0.0 and self.peak_velocity[last - 1] > 0.0):
            return math.nan
        dt = self.peak_time[last - 1] - self.peak_time[first - 1]
        if not dt > 0.0:
            return math.nan
        c = self.chain.centres
        return float(c[last - 1] - c[first - 1]) / dt

    def event_table(self) -> list[dict]:
        """The event log as a list of dicts with readable mode names."""
        return [
            {"t": float(e["t"]), "sphere": int(e["sphere"]),
             "from": MODE_NAMES[int(e["from_mode"])], "to": MODE_NAMES[int(e["to_mode"])]}
            for e in self.events
        ]

    def to_xarray(self):
        """The result as an :class:`xarray.Dataset` (see :mod:`chainode.netcdf`)."""
        from ._dataset import to_xarray
        return to_xarray(self)

    def save(self, path) -> str:
        """Save to a NetCDF-4 file, atomically (see :mod:`chainode.netcdf`); returns the path."""
        from ._dataset import save
        return save(self, path)

    def summary(self) -> dict:
        """Headline numbers as a JSON-friendly dict.

        With a contact law that yields, its plastic work over E0 too (``plastic_fraction``).
        """
        extra = {} if self.chain.contact == "hertz" else {
            "plastic_fraction": self.plastic_work / self.chain.energy_in}
        if self.chain.wall_friction != "linear_coulomb":
            extra["microslip_fraction"] = self.microslip_work / self.chain.energy_in
        return {**extra, **{
            "method": self.stats.method,
            "t_end": self.t_end,
            "dissipated_fraction": self.dissipated_fraction,
            "energy_residual": self.energy_residual,
            "momentum_residual": self.momentum_residual,
            "depth": self.depth,
            "events": int(self.events.size),
            "max_contact_force": float(np.max(self.max_contact_force)),
            "stats": self.stats.as_dict(),
        }}


def event_log(t, index, from_mode, to_mode) -> np.ndarray:
    """Build the event log (:data:`EVENT_DTYPE`) from its columns."""
    ev = np.empty(len(t), EVENT_DTYPE)
    ev["t"] = t
    ev["index"] = index
    ev["sphere"] = np.asarray(index) + 1
    ev["from_mode"] = from_mode
    ev["to_mode"] = to_mode
    return ev


def energy_series(rows: np.ndarray) -> dict:
    """The ledger dict of :class:`Result` from rows of :func:`chainode.physics.ledger`."""
    energy = {k: rows[:, i].copy() for i, k in enumerate(ENERGY_TERMS)}
    energy["residual"] = rows[:, len(ENERGY_TERMS)].copy()
    return energy


_ARRAYS = ("t", "x", "v", "s", "mode", "recorded", "friction_work_sphere", "peak_velocity",
           "peak_time", "max_overlap", "max_overlap_time", "first_slip_time", "events")


def result_to_arrays(r: Result) -> tuple[dict, dict]:
    """Split a result into numpy arrays and JSON-friendly metadata (for caching)."""
    arrays = {k: getattr(r, k) for k in _ARRAYS}
    for k, v in r.energy.items():
        arrays[f"energy_{k}"] = v
    for k, v in r.momentum.items():
        arrays[f"momentum_{k}"] = v
    for prefix, state in (("contact_state_", r.contact_state), ("wall_state_", r.wall_state)):
        for k, v in (state or {}).items():  # (the laws' end states; None for the paper's)
            arrays[prefix + k] = v
    meta = {"chain": r.chain.as_dict(), "t_end": r.t_end, "energy_residual": r.energy_residual,
            "momentum_residual": r.momentum_residual,
            "friction_work": r.friction_work, "stats": r.stats.as_dict(), "notes": r.notes,
            "error_estimate": r.error_estimate}
    return arrays, meta


def result_from_arrays(arrays: dict, meta: dict) -> Result:
    """Inverse of :func:`result_to_arrays`."""
    energy = {k[len("energy_"):]: np.asarray(v) for k, v in arrays.items()
              if k.startswith("energy_")}
    mom = {k[len("momentum_"):]: np.asarray(v) for k, v in arrays.items()
           if k.startswith("momentum_")}
    laws = {p: {k[len(p):]: np.asarray(v) for k, v in arrays.items() if k.startswith(p)} or None
            for p in ("contact_state_", "wall_state_")}
    return Result(
        chain=Chain(**meta["chain"]), t_end=meta["t_end"], energy=energy, momentum=mom,
        momentum_residual=meta["momentum_residual"],
        energy_residual=meta["energy_residual"], friction_work=meta["friction_work"],
        stats=SolverStats(**meta["stats"]), notes=list(meta.get("notes", [])),
        error_estimate=meta.get("error_estimate"),
        contact_state=laws["contact_state_"], wall_state=laws["wall_state_"],
        **{k: np.asarray(arrays[k]) for k in _ARRAYS if k in arrays},
    )
