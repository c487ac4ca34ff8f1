"""The shortcut's loop in compiled code, on the certified edge check.

:func:`shortcut_run` runs :func:`urrrt.planning.shortcut.shortcut`'s pruning, seeded random
shortcutting and second pruning with every new segment certified by
:func:`~urrrt.collision.kernels.certify.certify_motion`, the same kernel and the same
verdicts as :meth:`MotionChecker.check_motion`.  Python stays at the boundary
(:mod:`urrrt.planning.shortcut`): the kernel returns, with its whole state kept in a
:class:`ShortcutWork`, when

* a segment needs coal (``SHORTCUT_PENDING``): the caller finishes ``edge[0] -> edge[1]``
  with the checker (:meth:`MotionChecker.finish_motion`) and calls again with its verdict;
* it has certified ``budget`` segments (``SHORTCUT_YIELD``): the caller checks its clock;
* the path is done (``SHORTCUT_DONE``): ``path[:state[SC_N]]``.

Every step is a function of the state: the segment a step asks about is computed again
from it when the caller resumes with a verdict, so a call can stop at any check.
Verdicts are remembered within one run (``memo_q``, ``memo_v``): the checker is
deterministic, so a segment asked twice is answered from the table, exactly.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from urrrt.collision.kernels.certify import certify_motion
from urrrt.collision.kernels.layout import FREE, JIT, JIT_INLINE, UNDECIDED

# ------------------------------------------------------------ results of a call
#: The path is done: ``path[:state[SC_N]]``.
SHORTCUT_DONE = 0
#: The segment ``edge[0] -> edge[1]`` needs coal; call again with its verdict.
SHORTCUT_PENDING = 1
#: ``budget`` segments were certified; call again (verdict -1).
SHORTCUT_YIELD = 2

# ---------------------------------------------- slots of ShortcutWork.state (int64)
#: What the loop does: SP_PRUNE, SP_RANDOM, SP_PRUNE2 or SP_DONE.
SC_PHASE = 0
#: Waypoints in ``path``.
SC_N = 1
#: Pruning: the kept waypoint the jump starts from.  Random phase: the attempt.
SC_I = 2
#: Pruning: the farthest index known reachable from waypoint SC_I.
SC_LO = 3
#: Pruning: the nearest index known blocked from waypoint SC_I (SC_N: none yet).
SC_HI = 4
#: Pruning: waypoints kept so far (``keep[:SC_NKEEP]``).
SC_NKEEP = 5
#: 1 once a random shortcut changed the path.
SC_CHANGED = 6
#: Segments certified (memo hits not counted).
SC_CHECKS = 7
#: Segments handed to the caller for coal (counter).
SC_PENDING = 8
#: Entries in the verdict memo.
SC_MEMO = 9
N_SC_STATE = 10

#: Values of ``state[SC_PHASE]``.
SP_PRUNE = 0
SP_RANDOM = 1
SP_PRUNE2 = 2
SP_DONE = 3


class ShortcutParams(NamedTuple):
    """Settings of one run (see :class:`urrrt.planning.shortcut.ShortcutSettings`).

    Attributes:
        min_step: the checker's min_step, rad.
        refine_gap: the checker's refine_gap, m.
        min_saving: a random shortcut is checked only if it is at least this fraction
            shorter than the stretch of path it replaces.
        scan: pruning tries the ``scan`` farthest waypoints one by one (nearest last)
            before it bisects on the rest.
        prune: prune before and after the random shortcuts.
    """

    min_step: float
    refine_gap: float
    min_saving: float
    scan: int
    prune: bool


class ShortcutWork(NamedTuple):
    """The resumable state of one run (private to it).

    Attributes:
        path: (C, J) rad, the path (rows ``[:state[SC_N]]``); C >= N + attempts + 1, as
            an accepted shortcut adds at most one waypoint.
        spare: (C, J) rad, scratch for the rebuilt path.
        keep: (C,) int64, the waypoints the pruning in progress keeps.
        draws: (A, 2) uniform floats in [0, 1): attempt k's two points, as fractions of
            the path's length.
        memo_q: (M, 2 J) rad, segments certified (from, to).
        memo_v: (M,) int64, their verdicts (1 free, 0 blocked).
        edge: (2, J) rad, the segment being checked (from, to).
        state: (N_SC_STATE,) int64, slots ``SC_*``.
    """

    path: np.ndarray
    spare: np.ndarray
    keep: np.ndarray
    draws: np.ndarray
    memo_q: np.ndarray
    memo_v: np.ndarray
    edge: np.ndarray
    state: np.ndarray


# ------------------------------------------------------------------- helpers
@numba.njit(**JIT_INLINE)
def _memo_find(w):
    """The remembered verdict on edge (1 or 0), or -1."""
    dim = w.edge.shape[1]
    for m in range(w.state[SC_MEMO]):
        same = True
        for k in range(dim):
            if w.memo_q[m, k] != w.edge[0, k] or w.memo_q[m, dim + k] != w.edge[1, k]:
                same = False
                break
        if same:
            return w.memo_v[m]
    return -1


@numba.njit(**JIT_INLINE)
def _memo_add(w, v):
    """Remember verdict v on edge (while the table has room)."""
    m = w.state[SC_MEMO]
    if m < w.memo_v.shape[0]:
        dim = w.edge.shape[1]
        for k in range(dim):
            w.memo_q[m, k] = w.edge[0, k]
            w.memo_q[m, dim + k] = w.edge[1, k]
        w.memo_v[m] = v
        w.state[SC_MEMO] = m + 1


@numba.njit(**JIT_INLINE)
def _start_prune(st, phase):
    st[SC_PHASE] = phase
    st[SC_I] = 0
    st[SC_LO] = 1
    st[SC_HI] = st[SC_N]
    st[SC_NKEEP] = 1


@numba.njit(**JIT_INLINE)
def _seg_len(path, i):
    d2 = 0.0
    for k in range(path.shape[1]):
        e = path[i + 1, k] - path[i, k]
        d2 += e * e
    return np.sqrt(d2)


@numba.njit(**JIT_INLINE)
def _locate(path, n, s):
    """(segment index, cumulative length at its start) of arc length s on path[:n]: the
    last i with cum[i] <= s, at most n - 2 (numpy's ``searchsorted(cum, s, 'right') - 1``)."""
    cum = 0.0
    for i in range(n - 1):
        nxt = cum + _seg_len(path, i)
        if nxt > s or i == n - 2:
            return i, cum
        cum = nxt
    return n - 2, cum


@numba.njit(**JIT_INLINE)
def _point_on(out, path, i, s, cum):
    """out = the point at arc length s on segment i (which starts at arc length cum)."""
    seg = _seg_len(path, i)
    f = (s - cum) / seg if seg > 0.0 else 0.0
    for k in range(path.shape[1]):
        out[k] = path[i, k] + (path[i + 1, k] - path[i, k]) * f


@numba.njit(**JIT_INLINE)
def _random_candidate(w, pr):
    """Attempt ``state[SC_I]``'s segment into edge; returns (i, j) of the path segments
    its ends lie on, or (-1, -1) when the attempt checks nothing."""
    path, st, n = w.path, w.state, w.state[SC_N]
    total = 0.0
    for i in range(n - 1):
        total += _seg_len(path, i)
    if not total > 0.0:
        return -1, -1
    k = st[SC_I]
    u1, u2 = w.draws[k, 0], w.draws[k, 1]
    s1 = total * min(u1, u2)
    s2 = total * max(u1, u2)
    i, cum_i = _locate(path, n, s1)
    j, cum_j = _locate(path, n, s2)
    if i == j:
        return -1, -1
    _point_on(w.edge[0], path, i, s1, cum_i)
    _point_on(w.edge[1], path, j, s2, cum_j)
    d2 = 0.0
    for k in range(path.shape[1]):
        e = w.edge[1, k] - w.edge[0, k]
        d2 += e * e
    if np.sqrt(d2) >= (s2 - s1) * (1.0 - pr.min_saving) - 1e-12:
        return -1, -1
    return i, j


@numba.njit(**JIT_INLINE)
def _spliced_row(w, r, i, j):
    """Row r of path[:i+1], edge[0], edge[1], path[j+1:]."""
    if r <= i:
        return w.path[r]
    if r == i + 1:
        return w.edge[0]
    if r == i + 2:
        return w.edge[1]
    return w.path[r + j - i - 2]


@numba.njit(**JIT_INLINE)
def _splice(w, i, j):
    """path = path[:i+1], edge[0], edge[1], path[j+1:], less each row within 1e-12 rad
    of the row before it in that sequence."""
    path, spare, st = w.path, w.spare, w.state
    dim = path.shape[1]
    m = 0
    for r in range(st[SC_N] + 2 - (j - i)):
        row = _spliced_row(w, r, i, j)
        if r > 0:
            prev = _spliced_row(w, r - 1, i, j)
            d2 = 0.0
            for k in range(dim):
                e = row[k] - prev[k]
                d2 += e * e
            if not np.sqrt(d2) > 1e-12:
                continue
        spare[m] = row
        m += 1
    path[:m] = spare[:m]
    st[SC_N] = m


# ------------------------------------------------------------------ the loop
@numba.njit(**JIT)
def shortcut_run(cargs, work, params, verdict, budget):
    """Run (or resume) the shortcut; returns one of the ``SHORTCUT_*`` results.

    Args:
        cargs: ``pack_args(model, ws)`` of the checker, as :func:`certify_motion` takes it.
        work: ``tuple(ShortcutWork)``: the path and the resumable state.
        params: ``tuple(ShortcutParams)``.
        verdict: the caller's verdict on the pending segment (1 free, 0 blocked) after
            SHORTCUT_PENDING; -1 otherwise.
        budget: the most segments to certify before returning SHORTCUT_YIELD.
    """
    w = ShortcutWork(*work)
    pr = ShortcutParams(*params)
    st, path, keep, edge = w.state, w.path, w.keep, w.edge
    n_draws = w.draws.shape[0]
    checks = 0
    while True:
        phase = st[SC_PHASE]
        n = st[SC_N]
        i = -1
        j = -1
        if phase == SP_DONE:
            return SHORTCUT_DONE
        if phase == SP_RANDOM:
            if st[SC_I] >= n_draws or n < 3:
                if pr.prune and st[SC_CHANGED] == 1:
                    _start_prune(st, SP_PRUNE2)
                else:
                    st[SC_PHASE] = SP_DONE
                continue
            i, j = _random_candidate(w, pr)
            if i < 0:
                st[SC_I] += 1
                continue
        else:  # SP_PRUNE, SP_PRUNE2
            a = st[SC_I]
            if a >= n - 1:
                for r in range(st[SC_NKEEP]):
                    path[r] = path[keep[r]]
                st[SC_N] = st[SC_NKEEP]
                if phase == SP_PRUNE:
                    st[SC_PHASE] = SP_RANDOM
                    st[SC_I] = 0
                else:
                    st[SC_PHASE] = SP_DONE
                continue
            lo, hi = st[SC_LO], st[SC_HI]
            if hi - lo <= 1:
                keep[st[SC_NKEEP]] = lo
                st[SC_NKEEP] += 1
                st[SC_I] = lo
                st[SC_LO] = lo + 1
                st[SC_HI] = n
                continue
            j = hi - 1 if hi == n or n - hi < pr.scan else (lo + hi) // 2
            edge[0] = path[a]
            edge[1] = path[j]
        # the verdict on edge: the caller's, the memo's or the certifier's
        if verdict >= 0:
            free = verdict == 1
            verdict = -1
            _memo_add(w, 1 if free else 0)
        else:
            v = _memo_find(w)
            if v >= 0:
                free = v == 1
            else:
                if checks >= budget:
                    return SHORTCUT_YIELD
                checks += 1
                st[SC_CHECKS] += 1
                r = certify_motion(edge[0], edge[1], cargs, pr.min_step, pr.refine_gap, False)
                if r == UNDECIDED:
                    st[SC_PENDING] += 1
                    return SHORTCUT_PENDING
                free = r == FREE
                _memo_add(w, 1 if free else 0)
        if phase == SP_RANDOM:
            if free:
                _splice(w, i, j)
                st[SC_CHANGED] = 1
            st[SC_I] += 1
        elif free:
            st[SC_LO] = j
        else:
            st[SC_HI] = j


@numba.njit(**JIT)
def start_state(state, n, prune):
    """Reset ``state`` (N_SC_STATE,) for a run on an n-waypoint path."""
    state[:] = 0
    state[SC_N] = n
    if prune:
        _start_prune(state, SP_PRUNE)
    else:
        state[SC_PHASE] = SP_RANDOM
