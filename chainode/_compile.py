"""How chainode compiles its kernels: numba, with an on-disk cache that cannot go stale.

numba's own cache keys a compiled function on the source of *its own file*
only.  A kernel that inlines a function from another file, or bakes in a
constant defined elsewhere, is then reused after that other file changed.
chainode's kernels call the model of :mod:`chainode.physics` from every
integrator, so here every chainode kernel is keyed on :data:`SOURCE_HASH`,
the SHA-256 of every Python source of the package (a superset of what any
kernel depends on; an edit anywhere recompiles all kernels once).

The cache directory is the first writable one of: ``NUMBA_CACHE_DIR`` (when
set), the package's ``__pycache__``, the user's cache directory.  When none
is writable (a read-only install with no home directory), or when the user
overrides numba's locators with ``NUMBA_CACHE_LOCATOR_CLASSES``, the kernels
are compiled in memory at every start (:data:`CACHE_DIR` is None) instead of
failing at import.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import warnings

from numba import cfunc, njit
from numba.core import config, errors
from numba.core.caching import CacheImpl, _CacheLocator
from numba.core.registry import CPUDispatcher

__all__ = ["kernel", "inline", "callback", "Callback", "SOURCE_HASH", "CACHE_DIR", "source_files",
           "prune_stale", "InternalKernelCalled"]

_PKG = os.path.dirname(os.path.abspath(__file__))

# numba's SSA pass checks its own IR after an ``inline="always"`` function
# has been inlined into a loop, and on Python 3.11 warns (on stderr) that a
# variable of the inlined function "is not in scope": a known defect of the
# inliner's scope bookkeeping, in the IR check, not in the compiled code
# (numba issues 7802, 8130 and 9489; the laws' tests check their results
# against closed forms).  The contact laws' kernels meet it when compiled in
# the running process (without the compile-ahead helper, whose stderr is
# not shown).  Silenced for chainode's own kernels only: the warning is
# attributed to the kernel's source file.
warnings.filterwarnings("ignore", message=r"variable '.*' is not in scope",
                        category=errors.NumbaIRAssumptionWarning,
                        module=r".*[/\\]chainode[/\\]")


def source_files() -> list[str]:
    """Every Python source of the package (the compile-cache key covers them all)."""
    out = []
    for root, dirs, files in os.walk(_PKG):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        out += [os.path.join(root, f) for f in sorted(files) if f.endswith(".py")]
    return out


def _source_hash() -> str:
    h = hashlib.sha256()
    for path in source_files():
        h.update(os.path.relpath(path, _PKG).encode())
        with open(path, "rb") as fh:
            h.update(hashlib.sha256(fh.read()).digest())
    return h.hexdigest()


#: SHA-256 over all of the package's sources: the source stamp of every kernel
SOURCE_HASH = _source_hash()


def _writable(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _cache_dir():
    if config.CACHE_LOCATOR_CLASSES:  # numba's locators overridden: ours would be bypassed
        return None
    candidates = []
    if config.CACHE_DIR:
        candidates.append(os.path.join(config.CACHE_DIR, "chainode"))
    candidates.append(os.path.join(_PKG, "__pycache__", "kernels"))
    try:
        from numba.misc.appdirs import AppDirs

        candidates.append(os.path.join(AppDirs("chainode", appauthor=False).user_cache_dir,
                                       "kernels"))
    except Exception:  # pragma: no cover - no home directory
        pass
    return next((c for c in candidates if _writable(c)), None)


#: where compiled kernels are kept (None: compiled in memory at every start)
CACHE_DIR = _cache_dir()


class _PackageLocator(_CacheLocator):
    """numba cache locator for chainode's kernels: stamp = :data:`SOURCE_HASH`."""

    def __init__(self, py_func, py_file):
        self._lineno = py_func.__code__.co_firstlineno
        # a function made by a factory (one per kind of chain: the C callbacks)
        # says which it is: numba's own key (name, source) is the same for all
        tag = getattr(py_func, "_chainode_tag", None)
        self._kind = "" if tag is None else f"{tag}-"
        self._py_file = py_file  # (numba's warning that a kernel cannot be cached names it)
        self._path = os.path.join(CACHE_DIR, os.path.relpath(os.path.dirname(py_file), _PKG))

    def get_cache_path(self):
        return self._path

    def get_source_stamp(self):
        return SOURCE_HASH

    def get_disambiguator(self):
        # the sources' hash in the file names: an index written by other sources
        # is never opened (numba unpickles an index before it compares stamps,
        # and a class renamed since then made that unpickling raise)
        return f"{self._lineno}-{self._kind}{SOURCE_HASH[:STAMP_CHARS]}"

    @classmethod
    def from_function(cls, py_func, py_file):
        if CACHE_DIR is None or not os.path.abspath(py_file).startswith(_PKG + os.sep):
            return None  # not ours: numba's own locators decide
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


