"""Convex pieces of a robot mesh: a tighter, still conservative bound for self pairs.

A link's convex hull is loose where the link is concave (the base and upper arm face
each other over large areas a few mm apart).  Here each mesh is cut into a few pieces:
its triangles are split recursively at the median of their centroids along the longest
axis, and a piece is the convex hull of its triangles' vertices.  Every triangle lies in
one piece (all three corners), so the union of the pieces contains the mesh as coal sees
it, and the smallest distance over piece pairs is a lower bound of coal's mesh-mesh
distance.  Lengths are m, in the geometry's frame.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Recursive halvings of a mesh's triangles: at most 2**PIECE_DEPTH pieces per mesh.
PIECE_DEPTH = 3
#: A set of triangles with fewer than this is not split further.
MIN_PIECE_TRIANGLES = 16


class MeshPieces(NamedTuple):
    """The convex pieces of one mesh: each its hull's extreme points and vertex graph.

    Attributes:
        v: (V, 3) m, hull vertices, piece after piece.
        piece_start: (Q,) int64 first vertex of each piece; piece_size: (Q,) int64
            its number of vertices.
        nb_ptr: (V + 1,) int64, nb_idx: (E,) int64 the pieces' hull edges as one CSR
            over ``v``.
        center: (Q, 3) m, centre of each piece's enclosing sphere.
        radius: (Q,) m, its radius (reaches every extreme point).
    """

    v: np.ndarray
    piece_start: np.ndarray
    piece_size: np.ndarray
    nb_ptr: np.ndarray
    nb_idx: np.ndarray
    center: np.ndarray
    radius: np.ndarray

    def hull(self, k: int) -> np.ndarray:
        """(V_k, 3) m extreme points of piece k."""
        return self.v[self.piece_start[k]:self.piece_start[k] + self.piece_size[k]]


def concat_hulls(
    points: list[np.ndarray], graphs: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hulls (each (V_k, 3) points with a local CSR vertex graph (ptr, idx)) as one
    table: vertices (V, 3), starts (n,), counts (n,), and one CSR over the vertices:
    ptr (V + 1,), idx (E,)."""
    counts = np.array([len(b) for b in points], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    v = np.concatenate([b.reshape(-1, 3) for b in points]) if points else np.zeros((0, 3))
    ptr = [np.zeros(1, dtype=np.int64)]
    idx = []
    for (g_ptr, g_idx), s0 in zip(graphs, starts, strict=True):
        ptr.append(g_ptr[1:] + (ptr[-1][-1]))
        idx.append(g_idx + s0)
    nb_ptr = np.concatenate(ptr).astype(np.int64)
    nb_idx = np.concatenate(idx).astype(np.int64) if idx else np.zeros(0, dtype=np.int64)
    return np.ascontiguousarray(v), starts, counts, nb_ptr, nb_idx


def extreme_points(points: np.ndarray) -> np.ndarray:
    """The vertices (extreme points) of the convex hull of (n, 3) points."""
    from scipy.spatial import ConvexHull  # ~0.4 s to import: only when a checker is built

    return points[np.sort(ConvexHull(points).vertices)]


def hull_graph(hull: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertex adjacency of the convex hull of (V, 3) extreme points, as CSR over their
    indices: ptr (V + 1,) int64, idx (E,) int64, each vertex's neighbours sorted.

    Used by the kernels' hill-climbing support function.
    """
    from scipy.spatial import ConvexHull  # ~0.4 s to import: only when a checker is built

    tri = ConvexHull(hull).simplices
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = np.unique(np.concatenate([edges, edges[:, ::-1]]), axis=0)  # sorted by (from, to)
    ptr = np.zeros(len(hull) + 1, dtype=np.int64)
    ptr[1:] = np.cumsum(np.bincount(edges[:, 0], minlength=len(hull)))
    return ptr, edges[:, 1].astype(np.int64)


def _full_dimensional(points: np.ndarray) -> bool:
    """True if the hull of (n, 3) points has volume (Qhull can build it)."""
    from scipy.spatial import ConvexHull, QhullError  # see extreme_points

    try:
        ConvexHull(points)
    except QhullError:
        return False
    return True


def _split(tri: np.ndarray, depth: int) -> list[np.ndarray]:
    """Triangle sets (k, 3, 3) that partition ``tri`` (T, 3, 3): median splits of the
    centroids along the longest axis, ``depth`` times, where both halves stay solid."""
    if depth == 0 or len(tri) < 2 * MIN_PIECE_TRIANGLES:
        return [tri]
    cen = tri.mean(axis=1)
    axis = int(np.argmax(np.ptp(cen, axis=0)))
    order = np.argsort(cen[:, axis], kind="stable")
    half = len(tri) // 2
    lo, hi = tri[order[:half]], tri[order[half:]]
    if not (_full_dimensional(lo.reshape(-1, 3)) and _full_dimensional(hi.reshape(-1, 3))):
        return [tri]
    return _split(lo, depth - 1) + _split(hi, depth - 1)


def mesh_pieces(verts: np.ndarray, tris: np.ndarray, depth: int = PIECE_DEPTH) -> MeshPieces:
    """The convex pieces of the mesh with vertices (n, 3) m and triangles (T, 3) int.

    Each triangle goes, with its three corners, into exactly one piece; a piece is the
    convex hull of its triangles' corners, so the pieces together contain every triangle.
    """
    hulls = [extreme_points(part.reshape(-1, 3)) for part in _split(verts[tris], depth)]
    center = np.array([0.5 * (h.min(axis=0) + h.max(axis=0)) for h in hulls])
    radius = np.array([np.linalg.norm(h - c, axis=1).max() for h, c in zip(hulls, center,
                                                                          strict=True)])
    return MeshPieces(*concat_hulls(hulls, [hull_graph(h) for h in hulls]), center, radius)
