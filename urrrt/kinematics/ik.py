"""Closed-form inverse kinematics for UR-type arms.

The UR arms share one kinematic pattern (standard DH, alpha = (pi/2, 0, 0, pi/2,
-pi/2, 0), a1 = a4 = a5 = a6 = 0): a base axis, three parallel axes (shoulder,
elbow, wrist 1) and a wrist whose axes 4/5 and 5/6 intersect.  The lengths
(d1, a2, a3, d4, d5, d6) are not hard-coded: :func:`ur_geometry` reads them from
the joint axes of the loaded :class:`~urrrt.kinematics.robot.Robot` at q = 0 and checks the
resulting DH model against Pinocchio FK on random configurations.

Frames (``T_a_b`` = pose of b in a, m):

* Targets and results are in the robot's root frame (``T_root_tool0``, the frame of
  :meth:`Robot.fk`); the geometry is derived in ``base_link`` and the solver converts
  with ``Robot.T_root_base_link``, so an arm on a pedestal keeps its published DH lengths.
* ``T_base_link_dh0`` places DH frame 0 (z on the base axis) in ``base_link``; for
  the stock UR URDFs it is ``Rz(pi)``, the UR controller ``base``.
* ``T_dh6_tool0`` places ``tool0`` in DH frame 6 (identity for the stock URDFs).
* DH joint angle ``theta_i = sign_i * q_i + offset_i``.

The solver is the standard one (K. P. Hawkins, "Analytic Inverse Kinematics for the
Universal Robots UR-5/UR-10 Arms", Georgia Tech, 2013; ROS ``ur_kinematics``):
theta1 from the wrist centre p05 (2 branches), theta5 from z6 . z1 (2 branches),
theta6 from the orientation, then a planar 2R problem for theta2, theta3 (2
branches) and theta4.  Every candidate is checked by FK of the URDF joint chain (the
Pinocchio model's joint placements and axes, compared with Pinocchio FK when the arm is
first used).  On a URDF whose frames are UR-aligned only to ~1e-10 rad (Universal Robots'
own e-Series files) the closed form solves the nearest DH model; a few Gauss-Newton steps
on the URDF chain then bring each branch onto the URDF's own solution.  All of it runs in
one compiled kernel (:mod:`urrrt.kinematics.ik_kernel`) over any number of poses:
:func:`ik_batch` for N poses, :func:`ik` and friends for one.

Singular cases (see ``docs/ik.md``):

* **Wrist** (sin theta5 = 0): axes 4 and 6 line up and only theta4 + theta6
  (theta5 = 0) or theta4 - theta6 (theta5 = pi) is fixed.  The solver then keeps
  joint 6 at ``q_ref[5]`` (or 0 when no ``q_ref`` is given) and solves theta4.
* **Shoulder**: the wrist centre p05 cannot come closer than |d4| to the base axis
  (closer is unreachable).  At exactly |d4| the two theta1 branches coincide and
  the duplicates are merged (4 solutions instead of 8).  For an arm with d4 = 0 and
  p05 on the base axis, theta1 is free: joint 1 is kept at ``q_ref[0]`` (or 0).
* **Elbow** (theta3 = 0 or pi, arm stretched or folded): the two elbow branches
  coincide and are merged.
"""

from __future__ import annotations

import logging
import math
import weakref
from dataclasses import dataclass

import numpy as np

from urrrt.errors import IKError, UnreachablePose
from urrrt.kinematics.ik_kernel import (
    DEDUP_TOL,
    FK_TOL,
    LIMIT_SLACK,
    SINGULAR_TOL,
    IKOut,
    IKPack,
    chain_fk,
    make_out,
    pose_defects,
    solve_batch,
)
from urrrt.kinematics.robot import Robot, joint_axis_local
from urrrt.transforms import rigid_inverse, wrap_angle

__all__ = [
    "DEDUP_TOL",
    "FK_TOL",
    "PATTERN_TOL",
    "ROTATION_TOL",
    "SINGULAR_TOL",
    "IKBatch",
    "URGeometry",
    "ik",
    "ik_batch",
    "ik_or_raise",
    "nearest_ik",
    "ur_geometry",
]

log = logging.getLogger(__name__)

