"""Plots: PNGs are written, limits are the dashed lines, boxes have the right geometry."""

from __future__ import annotations

import numpy as np
import pytest

from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Floor
from urrrt.errors import ExportError
from urrrt.kinematics.robot import Robot
from urrrt.timing.retime import RetimeSettings, retime
from urrrt.viz.plots import box_edges, joints_figure, plot_joints, plot_tool_path, tool_path_figure

Q0 = np.array([0.0, -1.2, 1.2, -1.57, -1.57, 0.0])
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def scene(robot) -> Scene:
    return Scene(
        robot,
        [Box("crate", (0.5, -0.4, 0.2), (0.2, 0.3, 0.4), (0.1, 0.2, 0.3)), Floor("floor", -0.05)],
    )


@pytest.fixture(scope="module")
def traj(robot, scene):
    path = np.array([Q0, Q0 + [0.8, 0.2, -0.3, 0, 0.4, 0], Q0 + [1.2, -0.2, 0, 0.3, 0, 0]])
    return retime(robot, path, scene, RetimeSettings(velocity_scale=0.5, acceleration_scale=0.25))


def test_plot_files_are_png(robot, scene, traj, tmp_path):
    for out in (
        plot_joints(traj, robot, tmp_path / "joints.png"),
        plot_tool_path(traj, robot, scene, tmp_path / "tool.png"),
    ):
        data = out.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000


def test_limits_are_dashed_lines_at_the_scaled_limits(robot, traj):
    fig = joints_figure(traj, robot)
    ax_q, ax_v, ax_a = fig.axes
    expected = {
        ax_q: set(robot.q_lower) | set(robot.q_upper),
        ax_v: {s * v for v in robot.v_max * 0.5 for s in (-1, 1)},
        ax_a: {s * a for a in robot.a_max * 0.25 for s in (-1, 1)},
    }
    for ax, values in expected.items():
        dashed = {line.get_ydata()[0] for line in ax.get_lines() if line.get_linestyle() == "--"}
        assert dashed == values
        solid = [line for line in ax.get_lines() if line.get_linestyle() == "-"]
        assert len(solid) == 6
    v_curve = [line for line in ax_v.get_lines() if line.get_linestyle() == "-"][0]
    assert np.array_equal(v_curve.get_ydata(), traj.qd[:, 0])


def test_tool_path_follows_fk_and_draws_the_box(robot, scene, traj):
    fig = tool_path_figure(traj, robot, scene)
    ax = fig.axes[0]
    lines = ax.get_lines()
    path_line = lines[0]
    x, y, z = path_line.get_data_3d()
    np.testing.assert_allclose(np.c_[x, y, z][-1], robot.fk(traj.q[-1])[:3, 3], atol=1e-12)
    assert len(lines) == 2  # the tool path and one line of the box's edges (floor not drawn)
    x, y, z = lines[1].get_data_3d()
    pts = np.c_[x, y, z].reshape(-1, 3, 3)  # per edge: its two ends, then a NaN break
    assert np.all(np.isnan(pts[:, 2]))
    box = next(o for o in scene.obstacles if isinstance(o, Box))
    np.testing.assert_allclose(pts[:, :2], box_edges(box.center, box.size, box.rpy), atol=1e-12)


def test_box_edges_geometry():
    center, size, rpy = np.array([0.5, -0.4, 0.2]), np.array([0.2, 0.3, 0.4]), (0.1, 0.2, 0.3)
    edges = box_edges(center, size, rpy)
    assert edges.shape == (12, 2, 3)
    lengths = np.sort(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1))
    np.testing.assert_allclose(lengths, np.repeat(np.sort(size), 4), atol=1e-12)
    corners = np.unique(np.round(edges.reshape(-1, 3), 12), axis=0)
    assert len(corners) == 8
    np.testing.assert_allclose(
        np.linalg.norm(corners - center, axis=1), np.linalg.norm(size) / 2, atol=1e-12
    )
    # Each corner meets exactly three edges, one of each length.
    for c in corners:
        touching = [e for e in edges if np.any(np.all(np.isclose(e, c, atol=1e-12), axis=1))]
        assert len(touching) == 3


def test_missing_folder_is_an_error(robot, traj, tmp_path):
    with pytest.raises(ExportError, match="does not exist"):
        plot_joints(traj, robot, tmp_path / "no" / "joints.png")
