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

# A GJK run keeps all its state in one scratch array (SX_ROWS, 4) float64 that it owns
# (or its caller does), read at these row offsets: numba counts references atomically
# on every array view (``W[i]``) and on every array handed to a call that is not
# inlined, and the simplex update runs a few times per GJK iteration.
#: Rows 0-3: the simplex points (columns 0-2) and their barycentric coordinate (SX_LAM).
SX_LAM = 3
#: Rows of the face's edge matrix D (3, 3), its Gram matrix G (3, 3), the right-hand
#: side and the solution of G mu = rhs, a candidate point, the closest point v, the
#: face's point indices (as floats, 4 columns) and a triangle's corners (3 rows).
SX_D = 4
SX_G = 7
SX_RHS = 10
SX_MU = 11
SX_PT = 12
SX_V = 13
SX_IDX = 14
SX_TRI = 15
#: Rows of a GJK scratch array.
SX_ROWS = 18


@numba.njit(**JIT)
def hull_support(R, t, hulls, g, d0, d1, d2, warm):
    """Support point of geometry g's hull in direction (d0, d1, d2), the hull placed at
    pose (R, t): (its vertex index in ``hulls.v``, world x, y, z).

    Hill climbing on the hull's vertex graph from vertex ``warm`` (the start vertex if
    ``warm`` is not one of g's): on a convex polytope a vertex no neighbour improves on
    is the global maximum (as in the simplex method).
    """
    verts, nb_ptr, nb_idx = hulls.v, hulls.nb_ptr, hulls.nb_idx
    start, count = hulls.geom_start[g], hulls.geom_count[g]
    a0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2
    a1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
    a2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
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
    x, y, z = to_world(R, t, verts, ib)
    return ib, x, y, z


@numba.njit(**JIT)
def box_support_point(d0, d1, d2, c, R, half):
    """Support point (x, y, z) of a box (centre c (3,), rotation R (3, 3), half extents
    (3,)) in direction (d0, d1, d2)."""
    x = c[0]
    y = c[1]
    z = c[2]
    for k in range(3):
        sgn = 1.0 if (R[0, k] * d0 + R[1, k] * d1 + R[2, k] * d2) >= 0.0 else -1.0
        x += sgn * half[k] * R[0, k]
        y += sgn * half[k] * R[1, k]
        z += sgn * half[k] * R[2, k]
    return x, y, z


@numba.njit(**JIT)
def closest_on_simplex(S, n):
    """Closest point to the origin of the hull of the simplex points S[:n] (n <= 4) of
    the GJK scratch S (see ``SX_ROWS``) into its row SX_V; sets their coordinates
    S[:4, SX_LAM].

    Enumerates the faces that contain the newest point S[n-1] (the rest of the simplex
    was already reduced to its support set); the face whose affine minimiser has
    positive barycentric coordinates and the smallest norm is the answer.
    """
    D, G, rhs, mu, pt, V, ix = SX_D, SX_G, SX_RHS, SX_MU, SX_PT, SX_V, SX_IDX
    best = 1e300
    for i in range(4):
        S[i, SX_LAM] = 0.0
    newest = 1 << (n - 1)
    for mask in range(1, 1 << n):
        if not mask & newest:
            continue  # GJK: the closest face always contains the newest support point
        m = 0
        for i in range(n):
            if mask & (1 << i):
                S[ix, m] = i
                m += 1
        i0 = int(S[ix, 0])
        k = m - 1
        for c in range(k):
            ic = int(S[ix, c + 1])
            for r in range(3):
                S[D + r, c] = S[ic, r] - S[i0, r]
        for a in range(k):
            S[rhs, a] = -(S[D, a] * S[i0, 0] + S[D + 1, a] * S[i0, 1] + S[D + 2, a] * S[i0, 2])
            for b in range(k):
                S[G + a, b] = (S[D, a] * S[D, b] + S[D + 1, a] * S[D + 1, b]
                               + S[D + 2, a] * S[D + 2, b])
        if k == 1:
            det = S[G, 0]
            if det < 1e-18:
                continue
            S[mu, 0] = S[rhs, 0] / det
        elif k == 2:
            det = S[G, 0] * S[G + 1, 1] - S[G, 1] * S[G + 1, 0]
            if det < 1e-24:
                continue
            S[mu, 0] = (S[rhs, 0] * S[G + 1, 1] - S[G, 1] * S[rhs, 1]) / det
            S[mu, 1] = (S[G, 0] * S[rhs, 1] - S[G + 1, 0] * S[rhs, 0]) / det
        elif k == 3:
            det = (
                S[G, 0] * (S[G + 1, 1] * S[G + 2, 2] - S[G + 1, 2] * S[G + 2, 1])
                - S[G, 1] * (S[G + 1, 0] * S[G + 2, 2] - S[G + 1, 2] * S[G + 2, 0])
                + S[G, 2] * (S[G + 1, 0] * S[G + 2, 1] - S[G + 1, 1] * S[G + 2, 0])
            )
            if det < 1e-30:
                continue
            for c in range(3):
                # Cramer: replace column c by rhs
                a00 = S[rhs, 0] if c == 0 else S[G, 0]
                a10 = S[rhs, 1] if c == 0 else S[G + 1, 0]
                a20 = S[rhs, 2] if c == 0 else S[G + 2, 0]
                a01 = S[rhs, 0] if c == 1 else S[G, 1]
                a11 = S[rhs, 1] if c == 1 else S[G + 1, 1]
                a21 = S[rhs, 2] if c == 1 else S[G + 2, 1]
                a02 = S[rhs, 0] if c == 2 else S[G, 2]
                a12 = S[rhs, 1] if c == 2 else S[G + 1, 2]
                a22 = S[rhs, 2] if c == 2 else S[G + 2, 2]
                S[mu, c] = (
                    a00 * (a11 * a22 - a12 * a21)
                    - a01 * (a10 * a22 - a12 * a20)
                    + a02 * (a10 * a21 - a11 * a20)
                ) / det
        ok = True
        s_mu = 0.0
        for c in range(k):
            if S[mu, c] <= 0.0:
                ok = False
            s_mu += S[mu, c]
        if not ok or s_mu >= 1.0:
            continue
        for r in range(3):
            S[pt, r] = S[i0, r]
            for c in range(k):
                S[pt, r] += S[mu, c] * S[D + r, c]
        nn = S[pt, 0] * S[pt, 0] + S[pt, 1] * S[pt, 1] + S[pt, 2] * S[pt, 2]
        if nn < best:
            best = nn
            for r in range(3):
                S[V, r] = S[pt, r]
            for i in range(4):
                S[i, SX_LAM] = 0.0
            S[i0, SX_LAM] = 1.0 - s_mu
            for c in range(k):
                S[int(S[ix, c + 1]), SX_LAM] = S[mu, c]