#: Geometric tolerance (m, and rad for directions) for recognising the UR axis pattern.
PATTERN_TOL = 1e-6
#: A pose matrix whose rotation part is further than this from SO(3) is rejected.
ROTATION_TOL = 1e-6
#: Largest difference (m) between the URDF joint chain the kernel evaluates and Pinocchio FK.
CHAIN_TOL = 1e-12

_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class URGeometry:
    """The UR DH geometry of an arm, derived from its URDF.

    Attributes:
        d1, a2, a3, d4, d5, d6: standard DH lengths, m (UR sign convention: a2, a3 < 0).
        T_base_link_dh0: (4, 4) pose of DH frame 0 in base_link, m.
        T_dh6_tool0: (4, 4) pose of tool0 in DH frame 6, m.
        joint_sign: (6,) +-1, with ``theta_dh = joint_sign * q + joint_offset``.
        joint_offset: (6,) rad.
        fk_error: largest position (m) or rotation (rad) error of this DH model
            against Pinocchio FK on the verification configurations.
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float
    T_base_link_dh0: np.ndarray
    T_dh6_tool0: np.ndarray
    joint_sign: np.ndarray
    joint_offset: np.ndarray
    fk_error: float

    @property
    def d(self) -> np.ndarray:
        """(6,) DH d column, m."""
        return np.array([self.d1, 0.0, 0.0, self.d4, self.d5, self.d6])

    @property
    def a(self) -> np.ndarray:
        """(6,) DH a column, m."""
        return np.array([0.0, self.a2, self.a3, 0.0, 0.0, 0.0])

    def theta(self, q: np.ndarray) -> np.ndarray:
        """DH joint angles of URDF joint angles q ((..., 6) rad -> (..., 6) rad)."""
        return self.joint_sign * np.asarray(q, dtype=float) + self.joint_offset

    def q_of_theta(self, theta: np.ndarray) -> np.ndarray:
        """URDF joint angles of DH joint angles ((..., 6) rad -> (..., 6) rad)."""
        return self.joint_sign * (np.asarray(theta, dtype=float) - self.joint_offset)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """DH forward kinematics: (..., 6) q, rad -> (..., 4, 4) ``T_base_link_tool0``, m."""
        theta = self.theta(q)
        T = _dh(theta[..., 0], self.d1, 0.0, _ALPHA[0])
        for i in range(1, 6):
            T = T @ _dh(theta[..., i], self.d[i], self.a[i], _ALPHA[i])
        return self.T_base_link_dh0 @ T @ self.T_dh6_tool0


def _dh(theta: np.ndarray | float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH link transform, ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``; (..., 4, 4)."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    if abs(ca) < 1e-15:
        ca = 0.0
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


# --------------------------------------------------------------------- geometry
def _closest_points(p: np.ndarray, u: np.ndarray, r: np.ndarray, v: np.ndarray):
    """Closest points of lines p + s u and r + t v (unit u, v, not parallel)."""
    w = p - r
    b = u @ v
    den = 1.0 - b * b
    s = (b * (v @ w) - (u @ w)) / den
    t = ((v @ w) - b * (u @ w)) / den
    return p + s * u, r + t * v


def _intersection(axes, i: int, j: int, what: str) -> np.ndarray:
    points, dirs = axes
    ci, cj = _closest_points(points[i], dirs[i], points[j], dirs[j])
    gap = float(np.linalg.norm(ci - cj))
    if gap > PATTERN_TOL:
        raise IKError(
            f"not a UR-type arm: {what} (joint axes {i + 1} and {j + 1}) should intersect but "
            f"miss each other by {gap:.3g} m; analytic IK needs the UR axis pattern"
        )
    return 0.5 * (ci + cj)


def _angle_in_plane(v: np.ndarray, x: np.ndarray, z: np.ndarray) -> float:
    """Angle (rad) of v about z measured from x (v, x perpendicular to unit z)."""
    y = np.cross(z, x)
    return math.atan2(float(v @ y), float(v @ x))


def _planar_link(v: np.ndarray, x: np.ndarray, z: np.ndarray) -> tuple[float, float]:
    """DH (a, theta0) with ``v = a * Rz(theta0) x``, sign of a chosen so |theta0| <= pi/2."""
    length = float(np.linalg.norm(v))
    theta0 = _angle_in_plane(v, x, z)
    if abs(theta0) > math.pi / 2:  # UR convention: a2, a3 < 0 for the stretched arm
        return -length, wrap_angle(theta0 + math.pi)
    return length, theta0


def _rot_z(z: np.ndarray, angle: float, x: np.ndarray) -> np.ndarray:
    """Rotate vector x (perpendicular to unit z) about z by angle."""
    return math.cos(angle) * x + math.sin(angle) * np.cross(z, x)


def _in_base_link(robot: Robot, q: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """Joint axes ((6, 3) points m, (6, 3) directions) and ``T_base_link_tool0`` at q (rad)."""
    T_base_link_root = rigid_inverse(robot.T_root_base_link)
    R, t = T_base_link_root[:3, :3], T_base_link_root[:3, 3]
    points, dirs = robot.joint_axes(q)
    return (points @ R.T + t, dirs @ R.T), T_base_link_root @ robot.fk(q)


def _derive_geometry(robot: Robot) -> URGeometry:
    axes, T_base_link_tool0 = _in_base_link(robot, np.zeros(6))
    points, u = axes
    for i, j in ((1, 2), (1, 3)):
        if np.linalg.norm(np.cross(u[i], u[j])) > PATTERN_TOL:
            raise IKError(
                f"not a UR-type arm: joint axes 2, 3 and 4 must be parallel, but axis {j + 1} "
                f"is {math.degrees(math.acos(min(1.0, abs(u[i] @ u[j])))):.3g} deg off axis 2"
            )
    for i, j in ((0, 1), (3, 4), (4, 5)):
        if abs(u[i] @ u[j]) > PATTERN_TOL:
            raise IKError(
                f"not a UR-type arm: joint axes {i + 1} and {j + 1} must be perpendicular, "
                f"but cos(angle) = {u[i] @ u[j]:.3g}"
            )
    sign = np.ones(6)
    offset = np.zeros(6)
    z0 = u[0]
    c12 = _intersection(axes, 0, 1, "base and shoulder axes")
    c45 = _intersection(axes, 3, 4, "wrist 1 and wrist 2 axes")
    c56 = _intersection(axes, 4, 5, "wrist 2 and wrist 3 axes")
    # Frame 0: z on axis 1 through the foot of base_link's origin; x0 = x1 at q = 0.
    o0 = points[0] - (points[0] @ z0) * z0
    z1 = u[1]
    x1 = np.cross(z0, z1)
    d1 = float((c12 - o0) @ z0)
    # Joints 3 and 4: parallel to z1; their sign says whether the URDF axis is flipped.
    sign[2] = math.copysign(1.0, u[2] @ z1)
    sign[3] = math.copysign(1.0, u[3] @ z1)
    p3 = points[2]
    v2 = p3 - c12
    v2 = v2 - (v2 @ z1) * z1
    a2, offset[1] = _planar_link(v2, x1, z1)
    x2 = _rot_z(z1, offset[1], x1)
    v3 = points[3] - p3
    v3 = v3 - (v3 @ z1) * z1
    a3, th3 = _planar_link(v3, x2, z1)
    offset[2] = th3
    x3 = _rot_z(z1, th3, x2)
    o3 = c12 + a2 * x2 + a3 * x3
    d4 = float((c45 - o3) @ z1)
    # Frame 4: alpha4 = +pi/2 -> x4 = z3 x z4; frame 5: alpha5 = -pi/2 -> x5 = z5 x z4.
    z4 = u[4]
    x4 = np.cross(z1, z4)
    offset[3] = _angle_in_plane(x4, x3, z1)
    z5 = u[5]
    x5 = np.cross(z5, z4)
    offset[4] = _angle_in_plane(x5, x4, z4)
    d5 = float((c56 - c45) @ z4)
    d6 = float((T_base_link_tool0[:3, 3] - c56) @ z5)
    T_base_link_dh0 = np.eye(4)
    T_base_link_dh0[:3, :3] = np.column_stack([x1, np.cross(z0, x1), z0])
    T_base_link_dh0[:3, 3] = o0
    partial = URGeometry(d1, a2, a3, d4, d5, d6, T_base_link_dh0, np.eye(4), sign, offset, math.inf)
    T_base_link_dh6 = partial.fk(np.zeros(6))
    T_dh6_tool0 = rigid_inverse(T_base_link_dh6) @ T_base_link_tool0
    geom = URGeometry(d1, a2, a3, d4, d5, d6, T_base_link_dh0, T_dh6_tool0, sign, offset, math.inf)
    err = _verify_geometry(robot, geom)
    if err > 1e-9:
        raise IKError(
            f"not a UR-type arm: the UR DH model derived from the joint axes differs from the "
            f"URDF FK by {err:.3g} (m or rad); analytic IK is not available for this URDF"
        )
    for arr in (T_base_link_dh0, T_dh6_tool0, sign, offset):
        arr.setflags(write=False)
    return URGeometry(d1, a2, a3, d4, d5, d6, T_base_link_dh0, T_dh6_tool0, sign, offset, err)


def _verify_geometry(robot: Robot, geom: URGeometry, n: int = 20) -> float:
    """Largest pose error of the DH model against Pinocchio FK (fixed seeded configurations)."""
    rng = np.random.default_rng(12345)  # fixed: a deterministic self-check, not sampling
    Q = rng.uniform(robot.q_lower, robot.q_upper, size=(n, 6))
    T_base_link_root = rigid_inverse(robot.T_root_base_link)
    T_fk = np.array([T_base_link_root @ robot.fk(q) for q in Q])
    dp, dr = _pose_errors(T_fk, geom.fk(Q))
    return float(max(dp.max(), dr.max()))


def _pose_errors(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position error m, rotation error rad) between (..., 4, 4) poses (broadcast)."""
    diff = T_a - T_b
    sq = diff * diff
    dp = np.sqrt(sq[..., :3, 3].sum(axis=-1))
    # ||R_a - R_b||_F = 2 sqrt(2) sin(angle / 2): exact for small angles, unlike acos.
    s = np.sqrt(sq[..., :3, :3].sum(axis=(-2, -1))) / (2.0 * math.sqrt(2.0))
    return dp, 2.0 * np.arcsin(np.minimum(1.0, s))


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def ur_geometry(robot: Robot) -> URGeometry:
    """The UR DH geometry of ``robot``, derived from its joint axes at q = 0 (cached per robot).

    Raises:
        IKError: the arm does not have the UR axis pattern (say which axes break it), or
            the derived DH model does not reproduce the URDF FK to 1e-9.
    """
    return _entry(robot)[0]


