"""Compiled closed-form IK of UR-type arms over a batch of poses (used by urrrt.kinematics.ik).

One kernel, :func:`solve_batch`, solves N flange poses: for each it computes the 8
closed-form branches (Hawkins 2013, see :mod:`urrrt.kinematics.ik`), maps them to URDF
joint angles in [-pi, pi), checks each by forward kinematics of the URDF joint chain
(the Pinocchio model's joint placements and axes), refines near-misses by Gauss-Newton
steps on that chain, merges duplicates and places each solution inside the joint limits.

Branch slot ``4 * i1 + 2 * i5 + i3`` holds shoulder branch i1 (theta1 = phi + asin(d4/r)
or phi + pi - asin(d4/r)), wrist branch i5 (sin theta5 >= 0 or < 0) and elbow branch i3
(sin theta3 >= 0 or < 0); compacting the valid slots in order gives the order of
:func:`urrrt.kinematics.ik.ik`.

The typed boundary: :class:`IKPack` (the arm, read-only) and :class:`IKOut` (the
result buffers, one row per pose).  Frames: ``T_a_b`` = pose of b in a, m.
"""

from __future__ import annotations

import math
from typing import NamedTuple, TypedDict

import numba
import numpy as np


class _JitOptions(TypedDict):
    cache: bool
    fastmath: bool
    nogil: bool


#: numba options: compiled once and cached on disk, IEEE arithmetic (no fastmath), no GIL.
JIT: _JitOptions = {"cache": True, "fastmath": False, "nogil": True}

#: Acceptance tolerance of the FK check of every solution: position m, rotation rad.
FK_TOL = 1e-9
#: |sin theta5| (and planar radius, m) below which the wrist (shoulder) is treated as singular.
SINGULAR_TOL = 1e-9
#: Two solutions closer than this (max joint difference, rad, modulo 2 pi) are one.
DEDUP_TOL = 1e-7
#: Relative closeness to 1 of |sin| or |cos| arguments at which a branch pair is snapped
#: onto its singular value; the pose error this causes is < 1e-12 m.
SNAP = 1e-12
#: A branch whose URDF FK misses the target by more than POLISH_FROM (m or rad) but less
#: than POLISH_UPTO is refined by at most POLISH_STEPS Gauss-Newton steps on the URDF
#: chain.  URDFs whose joint frames are UR-aligned only to ~3e-10 rad (Universal Robots'
#: e-Series files write pi/2 as 1.570796327) differ from their DH model by ~1e-9, which
#: near a wrist singularity moves the closed-form joints by ~1e-7 rad; the steps bring
#: them to the URDF's own solution.
POLISH_FROM = 1e-13
POLISH_UPTO = 1e-6
POLISH_STEPS = 3
#: Slack (rad) of the joint-limit test of a 2 pi representative; a representative this
#: close outside a limit is clipped onto it (moving tool0 by < 1e-10 rad x reach, far below
#: FK_TOL).  A configuration exactly on a limit then keeps its IK solution: near an elbow
#: or wrist singularity the solution of an e-Series URDF carries ~1e-11 rad of rounding.
LIMIT_SLACK = 1e-10

_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
_TWO_PI = 2.0 * math.pi


class IKPack(NamedTuple):
    """One arm, as the kernel reads it (every array float64, read-only).

    Attributes:
        dh: (6,) d1, a2, a3, d4, d5, d6 of the UR DH model, m.
        T_dh0_root: (4, 4) pose of the root frame in DH frame 0, m.
        T_tool0_dh6: (4, 4) pose of DH frame 6 in tool0, m.
        joint_sign: (6,) +-1; ``theta_dh = joint_sign * q + joint_offset``.
        joint_offset: (6,) rad.
        placements: (7, 4, 4): rows 0-5 the placement of joint i in its parent joint's
            frame (the root frame for joint 1) at q_i = 0, row 6 tool0 in joint 6, m.
        axes: (6, 3) unit rotation axis of each joint in its own frame.
        q_lower, q_upper: (6,) joint limits, rad.
    """

    dh: np.ndarray
    T_dh0_root: np.ndarray
    T_tool0_dh6: np.ndarray
    joint_sign: np.ndarray
    joint_offset: np.ndarray
    placements: np.ndarray
    axes: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray


