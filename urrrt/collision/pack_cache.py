"""Disk cache of the robot mesh packs: each URDF mesh's sphere cover, hull, surface
samples, sphere tree and convex pieces, built once per mesh file and code version.

A fresh process otherwise rebuilds them from the meshes on every run (0.2-0.4 s of CPU
for the UR5, 1.3 s for the Robotiq UR5 of the MBM problems; reading them takes 0.014 and
0.045 s).  A pack depends only on the
coal geometry pinocchio loaded, which depends only on the mesh file's bytes, its scale
and the loader, and on the code that builds it.  So the key of one mesh is

- :data:`PACK_FORMAT` (bumped when the stored layout changes),
- the SHA-256 of the source files that build the pack (:data:`BUILDER_SOURCES`: any edit
  of them invalidates every entry, so a stale pack can never meet newer code),
- the coal, numpy and scipy versions (the hulls come from coal's and scipy's qhull, every
  float from numpy),
- the geometry's class and scale, and the SHA-256 of the mesh file's bytes (a touched or
  copied file keeps its entry, any change of its content gets a new one; hashing the
  5 MB of the Robotiq meshes takes ~10 ms).

A primitive geometry (the ``ee_link`` box, a tool) is keyed on the same versions and
its type and parameters (exact float bytes): building its pack takes microseconds, but
its hull needs scipy.spatial, whose import costs a fresh process 0.3 s.  The file format
is an .npz written atomically (:mod:`urrrt.cache`), which
also stores the key: a file whose key or layout does not match is rebuilt and rewritten.
A pack's arrays are stored as one blob and its layout (:func:`urrrt.cache.join_arrays`:
reading 25 .npz members per pack cost the MBM robot 0.15 s); they come back with the
dtype, shape and bytes they were built with.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import coal
import numpy as np
import pinocchio as pin
import scipy

from urrrt.cache import (
    cache_file,
    cache_root,
    file_digest,
    join_arrays,
    read_npz,
    sources_digest,
    split_arrays,
    write_npz,
)
from urrrt.collision.bvh import MeshTree
from urrrt.collision.pieces import MeshPieces

log = logging.getLogger(__name__)

#: Layout version of a stored pack, part of every key.
PACK_FORMAT = 2
#: Cache folder (under the cache root) of the mesh packs.
KIND = "geometry-packs"
#: Sources of the code that builds a pack (relative to the ``urrrt`` package).
BUILDER_SOURCES = ("collision/checker.py", "collision/bvh.py", "collision/pieces.py")
#: Parameters of coal's primitive shapes, by attribute name.
PRIMITIVE_FIELDS = ("halfSide", "radius", "halfLength", "radii", "n", "d")
PRIMITIVES = (coal.Box, coal.Sphere, coal.Cylinder, coal.Capsule, coal.Cone, coal.Ellipsoid,
              coal.Halfspace, coal.Plane)
#: The record type of each nested pack field.
NESTED: dict[str, type] = {"tree": MeshTree, "pieces": MeshPieces}

P = TypeVar("P")


def source_digest(sources: Sequence[str] = BUILDER_SOURCES) -> str:
    """SHA-256 (hex) of the ``sources`` files (relative to the ``urrrt`` package)."""
    return sources_digest(sources)


def mesh_key(obj: pin.GeometryObject, code: str | None = None) -> str | None:
    """The cache key of a robot geometry's pack, or None when it is not a mesh read from
    a file (then it is not cached).  ``code``: the builder sources' digest, if known."""
    path = Path(obj.meshPath) if obj.meshPath else None
    if not isinstance(obj.geometry, coal.BVHModelBase) or path is None or not path.is_file():
        return None
    scale = ",".join(f"{s:.17g}" for s in np.asarray(obj.meshScale, dtype=float))
    return "|".join([f"pack format {PACK_FORMAT}", code or source_digest(),
                     f"coal {coal.__version__}", f"numpy {np.__version__}",
                     f"scipy {scipy.__version__}",
                     type(obj.geometry).__name__, scale, file_digest(path)])


