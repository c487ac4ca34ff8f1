"""A retimed joint trajectory, and the waypoint clean-up retiming starts from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Waypoints closer than this (rad, L2) to the previous kept one are dropped.
DUPLICATE_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A time-parameterised joint trajectory sampled at a fixed control rate.

    Attributes:
        duration_s: t[-1], s.
        rate_hz: sampling rate, Hz (t[k] = k / rate_hz).
        t: (M,) sample times, s.
        q, qd, qdd: (M, 6) positions rad, velocities rad/s, accelerations rad/s^2
            (qd, qdd are toppra's analytic derivatives of the curve, not differences).
        path: (N, 6) source path, rad.
        method: the curve actually used ("linear-blend" or "spline").
        velocity_limits, acceleration_limits: (6,) robot limits before scaling,
            rad/s and rad/s^2; the enforced limits are these times the scales.
        velocity_scale, acceleration_scale: scaling factors in (0, 1].
        retime_time_s: wall time spent in :func:`retime`, s.
        pieces: the geometric curves toppra parameterised, one per stretch between
            full stops (``curve(s, order)`` objects with toppra's interface, parameter in
            rad).
        s: (M,) path parameter of every sample on its piece, rad (q[k] = piece(s[k])), or
            None when the samples are not known to lie on ``pieces``.
        piece_starts: the sample index where each piece starts (piece p runs from
            sample ``piece_starts[p]``, where its parameter is 0, to the next start, or
            the last sample); the sample at a start also ends the previous piece.
        verify_time_s: wall time of the collision proof inside :func:`retime`, s.
    """

    duration_s: float
    rate_hz: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    path: np.ndarray
    method: str
    velocity_limits: np.ndarray
    acceleration_limits: np.ndarray
    velocity_scale: float
    acceleration_scale: float
    retime_time_s: float = 0.0
    pieces: tuple = ()
    s: np.ndarray | None = None
    piece_starts: tuple = ()
    verify_time_s: float = 0.0

    def piece_samples(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """(sample indices, path parameters rad) of piece ``p``, both ends included.

        Raises:
            ValueError: the trajectory does not record its samples' path parameters.
        """
        if self.s is None or len(self.piece_starts) != len(self.pieces):
            raise ValueError("this trajectory does not record its samples' path parameters")
        a = self.piece_starts[p]
        b = self.piece_starts[p + 1] if p + 1 < len(self.pieces) else len(self.t) - 1
        idx = np.arange(a, b + 1)
        s = self.s[idx].copy()
        s[0] = 0.0  # the shared sample ends the previous piece and starts this one
        return idx, s

    @property
    def v_limit(self) -> np.ndarray:
        """(6,) enforced velocity limit, rad/s."""
        return self.velocity_limits * self.velocity_scale

    @property
    def a_limit(self) -> np.ndarray:
        """(6,) enforced acceleration limit, rad/s^2."""
        return self.acceleration_limits * self.acceleration_scale


class ConstAccel:
    """A path parameterisation with constant path acceleration between gridpoints, as
    toppra's ``ParametrizeConstAccel``, evaluated for all times at once.

    Between gridpoints s_i and s_(i+1) the path speed sd moves from v_i to v_(i+1) at the
    constant ``u_i = (v_(i+1)^2 - v_i^2) / (2 (s_(i+1) - s_i))``, which takes
    ``2 (s_(i+1) - s_i) / (v_i + v_(i+1))`` s; q(t) = curve(s(t)) exactly.

    Args:
        curve: the geometric path (``curve(s, order)``, parameter rad).
        gridpoints: (N,) increasing, rad.  velocities: (N,) path speeds sd >= 0, rad/s.
    """

    def __init__(self, curve, gridpoints: np.ndarray, velocities: np.ndarray) -> None:
        self.curve = curve
        self.ss = np.asarray(gridpoints, dtype=float)
        self.vs = np.asarray(velocities, dtype=float)
        ds = np.diff(self.ss)
        self.us = 0.5 * np.diff(self.vs**2) / ds
        self.ts = np.concatenate([[0.0], np.cumsum(2.0 * ds / (self.vs[:-1] + self.vs[1:]))])

    @property
    def path_interval(self) -> np.ndarray:
        """[0, duration], s."""
        return np.array([0.0, self.ts[-1]])

    def params(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s rad, sd rad/s, sdd rad/s^2) at times t (M,) s, each (M,)."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.ts, t, side="right") - 1, 0, len(self.us) - 1)
        dt = t - self.ts[i]
        u = self.us[i]
        s = np.clip(self.ss[i] + dt * self.vs[i] + 0.5 * dt**2 * u, self.ss[0], self.ss[-1])
        return s, self.vs[i] + dt * u, u

    def __call__(self, t, order: int = 0) -> np.ndarray:
        """q (order 0, rad), qd (1, rad/s) or qdd (2, rad/s^2) at times t, (M, 6)."""
        s, sd, u = self.params(np.atleast_1d(t))
        if order == 0:
            return self.curve(s)
        if order == 1:
            return self.curve(s, 1) * sd[:, None]
        return self.curve(s, 2) * sd[:, None] ** 2 + self.curve(s, 1) * u[:, None]


def remove_duplicates(path: np.ndarray, tol: float = DUPLICATE_TOL) -> np.ndarray:
    """Drop waypoints within ``tol`` rad (L2) of the previous kept one; the goal is kept exactly.

    Args:
        path: (N, 6) rad.

    Returns:
        (K, 6) rad, K >= 1, consecutive points more than ``tol`` apart.
    """
    keep = [path[0]]
    for q in path[1:]:
        if np.linalg.norm(q - keep[-1]) > tol:
            keep.append(q)
    if len(keep) > 1:
        keep[-1] = path[-1]  # the last kept point is within tol of the goal: end on the goal
    return np.array(keep)
