"""Compile ahead: a kernel family compiled once per machine, on two cores at once.

The first CVODE run of a kind of chain on a machine compiles its kernels
into the cache (:mod:`chainode._compile`): about 35 s of CPU, two thirds of
it the compiled loop (``run_hybrid``), which numba compiles only once the
set-up's kernels and the C callbacks have been compiled before it, one after
the other.  Here the loop is compiled in a helper process at the same time:

* an integrator's :meth:`~chainode.integrators.Integrator.compile_plan`
  gives the kernels with the arguments they will be called with, made by a
  set-up that runs no kernel, so that their numba types are known before
  anything is compiled: ``helper`` (the loop) and ``here`` (the set-up's
  kernels the loop also calls, compiled first in this process so that the
  helper finds them in the cache);
* the first process that needs a plan takes a file lock in the compile
  cache and starts the helper; any other process that needs the same plan
  (a study's or a sweep's other workers) waits on the lock instead of
  compiling the same kernels again, then loads them from the cache;
* once the helper is done a marker file records it, so later runs skip all
  of this (one ``stat``).

Nothing here can change a result: a helper that fails or is not possible
(no writable cache, one core, ``CHAINODE_COMPILE_AHEAD=0``) leaves the run
to compile as it always did; the reason is kept in :data:`last_failure`.
Measured on the README's main job (2 cores, empty cache): 37 s -> 26 s wall.
``here`` also holds what a run calls from Python after the loop (a growth
that needs wider arrays, which compiles the loop's growth and the segment
kernels it shares with the loop; the friction work), compiled while the
helper works instead of after it, the growth first: 22.7 -> 20.9 -> 19.2 s
(medians of three interleaved first runs, each step against the one before).
"""

from __future__ import annotations

import hashlib
import os
import pickle
import subprocess
import sys
from dataclasses import dataclass, field

import numpy as np

from . import _compile

__all__ = ["CompilePlan", "compile_ahead", "enabled", "last_failure"]

#: why the last helper did not compile its plan (None: it did, or none was needed)
last_failure: str | None = None

#: a helper that runs longer than this (s) is stopped (its work is then done here)
HELPER_TIMEOUT = 900.0


@dataclass
class CompilePlan:
    """Kernels to compile before a run: ``[(dispatcher, args), ...]`` each.

    ``helper``: compiled in the helper process; ``here``: in this process
    first.  ``tag``: what else decides the compiled code besides the
    arguments' types (a backend, the vector operations).
    """

    helper: list = field(default_factory=list)
    here: list = field(default_factory=list)
    tag: str = ""

    def fingerprint(self) -> tuple:
        """What decides :meth:`key`, cheaply (dtypes, shapes' ranks, layouts; no numba typing)."""
        return (tuple((kern, _fingerprint(args)) for kern, args in self.helper), self.tag)

    def key(self) -> str:
        """Names the plan's compiled code: the types, the tag, numba (target CPU, version)."""
        import numba
        from numba import typeof
        from numba.core.registry import cpu_target

        h = hashlib.sha256()
        for kern, args in self.helper:
            h.update(f"{kern.py_func.__module__}.{kern.py_func.__qualname__}".encode())
            h.update(repr(tuple(typeof(a) for a in args)).encode())
        h.update(self.tag.encode())
        h.update(repr(cpu_target.target_context.codegen().magic_tuple()).encode())
        h.update(f"{numba.__version__} {sys.version_info[:2]}".encode())  # (as numba's index)
        return h.hexdigest()[:16]


def fingerprint_of(x):
    """:meth:`CompilePlan.fingerprint`'s summary of one argument (arrays, tuples, others)."""
    return _fingerprint(x)


def _fingerprint(x):
    if isinstance(x, np.ndarray):
        return (x.dtype, x.ndim, x.flags.c_contiguous, x.flags.writeable, x.flags.aligned)
    if isinstance(x, tuple):
        return (type(x), tuple(_fingerprint(a) for a in x))
    return type(x)


#: fingerprints of the plans this process found compiled (a run checks in microseconds)
_DONE: set = set()
#: the integrators' :meth:`~chainode.integrators.Integrator.plan_key` of those plans:
#: a run whose key is here makes no plan at all (its dry set-up took ~0.3 ms a run)
_DONE_KEYS: set = set()


def enabled() -> bool:
    """Whether compiling ahead is possible and wanted here."""
    return (_compile.CACHE_DIR is not None and (os.cpu_count() or 1) > 1
            and os.environ.get("CHAINODE_COMPILE_AHEAD", "1") != "0"
            and not os.environ.get("NUMBA_DISABLE_JIT"))


def _compile_all(jobs) -> None:
    from numba import typeof

    for kern, args in jobs:
        kern.compile(tuple(typeof(a) for a in args))


