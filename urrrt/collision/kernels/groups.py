"""Broad phase of many obstacles: a robot geometry against a group of rounded boxes.

A scene with many box-like obstacles packs them into spatial groups
(:func:`urrrt.collision.checker.pack_obstacles`): each group has an axis-aligned
bounding box that contains every member's rounded box, and one pair
(``PAIR_GROUP``) per robot geometry and group stands for all of the geometry's pairs
with the members.  The bound of a group pair is the **minimum of its members' bounds**,
so it is never larger than any member's exact distance minus padding, and the
certification rule ``lb(q_a) + lb(q_b) > reach`` on it implies the rule for every
member (they share the geometry's weight row).  A far group costs one box distance; a
near one is bounded by its box until that is not enough
(:func:`urrrt.collision.kernels.bounds.group_members`), then visits its members,
skipping those whose outer-sphere bound cannot lower the minimum.

Node i of the workspace must have its geometry poses and world sphere centres set.
Lengths are m.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.geometry import box_closest_dir, box_sdist, to_world
from urrrt.collision.kernels.gjk import GJK_TOL, gjk_lower_bound
from urrrt.collision.kernels.layout import JIT, JIT_INLINE, PAIR_BOX, unpack_args

#: Members of a near group keep their outer-sphere bound above this fraction of the
#: caller's coarse clearance: the group's hull bound tightens the near ones when needed.
GROUP_COARSE = 0.4


@numba.njit(**JIT_INLINE)
def member_sphere_bound(cw, a, m, robot, obstacles, coarse_clearance, below):
    """Sphere lower bound (m, padding not subtracted) of the distance from robot geometry
    a to rounded box m, with world sphere centres cw (S, 3); returns (bound, sphere).

    The outer sphere's bound is returned as it is when it is at least ``below`` (it
    cannot lower a minimum already that small) or above ``coarse_clearance``.
    """
    o = robot.outer[a]
    c, R, half = obstacles.box_c[m], obstacles.box_R[m], obstacles.box_half[m]
    rb = obstacles.box_round[m]
    coarse = box_sdist(cw[o, 0], cw[o, 1], cw[o, 2], c, R, half) - robot.outer_r[a] - rb
    if coarse >= below or coarse > coarse_clearance:
        return coarse, o
    best = 1e300
    bs = robot.sphere_start[a]
    for s in range(robot.sphere_start[a], robot.sphere_start[a] + robot.sphere_count[a]):
        d = box_sdist(cw[s, 0], cw[s, 1], cw[s, 2], c, R, half) - robot.sphere_r[s] - rb
        if d < best:
            best = d
            bs = s
    return best, bs


@numba.njit(**JIT_INLINE)
def group_box_bound(cw, a, b, robot, obstacles):
    """Lower bound (m, padding not subtracted) of the distance from robot geometry a to
    every member of group b: its outer sphere against the group's box."""
    gb = obstacles.group_box[b]
    o = robot.outer[a]
    coarse = box_sdist(cw[o, 0], cw[o, 1], cw[o, 2], obstacles.box_c[gb], obstacles.box_R[gb],
                       obstacles.box_half[gb])
    return coarse - robot.outer_r[a]


@numba.njit(**JIT_INLINE)
def group_members_sphere_bound(cw, a, b, robot, obstacles, coarse_clearance):
    """The minimum of the sphere bounds (m, padding not subtracted) of robot geometry a
    against each member of group b; returns (bound, sphere that gave it)."""
    o = robot.outer[a]
    best = 1e300
    bs = o
    first = obstacles.member_start[b]
    for k in range(first, first + obstacles.member_count[b]):
        d, s = member_sphere_bound(cw, a, obstacles.members[k], robot, obstacles,
                                   GROUP_COARSE * coarse_clearance, best)
        if d < best:
            best = d
            bs = s
    return best, bs


@numba.njit(**JIT_INLINE)
def member_hull_bound(i, a, m, pad, s, model, ws, target):
    """GJK lower bound (m) of (distance - pad) from geometry a's hull to rounded box m at
    node i, started towards sphere s; stops once it reaches ``target``."""
    obstacles = model.obstacles
    cw = ws.sphere_w[i]
    u0, u1, u2 = box_closest_dir(cw[s, 0], cw[s, 1], cw[s, 2], obstacles.box_c[m],
                                 obstacles.box_R[m], obstacles.box_half[m])
    rb = obstacles.box_round[m]
    d = gjk_lower_bound(PAIR_BOX, ws.geom_R[i], ws.geom_t[i], a, m, model.hulls, obstacles, u0,
                        u1, u2, GJK_TOL, target + rb + pad)
    return d - rb - pad


