"""From a :class:`~urrrt.io.config.Config` (data) to the objects that plan: Robot, Scene.

The config module only reads and validates; this module is the one place that turns
the validated data into a :class:`~urrrt.kinematics.robot.Robot`, its obstacles and
tool, and a :class:`~urrrt.collision.scene.Scene`.  Every pose is converted into
``base_link`` here (the config may be written in the UR controller's ``base`` frame).
"""

from __future__ import annotations

import functools
import typing

import coal
import numpy as np

from urrrt.collision.scene import Scene
from urrrt.collision.shapes import (
    MAX_MESH_BYTES,
    Box,
    Capsule,
    Cylinder,
    Floor,
    Mesh,
    Obstacle,
    Sphere,
    Tool,
)
from urrrt.errors import InvalidArgument, SceneError
from urrrt.io.config import Config, PoseConfig, config_error, existing_file
from urrrt.kinematics.reach import arm_reach, limits_problem, reach_problem
from urrrt.kinematics.robot import Robot
from urrrt.kinematics.tcp import FLANGE, TCP, tool0_target
from urrrt.transforms import pose_from_xyz_rpy, xyz_rpy_from_pose

if typing.TYPE_CHECKING:
    from urrrt.planning.task import Step


def _shape(kind: str, name: str, center, rpy, size=None, radius=None, length=None):
    if kind == "box":
        return Box(name, center, size, rpy)
    if kind == "sphere":
        return Sphere(name, center, radius)
    if kind == "cylinder":
        return Cylinder(name, center, radius, length, rpy)
    return Capsule(name, center, radius, length, rpy)


#: The default floor lies this far (m) under the robot's fixed geometry when that
#: reaches below z = 0 of the root frame, so the two do not touch.
FLOOR_GAP = 0.001


def fixed_geometry_bottom(robot: Robot) -> float:
    """Lowest z (m, root frame) of the robot's collision geometry fixed to the root, or inf."""
    lowest = float("inf")
    for obj in robot.collision_model.geometryObjects:
        if obj.parentJoint != 0:
            continue
        geom = obj.geometry
        if isinstance(geom, coal.BVHModelBase):
            pts = np.asarray(geom.vertices(), dtype=float)
        else:  # a primitive: the corners of its axis-aligned bounding box
            aabb = geom.aabb_local
            lo, hi = np.asarray(aabb.min_, dtype=float), np.asarray(aabb.max_, dtype=float)
            pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        world = pts @ obj.placement.rotation.T + obj.placement.translation
        lowest = min(lowest, float(world[:, 2].min()))
    return lowest


def default_floor_z(robot: Robot) -> float:
    """Top (m, root frame) of the default floor: z = 0, or :data:`FLOOR_GAP` under the
    robot's fixed geometry where that reaches lower."""
    bottom = fixed_geometry_bottom(robot)
    return 0.0 if bottom >= FLOOR_GAP else min(0.0, bottom - FLOOR_GAP)


def build_obstacles(cfg: Config, robot: Robot) -> tuple[Obstacle, ...]:
    """The scene obstacles of a config, and its floor, in ``base_link`` (m, rad).

    Args:
        cfg: the config.
        robot: the arm (its fixed base sets the default floor height).

    Raises:
        ConfigError: a mesh obstacle's file does not exist, is not a regular file, cannot
            be loaded, has a vertex that is not finite, or looks drawn in millimetres.
    """
    out: list[Obstacle] = []
    for i, o in enumerate(cfg.obstacles):
        center, rpy = o.center, o.rpy
        if cfg.frame == "base":
            xyz, rpy_arr = xyz_rpy_from_pose(robot.from_ur_base(pose_from_xyz_rpy(center, rpy)))
            center, rpy = tuple(xyz), tuple(rpy_arr)
        if o.type == "mesh":
            path = existing_file(cfg, o.path, f"obstacles[{i}].path", MAX_MESH_BYTES)
            mesh = Mesh(o.name, path, center, rpy, o.scale)
            try:
                mesh.geometry()  # the file's content is part of the config: check it here
            except SceneError as exc:
                raise config_error(cfg.source, f"obstacles[{i}]", str(exc)) from exc
            out.append(mesh)
        else:
            out.append(_shape(o.type, o.name, center, rpy, o.size, o.radius, o.length))
    if cfg.floor.enabled:
        z = cfg.floor.z if cfg.floor.z is not None else default_floor_z(robot)
        out.append(Floor("floor", z))
    return tuple(out)


def build_tool(cfg: Config) -> Tool | None:
    """The :class:`~urrrt.collision.shapes.Tool` of a config (shape in the tool0 frame), or None."""
    t = cfg.robot.tool
    if t is None:
        return None
    return Tool(_shape(t.type, t.name, t.center, t.rpy, t.size, t.radius, t.length))


def load_robot(cfg: Config) -> Robot:
    """The :class:`~urrrt.kinematics.robot.Robot` of a config (``robot.srdf`` applies to names too).

    Raises:
        ConfigError: robot.urdf or robot.srdf names a file that does not exist.
        RobotLoadError: the URDF cannot be loaded.
    """
    srdf = existing_file(cfg, cfg.robot.srdf, "robot.srdf") if cfg.robot.srdf else None
    if cfg.robot.urdf is not None:
        return Robot.load(existing_file(cfg, cfg.robot.urdf, "robot.urdf"), srdf=srdf)
    return Robot.load(cfg.robot.name, srdf=srdf)


