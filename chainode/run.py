"""Command line: ``python -m chainode run [CASE.toml] [--n 80 --mu 0.3 ... --rtol 1e-10]``.

One chain from flags or a TOML file (flat keys named as in Python: ``n``,
``mu``, ``normal_force``, ``t_end``, ``method``, ``rtol``, ...; flags
override the file; unknown keys are rejected by name).  Every ``Chain``
parameter and every field of the chosen integrator's option record is a key
(``--normal-force`` is ``normal_force``).  Prints a short summary (or JSON
with ``--json``), saves the result with ``--save out.nc`` and figures with
``--plot DIR``.  Exit status: 0 done; 2 bad usage or input (one line on
stderr); 1 the integration failed (one line naming time, sphere and mode;
the partial result saved if ``--save`` was given).  A progress bar on
stderr when it is a terminal (``--quiet``: none).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from .case import ALL_KEYS, Case, CaseError, load_toml, summary

__all__ = ["main"]


class UsageError(Exception):
    """Bad usage or input: one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _value(text: str):
    """A flag's value as TOML would read it: int, float, true/false, none, string or list.

    A list is ``[0.009, 0.006]`` or ``0.009,0.006`` (one value per sphere).
    """
    if "," in text or text.strip().startswith("["):
        items = text.strip().strip("[]").split(",")
        return [_value(item) for item in items if item.strip()]
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def _parser():
    p = _Parser(prog="python -m chainode run", description=__doc__.splitlines()[0])
    p.add_argument("config", nargs="?", help="a TOML file of flat keys (flags override it)")
    for key in ALL_KEYS:
        p.add_argument("--" + key.replace("_", "-"), dest=key, type=_value,
                       default=argparse.SUPPRESS, metavar="VALUE")
    p.add_argument("--save", help="write the result (NetCDF-4) to this path")
    p.add_argument("--plot", help="write figures (PNG) into this directory")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (there is none when stderr is not a terminal)")
    return p


def _read_toml(path):
    try:
        data = load_toml(path)
    except CaseError as exc:
        raise UsageError(str(exc)) from None
    nested = [k for k, v in data.items() if isinstance(v, dict)]
    if nested:
        raise UsageError(f"config: keys must be flat, got table(s) {', '.join(nested)}")
    return data


def _print(s, as_json):
    if as_json:
        print(json.dumps(s))
        return
    ws = "-" if s["wave_speed"] is None else f"{s['wave_speed']:.1f} m/s"
    depth = (f">= {s['depth']} (the slip front reached the far end)"
             if s.get("depth_is_lower_bound") else f"{s['depth']}")
    plastic = (f", plastic fraction {s['plastic_fraction']:.6f}" if "plastic_fraction" in s
               else "")  # (a contact law that yields)
    if "microslip_fraction" in s:  # (a wall law with microslip)
        plastic += f", microslip fraction {s['microslip_fraction']:.6f}"
    print(f"{s['method']} to t = {s['t_end']:.4g} s: depth {depth}, dissipated fraction "
          f"{s['dissipated_fraction']:.6f}{plastic}, energy residual {s['energy_residual']:.2e}, "
          f"momentum residual {s['momentum_residual']:.2e}, "
          f"wave speed {ws} (spheres {s['wave_speed_spheres'][0]}-{s['wave_speed_spheres'][1]}),"
          f" {s['events']} switches, {s['steps']} steps, {s['wall_time']:.2f} s")
    est = s.get("error_estimate")
    if est:
        setting = "rtol" if "rtol" in est else "dt"
        print(f"accuracy {est['requested']:.1e} asked: {est['method']} at {setting} "
              f"{est[setting]:.3g}, estimated error of the dissipated fraction "
              f"{est['estimate']:.1e} ({est['runs']} run{'s' if est['runs'] > 1 else ''})")


def plot(r, folder) -> list:
    """Space-time velocity map, peaks and forces along the chain, energy ledger: PNG files."""
    from . import plotting

    os.makedirs(folder, exist_ok=True)
    out = []
    fig, ax = plotting.new_figure()
    im = plotting.spacetime(ax, r, "particle velocity")
    if im is not None:  # (none with record="none")
        fig.colorbar(im, ax=ax, label="velocity (m/s)")
    out.append(os.path.join(folder, "spacetime_velocity.png"))
    fig.savefig(out[-1], dpi=120)
    fig, axes = plotting.new_figure(2, 2, 9.0, 6.5)
    plotting.along_chain(axes.ravel(), [r], [r.stats.method])
    out.append(os.path.join(folder, "along_chain.png"))
    fig.savefig(out[-1], dpi=120)
    fig, ax = plotting.new_figure()
    plotting.energy_shares(ax, r)
    out.append(os.path.join(folder, "energy_ledger.png"))
    fig.savefig(out[-1], dpi=120)
    plotting.plt.close("all")
    return out


def check_output_file(path, name: str = "save") -> None:
    """A file path that a run can write at its end: checked before the run (UsageError)."""
    full = os.path.abspath(path)
    folder = os.path.dirname(full)
    if os.path.isdir(full):
        raise UsageError(f"{name}: {path!r} is a directory, not a file name")
    if not os.path.isdir(folder):
        raise UsageError(f"{name}: the directory of {path!r} does not exist")
    if os.path.exists(full) and not os.access(full, os.W_OK):
        raise UsageError(f"{name}: {path!r} exists and is not writable")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{name}: the directory of {path!r} is not writable")


def check_output_folder(path, name: str = "plot") -> None:
    """A directory that a run can write into at its end: checked before the run."""
    full = os.path.abspath(path)
    if os.path.exists(full) and not os.path.isdir(full):
        raise UsageError(f"{name}: {path!r} is a file, not a directory")
    probe = full
    while not os.path.exists(probe):  # the nearest existing ancestor must be writable
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe) or not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"{name}: cannot write into {path!r} ({probe!r} is not a writable "
                         "directory)")


def main(argv=None) -> int:
    """Run the command; returns the exit status."""
    from .integrators import ChatteringError, IntegrationError, SimulationInterrupted

    try:
        a = _parser().parse_args(argv)
        values = _read_toml(a.config) if a.config else {}
        values.update({k: v for k, v in vars(a).items() if k in ALL_KEYS})
        try:
            case = Case.from_keys(values)
        except CaseError as exc:
            raise UsageError(str(exc)) from None
        if a.save:  # the outputs first: a run must not be computed and then lost
            check_output_file(a.save, "save")
        if a.plot:
            check_output_folder(a.plot, "plot")
        try:
            r = case.run(progress=not a.quiet)
        except (TypeError, ValueError) as exc:
            raise UsageError(str(exc)) from None
    except UsageError as exc:
        print(f"chainode run: error: {exc}", file=sys.stderr)
        return 2
    except (IntegrationError, ChatteringError, SimulationInterrupted) as exc:
        saved = ""
        if a.save and getattr(exc, "partial", None) is not None:
            exc.partial.save(a.save)
            saved = f"; the partial result is in {a.save}"
        print(f"chainode run: {type(exc).__name__}: {exc}{saved}", file=sys.stderr)
        return 1
    _print(summary(r), a.json)  # the numbers first: a failed write below loses nothing
    try:
        if a.save:
            r.save(a.save)
        if a.plot:
            plot(r, a.plot)
    except OSError as exc:
        print(f"chainode run: error: cannot write {exc.filename or a.save or a.plot!r}: "
              f"{exc.strerror}", file=sys.stderr)
        return 1
    return 0
