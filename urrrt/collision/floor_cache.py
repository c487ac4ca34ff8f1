"""Disk cache of the robot's self-pair floors (:func:`urrrt.collision.checker.self_pair_floors`
and :func:`~urrrt.collision.checker.self_pair_cell_floors`).

Building them takes thousands of exact coal distances: ~0.4 s of CPU for the UR5, 5-6 s
for the Robotiq UR5 of the MBM problems, in every fresh process.  A floor is a proven lower
bound of a self pair's distance; one read back for inputs it was not built from could be
too high and make a colliding pair "free".  So the key of a stored set covers everything
the floors are computed from:

- :data:`FLOOR_FORMAT` (bumped when the stored layout changes),
- the SHA-256 of the source files that compute them (:data:`SOURCES`: the floors, the solids
  of revolution, the exact pair queries, the mesh triangles, the joint axes and limits),
- the coal, numpy and pinocchio versions,
- the floor constants the caller passes (steps, tolerances, cells),
- the kinematic chain: per joint its type, parent, placement (SE3 bytes), axis where the
  type does not fix it, and the position limits (the model's and the Robot's),
- per self pair (first, second geometry) of the set: both geometries' parent joint,
  placement in it (SE3 bytes) and shape: a mesh's :func:`~urrrt.collision.pack_cache.mesh_key`
  (file digest, scale, loader versions), a primitive's type and parameters,
- the caller's extra bytes (the weight rows of the one-joint floors).

Self pairs are unpadded (:class:`~urrrt.collision.pairs.PairQueries`), so the scene's
padding does not enter.  A geometry that is neither a mesh read from a file nor a known
primitive has no key: the set is then built in memory only.  The file is an .npz written
atomically (:mod:`urrrt.cache`) that stores the key; a file whose key or layout does not
match is rebuilt and rewritten, never trusted.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

from urrrt.cache import cache_file, cache_root, read_npz, write_npz
from urrrt.collision.pack_cache import f64_bytes as _f64
from urrrt.collision.pack_cache import mesh_key, primitive_key, source_digest

log = logging.getLogger(__name__)

#: Layout version of a stored floor set, part of every key.
FLOOR_FORMAT = 1
#: Cache folder (under the cache root) of the floor sets.
KIND = "self-pair-floors"
#: Sources of the code that computes the floors (relative to the ``urrrt`` package).
SOURCES = ("collision/checker.py", "collision/revolve.py", "collision/pairs.py",
           "collision/scene.py", "collision/bvh.py", "collision/pack_cache.py",
           "collision/floor_cache.py", "kinematics/robot.py")


def shape_key(obj: pin.GeometryObject) -> str | None:
    """A geometry's shape as a key: its mesh key, or a primitive's type and parameters
    (exact float bytes), or None (another shape: not cached)."""
    return mesh_key(obj) or primitive_key(obj.geometry)


def floor_key(model: pin.Model, q_lower: np.ndarray, q_upper: np.ndarray,
              gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]],
              constants: dict[str, float], extra: bytes = b"") -> str | None:
    """The key of the floors of the self pairs ``pairs`` (first, second geometry of
    ``gm``) of the robot ``model`` with limits ``q_lower``, ``q_upper`` (J,) rad, or None
    when a geometry has no :func:`shape_key` or the cache is off."""
    if cache_root() is None:
        return None
    h = hashlib.sha256()

    def add(*parts: bytes | str) -> None:
        for part in parts:
            h.update(part.encode() if isinstance(part, str) else part)
            h.update(b"\0")

    add(f"floor format {FLOOR_FORMAT}", source_digest(SOURCES), f"coal {coal.__version__}",
        f"numpy {np.__version__}", f"pinocchio {pin.__version__}")
    add(*(f"{name}={float(value)!r}" for name, value in sorted(constants.items())))
    add(f"joints {model.njoints}", _f64(model.lowerPositionLimit), _f64(model.upperPositionLimit),
        _f64(q_lower), _f64(q_upper))
    for j in range(model.njoints):
        joint = model.joints[j]
        add(joint.shortname(), f"parent {model.parents[j]} q {joint.idx_q} nq {joint.nq}",
            _f64(model.jointPlacements[j].homogeneous))
        if j > 0 and "Unaligned" in joint.shortname():
            add(_f64(joint.extract().axis))
    shapes: dict[int, str] = {}
    for first, second in pairs:
        add(f"pair {first} {second}")
        for g in (first, second):
            if g not in shapes:
                shape = shape_key(gm.geometryObjects[g])
                if shape is None:
                    return None
                shapes[g] = shape
            obj = gm.geometryObjects[g]
            add(shapes[g], f"joint {obj.parentJoint}", _f64(obj.placement.homogeneous))
    add(extra)
    return f"{KIND}|{h.hexdigest()}"


def read_floors(key: str | None) -> dict[str, np.ndarray] | None:
    """The arrays stored under ``key`` (without it), or None (no key, no file, another
    key or an unreadable file: the caller rebuilds)."""
    stored = read_npz(None if key is None else cache_file(KIND, key))
    if stored is None:
        return None
    try:
        if str(stored.pop("key")) == key:
            return stored
    except (KeyError, ValueError) as exc:
        log.debug("self-pair floor cache for %s has another layout: %s", key, exc)
    return None


def write_floors(key: str | None, arrays: dict[str, np.ndarray]) -> None:
    """Store ``arrays`` under ``key`` (nothing without a key)."""
    if key is not None:
        write_npz(cache_file(KIND, key), {"key": np.array(key), **arrays})
