"""meshcat playback: the UR meshes, red obstacles, the tool0 path and the animated trajectory.

Two ways to show the same scene:

* :func:`write_replay_html` -- meshcat's standalone static HTML (the viewer's
  JavaScript and every drawing command inlined), which opens offline.  The commands
  are recorded by :class:`RecordingWindow`, a stand-in for meshcat's ZMQ window that
  keeps the scene tree the way meshcat's server does and renders it with the
  server's own ``create_command``, so no server process is needed.
* :func:`open_viewer` -- a live meshcat server that listens on 127.0.0.1 only and
  stops with this process (:mod:`urrrt.viz.server`).

Coordinates are base_link, m.  meshcat is imported inside the functions that need it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from urrrt.viz.plots import drawn_obstacles

log = logging.getLogger(__name__)

#: Colours (0xRRGGBB).  Obstacles are semi-transparent red.
OBSTACLE_COLOR, OBSTACLE_OPACITY = 0xE01010, 0.5
FLOOR_COLOR, PATH_COLOR, WAYPOINT_COLOR, TOOL_COLOR = 0x8A8A8A, 0x1060FF, 0xFFB000, 0x303030
#: Animation frame rate of the replay, frames/s (the trajectory is resampled to it).
ANIMATION_FPS = 30
#: Camera position in base_link, m (it looks at the origin).
CAMERA_POSITION = (1.5, -0.45, 1.0)


def meshcat_module():
    """The meshcat module (imported quietly: it imports pyzmq's deprecated ioloop)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


class RecordingWindow:
    """Collects meshcat commands like meshcat's server does, and renders static HTML.

    Pass it as ``meshcat.Visualizer(window=RecordingWindow())``.
    """

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data.get("path", "").split("/") if p]
        kind = data["type"]
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            else:
                self.tree = SceneTree()

    def get_scene(self) -> str:
        """The standalone HTML of the recorded scene (meshcat's ``static_html`` format)."""
        import os

        meshcat_module()
        from meshcat.servers.tree import walk
        from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(create_command(node.object))
            commands += [create_command(p) for p in node.properties]
            if node.transform is not None:
                commands.append(create_command(node.transform))
            if node.animation is not None:
                commands.append(create_command(node.animation))
        with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
            mainjs = f.read()
        return _HTML.format(mainjs=mainjs, commands="".join(commands))


