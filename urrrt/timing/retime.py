"""Time-optimal retiming of a collision-free joint path with TOPP-RA, and its verification.

Pipeline (:func:`retime`):

1. drop near-duplicate waypoints (toppra's path parameter must strictly increase);
2. build the geometric curve toppra will parameterise (``method``):

   * ``"linear-blend"`` -- the checked polyline with small circular blends at the
     corners (:class:`urrrt.timing.curves.BlendedPath`).  Every blend stays within
     ``blend_deviation`` rad of the polyline, inside the triangle of the two
     segments meeting at its corner; the rest of the curve *is* the checked polyline.
   * ``"spline"`` -- a cubic spline through the waypoints, which leaves the
     checked segments everywhere (mplib's choice, which is why only 70 of 159 of
     its retimed trajectories were collision-free).
   * ``"auto"`` = ``"linear-blend"``: it is the only curve whose repair provably
     ends.  A colliding blend is shrunk; a blend shrunk to nothing is a full stop
     at the corner, where the curve is exactly the polyline the planner certified.
     Repairing a spline (densifying its waypoints) changes the curve globally and
     has no such end point.

3. prove that curve free with the scene's padding on the certified motion checker
   (:func:`urrrt.timing.certify.certify_curve`: its lines as they are, its arcs as
   chords with a margin that covers their deviation) and repair it until it passes
   (shrink blends / densify);
4. solve TOPP-RA (velocity and acceleration limits times the scales, a relative
   margin of :data:`LIMIT_MARGIN` below them) on every piece between full stops;
5. sample at ``rate_hz``; the duration of each piece is stretched up to a whole
   number of control periods (slower, so still inside the limits);
6. :func:`verify_trajectory` (limits, and the collision proof of the samples and the
   curve between them on the unpadded scene); a trajectory that fails is never returned.

toppra is imported only when a path is solved (:mod:`urrrt.timing.topp`): importing
this module (for :class:`RetimeSettings`) costs no toppra.

Bounded work: a trajectory of more than :data:`MAX_SAMPLES` samples is refused before
any sample is allocated (first from a lower bound of its duration, then from toppra's
exact duration), a curve of more than :data:`MAX_GRIDPOINTS` toppra gridpoints before
toppra runs, and every loop (curve repair, solving, sampling, verification) checks the
clock against ``time_limit_s``.

Units: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from urrrt.errors import RetimeError, TrajectoryCollision
from urrrt.kinematics.robot import Robot
from urrrt.settings import setting, validate
from urrrt.timing.certify import ChordChecker, CurveProof, Uncertified, prove_curve
from urrrt.timing.curves import (
    BlendedPath,
    blend_radius,
    chord_parameter,
    spline_path,
)
from urrrt.timing.trajectory import ConstAccel, Trajectory, remove_duplicates
from urrrt.timing.verify import (
    MAX_SAMPLES,
    verify_tcp_speed,
    verify_trajectory,
)

log = logging.getLogger(__name__)

METHODS = ("auto", "linear-blend", "spline")
#: toppra solves with limits scaled by (1 - LIMIT_MARGIN): between its gridpoints
#: the curvature term of an arc may exceed the gridpoint value by ~dphi^2 / 8.
LIMIT_MARGIN = 1e-3
_MAX_REPAIRS = 12
_SHRINK = 0.3
#: Gridpoint spacing on the lines of a BlendedPath, in units of the arc spacing (0.1 rad
#: at the usual 0.02: on the public set's paths 30 % fewer gridpoints than at 2.5, and
#: toppra's time with them, for durations 0.03 % longer on average, 0.11 % at most).
LINE_GRID_FACTOR = 5.0
#: Gridpoints at the arc spacing next to each end of a BlendedPath.
END_GRID_STEPS = 10
#: Most toppra gridpoints of one curve (toppra needs about 1.4 kB and 70 us a gridpoint;
#: at <= 0.02 rad a gridpoint this is a curve of about 2000 rad).
MAX_GRIDPOINTS = 100_000
#: Smallest accepted velocity and acceleration scale.  At these scales the slowest joint
#: of a built-in arm (UR10 base and shoulder, 2.09 rad/s, 3.14 rad/s^2) turning through its
#: whole 4 pi range takes 4 pi / (0.01 x 2.09) + 2.09 / 3.14 = 601 s: 75,100 samples at
#: the default 125 Hz, within :data:`MAX_SAMPLES`.  Below it even that single move would
#: be refused; a longer path, or a higher rate, is checked against MAX_SAMPLES.
MIN_SCALE = 0.01
#: Accepted sample rates, Hz.  UR controllers run at 125 Hz (CB3) and 500 Hz (e-Series);
#: servoj streams one sample every t = 1 / rate_hz, which cannot be shorter than the
#: 0.002 s period of the faster controller, and a stream coarser than 0.1 s a sample is
#: half of servoj's longest lookahead_time (0.2 s).
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 500.0


@dataclass(frozen=True)
class RetimeSettings:
    """Settings of :func:`retime`; also the ``[retime]`` table of a config file."""

    velocity_scale: float = setting(0.5, "Fraction of the joint speed limits (at least 0.01: "
                                    "see the retime limits in docs/troubleshooting.md).",
                                    lo=MIN_SCALE, hi=1.0)
    acceleration_scale: float = setting(0.5, "Fraction of the joint acceleration limits (at "
                                        "least 0.01).", lo=MIN_SCALE, hi=1.0)
    rate_hz: float = setting(125.0, "Sample rate of the trajectory (UR control: 125 Hz CB3, "
                             "500 Hz e-Series); servoj streams one sample every "
                             "t = 1 / rate_hz s, from 0.1 s down to the 0.002 s period of an "
                             "e-Series controller.", unit="Hz", lo=MIN_RATE_HZ,
                             hi=MAX_RATE_HZ)
    method: str = setting("auto", "Curve retimed by TOPP-RA (auto = linear-blend: the checked "
                          "polyline with small checked blends).", choices=METHODS)
    blend_deviation: float = setting(0.05, "Largest distance of a blend from the polyline, "
                                     "reached at the arc's midpoint.", unit="rad", lo=0.0,
                                     lo_open=True, hi=0.5)
    time_limit_s: float = setting(120.0, "Wall-clock limit of retiming: curve checks and "
                                  "repairs, TOPP-RA, sampling and verification.", unit="s",
                                  lo=0.0, lo_open=True, hi=3600.0)
    tcp_speed: float = setting(0.25, "TCP speed limit of linear task steps, on top of the "
                               "joint limits (also the movel speed of their URScript).",
                               unit="m/s", lo=0.0, lo_open=True, hi=3.0)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True, eq=False)
class TcpSpeedLimit:
    """A limit on the translational speed of a TCP along the retimed curve.

    Attributes:
        robot: the arm.
        T_tool0_tcp: (4, 4) pose of the TCP in tool0, m.
        speed_m_s: largest TCP speed, m/s.
    """

    robot: Robot
    T_tool0_tcp: np.ndarray
    speed_m_s: float

    def rates(self, curve, s: np.ndarray) -> np.ndarray:
        """(len(s),) ``|dp/ds|`` of the TCP position along ``curve`` at parameters s, m/rad:
        ``|J_tcp(q(s)) q'(s)|`` with the translational TCP Jacobian of pinocchio's
        LOCAL_WORLD_ALIGNED tool0 Jacobian, ``v_tcp = v_tool0 + omega x (p_tcp - p_tool0)``."""
        model = self.robot.model
        data = model.createData()
        fid = model.getFrameId("tool0")
        q, dq = curve(s), curve(s, 1)
        out = np.zeros(len(s))
        for k in range(len(s)):
            J = pin.computeFrameJacobian(model, data, q[k], fid, pin.LOCAL_WORLD_ALIGNED)
            R = data.oMf[fid].rotation
            twist = J @ dq[k]
            out[k] = np.linalg.norm(twist[:3] + np.cross(twist[3:], R @ self.T_tool0_tcp[:3, 3]))
        return out

    def tcp_positions(self, q: np.ndarray) -> np.ndarray:
        """(M, 3) TCP positions of (M, 6) joint samples q (rad), m."""
        return np.array([(self.robot.fk(qk) @ self.T_tool0_tcp)[:3, 3] for qk in q])


def retime(
    robot: Robot,
    path: np.ndarray,
    scene=None,
    settings: RetimeSettings | None = None,
    *,
    tcp_limit: TcpSpeedLimit | None = None,
) -> Trajectory:
    """Time-optimal trajectory along a collision-free joint path, verified.

    Args:
        robot: the arm (limits ``v_max``, ``a_max``, ``q_lower``, ``q_upper``).
        path: (N, 6) waypoints, rad, collision-free as a polyline in ``scene``.
        scene: the :class:`urrrt.collision.scene.Scene` the path was planned in.  The curve is
            checked against it with its padding, the samples without padding.
            None skips every collision check (logged as a warning).
        settings: :class:`RetimeSettings` (scales of the limits, rate, curve, time limit).
        tcp_limit: a TCP speed limit on top of the joint limits (None: joints only),
            checked on the samples by :func:`urrrt.timing.verify.verify_tcp_speed`.

    Returns:
        A :class:`Trajectory` that passed :func:`verify_trajectory` (and, with
        ``tcp_limit``, :func:`urrrt.timing.verify.verify_tcp_speed`).

    Raises:
        RetimeError: bad input, toppra failure, a curve that cannot be repaired, a
            trajectory of more than :data:`MAX_SAMPLES` samples or a curve of more than
            :data:`MAX_GRIDPOINTS` gridpoints, the time limit, or a result that fails
            verification; the message says what to try.
    """
    settings = settings or RetimeSettings()
    rate_hz, method, blend_deviation = settings.rate_hz, settings.method, settings.blend_deviation
    path = _check_path(robot, path)
    if scene is None:
        log.warning("retime without a scene: the curve and samples are NOT collision-checked")
    waypoints = remove_duplicates(path)
    used = "linear-blend" if method == "auto" else method
    t_min = _duration_lower_bound(waypoints, robot.v_max * settings.velocity_scale, used)
    _check_sample_count(math.ceil(t_min * rate_hz - 1e-9) + 1, t_min, settings, "at least ")
    # The curve is proven free with the padding; the samples are proven on the unpadded
    # scene with their own chords, which is conservative too.  Should that proof fail,
    # the blends are narrowed, down to full stops at the corners, where the curve is
    # exactly the polyline the planner certified.
    deviations = [blend_deviation * _SHRINK**k for k in range(3)] + [0.0]
    chords = None
    if scene is not None:
        padded = ChordChecker(scene)
        chords = _Chords(padded, ChordChecker(scene.unpadded(), padded.base, dense_lines=True))
    # The time limit counts from here: building the checkers is set-up, and on the first
    # run after an install it includes numba compiling the kernels (minutes on a busy
    # machine), which must not eat the retiming budget.
    clock = _Clock(time.perf_counter(), settings.time_limit_s)
    for attempt, deviation in enumerate(deviations):
        try:
            traj = _retime_once(robot, path, waypoints, chords, used, deviation, settings,
                                clock, tcp_limit)
            break
        except TrajectoryCollision as exc:
            if used != "linear-blend" or attempt == len(deviations) - 1:
                raise
            log.info("%s; retrying with blend deviation %.3g rad", exc, deviations[attempt + 1])
    log.info(
        "retimed %d waypoints (%s, %d piece(s)): %.3f s, %d samples at %g Hz, in %.3f s",
        len(waypoints),
        used,
        len(traj.pieces),
        traj.duration_s,
        len(traj.t),
        rate_hz,
        traj.retime_time_s,
    )
    return traj


class _Clock:
    """The wall-clock budget of one :func:`retime` call (perf_counter seconds)."""

    def __init__(self, t_start: float, limit_s: float) -> None:
        self.t_start = t_start
        self.limit_s = limit_s
        self.deadline = t_start + limit_s

    def left(self) -> float:
        """Seconds left (<= 0 once the limit has passed)."""
        return self.deadline - time.perf_counter()

    def expired(self, doing: str) -> RetimeError:
        """The error of a call that ran out of time while ``doing`` something."""
        return RetimeError(
            f"retiming stopped at its time limit of {self.limit_s:g} s while {doing}; "
            "raise retime.time_limit_s, or give a shorter path or larger scales (fewer "
            "states to check)"
        )

    def check(self, doing: str) -> None:
        """Raise :meth:`expired` if the limit has passed."""
        if time.perf_counter() > self.deadline:
            raise self.expired(doing)


def _duration_lower_bound(waypoints: np.ndarray, v_lim: np.ndarray, used: str) -> float:
    """A lower bound (s) of the duration of any curve retime builds through ``waypoints``.

    The curve passes, in order, through the start, the goal and (spline) every waypoint
    or (linear-blend: blends end within half of each segment) every segment midpoint;
    between two of these points no joint can move faster than its limit.
    """
    if len(waypoints) < 2:
        return 0.0
    via = waypoints if used == "spline" else np.vstack(
        [waypoints[:1], 0.5 * (waypoints[1:] + waypoints[:-1]), waypoints[-1:]])
    return float(np.sum(np.max(np.abs(np.diff(via, axis=0)) / v_lim, axis=1)))


def _check_sample_count(samples: int, duration_s: float, settings: RetimeSettings,
                        qualifier: str = "") -> None:
    """Refuse a trajectory of ``samples`` samples (lasting ``duration_s``) above MAX_SAMPLES."""
    if samples > MAX_SAMPLES:
        raise RetimeError(
            f"this trajectory would take {qualifier}{duration_s:.4g} s at these scales "
            f"(velocity_scale {settings.velocity_scale:g}, acceleration_scale "
            f"{settings.acceleration_scale:g}): {qualifier}{samples} samples at "
            f"{settings.rate_hz:g} Hz, more than the {MAX_SAMPLES} urrrt samples, checks "
            "and writes; raise velocity_scale (and acceleration_scale), lower rate_hz, or "
            "shorten the path"
        )


@dataclass(frozen=True)
class _Chords:
    """The chord checkers of one retime call: the scene's, and its unpadded scene's; and
    the proofs of the curves found free (handed to the verification, which checks what
    each proves: :func:`urrrt.timing.verify.certify_trajectory`)."""

    padded: ChordChecker
    free: ChordChecker
    proofs: list[CurveProof] = dataclasses.field(default_factory=list)


def _retime_once(robot: Robot, path: np.ndarray, waypoints: np.ndarray,
                 chords: _Chords | None, used: str, deviation: float,
                 settings: RetimeSettings, clock: _Clock,
                 tcp_limit: TcpSpeedLimit | None = None) -> Trajectory:
    """One curve, timed and verified (raises TrajectoryCollision where the samples cannot
    be proven free).  ``chords``: the chord checkers (None: no collision checks)."""
    rate_hz = settings.rate_hz
    v_lim = robot.v_max * settings.velocity_scale
    a_lim = robot.a_max * settings.acceleration_scale
    if len(waypoints) == 1:
        pieces: list = []
        t, q, qd, qdd = np.zeros(1), waypoints.copy(), np.zeros((1, 6)), np.zeros((1, 6))
        s, starts = None, ()
    else:
        if used == "linear-blend":
            pieces = _blended_pieces(waypoints, chords, deviation, clock)
        else:
            pieces = [_checked_spline(waypoints, chords, clock)]
        t, q, qd, qdd, s, starts = _time_pieces(pieces, v_lim, a_lim, settings, clock,
                                                tcp_limit)
    t_verify = time.perf_counter()
    traj = Trajectory(
        duration_s=float(t[-1]),
        rate_hz=float(rate_hz),
        t=t,
        q=q,
        qd=qd,
        qdd=qdd,
        path=path.copy(),
        method=used,
        velocity_limits=np.array(robot.v_max, dtype=float),
        acceleration_limits=np.array(robot.a_max, dtype=float),
        velocity_scale=float(settings.velocity_scale),
        acceleration_scale=float(settings.acceleration_scale),
        retime_time_s=t_verify - clock.t_start,
        pieces=tuple(pieces),
        s=s,
        piece_starts=starts,
    )
    clock.check("verifying the trajectory")
    verify_trajectory(traj, robot, None if chords is None else chords.padded.scene,
                      time_limit_s=clock.left(), chords=None if chords is None else chords.free,
                      proofs=() if chords is None else tuple(
                          pr for pr in chords.proofs if any(pr.curve is c for c in pieces)))
    if tcp_limit is not None:
        verify_tcp_speed(traj, tcp_limit.tcp_positions(traj.q), tcp_limit.speed_m_s)
    t_end = time.perf_counter()
    return dataclasses.replace(traj, retime_time_s=t_end - clock.t_start,
                               verify_time_s=t_end - t_verify)


def _check_path(robot: Robot, path: np.ndarray) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 6 or len(path) == 0 or not np.all(np.isfinite(path)):
        raise RetimeError(
            f"path must be a non-empty (N, 6) array of finite rad, got shape {path.shape}"
        )
    bad = [i for i, q in enumerate(path) if not robot.within_limits(q)]
    if bad:
        raise RetimeError(
            f"waypoint(s) {bad[:5]} are outside the joint limits of {robot.name}; "
            "re-plan inside [q_lower, q_upper]"
        )
    return path


# ------------------------------------------------------------------ curves
def _first_collision(curve, chords: _Chords | None, clock: _Clock) -> Uncertified | None:
    """The first chord of the curve that cannot be proven free with the padding (its
    straight stretches: at least without), or None if it passes (its proof is kept in
    ``chords.proofs``)."""
    if chords is None:
        return None
    clock.check("checking the curve")
    try:
        proof = prove_curve(chords.padded, curve, clock.deadline, chords.free)
    except TimeoutError:
        raise clock.expired("checking the curve") from None
    if isinstance(proof, Uncertified):
        log.debug("curve not certified on s in [%.4f, %.4f] (margin %.3g m)", proof.s0,
                  proof.s1, proof.margin_m)
        return proof
    chords.proofs.append(proof)
    return None


def _blended_pieces(waypoints: np.ndarray, chords: _Chords | None, deviation: float,
                    clock: _Clock) -> list[BlendedPath]:
    """Blended curves between full stops, with every blend shrunk until the curve is free."""
    n = len(waypoints)
    radii_max = np.array(
        [
            blend_radius(waypoints[i - 1], waypoints[i], waypoints[i + 1], deviation)
            if deviation > 0.0
            else 0.0
            for i in range(1, n - 1)
        ]
    )
    scale = np.ones(n - 2)
    for _ in range(_MAX_REPAIRS * max(1, n)):
        radii = radii_max * scale
        pieces, offsets, failed = [], [], None
        cuts = [0] + [i for i in range(1, n - 1) if radii[i - 1] <= 0.0 and _turns(waypoints, i)]
        cuts.append(n - 1)
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            piece = BlendedPath(
                waypoints[a : b + 1], radii[a : b - 1] if b - a > 1 else np.zeros(0)
            )
            hit = _first_collision(piece, chords, clock) if failed is None else None
            if hit is not None:
                failed = (piece, a, hit)
            pieces.append(piece)
            offsets.append(a)
        if failed is None:
            return pieces
        piece, a, hit = failed
        corner = _corner_at(piece, hit.s0, hit.s1)
        if corner is None:
            assert chords is not None  # a failure needs a checker
            seg = int(np.searchsorted(chord_parameter(piece.waypoints_q), hit.s0,
                                      side="right")) - 1
            raise RetimeError(
                f"the input path itself is not collision-free near segment {a + max(seg, 0)} "
                f"(the certified motion checker cannot prove it free, even without the "
                f"padding of {chords.padded.scene.padding} m); re-plan with this scene and "
                "padding, or pass the scene the path was planned in"
            )
        k = a + corner - 1
        scale[k] = scale[k] * _SHRINK if scale[k] > 1e-3 else 0.0
        log.debug("blend at corner %d collides; radius scale now %.4g", k + 1, scale[k])
    raise RetimeError(
        "blend repair did not converge; try method='spline' or a smaller blend_deviation"
    )


def _turns(waypoints: np.ndarray, i: int) -> bool:
    a, b = waypoints[i] - waypoints[i - 1], waypoints[i + 1] - waypoints[i]
    return bool(a @ b < (1.0 - 1e-12) * np.linalg.norm(a) * np.linalg.norm(b))


def _corner_at(piece: BlendedPath, s0: float, s1: float) -> int | None:
    """Local index of the first corner whose arc meets [s0, s1] (rad), else None."""
    for i, (a, b) in piece.corner_spans.items():
        if a - 1e-9 <= s1 and s0 <= b + 1e-9:
            return i
    return None


def _checked_spline(waypoints: np.ndarray, chords: _Chords | None, clock: _Clock):
    """Cubic spline through the waypoints, densified on the polyline where it collides."""
    wp = waypoints
    for _ in range(_MAX_REPAIRS):
        curve = spline_path(wp)
        hit = _first_collision(curve, chords, clock)
        if hit is None:
            return curve
        s_hit = 0.5 * (hit.s0 + hit.s1)
        k = int(
            np.clip(np.searchsorted(curve.ss_waypoints, s_hit, side="right") - 1, 0, len(wp) - 2)
        )
        segs = range(max(0, k - 1), min(len(wp) - 1, k + 2))
        mids = {j: 0.5 * (wp[j] + wp[j + 1]) for j in segs}
        rows = []
        for j in range(len(wp)):
            rows.append(wp[j])
            if j in mids:
                rows.append(mids[j])
        wp = np.array(rows)
        log.debug("spline collides near waypoint %d; densified to %d waypoints", k, len(wp))
    raise RetimeError(
        f"the cubic spline still collides after densifying {_MAX_REPAIRS} times; "
        "use method='linear-blend' (or 'auto'), which stays on the checked segments"
    )


# ------------------------------------------------------------------- timing
def _gridpoints(curve) -> np.ndarray:
    s_end = float(curve.path_interval[1])
    ds = min(0.02, s_end / 100.0)
    # Lines and knot intervals take <= s_end / ds + 2 points each; an arc <= pi / dphi + 3.
    n_parts = len(curve.s_breaks) if isinstance(curve, BlendedPath) else len(curve.ss_waypoints)
    bound = s_end / ds + 66 * n_parts
    if bound > MAX_GRIDPOINTS:
        raise RetimeError(
            f"a curve of {s_end:.4g} rad through {n_parts} parts needs up to {bound:.0f} "
            f"TOPP-RA gridpoints, more than {MAX_GRIDPOINTS}; shorten the path (shortcut it, "
            "or split the motion)"
        )
    if isinstance(curve, BlendedPath):
        # On a line q' is constant and q'' = 0: toppra's constraints are the same at every
        # gridpoint, and the time-optimal x = sd^2 is piecewise linear in s there, which
        # its constant-acceleration intervals represent but for the interval where the
        # profile turns from accelerating to cruising or braking; a coarser grid costs
        # little time and toppra's time is proportional to the gridpoints.  Near the two
        # ends, where the piece starts and stops at rest, the grid stays at ds: the
        # accelerating stretch can be shorter than a coarse interval at low scales.
        ends = np.arange(0.0, min(END_GRID_STEPS * ds, 0.5 * s_end), ds)
        grid = np.unique(np.concatenate([curve.gridpoints(ds, line_ds=LINE_GRID_FACTOR * ds),
                                         ends, s_end - ends]))
        return grid[np.concatenate([[True], np.diff(grid) > 1e-9])]
    knots = curve.ss_waypoints
    grid = np.concatenate(
        [
            np.linspace(
                knots[i], knots[i + 1], max(2, int(np.ceil((knots[i + 1] - knots[i]) / ds)) + 1)
            )
            for i in range(len(knots) - 1)
        ]
    )
    return np.unique(grid)


def solve_toppra(curve, v_lim: np.ndarray, a_lim: np.ndarray, gridpoints: np.ndarray | None = None,
                 tcp_limit: TcpSpeedLimit | None = None) -> ConstAccel:
    """Time-optimal parameterisation of one curve, starting and ending at rest.

    Args:
        curve: a geometric path with toppra's interface, parameter in rad.
        v_lim, a_lim: (6,) symmetric limits, rad/s and rad/s^2 (used as given).
        gridpoints: toppra gridpoints (default: :func:`_gridpoints`).
        tcp_limit: a TCP speed limit (used as given), or None.

    Returns:
        The :class:`ConstAccel` parameterisation toppra found (its gridpoints and path
        speeds): q(t) = curve(s(t)) exactly.

    Raises:
        RetimeError: toppra failed or found no parameterisation.
    """
    from urrrt.timing import topp  # toppra: only when a path is solved (0.9 s to import)

    grid = _gridpoints(curve) if gridpoints is None else gridpoints
    try:
        sd, code = topp.solve(curve, v_lim, a_lim, grid, isinstance(curve, BlendedPath),
                              tcp_limit)
    except Exception as exc:  # toppra raises ValueError/AssertionError/its own errors
        raise RetimeError(
            f"toppra failed ({type(exc).__name__}: {exc}); try removing near-duplicate or "
            "back-and-forth waypoints (shortcut the path), or method='linear-blend'"
        ) from exc
    if sd is None:
        raise RetimeError(
            f"toppra found no feasible parameterisation (return code {code}); check that "
            "the limits are positive, try method='linear-blend' or shortcut the path first"
        )
    return ConstAccel(curve, grid, sd)


def _time_pieces(pieces, v_lim, a_lim, settings: RetimeSettings, clock: _Clock,
                 tcp_limit: TcpSpeedLimit | None = None):
    """Solve and sample every piece on one uniform clock; pieces meet at rest.

    toppra's duration T is stretched to a whole number n of periods h: sampling
    q(tau) at tau = t / c with c = n h / T >= 1 divides velocities by c and
    accelerations by c^2, so the limits still hold.  Every piece is solved before any
    sample is allocated, so a trajectory of more than :data:`MAX_SAMPLES` samples is
    refused from its exact duration.

    Returns:
        t (M,) s, q, qd, qdd (M, 6), the path parameter s (M,) rad of every sample on its
        piece, and the sample index where each piece starts.
    """
    rate_hz = settings.rate_hz
    h = 1.0 / rate_hz
    solved = []
    for piece in pieces:
        clock.check("solving TOPP-RA")
        tcp = None if tcp_limit is None else dataclasses.replace(
            tcp_limit, speed_m_s=tcp_limit.speed_m_s * (1 - LIMIT_MARGIN))
        timing = solve_toppra(piece, v_lim * (1 - LIMIT_MARGIN), a_lim * (1 - LIMIT_MARGIN),
                              tcp_limit=tcp)
        duration = float(timing.path_interval[1])
        solved.append((piece, timing, duration, max(1, int(np.ceil(duration * rate_hz - 1e-9)))))
    total = sum(steps for *_, steps in solved)
    _check_sample_count(total + 1, total * h, settings)
    ts, qs, qds, qdds, ss, starts = [], [], [], [], [], []
    offset = 0
    for p, (piece, timing, duration, steps) in enumerate(solved):
        clock.check("sampling the trajectory")
        stretch = steps * h / duration
        k = np.arange(0 if p == 0 else 1, steps + 1)
        tau = np.minimum(k * h / stretch, duration)
        s, sd, sdd = timing.params(tau)
        s[-1] = piece.path_interval[1]  # the curve's end point, exactly
        q, dq, ddq = piece(s), piece(s, 1), piece(s, 2)
        qd = dq * (sd / stretch)[:, None]
        qd[-1] = 0.0  # toppra ends at rest (sd_end = 0); remove its rounding
        qs.append(q)
        qds.append(qd)
        qdds.append((ddq * sd[:, None] ** 2 + dq * sdd[:, None]) / stretch**2)
        ss.append(s)
        ts.append((offset + k) * h)
        starts.append(offset)
        offset += steps
    return (np.concatenate(ts), np.vstack(qs), np.vstack(qds), np.vstack(qdds),
            np.concatenate(ss), tuple(starts))


# -------------------------------------------------------------- verification
