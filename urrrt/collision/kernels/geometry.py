"""Geometry of the kernels: forward kinematics of the packed chain, box distances.

All poses are world poses (the URDF root link); lengths m, angles rad.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.layout import JIT


@numba.njit(**JIT)
def rot_axis(axis, angle):
    """(3, 3) rotation by angle (rad) about a unit axis (3,)."""
    c = np.cos(angle)
    s = np.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    C = 1.0 - c
    R = np.empty((3, 3))
    R[0, 0] = c + x * x * C
    R[0, 1] = x * y * C - z * s
    R[0, 2] = x * z * C + y * s
    R[1, 0] = y * x * C + z * s
    R[1, 1] = c + y * y * C
    R[1, 2] = y * z * C - x * s
    R[2, 0] = z * x * C - y * s
    R[2, 1] = z * y * C + x * s
    R[2, 2] = c + z * z * C
    return R


@numba.njit(**JIT)
def geom_poses(q, robot, gR, gt, ax, ap):
    """Fill gR (G, 3, 3), gt (G, 3) m: world pose of every geometry of ``robot``
    (:class:`~urrrt.collision.kernels.layout.RobotPack`) at q (J,) rad.

    Also fills ax (J, 3) / ap (J, 3) m: each joint axis direction and a point on it.
    """
    jR, jt, jaxis = robot.joint_R, robot.joint_t, robot.joint_axis
    g_joint, g_R, g_t = robot.geom_joint, robot.geom_R, robot.geom_t
    nj = jR.shape[0]
    oR = np.empty((nj + 1, 3, 3))
    ot = np.zeros((nj + 1, 3))
    for r in range(3):
        for c in range(3):
            oR[0, r, c] = 1.0 if r == c else 0.0
    A = np.empty((3, 3))
    for i in range(nj):
        Rr = rot_axis(jaxis[i], q[i])
        for r in range(3):
            ot[i + 1, r] = (
                ot[i, r] + oR[i, r, 0] * jt[i, 0] + oR[i, r, 1] * jt[i, 1] + oR[i, r, 2] * jt[i, 2]
            )
            for c in range(3):
                A[r, c] = (
                    oR[i, r, 0] * jR[i, 0, c]
                    + oR[i, r, 1] * jR[i, 1, c]
                    + oR[i, r, 2] * jR[i, 2, c]
                )
        for r in range(3):
            for c in range(3):
                oR[i + 1, r, c] = A[r, 0] * Rr[0, c] + A[r, 1] * Rr[1, c] + A[r, 2] * Rr[2, c]
    for k in range(nj):
        for r in range(3):
            ap[k, r] = ot[k + 1, r]
            ax[k, r] = (
                oR[k + 1, r, 0] * jaxis[k, 0]
                + oR[k + 1, r, 1] * jaxis[k, 1]
                + oR[k + 1, r, 2] * jaxis[k, 2]
            )
    for g in range(g_joint.shape[0]):
        j = g_joint[g]
        for r in range(3):
            gt[g, r] = (
                ot[j, r]
                + oR[j, r, 0] * g_t[g, 0]
                + oR[j, r, 1] * g_t[g, 1]
                + oR[j, r, 2] * g_t[g, 2]
            )
            for c in range(3):
                gR[g, r, c] = (
                    oR[j, r, 0] * g_R[g, 0, c]
                    + oR[j, r, 1] * g_R[g, 1, c]
                    + oR[j, r, 2] * g_R[g, 2, c]
                )


@numba.njit(**JIT)
def to_world(R, t, v, out):
    """out (3,) = R v + t: point v (3,) of a frame with pose (R, t) in the world."""
    for r in range(3):
        out[r] = t[r] + R[r, 0] * v[0] + R[r, 1] * v[1] + R[r, 2] * v[2]


@numba.njit(**JIT)
def box_sdist(p, c, R, half):
    """Signed distance (m) of point p (3,) to a box (centre c, rotation R, half extents)."""
    d0 = p[0] - c[0]
    d1 = p[1] - c[1]
    d2 = p[2] - c[2]
    out2 = 0.0
    inside = -1e300
    for k in range(3):
        loc = R[0, k] * d0 + R[1, k] * d1 + R[2, k] * d2
        e = abs(loc) - half[k]
        if e > 0.0:
            out2 += e * e
        if e > inside:
            inside = e
    if out2 > 0.0:
        return np.sqrt(out2)
    return inside


@numba.njit(**JIT)
def box_closest_dir(p, c, R, half, u):
    """Unit direction u (3,) from the box's closest point towards p (face normal if inside)."""
    loc = np.empty(3)
    for k in range(3):
        loc[k] = R[0, k] * (p[0] - c[0]) + R[1, k] * (p[1] - c[1]) + R[2, k] * (p[2] - c[2])
    diff = np.empty(3)
    outside = False
    for k in range(3):
        cl = min(max(loc[k], -half[k]), half[k])
        diff[k] = loc[k] - cl
        if diff[k] != 0.0:
            outside = True
    if not outside:
        kbest = 0
        best = -1e300
        for k in range(3):
            e = abs(loc[k]) - half[k]
            if e > best:
                best = e
                kbest = k
        diff[:] = 0.0
        diff[kbest] = 1.0 if loc[kbest] >= 0 else -1.0
    n = np.sqrt(diff[0] ** 2 + diff[1] ** 2 + diff[2] ** 2)
    for r in range(3):
        u[r] = (R[r, 0] * diff[0] + R[r, 1] * diff[1] + R[r, 2] * diff[2]) / n


@numba.njit(**JIT)
def min_proj(R, t, verts, start, count, u, best_v):
    """min (m) over the vertices verts[start : start + count] (their frame at pose (R, t))
    of u . v in the world, for a unit direction u (3,); that vertex (world) into best_v."""
    # u . (R v + t) = (R^T u) . v + u . t
    a0 = R[0, 0] * u[0] + R[1, 0] * u[1] + R[2, 0] * u[2]
    a1 = R[0, 1] * u[0] + R[1, 1] * u[1] + R[2, 1] * u[2]
    a2 = R[0, 2] * u[0] + R[1, 2] * u[1] + R[2, 2] * u[2]
    best = 1e300
    ib = start
    for i in range(start, start + count):
        d = a0 * verts[i, 0] + a1 * verts[i, 1] + a2 * verts[i, 2]
        if d < best:
            best = d
            ib = i
    to_world(R, t, verts[ib], best_v)
    return best + u[0] * t[0] + u[1] * t[1] + u[2] * t[2]
