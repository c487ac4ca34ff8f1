"""Bounding-sphere trees over the robot meshes' triangles, packed for the exact mesh bound.

The kernels' exact mesh tier (:mod:`urrrt.collision.kernels.bvh`) decides a robot mesh
against a box, sphere, capsule or cylinder obstacle on the mesh's own triangles, as coal
does (a mesh is a triangle soup, not a solid).  It walks a tree whose node spheres
contain their triangles and prunes the nodes that are farther than it needs to look.

The tree is built once per mesh with numpy: the triangles are sorted along a Morton
(Z-order) curve of their centroids, cut into leaves of ``LEAF_SIZE`` consecutive
triangles, and consecutive nodes are paired level by level up to one root.  Each node's
sphere is centred on the bounding box of its triangles' vertices and reaches the
farthest of them.  Lengths are m.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass, replace

import coal
import numpy as np

from urrrt.collision import kernels as kn

#: Triangles per leaf of a mesh tree.
LEAF_SIZE = 4
#: Added to every node radius (m) so that rounding in the kernels' transforms cannot
#: put a vertex outside its sphere.
RADIUS_SLACK = 1e-9
#: Bits of each centroid coordinate in the Morton code.
MORTON_BITS = 10


@dataclass(frozen=True)
class MeshTree:
    """The tree of one mesh, nodes in one array each (leaves first, the root last).

    Attributes:
        tri: (T, 3, 3) m, the triangles in tree order (triangle, corner, xyz).
        center: (K, 3) m, node sphere centres.
        radius: (K,) m, node sphere radii.
        left: (K,) int64 first child (-1 for a leaf).
        right: (K,) int64 second child (-1 for a leaf).
        start: (K,) int64 first triangle of the node's range.
        count: (K,) int64 triangles of a leaf (0 for an inner node).
    """

    tri: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    left: np.ndarray
    right: np.ndarray
    start: np.ndarray
    count: np.ndarray

    def shifted(self, nodes: int, triangles: int) -> MeshTree:
        """The same tree with its node and triangle indices offset, for packing after
        ``nodes`` nodes and ``triangles`` triangles of other trees."""
        return replace(
            self,
            left=np.where(self.left >= 0, self.left + nodes, -1),
            right=np.where(self.right >= 0, self.right + nodes, -1),
            start=self.start + triangles,
        )


def mesh_triangles(bvh) -> np.ndarray:
    """(T, 3) vertex indices of a coal BVH mesh."""
    out = np.empty((bvh.num_tris, 3), dtype=np.int64)
    for i in range(bvh.num_tris):
        t = bvh.tri_indices(i)
        out[i] = t[0], t[1], t[2]
    return out


def build_tree(tri: np.ndarray, leaf_size: int = LEAF_SIZE) -> MeshTree:
    """The bounding-sphere tree of triangles ``tri`` (T, 3, 3) m, T >= 1.

    A leaf's sphere is centred on the bounding box of its vertices and reaches the
    farthest one.  An inner node's is centred on its children's merged bounding box, and
    its radius is the smaller of two that both contain the children: the box's half
    diagonal, and the farthest reach of a child sphere.
    """
    cen = tri.mean(axis=1)
    lo0, span = cen.min(axis=0), float(np.ptp(cen, axis=0).max()) + 1e-12
    cells = ((cen - lo0) / span * ((1 << MORTON_BITS) - 1)).astype(np.int64)
    code = np.zeros(len(tri), dtype=np.int64)
    for bit in range(MORTON_BITS):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    tri = np.ascontiguousarray(tri[np.argsort(code, kind="stable")])
    n_tri = len(tri)
    n_leaf = -(-n_tri // leaf_size)
    # every leaf as leaf_size triangles' corners, the last one padded with a repeated corner
    flat = tri.reshape(-1, 3)
    corners = np.concatenate(
        [flat, np.repeat(flat[-1:], 3 * (n_leaf * leaf_size - n_tri), axis=0)]
    ).reshape(n_leaf, 3 * leaf_size, 3)
    lo, hi = [corners.min(axis=1)], [corners.max(axis=1)]
    center = [0.5 * (lo[0] + hi[0])]
    radius = [np.linalg.norm(corners - center[0][:, None, :], axis=2).max(axis=1)]
    start = [np.arange(n_leaf, dtype=np.int64) * leaf_size]
    count = [np.minimum(leaf_size, n_tri - start[0])]
    left = [np.full(n_leaf, -1, dtype=np.int64)]
    right = [np.full(n_leaf, -1, dtype=np.int64)]
    level = np.arange(n_leaf, dtype=np.int64)  # this level's nodes, in triangle order
    n_nodes = n_leaf
    while len(level) > 1:
        m = len(level) // 2
        a, b = level[0 : 2 * m : 2], level[1 : 2 * m : 2]
        all_lo, all_hi = np.concatenate(lo), np.concatenate(hi)
        all_c, all_r = np.concatenate(center), np.concatenate(radius)
        lo_k = np.minimum(all_lo[a], all_lo[b])
        hi_k = np.maximum(all_hi[a], all_hi[b])
        c = 0.5 * (lo_k + hi_k)
        r_box = 0.5 * np.linalg.norm(hi_k - lo_k, axis=1)
        r_kids = np.maximum(
            np.linalg.norm(all_c[a] - c, axis=1) + all_r[a],
            np.linalg.norm(all_c[b] - c, axis=1) + all_r[b],
        )
        lo.append(lo_k)
        hi.append(hi_k)
        center.append(c)
        radius.append(np.minimum(r_box, r_kids))
        start.append(np.concatenate(start)[a])
        count.append(np.zeros(m, dtype=np.int64))
        left.append(a)
        right.append(b)
        new = np.arange(n_nodes, n_nodes + m, dtype=np.int64)
        n_nodes += m
        level = np.concatenate([new, level[2 * m :]])  # an odd last node moves up as it is
    return MeshTree(
        tri=tri,
        center=np.concatenate(center),
        radius=np.concatenate(radius) + RADIUS_SLACK,
        left=np.concatenate(left),
        right=np.concatenate(right),
        start=np.concatenate(start),
        count=np.concatenate(count).astype(np.int64),
    )


def pack_bvh(scene, slots: dict[int, tuple[int, int]],
             geom_trees: Sequence[MeshTree | None]) -> kn.BvhPack:
    """The mesh trees of ``scene``'s robot geometries and the exact obstacle shapes.

    Args:
        slots: per obstacle geometry, (pair kind, index), from
            :func:`urrrt.collision.checker.pack_obstacles`.
        geom_trees: per robot geometry, its :func:`build_tree` (None: not a mesh), built
            once per robot (:func:`urrrt.collision.checker.robot_geometry_packs`).
    """
    objs = scene.geometry_objects
    meshes = tuple(t for t in geom_trees if t is not None and len(t.tri))
    packed = _PACKED_TREES.get(scene.robot)
    if packed is None or not _same_trees(packed[0], meshes):
        packed = (meshes, _pack_trees(meshes))
        _PACKED_TREES[scene.robot] = packed
    nodes, roots = packed[1]
    it = iter(roots)
    geom_root = np.array([next(it) if t is not None and len(t.tri) else -1 for t in geom_trees],
                         dtype=np.int64)
    n_boxes = sum(1 for kind, _ in slots.values() if kind == kn.PAIR_BOX)
    shape = np.full(n_boxes, kn.SHAPE_BOUNDED, dtype=np.int64)
    cyl = np.zeros((n_boxes, 2))
    for gi, (kind, slot) in slots.items():
        if kind != kn.PAIR_BOX:
            continue
        geo = objs[gi].geometry
        if isinstance(geo, coal.Box | coal.Sphere | coal.Capsule):
            shape[slot] = kn.SHAPE_ROUNDED_BOX
        elif isinstance(geo, coal.Cylinder):
            shape[slot] = kn.SHAPE_CYLINDER
            cyl[slot] = (geo.radius, geo.halfLength)
    return kn.BvhPack(**nodes, geom_root=geom_root, box_shape=shape, box_cyl=cyl)


#: Per Robot, the mesh trees of its last scene and their packed node arrays: every scene
#: of a robot has the same mesh trees (its own, built once per Robot:
#: :func:`urrrt.collision.checker.robot_geometry_packs`; a tool is a primitive), so the
#: 7 MB of the Robotiq UR5's nodes and triangles are joined once, not per scene.  The
#: kernels only read them.
_PACKED_TREES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _same_trees(a: Sequence[MeshTree], b: Sequence[MeshTree]) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))


def _pack_trees(meshes: Sequence[MeshTree]) -> tuple[dict[str, np.ndarray], list[int]]:
    """The node and triangle arrays of :class:`~urrrt.collision.kernels.BvhPack` for the
    trees ``meshes``, one after the other, and each tree's root node there."""
    trees: list[MeshTree] = []
    roots = []
    n_nodes = n_tri = 0
    for own in meshes:
        tree = own.shifted(n_nodes, n_tri)
        n_nodes += len(tree.radius)
        n_tri += len(tree.tri)
        roots.append(n_nodes - 1)
        trees.append(tree)
    i64 = np.int64

    def cat(name: str, empty: np.ndarray) -> np.ndarray:
        parts = [getattr(t, name) for t in trees]
        return np.ascontiguousarray(np.concatenate(parts)) if parts else empty

    return {
        "node_c": cat("center", np.zeros((0, 3))),
        "node_r": cat("radius", np.zeros(0)),
        "node_left": cat("left", np.zeros(0, dtype=i64)).astype(i64),
        "node_right": cat("right", np.zeros(0, dtype=i64)).astype(i64),
        "node_start": cat("start", np.zeros(0, dtype=i64)).astype(i64),
        "node_count": cat("count", np.zeros(0, dtype=i64)).astype(i64),
        "tri": cat("tri", np.zeros((0, 3, 3))),
    }, roots
