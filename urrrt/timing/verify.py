"""Verification of paths and trajectories on the unpadded meshes.

Every check runs on ``scene.unpadded()`` (the same robot, obstacles and tool with no
margin, built once per scene), so "valid" always means "free under the real geometry".

* A trajectory (retiming, the pipeline's verify stage) is *proven* free by the certified
  motion checker: the curve its samples lie on, and the chords between consecutive
  samples, covered by chords checked with a margin for their deviation
  (:mod:`urrrt.timing.certify`); where retime hands it the proof of a piece, the steps
  between samples that proof covers are not certified again, each condition checked
  here (:func:`certify_trajectory`).  Its clearance figure is the exact coal distance at
  the samples the checker's lower bounds leave in question (:func:`trajectory_clearance`).
* A planned path in the benchmark is checked densely and exactly (:func:`verify_path`):
  the benchmark's truth is independent of the checker it measures.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from urrrt.collision.clearance import ObstacleClearance
from urrrt.collision.scene import DenseCheck, Scene, dense_state_count
from urrrt.errors import InvalidArgument, RetimeError, TrajectoryCollision
from urrrt.kinematics.robot import Robot
from urrrt.timing.certify import (
    DENSE_STEP,
    SAMPLE_TOL,
    ChordChecker,
    CurveProof,
    certify_nodes,
)
from urrrt.timing.curves import curvature
from urrrt.timing.trajectory import Trajectory

log = logging.getLogger(__name__)

#: Relative tolerance of the limit checks: limit x (1 + VERIFY_TOL).
VERIFY_TOL = 1e-6
#: Endpoint tolerance of a valid path, rad per joint (bench/README.md).
ENDPOINT_TOL = 1e-6
#: Most samples of a trajectory urrrt makes, verifies or exports.  The arrays take
#: 160 bytes a sample (t, s, q, qd, qdd); the collision proof bounds every sample (about
#: 10 us a bounded configuration) and export writes every sample.
#: :func:`urrrt.timing.retime.retime` refuses a longer trajectory before allocating it.
MAX_SAMPLES = 100_000
#: Most exact coal pair distances :func:`trajectory_clearance` computes for its figure.
MAX_CLEARANCE_QUERIES = 48
#: Joint step of the dense look that names the pair of an unproven stretch, rad.
_NAME_STEP = 0.001
#: Segments checked between two looks at the clock in :func:`dense_check_until`.
_CHUNK = 1000


def _expired(what: str, limit_s: float, where: str) -> RetimeError:
    return RetimeError(
        f"{what} stopped at its time limit of {limit_s:.3g} s {where}; raise the time "
        "limit (retime.time_limit_s), or give a shorter trajectory"
    )


def dense_check_until(scene: Scene, path: np.ndarray, step: float,
                      deadline: float) -> DenseCheck | None:
    """``scene.dense_check(path, step)`` that looks at the clock between chunks of segments.

    The same states are checked in the same order; the state count is bounded up front
    (:func:`urrrt.collision.scene.dense_state_count`).

    Args:
        scene: the scene whose padding applies.
        path: (N, 6) rad.  step: largest joint step between checked states, rad.
        deadline: ``time.perf_counter()`` value after which no chunk is started.

    Returns:
        The :class:`DenseCheck`, or None when the deadline passed first.
    """
    path = np.atleast_2d(np.asarray(path, dtype=float))
    dense_state_count(path, step)
    n = 0
    for a in range(0, max(len(path) - 1, 1), _CHUNK):
        if time.perf_counter() > deadline:
            return None
        part = scene.dense_check(path[a: a + _CHUNK + 1], step)
        n += part.n_checked
        if not part.ok:
            return DenseCheck(False, n, a + part.index, part.q, part.reason)
    return DenseCheck(True, n)


def verify_trajectory(traj: Trajectory, robot: Robot, scene=None, *,
                      time_limit_s: float = math.inf, chords: ChordChecker | None = None,
                      proofs: tuple[CurveProof, ...] = ()) -> None:
    """Check a trajectory against the limits, its endpoints and the unpadded meshes.

    Checks, each raising :class:`RetimeError` with the first offending sample:

    * uniform clock ``t[k] = k / rate_hz``;
    * joint positions inside the robot limits;
    * toppra's derivatives: ``|qd| <= v_lim (1 + tol)``, ``|qdd| <= a_lim (1 + tol)``
      with ``v_lim = robot.v_max * velocity_scale`` (likewise a);
    * finite differences of the positions.  q(t) is C^1 with a bounded, piecewise
      continuous second derivative, so ``(q[k+1] - q[k]) / h`` is the mean of qd over
      the step and ``(q[k+1] - 2 q[k] + q[k-1]) / h^2`` a (hat-weighted) mean of qdd
      over two steps: neither can exceed the true maximum.  The only tolerance
      added to ``limit (1 + tol)`` is floating-point rounding, ``4 eps |q|_max / h^2``.
      (The converse -- a peak between samples -- is what toppra's derivatives and
      the gridpoint constraints cover.);
    * consistency of q and qd: by the trapezoid rule for an L-Lipschitz qd,
      ``|(q[k+1] - q[k]) / h - (qd[k] + qd[k+1]) / 2| <= a_lim h / 4``;
    * start and goal equal the source path's ends to 1e-6 rad, at rest;
    * collisions (skipped when scene is None): :func:`certify_trajectory` on
      ``scene.unpadded()``.

    Args:
        traj: the trajectory, at most :data:`MAX_SAMPLES` samples.
        robot: the arm it was made for.
        scene: the scene, or None to skip the collision check.
        time_limit_s: wall-clock limit, s, of the collision proof.
        chords: the unpadded scene's chord checker, to reuse (default: a new one).
        proofs: proofs of the trajectory's pieces, to reuse (see :func:`certify_trajectory`).

    Raises:
        RetimeError: the first failed check, too many samples, or the time limit.
        TrajectoryCollision: a stretch that cannot be proven free (naming its time and pair).
    """
    deadline = time.perf_counter() + time_limit_s
    q, qd, qdd, t = traj.q, traj.qd, traj.qdd, traj.t
    m = len(t)
    if m > MAX_SAMPLES:
        raise RetimeError(f"the trajectory has {m} samples, more than the {MAX_SAMPLES} "
                          "urrrt verifies; retime it at a lower rate_hz or larger scales")
    if q.shape != (m, 6) or qd.shape != (m, 6) or qdd.shape != (m, 6):
        raise RetimeError("trajectory arrays must all be (M, 6) with M = len(t)")
    h = 1.0 / traj.rate_hz
    if not np.allclose(t, np.arange(m) * h, rtol=0.0, atol=1e-9):
        raise RetimeError(f"samples are not on a uniform {traj.rate_hz:g} Hz clock")
    v_lim = np.minimum(traj.velocity_limits, robot.v_max) * traj.velocity_scale
    a_lim = np.minimum(traj.acceleration_limits, robot.a_max) * traj.acceleration_scale
    outside = np.flatnonzero(~np.all((q >= robot.q_lower) & (q <= robot.q_upper), axis=1))
    if len(outside):
        k = int(outside[0])
        raise RetimeError(f"sample {k} (t={t[k]:.4f} s) is outside the joint limits")
    _bound(qd, v_lim * (1 + VERIFY_TOL), t, "velocity (toppra derivative)", "rad/s")
    _bound(qdd, a_lim * (1 + VERIFY_TOL), t, "acceleration (toppra derivative)", "rad/s^2")
    rounding = 4.0 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(q))))
    if m > 1:
        v_fd = np.diff(q, axis=0) / h
        _bound(
            v_fd,
            v_lim * (1 + VERIFY_TOL) + rounding / h,
            t,
            "velocity (finite difference)",
            "rad/s",
        )
        gap = np.abs(v_fd - 0.5 * (qd[1:] + qd[:-1]))
        _bound(
            gap,
            a_lim * (1 + VERIFY_TOL) * h / 4 + rounding / h,
            t,
            "velocity mismatch between q and qd",
            "rad/s",
        )
    if m > 2:
        a_fd = (q[2:] - 2.0 * q[1:-1] + q[:-2]) / h**2
        _bound(
            a_fd,
            a_lim * (1 + VERIFY_TOL) + 4 * rounding / h**2,
            t[1:],
            "acceleration (finite difference)",
            "rad/s^2",
        )
    for name, k, ref in (("start", 0, traj.path[0]), ("goal", -1, traj.path[-1])):
        err = float(np.max(np.abs(q[k] - ref)))
        if err > 1e-6:
            raise RetimeError(f"the trajectory misses the {name} by {err:.3g} rad (> 1e-6)")
        if float(np.max(np.abs(qd[k]))) > 1e-6:
            raise RetimeError(f"the trajectory is not at rest at the {name}")
    if scene is not None:
        certify_trajectory(traj, scene, time_limit_s=max(deadline - time.perf_counter(), 0.0),
                           chords=chords, proofs=proofs)


def certify_trajectory(traj: Trajectory, scene: Scene, *, time_limit_s: float = math.inf,
                       chords: ChordChecker | None = None,
                       proofs: tuple[CurveProof, ...] = ()) -> int:
    """Prove the trajectory collision-free on ``scene.unpadded()`` (a proof: "free" is
    exact or conservative).

    With the curve its samples lie on (``traj.pieces`` and ``traj.s``, as
    :func:`urrrt.timing.retime.retime` makes them), every piece is covered by chords
    between samples, each certified by the motion checker with a margin that covers the
    curve's deviation from it (:func:`urrrt.timing.certify.certify_nodes`): that proves
    the continuous trajectory and the straight steps between its samples.  Without it
    (a trajectory read from a file, or samples that are not on the recorded curve to
    :data:`urrrt.timing.certify.SAMPLE_TOL`), each straight step between consecutive
    samples is certified.

    A piece may come with a :class:`urrrt.timing.certify.CurveProof` of that very curve
    object (``proofs``: retime proves each piece with the padding before timing it).  It
    is used only where it proves the samples' steps, each condition checked here: it was
    proven on this scene's geometry with a padding >= 0 and its chords tile the piece
    (:meth:`CurveProof.holds_for`); the samples lie on the piece (to SAMPLE_TOL, checked
    above); and each straight step between two samples, which leaves the curve by at most
    ``kappa ds^2 / 8`` plus the samples' distance from it, stays within the slack of every
    proven chord its span meets (:meth:`CurveProof.covers`).  Every step it does not cover
    is proven here as without a proof (runs of consecutive steps, by
    :func:`urrrt.timing.certify.certify_nodes` between their samples).

    Args:
        traj: the trajectory.  scene: its scene (the padding is ignored).
        time_limit_s: wall-clock limit, s.
        chords: ``scene.unpadded()``'s chord checker, to reuse (default: a new one).
        proofs: proofs of pieces of the trajectory (any order; others are ignored).

    Returns:
        The number of chords certified.

    Raises:
        TrajectoryCollision: the first stretch that cannot be proven free; the message
            names its time and, from a dense exact look at it, the colliding (or the
            closest) pair.
        RetimeError: the time limit.
    """
    deadline = time.perf_counter() + time_limit_s
    free = scene.unpadded()
    chords = ChordChecker(free, scene.checker, dense_lines=True) if chords is None else chords
    q = traj.q
    if len(q) == 1:
        if not free.is_valid(q[0]):
            raise TrajectoryCollision(f"the trajectory's only sample collides: "
                                      f"{free.explain(q[0])}", float(traj.t[0]))
        return 0
    n = 0
    try:
        offsets = _curve_offsets(traj)
        if offsets is not None:
            for p, piece in enumerate(traj.pieces):
                idx, s = traj.piece_samples(p)
                for a, b in _unproven_runs(piece, s, offsets[p], chords, proofs, free):
                    failed = certify_nodes(chords, piece, s[a:b + 1], q[idx[a:b + 1]],
                                           deadline, chords)
                    if failed is not None:
                        raise _unproven(free, traj, int(idx[a + failed.first]),
                                        int(idx[a + failed.last]), failed.margin_m)
                n += len(idx) - 1
            return n
        for k in range(len(q) - 1):
            if k % 64 == 0 and time.perf_counter() > deadline:
                raise TimeoutError
            if not (chords.check(q[k], q[k + 1], 0.0) or chords.check_line(q[k], q[k + 1])):
                raise _unproven(free, traj, k, k + 1, 0.0)
            n += 1
    except TimeoutError:
        raise _expired("verification", time_limit_s,
                       f"in the collision proof of {len(q)} samples") from None
    return n


def _unproven_runs(piece, s: np.ndarray, eps: np.ndarray, chords: ChordChecker,
                   proofs: tuple[CurveProof, ...], free: Scene) -> list[tuple[int, int]]:
    """The runs ``(a, b)`` of sample indices of one piece (nodes ``s`` (M,) rad, the
    samples' distances ``eps`` (M,) rad from the piece) whose steps a..b no proof in
    ``proofs`` covers: all of them (``[(0, M - 1)]``) without a proof of this piece."""
    proof = next((pr for pr in proofs if pr.holds_for(piece, free)), None)
    if proof is None or len(s) < 2:
        return [(0, len(s) - 1)]
    deviation = curvature(piece, s) * np.diff(s) ** 2 / 8.0 + np.maximum(eps[:-1], eps[1:])
    bad = ~proof.covers(s, deviation, chords.lever)
    # runs of uncovered steps k (from sample k to k + 1): [a, b] in samples
    edges = np.flatnonzero(np.diff(np.concatenate([[False], bad, [False]]).astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _curve_offsets(traj: Trajectory) -> list[np.ndarray] | None:
    """Per piece, the (M_p,) distances (rad, L2) of its samples from their points on it;
    None unless every sample of ``traj`` lies on its recorded piece to SAMPLE_TOL rad."""
    if traj.s is None or not 0 < len(traj.piece_starts) == len(traj.pieces):
        return None
    offsets = []
    for p, piece in enumerate(traj.pieces):
        idx, s = traj.piece_samples(p)
        eps = np.linalg.norm(piece(s) - traj.q[idx], axis=1)
        if float(np.max(eps)) > SAMPLE_TOL:
            log.debug("the samples of piece %d are not on it: verifying the sample chords", p)
            return None
        offsets.append(eps)
    return offsets


def _unproven(free: Scene, traj: Trajectory, a: int, b: int,
              margin_m: float) -> TrajectoryCollision:
    """The error for samples a..b that could not be proven free, naming time and pair."""
    t = traj.t
    look = free.dense_check(traj.q[a:b + 1], _NAME_STEP)
    if not look.ok:
        k = a + look.index
        return TrajectoryCollision(
            f"the trajectory collides near t={t[k]:.4f} s (between samples {a} and {b}): "
            f"{look.reason}; try method='linear-blend' with a smaller blend_deviation",
            float(t[k]))
    near = [(free.clearance(traj.q[k]), k) for k in range(a, b + 1)]
    c, k = min(near, key=lambda x: x[0].distance)
    return TrajectoryCollision(
        f"the trajectory between t={t[a]:.4f} s and t={t[b]:.4f} s cannot be proven free "
        f"with a margin of {1e3 * margin_m:.3g} mm: closest pair {c.first} - {c.second} at "
        f"{1e3 * c.distance:.3g} mm (t={t[k]:.4f} s); try a smaller blend_deviation",
        float(t[k]))


def verify_tcp_speed(traj: Trajectory, p_tcp: np.ndarray, speed_m_s: float,
                     first: int = 0, last: int | None = None) -> float:
    """Check the TCP speed of samples ``first..last`` by finite differences.

    ``|p[k+1] - p[k]| / h`` is the mean TCP velocity over the step, so its length is at
    most the largest TCP speed in it: it must not exceed ``speed_m_s (1 + tol)`` (plus
    floating-point rounding of the positions).

    Args:
        traj: the trajectory (its clock gives h = 1 / rate_hz).
        p_tcp: (M, 3) TCP positions of all of ``traj``'s samples, m.
        speed_m_s: the limit, m/s.
        first, last: the sample range checked (last included; None: the last sample).

    Returns:
        The largest finite-difference TCP speed in the range, m/s.

    Raises:
        RetimeError: naming the first sample where the speed is exceeded.
    """
    h = 1.0 / traj.rate_hz
    last = len(traj.t) - 1 if last is None else last
    p = np.asarray(p_tcp, dtype=float)[first:last + 1]
    if len(p) < 2:
        return 0.0
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / h
    rounding = 4.0 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(p)))) / h
    over = np.flatnonzero(speed > speed_m_s * (1 + VERIFY_TOL) + rounding)
    if len(over):
        k = first + int(over[0])
        raise RetimeError(f"TCP speed (finite difference) is {speed[over[0]]:.6g} m/s at "
                          f"t={traj.t[k]:.4f} s, above the limit {speed_m_s:.6g} m/s; the "
                          "trajectory is rejected")
    return float(speed.max())


def _bound(values: np.ndarray, limit: np.ndarray, t: np.ndarray, what: str, unit: str) -> None:
    excess = np.abs(values) - limit
    if np.any(excess > 0):
        k, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
        raise RetimeError(
            f"{what} of joint {j + 1} is {values[k, j]:.6g} {unit} at t={t[k]:.4f} s, "
            f"above the limit {limit[j]:.6g} {unit}; the trajectory is rejected"
        )


@dataclass(frozen=True)
class Validation:
    """Outcome of :func:`verify_path`: ``ok`` and, when not ok, the reason in words."""

    ok: bool
    reason: str = ""


def verify_path(scene: Scene, path: np.ndarray, start: np.ndarray, goal: np.ndarray,
                step: float = DENSE_STEP) -> Validation:
    """Independent check of a planned path on the unpadded meshes.

    The path must be (N >= 2, 6) finite rad, start at ``start`` and end at ``goal``
    within :data:`ENDPOINT_TOL` rad per joint, keep every waypoint inside the joint
    limits (the limits are a box, so the segments stay inside too) and pass
    ``scene.unpadded().dense_check(path, step)``.

    Args:
        scene: the problem's scene (its padding is ignored).
        path: (N, 6) waypoints, rad.
        start, goal: (6,) rad.
        step: largest joint step between checked states, rad.
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 6 or len(path) < 2:
        return Validation(False, f"path must be (N>=2, 6), got shape {path.shape}")
    if not np.all(np.isfinite(path)):
        return Validation(False, "path has non-finite values")
    for what, q, want in (("start", path[0], start), ("goal", path[-1], goal)):
        err = float(np.max(np.abs(q - np.asarray(want, dtype=float))))
        if err > ENDPOINT_TOL:
            return Validation(False, f"path does not end at the {what}: off by {err:.3g} rad")
    outside = [i for i, q in enumerate(path) if not scene.robot.within_limits(q)]
    if outside:
        return Validation(False, f"waypoint {outside[0]} is outside the joint limits")
    try:
        dense = scene.unpadded().dense_check(path, step)
    except InvalidArgument as exc:
        return Validation(False, f"cannot be checked densely: {exc}")
    if not dense.ok:
        return Validation(False, f"segment {dense.index}: {dense.reason}")
    return Validation(True)


def trajectory_clearance(scene: Scene, traj: Trajectory, *,
                         time_limit_s: float = math.inf) -> dict:
    """Collision proof of a trajectory on the unpadded meshes, and its smallest clearance.

    Validity is :func:`certify_trajectory`.  The clearance figure is the exact coal
    distance of the moving links and tool to the obstacles, minimised over the samples
    without computing it at every sample: the checker's sphere lower bounds of every
    (sample, robot-obstacle pair) are sorted, and coal's exact distance is computed in
    that order until the next lower bound is no smaller than the best distance found
    (then the figure is the exact minimum over the samples), or after
    :data:`MAX_CLEARANCE_QUERIES` pair distances (then ``lower_bound_m`` says how far it
    can be below the figure).

    Args:
        scene: the scene (its padding is reported, not applied).
        traj: the trajectory, at most :data:`MAX_SAMPLES` samples.
        time_limit_s: wall-clock limit, s.

    Returns:
        A report dict: ``min_trajectory_m`` (None without obstacles), ``at_t_s``,
        ``between`` (link, obstacle), ``lower_bound_m`` (a proven lower bound of the
        minimum over the samples), ``padding_m``, ``certified_chords``, ``how``.

    Raises:
        TrajectoryCollision: a stretch cannot be proven free.
        RetimeError: too many samples, or the time limit.
    """
    deadline = time.perf_counter() + time_limit_s
    m = len(traj.t)
    if m > MAX_SAMPLES:
        raise RetimeError(f"the trajectory has {m} samples, more than the {MAX_SAMPLES} "
                          "urrrt verifies; retime it at a lower rate_hz or larger scales")
    chords = ChordChecker(scene.unpadded(), scene.checker, dense_lines=True)
    n_chords = certify_trajectory(traj, scene, time_limit_s=time_limit_s, chords=chords)
    fig = min_clearance(scene, traj.q, deadline=deadline, chords=chords)
    queries = fig.queries
    return {"min_trajectory_m": fig.distance if math.isfinite(fig.distance) else None,
            "at_t_s": float(traj.t[fig.index]), "between": [fig.link, fig.obstacle],
            "lower_bound_m": fig.lower_bound if math.isfinite(fig.lower_bound) else None,
            "padding_m": scene.padding, "certified_chords": n_chords,
            "dense_checked_lines": chords.dense_lines_used,
            "segment_proven_lines": chords.segment_lines_used,
            "fine_proven_lines": chords.fine_lines_used,
            "how": "collision-free proven by the certified motion checker on the unpadded "
                   f"meshes ({n_chords} sample chords covered, the curve between samples "
                   f"included; {chords.dense_lines_used} straight stretch(es) it could not "
                   f"prove checked densely at {DENSE_STEP} rad); clearance: exact coal "
                   "distance of the moving links and tool to the obstacles, minimised over "
                   f"the {m} samples at {traj.rate_hz:g} Hz through the checker's lower "
                   f"bounds ({queries} exact pair distances)"}


@dataclass(frozen=True)
class ClearanceFigure:
    """Result of :func:`min_clearance`.

    Attributes:
        distance: the smallest exact distance found, m (inf without obstacles).
        index: the configuration it was found at.
        link, obstacle: the pair ("" without obstacles).
        lower_bound: a proven lower bound of the minimum over all configurations, m
            (equal to ``distance`` when the search was not cut short).
        queries: exact coal pair distances computed.
    """

    distance: float
    index: int
    link: str
    obstacle: str
    lower_bound: float
    queries: int


def min_clearance(scene: Scene, q: np.ndarray, *, deadline: float = math.inf,
                  max_queries: int | None = MAX_CLEARANCE_QUERIES,
                  chords: ChordChecker | None = None,
                  cutoff: float = math.inf) -> ClearanceFigure:
    """Exact smallest distance of the moving links and tool to the obstacles over the
    configurations q, unpadded, computed where the checker's sphere lower bounds leave it
    in question (see :func:`trajectory_clearance`).

    Args:
        scene: the scene (its padding is ignored).  q: (M, 6) rad, M >= 1.
        deadline: ``time.perf_counter()`` value after which the search stops.
        max_queries: most exact pair distances (None: as many as it takes, so that
            ``distance`` is the exact minimum, or with a ``cutoff`` the exact minimum
            when that is below the cutoff).
        chords: ``scene.unpadded()``'s chord checker, to reuse.
        cutoff: m; only a minimum below it is sought (a blend radius is capped by the
            clearance only where that is smaller).  When the minimum is at least
            ``cutoff``, ``distance`` is the smallest exact distance computed (inf if
            none was) and ``lower_bound`` a proven bound >= ``cutoff``.  With a finite
            cutoff each pair is also bounded by its boxes at every configuration
            (:meth:`PairQueries.lower_bounds`: one robot placement per configuration,
            for a few dozen configurations rather than a trajectory's samples), which
            leaves out the pairs a loose sphere bound keeps (a link above the floor).
    """
    bare = scene.unpadded()
    chords = ChordChecker(bare, scene.checker) if chords is None else chords
    q = np.atleast_2d(np.asarray(q, dtype=float))
    pairs = np.array(ObstacleClearance(bare).pairs, dtype=int)
    if len(pairs) == 0:
        return ClearanceFigure(math.inf, 0, "", "", math.inf, 0)
    bound_of = chords.base.kernel_pair[pairs]  # a group's bound bounds each member
    lb = np.array([chords.sphere_bounds(qk)[bound_of] for qk in q])  # (M, P') m, padding 0
    exact = bare.queries()
    if math.isfinite(cutoff):
        for k, qk in enumerate(q):
            exact.place(qk)
            np.maximum(lb[k], exact.lower_bounds(pairs), out=lb[k])  # both bound it
        if lb.min() >= cutoff:
            return ClearanceFigure(math.inf, 0, "", "", float(lb.min()), 0)
    # Only entries whose bound is below the exact distance of the lowest-bound entry can
    # hold the minimum: sort those (with that entry first) rather than all M x P'.
    flat_lb = lb.ravel()
    first = int(np.argmin(flat_lb))
    k0, i0 = divmod(first, len(pairs))
    exact.place(q[k0])
    d0 = exact.distance(int(pairs[i0]))
    cand = np.flatnonzero(flat_lb < min(d0, cutoff))
    cand = np.concatenate([[first], cand[cand != first]])
    order = cand[np.argsort(flat_lb[cand], kind="stable")]
    best, best_at, best_pair, placed = math.inf, 0, -1, k0
    lower, queries = math.inf, 0
    for flat in order:
        k, i = divmod(int(flat), len(pairs))
        if lb[k, i] >= min(best, cutoff):  # no entry left can be nearer (or below cutoff)
            lower = min(best, float(lb[k, i]))
            break
        if (max_queries is not None and queries >= max_queries) or time.perf_counter() > deadline:
            lower = float(lb[k, i])
            break
        if placed != k:
            exact.place(q[k])
            placed = k
        if flat != first and math.isfinite(cutoff) and \
                exact.vertex_bound(int(pairs[i])) >= min(best, cutoff):
            continue  # its vertices keep it off the minimum (or above the cutoff)
        d = d0 if flat == first else exact.distance(int(pairs[i]))
        queries += 1
        if d < best:
            best, best_at, best_pair = d, k, int(pairs[i])
    else:  # the entries left out have bounds >= min(best, cutoff)
        lower = min(best, cutoff)
    names = bare.pair_names(best_pair) if best_pair >= 0 else None
    return ClearanceFigure(best, best_at, "" if names is None else names.first,
                           "" if names is None else names.second, min(lower, best), queries)