@numba.njit(**JIT_INLINE)
def member_bound(i, a, m, pad, model, ws, target, coarse_clearance):
    """Lower bound (m) of (distance - pad) from geometry a to rounded box m at node i:
    the sphere bound, tightened with the hull bound when it is below ``target``."""
    d, s = member_sphere_bound(ws.sphere_w[i], a, m, model.robot, model.obstacles,
                               coarse_clearance, 1e300)
    d -= pad
    if d < target:
        h = member_hull_bound(i, a, m, pad, s, model, ws, target)
        if h > d:
            d = h
    return d


@numba.njit(**JIT_INLINE)
def group_hull_bound(i, p, model, ws, target, coarse_clearance):
    """Lower bound (m) of (distance - padding) of group pair p at node i: the minimum of
    its members' bounds.

    Branch and bound: the members are visited by increasing sphere bound and each is
    tightened with the hull bound (up to ``target``); once the next member's sphere
    bound is no smaller than the minimum found (or ``target``), it and all later members
    cannot lower the minimum below that value, so they are not tightened.
    """
    pairs, obstacles = model.pairs, model.obstacles
    a = pairs.a[p]
    b = pairs.b[p]
    pad = pairs.padding[p]
    first = obstacles.member_start[b]
    n = obstacles.member_count[b]
    sb = np.empty(n)
    ss = np.empty(n, dtype=np.int64)
    cw = ws.sphere_w[i]
    for k in range(n):  # a member whose outer sphere clears the target needs no more
        d, s = member_sphere_bound(cw, a, obstacles.members[first + k], model.robot, obstacles,
                                   coarse_clearance, target + pad)
        sb[k] = d - pad
        ss[k] = s
    order = np.argsort(sb)
    best = 1e300
    for k in order:
        need = min(target, best)
        if sb[k] >= need:
            return min(best, sb[k])  # this and the later members are no lower
        d = member_hull_bound(i, a, obstacles.members[first + k], pad, ss[k], model, ws, need)
        best = min(best, max(d, sb[k]))
    return best


@numba.njit(**JIT_INLINE)
def surface_inside(i, a, m, lim, model, ws):
    """True if a surface point of robot geometry a is within ``lim`` (m) of box m (its
    rounding plus the padding) at node i.  The points are grouped by voxel; a group whose
    enclosing sphere stays that far outside the box is skipped."""
    obstacles, surface = model.obstacles, model.surface
    R, t = ws.geom_R[i, a], ws.geom_t[i, a]
    c, Rb, half = obstacles.box_c[m], obstacles.box_R[m], obstacles.box_half[m]
    first = surface.geom_group_start[a]
    for h in range(first, first + surface.geom_group_count[a]):
        x, y, z = to_world(R, t, surface.group_c, h)
        if box_sdist(x, y, z, c, Rb, half) - surface.group_r[h] >= lim:
            continue
        start = surface.group_start[h]
        for k in range(start, start + surface.group_count[h]):
            x, y, z = to_world(R, t, surface.v, k)
            if box_sdist(x, y, z, c, Rb, half) < lim:
                return True
    return False


@numba.njit(**JIT_INLINE)
def group_vertex_inside(i, p, model, ws):
    """True if a surface point of group pair p's robot geometry is inside a member that
    is represented exactly (an exact collision verdict), at node i."""
    pairs, obstacles = model.pairs, model.obstacles
    a = pairs.a[p]
    b = pairs.b[p]
    pad = pairs.padding[p]
    cw = ws.sphere_w[i]
    first = obstacles.member_start[b]
    for k in range(first, first + obstacles.member_count[b]):
        m = obstacles.members[k]
        if not obstacles.box_exact[m]:
            continue
        d, _ = member_sphere_bound(cw, a, m, model.robot, obstacles, 0.0, 0.0)
        if d - pad > 0.0:
            continue
        if surface_inside(i, a, m, obstacles.box_round[m] + pad, model, ws):
            return True
    return False


@numba.njit(**JIT)
def group_member_bounds(i, p, args, target, coarse_clearance, out):
    """Each member's lower bound (m) of (distance - padding) of group pair p at node i
    (bounded by the last kernel call) into ``out`` (member_count[b],), tightened with the
    hull bound up to ``target``; ``args = pack_args(model, ws)``."""
    model, ws = unpack_args(args)
    pairs, obstacles = model.pairs, model.obstacles
    a = pairs.a[p]
    b = pairs.b[p]
    pad = pairs.padding[p]
    first = obstacles.member_start[b]
    for k in range(obstacles.member_count[b]):
        out[k] = member_bound(i, a, obstacles.members[first + k], pad, model, ws, target,
                              coarse_clearance)
