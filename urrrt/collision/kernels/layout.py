"""The typed boundary of the kernels: packed scene, scratch workspace, named slots.

:class:`urrrt.collision.checker.MotionChecker` packs its scene into a :class:`Model`
(read-only once built) and owns one :class:`Workspace` (scratch, private to it).  The
kernels take these two structures; numba compiles each ``NamedTuple`` of arrays into a
struct whose fields are read by name, so no array is addressed by its position.

The entry points called from Python take both as :func:`pack_args` (the same arrays in
plain nested tuples) and rebuild the NamedTuples with :func:`unpack_args`, which costs
nothing in compiled code.  Passing the NamedTuples themselves would cost about 6 us more
per call (11 us instead of 5): numba's dispatcher fingerprints a NamedTuple argument by
its field names, a plain tuple only by its items' types.

Shapes: J joints, G robot geometries, S spheres (outer and covering), O rounded boxes,
L horizontal planes, C obstacle groups with K members in all, P collision pairs, V hull
vertices, E hull edges (each direction once), N surface points, H voxel groups of surface
points, B tree nodes and T triangles of the robot meshes, Q convex pieces of them, M bisection
nodes.  Lengths are
m, angles rad.
"""

from __future__ import annotations

from typing import Literal, NamedTuple, TypedDict

import numba
import numpy as np


class JitOptions(TypedDict, total=False):
    """Keyword arguments of ``numba.njit`` that the kernels set."""

    cache: bool
    fastmath: bool
    nogil: bool
    inline: Literal["never", "always"]


#: Options of every kernel: cached on disk, no fast-math (bounds must stay exact), no GIL.
JIT: JitOptions = {"cache": True, "fastmath": False, "nogil": True}
#: Options of the kernels that take a whole Model or Workspace below the entry points:
#: numba passes every array of a structure as separate arguments (hundreds of them), so
#: these are inlined into their callers (a call would cost more than their work).
JIT_INLINE: JitOptions = {**JIT, "inline": "always"}

# ------------------------------------------------------------------- verdicts
#: The checked state or segment is proven free.
FREE = 1
#: A checked state is in exact collision (or outside the joint limits).
COLLIDES = 0
#: Coal must decide the (node, pair) named by ``state[ST_NODE]``, ``state[ST_PAIR]``.
UNDECIDED = 2
#: The segment could not be certified above ``min_step``: rejected (conservative).
TOO_CLOSE = 3

# ----------------------------------------------------------------- pair kinds
#: Robot geometry ``a`` against rounded box ``b``.
PAIR_BOX = 0
#: Robot geometry ``a`` against the solid half-space ``z <= plane_z[b]``.
PAIR_PLANE = 1
#: Robot geometry ``a`` against robot geometry ``b``.
PAIR_SELF = 2
#: Robot geometry ``a`` against every member of obstacle group ``b``
#: (:mod:`urrrt.collision.kernels.groups`).
PAIR_GROUP = 3

# ------------------------------------------- slots of Workspace.state (int64)
#: Which end node is still to be bounded: PHASE_START (both, the far end first),
#: PHASE_END (the far end; the near one was reused), PHASE_NEAR (the near end, after the
#: far one), or PHASE_BISECT.
ST_PHASE = 0
#: First queued segment not yet checked (index into queue_i / queue_j).
ST_HEAD = 1
#: One past the last queued segment.
ST_TAIL = 2
#: Next free node (the midpoint handed to coal, while bisecting).
ST_NEXT = 3
#: The two end nodes of the segment whose midpoint was handed to coal.
ST_SEG_I = 4
ST_SEG_J = 5
#: On UNDECIDED: the node whose pair coal must decide.
ST_NODE = 6
#: On UNDECIDED: the pair coal must decide; -1 when the node budget ran out instead.
ST_PAIR = 7
N_STATE = 8

#: Values of ``state[ST_PHASE]``.
PHASE_START = 0
PHASE_END = 1
PHASE_BISECT = 2
PHASE_NEAR = 3

