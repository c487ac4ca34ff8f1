"""Post-processing of a planned path: pruning and seeded random shortcutting.

Every new segment is checked with the same certified
:meth:`urrrt.collision.scene.Scene.check_motion` as the planner's edges, and a change is
kept only when it makes the path shorter, so the result is never invalid and
never longer than the input.

On a scene with a :class:`~urrrt.collision.checker.MotionChecker` the pruning and the
random shortcuts run in compiled code (:func:`urrrt.collision.kernels.shortcut.shortcut_run`,
``ShortcutSettings.compiled``); Python keeps the clock and finishes the segments the
kernel's bounds cannot decide alone (coal, through :meth:`MotionChecker.finish_motion`),
so every verdict is the checker's.  The Python functions :func:`prune` and
:func:`random_shortcut` are the reference: on the same input and seed both give the
same path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from urrrt.collision.kernels import entry as ke
from urrrt.collision.kernels import shortcut as ksc
from urrrt.collision.kernels.layout import UNDECIDED
from urrrt.settings import setting, validate

#: Smoothing stops before a pass that could make the path longer than this, waypoints
#: (a pass at most doubles them), so ``smooth_passes`` cannot grow a path without bound.
MAX_SMOOTH_WAYPOINTS = 10_000
#: Pruning tries the farthest this many waypoints one by one before it bisects on the
#: rest: a blocked check costs about a fifth of a free one, so walking down from the far
#: end (one free check per jump) beats bisecting (about half of its checks free) on the
#: short paths RRT-Connect returns; the bisection keeps long paths at log2 N checks.
PRUNE_SCAN = 16
#: Segments the compiled shortcut certifies between two looks at the clock: a long free
#: segment takes up to ~0.5 ms, so the time limit is kept to ~10 ms; a call costs ~0.1 ms
#: of numba's argument typing, so fewer looks save time (most shortcuts need one).
CHECKS_PER_CALL = 32
#: Verdicts the compiled shortcut remembers within one call (later ones are checked again).
MEMO_SIZE = 512


def path_length(path: np.ndarray) -> float:
    """Sum of the L2 joint-space lengths of the segments of an (N, d) path, rad."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


@dataclass(frozen=True)
class ShortcutSettings:
    """Settings of :func:`shortcut`; also the ``[shortcut]`` table of a config file.

    The default of 12 random attempts was chosen with ``urrrt bench`` (see
    ``docs/bench-results.md``); a config that can spend more time on shorter paths
    sets ``iterations`` higher (the demo uses 200).
    """

    enabled: bool = setting(True, "Shortcut the path at all (false: return it unchanged).")
    prune: bool = setting(True, "Greedy pruning before and after (drop waypoints that a "
                          "free direct segment skips).")
    iterations: int = setting(12, "Random shortcut attempts.", lo=0, hi=100_000)
    min_saving: float = setting(0.03, "A random shortcut is checked only if it is at least "
                                "this fraction shorter than the stretch of path it replaces "
                                "(a free check of a long segment costs several blocked ones).",
                                lo=0.0, hi=1.0, hi_open=True)
    time_limit_s: float = setting(1.0, "Wall-clock cap on pruning, shortcutting and "
                                  "smoothing together (checked before every segment check; "
                                  "the path so far is kept).", unit="s", lo=0.0, lo_open=True,
                                  hi=3600.0)
    compiled: bool = setting(True, "Prune and shortcut in compiled code on the scene's "
                             "motion checker (false: the Python reference; same path).")
    smooth_passes: int = setting(0, "Passes of checked corner cutting after shortcutting "
                                 "(0: off); each can double the waypoints, so smoothing stops "
                                 f"before the path would exceed {MAX_SMOOTH_WAYPOINTS} "
                                 "waypoints.", lo=0, hi=20)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class ShortcutResult:
    """Shortcut path (N, 6) rad, its length before/after (rad) and the time spent (s)."""

    path: np.ndarray
    length_before: float
    length_after: float
    time_s: float
    segments_checked: int  #: segments the scene checked (a segment asked again is not)


