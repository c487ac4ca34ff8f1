"""Scenes with many obstacles: the pair rule, the cached robot packs, the broad phase.

Truth: tests/independent.py (a GeometryModel built from the URDF, SRDF and the obstacle
fields, not through Scene) and coal's exact distances.
"""

from __future__ import annotations

import numpy as np
import pytest
from independent import build_truth, dense_free

from urrrt.collision import kernels as kn
from urrrt.collision.bvh import MeshTree
from urrrt.collision.checker import (
    GROUP_MIN_OBSTACLES,
    geometry_pack,
    hull_model,
    pack_hulls,
    robot_geometry_packs,
)
from urrrt.collision.kernels.layout import TIER_GROUP_BOX
from urrrt.collision.pieces import MeshPieces
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Floor, Sphere
from urrrt.kinematics.robot import Robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def _cloud(n: int, seed: int = 0) -> list:
    """n small boxes and spheres in front of the arm, where it reaches."""
    rng = np.random.default_rng(seed)
    out: list = []
    for i in range(n):
        c = (float(rng.uniform(0.25, 0.75)), float(rng.uniform(-0.5, 0.5)),
             float(rng.uniform(0.05, 0.5)))
        if i % 5 == 4:
            out.append(Sphere(f"s{i}", center=c, radius=0.015))
        else:
            rpy = tuple(float(v) for v in rng.uniform(-np.pi, np.pi, 3))
            out.append(Box(f"b{i}", center=c, size=(0.03, 0.02, 0.04), rpy=rpy))
    return out


@pytest.fixture(scope="module")
def many(robot) -> Scene:
    return Scene(robot, _cloud(300) + [Floor("floor", z=-0.05)], padding=0.01)


def test_a_many_obstacle_scene_has_exactly_the_small_scene_pairs(robot, many):
    truth = build_truth(robot, many.obstacles, 0.01)
    moving = {truth.link(i) for i in range(truth.n_robot)
              if truth.gm.geometryObjects[i].parentJoint != 0}
    expected = set()
    for p in truth.gm.collisionPairs:
        a, b = truth.link(p.first), truth.link(p.second)
        if p.second < truth.n_robot or a in moving:  # the fixed base is checked once
            expected.add(frozenset((a, b)))
    got = [frozenset((c.first, c.second)) for c in map(many.pair_names,
                                                       range(len(many.collision_pairs)))]
    assert len(got) == len(set(got))
    assert set(got) == expected
    names = [o.name for o in many.geometry_objects]
    assert len(names) == len(set(names))


def test_cached_robot_packs_equal_freshly_built_ones(robot, many):
    cached = robot_geometry_packs(many)
    assert robot_geometry_packs(Scene(robot))[0] is cached[0]
    for g, pack in enumerate(cached):
        fresh = geometry_pack(many.geom_model.geometryObjects[g].geometry)
        for a, b in zip(pack, fresh, strict=True):
            if isinstance(a, MeshTree):  # the mesh tier's sphere tree: field by field
                for name in ("tri", "center", "radius", "left", "right", "start", "count"):
                    np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            elif isinstance(a, MeshPieces):  # the self pairs' convex pieces: field by field
                for x, y in zip(a, b, strict=True):
                    np.testing.assert_array_equal(x, y)
            else:
                np.testing.assert_array_equal(a, b)
    for a, b in zip(pack_hulls(many), pack_hulls(many, hull_model(many)), strict=True):
        np.testing.assert_array_equal(a, b)


def test_obstacles_are_grouped_and_groups_contain_their_members(many):
    obstacles = many.checker.model.obstacles
    assert len(many.obstacles) - 1 >= GROUP_MIN_OBSTACLES
    assert len(obstacles.group_box) > 1
    members = np.sort(obstacles.members)
    np.testing.assert_array_equal(members, np.arange(len(many.obstacles) - 1))  # all but the floor
    for g, gb in enumerate(obstacles.group_box):
        lo = obstacles.box_c[gb] - obstacles.box_half[gb]
        hi = obstacles.box_c[gb] + obstacles.box_half[gb]
        first = obstacles.member_start[g]
        for m in obstacles.members[first:first + obstacles.member_count[g]]:
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            pts = obstacles.box_c[m] + (corners * obstacles.box_half[m]) @ obstacles.box_R[m].T
            r = obstacles.box_round[m]
            assert np.all(pts - r >= lo - 1e-12) and np.all(pts + r <= hi + 1e-12)


