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

A chord is checked with the smallest margin of the ladder ``DEVIATION_MARGIN x 2^-k``
that covers its own deviation bound.  A curved chord that fails is split (at the
middle node, or an interval into finer chords), which quarters its deviation and so its
margin, until it passes or :data:`MAX_SPLIT_DEPTH` is reached: a link passing closer
than 1 mm to another (the UR5's ee_link box 0.5-2 mm from forearm_link on the legacy
demo) is proven with a margin below that distance.  A straight stretch that the checker
cannot prove is given to :meth:`ChordChecker.check_line`: it lies on a segment of the
planned polyline, and the whole segment (what the planner certified) is checked, then
the stretch with a bisection that may go down to :data:`FINE_MIN_STEP`; only if both
fail (and the caller asks for it) is it checked densely.

A trajectory's samples lie on its pieces (``q[k] = piece(s[k])``, checked to
:data:`SAMPLE_TOL`), so the chords between consecutive samples -- what a controller
streams -- lie in the same convex tube of radius ``delta`` around the covering chord,
and are proven with the curve.  Covering chords end at samples; where one interval
between two samples is split, the straight step between the samples is proven as a
segment of its own.

A curve's proof (:func:`prove_curve`) is kept as a :class:`CurveProof`: the chords, their
deviation bounds and margins.  A straight step between two points of the curve that
leaves it by ``d`` is inside the proven tube of every chord whose span it meets with
``d <= margin / lever - deviation``; :func:`urrrt.timing.verify.certify_trajectory` uses
that (:meth:`CurveProof.covers`) for the steps between samples and proves the others.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from urrrt.collision.checker import MotionChecker
from urrrt.collision.scene import Scene
from urrrt.timing.curves import BlendedPath, curvature, curve_nodes, kinks

log = logging.getLogger(__name__)

