"""The problem file: TOML read with :mod:`tomllib` into validated frozen dataclasses.

Every section is a dataclass whose fields carry their documentation, unit and valid
range in ``field(metadata=...)``.  One generic reader walks those fields, so an
unknown key, a wrong type, a non-finite number or an out-of-range value is always a
:class:`~urrrt.errors.ConfigError` of the form::

    scene.toml: obstacles[2].size[0] = -0.1 is out of range; valid: > 0 (m)

``docs/config-reference.md`` is generated from the same metadata by
:func:`reference_markdown` (a test checks the page is up to date).

Units: lengths m, angles rad (``*_deg`` keys in degrees), times s.  All Cartesian
values are in ``base_link`` unless the file says ``frame = "base"`` (the UR
controller / teach-pendant base, ``base_link`` turned by pi about z).

A tool-down pose ``xyz + yaw`` means: tool0 z = -world z, tool0 x = world x turned by
yaw about world z, i.e. ``R = Rz(yaw) @ Rx(pi)``.  At yaw = 0 tool0 x points along
+x and tool0 y along -y.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import sys
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from urrrt.collision.scene import DEFAULT_PADDING
from urrrt.errors import ConfigError, printable, shown
from urrrt.io.files import MAX_INPUT_BYTES, not_a_file, parse_toml, read_text
from urrrt.kinematics.robot import BUILTIN_ROBOTS
from urrrt.planning.goals import LABELS, PREFERENCES, BranchChoice
from urrrt.planning.plan import PlannerSettings
from urrrt.planning.shortcut import ShortcutSettings
from urrrt.settings import MILLIMETRE_THRESHOLD, number_problem, range_text, setting
from urrrt.timing.retime import RetimeSettings
from urrrt.transforms import pose_from_xyz_rpy

FRAMES = ("base_link", "base")


_f = setting


# ---------------------------------------------------------------- sections
@dataclass(frozen=True)
class PoseConfig:
    """Start or goal: joint angles, or a Cartesian pose of tool0 (of the TCP when [robot]
    sets one).

    Give exactly one of ``joints``, ``joints_deg`` or ``xyz``; with ``xyz`` give
    exactly one of ``yaw`` (tool pointing down) or ``rpy``.  A Cartesian pose may name
    the IK branch to use (``branch``, or labels ``shoulder`` / ``elbow`` / ``wrist``,
    defined in :mod:`urrrt.planning.goals`); a goal also says how to pick among the free
    branches that match (``prefer``).
    """

    joints: tuple | None = _f(None, "Joint angles.", unit="rad", n=6, lo=-2 * math.pi,
                              hi=2 * math.pi)
    joints_deg: tuple | None = _f(None, "Joint angles in degrees (converted to rad).",
                                  unit="deg", n=6, lo=-360.0, hi=360.0)
    xyz: tuple | None = _f(None, "tool0 (or TCP) position.", unit="m", n=3, length=True)
    yaw: float | None = _f(None, "Tool pointing down, turned by yaw about world z "
                           "(R = Rz(yaw) Rx(pi)).", unit="rad", lo=-2 * math.pi,
                           hi=2 * math.pi)
    rpy: tuple | None = _f(None, "tool0 (or TCP) orientation, URDF roll/pitch/yaw "
                           "(R = Rz Ry Rx).", unit="rad", n=3, lo=-2 * math.pi,
                           hi=2 * math.pi)
    branch: int | None = _f(None, "Cartesian only: the IK branch index (order of "
                            "urrrt.kinematics.ik.ik).", lo=0, hi=7)
    shoulder: str | None = _f(None, "Cartesian only: shoulder branch.",
                              choices=LABELS["shoulder"])
    elbow: str | None = _f(None, "Cartesian only: elbow branch.", choices=LABELS["elbow"])
    wrist: str | None = _f(None, "Cartesian only: wrist branch.", choices=LABELS["wrist"])
    prefer: str | None = _f(None, "Goal only: among the free branches that match, the one "
                            "nearest the start in joint space (the default, 'nearest'), the "
                            "one with the most clearance, or any (the planner takes the first "
                            "it reaches).", choices=PREFERENCES)

    def branch_choice(self) -> BranchChoice:
        """The branch keys as a :class:`~urrrt.planning.goals.BranchChoice`."""
        return BranchChoice(self.branch, self.shoulder, self.elbow, self.wrist,
                            self.prefer or "nearest")

    @property
    def is_cartesian(self) -> bool:
        return self.xyz is not None

    def q(self) -> np.ndarray:
        """(6,) joint angles, rad (joint-space poses only)."""
        if self.joints is not None:
            return np.array(self.joints, dtype=float)
        if self.joints_deg is not None:
            return np.radians(np.array(self.joints_deg, dtype=float))
        raise ConfigError("this pose is Cartesian; use pose_matrix()")

    def pose_matrix(self) -> np.ndarray:
        """(4, 4) pose of tool0 in the frame the file is written in (the config's
        ``frame``), m; :func:`urrrt.build.target_pose` puts it in the robot's root frame."""
        # a Cartesian pose (validated on load) has xyz and one of yaw / rpy
        yaw = typing.cast(float, self.yaw)
        rpy = self.rpy if self.rpy is not None else (math.pi, 0.0, float(yaw))
        return pose_from_xyz_rpy(typing.cast(tuple, self.xyz), rpy)


