"""URScript programs for trials on the real arm (safety steps: ``docs/real-arm.md``).

Two styles, both from a verified :class:`urrrt.timing.retime.Trajectory`:

* ``"movej"``: one ``movej(q, a, v, r)`` per waypoint of the source path.  movej
  moves linearly in joint space, so with ``r = 0`` the arm follows exactly the
  polyline the planner checked.  Blend radii (m, tool space) are at most half of
  the shorter adjacent tool0 segment, so blends never overlap (the controller
  skips overlapping blends); the last target has ``r = 0``.  Blends are computed
  by the controller and are *not* collision-checked by urrrt: ``max_blend_m=0``
  gives stops at every waypoint, exactly on the checked path.
* ``"servoj"``: one ``servoj(q, 0, 0, t, lookahead_time, gain)`` per sample, at the
  trajectory's rate (``t = 1 / rate_hz``, rate_hz in [10, 500] Hz: a UR controller
  runs at 125 or 500 Hz): the retimed, verified curve itself.

Frames: joint targets are joint angles and need no frame.  Any Cartesian pose
sent to the controller is in its ``base`` frame, which is urrrt's ``base_link``
turned by pi about z (:meth:`urrrt.kinematics.robot.Robot.to_ur_base`); these two send
none.  A task program (:func:`write_task_urscript`) also sends ``movel`` TCP poses in it.

Safety of the generated text: the program name and every identifier are fixed
strings; user text (robot name, obstacle names, titles, file names) is only ever
placed in ``#`` comments, after stripping every character that is not printable
ASCII (so no newline can end a comment).
"""

from __future__ import annotations

import logging
import re
import socket
from pathlib import Path

import numpy as np
import pinocchio as pin

from urrrt.collision.scene import Scene, iter_dense
from urrrt.errors import ExportError, MissingDependency, RetimeError, UrrrtError
from urrrt.io.files import atomic_write_text
from urrrt.kinematics.robot import Robot
from urrrt.timing.retime import MAX_RATE_HZ, MIN_RATE_HZ
from urrrt.timing.trajectory import Trajectory, remove_duplicates
from urrrt.timing.verify import min_clearance, verify_trajectory
from urrrt.transforms import wrap_angle, xyz_rpy_from_pose

log = logging.getLogger(__name__)

STYLES = ("movej", "servoj")
PROGRAM_NAME = "urrrt_motion"
_MAX_MOVEJ_STEP = np.pi / 2  # rad; longer movej segments are split so unwrapping is a no-op
_TARGET_RE = re.compile(r"\b(?:movej|servoj)\s*\(\s*\[([^\]]*)\]")


def sanitize_comment(text: object, max_len: int = 200) -> str:
    """Text safe inside a URScript ``#`` comment: printable ASCII only, one line."""
    cleaned = "".join(c if " " <= c <= "~" else "?" for c in str(text))
    return cleaned[:max_len]


def unwrap_targets(targets: np.ndarray) -> np.ndarray:
    """Shift each target by multiples of 2 pi so that no joint steps more than pi.

    Args:
        targets: (N, 6) joint targets, rad.

    Returns:
        (N, 6) rad; row 0 unchanged, row k within pi of row k - 1 on every joint.
    """
    out = np.array(targets, dtype=float)
    for k in range(1, len(out)):
        step = out[k] - out[k - 1]
        out[k] = out[k - 1] + wrap_angle(step)
    return out


def _format_q(q: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(x)) for x in q) + "]"


def _split_long(path: np.ndarray) -> np.ndarray:
    """Insert points on segments where a joint moves more than pi/2 (same joint-space line)."""
    rows = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / _MAX_MOVEJ_STEP)))
        rows.extend(a + (b - a) * (i / n) for i in range(1, n))
        rows.append(b)
    return np.array(rows)


#: Joint step (rad) of the configurations sampled along a blend for its clearance.
BLEND_SAMPLE_STEP = 0.005
#: The rule the movej blend radii follow, stated in every program header.
BLEND_RULE = ("r <= max_blend_m, <= half the shorter neighbouring tool0 segment, and <= the "
              "exact unpadded clearance of the arm and tool along the polyline where tool0 is "
              "within that radius of the waypoint (r = 0 when no scene was given)")


