"""Certified motion checking: conservative sphere bounds in numba, coal as the exact judge.

A straight joint-space segment ``q(t) = q_a + t (q_b - q_a)``, t in [0, 1], is
declared free only when it is *proven* free, not when a few samples are:

1. **Covering spheres.**  Every robot collision geometry (URDF mesh, ee_link box,
   attached tool) is covered by a few spheres.  Each triangle is cut into pieces no
   longer than ``SPHERE_SPACING``, and each piece is assigned to one sphere that
   contains its three corners, so it contains the whole piece (a sphere is convex).
   Every obstacle is replaced by a rounded box that
   contains it (box: itself; sphere/capsule: exact; cylinder/mesh: bounding box;
   floor: its plane).  The sphere-to-rounded-box distance, minimised over the
   spheres of a link, is therefore a *lower bound* ``lb`` of the exact distance
   between the link and the obstacle (and likewise for self-collision pairs).
   Padding is subtracted from it for robot-obstacle pairs.
2. **Exact fallback.**  Where ``lb <= 0`` the bound cannot decide, the kernels
   tighten it with the convex hulls, then decide a robot mesh against a box,
   sphere, capsule or cylinder on its triangles (:mod:`urrrt.collision.bvh`); what
   is still undecided (self pairs, mesh obstacles, within ~1 um of the padding) goes
   to coal, which computes the exact collision (with the padding as security margin)
   and, if free, the exact distance, which replaces ``lb`` (a pair the kernel bounds
   above ``-LIKELY_FREE`` is asked its distance first: one clearly above the padding
   answers the collision query too).
3. **Motion bound (Schwarzer, Saha, Latombe 2005).**  When the joints move by
   ``dq``, no point of link g moves by more than ``sum_j R[g, j] |dq_j|``, where
   ``R[g, j]`` bounds the distance of any point of g from the axis of joint j
   (sum of the joint-to-joint offsets down the chain plus the link's own radius).
   For a self pair (g, h) with h nearer the base, only the joints between them
   change their relative pose.  A segment is free for a pair when
   ``lb(q_a) + lb(q_b) > W . |q_b - q_a|``: every intermediate configuration is
   within reach of one of the two certified clearance balls.
4. Segments that are not certified are bisected (breadth first, so collisions in
   the middle are found early).  A segment that still cannot be certified when
   its largest joint step is below ``min_step`` is *rejected*: the verdict
   "free" is always proven, "blocked" may be conservative within ~``min_step`` x
   lever arm (about 2 mm) of contact.

See ``docs/collision.md`` for the derivation and the figures.
"""

from __future__ import annotations

import copy
import logging
import weakref
from dataclasses import dataclass
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from urrrt.collision import floor_cache
from urrrt.collision import kernels as kn
from urrrt.collision.bvh import MeshTree, build_tree, mesh_triangles, pack_bvh
from urrrt.collision.kernels import entry as ke
from urrrt.collision.kernels.bounds import COARSE_CLEARANCE
from urrrt.collision.kernels.certify import EVAL_TARGET
from urrrt.collision.pack_cache import cached_packs
from urrrt.collision.pieces import (
    MeshPieces,
    concat_hulls,
    extreme_points,
    hull_graph,
    mesh_pieces,
)
from urrrt.errors import InvalidArgument, SceneError
from urrrt.kinematics.robot import joint_axis_local

log = logging.getLogger(__name__)

#: Target spacing of the covering spheres along a link, m.
SPHERE_SPACING = 0.05
#: Spacing of the points sampled on each mesh triangle for the exact "point inside an
#: obstacle" collision verdict, m (a penetration deeper than this is found without coal).
SURFACE_SPACING = 0.01
#: The surface points are visited by voxels of this edge, m (far voxels are skipped).
SURFACE_VOXEL = 0.03
#: A pair the kernel hands to coal with a bound above ``-LIKELY_FREE`` (m) is asked for
#: its distance first, and its collision only if that is not clearly positive; a pair
#: bounded deeper than that is asked for its collision first (on MBM bookshelf, 2 of 973
#: pairs above -5 mm collided, 1,399 of 1,631 below did).
LIKELY_FREE = 0.005
#: A coal distance above the pair's padding by more than this (m, well above coal's GJK
#: tolerance) proves that coal's padded collision query finds no contact, so that query
#: is skipped.
DISTANCE_SURE = 1e-6


@dataclass
class CheckerStats:
    """Counters of one checker (reset with :meth:`MotionChecker.reset_stats`).

    Attributes:
        configs: configurations bounded by the sphere kernel.
        exact_collisions: exact coal collision queries (pair level).
        exact_distances: exact coal distance queries (pair level).
        motions: segments checked.
        coal_fallbacks: queries the compiled bounds could not decide, handed to coal.
        rejected_min_step: segments rejected because they could not be certified
            above ``min_step``.
    """

    configs: int = 0
    exact_collisions: int = 0
    exact_distances: int = 0
    motions: int = 0
    coal_fallbacks: int = 0
    rejected_min_step: int = 0


