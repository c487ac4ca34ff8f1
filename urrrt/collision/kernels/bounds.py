"""Lower bounds of one pair's (distance - padding) at one node, and the exact verdict.

Every bound is a *lower* bound of the exact distance between a robot collision mesh and
an obstacle (or another link), minus padding:

* sphere bound: the covering spheres contain every triangle of the mesh;
* hull bound: GJK's separating planes between the mesh's convex hull and a convex
  obstacle (:mod:`urrrt.collision.kernels.gjk`);
* floor: the lowest mesh vertex gives the exact distance to a horizontal half-space.

The functions read node i of a :class:`~urrrt.collision.kernels.layout.Workspace`
(its geometry poses and sphere centres) and the packed
:class:`~urrrt.collision.kernels.layout.Model`.  Lengths are m.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.geometry import box_closest_dir, box_sdist, min_proj, to_world
from urrrt.collision.kernels.gjk import GJK_TOL, gjk_lower_bound
from urrrt.collision.kernels.groups import (
    group_box_bound,
    group_members_sphere_bound,
    group_vertex_inside,
    surface_inside,
)
from urrrt.collision.kernels.layout import (
    JIT_INLINE,
    PAIR_BOX,
    PAIR_GROUP,
    PAIR_PLANE,
    PAIR_SELF,
    TIER_GROUP_BOX,
    TIER_SPHERES,
)

#: Above this outer-sphere clearance (m) the outer sphere's bound is kept as it is.
COARSE_CLEARANCE = 0.25


@numba.njit(**JIT_INLINE)
def sphere_bounds(i, model, ws):
    """Sphere lower bounds ws.lb[i] (P,) m of (distance - padding) at node i, whose
    geometry poses are set (or the pair's floor over the joint limits, if larger); also
    the world sphere centres ws.sphere_w[i] and the minimising spheres ws.arg_s[i],
    ws.arg_u[i] (-1 but for self pairs).

    A PAIR_GROUP pair whose group box is within ``COARSE_CLEARANCE`` of the outer sphere
    gets only that box's bound here and ws.tier[i, p] = TIER_GROUP_BOX: its members are
    bounded when the bound is needed (:func:`group_members`); every other pair gets
    TIER_SPHERES.
    """
    robot, obstacles, pairs = model.robot, model.obstacles, model.pairs
    gR, gt = ws.geom_R[i], ws.geom_t[i]
    cw, lb, arg_s, arg_u, tier = ws.sphere_w[i], ws.lb[i], ws.arg_s[i], ws.arg_u[i], ws.tier[i]
    s_geom, s_c, s_r = robot.sphere_geom, robot.sphere_c, robot.sphere_r
    g_start, g_count = robot.sphere_start, robot.sphere_count
    g_outer, g_outer_r = robot.outer, robot.outer_r
    o_c, o_R, o_half, o_round = (
        obstacles.box_c,
        obstacles.box_R,
        obstacles.box_half,
        obstacles.box_round,
    )
    pl_z = obstacles.plane_z
    for s in range(s_geom.shape[0]):
        g = s_geom[s]
        cw[s, 0], cw[s, 1], cw[s, 2] = to_world(gR[g], gt[g], s_c, s)
    for p in range(pairs.kind.shape[0]):
        a = pairs.a[p]
        b = pairs.b[p]
        kind = pairs.kind[p]
        best = 1e300
        bs = g_start[a]
        bu = -1
        tier[p] = TIER_SPHERES
        if kind == PAIR_BOX:
            rb = o_round[b]
            oc, oR, oh = o_c[b], o_R[b], o_half[b]
            o = g_outer[a]
            coarse = box_sdist(cw[o, 0], cw[o, 1], cw[o, 2], oc, oR, oh) - g_outer_r[a] - rb
            if coarse > COARSE_CLEARANCE:
                best = coarse
                bs = o
            else:
                for s in range(g_start[a], g_start[a] + g_count[a]):
                    d = box_sdist(cw[s, 0], cw[s, 1], cw[s, 2], oc, oR, oh) - s_r[s] - rb
                    if d < best:
                        best = d
                        bs = s
        elif kind == PAIR_PLANE:
            for s in range(g_start[a], g_start[a] + g_count[a]):
                d = cw[s, 2] - pl_z[b] - s_r[s]
                if d < best:
                    best = d
                    bs = s
        elif kind == PAIR_GROUP:  # the members only when needed: group_members
            best = group_box_bound(cw, a, b, robot, obstacles)
            bs = g_outer[a]
            if best <= COARSE_CLEARANCE:
                tier[p] = TIER_GROUP_BOX
        else:  # PAIR_SELF
            oa = g_outer[a]
            ob = g_outer[b]
            dx = cw[oa, 0] - cw[ob, 0]
            dy = cw[oa, 1] - cw[ob, 1]
            dz = cw[oa, 2] - cw[ob, 2]
            coarse = np.sqrt(dx * dx + dy * dy + dz * dz) - g_outer_r[a] - g_outer_r[b]
            if coarse > COARSE_CLEARANCE:
                best = coarse
                bs = oa
                bu = ob
            n_a = g_count[a] * (coarse <= COARSE_CLEARANCE)
            for s in range(g_start[a], g_start[a] + n_a):
                for u in range(g_start[b], g_start[b] + g_count[b]):
                    dx = cw[s, 0] - cw[u, 0]
                    dy = cw[s, 1] - cw[u, 1]
                    dz = cw[s, 2] - cw[u, 2]
                    d = np.sqrt(dx * dx + dy * dy + dz * dz) - s_r[s] - s_r[u]
                    if d < best:
                        best = d
                        bs = s
                        bu = u
        lb[p] = max(best, pairs.floor[p]) - pairs.padding[p]
        arg_s[p] = bs
        arg_u[p] = bu
    q = ws.q[i]
    for p in range(pairs.kind.shape[0]):  # the piecewise floors (a few self pairs)
        k = pairs.floor_joint[p]
        if k >= 0:
            f = cell_floor(pairs.floor_cells[p], robot.q_lo[k], robot.q_hi[k], q[k], q[k])
            lb[p] = max(lb[p], f - pairs.padding[p])


@numba.njit(**JIT_INLINE)
def cell_floor(cells, lo, hi, a, b):
    """The smallest piecewise floor (m) of a pair (``cells`` (C,), its row of
    ``PairPack.floor_cells``) over the cells of its joint's range [lo, hi] rad that the
    joint values between a and b rad pass; -inf if one is outside [lo, hi]."""
    s = min(a, b)
    t = max(a, b)
    if not (lo <= s and t <= hi):
        return -np.inf
    n = cells.shape[0]
    c0 = min(n - 1, int((s - lo) / (hi - lo) * n))
    c1 = min(n - 1, int((t - lo) / (hi - lo) * n))
    best = np.inf
    for c in range(c0, c1 + 1):
        best = min(best, cells[c])
    return best


@numba.njit(**JIT_INLINE)
def group_members(i, p, model, ws):
    """Bound the members of PAIR_GROUP pair p at node i if only its group box is bounded
    (ws.tier[i, p] == TIER_GROUP_BOX): ws.lb[i, p] becomes the larger of its bound and
    the members' sphere bound, ws.tier[i, p] TIER_SPHERES.  Returns ws.lb[i, p], m.

    Callers test ws.tier first: even inlined, a call that has nothing to do cost 1.3 us
    (measured, a loop over the pairs: 164 us for 122 pairs against 0.06 us without it).
    """
    if ws.tier[i, p] == TIER_GROUP_BOX:
        d, s = group_members_sphere_bound(ws.sphere_w[i], model.pairs.a[p], model.pairs.b[p],
                                          model.robot, model.obstacles, COARSE_CLEARANCE)
        d -= model.pairs.padding[p]
        if d > ws.lb[i, p]:
            ws.lb[i, p] = d
            ws.arg_s[i, p] = s
        ws.tier[i, p] = TIER_SPHERES
    return ws.lb[i, p]


@numba.njit(**JIT_INLINE)
def plane_bound(kind, a, b, pad, gR, gt, cw, sa, su, hulls, obstacles, target):
    """Tighter lower bound (m) of (distance - padding ``pad``) of a pair of this kind
    (not PAIR_GROUP: :func:`~urrrt.collision.kernels.groups.group_hull_bound`) between
    robot geometry a and b at a node whose sphere bounds are set: exact for a floor, GJK
    on the hulls otherwise.  gR (G, 3, 3), gt (G, 3), cw (S, 3): the node's geometry
    poses and sphere centres; sa, su: the pair's nearest spheres (``ws.arg_s``,
    ``ws.arg_u``).

    Takes the arrays it reads, not the Model and Workspace: numba counts a reference of
    every array of the arguments of an inlined call each time it runs.
    GJK stops early once the bound reaches ``target`` (m): more is not needed now.
    """
    if kind == PAIR_PLANE:  # exact for a horizontal floor: lowest vertex
        low = min_proj(gR[a], gt[a], hulls.v, hulls.geom_start[a], hulls.geom_count[a],
                       0.0, 0.0, 1.0)
        return low - obstacles.plane_z[b] - pad
    if kind == PAIR_BOX:
        # initial direction: from the obstacle's closest point to the nearest sphere
        u0, u1, u2 = box_closest_dir(cw[sa, 0], cw[sa, 1], cw[sa, 2], obstacles.box_c[b],
                                     obstacles.box_R[b], obstacles.box_half[b])
        rb = obstacles.box_round[b]
        d = gjk_lower_bound(PAIR_BOX, gR, gt, a, b, hulls, obstacles, u0, u1, u2, GJK_TOL,
                            target + rb + pad)
        return d - rb - pad
    d = gjk_lower_bound(PAIR_SELF, gR, gt, a, b, hulls, obstacles, cw[sa, 0] - cw[su, 0],
                        cw[sa, 1] - cw[su, 1], cw[sa, 2] - cw[su, 2], GJK_TOL, target + pad)
    return d - pad


@numba.njit(**JIT_INLINE)
def vertex_inside(i, p, model, ws):
    """True if a surface point of pair p's robot geometry is inside the (padded)
    obstacle at node i, whose geometry poses are set.

    Only meaningful (and only called) for PAIR_BOX pairs whose obstacle is represented
    exactly, or PAIR_GROUP pairs (their members that are); then it is an exact
    collision verdict.  The points are grouped by voxel; a
    group whose enclosing sphere stays outside the obstacle is skipped.
    """
    pairs, obstacles = model.pairs, model.obstacles
    if pairs.kind[p] == PAIR_GROUP:
        return group_vertex_inside(i, p, model, ws)
    b = pairs.b[p]
    if not obstacles.box_exact[b]:
        return False
    return surface_inside(i, pairs.a[p], b, obstacles.box_round[b] + pairs.padding[p], model, ws)