#: Largest margin (m) a curved chord is certified with; the margins used are this times
#: 2^-k, the smallest that covers the chord's deviation (k <= :data:`MAX_HALVINGS`).
DEVIATION_MARGIN = 1e-3
#: Halvings of DEVIATION_MARGIN in the margin ladder (the smallest margin is 0.95 nm).
MAX_HALVINGS = 20
#: Times a curved chord that fails is split before it is given up: each split quarters
#: its deviation bound (1 mm down to 15 nm of margin).
MAX_SPLIT_DEPTH = 8
#: Largest distance (rad, L2) of a trajectory sample from its curve point counted as on it;
#: it is added to the chord's deviation.
SAMPLE_TOL = 1e-9
#: Fraction of DEVIATION_MARGIN the curvature term of a merged chord may use (the rest
#: covers SAMPLE_TOL).
_BUDGET = 0.9
#: Joint step of every dense exact check: the benchmark's validation step, and the last
#: resort of :meth:`ChordChecker.check_line`, rad.
DENSE_STEP = 0.005
#: Smallest joint step (rad) of the bisection :meth:`ChordChecker.check_line` retries a
#: straight stretch with (the scene's checker stops at its ``min_step``, 1e-3 rad).
FINE_MIN_STEP = 1e-5
#: Chords certified between two looks at the clock.
_CLOCK_EVERY = 64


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
        #: straight stretches :meth:`check_line` proved through their planned segments
        self.segment_lines_used = 0
        #: straight stretches :meth:`check_line` proved with the fine bisection
        self.fine_lines_used = 0
        if source is None:
            self.base = scene.checker
        else:
            self.base = source if source.scene is scene else source.derived(scene)
        weight = self.base.model.pairs.weight
        #: largest |W[p]|_2 over the pairs, m/rad (0 without pairs)
        self.lever = float(np.linalg.norm(weight, axis=1).max()) if len(weight) else 0.0
        self._margins: dict[float, MotionChecker] = {}
        self._fine: MotionChecker | None = None
        self._segments: dict[bytes, bool] = {}

    def margin(self, deviation: float) -> float | None:
        """The margin (m) a chord leaving the curve by ``deviation`` rad is checked with:
        0 for 0, else the smallest ``DEVIATION_MARGIN x 2^-k`` (k <= MAX_HALVINGS) that
        covers ``lever x deviation``; None above DEVIATION_MARGIN (the chord must be split:
        a larger margin would soon exceed the smallest distance of the arm's own links,
        19.8 mm between the UR5's wrist_2_link and ee_link)."""
        need = self.lever * deviation
        if need <= 0.0:
            return 0.0
        if need > DEVIATION_MARGIN:
            return None
        k = min(int(math.log2(DEVIATION_MARGIN / need)), MAX_HALVINGS)
        while k > 0 and math.ldexp(DEVIATION_MARGIN, -k) < need:
            k -= 1
        return math.ldexp(DEVIATION_MARGIN, -k)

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
            self._margins[margin] = self.base.derived(margin=margin)
        return self._margins[margin].check_motion(q_a, q_b)

    def check_line(self, q_a: np.ndarray, q_b: np.ndarray,
                   segments: list[tuple[np.ndarray, np.ndarray]] | tuple = ()) -> bool:
        """The last word on a straight stretch q_a -> q_b (rad) that :meth:`check` could not
        prove at margin 0.

        In order: the planned ``segments`` it lies on (pairs of
        (6,) rad ends, each proven whole, once per checker: a stretch of a segment proven
        free is free); the stretch with a bisection that goes down to
        :data:`FINE_MIN_STEP` (the checker stops at 1e-3 rad, where a link passes within
        about a millimetre of another); then -- with ``dense_lines`` -- the dense exact
        check of this scene at :data:`DENSE_STEP` rad, counted in :attr:`dense_lines_used`.

        The planner certified each segment of its path, but a stretch of one is not always
        certified again: the bisection starts from other nodes and stops at ``min_step``
        where a bound stays negative (seen on the legacy demo: ee_link 0.5-2 mm from
        forearm_link, a self pair, never padded).
        """
        if self.segments_free(segments):
            self.segment_lines_used += 1
            return True
        if self._fine is None:
            self._fine = self.base.derived(min_step=FINE_MIN_STEP)
        if self._fine.check_motion(q_a, q_b):
            self.fine_lines_used += 1
            return True
        if not self.dense_lines:
            return False
        self.dense_lines_used += 1
        log.info("a straight stretch the checker cannot prove free is checked densely at "
                 "%g rad (no padding)", DENSE_STEP)
        return bool(self.scene.unpadded().dense_check(np.array([q_a, q_b]), DENSE_STEP).ok)

    def segments_free(self, segments: list[tuple[np.ndarray, np.ndarray]] | tuple) -> bool:
        """Whether every segment (pair of (6,) rad ends) is certified free at margin 0
        (False for none); each verdict is kept, so a segment is certified once."""
        if not len(segments):
            return False
        for q_a, q_b in segments:
            key = np.concatenate([q_a, q_b]).tobytes()
            if key not in self._segments:
                self._segments[key] = self.check(q_a, q_b, 0.0)
            if not self._segments[key]:
                return False
        return True

    def known_free(self, segments: list[tuple[np.ndarray, np.ndarray]] | tuple) -> bool:
        """Whether every segment is already known free (by :meth:`segments_free`); no check."""
        return bool(len(segments)) and all(
            self._segments.get(np.concatenate([a, b]).tobytes(), False) for a, b in segments)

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
                  deadline: float = math.inf, fallback: ChordChecker | None = None,
                  depth: int = 0, record: list | None = None) -> Uncertified | None:
    """Prove ``curve`` free between the nodes ``s`` (and, with ``q``, the chords between
    consecutive points ``q``); see the module docstring.

    Consecutive nodes are merged into one chord while its deviation bound stays within
    :data:`DEVIATION_MARGIN` (a stretch of lines, any length, is one chord); a chord
    ends at every kink of the curve, and an interval with a kink inside is never proven.
    A curved chord that fails is split at its middle node; a single interval into finer
    chords (:func:`_split`), at most :data:`MAX_SPLIT_DEPTH` times.

    Args:
        checker: the scene's :class:`ChordChecker`.
        curve: ``curve(s, order)``, a BlendedPath or toppra spline, rad.
        s: (M >= 2,) increasing path parameters, rad.
        q: (M, 6) points that should lie on the curve at ``s`` (rad), or None.
        deadline: ``time.perf_counter()`` value after which :class:`TimeoutError` is raised.
        fallback: a straight chord ``checker`` cannot prove is given to its
            :meth:`ChordChecker.check_line` (retiming: the unpadded scene).
        depth: splits already made above these nodes.
        record: a list to append every proven chord to, as ``(s0, s1, deviation,
            margin)`` (rad, rad, rad, m: the curve on [s0, s1] is within ``deviation`` of
            the chord, certified free with ``margin`` m more than the padding), or None.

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
    checks = [0]
    tried = [0.0]

    def prove(i: int, j: int) -> bool:
        """Whether the chord of nodes i..j (covering the point chords between them) is
        proven, splitting it where a curved chord fails."""
        if checks[0] % _CLOCK_EVERY == 0 and time.perf_counter() > deadline:
            raise TimeoutError("certification stopped at its deadline")
        checks[0] += 1
        k_max = float(kappa[i:j].max())
        if not math.isfinite(k_max):
            return False
        deviation = k_max * (s[j] - s[i]) ** 2 / 8.0 + float(eps[i:j + 1].max())
        margin = checker.margin(deviation)
        if margin == 0.0:  # a straight stretch: no finer chord is closer to it
            tried[0] = 0.0
            segments = _segments(curve, s[i], s[j])
            if not (checker.known_free(segments) or checker.check(c[i], c[j], 0.0) or
                    checker.segments_free(segments) or (
                        fallback is not None and fallback.check_line(c[i], c[j], segments))):
                return False
            if record is not None:
                record.append((float(s[i]), float(s[j]), deviation, 0.0))
            return True
        if margin is not None:
            tried[0] = margin
            if checker.check(c[i], c[j], margin):
                if record is not None:
                    record.append((float(s[i]), float(s[j]), deviation, margin))
                return True
        if j - i >= 2:
            mid = (i + j) // 2
            return prove(i, mid) and prove(mid, j)
        tried[0] = DEVIATION_MARGIN if margin is None else margin
        return _split(checker, curve, s[i], s[j], k_max, q, i, deadline, fallback, depth,
                      record)

    m = len(s)
    # The merge visits every node (every sample in a trajectory's proof): on Python floats.
    s_list, kappa_list, stop_list = s.tolist(), kappa.tolist(), stop.tolist()
    i = 0
    while i < m - 1:
        j, k_max = i + 1, kappa_list[i]
        while j < m - 1 and not stop_list[j]:
            k_next = max(k_max, kappa_list[j])
            if k_next > 0.0 and (s_list[j + 1] - s_list[i]) > checker.step(k_next):
                break
            k_max, j = k_next, j + 1
        if not prove(i, j):
            return Uncertified(i, j, float(s[i]), float(s[j]), tried[0])
        i = j
    return None


def _segments(curve, s0: float, s1: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The planned segments whose lines hold ``curve`` on [s0, s1] (none on a spline)."""
    return curve.line_segments(s0, s1) if isinstance(curve, BlendedPath) else []


