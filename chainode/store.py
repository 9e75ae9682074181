"""Files that are whole or absent: atomic writes, and the litter of killed writes removed.

Every file chainode keeps between runs (the studies' cache, the sweeps'
case records and tables) is written through :func:`atomic_write`: to a
temporary ``<name>.<pid>.tmp`` in the same directory, flushed, then renamed
into place, so a reader sees the old file or the new one, never half of
one.  A write killed before its rename (SIGKILL, power loss) leaves only
its temporary file; :func:`remove_stale_temporaries` removes those whose
writer no longer runs (a live writer's is kept).

:class:`Store` is a directory of records keyed by a hash of everything that
determines them (:func:`key_of`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os

import numpy as np

__all__ = ["atomic_write", "remove_stale_temporaries", "canonical", "digest", "key_of", "Store"]


@contextlib.contextmanager
def atomic_write(path: str, mode: str = "wb"):
    """Open a temporary file for writing; on success it replaces ``path``."""
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with open(tmp, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def file_mode() -> int:
    """The mode a new file gets from ``open()``: 0o666 less the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(folder: str) -> int:
    """Remove ``*.<pid>.tmp`` files of writers that no longer run; returns how many."""
    removed = 0
    for name in os.listdir(folder):
        parts = name.split(".")
        if len(parts) < 3 or parts[-1] != "tmp" or not parts[-2].isdigit():
            continue
        if int(parts[-2]) != os.getpid() and not _alive(int(parts[-2])):
            with contextlib.suppress(OSError):
                os.remove(os.path.join(folder, name))
                removed += 1
    return removed


def canonical(obj):
    """``obj`` in one JSON form per value: what a key is hashed from.

    Numbers become floats (``1 == 1.0`` and ``np.float32(0.5) == 0.5`` give
    one key; an integer too large for a float's 53 bits keeps its digits),
    numpy arrays and tuples become full-precision lists (never numpy's
    abbreviated text: two arrays that differ anywhere differ here), mapping
    keys become strings.  Anything else is a ``TypeError`` naming its type
    (a key must not depend on a ``repr``).
    """
    if obj is None or isinstance(obj, (bool, np.bool_, str)):
        return bool(obj) if isinstance(obj, np.bool_) else obj
    if isinstance(obj, (int, np.integer)):
        i = int(obj)
        return float(i) if abs(i) <= 2**53 else f"int:{i}"
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else f"float:{x!r}"
    if isinstance(obj, np.ndarray):
        return [canonical(v) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in obj.items()}
    if isinstance(obj, slice):
        return {"slice": [canonical(obj.start), canonical(obj.stop), canonical(obj.step)]}
    raise TypeError(f"values of type {type(obj).__name__} cannot be part of a store key")


def digest(obj) -> str:
    """SHA-256 (hex) of :func:`canonical` ``obj`` as sorted JSON (floats by ``repr``: exact)."""
    blob = json.dumps(canonical(obj), sort_keys=True, allow_nan=False).encode()
    return hashlib.sha256(blob).hexdigest()


def key_of(params: dict, length: int = 24) -> str:
    """A hash of ``params`` in :func:`canonical` form: the record's file name."""
    return digest(params)[:length]


def _plain(obj):
    """Numpy scalars and arrays as JSON numbers and lists."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


class Store:
    """A directory of JSON records ``<key>.json``, each written atomically.

    Parameters
    ----------
    folder : str
        Created if absent; a path that is a file, or a directory that cannot
        be written, raises a ``ValueError`` naming it.
    """

    def __init__(self, folder: str, name: str = "store"):
        self.folder = os.fspath(folder)
        if os.path.exists(self.folder) and not os.path.isdir(self.folder):
            raise ValueError(f"{name}: {self.folder!r} is a file, not a directory")
        try:
            os.makedirs(self.folder, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"{name}: cannot create {self.folder!r} ({exc.strerror})") from None
        if not os.access(self.folder, os.W_OK | os.X_OK):
            raise ValueError(f"{name}: the directory {self.folder!r} is not writable")
        #: temporary files of killed writes, removed on opening
        self.litter = remove_stale_temporaries(self.folder)

    def path(self, key: str, ext: str = ".json") -> str:
        """The file of a record."""
        return os.path.join(self.folder, key + ext)

    def keys(self) -> set[str]:
        """Keys of the complete JSON records."""
        return {f[:-5] for f in os.listdir(self.folder) if f.endswith(".json")}

    def get(self, key: str):
        """The record, or None if absent, unreadable or not the one its name says.

        A record is kept only if its checksum (over everything in it, see
        :meth:`put`) matches and, where it names a key, that key is its file
        name: a damaged, edited or misplaced record is recomputed.
        """
        try:
            with open(self.path(key)) as fh:
                rec = json.load(fh)
        except (OSError, ValueError):
            return None
        if not isinstance(rec, dict) or rec.get("key", key) != key:
            return None
        body = {k: v for k, v in rec.items() if k != "checksum"}
        try:
            if rec.get("checksum") != digest(body):
                return None
        except TypeError:
            return None
        return body

    def put(self, key: str, record: dict) -> str:
        """Write a record atomically with a checksum of its content; returns its path."""
        body = {k: v for k, v in record.items() if k != "checksum"}
        body = json.loads(json.dumps(body, allow_nan=True, default=_plain))
        path = self.path(key)
        with atomic_write(path, "w") as fh:
            json.dump(dict(body, checksum=digest(body)), fh, allow_nan=True)
        return path
