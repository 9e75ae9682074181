"""chainode: impact in frictional granular chains.

A row of Hertzian spheres between two walls with Coulomb/Mindlin friction,
struck at one end (Wang et al., Sci Sin-Phys Mech Astron 54: 254616, 2024).
The chain is a hybrid ODE (stick / slip+ / slip- per sphere) integrated by
SUNDIALS CVODE with exact switch times, with the paper's fixed-step
central-difference scheme as a reference.
"""

from ._version import __version__
from .analysis import nesterenko_speed, wave_speed_check
from .case import Case
from .central import CentralDifferenceIntegrator, stability_limit
from .chain import FAR_ENDS, PAPER_KN, PER_SPHERE, SIDE_WALLS, Chain, KnMismatchWarning, hertz_kn
from .compare import compare, errors, fit_order, reference
from .cvode import CvodeIntegrator, default_atol
from .integrators import (
    ChatteringError,
    IntegrationError,
    Integrator,
    LargeResultWarning,
    LongRunWarning,
    SimulationInterrupted,
)
from .netcdf import ResultFileError, load
from .options import CentralDifferenceOptions, CvodeOptions
from .recording import RECORD_CHOICES
from .result import ENERGY_TERMS, EVENT_DTYPE, MOMENTUM_TERMS, Result, SolverStats
from .scipy_ivp import ScipyIntegrator, ScipyOptions
from .simulate import METHODS, simulate
from .sweep import Plan, SweepResult, sweep, sweep_grid

__all__ = [
    "Chain", "Case", "hertz_kn", "KnMismatchWarning", "PAPER_KN", "simulate", "stability_limit",
    "METHODS", "Result", "SolverStats",
    "EVENT_DTYPE", "ChatteringError", "IntegrationError", "default_atol", "nesterenko_speed",
    "wave_speed_check", "compare", "errors", "reference", "fit_order", "CvodeOptions",
    "CentralDifferenceOptions", "ScipyOptions", "Integrator", "CvodeIntegrator",
    "ScipyIntegrator",
    "CentralDifferenceIntegrator", "SimulationInterrupted", "LongRunWarning", "LargeResultWarning",
    "load",
    "ResultFileError", "PER_SPHERE", "FAR_ENDS", "SIDE_WALLS", "ENERGY_TERMS", "MOMENTUM_TERMS",
    "RECORD_CHOICES", "sweep", "sweep_grid", "Plan", "SweepResult", "__version__",
]