def _split(checker: ChordChecker, curve, s0: float, s1: float, kappa: float,
           q: np.ndarray | None, i: int, deadline: float,
           fallback: ChordChecker | None, depth: int, record: list | None = None) -> bool:
    """One interval whose chord could not be proven: the curve on [s0, s1] as finer chords
    (at least two, each within the margin ladder), and the straight step between the two
    points ``q[i], q[i + 1]`` (when given) as a segment of its own."""
    if not math.isfinite(kappa) or depth >= MAX_SPLIT_DEPTH:
        return False
    if q is not None and not (checker.check(q[i], q[i + 1], 0.0) or (
            fallback is not None and fallback.check_line(q[i], q[i + 1]))):
        return False
    n = max(2, math.ceil((s1 - s0) / checker.step(kappa)))
    return certify_nodes(checker, curve, np.linspace(s0, s1, n + 1), None, deadline,
                         fallback, depth + 1, record) is None


def certify_curve(checker: ChordChecker, curve, deadline: float = math.inf,
                  fallback: ChordChecker | None = None) -> Uncertified | None:
    """Prove a whole curve free: :func:`certify_nodes` on its breakpoints, curved stretches
    cut to the chord length :data:`DEVIATION_MARGIN` covers."""
    proof = prove_curve(checker, curve, deadline, fallback)
    return proof if isinstance(proof, Uncertified) else None