# ------------------------------------------- slots of Workspace.stats (int64)
#: Configurations bounded (FK and sphere bounds).
STAT_CONFIGS = 0
#: Hull (GJK) or exact-floor bounds computed.
STAT_HULL_BOUNDS = 1
#: Segments tested against the motion bound.
STAT_SEGMENTS = 2
#: Pairs handed to coal, one slot per pair kind (slot STAT_UNDECIDED_BOX + kind).
STAT_UNDECIDED_BOX = 3
STAT_UNDECIDED_PLANE = 4
STAT_UNDECIDED_SELF = 5
#: Segments handed back because the bisection node budget ran out.
STAT_BUDGET_OUT = 6
#: Start nodes taken from the end node of the previous segment.
STAT_END_REUSED = 7
#: Exact mesh bounds computed (BVH of a robot mesh against an obstacle).
STAT_MESH_BOUNDS = 8
#: Collisions the mesh bound proved (a triangle within the padding of the obstacle).
STAT_MESH_COLLIDES = 9
#: Pairs the mesh bound cleared at a node where the spheres and the hull could not.
STAT_MESH_CLEARED = 10
#: Triangles the mesh bounds visited (each a small GJK).
STAT_MESH_TRIANGLES = 11
#: Mesh bounds whose triangle budget ran out (they return the bound reached so far).
STAT_MESH_BUDGET_OUT = 12
#: Pairs cleared at a bisection midpoint by the bound handed down from the segment's
#: ends (the larger end bound minus the motion to the midpoint).
STAT_INHERITED = 13
#: Piece bounds computed (a self pair's convex pieces, :mod:`~urrrt.collision.kernels.pieces`).
STAT_PIECE_BOUNDS = 14
#: Self pairs the piece bound cleared at a node where the spheres and the hulls could not.
STAT_PIECE_CLEARED = 15
#: Start nodes kept in node 0 from the previous segment, which started there too.
STAT_START_KEPT = 16
N_STATS = 17

# ---------------------------------------- values of Workspace.tier (int64)
#: A PAIR_GROUP pair of which only the group's box is bounded (its members are not yet
#: visited: :func:`urrrt.collision.kernels.certify.group_members`).
TIER_GROUP_BOX = -1
#: Only the sphere bound (and possibly an unconverged hull bound) is known.
TIER_SPHERES = 0
#: The hull bound converged short of what was asked.
TIER_HULL = 1
#: The exact mesh bound converged short of what was asked (only coal is tighter).
TIER_MESH = 2
#: The mesh bound proved a collision (a triangle within the padding of the obstacle).
TIER_HIT = 3

# ------------------------------- obstacle shapes of BvhPack.box_shape (int64)
#: The rounded box is the obstacle (box, sphere, capsule): exact.
SHAPE_ROUNDED_BOX = 0
#: A cylinder along the box's z axis (radius, half length in BvhPack.box_cyl): exact.
SHAPE_CYLINDER = 1
#: Only bounded by its box (mesh obstacle): lower bounds only, no collision verdict.
SHAPE_BOUNDED = 2


class RobotPack(NamedTuple):
    """The serial chain and the robot geometries with their spheres.

    Attributes:
        joint_R: (J, 3, 3) rotation of each joint's placement in its parent joint.
        joint_t: (J, 3) m, translation of that placement.
        joint_axis: (J, 3) unit axis of each revolute joint, in its own frame.
        q_lo: (J,) rad, lower joint limits.
        q_hi: (J,) rad, upper joint limits.
        geom_joint: (G,) int64 parent joint of each geometry (0: fixed to the world).
        geom_R: (G, 3, 3) rotation of each geometry in its parent joint's frame.
        geom_t: (G, 3) m, translation of it.
        outer: (G,) int64 sphere index of each geometry's outer sphere, which contains
            the whole geometry (only used for a coarse early out).
        outer_r: (G,) m, radius of that sphere.
        sphere_start: (G,) int64 first covering sphere of each geometry.
        sphere_count: (G,) int64 number of its covering spheres.
        sphere_geom: (S,) int64 geometry of each sphere.
        sphere_c: (S, 3) m, sphere centre in its geometry's frame.
        sphere_r: (S,) m, sphere radius.
    """

    joint_R: np.ndarray
    joint_t: np.ndarray
    joint_axis: np.ndarray
    q_lo: np.ndarray
    q_hi: np.ndarray
    geom_joint: np.ndarray
    geom_R: np.ndarray
    geom_t: np.ndarray
    outer: np.ndarray
    outer_r: np.ndarray
    sphere_start: np.ndarray
    sphere_count: np.ndarray
    sphere_geom: np.ndarray
    sphere_c: np.ndarray
    sphere_r: np.ndarray