@dataclass(frozen=True)
class ToolConfig:
    """A tool or payload on tool0, as one shape (centre and rpy in the tool0 frame)."""

    type: str = _f("cylinder", "Shape.", choices=("box", "sphere", "cylinder", "capsule"))
    name: str = _f("tool", "Name used in contact reports.")
    center: tuple = _f((0.0, 0.0, 0.06), "Centre in tool0.", unit="m", n=3, length=True)
    size: tuple | None = _f(None, "Box full edge lengths.", unit="m", n=3, lo=0.0,
                            lo_open=True, length=True)
    radius: float | None = _f(None, "Sphere/cylinder/capsule radius.", unit="m", lo=0.0,
                              lo_open=True, length=True)
    length: float | None = _f(None, "Cylinder/capsule length along local z.", unit="m",
                              lo=0.0, lo_open=True, length=True)
    rpy: tuple = _f((0.0, 0.0, 0.0), "Orientation in tool0.", unit="rad", n=3,
                    lo=-2 * math.pi, hi=2 * math.pi)


@dataclass(frozen=True)
class TcpConfig:
    """``[robot] tcp = {xyz, rpy}``: the TCP in the tool0 (flange) frame, m and rad."""

    xyz: tuple = _f((0.0, 0.0, 0.0), "TCP offset in tool0.", unit="m", n=3, length=True)
    rpy: tuple = _f((0.0, 0.0, 0.0), "TCP orientation in tool0, URDF roll/pitch/yaw.",
                    unit="rad", n=3, lo=-2 * math.pi, hi=2 * math.pi)


@dataclass(frozen=True)
class TcpMmConfig:
    """``[robot] tcp_mm = {xyz, rpy}``: the TCP in tool0 with the offset in mm (as the
    teach pendant shows it)."""

    xyz: tuple = _f((0.0, 0.0, 0.0), "TCP offset in tool0.", unit="mm", n=3,
                    lo=-1000 * MILLIMETRE_THRESHOLD, hi=1000 * MILLIMETRE_THRESHOLD)
    rpy: tuple = _f((0.0, 0.0, 0.0), "TCP orientation in tool0, URDF roll/pitch/yaw.",
                    unit="rad", n=3, lo=-2 * math.pi, hi=2 * math.pi)


@dataclass(frozen=True)
class RobotConfig:
    """The arm, and its TCP: give at most one of ``tcp``, ``tcp_mm`` and ``tcp_pose``.

    With a TCP, every Cartesian pose of the file (start, goal, steps) is a pose of the
    TCP; without one, of tool0.
    """

    name: str = _f("ur5", "Built-in arm.", choices=BUILTIN_ROBOTS)
    urdf: str | None = _f(None, "Path to a 6-revolute-joint URDF (relative to the config "
                          "file); overrides name.")
    srdf: str | None = _f(None, "SRDF whose disabled pairs filter self-collision.")
    tool: ToolConfig | None = _f(None, "Optional tool/payload table [robot.tool].")
    tcp: TcpConfig | None = _f(None, "TCP in tool0: {xyz = [m], rpy = [rad]}.")
    tcp_mm: TcpMmConfig | None = _f(None, "TCP in tool0: {xyz = [mm], rpy = [rad]}.")
    tcp_pose: tuple | None = _f(None, "TCP in tool0 as the pendant's p[x, y, z, rx, ry, rz]: "
                                "m, then a rotation vector (axis times angle).", unit="m, rad",
                                n=6, lo=-MILLIMETRE_THRESHOLD, hi=MILLIMETRE_THRESHOLD)