def _entry(robot: Robot) -> tuple[URGeometry, IKPack]:
    """(geometry, the kernel's pack of the arm), built once per robot."""
    entry = _CACHE.get(robot)
    if entry is None:
        geom = _derive_geometry(robot)
        entry = (geom, _pack(robot, geom))
        _CACHE[robot] = entry
        log.debug("UR geometry of %s: %s", robot.name, geom)
    return entry


def _pack(robot: Robot, geom: URGeometry) -> IKPack:
    """The arm as the IK kernel reads it: DH model, URDF joint chain, limits.

    Raises:
        IKError: the Pinocchio model is not one chain of 6 joints in configuration order
            ending in tool0, or the chain disagrees with Pinocchio FK.
    """
    model = robot.model
    placements = np.empty((7, 4, 4))
    axes = np.empty((6, 3))
    for i in range(1, 7):
        if model.parents[i] != i - 1 or model.joints[i].idx_q != i - 1:
            raise IKError(f"analytic IK needs a serial chain of 6 joints in configuration order; "
                          f"joint {model.names[i]!r} hangs on joint {model.parents[i]}")
        placements[i - 1] = model.jointPlacements[i].homogeneous
        axes[i - 1] = joint_axis_local(model, i)
    tool0 = model.frames[model.getFrameId("tool0")]
    if tool0.parentJoint != 6:
        raise IKError(f"analytic IK needs tool0 on the last joint, but it moves with joint "
                      f"{model.names[tool0.parentJoint]!r}")
    placements[6] = tool0.placement.homogeneous
    pack = IKPack(
        np.array([geom.d1, geom.a2, geom.a3, geom.d4, geom.d5, geom.d6]),
        rigid_inverse(robot.T_root_base_link @ geom.T_base_link_dh0),
        rigid_inverse(geom.T_dh6_tool0),
        np.array(geom.joint_sign, dtype=float),
        np.array(geom.joint_offset, dtype=float),
        placements,
        axes,
        np.array(robot.q_lower, dtype=float),
        np.array(robot.q_upper, dtype=float),
    )
    rng = np.random.default_rng(54321)  # fixed: a deterministic self-check, not sampling
    frames = np.empty((7, 4, 4))
    for q in rng.uniform(-math.pi, math.pi, size=(5, 6)):
        chain_fk(pack, q, frames)
        gap = float(np.max(np.abs(frames[6] - robot.fk(q))))
        if gap > CHAIN_TOL:
            raise IKError(f"the URDF joint chain of {robot.name} differs from Pinocchio FK by "
                          f"{gap:.3g} m; analytic IK cannot verify its solutions")
    for arr in pack:
        arr.setflags(write=False)
    return pack