class IKOut(NamedTuple):
    """Result buffers of :func:`solve_batch` for N poses (filled by the kernel).

    Attributes:
        q_raw: (N, 8, 6) verified, de-duplicated solutions in [-pi, pi) before the joint
            limits, rad; NaN in slots that hold none.
        solved: (N, 8) True where q_raw holds a solution.
        q: (N, 8, 6) the solutions placed inside the joint limits (the representative in
            [-pi, pi) where the limits allow, else the allowed one nearest to it), rad;
            NaN in slots that hold none.
        valid: (N, 8) True where q holds a solution (solved and inside the limits).
        wrist_radius: (N,) distance of the wrist centre p05 from the base axis, m.
        planar_distance: (N, 4) shoulder to wrist-1 axis distance per (theta1, theta5)
            branch, m (NaN when theta1 does not exist).
    """

    q_raw: np.ndarray
    solved: np.ndarray
    q: np.ndarray
    valid: np.ndarray
    wrist_radius: np.ndarray
    planar_distance: np.ndarray


def make_out(n: int) -> IKOut:
    """Empty result buffers for n poses."""
    return IKOut(
        np.full((n, 8, 6), np.nan), np.zeros((n, 8), dtype=np.bool_),
        np.full((n, 8, 6), np.nan), np.zeros((n, 8), dtype=np.bool_),
        np.full(n, np.nan), np.full((n, 4), np.nan),
    )