@dataclass(frozen=True)
class LinearConfig:
    """``linear = {...}`` of a step: a straight TCP line to an absolute pose (``xyz`` with
    ``yaw`` or ``rpy``, as a [goal]) or by a world-frame offset (``dx``, ``dy``, ``dz``; the
    orientation is held).  Give one form."""

    xyz: tuple | None = _f(None, "TCP position at the end of the line.", unit="m", n=3,
                           length=True)
    yaw: float | None = _f(None, "Tool pointing down, turned by yaw about world z.",
                           unit="rad", lo=-2 * math.pi, hi=2 * math.pi)
    rpy: tuple | None = _f(None, "TCP orientation at the end, URDF roll/pitch/yaw.",
                           unit="rad", n=3, lo=-2 * math.pi, hi=2 * math.pi)
    dx: float | None = _f(None, "Offset along world x.", unit="m", length=True,
                          lo=-MILLIMETRE_THRESHOLD, hi=MILLIMETRE_THRESHOLD)
    dy: float | None = _f(None, "Offset along world y.", unit="m", length=True,
                          lo=-MILLIMETRE_THRESHOLD, hi=MILLIMETRE_THRESHOLD)
    dz: float | None = _f(None, "Offset along world z.", unit="m", length=True,
                          lo=-MILLIMETRE_THRESHOLD, hi=MILLIMETRE_THRESHOLD)

    @property
    def is_offset(self) -> bool:
        return self.xyz is None

    def offset(self) -> np.ndarray:
        """(3,) world-frame offset, m (missing components 0)."""
        return np.array([self.dx or 0.0, self.dy or 0.0, self.dz or 0.0])

    def pose_matrix(self) -> np.ndarray:
        """(4, 4) TCP pose at the end, in the frame the file is written in, m."""
        rpy = self.rpy if self.rpy is not None else (math.pi, 0.0, float(self.yaw or 0.0))
        return pose_from_xyz_rpy(typing.cast(tuple, self.xyz), rpy)


#: The keys of a step that say what it does; exactly one per step.
STEP_ACTIONS = ("move", "linear", "attach", "detach", "wait")


@dataclass(frozen=True)
class StepConfig:
    """One ``[[steps]]`` entry of a task: exactly one of ``move``, ``linear``, ``attach``,
    ``detach`` and ``wait``.  Each step starts where the previous one ended ([start]
    for the first)."""

    name: str = _f("", "Free text naming the step (reports, program comments).")
    move: PoseConfig | None = _f(None, "Planned joint-space motion to a pose: a table like "
                                 "[goal] (joints, or a TCP pose with the branch keys).")
    linear: LinearConfig | None = _f(None, "Straight TCP line: {xyz, yaw | rpy} or "
                                     "{dx, dy, dz}.")
    attach: str | None = _f(None, "Obstacle name: carried on the tool from here on.")
    detach: str | None = _f(None, "Carried obstacle name: released where it is.")
    wait: float | None = _f(None, "Stand still for this long.", unit="s", lo=0.0, hi=3600.0)

    @property
    def action(self) -> str:
        """Which of :data:`STEP_ACTIONS` this step is."""
        return next(a for a in STEP_ACTIONS if getattr(self, a) is not None)


