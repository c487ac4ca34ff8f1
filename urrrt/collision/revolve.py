"""Solids of revolution around robot meshes: floors for self pairs that two or three
joints move.

A geometry turned about a joint axis sweeps a solid of revolution.  Here that solid is
contained in a stack of solid cylinders coaxial with the axis: the axial range of the
mesh is cut into slabs, and slab ``[z0, z1]`` gets the largest distance from the axis of
any corner of a triangle whose axial range meets it.  That contains every turned pose of
the mesh: a point of a triangle is a convex combination of its corners, its axial
coordinate lies in the triangle's range, and its distance from the axis (a convex
function) is at most its corners' largest; turning about the axis keeps both.  (A point
inside a closed mesh lies on a ray away from the axis, in its slab's plane, that leaves
through a triangle no nearer the axis, so the solid is contained too.)

A self pair (A, B) whose relative pose joints ``ja+1 .. jb`` change (A on joint ja, B on
jb) keeps its distance at least that of A's stack about joint ja+1's axis, which no joint
ja+1 turns; on B's side, B's stack about its own joint jb's axis does not change with
q_jb.  Either replacement drops one joint: a pair of two joints keeps one (the one-joint
floor of :func:`urrrt.collision.checker.self_pair_floors` then applies), a pair of three
with both replaced keeps one, a pair of two with both replaced none.  Lengths are m,
angles rad.
"""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from urrrt.collision.bvh import mesh_triangles
from urrrt.kinematics.robot import joint_axis_local

#: Slabs per stack of cylinders (equal heights over the mesh's axial range).
REVOLVE_SLABS = 24
#: Above this distance (m; coal's tolerance is ~1e-6) two sides are not collision tested.
COLLIDE_SCREEN = 1e-3


class Stack(NamedTuple):
    """Solid cylinders along the z axis of ``frame``, together containing a mesh turned
    about that axis.

    Attributes:
        z: (n + 1,) m, slab bounds along the axis (increasing).
        r: (n,) m, each slab's radius (0: no triangle meets it; no cylinder).
        frame: the cylinders' frame (z = the axis, origin on it) in the joint frame that
            the geometry is attached to.
    """

    z: np.ndarray
    r: np.ndarray
    frame: pin.SE3


def axis_frame(point: np.ndarray, axis: np.ndarray) -> pin.SE3:
    """A frame with origin ``point`` (3,) m and z axis ``axis`` (3,) unit."""
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return pin.SE3(np.column_stack([x, np.cross(z, x), z]), np.asarray(point, dtype=float))


def stack_of(verts: np.ndarray, tris: np.ndarray, frame: pin.SE3,
             slabs: int = REVOLVE_SLABS) -> Stack:
    """The :class:`Stack` about the z axis of ``frame`` of the mesh with vertices
    ``verts`` (V, 3) m (in the frame ``frame`` is given in) and triangles ``tris`` (T, 3)."""
    local = (np.asarray(verts, dtype=float) - frame.translation) @ frame.rotation
    h = local[:, 2]
    rho = np.hypot(local[:, 0], local[:, 1])
    z = np.linspace(h.min(), h.max(), slabs + 1)
    t_lo, t_hi, t_r = h[tris].min(axis=1), h[tris].max(axis=1), rho[tris].max(axis=1)
    meets = (t_lo[:, None] <= z[None, 1:]) & (t_hi[:, None] >= z[None, :-1])
    r = np.where(meets, t_r[:, None], 0.0).max(axis=0)
    keep = np.concatenate([[True], r[1:] != r[:-1]])  # neighbours of one radius: one slab
    return Stack(np.append(z[:-1][keep], z[-1]), r[keep], frame)


def stack_radius(stack: Stack, placement: pin.SE3) -> float:
    """A bound (m) on the distance of any point of ``stack`` from the origin of the frame
    that ``placement`` (the joint frame's placement there) maps the joint frame into."""
    origin = np.linalg.norm((placement * stack.frame).translation)
    rim = np.hypot(stack.r, np.maximum(np.abs(stack.z[:-1]), np.abs(stack.z[1:])))
    return float(origin + rim[stack.r > 0].max(initial=0.0))


class Part(NamedTuple):
    """A coal geometry placed in a joint frame, and a ball around it: centre (3,) m in
    the geometry's frame, radius m."""

    geometry: coal.CollisionGeometry
    placement: pin.SE3
    center: np.ndarray
    radius: float


def stack_geometries(stack: Stack) -> list[Part]:
    """The coal cylinders of ``stack`` placed in its joint frame."""
    out = []
    for z0, z1, r in zip(stack.z[:-1], stack.z[1:], stack.r, strict=True):
        if r <= 0.0:
            continue
        mid = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5 * (z0 + z1)]))
        h = max(float(z1 - z0), 1e-9)
        out.append(Part(coal.Cylinder(float(r), h), stack.frame * mid, np.zeros(3),
                        float(np.hypot(r, 0.5 * h))))
    return out


