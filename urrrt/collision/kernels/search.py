"""RRT-Connect's search loop in compiled code, on the certified edge check.

:func:`rrt_connect_search` runs the loop of :func:`urrrt.planning.rrt_connect.rrt_connect`
(sampling, local sampling near the smaller tree, nearest neighbour, steering, the greedy
connect) with every edge certified by :func:`~urrrt.collision.kernels.certify.certify_motion`,
the same kernel and the same verdicts as :meth:`MotionChecker.check_motion`.  Python
stays at the boundary (:mod:`urrrt.planning.compiled`): the kernel returns, with its
whole state kept in a :class:`SearchWork`, when

* an edge needs coal (``SEARCH_PENDING``): the caller finishes that edge with the
  checker (coal, then the kernel's own resume) and calls again with its verdict;
* it has made ``budget`` edge checks (``SEARCH_YIELD``): the caller checks its clock;
* a tree is full (``SEARCH_GROW``): the caller enlarges the arrays;
* the search ends (``SEARCH_FOUND``, ``SEARCH_MAX_ITER``, ``SEARCH_MAX_NODES``).

Randomness is a SplitMix64 stream (Steele, Lea and Flood 2014) whose state the caller
seeds from its ``np.random.Generator``, so a run replays from its seed.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from urrrt.collision.kernels.certify import certify_motion, check_config
from urrrt.collision.kernels.layout import FREE, JIT, JIT_INLINE, UNDECIDED

# ------------------------------------------------------------ results of a call
#: A path was found: ``state[SS_NEW]`` and ``state[SS_J]`` are the meeting nodes.
SEARCH_FOUND = 0
#: ``max_iter`` samples were drawn.
SEARCH_MAX_ITER = 1
#: A tree holds ``max_nodes`` nodes and an edge to a new node was free.
SEARCH_MAX_NODES = 2
#: The edge ``edge[0] -> edge[1]`` needs coal; call again with its verdict.
SEARCH_PENDING = 3
#: ``budget`` edges were checked; call again (verdict -1).
SEARCH_YIELD = 4
#: Tree ``state[SS_GROW]`` is at its capacity; enlarge it and call again (verdict -1).
SEARCH_GROW = 5

# ------------------------------------------------ slots of SearchWork.state (int64)
#: What the loop does next: PH_SAMPLE, PH_EXTEND or PH_CONNECT.
SS_PHASE = 0
#: Samples drawn so far.
SS_ITER = 1
#: Which tree is extended this iteration (0: the start tree, 1: the goal tree).
SS_A = 2
#: The node of tree a nearest to the sample.
SS_NEAR = 3
#: The node added to tree a this iteration.
SS_NEW = 4
#: The last node of tree b's greedy connect towards it.
SS_J = 5
#: The tree to enlarge, on SEARCH_GROW.
SS_GROW = 6
#: Edges checked in compiled code (counter).
SS_CHECKS = 7
#: Edges handed to the caller for coal (counter).
SS_PENDING = 8
#: Edges the certifier could not decide alone and counted as blocked (``use_coal`` off).
SS_UNDECIDED_BLOCKED = 9
#: Uniform samples rejected by the dynamic domain (counter).
SS_DD_REJECTED = 10
N_SEARCH_STATE = 11

#: Values of ``state[SS_PHASE]``.
PH_SAMPLE = 0
PH_EXTEND = 1
PH_CONNECT = 2

#: SplitMix64 constants (Steele, Lea and Flood, OOPSLA 2014).
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


class SearchParams(NamedTuple):
    """Settings of one search (see :func:`urrrt.planning.rrt_connect.rrt_connect`).

    Attributes:
        step_size: largest L2 step of one extension, rad.
        local_bias: probability of sampling near a node of the smaller tree.
        local_sigma: standard deviation of that sample per joint, rad.
        max_iter: iteration limit (samples drawn).
        max_nodes: the most nodes of each tree.
        min_step: the checker's min_step, rad.
        refine_gap: the checker's refine_gap, m.
        use_coal: an edge the bounds cannot decide goes to the caller (True) or counts
            as blocked (False: exact, less complete).
        bridge_bias: probability of drawing a uniform sample by the bridge test instead
            (Hsu et al. 2003: the free midpoint of two blocked configurations, which
            lies in a narrow passage).
        bridge_sigma: standard deviation per joint of the bridge's second end, rad.
        bridge_tries: bridge tests per sample before falling back to a uniform one.
        dd_radius: dynamic domain (Yershova et al. 2005), rad; 0 turns it off.  A node
            whose extension was blocked gets this radius (it has infinity before), and a
            uniform sample farther (L2) than its nearest node's radius is rejected for
            that tree: no edge is checked and the turn passes to the other tree.
        q_lo: (J,) rad, lower limits of the uniform samples.
        q_hi: (J,) rad, upper limits.
    """

    step_size: float
    local_bias: float
    local_sigma: float
    max_iter: int
    max_nodes: int
    min_step: float
    refine_gap: float
    use_coal: bool
    bridge_bias: float
    bridge_sigma: float
    bridge_tries: int
    dd_radius: float
    q_lo: np.ndarray
    q_hi: np.ndarray


class SearchWork(NamedTuple):
    """The resumable state of one search (private to it).

    Attributes:
        nodes: (2, C, J) rad, tree 0 (the start tree) and tree 1 (the goal tree).
        parent: (2, C) int64, parent node of each node (-1 for a root).
        radius: (2, C) rad, each node's dynamic-domain radius (inf until its extension
            is blocked; see ``SearchParams.dd_radius``).
        size: (2,) int64, node counts.
        edge: (2, J) rad, the edge being checked (from, to).
        best: (1,) rad, the smallest gap reached between the trees (L2).
        rng: (1,) uint64, SplitMix64 state.
        state: (N_SEARCH_STATE,) int64, slots ``SS_*``.
    """

    nodes: np.ndarray
    parent: np.ndarray
    radius: np.ndarray
    size: np.ndarray
    edge: np.ndarray
    best: np.ndarray
    rng: np.ndarray
    state: np.ndarray


# ----------------------------------------------------------------- randomness
@numba.njit(**JIT_INLINE)
def next_u64(rng):
    """The next 64 random bits of the SplitMix64 stream in rng (1,) uint64."""
    rng[0] += _GOLDEN
    z = rng[0]
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@numba.njit(**JIT_INLINE)
def uniform01(rng):
    """A uniform float in [0, 1) with 53 random bits."""
    return float(next_u64(rng) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(**JIT_INLINE)
def below(rng, n):
    """A uniform integer in [0, n)."""
    return min(int(uniform01(rng) * n), n - 1)


@numba.njit(**JIT_INLINE)
def normal(rng):
    """A standard normal float (Box-Muller)."""
    u = 1.0 - uniform01(rng)  # (0, 1]
    v = uniform01(rng)
    return np.sqrt(-2.0 * np.log(u)) * np.cos(2.0 * np.pi * v)


@numba.njit(**JIT)
def random_stream(rng, n):
    """n uniform floats in [0, 1) from rng (1,) uint64 (for tests of the stream)."""
    out = np.empty(n)
    for i in range(n):
        out[i] = uniform01(rng)
    return out


# -------------------------------------------------------------- tree geometry
@numba.njit(**JIT_INLINE)
def nearest(nodes, n, q):
    """Index of the row of nodes[:n] ((n, J) rad) nearest to q (J,) in L2 (first on ties)."""
    best = np.inf
    arg = 0
    for i in range(n):
        d = 0.0
        for k in range(q.shape[0]):
            e = nodes[i, k] - q[k]
            d += e * e
        if d < best:
            best = d
            arg = i
    return arg


@numba.njit(**JIT_INLINE)
def steer_into(out, q_from, q_to, step):
    """out = q_to if it is within ``step`` (L2) of q_from, else the point ``step`` towards it."""
    d2 = 0.0
    for k in range(q_to.shape[0]):
        e = q_to[k] - q_from[k]
        d2 += e * e
    n = np.sqrt(d2)
    if n <= step:
        out[:] = q_to
    else:
        s = step / n
        for k in range(q_to.shape[0]):
            out[k] = q_from[k] + (q_to[k] - q_from[k]) * s


@numba.njit(**JIT_INLINE)
def distance(a, b):
    """L2 distance of two (J,) configurations."""
    d2 = 0.0
    for k in range(a.shape[0]):
        e = a[k] - b[k]
        d2 += e * e
    return np.sqrt(d2)


# ------------------------------------------------------------ bridge sampling
@numba.njit(**JIT_INLINE)
def blocked(q, cargs):
    """True unless the bounds prove q free (a sampling heuristic: UNDECIDED counts as
    blocked, so no coal is asked; edges are certified on their own)."""
    return check_config(q, cargs, False) != FREE


@numba.njit(**JIT_INLINE)
def bridge_sample(out, cargs, pr, rng):
    """A bridge test sample into out (J,) rad; False when ``bridge_tries`` tests fail."""
    dim = out.shape[0]
    q1 = np.empty(dim)
    q2 = np.empty(dim)
    for _ in range(pr.bridge_tries):
        for k in range(dim):
            q1[k] = pr.q_lo[k] + (pr.q_hi[k] - pr.q_lo[k]) * uniform01(rng)
        if not blocked(q1, cargs):
            continue
        for k in range(dim):
            q2[k] = q1[k] + pr.bridge_sigma * normal(rng)
        if not blocked(q2, cargs):
            continue
        for k in range(dim):
            out[k] = 0.5 * (q1[k] + q2[k])
        if not blocked(out, cargs):
            return True
    return False


# ------------------------------------------------------------------ the search
@numba.njit(**JIT)
def rrt_connect_search(cargs, work, params, verdict, budget):
    """Run (or resume) RRT-Connect; returns one of the ``SEARCH_*`` results.

    Args:
        cargs: ``pack_args(model, ws)`` of the checker, as :func:`certify_motion` takes it.
        work: ``tuple(SearchWork)``: the trees and the resumable state.
        params: ``tuple(SearchParams)``.
        verdict: the caller's verdict on the pending edge (1 free, 0 blocked) after
            SEARCH_PENDING; -1 otherwise.
        budget: the most edges to check before returning SEARCH_YIELD.
    """
    w = SearchWork(*work)
    pr = SearchParams(*params)
    nodes, parent, size, edge, st = w.nodes, w.parent, w.size, w.edge, w.state
    cap = nodes.shape[1]
    dim = nodes.shape[2]
    q_rand = np.empty(dim)
    checks = 0
    while True:
        phase = st[SS_PHASE]
        if phase == PH_SAMPLE:
            if st[SS_ITER] >= pr.max_iter:
                return SEARCH_MAX_ITER
            st[SS_ITER] += 1
            a = st[SS_A]
            local = pr.local_bias > 0.0 and uniform01(w.rng) < pr.local_bias
            if local:
                small = a if size[a] <= size[1 - a] else 1 - a
                idx = below(w.rng, size[small])
                for k in range(dim):
                    q_rand[k] = nodes[small, idx, k] + pr.local_sigma * normal(w.rng)
                if small != a:
                    a = small
                    st[SS_A] = a
            elif not (pr.bridge_bias > 0.0 and uniform01(w.rng) < pr.bridge_bias
                      and bridge_sample(q_rand, cargs, pr, w.rng)):
                for k in range(dim):
                    q_rand[k] = pr.q_lo[k] + (pr.q_hi[k] - pr.q_lo[k]) * uniform01(w.rng)
            near = nearest(nodes[a], size[a], q_rand)
            # the dynamic domain: a uniform sample beyond a blocked node's radius is
            # rejected for this tree, without an edge check (local samples are near a
            # node already)
            if (pr.dd_radius > 0.0 and not local
                    and distance(nodes[a, near], q_rand) > w.radius[a, near]):
                st[SS_DD_REJECTED] += 1
                st[SS_A] = 1 - a
                continue
            st[SS_NEAR] = near
            edge[0] = nodes[a, near]
            steer_into(edge[1], edge[0], q_rand, pr.step_size)
            st[SS_PHASE] = PH_EXTEND
            verdict = -1
            continue
        a = st[SS_A]
        grow = a if phase == PH_EXTEND else 1 - a  # the tree the edge would add to
        if verdict < 0:
            if size[grow] >= cap and cap < pr.max_nodes:
                st[SS_GROW] = grow
                return SEARCH_GROW
            if checks >= budget:
                return SEARCH_YIELD
            checks += 1
            st[SS_CHECKS] += 1
            r = certify_motion(edge[0], edge[1], cargs, pr.min_step, pr.refine_gap, False)
            if r == UNDECIDED:
                if pr.use_coal:
                    st[SS_PENDING] += 1
                    return SEARCH_PENDING
                st[SS_UNDECIDED_BLOCKED] += 1
            free = r == FREE
        else:
            free = verdict == 1
            verdict = -1
        b = 1 - a
        if phase == PH_EXTEND:
            if not free:
                w.radius[a, st[SS_NEAR]] = pr.dd_radius  # unused when dd_radius is 0
                st[SS_A] = b
                st[SS_PHASE] = PH_SAMPLE
                continue
            if size[a] >= pr.max_nodes:
                return SEARCH_MAX_NODES
            i_new = size[a]
            nodes[a, i_new] = edge[1]
            parent[a, i_new] = st[SS_NEAR]
            w.radius[a, i_new] = np.inf
            size[a] += 1
            st[SS_NEW] = i_new
            j = nearest(nodes[b], size[b], nodes[a, i_new])
            st[SS_J] = j
            edge[0] = nodes[b, j]
            steer_into(edge[1], edge[0], nodes[a, i_new], pr.step_size)
            st[SS_PHASE] = PH_CONNECT
            continue
        # PH_CONNECT: tree b steps greedily towards tree a's new node
        q_new = nodes[a, st[SS_NEW]]
        j = st[SS_J]
        if not free:
            w.best[0] = min(w.best[0], distance(nodes[b, j], q_new))
            st[SS_A] = b
            st[SS_PHASE] = PH_SAMPLE
            continue
        if size[b] >= pr.max_nodes:
            w.best[0] = min(w.best[0], distance(nodes[b, j], q_new))
            return SEARCH_MAX_NODES
        j_new = size[b]
        nodes[b, j_new] = edge[1]
        parent[b, j_new] = j
        w.radius[b, j_new] = np.inf
        size[b] += 1
        st[SS_J] = j_new
        reached = True
        for k in range(dim):
            if nodes[b, j_new, k] != q_new[k]:
                reached = False
        if reached:
            w.best[0] = 0.0
            return SEARCH_FOUND
        edge[0] = nodes[b, j_new]
        steer_into(edge[1], edge[0], q_new, pr.step_size)