def blend_radii(robot: Robot, targets: np.ndarray, max_blend_m: float,
                scene: Scene | None = None) -> np.ndarray:
    """movej blend radius per target, m (the rule is :data:`BLEND_RULE`).

    The controller blends once tool0 is within r of a waypoint; the radius is capped by
    half the shorter adjacent tool0 segment (neighbouring blends never overlap) and by
    the exact clearance (``scene.unpadded()``, m) of the moving links and tool along the
    part of the polyline the blend replaces.

    Args:
        targets: (N, 6) rad.
        max_blend_m: upper bound, m.
        scene: the scene the path was planned in; None gives no blends at all.

    Returns:
        (N,) radii, m; first and last are 0.
    """
    p = np.array([robot.fk(q)[:3, 3] for q in targets])
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    r = np.zeros(len(targets))
    if len(targets) <= 2 or scene is None or max_blend_m == 0.0:
        return r
    r[1:-1] = np.minimum(max_blend_m, 0.5 * np.minimum(seg[:-1], seg[1:]))
    for i in range(1, len(targets) - 1):
        near = [q for states in iter_dense(targets[i - 1:i + 2], BLEND_SAMPLE_STEP)
                for q in states if np.linalg.norm(robot.fk(q)[:3, 3] - p[i]) <= r[i]]
        if near:
            # exact below r[i]: the search skips only the entries whose lower bound
            # exceeds its result or r[i] (a clearance >= r[i] leaves r[i] as it is)
            c = min_clearance(scene, np.array(near), max_queries=None, cutoff=r[i]).distance
            r[i] = max(0.0, min(r[i], c))
    return r


def check_targets(targets: np.ndarray, robot: Robot) -> None:
    """Raise ExportError if any (N, 6) rad target is outside the robot's joint limits."""
    for k, q in enumerate(targets):
        if not robot.within_limits(q):
            j = int(np.argmax(np.maximum(robot.q_lower - q, q - robot.q_upper)))
            raise ExportError(
                f"refusing to export: target {k} has {robot.joint_names[j]} = {q[j]:.6f} rad "
                f"outside [{robot.q_lower[j]:.6f}, {robot.q_upper[j]:.6f}]"
            )


def _check_exportable(traj: Trajectory, robot: Robot, start_tolerance_rad: float) -> None:
    """Raise ExportError unless the start guard's tolerance is sane and ``traj`` passes
    :func:`~urrrt.timing.verify.verify_trajectory` against ``robot``'s limits."""
    if not (np.isfinite(start_tolerance_rad) and 0 < start_tolerance_rad <= 0.1):
        raise ExportError(
            f"start_tolerance_rad must be in (0, 0.1] rad, got {start_tolerance_rad!r}"
        )
    try:
        verify_trajectory(traj, robot, None)
    except RetimeError as exc:
        raise ExportError(
            f"refusing to export a trajectory that fails verification: {exc}"
        ) from exc


