"""Figures of the studies (matplotlib, non-interactive)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .analysis import local_wave_speed, main_wave  # noqa: E402

__all__ = ["spacetime", "along_chain", "energy_shares", "new_figure", "plt"]

plt.rcParams.update({"figure.dpi": 110, "savefig.dpi": 150, "font.size": 9,
                     "axes.grid": True, "grid.alpha": 0.3})


def new_figure(nrows=1, ncols=1, width=6.4, height=4.0, **kw):
    """A figure with a grid of axes."""
    return plt.subplots(nrows, ncols, figsize=(width, height), constrained_layout=True, **kw)


def spacetime(ax, result, title="", vmax=None):
    """Space-time map of particle velocity (sphere number against time)."""
    t = result.t * 1e3
    v = result.v
    k = result.recorded + 1  # sphere numbers of the columns (record= may keep a subset)
    if k.size == 0:
        ax.text(0.5, 0.5, "no trajectories recorded (record='none')", ha="center",
                transform=ax.transAxes)
        return None
    if not vmax:
        vmax = (float(np.max(np.abs(v[:, 1:]))) if k.size > 1 else 0.0) or 1.0
    step = np.diff(k)
    if step.size == 0 or np.all(step == step[0]):  # evenly spaced: pixels
        h = 0.5 * (step[0] if step.size else 1)
        im = ax.imshow(v, aspect="auto", origin="lower", cmap="viridis", vmin=0.0, vmax=vmax,
                       extent=(k[0] - h, k[-1] + h, t[0], t[-1]), interpolation="nearest")
    else:  # a subset: cells around the recorded spheres
        im = ax.pcolormesh(k, t, v, cmap="viridis", vmin=0.0, vmax=vmax, shading="nearest")
    ax.set_xlabel("sphere number")
    ax.set_ylabel("time (ms)")
    ax.grid(False)
    if title:
        ax.set_title(title)
    return im


def along_chain(axes, results, labels):
    """The paper's Fig. 5/7 panels: trajectory, peak velocity, local speed, max force."""
    a, b, c, d = axes
    for r, lab in zip(results, labels):
        mw = main_wave(r)
        k = np.arange(1, r.chain.n + 1)
        sel = mw["reached"]
        a.plot(r.peak_time[sel] * 1e3, k[sel], label=lab)
        b.semilogy(k[sel], r.peak_velocity[sel], label=lab)
        ks, vs = local_wave_speed(r)
        c.plot(ks, vs, label=lab)
        f = r.max_contact_force
        kc = np.arange(1, r.chain.n) + 0.5
        d.semilogy(kc[sel[1:]], f[sel[1:]], label=lab)
    a.set_xlabel("time of peak (ms)")
    a.set_ylabel("sphere number")
    a.set_title("(a) wave trajectory")
    b.set_xlabel("sphere number")
    b.set_ylabel("peak velocity (m/s)")
    b.set_title("(b) peak particle velocity")
    c.set_xlabel("sphere number")
    c.set_ylabel("wave speed (m/s)")
    c.set_title("(c) local wave speed")
    d.set_xlabel("contact (between spheres)")
    d.set_ylabel("max contact force (N)")
    d.set_title("(d) maximum contact force")
    for ax in axes:
        ax.legend(fontsize=7)


def energy_shares(ax, result):
    """Shares of the input energy against time, and the ledger residual."""
    e0 = result.chain.energy_in
    t = result.t * 1e3
    en = result.energy
    terms = [("kinetic", "kinetic"), ("hertz", "Hertz elastic"),
             ("shear", "wall-shear elastic"), ("friction", "friction work")]
    # the contact laws' own dissipation, where a run has it (the paper's laws: none)
    terms += [(k, lab) for k, lab in (("microslip", "microslip work"),
                                      ("plastic", "plastic work"))
              if k in en and np.any(en[k] != 0.0)]
    ax.stackplot(t, *(en[k] / e0 for k, _ in terms), labels=[lab for _, lab in terms],
                 alpha=0.85)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("share of input energy")
    ax.set_ylim(0, 1.05)
    ax.legend(loc="center right", fontsize=7)