# ------------------------------------------------------------------ small algebra
@numba.njit(**JIT)
def _mul4(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """out = A @ B for (4, 4) rigid transforms, last row [0, 0, 0, 1] (out must not alias)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
        out[i, 3] = A[i, 0] * B[0, 3] + A[i, 1] * B[1, 3] + A[i, 2] * B[2, 3] + A[i, 3]
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@numba.njit(**JIT)
def _dh_inv(theta: float, d: float, a: float, alpha: float, out: np.ndarray) -> None:
    """Inverse of the standard DH link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    if abs(ca) < 1e-15:
        ca = 0.0
    # rotation transposed; translation -(a, d sin alpha, d cos alpha)
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = ct, st, 0.0, -a
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = -st * ca, ct * ca, sa, -d * math.sin(alpha)
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = st * sa, -ct * sa, ca, -d * math.cos(alpha)
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@numba.njit(**JIT)
def _wrap(x: float) -> float:
    """Angle wrapped into [-pi, pi) (Python float modulo, as urrrt.transforms.wrap_angle)."""
    return (x + math.pi) % _TWO_PI - math.pi


@numba.njit(**JIT)
def _store(c: tuple, F: np.ndarray) -> None:
    """Write the 3x4 rigid transform c (12 floats, row-major) into the (4, 4) F."""
    for r in range(3):
        for k in range(4):
            F[r, k] = c[4 * r + k]
    F[3, 0], F[3, 1], F[3, 2], F[3, 3] = 0.0, 0.0, 0.0, 1.0


@numba.njit(**JIT)
def _times(c: tuple, P: np.ndarray) -> tuple:
    """(3x4 c as 12 floats) @ (4, 4) rigid P, as 12 floats."""
    return (
        c[0] * P[0, 0] + c[1] * P[1, 0] + c[2] * P[2, 0],
        c[0] * P[0, 1] + c[1] * P[1, 1] + c[2] * P[2, 1],
        c[0] * P[0, 2] + c[1] * P[1, 2] + c[2] * P[2, 2],
        c[0] * P[0, 3] + c[1] * P[1, 3] + c[2] * P[2, 3] + c[3],
        c[4] * P[0, 0] + c[5] * P[1, 0] + c[6] * P[2, 0],
        c[4] * P[0, 1] + c[5] * P[1, 1] + c[6] * P[2, 1],
        c[4] * P[0, 2] + c[5] * P[1, 2] + c[6] * P[2, 2],
        c[4] * P[0, 3] + c[5] * P[1, 3] + c[6] * P[2, 3] + c[7],
        c[8] * P[0, 0] + c[9] * P[1, 0] + c[10] * P[2, 0],
        c[8] * P[0, 1] + c[9] * P[1, 1] + c[10] * P[2, 1],
        c[8] * P[0, 2] + c[9] * P[1, 2] + c[10] * P[2, 2],
        c[8] * P[0, 3] + c[9] * P[1, 3] + c[10] * P[2, 3] + c[11],
    )


@numba.njit(**JIT)
def _turn(c: tuple, x: float, y: float, z: float, angle: float) -> tuple:
    """(3x4 c as 12 floats) @ rotation by angle (rad) about the unit axis (x, y, z)."""
    co, si = math.cos(angle), math.sin(angle)
    v = 1.0 - co  # Rodrigues
    r00, r01, r02 = co + x * x * v, x * y * v - z * si, x * z * v + y * si
    r10, r11, r12 = y * x * v + z * si, co + y * y * v, y * z * v - x * si
    r20, r21, r22 = z * x * v - y * si, z * y * v + x * si, co + z * z * v
    return (
        c[0] * r00 + c[1] * r10 + c[2] * r20, c[0] * r01 + c[1] * r11 + c[2] * r21,
        c[0] * r02 + c[1] * r12 + c[2] * r22, c[3],
        c[4] * r00 + c[5] * r10 + c[6] * r20, c[4] * r01 + c[5] * r11 + c[6] * r21,
        c[4] * r02 + c[5] * r12 + c[6] * r22, c[7],
        c[8] * r00 + c[9] * r10 + c[10] * r20, c[8] * r01 + c[9] * r11 + c[10] * r21,
        c[8] * r02 + c[9] * r12 + c[10] * r22, c[11],
    )


@numba.njit(**JIT)
def chain_fk(pack: IKPack, q: np.ndarray, frames: np.ndarray) -> None:
    """URDF FK: frames[i] = T_root_joint{i+1} (i < 6), frames[6] = T_root_tool0, m.

    frames is (7, 4, 4).  Pinocchio's recursion ``oMi = oM(parent) * jointPlacement *
    exp(axis q_i)`` with the running transform held in registers.
    """
    c = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    for i in range(6):
        c = _turn(_times(c, pack.placements[i]), pack.axes[i, 0], pack.axes[i, 1],
                  pack.axes[i, 2], q[i])
        _store(c, frames[i])
    _store(_times(c, pack.placements[6]), frames[6])


@numba.njit(**JIT)
def _pose_error(A: np.ndarray, B: np.ndarray) -> float:
    """max(position error m, rotation error rad) of two (4, 4) poses.

    The rotation angle is 2 asin(||R_a - R_b||_F / (2 sqrt 2)): exact for small angles.
    """
    dp = 0.0
    for i in range(3):
        dp += (A[i, 3] - B[i, 3]) ** 2
    sr = 0.0
    for i in range(3):
        for j in range(3):
            sr += (A[i, j] - B[i, j]) ** 2
    s = math.sqrt(sr) / (2.0 * math.sqrt(2.0))
    return max(math.sqrt(dp), 2.0 * math.asin(min(1.0, s)))


@numba.njit(**JIT)
def _rt_dot(M: np.ndarray, T: np.ndarray, i: int, j: int) -> float:
    """(R_M^T R_T)[i, j] for (4, 4) poses M, T."""
    return M[0, i] * T[0, j] + M[1, i] * T[1, j] + M[2, i] * T[2, j]


@numba.njit(**JIT)
def _local_error(M: np.ndarray, target: np.ndarray, twist: np.ndarray) -> None:
    """twist (6,) = log6(inv(M) target) in M's frame, linear first (small errors).

    The rotation part is the exact log3; the linear part uses V^-1 = I - [w]/2, exact to
    O(|w|^2 |t|), which is below 1e-20 for the errors (< 1e-6) this is used on.
    """
    dx, dy, dz = target[0, 3] - M[0, 3], target[1, 3] - M[1, 3], target[2, 3] - M[2, 3]
    t0 = M[0, 0] * dx + M[1, 0] * dy + M[2, 0] * dz
    t1 = M[0, 1] * dx + M[1, 1] * dy + M[2, 1] * dz
    t2 = M[0, 2] * dx + M[1, 2] * dy + M[2, 2] * dz
    vx = 0.5 * (_rt_dot(M, target, 2, 1) - _rt_dot(M, target, 1, 2))
    vy = 0.5 * (_rt_dot(M, target, 0, 2) - _rt_dot(M, target, 2, 0))
    vz = 0.5 * (_rt_dot(M, target, 1, 0) - _rt_dot(M, target, 0, 1))
    trace = _rt_dot(M, target, 0, 0) + _rt_dot(M, target, 1, 1) + _rt_dot(M, target, 2, 2)
    sin_th = math.sqrt(vx * vx + vy * vy + vz * vz)
    th = math.atan2(sin_th, 0.5 * (trace - 1.0))
    scale = th / sin_th if sin_th > 1e-300 else 1.0
    wx, wy, wz = scale * vx, scale * vy, scale * vz
    twist[0] = t0 - 0.5 * (wy * t2 - wz * t1)
    twist[1] = t1 - 0.5 * (wz * t0 - wx * t2)
    twist[2] = t2 - 0.5 * (wx * t1 - wy * t0)
    twist[3], twist[4], twist[5] = wx, wy, wz


@numba.njit(**JIT)
def _local_jacobian(pack: IKPack, frames: np.ndarray, J: np.ndarray) -> None:
    """(6, 6) Jacobian of tool0 in its own frame (pinocchio LOCAL, linear rows first)."""
    M = frames[6]
    for i in range(6):
        F = frames[i]
        ax, ay, az = pack.axes[i, 0], pack.axes[i, 1], pack.axes[i, 2]
        w0 = F[0, 0] * ax + F[0, 1] * ay + F[0, 2] * az
        w1 = F[1, 0] * ax + F[1, 1] * ay + F[1, 2] * az
        w2 = F[2, 0] * ax + F[2, 1] * ay + F[2, 2] * az
        dx, dy, dz = M[0, 3] - F[0, 3], M[1, 3] - F[1, 3], M[2, 3] - F[2, 3]
        v0, v1, v2 = w1 * dz - w2 * dy, w2 * dx - w0 * dz, w0 * dy - w1 * dx
        for r in range(3):
            J[r, i] = M[0, r] * v0 + M[1, r] * v1 + M[2, r] * v2
            J[3 + r, i] = M[0, r] * w0 + M[1, r] * w1 + M[2, r] * w2


@numba.njit(**JIT)
def _normal_step(J: np.ndarray, twist: np.ndarray, cols: int, dq: np.ndarray,
                 A: np.ndarray, b: np.ndarray) -> bool:
    """dq[:cols] = (J^T J)^-1 J^T twist over the first cols columns (Cholesky).

    False when J^T J is not positive definite (the step is not taken).  A (6, 6) and
    b (6,) are scratch.
    """
    for i in range(cols):
        acc = 0.0
        for r in range(6):
            acc += J[r, i] * twist[r]
        b[i] = acc
        for j in range(i + 1):
            acc = 0.0
            for r in range(6):
                acc += J[r, i] * J[r, j]
            A[i, j] = acc  # the lower triangle is all Cholesky reads
    for j in range(cols):  # A = L L^T, L stored in the lower triangle of A
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        A[j, j] = math.sqrt(s)
        for i in range(j + 1, cols):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / A[j, j]
    for i in range(cols):  # L y = b
        s = b[i]
        for k in range(i):
            s -= A[i, k] * dq[k]
        dq[i] = s / A[i, i]
    for i in range(cols - 1, -1, -1):  # L^T x = y
        s = dq[i]
        for k in range(i + 1, cols):
            s -= A[k, i] * dq[k]
        dq[i] = s / A[i, i]
    return True


@numba.njit(**JIT)
def _polish(pack: IKPack, q: np.ndarray, target: np.ndarray, keep_last: bool,
            frames: np.ndarray, J: np.ndarray, A: np.ndarray, vec: np.ndarray) -> float:
    """Gauss-Newton steps on the URDF chain from q (6,) rad toward target, in place.

    frames must hold the FK of q on entry (:func:`chain_fk`).  Returns the pose error of
    the final q; frames then hold its FK.  With keep_last joint 6
    is not moved (the least-squares step uses joints 1-5).  J, A (6, 6) and vec (4, 6)
    are scratch.
    """
    cols = 5 if keep_last else 6
    twist, dq, b = vec[0], vec[1], vec[2]
    for step in range(POLISH_STEPS + 1):
        if step > 0:
            chain_fk(pack, q, frames)
        _local_error(frames[6], target, twist)
        largest = 0.0
        for r in range(6):
            largest = max(largest, abs(twist[r]))
        if step == POLISH_STEPS or largest < POLISH_FROM:
            break
        _local_jacobian(pack, frames, J)
        if not _normal_step(J, twist, cols, dq, A, b):
            break
        for i in range(cols):
            q[i] += dq[i]
    return _pose_error(frames[6], target)


# ------------------------------------------------------------------ the solver
@numba.njit(**JIT)
def pose_defects(T: np.ndarray, rotation_tol: float, ortho: np.ndarray) -> int:
    """Screen (N, 4, 4) poses: ortho[i] = max |R^T R - I| of pose i.

    Returns the index of the first pose that is not finite, whose last row is off
    [0, 0, 0, 1] by more than rotation_tol, or whose rotation is off SO(3) by more than
    rotation_tol or has det < 0; -1 when every pose passes.
    """
    for p in range(T.shape[0]):
        M = T[p]
        for r in range(4):
            for c in range(4):
                if not math.isfinite(M[r, c]):
                    return p
        if (abs(M[3, 0]) > rotation_tol or abs(M[3, 1]) > rotation_tol
                or abs(M[3, 2]) > rotation_tol or abs(M[3, 3] - 1.0) > rotation_tol):
            return p
        worst = 0.0
        for i in range(3):
            for j in range(3):
                dot = M[0, i] * M[0, j] + M[1, i] * M[1, j] + M[2, i] * M[2, j]
                worst = max(worst, abs(dot - (1.0 if i == j else 0.0)))
        ortho[p] = worst
        det = (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
               - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
               + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))
        if worst > rotation_tol or det < 0.0:
            return p
    return -1


