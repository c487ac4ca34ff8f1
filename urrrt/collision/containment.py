"""One solid wholly inside another: the case a surface-distance check cannot see.

coal, pinocchio and the certificate treat a mesh as its surface, so a link or an obstacle
lying wholly inside another's closed solid (the 1 cm ``ee_link`` box inside the
``forearm_link`` mesh, say) counts as free although no real arm can be there.

The argument (docs/collision.md): if the surfaces of two closed solids A and B do not
touch, then A is inside B, B is inside A, or they are disjoint; and one point of A's
surface tells which: it is inside B exactly when A is.  A continuous motion whose surfaces
never touch cannot move one solid into another, so it is enough to test the ends of a
motion: every certified path from a configuration with nothing contained stays so.
:func:`contained` therefore expects a configuration that is already collision-free.

Exact point tests: box, sphere, cylinder, capsule, half-space (coal's shapes), and a
closed mesh by :meth:`trimesh.Trimesh.contains` (ray parity).  A mesh that is not
watertight has no inside: it is skipped (as the solid that might contain; its vertex is
still tested inside the others), and so is any other coal geometry.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

#: Per coal BVH mesh (by identity, kept while it lives): its watertight trimesh, or None.
_MESHES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Inside:
    """Geometry ``inner`` (robot link or obstacle name) lies inside the closed solid of
    ``outer`` at one configuration."""

    inner: str
    outer: str

    def __str__(self) -> str:
        return f"{self.inner} inside {self.outer}"


def _trimesh(geom):
    """The watertight trimesh of a coal BVH mesh (built once per mesh), or None."""
    try:
        return _MESHES[geom]
    except (KeyError, TypeError):
        pass
    import trimesh

    from urrrt.collision.bvh import mesh_triangles

    mesh = trimesh.Trimesh(np.asarray(geom.vertices(), dtype=float), mesh_triangles(geom),
                           process=True)
    out = mesh if mesh.is_watertight else None
    try:
        _MESHES[geom] = out
    except TypeError:  # not weak-referenceable: built again next time
        pass
    return out


def surface_point(geom) -> np.ndarray | None:
    """One point (3,) m of the geometry's surface in its own frame (None: unbounded or
    unknown)."""
    if isinstance(geom, coal.BVHModelBase):
        return np.asarray(geom.vertices(), dtype=float)[0]
    if isinstance(geom, coal.ConvexBase):
        return np.asarray(geom.points(), dtype=float)[0]
    if isinstance(geom, coal.Box):
        return np.asarray(geom.halfSide, dtype=float).copy()
    if isinstance(geom, coal.Sphere):
        return np.array([float(geom.radius), 0.0, 0.0])
    if isinstance(geom, coal.Cylinder):
        return np.array([float(geom.radius), 0.0, float(geom.halfLength)])
    if isinstance(geom, coal.Capsule):
        return np.array([float(geom.radius), 0.0, 0.0])
    return None


def point_inside(geom, p: np.ndarray, center: np.ndarray, half: np.ndarray) -> bool:
    """True if the point p (3,) m, in the geometry's frame, lies in its closed solid.

    ``center``, ``half`` (3,) m: a box around the geometry in its frame (the pre-filter).
    False for a geometry whose inside cannot be told (a mesh that is not watertight, a
    convex hull, anything else).
    """
    if isinstance(geom, coal.Halfspace):
        return float(np.dot(np.asarray(geom.n, float), p)) <= float(geom.d)
    if np.any(np.abs(p - center) > half):
        return False
    if isinstance(geom, coal.Box):
        return True  # the pre-filter box is the box itself
    if isinstance(geom, coal.Sphere):
        return float(p @ p) <= float(geom.radius) ** 2
    if isinstance(geom, coal.Cylinder):
        return (abs(p[2]) <= float(geom.halfLength)
                and p[0] ** 2 + p[1] ** 2 <= float(geom.radius) ** 2)
    if isinstance(geom, coal.Capsule):
        z = min(max(float(p[2]), -float(geom.halfLength)), float(geom.halfLength))
        return p[0] ** 2 + p[1] ** 2 + (p[2] - z) ** 2 <= float(geom.radius) ** 2
    if isinstance(geom, coal.BVHModelBase):
        mesh = _trimesh(geom)
        return mesh is not None and bool(mesh.contains(p[None, :])[0])
    return False


@dataclass(frozen=True, eq=False)
class _Static:
    """What :func:`contained` needs of a scene that does not depend on q."""

    objs: tuple  # every geometry object (Scene.geometry_objects)
    points: np.ndarray  # (G, 3) m, one surface point per geometry, its frame (0: none)
    has_point: np.ndarray  # (G,) bool
    center: np.ndarray  # (G, 3) m, local box centres
    half: np.ndarray  # (G, 3) m, local box half extents (inf: unbounded)
    R: np.ndarray  # (G, 3, 3) rotations, the obstacles' filled in
    t: np.ndarray  # (G, 3) m translations, the obstacles' filled in
    pairs: np.ndarray  # (P, 2) geometry indices of the checked pairs
    inner: np.ndarray  # (2P,) both orders: pairs[:, 0] then pairs[:, 1]
    outer: np.ndarray  # (2P,)


#: Per Scene (kept while it lives; a Scene is read-only, so never stale).
_SCENES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _static(scene) -> _Static:
    st = _SCENES.get(scene)
    if st is not None:
        return st
    from urrrt.collision.pairs import local_box

    objs = scene.geometry_objects
    n_robot = scene.n_robot_geoms
    robot_c, robot_h = scene._boxes  # the robot geometries' local boxes
    obstacle_boxes = [local_box(o.geometry) for o in objs[n_robot:]]
    center = np.concatenate([robot_c, np.array([c for c, _ in obstacle_boxes]).reshape(-1, 3)])
    half = np.concatenate([robot_h, np.array([h for _, h in obstacle_boxes]).reshape(-1, 3)])
    points = [surface_point(o.geometry) for o in objs]
    R = np.zeros((len(objs), 3, 3))
    t = np.zeros((len(objs), 3))
    poses = scene.obstacle_geometry.poses
    R[n_robot:], t[n_robot:] = poses[:, :3, :3], poses[:, :3, 3]
    pairs = np.array(scene.collision_pairs, dtype=np.int64).reshape(-1, 2)
    st = _Static(objs, np.array([np.zeros(3) if p is None else p for p in points]).reshape(-1, 3),
                 np.array([p is not None for p in points], dtype=bool), center, half, R, t,
                 pairs, np.concatenate([pairs[:, 0], pairs[:, 1]]),
                 np.concatenate([pairs[:, 1], pairs[:, 0]]))
    _SCENES[scene] = st
    return st


def contained(scene, q: np.ndarray) -> list[Inside]:
    """Every checked collision pair of ``scene`` (self, tool and robot-obstacle pairs, as
    ``scene.collision_pairs`` lists them) where one geometry lies inside the other's
    closed solid at q (6,) rad.

    q should be collision-free (``scene.is_valid``): then one surface point of each
    geometry decides (see the module docstring).  Cost: one vectorised box pre-filter
    of every pair in both directions; an exact test (trimesh's ray test for a mesh) only
    for a point inside the other's box.
    """
    st = _static(scene)
    model = scene.robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    R, t = st.R.copy(), st.t.copy()
    for g in range(scene.n_robot_geoms):
        M = data.oMi[st.objs[g].parentJoint] * st.objs[g].placement
        R[g], t[g] = M.rotation, M.translation
    world_p = np.einsum("gij,gj->gi", R, st.points) + t
    pairs, inner, outer = st.pairs, st.inner, st.outer
    center, half = st.center, st.half
    # the inner surface point in the outer geometry's frame: R^T (p - t)
    p_out = np.einsum("kji,kj->ki", R[outer], world_p[inner] - t[outer])
    near = st.has_point[inner] & np.all(np.abs(p_out - center[outer]) <= half[outer], axis=1)
    objs = st.objs
    found: list[Inside] = []
    seen: set[int] = set()
    for i in np.flatnonzero(near).tolist():
        k = i % len(pairs)
        a, b = int(inner[i]), int(outer[i])
        if k in seen or not point_inside(objs[b].geometry, p_out[i], center[b], half[b]):
            continue
        seen.add(k)
        contact = scene.pair_names(k)
        names = ((contact.first, contact.second) if a == int(pairs[k, 0])
                 else (contact.second, contact.first))
        found.append(Inside(*names))
    return found


__all__ = ["Inside", "contained", "point_inside", "surface_point"]
