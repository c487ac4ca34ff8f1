"""The collision pairs of a scene, and exact coal queries on them.

The robot's own geometries (links, tool, attached parts) live in a pinocchio
``GeometryModel`` with their self pairs.  The static obstacles do not: a
``GeometryModel`` keeps an n x n pair matrix that it resizes on every added object (two
thousand obstacles took 15 s, ten thousand 400 MB), so they are coal geometries at fixed
world placements (:class:`ObstacleGeometry`), and their pairs with the moving robot
geometries are a table (:class:`PairTable`).  Pair k is numbered as it would be in one
model holding everything: the model's self pairs first, then for each moving robot
geometry in order, its pairs with the obstacles in order.

A query (:class:`PairQueries`) places the robot with pinocchio, asks pinocchio for the
self pairs and coal (``coal.collide`` / ``coal.distance``, the same calls pinocchio makes
per pair) for the obstacle pairs.  Only obstacle pairs whose world axis-aligned bounding
boxes are within the query's margin can collide; the others are skipped, which is exact:
two sets whose bounding boxes are farther apart than the margin along an axis are
farther apart than the margin.  All lengths are m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from urrrt.errors import InvalidArgument

#: Every bounding box is grown by this much, m, so that rounding can only add candidates.
AABB_SLACK = 1e-6


class Pair(NamedTuple):
    """One collision pair: geometry indices, robot geometries first, then obstacles
    (``second >= n_robot`` for a robot-obstacle pair)."""

    first: int
    second: int


@dataclass(frozen=True, eq=False)
class ObstacleGeometry:
    """The static obstacles as coal geometries.  Read-only.

    Attributes:
        objects: (n,) world-fixed ``pin.GeometryObject`` per obstacle (parent joint 0;
            ``placement`` is the obstacle's pose in the world).
        transforms: (n,) the same placements as ``coal.Transform3s``.
        poses: (n, 4, 4) the same placements as arrays.
        lo, hi: (n, 3) m, a world axis-aligned box around each obstacle (infinite for a
            half-space).
    """

    objects: tuple[pin.GeometryObject, ...]
    transforms: tuple[coal.Transform3s, ...]
    poses: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def obstacle_geometry(obstacles: Sequence) -> ObstacleGeometry:
    """:class:`ObstacleGeometry` of shapes (``urrrt.collision.shapes``), in their order.

    Boxes, the common case in a large cell, are checked and placed as one array; every
    other shape makes its own geometry and pose (SceneError on a bad value).
    """
    n = len(obstacles)
    geoms: list = [None] * n
    poses = np.zeros((n, 4, 4))
    lo, hi = np.zeros((n, 3)), np.zeros((n, 3))
    boxed = np.zeros(n, dtype=bool)
    fast = [i for i, o in enumerate(obstacles) if type(o).__name__ == "Box"]
    if fast:
        try:
            center = np.array([obstacles[i].center for i in fast], dtype=float).reshape(-1, 3)
            rpy = np.array([obstacles[i].rpy for i in fast], dtype=float).reshape(-1, 3)
            size = np.array([obstacles[i].size for i in fast], dtype=float).reshape(-1, 3)
            ok = bool(np.all(np.isfinite(center)) and np.all(np.isfinite(rpy))
                      and np.all(np.isfinite(size)) and np.all(size > 0))
            ok = ok and len(center) == len(rpy) == len(size) == len(fast)
        except (TypeError, ValueError, OverflowError):
            ok = False
        if ok:
            T = _poses(center, rpy)
            poses[fast] = T
            half = np.einsum("nij,nj->ni", np.abs(T[:, :3, :3]), 0.5 * size)
            lo[fast], hi[fast] = center - half, center + half
            boxed[fast] = True
            for i, s in zip(fast, size.tolist(), strict=True):
                geoms[i] = coal.Box(*s)
    for i, obs in enumerate(obstacles):
        if geoms[i] is None:  # the shape checks its own numbers (SceneError)
            geoms[i] = obs.geometry()
            poses[i] = obs.pose()
        if not boxed[i]:
            lo[i], hi[i] = world_box(geoms[i], poses[i])
    transforms = tuple(coal.Transform3s(T[:3, :3], T[:3, 3]) for T in poses)
    objects = tuple(pin.GeometryObject(o.name, 0, 0, pin.SE3(T), g)
                    for o, T, g in zip(obstacles, poses, geoms, strict=True))
    return ObstacleGeometry(objects, transforms, poses, lo - AABB_SLACK, hi + AABB_SLACK)


def _poses(center: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """(n, 4, 4) poses from centres (n, 3) m and URDF roll/pitch/yaw (n, 3) rad,
    R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, cp, cy = np.cos(rpy).T
    sr, sp, sy = np.sin(rpy).T
    T = np.zeros((len(center), 4, 4))
    T[:, 0, 0] = cy * cp
    T[:, 0, 1] = cy * sp * sr - sy * cr
    T[:, 0, 2] = cy * sp * cr + sy * sr
    T[:, 1, 0] = sy * cp
    T[:, 1, 1] = sy * sp * sr + cy * cr
    T[:, 1, 2] = sy * sp * cr - cy * sr
    T[:, 2, 0] = -sp
    T[:, 2, 1] = cp * sr
    T[:, 2, 2] = cp * cr
    T[:, :3, 3] = center
    T[:, 3, 3] = 1.0
    return T


def local_boxes(geoms: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """:func:`local_box` of each coal geometry: centres (G, 3) and half extents (G, 3), m."""
    boxes = [local_box(g) for g in geoms]
    return (np.array([c for c, _ in boxes]).reshape(-1, 3),
            np.array([h for _, h in boxes]).reshape(-1, 3))


def local_box(geom) -> tuple[np.ndarray, np.ndarray]:
    """Centre (3,) and half extents (3,) m of a box around a coal geometry in its frame
    (infinite half extents for a geometry it does not know: such a box meets everything)."""
    if isinstance(geom, coal.BVHModelBase):
        v = np.asarray(geom.vertices(), dtype=float)
        return 0.5 * (v.min(axis=0) + v.max(axis=0)), 0.5 * (v.max(axis=0) - v.min(axis=0))
    if isinstance(geom, coal.ConvexBase):
        v = np.asarray(geom.points(), dtype=float)
        return 0.5 * (v.min(axis=0) + v.max(axis=0)), 0.5 * (v.max(axis=0) - v.min(axis=0))
    if isinstance(geom, coal.Box):
        return np.zeros(3), np.asarray(geom.halfSide, dtype=float)
    if isinstance(geom, coal.Sphere):
        return np.zeros(3), np.full(3, float(geom.radius))
    if isinstance(geom, coal.Cylinder | coal.Cone):
        return np.zeros(3), np.array([geom.radius, geom.radius, geom.halfLength])
    if isinstance(geom, coal.Capsule):
        return np.zeros(3), np.array([geom.radius, geom.radius, geom.halfLength + geom.radius])
    return np.zeros(3), np.full(3, np.inf)


def world_box(geom, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (3,) m of a world axis-aligned box around ``geom`` at pose T (4, 4)."""
    if isinstance(geom, coal.Halfspace):
        return np.full(3, -np.inf), np.full(3, np.inf)
    c, h = local_box(geom)
    R = T[:3, :3]
    cw, hw = R @ c + T[:3, 3], np.abs(R) @ h if np.all(np.isfinite(h)) else np.full(3, np.inf)
    return cw - hw, cw + hw


@dataclass(frozen=True, eq=False)
class PairTable:
    """Every collision pair of a scene.  Read-only.

    Attributes:
        n_robot: robot geometries (the GeometryModel's); obstacle o is geometry
            ``n_robot + o``.
        n_self: pairs among robot geometries: pair k < n_self is the model's
            ``collisionPairs[k]``.
        link: (P_o,) int64 robot geometry of obstacle pair ``n_self + i``.
        obstacle: (P_o,) int64 its obstacle (0-based).
        index: (n_robot, n_obstacles) int64 pair of (robot geometry, obstacle), -1 if none.
    """

    n_robot: int
    n_self: int
    link: np.ndarray
    obstacle: np.ndarray
    index: np.ndarray

    @property
    def n_pairs(self) -> int:
        return self.n_self + len(self.link)

    def pairs(self, gm: pin.GeometryModel) -> tuple[Pair, ...]:
        """All pairs in order as :class:`Pair`, the self pairs from ``gm``."""
        own = [Pair(p.first, p.second) for p in gm.collisionPairs]
        second = (self.obstacle + self.n_robot).tolist()
        return tuple(own) + tuple(map(Pair, self.link.tolist(), second))


def pair_table(gm: pin.GeometryModel, n_obstacles: int, keep: np.ndarray) -> PairTable:
    """The :class:`PairTable` of ``gm``'s self pairs and the obstacle pairs in ``keep``,
    an (n_robot, n_obstacles) bool mask (True: the pair is checked)."""
    n_robot = len(gm.geometryObjects)
    link, obstacle = np.nonzero(keep)
    n_self = len(gm.collisionPairs)
    index = np.full((n_robot, n_obstacles), -1, dtype=np.int64)
    index[link, obstacle] = n_self + np.arange(len(link))
    return PairTable(n_robot, n_self, link.astype(np.int64), obstacle.astype(np.int64), index)


class PairQueries:
    """Exact queries on one scene's pairs: its own pinocchio Data and GeometryData and
    coal requests (not thread-safe).  Call :meth:`place` with q first.

    Args:
        model: the robot's pinocchio model.  gm: its GeometryModel (robot geometries and
            self pairs).  obstacles, table: the scene's.  padding: the security margin
            of the robot-obstacle pairs, m (self pairs are unpadded).  boxes: the
            :func:`local_boxes` of gm's geometries when the caller has them (a scene
            keeps them for all its queries), else computed here.

    Raises:
        InvalidArgument: ``boxes`` are not one per geometry of gm.
    """

    def __init__(self, model: pin.Model, gm: pin.GeometryModel, obstacles: ObstacleGeometry,
                 table: PairTable, padding: float,
                 boxes: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.model, self.gm, self.obstacles, self.table = model, gm, obstacles, table
        self.padding = float(padding)
        self.data = model.createData()
        self.gd = pin.GeometryData(gm)
        for req in self.gd.collisionRequests:
            req.enable_contact = False
            req.num_max_contacts = 1
        self._creq = coal.CollisionRequest()
        self._creq.enable_contact = False
        self._creq.num_max_contacts = 1
        self._creq.security_margin = self.padding
        self._dreq = coal.DistanceRequest()
        self._geoms = [obj.geometry for obj in gm.geometryObjects]
        self._c_local, self._h_local = boxes if boxes is not None else local_boxes(self._geoms)
        if self._c_local.shape != (len(self._geoms), 3):
            raise InvalidArgument(f"boxes: {self._c_local.shape[0]} local boxes for "
                                  f"{len(self._geoms)} robot geometries")
        self._tf: list[coal.Transform3s | None] = [None] * len(self._geoms)
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        # The half-space obstacles (a floor) as world planes n . x <= d: their boxes are
        # infinite, so a robot box is bounded against the plane instead.
        self._halfspace = np.array([isinstance(o.geometry, coal.Halfspace)
                                    for o in obstacles.objects], dtype=bool)
        self._plane_n = np.zeros((len(obstacles.objects), 3))
        self._plane_d = np.zeros(len(obstacles.objects))
        for i in np.flatnonzero(self._halfspace).tolist():
            geom, T = obstacles.objects[i].geometry, obstacles.poses[i]
            self._plane_n[i] = T[:3, :3] @ np.asarray(geom.n, dtype=float)
            self._plane_d[i] = float(geom.d) + float(self._plane_n[i] @ T[:3, 3])
        # Box obstacles as (rotation, centre, half extents), world (None for other shapes).
        self._obstacle_box = [(obstacles.poses[i][:3, :3], obstacles.poses[i][:3, 3],
                               np.asarray(o.geometry.halfSide, dtype=float))
                              if isinstance(o.geometry, coal.Box) else None
                              for i, o in enumerate(obstacles.objects)]
        # (V, 3) vertices of each mesh or convex robot geometry in its frame (None for a
        # primitive): a mesh is nearest to a plane at one of its vertices.
        self._vertices = [np.asarray(g.vertices(), dtype=float) if isinstance(g, coal.BVHModelBase)
                          else np.asarray(g.points(), dtype=float)
                          if isinstance(g, coal.ConvexBase) else None for g in self._geoms]

    # ------------------------------------------------------------ placing
    def place(self, q: np.ndarray) -> None:
        """Place the robot geometries at q (6,) rad."""
        pin.updateGeometryPlacements(self.model, self.data, self.gm, self.gd,
                                     np.asarray(q, dtype=float))
        self._placed()

    def _placed(self) -> None:
        self._tf = [None] * len(self._geoms)
        self._box = None

    def _transform(self, g: int) -> coal.Transform3s:
        tf = self._tf[g]
        if tf is None:
            M = self.gd.oMg[g]
            tf = self._tf[g] = coal.Transform3s(M.rotation, M.translation)
        return tf

    def _robot_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, 3) lo, hi: world boxes of the placed robot geometries, m."""
        if self._box is None:
            R = np.array([M.rotation for M in self.gd.oMg]).reshape(-1, 3, 3)
            t = np.array([M.translation for M in self.gd.oMg]).reshape(-1, 3)
            c = np.einsum("gij,gj->gi", R, self._c_local) + t
            with np.errstate(invalid="ignore"):
                h = np.einsum("gij,gj->gi", np.abs(R), self._h_local)
            h = np.where(np.isfinite(self._h_local).all(axis=1)[:, None], h, np.inf)
            self._box = (c - h - AABB_SLACK, c + h + AABB_SLACK)
        return self._box

    def _plane_gaps(self, g: np.ndarray, o: np.ndarray) -> np.ndarray:
        """(len(g),) m: the smallest signed distance of robot geometry g's placed box to
        the plane of half-space obstacle o (a lower bound of the geometry's; nan for an
        unbounded box)."""
        lo, hi = self._robot_boxes()
        n = self._plane_n[o]
        with np.errstate(invalid="ignore"):
            low = (np.einsum("ij,ij->i", n, 0.5 * (lo[g] + hi[g]))
                   - np.einsum("ij,ij->i", np.abs(n), 0.5 * (hi[g] - lo[g])))
        return low - self._plane_d[o] - AABB_SLACK

    # ------------------------------------------------------------ pairs
    def near(self, margin: float, links: Sequence[int] | None = None) -> np.ndarray:
        """Obstacle pairs (sorted int64 pair indices) whose boxes are within ``margin`` m
        at the placed q (for a half-space: the box within ``margin`` of its plane), of
        robot geometries ``links`` (default: all); the others are farther apart than
        ``margin``."""
        table, obs = self.table, self.obstacles
        if len(table.link) == 0:
            return np.zeros(0, dtype=np.int64)
        lo, hi = self._robot_boxes()
        planes = np.flatnonzero(self._halfspace)
        out = []
        for g in range(table.n_robot) if links is None else links:
            row = table.index[g]
            if not np.any(row >= 0):
                continue
            hit = np.all((obs.lo <= hi[g] + margin) & (obs.hi >= lo[g] - margin), axis=1)
            if len(planes):
                gap = self._plane_gaps(np.full(len(planes), g), planes)
                hit[planes] = ~(gap > margin)  # an unbounded box (nan) stays near
            ks = row[hit]
            out.append(ks[ks >= 0])
        return np.sort(np.concatenate(out)) if out else np.zeros(0, dtype=np.int64)

    def lower_bounds(self, ks: np.ndarray) -> np.ndarray:
        """(len(ks),) m: a lower bound of the distance of each obstacle pair at the placed
        q, the distance of their boxes; for a half-space, the smallest signed distance of
        a mesh's vertices to its plane (a mesh's nearest point to a plane is a vertex),
        less :data:`AABB_SLACK`, or of the robot box for a primitive (-inf where they
        meet: coal may report a negative distance inside)."""
        table, obs = self.table, self.obstacles
        lo, hi = self._robot_boxes()
        i = ks - table.n_self
        g, o = table.link[i], table.obstacle[i]
        with np.errstate(invalid="ignore"):
            gap = np.maximum(np.maximum(obs.lo[o] - hi[g], lo[g] - obs.hi[o]), 0.0)
        d = np.linalg.norm(np.nan_to_num(gap, nan=0.0), axis=1)
        hs = self._halfspace[o]
        if np.any(hs):
            d[hs] = np.nan_to_num(self._plane_gaps(g[hs], o[hs]), nan=0.0)
            for j in np.flatnonzero(hs).tolist():
                v = self._vertices[int(g[j])]
                if v is None or len(v) == 0:
                    continue
                M, n = self.gd.oMg[int(g[j])], self._plane_n[int(o[j])]
                low = float(n @ M.translation) + float((v @ (M.rotation.T @ n)).min())
                d[j] = max(d[j], low - self._plane_d[int(o[j])] - AABB_SLACK)
        return np.where(d > 0.0, d, -np.inf)

    def vertex_bound(self, k: int) -> float:
        """A lower bound, m, of obstacle pair k's distance at the placed q from its robot
        geometry's vertices (a mesh is nearest to a plane at a vertex): for a box
        obstacle, the largest over its six faces of the vertices' smallest distance beyond
        that face's plane (the box lies behind each), for a half-space the vertices'
        distance to its plane, less :data:`AABB_SLACK`; -inf for a primitive robot
        geometry, another obstacle shape, or where it is not positive."""
        i = k - self.table.n_self
        g, o = int(self.table.link[i]), int(self.table.obstacle[i])
        v, box = self._vertices[g], self._obstacle_box[o]
        if self._halfspace[o]:
            return float(self.lower_bounds(np.array([k], dtype=np.int64))[0])
        if v is None or len(v) == 0 or box is None:
            return -math.inf
        R_o, c_o, h = box
        M = self.gd.oMg[g]
        u = v @ (M.rotation.T @ R_o) + (M.translation - c_o) @ R_o  # (V, 3) in the box frame
        low = float(np.max(np.maximum(u.min(axis=0) - h, -u.max(axis=0) - h))) - AABB_SLACK
        return low if low > 0.0 else -math.inf

    def collide(self, k: int) -> bool:
        """Exact coal collision of pair k at the placed q (obstacle pairs padded)."""
        table = self.table
        if k < table.n_self:
            return bool(pin.computeCollision(self.gm, self.gd, k))
        i = k - table.n_self
        g, o = int(table.link[i]), int(table.obstacle[i])
        res = coal.CollisionResult()
        coal.collide(self._geoms[g], self._transform(g), self.obstacles.objects[o].geometry,
                     self.obstacles.transforms[o], self._creq, res)
        return bool(res.isCollision())

    def distance(self, k: int) -> float:
        """Exact coal distance of pair k at the placed q, m (padding not subtracted)."""
        table = self.table
        if k < table.n_self:
            return float(pin.computeDistance(self.gm, self.gd, k).min_distance)
        i = k - table.n_self
        g, o = int(table.link[i]), int(table.obstacle[i])
        res = coal.DistanceResult()
        coal.distance(self._geoms[g], self._transform(g), self.obstacles.objects[o].geometry,
                      self.obstacles.transforms[o], self._dreq, res)
        return float(res.min_distance)

    # ------------------------------------------------------------ whole scene
    def colliding(self, q: np.ndarray, first_only: bool) -> list[int]:
        """Colliding pairs at q (6,) rad in pair order (only the first with
        ``first_only``); places the robot."""
        q = np.asarray(q, dtype=float)
        table, out = self.table, []
        if table.n_self:
            hit = pin.computeCollisions(self.model, self.data, self.gm, self.gd, q, first_only)
            if hit:
                out = [k for k, r in enumerate(self.gd.collisionResults) if r.isCollision()]
                if first_only:
                    return out[:1]
        else:
            pin.updateGeometryPlacements(self.model, self.data, self.gm, self.gd, q)
        self._placed()
        for k in self.near(self.padding).tolist():
            if self.collide(k):
                out.append(k)
                if first_only:
                    break
        return out

    def nearest(self, ks: np.ndarray) -> tuple[float, int]:
        """(distance m, pair) of the smallest exact distance among pairs ``ks`` at the
        placed q, the lowest pair index among equals; (inf, -1) for none.

        Obstacle pairs are visited by their box distance, and the visit stops where that
        lower bound exceeds the best distance found: the rest cannot be nearer.
        """
        ks = np.asarray(ks, dtype=np.int64)
        best, best_k = math.inf, -1
        own = ks[ks < self.table.n_self]
        if len(own):
            pin.computeDistances(self.gm, self.gd)
            for k in own.tolist():
                d = self.gd.distanceResults[k].min_distance
                if d < best:
                    best, best_k = d, k
        rest = ks[ks >= self.table.n_self]
        if len(rest) == 0:
            return best, best_k
        lb = self.lower_bounds(rest)
        order = np.lexsort((rest, lb))
        for k, bound in zip(rest[order].tolist(), lb[order].tolist(), strict=True):
            if bound > best:
                break
            if self.vertex_bound(k) > best:
                continue
            d = self.distance(k)
            if d < best or (d == best and k < best_k):
                best, best_k = d, k
        return best, best_k
