"""GJK on the robot's convex hulls: support functions, simplex, a certified lower bound.

Only *lower* bounds of the hull distance leave this module: every GJK iteration's
support point yields a separating-plane bound, whatever the simplex does numerically.
Lengths are m.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.geometry import to_world
from urrrt.collision.kernels.layout import JIT, PAIR_SELF

#: GJK stops when its lower bound is within this of the upper bound, m.
GJK_TOL = 1e-3


@numba.njit(**JIT)
def hull_support(R, t, hulls, g, d, out, warm):
    """Support point (world, into out (3,)) of geometry g's hull in direction d (3,), the
    hull placed at pose (R, t); returns its vertex index in ``hulls.v``.

    Hill climbing on the hull's vertex graph from vertex ``warm`` (the start vertex if
    ``warm`` is not one of g's): on a convex polytope a vertex no neighbour improves on
    is the global maximum (as in the simplex method).
    """
    verts, nb_ptr, nb_idx = hulls.v, hulls.nb_ptr, hulls.nb_idx
    start, count = hulls.geom_start[g], hulls.geom_count[g]
    a0 = R[0, 0] * d[0] + R[1, 0] * d[1] + R[2, 0] * d[2]
    a1 = R[0, 1] * d[0] + R[1, 1] * d[1] + R[2, 1] * d[2]
    a2 = R[0, 2] * d[0] + R[1, 2] * d[1] + R[2, 2] * d[2]
    ib = warm if start <= warm < start + count else start
    best = a0 * verts[ib, 0] + a1 * verts[ib, 1] + a2 * verts[ib, 2]
    moved = True
    while moved:
        moved = False
        for e in range(nb_ptr[ib], nb_ptr[ib + 1]):
            i = nb_idx[e]
            x = a0 * verts[i, 0] + a1 * verts[i, 1] + a2 * verts[i, 2]
            if x > best:
                best = x
                ib = i
                moved = True
    to_world(R, t, verts[ib], out)
    return ib


@numba.njit(**JIT)
def box_support_point(d, c, R, half, out):
    """Support point of a box in direction d (3,)."""
    for r in range(3):
        out[r] = c[r]
    for k in range(3):
        sgn = 1.0 if (R[0, k] * d[0] + R[1, k] * d[1] + R[2, k] * d[2]) >= 0.0 else -1.0
        for r in range(3):
            out[r] += sgn * half[k] * R[r, k]


@numba.njit(**JIT)
def closest_on_simplex(W, n, lam, out, idx, D, G, rhs, mu, pt):
    """Closest point to the origin of conv(W[:n]) (n <= 4) into out (3,); sets lam (4,).

    idx, D, G, rhs, mu, pt are caller-owned scratch arrays (no allocation per call).

    Enumerates the faces that contain the newest point W[n-1] (the rest of the simplex
    was already reduced to its support set); the face whose affine minimiser has
    positive barycentric coordinates and the smallest norm is the answer.
    """
    best = 1e300
    for i in range(4):
        lam[i] = 0.0
    newest = 1 << (n - 1)
    for mask in range(1, 1 << n):
        if not mask & newest:
            continue  # GJK: the closest face always contains the newest support point
        m = 0
        for i in range(n):
            if mask & (1 << i):
                idx[m] = i
                m += 1
        i0 = idx[0]
        k = m - 1
        for c in range(k):
            for r in range(3):
                D[r, c] = W[idx[c + 1], r] - W[i0, r]
        for a in range(k):
            rhs[a] = -(D[0, a] * W[i0, 0] + D[1, a] * W[i0, 1] + D[2, a] * W[i0, 2])
            for b in range(k):
                G[a, b] = D[0, a] * D[0, b] + D[1, a] * D[1, b] + D[2, a] * D[2, b]
        if k == 1:
            det = G[0, 0]
            if det < 1e-18:
                continue
            mu[0] = rhs[0] / det
        elif k == 2:
            det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
            if det < 1e-24:
                continue
            mu[0] = (rhs[0] * G[1, 1] - G[0, 1] * rhs[1]) / det
            mu[1] = (G[0, 0] * rhs[1] - G[1, 0] * rhs[0]) / det
        elif k == 3:
            det = (
                G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
                - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
                + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0])
            )
            if det < 1e-30:
                continue
            for c in range(3):
                # Cramer: replace column c by rhs
                a00 = rhs[0] if c == 0 else G[0, 0]
                a10 = rhs[1] if c == 0 else G[1, 0]
                a20 = rhs[2] if c == 0 else G[2, 0]
                a01 = rhs[0] if c == 1 else G[0, 1]
                a11 = rhs[1] if c == 1 else G[1, 1]
                a21 = rhs[2] if c == 1 else G[2, 1]
                a02 = rhs[0] if c == 2 else G[0, 2]
                a12 = rhs[1] if c == 2 else G[1, 2]
                a22 = rhs[2] if c == 2 else G[2, 2]
                mu[c] = (
                    a00 * (a11 * a22 - a12 * a21)
                    - a01 * (a10 * a22 - a12 * a20)
                    + a02 * (a10 * a21 - a11 * a20)
                ) / det
        ok = True
        s_mu = 0.0
        for c in range(k):
            if mu[c] <= 0.0:
                ok = False
            s_mu += mu[c]
        if not ok or s_mu >= 1.0:
            continue
        for r in range(3):
            pt[r] = W[i0, r]
            for c in range(k):
                pt[r] += mu[c] * D[r, c]
        nn = pt[0] * pt[0] + pt[1] * pt[1] + pt[2] * pt[2]
        if nn < best:
            best = nn
            for r in range(3):
                out[r] = pt[r]
            for i in range(4):
                lam[i] = 0.0
            lam[i0] = 1.0 - s_mu
            for c in range(k):
                lam[idx[c + 1]] = mu[c]


@numba.njit(**JIT)
def simplex_add(W, n, w, lam, v, idx, D, G, rhs, mu, pt):
    """Add the support point w (3,) to the simplex W[:n], move v (3,) to the closest point
    of its hull to the origin, and keep only the points that support it; returns the new
    size (4: the origin is inside the simplex).  idx ... pt are as in
    :func:`closest_on_simplex`."""
    W[n] = w
    n += 1
    closest_on_simplex(W, n, lam, v, idx, D, G, rhs, mu, pt)
    m = 0
    for i in range(n):
        if lam[i] > 0.0:
            W[m] = W[i]
            m += 1
    return m


@numba.njit(**JIT)
def gjk_lower_bound(kind, gR, gt, a, b, hulls, obstacles, d0, tol, target):
    """A *lower* bound (m) of the distance from the hull of geometry a to, by ``kind``,
    the hull of geometry b (PAIR_SELF) or the box of rounded box b (PAIR_BOX, its
    rounding not included); geometries at the world poses gR (G, 3, 3), gt (G, 3).

    Starts from direction d0 (3,); stops within ``tol`` (m) of the upper bound or once
    the bound reaches ``target`` (m) (:func:`gjk_core`).  Returns <= 0 when the hulls
    may intersect.
    """
    Ra, ta = gR[a], gt[a]
    if kind == PAIR_SELF:
        return gjk_core(True, Ra, ta, gR[b], gt[b], ta, Ra, ta, hulls, a, b, d0, tol, target)
    return gjk_core(False, Ra, ta, Ra, ta, obstacles.box_c[b], obstacles.box_R[b],
                    obstacles.box_half[b], hulls, a, b, d0, tol, target)


@numba.njit(**JIT)
def gjk_core(self_pair, Ra, ta, Rb, tb, box_c, box_R, box_half, hulls, a, b, d0, tol, target):
    """A *lower* bound (m) of the distance from hull a of ``hulls`` at pose (Ra, ta) to
    hull b at (Rb, tb) (``self_pair``) or to the box (box_c, box_R, box_half) (else).

    ``hulls`` is a HullPack or anything with its fields (a PiecePack: hull a is piece
    a).  Starts from direction d0 (3,).  Each iteration's support point w in direction
    -v gives the separating-plane bound v.w / |v| <= distance, valid however the simplex
    update behaves numerically; the loop stops when it is within ``tol`` (m) of the
    upper bound |v|, or once the bound reaches ``target`` (m).  Returns <= 0 when the
    hulls may intersect.
    """
    v = d0.copy()
    nv = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if nv == 0.0:
        v[0] = 1.0
    W = np.empty((4, 3))
    lam = np.empty(4)
    n = 0
    lb = -1e300
    pa = np.empty(3)
    pb = np.empty(3)
    d = np.empty(3)
    w = np.empty(3)
    idx = np.empty(4, dtype=np.int64)
    D = np.empty((3, 3))
    G = np.empty((3, 3))
    rhs = np.empty(3)
    mu = np.empty(3)
    pt = np.empty(3)
    ia = hulls.geom_start[a]
    ib = hulls.geom_start[b] if self_pair else 0
    for _ in range(32):
        for r in range(3):
            d[r] = -v[r]
        ia = hull_support(Ra, ta, hulls, a, d, pa, ia)
        if self_pair:
            ib = hull_support(Rb, tb, hulls, b, v, pb, ib)
        else:
            box_support_point(v, box_c, box_R, box_half, pb)
        for r in range(3):
            w[r] = pa[r] - pb[r]
        nv = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        if nv < 1e-12:
            return -1.0  # the hulls touch or overlap: no positive bound
        bound = (v[0] * w[0] + v[1] * w[1] + v[2] * w[2]) / nv
        if bound > lb:
            lb = bound
        if nv - lb <= tol or lb >= target:
            break
        n = simplex_add(W, n, w, lam, v, idx, D, G, rhs, mu, pt)
        if n == 4:
            return -1.0  # origin inside the simplex: the hulls overlap
    return lb