@numba.njit(**JIT)
def _candidates(pack: IKPack, M: np.ndarray, theta_ref: np.ndarray, theta: np.ndarray,
                exists: np.ndarray, planar: np.ndarray, mats: np.ndarray) -> float:
    """Closed-form branches of a DH-frame target M = T_dh0_dh6 (Hawkins 2013).

    Fills theta (8, 6) DH angles, rad, exists (8,) and planar (4,) m; returns the
    wrist-centre distance from the base axis, m.  mats (>= 6, 4, 4) is scratch.
    """
    d1, a2, a3, d4, d5, d6 = pack.dh[0], pack.dh[1], pack.dh[2], pack.dh[3], pack.dh[4], pack.dh[5]
    for k in range(8):
        exists[k] = False
    for k in range(4):
        planar[k] = np.nan
    px, py = M[0, 3] - d6 * M[0, 2], M[1, 3] - d6 * M[1, 2]  # wrist centre p05
    r = math.hypot(px, py)
    if r < abs(d4) - SINGULAR_TOL:
        return r
    if r < SINGULAR_TOL:  # d4 = 0 and p05 on the base axis: theta1 free, keep the reference
        t1a, t1b = theta_ref[0], theta_ref[0] + math.pi
    else:
        phi = math.atan2(py, px)
        ratio = d4 / r
        if abs(ratio) > 1.0 - SNAP:  # shoulder singular: one branch (merged later)
            ratio = math.copysign(1.0, ratio)
        alpha = math.asin(ratio)
        t1a, t1b = phi + alpha, phi + math.pi - alpha
    A1, A6, A5, X, Y, T14 = mats[0], mats[1], mats[2], mats[3], mats[4], mats[5]
    for i1 in range(2):
        th1 = t1a if i1 == 0 else t1b
        s1, c1 = math.sin(th1), math.cos(th1)
        # z1 = (s1, -c1, 0) in frame 0, seen from frame 6: (s5 c6, -s5 s6, c5)
        w0 = s1 * M[0, 0] - c1 * M[1, 0]
        w1 = s1 * M[0, 1] - c1 * M[1, 1]
        w2 = s1 * M[0, 2] - c1 * M[1, 2]
        s5_abs = math.hypot(w0, w1)
        _dh_inv(th1, d1, 0.0, _ALPHA[0], A1)
        _mul4(A1, M, X)
        for i5 in range(2):
            s5 = s5_abs if i5 == 0 else -s5_abs
            singular = abs(s5) < SINGULAR_TOL
            if singular:
                s5 = 0.0
            th5 = math.atan2(s5, w2)
            sign5 = 0.0 if s5 == 0.0 else math.copysign(1.0, s5)
            th6 = theta_ref[5] if singular else math.atan2(-w1 * sign5, w0 * sign5)
            # planar 2R problem in frame 1: T14 = inv(A1) T06 inv(A6) inv(A5)
            _dh_inv(th6, d6, 0.0, _ALPHA[5], A6)
            _dh_inv(th5, d5, 0.0, _ALPHA[4], A5)
            _mul4(X, A6, Y)
            _mul4(Y, A5, T14)
            x, y = T14[0, 3], T14[1, 3]
            th234 = math.atan2(T14[1, 0], T14[0, 0])
            dist2 = x * x + y * y
            planar[2 * i1 + i5] = math.sqrt(dist2)
            D = (dist2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if not abs(D) <= 1.0 + SNAP:
                continue
            if abs(D) > 1.0 - SNAP:  # elbow singular: merged later
                D = math.copysign(1.0, D)
            s3_abs = math.sqrt(1.0 - D * D)
            for i3 in range(2):
                s3 = s3_abs if i3 == 0 else -s3_abs
                th3 = math.atan2(s3, D)
                th2 = math.atan2(y, x) - math.atan2(a3 * s3, a2 + a3 * D)
                k = 4 * i1 + 2 * i5 + i3
                theta[k, 0], theta[k, 1], theta[k, 2] = th1, th2, th3
                theta[k, 3], theta[k, 4], theta[k, 5] = th234 - th2 - th3, th5, th6
                exists[k] = True
    return r


@numba.njit(**JIT)
def _into_limits(pack: IKPack, q_raw: np.ndarray, q: np.ndarray) -> bool:
    """q = the representative of q_raw (6,) inside the limits nearest to [-pi, pi); False
    (q untouched) when some joint has no representative inside them."""
    for j in range(6):
        n_lo = math.ceil((pack.q_lower[j] - LIMIT_SLACK - q_raw[j]) / _TWO_PI)
        n_hi = math.floor((pack.q_upper[j] + LIMIT_SLACK - q_raw[j]) / _TWO_PI)
        if n_lo > n_hi:
            return False
    for j in range(6):
        n_lo = math.ceil((pack.q_lower[j] - LIMIT_SLACK - q_raw[j]) / _TWO_PI)
        n_hi = math.floor((pack.q_upper[j] + LIMIT_SLACK - q_raw[j]) / _TWO_PI)
        v = q_raw[j] + _TWO_PI * min(max(0.0, n_lo), n_hi)
        q[j] = min(max(v, pack.q_lower[j]), pack.q_upper[j])
    return True


@numba.njit(**JIT)
def solve_batch(pack: IKPack, T_root_tool0: np.ndarray, q_ref: np.ndarray, out: IKOut) -> None:
    """Solve N poses.

    Args:
        pack: the arm.
        T_root_tool0: (N, 4, 4) valid rigid targets (rotation in SO(3)), root frame, m.
        q_ref: (1, 6) or (N, 6) rad, used at singular poses only (joint 6 at a wrist
            singularity, joint 1 on the base axis of an arm with d4 = 0).
        out: fresh buffers from :func:`make_out` (N rows: NaN and False); the kernel
            writes the slots that hold a solution and the per-pose diagnostics.
    """
    n = T_root_tool0.shape[0]
    M, tmp = np.empty((4, 4)), np.empty((4, 4))
    theta = np.empty((8, 6))
    exists = np.zeros(8, dtype=np.bool_)
    good = np.zeros(8, dtype=np.bool_)
    theta_ref = np.empty(6)
    frames = np.empty((7, 4, 4))
    qs = np.empty((8, 6))
    mats = np.empty((6, 4, 4))
    J, A = np.empty((6, 6)), np.empty((6, 6))
    vec = np.empty((4, 6))
    for p in range(n):
        target = T_root_tool0[p]
        ref = q_ref[0] if q_ref.shape[0] == 1 else q_ref[p]
        for j in range(6):
            theta_ref[j] = pack.joint_sign[j] * ref[j] + pack.joint_offset[j]
        _mul4(pack.T_dh0_root, target, tmp)
        _mul4(tmp, pack.T_tool0_dh6, M)
        out.wrist_radius[p] = _candidates(pack, M, theta_ref, theta, exists, out.planar_distance[p],
                                          mats)
        for k in range(8):
            good[k] = False
            if not exists[k]:
                continue
            qk = qs[k]
            for j in range(6):
                qk[j] = _wrap(pack.joint_sign[j] * (theta[k, j] - pack.joint_offset[j]))
            chain_fk(pack, qk, frames)
            err = _pose_error(frames[6], target)
            if POLISH_FROM < err < POLISH_UPTO:
                # at a wrist singularity joint 6 stays where the solver put it (q_ref[5])
                q_pol = vec[3]
                for j in range(6):
                    q_pol[j] = qk[j]
                err_pol = _polish(pack, q_pol, target, abs(math.sin(theta[k, 4])) < SINGULAR_TOL,
                                  frames, J, A, vec)
                if err_pol < err:
                    for j in range(6):
                        qk[j] = q_pol[j]
                    err = err_pol
            good[k] = err <= FK_TOL
        for k in range(8):  # drop a solution equal (mod 2 pi) to an earlier verified one
            if not good[k]:
                continue
            dup = False
            for i in range(k):
                if good[i]:
                    dup = True
                    for j in range(6):
                        if not abs(_wrap(qs[k, j] - qs[i, j])) < DEDUP_TOL:
                            dup = False
                            break
                    if dup:
                        break
            if dup:
                continue
            for j in range(6):
                out.q_raw[p, k, j] = qs[k, j]
            out.solved[p, k] = True
            out.valid[p, k] = _into_limits(pack, qs[k], out.q[p, k])