def prune(
    path: np.ndarray,
    check_motion: Callable[[np.ndarray, np.ndarray], bool],
    time_limit_s: float = math.inf,
    scan: int = PRUNE_SCAN,
) -> tuple[np.ndarray, int]:
    """Greedy farthest-visible pruning: a scan down from the far end, then a bisection.

    From each kept waypoint i it tries the direct segments to the last ``scan``
    waypoints, farthest first; when all are blocked it bisects between the farthest
    index known reachable (i + 1, the path's own free edge) and the nearest known
    blocked one.  It jumps to where that ends: a j whose segment i -> j was checked free
    (or j = i + 1) and whose i -> j + 1 is blocked (or j is the last).  Reachability is
    not monotone in j, so past the scan j is a farthest visible waypoint of the bracket,
    not necessarily of the path; it is never nearer than the first blocked index a
    linear scan from i would stop at.  A free check costs about five blocked ones (the
    checker stops at the first proven contact), and the scan needs one free check per
    jump; the bisection bounds the checks per jump by ``scan`` + log2(N).

    Once ``time_limit_s`` (s) has passed, no more segments are checked and the
    waypoints from the farthest one proven reachable on are kept as they are.
    Returns the new path and the checks made.
    """
    deadline = time.perf_counter() + time_limit_s
    keep = [0]
    checks = 0
    i = 0
    n = len(path)
    while i < n - 1:
        lo, hi = i + 1, n  # i -> lo is free; i -> hi is blocked (hi = n: not yet tried)
        while hi - lo > 1:
            if time.perf_counter() > deadline:
                return path[keep + list(range(lo, n))], checks
            j = hi - 1 if hi == n or n - hi < scan else (lo + hi) // 2
            checks += 1
            if check_motion(path[i], path[j]):
                lo = j
            else:
                hi = j
        keep.append(lo)
        i = lo
    return path[keep], checks


def random_shortcut(
    path: np.ndarray,
    check_motion: Callable[[np.ndarray, np.ndarray], bool],
    rng: np.random.Generator,
    iterations: int,
    time_limit_s: float = np.inf,
    min_saving: float = 0.0,
) -> tuple[np.ndarray, int]:
    """Seeded random shortcutting between points on two different segments.

    Attempt k picks two points along the path at the fractions ``draws[k]`` of its
    length (``iterations`` pairs of uniform floats drawn from ``rng`` at the start), and
    replaces what lies between them with the straight segment when that is free and
    shorter by at least the fraction ``min_saving`` of that stretch (a candidate that
    saves less is not checked).
    """
    checks = 0
    deadline = time.perf_counter() + time_limit_s
    draws = rng.random((iterations, 2))
    for u in draws:
        if len(path) < 3 or time.perf_counter() > deadline:
            break
        seg = _norms(np.diff(path, axis=0))
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        if not total > 0:
            continue
        s1, s2 = total * u.min(), total * u.max()
        i = int(np.searchsorted(cum, s1, side="right") - 1)
        j = int(np.searchsorted(cum, s2, side="right") - 1)
        i, j = min(i, len(seg) - 1), min(j, len(seg) - 1)
        if i == j:
            continue
        qa = path[i] + (path[i + 1] - path[i]) * ((s1 - cum[i]) / seg[i] if seg[i] > 0 else 0.0)
        qb = path[j] + (path[j + 1] - path[j]) * ((s2 - cum[j]) / seg[j] if seg[j] > 0 else 0.0)
        old = s2 - s1  # length of the path between the two points
        if _norms((qb - qa)[None])[0] >= old * (1.0 - min_saving) - 1e-12:
            continue
        checks += 1
        if check_motion(qa, qb):
            path = np.vstack([path[: i + 1], qa, qb, path[j + 1 :]])  # a new array
            path = _drop_duplicates(path)
    return path, checks