@dataclass(frozen=True)
class ObstacleConfig:
    """One ``[[obstacles]]`` entry.  Which keys apply depends on ``type``.

    box: center, size, rpy; sphere: center, radius; cylinder/capsule: center, radius,
    length, rpy; mesh: path, center, rpy, scale.
    """

    type: str = _f(MISSING, "Shape.", choices=("box", "sphere", "cylinder", "capsule", "mesh"))
    name: str = _f("", "Unique name (default '<type>_<index>').")
    center: tuple = _f((0.0, 0.0, 0.0), "Centre (mesh: origin).", unit="m", n=3, length=True)
    size: tuple | None = _f(None, "Box full edge lengths along its x, y, z.", unit="m", n=3,
                            lo=0.0, lo_open=True, length=True)
    radius: float | None = _f(None, "Radius.", unit="m", lo=0.0, lo_open=True, length=True)
    length: float | None = _f(None, "Length along local z.", unit="m", lo=0.0, lo_open=True,
                              length=True)
    rpy: tuple = _f((0.0, 0.0, 0.0), "Orientation, URDF roll/pitch/yaw.", unit="rad", n=3,
                    lo=-2 * math.pi, hi=2 * math.pi)
    path: str | None = _f(None, "Mesh file (STL/OBJ/DAE), relative to the config file.")
    scale: float = _f(1.0, "Mesh scale (0.001 for a mesh drawn in mm); the scaled mesh must "
                      f"lie within {MILLIMETRE_THRESHOLD:g} m of its origin.", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class FloorConfig:
    """Solid floor below z (a half-space), there unless the config says ``floor = false``.

    The arm stands on something: with no floor a planner happily swings the arm through
    the table it is mounted on.  By default the floor's top is z = 0 of the root frame
    (for a URDF on a pedestal, the real floor), lowered to just under the robot's fixed
    base geometry where that reaches below z = 0 (the stock UR base_link meshes reach
    z = -0.003 m).  ``floor = false`` (or ``enabled = false``) removes it.
    """

    enabled: bool = _f(True, "false: no floor.")
    z: float | None = _f(None, "Top of the floor in the root frame (default: see above).",
                         unit="m", lo=-5.0, hi=5.0)


@dataclass(frozen=True)
class OutputConfig:
    """Which optional outputs to write (path, trajectory and report are always written)."""

    urscript: bool = _f(True, "program.script (movej).")
    servoj: bool = _f(True, "program_servoj.script (servoj at rate_hz).")
    plots: bool = _f(True, "joints.png and tool_path.png.")
    replay: bool = _f(True, "replay.html (standalone meshcat animation).")


@dataclass(frozen=True)
class Config:
    """A whole problem.  Build with :func:`load_config` (or :func:`urrrt.io.legacy.load_legacy`)."""

    start: PoseConfig = _f(MISSING, "Start: [start] table.")
    goal: PoseConfig | None = _f(None, "Goal of a single move: [goal] table (required "
                                 "unless the file has [[steps]]).")
    steps: tuple = field(default=(), metadata={**_f((), "A task instead of a single move: "
                                                    "[[steps]] array of tables.").metadata,
                                                 "table": "StepConfig"})
    title: str = _f("", "Free text shown in the report.")
    frame: str = _f("base_link", "Frame of every Cartesian value in the file: base_link = "
                    "the URDF's root (base_link for the stock arms, a pedestal or world where "
                    "the URDF says so); base = the UR controller's base.", choices=FRAMES)
    padding: float = _f(DEFAULT_PADDING, "Safety margin between robot and obstacles.", unit="m",
                        lo=0.0, hi=0.5)
    robot: RobotConfig = _f(RobotConfig(), "[robot] table.")
    obstacles: tuple = _f((), "[[obstacles]] array of tables.")
    floor: FloorConfig = _f(FloorConfig(), "[floor] table, or floor = false for no floor.")
    planner: PlannerSettings = _f(PlannerSettings(), "[planner] table.")
    shortcut: ShortcutSettings = _f(ShortcutSettings(), "[shortcut] table.")
    retime: RetimeSettings = _f(RetimeSettings(), "[retime] table.")
    output: OutputConfig = _f(OutputConfig(), "[output] table.")
    source: str = field(default="<memory>", compare=False, metadata={"internal": True})


# ------------------------------------------------------------------ reading
def load_config(path: str | Path) -> Config:
    """Read and validate a TOML problem file.

    Raises:
        ConfigError: unreadable file, TOML syntax error, unknown key, wrong type,
            non-finite or out-of-range value (also a number too large for a float or an
            angle beyond 2 pi, which looks like degrees), millimetre-looking length, or an
            inconsistent start/goal/obstacle (message: file, key path, valid range).
    """
    path = Path(path)
    text = read_text(path, "config", ConfigError)
    return config_from_dict(parse_toml(text, path, ConfigError), source=str(path))


def config_from_dict(data: dict, source: str = "<memory>") -> Config:
    """Validate a parsed TOML document (dict) into a :class:`Config`."""
    if isinstance(data, dict) and isinstance(data.get("floor"), bool):  # floor = false
        data = {**data, "floor": {"enabled": data["floor"]}}
    cfg = _read(Config, data, "", source)
    return _replace(cfg, source=source)


def _replace(obj, **kw):
    return dataclasses.replace(obj, **kw)


#: Longest key path put into a message, characters (keys are user text too).
_KEY_LIMIT = 120


def config_error(source: str, key: str, msg: str) -> ConfigError:
    """``ConfigError('<file>: <key>: <msg>')``, file and key made printable."""
    where = printable(key, limit=_KEY_LIMIT) if key else "<top level>"
    return ConfigError(f"{printable(source)}: {where}: {msg}")


@functools.cache
def _annotation(text: str):
    """The type an annotation string names (annotations are strings: future import)."""
    return eval(text, vars(sys.modules[__name__]))


def _base_type(tp) -> tuple[Any, bool]:
    """(inner type, optional) of an annotation like ``float | None``."""
    if isinstance(tp, str):
        tp = _annotation(tp)
    args = typing.get_args(tp)
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        inner = [a for a in args if a is not type(None)]
        return inner[0], True
    return tp, False


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _fits_float(v) -> bool:
    """A number that converts to a float (an int of up to 308 digits)."""
    return not isinstance(v, int) or v.bit_length() <= 1023


def _check_number(
    value, meta: Mapping[str, Any], key: str, source: str, integer: bool
) -> float | int:
    if _is_number(value) and not _fits_float(value):
        raise config_error(source, key, f"{shown(value)} does not fit a 64-bit float; "
                           f"valid: {range_text(meta)}")
    problem = number_problem(value, meta, integer)
    if problem:
        if problem.startswith("expected"):
            text = f"{problem} {shown(value)}"
        else:
            text = f"{shown(value)} {problem}"
            if (meta.get("unit") == "rad" and "out of range" in problem
                    and not number_problem(math.radians(value), meta, integer)):
                # only a hint that would be valid: -1 rad is not -1 degree mistyped
                text += f"; if this is degrees, write {math.radians(value):.6g}"
        raise config_error(source, key, text)
    return int(value) if integer else float(value)


def _read_value(tp, value, meta: Mapping[str, Any], key: str, source: str,
                deg_key: str | None = None):
    """One value of a section, checked against its field metadata.

    Args:
        deg_key: the name of the same field in degrees, if the section has one.
    """
    if tp is bool:
        if not isinstance(value, bool):
            raise config_error(source, key, f"expected true or false, got {shown(value)}")
        return value
    if tp is int:
        return _check_number(value, meta, key, source, integer=True)
    if tp is float:
        return _check_number(value, meta, key, source, integer=False)
    if tp is str:
        if not isinstance(value, str):
            raise config_error(source, key, f"expected a string, got {shown(value)}")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise config_error(source, key, f"{shown(value)} is not Unicode text (it holds a "
                               "lone surrogate, e.g. from a file name that is not UTF-8)"
                               ) from None
        if meta.get("choices") and value not in meta["choices"]:
            raise config_error(source, key,
                               f"{shown(value)} is not valid; valid: {range_text(meta)}")
        return value
    if tp is tuple and meta.get("n"):
        n = meta["n"]
        if not isinstance(value, list) or len(value) != n:
            raise config_error(source, key, f"expected a list of {n} numbers, got "
                               f"{shown(value)}")
        # the finite numbers of the list (None elsewhere: those get their own message below)
        nums = [v if _is_number(v) and _fits_float(v) and math.isfinite(v) else None
                for v in value]
        if meta.get("length") and any(v is not None and abs(v) > MILLIMETRE_THRESHOLD
                                      for v in nums):
            fixed = ", ".join(shown(v) if x is None else f"{x / 1000.0:g}"
                              for v, x in zip(value, nums, strict=True))
            raise config_error(source, key, f"{shown(value)} looks like millimetres (|value| > "
                               f"{MILLIMETRE_THRESHOLD:g} m): urrrt lengths are metres, write "
                               f"[{fixed}]")
        if meta.get("unit") == "rad" and any(v is not None and abs(v) > 2 * math.pi
                                             for v in nums):
            if deg_key:
                fix = f"write {deg_key} = {shown(value)} instead"
            else:
                fix = "write [" + ", ".join(shown(v) if x is None else f"{math.radians(x):.6g}"
                                            for v, x in zip(value, nums, strict=True)) + "] (rad)"
            raise config_error(source, key, f"{shown(value)} is out of range; valid: each in "
                               f"[-2*pi, 2*pi] (rad); these look like degrees: {fix}")
        return tuple(_check_number(v, meta, f"{key}[{i}]", source, integer=False)
                     for i, v in enumerate(value))
    if tp is tuple:  # obstacles, steps
        table = StepConfig if meta.get("table") == "StepConfig" else ObstacleConfig
        if not isinstance(value, list):
            raise config_error(source, key, f"expected an array of tables ([[{key}]])")
        return tuple(_read(table, v, f"{key}[{i}]", source, index=i)
                     for i, v in enumerate(value))
    return _read(tp, value, key, source)


def _read(cls, table, key: str, source: str, index: int = 0):
    if not isinstance(table, dict):
        raise config_error(source, key, f"expected a table, got {shown(table)}")
    specs = {f.name: f for f in fields(cls) if not f.metadata.get("internal")}
    unknown = sorted(set(table) - set(specs))
    if unknown:
        name = unknown[0] if re.fullmatch(r"[A-Za-z0-9_-]+", unknown[0]) else shown(unknown[0])
        where = f"{key}.{name}" if key else name
        raise config_error(source, where, f"unknown key; valid keys here: {', '.join(specs)}")
    kwargs = {}
    for name, spec in specs.items():
        sub = f"{key}.{name}" if key else name
        if name not in table:
            if spec.default is MISSING:
                raise config_error(source, sub, f"missing; {spec.metadata['doc']}")
            continue
        tp, _optional = _base_type(spec.type)
        deg_key = f"{name}_deg" if f"{name}_deg" in specs else None
        kwargs[name] = _read_value(tp, table[name], spec.metadata, sub, source, deg_key)
    obj = cls(**kwargs)
    return _check(obj, table, key, source, index)


def _check(obj, table: dict, key: str, source: str, index: int):
    """Cross-field rules of one section."""

    def k(name: str) -> str:
        return f"{key}.{name}" if key else name

    if isinstance(obj, PoseConfig):
        given = [n for n in ("joints", "joints_deg", "xyz") if n in table]
        if len(given) != 1:
            raise config_error(source, key, "give exactly one of joints (rad), joints_deg or xyz "
                       f"(m, with yaw or rpy); got {given or 'none'}")
        if obj.xyz is None and ("yaw" in table or "rpy" in table):
            raise config_error(source, k("yaw" if "yaw" in table else "rpy"),
                       "only allowed with xyz (a Cartesian pose)")
        for name in ("branch", "shoulder", "elbow", "wrist"):
            if obj.xyz is None and name in table:
                raise config_error(source, k(name), "only allowed with xyz (a branch of a "
                                   "Cartesian pose); a joint-space pose is one configuration")
        if key == "start" and "prefer" in table:
            raise config_error(source, k("prefer"), "only allowed in [goal]; a Cartesian start "
                               "takes the matching branch with the most clearance")
        if obj.xyz is not None and (("yaw" in table) == ("rpy" in table)):
            raise config_error(source, key, "a Cartesian pose needs exactly one of yaw (rad, tool "
                       "pointing down) or rpy (rad)")
    if isinstance(obj, ObstacleConfig):
        needs = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"),
                 "capsule": ("radius", "length"), "mesh": ("path",)}[obj.type]
        allowed = {"type", "name", "center"} | set(needs) | (
            {"rpy"} if obj.type != "sphere" else set()) | (
            {"scale"} if obj.type == "mesh" else set())
        for n in needs:
            if n not in table:
                raise config_error(source, k(n), f"missing; a {obj.type} needs {', '.join(needs)}")
        extra = sorted(set(table) - allowed)
        if extra:
            raise config_error(source, k(extra[0]), f"not used by a {obj.type}; valid keys for a "
                       f"{obj.type}: {', '.join(sorted(allowed))}")
        if not obj.name:
            obj = _replace(obj, name=f"{obj.type}_{index}")
    if isinstance(obj, ToolConfig):
        needs = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"),
                 "capsule": ("radius", "length")}[obj.type]
        for n in needs:
            if n not in table:
                raise config_error(source, k(n),
                                   f"missing; a {obj.type} tool needs {', '.join(needs)}")
    if isinstance(obj, RobotConfig):
        given = [n for n in ("tcp", "tcp_mm", "tcp_pose") if n in table]
        if len(given) > 1:
            raise config_error(source, k(given[1]), f"give at most one of tcp (m), tcp_mm (mm) "
                               f"and tcp_pose (p[x, y, z, rx, ry, rz]); got {', '.join(given)}")
    if isinstance(obj, LinearConfig):
        offsets = [n for n in ("dx", "dy", "dz") if n in table]
        if offsets and "xyz" in table:
            raise config_error(source, k(offsets[0]), "give either an absolute pose (xyz with "
                               "yaw or rpy) or an offset (dx, dy, dz), not both")
        if not offsets and "xyz" not in table:
            raise config_error(source, key, "give an absolute pose (xyz with yaw or rpy) or an "
                               "offset (dx, dy, dz, m)")
        if offsets and ("yaw" in table or "rpy" in table):
            raise config_error(source, k("yaw" if "yaw" in table else "rpy"), "an offset holds "
                               "the orientation; yaw / rpy only go with xyz")
        if "xyz" in table and ("yaw" in table) == ("rpy" in table):
            raise config_error(source, key, "an absolute pose needs exactly one of yaw (rad, "
                               "tool pointing down) or rpy (rad)")
    if isinstance(obj, StepConfig):
        given = [n for n in STEP_ACTIONS if n in table]
        if len(given) != 1:
            raise config_error(source, key, f"give exactly one of {', '.join(STEP_ACTIONS)}; "
                               f"got {', '.join(given) or 'none'}")
    if isinstance(obj, Config):
        first: dict[str, int] = {}
        for i, n in enumerate(o.name for o in obj.obstacles):
            if first.setdefault(n, i) != i:
                raise config_error(source, f"obstacles[{i}].name", f"{shown(n)} is used twice; "
                                   "names must be unique")
        if obj.steps and "goal" in table:
            raise config_error(source, "goal", "a task ([[steps]]) has no [goal]: its last step "
                               "says where it ends")
        if not obj.steps and obj.goal is None:
            raise config_error(source, "goal", "missing; give a [goal] table (a single move) or "
                               "[[steps]] (a task)")
        _check_parts(obj, source)
    return obj


