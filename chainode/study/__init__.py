"""The paper's studies, one command each: ``python -m chainode.study NAME``.

Each study module exposes ``DESCRIPTION`` and ``run(ctx)`` where ``ctx`` is a
:class:`Context` (runner, output root, options).
"""

from __future__ import annotations

import os

from ._context import STUDIES, Context, study_module
from ._runner import Case, Runner

__all__ = ["STUDIES", "Context", "run_study", "Case", "Runner"]


def describe(name: str) -> str:
    """One-line description of a study."""
    return study_module(name).DESCRIPTION


def run_study(name: str, out: str = "chainode-out", *, quick: bool = False, jobs: int = 1,
              method: str = "cvode", quiet: bool = False, cache: str | None = None) -> dict:
    """Run one study (or ``"all"``) and return its summary."""
    runner = Runner(cache or os.path.join(out, ".cache"), jobs=jobs, quiet=quiet)
    ctx = Context(out=out, runner=runner, quick=quick, method=method)
    if name == "all":
        from . import index

        return index.run_all(ctx, STUDIES)
    return study_module(name).run(ctx)
