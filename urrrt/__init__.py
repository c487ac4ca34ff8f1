"""urrrt: exact, fast collision-free motion planning for UR-type arms.

Pipeline: config -> Robot (URDF in Pinocchio, coal geometry) -> analytic IK ->
RRT-Connect on a certified motion checker -> shortcut -> TOPP-RA retiming -> exports.
SI units everywhere inside (m, rad, s); poses are ``T_base_link_x`` (4, 4) arrays.

The names below are the public API (``docs/api.md`` walks through them); everything
else is reachable through its subpackage: ``kinematics``, ``collision``, ``planning``,
``timing``, ``io``, ``viz``, ``bench``, ``cli``.
"""

import logging

from urrrt.build import build_scene
from urrrt.collision.scene import DEFAULT_PADDING, Scene
from urrrt.collision.shapes import Box, Capsule, Cylinder, Floor, Mesh, Sphere, Tool
from urrrt.errors import (
    ConfigError,
    DHTableError,
    ExportError,
    FrameNotFound,
    IKError,
    InvalidArgument,
    MissingDependency,
    OutputError,
    ProblemError,
    RetimeError,
    RobotLoadError,
    SceneError,
    SettingsError,
    StageFailed,
    TrajectoryCollision,
    UnreachablePose,
    UrrrtError,
)
from urrrt.io.config import Config, load_config
from urrrt.io.moveit import load_mbm_folder, read_motion_plan_request, read_planning_scene
from urrrt.io.urscript import write_urscript
from urrrt.kinematics.ik import IKBatch, ik, ik_batch, nearest_ik
from urrrt.kinematics.robot import Robot
from urrrt.kinematics.tcp import TCP
from urrrt.pipeline import PipelineResult, run
from urrrt.planning.linear import plan_linear, plan_pose
from urrrt.planning.plan import PlannerSettings, PlanResult, PlanStatus, plan
from urrrt.planning.shortcut import ShortcutResult, ShortcutSettings, shortcut
from urrrt.planning.task import (
    AttachStep,
    DetachStep,
    LinearStep,
    MoveStep,
    TaskResult,
    WaitStep,
    plan_task,
    retime_task,
)
from urrrt.timing.retime import RetimeSettings, retime
from urrrt.timing.trajectory import Trajectory

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "AttachStep",
    "DetachStep",
    "LinearStep",
    "MoveStep",
    "TaskResult",
    "WaitStep",
    "DEFAULT_PADDING",
    "Box",
    "Capsule",
    "Config",
    "ConfigError",
    "Cylinder",
    "DHTableError",
    "ExportError",
    "Floor",
    "FrameNotFound",
    "IKBatch",
    "IKError",
    "InvalidArgument",
    "Mesh",
    "MissingDependency",
    "OutputError",
    "PipelineResult",
    "PlanResult",
    "PlanStatus",
    "PlannerSettings",
    "ProblemError",
    "RetimeError",
    "RetimeSettings",
    "Robot",
    "RobotLoadError",
    "Scene",
    "SceneError",
    "SettingsError",
    "ShortcutResult",
    "ShortcutSettings",
    "Sphere",
    "StageFailed",
    "TCP",
    "Tool",
    "Trajectory",
    "TrajectoryCollision",
    "UnreachablePose",
    "UrrrtError",
    "build_scene",
    "ik",
    "ik_batch",
    "load_config",
    "load_mbm_folder",
    "nearest_ik",
    "plan",
    "plan_linear",
    "plan_pose",
    "plan_task",
    "retime_task",
    "read_motion_plan_request",
    "read_planning_scene",
    "retime",
    "run",
    "shortcut",
    "write_urscript",
]
__version__ = "0.1.0"