def _check_parts(cfg: Config, source: str) -> None:
    """Attach names an obstacle that is not carried; detach one that is."""
    free = {o.name for o in cfg.obstacles}
    held: set[str] = set()
    for i, st in enumerate(cfg.steps):
        if st.attach is not None:
            if st.attach not in free:
                why = "it is carried already" if st.attach in held else (
                    f"obstacles: {shown(sorted(free))}")
                raise config_error(source, f"steps[{i}].attach",
                                   f"{shown(st.attach)} is no obstacle here; {why}")
            free.remove(st.attach)
            held.add(st.attach)
        if st.detach is not None:
            if st.detach not in held:
                raise config_error(source, f"steps[{i}].detach", f"{shown(st.detach)} is not "
                                   f"carried here; carried: {shown(sorted(held))}")
            held.remove(st.detach)
            free.add(st.detach)


def resolve_path(cfg: Config, p: str) -> Path:
    """A path from the config, relative to the config file's folder."""
    path = Path(p).expanduser()
    if not path.is_absolute() and cfg.source != "<memory>":
        path = Path(cfg.source).resolve().parent / path
    return path


def with_absolute_paths(cfg: Config) -> Config:
    """``cfg`` with every file it names (robot.urdf, robot.srdf, mesh paths) made absolute,
    so that a copy written elsewhere (an output folder's scene.toml) names the same files."""

    def absolute(p: str | None) -> str | None:
        return None if p is None else str(resolve_path(cfg, p))

    robot = _replace(cfg.robot, urdf=absolute(cfg.robot.urdf), srdf=absolute(cfg.robot.srdf))
    obstacles = tuple(_replace(o, path=absolute(o.path)) for o in cfg.obstacles)
    return _replace(cfg, robot=robot, obstacles=obstacles)


