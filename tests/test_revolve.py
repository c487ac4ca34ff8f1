"""Solids of revolution (urrrt.collision.revolve) and the piecewise self-pair floors built
on them (checker.self_pair_cell_floors), against geometric facts and the independent
URDF model (pinocchio + coal on the real meshes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from independent import build_truth

from urrrt.collision import kernels as kn
from urrrt.collision import revolve
from urrrt.collision.bvh import mesh_triangles
from urrrt.collision.checker import FLOOR_CELLS
from urrrt.collision.scene import Scene
from urrrt.kinematics.robot import Robot, joint_axis_local

MBM_URDF = Path("/work/shared/mbm/ur5_robotiq/ur5.urdf")
#: Rounding allowance of the containment test, m (turning a point moves it ~1e-17 m).
TOL = 1e-12
needs_mbm = pytest.mark.skipif(not MBM_URDF.is_file(), reason="MotionBenchMaker robot not found")


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def mbm() -> Robot:
    return Robot.load(str(MBM_URDF), srdf=MBM_URDF.with_suffix(".srdf"))


def _triangle_grid(corners: np.ndarray, n: int = 6) -> np.ndarray:
    """(T * m, 3) points of a barycentric grid (corners, edges, inside) on each triangle
    of ``corners`` (T, 3, 3)."""
    ij = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    bary = np.array([(i / n, j / n, 1.0 - (i + j) / n) for i, j in ij])
    return np.einsum("bk,tkd->tbd", bary, corners).reshape(-1, 3)


def _inside_stack(points: np.ndarray, stack: revolve.Stack) -> np.ndarray:
    """(N,) bool: whether each point (in the stack's joint frame) is in one of its
    cylinders, up to TOL (the rounding of turning a point)."""
    local = (points - stack.frame.translation) @ stack.frame.rotation
    h, rho = local[:, 2], np.hypot(local[:, 0], local[:, 1])
    slab = (h[:, None] >= stack.z[None, :-1] - TOL) & (h[:, None] <= stack.z[None, 1:] + TOL)
    return (slab & (rho[:, None] <= stack.r[None, :] + TOL)).any(axis=1)


@pytest.mark.parametrize("robot_name", ["ur5", pytest.param("mbm", marks=needs_mbm)])
def test_stack_contains_every_turned_triangle_point(robot_name, request):
    """Every point of a grid on every triangle of every robot mesh, turned by 48 angles
    about the axis of its own joint and of the next one, lies in that axis's stack."""
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    for obj in robot.collision_model.geometryObjects:
        if not hasattr(obj.geometry, "vertices") or obj.parentJoint == 0:
            continue
        verts = np.asarray(obj.geometry.vertices(), dtype=float)
        tris = mesh_triangles(obj.geometry)
        pts = _triangle_grid(verts[tris][:: max(1, len(tris) // 3000)])
        for joint, in_joint in ((obj.parentJoint, obj.placement),
                                (obj.parentJoint + 1, None)):
            if joint >= model.njoints:
                continue
            if in_joint is None:
                in_joint = model.jointPlacements[joint].actInv(obj.placement)
            world = verts @ in_joint.rotation.T + in_joint.translation
            axis = joint_axis_local(model, joint)
            stack = revolve.stack_of(world, tris, revolve.axis_frame(np.zeros(3), axis))
            p = pts @ in_joint.rotation.T + in_joint.translation
            for angle in np.linspace(-np.pi, np.pi, 48, endpoint=False):
                turned = p @ pin.AngleAxis(angle, axis).matrix().T
                assert _inside_stack(turned, stack).all(), (obj.name, joint, angle)


def _cell_floor_pairs(scene):
    pairs = scene.checker.model.pairs
    return [int(p) for p in np.flatnonzero(pairs.floor_joint >= 0)]


@pytest.mark.parametrize("robot_name", ["ur5", pytest.param("mbm", marks=needs_mbm)])
def test_cell_floors_never_exceed_the_exact_distance(robot_name, request):
    """For every self pair with a piecewise floor, 1,500 random configurations within the
    limits (the floor's joint drawn in floored cells) never put the independent model's
    exact distance below the floor of the cell they are in."""
    robot = request.getfixturevalue(robot_name)
    scene = Scene(robot, ())
    truth = build_truth(robot)
    pairs, objs = scene.checker.model.pairs, scene.geometry_objects
    floored = _cell_floor_pairs(scene)
    assert floored, "no pair got a piecewise floor"
    names = [o.name for o in truth.gm.geometryObjects]
    index = {(names[cp.first], names[cp.second]): k
             for k, cp in enumerate(truth.gm.collisionPairs)}
    lo, hi = np.asarray(robot.q_lower), np.asarray(robot.q_upper)
    rng = np.random.default_rng(5)
    width = (hi - lo) / FLOOR_CELLS
    for p in floored:
        k, cells = int(pairs.floor_joint[p]), pairs.floor_cells[p]
        good = np.flatnonzero(np.isfinite(cells))
        key = (objs[pairs.a[p]].name, objs[pairs.b[p]].name)
        tk = index[key] if key in index else index[key[::-1]]
        q = rng.uniform(lo, hi, (1500, len(lo)))
        c = rng.choice(good, len(q))
        q[:, k] = lo[k] + (c + rng.uniform(0.0, 1.0, len(q))) * width[k]
        margin = np.inf
        for qi, ci in zip(q, c, strict=True):
            pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, qi)
            d = pin.computeDistance(truth.gm, truth.gd, tk).min_distance
            margin = min(margin, d - cells[ci])
        assert margin >= 0.0, (key, margin)


@needs_mbm
def test_base_and_upper_arm_get_a_floor_and_their_gjk_goes(mbm):
    """On the MBM UR5, base_link vs upper_arm_link (pan and lift move it) is floored over
    most of the lift's range, and at a configuration there its kernel bound is the
    floor: positive, so the pair needs no hull bound."""
    scene = Scene(mbm, ())
    pairs, objs = scene.checker.model.pairs, scene.geometry_objects
    (p,) = [p for p in _cell_floor_pairs(scene)
            if (objs[pairs.a[p]].name, objs[pairs.b[p]].name)
            == ("base_link_0", "upper_arm_link_0")]
    assert pairs.floor_joint[p] == 1  # the lift
    assert np.isfinite(pairs.floor_cells[p]).mean() > 0.5
    q = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.0])
    c = int((q[1] - mbm.q_lower[1]) / (mbm.q_upper[1] - mbm.q_lower[1]) * FLOOR_CELLS)
    assert pairs.floor_cells[p, c] > 0.0
    assert scene.checker.sphere_bounds(q)[p] >= pairs.floor_cells[p, c]
    assert pairs.kind[p] == kn.PAIR_SELF
