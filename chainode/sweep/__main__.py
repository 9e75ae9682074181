"""Command line: ``python -m chainode.sweep CONFIG.toml [--out DIR] [--jobs J] ...``.

``python -m chainode.sweep CONFIG.toml [--out DIR] [--jobs J]
[--scheduler ADDRESS] [--dry-run] [--quiet] [--strict] [--retry-failed]``

CONFIG is a TOML file with up to three tables (schema: ``docs/sweeps.md``,
example: ``examples/sweep.toml``)::

    [fixed]                 # keys common to every case
    n = 400
    t_end = 8e-3
    [axes]                  # the product of these lists
    mu = [0.1, 0.3]
    normal_force = [2.0, 4.0]
    [paired]                # zipped (equal lengths), one more dimension
    v0 = [0.5, 1.0]
    n_out = [301, 601]

and optionally ``[sweep]`` with ``out``, ``jobs``, ``scheduler`` (the
flags override them).  Exit status: 0 every case done (failed cases are
recorded and counted in the summary line, status still 0 unless
``--strict``); 2 bad usage or a bad config (one line on stderr); 3 with
``--strict`` when some cases failed.
"""

from __future__ import annotations

import argparse
import sys

from . import sweep, sweep_grid


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ValueError(message)


def _parser():
    p = _Parser(prog="python -m chainode.sweep", description=__doc__.splitlines()[0])
    p.add_argument("config", help="the sweep's TOML file")
    p.add_argument("--out", help="the store directory (default chainode-sweep)")
    p.add_argument("--jobs", type=int, help="local worker processes (default: every core)")
    p.add_argument("--scheduler", help="a Dask scheduler address, tcp://HOST:PORT")
    p.add_argument("--dry-run", action="store_true",
                   help="list the cases and what the store holds; run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--strict", action="store_true", help="exit status 3 if a case failed")
    p.add_argument("--retry-failed", action="store_true", help="run failed cases again")
    return p


def read_config(path: str) -> dict:
    """The TOML config, its tables checked by name."""
    from ..case import load_toml

    data = load_toml(path)
    unknown = sorted(set(data) - {"fixed", "axes", "paired", "sweep"})
    if unknown:
        raise ValueError(f"config: unknown table(s) or key(s) {', '.join(unknown)} (tables: "
                         "fixed, axes, paired, sweep)")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise ValueError(f"config: {k} must be a table ([{k}])")
    bad = sorted(set(data.get("sweep", {})) - {"out", "jobs", "scheduler"})
    if bad:
        raise ValueError(f"config: unknown key(s) in [sweep]: {', '.join(bad)}")
    return data


def main(argv=None) -> int:
    """Run the command; returns the exit status."""
    from . import case_key

    try:
        a = _parser().parse_args(argv)
        cfg = read_config(a.config)
        settings = cfg.pop("sweep", {})
        plan = sweep_grid(**cfg)
        out = a.out or settings.get("out", "chainode-sweep")
        jobs = a.jobs if a.jobs is not None else settings.get("jobs")
        if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
            raise ValueError(f"jobs must be an int >= 1, got {jobs!r}")
        scheduler = a.scheduler or settings.get("scheduler")
        cases = plan.cases()
        if a.dry_run:
            import os
            folder = os.path.join(out, "cases")  # read only: a dry run writes nothing
            have = ({f[:-5] for f in os.listdir(folder) if f.endswith(".json")}
                    if os.path.isdir(folder) else set())
            done = sum(case_key(c) in have for c in cases)
            dims = " x ".join(f"{d} ({s})" for d, s in plan.dims) or "one case"
            print(f"{len(cases)} cases ({dims}); {done} in {out}, {len(cases) - done} to run")
            for c in cases:
                print(("done " if case_key(c) in have else "todo ") + case_key(c) + " "
                      + " ".join(f"{k}={c[k]}" for k in list(plan.axes) + list(plan.paired)))
            return 0
        res = sweep(plan, out, jobs=jobs, scheduler=scheduler, quiet=a.quiet,
                    retry_failed=a.retry_failed)
    except (ValueError, TypeError, ImportError) as exc:  # (CaseError is a ValueError)
        print(f"chainode sweep: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("chainode sweep: interrupted; the cases that finished are in the store (run "
              "the same command again to go on)", file=sys.stderr)
        return 130
    print(res.summary())
    return 3 if a.strict and res.failed else 0


if __name__ == "__main__":
    try:
        rc = main()
        if rc == 130:  # interrupted: out at once (see _pool.exit_interrupted)
            from .._pool import exit_interrupted
            exit_interrupted(rc)
        sys.exit(rc)
    except BrokenPipeError:  # (the listing piped into head)
        sys.stderr.close()
        sys.exit(0)
