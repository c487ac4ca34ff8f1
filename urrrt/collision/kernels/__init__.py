"""Numba kernels of the certified motion checker (private; see :mod:`urrrt.collision.checker`).

Every bound computed here is a *lower* bound of the exact distance between a robot
collision mesh and an obstacle (or another link), minus padding; the only collision
verdicts taken here are exact.  What cannot be decided is handed back to coal.

Modules, by job:

* :mod:`~urrrt.collision.kernels.layout`: the typed boundary (the packed scene
  :class:`Model`, the scratch :class:`Workspace`, verdicts, named state and
  statistics slots, :func:`make_workspace`, :func:`pack_args`);
* :mod:`~urrrt.collision.kernels.geometry`: forward kinematics, box distances;
* :mod:`~urrrt.collision.kernels.gjk`: hull support functions, simplex, GJK lower bound;
* :mod:`~urrrt.collision.kernels.bounds`: sphere, hull and floor bounds, the exact
  "surface point inside an obstacle" verdict;
* :mod:`~urrrt.collision.kernels.bvh`: the exact mesh tier (a mesh's triangle tree
  against one obstacle);
* :mod:`~urrrt.collision.kernels.pieces`: the piece bound of a self pair (two meshes'
  convex pieces);
* :mod:`~urrrt.collision.kernels.groups`: the broad phase, a robot geometry against a
  group of many obstacles;
* :mod:`~urrrt.collision.kernels.certify`: the certificate's kernels
  :func:`certify_motion`, :func:`check_config`, :func:`sphere_bounds_at`;
* :mod:`~urrrt.collision.kernels.search`: RRT-Connect's search loop on
  :func:`certify_motion` (:func:`~urrrt.collision.kernels.search.rrt_connect_search`,
  driven by :mod:`urrrt.planning.compiled`);
* :mod:`~urrrt.collision.kernels.shortcut`: the shortcut's pruning and random
  shortcutting on :func:`certify_motion`
  (:func:`~urrrt.collision.kernels.shortcut.shortcut_run`, driven by
  :mod:`urrrt.planning.shortcut`);
* :mod:`~urrrt.collision.kernels.entry`: the one entry point Python calls,
  :func:`~urrrt.collision.kernels.entry.run`, which runs one of
  :func:`certify_motion`, :func:`check_config`, :func:`sphere_bounds_at`, the search
  and the shortcut, so that the certificate is compiled, cached and loaded once;
* :mod:`~urrrt.collision.kernels.cache`: keeps numba's on-disk cache fresh for the
  package as a whole.
"""

from __future__ import annotations

from pathlib import Path

from urrrt.collision.kernels.cache import drop_stale, is_cached
from urrrt.collision.kernels.certify import certify_motion, check_config, sphere_bounds_at
from urrrt.collision.kernels.groups import group_member_bounds
from urrrt.collision.kernels.layout import (
    COLLIDES,
    FREE,
    N_STATE,
    N_STATS,
    PAIR_BOX,
    PAIR_GROUP,
    PAIR_PLANE,
    PAIR_SELF,
    SHAPE_BOUNDED,
    SHAPE_CYLINDER,
    SHAPE_ROUNDED_BOX,
    ST_NODE,
    ST_PAIR,
    STAT_BUDGET_OUT,
    STAT_CONFIGS,
    STAT_END_REUSED,
    STAT_HULL_BOUNDS,
    STAT_INHERITED,
    STAT_MESH_BOUNDS,
    STAT_MESH_BUDGET_OUT,
    STAT_MESH_CLEARED,
    STAT_MESH_COLLIDES,
    STAT_MESH_TRIANGLES,
    STAT_PIECE_BOUNDS,
    STAT_PIECE_CLEARED,
    STAT_SEGMENTS,
    STAT_START_KEPT,
    STAT_UNDECIDED_BOX,
    STAT_UNDECIDED_PLANE,
    STAT_UNDECIDED_SELF,
    TOO_CLOSE,
    UNDECIDED,
    BvhPack,
    HullPack,
    Model,
    ObstaclePack,
    PairPack,
    PiecePack,
    RobotPack,
    SurfacePack,
    Workspace,
    make_workspace,
    pack_args,
)

# Before any kernel runs in this process (numba loads a cached kernel at its first call).
_cache_path = certify_motion.stats.cache_path
if _cache_path is not None:
    drop_stale(Path(__file__).parent, Path(_cache_path))

__all__ = [
    "COLLIDES",
    "FREE",
    "N_STATE",
    "N_STATS",
    "PAIR_BOX",
    "PAIR_GROUP",
    "PAIR_PLANE",
    "PAIR_SELF",
    "SHAPE_BOUNDED",
    "SHAPE_CYLINDER",
    "SHAPE_ROUNDED_BOX",
    "STAT_BUDGET_OUT",
    "STAT_CONFIGS",
    "STAT_END_REUSED",
    "STAT_START_KEPT",
    "STAT_HULL_BOUNDS",
    "STAT_INHERITED",
    "STAT_MESH_BOUNDS",
    "STAT_MESH_BUDGET_OUT",
    "STAT_MESH_CLEARED",
    "STAT_MESH_COLLIDES",
    "STAT_MESH_TRIANGLES",
    "STAT_PIECE_BOUNDS",
    "STAT_PIECE_CLEARED",
    "STAT_SEGMENTS",
    "STAT_UNDECIDED_BOX",
    "STAT_UNDECIDED_PLANE",
    "STAT_UNDECIDED_SELF",
    "ST_NODE",
    "ST_PAIR",
    "TOO_CLOSE",
    "UNDECIDED",
    "BvhPack",
    "PiecePack",
    "HullPack",
    "Model",
    "ObstaclePack",
    "PairPack",
    "RobotPack",
    "SurfacePack",
    "Workspace",
    "certify_motion",
    "group_member_bounds",
    "check_config",
    "is_cached",
    "make_workspace",
    "pack_args",
    "sphere_bounds_at",
]
