"""The arm: a URDF loaded into Pinocchio, with coal collision geometry and UR limits.

Frames (see ``docs/conventions.md``):

* The **root frame** is the URDF's root link (``base_link`` for the example-robot-data
  arms, ``world`` for Universal Robots' e-Series descriptions, ``world``/``offset_link``
  for an arm on a pedestal).  Every pose urrrt computes (:meth:`Robot.fk`, IK targets,
  obstacles) is expressed in it.  ``Robot.T_root_base_link`` places the arm's
  ``base_link`` in it (the identity when the root is base_link).
* ``tool0`` is the UR DH flange frame (z out of the flange).  It is added to the
  model when the URDF lacks it.
* The UR controller's ``base`` frame is ``base_link`` turned by pi about z:
  ``T_base_link_base = Rz(pi)``.  Use :meth:`Robot.to_ur_base` /
  :meth:`Robot.from_ur_base` on any pose that leaves or enters the program through the
  controller (they include ``T_root_base_link``).

Transforms are named ``T_a_b``: the pose of frame b in frame a, a (4, 4) array in m.
"""

from __future__ import annotations

import importlib.metadata
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from urrrt.errors import FrameNotFound, InvalidArgument, RobotLoadError
from urrrt.kinematics.model_cache import cached_geometry
from urrrt.kinematics.urdf import CONTINUOUS_LIMIT, PreparedURDF, prepare_urdf
from urrrt.resources import data_path
from urrrt.transforms import T_BASE_LINK_UR_BASE, rigid_inverse

log = logging.getLogger(__name__)

#: Arms whose URDF comes from the example-robot-data package (CB-series).
ERD_ROBOTS = ("ur3", "ur5", "ur10")
#: Arms whose URDF is Universal Robots' own description, shipped in urrrt/data/ur_description.
UR_DESCRIPTION_ROBOTS = ("ur3e", "ur5e", "ur10e", "ur16e", "ur20", "ur30")
#: Names accepted by :meth:`Robot.load` besides a URDF path.
BUILTIN_ROBOTS = ERD_ROBOTS + UR_DESCRIPTION_ROBOTS

_DEG = math.pi / 180.0
_UR_MANUAL = "Universal Robots e-Series User Manual, {model}, Version {version}"
#: Published joint speed limits: name -> ((6,) deg/s, source).  CB-series: Universal Robots
#: technical specifications; e-Series and UR20/UR30: the user manuals as cited in
#: Universal_Robots_ROS2_Description config/<model>/joint_limits.yaml (release 2.4.5).
_PUBLISHED_SPEEDS: dict[str, tuple[tuple[float, ...], str]] = {
    "ur3": ((180, 180, 180, 360, 360, 360),
            "Universal Robots UR3 technical specifications: base, shoulder, elbow 180 deg/s, "
            "wrists 360 deg/s"),
    "ur5": ((180,) * 6, "Universal Robots UR5 technical specifications: all joints 180 deg/s"),
    "ur10": ((120, 120, 180, 180, 180, 180),
             "Universal Robots UR10 technical specifications: base, shoulder 120 deg/s, "
             "others 180 deg/s"),
    "ur3e": ((180, 180, 180, 360, 360, 360), _UR_MANUAL.format(model="UR3e", version="5.8")),
    "ur5e": ((180,) * 6, _UR_MANUAL.format(model="UR5e", version="5.8")),
    "ur10e": ((120, 120, 180, 180, 180, 180), _UR_MANUAL.format(model="UR10e", version="5.8")),
    "ur16e": ((120, 120, 180, 180, 180, 180), _UR_MANUAL.format(model="UR16e", version="5.8")),
    "ur20": ((120, 120, 150, 210, 210, 210), _UR_MANUAL.format(model="UR20", version="5.14")),
    # upstream's ur30 joint_limits.yaml cites the UR20 manual for the same speeds
    "ur30": ((120, 120, 150, 210, 210, 210),
             _UR_MANUAL.format(model="UR20", version="5.14") + " (cited for the UR30)"),
}
#: Published joint speed limits, rad/s: name -> (6,).
PUBLISHED_VELOCITY_LIMITS = {
    name: np.array(deg, dtype=float) * _DEG for name, (deg, _) in _PUBLISHED_SPEEDS.items()
}