class ObstaclePack(NamedTuple):
    """Static obstacles as rounded boxes (each contains its obstacle) and floors.

    Attributes:
        box_c: (O, 3) m, box centre in the world.
        box_R: (O, 3, 3) box rotation in the world.
        box_half: (O, 3) m, half extents.
        box_round: (O,) m, rounding radius (the obstacle is within it of the box).
        box_exact: (O,) bool, the rounded box *is* the obstacle (box, sphere, capsule),
            so a surface point inside it is an exact collision.
        plane_z: (L,) m, each floor is the solid half-space z <= plane_z.
        group_box: (C,) int64 rounded box (not exact, no rounding) of each obstacle
            group, containing every member's rounded box.
        member_start: (C,) int64 first member of each group in ``members``.
        member_count: (C,) int64 number of its members.
        members: (K,) int64 rounded box of each member, group after group.
    """

    box_c: np.ndarray
    box_R: np.ndarray
    box_half: np.ndarray
    box_round: np.ndarray
    box_exact: np.ndarray
    plane_z: np.ndarray
    group_box: np.ndarray
    member_start: np.ndarray
    member_count: np.ndarray
    members: np.ndarray


class PairPack(NamedTuple):
    """The collision pairs: those with no obstacle group in the order of the scene's
    ``collisionPairs``, then one PAIR_GROUP pair per robot geometry and obstacle group.

    Attributes:
        kind: (P,) int64 PAIR_BOX, PAIR_PLANE, PAIR_SELF or PAIR_GROUP.
        a: (P,) int64 robot geometry.
        b: (P,) int64 rounded box, plane or group index (by kind), or the other geometry.
        padding: (P,) m, subtracted from the distance (0 for self pairs).
        weight: (P, J) m/rad, W[p]: no point of the pair moves relative to the other
            side by more than ``weight[p] . |dq|``.
        moving: (P,) int64 the geometry whose axis distances tighten ``weight[p]``
            (``a``, or the deeper one of a self pair).
        floor: (P,) m, a lower bound of the pair's distance at every configuration
            within the joint limits (-inf where none is known); where it is above the
            padding the pair is free everywhere, and no segment bounds it.
        reach_class: (P,) int64 the pair's reach class: pairs with the same ``weight``
            row and ``moving`` geometry (a robot geometry's pairs with all obstacles)
            move by the same bound along a segment, computed once per class.
        class_pair: (C,) int64 the first pair of each reach class.
        floor_joint: (P,) int64, the joint (column of q) whose value picks the pair's
            piecewise floor from ``floor_cells``, -1 for none.
        floor_cells: (P, C) m: on cell c of that joint's range (C equal cells from
            ``RobotPack.q_lo`` to ``q_hi``), a lower bound of the pair's distance at
            every configuration within the joint limits whose joint value is in the
            cell (-inf where none is known).
    """

    kind: np.ndarray
    a: np.ndarray
    b: np.ndarray
    padding: np.ndarray
    weight: np.ndarray
    moving: np.ndarray
    floor: np.ndarray
    reach_class: np.ndarray
    class_pair: np.ndarray
    floor_joint: np.ndarray
    floor_cells: np.ndarray


class HullPack(NamedTuple):
    """Convex hull vertices of the robot geometries, with their vertex graphs.

    Attributes:
        v: (V, 3) m, vertices in their geometry's frame, geometry after geometry.
        geom_start: (G,) int64 first vertex of each geometry.
        geom_count: (G,) int64 number of its vertices.
        nb_ptr: (V + 1,) int64 CSR row pointers of the hull edges.
        nb_idx: (E,) int64 neighbour vertex of each edge (indices into ``v``).
    """

    v: np.ndarray
    geom_start: np.ndarray
    geom_count: np.ndarray
    nb_ptr: np.ndarray
    nb_idx: np.ndarray


