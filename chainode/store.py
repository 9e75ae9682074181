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
import os

__all__ = ["atomic_write", "remove_stale_temporaries", "key_of", "Store"]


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


def key_of(params: dict, length: int = 24) -> str:
    """A hash of ``params`` (JSON, keys sorted): the record's file name."""
    blob = json.dumps(params, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:length]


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
        """The record, or None if absent or unreadable (a damaged record is recomputed)."""
        try:
            with open(self.path(key)) as fh:
                return json.load(fh)
        except (OSError, ValueError):
            return None

    def put(self, key: str, record: dict) -> str:
        """Write a record atomically; returns its path."""
        path = self.path(key)
        with atomic_write(path, "w") as fh:
            json.dump(record, fh, allow_nan=True, default=_plain)
        return path