def prove_curve(checker: ChordChecker, curve, deadline: float = math.inf,
                fallback: ChordChecker | None = None) -> CurveProof | Uncertified:
    """:func:`certify_curve`, returning what it proved: the :class:`CurveProof` of every
    chord, or the first :class:`Uncertified` chord."""
    chords: list = []
    failed = certify_nodes(checker, curve, curve_nodes(curve, checker.step), None, deadline,
                           fallback, record=chords)
    if failed is not None:
        return failed
    a = np.array(sorted(chords), dtype=float).reshape(-1, 4)
    return CurveProof(curve, checker.scene, checker.lever, a[:, 0], a[:, 1], a[:, 2], a[:, 3])


@dataclass(frozen=True, eq=False)
class CurveProof:
    """What :func:`prove_curve` proved about one curve object: chords that tile it, each
    certified free on ``scene`` with a margin that covers the curve's deviation from it.

    A chord certified with margin m keeps every configuration within ``m / lever`` rad
    (L2) of it free with the padding (the lever-arm bound of the module docstring).  So
    any point within ``slack = m / lever - deviation`` of the curve on the chord's span is
    free too -- in particular a straight step between two points of the curve that leaves
    it by less than the slack (:meth:`covers`).  A straight chord (margin 0) has no slack.

    Attributes:
        curve: the curve proven (the object itself: a proof is only used for it).
        scene: the scene it was proven on (its padding, >= 0, was applied).
        lever: the |W[p]|_2 bound used, m/rad.
        s0, s1: (C,) spans of the chords, rad, sorted.
        deviation: (C,) bounds of the curve's distance from each chord, rad.
        margin: (C,) margin each chord was certified with, m.
    """

    curve: object
    scene: Scene
    lever: float
    s0: np.ndarray
    s1: np.ndarray
    deviation: np.ndarray
    margin: np.ndarray

    def holds_for(self, curve, scene) -> bool:
        """Whether this proves ``curve`` (the same object) free on ``scene.unpadded()``:
        proven on the same geometry (the same unpadded scene) with a padding >= 0, and
        its chords tile the curve's whole interval."""
        end = float(curve.path_interval[1])
        return (self.curve is curve and self.scene.padding >= 0.0
                and self.scene.unpadded() is scene.unpadded() and len(self.s0) > 0
                and self.s0[0] == 0.0 and self.s1[-1] == end
                and bool(np.all(self.s0[1:] == self.s1[:-1])))

    def covers(self, s: np.ndarray, deviation: np.ndarray, lever: float,
               max_overlap: int = 16) -> np.ndarray:
        """(M - 1,) whether each straight step between points of the curve at ``s`` (M,)
        increasing rad, that leaves it by at most ``deviation`` (M - 1,) rad, is inside the
        proven tube: within the slack of every chord its span meets (lever: the larger of
        this proof's and the caller's, m/rad).  A step that meets more than
        ``max_overlap`` chords is reported as not covered (the caller proves it)."""
        lever = max(lever, self.lever)
        with np.errstate(divide="ignore", invalid="ignore"):
            slack = np.where(self.margin > 0.0, self.margin / lever - self.deviation,
                             np.where(self.margin == 0.0, 0.0, -np.inf))
        first = np.searchsorted(self.s1, s[:-1], side="right")  # first chord ending after
        last = np.searchsorted(self.s0, s[1:], side="left") - 1  # last chord starting before
        last = np.maximum(last, first)  # a step of zero length on a chord boundary
        n = len(slack)
        ok = (first < n) & (last - first < max_overlap)
        worst = np.full(len(first), np.inf)
        widest = int(np.max(np.where(ok, last - first, 0), initial=0)) + 1
        for k in range(min(widest, max_overlap)):
            c = first + k
            use = ok & (c <= last)
            worst[use] = np.minimum(worst[use], slack[np.minimum(c[use], n - 1)])
        return ok & (deviation <= worst)