class _Ahead:
    """A started plan: :meth:`wait` before the run needs the helper's kernels."""

    def __init__(self, lock=None, helper=None, marker=None, payload=None):
        self._lock, self._helper, self._marker = lock, helper, marker
        self._payload = payload

    def wait(self) -> None:
        """The helper finished (or gave up); the lock released."""
        global last_failure
        try:
            if self._helper is not None:
                try:
                    _, err = self._helper.communicate(timeout=HELPER_TIMEOUT)
                except subprocess.TimeoutExpired:
                    self._helper.kill()
                    _, err = self._helper.communicate()
                except BaseException:  # (an interrupt: the helper goes too)
                    self._helper.kill()
                    self._helper.wait()
                    raise
                if self._helper.returncode == 0:
                    with open(self._marker, "w"):
                        pass
                else:
                    last_failure = (f"helper exited with {self._helper.returncode}: "
                                    f"{err.decode(errors='replace')[-2000:]}")
        finally:
            self._helper = None
            self._release()

    def cancel(self) -> None:
        """Stop the helper (an interrupted run) and release the lock."""
        if self._helper is not None:
            self._helper.kill()
            self._helper.wait()
            self._helper = None
        self._release()

    def _release(self):
        if self._payload is not None:
            try:
                os.remove(self._payload)
            except OSError:
                pass
            self._payload = None
        if self._lock is not None:
            self._lock.close()  # (closing the file releases its lock)
            self._lock = None


def plan_stem(plan) -> str:
    """The path of a plan's files in the cache, without the suffix (.ahead, .lock)."""
    return os.path.join(_compile.CACHE_DIR, f"ahead-{plan.key()}-"
                                            f"{_compile.SOURCE_HASH[:_compile.STAMP_CHARS]}")


def compile_ahead(integrator) -> _Ahead:
    """Start compiling ``integrator``'s plan (see the module docstring); ``.wait()`` it.

    Returns at once when there is no plan, it is compiled already, or
    compiling ahead is off; after another process's helper when one is
    compiling the same plan.
    """
    global last_failure
    if not enabled():
        return _Ahead()
    quick = integrator.plan_key()
    if quick is not None and quick in _DONE_KEYS:
        return _Ahead()
    plan = integrator.compile_plan()
    if plan is None or not plan.helper:
        return _Ahead()
    fp = plan.fingerprint()
    if fp in _DONE:
        _done(fp, quick)
        return _Ahead()
    stem = plan_stem(plan)
    marker = stem + ".ahead"
    if os.path.exists(marker):
        _done(fp, quick)
        return _Ahead()
    try:
        import fcntl

        lock = open(stem + ".lock", "a")
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process compiling this plan: wait for it
    except (ImportError, OSError) as exc:
        last_failure = f"no lock: {exc}"
        return _Ahead()
    if os.path.exists(marker):  # (it was)
        lock.close()
        _done(fp, quick)
        return _Ahead()
    try:
        helper, payload = _start_helper(integrator, stem)
    except OSError as exc:
        last_failure = f"no helper process: {exc}"
        lock.close()
        return _Ahead()
    ahead = _Ahead(lock, helper, marker, payload)
    try:
        _compile_all(plan.here)
    except BaseException:
        ahead.cancel()
        raise
    return ahead


def _done(fp, quick) -> None:
    """Remember a plan found compiled, by its fingerprint and its integrator's key."""
    _DONE.add(fp)
    if quick is not None:
        _DONE_KEYS.add(quick)


def _start_helper(integ, stem):
    """The helper process, given the integrator's description in a file (its path as argv[1])."""
    from . import options

    payload = stem + f".{os.getpid()}.job"
    job = {"source": _compile.SOURCE_HASH, "vector_ops": options.DEFAULT_VECTOR_OPS,
           "parent": os.getpid(), "cls": type(integ), "chain": integ.chain,
           "t_end": integ.t_end, "t_eval": integ.t_eval, "options": integ.options,
           "record": integ.record}
    with open(payload, "wb") as fh:
        pickle.dump(job, fh)
    parent = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = (f"import sys; sys.path.insert(0, {parent!r}); "  # (this package, by its own name)
            f"from {__package__}._ahead import _helper; _helper()")
    p = subprocess.Popen([sys.executable, "-c", code, payload], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return p, payload


def _helper() -> None:
    """The helper process: the ``helper`` part of the plan of the integrator in argv[1]."""
    from . import options
    from ._pool import die_with_parent

    with open(sys.argv[1], "rb") as fh:
        job = pickle.load(fh)
    die_with_parent(job["parent"])  # a helper never outlives the process it compiles for
    if job["source"] != _compile.SOURCE_HASH:
        sys.exit("chainode._ahead: the helper imported other sources than its parent")
    options.DEFAULT_VECTOR_OPS = job["vector_ops"]
    integ = job["cls"](job["chain"], job["t_end"], job["t_eval"], job["options"],
                       record=job["record"])
    _compile_all(integ.compile_plan().helper)
