"""The chain description: geometry, materials, loading and derived constants.

Everything here follows ``MODEL.md`` (Wang et al. 2024, Sci Sin-Phys Mech Astron
54: 254616).  A :class:`Chain` is immutable and validated on construction; the
integrators read only its derived constants (:attr:`Chain.mass`,
:attr:`Chain.k_t`, :attr:`Chain.s_max`, ...).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass, field, fields

import numpy as np

__all__ = ["Chain", "hertz_kn", "KnMismatchWarning", "PAPER_KN", "PAPER_MATERIALS",
           "KN_MISMATCH"]

#: the paper's rounded Hertz stiffness (Table 1), N/m^1.5
PAPER_KN = 3.3e9
#: the materials of Table 1 that Kn depends on: with exactly these, the
#: default ``kn=None`` is PAPER_KN (the formula gives 3.3158e9, 0.48 % more)
PAPER_MATERIALS = {"radius": 9e-3, "youngs_modulus": 72e9, "poisson_ratio": 0.17}
#: a Kn given explicitly that differs from the materials' by more than this
#: (relative) is recorded in ``Chain.notes`` and warned about; the paper's
#: own rounding is 0.48 %
KN_MISMATCH = 0.01


class KnMismatchWarning(UserWarning):
    """An explicit Kn contradicts the materials (the dynamics use Kn, formula (7) the materials)."""


def hertz_kn(radius: float, youngs_modulus: float, poisson_ratio: float) -> float:
    """Hertz stiffness of two identical spheres.

    Parameters
    ----------
    radius : float
        Sphere radius R in metres.
    youngs_modulus : float
        Young's modulus Y in pascals.
    poisson_ratio : float
        Poisson ratio nu.

    Returns
    -------
    float
        ``Kn = sqrt(R_eff) / (theta_1 + theta_2)`` in N/m^1.5, with
        ``theta = 3 (1 - nu^2) / (4 Y)`` and ``R_eff = R / 2``.
    """
    theta = 3.0 * (1.0 - poisson_ratio**2) / (4.0 * youngs_modulus)
    return math.sqrt(radius / 2.0) / (2.0 * theta)


def _check_real(name: str, value, *, positive: bool = False, nonneg: bool = False):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value}")
    if nonneg and value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value}")
    return value


@dataclass(frozen=True)
class Chain:
    """A frictional granular chain struck at one end (MODEL.md).

    Parameters
    ----------
    n : int
        Number of spheres, striker included (sphere 1 = array index 0).
    mu : float
        Coulomb friction coefficient of the wall contacts. ``mu=0`` is the
        frictionless chain.
    normal_force : float
        Normal force F_y per wall in newtons on every sphere 2..n.
        ``normal_force=0`` is the frictionless chain.
    v0 : float
        Striker velocity towards sphere 2, m/s.
    radius, density, youngs_modulus, poisson_ratio : float
        Geometry and material (Table 1 of the paper: quartz).
    kn : float, "hertz" or None
        Hertz stiffness Kn in N/m^1.5.  ``None`` (default): from the materials,
        except that the paper's materials give the paper's rounded
        :data:`PAPER_KN` = 3.3e9 (so the paper's chain is reproduced exactly);
        ``"hertz"``: always from the materials (3.3158e9 for the paper's);
        a number: that value (a value more than :data:`KN_MISMATCH` away from
        the materials' is recorded in :attr:`notes` and warned about with
        :class:`KnMismatchWarning`, since formula (7) uses the materials).
    kt_ratio : float
        Mindlin shear stiffness ratio Kt / Kn (2/7 in the paper).

    Raises
    ------
    TypeError
        A parameter of the wrong type, or an unknown keyword.
    ValueError
        A parameter out of range (the message names it).
    """

    n: int = 80
    mu: float = 0.3
    normal_force: float = 4.0
    v0: float = 0.88
    radius: float = 9e-3
    density: float = 2200.0
    youngs_modulus: float = 72e9
    poisson_ratio: float = 0.17
    kn: float | str | None = None
    kt_ratio: float = 2.0 / 7.0
    _derived: dict = field(init=False, repr=False, compare=False, hash=False)
    _kn_spec: object = field(init=False, repr=False, compare=False, hash=False)
    notes: tuple = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self):
        if isinstance(self.n, (bool, np.bool_)) or not isinstance(self.n, numbers.Integral):
            raise TypeError(f"n must be an int, got {type(self.n).__name__}")
        object.__setattr__(self, "n", int(self.n))  # numpy integers too
        if self.n < 2:
            raise ValueError(f"n must be >= 2 (a striker and one walled sphere), got {self.n}")
        vals = {
            "mu": _check_real("mu", self.mu, nonneg=True),
            "normal_force": _check_real("normal_force", self.normal_force, nonneg=True),
            "v0": _check_real("v0", self.v0, positive=True),
            "radius": _check_real("radius", self.radius, positive=True),
            "density": _check_real("density", self.density, positive=True),
            "youngs_modulus": _check_real("youngs_modulus", self.youngs_modulus, positive=True),
            "poisson_ratio": _check_real("poisson_ratio", self.poisson_ratio),
            "kt_ratio": _check_real("kt_ratio", self.kt_ratio, positive=True),
        }
        if not -1.0 < vals["poisson_ratio"] <= 0.5:
            raise ValueError(f"poisson_ratio must be in (-1, 0.5], got {vals['poisson_ratio']}")
        spec = self.kn
        if isinstance(spec, str):
            if spec != "hertz":
                raise ValueError(f"kn must be a number, 'hertz' or None, got {spec!r}")
        elif spec is not None:
            vals["kn"] = _check_real("kn", spec, positive=True)
            spec = vals["kn"]
        for k, v in vals.items():
            object.__setattr__(self, k, v)
        implied = hertz_kn(self.radius, self.youngs_modulus, self.poisson_ratio)
        notes = ()
        if spec is None:
            paper = all(getattr(self, k) == v for k, v in PAPER_MATERIALS.items())
            object.__setattr__(self, "kn", PAPER_KN if paper else implied)
        elif spec == "hertz":
            object.__setattr__(self, "kn", implied)
        elif abs(spec / implied - 1.0) > KN_MISMATCH:
            notes = (f"kn={spec:.4g} N/m^1.5 given explicitly differs from the materials' "
                     f"{implied:.4g} (radius, youngs_modulus, poisson_ratio) by "
                     f"{spec / implied - 1.0:+.1%}: the dynamics use kn, formula (7) and "
                     "wave_speed_check the materials",)
            warnings.warn(notes[0], KnMismatchWarning, stacklevel=3)
        object.__setattr__(self, "_kn_spec", spec)
        object.__setattr__(self, "notes", notes)
        object.__setattr__(self, "_derived", {})

    # ----------------------------------------------------------- derived
    @property
    def frictional(self) -> bool:
        """True when the walls exert friction (mu > 0 and F_y > 0)."""
        return self.mu > 0.0 and self.normal_force > 0.0

    @property
    def mass(self) -> float:
        """Sphere mass m = rho 4/3 pi R^3 (kg)."""
        return self.density * 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def theta(self) -> float:
        """Elastic constant theta = 3 (1 - nu^2) / (4 Y) (1/Pa)."""
        return 3.0 * (1.0 - self.poisson_ratio**2) / (4.0 * self.youngs_modulus)

    @property
    def wall_overlap(self) -> float:
        """Wall overlap delta_w with F_y = Kn delta_w^1.5 (m)."""
        return (self.normal_force / self.kn) ** (2.0 / 3.0)

    @property
    def k_t(self) -> float:
        """Stick stiffness per wall k_t = Kt delta_w^0.5 (N/m)."""
        return self.kt_ratio * self.kn * math.sqrt(self.wall_overlap)

    @property
    def s_max(self) -> float:
        """Shear displacement at the Coulomb cap, mu F_y / k_t (m).

        Equals ``7 mu delta_w / 2`` for ``kt_ratio = 2/7``.
        """
        if not self.frictional:
            return 0.0
        return self.mu * self.normal_force / self.k_t

    @property
    def energy_in(self) -> float:
        """Input energy E0 = m V0^2 / 2 (J)."""
        return 0.5 * self.mass * self.v0**2

    @property
    def overlap_scale(self) -> float:
        """Peak overlap of a head-on Hertz collision at v0 (m).

        ``(5 m_eff v0^2 / (4 Kn))^(2/5)`` with ``m_eff = m/2``: the natural
        scale of the contact overlaps, used to scale absolute tolerances.
        """
        m_eff = 0.5 * self.mass
        return (5.0 * m_eff * self.v0**2 / (4.0 * self.kn)) ** 0.4

    @property
    def contact_time(self) -> float:
        """Duration of a head-on Hertz collision at v0 (s), 2.94 (m_eff^2/(Kn^2 v0))^(1/5)."""
        m_eff = 0.5 * self.mass
        return 2.943 * (m_eff**2 / (self.kn**2 * self.v0)) ** 0.2

    @property
    def stick_period(self) -> float:
        """Period of a sphere on its two stick springs, 2 pi sqrt(m / (2 k_t)) (s)."""
        if not self.frictional:
            return math.inf
        return 2.0 * math.pi * math.sqrt(self.mass / (2.0 * self.k_t))

    def replace(self, **changes) -> "Chain":
        """Return a copy with some parameters changed (validated again).

        A Kn derived from the materials follows changed materials; one given
        explicitly stays (and is checked against them again).
        """
        kw = self.as_dict()
        unknown = set(changes) - set(kw)
        if unknown:
            raise TypeError(f"unknown Chain parameter(s): {', '.join(sorted(unknown))}")
        kw.update(changes)
        return Chain(**kw)

    def as_dict(self) -> dict:
        """The constructor parameters as a plain dict (JSON-friendly); ``kn`` as given."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        d["kn"] = self._kn_spec
        return d
