"""The user's disk cache of derived data (robot geometry packs, decimated replay meshes).

Everything in it is derived from input files and rebuilt when missing, so it is always
safe to delete.  It lives in ``$URRRT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/urrrt``,
else ``~/.cache/urrrt``; ``URRRT_NO_CACHE=1`` turns it off (everything is built in memory
and nothing is read or written).  Each kind of data has its own folder.

Files are written whole into a temporary file of a unique name in the same folder and
then renamed over the target (:func:`os.replace`, atomic on POSIX), so a reader sees a
complete old file or a complete new one, and concurrent writers (many batch workers
building the same robot) never interleave: the last rename wins with identical content.
A file that cannot be read (partial, corrupt, another format) counts as missing.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import uuid
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

#: Environment variable naming the cache folder (overrides ``XDG_CACHE_HOME``).
CACHE_DIR_ENV = "URRRT_CACHE_DIR"
#: Environment variable that turns the disk cache off when set to anything but "" or "0".
NO_CACHE_ENV = "URRRT_NO_CACHE"


def cache_root() -> Path | None:
    """The cache folder (not created here), or None when the cache is turned off."""
    if os.environ.get(NO_CACHE_ENV, "") not in ("", "0"):
        return None
    explicit = os.environ.get(CACHE_DIR_ENV)
    if explicit:
        return Path(explicit)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "urrrt"


def cache_file(kind: str, key: str, suffix: str = ".npz") -> Path | None:
    """The file of ``key`` in the ``kind`` folder (named by the key's SHA-1), or None when
    the cache is off."""
    root = cache_root()
    if root is None:
        return None
    return root / kind / (hashlib.sha1(key.encode()).hexdigest() + suffix)


def read_npz(path: Path | None) -> dict[str, np.ndarray] | None:
    """Every array of an .npz file, or None if it is missing or unreadable (logged at
    debug level: a damaged cache file is rebuilt, never an error)."""
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        log.debug("cache file %s unreadable: %s", path, exc)
        return None


def write_npz(path: Path | None, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` atomically (a unique temporary file, then
    :func:`os.replace`); a cache that cannot be written is skipped (logged at debug level)."""
    if path is None:
        return
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex}.tmp.npz")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            np.savez(fh, **dict(arrays))  # type: ignore[arg-type]
        os.replace(tmp, path)
    except OSError as exc:
        log.debug("cache file %s not written: %s", path, exc)
        with contextlib.suppress(OSError):
            tmp.unlink()


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sources_digest(sources: Sequence[str]) -> str:
    """SHA-256 (hex) of the ``sources`` files (paths relative to the ``urrrt`` package),
    for keys that must change with the code that builds an entry."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for rel in sources:
        h.update(rel.encode() + b"\0" + (root / rel).read_bytes() + b"\0")
    return h.hexdigest()
