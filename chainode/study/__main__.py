"""Command line: ``python -m chainode.study NAME [options]``."""

from __future__ import annotations

import argparse
import os
import sys

from ..registry import METHODS
from . import STUDIES, describe, run_study


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2, no usage dump
        self.exit(2, f"chainode.study: error: {message} (see --help)\n")


def _parser():
    p = _Parser(prog="python -m chainode.study",
                description="Regenerate the studies of Wang et al. (2024) with chainode.")
    p.add_argument("name", nargs="?", help="study to run, or 'all' (see --list)")
    p.add_argument("--list", action="store_true", help="list the studies and exit")
    p.add_argument("--out", default="chainode-out",
                   help="output root (default ./chainode-out; the study writes OUT/NAME/)")
    p.add_argument("--quick", action="store_true", help="reduced version that runs in seconds")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: the machine's cores)")
    p.add_argument("--method", choices=METHODS, default=METHODS[0],
                   help="integrator for the cases (default cvode)")
    p.add_argument("--cache", default=None, help="case cache (default OUT/.cache)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr (none either when it is not a terminal)")
    return p


def _unusable_dir(path):
    """Why ``path`` cannot be (made) a writable directory, or None."""
    if path is None:
        return None
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        return f"{probe!r} is a file, not a directory"
    if not os.access(probe, os.W_OK):
        return f"{probe!r} is not writable"
    return None


def main(argv=None) -> int:
    """Entry point; returns the exit status."""
    p = _parser()
    a = p.parse_args(argv)
    if a.list:
        for name in STUDIES:
            print(f"{name:22s}{describe(name)}")
        print(f"{'all':22s}every study above, with an index report")
        return 0
    if a.name is None:
        p.error("a study name is required")
    if a.name not in STUDIES + ["all"]:
        p.error(f"unknown study {a.name!r}; choose from {', '.join(STUDIES + ['all'])}")
    if a.jobs < 1:
        p.error(f"--jobs must be >= 1, got {a.jobs}")
    for flag, path in (("--out", a.out), ("--cache", a.cache)):
        problem = _unusable_dir(path)
        if problem:
            p.error(f"{flag} {path!r}: {problem}")
    try:
        summary = run_study(a.name, a.out, quick=a.quick, jobs=a.jobs, method=a.method,
                            quiet=a.quiet, cache=a.cache)
    except KeyboardInterrupt:
        print("chainode.study: interrupted; finished cases are cached, rerun to resume",
              file=sys.stderr)
        return 130
    if not a.quiet and sys.stderr.isatty():  # (silent into a file or a pipe)
        where = a.out if a.name == "all" else os.path.join(a.out, a.name)
        print(f"chainode.study: {a.name} done in {summary.get('wall_time', 0):.1f} s -> "
              f"{os.path.join(where, 'report.md')}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    rc = main()
    if rc == 130:  # interrupted: out at once (see chainode._pool.exit_interrupted)
        from .._pool import exit_interrupted
        exit_interrupted(rc)
    sys.exit(rc)