class MotionChecker:
    """Certified segment checker for one :class:`urrrt.collision.scene.Scene`.

    Args:
        scene: the scene (robot, obstacles, padding).
        min_step: below this largest joint step (rad) an uncertified segment is rejected.

    Raises:
        SceneError: the robot is not a serial chain, or an obstacle has no bound.
    """

    def __init__(self, scene, min_step: float = 1e-3):
        self.scene = scene
        self.min_step = float(min_step)
        #: refine a pair with a tighter bound only when its certification gap is below this, m
        self.refine_gap = 0.05
        #: most bisection nodes the compiled fast path uses before handing over to coal
        self.max_nodes = 256
        self.stats = CheckerStats()
        robot = pack_robot(scene)
        #: (G, J) m/rad: bound on the distance of any point of geometry g from joint j's axis
        self.lever = lever_arms(scene)
        obstacles, slots = pack_obstacles(scene)
        #: the scene packed for the kernels (read-only)
        self.model = kn.Model(
            robot=robot,
            obstacles=obstacles,
            pairs=pack_pairs(scene, slots, self.lever),
            hulls=pack_hulls(scene),
            surface=pack_surface(scene),
            bvh=pack_bvh(scene, slots, [gp.tree for gp in robot_geometry_packs(scene)]),
            pieces=pack_pieces([gp.pieces for gp in robot_geometry_packs(scene)]),
        )
        self.n_pairs = len(self.model.pairs.kind)
        #: (P,) int64 collision pair of each kernel pair, -1 for an obstacle group's pair
        self.coal_pair = coal_pairs(scene, slots)
        #: (O,) int64 obstacle geometry of each rounded box (they are packed in geometry order)
        self._box_geom = np.array([gi for gi, (kind, _) in sorted(slots.items())
                                   if kind != kn.PAIR_PLANE], dtype=np.int64)
        #: (C,) int64 per collision pair, the kernel pair whose bound bounds it (its own,
        #: or its obstacle group's)
        self.kernel_pair = _kernel_pairs(scene, self.model, self.coal_pair, self._box_geom)
        self._work = kn.make_workspace(self.model, self.max_nodes)
        # both as the kernels' entry points take them (kernels.layout.pack_args)
        self._args = kn.pack_args(self.model, self._work)
        # what the entry point (kernels.entry.run) takes for the search and the shortcut
        # when it runs another operation
        self._idle = (ke.idle_search(self.model.robot.q_lo, self.model.robot.q_hi),
                      ke.idle_shortcut(len(self.model.robot.q_lo)))
        #: exact coal queries on the scene's pairs (this checker's own workspace)
        self._exact = scene.queries()
        self._derived: dict = {}  # (id(scene), margin, min_step) -> (scene, derived checker)
        self._load_kernels()
        self.reset_stats()

    def load_kernels(self) -> None:
        """The kernels' entry point loaded in this process, for this checker's argument
        types (the search and the shortcut pass the same ones), before anything is
        timed: a no-op after this checker's own construction loaded it (a checker that
        was not constructed here, e.g. unpickled, has not)."""
        # the dispatcher's dict, not ``signatures``: listing an OrderedDict hashes each key,
        # and the key of this signature is a tree of ~80 numba types (~50 us a call)
        if not ke.run.overloads:
            self._load_kernels()

    def _load_kernels(self) -> None:
        """Load (or compile, on the very first run: minutes of CPU, then cached on disk)
        the kernels' entry point now, so that no query pays for it."""
        if not kn.is_cached(ke.run):
            log.warning(
                "loading the collision kernels; on the first run after installing or "
                "updating urrrt numba compiles them (3-9 minutes of CPU on a 2-core "
                "machine, measured), later runs reuse the cache"
            )
        q_mid = 0.5 * (self.model.robot.q_lo + self.model.robot.q_hi)
        self.run_kernel(ke.OP_CHECK_CONFIG, q_mid)
        self.run_kernel(ke.OP_CERTIFY_MOTION, q_mid, q_mid)  # a first segment, untimed too

    def run_kernel(self, op: int, qa: np.ndarray, qb: np.ndarray | None = None, *,
                   resume: bool = False, bounds: np.ndarray | None = None,
                   search: tuple | None = None, shortcut: tuple | None = None,
                   verdict: int = -1, budget: int = 0) -> int:
        """Run operation ``op`` (``kernels.entry.OP_*``) on this checker's arguments; its
        result.  ``qa``, ``qb``: (J,) float64 rad, C-contiguous (``qb`` default ``qa``);
        ``bounds``: (P,) float64 for OP_SPHERE_BOUNDS; ``search``, ``shortcut``: the
        ``(tuple(work), tuple(params))`` of OP_SEARCH, OP_SHORTCUT (default: idle);
        ``verdict``, ``budget``: theirs (see :class:`kernels.entry.Call`).  A read-only
        ``qa``/``qb`` (Ray hands arrays over read-only) is copied: numba types a read-only
        array apart, and a second signature would be compiled, and fail where it writes."""
        qa = qa if qa.flags.writeable else qa.copy()
        qb = qa if qb is None else (qb if qb.flags.writeable else qb.copy())
        call = (op, qa, qb, self.min_step, self.refine_gap, resume,
                verdict, budget, qa if bounds is None else bounds)
        idle_search, idle_shortcut = self._idle
        return ke.run(self._args, call, idle_search if search is None else search,
                      idle_shortcut if shortcut is None else shortcut)

    # ----------------------------------------------------------------- bounds
    def sphere_bounds(self, q: np.ndarray) -> np.ndarray:
        """Sphere lower bounds (P,) m of (distance - padding) per kernel pair at q (6,) rad
        (kernel pair k is collision pair ``coal_pair[k]``, or a group when that is -1)."""
        self.stats.configs += 1
        bounds = np.empty(self.n_pairs)
        self.run_kernel(ke.OP_SPHERE_BOUNDS, np.ascontiguousarray(q, dtype=float),
                        bounds=bounds)
        return bounds

    def is_valid(self, q: np.ndarray) -> bool:
        """Exact validity of q (6,) rad: limits, then spheres, hulls and meshes where unsure."""
        q = np.ascontiguousarray(q, dtype=float)
        st = self.run_kernel(ke.OP_CHECK_CONFIG, q)
        while st == kn.UNDECIDED:
            if not self._decide_with_coal():
                return False
            st = self.run_kernel(ke.OP_CHECK_CONFIG, q, resume=True)
        return st == kn.FREE

    # ----------------------------------------------------------------- motion
    def check_motion(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        """True only if the segment q_a -> q_b ((6,) rad) is proven collision-free."""
        q_a = np.ascontiguousarray(q_a, dtype=float)
        q_b = np.ascontiguousarray(q_b, dtype=float)
        self.stats.motions += 1
        return self._certify(q_a, q_b)

    def _certify(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        st = self.run_kernel(ke.OP_CERTIFY_MOTION, q_a, q_b)
        return self.finish_motion(q_a, q_b, st)

    def finish_motion(self, q_a: np.ndarray, q_b: np.ndarray, st: int) -> bool:
        """The verdict on q_a -> q_b ((6,) rad) given the kernel's last answer ``st`` on it.

        For compiled callers of ``kn.certify_motion`` (the compiled planner): on
        UNDECIDED, coal decides the named pair and the kernel resumes, as in
        :meth:`check_motion`.
        """
        ws = self._work
        while st == kn.UNDECIDED:
            if ws.state[kn.ST_PAIR] < 0:
                # the bisection node budget ran out: certify the two halves on their own
                q_m = 0.5 * (q_a + q_b)
                return self._certify(q_a, q_m) and self._certify(q_m, q_b)
            if not self._decide_with_coal():
                return False
            st = self.run_kernel(ke.OP_CERTIFY_MOTION, q_a, q_b, resume=True)
        if st == kn.FREE:
            return True
        if st == kn.COLLIDES:
            return False
        if st == kn.TOO_CLOSE:
            self.stats.rejected_min_step += 1
        return False

    def _decide_with_coal(self) -> bool:
        """Coal's verdict on the (node, pair) the kernel could not decide.

        Returns False when the pair collides (exact, with the padding as coal's security
        margin); otherwise stores coal's exact distance minus padding as that node's
        bound, for the kernel to resume with.
        """
        ws = self._work
        node, k = int(ws.state[kn.ST_NODE]), int(ws.state[kn.ST_PAIR])
        self.stats.coal_fallbacks += 1
        self._exact.place(ws.q[node])
        if self.coal_pair[k] < 0:
            d = self._group_distance(node, k)
        else:
            d = self._clearance(int(self.coal_pair[k]), float(self.model.pairs.padding[k]),
                                float(ws.lb[node, k]))
        if not d > 0.0:  # no contact reported but no clearance either: be conservative
            return False
        ws.exact[node, k] = True
        ws.exact_value[node, k] = d
        return True

    def _group_distance(self, node: int, k: int) -> float:
        """A lower bound (m) of (distance - padding) of group pair k at ``node``, whose
        geometry placements are set: coal's exact distance for the members the kernel
        bounds cannot separate, those bounds for the others; -inf when a member collides.
        """
        pairs, obstacles = self.model.pairs, self.model.obstacles
        a, group = int(pairs.a[k]), int(pairs.b[k])
        first = int(obstacles.member_start[group])
        members = obstacles.members[first:first + int(obstacles.member_count[group])]
        bounds = np.empty(len(members))
        kn.group_member_bounds(node, k, self._args, EVAL_TARGET, COARSE_CLEARANCE, bounds)
        table = self.scene.pair_table
        for n in np.flatnonzero(bounds <= 0.0):
            kc = int(table.index[a, int(self._box_geom[members[n]]) - table.n_robot])
            bounds[n] = self._clearance(kc, float(pairs.padding[k]), float(bounds[n]))
            if bounds[n] == -np.inf:
                return -np.inf
        return float(bounds.min())

    def _clearance(self, kc: int, padding: float, hint: float) -> float:
        """Coal's (distance - ``padding``) of collision pair ``kc`` at the placed
        configuration, m, or -inf when coal's padded collision query finds a contact.

        ``padding`` (m) is at least the security margin of coal's collision query on the
        pair.  ``hint`` (m) is the kernel's lower bound: above ``-LIKELY_FREE`` the
        distance is asked first, and a distance more than ``DISTANCE_SURE`` above the
        padding answers the collision query too (no contact within the padding), so it
        is skipped; otherwise, or when the distance is not that clear, the collision
        query decides as before.
        """
        exact = self._exact
        d = None
        if hint > -LIKELY_FREE:
            self.stats.exact_distances += 1
            d = exact.distance(kc) - padding
            if d > DISTANCE_SURE:
                return d
        self.stats.exact_collisions += 1
        if exact.collide(kc):
            return -np.inf
        if d is None:
            self.stats.exact_distances += 1
            d = exact.distance(kc) - padding
        return d

    @property
    def kernel_args(self) -> tuple:
        """``kn.pack_args(model, workspace)`` of this checker: what the kernels' entry points
        take (compiled callers must finish an UNDECIDED edge with :meth:`finish_motion`)."""
        return self._args

    @property
    def fast_configs(self) -> int:
        """Configurations bounded by the compiled fast path since the last reset_stats()."""
        return int(self._work.stats[kn.STAT_CONFIGS])

    def reset_stats(self) -> None:
        """Zero the counters and forget the memorised end and start nodes."""
        self.stats = CheckerStats()
        self._work.stats[:] = 0
        self._work.memo_valid[:] = 0

    def derived(self, scene=None, margin: float = 0.0,
                min_step: float | None = None) -> MotionChecker:
        """A checker for ``scene`` -- the robot, obstacles and tool of this checker's scene
        with its own padding -- in which every pair, self pairs included, must also keep
        ``margin`` m more than its padding, and which gives up below ``min_step`` rad.

        Padding enters a checker only through its pairs' padding and coal's security margin,
        so the copy shares this checker's packed robot, obstacles, hulls and surface
        (read-only) and has its own pair padding and workspace.  For the same scene it
        shares the pinocchio/coal data too (each coal query sets the placements first; like
        this checker, it is for one thread); for another scene it has data whose security
        margin is that scene's padding.  Its coal fallback stays sound: a pair coal finds
        apart is given ``distance - padding - margin``, which blocks the motion when it is
        not positive.  A smaller ``min_step`` only lets the bisection go deeper before it
        rejects a segment (more work, never a different "free").  Each derived checker is
        built once and kept by this one (for this thread, like it).

        Args:
            scene: default this checker's scene.  margin: >= 0, m.
            min_step: > 0, rad (default: this checker's).

        Raises:
            InvalidArgument: ``scene`` has other collision pairs, or a bad margin/min_step.
        """
        scene = self.scene if scene is None else scene
        pairs = self.model.pairs
        if scene.pair_table.n_pairs != self.scene.pair_table.n_pairs:
            raise InvalidArgument("the scene's collision pairs differ from the checker's: "
                                  "derive only for the same robot, obstacles and tool")
        min_step = self.min_step if min_step is None else float(min_step)
        if not (margin >= 0.0 and min_step > 0.0):
            raise InvalidArgument(f"margin must be >= 0 m and min_step > 0 rad, got {margin} "
                                  f"and {min_step}")
        key = (id(scene), float(margin), min_step)
        if key in self._derived:
            return self._derived[key][1]
        padding = np.where(pairs.kind == kn.PAIR_SELF, 0.0, scene.padding) + float(margin)
        out = copy.copy(self)
        out._derived = {}
        out.scene = scene
        out.min_step = min_step
        out.model = self.model._replace(pairs=pairs._replace(padding=padding))
        out._work = kn.make_workspace(out.model, out.max_nodes)
        out._args = kn.pack_args(out.model, out._work)
        if scene is not self.scene:
            out._exact = scene.queries()
        out.reset_stats()
        self._derived[key] = (scene, out)
        return out


# ------------------------------------------------------------------ packing
def pack_robot(scene) -> kn.RobotPack:
    """The serial chain and the robot geometries of ``scene`` with their spheres.

    Each geometry gets an outer sphere that contains it (only used for a coarse early
    out), then covering spheres: each of its triangles lies inside their union.

    Raises:
        SceneError: the joints are not a serial chain.
    """
    robot = scene.robot
    model = robot.model
    gm = scene.geom_model
    nj = model.njoints - 1
    if [model.parents[i] for i in range(1, model.njoints)] != list(range(nj)):
        raise SceneError("the certified checker needs a serial chain of joints")
    g_joint, g_R, g_t, s_c, s_r = [], [], [], [], []
    s_geom: list[int] = []
    g_start, g_count, g_outer, g_outer_r = [], [], [], []
    packs = robot_geometry_packs(scene)
    for g in range(scene.n_robot_geoms):
        obj = gm.geometryObjects[g]
        centers, radii = packs[g].sphere_c, packs[g].sphere_r
        g_joint.append(obj.parentJoint)
        g_R.append(obj.placement.rotation)
        g_t.append(obj.placement.translation)
        lo = (centers - radii[:, None]).min(axis=0)
        hi = (centers + radii[:, None]).max(axis=0)
        oc = 0.5 * (lo + hi)
        orad = float(np.max(np.linalg.norm(centers - oc, axis=1) + radii))
        g_outer.append(len(s_geom))
        g_outer_r.append(orad)
        s_geom.append(g)
        s_c.append(oc)
        s_r.append(orad)
        g_start.append(len(s_geom))
        g_count.append(len(radii))
        for c, r in zip(centers, radii, strict=True):
            s_geom.append(g)
            s_c.append(c)
            s_r.append(r)
    i64 = np.int64
    return kn.RobotPack(
        joint_R=np.array([model.jointPlacements[i].rotation for i in range(1, nj + 1)]),
        joint_t=_joint_offsets(model),
        joint_axis=np.array([joint_axis_local(model, i) for i in range(1, nj + 1)]),
        q_lo=np.array(robot.q_lower, dtype=float),
        q_hi=np.array(robot.q_upper, dtype=float),
        geom_joint=np.array(g_joint, dtype=i64),
        geom_R=np.array(g_R),
        geom_t=np.array(g_t),
        outer=np.array(g_outer, dtype=i64),
        outer_r=np.array(g_outer_r),
        sphere_start=np.array(g_start, dtype=i64),
        sphere_count=np.array(g_count, dtype=i64),
        sphere_geom=np.array(s_geom, dtype=i64),
        sphere_c=np.array(s_c),
        sphere_r=np.array(s_r),
    )


def lever_arms(scene) -> np.ndarray:
    """(G, J) m/rad: R[g, j], a bound on the distance of any point of robot geometry g
    from the axis of joint j (0 where joint j does not move g).

    R[g, j] = the joint-to-joint offsets from joint j down to g's joint, plus the radius
    of g about its parent joint (the norm of its placement plus its largest vertex norm).
    """
    model, gm = scene.robot.model, scene.geom_model
    link_len = np.linalg.norm(_joint_offsets(model), axis=1)  # |joint i from joint i-1|
    lever = np.zeros((scene.n_robot_geoms, model.njoints - 1))
    packs = robot_geometry_packs(scene)
    for g in range(scene.n_robot_geoms):
        obj = gm.geometryObjects[g]
        jg = obj.parentJoint
        radius = float(np.linalg.norm(obj.placement.translation)) + packs[g].radius
        for j in range(1, jg + 1):  # joints 1..jg move geometry g
            lever[g, j - 1] = link_len[j:jg].sum() + radius
    return lever


def pack_obstacles(scene) -> tuple[kn.ObstaclePack, dict[int, tuple[int, int]]]:
    """The static obstacles of ``scene`` as rounded boxes that contain them, and floors.

    With :data:`GROUP_MIN_OBSTACLES` or more box-like obstacles that every moving robot
    geometry is checked against, those are also grouped (:func:`obstacle_groups`): their
    pairs become one ``PAIR_GROUP`` pair per geometry and group.

    Returns the pack and, per obstacle geometry index, (pair kind, index in the pack):
    (PAIR_BOX, rounded box), (PAIR_PLANE, plane) or (PAIR_GROUP, group).

    Raises:
        SceneError: a half-space that is not a horizontal floor, or an obstacle geometry
            with no bound.
    """
    o_c: list[np.ndarray] = []
    o_R, o_half, o_round, o_exact = [], [], [], []
    pl_z: list[float] = []
    slots: dict[int, tuple[int, int]] = {}
    geometry = scene.obstacle_geometry
    for o, obj in enumerate(geometry.objects):
        gi = scene.n_robot_geoms + o
        T = geometry.poses[o]
        rb = _obstacle_rounded_box(obj.geometry, T)
        if rb is None:
            n = np.asarray(obj.geometry.n, dtype=float)
            if not np.allclose(n, [0, 0, 1]) or not np.allclose(T, np.eye(4)):
                raise SceneError("only horizontal floors are supported as half-spaces")
            slots[gi] = (kn.PAIR_PLANE, len(pl_z))
            pl_z.append(float(obj.geometry.d))
        else:
            slots[gi] = (kn.PAIR_BOX, len(o_c))
            o_c.append(rb.center)
            o_R.append(rb.R)
            o_half.append(rb.half)
            o_round.append(rb.rounding)
            o_exact.append(rb.exact)
    z3 = np.zeros((0, 3))
    box_c = np.array(o_c).reshape(-1, 3)
    box_R = np.array(o_R).reshape(-1, 3, 3)
    box_half = np.array(o_half).reshape(-1, 3)
    box_round = np.array(o_round, dtype=float)
    box_exact = np.array(o_exact, dtype=np.bool_)
    groupable = _fully_paired_boxes(scene, slots)
    groups: list[np.ndarray] = []
    if len(groupable) >= GROUP_MIN_OBSTACLES:
        boxes = np.array([slots[gi][1] for gi in groupable], dtype=np.int64)
        half_world = np.einsum("nij,nj->ni", np.abs(box_R[boxes]), box_half[boxes])
        half_world += box_round[boxes, None]
        local = obstacle_groups(box_c[boxes], half_world)
        groups = [boxes[g] for g in local]
        lo_w, hi_w = box_c[boxes] - half_world, box_c[boxes] + half_world
        lo_g = np.array([lo_w[g].min(axis=0) for g in local])
        hi_g = np.array([hi_w[g].max(axis=0) for g in local])
        g_c, g_half = 0.5 * (lo_g + hi_g), 0.5 * (hi_g - lo_g)
        group_of = {int(b): k for k, members in enumerate(groups) for b in members}
        for gi in groupable:
            slots[gi] = (kn.PAIR_GROUP, group_of[slots[gi][1]])
        n_box = len(box_c)
        box_c = np.concatenate([box_c, g_c])
        box_R = np.concatenate([box_R, np.repeat(np.eye(3)[None], len(groups), axis=0)])
        box_half = np.concatenate([box_half, g_half])
        box_round = np.concatenate([box_round, np.zeros(len(groups))])
        box_exact = np.concatenate([box_exact, np.zeros(len(groups), dtype=np.bool_)])
        group_box = np.arange(n_box, n_box + len(groups), dtype=np.int64)
    else:
        group_box = np.zeros(0, dtype=np.int64)
    counts = np.array([len(m) for m in groups], dtype=np.int64)
    pack = kn.ObstaclePack(
        box_c=box_c if len(box_c) else z3,
        box_R=box_R,
        box_half=box_half if len(box_half) else z3,
        box_round=box_round,
        box_exact=box_exact,
        plane_z=np.array(pl_z, dtype=float),
        group_box=group_box,
        member_start=(np.cumsum(counts) - counts).astype(np.int64),
        member_count=counts,
        members=np.concatenate(groups).astype(np.int64) if groups else np.zeros(0, np.int64),
    )
    return pack, slots


#: A scene groups its box-like obstacles (:func:`obstacle_groups`) from this many on.
GROUP_MIN_OBSTACLES = 48


def obstacle_groups(center: np.ndarray, half: np.ndarray) -> list[np.ndarray]:
    """Spatial groups of n axis-aligned boxes (centres (n, 3) m, half extents (n, 3) m):
    lists of indices into them, each of at most ``ceil(sqrt(n))`` (8..128) boxes.

    The boxes are split at the median of their centres along the longest side of the
    group's bounding box, recursively, so a group holds neighbouring boxes.
    """
    size = int(np.clip(np.ceil(np.sqrt(len(center))), 8, 128))
    out, todo = [], [np.arange(len(center))]
    while todo:
        idx = todo.pop()
        if len(idx) <= size:
            out.append(idx)
            continue
        lo = (center[idx] - half[idx]).min(axis=0)
        hi = (center[idx] + half[idx]).max(axis=0)
        axis = int(np.argmax(hi - lo))
        order = idx[np.argsort(center[idx, axis], kind="stable")]
        mid = len(order) // 2
        todo += [order[mid:], order[:mid]]
    return out


def _fully_paired_boxes(scene, slots: dict[int, tuple[int, int]]) -> list[int]:
    """The rounded-box obstacle geometries that have a pair with every moving robot
    geometry (none of their pairs is an allowed contact), in geometry order."""
    gm, table = scene.geom_model, scene.pair_table
    n_moving = sum(gm.geometryObjects[g].parentJoint != 0 for g in range(table.n_robot))
    n_pairs = np.bincount(table.obstacle, minlength=len(scene.obstacles))
    return [gi for gi, (kind, _) in slots.items()
            if kind == kn.PAIR_BOX and n_pairs[gi - table.n_robot] == n_moving]


class _PairOrder(NamedTuple):
    """The kernel pairs' order: the self pairs, the robot-obstacle pairs ``direct``
    (indices into ``scene.pair_table``'s obstacle pairs) whose obstacle is in no group,
    then one pair per (robot geometry, group) of ``group_a``, ``group``."""

    direct: np.ndarray
    group_a: np.ndarray
    group: np.ndarray
    slot_kind: np.ndarray
    slot: np.ndarray


def _pair_order(scene, slots: dict[int, tuple[int, int]]) -> _PairOrder:
    """:class:`_PairOrder` of ``scene`` with the obstacle ``slots`` of
    :func:`pack_obstacles`; the groups in the order of their first collision pair."""
    table = scene.pair_table
    kind = np.zeros(len(scene.obstacles), dtype=np.int64)
    slot = np.zeros(len(scene.obstacles), dtype=np.int64)
    for gi, (k, i) in slots.items():
        kind[gi - table.n_robot], slot[gi - table.n_robot] = k, i
    grouped = kind[table.obstacle] == kn.PAIR_GROUP
    direct = np.flatnonzero(~grouped)
    key = table.link[grouped] * (int(slot.max(initial=0)) + 1) + slot[table.obstacle[grouped]]
    _, first = np.unique(key, return_index=True)
    first = np.sort(first)
    return _PairOrder(direct, table.link[grouped][first],
                      slot[table.obstacle[grouped]][first], kind, slot)


def pack_pairs(scene, slots: dict[int, tuple[int, int]], lever: np.ndarray) -> kn.PairPack:
    """The collision pairs of ``scene`` for the kernels.

    Args:
        slots: per obstacle geometry, (pair kind, index), from :func:`pack_obstacles`.
        lever: (G, J) m/rad lever arms from :func:`lever_arms`.

    The pairs with obstacles outside groups keep the order of the scene's
    ``collision_pairs`` (pair k is collision pair :func:`coal_pairs` [k]); one
    ``PAIR_GROUP`` pair per moving geometry and obstacle group follows them.
    A robot-obstacle pair's weight row is its geometry's lever row; a self pair's is
    the deeper geometry's row with the joints shared by both set to zero, because they
    do not change the two geometries' relative pose.
    """
    gm, table = scene.geom_model, scene.pair_table
    order = _pair_order(scene, slots)
    p_kind, p_a, p_b, W, p_hi = [], [], [], [], []
    for pair in gm.collisionPairs:
        a, b = pair.first, pair.second
        ja, jb = gm.geometryObjects[a].parentJoint, gm.geometryObjects[b].parentJoint
        hi_g, lo_j = (a, jb) if ja >= jb else (b, ja)
        w = lever[hi_g].copy()
        w[:lo_j] = 0.0  # joints shared by both do not change their relative pose
        p_kind.append(kn.PAIR_SELF)
        p_a.append(a)
        p_b.append(b)
        W.append(w)
        p_hi.append(hi_g)
    i64 = np.int64
    a_o = np.concatenate([table.link[order.direct], order.group_a]).astype(i64)
    kind_o = np.concatenate([order.slot_kind[table.obstacle[order.direct]],
                             np.full(len(order.group), kn.PAIR_GROUP)]).astype(i64)
    b_o = np.concatenate([order.slot[table.obstacle[order.direct]], order.group]).astype(i64)
    n_self = len(p_kind)
    w_self = np.array(W).reshape(-1, lever.shape[1])
    weight = np.concatenate([w_self, lever[a_o]])
    moving = np.concatenate([np.array(p_hi, dtype=i64), a_o])
    reach_class, class_pair = reach_classes(weight, moving)
    cell_joint, cells = self_pair_cell_floors(scene)
    return kn.PairPack(
        kind=np.concatenate([np.array(p_kind, dtype=i64), kind_o]),
        a=np.concatenate([np.array(p_a, dtype=i64), a_o]),
        b=np.concatenate([np.array(p_b, dtype=i64), b_o]),
        padding=np.concatenate([np.zeros(n_self), np.full(len(a_o), scene.padding)]),
        weight=weight,
        moving=moving,
        floor=np.concatenate([self_pair_floors(scene, w_self), np.full(len(a_o), -np.inf)]),
        reach_class=reach_class,
        class_pair=class_pair,
        floor_joint=np.concatenate([cell_joint, np.full(len(a_o), -1)]).astype(i64),
        floor_cells=np.concatenate([cells, np.full((len(a_o), FLOOR_CELLS), -np.inf)]),
    )


def reach_classes(weight: np.ndarray, moving: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P,) int64 class of each pair and (C,) int64 first pair of each class: the pairs
    with equal ``weight`` rows ((P, J) m/rad) and ``moving`` geometries ((P,) int64),
    whose reach along a segment (``kernels.certify.class_reaches``) is the same number."""
    if len(moving) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    key = np.column_stack([weight, moving.astype(float)])
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # classes in the order of their first pair
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inverse.reshape(-1)].astype(np.int64), first[order].astype(np.int64)


#: A one-joint self pair is proven apart over that joint's range on intervals at most
#: this wide, rad, halved where that does not suffice ...
FLOOR_STEP = 0.25
#: ... down to this, rad; a pair still open there gets no floor.
FLOOR_MIN_STEP = 1e-3
#: An interval's bound counts only above this, m (rounding cannot make a touching pair's
#: bound, 0 in exact arithmetic, this large; the mesh tier's tolerance is the same 1 um).
FLOOR_TOL = 1e-6


def self_pair_floors(scene, weight: np.ndarray) -> np.ndarray:
    """(S,) m: per self pair (collision pair k < S, weight rows ``weight`` (S, J) m/rad
    from :func:`pack_pairs`), a lower bound of its exact distance at every configuration
    within the joint limits, or -inf.

    Only a pair whose relative pose one joint alone changes gets a floor (on the UR5,
    wrist_2_link against ee_link, 19.8 mm apart in every configuration): its distance is
    a function d(q_k) of that joint, and no point moves relative to the other geometry
    by more than ``w |dq_k|`` (``w = weight[p, k]``).  Coal's exact distance at the ends
    s < t of an interval then bounds it inside: at ``s + tau (t - s)``,
    ``d >= max(d(s) - w tau (t - s), d(t) - w (1 - tau)(t - s)) >= (d(s) + d(t) - w (t - s)) / 2``.
    The range ``[q_lo[k], q_hi[k]]`` is cut into intervals at most :data:`FLOOR_STEP`
    wide, each halved until that bound is above :data:`FLOOR_TOL`; the floor is the
    smallest bound (-inf if an interval narrower than :data:`FLOOR_MIN_STEP` stays open).
    """
    robot = scene.robot
    lo, hi = np.asarray(robot.q_lower, dtype=float), np.asarray(robot.q_upper, dtype=float)
    floors = np.full(len(weight), -np.inf)
    # the robot's own pairs depend on the robot only: their floors are kept with it, and
    # on disk (urrrt.collision.floor_cache) for the next process
    own = _ROBOT_FLOORS.setdefault(robot, {})
    n_own = len(robot.collision_model.geometryObjects)
    gm = scene.geom_model
    ones = [p for p, w_row in enumerate(weight) if np.count_nonzero(w_row > 0.0) == 1]
    mine = [p for p in ones if max(gm.collisionPairs[p].first, gm.collisionPairs[p].second) < n_own]
    pairs = [(gm.collisionPairs[p].first, gm.collisionPairs[p].second) for p in mine]
    queries: list = []  # the scene's exact PairQueries, made on first need

    def one(p: int) -> float:
        if not queries:
            queries.append(scene.queries())
        k = int(np.flatnonzero(weight[p] > 0.0)[0])
        return _one_joint_floor(queries[0], p, k, float(weight[p, k]),
                                np.clip(np.zeros(len(lo)), lo, hi), float(lo[k]), float(hi[k]))

    index = dict(zip(pairs, mine, strict=True))
    _fill_robot_floors(
        own, pairs,
        lambda: floor_cache.floor_key(robot.model, lo, hi, gm, pairs, _floor_constants(),
                                      np.ascontiguousarray(weight[mine], dtype=float).tobytes()),
        _decode_floors, lambda key: one(index[key]),
        lambda: {"pairs": np.array(pairs, dtype=np.int64).reshape(-1, 2),
                 "floors": np.array([own[key] for key in pairs], dtype=float)})
    for p in ones:
        pair = gm.collisionPairs[p]
        key = (pair.first, pair.second)
        floors[p] = own[key] if key in index else one(p)  # tool and attached pairs: per scene
    return floors


def _fill_robot_floors(own: dict, pairs: list[tuple[int, int]], disk_key, decode, build,
                       encode) -> None:
    """Fill ``own`` (a Robot's floors in memory, by pair of geometries) for ``pairs``: from
    the disk set under ``disk_key()`` (:mod:`urrrt.collision.floor_cache`) as ``decode``
    reads it, the rest ``build(pair)``; a set that had to be built is written back as
    ``encode()`` gives it."""
    if all(key in own for key in pairs):
        return
    disk = disk_key()
    stored = floor_cache.read_floors(disk)
    if stored is not None:
        own.update(decode(stored))
    missing = [key for key in pairs if key not in own]
    for key in missing:
        own[key] = build(key)
    if missing and disk is not None:
        floor_cache.write_floors(disk, encode())


def _floor_constants() -> dict[str, float]:
    """The constants the self-pair floors are computed with (part of their disk key)."""
    return {"FLOOR_STEP": FLOOR_STEP, "FLOOR_MIN_STEP": FLOOR_MIN_STEP, "FLOOR_TOL": FLOOR_TOL,
            "FLOOR_CELLS": FLOOR_CELLS, "FLOOR_CELL_SLACK": FLOOR_CELL_SLACK}


def _decode_floors(stored: dict[str, np.ndarray]) -> dict[tuple[int, int], float]:
    """The one-joint floors by pair of a stored set ({} if its layout does not match)."""
    pairs, values = stored.get("pairs"), stored.get("floors")
    if pairs is None or values is None or pairs.ndim != 2 or len(pairs) != len(values):
        return {}
    return {(int(a), int(b)): float(v) for (a, b), v in zip(pairs, values, strict=True)}


#: Cells of a piecewise floor (:func:`self_pair_cell_floors`) over its joint's range.
FLOOR_CELLS = 64
#: Each cell's floor holds on the cell widened by this on each side, rad, so that the
#: kernel's rounding of a joint value to its cell (~1e-15 rad) never leaves the cell.
FLOOR_CELL_SLACK = 1e-9


def self_pair_cell_floors(scene) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise floors of the robot's self pairs that two or three joints move, from
    solids of revolution (:mod:`urrrt.collision.revolve`).

    Returns, per self pair (collision pair k < S of the scene's ``geom_model``):
        joint: (S,) int64, the joint (column of q) whose value picks a pair's floor, -1
        for none; cells: (S, :data:`FLOOR_CELLS`) m, the floor of pair p on cell c of
        that joint's range (``FLOOR_CELLS`` equal cells from ``q_lower`` to ``q_upper``),
        a lower bound of its exact distance at every configuration within the joint
        limits whose joint value lies in the cell (-inf: none).

    A pair of two joints replaces one side by its stack (both ways are tried; the one
    with more floored cells is kept), a pair of three both; the joint left turns the
    deeper side (lever: that side's largest distance from its origin), and each cell's
    floor is :func:`_one_joint_floor` over it.  Only pairs of two robot meshes get one.
    """
    robot = scene.robot
    lo, hi = np.asarray(robot.q_lower, dtype=float), np.asarray(robot.q_upper, dtype=float)
    gm = scene.geom_model
    joint = np.full(len(gm.collisionPairs), -1, dtype=np.int64)
    cells = np.full((len(gm.collisionPairs), FLOOR_CELLS), -np.inf)
    own = _ROBOT_CELL_FLOORS.setdefault(robot, {})
    n_own = len(robot.collision_model.geometryObjects)
    mine = [p for p, pair in enumerate(gm.collisionPairs) if max(pair.first, pair.second) < n_own]
    pairs = [(gm.collisionPairs[p].first, gm.collisionPairs[p].second) for p in mine]
    _fill_robot_floors(
        own, pairs,
        lambda: floor_cache.floor_key(robot.model, lo, hi, gm, pairs, _floor_constants(), b"cells"),
        _decode_cells,
        lambda key: _revolved_cells(robot, gm.geometryObjects[key[0]], gm.geometryObjects[key[1]],
                                    lo, hi),
        lambda: {"pairs": np.array(pairs, dtype=np.int64).reshape(-1, 2),
                 "joint": np.array([-1 if own[k] is None else own[k][0] for k in pairs],
                                   dtype=np.int64),
                 "cells": np.array([np.full(FLOOR_CELLS, -np.inf) if own[k] is None else own[k][1]
                                    for k in pairs], dtype=float).reshape(-1, FLOOR_CELLS)})
    for p, key in zip(mine, pairs, strict=True):
        if own[key] is not None:
            joint[p], cells[p] = own[key]
    return joint, cells


def _decode_cells(stored: dict[str, np.ndarray],
                  ) -> dict[tuple[int, int], tuple[int, np.ndarray] | None]:
    """The (joint, cells) by pair of a stored set ({} if its layout does not match)."""
    pairs, joint, cells = stored.get("pairs"), stored.get("joint"), stored.get("cells")
    if (pairs is None or joint is None or cells is None or pairs.ndim != 2
            or cells.shape != (len(pairs), FLOOR_CELLS) or len(joint) != len(pairs)):
        return {}
    return {(int(a), int(b)): None if j < 0 else (int(j), cells[i].copy())
            for i, ((a, b), j) in enumerate(zip(pairs, joint, strict=True))}


def _revolved_cells(robot, a: pin.GeometryObject, b: pin.GeometryObject, lo: np.ndarray,
                    hi: np.ndarray) -> tuple[int, np.ndarray] | None:
    """(joint, cells) of :func:`self_pair_cell_floors` for the pair of geometries a, b,
    or None (not two meshes, not two or three joints apart, or no cell floored)."""
    from urrrt.collision import revolve

    if not all(isinstance(o.geometry, coal.BVHModelBase) for o in (a, b)):
        return None
    if a.parentJoint > b.parentJoint:
        a, b = b, a
    model = robot.model
    if any(model.parents[j] != j - 1 or model.idx_qs[j] != j - 1
           for j in range(a.parentJoint + 1, b.parentJoint + 1)):
        return None  # the stacks and the joint left assume one serial chain between them
    modes = {2: [(True, False), (False, True)], 3: [(True, True)]}.get(
        b.parentJoint - a.parentJoint, [])
    best: tuple[int, np.ndarray] | None = None
    for rev_a, rev_b in modes:
        x = revolve.revolved_side(model, a, a.parentJoint + 1) if rev_a else revolve.mesh_side(a)
        y = revolve.revolved_side(model, b, b.parentJoint) if rev_b else revolve.mesh_side(b)
        k = y.joint - 1  # the one joint left: it turns y's joint frame against x's
        exact = revolve.SweptQueries(model, x, y)
        q = np.clip(np.zeros(len(lo)), lo, hi)
        edges = np.linspace(lo[k], hi[k], FLOOR_CELLS + 1)
        ds = [_joint_distance(exact, 0, k, q, t) for t in edges]
        # a floor over a cell holds FLOOR_CELL_SLACK outside it, less the lever times that
        out = np.array([_floor_between(exact, 0, k, y.radius, q, edges[c:c + 2], ds[c:c + 2])
                        for c in range(FLOOR_CELLS)]) - y.radius * FLOOR_CELL_SLACK
        if np.isfinite(out).any() and (best is None or
                                       np.isfinite(out).sum() > np.isfinite(best[1]).sum()):
            best = (k, out)
    return best


def _one_joint_floor(exact, p: int, k: int, w: float, q: np.ndarray, lo: float,
                     hi: float) -> float:
    """The floor (m) of self pair p (see :func:`self_pair_floors`) that only joint k
    moves, at most ``w`` m/rad, as joint k sweeps [lo, hi] rad from configuration q (J,)
    rad (overwritten); ``exact``: the scene's :class:`PairQueries`."""
    n = max(1, int(np.ceil((hi - lo) / FLOOR_STEP)))
    ts = np.linspace(lo, hi, n + 1)
    return _floor_between(exact, p, k, w, q, ts, [_joint_distance(exact, p, k, q, t) for t in ts])


def _joint_distance(exact, p: int, k: int, q: np.ndarray, t: float) -> float:
    """Pair p's exact distance (m; -inf if it collides) at q (J,) rad with q[k] = t."""
    q[k] = t
    exact.place(q)
    return -np.inf if exact.collide(p) else exact.distance(p)


def _floor_between(exact, p: int, k: int, w: float, q: np.ndarray, ts: np.ndarray,
                   ds: list[float]) -> float:
    """The floor (m) of :func:`_one_joint_floor` over [ts[0], ts[-1]] rad, from the
    intervals between the joint values ``ts`` with distances ``ds`` (m) there."""
    todo = list(zip(ts[:-1], ts[1:], ds[:-1], ds[1:], strict=True))
    best = np.inf
    while todo:
        s, t, d_s, d_t = todo.pop()
        bound = 0.5 * (d_s + d_t - w * (t - s))
        if bound > FLOOR_TOL:
            best = min(best, bound)
            continue
        if t - s < FLOOR_MIN_STEP or not (d_s > 0.0 and d_t > 0.0):
            return -np.inf
        m = 0.5 * (s + t)
        d_m = _joint_distance(exact, p, k, q, m)
        todo += [(s, m, d_s, d_m), (m, t, d_m, d_t)]
    return float(best)


def coal_pairs(scene, slots: dict[int, tuple[int, int]]) -> np.ndarray:
    """(P,) int64: the collision pair of each kernel pair of :func:`pack_pairs`, -1 for a
    group pair (each member has its own collision pair)."""
    table = scene.pair_table
    order = _pair_order(scene, slots)
    return np.concatenate([np.arange(table.n_self), table.n_self + order.direct,
                           np.full(len(order.group), -1)]).astype(np.int64)


def _kernel_pairs(scene, model: kn.Model, coal_pair: np.ndarray,
                  box_geom: np.ndarray) -> np.ndarray:
    """(C,) int64: per collision pair of ``scene``, its kernel pair (``coal_pair``
    inverted), or for a grouped obstacle the group pair of its geometry and group."""
    table, pairs, obstacles = scene.pair_table, model.pairs, model.obstacles
    out = np.full(table.n_pairs, -1, dtype=np.int64)
    direct = np.flatnonzero(coal_pair >= 0)
    out[coal_pair[direct]] = direct
    for k in np.flatnonzero(coal_pair < 0).tolist():
        a, group = int(pairs.a[k]), int(pairs.b[k])
        first = int(obstacles.member_start[group])
        members = obstacles.members[first:first + int(obstacles.member_count[group])]
        out[table.index[a, box_geom[members] - table.n_robot]] = k
    return out


def hull_model(scene) -> pin.GeometryModel:
    """A copy of the scene's (robot) GeometryModel whose meshes are their convex hulls.

    A hull contains its mesh, so its distance to anything is a lower bound of the mesh's;
    primitives keep their exact geometry.
    """
    gh = scene.geom_model.copy()
    for g in range(scene.n_robot_geoms):
        geo = gh.geometryObjects[g].geometry
        if isinstance(geo, coal.BVHModelBase):
            geo = geo.clone()
            geo.buildConvexHull(True, "Qt")
            gh.geometryObjects[g].geometry = geo.convex
    return gh


def pack_hulls(scene, hulls: pin.GeometryModel | None = None) -> kn.HullPack:
    """The hull vertices of the robot geometries and their vertex graphs.

    Args:
        hulls: :func:`hull_model` of ``scene``, or None for the hulls cached with the
            robot (:func:`robot_geometry_packs`; the same vertices).  A robot mesh
            contributes its hull's extreme points, a primitive the corners of its
            bounding box (whose hull contains it).
    """
    if hulls is None:
        points = [gp.hull for gp in robot_geometry_packs(scene)]
        graphs = [(gp.hull_ptr, gp.hull_idx) for gp in robot_geometry_packs(scene)]
    else:
        points = []
        for g in range(scene.n_robot_geoms):
            geo = scene.geom_model.geometryObjects[g].geometry
            if isinstance(geo, coal.BVHModelBase):
                convex = hulls.geometryObjects[g].geometry
                points.append(extreme_points(np.asarray(convex.points(), dtype=float)))
            else:
                points.append(extreme_points(_primitive_corners(geo)))
        graphs = [hull_graph(h) for h in points]
    return kn.HullPack(*concat_hulls(points, graphs))


def pack_pieces(pieces: list[MeshPieces | None]) -> kn.PiecePack:
    """The convex pieces of each robot geometry (None: not a mesh, no pieces), in
    geometry order."""
    parts = [mp for mp in pieces if mp is not None]
    counts = np.array([0 if mp is None else len(mp.piece_size) for mp in pieces], dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    if not parts:  # no mesh: one dummy vertex keeps the arrays typed
        v, start, count, nb_ptr, nb_idx = concat_hulls(
            [np.zeros((1, 3))], [(np.zeros(2, np.int64), np.zeros(0, np.int64))])
        center, radius = np.zeros((1, 3)), np.zeros(1)
    else:
        v, start, count, nb_ptr, nb_idx = concat_hulls(
            [mp.v for mp in parts], [(mp.nb_ptr, mp.nb_idx) for mp in parts])
        # each mesh's piece starts are local to its vertices: shift them with the mesh
        start = np.concatenate([mp.piece_start + s0 for mp, s0 in zip(parts, start, strict=True)])
        count = np.concatenate([mp.piece_size for mp in parts])
        center = np.ascontiguousarray(np.concatenate([mp.center for mp in parts]))
        radius = np.concatenate([mp.radius for mp in parts])
    return kn.PiecePack(v=v, geom_start=start, geom_count=count, nb_ptr=nb_ptr, nb_idx=nb_idx,
                        center=center, radius=radius, piece_first=first, piece_count=counts)


def pack_surface(scene) -> kn.SurfacePack:
    """Points on the surface of every robot geometry, grouped by voxel.

    Every point lies on the geometry's surface, so one inside a solid obstacle proves
    contact.  A mesh gets points on its triangles at most ``SURFACE_SPACING`` apart, a
    box its corners; other primitives get none (coal decides them).  Each voxel
    (``SURFACE_VOXEL``) of points is a group with an enclosing sphere.
    """
    packs = robot_geometry_packs(scene)
    v, starts, _ = _pack([gp.surface for gp in packs])
    n_groups = np.array([len(gp.group_r) for gp in packs], dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(n_groups)[:-1]]).astype(np.int64)
    i64 = np.int64
    return kn.SurfacePack(
        v=v,
        group_c=np.concatenate([gp.group_c for gp in packs]).reshape(-1, 3),
        group_r=np.concatenate([gp.group_r for gp in packs]),
        group_start=np.concatenate(
            [gp.group_start + s0 for gp, s0 in zip(packs, starts, strict=True)]).astype(i64),
        group_count=np.concatenate([gp.group_count for gp in packs]).astype(i64),
        geom_group_start=first,
        geom_group_count=n_groups,
    )


class GeometryPack(NamedTuple):
    """What the kernels need of one robot collision geometry, in its own frame (m).

    It depends on the geometry alone, so it is built once per robot geometry and shared
    by every scene of that robot (:func:`robot_geometry_packs`).

    Attributes:
        sphere_c: (K, 3) covering sphere centres; sphere_r: (K,) their radii.
        radius: largest distance of a point of the geometry from its frame's origin
            (or a bound of it).
        hull: (V, 3) extreme points of its convex hull (of the bounding box for a
            primitive other than a mesh).
        hull_ptr: (V + 1,) int64, hull_idx: (E,) int64 hull vertex graph (CSR, local).
        surface: (N, 3) surface points, each voxel's points contiguous.
        group_c: (H, 3), group_r: (H,) enclosing sphere of each voxel group.
        group_start: (H,) int64 first point of each group (local); group_count: (H,).
        tree: the sphere tree over a mesh's triangles (the exact mesh tier), None for a
            primitive.
        pieces: a mesh's convex pieces (the self-pair piece bound), None for a primitive.
    """

    sphere_c: np.ndarray
    sphere_r: np.ndarray
    radius: float
    hull: np.ndarray
    hull_ptr: np.ndarray
    hull_idx: np.ndarray
    surface: np.ndarray
    group_c: np.ndarray
    group_r: np.ndarray
    group_start: np.ndarray
    group_count: np.ndarray
    tree: MeshTree | None = None
    pieces: MeshPieces | None = None


def geometry_pack(geom) -> GeometryPack:
    """:class:`GeometryPack` of one coal geometry (a robot mesh, box or other primitive)."""
    if isinstance(geom, coal.BVHModelBase):
        verts = np.asarray(geom.vertices(), dtype=float)
        tris = mesh_triangles(geom)
        centers, radii = _covering_spheres(verts, tris, SPHERE_SPACING)
        radius = float(np.linalg.norm(verts, axis=1).max())
        hull_geo = geom.clone()
        hull_geo.buildConvexHull(True, "Qt")
        hull = extreme_points(np.asarray(hull_geo.convex.points(), dtype=float))
        surface = _surface_samples(verts, tris, SURFACE_SPACING)
        tree = build_tree(verts[tris]) if len(tris) else None
        pieces = mesh_pieces(verts, tris) if len(tris) else None
    else:
        tree = pieces = None
        centers, radii = _geometry_spheres(geom)
        radius = _geometry_radius(geom)
        hull = extreme_points(_primitive_corners(geom))
        surface = _primitive_corners(geom) if isinstance(geom, coal.Box) else np.zeros((0, 3))
    surface = _voxel_sort(surface, SURFACE_VOXEL)
    ptr, idx = hull_graph(hull)
    gc, gr, gs, gn = _voxel_groups(surface, SURFACE_VOXEL)
    return GeometryPack(centers, radii, radius, hull, ptr, idx, surface, gc, gr, gs, gn, tree,
                        pieces)


#: GeometryPacks of each robot's own collision geometries, built on first use and kept
#: while the Robot lives (a Robot is read-only, so they never go stale).
_ROBOT_PACKS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


#: Per Robot, the floors of :func:`self_pair_floors` of its own self pairs, by pair
#: (first, second) geometry (a Robot is read-only, so they never go stale).
_ROBOT_FLOORS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: Per Robot, the (joint, cells) of :func:`self_pair_cell_floors` of its own self pairs
#: (None: none), by pair (first, second) geometry.
_ROBOT_CELL_FLOORS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def robot_geometry_packs(scene) -> list[GeometryPack]:
    """The :class:`GeometryPack` of every robot geometry of ``scene``, in geometry order.

    The robot's own URDF geometries are built once per :class:`Robot` (its meshes' packs
    read from the disk cache, :mod:`urrrt.collision.pack_cache`) and shared by all its
    scenes; the tool and attached parts (a few primitives) are read or built per scene.
    """
    robot = scene.robot
    own = _ROBOT_PACKS.get(robot)
    if own is None:
        own = cached_packs(robot.collision_model.geometryObjects, geometry_pack, GeometryPack)
        _ROBOT_PACKS[robot] = own
    objs = scene.geom_model.geometryObjects
    extra = [objs[g] for g in range(len(own), scene.n_robot_geoms)]
    return list(own[: scene.n_robot_geoms]) + list(
        cached_packs(extra, geometry_pack, GeometryPack) if extra else ())


def _voxel_groups(pts: np.ndarray, voxel: float):
    """The voxel groups of (n, 3) voxel-sorted points: centres (H, 3), radii (H,) of
    their enclosing spheres, first points (H,) and counts (H,)."""
    if len(pts) == 0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64)
    keys = np.floor(pts / voxel).astype(np.int64)
    change = np.flatnonzero(np.any(np.diff(keys, axis=0) != 0, axis=1)) + 1
    first = np.concatenate([[0], change]).astype(np.int64)
    count = np.diff(np.concatenate([first, [len(pts)]])).astype(np.int64)
    c = 0.5 * (np.minimum.reduceat(pts, first, axis=0) + np.maximum.reduceat(pts, first, axis=0))
    d = np.linalg.norm(pts - np.repeat(c, count, axis=0), axis=1)
    r = np.maximum.reduceat(d, first) + 1e-9
    return c, r, first, count


def _joint_offsets(model: pin.Model) -> np.ndarray:
    """(J, 3) m: translation of each joint's placement in its parent joint."""
    return np.array([model.jointPlacements[i].translation for i in range(1, model.njoints)])


# ---------------------------------------------------------------- sphere covers
def _split_triangles(corners: np.ndarray, longest: float) -> np.ndarray:
    """Cut triangles in two at the midpoint of their longest edge until no edge is longer
    than ``longest`` (m); the pieces of a triangle together are that triangle.

    Args:
        corners: (T, 3, 3) m, triangle corners (triangle, corner, xyz).
    Returns:
        (T', 3, 3) m, the pieces.
    """
    done = []
    tri = corners
    while len(tri):
        edge = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)  # edge k: corner k -> k+1
        short = edge.max(axis=1) <= longest
        done.append(tri[short])
        tri = tri[~short]
        k = edge[~short].argmax(axis=1)
        rows = np.arange(len(tri))
        a = tri[rows, k]
        b = tri[rows, (k + 1) % 3]
        c = tri[rows, (k + 2) % 3]
        mid = 0.5 * (a + b)
        tri = np.concatenate([np.stack([a, mid, c], axis=1), np.stack([mid, b, c], axis=1)])
    return np.concatenate(done)


def _covering_spheres(vertices: np.ndarray, triangles: np.ndarray, spacing: float):
    """Spheres whose union contains every triangle.

    The triangles are first cut into pieces no longer than ``spacing`` along any edge
    (:func:`_split_triangles`), so that one long triangle along a link (the UR5's upper
    arm and forearm have some 0.27 m long) does not make its slab's sphere as large as
    itself; the pieces go to slabs ``spacing`` thick along the mesh's principal axis, and
    each slab's sphere contains the corners of its pieces, hence (a sphere is convex) the
    pieces, hence the triangles.

    Args:
        vertices: (V, 3) m.  triangles: (T, 3) vertex indices.
    Returns:
        centers (K, 3) m, radii (K,) m.
    """
    pieces = _split_triangles(vertices[triangles], spacing)
    centroids = pieces.mean(axis=1)
    mean = centroids.mean(axis=0)
    _, _, vt = np.linalg.svd(centroids - mean, full_matrices=False)
    axis = vt[0]
    s = (centroids - mean) @ axis
    length = float(s.max() - s.min())
    k = int(np.clip(np.ceil(length / spacing), 1, 24))
    edges = np.linspace(s.min(), s.max(), k + 1)
    label = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, k - 1)
    centers, radii = [], []
    for i in range(k):
        pts = pieces[label == i].reshape(-1, 3)
        if len(pts) == 0:
            continue
        c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        centers.append(c)
        radii.append(float(np.linalg.norm(pts - c, axis=1).max()) + 1e-9)
    return np.array(centers), np.array(radii)


