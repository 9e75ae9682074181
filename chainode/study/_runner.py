"""Cases, the on-disk cache and parallel execution for the studies.

A *case* is a :class:`chainode.case.Case` (the run command's and the
sweeps' too), its ``label`` naming it in progress lines.  Finished cases are stored
under ``<cache>/<key>.npz``, the key being a hash of the full parameters, the
package version and the SHA-256 of every package source
(:data:`chainode._compile.SOURCE_HASH`: an edit to the physics never reuses a
stale case), written atomically (temporary file, then rename) with a
checksum, so an interrupted run loses nothing that had finished and a damaged
entry is detected and recomputed.  Files and execution are those of the
sweeps (:mod:`chainode.store`, :mod:`chainode._pool`): one mechanism.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time

import numpy as np

from .._compile import SOURCE_HASH
from .._pool import run_all
from .._version import __version__
from ..case import Case
from ..result import Result, result_from_arrays, result_to_arrays
from ..store import Store, atomic_write, canonical, key_of, remove_stale_temporaries

__all__ = ["Case", "Runner", "case_params", "remove_stale_temporaries"]


def case_params(case: Case) -> dict:
    """Everything that determines a case's result, with the version and the sources."""
    return {**case.params(), "version": __version__, "source": SOURCE_HASH}


def _checksum(arrays: dict, meta: str) -> str:
    """SHA-256 over every array (name, dtype, bytes) and the metadata's text."""
    h = hashlib.sha256()
    h.update(meta.encode())
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _save(path: str, res: Result, params: dict) -> None:
    arrays, meta = result_to_arrays(res)
    meta["params"] = params
    text = json.dumps(meta)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, __meta__=np.array(text),
                            __checksum__=np.array(_checksum(arrays, text)), **arrays)


def _load(path: str, params: dict | None = None):
    """The cached result, or None if absent, damaged or of other ``params``."""
    if not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if not k.startswith("__")}
            text = str(z["__meta__"])
            meta = json.loads(text)
            ok = str(z["__checksum__"]) == _checksum(arrays, text)
        if not ok:
            raise ValueError("checksum mismatch")
        if params is not None and canonical(meta.get("params")) != canonical(params):
            raise ValueError("the entry is another case's")
        return result_from_arrays(arrays, meta)
    except Exception:
        return None


def _work(item):
    case, path = item
    t0 = time.perf_counter()
    res = case.run()
    _save(path, res, case_params(case))
    return res, time.perf_counter() - t0


class Runner:
    """Runs cases through the cache, in parallel, with a progress line per case.

    Parameters
    ----------
    cache_dir : str
        Where finished cases are kept.
    jobs : int
        Worker processes (1 runs in this process).
    quiet : bool
        No progress on stderr (there is none when stderr is not a terminal):
        otherwise a tqdm bar per batch of cases (done / total, rate, time
        left, the last case's depth and residual) and a line for what the
        cache held.
    """

    def __init__(self, cache_dir: str, jobs: int = 1, quiet: bool = False):
        self.cache_dir = cache_dir
        self.jobs = max(1, int(jobs))
        self.quiet = quiet or not sys.stderr.isatty()
        self._bar = None
        self.computed = 0
        self.cached = 0
        self.damaged = 0
        #: the store (chainode.store, as the sweeps'): created, checked writable,
        #: the temporary files of writes killed before their rename removed
        self.store = Store(cache_dir, "cache")
        self.litter = self.store.litter

    def say(self, msg: str) -> None:
        """A progress line on stderr (unless quiet), above the bar if one runs."""
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.write(msg, file=sys.stderr)
        else:
            print(msg, file=sys.stderr, flush=True)

    def path(self, case: Case) -> str:
        """Cache file of a case."""
        return self.store.path(key_of(case_params(case)), ".npz")

    def run(self, cases: list[Case], study: str = "", jobs: int | None = None) -> list[Result]:
        """Results of ``cases`` in order, computing only what the cache lacks.

        ``jobs`` overrides the runner's worker count (1 for cases whose wall
        time is itself a result, so that they do not share the cores).
        """
        jobs = self.jobs if jobs is None else max(1, int(jobs))
        out: list[Result | None] = [None] * len(cases)
        todo = []
        for i, c in enumerate(cases):
            p = self.path(c)
            r = _load(p, case_params(c))
            if r is None:
                if os.path.exists(p):
                    self.damaged += 1
                    self.say(f"[{study}] cache entry for {c.label} is damaged: recomputing")
                todo.append(i)
            else:
                out[i] = r
                self.cached += 1
        if cases and len(todo) < len(cases):
            self.say(f"[{study}] {len(cases) - len(todo)}/{len(cases)} cases from the cache")
        from tqdm import tqdm

        # the sweeps' runner: workers that die with this process
        with tqdm(total=len(todo), desc=f"[{study}]", unit="case", file=sys.stderr,
                  disable=self.quiet or not todo, leave=False) as bar:
            self._bar = bar
            try:
                for j, (r, _) in run_all(_work, [(cases[i], self.path(cases[i])) for i in todo],
                                         jobs):
                    i = todo[j]
                    out[i] = r
                    bar.set_postfix_str(f"{cases[i].label}: depth {r.depth}, residual "
                                        f"{r.energy_residual:.1e}", refresh=False)
                    bar.update(1)
            finally:
                self._bar = None
        self.computed += len(todo)
        return out  # type: ignore[return-value]
