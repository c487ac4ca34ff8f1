"""urrrt: exact, fast collision-free motion planning for UR-type arms.

Pipeline: config -> Robot (URDF in Pinocchio, coal geometry) -> analytic IK ->
RRT-Connect on a certified motion checker -> shortcut -> TOPP-RA retiming -> exports.
SI units everywhere inside (m, rad, s); poses are ``T_base_link_x`` (4, 4) arrays.

The names below are the public API (``docs/api.md`` walks through them); everything
else is reachable through its subpackage: ``kinematics``, ``collision``, ``planning``,
``timing``, ``io``, ``viz``, ``bench``, ``cli``.
"""

import importlib
import logging
import typing

if typing.TYPE_CHECKING:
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

#: The public names by the module that defines them, imported on first use
#: (:func:`__getattr__`).
_PUBLIC = {
    "urrrt.build": ("build_scene",),
    "urrrt.collision.scene": ("DEFAULT_PADDING", "Scene"),
    "urrrt.collision.shapes": ("Box", "Capsule", "Cylinder", "Floor", "Mesh", "Sphere", "Tool"),
    "urrrt.errors": (
        "ConfigError", "DHTableError", "ExportError", "FrameNotFound", "IKError",
        "InvalidArgument", "MissingDependency", "OutputError", "ProblemError", "RetimeError",
        "RobotLoadError", "SceneError", "SettingsError", "StageFailed", "TrajectoryCollision",
        "UnreachablePose", "UrrrtError",
    ),
    "urrrt.io.config": ("Config", "load_config"),
    "urrrt.io.moveit": ("load_mbm_folder", "read_motion_plan_request", "read_planning_scene"),
    "urrrt.io.urscript": ("write_urscript",),
    "urrrt.kinematics.ik": ("IKBatch", "ik", "ik_batch", "nearest_ik"),
    "urrrt.kinematics.robot": ("Robot",),
    "urrrt.kinematics.tcp": ("TCP",),
    "urrrt.pipeline": ("PipelineResult", "run"),
    "urrrt.planning.linear": ("plan_linear", "plan_pose"),
    "urrrt.planning.plan": ("PlannerSettings", "PlanResult", "PlanStatus", "plan"),
    "urrrt.planning.shortcut": ("ShortcutResult", "ShortcutSettings", "shortcut"),
    "urrrt.planning.task": (
        "AttachStep", "DetachStep", "LinearStep", "MoveStep", "TaskResult", "WaitStep",
        "plan_task", "retime_task",
    ),
    "urrrt.timing.retime": ("RetimeSettings", "retime"),
    "urrrt.timing.trajectory": ("Trajectory",),
}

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


def __getattr__(name: str):
    """The public names, imported on first use, all together, as ``import urrrt`` did
    when this module imported them (so ``import urrrt; urrrt.io.config`` works too).

    Importing urrrt alone (as ``urrrt.cli.main`` does, before :func:`urrrt.cli.main.main`
    sets the collector up for the program) imports no dependency: numpy, numba, coal and
    pinocchio come with the command (docs/bench-results.md, "urrrt plan CPU VI")."""
    if name.startswith("__"):
        raise AttributeError(f"module 'urrrt' has no attribute {name!r}")
    for module, names in _PUBLIC.items():
        values = importlib.import_module(module)
        globals().update({n: getattr(values, n) for n in names})
    if name not in globals():
        raise AttributeError(f"module 'urrrt' has no attribute {name!r}")
    return globals()[name]


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
