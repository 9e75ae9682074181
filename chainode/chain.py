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

__all__ = ["Chain", "hertz_kn", "KnMismatchWarning", "PAPER_KN", "PAPER_MATERIALS", "PER_SPHERE",
           "FAR_ENDS", "SIDE_WALLS", "KN_MISMATCH"]

#: the paper's rounded Hertz stiffness (Table 1), N/m^1.5.  It belongs to the
#: paper's chain alone: ``Chain(kn=None)`` with exactly the paper's materials
#: uses it (so the paper's chain is reproduced exactly); any other materials,
#: and the constructors ``dimer``, ``tapered`` and ``with_striker`` (new
#: radius or material), use the Hertz formula, continuous in every parameter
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


def _scalar(value):
    """A 0-d numpy array as the scalar it holds (anything else as it is)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.item()
    return value


def _check_real(name: str, value, *, positive: bool = False, nonneg: bool = False):
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    try:
        value = float(value)
    except OverflowError:  # an int beyond any float
        raise ValueError(f"{name} must be finite, got an integer of "
                         f"{len(str(abs(int(value))))} digits") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value}")
    if nonneg and value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value}")
    return value


#: the most spheres a chain may have (n = 10^8 takes ~20 GB in its state alone)
MAX_N = 10**8
#: the constructor parameters that take a scalar or one value per sphere
PER_SPHERE = ("radius", "density", "youngs_modulus", "poisson_ratio", "mu", "normal_force")
#: what the last sphere faces: nothing, or a fixed rigid wall (Hertz sphere-on-plane)
FAR_ENDS = ("free", "wall")
#: the side walls' contact stiffness: the paper's shared Kn, or Hertz sphere-on-plane
SIDE_WALLS = ("shared_kn", "hertz")

_PLURAL = {"mass": "masses", "theta": "thetas", "wall_overlap": "wall_overlaps",
           "k_t": "k_t_spheres", "s_max": "s_max_spheres"}


def _check_n(n) -> int:
    """The sphere count as an int (numpy integers too), or the error naming ``n``."""
    n = _scalar(n)
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
        raise TypeError(f"n must be an int, got {type(n).__name__}")
    if n < 2:
        raise ValueError(f"n must be >= 2 (a striker and one walled sphere), got {n}")
    if n > MAX_N:
        raise ValueError(f"n must be at most {MAX_N:,} (the per-sphere arrays alone would "
                         f"not fit in memory beyond), got {n:,}")
    return int(n)


def _check_values(name: str, value, n: int, **kw):
    """A scalar, or a sequence of ``n`` values (returned as a tuple), each checked."""
    value = _scalar(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value, dtype=object)
        if arr.ndim != 1 or arr.size != n:
            raise ValueError(f"{name} must be a scalar or have n = {n} entries, "
                             f"got shape {np.shape(value)}")
        return tuple(_check_real(f"{name}[{i}]", v, **kw) for i, v in enumerate(arr))
    return _check_real(name, value, **kw)


def _choice(name: str, value, allowed):
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, "
                         f"got {value!r}")
    return value


def _theta(youngs_modulus, poisson_ratio):
    """Elastic constant theta = 3 (1 - nu^2) / (4 Y) (1/Pa), elementwise."""
    return 3.0 * (1.0 - np.asarray(poisson_ratio) ** 2) / (4.0 * np.asarray(youngs_modulus))


def _hertz_time(m_eff, k, v):
    """A Hertz collision's time scale ``2.943 (m_eff^2 / (k^2 v))^(1/5)`` (s).

    (Stiffness ``k``, reduced mass ``m_eff``, speed ``v``.)  This is 0.9145
    of the collision's true duration, ``2.943 d_max / v`` =
    ``3.218 (m_eff^2 / (k^2 v))^(1/5)`` with ``d_max = (5 m_eff v^2 / (4 k))^(2/5)``:
    the coefficient of ``d_max / v`` applied to the stiffness form.  It is kept as it is
    because ``max_step``, the peak samples and the Zeno window are fractions
    of it: a change would move every CVODE result in its last digits.  A
    shorter scale errs on the safe side for all three.
    """
    return 2.943 * (m_eff**2 / (k**2 * v)) ** 0.2


@dataclass(frozen=True)
class Chain:
    """A frictional granular chain struck at one end (MODEL.md), and its generalisations.

    The paper's chain is ``Chain()``.  Per-sphere parameters take a scalar
    (every sphere) or one value per sphere (index 0 is the striker, whose
    wall entries are ignored); :meth:`dimer`, :meth:`tapered` and
    :meth:`from_arrays` build the common heterogeneous chains.

    Parameters
    ----------
    n : int
        Number of spheres, striker included (sphere 1 = array index 0).
    mu : float or array of n
        Coulomb friction coefficient of the wall contacts (0: no friction).
    normal_force : float or array of n
        Normal force F_y per wall in newtons (0: no wall contact).
    v0 : float
        Striker velocity towards sphere 2, m/s.
    radius, density, youngs_modulus, poisson_ratio : float or array of n
        Geometry and material (Table 1 of the paper: quartz).
    kn : float, "hertz" or None
        Hertz stiffness of the neighbour contacts, N/m^1.5.  ``None``
        (default): from the two spheres' materials and radii,
        ``sqrt(R_eff) / (theta_1 + theta_2)``, except that the paper's
        materials give the paper's rounded :data:`PAPER_KN` = 3.3e9 (so the
        paper's chain is reproduced exactly); ``"hertz"``: always from the
        materials; a number: that value for every contact (a value more than
        :data:`KN_MISMATCH` away from the materials' is recorded in
        :attr:`notes` and warned about with :class:`KnMismatchWarning`).
    kt_ratio : float
        Mindlin shear stiffness ratio Kt / Kn (2/7 in the paper).
    precompression : float
        Static axial force F_0 (N).  The chain (spheres 2..n) starts in
        equilibrium under F_0 (overlaps from F_0, all at rest, the walls in
        stick at zero shear), F_0 pushing on sphere 2 as a constant load and
        the far-end wall holding sphere n; the striker touches sphere 2 with
        zero overlap.  Needs ``far_end="wall"``.
    far_end : {"free", "wall"}
        Free far end (the paper), or a fixed rigid wall touching sphere n
        (Hertz sphere-on-plane contact with the wall's material).
    end_gap : float
        Distance between sphere n and the far-end wall at the start (m).
    side_walls : {"shared_kn", "hertz"}
        Stiffness of the side-wall contacts: the neighbour-contact Kn of two
        copies of the sphere (the paper's shared Kn), or Hertz sphere-on-plane
        ``sqrt(R) / (theta_sphere + theta_wall)``.
    wall_youngs_modulus, wall_poisson_ratio : float
        Material of the walls (``side_walls="hertz"`` and the far-end wall);
        steel by default.
    damping : float or None
        Viscoelastic neighbour contacts (Kuwabara & Kono 1987; Brilliantov,
        Spahn, Hertzsch & Poeschel, Phys Rev E 53, 5382, 1996): the force is
        ``Kn (delta^1.5 + 1.5 A delta^0.5 d(delta)/dt)``, never tensile, with
        the dissipative constant ``A = damping`` in seconds.  None (default)
        or 0: elastic contacts.
    contact : {"hertz", "thornton"}
        The law of the neighbour contacts (a sub-model, :mod:`chainode.laws`):
        elastic Hertz (the paper), or Thornton's elastic-perfectly-plastic
        contact (J Appl Mech 64, 383, 1997), which yields at the contact
        pressure ``yield_pressure`` and unloads elastically to a permanent
        overlap; its plastic work is the ledger's ``plastic`` term.  Not with
        ``damping``.
    yield_pressure : float, array of n, or None
        Thornton's limiting contact pressure p_y (Pa), per sphere: a contact
        yields at the smaller of its two spheres'.  Only with
        ``contact="thornton"`` (which needs it).
    wall_friction : {"linear_coulomb", "mindlin_deresiewicz"}
        The law of the side-wall contacts (a sub-model, :mod:`chainode.laws`):
        the paper's linear Mindlin spring capped by Coulomb's limit, or
        Mindlin and Deresiewicz's microslip (J Appl Mech 20, 327, 1953): the
        nonlinear loading curve to full slip, Masing's branches on every
        reversal with their memory, the same initial stiffness ``k_t`` and
        Coulomb force; its work below full slip is the ledger's
        ``microslip`` term.

    Raises
    ------
    TypeError
        A parameter of the wrong type, or an unknown keyword.
    ValueError
        A parameter out of range (the message names it, and the sphere).
    """

    n: int = 80
    mu: float | tuple = 0.3
    normal_force: float | tuple = 4.0
    v0: float = 0.88
    radius: float | tuple = 9e-3
    density: float | tuple = 2200.0
    youngs_modulus: float | tuple = 72e9
    poisson_ratio: float | tuple = 0.17
    kn: float | str | None = None
    kt_ratio: float = 2.0 / 7.0
    precompression: float = 0.0
    far_end: str = "free"
    end_gap: float = 0.0
    side_walls: str = "shared_kn"
    wall_youngs_modulus: float = 210e9
    wall_poisson_ratio: float = 0.3
    damping: float | None = None
    contact: str = "hertz"
    yield_pressure: float | tuple | None = None
    wall_friction: str = "linear_coulomb"
    _derived: dict = field(init=False, repr=False, compare=False, hash=False)
    _kn_spec: object = field(init=False, repr=False, compare=False, hash=False)
    notes: tuple = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self):
        n = _check_n(self.n)
        object.__setattr__(self, "n", n)  # numpy integers too
        vals = {
            "mu": _check_values("mu", self.mu, n, nonneg=True),
            "normal_force": _check_values("normal_force", self.normal_force, n, nonneg=True),
            "v0": _check_real("v0", self.v0, positive=True),
            "radius": _check_values("radius", self.radius, n, positive=True),
            "density": _check_values("density", self.density, n, positive=True),
            "youngs_modulus": _check_values("youngs_modulus", self.youngs_modulus, n,
                                            positive=True),
            "poisson_ratio": _check_values("poisson_ratio", self.poisson_ratio, n),
            "kt_ratio": _check_real("kt_ratio", self.kt_ratio, positive=True),
            "precompression": _check_real("precompression", self.precompression, nonneg=True),
            "far_end": _choice("far_end", self.far_end, FAR_ENDS),
            "end_gap": _check_real("end_gap", self.end_gap, nonneg=True),
            "side_walls": _choice("side_walls", self.side_walls, SIDE_WALLS),
            "wall_youngs_modulus": _check_real("wall_youngs_modulus", self.wall_youngs_modulus,
                                               positive=True),
            "wall_poisson_ratio": _check_real("wall_poisson_ratio", self.wall_poisson_ratio),
        }
        if self.damping is not None:
            vals["damping"] = _check_real("damping", self.damping, nonneg=True)
        from .laws import NORMAL_LAWS
        vals["contact"] = _choice("contact", self.contact, tuple(NORMAL_LAWS))
        law = NORMAL_LAWS[vals["contact"]]
        for name, other in NORMAL_LAWS.items():  # a law's own parameters, without it
            for p in getattr(other, "PARAMETERS", ()):
                if other is not law and getattr(self, p) is not None:
                    raise ValueError(f"{p}={getattr(self, p)!r} needs contact={name!r} "
                                     f"(contact={vals['contact']!r} has no use for it)")
        vals.update(law.check_parameters(self, vals) if hasattr(law, "check_parameters") else {})
        from .laws import WALL_LAWS
        vals["wall_friction"] = _choice("wall_friction", self.wall_friction, tuple(WALL_LAWS))
        for name in ("poisson_ratio", "wall_poisson_ratio"):
            nu = vals[name]
            for i, v in enumerate(nu if isinstance(nu, tuple) else (nu,)):
                if not -1.0 < v <= 0.5:
                    where = f"{name}[{i}]" if isinstance(nu, tuple) else name
                    raise ValueError(f"{where} must be in (-1, 0.5], got {v}")
        if vals["precompression"] > 0.0 and vals["far_end"] != "wall":
            raise ValueError(f"precompression={vals['precompression']} needs far_end='wall' "
                             "(something must hold the far end of a precompressed chain)")
        if vals["end_gap"] > 0.0 and (vals["far_end"] != "wall" or vals["precompression"] > 0.0):
            raise ValueError(f"end_gap={vals['end_gap']} needs far_end='wall' and no "
                             "precompression")
        spec = self.kn
        if isinstance(spec, str):
            if spec != "hertz":
                raise ValueError(f"kn must be a number, 'hertz' or None, got {spec!r}")
        elif spec is not None:
            vals["kn"] = _check_real("kn", spec, positive=True)
            spec = vals["kn"]
        for k, v in vals.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_derived", {})
        object.__setattr__(self, "_kn_spec", spec)
        implied = self.implied_kn_contacts
        notes = ()
        if spec is None:
            kn = np.full(n - 1, PAPER_KN) if self.paper_materials else implied
        elif spec == "hertz":
            kn = implied
        else:
            kn = np.full(n - 1, spec)
            dev = spec / implied - 1.0
            worst = int(np.argmax(np.abs(dev)))
            if abs(dev[worst]) > KN_MISMATCH:
                notes = (f"kn={spec:.4g} N/m^1.5 given explicitly differs from the materials' "
                         f"{implied[worst]:.4g} (radius, youngs_modulus, poisson_ratio) by "
                         f"{dev[worst]:+.1%}: the dynamics use kn, formula (7) and "
                         "wave_speed_check the materials",)
                warnings.warn(notes[0], KnMismatchWarning, stacklevel=3)
        self._derived["kn_contacts"] = kn
        object.__setattr__(self, "kn", float(kn[0]) if np.all(kn == kn[0]) else math.nan)
        object.__setattr__(self, "notes", notes)
        self._check_derived()
        from .laws import NORMAL_LAWS
        law = NORMAL_LAWS[self.contact]
        if hasattr(law, "check_chain"):  # (what the law needs of the chain's derived values)
            law.check_chain(self)

    def _check_derived(self):
        """The quantities the integrators divide by: finite and > 0, or the error naming them.

        Absurd but finite inputs (``radius=1e-200``, ``Chain.tapered(40,
        0.02)``, a striker of 1e-300 kg) give masses, stiffnesses or contact
        scales that underflow to 0 or overflow to inf; each is refused here
        with the parameters it comes from.
        """
        with np.errstate(all="ignore"):
            checks = [
                ("the sphere masses", self.masses, "radius, density"),
                ("the inverse masses", 1.0 / self.masses, "radius, density"),
                ("the contact stiffnesses Kn", self.kn_contacts,
                 "radius, youngs_modulus, poisson_ratio, kn"),
                ("the head-on overlap scale", np.array([self.overlap_scale]),
                 "v0, radius, density (mass), youngs_modulus"),
                ("the contact time", np.array([self.contact_time]),
                 "v0, radius, density (mass), youngs_modulus"),
            ]
            if self.frictional:
                w = self.walled
                checks += [("the wall stick stiffnesses k_t", self.k_t_spheres[w],
                            "kt_ratio, normal_force, radius, youngs_modulus"),
                           ("the stick limits s_max", self.s_max_spheres[w],
                            "mu, normal_force, kt_ratio")]
        for what, arr, params in checks:
            arr = np.asarray(arr, float)
            bad = ~(np.isfinite(arr) & (arr > 0.0))
            if bad.any():
                i = int(np.argmax(bad))
                where = f" (entry {i})" if arr.size > 1 else ""
                raise ValueError(f"{params}: {what} must be finite and > 0, got "
                                 f"{float(arr[i])!r}{where}: the values are out of any "
                                 "physical range")

    # ------------------------------------------------------- constructors
    @classmethod
    def from_arrays(cls, **params) -> "Chain":
        """A chain whose per-sphere parameters are arrays; ``n`` from their length."""
        lengths = {k: len(v) for k, v in params.items()
                   if k in PER_SPHERE and isinstance(v, (list, tuple, np.ndarray))}
        if not lengths:
            raise ValueError("from_arrays needs at least one per-sphere array "
                             f"({', '.join(PER_SPHERE)})")
        if "n" not in params:
            params["n"] = max(lengths.values())
        return cls(**params)

    @classmethod
    def dimer(cls, n: int, *, radius=(9e-3, 6e-3), density=2200.0, youngs_modulus=72e9,
              poisson_ratio=0.17, **params) -> "Chain":
        """Alternating spheres of two kinds (the striker is of the first).

        Each of ``radius``, ``density``, ``youngs_modulus``, ``poisson_ratio``
        is a pair (first kind, second kind) or a scalar for both.  Kn is the
        Hertz formula's (``kn="hertz"`` unless given): continuous in every
        parameter, also where a kind has the paper's materials (the paper's
        rounded Kn belongs to ``Chain()`` alone).
        """
        n = _check_n(n)
        params.setdefault("kn", "hertz")
        arrays = {}
        for name, value in (("radius", radius), ("density", density),
                            ("youngs_modulus", youngs_modulus),
                            ("poisson_ratio", poisson_ratio)):
            if isinstance(value, (list, tuple, np.ndarray)):
                if len(value) != 2:
                    raise ValueError(f"{name} of a dimer must be a scalar or a pair, "
                                     f"got {len(value)} values")
                value = [value[i % 2] for i in range(n)]
            arrays[name] = value
        return cls(n=n, **arrays, **params)

    @classmethod
    def tapered(cls, n: int, q: float, *, radius: float = 9e-3, **params) -> "Chain":
        """A tapered chain: sphere ``i`` (striker = 0) has radius ``radius * q**i``.

        ``q < 1`` tapers forward (the spheres shrink away from the striker).
        Kn is the Hertz formula's (``kn="hertz"`` unless given), so the chain
        is continuous in ``q`` and ``radius`` through ``q = 1`` (where
        ``Chain()`` has the paper's rounded Kn, 0.48 % below the formula).
        """
        n = _check_n(n)
        params.setdefault("kn", "hertz")
        q = _check_real("q", q, positive=True)
        radius = _check_real("radius", radius, positive=True)
        return cls(n=n, radius=tuple(radius * q ** np.arange(n)), **params)

    def with_striker(self, *, mass=None, radius=None, density=None, youngs_modulus=None,
                     poisson_ratio=None, v0=None) -> "Chain":
        """The same chain struck by another striker (array index 0).

        ``mass`` sets the striker's density for its radius (the given one or
        the current); the other parameters replace the striker's own.
        """
        kw = self.as_dict()
        if v0 is not None:
            kw["v0"] = v0
        new = {"radius": radius, "density": density, "youngs_modulus": youngs_modulus,
               "poisson_ratio": poisson_ratio}
        if mass is not None:
            mass = _check_real("mass", mass, positive=True)
            r = radius if radius is not None else float(self.values("radius")[0])
            r = _check_real("radius", r, positive=True)
            new["density"] = mass / (4.0 / 3.0 * math.pi * r**3)
        for name, value in new.items():
            if value is not None:
                arr = list(self.values(name))
                arr[0] = value
                kw[name] = arr
                if kw["kn"] is None and name in PAPER_MATERIALS:  # Kn continuous in them
                    kw["kn"] = "hertz"
        return Chain(**kw)

    # ----------------------------------------------------- per sphere
    def values(self, name: str) -> np.ndarray:
        """A per-sphere parameter (:data:`PER_SPHERE`) as an array of n."""
        if name not in PER_SPHERE:
            raise ValueError(f"not a per-sphere parameter: {name!r} (one of {PER_SPHERE})")
        return np.broadcast_to(np.asarray(getattr(self, name), float), (self.n,)).copy()

    def _cached(self, key, make):
        d = self._derived
        if key not in d:
            d[key] = make()
        return d[key]

    @property
    def uniform(self) -> bool:
        """True when every per-sphere parameter is one scalar (the paper's kind of chain)."""
        return not any(isinstance(getattr(self, k), tuple) for k in PER_SPHERE)

    @property
    def paper_materials(self) -> bool:
        """True when every sphere has the paper's radius, Young's modulus and Poisson ratio."""
        return all(np.all(self.values(k) == v) for k, v in PAPER_MATERIALS.items())

    @property
    def masses(self) -> np.ndarray:
        """Sphere masses rho 4/3 pi R^3 (kg), shape (n,)."""
        return self._cached("masses", lambda: self.values("density") * 4.0 / 3.0 * math.pi
                            * self.values("radius") ** 3)

    @property
    def thetas(self) -> np.ndarray:
        """Elastic constants theta = 3 (1 - nu^2) / (4 Y) (1/Pa), shape (n,)."""
        return self._cached("thetas", lambda: _theta(self.values("youngs_modulus"),
                                                     self.values("poisson_ratio")))

    @property
    def wall_theta(self) -> float:
        """Theta of the walls' material (1/Pa)."""
        return float(_theta(self.wall_youngs_modulus, self.wall_poisson_ratio))

    @property
    def implied_kn_contacts(self) -> np.ndarray:
        """Kn of each contact from the two spheres' materials, shape (n - 1,)."""
        def make():
            r, th = self.values("radius"), self.thetas
            with np.errstate(all="ignore"):  # absurd sizes: refused by _check_derived
                r_eff = r[:-1] * r[1:] / (r[:-1] + r[1:])
                return np.sqrt(r_eff) / (th[:-1] + th[1:])
        return self._cached("implied_kn", make)

    @property
    def kn_contacts(self) -> np.ndarray:
        """Hertz stiffness Kn of each neighbour contact (N/m^1.5), shape (n - 1,)."""
        return self._derived["kn_contacts"]

    @property
    def wall_kn(self) -> np.ndarray:
        """Hertz stiffness of each sphere's side-wall contact (N/m^1.5), shape (n,)."""
        def make():
            r, th = self.values("radius"), self.thetas
            if self.side_walls == "hertz":
                return np.sqrt(r) / (th + self.wall_theta)
            spec = self._kn_spec
            if isinstance(spec, float):
                return np.full(self.n, spec)
            same = np.sqrt(r / 2.0) / (2.0 * th)  # two copies of the sphere
            if spec is None and self.paper_materials:
                return np.full(self.n, PAPER_KN)
            return same
        return self._cached("wall_kn", make)

    @property
    def walled(self) -> np.ndarray:
        """Which spheres feel wall friction (mu > 0 and F_y > 0; never the striker)."""
        def make():
            w = (self.values("mu") > 0.0) & (self.values("normal_force") > 0.0)
            w[0] = False
            return w
        return self._cached("walled", make)

    @property
    def wall_overlaps(self) -> np.ndarray:
        """Side-wall overlap delta_w with F_y = Kn_w delta_w^1.5 (m), shape (n,)."""
        return self._cached("wall_overlaps", lambda: np.where(
            self.walled, (self.values("normal_force") / self.wall_kn) ** (2.0 / 3.0), 0.0))

    @property
    def k_t_spheres(self) -> np.ndarray:
        """Stick stiffness per wall k_t = Kt delta_w^0.5 (N/m), shape (n,); 0 without friction."""
        return self._cached("k_t", lambda: self.kt_ratio * self.wall_kn
                            * np.sqrt(self.wall_overlaps))

    @property
    def s_max_spheres(self) -> np.ndarray:
        """Shear displacement at the Coulomb cap mu F_y / k_t (m), shape (n,); 0 without."""
        def make():
            k = self.k_t_spheres
            f = self.values("mu") * self.values("normal_force")
            return np.where(self.walled, f / np.where(k > 0.0, k, 1.0), 0.0)
        return self._cached("s_max", make)

    @property
    def end_kn(self) -> float:
        """Hertz stiffness of sphere n on the far-end wall (N/m^1.5); 0 for a free end."""
        if self.far_end != "wall":
            return 0.0
        return float(math.sqrt(self.values("radius")[-1]) / (self.thetas[-1] + self.wall_theta))

    @property
    def contact_radii(self) -> np.ndarray:
        """Effective radius R* = R_i R_j / (R_i + R_j) of each contact (m), shape (n - 1,)."""
        r = self.values("radius")
        return r[:-1] * r[1:] / (r[:-1] + r[1:])

    @property
    def yield_overlaps(self) -> np.ndarray:
        """Thornton's yield overlap of each contact (m; inf for Hertz), shape (n - 1,).

        ``d_y = (pi p_y / (2 E*))^2 R*`` with ``E* = 3 Kn / (4 sqrt(R*))``, the
        modulus the contact's Kn implies, and ``p_y`` the smaller of the two
        spheres' ``yield_pressure``.
        """
        from .laws import NORMAL_LAWS
        law = NORMAL_LAWS[self.contact]
        if not hasattr(law, "yield_overlaps_of"):
            return np.full(self.n - 1, np.inf)
        return law.yield_overlaps_of(self)

    def contact_state(self):
        """A new state of the contact law for a run (None: Hertz, no history)."""
        from .laws import NORMAL_LAWS
        return NORMAL_LAWS[self.contact].state_for(self)

    def wall_state(self):
        """A new memory of the wall law for a run (None: the paper's, no memory)."""
        from .laws import WALL_LAWS
        if not self.frictional:
            return None
        return WALL_LAWS[self.wall_friction].state_for(self)

    def loading_force(self, overlap) -> np.ndarray:
        """The contacts' force on their loading curve at ``overlap`` (n - 1 values, N).

        Hertz ``Kn d^1.5``; Thornton's elastic then plastic branch.  The
        largest force a contact felt is this at its largest overlap.
        """
        from .laws import NORMAL_LAWS
        d = np.clip(np.asarray(overlap, float), 0.0, None)
        return NORMAL_LAWS[self.contact].loading_force_of(self, d)

    @property
    def static_overlaps(self) -> np.ndarray:
        """Overlaps of the n - 1 contacts and the far-end wall under F_0 (m), shape (n,).

        Entry ``i < n - 1`` is contact ``i`` (0 for the striker's), entry
        ``n - 1`` the far-end wall's.
        """
        def make():
            d = np.zeros(self.n)
            f0 = self.precompression
            if f0 > 0.0:
                d[1:-1] = (f0 / self.kn_contacts[1:]) ** (2.0 / 3.0)
                d[-1] = (f0 / self.end_kn) ** (2.0 / 3.0)
            return d
        return self._cached("static_overlaps", make)

    @property
    def initial_positions(self) -> np.ndarray:
        """Displacements at the impact from the touching start positions (m), shape (n,).

        Zero without precompression; under F_0 the chain is pushed into the
        far-end wall (fixed where it touches the unloaded last sphere).
        """
        def make():
            d = self.static_overlaps
            x = np.zeros(self.n)
            if self.precompression > 0.0:
                x[-1] = d[-1]
                for i in range(self.n - 2, 0, -1):
                    x[i] = x[i + 1] + d[i]
                x[0] = x[1]
            return x
        return self._cached("x0", make)

    @property
    def centres(self) -> np.ndarray:
        """Centre positions of the touching spheres from the striker's left edge (m)."""
        r = self.values("radius")
        return r[0] + np.concatenate([[0.0], np.cumsum(r[:-1] + r[1:])])

    @property
    def static_energy(self) -> float:
        """Elastic energy stored by the precompression (J)."""
        d = self.static_overlaps
        return float(np.sum(0.4 * self.kn_contacts * d[:-1] ** 2.5)
                     + 0.4 * self.end_kn * d[-1] ** 2.5)

    # ------------------------------------------- scalars of the whole chain
    def _one(self, name: str, arr: np.ndarray) -> float:
        """The common value of a per-sphere quantity, or an error naming the array."""
        if arr.size and not np.all(arr == arr[0]):
            raise ValueError(f"{name} differs between the spheres of this chain: use "
                             f"Chain.{_PLURAL[name]}")
        return float(arr[0]) if arr.size else 0.0

    @property
    def frictional(self) -> bool:
        """True when some wall exerts friction (mu > 0 and F_y > 0 on some sphere)."""
        return bool(self.walled.any())

    @property
    def mass(self) -> float:
        """Sphere mass m = rho 4/3 pi R^3 (kg) when all are equal (else see :attr:`masses`)."""
        return self._one("mass", self.masses)

    @property
    def theta(self) -> float:
        """Elastic constant theta = 3 (1 - nu^2) / (4 Y) (1/Pa), when all are equal."""
        return self._one("theta", self.thetas)

    @property
    def wall_overlap(self) -> float:
        """Wall overlap delta_w with F_y = Kn delta_w^1.5 (m), when all walled are equal."""
        if not self.frictional:
            return float((self.values("normal_force")[1] / self.wall_kn[1]) ** (2.0 / 3.0))
        return self._one("wall_overlap", self.wall_overlaps[self.walled])

    @property
    def k_t(self) -> float:
        """Stick stiffness per wall k_t = Kt delta_w^0.5 (N/m), when all walled are equal."""
        return self.kt_ratio * self.wall_kn[1] * math.sqrt(self.wall_overlap) \
            if not self.frictional else self._one("k_t", self.k_t_spheres[self.walled])

    @property
    def s_max(self) -> float:
        """Shear displacement at the Coulomb cap, mu F_y / k_t (m), when all are equal.

        Equals ``7 mu delta_w / 2`` for ``kt_ratio = 2/7``; 0 without friction.
        """
        if not self.frictional:
            return 0.0
        return self._one("s_max", self.s_max_spheres[self.walled])

    @property
    def energy_in(self) -> float:
        """Input energy E0 = m_1 V0^2 / 2 (J): the striker's kinetic energy."""
        return 0.5 * float(self.masses[0]) * self.v0**2

    @property
    def momentum_in(self) -> float:
        """Input momentum p0 = m_1 V0 (kg m/s)."""
        return float(self.masses[0]) * self.v0

    @property
    def overlap_scale(self) -> float:
        """Peak overlap of the striker's head-on Hertz collision with sphere 2 (m).

        ``(5 m_eff v0^2 / (4 Kn))^(2/5)`` with the pair's reduced mass: the
        natural scale of the contact overlaps, used to scale absolute
        tolerances.
        """
        m = self.masses
        m_eff = m[0] * m[1] / (m[0] + m[1])
        return (5.0 * m_eff * self.v0**2 / (4.0 * self.kn_contacts[0])) ** 0.4

    @property
    def contact_time(self) -> float:
        """The shortest contact duration expected in the chain (s).

        Per contact, ``2.943 (m_eff^2 / (Kn^2 v))^(1/5)`` (0.9145 of Hertz's
        duration, see ``_hertz_time``: a safe side scale) with the
        pair's reduced mass at the fastest speed energy allows,
        ``v = v0 sqrt(m_1 / min(m_i, m_j))`` (``v0`` in a uniform chain: the
        paper's head-on collision); the far-end wall likewise; under
        precompression also half the period of the linearised contact.
        """
        def make():
            m = self.masses
            pair = np.minimum(m[:-1], m[1:])
            v = self.v0 * np.sqrt(np.maximum(m[0] / pair, 1.0))
            m_eff = m[:-1] * m[1:] / (m[:-1] + m[1:])
            times = list(_hertz_time(m_eff, self.kn_contacts, v))
            if self.far_end == "wall":
                v_end = self.v0 * math.sqrt(max(m[0] / m[-1], 1.0))
                times.append(_hertz_time(m[-1], self.end_kn, v_end))
            f0 = self.precompression
            if f0 > 0.0:
                k_lin = 1.5 * self.kn_contacts[1:] ** (2.0 / 3.0) * f0 ** (1.0 / 3.0)
                times.extend(math.pi * np.sqrt(m_eff[1:] / k_lin))
            return float(min(times))
        return self._cached("contact_time", make)

    @property
    def stick_period(self) -> float:
        """Shortest period of a sphere on its two stick springs, 2 pi sqrt(m / (2 k_t)) (s)."""
        if not self.frictional:
            return math.inf
        w = self.walled
        return float(np.min(2.0 * math.pi * np.sqrt(self.masses[w] / (2.0 * self.k_t_spheres[w]))))

    def replace(self, **changes) -> "Chain":
        """Return a copy with some parameters changed (validated again).

        A Kn derived from the materials follows changed materials; one given
        explicitly stays (and is checked against them again).
        """
        kw = self.as_dict()
        # (as_dict leaves the default laws out; they are parameters all the same)
        unknown = set(changes) - {f.name for f in fields(self) if f.init}
        if unknown:
            raise TypeError(f"unknown Chain parameter(s): {', '.join(sorted(unknown))}")
        kw.update(changes)
        return Chain(**kw)

    def as_dict(self) -> dict:
        """The constructor parameters as a plain dict (JSON-friendly); ``kn`` as given."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        d["kn"] = self._kn_spec
        if d["contact"] == "hertz":  # (the default laws: left out, so that the records of
            del d["contact"], d["yield_pressure"]  # the paper's chains read as before them)
        if d["wall_friction"] == "linear_coulomb":
            del d["wall_friction"]
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        return d
