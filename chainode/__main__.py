"""``python -m chainode run ...`` (one chain) and ``python -m chainode study ...`` (the studies)."""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    """Dispatch to the sub-command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "run":
        from .run import main as run
        return run(argv[1:])
    if argv and argv[0] == "study":
        from .study.__main__ import main as study
        return study(argv[1:])
    print("usage: python -m chainode {run,study} ... (run: one chain, see "
          "'python -m chainode run --help'; study: the paper's studies)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    rc = main()
    if rc == 130:  # a study interrupted: out at once (see chainode._pool.exit_interrupted)
        from ._pool import exit_interrupted
        exit_interrupted(rc)
    sys.exit(rc)
