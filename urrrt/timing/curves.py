"""Geometric joint-space curves handed to toppra by :mod:`urrrt.timing.retime`.

Two curves, both with the interface of toppra's ``AbstractGeometricPath`` (``curve(s,
order)``, ``path_interval``, ``dof``; toppra only calls these, so :class:`BlendedPath`
needs no toppra import):

* :class:`BlendedPath` -- the checked polyline itself, with a circular arc of
  radius ``R_i`` at interior corner ``i``, tangent to both segments.  The arc
  starts and ends on the segments at distance ``d_i = R_i tan(theta_i / 2)``
  from the corner (``theta_i`` = turning angle) and lies in the triangle spanned by
  those two points and the corner.  Its midpoint is the point closest to the
  corner, at ``delta_i = R_i (1 / cos(theta_i / 2) - 1)``, and no arc point is
  further than ``delta_i`` from the polyline.  Everything else *is* the polyline.
  Parameterised by arc length (``|dq/ds| = 1``), so the curve is C^1;
  its second derivative is 0 on lines, of norm 1 / R_i on arcs, and jumps at
  the breakpoints between them.
* the cubic spline through the waypoints (``toppra.SplineInterpolator``, chord
  length parameter).  It is C^2 but leaves the polyline between waypoints.

All positions are rad, the path parameter ``s`` is rad of joint-space arc length.
"""

from __future__ import annotations

import math

import numpy as np

from urrrt.collision.scene import MAX_DENSE_STATES
from urrrt.errors import RetimeError

#: Turning angles above this (rad) are treated as reversals: no blend, full stop.
MAX_BLEND_TURN = np.pi - 0.05


def blend_radius(
    q_prev: np.ndarray, q: np.ndarray, q_next: np.ndarray, max_deviation: float
) -> float:
    """Largest admissible blend radius at the corner ``q`` (all (6,), rad).

    The tangent points stay within half of each adjacent segment (so neighbouring
    blends never overlap) and the arc passes within ``max_deviation`` (rad) of the
    corner, so it never leaves the polyline by more than that.  Returns 0.0 for a
    reversal (turn > :data:`MAX_BLEND_TURN`) or a straight pass (turn < 1e-9), where no arc is used.
    """
    a, b = q - q_prev, q_next - q
    la, lb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    cos_theta = float(np.clip(a @ b / (la * lb), -1.0, 1.0))
    theta = float(np.arccos(cos_theta))
    if theta < 1e-9 or theta > MAX_BLEND_TURN:
        return 0.0
    half = 0.5 * theta
    r_tangent = 0.5 * min(la, lb) / np.tan(half)
    r_deviation = max_deviation / (1.0 / np.cos(half) - 1.0)
    return float(min(r_tangent, r_deviation))