def write_urscript(
    traj: Trajectory,
    out_path: str | Path,
    robot: Robot,
    style: str = "movej",
    *,
    title: str | None = None,
    obstacle_names: list[str] | tuple[str, ...] = (),
    max_blend_m: float = 0.02,
    lookahead_time: float = 0.1,
    gain: float = 300.0,
    start_tolerance_rad: float = 0.01,
    scene: Scene | None = None,
) -> Path:
    """Write a ``.script`` program that runs ``traj`` on a UR controller.

    Args:
        traj: a retimed trajectory; it is re-verified against ``robot``'s limits.
        out_path: the ``.script`` file (written atomically).
        robot: the arm (limits, name, forward kinematics for blend radii).
        style: "movej" (source waypoints, blended) or "servoj" (every sample).
        title, obstacle_names: user text placed in header comments only (sanitised).
        max_blend_m: movej blend radius cap, m (0 = stop at every waypoint).
        scene: the scene the path was planned in, for the blends' clearance (see
            :data:`BLEND_RULE`); None stops at every waypoint.
        lookahead_time: servoj lookahead, s, in [0.03, 0.2].
        gain: servoj proportional gain, in [100, 2000].
        start_tolerance_rad: the program halts unless every joint of the arm is
            within this (rad) of the start when it begins.

    Returns:
        The path written.

    Raises:
        ExportError: unknown style, bad parameter, a trajectory that breaks the
            joint, velocity or acceleration limits (or, for servoj, has a rate outside
            [10, 500] Hz), or an unwritable file.
    """
    if style not in STYLES:
        raise ExportError(f"style must be one of {', '.join(STYLES)}, got {style!r}")
    if not (np.isfinite(max_blend_m) and max_blend_m >= 0):
        raise ExportError(f"max_blend_m must be >= 0 m, got {max_blend_m!r}")
    if not 0.03 <= lookahead_time <= 0.2:
        raise ExportError(f"lookahead_time must be in [0.03, 0.2] s, got {lookahead_time!r}")
    if not 100 <= gain <= 2000:
        raise ExportError(f"gain must be in [100, 2000], got {gain!r}")
    _check_exportable(traj, robot, start_tolerance_rad)
    if style == "servoj" and not MIN_RATE_HZ <= traj.rate_hz <= MAX_RATE_HZ:
        raise ExportError(
            f"refusing to stream a {traj.rate_hz:g} Hz trajectory with servoj: its "
            f"t = 1 / rate_hz = {1.0 / traj.rate_hz:.4g} s must be in [{1.0 / MAX_RATE_HZ:g}, "
            f"{1.0 / MIN_RATE_HZ:g}] s (a UR controller runs at 125 or 500 Hz); retime at "
            f"rate_hz in [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}]"
        )
    v_lim, a_lim = traj.v_limit, traj.a_limit
    v_lim = np.minimum(v_lim, robot.v_max * traj.velocity_scale)
    a_lim = np.minimum(a_lim, robot.a_max * traj.acceleration_scale)
    if style == "movej":
        if traj.method == "csv":
            raise ExportError(
                "a trajectory read from CSV has lost its source path, so movej targets cannot "
                "be derived from it; use style='servoj' or load the trajectory.json file"
            )
        targets = unwrap_targets(_split_long(remove_duplicates(traj.path)))
    else:
        targets = unwrap_targets(traj.q)
    check_targets(targets, robot)
    lines = _header(traj, robot, style, title, obstacle_names, v_lim, a_lim)
    lines += [f"def {PROGRAM_NAME}():"]
    lines += _start_guard(targets[0], start_tolerance_rad)
    v, a = float(np.min(v_lim)), float(np.min(a_lim))
    if style == "movej":
        for q, r in zip(targets, blend_radii(robot, targets, max_blend_m, scene), strict=True):
            lines.append(f"  movej({_format_q(q)}, a={a!r}, v={v!r}, r={float(r)!r})")
    else:
        h = 1.0 / traj.rate_hz
        lines.append(f"  movej({_format_q(targets[0])}, a={a!r}, v={v!r}, r=0.0)")
        for q in targets[1:]:
            lines.append(f"  servoj({_format_q(q)}, 0, 0, {h!r}, {lookahead_time!r}, {gain!r})")
        lines.append(f"  stopj({a!r})")
    lines += ["end", f"{PROGRAM_NAME}()", ""]
    out = atomic_write_text(out_path, "\n".join(lines))
    log.info("wrote %s (%s, %d targets)", out, style, len(targets))
    return out


#: Tool acceleration of the movel commands of linear task steps, m/s^2.
MOVEL_ACCELERATION = 0.5
_MOVEL_RE = re.compile(r"\bmovel\s*\(\s*p\[([^\]]*)\]")


def pose_vector(T: np.ndarray) -> np.ndarray:
    """(6,) URScript pose ``p[x, y, z, rx, ry, rz]`` of a (4, 4) pose: m, rotation vector
    ``log3(R)`` (rad)."""
    return np.concatenate([T[:3, 3], pin.log3(np.asarray(T[:3, :3], dtype=float))])


def _format_p(p: np.ndarray) -> str:
    return "p[" + ", ".join(repr(float(x)) for x in p) + "]"