#: characters of SOURCE_HASH in a cache file's name
STAMP_CHARS = 16
#: cache files of other sources older than this (s) are removed at import
STALE_AGE = 86400.0


def prune_stale(folder, now=None) -> int:
    """Remove the cache files in ``folder`` of other sources, older than STALE_AGE.

    (Younger ones may belong to another chainode running now from a shared
    cache directory; removing them would cost it a compile, not a result.)
    Returns how many were removed.
    """
    import time

    now = time.time() if now is None else now
    tag = "-" + SOURCE_HASH[:STAMP_CHARS] + "."
    removed = 0
    for root, _, files in os.walk(folder):
        for f in files:
            if not f.endswith((".nbi", ".nbc", ".ahead", ".lock", ".job")) or tag in f:
                continue
            path = os.path.join(root, f)
            try:
                if now - os.path.getmtime(path) > STALE_AGE:
                    os.remove(path)
                    removed += 1
            except OSError:  # (gone already, or not ours to remove)
                pass
    return removed


if CACHE_DIR is not None:
    prune_stale(CACHE_DIR)

if CACHE_DIR is not None and _PackageLocator not in CacheImpl._locator_classes:
    # consulted first; it declines every function outside this package
    CacheImpl._locator_classes.insert(0, _PackageLocator)

_CACHE = CACHE_DIR is not None


class InternalKernelCalled(TypeError):
    """A kernel compiled for compiled callers only was called from Python."""


class _InternalDispatcher(CPUDispatcher):
    """A kernel compiled without numba's Python wrapper: callable from compiled code only.

    numba would call the missing wrapper (a null pointer, a crash) if Python
    called it; this class raises instead.
    """

    def __call__(self, *args, **kwargs):
        raise InternalKernelCalled(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is a kernel for "
            "compiled callers only (@kernel(internal=True)); call a kernel that calls it")


def kernel(fn=None, *, internal=False, **options):
    """``numba.njit`` with chainode's cache (use as ``@kernel`` or ``@kernel(fastmath=...)``).

    Kernels run without numba's reference counting (``_nrt=False``): they
    allocate nothing (every array is made in Python), and the counting of
    every array passed along the engine's call chains (an atomic increment
    and decrement per array and call) measured ~25 % of a CVODE step.
    ``nrt=True`` keeps it for a kernel that needs it (object mode).

    No kernel gets numba's C-ABI wrapper (for first-class function values;
    chainode's C callbacks are :class:`Callback`), and an ``internal``
    kernel, one that only compiled code calls, not its Python wrapper
    either: numba generates and optimises both for every kernel and every
    kind of chain, 13-15 % of a kind's first compile
    (``benchmarks/bench_compile.py``; ``tests/test_engine.py`` checks that no
    Python code names an internal kernel).
    """
    opts = {"cache": _CACHE, "_nrt": options.pop("nrt", False), "no_cfunc_wrapper": True,
            **options}
    if internal:
        opts["no_cpython_wrapper"] = True

    def make(f):
        d = njit(**opts)(f)
        if internal and isinstance(d, CPUDispatcher):  # (not with NUMBA_DISABLE_JIT)
            d.__class__ = _InternalDispatcher
        return d

    return make if fn is None else make(fn)


def inline(fn):
    """A small function inlined (numba IR) into every kernel that calls it.

    numba optimises each kernel before linking the kernels it calls, so a
    call that is not inlined here stays a call (with its exception check)
    in the innermost loop: for the per-sphere model functions that costs
    an order of magnitude.
    """
    return njit(cache=_CACHE, inline="always")(fn)


class Callback:
    """A C callback for SUNDIALS: ``numba.cfunc`` with chainode's cache, made at first use.

    Compiled (or loaded from the cache) when its :attr:`address` is first
    asked for, not at import: a process that never runs CVODE, or runs only
    one kind of chain, compiles or loads none of the others' callbacks.
    """

    def __init__(self, signature, fn, **options):
        self.signature = signature
        self.options = options
        self.py_func = fn
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__
        self._made = None

    @property
    def cfunc(self):
        """The compiled ``numba.cfunc``."""
        if self._made is None:
            self._made = cfunc(self.signature, cache=_CACHE, **self.options)(self.py_func)
        return self._made

    @property
    def address(self) -> int:
        """The address of the compiled C function."""
        return self.cfunc.address


def callback(signature, **options):
    """Decorator: a :class:`Callback` of this C signature (``options``: numba.cfunc's)."""
    return lambda fn: Callback(signature, fn, **options)