def _box_spheres(half: np.ndarray, spacing: float):
    """Spheres covering a box of half extents (3,) m centred at the origin."""
    ax = int(np.argmax(half))
    k = int(np.clip(np.ceil(2 * half[ax] / spacing), 1, 24))
    sub = half.copy()
    sub[ax] = half[ax] / k
    r = float(np.linalg.norm(sub)) + 1e-9
    centers = np.zeros((k, 3))
    centers[:, ax] = -half[ax] + sub[ax] * (2 * np.arange(k) + 1)
    return centers, np.full(k, r)


def _geometry_spheres(geom) -> tuple[np.ndarray, np.ndarray]:
    """Covering spheres of a coal primitive in its own frame: centres (K, 3) m, radii (K,) m."""
    if isinstance(geom, coal.Sphere):
        return np.zeros((1, 3)), np.array([geom.radius])
    return _box_spheres(_primitive_half(geom), SPHERE_SPACING)


def _geometry_radius(geom) -> float:
    """Largest distance (m) of a point of a coal primitive from its frame's origin, or a
    bound of it (the bounding box corner of a primitive other than a sphere)."""
    if isinstance(geom, coal.Sphere):
        return float(geom.radius)
    return float(np.linalg.norm(_primitive_half(geom)))


class _RoundedBox(NamedTuple):
    """A rounded box: the points within ``rounding`` m of a box (centre (3,) m, rotation
    (3, 3), half extents (3,) m); ``exact`` when it is the obstacle itself."""

    center: np.ndarray
    R: np.ndarray
    half: np.ndarray
    rounding: float
    exact: bool