_HTML = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>urrrt replay</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{mainjs}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
</body>
</html>
"""


def _shape_object(shape):
    """meshcat geometry and its extra (4, 4) transform for a scene obstacle / tool shape."""
    import meshcat.geometry as g

    from urrrt.collision.shapes import Box, Capsule, Cylinder, Sphere

    rx = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])  # y -> z
    if isinstance(shape, Box):
        return g.Box(list(shape.size)), np.eye(4)
    if isinstance(shape, Sphere):
        return g.Sphere(shape.radius), np.eye(4)
    if isinstance(shape, Cylinder):  # meshcat cylinders run along y
        return g.Cylinder(shape.length, shape.radius), rx
    if isinstance(shape, Capsule):
        return g.Cylinder(shape.length + 2 * shape.radius, shape.radius), rx
    return None, np.eye(4)


def build_scene(vis, scene, traj=None, path: np.ndarray | None = None, *,
                frames: bool = False, fps: int = ANIMATION_FPS,
                timeline: Sequence[tuple[int, int, Any]] = ()) -> None:
    """Draw robot, obstacles, tool0 path and waypoints, and add the animation.

    Args:
        vis: a ``meshcat.Visualizer`` (live or on a :class:`RecordingWindow`).
        scene: the :class:`urrrt.collision.scene.Scene`.
        traj: optional :class:`urrrt.timing.retime.Trajectory`, animated in real time.
        path: optional (N, 6) waypoints, rad, drawn as markers at tool0.
        frames: draw x/y/z axes on every link frame.
        fps: animation frame rate, frames/s.
        timeline: for a task, per step ``(first sample, last sample, the step's Scene)``:
            a part the step's scene carries (``Scene.attached``) moves with tool0 during
            those samples, and otherwise stands where that scene has it as an obstacle.
    """
    import meshcat.geometry as g
    from meshcat.animation import Animation

    from urrrt.viz.meshes import replay_visual_model

    robot = scene.robot
    visual = replay_visual_model(robot)
    nodes = _draw_robot(vis, robot, visual)
    x, y, z = CAMERA_POSITION  # the camera's parent frame is three.js y-up: (x, z, -y)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
    vis["/Grid"].set_property("visible", False)  # the floor, if any, is drawn as a slab
    vis["/Axes"].set_property("visible", False)
    parts = sorted({p.shape.name for _, _, s in timeline for p in s.attached})
    _draw_obstacles(vis, scene, skip=set(parts))
    part_objects: dict[str, tuple[Any, np.ndarray]] = {}
    for _, _, s in timeline:
        for p in s.attached:
            part_objects.setdefault(p.shape.name, _shape_object(p.shape))
    for name, (obj, _) in part_objects.items():
        vis["parts"][name].set_object(obj, g.MeshLambertMaterial(color=TOOL_COLOR))
    link_frames = [f.name for f in robot.model.frames if f.name.endswith("_link")
                   or f.name == "tool0"] if frames else []
    for name in link_frames:
        vis["frames"][name].set_object(g.triad(0.1))

    q_show = traj.q if traj is not None else path
    if q_show is not None and len(q_show):
        tool_xyz = np.array([robot.fk(q)[:3, 3] for q in q_show])
        vis["tool_path"].set_object(g.Line(g.PointsGeometry(tool_xyz.T),
                                           g.LineBasicMaterial(color=PATH_COLOR, linewidth=3)))
    if path is not None:
        marker = g.Sphere(0.012)
        mat = g.MeshLambertMaterial(color=WAYPOINT_COLOR)
        for i, q in enumerate(np.atleast_2d(path)):
            vis["waypoints"][f"{i:03d}"].set_object(marker, mat)
            vis["waypoints"][f"{i:03d}"].set_transform(_translation(robot.fk(q)[:3, 3]))

    tool_node = "tool_shape" if scene.tool is not None else None
    gdata = pin.GeometryData(visual)
    data = robot.model.createData()

    def place_parts(target, q, k: int) -> None:
        """The task's parts at sample k: on tool0 while carried, else where they stand."""
        step = next((s for a, b, s in timeline if a <= k <= b), timeline[-1][2])
        carried = {p.shape.name: p for p in step.attached}
        standing = {o.name: o for o in step.obstacles}
        T_tool0 = robot.fk(q)
        for name, (_, T_extra) in part_objects.items():
            if name in carried:
                target["parts"][name].set_transform(T_tool0 @ carried[name].shape.pose() @ T_extra)
            elif name in standing:
                target["parts"][name].set_transform(standing[name].pose() @ T_extra)

    def place(target, q) -> None:
        pin.forwardKinematics(robot.model, data, q)
        pin.updateGeometryPlacements(robot.model, data, visual, gdata)
        for node, k in nodes:
            target[node].set_transform(gdata.oMg[k].homogeneous)
        if tool_node:
            target[tool_node].set_transform(robot.fk(q))
        if link_frames:
            pin.updateFramePlacements(robot.model, data)
            for name in link_frames:
                target["frames"][name].set_transform(
                    data.oMf[robot.model.getFrameId(name)].homogeneous)

    if tool_node:
        obj, T_extra = _shape_object(scene.tool.shape)
        vis[tool_node]["shape"].set_object(obj, g.MeshLambertMaterial(color=TOOL_COLOR))
        vis[tool_node]["shape"].set_transform(scene.tool.shape.pose() @ T_extra)
    q0 = q_show[0] if q_show is not None and len(q_show) else np.zeros(6)
    place(vis, q0)
    if part_objects:
        place_parts(vis, q0, 0)
    if traj is not None and len(traj.t) > 1:
        anim = Animation(default_framerate=fps)
        n_frames = max(2, int(np.ceil(traj.duration_s * fps)) + 1)
        for i in range(n_frames):
            t = min(i / fps, traj.duration_s)
            k = min(int(round(t * traj.rate_hz)), len(traj.q) - 1)
            with anim.at_frame(vis, i) as frame:
                place(frame, traj.q[k])
                if part_objects:
                    place_parts(frame, traj.q[k], k)
        vis.set_animation(anim, play=True, repetitions=1000)


def _draw_robot(vis, robot, visual: pin.GeometryModel) -> list[tuple[str, int]]:
    """Draw the robot's visual geometries ``visual``, meshes decimated
    (:mod:`urrrt.viz.meshes`), at ``<robot name>/visuals/<geometry name>`` (pinocchio's
    node names).

    Returns:
        (node name, visual geometry index) of every geometry drawn.
    """
    import coal
    import meshcat.geometry as g

    from urrrt.viz.meshes import decimated_mesh

    nodes = []
    for k, geom in enumerate(visual.geometryObjects):
        mesh = decimated_mesh(geom)
        if mesh is not None:
            obj = g.TriangularMeshGeometry(*mesh)
        elif isinstance(geom.geometry, coal.ShapeBase):
            # pinocchio.visualize takes 1.6 s to import: only for a primitive shape
            from pinocchio.visualize import MeshcatVisualizer

            obj = MeshcatVisualizer(robot.model, None, visual).loadPrimitive(geom)
        else:
            log.warning("visual geometry %s (%s) is not drawn", geom.name,
                        type(geom.geometry).__name__)
            continue
        rgba = np.asarray(geom.meshColor, dtype=float)
        material = g.MeshPhongMaterial(color=int(np.dot(np.round(rgba[:3] * 255), [65536, 256, 1])))
        if rgba[3] < 1.0:
            material.transparent, material.opacity = True, float(rgba[3])
        node = f"{robot.name}/visuals/{geom.name}"
        vis[node].set_object(obj, material)
        nodes.append((node, k))
    return nodes


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _draw_obstacles(vis, scene, skip: frozenset[str] | set[str] = frozenset()) -> None:
    import meshcat.geometry as g

    from urrrt.collision.shapes import Floor, Mesh

    red = g.MeshLambertMaterial(color=OBSTACLE_COLOR, opacity=OBSTACLE_OPACITY, transparent=True)
    for obs in drawn_obstacles(scene.obstacles, "the replay"):
        if obs.name in skip:
            continue
        node = vis["obstacles"][obs.name]
        if isinstance(obs, Floor):
            node.set_object(g.Box([2.0, 2.0, 0.01]), g.MeshLambertMaterial(
                color=FLOOR_COLOR, opacity=0.4, transparent=True))
            node.set_transform(_translation([0.0, 0.0, obs.z - 0.005]))
            continue
        if isinstance(obs, Mesh):
            suffix = Path(obs.path).suffix.lower()
            loader = {".stl": g.StlMeshGeometry, ".obj": g.ObjMeshGeometry,
                      ".dae": g.DaeMeshGeometry}.get(suffix)
            if loader is None:
                log.warning("mesh %s: cannot draw %s files", obs.name, suffix)
                continue
            node.set_object(loader.from_file(str(obs.path)), red)
            T = obs.pose()
            T[:3, :3] *= obs.scale
            node.set_transform(T)
            continue
        obj, T_extra = _shape_object(obs)
        node.set_object(obj, red)
        node.set_transform(obs.pose() @ T_extra)


def write_replay_html(scene, traj, path: np.ndarray | None, out_path: str | Path, *,
                      frames: bool = False,
                      timeline: Sequence[tuple[int, int, Any]] = ()) -> Path:
    """Write the standalone meshcat replay (offline HTML) of a trajectory.

    Args:
        scene: the scene.
        traj: the :class:`urrrt.timing.retime.Trajectory` to animate.
        path: optional (N, 6) rad waypoints to mark.
        out_path: the .html file to write.
        frames: draw link frame axes.
        timeline: a task's steps, see :func:`build_scene`.
    """
    meshcat = meshcat_module()
    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    build_scene(vis, scene, traj, path, frames=frames, timeline=timeline)
    out_path = Path(out_path)
    out_path.write_text(window.get_scene(), encoding="utf-8")
    return out_path


def open_viewer(scene, traj=None, path: np.ndarray | None = None, *, frames: bool = False):
    """Start a meshcat server that listens on 127.0.0.1 only, and show the scene there.

    The server is a child process (:mod:`urrrt.viz.server`); it stops on ``vis.close()``,
    on SIGTERM, SIGINT or SIGHUP, and when this process ends in any way.

    Args:
        scene, traj, path, frames: as in :func:`build_scene`.

    Returns:
        The ``meshcat.Visualizer`` on a :class:`urrrt.viz.window.LoopbackWindow`:
        ``vis.url()`` is the page it serves (``http://127.0.0.1:PORT/static/``),
        ``vis.close()`` stops the server.

    Raises:
        UrrrtError: the server did not start (the message quotes its last words).
    """
    meshcat = meshcat_module()
    from urrrt.viz.window import LoopbackWindow

    window = LoopbackWindow()
    try:
        vis = meshcat.Visualizer(window=window)
        build_scene(vis, scene, traj, path, frames=frames)
    except BaseException:
        window.close()
        raise
    return vis
