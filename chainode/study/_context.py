"""What a study gets (:class:`Context`), the list of studies, and a study's module by name.

A module of its own so that the study that runs all the others
(:mod:`chainode.study.index`) and the package's ``__init__`` both import
from here, not from each other.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from ..registry import integrator_class
from ._runner import Runner

__all__ = ["STUDIES", "Context", "study_module"]

STUDIES = ["verification", "normal_force", "friction_coefficient", "depth", "wave_law",
           "energy_balance", "accuracy", "extensions", "depth_map", "contact_laws"]


@dataclass
class Context:
    """What a study gets: where to write, how to run cases, and the options."""

    out: str
    runner: Runner
    quick: bool = False
    method: str = "cvode"

    def options(self, rtol: float = 1e-9) -> dict:
        """Options for this context's method: ``rtol`` where it sets the accuracy.

        A method of another accuracy option (the central difference's ``dt``)
        runs at that option's default (the paper's step), named here so that
        the reports say it.
        """
        cls = integrator_class(self.method)
        knob = cls.accuracy_option
        if knob == "rtol":
            return {"rtol": rtol}
        return {knob: next(f.default for f in cls.Options.FIELDS if f.name == knob)}


def study_module(name):
    """The module of the study ``name`` (``DESCRIPTION`` and ``run(ctx)``)."""
    return importlib.import_module(f"chainode.study.{name}")