def _obstacle_rounded_box(geom, T: np.ndarray) -> _RoundedBox | None:
    """A rounded box containing a static obstacle of pose T (4, 4).

    ``exact`` says the rounded box *is* the obstacle (box, sphere, capsule) rather than
    a bounding volume of it (cylinder, mesh).  Returns None for a half-space (handled as
    a plane).
    """
    R, t = T[:3, :3], T[:3, 3]
    if isinstance(geom, coal.Box):
        return _RoundedBox(t, R, np.asarray(geom.halfSide, dtype=float), 0.0, True)
    if isinstance(geom, coal.Sphere):
        return _RoundedBox(t, R, np.zeros(3), float(geom.radius), True)
    if isinstance(geom, coal.Capsule):
        return _RoundedBox(t, R, np.array([0.0, 0.0, geom.halfLength]), float(geom.radius), True)
    if isinstance(geom, coal.Cylinder):
        half = np.array([geom.radius, geom.radius, geom.halfLength])
        return _RoundedBox(t, R, half, 0.0, False)
    if isinstance(geom, coal.BVHModelBase):
        verts = np.asarray(geom.vertices(), dtype=float)
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        c_local = 0.5 * (lo + hi)
        return _RoundedBox(t + R @ c_local, R, 0.5 * (hi - lo), 0.0, False)
    if isinstance(geom, coal.Halfspace):
        return None
    raise SceneError(f"no bound for obstacle geometry of type {type(geom).__name__}")


