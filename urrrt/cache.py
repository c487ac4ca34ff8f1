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
import json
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


#: Byte alignment of each array in a :func:`join_arrays` blob (a cache line).
BLOB_ALIGN = 64


def join_arrays(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` as two: ``blob``, their bytes one after the other (each at a multiple of
    :data:`BLOB_ALIGN`), and ``layout``, a JSON list of (name, dtype, shape, offset).

    An .npz pays ~0.3 ms per member to read (0.15 s for the 454 arrays of the MBM robot's
    packs) and little per byte; :func:`split_arrays` turns the two back into views.
    """
    layout = []
    parts = []
    offset = 0
    for name, value in arrays.items():
        arr = np.asarray(value)
        if not arr.flags.c_contiguous:  # (np.ascontiguousarray would make a 0-d array 1-d)
            arr = arr.copy(order="C")
        pad = -offset % BLOB_ALIGN
        parts.append(np.zeros(pad, dtype=np.uint8))
        offset += pad
        layout.append([name, arr.dtype.str, list(arr.shape), offset])
        raw = arr.reshape(-1).view(np.uint8)
        parts.append(raw)
        offset += raw.size
    blob = np.concatenate(parts) if parts else np.zeros(0, dtype=np.uint8)
    return {"layout": np.array(json.dumps(layout)), "blob": blob}


def split_arrays(stored: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of :func:`join_arrays`, with their dtype, shape and bytes: C-contiguous,
    aligned, writable views into the blob.

    Raises:
        KeyError, ValueError, TypeError: ``stored`` is not a :func:`join_arrays` result
            (another layout, a damaged file).
    """
    blob = stored["blob"]
    if blob.dtype != np.uint8 or blob.ndim != 1:
        raise ValueError(f"blob of dtype {blob.dtype} and shape {blob.shape}")
    out = {}
    for name, dtype, shape, offset in json.loads(str(stored["layout"])):
        dt = np.dtype(dtype)
        size = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
        if offset % BLOB_ALIGN or offset + size > blob.size:
            raise ValueError(f"array {name!r} at {offset} + {size} outside the blob")
        out[name] = blob[offset: offset + size].view(dt).reshape(shape)
    return out
