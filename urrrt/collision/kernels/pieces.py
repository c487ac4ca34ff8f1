"""The piece bound of a self pair: convex pieces of one link against those of the other.

Each robot mesh is packed as a few convex pieces that together contain all its
triangles (:mod:`urrrt.collision.pieces`), so

    min over piece pairs (P, Q) of  dist(P, Q)  <=  coal's mesh-mesh distance,

and every GJK lower bound of dist(P, Q) keeps the minimum a lower bound.  A piece pair
whose enclosing spheres are already at least as far apart as what is needed (the
caller's target, or the smallest bound found so far) is bounded by the spheres alone.
Lengths are m.
"""

from __future__ import annotations

import numba
import numpy as np

from urrrt.collision.kernels.geometry import to_world
from urrrt.collision.kernels.gjk import gjk_core
from urrrt.collision.kernels.layout import JIT_INLINE, PAIR_SELF

#: GJK tolerance of a piece pair, m: the links face each other a few mm apart, so the
#: hull bound's 1 mm would give away most of the clearance.
PIECE_GJK_TOL = 1e-4


@numba.njit(**JIT_INLINE)
def has_piece_bound(kind, a, b, piece_count):
    """True if a pair of this kind between geometries a and b is a self pair of two meshes
    that have convex pieces (``piece_count``: ``PiecePack.piece_count``)."""
    return kind == PAIR_SELF and piece_count[a] > 0 and piece_count[b] > 0


@numba.njit(**JIT_INLINE)
def piece_bound(i, p, model, ws, target):
    """Lower bound (m) of the distance of self pair p at node i (geometry poses set):
    the smallest piece-pair bound, each tightened only up to min(target, best so far)."""
    pieces, pairs = model.pieces, model.pairs
    a = pairs.a[p]
    b = pairs.b[p]
    Ra, ta = ws.geom_R[i, a], ws.geom_t[i, a]
    Rb, tb = ws.geom_R[i, b], ws.geom_t[i, b]
    fa, na = pieces.piece_first[a], pieces.piece_count[a]
    fb, nb = pieces.piece_first[b], pieces.piece_count[b]
    cb = np.empty((nb, 3))
    for k in range(nb):
        cb[k, 0], cb[k, 1], cb[k, 2] = to_world(Rb, tb, pieces.center, fb + k)
    best = 1e300
    for qa in range(fa, fa + na):
        ca0, ca1, ca2 = to_world(Ra, ta, pieces.center, qa)
        for k in range(nb):
            qb = fb + k
            u0 = ca0 - cb[k, 0]
            u1 = ca1 - cb[k, 1]
            u2 = ca2 - cb[k, 2]
            s = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            s -= pieces.radius[qa] + pieces.radius[qb]
            need = min(target, best)
            if s >= need:
                if s < best:
                    best = s
                continue
            d = gjk_core(True, Ra, ta, Rb, tb, ta, Ra, ta, pieces, qa, qb, u0, u1, u2,
                         PIECE_GJK_TOL, need)
            if s > d:
                d = s
            if d < best:
                best = d
    return best
