"""Wave metrics and comparisons with theory (Nesterenko's solitary wave)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["nesterenko_speed", "wave_speed_check"]


def nesterenko_speed(chain, f_max: float) -> float:
    """Solitary-wave speed of formula (7) of the paper (m/s).

    ``v_s = (6 / (5 pi rho))^(1/2) (F_m / (theta^2 R^2))^(1/6)`` with ``F_m``
    the maximum contact force and ``theta = 3 (1 - nu^2) / (4 Y)``.
    """
    if not f_max > 0.0:
        raise ValueError(f"f_max must be > 0, got {f_max}")
    return math.sqrt(6.0 / (5.0 * math.pi * chain.density)) * \
        (f_max / (chain.theta**2 * chain.radius**2)) ** (1.0 / 6.0)


def wave_speed_check(result, first: int = 10, last: int = 70) -> dict:
    """Numerical wave speed between two spheres against formula (7).

    ``F_m`` is the largest contact force between spheres ``first`` and
    ``last`` (paper numbering), the stretch over which the speed is measured.

    Returns
    -------
    dict
        ``numerical``, ``theory`` (m/s), ``f_max`` (N) and ``relative_difference``.
    """
    v_num = result.wave_speed(first, last)
    f = result.max_contact_force[first - 1:last - 1]
    f_max = float(np.max(f))
    v_th = nesterenko_speed(result.chain, f_max)
    return {"numerical": v_num, "theory": v_th, "f_max": f_max,
            "relative_difference": (v_num - v_th) / v_th}