def test_a_group_bound_never_exceeds_a_members_exact_distance(robot, many):
    checker = many.checker
    truth = build_truth(robot, many.obstacles, 0.01)
    pairs, obstacles = checker.model.pairs, checker.model.obstacles
    box_names = [o.name for o in many.obstacles if not isinstance(o, Floor)]
    rng = np.random.default_rng(1)
    n_near = 0
    for _ in range(25):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        lb = checker.sphere_bounds(q)
        dist = truth.distances(q)
        for p in np.flatnonzero(pairs.kind == kn.PAIR_GROUP):
            link = truth.gm.geometryObjects[int(pairs.a[p])].name
            first = obstacles.member_start[pairs.b[p]]
            members = obstacles.members[first:first + obstacles.member_count[pairs.b[p]]]
            exact = min(dist[(link, box_names[m])] for m in members)
            assert lb[p] <= exact - 0.01 + 1e-9
            n_near += exact < 0.1
    assert n_near > 0


def test_a_group_box_bound_never_exceeds_a_members_exact_distance(robot, many):
    # the lazy tier: a near group is first bounded by its box alone (TIER_GROUP_BOX)
    checker = many.checker
    truth = build_truth(robot, many.obstacles, 0.01)
    pairs, obstacles, ws = checker.model.pairs, checker.model.obstacles, checker._work
    box_names = [o.name for o in many.obstacles if not isinstance(o, Floor)]
    rng = np.random.default_rng(4)
    n_box_tier = 0
    for _ in range(25):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        kn.check_config(q, checker.kernel_args, False)
        dist = truth.distances(q)
        for p in np.flatnonzero(ws.tier[0] == TIER_GROUP_BOX):
            assert pairs.kind[p] == kn.PAIR_GROUP
            link = truth.gm.geometryObjects[int(pairs.a[p])].name
            first = obstacles.member_start[pairs.b[p]]
            members = obstacles.members[first:first + obstacles.member_count[pairs.b[p]]]
            exact = min(dist[(link, box_names[m])] for m in members)
            assert ws.lb[0, p] <= exact - 0.01 + 1e-9
            n_box_tier += 1
    assert n_box_tier > 0


def test_the_broad_phase_certifies_only_free_segments(robot, many):
    checker = many.checker
    truth = build_truth(robot, many.obstacles, 0.01)
    rng = np.random.default_rng(2)
    n_free = n_grouped_bounds = 0
    starts = [q for q in rng.uniform(robot.q_lower, robot.q_upper, (400, 6))
              if not truth.collides(q)][:20]
    for qa in starts:
        qb = qa + rng.normal(0.0, 0.4, 6)
        checker.reset_stats()
        if checker.check_motion(qa, qb):
            n_free += 1
            n_grouped_bounds += checker.fast_configs
            assert dense_free(truth, qa, qb, 0.005), (qa, qb)
    assert n_free >= 5 and n_grouped_bounds > 0


def test_a_segment_through_a_grouped_box_is_blocked(robot, many):
    box = next(o for o in many.obstacles if isinstance(o, Box))
    scene = Scene(robot, [box] + _cloud(GROUP_MIN_OBSTACLES + 10, seed=5)[1:], padding=0.0)
    assert len(scene.checker.model.obstacles.group_box) > 0
    truth = build_truth(robot, scene.obstacles, 0.0)
    rng = np.random.default_rng(3)
    blocked = 0
    for _ in range(40):
        qa = rng.uniform(robot.q_lower, robot.q_upper)
        qb = rng.uniform(robot.q_lower, robot.q_upper)
        if not dense_free(truth, qa, qb, 0.02):
            blocked += 1
            assert not scene.check_motion(qa, qb)
    assert blocked > 0