def build_scene(cfg: Config, robot: Robot | None = None) -> Scene:
    """The planning scene of a config: its robot (loaded unless given), obstacles, tool, padding.

    Raises:
        ConfigError: a file the config names does not exist.
        RobotLoadError, SceneError: the robot or the scene cannot be built.
    """
    robot = robot if robot is not None else load_robot(cfg)
    return Scene(robot, build_obstacles(cfg, robot), cfg.padding, build_tool(cfg))


def build_tcp(cfg: Config) -> TCP:
    """The TCP of a config (``[robot] tcp``, ``tcp_mm`` or ``tcp_pose``), or the flange.

    Raises:
        ConfigError: a TCP pose that :class:`~urrrt.kinematics.tcp.TCP` refuses.
    """
    r = cfg.robot
    try:
        if r.tcp is not None:
            return TCP.from_xyz_rpy(r.tcp.xyz, r.tcp.rpy)
        if r.tcp_mm is not None:
            return TCP.from_mm(r.tcp_mm.xyz, r.tcp_mm.rpy)
        if r.tcp_pose is not None:
            return TCP.from_pose_vector(r.tcp_pose)
    except InvalidArgument as exc:
        key = "tcp" if r.tcp is not None else "tcp_mm" if r.tcp_mm is not None else "tcp_pose"
        raise config_error(cfg.source, f"robot.{key}", str(exc)) from exc
    return FLANGE


def root_pose(cfg: Config, robot: Robot, T_file: np.ndarray) -> np.ndarray:
    """(4, 4) pose (m) written in the config's ``frame``, in the robot's root frame: turned
    from the UR controller's ``base`` when ``frame = "base"`` (through
    :meth:`Robot.from_ur_base`, which knows the root)."""
    return robot.from_ur_base(T_file) if cfg.frame == "base" else T_file


def target_pose(cfg: Config, robot: Robot, pose: PoseConfig) -> np.ndarray:
    """(4, 4) ``T_root_tool0`` (m) of a Cartesian start or goal: the numbers of the file in
    the root frame (:func:`root_pose`); with a TCP they are the TCP's pose, so tool0 is
    ``T_root_tcp @ inv(T_tool0_tcp)``."""
    return tool0_target(root_pose(cfg, robot, pose.pose_matrix()), build_tcp(cfg))


def build_steps(cfg: Config, robot: Robot) -> tuple[Step, ...]:
    """The library steps (:mod:`urrrt.planning.task`) of a config's ``[[steps]]``: TCP
    poses and offsets in the robot's root frame."""
    from urrrt.planning.task import AttachStep, DetachStep, LinearStep, MoveStep, WaitStep

    R_root_file = root_pose(cfg, robot, np.eye(4))[:3, :3]
    out: list[Step] = []
    for st in cfg.steps:
        if st.move is not None:
            if st.move.is_cartesian:
                T = root_pose(cfg, robot, st.move.pose_matrix())
                out.append(MoveStep(T=T, choice=st.move.branch_choice(), name=st.name))
            else:
                out.append(MoveStep(q=st.move.q(), choice=st.move.branch_choice(),
                                    name=st.name))
        elif st.linear is not None:
            if st.linear.is_offset:
                out.append(LinearStep(offset=R_root_file @ st.linear.offset(), name=st.name))
            else:
                out.append(LinearStep(T=root_pose(cfg, robot, st.linear.pose_matrix()),
                                      name=st.name))
        elif st.attach is not None:
            out.append(AttachStep(st.attach, st.name))
        elif st.detach is not None:
            out.append(DetachStep(st.detach, st.name))
        else:
            out.append(WaitStep(float(typing.cast(float, st.wait)), st.name))
    return tuple(out)


def check_reach(cfg: Config, robot: Robot) -> None:
    """Refuse a start or goal the arm cannot take: a Cartesian pose beyond its reach, or
    joint angles outside its joint limits.

    Raises:
        ConfigError: naming ``start.xyz`` / ``goal.xyz`` with the distance and the reach,
            or ``start.joints`` / ``goal.joints_deg`` ... with the joint and its limits.
    """
    poses = [("start", cfg.start)] + ([("goal", cfg.goal)] if cfg.goal is not None else [])
    poses += [(f"steps[{i}].move", st.move) for i, st in enumerate(cfg.steps)
              if st.move is not None]
    reach = functools.cache(lambda: arm_reach(robot))  # computed once, if a pose needs it
    for name, pose in poses:
        if pose.is_cartesian:
            problem = reach_problem(robot, target_pose(cfg, robot, pose), reach)
            if problem:
                raise config_error(cfg.source, f"{name}.xyz", problem)
        else:
            problem = limits_problem(robot, pose.q())
            if problem:
                key = "joints" if pose.joints is not None else "joints_deg"
                raise config_error(cfg.source, f"{name}.{key}", problem)
