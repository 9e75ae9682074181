"""chainode's version, and the versions a result or a study records.

A module of its own (no imports from the package): every module that writes
the version reads it from here, not from the package's ``__init__``.
"""

from __future__ import annotations

import os
import platform

__all__ = ["__version__", "versions"]

__version__ = "0.7.0"


def versions() -> dict:
    """Versions of chainode and its dependencies, and the machine."""
    out = {"chainode": __version__}
    for mod in ("numpy", "scipy", "sksundae", "numba", "matplotlib"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", "?")
        except Exception:  # pragma: no cover - a broken installation
            out[mod] = None
    out["python"] = platform.python_version()
    out["machine"] = f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores"
    return out
