"""The one compiled entry point that Python calls for the checker's kernels.

numba caches, loads and links each entry point as a whole: its cache entry holds the
object code of the entry point and of everything it calls, and the bitcode of all of
it, which numba parses and hands to LLVM's JIT at every load.  When
:func:`~urrrt.collision.kernels.certify.certify_motion`,
:func:`~urrrt.collision.kernels.search.rrt_connect_search` and
:func:`~urrrt.collision.kernels.shortcut.shortcut_run` were entry points of their own,
each carried its own copy of the certificate (2.0-2.3 MB of cache each), and all three,
with :func:`~urrrt.collision.kernels.certify.check_config` and
:func:`~urrrt.collision.kernels.certify.sphere_bounds_at`, were loaded by every
``urrrt plan`` (7.7 MB; now 3.2 MB; docs/bench-results.md gives the CPU this saves).
:func:`run` calls the one of them that ``call.op`` names, with its arguments, so the
certificate is compiled, cached and loaded once.  The kernels' bodies are unchanged
and stay callable on their own (the tests call them).

Every caller passes all four arguments with the same types, so numba compiles a
single signature: the operation's own inputs in ``call``, the search's and the
shortcut's work and parameters in ``search`` and ``shortcut``, and, for the
operations that do not use them, :func:`idle_search` and :func:`idle_shortcut`
(empty arrays of the same dtypes and dimensions).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from urrrt.collision.kernels.certify import certify_motion, check_config, sphere_bounds_at
from urrrt.collision.kernels.layout import JIT
from urrrt.collision.kernels.search import (
    N_SEARCH_STATE,
    SearchParams,
    SearchWork,
    rrt_connect_search,
)
from urrrt.collision.kernels.shortcut import (
    N_SC_STATE,
    ShortcutParams,
    ShortcutWork,
    shortcut_run,
)

# ------------------------------------------------------------------ operations
#: :func:`check_config` at ``call.qa``; returns its verdict.
OP_CHECK_CONFIG = 0
#: :func:`certify_motion` of ``call.qa -> call.qb``; returns its verdict.
OP_CERTIFY_MOTION = 1
#: :func:`sphere_bounds_at` at ``call.qa``, written into ``call.bounds``; returns 0.
OP_SPHERE_BOUNDS = 2
#: :func:`rrt_connect_search` on ``search``; returns its ``SEARCH_*`` result.
OP_SEARCH = 3
#: :func:`shortcut_run` on ``shortcut``; returns its ``SHORTCUT_*`` result.
OP_SHORTCUT = 4


class Call(NamedTuple):
    """What one call of :func:`run` does (passed as ``tuple(Call(...))``).

    Attributes:
        op: one of the ``OP_*`` operations.
        qa: (J,) float64 rad, the configuration, or the segment's start.
        qb: (J,) float64 rad, the segment's end (OP_CERTIFY_MOTION; else any (J,) array).
        min_step: the checker's min_step, rad (OP_CERTIFY_MOTION).
        refine_gap: the checker's refine_gap, m (OP_CERTIFY_MOTION).
        resume: continue the check coal was asked about (OP_CHECK_CONFIG,
            OP_CERTIFY_MOTION).
        verdict: the caller's verdict on the pending edge, or -1 (OP_SEARCH, OP_SHORTCUT).
        budget: the most edges or segments to check before yielding (OP_SEARCH,
            OP_SHORTCUT).
        bounds: (P,) float64 m, where OP_SPHERE_BOUNDS writes its bounds (else any
            1-D float64 array).
    """

    op: int
    qa: np.ndarray
    qb: np.ndarray
    min_step: float
    refine_gap: float
    resume: bool
    verdict: int
    budget: int
    bounds: np.ndarray


@numba.njit(**JIT)
def run(cargs, call, search, shortcut):
    """Run the operation ``call`` names; its result (see the ``OP_*`` operations).

    Args:
        cargs: ``pack_args(model, ws)`` of the checker.
        call: ``tuple(Call)``.
        search: ``(tuple(SearchWork), tuple(SearchParams))`` of the search, or of
            :func:`idle_search`.
        shortcut: ``(tuple(ShortcutWork), tuple(ShortcutParams))`` of the shortcut, or
            of :func:`idle_shortcut`.
    """
    c = Call(*call)
    if c.op == OP_CERTIFY_MOTION:
        return certify_motion(c.qa, c.qb, cargs, c.min_step, c.refine_gap, c.resume)
    if c.op == OP_CHECK_CONFIG:
        return check_config(c.qa, cargs, c.resume)
    if c.op == OP_SEARCH:
        return rrt_connect_search(cargs, search[0], search[1], c.verdict, c.budget)
    if c.op == OP_SHORTCUT:
        return shortcut_run(cargs, shortcut[0], shortcut[1], c.verdict, c.budget)
    c.bounds[:] = sphere_bounds_at(c.qa, cargs)
    return 0


def idle_search(q_lo: np.ndarray, q_hi: np.ndarray) -> tuple:
    """The ``search`` argument of :func:`run` for the other operations: empty trees, and
    parameters of the types :mod:`urrrt.planning.compiled` passes (``q_lo``, ``q_hi``:
    the checker's (J,) joint limits, the arrays the search samples in)."""
    dim = len(q_lo)
    work = SearchWork(
        nodes=np.empty((2, 0, dim)), parent=np.empty((2, 0), dtype=np.int64),
        radius=np.empty((2, 0)), size=np.zeros(2, dtype=np.int64), edge=np.empty((2, dim)),
        best=np.zeros(1), rng=np.zeros(1, dtype=np.uint64),
        state=np.zeros(N_SEARCH_STATE, dtype=np.int64),
    )
    params = SearchParams(
        step_size=0.0, local_bias=0.0, local_sigma=0.0, max_iter=0, max_nodes=0,
        min_step=0.0, refine_gap=0.0, use_coal=False, bridge_bias=0.0, bridge_sigma=0.0,
        bridge_tries=0, dd_radius=0.0, q_lo=q_lo, q_hi=q_hi,
    )
    return tuple(work), tuple(params)


def idle_shortcut(dim: int) -> tuple:
    """The ``shortcut`` argument of :func:`run` for the other operations: an empty path
    of ``dim`` joints, and parameters of the types :mod:`urrrt.planning.shortcut` passes."""
    work = ShortcutWork(
        path=np.empty((0, dim)), spare=np.empty((0, dim)), keep=np.zeros(0, dtype=np.int64),
        draws=np.empty((0, 2)), memo_q=np.empty((0, 2 * dim)),
        memo_v=np.zeros(0, dtype=np.int64), edge=np.empty((2, dim)),
        state=np.zeros(N_SC_STATE, dtype=np.int64),
    )
    params = ShortcutParams(min_step=0.0, refine_gap=0.0, min_saving=0.0, scan=0, prune=False)
    return tuple(work), tuple(params)