def smooth(
    path: np.ndarray,
    check_motion: Callable[[np.ndarray, np.ndarray], bool],
    passes: int,
    cut: float = 0.25,
    time_limit_s: float = math.inf,
) -> tuple[np.ndarray, int]:
    """Chaikin-style corner cutting, every new segment checked.

    At each interior waypoint p_i the corner is replaced by a = p_i + cut (p_{i-1} - p_i)
    and b = p_i + cut (p_{i+1} - p_i) when the segment a -> b is free.  The pieces up to a
    and from b lie on segments that were already free, and |a - b| < |a - p_i| + |p_i - b|
    at a real corner, so the path stays free and only gets shorter.

    Args:
        path: (N, d) free waypoints.  passes: how many sweeps over the corners; a pass
            that could exceed :data:`MAX_SMOOTH_WAYPOINTS` waypoints is not started.
        cut: fraction of each adjacent segment cut away, in (0, 0.5].
        time_limit_s: wall-clock cap, s; once passed, the remaining corners are kept.

    Returns:
        The smoothed path and the number of segments checked.
    """
    deadline = time.perf_counter() + time_limit_s
    path = np.asarray(path, dtype=float)
    checks = 0
    for _ in range(passes):
        if 2 * len(path) - 2 > MAX_SMOOTH_WAYPOINTS:
            break
        out = [path[0]]
        for i in range(1, len(path) - 1):
            if time.perf_counter() > deadline:
                out.extend(path[i:-1])
                break
            a = path[i] + cut * (path[i - 1] - path[i])
            b = path[i] + cut * (path[i + 1] - path[i])
            turn = np.linalg.norm(a - b) < np.linalg.norm(a - path[i]) + np.linalg.norm(
                b - path[i]
            ) - 1e-12
            checks += bool(turn)
            if turn and check_motion(a, b):
                out += [a, b]
            else:
                out.append(path[i])
        out.append(path[-1])
        path = _drop_duplicates(np.array(out))
        if time.perf_counter() > deadline:
            break
    return path, checks


