"""Certified collision checks of a joint-space curve and of the trajectory sampled on it.

Both go through the scene's certified motion checker
(:class:`urrrt.collision.checker.MotionChecker`, see docs/collision.md), never through
dense sampling.  A curve ``c(s)`` (rad, s = path parameter in rad) is covered by
chords between nodes ``s_0 < s_1 < ... < s_m``:

* where ``|c''(s)| <= kappa`` (L2, 1/rad) on ``[s_i, s_j]``, the curve lies within
  ``delta = kappa (s_j - s_i)^2 / 8`` rad (L2) of the chord ``c(s_i) -> c(s_j)``: the error
  ``e`` of linear interpolation vanishes at both ends and ``|e''| <= kappa``, so
  ``|e(s)| <= kappa (s - s_i)(s_j - s) / 2``;
* a configuration within ``delta`` of a chord point moves any point of a collision pair
  ``p`` by at most ``|W[p]|_2 delta`` (the lever-arm rows of docs/collision.md, by
  Cauchy-Schwarz on ``W[p] . |dq|``);
* so a chord certified free with a margin ``m >= max_p |W[p]|_2 delta`` added to every
  pair's padding -- self pairs included -- proves the curve between its ends free with
  the padding.  On lines (``kappa = 0``) the chord *is* the curve and is checked with no
  margin.

A trajectory's samples lie on its pieces (``q[k] = piece(s[k])``, checked to
:data:`SAMPLE_TOL`), so the chords between consecutive samples -- what a controller
streams -- lie in the same convex tube of radius ``delta`` around the covering chord,
and are proven with the curve.  The margin is :data:`DEVIATION_MARGIN`; where two
consecutive samples are so far apart on a curved stretch that their chord leaves the
curve by more, the curve between them is proven with finer chords and the straight
step between the samples as a segment of its own.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from urrrt.collision import kernels as kn
from urrrt.collision.checker import CheckerStats, MotionChecker
from urrrt.timing.curves import curvature, curve_nodes, kinks

log = logging.getLogger(__name__)

#: Margin (m) a curved chord is certified with: the curve may leave the chord by up to
#: this much at the largest lever arm.
DEVIATION_MARGIN = 1e-3
#: Largest distance (rad, L2) of a trajectory sample from its curve point counted as on it;
#: it is added to the chord's deviation.
SAMPLE_TOL = 1e-9
#: Fraction of DEVIATION_MARGIN the curvature term may use (the rest covers SAMPLE_TOL).
_BUDGET = 0.9
#: Joint step of the dense exact check of a straight stretch the checker cannot prove, rad
#: (the benchmark's validation step).
DENSE_LINE_STEP = 0.005
#: Chords certified between two looks at the clock.
_CLOCK_EVERY = 64


def derived_checker(checker: MotionChecker, scene=None, margin: float = 0.0) -> MotionChecker:
    """A checker for ``scene`` -- the robot, obstacles and tool of ``checker.scene`` with
    its own padding -- in which every pair, self pairs included, must also keep
    ``margin`` m more than its padding.

    Padding enters a checker only through its pairs' padding and coal's security margin
    (docs/collision.md), so the copy shares ``checker``'s packed robot, obstacles, hulls
    and surface (read-only) and has its own pair padding and workspace.  For the same
    scene it shares ``checker``'s pinocchio/coal data too (each coal query sets the
    placements first; like ``checker``, it is for one thread); for another scene it has
    data whose security margin is that scene's padding.  Its coal fallback stays sound: a
    pair coal finds apart is given ``distance - padding - margin``, which blocks the
    motion when it is not positive.

    Args:
        checker: a built checker.  scene: default ``checker.scene``.  margin: >= 0, m.

    Raises:
        ValueError: ``scene`` has other collision pairs than ``checker.scene``.
    """
    scene = checker.scene if scene is None else scene
    pairs = checker.model.pairs
    if scene.pair_table.n_pairs != checker.scene.pair_table.n_pairs:
        raise ValueError("the scene's collision pairs differ from the checker's")
    padding = np.where(pairs.kind == kn.PAIR_SELF, 0.0, scene.padding) + float(margin)
    out = copy.copy(checker)
    out.scene = scene
    out.model = checker.model._replace(pairs=pairs._replace(padding=padding))
    out._work = kn.make_workspace(out.model, out.max_nodes)
    out._args = kn.pack_args(out.model, out._work)
    if scene is not checker.scene:
        out._exact = scene.queries()
    out.stats = CheckerStats()
    out.reset_stats()
    return out


class ChordChecker:
    """The certified checker of one scene at margin 0 and at the margins a curve needs.

    Args:
        scene: the :class:`urrrt.collision.scene.Scene` whose padding applies.
        source: a built checker of a scene with the same geometry (another padding)
            whose packing is reused (default: ``scene.checker``, built on first use).
        dense_lines: see :meth:`check_line`.
    """

    def __init__(self, scene, source: MotionChecker | None = None, *,
                 dense_lines: bool = False) -> None:
        self.scene = scene
        #: whether :meth:`check_line` falls back to a dense exact check
        self.dense_lines = dense_lines
        #: straight stretches :meth:`check_line` checked densely
        self.dense_lines_used = 0
        if source is None:
            self.base = scene.checker
        else:
            self.base = source if source.scene is scene else derived_checker(source, scene)
        weight = self.base.model.pairs.weight
        #: largest |W[p]|_2 over the pairs, m/rad (0 without pairs)
        self.lever = float(np.linalg.norm(weight, axis=1).max()) if len(weight) else 0.0
        self._margins: dict[float, MotionChecker] = {}

    def margin(self, deviation: float) -> float | None:
        """The margin (m) a chord leaving the curve by ``deviation`` rad is checked with:
        0 for 0, DEVIATION_MARGIN where it covers ``lever x deviation``, else None (the
        chord must be split: a larger margin would soon exceed the smallest distance of
        the arm's own links, 19.8 mm between the UR5's wrist_2_link and ee_link)."""
        need = self.lever * deviation
        if need <= 0.0:
            return 0.0
        return DEVIATION_MARGIN if need <= DEVIATION_MARGIN else None

    def step(self, kappa: float) -> float:
        """Longest chord (rad of s) whose deviation at curvature kappa (1/rad) is covered by
        :data:`DEVIATION_MARGIN` (with room for :data:`SAMPLE_TOL`)."""
        if kappa <= 0.0 or self.lever <= 0.0:
            return math.inf
        return math.sqrt(8.0 * _BUDGET * DEVIATION_MARGIN / (self.lever * kappa))

    def check(self, q_a: np.ndarray, q_b: np.ndarray, margin: float) -> bool:
        """True only if the segment q_a -> q_b (rad) is certified free with ``margin`` m."""
        if margin <= 0.0:
            return self.base.check_motion(q_a, q_b)
        if margin not in self._margins:
            self._margins[margin] = derived_checker(self.base, margin=margin)
        return self._margins[margin].check_motion(q_a, q_b)

    def check_line(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        """The last word on a straight stretch of a curve that another checker could not
        prove: certified here, else -- with ``dense_lines`` -- the dense exact check of
        this scene at :data:`DENSE_LINE_STEP` rad, counted in :attr:`dense_lines_used`.

        A straight stretch of a retimed curve lies on a segment of the planned path.  The
        planner certified that segment, but a stretch of it (the shortcut cuts segments
        at interpolated points) is not always certified again: the checker's bisection
        starts from other nodes, and stops at ``min_step`` where a hull bound stays
        negative (seen on the demo: forearm_link 10.3 mm from the wall, unpadded).
        """
        if self.check(q_a, q_b, 0.0):
            return True
        if not self.dense_lines:
            return False
        self.dense_lines_used += 1
        log.info("a straight stretch the checker cannot prove free is checked densely at "
                 "%g rad (no padding)", DENSE_LINE_STEP)
        return bool(self.scene.unpadded().dense_check(np.array([q_a, q_b]),
                                                      DENSE_LINE_STEP).ok)

    def sphere_bounds(self, q: np.ndarray) -> np.ndarray:
        """(P,) m: lower bounds of (distance - padding) of every pair at q (6,) rad."""
        return self.base.sphere_bounds(q)


@dataclass(frozen=True)
class Uncertified:
    """The first chord that could not be certified.

    Attributes:
        first, last: node indices of its ends.
        s0, s1: their path parameters, rad.
        margin_m: the margin it was checked with, m.
    """

    first: int
    last: int
    s0: float
    s1: float
    margin_m: float


def certify_nodes(checker: ChordChecker, curve, s: np.ndarray, q: np.ndarray | None = None,
                  deadline: float = math.inf,
                  fallback: ChordChecker | None = None) -> Uncertified | None:
    """Prove ``curve`` free between the nodes ``s`` (and, with ``q``, the chords between
    consecutive points ``q``); see the module docstring.

    Consecutive nodes are merged into one chord while its deviation bound stays within
    :data:`DEVIATION_MARGIN` (a stretch of lines, any length, is one chord); a chord
    ends at every kink of the curve, and an interval with a kink inside is never proven.

    Args:
        checker: the scene's :class:`ChordChecker`.
        curve: ``curve(s, order)``, a BlendedPath or toppra spline, rad.
        s: (M >= 2,) increasing path parameters, rad.
        q: (M, 6) points that should lie on the curve at ``s`` (rad), or None.
        deadline: ``time.perf_counter()`` value after which :class:`TimeoutError` is raised.
        fallback: a straight chord ``checker`` cannot prove is given to its
            :meth:`ChordChecker.check_line` (retiming: the unpadded scene).

    Returns:
        None when every chord is certified, else the first :class:`Uncertified` chord.

    Raises:
        ValueError: a point of ``q`` lies more than :data:`SAMPLE_TOL` off the curve.
        TimeoutError: the deadline passed.
    """
    s = np.asarray(s, dtype=float)
    c = curve(s)
    eps = np.zeros(len(s))
    if q is not None:
        eps = np.linalg.norm(np.asarray(q, dtype=float) - c, axis=1)
        if float(eps.max()) > SAMPLE_TOL:
            k = int(np.argmax(eps))
            raise ValueError(f"point {k} lies {eps[k]:.3g} rad off the curve (> {SAMPLE_TOL:g})")
    kappa = curvature(curve, s)
    stop = np.isin(s, kinks(curve))
    m = len(s)
    i, n_chords = 0, 0
    while i < m - 1:
        j, k_max = i + 1, float(kappa[i])
        while j < m - 1 and not stop[j]:
            k_next = max(k_max, float(kappa[j]))
            if k_next > 0.0 and (s[j + 1] - s[i]) > checker.step(k_next):
                break
            k_max, j = k_next, j + 1
        deviation = k_max * (s[j] - s[i]) ** 2 / 8.0 + float(eps[i:j + 1].max())
        margin = checker.margin(deviation)
        if n_chords % _CLOCK_EVERY == 0 and time.perf_counter() > deadline:
            raise TimeoutError("certification stopped at its deadline")
        if margin is None:  # one interval, too curved for the margin (j == i + 1)
            ok = _split(checker, curve, s[i], s[j], k_max, q, i, deadline, fallback)
            margin = DEVIATION_MARGIN
        else:
            ok = checker.check(c[i], c[j], margin)
        if not ok and margin == 0.0 and fallback is not None:
            ok = fallback.check_line(c[i], c[j])
        if not ok:
            return Uncertified(i, j, float(s[i]), float(s[j]), margin)
        n_chords += 1
        i = j
    return None


def _split(checker: ChordChecker, curve, s0: float, s1: float, kappa: float,
           q: np.ndarray | None, i: int, deadline: float,
           fallback: ChordChecker | None) -> bool:
    """An interval whose chord leaves the curve by more than the margin covers: the
    curve on [s0, s1] as finer chords, and the straight step between the two points
    ``q[i], q[i + 1]`` (when given) as a segment of its own."""
    if not math.isfinite(kappa):
        return False
    n = max(2, math.ceil((s1 - s0) / checker.step(kappa)))
    if q is not None and not checker.check(q[i], q[i + 1], 0.0):
        return False
    return certify_nodes(checker, curve, np.linspace(s0, s1, n + 1), None, deadline,
                         fallback) is None


def certify_curve(checker: ChordChecker, curve, deadline: float = math.inf,
                  fallback: ChordChecker | None = None) -> Uncertified | None:
    """Prove a whole curve free: :func:`certify_nodes` on its breakpoints, curved stretches
    cut to the chord length :data:`DEVIATION_MARGIN` covers."""
    return certify_nodes(checker, curve, curve_nodes(curve, checker.step), None, deadline,
                         fallback)
