"""The exact mesh tier: a robot mesh's triangles against one convex obstacle.

Coal treats a mesh as a triangle soup: its distance to an obstacle is the smallest
distance of one of its triangles.  :func:`mesh_bound` computes a certified *lower* bound
of it, and proves a collision when a triangle is within the padding, by walking the
mesh's bounding-sphere tree (:class:`~urrrt.collision.kernels.layout.BvhPack`):

* a node whose sphere is farther than the best bound found so far (or than what the
  caller needs) is pruned: its sphere contains its triangles, so none of them is nearer;
* at a leaf, GJK runs between each triangle and the obstacle's core (a box, a point or
  segment of a sphere or capsule with its rounding taken off afterwards, or a cylinder).
  Every GJK iteration's support point gives the separating-plane bound v.w / |v|, a lower
  bound of the distance whatever the simplex does numerically; the simplex point v
  itself is a point of the Minkowski difference, so |v| is an upper bound, and |v| below
  the padding proves a collision.

Lengths are m.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.geometry import box_closest_dir, box_sdist, to_world
from urrrt.collision.kernels.gjk import SX_ROWS, SX_TRI, SX_V, box_support_point, simplex_add
from urrrt.collision.kernels.layout import (
    JIT,
    JIT_INLINE,
    PAIR_BOX,
    SHAPE_BOUNDED,
    SHAPE_CYLINDER,
    STAT_MESH_BUDGET_OUT,
    STAT_MESH_TRIANGLES,
)

#: A triangle's GJK stops when its bounds are this close, m; a pair whose distance is
#: within about this of the padding is left to coal.
TRIANGLE_TOL = 1e-6
#: Most GJK iterations per triangle (the bound found by then is kept; it stays valid).
TRIANGLE_ITERS = 48
#: Most triangle tests of one mesh bound (about 0.3 us each); when they run out, the
#: smallest bound of the nodes not yet walked is returned (still a lower bound) and coal
#: decides.  Coal's own query of the same pair costs 1-50 ms on the Robotiq gripper's
#: 40,000-triangle meshes against a cylinder, and the walks that 1,500 tests left to it
#: on MBM finished in 1,516-9,416 (docs/bench-results.md).
TRIANGLE_BUDGET = 20000
#: Depth of the tree walk's stack (a tree over 2^60 triangles would need 61).
STACK_DEPTH = 64


@numba.njit(**JIT)
def cylinder_support(d0, d1, d2, c, R, radius, half_len):
    """Support point (x, y, z) in direction (d0, d1, d2) of the cylinder of centre c (3,),
    rotation R (3, 3) (axis = its z column), radius and half length (m)."""
    a0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2
    a1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
    a2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
    n = np.sqrt(a0 * a0 + a1 * a1)
    sx = radius * a0 / n if n > 0.0 else 0.0
    sy = radius * a1 / n if n > 0.0 else 0.0
    sz = half_len if a2 >= 0.0 else -half_len
    return (
        c[0] + R[0, 0] * sx + R[0, 1] * sy + R[0, 2] * sz,
        c[1] + R[1, 0] * sx + R[1, 1] * sy + R[1, 2] * sz,
        c[2] + R[2, 0] * sx + R[2, 1] * sy + R[2, 2] * sz,
    )


@numba.njit(**JIT)
def triangle_gjk(S, shape, c, R, half, cyl, lo, hi, tol):
    """Lower and upper bound (m) of the distance between the triangle in rows SX_TRI..+3
    (world corners) of the GJK scratch S (see :data:`~urrrt.collision.kernels.gjk.SX_ROWS`)
    and an obstacle core: the box (c, R, half) or, for SHAPE_CYLINDER, the cylinder of
    radius, half length ``cyl`` (2,) along that box's z axis.

    S's row SX_V holds the initial direction (from the core towards the triangle) and is
    overwritten.  Stops once the lower bound reaches ``hi`` (the caller needs no more),
    the upper bound is at most ``lo`` (a collision for the caller), or the two are
    within ``tol``.  The core's support point is computed here, not in a function of
    its own: that would take four arrays, counted on each of the GJK iterations.
    """
    V, T = SX_V, SX_TRI
    lb = -1e300
    ub = 1e300
    n = 0
    for _ in range(TRIANGLE_ITERS):
        v0, v1, v2 = S[V, 0], S[V, 1], S[V, 2]
        nv = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if nv < 1e-15:
            if n > 0:
                ub = 0.0  # the simplex point is the origin: they touch
            break
        # support of (triangle - core) in direction -v: lowest corner, core's highest point
        best = 1e300
        kb = 0
        for k in range(3):
            x = v0 * S[T + k, 0] + v1 * S[T + k, 1] + v2 * S[T + k, 2]
            if x < best:
                best = x
                kb = k
        if shape == SHAPE_CYLINDER:
            pb0, pb1, pb2 = cylinder_support(v0, v1, v2, c, R, cyl[0], cyl[1])
        else:
            pb0, pb1, pb2 = box_support_point(v0, v1, v2, c, R, half)
        w0 = S[T + kb, 0] - pb0
        w1 = S[T + kb, 1] - pb1
        w2 = S[T + kb, 2] - pb2
        bound = (v0 * w0 + v1 * w1 + v2 * w2) / nv
        if bound > lb:
            lb = bound
        if lb >= hi or ub - lb <= tol:
            break
        n = simplex_add(S, n, w0, w1, w2)
        nv = np.sqrt(S[V, 0] * S[V, 0] + S[V, 1] * S[V, 1] + S[V, 2] * S[V, 2])
        if n == 4:
            nv = 0.0  # the origin is inside the simplex: they overlap
        if nv < ub:
            ub = nv
        if ub <= lo or ub - lb <= tol or n == 4:
            break
    return lb, ub


@numba.njit(**JIT)
def _budget_out(best, stack_lb, sp, stats, tests):
    """The bound of a walk whose triangle budget ran out: the best bound of the triangles
    tested, or the smallest bound of the nodes still on the stack (m)."""
    stats[STAT_MESH_BUDGET_OUT] += 1
    stats[STAT_MESH_TRIANGLES] += tests
    for s in range(sp):
        if stack_lb[s] < best:
            best = stack_lb[s]
    return best


@numba.njit(**JIT)
def world_triangle(R, t, tri, k, S):
    """Rows SX_TRI..+3 of S: the corners of triangle k of ``tri`` (T, 3, 3) placed at pose
    (R, t)."""
    for j in range(3):
        for r in range(3):
            S[SX_TRI + j, r] = (
                t[r] + R[r, 0] * tri[k, j, 0] + R[r, 1] * tri[k, j, 1] + R[r, 2] * tri[k, j, 2]
            )


@numba.njit(**JIT)
def mesh_bound(R, t, bvh, g, obstacles, b, need, hit, stats):
    """Lower bound (m) of the distance from robot mesh g (at world pose R (3, 3), t (3,))
    to the core of rounded box b's obstacle (its rounding not included), and whether a
    triangle was proven within ``hit`` (m; then the bound returned is meaningless).

    Returns min(need, the bound): nodes and triangles that cannot come below ``need``
    (m) or below the best bound found so far are not looked at further.  A SHAPE_BOUNDED
    obstacle is bounded by its box, and ``hit`` should then be negative (no verdict).
    """
    c, Rb, half = obstacles.box_c[b], obstacles.box_R[b], obstacles.box_half[b]
    shape = bvh.box_shape[b]
    cyl = bvh.box_cyl[b]
    nc, nr = bvh.node_c, bvh.node_r
    left, right = bvh.node_left, bvh.node_right
    start, count, tri = bvh.node_start, bvh.node_count, bvh.tri
    stack = np.empty(STACK_DEPTH, dtype=np.int64)
    stack_lb = np.empty(STACK_DEPTH)
    S = np.empty((SX_ROWS, 4))
    T, V = SX_TRI, SX_V
    best = need
    root = bvh.geom_root[g]
    px, py, pz = to_world(R, t, nc, root)
    stack[0] = root
    stack_lb[0] = box_sdist(px, py, pz, c, Rb, half) - nr[root]
    sp = 1
    tests = 0
    while sp > 0:
        if tests >= TRIANGLE_BUDGET:
            return _budget_out(best, stack_lb, sp, stats, tests), False
        sp -= 1
        node = stack[sp]
        if stack_lb[sp] >= best:
            continue
        if count[node] > 0:
            for k in range(start[node], start[node] + count[node]):
                world_triangle(R, t, tri, k, S)
                px = (S[T, 0] + S[T + 1, 0] + S[T + 2, 0]) / 3.0
                py = (S[T, 1] + S[T + 1, 1] + S[T + 2, 1]) / 3.0
                pz = (S[T, 2] + S[T + 1, 2] + S[T + 2, 2]) / 3.0
                S[V, 0], S[V, 1], S[V, 2] = box_closest_dir(px, py, pz, c, Rb, half)
                tests += 1
                lo_k, ub_k = triangle_gjk(S, shape, c, Rb, half, cyl, hit, best, TRIANGLE_TOL)
                if ub_k <= hit:
                    stats[STAT_MESH_TRIANGLES] += tests
                    return lo_k, True
                if lo_k < best:
                    best = lo_k
            continue
        # inner node: push the farther child first, so that the nearer one is walked first
        a = left[node]
        z = right[node]
        px, py, pz = to_world(R, t, nc, a)
        da = box_sdist(px, py, pz, c, Rb, half) - nr[a]
        px, py, pz = to_world(R, t, nc, z)
        dz = box_sdist(px, py, pz, c, Rb, half) - nr[z]
        if da < dz:
            a, z = z, a
            da, dz = dz, da
        if da < best:
            stack[sp] = a
            stack_lb[sp] = da
            sp += 1
        if dz < best:
            stack[sp] = z
            stack_lb[sp] = dz
            sp += 1
    stats[STAT_MESH_TRIANGLES] += tests
    return best, False


@numba.njit(**JIT_INLINE)
def has_mesh_bound(kind, a, geom_root):
    """True if a pair of this kind of robot geometry a is a robot mesh against a rounded
    box (the exact mesh tier applies); ``geom_root``: ``BvhPack.geom_root``.

    Self pairs (mesh against mesh) are left to coal: the arm's links face each other
    along large areas a few mm apart, where a walk of two sphere trees must test
    thousands of triangle pairs (on one bookshelf plan, a budget of 1,500 triangle pairs
    ran out in 6,551 of 7,082 such walks, and coal was still needed).
    """
    return kind == PAIR_BOX and geom_root[a] >= 0


@numba.njit(**JIT_INLINE)
def pair_mesh_bound(i, p, model, ws, target):
    """Exact mesh lower bound (m) of (distance - padding) of pair p at node i, up to
    ``target`` (m), and whether it proved a collision (distance below the padding)."""
    pairs, obstacles = model.pairs, model.obstacles
    a = pairs.a[p]
    b = pairs.b[p]
    rb = obstacles.box_round[b]
    pad = pairs.padding[p]
    hit = -1.0 if model.bvh.box_shape[b] == SHAPE_BOUNDED else rb + pad
    d, collides = mesh_bound(
        ws.geom_R[i, a], ws.geom_t[i, a], model.bvh, a, obstacles, b, target + rb + pad, hit,
        ws.stats,
    )
    return d - rb - pad, collides
