"""The direct-coal Scene (obstacles outside the pinocchio GeometryModel) against truth.

Truth: tests/independent.py, a GeometryModel holding the robot *and* every obstacle,
queried with ``pinocchio.computeCollisions`` / ``computeDistances`` on all pairs.
"""

from __future__ import annotations

import numpy as np
import pytest
from independent import build_truth, dense_free

from urrrt.collision.pairs import obstacle_geometry
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Capsule, Floor, Sphere
from urrrt.kinematics.robot import Robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def _boxes(n: int, seed: int) -> list:
    """n small boxes (and some spheres, capsules) where the arm reaches."""
    rng = np.random.default_rng(seed)
    out: list = []
    for i in range(n):
        c = (float(rng.uniform(-0.7, 0.7)), float(rng.uniform(-0.7, 0.7)),
             float(rng.uniform(0.05, 0.7)))
        if np.hypot(c[0], c[1]) < 0.2:
            continue  # keep the fixed base clear
        rpy = tuple(float(v) for v in rng.uniform(-np.pi, np.pi, 3))
        if i % 7 == 3:
            out.append(Sphere(f"s{i}", c, 0.02))
        elif i % 7 == 5:
            out.append(Capsule(f"c{i}", c, 0.015, 0.05, rpy))
        else:
            out.append(Box(f"b{i}", c, tuple(float(v) for v in rng.uniform(0.01, 0.06, 3)), rpy))
    return out


@pytest.fixture(scope="module")
def cell(robot):
    obstacles = tuple(_boxes(300, 3)) + (Floor("floor", -0.05),)
    return Scene(robot, obstacles, padding=0.01), build_truth(robot, obstacles, 0.01)


