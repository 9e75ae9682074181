"""Where cases run: this process, local worker processes, or a Dask cluster.

:func:`run_all` calls ``fn(item)`` for every item and yields ``(index,
outcome)`` as each finishes, in completion order; the caller stores each
outcome as it arrives, so a run that dies keeps everything finished.

* ``jobs == 1``: in this process.
* ``jobs > 1``: a :class:`concurrent.futures.ProcessPoolExecutor`.  Its
  workers die with the main process (Linux ``PR_SET_PDEATHSIG``, and a
  watchdog thread elsewhere): a SIGKILLed sweep leaves no orphans.
* ``client`` (a :class:`distributed.Client`) or ``scheduler`` (its address,
  ``tcp://host:port``): the items go to that Dask cluster, in chunks of
  about ``len(items) / (4 x worker threads)`` (a Dask task costs a few ms,
  as much as a short case); the outcomes come back here (the workers need
  no shared file system).
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

__all__ = ["run_all", "die_with_parent", "TASKS_PER_THREAD"]

#: on Dask, the items go in chunks: about this many per worker thread
TASKS_PER_THREAD = 4


def _apply(fn, chunk):
    """``fn`` over a chunk of items (one Dask task)."""
    return [fn(it) for it in chunk]


def die_with_parent(parent: int) -> None:
    """Make this worker process exit when ``parent`` does (pool initializer)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - exotic libc
            pass
    if os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="chainode-parent-watch").start()


def run_all(fn, items, jobs: int = 1, client=None, scheduler: str | None = None):
    """Yield ``(index, fn(items[index]))`` as each finishes (see the module docstring)."""
    items = list(items)
    if not items:
        return
    if client is not None or scheduler is not None:
        yield from _on_dask(fn, items, client, scheduler)
    elif jobs <= 1 or len(items) == 1:
        for i, it in enumerate(items):
            yield i, fn(it)
    else:
        with ProcessPoolExecutor(max_workers=min(jobs, len(items)), initializer=die_with_parent,
                                 initargs=(os.getpid(),)) as ex:
            futs = {ex.submit(fn, it): i for i, it in enumerate(items)}
            try:
                for f in as_completed(futs):
                    yield futs[f], f.result()
            finally:  # an interrupted consumer: drop what has not started
                for f in futs:
                    f.cancel()


def _on_dask(fn, items, client, scheduler):
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:  # pragma: no cover - depends on the installation
        raise ImportError("running on a Dask cluster needs dask.distributed: "
                          "pip install 'chainode[sweep]'") from None
    own = client is None
    if own:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise ValueError(f"scheduler: cannot reach the Dask scheduler at {scheduler!r} "
                             f"({exc})") from None
    try:
        # a few chunks per worker thread: Dask costs a few ms per task, more
        # than a short case; the records still come back chunk by chunk
        threads = max(1, sum(client.nthreads().values()))
        size = max(1, math.ceil(len(items) / (threads * TASKS_PER_THREAD)))
        starts = range(0, len(items), size)
        futs = client.map(functools.partial(_apply, fn), [items[i:i + size] for i in starts],
                          pure=False)
        first = {f.key: i for i, f in zip(starts, futs)}
        try:
            for f in dask_completed(futs):
                for j, out in enumerate(f.result()):
                    yield first[f.key] + j, out
        finally:
            client.cancel(futs)
    finally:
        if own:
            client.close()