# ------------------------------------------------------------------------ solver
def _check_poses(T_root_tool0: np.ndarray) -> np.ndarray:
    """Validate an (N, 4, 4) stack of poses; return a copy with rotations projected onto SO(3)."""
    try:
        T = np.array(T_root_tool0, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IKError(f"target poses must be (4, 4) arrays of numbers: {exc}") from exc
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise IKError(f"ik_batch needs an (N, 4, 4) stack of homogeneous matrices, got shape "
                      f"{T.shape}")
    ortho = np.zeros(len(T))
    bad = pose_defects(T, ROTATION_TOL, ortho)
    if bad >= 0:
        _reject(T[bad], bad)
    fix = ortho > 1e-14
    if np.any(fix):
        U, _, Vt = np.linalg.svd(T[fix, :3, :3])
        T[fix, :3, :3] = U @ Vt
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return T


def _reject(T: np.ndarray, i: int) -> None:
    """Raise IKError saying what is wrong with target pose i, T (4, 4)."""
    if not np.all(np.isfinite(T)):
        raise IKError(f"target pose {i} contains NaN or inf; pass finite (4, 4) matrices")
    if np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))) > ROTATION_TOL:
        raise IKError(f"the last row of target pose {i} must be [0, 0, 0, 1], got {T[3]}")
    R = T[:3, :3]
    raise IKError(
        f"the rotation part of target pose {i} is not a rotation (max |R^T R - I| = "
        f"{np.max(np.abs(R.T @ R - np.eye(3))):.3g}, det = {np.linalg.det(R):.3g}); build it "
        "from a rotation, e.g. scipy.spatial.transform.Rotation.from_euler(...).as_matrix()"
    )


