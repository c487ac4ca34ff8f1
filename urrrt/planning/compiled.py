"""RRT-Connect in compiled code on a :class:`~urrrt.collision.checker.MotionChecker`.

:func:`compiled_rrt_connect` is :func:`urrrt.planning.rrt_connect.rrt_connect` with the
loop, the trees and the edge certification in numba
(:func:`urrrt.collision.kernels.search.rrt_connect_search`).  Python only keeps the
clock, enlarges the trees and finishes the rare edge the kernel's bounds cannot decide
alone: the checker asks coal about that pair and resumes the certification
(:meth:`MotionChecker.finish_motion`), so every verdict is the one
:meth:`MotionChecker.check_motion` gives.  The Python :func:`rrt_connect` stays the
reference implementation (``PlannerSettings.compiled = false``).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from urrrt.collision.kernels import entry as ke
from urrrt.collision.kernels import search as ks
from urrrt.planning.tree import MAX_NODES, TreeResult

#: Edge checks per call of the kernel between two looks at the clock (one check takes
#: about 50 us on the public set, so the time limit is kept to a few ms).
CHECKS_PER_CALL = 64
#: First capacity of each tree, nodes (doubled as needed up to ``max_nodes``).
FIRST_CAPACITY = 1024
#: An edge the bounds cannot decide goes to coal (True), rather than counting as
#: blocked; ``docs/bench-results.md`` gives the measurement behind this choice.
USE_COAL = True


def compiled_rrt_connect(
    checker,
    start: np.ndarray,
    goals: np.ndarray,
    *,
    step_size: float,
    max_iter: int,
    time_limit_s: float,
    rng: np.random.Generator,
    progress: Callable[[dict], None] | None = None,
    local_bias: float = 0.0,
    local_sigma: float = 0.5,
    max_nodes: int = MAX_NODES,
    use_coal: bool = USE_COAL,
    bridge_bias: float = 0.0,
    bridge_sigma: float = 0.3,
    bridge_tries: int = 4,
    dd_radius: float = 0.0,
    sample_box: tuple[np.ndarray, np.ndarray] | None = None,
) -> TreeResult:
    """Grow one tree from ``start`` and one from every goal until they connect.

    Args:
        checker: the scene's :class:`~urrrt.collision.checker.MotionChecker`; its
            certified edge check is the only collision test.
        start: (6,) start configuration, rad (already known valid).
        goals: (k, 6) goal configurations, rad (already known valid).
        step_size, max_iter, time_limit_s, progress, local_bias, local_sigma,
            max_nodes: as :func:`urrrt.planning.rrt_connect.rrt_connect`; the clock is
            read (and ``progress`` called) after at most :data:`CHECKS_PER_CALL` edge
            checks, and after every edge coal had to finish; ``progress`` also gets
            ``dd_rejected``, the samples the dynamic domain rejected so far.
        rng: seeds the kernel's random stream (one draw), so a run replays from it.
        use_coal: False counts an edge the bounds cannot decide as blocked (exact,
            less complete) instead of asking coal.
        bridge_bias, bridge_sigma, bridge_tries: bridge-test sampling for narrow
            passages (see :class:`urrrt.collision.kernels.search.SearchParams`).
        dd_radius: the dynamic domain's radius, rad (0: off; see
            :class:`urrrt.collision.kernels.search.SearchParams`).
        sample_box: ((6,), (6,)) rad, the box of the uniform samples (None: the joint
            limits; see :func:`urrrt.planning.plan.sample_box`).

    Returns:
        TreeResult with the path from start to one goal, or with ``path=None``.
    """
    deadline = time.perf_counter() + time_limit_s
    start = np.ascontiguousarray(start, dtype=float)
    goals = np.ascontiguousarray(np.atleast_2d(goals), dtype=float)
    dim = len(start)
    cap = int(min(max(FIRST_CAPACITY, len(goals)), max_nodes))
    work = ks.SearchWork(
        nodes=np.empty((2, cap, dim)),
        parent=np.empty((2, cap), dtype=np.int64),
        radius=np.full((2, cap), np.inf),
        size=np.array([1, len(goals)], dtype=np.int64),
        edge=np.empty((2, dim)),
        best=np.array([float(np.min(np.linalg.norm(goals - start, axis=1)))]),
        rng=np.array([rng.integers(0, 2**64, dtype=np.uint64)], dtype=np.uint64),
        state=np.zeros(ks.N_SEARCH_STATE, dtype=np.int64),
    )
    work.nodes[0, 0] = start
    work.parent[0, 0] = -1
    work.nodes[1, : len(goals)] = goals
    work.parent[1, : len(goals)] = -1
    robot = checker.model.robot
    params = tuple(ks.SearchParams(
        step_size=float(step_size),
        local_bias=float(local_bias),
        local_sigma=float(local_sigma),
        max_iter=int(max_iter),
        max_nodes=int(max_nodes),
        min_step=float(checker.min_step),
        refine_gap=float(checker.refine_gap),
        use_coal=bool(use_coal),
        bridge_bias=float(bridge_bias),
        bridge_sigma=float(bridge_sigma),
        bridge_tries=int(bridge_tries),
        dd_radius=float(dd_radius),
        q_lo=robot.q_lo if sample_box is None else np.ascontiguousarray(sample_box[0], float),
        q_hi=robot.q_hi if sample_box is None else np.ascontiguousarray(sample_box[1], float),
    ))
    verdict = -1
    reported = 0
    st = work.state
    while True:
        # the clock is read before every call, as the Python planner reads it before every
        # sample: a limit that has passed ends the search before more work, never after it
        if time.perf_counter() > deadline:
            return TreeResult(None, int(st[ks.SS_ITER]), (int(work.size[0]), int(work.size[1])),
                              float(work.best[0]), "timeout")
        r = checker.run_kernel(ke.OP_SEARCH, work.edge[0], search=(tuple(work), params),
                               verdict=verdict, budget=CHECKS_PER_CALL)
        verdict = -1
        sizes = (int(work.size[0]), int(work.size[1]))
        if r == ks.SEARCH_FOUND:
            return TreeResult(_path(work), int(st[ks.SS_ITER]), sizes, 0.0, "")
        if r == ks.SEARCH_MAX_ITER:
            return TreeResult(None, int(st[ks.SS_ITER]), sizes, float(work.best[0]), "max_iter")
        if r == ks.SEARCH_MAX_NODES:
            return TreeResult(None, int(st[ks.SS_ITER]), sizes, float(work.best[0]), "max_nodes")
        if progress is not None and st[ks.SS_ITER] // 200 > reported:
            reported = int(st[ks.SS_ITER] // 200)
            progress({"iterations": int(st[ks.SS_ITER]), "tree_sizes": sizes,
                      "best_distance": float(work.best[0]),
                      "dd_rejected": int(st[ks.SS_DD_REJECTED])})
        if r == ks.SEARCH_PENDING:
            q_a, q_b = work.edge[0].copy(), work.edge[1].copy()
            verdict = int(checker.finish_motion(q_a, q_b, ks.UNDECIDED))
        elif r == ks.SEARCH_GROW:
            work = _grown(work, min(2 * work.nodes.shape[1], int(max_nodes)))
            st = work.state


def _grown(work: ks.SearchWork, cap: int) -> ks.SearchWork:
    """``work`` with both trees' arrays enlarged to ``cap`` nodes (contents kept)."""
    n_old = work.nodes.shape[1]
    nodes = np.empty((2, cap, work.nodes.shape[2]))
    parent = np.empty((2, cap), dtype=np.int64)
    radius = np.full((2, cap), np.inf)
    nodes[:, :n_old] = work.nodes
    parent[:, :n_old] = work.parent
    radius[:, :n_old] = work.radius
    return work._replace(nodes=nodes, parent=parent, radius=radius)


def _path(work: ks.SearchWork) -> np.ndarray:
    """(N, d) path from the start tree's root to a goal tree's root through the meeting
    node (held by both trees)."""
    a = int(work.state[ks.SS_A])
    meet = {a: int(work.state[ks.SS_NEW]), 1 - a: int(work.state[ks.SS_J])}

    def to_root(t: int) -> list[np.ndarray]:
        out, i = [], meet[t]
        while i >= 0:
            out.append(work.nodes[t, i].copy())
            i = int(work.parent[t, i])
        return out

    return np.array(to_root(0)[::-1] + to_root(1)[1:])
