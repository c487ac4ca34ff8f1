"""Certification of configurations and straight segments with bounds only.

The entry points (:func:`certify_motion`, :func:`check_config`,
:func:`sphere_bounds_at`) take ``args = pack_args(model, ws)``: the packed
:class:`~urrrt.collision.kernels.layout.Model` and the caller's
:class:`~urrrt.collision.kernels.layout.Workspace`; the functions below them take the
two NamedTuples.

The only *collision* verdicts taken here are exact: a floor below the lowest hull
vertex, a mesh triangle within the padding of an obstacle that is represented exactly
(box, sphere, capsule, cylinder; :mod:`~urrrt.collision.kernels.bvh`), or a surface
point of a robot box inside such an obstacle, which is what coal reports.  Everything
else that cannot be decided is handed back (UNDECIDED) for coal to decide; the caller
stores coal's exact bound in ``ws.exact`` / ``ws.exact_value`` and calls again with
``resume=True``.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.bounds import (
    COARSE_CLEARANCE,
    cell_floor,
    group_members,
    plane_bound,
    sphere_bounds,
    vertex_inside,
)
from urrrt.collision.kernels.bvh import has_mesh_bound, pair_mesh_bound
from urrrt.collision.kernels.geometry import geom_poses
from urrrt.collision.kernels.groups import group_hull_bound
from urrrt.collision.kernels.layout import (
    COLLIDES,
    FREE,
    JIT,
    JIT_INLINE,
    PAIR_BOX,
    PAIR_GROUP,
    PAIR_PLANE,
    PAIR_SELF,
    PHASE_BISECT,
    PHASE_END,
    PHASE_NEAR,
    PHASE_START,
    ST_HEAD,
    ST_NEXT,
    ST_NODE,
    ST_PAIR,
    ST_PHASE,
    ST_SEG_I,
    ST_SEG_J,
    ST_TAIL,
    STAT_BUDGET_OUT,
    STAT_CONFIGS,
    STAT_END_REUSED,
    STAT_HULL_BOUNDS,
    STAT_INHERITED,
    STAT_MESH_BOUNDS,
    STAT_MESH_CLEARED,
    STAT_MESH_COLLIDES,
    STAT_PIECE_BOUNDS,
    STAT_PIECE_CLEARED,
    STAT_SEGMENTS,
    STAT_START_KEPT,
    STAT_UNDECIDED_BOX,
    TIER_GROUP_BOX,
    TIER_HIT,
    TIER_HULL,
    TIER_MESH,
    TIER_SPHERES,
    TOO_CLOSE,
    UNDECIDED,
    unpack_args,
)
from urrrt.collision.kernels.pieces import has_piece_bound, piece_bound

#: When a node is bounded, a pair the spheres cannot clear is tightened up to this, m.
EVAL_TARGET = 0.02


@numba.njit(**JIT_INLINE)
def bound_node(i, model, ws):
    """FK and sphere bounds of node i (configuration ws.q[i]) into its workspace rows."""
    geom_poses(ws.q[i], model.robot, ws.geom_R[i], ws.geom_t[i], ws.axis_dir[i], ws.axis_point[i])
    sphere_bounds(i, model, ws)


@numba.njit(**JIT)
def eval_node(i, model, ws):
    """Bound node i (configuration ws.q[i]); returns FREE, COLLIDES or UNDECIDED.

    Also fills ws.axis_dist[i, g, k]: a bound on the distance (m) of any point of
    geometry g from the axis of joint k at this configuration (0 where k does not move g).

    Exact (coal) bounds that the caller supplied for pairs of this node (ws.exact,
    ws.exact_value) are used as they are, and so is the bound ws.inherit[i] handed down
    from the ends of the segment this node halves where it is larger than the spheres';
    on UNDECIDED, state[ST_NODE], state[ST_PAIR] name the node and the first pair coal
    must decide.
    """
    robot, pairs = model.robot, model.pairs
    stats, state = ws.stats, ws.state
    lb, refined = ws.lb, ws.refined
    # bound_node's two calls, not bound_node: an inlined call counts a reference of every
    # array of its arguments (here the whole model and workspace) each time it runs
    geom_poses(ws.q[i], robot, ws.geom_R[i], ws.geom_t[i], ws.axis_dir[i], ws.axis_point[i])
    sphere_bounds(i, model, ws)
    stats[STAT_CONFIGS] += 1
    g_joint, g_outer, g_outer_r = robot.geom_joint, robot.outer, robot.outer_r
    nj = robot.joint_R.shape[0]
    # full indices, no row views: each view is an atomic reference count
    sw, a_dir, a_pt, a_dist = ws.sphere_w, ws.axis_dir, ws.axis_point, ws.axis_dist
    for g in range(g_joint.shape[0]):
        o = g_outer[g]
        for k in range(nj):
            if k >= g_joint[g]:
                a_dist[i, g, k] = 0.0
                continue
            dx = sw[i, o, 0] - a_pt[i, k, 0]
            dy = sw[i, o, 1] - a_pt[i, k, 1]
            dz = sw[i, o, 2] - a_pt[i, k, 2]
            cx = dy * a_dir[i, k, 2] - dz * a_dir[i, k, 1]
            cy = dz * a_dir[i, k, 0] - dx * a_dir[i, k, 2]
            cz = dx * a_dir[i, k, 1] - dy * a_dir[i, k, 0]
            a_dist[i, g, k] = np.sqrt(cx * cx + cy * cy + cz * cz) + g_outer_r[g]
    for p in range(pairs.kind.shape[0]):
        if ws.exact[i, p]:
            lb[i, p] = ws.exact_value[i, p]
            refined[i, p] = True
            continue
        refined[i, p] = False
        if ws.inherit[i, p] > lb[i, p]:  # the bound the segment's ends hand down
            if lb[i, p] <= 0.0 < ws.inherit[i, p]:
                stats[STAT_INHERITED] += 1
            lb[i, p] = ws.inherit[i, p]
        if lb[i, p] > 0.0:
            continue
        if ws.tier[i, p] == TIER_GROUP_BOX and group_members(i, p, model, ws) > 0.0:
            continue
        d = refine(i, p, model, ws, EVAL_TARGET)
        kind = pairs.kind[p]
        if d > 0.0:
            if ws.tier[i, p] == TIER_MESH:
                stats[STAT_PIECE_CLEARED if kind == PAIR_SELF else STAT_MESH_CLEARED] += 1
            continue
        if ws.tier[i, p] == TIER_HIT:
            return COLLIDES  # a triangle within the padding of an exact obstacle
        if kind == PAIR_PLANE:
            return COLLIDES  # the lowest vertex is below the (padded) floor: exact
        # a group's members are not on the mesh tier: the surface points, then coal
        if ((kind == PAIR_BOX and ws.tier[i, p] < TIER_MESH) or kind == PAIR_GROUP) \
                and vertex_inside(i, p, model, ws):
            return COLLIDES
        # one counter per pair kind; a group of boxes counts as a box
        stats[STAT_UNDECIDED_BOX + (PAIR_BOX if kind == PAIR_GROUP else kind)] += 1
        state[ST_NODE] = i
        state[ST_PAIR] = p
        return UNDECIDED
    return FREE


@numba.njit(**JIT_INLINE)
def refine(i, p, model, ws, target):
    """Tighten ws.lb[i, p] towards ``target`` (m); returns it.

    First the hull bound; where it converges at or below 0 (the pair is not clear of
    the padding), the exact mesh bound of a robot mesh against an obstacle, or the piece
    bound of two meshes (a self pair).  ws.tier[i, p] records the tier that converged
    (TIER_MESH also for the piece bound; TIER_HIT: the mesh bound proved a collision);
    ws.refined[i, p] is set once the bound cannot be tightened further.
    """
    lb, refined, tier, stats = ws.lb, ws.refined, ws.tier, ws.stats
    if refined[i, p] or lb[i, p] >= target:
        return lb[i, p]
    if tier[i, p] == TIER_GROUP_BOX and group_members(i, p, model, ws) >= target:
        return lb[i, p]
    pairs = model.pairs
    kind, a, b = pairs.kind[p], pairs.a[p], pairs.b[p]
    if tier[i, p] == TIER_SPHERES:
        stats[STAT_HULL_BOUNDS] += 1
        if kind == PAIR_GROUP:
            d = group_hull_bound(i, p, model, ws, target, COARSE_CLEARANCE)
        else:  # the arrays plane_bound reads, not the model and workspace (see there)
            d = plane_bound(kind, a, b, pairs.padding[p], ws.geom_R[i], ws.geom_t[i],
                            ws.sphere_w[i], ws.arg_s[i, p], ws.arg_u[i, p], model.hulls,
                            model.obstacles, target)
        if d > lb[i, p]:
            lb[i, p] = d
        if d >= target:
            return lb[i, p]
        tier[i, p] = TIER_HULL  # converged short of the target (or the hulls overlap)
    self_pieces = has_piece_bound(kind, a, b, model.pieces.piece_count)
    if lb[i, p] > 0.0 or not (self_pieces or has_mesh_bound(kind, a, model.bvh.geom_root)):
        # the mesh walk costs up to a coal query: only where the pair is not yet clear
        refined[i, p] = True
        return lb[i, p]
    tier[i, p] = TIER_MESH
    if self_pieces:
        stats[STAT_PIECE_BOUNDS] += 1
        d = piece_bound(i, p, model, ws, target)
    else:
        stats[STAT_MESH_BOUNDS] += 1
        d, collides = pair_mesh_bound(i, p, model, ws, target)
        if collides:
            stats[STAT_MESH_COLLIDES] += 1
            tier[i, p] = TIER_HIT
            refined[i, p] = True
            return lb[i, p]
    if d > lb[i, p]:
        lb[i, p] = d
    if d < target:
        refined[i, p] = True  # converged short of the target: only coal is tighter
    return lb[i, p]


@numba.njit(**JIT)
def class_reaches(class_pair, i, j, dq, W, p_hi, n_r, out):
    """out[c]: bound (m) on how far any point of pair class_pair[c] moves (relative to the
    pair's other side) along the segment between nodes i and j, whose joint steps are
    dq (J,) rad.

    |motion| <= sum_k dq_k * lever_k, lever_k = min(global bound W[p, k], axis distance at
    either end + half the drift that the later joints can add along the segment).  The
    levers hold at every point of the segment, so half the segment moves half as far.
    One call for all the classes: an inlined call per class would count a reference of
    each of its arrays per class.
    """
    for c in range(class_pair.shape[0]):
        p = class_pair[c]
        g = p_hi[p]
        reach = 0.0
        drift = 0.0
        for k in range(dq.shape[0] - 1, -1, -1):
            w = W[p, k]
            if w == 0.0:
                continue
            rk = min(n_r[i, g, k], n_r[j, g, k]) + 0.5 * drift
            reach += dq[k] * min(w, rk)
            drift += w * dq[k]
        out[c] = reach


@numba.njit(**JIT)
def certify_motion(qa, qb, args, min_step, refine_gap, resume):
    """Certify the straight segment qa -> qb ((J,) rad) with bounds only;
    ``args = pack_args(model, ws)``.

    Returns FREE (proven free), COLLIDES (a checked state is in exact collision, or an
    end is outside the joint limits), TOO_CLOSE (not certifiable above ``min_step``
    rad), or UNDECIDED: then state[ST_NODE], state[ST_PAIR] name the node and pair that
    coal must decide (state[ST_PAIR] = -1: the node budget ran out).  The caller stores
    coal's verdict as an exact bound (ws.exact, ws.exact_value) and calls again with
    ``resume=True`` to continue where the check stopped.  ``refine_gap`` (m): a pair
    whose certification gap is below it gets the tighter hull bound before a split.
    The workspace's node count bounds the number of bisection nodes.
    """
    model, ws = unpack_args(args)
    robot, pairs = model.robot, model.pairs
    W, p_hi = pairs.weight, pairs.moving
    p_class, class_pair = pairs.reach_class, pairs.class_pair
    P = W.shape[0]
    nj = robot.joint_R.shape[0]
    nq, lb, n_r = ws.q, ws.lb, ws.axis_dist
    qi, qj = ws.queue_i, ws.queue_j
    memo_q, memo = ws.memo_q, ws.memo_valid
    n_exact, st, stats = ws.exact, ws.state, ws.stats
    M = nq.shape[0]
    if not resume:
        lo = robot.q_lo
        hi = robot.q_hi
        for k in range(nj):
            if not (lo[k] <= qa[k] <= hi[k] and lo[k] <= qb[k] <= hi[k]):
                return COLLIDES  # outside the joint limits: invalid like a collision
        # RRT-Connect's connect loop starts each segment where the last one ended:
        # reuse that end node (node 1) instead of bounding it again.  The shortcut's
        # pruning tries several segments from one waypoint: node 0 still holds it,
        # bounded (memo[1] = 1), and is kept as it is.
        reuse = memo[0] == 1
        if reuse:
            for k in range(nj):
                if qa[k] != memo_q[k]:
                    reuse = False
        keep = not reuse and memo[1] == 1
        if keep:
            for k in range(nj):
                if qa[k] != nq[0, k]:
                    keep = False
        memo[0] = 0
        memo[1] = 0
        if keep:
            stats[STAT_START_KEPT] += 1
            st[ST_PHASE] = PHASE_END
        elif reuse:
            nq[0] = nq[1]
            ws.geom_R[0] = ws.geom_R[1]
            ws.geom_t[0] = ws.geom_t[1]
            ws.sphere_w[0] = ws.sphere_w[1]
            lb[0] = lb[1]
            ws.arg_s[0] = ws.arg_s[1]
            ws.arg_u[0] = ws.arg_u[1]
            ws.refined[0] = ws.refined[1]
            ws.tier[0] = ws.tier[1]
            ws.inherit[0] = ws.inherit[1]
            ws.axis_dir[0] = ws.axis_dir[1]
            ws.axis_point[0] = ws.axis_point[1]
            n_r[0] = n_r[1]
            n_exact[0] = n_exact[1]
            ws.exact_value[0] = ws.exact_value[1]
            stats[STAT_END_REUSED] += 1
            st[ST_PHASE] = PHASE_END
        else:
            nq[0] = qa
            n_exact[0] = False
            ws.inherit[0] = -1e300
            st[ST_PHASE] = PHASE_START
        nq[1] = qb
        n_exact[1] = False
        ws.inherit[1] = -1e300
    # the far end (node 1) first: a planner's segment starts at a tree node, known free,
    # and a blocked one most often ends in collision, which then costs one bound, not two
    ends_done = False
    if st[ST_PHASE] == PHASE_START or st[ST_PHASE] == PHASE_END:
        if st[ST_PHASE] == PHASE_END:
            memo[1] = 1  # node 0 (kept or reused) is bounded in full at nq[0]
        r = eval_node(1, model, ws)
        if r != FREE:
            return r
        memo_q[:] = nq[1]
        memo[0] = 1
        ends_done = st[ST_PHASE] == PHASE_END  # node 0 was reused or kept
        st[ST_PHASE] = PHASE_NEAR
        resume = False
    if st[ST_PHASE] == PHASE_NEAR and not ends_done:
        r = eval_node(0, model, ws)
        if r != FREE:
            return r
        memo[1] = 1  # node 0 is bounded in full at nq[0] (and only tightened from here on)
        ends_done = True
    if ends_done:
        st[ST_PHASE] = PHASE_BISECT
        st[ST_HEAD] = 0
        st[ST_TAIL] = 1
        st[ST_NEXT] = 2
        qi[0] = 0
        qj[0] = 1
        resume = False
    head = st[ST_HEAD]
    tail = st[ST_TAIL]
    n = st[ST_NEXT]
    if resume:  # the midpoint n of segment (ST_SEG_I, ST_SEG_J) was handed to coal
        i = st[ST_SEG_I]
        j = st[ST_SEG_J]
        r = eval_node(n, model, ws)
        if r != FREE:
            return r
        qi[tail] = i
        qj[tail] = n
        qi[tail + 1] = n
        qj[tail + 1] = j
        tail += 2
        n += 1
    # a pair whose floor over the joint limits clears its padding is free on every
    # segment between two configurations within them (the limits are a box)
    always_free = pairs.floor > pairs.padding
    dq = np.empty(nj)
    # a pair's reach is its class's: a robot geometry's pairs with all obstacles share one
    class_reach = np.empty(class_pair.shape[0])
    while head < tail:
        i = qi[head]
        j = qj[head]
        head += 1
        stats[STAT_SEGMENTS] += 1
        dmax = 0.0
        for k in range(nj):
            dq[k] = abs(nq[j, k] - nq[i, k])
            if dq[k] > dmax:
                dmax = dq[k]
        class_reaches(class_pair, i, j, dq, W, p_hi, n_r, class_reach)
        open_pair = False
        for p in range(P):
            if always_free[p]:
                continue
            k = pairs.floor_joint[p]
            if k >= 0 and cell_floor(pairs.floor_cells[p], robot.q_lo[k], robot.q_hi[k],
                                     nq[i, k], nq[j, k]) > pairs.padding[p]:
                continue
            reach = class_reach[p_class[p]]
            gap = reach - lb[i, p] - lb[j, p]
            if gap < 0.0:
                continue
            if ws.tier[i, p] == TIER_GROUP_BOX or ws.tier[j, p] == TIER_GROUP_BOX:
                # the group boxes alone do not certify: bound the members
                if ws.tier[i, p] == TIER_GROUP_BOX:
                    group_members(i, p, model, ws)
                if ws.tier[j, p] == TIER_GROUP_BOX:
                    group_members(j, p, model, ws)
                gap = reach - lb[i, p] - lb[j, p]
                if gap < 0.0:
                    continue
            if gap < refine_gap:
                need = reach + 1e-9
                refine(i, p, model, ws, need - lb[j, p])
                refine(j, p, model, ws, need - lb[i, p])
                if lb[i, p] + lb[j, p] > reach:
                    continue
            open_pair = True
            break
        if not open_pair:
            continue
        if dmax < min_step:
            return TOO_CLOSE
        if n >= M:
            stats[STAT_BUDGET_OUT] += 1
            st[ST_PAIR] = -1
            return UNDECIDED
        for k in range(nj):
            nq[n, k] = 0.5 * (nq[i, k] + nq[j, k])
        n_exact[n] = False
        # no point of pair p moves by more than half its reach from either end to the
        # midpoint, so its distance there is at least the larger end bound minus that
        for p in range(P):
            ws.inherit[n, p] = max(lb[i, p], lb[j, p]) - 0.5 * class_reach[p_class[p]]
        r = eval_node(n, model, ws)
        if r == UNDECIDED:
            st[ST_HEAD] = head
            st[ST_TAIL] = tail
            st[ST_NEXT] = n
            st[ST_SEG_I] = i
            st[ST_SEG_J] = j
        if r != FREE:
            return r
        qi[tail] = i
        qj[tail] = n
        tail += 1
        qi[tail] = n
        qj[tail] = j
        tail += 1
        n += 1
    return FREE


@numba.njit(**JIT)
def check_config(q, args, resume):
    """Validity of configuration q (J,) rad by bounds, in node 0: FREE, COLLIDES (also
    outside the joint limits) or UNDECIDED (then state[ST_NODE] = 0 and state[ST_PAIR]
    name the pair coal must decide; call again with ``resume=True``);
    ``args = pack_args(model, ws)``."""
    model, ws = unpack_args(args)
    if not resume:
        lo = model.robot.q_lo
        hi = model.robot.q_hi
        for k in range(lo.shape[0]):
            if not lo[k] <= q[k] <= hi[k]:
                return COLLIDES  # outside the joint limits
        ws.q[0] = q
        ws.exact[0] = False
        ws.inherit[0] = -1e300
        ws.memo_valid[1] = 0  # node 0 no longer holds certify_motion's start
    return eval_node(0, model, ws)


@numba.njit(**JIT)
def sphere_bounds_at(q, args):
    """Sphere lower bounds (P,) m of (distance - padding) of every pair at q (J,) rad
    (bounded in node 0); ``args = pack_args(model, ws)``."""
    model, ws = unpack_args(args)
    ws.memo_valid[1] = 0  # node 0 no longer holds certify_motion's start
    ws.q[0] = q
    bound_node(0, model, ws)
    for p in range(ws.lb.shape[1]):
        if ws.tier[0, p] == TIER_GROUP_BOX:
            group_members(0, p, model, ws)
    return ws.lb[0].copy()
