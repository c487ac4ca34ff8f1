"""A URDF made ready for Pinocchio: mesh paths resolved, continuous joints bounded.

Mesh ``filename`` attributes are rewritten to absolute paths before Pinocchio sees them:

* ``package://NAME/rest`` is looked up, first hit wins, in

  1. each folder ``D`` of ``package_dirs``: ``D/NAME/rest``, or ``D/rest`` when ``D`` is
     itself named ``NAME`` (a ROS package folder);
  2. the folders above the URDF, nearest first: a folder ``A`` named ``NAME`` gives
     ``A/rest``, a folder ``A`` that contains ``NAME`` gives ``A/NAME/rest``;
  3. the ``fallback_dirs`` the caller adds, as in 1 (:class:`~urrrt.kinematics.robot.Robot`
     adds the share folder of the installed example-robot-data, so a copy of one of its
     URDFs still finds its meshes).

  This finds Universal Robots' ``package://ur_description/meshes/...`` next to a copy of
  ``ur_description/urdf/ur5e.urdf`` and MotionBenchMaker's ``package://meshes/...`` next to
  its ``ur5.urdf`` without any setting.
* ``file:///abs/path`` and absolute paths are used as they are; a relative path is taken
  relative to the URDF's folder.

A ``continuous`` joint becomes a ``revolute`` joint with limits ``[-continuous_limit,
+continuous_limit]`` rad (velocity and effort kept).  urrrt plans such a joint as a plain
angle and never wraps it: a full turn is a different state for the cables through the
wrist, so a joint at ``+2 pi`` is not the same as one at 0.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlparse

from urrrt.errors import RobotLoadError
from urrrt.io.files import read_text

log = logging.getLogger(__name__)

#: Default bound of a continuous joint, rad (one full turn either way).
CONTINUOUS_LIMIT = 2.0 * math.pi

#: Joint types that move (URDF ``<joint type=...>``).
MOVING_TYPES = ("revolute", "continuous", "prismatic", "planar", "floating")


@dataclass(frozen=True)
class PreparedURDF:
    """A URDF ready for ``pinocchio.buildModelFromXML``.

    Attributes:
        path: the URDF file.
        xml: its text with absolute mesh paths and continuous joints made revolute.
        robot_name: the ``<robot name>`` (the file stem when it has none).
        root_link: the link that is no joint's child (the model's world frame).
        moving_joints: (name, URDF type) of every joint that is not fixed, in file order,
            types as written in the file (``continuous`` before the conversion).
        continuous_joints: the joints that were ``continuous`` in the file.
        package_dirs: folders from which every resolved mesh is reachable the way
            Pinocchio resolves paths (``D/NAME/rest`` and ``D/relative``), for tools that
            re-read the original file.
        collision_meshes: the resolved path of every mesh under a ``<collision>``
            element, in file order (the files Pinocchio reads for the collision model).
    """

    path: Path
    xml: str
    robot_name: str
    root_link: str
    moving_joints: tuple[tuple[str, str], ...]
    continuous_joints: tuple[str, ...]
    package_dirs: tuple[str, ...]
    collision_meshes: tuple[str, ...] = ()

    @property
    def revolute_joints(self) -> tuple[str, ...]:
        """The joints that turn (revolute or continuous in the file)."""
        return tuple(n for n, t in self.moving_joints if t in ("revolute", "continuous"))


def prepare_urdf(
    path: str | Path,
    package_dirs: tuple[str | Path, ...] | list[str | Path] = (),
    continuous_limit: float = CONTINUOUS_LIMIT,
    fallback_dirs: tuple[str | Path, ...] = (),
) -> PreparedURDF:
    """Read a URDF and resolve what Pinocchio cannot: ``package://`` meshes, continuous joints.

    Args:
        path: the URDF file.
        package_dirs: folders searched first for ``package://NAME/...`` (see the module).
        continuous_limit: bound of every continuous joint, rad (> 0).
        fallback_dirs: folders searched last for ``package://NAME/...``.

    Raises:
        RobotLoadError: the file is missing, unreadable or not XML, it has no single root
            link, a mesh cannot be found (the message lists where it looked), a
            continuous joint has no ``<limit>`` velocity, or continuous_limit is not > 0.
    """
    path = Path(path).expanduser()
    if not (math.isfinite(continuous_limit) and continuous_limit > 0.0):
        raise RobotLoadError(
            f"continuous_limit must be a positive number of rad, got {continuous_limit!r}"
        )
    text = read_text(path, "URDF", RobotLoadError)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotLoadError(f"{path}: not valid XML: {exc}") from exc
    if root.tag != "robot":
        raise RobotLoadError(f"{path}: the top element is <{root.tag}>, a URDF has <robot>")
    root_link = _root_link(root, path)
    dirs = tuple(Path(d).expanduser() for d in package_dirs)
    fallback = tuple(Path(d).expanduser() for d in fallback_dirs)
    found_dirs: list[str] = []
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        if not uri:
            raise RobotLoadError(f"{path}: a <mesh> element has no filename")
        resolved, pkg_dir = resolve_mesh(uri, path, dirs, fallback)
        mesh.set("filename", str(resolved))
        if pkg_dir not in found_dirs:
            found_dirs.append(pkg_dir)
    collision_meshes = tuple(mesh.get("filename", "") for coll in root.iter("collision")
                             for mesh in coll.iter("mesh"))
    moving = tuple(
        (j.get("name", "?"), j.get("type", "?"))
        for j in root.findall("joint")
        if j.get("type") != "fixed"
    )
    continuous = tuple(_bound_continuous(j, continuous_limit, path)
                       for j in root.findall("joint") if j.get("type") == "continuous")
    if continuous:
        log.info("%s: continuous joint(s) %s planned within +-%.4g rad",
                 path, ", ".join(continuous), continuous_limit)
    return PreparedURDF(
        path=path,
        xml=ET.tostring(root, encoding="unicode"),
        robot_name=root.get("name") or path.stem,
        root_link=root_link,
        moving_joints=moving,
        continuous_joints=continuous,
        package_dirs=tuple(found_dirs) or (str(path.resolve().parent),),
        collision_meshes=collision_meshes,
    )


def resolve_mesh(
    uri: str,
    urdf_path: Path,
    package_dirs: tuple[Path, ...] = (),
    fallback_dirs: tuple[Path, ...] = (),
) -> tuple[Path, str]:
    """The file a URDF mesh ``filename`` names, and the folder Pinocchio would resolve it from.

    Args:
        uri: the ``filename`` attribute (``package://``, ``file://``, absolute or relative).
        urdf_path: the URDF file (relative paths and the upward search start at its folder).
        package_dirs: folders searched first for ``package://`` URIs.
        fallback_dirs: folders searched last for them.

    Returns:
        (absolute path of the mesh, folder D such that D joined with the URI's path is it).

    Raises:
        RobotLoadError: no candidate exists; the message lists the candidates tried.
    """
    urdf_dir = urdf_path.resolve().parent
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        name, _, sub = rest.partition("/")
        if not name or not sub:
            raise RobotLoadError(f"{urdf_path}: mesh {uri!r} is not of the form package://NAME/path")
        tried = _in_dirs(package_dirs, name, sub)
        for folder in (urdf_dir, *urdf_dir.parents):
            if folder.name == name:
                tried.append(folder / sub)
            if (folder / name).is_dir():
                tried.append(folder / name / sub)
        tried += _in_dirs(fallback_dirs, name, sub)
        for candidate in tried:
            if candidate.is_file():
                found = candidate.resolve()
                package_root = found.parents[len(Path(sub).parts) - 1]  # the NAME folder
                return found, str(package_root.parent)
        given = ", ".join(str(d) for d in package_dirs) or "none given"
        last = ", ".join(str(d) for d in fallback_dirs) or "none"
        shown = ", ".join(str(p) for p in tried[:8]) + (" ..." if len(tried) > 8 else "")
        raise RobotLoadError(
            f"{urdf_path}: mesh {uri!r} not found. Searched package_dirs ({given}) for "
            f"{name}/{sub}, the folders above the URDF ({urdf_dir} up to "
            f"{urdf_dir.anchor}) for one named {name!r} or containing {name!r}, then {last}; "
            f"tried: {shown or 'no folder matched'}. Pass package_dirs=[<the folder that "
            f"contains {name}>]"
        )
    if uri.startswith("file://"):
        candidate = Path(unquote(urlparse(uri).path))
    else:
        candidate = Path(uri)
    if not candidate.is_absolute():
        candidate = urdf_dir / candidate
    if not candidate.is_file():
        raise RobotLoadError(
            f"{urdf_path}: mesh {uri!r} not found; tried {candidate} (a relative mesh path is "
            "taken relative to the URDF's folder)"
        )
    return candidate.resolve(), str(urdf_dir)


def _in_dirs(dirs: tuple[Path, ...], name: str, sub: str) -> list[Path]:
    """Candidates for package://name/sub in explicit folders: D/name/sub, or D/sub if D is name."""
    out = []
    for d in dirs:
        out.append(d / name / sub)
        if d.name == name:
            out.append(d / sub)
    return out


def _root_link(root: ET.Element, path: Path) -> str:
    links = [link.get("name", "") for link in root.findall("link")]
    children = set()
    for joint in root.findall("joint"):
        child = joint.find("child")
        if child is not None:
            children.add(child.get("link"))
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise RobotLoadError(
            f"{path}: a URDF is a tree with one root link, but this one has "
            f"{len(roots)} links that are no joint's child: {', '.join(roots) or 'none'}"
        )
    return roots[0]


def _bound_continuous(joint: ET.Element, limit: float, path: Path) -> str:
    """Turn one ``continuous`` joint element into a revolute one bounded by +-limit rad."""
    name = joint.get("name", "?")
    lim = joint.find("limit")
    if lim is None or lim.get("velocity") is None:
        raise RobotLoadError(
            f"{path}: continuous joint {name!r} has no <limit velocity=...>; urrrt needs its "
            "speed limit (rad/s): add e.g. <limit effort=\"28\" velocity=\"3.14\"/>"
        )
    joint.set("type", "revolute")
    lim.set("lower", repr(-limit))
    lim.set("upper", repr(limit))
    if lim.get("effort") is None:
        lim.set("effort", "0")
    return name