def existing_file(cfg: Config, p: str, key: str, max_bytes: int = MAX_INPUT_BYTES) -> Path:
    """:func:`resolve_path` of a file that must exist and be a regular file.

    Args:
        max_bytes: the largest size accepted (default: that of every text input).

    Raises:
        ConfigError: naming the key, when the file does not exist or is a folder, a
            FIFO, a device or larger than ``max_bytes``.
    """
    path = resolve_path(cfg, p)
    problem = not_a_file(path, max_bytes)
    if problem:
        raise config_error(cfg.source, key, f"file {printable(str(path))} {problem}"
                           + (" (relative paths are read from the config file's folder)"
                              if problem == "does not exist" else ""))
    return path


# ----------------------------------------------------------- writing / docs
def to_toml(cfg: Config, header: str = "") -> str:
    """TOML text that :func:`load_config` reads back to an equal Config.

    Every value is encoded by :mod:`tomli_w`, so strings of any content (quotes,
    backslashes, newlines, control and non-BMP characters) round-trip exactly.

    Args:
        cfg: the config.
        header: text put first as comment lines (any text: each line is made printable).
    """
    lines: list[str] = [toml_comment(line) for line in header.split("\n")] if header else []
    top = [f for f in fields(Config) if not f.metadata.get("internal")]
    for f in top:
        v = getattr(cfg, f.name)
        if is_scalar(v):
            lines.append(f"{f.name} = {toml_value(v)}")
    for f in top:
        v = getattr(cfg, f.name)
        if f.name == "obstacles":
            for o in v:
                lines += ["", "[[obstacles]]"] + _table_lines(o)
        elif f.name == "steps":
            for st in v:
                lines += ["", "[[steps]]"] + _step_lines(st)
        elif v is not None and not is_scalar(v):
            lines += ["", f"[{f.name}]"] + _table_lines(v)
            if f.name == "robot":
                for sub in ("tool", "tcp", "tcp_mm"):
                    if getattr(v, sub) is not None:
                        lines += ["", f"[robot.{sub}]"] + _table_lines(getattr(v, sub))
    return "\n".join(lines) + "\n"