def _primitive_half(geom) -> np.ndarray:
    """(3,) half extents, m, of the bounding box of a coal primitive in its own frame."""
    if isinstance(geom, coal.Box):
        return np.asarray(geom.halfSide, dtype=float)
    if isinstance(geom, coal.Sphere):
        return np.full(3, geom.radius)
    if isinstance(geom, coal.Cylinder):
        return np.array([geom.radius, geom.radius, geom.halfLength])
    if isinstance(geom, coal.Capsule):
        return np.array([geom.radius, geom.radius, geom.halfLength + geom.radius])
    raise SceneError(f"no bounding box for robot geometry of type {type(geom).__name__}")


def _primitive_corners(geom) -> np.ndarray:
    """(8, 3) corners of the bounding box of a coal primitive, in its frame, m."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return signs * _primitive_half(geom)


def _surface_samples(verts: np.ndarray, tris: np.ndarray, spacing: float) -> np.ndarray:
    """Points on the triangles of a mesh, at most ``spacing`` m apart (M, 3).

    Args:
        verts: (V, 3) m.  tris: (T, 3) vertex indices.

    Every point lies on the surface, so one inside a solid obstacle proves contact.
    """
    out = [verts]
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    longest = np.max(
        [
            np.linalg.norm(b - a, axis=1),
            np.linalg.norm(c - b, axis=1),
            np.linalg.norm(a - c, axis=1),
        ],
        axis=0,
    )
    n_sub = np.ceil(longest / spacing).astype(int)
    for n in np.unique(n_sub[n_sub > 1]):
        sel = n_sub == n
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i + j) <= n
        u, v = (i[keep] / n)[:, None], (j[keep] / n)[:, None]
        A, B, C = a[sel][:, None, :], b[sel][:, None, :], c[sel][:, None, :]
        out.append((A + u * (B - A) + v * (C - A)).reshape(-1, 3))
    pts = np.concatenate(out)
    return np.unique(np.round(pts, 9), axis=0)


def _voxel_sort(points: np.ndarray, voxel: float) -> np.ndarray:
    """(n, 3) points sorted so that each voxel's points are contiguous."""
    if len(points) == 0:
        return points
    keys = np.floor(points / voxel).astype(np.int64)
    order = np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0]))
    return points[order]


def _pack(blocks: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate (n_i, 3) blocks: (sum n_i, 3) points, (G,) starts, (G,) counts."""
    counts = np.array([len(b) for b in blocks], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    pts = np.concatenate([b.reshape(-1, 3) for b in blocks]) if blocks else np.zeros((0, 3))
    return np.ascontiguousarray(pts), starts, counts
