"""The paper's studies, one command each: ``python -m chainode.study NAME``.

Each study module exposes ``DESCRIPTION`` and ``run(ctx)`` where ``ctx`` is a
:class:`Context` (runner, output root, options).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ._runner import Case, Runner

__all__ = ["STUDIES", "Context", "run_study", "Case", "Runner"]

STUDIES = ["verification", "normal_force", "friction_coefficient", "depth", "wave_law",
           "energy_balance", "accuracy", "extensions", "depth_map"]


@dataclass
class Context:
    """What a study gets: where to write, how to run cases, and the options."""

    out: str
    runner: Runner
    quick: bool = False
    method: str = "cvode"

    def options(self, rtol: float = 1e-9) -> tuple:
        """Integrator options for this context's method."""
        if self.method == "cvode":
            return (("rtol", rtol),)
        return (("dt", 2e-8),)


def _module(name):
    import importlib

    return importlib.import_module(f"chainode.study.{name}")


def describe(name: str) -> str:
    """One-line description of a study."""
    return _module(name).DESCRIPTION


def run_study(name: str, out: str = "chainode-out", *, quick: bool = False, jobs: int = 1,
              method: str = "cvode", quiet: bool = False, cache: str | None = None) -> dict:
    """Run one study (or ``"all"``) and return its summary."""
    runner = Runner(cache or os.path.join(out, ".cache"), jobs=jobs, quiet=quiet)
    ctx = Context(out=out, runner=runner, quick=quick, method=method)
    if name == "all":
        from . import index

        return index.run_all(ctx, STUDIES)
    return _module(name).run(ctx)