class Side(NamedTuple):
    """One side of a pair for :class:`SweptQueries`: coal geometries with their
    placements in joint ``joint``'s frame, and a bound ``radius`` (m) on the distance of
    any of their points from that joint's origin."""

    joint: int
    parts: list[Part]
    radius: float


def mesh_side(obj: pin.GeometryObject) -> Side:
    """A robot mesh geometry object as it is (a :class:`Side` on its own joint)."""
    verts = np.asarray(obj.geometry.vertices(), dtype=float)
    world = verts @ obj.placement.rotation.T + obj.placement.translation
    c = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    part = Part(obj.geometry, obj.placement, c, float(np.linalg.norm(verts - c, axis=1).max()))
    return Side(obj.parentJoint, [part], float(np.linalg.norm(world, axis=1).max()))


def revolved_side(model: pin.Model, obj: pin.GeometryObject, joint: int,
                  slabs: int = REVOLVE_SLABS) -> Side:
    """Robot mesh ``obj`` replaced by its :class:`Stack` about the axis of ``joint``:
    its parent joint's child (then the stack rides on ``joint``) or its parent joint
    itself (then it rides on that joint's parent)."""
    verts = np.asarray(obj.geometry.vertices(), dtype=float)
    tris = mesh_triangles(obj.geometry)
    axis = joint_axis_local(model, joint)
    if joint == obj.parentJoint + 1:  # the joint after the mesh's: ride on it
        in_joint = model.jointPlacements[joint].actInv(obj.placement)
        on = joint
    elif joint == obj.parentJoint:  # its own joint: ride on the parent, at its placement
        in_joint = obj.placement
        on = joint - 1
    else:
        raise ValueError(f"joint {joint} neither turns nor follows geometry {obj.name}")
    world = verts @ in_joint.rotation.T + in_joint.translation
    stack = stack_of(world, tris, axis_frame(np.zeros(3), axis), slabs)
    ride = pin.SE3.Identity() if on == joint else model.jointPlacements[joint]
    parts = [pt._replace(placement=ride * pt.placement) for pt in stack_geometries(stack)]
    return Side(on, parts, stack_radius(stack, ride))


class SweptQueries:
    """Exact coal queries between two :class:`Side` s (a stand-in of the one pair of a
    :class:`~urrrt.collision.pairs.PairQueries`, for :func:`_one_joint_floor`)."""

    def __init__(self, model: pin.Model, a: Side, b: Side) -> None:
        self.model, self.a, self.b = model, a, b
        self.data = model.createData()
        self._dreq, self._creq = coal.DistanceRequest(), coal.CollisionRequest()
        self._tfs: tuple[list[coal.Transform3s], list[coal.Transform3s]] = ([], [])
        self._dist: float | None = None

    def place(self, q: np.ndarray) -> None:
        """Place both sides at q (J,) rad."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        self._tfs = tuple(  # type: ignore[assignment]
            [_tf(self.data.oMi[s.joint] * pt.placement) for pt in s.parts]
            for s in (self.a, self.b))
        self._dist = None

    def _spheres(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) world centres and (n,) radii, m, of spheres around side k's parts."""
        parts = (self.a, self.b)[k].parts
        c = np.array([tf.transform(pt.center) for pt, tf in
                      zip(parts, self._tfs[k], strict=True)]).reshape(-1, 3)
        return c, np.array([pt.radius for pt in parts])

    def _gap(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The part pairs (i, j) in the order of their spheres' gap (m), and the gaps."""
        (ca, ra), (cb, rb) = self._spheres(0), self._spheres(1)
        gap = np.linalg.norm(ca[:, None] - cb[None], axis=2) - ra[:, None] - rb[None]
        i, j = np.unravel_index(np.argsort(gap, axis=None), gap.shape)
        return i, j, gap[i, j]

    def _args(self, i: int, j: int) -> tuple:
        return (self.a.parts[i].geometry, self._tfs[0][i], self.b.parts[j].geometry,
                self._tfs[1][j])

    def collide(self, _p: int = 0) -> bool:
        """Whether any part of one side touches any part of the other (coal's collision
        test on the part pairs whose bounding spheres meet, once coal's distance is
        below :data:`COLLIDE_SCREEN`)."""
        if self.distance() > COLLIDE_SCREEN:
            return False
        for i, j, g in zip(*self._gap(), strict=True):
            if g > 0.0:
                return False
            if coal.collide(*self._args(i, j), self._creq, coal.CollisionResult()):
                return True
        return False

    def distance(self, _p: int = 0) -> float:
        """The smallest distance (m) between the parts of the two sides, apart (coal's on
        each part pair whose bounding spheres' gap is below the smallest found so far)."""
        if self._dist is None:
            best = np.inf
            for i, j, g in zip(*self._gap(), strict=True):
                if g >= best:
                    break
                res = coal.DistanceResult()
                coal.distance(*self._args(i, j), self._dreq, res)
                best = min(best, res.min_distance)
            self._dist = float(best)
        return self._dist


def _tf(M: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(M.rotation, M.translation)
