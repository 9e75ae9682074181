"""Wave metrics and comparisons with theory (Nesterenko's solitary wave)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["nesterenko_speed", "wave_speed_check", "main_wave", "local_wave_speed",
           "wave_energy_track", "leading_pulse", "power_law_fit"]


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


def main_wave(result, floor: float = 1e-3) -> dict:
    """Where the main (first) solitary wave goes and where it dies.

    The main wave's peak at sphere ``i`` is taken as the sphere's velocity
    peak (exact, from the integration) while peak times keep increasing along
    the chain.  It counts as gone at the first sphere where (1) its peak
    velocity falls below ``floor * v0`` (the amplitude criterion of the paper)
    or (2) the peak times stop increasing, i.e. a later wave overtakes it as
    the sphere's largest motion (the second wave catching up).  When frames
    are recorded the reach also ends where :func:`leading_pulse` says so.

    Returns
    -------
    dict
        ``reached`` (bool per sphere), ``depth`` (paper numbering of the last
        sphere reached) and ``reason`` ("amplitude", "overtaken" or "end").
    """
    v = result.peak_velocity
    t = result.peak_time
    n = v.size
    floor_v = floor * result.chain.v0
    reached = np.zeros(n, bool)
    reached[0] = True
    reason = "end"
    for i in range(1, n):
        if v[i] < floor_v:
            reason = "amplitude"
            break
        if t[i] <= t[i - 1]:
            reason = "overtaken"
            break
        reached[i] = True
    reach = int(np.flatnonzero(reached)[-1] + 1)
    if result.v.shape[0] > 2 and result.recorded_prefix >= min(n, reach + 1):
        # frames recorded (every sphere the peaks reached, and the next):
        # stop where the leading pulse dies or is caught up
        lp = leading_pulse(result, floor)
        if lp["depth"] < n and lp["depth"] < int(np.flatnonzero(reached)[-1] + 1):
            reached[lp["depth"]:] = False
            reason = lp["reason"]
    depth = int(np.flatnonzero(reached)[-1] + 1)
    return {"reached": reached, "depth": depth, "reason": reason}


def local_wave_speed(result, span: int = 2):
    """Local wave speed along the reach of the main wave.

    ``2 R (2 span) / (t_peak[i + span] - t_peak[i - span])`` (centred).

    Returns
    -------
    (ndarray, ndarray)
        Sphere numbers and speeds (m/s).
    """
    mw = main_wave(result)
    idx = np.flatnonzero(mw["reached"])
    idx = idx[idx >= 1]  # the striker's peak is at t = 0
    if idx.size < 2 * span + 1:
        return np.array([]), np.array([])
    t = result.peak_time
    i = idx[span:-span]
    dt = t[i + span] - t[i - span]
    ok = dt > 0
    return (i[ok] + 1).astype(float), 2.0 * result.chain.radius * 2 * span / dt[ok]


def wave_energy_track(result, half_width: int = 4):
    """Energy of the main wave against its position, from the recorded frames.

    At each output time the wave sits at the sphere of largest velocity
    (striker excluded); its energy is the kinetic and Hertz energy of the
    spheres and contacts within ``half_width`` of it.  Frames are kept while
    the position advances.

    Returns
    -------
    (ndarray, ndarray, ndarray)
        Times, positions (sphere number) and energies (J).
    """
    c = result.chain
    m = c.mass
    ts, ps, es = [], [], []
    last = 0
    for k in range(result.t.size):
        v = result.v[k]
        i = int(np.argmax(v[1:])) + 1
        if v[i] <= 0.0 or i < last:
            continue
        lo, hi = max(1, i - half_width), min(v.size, i + half_width + 1)
        ke = 0.5 * m * np.sum(v[lo:hi] ** 2)
        x = result.x[k]
        d = np.clip(x[lo - 1:hi - 1] - x[lo:hi], 0.0, None)
        he = 0.4 * c.kn * np.sum(d**2.5)
        ts.append(result.t[k])
        ps.append(i + 1)
        es.append(ke + he)
        last = i
    return np.array(ts), np.array(ps), np.array(es)


def leading_pulse(result, floor: float = 1e-3) -> dict:
    """The leading (main) pulse at every recorded sphere, from the frames.

    For each sphere the first local maximum of velocity above ``floor * v0``
    is the main wave's peak; the largest later crest (a local maximum, or
    the last frame), after the velocity has fallen below half of that peak,
    is the following wave's.  Times and
    amplitudes are those of the frames (use a dense ``t_eval``).

    The main wave is alive at a sphere while (1) its peak is above the floor
    (the paper's amplitude criterion) and (2) no later wave is at least as
    large there (the second wave has caught up with it); see
    :func:`pulse_depth` for other readings of (2).

    The spheres walked are those recorded (``result.recorded``): with a
    stride the depth is found to within the stride.

    Returns
    -------
    dict
        ``amplitude``, ``time``, ``second_amplitude``, ``second_time``,
        ``width`` (the leading pulse's full width at half its peak) (arrays
        over the chain, NaN where absent or not recorded), ``spheres`` (the
        indices walked), ``depth`` (last sphere, paper numbering, where the
        main wave is alive) and ``reason`` ("amplitude", "caught up" or
        "alive at t_end": still travelling when the run ended).
    """
    v = result.v
    n = result.chain.n
    t = result.t
    fl = floor * result.chain.v0
    amp, tim, amp2, tim2, width = (np.full(n, np.nan) for _ in range(5))
    cols = [(j, int(i)) for j, i in enumerate(result.recorded) if i >= 1]
    for j, i in cols:
        vi = v[:, j]
        above = np.flatnonzero((vi[1:-1] >= fl) & (vi[1:-1] >= vi[:-2]) & (vi[1:-1] >= vi[2:]))
        if not above.size:
            continue
        k = above[0] + 1
        amp[i] = vi[k]
        tim[i] = t[k]
        half = 0.5 * vi[k]
        after = np.flatnonzero(vi[k:] < half)
        before = np.flatnonzero(vi[:k] < half)
        if after.size and before.size:
            width[i] = t[k + after[0]] - t[before[-1]]
        if after.size:  # the largest later crest: a local maximum, or the last frame
            rest = vi[k + after[0]:]
            crest = np.flatnonzero((rest[1:-1] >= rest[:-2]) & (rest[1:-1] >= rest[2:])) + 1
            crest = np.append(crest, rest.size - 1)
            m = int(crest[np.argmax(rest[crest])])
            amp2[i] = rest[m]
            tim2[i] = t[k + after[0] + m]
    spheres = np.array([i for _, i in cols], dtype=np.int64)
    depth, reason = pulse_depth(amp, amp2, tim, t[0], t[-1], spheres=spheres)
    return {"amplitude": amp, "time": tim, "second_amplitude": amp2, "second_time": tim2,
            "width": width, "spheres": spheres, "depth": depth, "reason": reason}


def pulse_depth(amp, amp2, tim, t_first: float, t_last: float, dominance: float | None = 1.0,
                spheres=None):
    """Where the leading pulse ends, under one reading of the paper's criterion (2).

    ``amp``, ``amp2``, ``tim``: the leading pulse's amplitude, the largest
    later one and the leading peak's time per sphere (:func:`leading_pulse`);
    ``t_first``, ``t_last``: the recorded time span; ``spheres``: the
    indices to walk, in order (default every sphere after the striker).  The
    pulse is alive at a sphere while its peak is above the floor (NaN below
    it) and, unless ``dominance`` is None (the floor alone), no later wave
    there reaches ``dominance`` times it (1: "the leading pulse is no longer
    the largest motion at the sphere").

    Returns
    -------
    (int, str)
        The last sphere where it is alive (paper numbering) and why it ends
        ("amplitude", "caught up", or "alive at t_end").
    """
    walk = range(1, len(amp)) if spheres is None else spheres
    depth, reason, prev = 1, "alive at t_end", 0
    for i in walk:
        if not np.isfinite(amp[i]):
            # no pulse above the floor: it decayed below it, unless it had not
            # arrived yet (the previous sphere peaked in the last 5 % of the run)
            late = prev > 0 and tim[prev] > t_first + 0.95 * (t_last - t_first)
            reason = "alive at t_end" if late else "amplitude"
            break
        if dominance is not None and np.isfinite(amp2[i]) and amp2[i] >= dominance * amp[i]:
            reason = "caught up"
            break
        depth, prev = int(i) + 1, int(i)
    return depth, reason


def power_law_fit(x, y) -> dict:
    """Least-squares fit of ``y = a x^b`` in log space, with the standard error of ``b``."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = (x > 0) & (y > 0)
    lx, ly = np.log(x[ok]), np.log(y[ok])
    if lx.size < 3:
        return {"exponent": math.nan, "exponent_stderr": math.nan, "prefactor": math.nan,
                "points": int(lx.size)}
    A = np.vstack([lx, np.ones_like(lx)]).T
    coef, res, *_ = np.linalg.lstsq(A, ly, rcond=None)
    resid = ly - A @ coef
    dof = lx.size - 2
    s2 = float(resid @ resid) / dof if dof > 0 else math.nan
    cov = s2 * np.linalg.inv(A.T @ A)
    return {"exponent": float(coef[0]), "exponent_stderr": float(math.sqrt(cov[0, 0])),
            "prefactor": float(math.exp(coef[1])), "points": int(lx.size),
            "r2": float(1 - resid @ resid / np.sum((ly - ly.mean()) ** 2))}