class BlendedPath:
    """Polyline with circular corner blends, parameterised by arc length.

    Args:
        waypoints: (N, 6) rad, consecutive points distinct.
        radii: (N - 2,) blend radius per interior corner, rad (0 = sharp corner;
            only allowed where the corner is straight, see :func:`blend_radius`).
    """

    def __init__(self, waypoints: np.ndarray, radii: np.ndarray):
        self.waypoints_q = np.array(waypoints, dtype=float)
        self.radii = np.asarray(radii, dtype=float)
        n = len(self.waypoints_q)
        if self.radii.shape != (max(n - 2, 0),):
            raise RetimeError("radii must have one entry per interior corner")
        # Primitives: kind 0 = line (p0, p1, u), kind 1 = arc (A, u1, nrm, R).
        arcs: dict[int, tuple] = {}
        for i in range(1, n - 1):
            R = float(self.radii[i - 1])
            if R <= 0:
                continue
            u1 = _unit(self.waypoints_q[i] - self.waypoints_q[i - 1])
            u2 = _unit(self.waypoints_q[i + 1] - self.waypoints_q[i])
            theta = float(np.arccos(np.clip(u1 @ u2, -1.0, 1.0)))
            d = R * np.tan(0.5 * theta)
            nrm = _unit(u2 - (u2 @ u1) * u1)
            arcs[i] = (
                self.waypoints_q[i] - d * u1,
                u1,
                nrm,
                R,
                theta,
                self.waypoints_q[i] + d * u2,
            )
        kinds: list[int] = []
        data: list[tuple] = []
        segment: list[int] = []  # the waypoint segment a line lies on, -1 for an arc
        s_breaks = [0.0]
        #: For each blended interior corner i: (s0, s1) of its arc.
        self.corner_spans: dict[int, tuple[float, float]] = {}
        p_start = self.waypoints_q[0]
        for i in range(n - 1):
            u = _unit(self.waypoints_q[i + 1] - self.waypoints_q[i])
            arc = arcs.get(i + 1)
            p_end = arc[0] if arc is not None else self.waypoints_q[i + 1]
            length = float(np.linalg.norm(p_end - p_start))
            if length > 1e-12:  # two blends may meet exactly mid-segment
                kinds.append(0)
                data.append((p_start, p_end, u))
                segment.append(i)
                s_breaks.append(s_breaks[-1] + length)
            p_start = self.waypoints_q[i + 1]
            if arc is not None:
                A, u1, nrm, R, theta, B = arc
                kinds.append(1)
                data.append((A, u1, nrm, R))
                segment.append(-1)
                s_breaks.append(s_breaks[-1] + R * theta)
                self.corner_spans[i + 1] = (s_breaks[-2], s_breaks[-1])
                p_start = B
        self._kinds = np.array(kinds)
        self._data = data
        self._segment = segment
        self.s_breaks = np.array(s_breaks)
        # The primitives as (K, ...) arrays for :meth:`__call__`, which evaluates all
        # parameters at once: per primitive k, its start (a line's p0, an arc's A), a
        # line's p1 - p0 and length, its first direction (u, u1), an arc's normal and
        # radius (1 on a line, never used there).
        line = self._kinds == 0
        self._line = line[:, None]
        self._start = np.array([d[0] for d in data]).reshape(-1, 6)
        self._step = np.array([d[1] - d[0] if k == 0 else np.zeros(6)
                               for k, d in zip(kinds, data, strict=True)]).reshape(-1, 6)
        self._length = np.diff(self.s_breaks)
        self._dir = np.array([d[2] if k == 0 else d[1]
                              for k, d in zip(kinds, data, strict=True)]).reshape(-1, 6)
        self._nrm = np.array([np.zeros(6) if k == 0 else d[2]
                              for k, d in zip(kinds, data, strict=True)]).reshape(-1, 6)
        self._radius = np.array([1.0 if k == 0 else d[3]
                                 for k, d in zip(kinds, data, strict=True)])
        #: path parameters (rad) where two lines meet at an angle (a sharp corner: the
        #: curve is not C^1 there)
        self.kinks = np.array([s_breaks[k + 1] for k in range(len(kinds) - 1)
                               if kinds[k] == 0 and kinds[k + 1] == 0
                               and float(data[k][2] @ data[k + 1][2]) < 1.0 - 1e-12])

    @property
    def dof(self) -> int:
        return 6

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self.s_breaks[-1]])

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        """Position (order 0, rad), tangent (1, rad/rad) or second derivative (2, 1/rad)
        at path parameters ``path_positions`` (rad, scalar or (M,), clipped to the
        interval), as (6,) or (M, 6); higher orders are 0.

        Every parameter is evaluated on its primitive at once (numpy over all of them),
        with the same floating-point operations per point as one primitive at a time: a
        line point is ``p0 + frac (p1 - p0)``, a stretch of its planned segment
        (:meth:`line_segments`)."""
        scalar = np.ndim(path_positions) == 0
        s = np.clip(np.atleast_1d(np.asarray(path_positions, dtype=float)), 0.0, self.s_breaks[-1])
        last = len(self._kinds) - 1
        idx = np.clip(np.searchsorted(self.s_breaks, s, side="right") - 1, 0, last)
        line = self._line[idx]
        sig = (s - self.s_breaks[idx])[:, None]
        u1, nrm, R = self._dir[idx], self._nrm[idx], self._radius[idx][:, None]
        phi = sig / R
        if order == 0:
            seg = self._length[idx][:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = np.where(seg > 0, sig / seg, 0.0)
            on_line = self._start[idx] + frac * self._step[idx]
            on_arc = self._start[idx] + R * np.sin(phi) * u1 + R * (1.0 - np.cos(phi)) * nrm
            out = np.where(line, on_line, on_arc)
            out[s >= self.s_breaks[-1]] = self.waypoints_q[-1]
            out[s <= 0.0] = self.waypoints_q[0]
        elif order == 1:
            out = np.where(line, u1, np.cos(phi) * u1 + np.sin(phi) * nrm)
        elif order == 2:
            out = np.where(line, 0.0, (-np.sin(phi) * u1 + np.cos(phi) * nrm) / R)
        else:
            out = np.zeros((len(s), 6))
        return out[0] if scalar else out

    def line_segments(self, s0: float, s1: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """The waypoint segments ``(waypoints[i], waypoints[i + 1])`` (each (6,) rad) whose
        lines hold the curve on ``[s0, s1]`` (rad), in order; [] when it meets an arc.

        Where the curve is a line it is a stretch of a segment of the polyline (the curve
        point is ``p0 + frac (p1 - p0)`` on a line from a waypoint or arc end to the next),
        so a proof that those whole segments are free covers the curve on [s0, s1].
        """
        last = len(self._kinds) - 1
        k0 = min(max(int(np.searchsorted(self.s_breaks, s0, side="right")) - 1, 0), last)
        k1 = min(max(int(np.searchsorted(self.s_breaks, s1, side="left")) - 1, k0), last)
        if any(self._kinds[k] != 0 for k in range(k0, k1 + 1)):
            return []
        wp = self.waypoints_q
        return [(wp[self._segment[k]], wp[self._segment[k] + 1]) for k in range(k0, k1 + 1)]

    def max_abs_velocity(self, s: np.ndarray) -> np.ndarray:
        """Exact maximum of every ``|dq_j/ds|`` over each interval of ``s``.

        A line's derivative is constant.  On an arc, ``dq_j/ds = u1_j cos(phi) +
        nrm_j sin(phi)`` (phi = arc length / R in [0, theta], theta < pi) is a sinusoid of
        amplitude ``hypot(u1_j, nrm_j)`` whose one extremum in [0, pi) is at
        ``phi* = atan2(nrm_j, u1_j) mod pi``: the maximum over a sub-arc is at its ends, or
        the amplitude when it contains phi*.

        Args:
            s: (M,) increasing path parameters, rad.

        Returns:
            (M - 1, 6): row i is the maximum over [s[i], s[i + 1]].
        """
        s = np.asarray(s, dtype=float)
        out = np.zeros((len(s) - 1, 6))
        for k in range(len(self._kinds)):
            b0, b1 = self.s_breaks[k], self.s_breaks[k + 1]
            lo = max(int(np.searchsorted(s, b0, side="right")) - 1, 0)
            hi = min(int(np.searchsorted(s, b1, side="left")), len(s) - 1)
            if hi <= lo:
                continue
            if self._kinds[k] == 0:
                out[lo:hi] = np.maximum(out[lo:hi], np.abs(self._data[k][2]))
                continue
            _, u1, nrm, R = self._data[k]
            phi_a = (np.clip(s[lo:hi], b0, b1) - b0)[:, None] / R
            phi_b = (np.clip(s[lo + 1:hi + 1], b0, b1) - b0)[:, None] / R
            ends = np.maximum(np.abs(np.cos(phi_a) * u1 + np.sin(phi_a) * nrm),
                              np.abs(np.cos(phi_b) * u1 + np.sin(phi_b) * nrm))
            peak = np.mod(np.arctan2(nrm, u1), np.pi)
            inside = (phi_a <= peak) & (peak <= phi_b)
            value = np.where(inside, np.hypot(u1, nrm), ends)
            out[lo:hi] = np.maximum(out[lo:hi], value)
        return out

    def curvature(self, s: np.ndarray) -> np.ndarray:
        """Largest ``|d^2q/ds^2|`` (L2 norm, 1/rad) over each interval of ``s``: 1 / R_i where
        the interval meets arc i, 0 where it lies on lines only, inf where a kink
        (:attr:`kinks`) lies inside it.

        Args:
            s: (M,) increasing path parameters, rad.

        Returns:
            (M - 1,) 1/rad.
        """
        s = np.asarray(s, dtype=float)
        out = np.zeros(max(len(s) - 1, 0))
        for k in np.flatnonzero(self._kinds == 1):
            b0, b1 = self.s_breaks[k], self.s_breaks[k + 1]
            meets = (s[:-1] < b1) & (s[1:] > b0)
            out[meets] = np.maximum(out[meets], 1.0 / self._data[k][3])
        for b in self.kinks:
            out[(s[:-1] < b) & (s[1:] > b)] = np.inf
        return out

    def nodes(self, max_arc_step) -> np.ndarray:
        """Path parameters (rad) of the breakpoints, with every arc cut into equal steps of
        at most ``max_arc_step(curvature)`` rad (a function of 1 / R, in 1/rad)."""
        pts = [self.s_breaks[:1]]
        for k in range(len(self._kinds)):
            s0, s1 = self.s_breaks[k], self.s_breaks[k + 1]
            m = 1 if self._kinds[k] == 0 else max(
                1, math.ceil((s1 - s0) / max_arc_step(1.0 / self._data[k][3])))
            pts.append(np.linspace(s0, s1, m + 1)[1:])
        return np.concatenate(pts)

    def gridpoints(self, ds: float, dphi: float = 0.05, eps: float = 1e-7,
                   line_ds: float | None = None) -> np.ndarray:
        """Toppra gridpoints: lines at <= line_ds (default ds), arcs at <= min(ds, R dphi) rad.

        The second derivative jumps at every breakpoint b.  toppra imposes the
        constraints at gridpoints, so b gets a twin at ``b - eps``: the stage ending
        there is checked with the curvature of the primitive it lies on, and b
        itself with the curvature of the primitive that starts there.
        """
        pts = [np.array([0.0])]
        for k in range(len(self._kinds)):
            s0, s1 = self.s_breaks[k], self.s_breaks[k + 1]
            h = (ds if line_ds is None else line_ds) if self._kinds[k] == 0 else min(
                ds, self._data[k][3] * dphi)
            m = max(1, int(np.ceil((s1 - s0) / h)))
            grid = np.linspace(s0, s1, m + 1)[1:]
            if k + 1 < len(self._kinds) and s1 - s0 > 4 * eps:
                grid = np.concatenate([grid[:-1], [s1 - eps, s1]])
            pts.append(grid)
        return np.unique(np.concatenate(pts))


def chord_parameter(waypoints: np.ndarray) -> np.ndarray:
    """(N,) cumulative joint-space chord length of (N, 6) waypoints, rad."""
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def spline_path(waypoints: np.ndarray):
    """Not-a-knot cubic spline through (N, 6) waypoints (rad), chord-length parameter
    (a ``toppra.SplineInterpolator``)."""
    import toppra  # toppra (and the matplotlib it imports) only when a spline is asked for

    return toppra.SplineInterpolator(chord_parameter(waypoints), waypoints)


def curvature(curve, s: np.ndarray) -> np.ndarray:
    """Largest ``|d^2q/ds^2|`` (L2 norm, 1/rad) over each interval of ``s`` on ``curve``.

    A :class:`BlendedPath` gives it exactly (:meth:`BlendedPath.curvature`).  On a cubic
    spline each ``d^2q_j/ds^2`` is linear between knots, so its largest magnitude on an
    interval is at an end of the interval or at a knot inside it; the L2 norm of the
    per-joint maxima bounds the vector's norm.

    Args:
        curve: a :class:`BlendedPath` or a ``toppra.SplineInterpolator``.
        s: (M,) increasing path parameters, rad.

    Returns:
        (M - 1,) 1/rad.
    """
    if isinstance(curve, BlendedPath):
        return curve.curvature(s)
    s = np.asarray(s, dtype=float)
    knots = np.asarray(curve.ss_waypoints, dtype=float)
    at_s, at_knots = np.abs(curve(s, 2)), np.abs(curve(knots, 2))
    worst = np.maximum(at_s[:-1], at_s[1:])
    first = np.searchsorted(knots, s[:-1], side="right")
    last = np.searchsorted(knots, s[1:], side="left")
    for i in np.flatnonzero(last > first):
        worst[i] = np.maximum(worst[i], at_knots[first[i]:last[i]].max(axis=0))
    return np.linalg.norm(worst, axis=1)


def kinks(curve) -> np.ndarray:
    """Path parameters (rad) where ``curve`` is not C^1 (none on a spline)."""
    return curve.kinks if isinstance(curve, BlendedPath) else np.zeros(0)


def curve_nodes(curve, max_step) -> np.ndarray:
    """Path parameters (rad) from the start to the end of ``curve``: its breakpoints
    (knots), cut so that no step on a curved stretch exceeds ``max_step(curvature)`` rad.

    Args:
        curve: a :class:`BlendedPath` or a ``toppra.SplineInterpolator``.
        max_step: function of a curvature bound (1/rad) giving the longest step, rad.
    """
    if isinstance(curve, BlendedPath):
        return curve.nodes(max_step)
    knots = np.asarray(curve.ss_waypoints, dtype=float)
    kappa = curvature(curve, knots)
    parts = [knots[:1]]
    for i in range(len(knots) - 1):
        m = 1 if kappa[i] <= 0.0 else max(1, math.ceil((knots[i + 1] - knots[i])
                                                         / max_step(kappa[i])))
        parts.append(np.linspace(knots[i], knots[i + 1], m + 1)[1:])
    return np.concatenate(parts)


def sample_curve(curve, step: float,
                 max_samples: int = MAX_DENSE_STATES) -> tuple[np.ndarray, np.ndarray]:
    """Sample a curve uniformly in s so that no joint moves more than ``step`` rad between samples.

    Args:
        curve: a toppra geometric path, parameter in rad.
        step: largest joint step between samples, rad.
        max_samples: the most samples (default: what one dense check visits at most).

    Returns:
        (M,) path parameters and (M, 6) positions, rad, both ends included.

    Raises:
        RetimeError: more than ``max_samples`` samples would be needed (checked before
            they are allocated).
    """
    s0, s1 = curve.path_interval
    n = max(2, math.ceil((s1 - s0) / step) + 1)
    best = None
    for _ in range(8):
        if n > max_samples:
            raise RetimeError(
                f"a curve of {s1 - s0:.4g} rad needs more than {max_samples} samples at "
                f"{step:g} rad to be checked; shorten the path (shortcut it, or split the "
                "motion)"
            )
        s = np.linspace(s0, s1, n)
        q = curve(s)
        worst = float(np.max(np.abs(np.diff(q, axis=0))))
        if worst <= step:
            best = (s, q)
            if worst > 0.8 * step:
                return best
        elif best is not None:
            return best
        n = max(2, math.ceil((n - 1) * worst / (0.9 * step)) + 1)
    if best is None:  # pragma: no cover - the spacing converges geometrically
        raise RetimeError("curve could not be sampled finely enough")
    return best


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)
