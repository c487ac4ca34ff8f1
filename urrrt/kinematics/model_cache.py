"""Disk cache of a robot's collision geometry: the Pinocchio GeometryModel of its URDF.

Building it reads every collision mesh through assimp and has coal build each mesh's
bounding-volume tree: 0.26 s of a fresh process for the Robotiq UR5 of the MBM problems
(its force sensor and gripper base alone have 43 k and 40 k triangles), 0.02 s for the
stock UR5.  Pinocchio's own binary serialisation (``GeometryModel.saveToBinary`` /
``loadFromBinary``: a boost archive of every geometry object with its placement, parent
joint and frame, mesh path and scale, and of each coal mesh with its vertices, triangles
and bounding-volume tree) reads it back in 0.03 s; rebuilding the trees from cached
vertex arrays would cost more than reading the meshes (the tree build dominates).

The geometry depends only on the URDF text Pinocchio parses, the mesh files it reads and
the libraries that read them.  So the key of a robot's geometry is

- :data:`MODEL_FORMAT` (bumped when the stored layout changes),
- the SHA-256 of this module (the code that calls Pinocchio's builder),
- the pinocchio, coal and assimp versions (parser, tree builder, mesh reader),
- the SHA-256 of the prepared URDF text (:class:`~urrrt.kinematics.urdf.PreparedURDF`:
  absolute mesh paths, mesh scales, every link and joint, continuous joints bounded),
- the path and the SHA-256 of every collision mesh file (a touched file keeps its entry,
  any change of its bytes gets a new key).

An entry is two files in the :data:`KIND` folder: the serialised model under a name of its
own (the key's SHA-1 and a random suffix, never reused), written first, and then, written
atomically (:mod:`urrrt.cache`), an .npz that holds the key and that name.  A reader takes
the model only from the file an .npz of its own key names; an .npz of another key, a
missing or unreadable file is rebuilt and rewritten (older models of the key are then
deleted); a model is stored only if the key taken again after the build is the same (a mesh
rewritten while Pinocchio read it).  ``URRRT_NO_CACHE=1`` builds in memory.  The Robotiq
UR5 entry is 57 MB.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import logging
import os
import uuid
from collections.abc import Callable
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from urrrt.cache import cache_file, cache_root, file_digest, read_npz, sources_digest, write_npz
from urrrt.kinematics.urdf import PreparedURDF

log = logging.getLogger(__name__)

#: Layout version of a stored geometry model, part of every key.
MODEL_FORMAT = 1
#: Cache folder (under the cache root) of the robots' collision geometry models.
KIND = "robot-geometry"
#: Sources of the code that builds the model (relative to the ``urrrt`` package).
SOURCES = ("kinematics/model_cache.py",)


def _assimp_version() -> str:
    try:
        return importlib.metadata.version("cmeel-assimp")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - another build
        return "unknown"


def geometry_key(prepared: PreparedURDF) -> str:
    """The cache key of the collision geometry of ``prepared`` (see the module docstring).

    Raises:
        OSError: a collision mesh file cannot be read.
    """
    parts = [f"robot geometry format {MODEL_FORMAT}", sources_digest(SOURCES),
             f"pinocchio {pin.__version__}", f"coal {coal.__version__}",
             f"assimp {_assimp_version()}",
             "urdf " + hashlib.sha256(prepared.xml.encode()).hexdigest()]
    parts += [f"mesh {mesh} {file_digest(mesh)}" for mesh in prepared.collision_meshes]
    return "|".join(parts)


def cached_geometry(prepared: PreparedURDF,
                    build: Callable[[], pin.GeometryModel]) -> pin.GeometryModel:
    """The collision GeometryModel ``build()`` gives for ``prepared``, read from the disk
    cache when it holds the entry of its key, else built and stored.

    Raises:
        whatever ``build`` raises.
    """
    if cache_root() is None:
        return build()
    try:
        key = geometry_key(prepared)
    except OSError as exc:  # a mesh that cannot be read: let the builder say so
        log.debug("robot geometry not cached: %s", exc)
        return build()
    index = cache_file(KIND, key)
    assert index is not None  # the cache is on
    stored = read_npz(index)
    if stored is not None:
        geom = _read(index, key, stored)
        if geom is not None:
            return geom
    geom = build()
    try:
        unchanged = geometry_key(prepared) == key
    except OSError:
        unchanged = False
    if unchanged:  # a mesh rewritten while it was read is not stored under its old digest
        _write(index, key, geom)
    return geom


def _read(index: Path, key: str, stored: dict[str, np.ndarray]) -> pin.GeometryModel | None:
    try:
        if str(stored["key"]) != key:
            return None
        name = str(stored["model"])
    except (KeyError, ValueError) as exc:
        log.debug("robot geometry cache %s has another layout: %s", index, exc)
        return None
    if Path(name).name != name or not name.startswith(index.stem + "."):
        log.debug("robot geometry cache %s names a foreign file %r", index, name)
        return None
    geom = pin.GeometryModel()
    try:
        geom.loadFromBinary(str(index.with_name(name)))
    except (RuntimeError, OSError, ValueError) as exc:  # boost archive errors: RuntimeError
        log.debug("robot geometry cache file %s unreadable: %s", name, exc)
        return None
    return geom


def _write(index: Path, key: str, geom: pin.GeometryModel) -> None:
    """Store ``geom`` under ``key``: its binary file first, then the .npz naming it; the
    key's older binary files are then deleted.  A cache that cannot be written is skipped."""
    name = f"{index.stem}.{os.getpid()}.{uuid.uuid4().hex}.bin"
    target = index.with_name(name)
    try:
        index.parent.mkdir(parents=True, exist_ok=True)
        geom.saveToBinary(str(target))
    except (OSError, RuntimeError) as exc:
        log.debug("robot geometry cache file %s not written: %s", target, exc)
        with contextlib.suppress(OSError):
            target.unlink()
        return
    write_npz(index, {"key": np.array(key), "model": np.array(name)})
    stored = read_npz(index)
    ours = stored is not None and str(stored.get("model")) == name
    for old in index.parent.glob(f"{index.stem}.*.bin"):
        # ours when another writer's .npz won (or none was written), else the others:
        # a reader that finds its file gone rebuilds
        if (old.name == name) != ours:
            with contextlib.suppress(OSError):
                old.unlink()