class SurfacePack(NamedTuple):
    """Points on the robot geometries' surfaces, grouped by voxel.

    Attributes:
        v: (N, 3) m, points in their geometry's frame, each voxel's points contiguous.
        group_c: (H, 3) m, centre of each group's enclosing sphere.
        group_r: (H,) m, its radius.
        group_start: (H,) int64 first point of each group.
        group_count: (H,) int64 number of its points.
        geom_group_start: (G,) int64 first group of each geometry.
        geom_group_count: (G,) int64 number of its groups.
    """

    v: np.ndarray
    group_c: np.ndarray
    group_r: np.ndarray
    group_start: np.ndarray
    group_count: np.ndarray
    geom_group_start: np.ndarray
    geom_group_count: np.ndarray


class BvhPack(NamedTuple):
    """Bounding-sphere trees over the triangles of the robot meshes, and the exact shape
    of each obstacle (for the exact mesh bound of :mod:`urrrt.collision.kernels.bvh`).

    Every node's sphere contains the vertices of all triangles below it, hence (a sphere
    is convex) the triangles themselves.  A leaf holds ``node_count`` consecutive
    triangles from ``node_start``; an inner node has ``node_count == 0`` and two children.

    Attributes:
        node_c: (B, 3) m, sphere centre in its geometry's frame.
        node_r: (B,) m, sphere radius.
        node_left: (B,) int64 first child (-1 for a leaf).
        node_right: (B,) int64 second child (-1 for a leaf).
        node_start: (B,) int64 first triangle of a leaf (index into ``tri``).
        node_count: (B,) int64 number of triangles of a leaf (0 for an inner node).
        tri: (T, 3, 3) m, triangle vertices (triangle, corner, xyz) in the geometry's frame.
        geom_root: (G,) int64 root node of each robot geometry's tree (-1: not a mesh).
        box_shape: (O,) int64 SHAPE_* of each rounded box's obstacle.
        box_cyl: (O, 2) m, radius and half length of a SHAPE_CYLINDER obstacle (0 else).
    """

    node_c: np.ndarray
    node_r: np.ndarray
    node_left: np.ndarray
    node_right: np.ndarray
    node_start: np.ndarray
    node_count: np.ndarray
    tri: np.ndarray
    geom_root: np.ndarray
    box_shape: np.ndarray
    box_cyl: np.ndarray


class PiecePack(NamedTuple):
    """Convex pieces of the robot meshes (:mod:`urrrt.collision.pieces`): the pieces of
    a mesh together contain all its triangles.

    The first five fields are named as in :class:`HullPack`, with pieces in place of
    geometries, so that the hull support function and GJK read both.

    Attributes:
        v: (V, 3) m, hull vertices of each piece in its geometry's frame, piece after piece.
        geom_start: (Q,) int64 first vertex of each piece.
        geom_count: (Q,) int64 number of its vertices.
        nb_ptr: (V + 1,) int64 CSR row pointers of the pieces' hull edges.
        nb_idx: (E,) int64 neighbour vertex of each edge (indices into ``v``).
        center: (Q, 3) m, centre of each piece's enclosing sphere in its geometry's frame.
        radius: (Q,) m, its radius.
        piece_first: (G,) int64 first piece of each robot geometry.
        piece_count: (G,) int64 number of its pieces (0: not a mesh, no piece bound).
    """

    v: np.ndarray
    geom_start: np.ndarray
    geom_count: np.ndarray
    nb_ptr: np.ndarray
    nb_idx: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    piece_first: np.ndarray
    piece_count: np.ndarray


class Model(NamedTuple):
    """Everything the kernels read about one scene (read-only once packed)."""

    robot: RobotPack
    obstacles: ObstaclePack
    pairs: PairPack
    hulls: HullPack
    surface: SurfacePack
    bvh: BvhPack
    pieces: PiecePack


