"""PNG plots of a trajectory: joint curves with their limits, and the tool0 path among the boxes.

matplotlib is imported inside each function.  The figures are plain
``matplotlib.figure.Figure`` objects rendered by the Agg canvas, so no pyplot
state or global backend is touched (safe inside an interactive session).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from urrrt.errors import ExportError
from urrrt.kinematics.robot import Robot
from urrrt.kinematics.tcp import TCP
from urrrt.timing.trajectory import Trajectory

#: Most obstacles a plot or the replay draws: a cell of thousands of boxes would take
#: minutes to draw and a replay.html of many MB; the rest are named in a log note.
MAX_DRAWN_OBSTACLES = 500


def drawn_obstacles(obstacles, what: str) -> tuple:
    """The first :data:`MAX_DRAWN_OBSTACLES` of ``obstacles`` (logs how many ``what``
    leaves out)."""
    obstacles = tuple(obstacles)
    if len(obstacles) > MAX_DRAWN_OBSTACLES:
        log.info("%s draws the first %d of %d obstacles", what, MAX_DRAWN_OBSTACLES,
                 len(obstacles))
    return obstacles[:MAX_DRAWN_OBSTACLES]

log = logging.getLogger(__name__)

# Fixed margins (figure fractions) instead of ``tight_layout``, which renders the whole
# figure once more to measure its labels: a third of the plotting time of ``urrrt plan``.
# They leave room for tick labels of up to 5 characters and the axis labels.
JOINTS_MARGINS = {"left": 0.09, "right": 0.98, "bottom": 0.06, "top": 0.955, "hspace": 0.08}
TOOL_PATH_MARGINS = {"left": 0.02, "right": 0.98, "bottom": 0.03, "top": 0.95}


def _figure(figsize: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, out_png: str | Path) -> Path:
    out_png = Path(out_png)
    if not out_png.parent.is_dir():
        raise ExportError(f"{out_png}: folder {out_png.parent} does not exist")
    fig.savefig(out_png, dpi=110, pil_kwargs={"compress_level": 1})  # 20 ms less a plot, +10 % size
    return out_png


def plot_joints(traj: Trajectory, robot: Robot, out_png: str | Path) -> Path:
    """Write :func:`joints_figure` as a PNG; returns its path."""
    return _save(joints_figure(traj, robot), out_png)


def joints_figure(traj: Trajectory, robot: Robot):
    """Joint positions, velocities and accelerations against time, limits dashed.

    Position limits are the robot's; velocity and acceleration limits are the
    enforced ones (robot limit times the trajectory's scale).

    Returns:
        A matplotlib Figure with three axes (rad, rad/s, rad/s^2 against s).
    """
    import matplotlib

    fig = _figure((9, 9))
    axes = fig.subplots(3, 1, sharex=True)
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    v_lim = np.minimum(traj.v_limit, robot.v_max * traj.velocity_scale)
    a_lim = np.minimum(traj.a_limit, robot.a_max * traj.acceleration_scale)
    rows = (
        (traj.q, "position [rad]", robot.q_lower, robot.q_upper),
        (traj.qd, "velocity [rad/s]", -v_lim, v_lim),
        (traj.qdd, "acceleration [rad/s^2]", -a_lim, a_lim),
    )
    for ax, (values, label, lo, hi) in zip(axes, rows, strict=True):
        for j in range(6):
            c = colors[j % len(colors)]
            ax.plot(traj.t, values[:, j], color=c, lw=1.2, label=robot.joint_names[j])
            ax.axhline(lo[j], color=c, ls="--", lw=0.8)
            ax.axhline(hi[j], color=c, ls="--", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[0].set_title(
        f"{traj.method}, {traj.duration_s:.3f} s, scales v {traj.velocity_scale:g} "
        f"a {traj.acceleration_scale:g} (dashed: limits)"
    )
    axes[-1].set_xlabel("time [s]")
    fig.subplots_adjust(**JOINTS_MARGINS)
    return fig


def box_edges(center, size, rpy) -> np.ndarray:
    """The 12 edges of a box as (12, 2, 3) end points in base_link, m."""
    from urrrt.transforms import pose_from_xyz_rpy

    T_base_link_box = pose_from_xyz_rpy(center, rpy)
    half = 0.5 * np.asarray(size, dtype=float)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    p = corners @ T_base_link_box[:3, :3].T + T_base_link_box[:3, 3]
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return np.array([[p[a], p[b]] for a, b in pairs])


def plot_tool_path(traj: Trajectory, robot: Robot, scene, out_png: str | Path, *,
                   tcp: TCP | None = None, ranges=None, labels=None) -> Path:
    """Write :func:`tool_path_figure` as a PNG; returns its path."""
    return _save(tool_path_figure(traj, robot, scene, tcp=tcp, ranges=ranges, labels=labels),
                 out_png)


def tool_path_figure(traj: Trajectory, robot: Robot, scene, *, tcp: TCP | None = None,
                     ranges=None, labels=None):
    """3-D path of the TCP (tool0 without one; root frame, m) with the scene's Box obstacles.

    Other obstacle types are not drawn (logged).  ``scene`` may be None.

    Args:
        tcp: the TCP drawn (None: the tool0 origin).
        ranges: per task step, its (first, last) sample indices (inclusive); each moving
            step is drawn in its own colour and named by ``labels`` in the legend.
        labels: per step, its name.

    Returns:
        A matplotlib Figure with one 3-D axes.
    """
    import matplotlib

    from urrrt.collision.shapes import Box

    T_tool0_tcp = np.eye(4) if tcp is None else tcp.T_tool0_tcp
    point = "TCP" if tcp is not None else "tool0 origin"
    p = np.array([(robot.fk(q) @ T_tool0_tcp)[:3, 3] for q in traj.q])
    fig = _figure((8, 7))
    ax = fig.add_subplot(projection="3d")
    if ranges is None:
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=1.5, label=point)
    else:
        colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
        names = list(labels) if labels is not None else [str(i) for i in range(len(ranges))]
        for i, (a, b) in enumerate(ranges):
            if b > a and np.ptp(p[a:b + 1], axis=0).max() > 0.0:
                seg = p[a:b + 1]
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colors[i % len(colors)], lw=1.8,
                        label=f"{i}: {names[i]}")
    ax.scatter(*p[0], color="tab:green", s=30, label="start")
    ax.scatter(*p[-1], color="tab:red", s=30, label="goal")
    pts = [p]
    skipped, edges = [], []
    for obs in () if scene is None else drawn_obstacles(scene.obstacles, "tool_path.png"):
        if not isinstance(obs, Box):
            skipped.append(obs.name)
            continue
        edges.append(box_edges(obs.center, obs.size, obs.rpy))
    if edges:  # one line of every edge, NaN between them: one artist, not 12 per box
        ends = np.concatenate(edges)
        gap = np.full((len(ends), 1, 3), np.nan)
        ax.plot(*np.concatenate([ends, gap], axis=1).reshape(-1, 3).T, color="0.4", lw=0.8)
        pts.append(ends.reshape(-1, 3))
    if skipped:
        log.info("plot_tool_path draws boxes only; not drawn: %s", ", ".join(skipped))
    allp = np.vstack(pts)
    # Keep the view on the robot's workspace (a floor slab may be metres wide).
    lo = np.maximum(allp.min(axis=0), p.min(axis=0) - 1.0)
    hi = np.minimum(allp.max(axis=0), p.max(axis=0) + 1.0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-3))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{point} path in {robot.root_link}")
    ax.legend(fontsize=8)
    fig.subplots_adjust(**TOOL_PATH_MARGINS)
    return fig