def _configs(robot, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(robot.q_lower, robot.q_upper, (n, 6))


def test_box_poses_are_the_shapes_own(robot):
    """The vectorised box placement equals each Box's pose() (and the other shapes')."""
    shapes = _boxes(60, 1) + [Floor("floor", -0.1)]
    geometry = obstacle_geometry(shapes)
    for shape, T in zip(shapes, geometry.poses, strict=True):
        np.testing.assert_allclose(T, shape.pose(), atol=1e-12)


def test_verdicts_contacts_and_clearance_equal_the_full_geometry_model(robot, cell):
    scene, truth = cell
    moving = {truth.link(i) for i in range(truth.n_robot)
              if truth.gm.geometryObjects[i].parentJoint != 0}
    n_hit = n_free = 0
    for q in _configs(robot, 80, 4):
        truth_pairs = {p for p in truth.colliding_pairs(q)
                       if not (p & {"base_link"} and not p & moving)}
        got = {frozenset((c.first, c.second)) for c in scene.contacts(q)}
        assert got == truth_pairs, q.tolist()
        assert scene.is_valid(q) == (not got)
        first = scene.first_contact(q)
        assert (first is None) == (not got)
        n_hit += bool(got)
        n_free += not got
        # the exact clearance of the moving links to the obstacles (the truth's pairs of
        # the moving robot geometries against the obstacles)
        d = truth.distances(q)
        names = [o.name for o in truth.gm.geometryObjects]
        expected = min(v for (a, b), v in d.items()
                       if names.index(b) >= truth.n_robot
                       and truth.gm.geometryObjects[names.index(a)].parentJoint != 0)
        c = scene.clearance(q, obstacles_only=True)
        assert c.distance == pytest.approx(expected, abs=1e-9)
    assert n_hit >= 10 and n_free >= 5, (n_hit, n_free)


def test_allowed_pairs_and_padding_are_honoured(robot, cell):
    scene, _ = cell
    hits = {}
    for q in _configs(robot, 200, 6):
        for c in scene.contacts(q):
            if c.second.startswith(("b", "s", "c")) and c.first != "base_link":
                hits.setdefault(c, q)
    contact, q = next(iter(hits.items()))
    allowed = Scene(robot, scene.obstacles, 0.01, allowed=[(contact.first, contact.second)])
    assert contact not in allowed.contacts(q)
    assert set(allowed.contacts(q)) == set(scene.contacts(q)) - {contact}
    # padding: a configuration a few mm from an obstacle is valid unpadded, not padded
    near = [q for q in _configs(robot, 300, 8)
            if 0.0 < scene.clearance(q, obstacles_only=True).distance < 0.01
            and not any(scene.unpadded().contacts(q))]
    assert near
    for q in near:
        assert scene.unpadded().is_valid(q) or scene.unpadded().contacts(q)
        assert not scene.is_valid(q)
        assert scene.with_padding(0.0).is_valid(q) == scene.unpadded().is_valid(q)


def test_checker_stays_sound_on_a_dense_box_cell(robot, cell):
    """Every segment certified free passes a dense exact check on the full model."""
    scene, _ = cell
    truth = build_truth(robot, scene.obstacles, scene.padding)
    rng = np.random.default_rng(12)
    n_free = 0
    for qa in _configs(robot, 800, 13):
        if not scene.is_valid(qa):
            continue
        d = rng.normal(size=6)
        qb = qa + d / np.linalg.norm(d) * rng.uniform(0.05, 0.4)
        if not scene.is_valid(qb) or not scene.check_motion(qa, qb):
            continue
        assert dense_free(truth, qa, qb, 0.004), (qa.tolist(), qb.tolist())
        n_free += 1
        if n_free == 12:
            break
    assert n_free >= 4


def test_a_floor_pair_is_bounded_by_its_plane_below_the_exact_distance(robot, cell):
    """A half-space's box is infinite, so a robot-floor pair is bounded by the smallest
    signed distance of the geometry's vertices to the floor plane (a mesh is nearest to a
    plane at a vertex), or of its box: never above the truth's exact distance, within a
    micrometre of it for a mesh clear of the floor; near() keeps every floor pair within
    the margin."""
    scene, truth = cell
    names = [o.name for o in truth.gm.geometryObjects]
    table = scene.pair_table
    floor = scene.obstacle_names.index("floor")
    ks = table.n_self + np.flatnonzero(table.obstacle == floor)
    queries = scene.queries()
    n_real = 0
    for q in _configs(robot, 40, 6):
        queries.place(q)
        lb = queries.lower_bounds(ks)
        d = truth.distances(q)
        near = set(queries.near(0.05).tolist())
        for k, bound in zip(ks.tolist(), lb.tolist(), strict=True):
            link = names[int(table.link[k - table.n_self])]
            exact = d[(link, "floor")]
            assert bound <= exact + 1e-12, (link, bound, exact)
            if exact > 0.0 and not link.startswith("ee_link"):  # the meshes
                assert bound >= exact - 1e-5, (link, bound, exact)
            n_real += bound > 0.0
            if exact <= 0.05:
                assert k in near, (link, exact)
    assert n_real >= 40, n_real


def test_a_clearance_cutoff_keeps_the_exact_minimum_below_it(robot):
    """min_clearance with a cutoff returns the truth's exact minimum over the
    configurations when that is below the cutoff, and otherwise a figure and a proven
    bound at or above the cutoff (the bound never above the truth)."""
    from urrrt.timing.verify import min_clearance

    obstacles = tuple(_boxes(12, 7)) + (Floor("floor", -0.05),)
    scene = Scene(robot, obstacles, padding=0.01)
    truth = build_truth(robot, obstacles, 0.0)
    names = [o.name for o in truth.gm.geometryObjects]
    rng = np.random.default_rng(8)
    below = above = 0
    for _ in range(12):
        q0 = rng.uniform(robot.q_lower, robot.q_upper)
        qs = q0 + np.cumsum(rng.normal(0.0, 0.01, (10, 6)), axis=0)
        expected = min(v for q in qs for (a, b), v in truth.distances(q).items()
                       if names.index(b) >= truth.n_robot
                       and truth.gm.geometryObjects[names.index(a)].parentJoint != 0)
        if expected < 0.0:
            continue
        for cutoff in (0.5 * expected, 2.0 * expected + 0.01):
            fig = min_clearance(scene, qs, max_queries=None, cutoff=cutoff)
            assert fig.lower_bound <= expected + 1e-9
            if expected < cutoff:
                below += 1
                assert fig.distance == pytest.approx(expected, abs=1e-9)
            else:
                above += 1
                assert fig.distance >= expected - 1e-9 and fig.lower_bound >= cutoff
    assert below >= 3 and above >= 3, (below, above)


def test_a_box_pairs_vertex_bound_is_below_the_exact_distance(robot, cell):
    """vertex_bound (the mesh's vertices beyond one face plane of the box) never exceeds
    the truth's exact distance, and it is a real bound (above zero) for most pairs of
    links clear of their box."""
    scene, truth = cell
    names = [o.name for o in truth.gm.geometryObjects]
    table = scene.pair_table
    boxes = [i for i, o in enumerate(scene.obstacles) if isinstance(o, Box)]
    queries = scene.queries()
    n_real = n_clear = 0
    for q in _configs(robot, 6, 9):
        queries.place(q)
        d = truth.distances(q)
        for j in np.flatnonzero(np.isin(table.obstacle, boxes)).tolist():
            link = names[int(table.link[j])]
            if link.startswith("ee_link"):
                continue
            exact = d[(link, scene.obstacles[int(table.obstacle[j])].name)]
            bound = queries.vertex_bound(table.n_self + j)
            assert bound <= exact + 1e-12, (link, bound, exact)
            n_clear += exact > 0.0
            n_real += bound > 0.0
    assert n_real >= 0.5 * n_clear > 100, (n_real, n_clear)