class Workspace(NamedTuple):
    """Scratch arrays of the kernels, one per checker; node i holds row i of each.

    Attributes:
        q: (M, J) rad, configuration of each bisection node.
        geom_R: (M, G, 3, 3) world rotation of each geometry at that node.
        geom_t: (M, G, 3) m, world position of each geometry.
        sphere_w: (M, S, 3) m, world sphere centres.
        lb: (M, P) m, lower bound of (distance - padding) per pair.
        arg_s: (M, P) int64 sphere (of ``a``) that gave the sphere bound.
        arg_u: (M, P) int64 sphere of ``b`` for a self pair (-1 otherwise).
        refined: (M, P) bool, ``lb`` cannot be tightened further.
        tier: (M, P) int64 TIER_*: the tightest bound tier that converged for the pair.
        inherit: (M, P) m, a lower bound of (distance - padding) at a bisection midpoint
            from the ends of the segment it halves (-1e300 at the segment's ends).
        queue_i: (2M,) int64 first end node of each queued segment.
        queue_j: (2M,) int64 second end node.
        axis_dir: (M, J, 3) world direction of each joint axis.
        axis_point: (M, J, 3) m, a point on each joint axis.
        axis_dist: (M, G, J) m, bound on the distance of any point of geometry g from
            the axis of joint k (0 where joint k does not move g).
        memo_q: (J,) rad, configuration of the end node kept in node 1.
        memo_valid: (2,) int64, [0]: 1 when node 1 holds a bounded end node at
            ``memo_q``; [1]: 1 when node 0 holds the bounded start node of the last
            :func:`~urrrt.collision.kernels.certify.certify_motion` (at ``q[0]``).
        exact: (M, P) bool, coal supplied the exact bound of that node and pair.
        exact_value: (M, P) m, that bound (coal's distance minus padding).
        state: (N_STATE,) int64 resumable state, slots ``ST_*``.
        stats: (N_STATS,) int64 counters, slots ``STAT_*``.
    """

    q: np.ndarray
    geom_R: np.ndarray
    geom_t: np.ndarray
    sphere_w: np.ndarray
    lb: np.ndarray
    arg_s: np.ndarray
    arg_u: np.ndarray
    refined: np.ndarray
    tier: np.ndarray
    inherit: np.ndarray
    queue_i: np.ndarray
    queue_j: np.ndarray
    axis_dir: np.ndarray
    axis_point: np.ndarray
    axis_dist: np.ndarray
    memo_q: np.ndarray
    memo_valid: np.ndarray
    exact: np.ndarray
    exact_value: np.ndarray
    state: np.ndarray
    stats: np.ndarray


def make_workspace(model: Model, max_nodes: int) -> Workspace:
    """Scratch arrays for the kernels on ``model``; ``max_nodes`` bounds the bisection."""
    M = int(max_nodes)
    nj = model.robot.joint_R.shape[0]
    n_geoms = model.robot.geom_joint.shape[0]
    n_spheres = model.robot.sphere_r.shape[0]
    n_pairs = model.pairs.kind.shape[0]
    return Workspace(
        q=np.empty((M, nj)),
        geom_R=np.empty((M, n_geoms, 3, 3)),
        geom_t=np.empty((M, n_geoms, 3)),
        sphere_w=np.empty((M, n_spheres, 3)),
        lb=np.empty((M, n_pairs)),
        arg_s=np.empty((M, n_pairs), dtype=np.int64),
        arg_u=np.empty((M, n_pairs), dtype=np.int64),
        refined=np.zeros((M, n_pairs), dtype=np.bool_),
        tier=np.zeros((M, n_pairs), dtype=np.int64),
        inherit=np.full((M, n_pairs), -1e300),
        queue_i=np.empty(2 * M, dtype=np.int64),
        queue_j=np.empty(2 * M, dtype=np.int64),
        axis_dir=np.empty((M, nj, 3)),
        axis_point=np.empty((M, nj, 3)),
        axis_dist=np.empty((M, n_geoms, nj)),
        memo_q=np.zeros(nj),
        memo_valid=np.zeros(2, dtype=np.int64),
        exact=np.zeros((M, n_pairs), dtype=np.bool_),
        exact_value=np.zeros((M, n_pairs)),
        state=np.zeros(N_STATE, dtype=np.int64),
        stats=np.zeros(N_STATS, dtype=np.int64),
    )


def pack_args(model: Model, ws: Workspace) -> tuple:
    """``model`` and ``ws`` as the plain nested tuples the entry points take (same arrays)."""
    return tuple(tuple(part) for part in model), tuple(ws)


@numba.njit(**JIT_INLINE)
def unpack_args(args):
    """The (Model, Workspace) that :func:`pack_args` flattened, as NamedTuples again."""
    model, ws = args
    robot, obstacles, pairs, hulls, surface, bvh, pieces = model
    return (
        Model(
            RobotPack(*robot),
            ObstaclePack(*obstacles),
            PairPack(*pairs),
            HullPack(*hulls),
            SurfacePack(*surface),
            BvhPack(*bvh),
            PiecePack(*pieces),
        ),
        Workspace(*ws),
    )