def primitive_key(geom: Any) -> str | None:
    """A coal primitive's type and parameters (exact float bytes) as a key, or None for
    another shape."""
    if not isinstance(geom, PRIMITIVES):
        return None
    fields = [f"{name}={f64_bytes(getattr(geom, name)).hex()}" for name in PRIMITIVE_FIELDS
              if hasattr(geom, name)]
    return "|".join([type(geom).__name__, *fields])


def pack_key(obj: pin.GeometryObject, code: str | None = None) -> str | None:
    """The cache key of a robot geometry's pack: its :func:`mesh_key`, or for a primitive
    the same versions with its :func:`primitive_key`; None for another shape."""
    key = mesh_key(obj, code)
    shape = primitive_key(obj.geometry)
    if key is not None or shape is None:
        return key
    return "|".join([f"pack format {PACK_FORMAT}", code or source_digest(),
                     f"coal {coal.__version__}", f"numpy {np.__version__}",
                     f"scipy {scipy.__version__}", shape])


def f64_bytes(value: Any) -> bytes:
    """The bytes of ``value`` as contiguous float64 (exact, for keys)."""
    return np.ascontiguousarray(np.asarray(value, dtype=np.float64)).tobytes()


def _fields(record: Any) -> tuple[str, ...]:
    if dataclasses.is_dataclass(record):
        return tuple(f.name for f in dataclasses.fields(record))
    return record._fields


def encode(pack: Any) -> dict[str, np.ndarray]:
    """The arrays of a pack record (NamedTuple or dataclass of arrays, floats, None and
    the records of :data:`NESTED`), named ``field`` or ``field.subfield``."""
    out: dict[str, np.ndarray] = {}
    for name in _fields(pack):
        value = getattr(pack, name)
        if value is None:
            continue
        if name in NESTED:
            out.update({f"{name}.{sub}": getattr(value, sub) for sub in _fields(value)})
        elif isinstance(value, float):
            out[f"{name}:float"] = np.array(value, dtype=np.float64)
        else:
            out[name] = value
    return out


def decode(arrays: dict[str, np.ndarray], pack_type: Callable[..., P]) -> P:
    """The pack record of :func:`encode`'s arrays (KeyError/TypeError if they do not
    match ``pack_type``'s fields)."""
    values: dict[str, Any] = {}
    nested: dict[str, dict[str, np.ndarray]] = {}
    for name, arr in arrays.items():
        if "." in name:
            top, sub = name.split(".", 1)
            nested.setdefault(top, {})[sub] = arr
        elif name.endswith(":float"):
            values[name[: -len(":float")]] = float(arr)
        else:
            values[name] = arr
    for top, subs in nested.items():
        values[top] = NESTED[top](**subs)
    return pack_type(**values)


def cached_packs(objs: Sequence[pin.GeometryObject], build: Callable[[Any], P],
                 pack_type: Callable[..., P]) -> tuple[P, ...]:
    """``build(obj.geometry)`` of every geometry object, each read from the disk cache
    when it holds it, else built and stored (see the module docstring for the key)."""
    if cache_root() is None:
        return tuple(build(obj.geometry) for obj in objs)
    code = source_digest()
    return tuple(_cached_pack(obj, pack_key(obj, code), build, pack_type) for obj in objs)


def _cached_pack(obj: pin.GeometryObject, key: str | None, build: Callable[[Any], P],
                 pack_type: Callable[..., P]) -> P:
    path = None if key is None else cache_file(KIND, key)
    stored = read_npz(path)
    if stored is not None:
        try:
            if str(stored.pop("key")) == key:
                return decode(split_arrays(stored), pack_type)
        except (KeyError, TypeError, ValueError) as exc:
            log.debug("geometry pack cache %s has another layout: %s", path, exc)
    pack = build(obj.geometry)
    if path is not None:
        write_npz(path, {"key": np.array(key), **join_arrays(encode(pack))})
    return pack