def write_task_urscript(task, timed, out_path: str | Path, robot: Robot, *,
                        title: str | None = None, obstacle_names: list[str] | tuple[str, ...] = (),
                        max_blend_m: float = 0.02, start_tolerance_rad: float = 0.01) -> Path:
    """Write the ``.script`` program of a planned, retimed task (:mod:`urrrt.planning.task`).

    The program sets the task's TCP (``set_tcp(p[...])``, tool0 frame), halts unless the
    arm starts at the task's start, then per step, after a comment naming it: ``movej``
    through the waypoints of a joint move (blends as :func:`write_urscript`, on the
    step's own scene), ``movel(p[...], a, v, r=0)`` to the end pose of a linear step (the
    TCP in the UR ``base`` frame, :meth:`Robot.to_ur_base`; ``v`` is the task's TCP speed
    limit), ``sleep`` for a wait; attach and detach are comments where the gripper's
    command goes (urrrt sends none).  The controller follows a movel line with its own IK
    from the previous joints, as urrrt's linear planner did.

    Args:
        task: a successful :class:`urrrt.planning.task.TaskResult`.
        timed: its :class:`urrrt.planning.task.TaskTrajectory`.
        out_path: the ``.script`` file (written atomically).
        robot: the arm.
        title, obstacle_names: header comments (sanitised).
        max_blend_m, start_tolerance_rad: as :func:`write_urscript`.

    Raises:
        ExportError: a trajectory that fails verification, a target outside the joint
            limits, a bad parameter, or an unwritable file.
    """
    traj = timed.trajectory
    if not (np.isfinite(max_blend_m) and max_blend_m >= 0):
        raise ExportError(f"max_blend_m must be >= 0 m, got {max_blend_m!r}")
    _check_exportable(traj, robot, start_tolerance_rad)
    check_targets(task.path, robot)
    v_lim, a_lim = traj.v_limit, traj.a_limit
    v, a = float(np.min(v_lim)), float(np.min(a_lim))
    lines = _header(traj, robot, "task", title, obstacle_names, v_lim, a_lim)
    lines.append(f"# TCP (tool0 frame, m / rotation vector rad): "
                 f"{_format_p(task.tcp.pose_vector())}; movel poses are TCP poses in UR base")
    lines += [f"def {PROGRAM_NAME}():", f"  set_tcp({_format_p(task.tcp.pose_vector())})"]
    lines += _start_guard(task.path[0], start_tolerance_rad)
    for step in task.steps:
        lines.append(f"  # step {step.index}: {sanitize_comment(step.label)}")
        if step.kind == "move" and len(step.path) > 1:
            targets = _split_long(step.path)
            radii = blend_radii(robot, targets, max_blend_m, step.scene)
            for q, r in zip(targets[1:], radii[1:], strict=True):
                lines.append(f"  movej({_format_q(q)}, a={a!r}, v={v!r}, r={float(r)!r})")
        elif step.kind == "linear" and len(step.path) > 1:
            p = pose_vector(robot.to_ur_base(step.line.T_1))
            lines.append(f"  movel({_format_p(p)}, a={MOVEL_ACCELERATION!r}, "
                         f"v={float(timed.tcp_speed_m_s)!r}, r=0.0)")
        elif step.kind == "wait" and step.duration_s > 0:
            lines.append(f"  sleep({float(step.duration_s)!r})")
        elif step.kind in ("attach", "detach"):
            lines.append(f"  # {'close' if step.kind == 'attach' else 'open'} the gripper here "
                         "(urrrt sends no gripper command)")
    lines += ["end", f"{PROGRAM_NAME}()", ""]
    out = atomic_write_text(out_path, "\n".join(lines))
    log.info("wrote %s (task, %d steps)", out, len(task.steps))
    return out


def parse_movel_poses(text: str) -> list[tuple[int, np.ndarray]]:
    """Every ``movel(p[...])`` of a program: (line number, (6,) pose m / rotation vector rad).

    Raises:
        ExportError: a pose that does not hold 6 numbers.
    """
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        code = line.split("#", 1)[0]
        for match in _MOVEL_RE.finditer(code):
            try:
                p = [float(x) for x in match.group(1).split(",")]
            except ValueError as exc:
                raise ExportError(f"line {lineno}: movel pose is not a list of numbers") from exc
            if len(p) != 6:
                raise ExportError(f"line {lineno}: movel pose has {len(p)} values, expected 6")
            out.append((lineno, np.array(p)))
    return out