class _Verdicts:
    """``check_motion`` with its verdicts remembered for one :func:`shortcut` call.

    A verdict depends only on the two configurations (the checker is deterministic),
    so a segment asked twice (the second prune pass tries most of the first pass's
    segments again) is answered from the table: exact, and not counted as a check.
    """

    def __init__(self, check_motion: Callable[[np.ndarray, np.ndarray], bool]) -> None:
        self._check = check_motion
        self._known: dict[bytes, bool] = {}
        self.checks = 0

    def __call__(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        key = np.concatenate([q_a, q_b]).tobytes()
        verdict = self._known.get(key)
        if verdict is None:
            self.checks += 1
            verdict = self._known[key] = bool(self._check(q_a, q_b))
        return verdict


def _norms(d: np.ndarray) -> np.ndarray:
    """L2 norms of the rows of d (n, J), summed in the compiled kernel's order (so the
    reference and the kernel take the same decisions, bit for bit)."""
    acc = d[:, 0] * d[:, 0]
    for k in range(1, d.shape[1]):
        acc = acc + d[:, k] * d[:, k]
    return np.sqrt(acc)


def _drop_duplicates(path: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    keep = np.concatenate([[True], _norms(np.diff(path, axis=0)) > tol])
    return path[keep]


def shortcut(
    scene,
    path: np.ndarray,
    rng: np.random.Generator | int | None = None,
    settings: ShortcutSettings | None = None,
) -> ShortcutResult:
    """Prune, randomly shortcut, then (optionally) smooth a path on a scene.

    Args:
        scene: :class:`urrrt.collision.scene.Scene` whose ``check_motion`` certifies new segments.
        path: (N, 6) collision-free waypoints, rad.
        rng: Generator or seed (None means 0).
        settings: :class:`ShortcutSettings`.

    Returns:
        :class:`ShortcutResult`; the endpoints are unchanged.
    """
    settings = settings or ShortcutSettings()
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(0 if rng is None else rng)
    checker = getattr(scene, "checker", None)
    if settings.compiled and checker is not None:
        checker.load_kernels()  # once per process, not timed
    t0 = time.perf_counter()
    path = np.asarray(path, dtype=float)
    before = path_length(path)
    if len(path) < 3 or not settings.enabled:
        return ShortcutResult(path.copy(), before, before, time.perf_counter() - t0, 0)
    check = _Verdicts(scene.check_motion)
    deadline = t0 + settings.time_limit_s

    def left() -> float:
        return deadline - time.perf_counter()

    if settings.compiled and checker is not None:
        out, checked = compiled_shortcut(checker, path, rng, settings, deadline)
    else:
        out = path
        if settings.prune:
            out, _ = prune(out, check, left())
        pruned = out
        out, _ = random_shortcut(out, check, rng, settings.iterations, left(),
                                 settings.min_saving)
        if settings.prune and out is not pruned:
            out, _ = prune(out, check, left())
        checked = 0
    if settings.smooth_passes > 0:
        out, _ = smooth(out, check, settings.smooth_passes, time_limit_s=left())
    return ShortcutResult(out.copy(), before, path_length(out), time.perf_counter() - t0,
                          checked + check.checks)


def compiled_shortcut(
    checker,
    path: np.ndarray,
    rng: np.random.Generator,
    settings: ShortcutSettings,
    deadline: float,
) -> tuple[np.ndarray, int]:
    """Prune, randomly shortcut and prune again in compiled code; the same path as
    :func:`prune`, :func:`random_shortcut`, :func:`prune` with the same ``rng``.

    Args:
        checker: the scene's :class:`~urrrt.collision.checker.MotionChecker`.
        path: (N, J) free waypoints, rad (N >= 3).
        rng: draws the random attempts' fractions (``settings.iterations`` pairs).
        settings: :class:`ShortcutSettings` (``prune``, ``iterations``, ``min_saving``).
        deadline: ``time.perf_counter()`` value after which no more segments are
            checked (read after at most :data:`CHECKS_PER_CALL` checks, and after every
            segment coal had to finish); the path so far is kept.

    Returns:
        The path and the number of segments certified.
    """
    n, dim = path.shape
    cap = n + settings.iterations + 2
    work = ksc.ShortcutWork(
        path=np.empty((cap, dim)),
        spare=np.empty((cap, dim)),
        keep=np.zeros(cap, dtype=np.int64),  # keep[0] = 0: the start stays
        draws=rng.random((settings.iterations, 2)),
        memo_q=np.empty((MEMO_SIZE, 2 * dim)),
        memo_v=np.empty(MEMO_SIZE, dtype=np.int64),
        edge=np.empty((2, dim)),
        state=np.zeros(ksc.N_SC_STATE, dtype=np.int64),
    )
    work.path[:n] = path
    ksc.start_state(work.state, n, settings.prune)
    params = tuple(ksc.ShortcutParams(
        min_step=float(checker.min_step),
        refine_gap=float(checker.refine_gap),
        min_saving=float(settings.min_saving),
        scan=PRUNE_SCAN,
        prune=bool(settings.prune),
    ))
    packed, st = (tuple(work), params), work.state
    verdict = -1
    while time.perf_counter() <= deadline:
        r = checker.run_kernel(ke.OP_SHORTCUT, work.edge[0], shortcut=packed, verdict=verdict,
                               budget=CHECKS_PER_CALL)
        verdict = -1
        if r == ksc.SHORTCUT_DONE:
            return work.path[: st[ksc.SC_N]].copy(), int(st[ksc.SC_CHECKS])
        if r == ksc.SHORTCUT_PENDING:
            q_a, q_b = work.edge[0].copy(), work.edge[1].copy()
            verdict = int(checker.finish_motion(q_a, q_b, UNDECIDED))
    return _path_so_far(work), int(st[ksc.SC_CHECKS])


def _path_so_far(work: ksc.ShortcutWork) -> np.ndarray:
    """The path of a run stopped by the clock: during a pruning, the waypoints kept so
    far and those from the farthest one proven reachable on (as :func:`prune` keeps)."""
    st = work.state
    n = int(st[ksc.SC_N])
    if st[ksc.SC_PHASE] in (ksc.SP_PRUNE, ksc.SP_PRUNE2):
        idx = np.concatenate([work.keep[: st[ksc.SC_NKEEP]], np.arange(st[ksc.SC_LO], n)])
        return work.path[idx].copy()
    return work.path[:n].copy()