@numba.njit(**JIT)
def simplex_add(S, n, w0, w1, w2):
    """Add the support point (w0, w1, w2) to the simplex S[:n] of the GJK scratch S, move
    v (its row SX_V) to the closest point of its hull to the origin, and keep only the
    points that support it; returns the new size (4: the origin is inside the simplex)."""
    S[n, 0] = w0
    S[n, 1] = w1
    S[n, 2] = w2
    n += 1
    closest_on_simplex(S, n)
    m = 0
    for i in range(n):
        if S[i, SX_LAM] > 0.0:
            for r in range(3):
                S[m, r] = S[i, r]
            m += 1
    return m


@numba.njit(**JIT)
def gjk_lower_bound(kind, gR, gt, a, b, hulls, obstacles, d0, d1, d2, tol, target):
    """A *lower* bound (m) of the distance from the hull of geometry a to, by ``kind``,
    the hull of geometry b (PAIR_SELF) or the box of rounded box b (PAIR_BOX, its
    rounding not included); geometries at the world poses gR (G, 3, 3), gt (G, 3).

    Starts from direction (d0, d1, d2); stops within ``tol`` (m) of the upper bound or once
    the bound reaches ``target`` (m) (:func:`gjk_core`).  Returns <= 0 when the hulls
    may intersect.
    """
    Ra, ta = gR[a], gt[a]
    if kind == PAIR_SELF:
        return gjk_core(True, Ra, ta, gR[b], gt[b], ta, Ra, ta, hulls, a, b, d0, d1, d2, tol,
                        target)
    return gjk_core(False, Ra, ta, Ra, ta, obstacles.box_c[b], obstacles.box_R[b],
                    obstacles.box_half[b], hulls, a, b, d0, d1, d2, tol, target)


@numba.njit(**JIT)
def gjk_core(self_pair, Ra, ta, Rb, tb, box_c, box_R, box_half, hulls, a, b, d0, d1, d2, tol,
             target):
    """A *lower* bound (m) of the distance from hull a of ``hulls`` at pose (Ra, ta) to
    hull b at (Rb, tb) (``self_pair``) or to the box (box_c, box_R, box_half) (else).

    ``hulls`` is a HullPack or anything with its fields (a PiecePack: hull a is piece
    a).  Starts from direction (d0, d1, d2).  Each iteration's support point w in direction
    -v gives the separating-plane bound v.w / |v| <= distance, valid however the simplex
    update behaves numerically; the loop stops when it is within ``tol`` (m) of the
    upper bound |v|, or once the bound reaches ``target`` (m).  Returns <= 0 when the
    hulls may intersect.
    """
    S = np.empty((SX_ROWS, 4))
    V = SX_V
    S[V, 0] = d0
    S[V, 1] = d1
    S[V, 2] = d2
    nv = np.sqrt(S[V, 0] ** 2 + S[V, 1] ** 2 + S[V, 2] ** 2)
    if nv == 0.0:
        S[V, 0] = 1.0
    n = 0
    lb = -1e300
    ia = hulls.geom_start[a]
    ib = hulls.geom_start[b] if self_pair else 0
    for _ in range(32):
        ia, pa0, pa1, pa2 = hull_support(Ra, ta, hulls, a, -S[V, 0], -S[V, 1], -S[V, 2], ia)
        if self_pair:
            ib, pb0, pb1, pb2 = hull_support(Rb, tb, hulls, b, S[V, 0], S[V, 1], S[V, 2], ib)
        else:
            pb0, pb1, pb2 = box_support_point(S[V, 0], S[V, 1], S[V, 2], box_c, box_R,
                                              box_half)
        w0 = pa0 - pb0
        w1 = pa1 - pb1
        w2 = pa2 - pb2
        nv = np.sqrt(S[V, 0] ** 2 + S[V, 1] ** 2 + S[V, 2] ** 2)
        if nv < 1e-12:
            return -1.0  # the hulls touch or overlap: no positive bound
        bound = (S[V, 0] * w0 + S[V, 1] * w1 + S[V, 2] * w2) / nv
        if bound > lb:
            lb = bound
        if nv - lb <= tol or lb >= target:
            break
        n = simplex_add(S, n, w0, w1, w2)
        if n == 4:
            return -1.0  # origin inside the simplex: the hulls overlap
    return lb