def _check_pose(T_root_tool0: np.ndarray) -> np.ndarray:
    """Validate one (4, 4) pose (see :func:`_check_poses`); returns it as a (1, 4, 4) stack."""
    try:
        T = np.array(T_root_tool0, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IKError(f"the target pose must be a (4, 4) array of numbers: {exc}") from exc
    if T.shape != (4, 4):
        raise IKError(f"the target pose must be a (4, 4) homogeneous matrix, got shape {T.shape}")
    return _check_poses(T[None])


def _solve(robot: Robot, T_root_tool0: np.ndarray, q_ref: np.ndarray | None) -> IKOut:
    """Kernel results for validated (N, 4, 4) poses; q_ref None, (6,) or (N, 6) rad."""
    _, pack = _entry(robot)
    n = len(T_root_tool0)
    if q_ref is None:
        ref = np.zeros((1, 6))
    else:
        ref = np.array(q_ref, dtype=float)
        ref = ref.reshape(1, -1) if ref.ndim < 2 else ref
        if ref.shape not in ((1, 6), (n, 6)) or not np.all(np.isfinite(ref)):
            raise IKError(f"q_ref must be 6 finite joint angles in rad (or one row of 6 per "
                          f"pose), got {q_ref!r}")
    out = make_out(n)
    solve_batch(pack, T_root_tool0, ref, out)
    return out


@dataclass(frozen=True)
class IKBatch:
    """Every IK solution of N flange poses, one slot per closed-form branch.

    Slot ``4 * shoulder + 2 * wrist + elbow`` (each 0 or 1) always holds the same
    branch, see :mod:`urrrt.kinematics.ik_kernel`; the valid slots of pose i, in
    order, are ``ik(robot, T[i])``.

    Attributes:
        q: (N, 8, 6) joint angles inside the limits, rad; NaN where ``valid`` is False.
        valid: (N, 8) True where the branch exists, passed the FK check, is not a
            duplicate (singular poses) of an earlier slot and fits the joint limits.
    """

    q: np.ndarray
    valid: np.ndarray

    @property
    def count(self) -> np.ndarray:
        """(N,) number of solutions of each pose."""
        return self.valid.sum(axis=1)

    def solutions(self, i: int) -> np.ndarray:
        """(k, 6) solutions of pose i, rad, in :func:`ik` order."""
        return self.q[i][self.valid[i]]


def ik_batch(robot: Robot, T_root_tool0: np.ndarray, *, q_ref: np.ndarray | None = None
             ) -> IKBatch:
    """All closed-form IK solutions of N flange poses at once (compiled).

    The same solutions, checks and tolerances as :func:`ik` (which is this with N = 1),
    at a few microseconds per pose.

    Args:
        robot: a UR-type arm (see :func:`ur_geometry`).
        T_root_tool0: (N, 4, 4) target poses of tool0 in the robot's root frame (the
            frame of :meth:`Robot.fk`; base_link for the stock arms), m.
        q_ref: (6,) or (N, 6) rad, used only at singular poses (see :func:`ik`).

    Returns:
        :class:`IKBatch` with (N, 8, 6) solutions and their (N, 8) validity.

    Raises:
        IKError: a pose is malformed (the message gives its index) or the arm is not
            UR-type.
    """
    out = _solve(robot, _check_poses(T_root_tool0), q_ref)
    return IKBatch(out.q, out.valid)


def _all_copies(robot: Robot, Q: np.ndarray) -> np.ndarray:
    """Every representative ``Q + 2 pi n`` of the (k, 6) solutions inside the joint limits.

    Ordered by (n6, n5, ..., n1, solution); solutions with a joint that fits nowhere drop.
    """
    lo, hi = robot.q_lower - LIMIT_SLACK, robot.q_upper + LIMIT_SLACK
    n_lo = np.ceil((lo - Q) / _TWO_PI)
    n_hi = np.floor((hi - Q) / _TWO_PI)
    fits = np.all(n_lo <= n_hi, axis=1)
    Q, n_lo, n_hi = Q[fits], n_lo[fits], n_hi[fits]
    if not len(Q):
        return np.zeros((0, 6))
    span = (n_hi - n_lo).astype(int)
    grid = np.stack(np.meshgrid(*[np.arange(m + 1) for m in span.max(axis=0)], indexing="ij"),
                    axis=-1).reshape(-1, 6)
    rows, cells = np.nonzero(np.all(grid[None] <= span[:, None], axis=2))
    n = n_lo[rows] + grid[cells]
    order = np.lexsort((rows, *n.T))
    return np.clip((Q[rows] + _TWO_PI * n)[order], robot.q_lower, robot.q_upper)


def ik(
    robot: Robot,
    T_root_tool0: np.ndarray,
    include_2pi: bool = False,
    *,
    q_ref: np.ndarray | None = None,
) -> np.ndarray:
    """All closed-form IK solutions of a flange pose, inside the joint limits.

    Up to 8 solutions for a generic pose (2 shoulder x 2 wrist x 2 elbow branches),
    each checked by FK of the URDF joint chain to ``FK_TOL`` (1e-9 m and 1e-9 rad)
    and duplicates (singular poses) merged.

    Args:
        robot: a UR-type arm (see :func:`ur_geometry`).
        T_root_tool0: (4, 4) target pose of tool0 in the robot's root frame (the frame
            of :meth:`Robot.fk`; base_link for the stock arms), m.  A rotation
            within 1e-6 of SO(3) is projected onto it first.
        include_2pi: also return every +-2 pi equivalent that the joint limits allow.
        q_ref: (6,) rad, used only at singular poses: at a wrist singularity
            (sin theta5 = 0) joint 6 is kept at ``q_ref[5]`` and joint 4 takes the rest
            of the fixed sum/difference; on the base axis of an arm with d4 = 0 joint 1
            is kept at ``q_ref[0]``.  Default zeros.

    Returns:
        (k, 6) joint vectors, rad; k = 0 when the pose is unreachable (use
        :func:`ik_or_raise` for the reason).  Without include_2pi each solution is
        given once, in [-pi, pi) where the limits allow.

    Raises:
        IKError: T is malformed or the arm is not UR-type.
    """
    out = _solve(robot, _check_pose(T_root_tool0), q_ref)
    if include_2pi:
        return _all_copies(robot, out.q_raw[0][out.solved[0]])
    return out.q[0][out.valid[0]]


def _raise_unreachable(robot: Robot, out: IKOut) -> None:
    """Raise :class:`UnreachablePose` saying why pose 0 of ``out`` has no solution."""
    g = ur_geometry(robot)
    reach = abs(g.a2) + abs(g.a3)
    radius = float(out.wrist_radius[0])
    if radius < abs(g.d4) - SINGULAR_TOL:
        raise UnreachablePose(
            f"pose unreachable: the wrist centre is {radius:.4f} m from the base axis, "
            f"closer than the shoulder offset |d4| = {abs(g.d4):.4f} m; move the target away "
            "from the base axis"
        )
    Q = out.q_raw[0][out.solved[0]]
    if len(Q):
        raise UnreachablePose(
            f"pose reachable only outside the joint limits: {len(Q)} solution(s), e.g. "
            f"q = {np.round(Q[0], 4).tolist()} rad, none within [{robot.q_lower.tolist()}, "
            f"{robot.q_upper.tolist()}]"
        )
    dist = float(np.nanmin(out.planar_distance[0]))
    inner = abs(abs(g.a2) - abs(g.a3))
    where = "beyond" if dist > reach else "inside the inner limit of"
    raise UnreachablePose(
        f"pose unreachable: the wrist (wrist-1 axis) is at best {dist:.4f} m from the shoulder "
        f"axis, {where} the reach {reach:.4f} m (|a2| + |a3|; inner limit {inner:.4f} m)"
    )


def ik_or_raise(
    robot: Robot,
    T_root_tool0: np.ndarray,
    include_2pi: bool = False,
    *,
    q_ref: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`ik`, but an unreachable pose raises :class:`UnreachablePose` with the reason.

    Raises:
        UnreachablePose: no solution; the message gives the wrist-centre distance from
            the base axis (vs |d4|) or from the shoulder (vs the reach |a2| + |a3|).
    """
    out = _solve(robot, _check_pose(T_root_tool0), q_ref)
    if not out.valid[0].any():
        _raise_unreachable(robot, out)
    if include_2pi:
        return _all_copies(robot, out.q_raw[0][out.solved[0]])
    return out.q[0][out.valid[0]]


def nearest_ik(robot: Robot, T_root_tool0: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The IK solution closest to q_ref (joint-space L2, rad), 2 pi variants included.

    The distance is a sum over joints, so the nearest 2 pi variant of a solution takes,
    joint by joint, the representative inside the limits nearest to q_ref (the rounded
    shift, clipped to the allowed shifts); no variant list is built.

    Args:
        robot: a UR-type arm.
        T_root_tool0: (4, 4) target pose in the root frame, m.
        q_ref: (6,) reference configuration, rad (also the singular-case reference).

    Returns:
        (6,) joint angles, rad, inside the joint limits.

    Raises:
        UnreachablePose: no solution inside the joint limits (message says why).
    """
    q_ref = np.asarray(q_ref, dtype=float).reshape(-1)
    out = _solve(robot, _check_pose(T_root_tool0), q_ref)
    if not out.valid[0].any():
        _raise_unreachable(robot, out)
    Q = out.q_raw[0][out.valid[0]]
    n_lo = np.ceil((robot.q_lower - LIMIT_SLACK - Q) / _TWO_PI)
    n_hi = np.floor((robot.q_upper + LIMIT_SLACK - Q) / _TWO_PI)
    n = np.clip(np.round((q_ref - Q) / _TWO_PI), n_lo, n_hi)
    near = np.clip(Q + _TWO_PI * n, robot.q_lower, robot.q_upper)
    return near[int(np.argmin(np.linalg.norm(near - q_ref, axis=1)))].copy()
