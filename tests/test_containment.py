"""urrrt.collision.containment: one solid wholly inside another, and plan()'s end check.

The truth is independent of urrrt's Scene and of the one-point test:
tests/independent.py rebuilds the robot from the URDF and SRDF and the obstacles from
their fields, and a geometry counts as inside another when *all* its vertices (box
corners) are inside the other's solid: trimesh's ``contains`` on the mesh built from the
URDF mesh, or the exact box / sphere formula.
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pytest
import trimesh
from independent import build_truth

from urrrt.collision.containment import Inside, contained
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Sphere
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning.plan import PlannerSettings, PlanStatus, plan

ROOT = Path(__file__).resolve().parents[1]
#: bench/slot/slot-1-000028 as first generated: its goal holds ee_link inside forearm_link.
CONTAINED = ROOT / "tests" / "data" / "slot-1-000028-contained.json"


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


#: The URDF's link meshes as trimesh objects, by geometry name (every truth here loads the
#: same ur5 URDF).
_MESHES: dict[str, trimesh.Trimesh] = {}


def _faces(geom) -> np.ndarray:
    tris = [geom.tri_indices(i) for i in range(geom.num_tris)]
    return np.array([[t[0], t[1], t[2]] for t in tris], dtype=np.int64)


def truth_inside(truth, q: np.ndarray) -> set[tuple[str, str]]:
    """(inner, outer) for every checked pair of the independent model where every vertex
    (or box corner) of one geometry lies inside the other's solid at q (6,) rad."""
    verts = truth.vertices_world(q)  # robot geometries, world frame
    gm, gd = truth.gm, truth.gd

    def world_points(i: int) -> np.ndarray:
        if i < truth.n_robot:
            return verts[i]
        geom, M = gm.geometryObjects[i].geometry, gm.geometryObjects[i].placement
        if isinstance(geom, coal.Box):
            h = np.asarray(geom.halfSide)
            c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
        elif isinstance(geom, coal.Sphere):
            c = np.array([[float(geom.radius), 0.0, 0.0], [-float(geom.radius), 0.0, 0.0]])
        else:
            raise TypeError(type(geom))
        return c @ M.rotation.T + M.translation

    def all_inside(points: np.ndarray, i: int) -> bool:
        geom = gm.geometryObjects[i].geometry
        M = gd.oMg[i] if i < truth.n_robot else gm.geometryObjects[i].placement
        local = (points - M.translation) @ M.rotation  # R^T (p - t), row-wise
        if isinstance(geom, coal.BVHModelBase):
            key = gm.geometryObjects[i].name
            mesh = _MESHES.get(key)
            if mesh is None:
                mesh = _MESHES[key] = trimesh.Trimesh(np.asarray(geom.vertices()),
                                                      _faces(geom))
            # every vertex inside; the first alone first, as most geometries are outside
            return bool(mesh.contains(local[:1])[0]) and bool(mesh.contains(local).all())
        if isinstance(geom, coal.Box):
            return bool(np.all(np.abs(local) <= np.asarray(geom.halfSide)))
        if isinstance(geom, coal.Sphere):
            return bool(np.all(np.linalg.norm(local, axis=1) <= float(geom.radius)))
        raise TypeError(type(geom))

    out = set()
    for pair in gm.collisionPairs:
        a, b = pair.first, pair.second
        for inner, outer in ((a, b), (b, a)):
            if all_inside(world_points(inner), outer):
                out.add((truth.link(inner), truth.link(outer)))
    return out


def test_slot_goal_with_ee_link_inside_the_forearm_is_found(robot):
    problem = load_problem(CONTAINED)
    scene = Scene(robot, problem.obstacles, 0.0)
    assert scene.is_valid(problem.goal)  # the surfaces are apart: the collision check passes
    assert contained(scene, problem.goal) == [Inside("ee_link", "forearm_link")]
    truth = build_truth(robot, problem.obstacles)
    assert truth_inside(truth, problem.goal) == {("ee_link", "forearm_link")}  # 8/8 corners
    assert contained(scene, problem.start) == [] and truth_inside(truth, problem.start) == set()


def test_starts_and_goals_of_the_public_set_report_nothing(robot):
    for path in sorted((ROOT / "bench" / "ur5").glob("*.json")):
        problem = load_problem(path)
        scene = Scene(robot, problem.obstacles, 0.0)
        for q in (problem.start, problem.goal):
            assert contained(scene, q) == [], path.name
    truth = build_truth(robot, problem.obstacles)  # the last one, independently
    assert truth_inside(truth, problem.start) == truth_inside(truth, problem.goal) == set()


def test_random_free_configurations_agree_with_the_all_vertices_truth(robot):
    """About 1 % of the self-collision-free configurations hold ee_link inside the
    forearm (measured: 29 of 2,601); every report must match the truth either way."""
    scene = Scene(robot, (), 0.0)
    truth = build_truth(robot)
    rng = np.random.default_rng(5)
    free = found = 0
    for q in rng.uniform(robot.q_lower, robot.q_upper, size=(900, 6)):
        if not scene.is_valid(q):
            continue
        free += 1
        got = {(c.inner, c.outer) for c in contained(scene, q)}
        assert got == truth_inside(truth, q), q
        found += bool(got)
    assert free > 400 and found >= 1


def _sphere_in_forearm(robot, q: np.ndarray, radius: float) -> Sphere:
    """A sphere round the forearm mesh's volume centroid at q (checked to be inside)."""
    truth = build_truth(robot)
    verts = truth.vertices_world(q)
    i = [truth.link(k) for k in range(truth.n_robot)].index("forearm_link")
    mesh = trimesh.Trimesh(verts[i], _faces(truth.gm.geometryObjects[i].geometry))
    center = mesh.center_mass
    assert trimesh.proximity.signed_distance(mesh, [center])[0] > 2 * radius  # deep inside
    return Sphere("pearl", tuple(float(x) for x in center), radius)


def test_sphere_obstacle_inside_a_link_is_found_and_plan_refuses_the_start(robot):
    problem = load_problem(ROOT / "bench" / "ur5" / "table-002.json")
    pearl = _sphere_in_forearm(robot, problem.start, 0.012)
    scene = Scene(robot, problem.obstacles + (pearl,), 0.0)
    assert scene.is_valid(problem.start)
    assert contained(scene, problem.start) == [Inside("pearl", "forearm_link")]
    truth = build_truth(robot, scene.obstacles)
    assert truth_inside(truth, problem.start) == {("pearl", "forearm_link")}
    res = plan(scene, problem.start, problem.goal, rng=0)
    assert res.status is PlanStatus.START_INVALID and not res.success
    assert "pearl inside forearm_link" in res.reason and res.path.shape == (0, 6)


def test_plan_reports_the_contained_goal_and_drops_it_from_a_goal_set(robot):
    problem = load_problem(CONTAINED)
    scene = Scene(robot, problem.obstacles, 0.01)
    res = plan(scene, problem.start, problem.goal, rng=0)
    assert res.status is PlanStatus.GOAL_INVALID and not res.success
    assert "ee_link inside forearm_link" in res.reason and res.path.shape == (0, 6)
    # with a reachable second goal (a small free step from the start), that one is planned to
    near = problem.start + np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert scene.is_valid(near) and scene.check_motion(problem.start, near)
    res = plan(scene, problem.start, np.array([problem.goal, near]),
               PlannerSettings(time_limit_s=30.0), rng=0)
    assert res.success and res.goal_index == 1
    np.testing.assert_array_equal(res.path[-1], near)
