"""The work cell: obstacles, an optional tool on ``tool0``, and exact coal queries.

All coordinates are metres in ``base_link``.  Boxes take a centre, *full* edge
lengths and roll/pitch/yaw in rad (URDF fixed-axis convention,
R = Rz(yaw) Ry(pitch) Rx(roll)).

The exact judge is coal on the URDF collision meshes: ``pinocchio.computeCollisions``
for the robot's self pairs, ``coal.collide`` / ``coal.distance`` for the robot-obstacle
pairs whose bounding boxes are near (:mod:`urrrt.collision.pairs`).  A safety margin
(``padding``, m) is coal's own ``security_margin`` on the robot-obstacle pairs
(self-collision pairs stay unpadded: the arm's links are allowed to pass close to each
other).

Fast motion checking lives in :mod:`urrrt.collision.checker`; a :class:`Scene` builds one
lazily and delegates :meth:`Scene.check_motion` to it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import weakref
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from urrrt.collision.checker import MotionChecker
from urrrt.collision.pairs import (
    ObstacleGeometry,
    Pair,
    PairQueries,
    PairTable,
    local_boxes,
    obstacle_geometry,
    pair_table,
    world_box,
)
from urrrt.collision.shapes import Box, Capsule, Cylinder, Sphere, Tool
from urrrt.errors import InvalidArgument, SceneError, shown
from urrrt.kinematics.robot import Robot
from urrrt.transforms import rigid_inverse, xyz_rpy_from_pose

log = logging.getLogger(__name__)

#: Per Robot, the local boxes of its own collision geometries (Scene._local_boxes), built
#: on first use and kept while the Robot lives (a Robot is read-only: never stale).
_ROBOT_BOXES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


#: The safety margin (m) urrrt plans with unless a config, a bench run or the caller says
#: otherwise.  A Scene itself defaults to no margin: it describes the geometry as it is.
DEFAULT_PADDING = 0.01


@dataclass(frozen=True)
class Contact:
    """A colliding pair at one configuration: two geometry names (robot link or obstacle)."""

    first: str
    second: str

    def __str__(self) -> str:
        return f"{self.first} hits {self.second}"


@dataclass(frozen=True)
class Clearance:
    """Minimum distance (m, <= 0 means contact) at a configuration and the pair realising it."""

    distance: float
    first: str
    second: str


@dataclass(frozen=True)
class DenseCheck:
    """Result of a dense check of a path.

    Attributes:
        ok: every checked state is inside the limits and collision-free.
        n_checked: number of configurations checked.
        index: segment index of the first bad state (or -1).
        q: (6,) first bad configuration, rad (or None).
        reason: human-readable reason ("" when ok).
    """

    ok: bool
    n_checked: int
    index: int = -1
    q: np.ndarray | None = None
    reason: str = ""


def _checked_padding(padding) -> float:
    """``padding`` as a float in m.

    Raises:
        SceneError: not a number between 0 and 0.5 m.
    """
    value = float(padding)
    if not np.isfinite(value) or value < 0 or value > 0.5:
        raise SceneError(f"padding must be between 0 and 0.5 m, got {padding!r}")
    return value


def _geom_link_name(robot: Robot, gname: str) -> str:
    """Collision geometry names look like 'forearm_link_0'; report the link."""
    base, _, suffix = gname.rpartition("_")
    return base if suffix.isdigit() and base else gname


def _geom_names(robot: Robot, gm: pin.GeometryModel, n_robot: int,
                ids: Iterable[int]) -> list[str]:
    """The names contacts report for robot geometries ``ids`` of ``gm``: robot links by
    their link, the tool as ``tool:<name>``, attached parts as given."""
    objs = gm.geometryObjects
    n_links = len(robot.collision_model.geometryObjects)
    return [_geom_link_name(robot, objs[i].name) if i < n_links else objs[i].name for i in ids]


def _allowed_pairs(allowed: Iterable, robot: Robot, obstacles: tuple, gm: pin.GeometryModel,
                   n_robot: int) -> frozenset[frozenset[str]]:
    """``allowed`` as a frozenset of 2-name frozensets, every name known to the scene.

    Raises:
        SceneError: an entry that is not two distinct names, or a name that is neither a
            link of the robot, an obstacle nor the tool.
    """
    known = {f.name for f in robot.model.frames if f.type == pin.FrameType.BODY}
    known |= {o.name for o in obstacles}
    known |= set(_geom_names(robot, gm, n_robot, range(n_robot)))
    out = set()
    for entry in allowed:
        pair = frozenset(entry) if not isinstance(entry, str) else frozenset()
        if len(pair) != 2 or not all(isinstance(n, str) for n in pair):
            raise SceneError(f"allowed: each entry must be two different names (a robot link, "
                             f"an obstacle or tool:<name>), got {shown(entry)}")
        unknown = sorted(n for n in pair if n not in known)
        if unknown:
            raise SceneError(f"allowed: {shown(unknown[0])} in {shown(sorted(pair))} is neither "
                             f"a link of {robot.name}, an obstacle nor the tool; obstacles: "
                             f"{shown(sorted(o.name for o in obstacles))}")
        out.add(pair)
    return frozenset(out)


@dataclass(frozen=True, eq=False)
class Scene:
    """Robot + obstacles + optional tool.  Read-only once built.

    The robot geometries (links, tool, attached parts) are a pinocchio GeometryModel
    (``geom_model``, with the self pairs); the obstacles are coal geometries at fixed
    placements outside it (:mod:`urrrt.collision.pairs`), so a scene of n obstacles
    builds in time linear in n.  ``geometry_objects`` lists both, robot geometries
    first, and ``collision_pairs`` every checked pair in that numbering.

    Args:
        robot: the arm.
        obstacles: named obstacles (names must be unique).
        padding: safety margin in m applied to robot-obstacle pairs (coal security_margin).
        tool: optional :class:`Tool` on tool0, checked against obstacles and against the
            links base..forearm.
        attached: parts carried on tool0 (:meth:`with_attached`), each a :class:`Tool`
            whose shape is placed in the tool0 frame and named as the obstacle it was;
            checked like the tool (against obstacles and the links base..forearm, never
            against the tool or the wrist).
        allowed: pairs whose contact is allowed, each a frozenset of two names: robot
            link names, obstacle names, or ``tool:<name>`` for the tool.  Their collision
            pairs are dropped: never checked, reported or counted in a clearance (a
            MoveIt allowed-collision matrix; a pair that matches no collision pair
            changes nothing).
    """

    robot: Robot
    obstacles: tuple = ()
    padding: float = 0.0
    tool: Tool | None = None
    allowed: frozenset[frozenset[str]] = frozenset()
    attached: tuple[Tool, ...] = ()
    geom_model: pin.GeometryModel = field(init=False, repr=False)
    n_robot_geoms: int = field(init=False, repr=False)
    obstacle_geometry: ObstacleGeometry = field(init=False, repr=False)
    pair_table: PairTable = field(init=False, repr=False)
    _names: tuple[str, ...] = field(init=False, repr=False)
    _pairs: list = field(init=False, repr=False)
    _queries: PairQueries = field(init=False, repr=False)
    _boxes: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    _checker: list = field(init=False, repr=False)
    _unpadded: list = field(init=False, repr=False)

    def __post_init__(self) -> None:
        obstacles = tuple(self.obstacles)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "padding", _checked_padding(self.padding))
        names = Counter([o.name for o in obstacles] + [part.shape.name for part in self.attached])
        dup = sorted(n for n, count in names.items() if count > 1)
        if dup:
            raise SceneError(f"obstacle names must be unique; repeated: {', '.join(dup)}")
        object.__setattr__(self, "attached", tuple(self.attached))
        gm, n_robot = self._geometry_model()
        allowed = _allowed_pairs(self.allowed, self.robot, obstacles, gm, n_robot)
        object.__setattr__(self, "allowed", allowed)
        robot_names = _geom_names(self.robot, gm, n_robot, range(n_robot))
        if allowed:
            for pair in list(gm.collisionPairs):
                if frozenset((robot_names[pair.first], robot_names[pair.second])) in allowed:
                    gm.removeCollisionPair(pair)
        object.__setattr__(self, "geom_model", gm)
        object.__setattr__(self, "n_robot_geoms", n_robot)
        object.__setattr__(self, "obstacle_geometry", obstacle_geometry(obstacles))
        object.__setattr__(self, "pair_table", pair_table(gm, len(obstacles),
                                                          self._obstacle_pair_mask(robot_names)))
        object.__setattr__(self, "_names", tuple(robot_names) + tuple(o.name for o in obstacles))
        object.__setattr__(self, "_pairs", [])
        object.__setattr__(self, "_boxes", self._local_boxes())
        self._init_queries()
        # The base never moves: an obstacle touching it makes every configuration invalid.
        base_hits = self._fixed_contacts()
        if base_hits:
            raise SceneError(
                "obstacle(s) intersect the robot's fixed base, so every configuration would "
                f"collide: {', '.join(str(c) for c in base_hits)}; move them (base_link's "
                "mesh reaches down to z = -0.003 m, so a floor must lie below that)"
            )

    def _geometry_model(self) -> tuple[pin.GeometryModel, int]:
        """The robot's GeometryModel with the tool and the attached parts added, and its
        self and tool pairs; returns it and the number of robot geometries."""
        robot = self.robot
        gm = robot.collision_model.copy()
        n_robot = len(gm.geometryObjects)
        link_ids = list(range(n_robot))
        on_tool0 = [] if self.tool is None else [(f"tool:{self.tool.shape.name}", self.tool)]
        on_tool0 += [(part.shape.name, part) for part in self.attached]
        fid = robot.model.getFrameId("tool0")
        frame = robot.model.frames[fid]
        T_joint_tool0 = frame.placement
        for gname, carried in on_tool0:
            shape = carried.shape
            placement = T_joint_tool0 * pin.SE3(shape.pose())
            gobj = pin.GeometryObject(gname, frame.parentJoint, fid, placement, shape.geometry())
            tool_id = gm.addGeometryObject(gobj)
            for k in link_ids:
                if gm.geometryObjects[k].parentJoint <= 3:
                    gm.addCollisionPair(pin.CollisionPair(k, tool_id))
            n_robot += 1
        return gm, n_robot

    def _local_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`~urrrt.collision.pairs.local_boxes` of ``geom_model``'s geometries: the
        robot's own computed once per Robot (its meshes do not change), the tool's and
        the attached parts' per scene."""
        own = _ROBOT_BOXES.get(self.robot)
        if own is None:
            own = local_boxes([o.geometry for o in self.robot.collision_model.geometryObjects])
            _ROBOT_BOXES[self.robot] = own
        objs = self.geom_model.geometryObjects
        extra = local_boxes([objs[g].geometry for g in range(len(own[0]), len(objs))])
        return np.concatenate([own[0], extra[0]]), np.concatenate([own[1], extra[1]])

    def _obstacle_pair_mask(self, robot_names: list[str]) -> np.ndarray:
        """(n_robot, n_obstacles) bool: the robot-obstacle pairs checked.

        Every moving robot geometry against every obstacle, minus the allowed pairs.
        Geometry fixed to the world (base_link) never moves: it is checked once against
        the obstacles, unpadded, when the scene is built, and needs no pair in every
        query.  Padding it would only reject a table that sits just under the base.
        """
        objs = self.geom_model.geometryObjects
        moving = np.array([objs[g].parentJoint != 0 for g in range(self.n_robot_geoms)], bool)
        keep = np.repeat(moving[:, None], len(self.obstacles), axis=1)
        column = {o.name: i for i, o in enumerate(self.obstacles)}
        for pair in self.allowed:
            for a, b in (tuple(pair), tuple(pair)[::-1]):
                if b in column:
                    rows = [g for g, name in enumerate(robot_names) if name == a]
                    keep[rows, column[b]] = False
        return keep

    def _init_queries(self) -> None:
        """This scene's private query workspace, the padding as coal's security margin
        of the robot-obstacle pairs."""
        object.__setattr__(self, "_queries", self.queries())
        object.__setattr__(self, "_checker", [])
        object.__setattr__(self, "_unpadded", [])

    def queries(self) -> PairQueries:
        """A new exact query workspace on this scene's pairs (its own pinocchio and coal
        buffers), with this scene's padding."""
        return PairQueries(self.robot.model, self.geom_model, self.obstacle_geometry,
                           self.pair_table, self.padding, self._boxes)

    # --------------------------------------------------------------- helpers
    @property
    def obstacle_names(self) -> list[str]:
        return [o.name for o in self.obstacles]

    @property
    def geometry_objects(self) -> tuple[pin.GeometryObject, ...]:
        """Every geometry: the robot's (``geom_model``'s), then one world-fixed object
        per obstacle (geometry ``n_robot_geoms + o`` is obstacle o)."""
        return tuple(self.geom_model.geometryObjects) + self.obstacle_geometry.objects

    @property
    def collision_pairs(self) -> tuple[Pair, ...]:
        """Every checked pair in order (pair k of every query, contact and kernel pair):
        the self and tool pairs of ``geom_model``, then the robot-obstacle pairs."""
        if not self._pairs:
            self._pairs.append(self.pair_table.pairs(self.geom_model))
        return self._pairs[0]

    def pair_names(self, k: int) -> Contact:
        """The two geometry names of collision pair k, robot links named by their link."""
        table = self.pair_table
        if k < table.n_self:
            pair = self.geom_model.collisionPairs[k]
            return Contact(self._names[pair.first], self._names[pair.second])
        i = k - table.n_self
        return Contact(self._names[int(table.link[i])],
                       self._names[table.n_robot + int(table.obstacle[i])])

    def _fixed_contacts(self) -> list[Contact]:
        """Obstacles touching the robot geometry fixed to base_link (exact, unpadded)."""
        objs = self.geom_model.geometryObjects
        obs = self.obstacle_geometry
        req, hits = coal.CollisionRequest(), []
        for a in range(self.n_robot_geoms):
            if objs[a].parentJoint != 0:
                continue
            Ma = objs[a].placement
            lo, hi = world_box(objs[a].geometry, Ma.homogeneous)
            near = np.flatnonzero(np.all((obs.lo <= hi) & (obs.hi >= lo), axis=1))
            for b in near.tolist():
                res = coal.CollisionResult()
                coal.collide(objs[a].geometry, coal.Transform3s(Ma.rotation, Ma.translation),
                             obs.objects[b].geometry, obs.transforms[b], req, res)
                link = self._names[a]
                name = self.obstacles[b].name
                if res.isCollision() and frozenset((link, name)) not in self.allowed:
                    hits.append(Contact(link, name))
        return hits

    def with_padding(self, padding: float) -> Scene:
        """The same robot, obstacles, tool and attached parts with another padding (m).

        The two scenes share their (read-only) geometry and pairs: only the padding of
        the queries differs, so this costs a fraction of building the scene.

        Raises:
            SceneError: a padding outside [0, 0.5] m.
        """
        other = object.__new__(Scene)
        for f in dataclasses.fields(self):
            if f.name in ("robot", "obstacles", "tool", "allowed", "attached", "geom_model",
                          "n_robot_geoms", "obstacle_geometry", "pair_table", "_names", "_pairs",
                          "_boxes"):
                object.__setattr__(other, f.name, getattr(self, f.name))
        object.__setattr__(other, "padding", _checked_padding(padding))
        other._init_queries()
        return other

    def with_attached(self, name: str, q: np.ndarray) -> Scene:
        """This scene with obstacle ``name`` carried on tool0 from joint angles q (6,) rad.

        The part keeps its pose relative to the flange, ``T_tool0_part = inv(T_world_tool0(q))
        @ T_world_part``; it leaves the obstacles and moves with the arm (see ``attached``).

        Raises:
            SceneError: no obstacle of that name, or one that is not a box, sphere,
                cylinder or capsule.
        """
        obstacle = self._obstacle(name)
        if not isinstance(obstacle, (Box, Sphere, Cylinder, Capsule)):
            raise SceneError(f"obstacle {shown(name)} is a {type(obstacle).__name__.lower()}; "
                             "only a box, sphere, cylinder or capsule can be attached")
        T_tool0_part = rigid_inverse(self.robot.fk(q)) @ obstacle.pose()
        part = Tool(_placed(obstacle, T_tool0_part))
        rest = tuple(o for o in self.obstacles if o.name != name)
        return Scene(self.robot, rest, self.padding, self.tool, self.allowed,
                     self.attached + (part,))

    def with_detached(self, name: str, q: np.ndarray) -> Scene:
        """This scene with the attached part ``name`` released at joint angles q (6,) rad:
        an obstacle again at ``T_world_part = T_world_tool0(q) @ T_tool0_part``.

        Raises:
            SceneError: no part of that name is attached.
        """
        held = [p for p in self.attached if p.shape.name == name]
        if not held:
            raise SceneError(f"no part {shown(name)} is attached; attached: "
                             f"{shown([p.shape.name for p in self.attached])}")
        placed = _placed(held[0].shape, self.robot.fk(q) @ held[0].shape.pose())
        rest = tuple(p for p in self.attached if p.shape.name != name)
        return Scene(self.robot, self.obstacles + (placed,), self.padding, self.tool,
                     self.allowed, rest)

    def _obstacle(self, name: str):
        for o in self.obstacles:
            if o.name == name:
                return o
        raise SceneError(f"no obstacle {shown(name)} in the scene; obstacles: "
                         f"{shown(self.obstacle_names)}")

    def unpadded(self) -> Scene:
        """This scene without padding (itself when unpadded; built once and kept).

        The verifiers judge every path and trajectory on it: the real geometry.
        """
        if self.padding == 0.0:
            return self
        if not self._unpadded:
            self._unpadded.append(self.with_padding(0.0))
        return self._unpadded[0]

    # ----------------------------------------------------------- exact queries
    def is_valid(self, q: np.ndarray) -> bool:
        """True if the (6,) q (rad) is inside the joint limits and collision-free (exact)."""
        q = np.asarray(q, dtype=float)
        if not self.robot.within_limits(q):
            return False
        return not self._queries.colliding(q, True)

    def is_valid_batch(self, qs: np.ndarray) -> np.ndarray:
        """Exact validity of many configurations: (N, 6) rad -> (N,) bool."""
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        return np.array([self.is_valid(q) for q in qs], dtype=bool)

    def first_contact(self, q: np.ndarray) -> Contact | None:
        """The first colliding pair at q (rad), or None when q is collision-free."""
        hit = self._queries.colliding(np.asarray(q, dtype=float), True)
        return self.pair_names(hit[0]) if hit else None

    def contacts(self, q: np.ndarray) -> list[Contact]:
        """Every colliding pair at q (rad)."""
        return [self.pair_names(k)
                for k in self._queries.colliding(np.asarray(q, dtype=float), False)]

    def clearance(self, q: np.ndarray, *, obstacles_only: bool = False) -> Clearance:
        """Minimum exact distance (m) over all pairs at q (rad), with the pair's names.

        Padding is not subtracted: this is the geometric distance of the meshes.  The
        geometry fixed to base_link is not included: its distance to the obstacles is
        the same in every configuration (it is checked when the scene is built).
        """
        queries, table = self._queries, self.pair_table
        queries.place(np.asarray(q, dtype=float))
        first = table.n_self if obstacles_only else 0
        best, best_k = queries.nearest(np.arange(first, table.n_pairs, dtype=np.int64))
        if best_k < 0:
            return Clearance(np.inf, "", "")
        names = self.pair_names(best_k)
        return Clearance(float(best), names.first, names.second)

    def explain(self, q: np.ndarray) -> str:
        """Why q (rad) is invalid, in words ("" when valid)."""
        q = np.asarray(q, dtype=float)
        lo, hi = self.robot.q_lower, self.robot.q_upper
        bad = [
            f"{self.robot.joint_names[j]}={q[j]:.4f} rad outside [{lo[j]:.4f}, {hi[j]:.4f}]"
            for j in range(6)
            if not lo[j] <= q[j] <= hi[j]
        ]
        if bad:
            return "joint limit: " + "; ".join(bad)
        hits = self.contacts(q)
        return "collision: " + "; ".join(str(c) for c in hits) if hits else ""

    # -------------------------------------------------------- motion checking
    @property
    def checker(self):
        """The fast, conservative motion checker of this scene (built on first use)."""
        if not self._checker:
            self._checker.append(MotionChecker(self))
        return self._checker[0]

    def check_motion(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        """True if the straight joint-space segment q_a -> q_b ((6,), rad) is free.

        "Free" is certified by :class:`urrrt.collision.checker.MotionChecker`: conservative
        bounds clear most of the segment, exact coal decides the rest.
        """
        return self.checker.check_motion(q_a, q_b)

    def check_path(self, path: np.ndarray) -> bool:
        """True if every segment of the (N, 6) rad path passes :meth:`check_motion`."""
        path = np.asarray(path, dtype=float)
        if not self.is_valid(path[0]):
            return False
        return all(self.check_motion(path[i], path[i + 1]) for i in range(len(path) - 1))

    def dense_check(self, path: np.ndarray, step: float = 0.005) -> DenseCheck:
        """Independent exact check of a piecewise-linear path, sampled densely.

        Every segment is split so that no joint moves more than ``step`` rad between
        checked states; every state is checked against the limits and by coal on
        the meshes (with this scene's padding; use ``with_padding(0)`` for the
        unpadded truth).

        Args:
            path: (N, 6) waypoints, rad.
            step: maximum joint step between checked states, rad.

        Raises:
            InvalidArgument: a non-finite path or step, or a check of more than
                :data:`MAX_DENSE_STATES` states (counted before any is checked).
        """
        path = np.atleast_2d(np.asarray(path, dtype=float))
        dense_state_count(path, step)
        n = 0
        for i, qs in enumerate(_iter_dense(path, step)):
            for q in qs:
                n += 1
                if not self.is_valid(q):
                    return DenseCheck(False, n, i, q.copy(), self.explain(q))
        return DenseCheck(True, n)


#: Most states one dense check visits.  Each is an exact coal query (about 0.3 ms on the
#: UR meshes), so this bounds a check to minutes; at 0.005 rad it is a path whose joints
#: travel 5000 rad.
MAX_DENSE_STATES = 1_000_000


def _segment_steps(path: np.ndarray, step: float) -> np.ndarray:
    """(N - 1,) float: sub-steps of each segment, ceil(largest joint travel / step) >= 1."""
    travel = np.max(np.abs(np.diff(path, axis=0)), axis=1) if len(path) > 1 else np.zeros(0)
    with np.errstate(over="ignore"):
        return np.maximum(1.0, np.ceil(travel / step))


def dense_state_count(path: np.ndarray, step: float) -> int:
    """States :func:`iter_dense` yields for an (N, 6) rad path at ``step`` rad.

    Raises:
        InvalidArgument: a non-finite path, a step that is not a positive finite number,
            or more than :data:`MAX_DENSE_STATES` states.
    """
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if isinstance(step, bool) or not (isinstance(step, (int, float, np.integer, np.floating))
                                      and math.isfinite(step) and step > 0):
        raise InvalidArgument(f"dense check step must be a positive number of rad, got {step!r}")
    if not np.all(np.isfinite(path)):
        raise InvalidArgument("dense check path has non-finite values")
    if len(path) == 1:
        return 1
    total = float(np.sum(_segment_steps(path, step) + 1.0))
    if total > MAX_DENSE_STATES:
        travel = float(np.sum(np.max(np.abs(np.diff(path, axis=0)), axis=1)))
        raise InvalidArgument(
            f"a dense check of this path at {step:g} rad would visit {total:.3g} states, "
            f"more than {MAX_DENSE_STATES} (its joints travel {travel:.4g} rad over "
            f"{len(path) - 1} segments); check a shorter path or at a larger step"
        )
    return int(total)


def _placed(shape, T: np.ndarray):
    """``shape`` (Box, Sphere, Cylinder, Capsule) moved to the pose T (4, 4) m."""
    xyz, rpy = (tuple(float(v) for v in a) for a in xyz_rpy_from_pose(T))
    if isinstance(shape, Sphere):
        return dataclasses.replace(shape, center=xyz)
    return dataclasses.replace(shape, center=xyz, rpy=rpy)


def iter_dense(path: np.ndarray, step: float) -> Iterable[np.ndarray]:
    """Per segment i, the (M, 6) states from path[i] to path[i+1] (both ends) at <= step rad.

    Raises:
        InvalidArgument: as :func:`dense_state_count`, before anything is yielded.
    """
    path = np.atleast_2d(np.asarray(path, dtype=float))
    dense_state_count(path, step)
    return _iter_dense(path, step)


def _iter_dense(path: np.ndarray, step: float) -> Iterable[np.ndarray]:
    if len(path) == 1:
        yield path[:1]
        return
    for i, m in enumerate(_segment_steps(path, step).astype(np.int64)):
        t = np.linspace(0.0, 1.0, int(m) + 1)[:, None]
        yield path[i] + t * (path[i + 1] - path[i])
