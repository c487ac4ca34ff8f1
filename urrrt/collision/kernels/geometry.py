"""Geometry of the kernels: forward kinematics of the packed chain, box distances.

All poses are world poses (the URDF root link); lengths m, angles rad.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.layout import JIT


@numba.njit(**JIT)
def rot_axis(axes, k, angle, R):
    """R (3, 3) = the rotation by angle (rad) about the unit axis axes[k] (3,)."""
    c = np.cos(angle)
    s = np.sin(angle)
    x, y, z = axes[k, 0], axes[k, 1], axes[k, 2]
    C = 1.0 - c
    R[0, 0] = c + x * x * C
    R[0, 1] = x * y * C - z * s
    R[0, 2] = x * z * C + y * s
    R[1, 0] = y * x * C + z * s
    R[1, 1] = c + y * y * C
    R[1, 2] = y * z * C - x * s
    R[2, 0] = z * x * C - y * s
    R[2, 1] = z * y * C + x * s
    R[2, 2] = c + z * z * C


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
    Rr = np.empty((3, 3))
    for i in range(nj):
        rot_axis(jaxis, i, q[i], Rr)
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
def to_world(R, t, v, k):
    """R v[k] + t: point v[k] (row k of v (N, 3)) of a frame with pose R (3, 3), t (3,) in
    the world, as a tuple (x, y, z).

    The point comes in as a row index and leaves as scalars: a row view or an output
    array would cost numba an atomic reference count on every call.
    """
    return (
        t[0] + R[0, 0] * v[k, 0] + R[0, 1] * v[k, 1] + R[0, 2] * v[k, 2],
        t[1] + R[1, 0] * v[k, 0] + R[1, 1] * v[k, 1] + R[1, 2] * v[k, 2],
        t[2] + R[2, 0] * v[k, 0] + R[2, 1] * v[k, 1] + R[2, 2] * v[k, 2],
    )


@numba.njit(**JIT)
def box_sdist(px, py, pz, c, R, half):
    """Signed distance (m) of the point (px, py, pz) to a box (centre c (3,), rotation R
    (3, 3), half extents (3,))."""
    d0 = px - c[0]
    d1 = py - c[1]
    d2 = pz - c[2]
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
def _off_box(loc, h):
    """Offset (m) of a local coordinate ``loc`` from the box's slab [-h, h]."""
    return loc - min(max(loc, -h), h)


@numba.njit(**JIT)
def box_closest_dir(px, py, pz, c, R, half):
    """Unit direction (x, y, z) from the box's closest point towards the point
    (px, py, pz) (the face normal if it is inside)."""
    l0 = R[0, 0] * (px - c[0]) + R[1, 0] * (py - c[1]) + R[2, 0] * (pz - c[2])
    l1 = R[0, 1] * (px - c[0]) + R[1, 1] * (py - c[1]) + R[2, 1] * (pz - c[2])
    l2 = R[0, 2] * (px - c[0]) + R[1, 2] * (py - c[1]) + R[2, 2] * (pz - c[2])
    f0 = _off_box(l0, half[0])
    f1 = _off_box(l1, half[1])
    f2 = _off_box(l2, half[2])
    if f0 == 0.0 and f1 == 0.0 and f2 == 0.0:  # inside: the face of least depth
        kbest = 0
        best = -1e300
        if abs(l0) - half[0] > best:
            best = abs(l0) - half[0]
        if abs(l1) - half[1] > best:
            best = abs(l1) - half[1]
            kbest = 1
        if abs(l2) - half[2] > best:
            kbest = 2
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        if kbest == 0:
            f0 = 1.0 if l0 >= 0 else -1.0
        elif kbest == 1:
            f1 = 1.0 if l1 >= 0 else -1.0
        else:
            f2 = 1.0 if l2 >= 0 else -1.0
    n = np.sqrt(f0 ** 2 + f1 ** 2 + f2 ** 2)
    return (
        (R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2) / n,
        (R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2) / n,
        (R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2) / n,
    )


@numba.njit(**JIT)
def min_proj(R, t, verts, start, count, u0, u1, u2):
    """min (m) over the vertices verts[start : start + count] (their frame at pose (R, t))
    of u . v in the world, for a unit direction u = (u0, u1, u2)."""
    # u . (R v + t) = (R^T u) . v + u . t
    a0 = R[0, 0] * u0 + R[1, 0] * u1 + R[2, 0] * u2
    a1 = R[0, 1] * u0 + R[1, 1] * u1 + R[2, 1] * u2
    a2 = R[0, 2] * u0 + R[1, 2] * u1 + R[2, 2] * u2
    best = 1e300
    for i in range(start, start + count):
        d = a0 * verts[i, 0] + a1 * verts[i, 1] + a2 * verts[i, 2]
        if d < best:
            best = d
    return best + u0 * t[0] + u1 * t[1] + u2 * t[2]