def _header(traj, robot, style, title, obstacle_names, v_lim, a_lim) -> list[str]:
    def fmt(arr):
        return "[" + ", ".join(f"{x:.6g}" for x in arr) + "]"

    lines = [
        "# URScript generated by urrrt -- run it in URSim first (see docs/real-arm.md)",
        f"# title: {sanitize_comment(title)}" if title else "# title: (none)",
        f"# robot model: {sanitize_comment(robot.name)}",
        f"# style: {style}; {len(traj.t)} samples at {traj.rate_hz:g} Hz, "
        f"duration {traj.duration_s:.4f} s, retimed with method {sanitize_comment(traj.method)}",
        f"# velocity scale {traj.velocity_scale:g}, acceleration scale {traj.acceleration_scale:g}",
        f"# velocity limits used (rad/s): {fmt(v_lim)}",
        f"# acceleration limits used (rad/s^2): {fmt(a_lim)}",
        f"# joint position limits (rad): lower {fmt(robot.q_lower)} upper {fmt(robot.q_upper)}",
        "# frames: joint targets are joint angles in rad (frame-free). Any Cartesian pose",
        "#   for this controller is in UR base = urrrt base_link rotated pi about z.",
        f"# urrrt's world is the URDF root {sanitize_comment(robot.root_link)!r}; base_link in it: "
        f"xyz {fmt(robot.T_root_base_link[:3, 3])} m, rpy "
        f"{fmt(xyz_rpy_from_pose(robot.T_root_base_link)[1])} rad",
        "# the program halts if the arm does not start at the first target.",
    ]
    if style == "movej":
        lines.append(f"# movej blend radii: {BLEND_RULE}.")
    if obstacle_names:
        names = ", ".join(sanitize_comment(n, 60) for n in obstacle_names)
        lines.append(f"# obstacles (checked by urrrt): {sanitize_comment(names, 2000)}")
    return lines


def _start_guard(q0: np.ndarray, tol: float) -> list[str]:
    return [
        f"  urrrt_start = {_format_q(q0)}",
        "  urrrt_now = get_actual_joint_positions()",
        "  urrrt_j = 0",
        "  while urrrt_j < 6:",
        f"    if norm(urrrt_now[urrrt_j] - urrrt_start[urrrt_j]) > {tol!r}:",
        '      popup("urrrt: the arm is not at the start configuration", '
        '"urrrt", False, True, blocking=True)',
        "      halt",
        "    end",
        "    urrrt_j = urrrt_j + 1",
        "  end",
    ]


def parse_urscript_targets(text: str) -> np.ndarray:
    """Every joint target of every movej/servoj call in a program, in program order.

    Comments (``#`` to end of line) are ignored.

    Args:
        text: URScript source.

    Returns:
        (N, 6) joint targets, rad.

    Raises:
        ExportError: a target list does not hold 6 numbers.
    """
    targets = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        code = line.split("#", 1)[0]
        for match in _TARGET_RE.finditer(code):
            parts = [p.strip() for p in match.group(1).split(",")]
            try:
                q = [float(p) for p in parts]
            except ValueError as exc:
                raise ExportError(f"line {lineno}: target is not a list of numbers") from exc
            if len(q) != 6:
                raise ExportError(f"line {lineno}: target has {len(q)} values, expected 6")
            targets.append(q)
    return np.array(targets, dtype=float).reshape(-1, 6)


def send_urscript(
    script_path: str | Path,
    host: str,
    port: int = 30002,
    *,
    use_rtde: bool = False,
    timeout_s: float = 5.0,
) -> None:
    """Send a ``.script`` file to a UR controller (never called by the tests).

    Args:
        script_path: the program written by :func:`write_urscript`.
        host: controller address (IP or host name).
        port: secondary interface port (30002) for the plain-socket path.
        use_rtde: send through ``ur_rtde``'s RTDEControlInterface instead.
        timeout_s: socket timeout, s.

    Raises:
        MissingDependency: use_rtde without the ``ur_rtde`` package.
        UrrrtError: unreadable file or connection failure.
    """
    try:
        program = Path(script_path).read_bytes()
    except OSError as exc:
        raise UrrrtError(f"{script_path}: could not read the script: {exc}") from exc
    if use_rtde:
        try:
            import rtde_control
        except ImportError as exc:
            raise MissingDependency("ur_rtde", "rtde") from exc
        try:
            control = rtde_control.RTDEControlInterface(host)
            ok = control.sendCustomScriptFile(str(script_path))
        except Exception as exc:
            raise UrrrtError(f"ur_rtde could not send the script to {host}: {exc}") from exc
        if not ok:
            raise UrrrtError(f"the controller at {host} rejected the script")
        return
    if not (isinstance(port, int) and 0 < port < 65536):
        raise UrrrtError(f"port must be an integer in 1..65535, got {port!r}")
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            sock.sendall(program)
    except OSError as exc:
        raise UrrrtError(f"could not send the script to {host}:{port}: {exc}") from exc
    log.info("sent %s (%d bytes) to %s:%d", script_path, len(program), host, port)