def toml_comment(text: str) -> str:
    """One TOML comment line saying ``text`` (control characters and newlines escaped)."""
    return f"# {printable(text)}".rstrip()


def is_scalar(v) -> bool:
    return isinstance(v, (str, bool, int, float))


def _table_lines(obj) -> list[str]:
    out = []
    for f in fields(obj):
        v = getattr(obj, f.name)
        if v is None or not (is_scalar(v) or isinstance(v, tuple)):
            continue
        if isinstance(obj, ObstacleConfig) and f.name in ("rpy", "scale") and v == f.default:
            continue
        out.append(f"{f.name} = {toml_value(v)}")
    return out


def _step_lines(st: StepConfig) -> list[str]:
    """The lines of one [[steps]] table (a move or linear as an inline table)."""
    out = [f"name = {toml_value(st.name)}"] if st.name else []
    action = getattr(st, st.action)
    if dataclasses.is_dataclass(action):
        inner = ", ".join(_table_lines(action))
        out.append(f"{st.action} = {{ {inner} }}")
    else:
        out.append(f"{st.action} = {toml_value(action)}")
    return out


def toml_value(v) -> str:
    """One TOML value on one line (bool, str, number or a tuple of them), by :mod:`tomli_w`."""
    if isinstance(v, tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return tomli_w.dumps({"v": v}).removeprefix("v = ").removesuffix("\n")
