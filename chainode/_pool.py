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

import asyncio
import ctypes
import functools
import math
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

__all__ = ["run_all", "die_with_parent", "exit_interrupted", "TASKS_PER_THREAD", "WORKER_WAIT",
           "WorkerDied"]

#: on Dask, the items go in chunks: about this many per worker thread
TASKS_PER_THREAD = 4
#: seconds to wait for a Dask scheduler's first worker before giving up
WORKER_WAIT = 60.0


def _apply(fn, chunk):
    """``fn`` over a chunk of items (one Dask task)."""
    return [fn(it) for it in chunk]


def exit_interrupted(code: int = 130):
    """Leave the process now, after a Ctrl-C a command-line tool has reported.

    Python's own exit joins a process pool's manager thread and its worker
    processes; after the workers were ended mid-run (:func:`_stop`) that
    join can wait forever (CPython issues 83386, a hang at exit after
    ``shutdown(wait=False)``, and 94777, a queue's feeder thread blocked on
    a pipe no worker reads).  Seen once in CI: the sweep said "interrupted"
    and did not end within 60 s.  Nothing is pending here: every finished
    case is on disk already (written atomically), and the workers end with
    this process (:func:`die_with_parent`).
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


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


def run_all(fn, items, jobs: int = 1, client=None, scheduler: str | None = None,
            on_crash=None):
    """Yield ``(index, fn(items[index]))`` as each finishes (see the module docstring).

    ``on_crash(item, message)``: the outcome of an item whose worker process
    died while running it (SIGKILL, the out-of-memory killer); the others
    go on in a new pool.  None: such a death raises :class:`WorkerDied`.
    """
    items = list(items)
    if not items:
        return
    if client is not None or scheduler is not None:
        yield from _on_dask(fn, items, client, scheduler)
    elif jobs <= 1 or len(items) == 1:
        for i, it in enumerate(items):
            yield i, fn(it)
    else:
        yield from _in_processes(fn, items, jobs, on_crash)


class WorkerDied(RuntimeError):
    """A worker process died while running an item (killed, out of memory)."""


def _pool(jobs):
    return ProcessPoolExecutor(max_workers=jobs, initializer=die_with_parent,
                               initargs=(os.getpid(),))


def _stop(ex):
    """Shut a pool down now: nothing queued starts, running workers are ended."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except (OSError, AttributeError):  # pragma: no cover - already gone
            pass


def _in_processes(fn, items, jobs, on_crash):
    """Local worker processes; a pool broken by a dead worker is replaced.

    The items that may have been running when a worker died (the first
    ``jobs + 1`` unfinished ones: a pool starts items in order) are run
    again one at a time, each in a pool of its own: the one whose worker
    dies alone is the cause (``on_crash``); the rest go on as before.
    """
    todo = list(range(len(items)))
    alone = []  # suspects of the last crash
    while todo or alone:
        if alone:
            i = alone.pop(0)
            ex = _pool(1)
            try:
                out = ex.submit(fn, items[i]).result()
            except BrokenProcessPool:
                msg = "the worker process died running this case (killed, or out of memory)"
                if on_crash is None:
                    raise WorkerDied(msg) from None
                out = on_crash(items[i], msg)
            except BaseException:
                _stop(ex)
                raise
            else:
                ex.shutdown(wait=True)
            yield i, out
            continue
        ex = _pool(min(jobs, len(todo)))
        futs = {ex.submit(fn, items[i]): i for i in todo}
        done = set()
        try:
            for f in as_completed(futs):
                try:
                    out = f.result()
                except BrokenProcessPool:
                    break
                done.add(futs[f])
                yield futs[f], out
        except BaseException:  # an interrupted consumer (Ctrl-C): stop now
            _stop(ex)
            raise
        left = [i for i in todo if i not in done]
        if left:  # the pool broke
            _stop(ex)
            alone, todo = left[:jobs + 1], left[jobs + 1:]
        else:
            ex.shutdown(wait=True)
            todo = []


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
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT)
        except (TimeoutError, asyncio.TimeoutError):
            raise ValueError(f"scheduler: no Dask worker joined {scheduler or client} within "
                             f"{WORKER_WAIT:g} s (start workers: dask worker ADDRESS)") from None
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