def velocity_source(name: str) -> str:
    """Where the speed limits of a built-in arm come from ("URDF" for any other arm)."""
    if name not in _PUBLISHED_SPEEDS:
        return "URDF"
    return f"min(URDF <limit velocity>, {_PUBLISHED_SPEEDS[name][1]})"


#: Default joint acceleration limit, rad/s^2.  UR publishes none; 180 deg/s^2 is
#: the value of Universal_Robots_ROS2_Description config/ur5e/joint_limits.yaml.
DEFAULT_ACCELERATION_LIMIT = 180.0 * _DEG
ACCELERATION_SOURCE = (
    "180 deg/s^2 on every joint: UR publishes no joint acceleration limit; this is the value "
    "in Universal_Robots_ROS2_Description config/ur5e/joint_limits.yaml"
)


def erd_root() -> Path:
    """The ``robots`` folder of the installed example-robot-data package."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:  # pragma: no cover - declared dep
        raise RobotLoadError(
            "example-robot-data is not installed; `pip install example-robot-data`"
        ) from exc
    for rel in ("cmeel.prefix/share/example-robot-data/robots", "share/example-robot-data/robots"):
        root = Path(str(dist.locate_file(rel)))
        if root.is_dir():
            return root
    raise RobotLoadError("example-robot-data is installed but its robots/ folder was not found")


def builtin_urdf(name: str) -> Path:
    """The URDF of a built-in arm (a name in :data:`BUILTIN_ROBOTS`)."""
    if name in ERD_ROBOTS:
        return erd_root() / "ur_description" / "urdf" / f"{name}_robot.urdf"
    return data_path("ur_description", "urdf", f"{name}.urdf")


def builtin_paths(name: str) -> tuple[Path, Path]:
    """URDF and SRDF paths of a built-in arm (a name in :data:`BUILTIN_ROBOTS`).

    The SRDF is example-robot-data's when it ships one (ur5), else the one urrrt derived
    with ``tools/derive_srdf.py`` (a built-in arm without one would collide everywhere).
    """
    urdf = builtin_urdf(name)
    if name in ERD_ROBOTS:
        srdf = erd_root() / "ur_description" / "srdf" / f"{name}.srdf"
        if srdf.is_file():
            return urdf, srdf
    return urdf, data_path("srdf", f"{name}.srdf")


@dataclass(frozen=True, eq=False)
class Robot:
    """A 6-revolute-joint arm.  Read-only once built; use :meth:`Robot.load`.

    Attributes:
        name: a name in :data:`BUILTIN_ROBOTS` or the URDF's robot name.
        urdf_path: the URDF file that was loaded.
        srdf_path: the SRDF whose disabled pairs filter self-collision, or None.
        model: the Pinocchio model (with a ``tool0`` frame); its world is the root link.
        collision_model: Pinocchio GeometryModel of the URDF collision geometry (every
            link's, a gripper's included), with self-collision pairs (all pairs on
            different joints minus the SRDF's).
        joint_names: the 6 actuated joints, in configuration order.
        q_lower, q_upper: (6,) joint position limits, rad (a continuous joint gets
            +-``continuous_limit``).
        v_max: (6,) joint speed limits, rad/s (source: ``velocity_source``).
        a_max: (6,) joint acceleration limits, rad/s^2 (source: ``acceleration_source``).
        package_dirs: folders Pinocchio resolves the original URDF's meshes from.
        root_link: the URDF's root link, the frame every pose is expressed in.
        T_root_base_link: (4, 4) pose of ``base_link`` in the root frame, m.
        continuous_joints: joints that are ``continuous`` in the URDF; planned as plain
            angles within their limits, never wrapped.
        urdf_xml: the URDF text Pinocchio parsed (absolute mesh paths, continuous joints
            made revolute).
    """

    name: str
    urdf_path: Path
    srdf_path: Path | None
    model: pin.Model
    collision_model: pin.GeometryModel
    joint_names: tuple[str, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    velocity_source: str
    acceleration_source: str
    package_dirs: tuple[str, ...] = ()
    root_link: str = "base_link"
    T_root_base_link: np.ndarray = field(default_factory=lambda: np.eye(4))
    continuous_joints: tuple[str, ...] = ()
    urdf_xml: str = field(default="", repr=False)
    _data: pin.Data = field(init=False, repr=False)
    _visual: list[pin.GeometryModel] = field(init=False, repr=False, default_factory=list)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_data", self.model.createData())
        for arr in (self.q_lower, self.q_upper, self.v_max, self.a_max, self.T_root_base_link):
            arr.setflags(write=False)

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        name_or_urdf: str | Path,
        *,
        srdf: str | Path | None = None,
        package_dirs: tuple[str | Path, ...] | list[str | Path] = (),
        continuous_limit: float = CONTINUOUS_LIMIT,
    ) -> Robot:
        """Load a built-in arm (:data:`BUILTIN_ROBOTS`) or any UR-type 6-revolute-joint URDF.

        Args:
            name_or_urdf: a name in :data:`BUILTIN_ROBOTS` or a path to a URDF file.
            srdf: optional SRDF whose ``disable_collisions`` entries filter the
                self-collision pairs (built-in arms find theirs automatically).
            package_dirs: folders searched first for ``package://NAME/...`` meshes
                (then the folders above the URDF, then example-robot-data's share
                folder; see :mod:`urrrt.kinematics.urdf`).
            continuous_limit: a ``continuous`` joint is planned within +-this, rad.

        Raises:
            RobotLoadError: the name is unknown, the file is missing or unreadable, a mesh
                cannot be found, the model does not have exactly 6 revolute joints, or
                base_link is not fixed to the root link.
        """
        key = str(name_or_urdf)
        srdf_path: Path | None = None
        if key.lower() in BUILTIN_ROBOTS:
            name = key.lower()
            urdf_path, srdf_path = builtin_paths(name)
        else:
            urdf_path = Path(key).expanduser()
            if not urdf_path.is_file():
                raise RobotLoadError(
                    f"robot {key!r} is neither a built-in name ({', '.join(BUILTIN_ROBOTS)}) "
                    "nor an existing URDF file"
                )
            name = ""
        prepared = prepare_urdf(
            urdf_path, tuple(package_dirs), continuous_limit, (erd_root().parent.parent,)
        )
        name = name or prepared.robot_name
        revolute = prepared.revolute_joints
        if len(revolute) != 6 or len(prepared.moving_joints) != 6:
            others = [f"{n} ({t})" for n, t in prepared.moving_joints if n not in revolute]
            raise RobotLoadError(
                f"{urdf_path}: urrrt plans for arms with exactly 6 revolute joints; this URDF "
                f"has {len(revolute)} revolute joint(s)"
                + (f" ({', '.join(revolute)})" if revolute else "")
                + (f" and other moving joints: {', '.join(others)}" if others else "")
            )
        if srdf is not None:
            srdf_path = Path(srdf).expanduser()
            if not srdf_path.is_file():
                raise RobotLoadError(f"SRDF file {srdf_path} does not exist")
        model, collision = _build(prepared)
        if not model.existFrame("tool0"):
            _add_tool0(model)
        collision.addAllCollisionPairs()
        if srdf_path is not None:
            try:
                pin.removeCollisionPairs(model, collision, str(srdf_path))
            except Exception as exc:  # pinocchio raises bare RuntimeError on a bad SRDF
                raise RobotLoadError(f"{srdf_path}: pinocchio could not read the SRDF: {exc}") \
                    from exc
        joint_names = tuple(model.names[i] for i in range(1, model.njoints))
        urdf_v = np.array(model.velocityLimit, dtype=float)
        bad = np.flatnonzero(~(np.isfinite(urdf_v) & (urdf_v > 0)))
        if len(bad):  # a joint that cannot move cannot be retimed (toppra divides by it)
            raise RobotLoadError(f"{urdf_path}: joint {joint_names[bad[0]]!r} has <limit "
                                 f"velocity=\"{urdf_v[bad[0]]:g}\">; give its speed limit in "
                                 "rad/s, > 0")
        v_max = urdf_v.copy()
        if name in PUBLISHED_VELOCITY_LIMITS:
            v_max = np.minimum(urdf_v, PUBLISHED_VELOCITY_LIMITS[name])
        return cls(
            name=name,
            urdf_path=urdf_path,
            srdf_path=srdf_path,
            model=model,
            collision_model=collision,
            joint_names=joint_names,
            q_lower=np.array(model.lowerPositionLimit, dtype=float),
            q_upper=np.array(model.upperPositionLimit, dtype=float),
            v_max=v_max,
            a_max=np.full(6, DEFAULT_ACCELERATION_LIMIT),
            velocity_source=velocity_source(name),
            acceleration_source=ACCELERATION_SOURCE,
            package_dirs=prepared.package_dirs,
            root_link=prepared.root_link,
            T_root_base_link=_root_base_link(model, urdf_path),
            continuous_joints=prepared.continuous_joints,
            urdf_xml=prepared.xml,
        )

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Pinocchio GeometryModel of the visual meshes, read from :attr:`urdf_xml` on first
        use and kept: only a viewer or a replay draws them, and reading the COLLADA meshes
        of a UR arm takes ~0.3 s of a plan without a replay.

        Raises:
            RobotLoadError: pinocchio cannot read a visual mesh.
        """
        if not self._visual:
            try:
                visual = pin.buildGeomFromUrdfString(self.model, self.urdf_xml,
                                                     pin.GeometryType.VISUAL)
            except Exception as exc:  # pinocchio raises bare RuntimeError/ValueError
                raise RobotLoadError(f"{self.urdf_path}: pinocchio could not load the "
                                     f"visual meshes: {exc}") from exc
            self._visual.append(visual)
        return self._visual[0]

    # ----------------------------------------------------------------- frames
    @property
    def T_root_ur_base(self) -> np.ndarray:
        """(4, 4) pose of the UR controller ``base`` frame in the root frame, m."""
        return self.T_root_base_link @ T_BASE_LINK_UR_BASE

    def to_ur_base(self, T_root_x: np.ndarray) -> np.ndarray:
        """Re-express a (4, 4) pose given in the root frame in the UR controller ``base``.

        ``T_base_x = inv(T_root_base_link @ T_base_link_base) @ T_root_x`` (m).
        """
        return rigid_inverse(self.T_root_ur_base) @ np.asarray(T_root_x, dtype=float)

    def from_ur_base(self, T_base_x: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_ur_base`: (4, 4) pose in UR ``base`` -> pose in the root frame."""
        return self.T_root_ur_base @ np.asarray(T_base_x, dtype=float)

    # --------------------------------------------------------------- kinematics
    @property
    def frame_names(self) -> list[str]:
        """Every frame of the model (links, joints and fixed frames)."""
        return [f.name for f in self.model.frames]

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InvalidArgument(f"q must be 6 finite joint angles in rad, got {q!r}")
        return q

    def fk(self, q: np.ndarray, frame: str = "tool0") -> np.ndarray:
        """Forward kinematics.

        Args:
            q: (6,) joint angles, rad.
            frame: any name in :attr:`frame_names` (default the flange ``tool0``).

        Returns:
            (4, 4) ``T_root_<frame>`` (pose in the root frame :attr:`root_link`), m.
        """
        q = self._check_q(q)
        if not self.model.existFrame(frame):
            raise FrameNotFound(frame, self.frame_names)
        fid = self.model.getFrameId(frame)
        data = self._data
        pin.forwardKinematics(self.model, data, q)
        T_root_frame = pin.updateFramePlacement(self.model, data, fid)  # data.oMf: o = root
        return T_root_frame.homogeneous.copy()

    def frames(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """All frame poses at q: ``{name: (4, 4) T_root_name}``, m."""
        q = self._check_q(q)
        data = self._data
        pin.framesForwardKinematics(self.model, data, q)
        return {f.name: data.oMf[i].homogeneous.copy() for i, f in enumerate(self.model.frames)}

    def joint_axes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint axes at q (rad) in the root frame: (6, 3) point on each (m), (6, 3) directions."""
        q = self._check_q(q)
        data = self._data
        pin.forwardKinematics(self.model, data, q)
        points = np.zeros((6, 3))
        dirs = np.zeros((6, 3))
        for k in range(6):
            T_root_joint = data.oMi[k + 1]
            axis_local = joint_axis_local(self.model, k + 1)
            points[k] = T_root_joint.translation
            dirs[k] = T_root_joint.rotation @ axis_local
        return points, dirs

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        """True if every joint of the (6,) q (rad) is inside [q_lower - tol, q_upper + tol]."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.q_lower - tol) and np.all(q <= self.q_upper + tol))


def joint_axis_local(model: pin.Model, joint_id: int) -> np.ndarray:
    """Unit rotation axis of a revolute joint in its own joint frame."""
    short = model.joints[joint_id].shortname()
    if short.endswith("RX"):
        return np.array([1.0, 0.0, 0.0])
    if short.endswith("RY"):
        return np.array([0.0, 1.0, 0.0])
    if short.endswith("RZ"):
        return np.array([0.0, 0.0, 1.0])
    axis = np.array(model.joints[joint_id].extract().axis, dtype=float)
    return axis / np.linalg.norm(axis)


def _build(prepared: PreparedURDF) -> tuple[pin.Model, pin.GeometryModel]:
    """Pinocchio model and collision geometry of a prepared URDF (the geometry read from
    the disk cache when it holds it: :mod:`urrrt.kinematics.model_cache`; the visual
    geometry is read on first use: :attr:`Robot.visual_model`)."""
    try:
        model = pin.buildModelFromXML(prepared.xml)
        collision = cached_geometry(prepared, lambda: pin.buildGeomFromUrdfString(
            model, prepared.xml, pin.GeometryType.COLLISION))
    except Exception as exc:  # pinocchio raises bare RuntimeError/ValueError
        raise RobotLoadError(
            f"{prepared.path}: pinocchio could not load the URDF: {exc}"
        ) from exc
    revolute = [
        model.names[i]
        for i in range(1, model.njoints)
        if model.joints[i].shortname().startswith("JointModelR")
    ]
    if model.nq != 6 or len(revolute) != 6:
        raise RobotLoadError(
            f"{prepared.path}: urrrt plans for arms with exactly 6 revolute joints; the "
            f"Pinocchio model has nq={model.nq} and revolute joints {revolute}"
        )
    return model, collision


def _root_base_link(model: pin.Model, urdf_path: Path) -> np.ndarray:
    """(4, 4) ``T_root_base_link``: base_link's fixed pose in the root link (model world), m.

    A URDF without a ``base_link`` link is taken to be rooted at the arm's base.
    """
    if not model.existFrame("base_link"):
        log.warning("%s has no base_link; its root link is taken as the arm's base_link",
                    urdf_path)
        return np.eye(4)
    frame = model.frames[model.getFrameId("base_link")]
    if frame.parentJoint != 0:
        raise RobotLoadError(
            f"{urdf_path}: base_link moves with joint {model.names[frame.parentJoint]!r}; urrrt "
            "needs base_link fixed to the URDF's root link"
        )
    return frame.placement.homogeneous.copy()  # parent joint 0: placement in the world


def _add_tool0(model: pin.Model) -> None:
    """Add a ``tool0`` frame at the last joint's frame when the URDF lacks one.

    For UR-type URDFs (the ur_description convention) the last joint frame has z
    along the wrist-3 axis; tool0 then coincides with the DH flange frame up to the
    d6 offset, which a URDF without tool0 does not carry.  A warning says so.
    """
    last = model.njoints - 1
    log.warning("URDF has no tool0 frame; adding tool0 at the frame of joint %s", model.names[last])
    frame = pin.Frame("tool0", last, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    model.addFrame(frame)
