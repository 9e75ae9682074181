"""Regenerate paper_cases.json: python tests/data/make_paper_cases.py (about 10 s).

Reference values of the paper's chains (N = 80, 3 ms, V0 = 0.88 m/s) from CVODE at
rtol 1e-12 restarted at every switch, each cross-checked against the central
difference at dt = 2.5e-9 s (differences stored beside them).
"""

import json
import os
import subprocess

import numpy as np

import chainode as cn

CASES = [(0.3, 4.0), (0.0, 4.0), (0.7, 8.0)]
SPHERES = [2, 10, 20, 40, 70]  # paper numbering (striker = 1)


def values(r):
    slip = {str(k): (None if np.isnan(r.first_slip_time[k - 1]) else
                     float(r.first_slip_time[k - 1])) for k in SPHERES}
    return {"dissipated_fraction": r.dissipated_fraction, "depth": r.depth,
            "events": int(r.events.size), "first_slip_time": slip,
            "peak_velocity": {str(k): float(r.peak_velocity[k - 1]) for k in SPHERES},
            "wave_speed_10_70": (r.wave_speed(10, 70) if np.isfinite(r.wave_speed(10, 70))
                                 else None)}


def main():
    out = {"provenance": {
        "command": "python tests/data/make_paper_cases.py",
        "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True).stdout.strip(),
        "chainode": cn.__version__,
        "reference": "CVODE Adams, rtol 1e-12, restart='always', 31 frames",
        "cross_check": "central difference, dt = 2.5e-9 s: 'cd' entries"}, "cases": {}}
    for mu, fy in CASES:
        c = cn.Chain(n=80, mu=mu, normal_force=fy)
        ref = cn.simulate(c, 3e-3, rtol=1e-12, restart="always", n_out=31)
        cd = cn.simulate(c, 3e-3, "central_difference", dt=2.5e-9, n_out=31)
        out["cases"][f"mu={mu:g} F_y={fy:g}"] = {"chain": c.as_dict(), "t_end": 3e-3,
                                                 "cvode": values(ref), "cd": values(cd)}
    path = os.path.join(os.path.dirname(__file__), "paper_cases.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
        fh.write("\n")


if __name__ == "__main__":
    main()
