"""urrrt.collision.bvh and the exact mesh tier (kernels/bvh.py) against coal on the meshes.

Truth is coal itself on the same robot meshes (pinocchio.computeDistance and
computeCollision on the scene's GeometryModel, placed by pinocchio FK), the geometric
fact the tree promises (every node sphere contains the triangles below it), and the
independent URDF model of :mod:`independent` sampled densely for the whole checker.
The robot is MotionBenchMaker's UR5 with the Robotiq FT-300 and 2F-85, whose meshes
have tens of thousands of triangles.
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from independent import build_truth, dense_free, shape_geometry

from urrrt.collision import kernels as kn
from urrrt.collision.bvh import build_tree, mesh_triangles
from urrrt.collision.kernels.bvh import mesh_bound
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Capsule, Cylinder, Sphere
from urrrt.kinematics.robot import Robot

MBM = Path("/work/shared/mbm")
URDF = MBM / "ur5_robotiq" / "ur5.urdf"
pytestmark = pytest.mark.skipif(not URDF.is_file(), reason="MotionBenchMaker robot not found")
#: A configuration with the gripper in front of the robot, pointing down (rad).
Q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
#: How far the mesh bounds of the tests look, m.
NEED = 0.05
#: Distance of each obstacle from the robot at Q0, m.
CLEARANCE = 0.015


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load(str(URDF), srdf=URDF.with_suffix(".srdf"))


def _clearance(truth, obstacle) -> float:
    """Exact distance (m) of ``obstacle`` to the robot's moving links placed in
    ``truth.gd`` (coal on the URDF meshes)."""
    geom, pose = shape_geometry(obstacle)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    out = np.inf
    for g in range(1, truth.n_robot):  # 0 is the fixed base
        res.clear()
        d = coal.distance(truth.gm.geometryObjects[g].geometry, coal.Transform3s(truth.gd.oMg[g]),
                          geom, coal.Transform3s(pose), req, res)
        out = min(out, d)
    return out


def _gripper_obstacles(robot) -> tuple:
    """Boards (5 mm thick), a ball, a capsule and a post, each moved from the gripper's
    centre at Q0 along its own direction until it is CLEARANCE from the robot."""
    truth = build_truth(robot)
    pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, Q0)
    names = [o.name for o in truth.gm.geometryObjects]
    c = truth.gd.oMg[names.index("robotiq_85_base_link_0")].translation
    shapes = (
        (lambda p: Box("board_under", p, (0.30, 0.30, 0.005)), (0.0, 0.0, -1.0)),
        (lambda p: Box("board_side", p, (0.005, 0.30, 0.30), (0.0, 0.0, 0.3)), (1.0, 0.1, 0.0)),
        (lambda p: Box("board_tilted", p, (0.15, 0.005, 0.15), (0.4, 0.2, 0.0)), (0.0, 1.0, 0.2)),
        (lambda p: Sphere("ball", p, 0.03), (-1.0, 0.6, -0.5)),
        (lambda p: Capsule("pill", p, 0.01, 0.12, (1.2, 0.0, 0.3)), (0.3, 0.5, -1.0)),
        (lambda p: Cylinder("post", p, 0.012, 0.3, (0.2, 0.3, 0.0)), (-1.0, -0.8, 0.1)),
    )
    out = []
    for make, direction in shapes:
        u = np.array(direction) / np.linalg.norm(direction)
        lo, hi = 0.0, 0.4  # m along u: colliding at lo, free at hi
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            if _clearance(truth, make(tuple(c + mid * u))) < CLEARANCE:
                lo = mid
            else:
                hi = mid
        out.append(make(tuple(c + hi * u)))
    return tuple(out)


@pytest.fixture(scope="module")
def obstacles(robot) -> tuple:
    return _gripper_obstacles(robot)


@pytest.fixture(scope="module")
def gripper_scene(robot, obstacles) -> Scene:
    return Scene(robot, obstacles, padding=0.002)


def test_tree_spheres_contain_the_triangles_below_them(robot):
    geom = Scene(robot, ()).geom_model
    names = [o.name for o in geom.geometryObjects]
    mesh = geom.geometryObjects[names.index("robotiq_85_left_finger_tip_link_0")].geometry
    verts = np.asarray(mesh.vertices(), dtype=float)
    tri = verts[mesh_triangles(mesh)]
    tree = build_tree(tri)
    # the tree holds every triangle exactly once, in leaves of at most 4
    leaf = tree.count > 0
    assert tree.count[leaf].sum() == len(tri) and tree.count.max() <= 4
    got = np.sort(tree.tri.reshape(len(tri), 9), axis=0)
    np.testing.assert_array_equal(got, np.sort(tri.reshape(len(tri), 9), axis=0))
    # each node's range of triangles, from its leaves, lies in its sphere
    end = tree.start + tree.count
    for k in range(len(tree.radius)):  # children come before their parents
        if not leaf[k]:
            end[k] = end[tree.right[k]]
            assert tree.start[k] == tree.start[tree.left[k]]
        pts = tree.tri[tree.start[k] : end[k]].reshape(-1, 3)
        assert np.linalg.norm(pts - tree.center[k], axis=1).max() <= tree.radius[k]
    assert end[-1] == len(tri) and tree.start[-1] == 0  # the root spans them all


def _mesh_pairs(scene):
    """(pair index, robot mesh, rounded box) of every mesh-versus-obstacle pair."""
    pairs, bvh = scene.checker.model.pairs, scene.checker.model.bvh
    return [
        (k, int(pairs.a[k]), int(pairs.b[k]))
        for k in range(len(pairs.kind))
        if pairs.kind[k] == kn.PAIR_BOX and bvh.geom_root[pairs.a[k]] >= 0
    ]


def test_mesh_bound_never_exceeds_coal_distance_and_its_collisions_are_coals(
    robot, gripper_scene
):
    """Random poses of the gripper among boards, balls, capsules and posts: the kernel's
    lower bound is never above coal's distance on the same meshes (and within 10 um of
    it, or of NEED, where its walk was not cut short by its triangle budget), and its
    collision verdicts are coal's."""
    scene = gripper_scene
    model = scene.checker.model
    objs, exact = scene.geometry_objects, scene.queries()
    pad = scene.padding
    stats = np.zeros(kn.N_STATS, dtype=np.int64)
    rng = np.random.default_rng(7)
    wrist = [0, 0, 0, 1, 1, 1]
    n_close = n_hit = n_collide = n_undecided = n_complete = 0
    for _ in range(40):
        q = Q0 + rng.normal(0.0, 0.04, 6) + rng.normal(0.0, 0.4, 6) * wrist
        exact.place(q)
        for k, a, b in _mesh_pairs(scene):
            if not objs[a].name.startswith(("robotiq", "fts")):
                continue  # the gripper's meshes are the ones near the obstacles
            M = exact.gd.oMg[a]
            rb = model.obstacles.box_round[b]
            budget_outs = stats[kn.STAT_MESH_BUDGET_OUT]
            lb, hit = mesh_bound(
                M.rotation.copy(), M.translation.copy(), model.bvh, a, model.obstacles, b,
                NEED + rb, rb + pad, stats,
            )
            complete = stats[kn.STAT_MESH_BUDGET_OUT] == budget_outs
            collides = exact.collide(k)
            n_collide += collides
            if hit:
                n_hit += 1
                assert collides, (k, q.tolist())
                continue
            lb -= rb
            if collides:
                assert lb <= pad, (k, lb, q.tolist())
                n_undecided += 1
                continue
            d = exact.distance(k)
            assert lb <= d + 1e-9, (k, lb, d, q.tolist())
            if complete:  # the walk ran to its end: tight up to the triangles' tolerance
                assert lb >= min(d, NEED) - 1e-5, (k, lb, d, q.tolist())
            n_close += d < NEED
            n_complete += complete
    assert n_close >= 30 and n_hit >= 30 and n_complete >= 100, (n_close, n_hit, n_complete)
    assert n_undecided <= 0.05 * n_collide, (n_undecided, n_collide)


def test_checker_with_the_mesh_tier_is_sound_and_rarely_needs_coal(
    robot, obstacles, gripper_scene
):
    """Every segment the checker calls free among the boards passes a dense exact check
    on the independent URDF model; the mesh tier decides almost every close pair."""
    scene = gripper_scene
    truth = build_truth(robot, obstacles, scene.padding)
    rng = np.random.default_rng(11)
    checker = scene.checker
    checker.reset_stats()
    n_free = n_blocked = n_segments = 0
    for _ in range(400):
        if n_segments == 24:
            break
        qa = Q0 + rng.normal(0.0, 0.01, 6)
        d = rng.normal(size=6)
        qb = qa + d / np.linalg.norm(d) * rng.uniform(0.05, 0.3)
        if truth.collides(qa) or truth.collides(qb):
            continue
        n_segments += 1
        free = scene.check_motion(qa, qb)
        truly_free = dense_free(truth, qa, qb, 0.002)
        n_blocked += not truly_free
        if free:
            n_free += 1
            assert truly_free, (qa.tolist(), qb.tolist())
    stats = checker._work.stats
    assert n_free >= 3 and n_blocked >= 3, (n_free, n_blocked)
    assert stats[kn.STAT_MESH_BOUNDS] > 0
    assert checker.stats.coal_fallbacks <= 0.1 * stats[kn.STAT_MESH_BOUNDS], (
        checker.stats, stats.tolist()
    )


def test_a_clear_coal_distance_answers_the_collision_query_as_coal_does(robot, gripper_scene):
    """The checker asks coal for a likely-free pair's distance first and skips the
    collision query where the distance is DISTANCE_SURE above the padding: on random
    gripper poses (the wrist folded onto the forearm, the gripper among the boards),
    whichever the kernel's hint, its answer is coal's collision verdict (-inf) or coal's
    distance less the padding (the lower bound the kernel resumes with), never a free
    answer where coal's padded collision query finds a contact."""
    from urrrt.collision.checker import DISTANCE_SURE, LIKELY_FREE

    scene = gripper_scene
    checker, truth = scene.checker, scene.queries()
    padding = checker.model.pairs.padding[checker.kernel_pair]
    rng = np.random.default_rng(5)
    n_near = n_collide = 0
    for _ in range(80):
        q = Q0 + rng.normal(0.0, 0.05, 6) + rng.normal(0.0, 1.2, 6) * np.array([0, 0, 1, 1, 1, 1])
        truth.place(q)
        checker._exact.place(q)
        ks = np.concatenate([np.arange(scene.pair_table.n_self), truth.near(0.01)])
        for kc in ks.tolist():
            pad = float(padding[kc])
            collides, d = truth.collide(kc), truth.distance(kc) - pad
            assert not (collides and d > DISTANCE_SURE), (kc, d, q.tolist())
            want = -np.inf if collides else d
            for hint in (0.0, -2.0 * LIKELY_FREE):
                assert checker._clearance(kc, pad, hint) == want, (kc, hint, q.tolist())
            n_collide += collides
            n_near += (not collides) and d < 0.005
    assert n_near >= 20 and n_collide >= 40, (n_near, n_collide)


def test_a_can_beside_the_gripper_base_is_decided_by_the_walk(robot):
    """A can as MotionBenchMaker's table_pick and bookshelf place one (a cylinder of
    radius 3 cm, 12 cm long), upright or turned, 0.3-6 mm from the 40,112-triangle
    Robotiq base on 24 sides: every walk finishes within its triangle budget and its
    bound is coal's distance (to 10 um).  Some need more than 1,500 tests (the budget
    was that, and coal, at 1-50 ms a query on this mesh, decided the rest)."""
    truth = build_truth(robot)
    pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, Q0)
    names = [o.name for o in truth.gm.geometryObjects]
    g = names.index("robotiq_85_base_link_0")
    base, base_pose = truth.gm.geometryObjects[g].geometry, coal.Transform3s(truth.gd.oMg[g])
    c = truth.gd.oMg[g].translation

    def gap_to_base(can) -> float:
        geom, pose = shape_geometry(can)
        return coal.distance(base, base_pose, geom, coal.Transform3s(pose),
                             coal.DistanceRequest(), coal.DistanceResult())

    rng = np.random.default_rng(1)
    tests = []
    for trial in range(24):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        rpy = tuple(rng.uniform(-np.pi, np.pi, 3)) if trial % 2 else (0.0, 0.0, 0.0)
        gap = rng.uniform(3e-4, 6e-3)
        lo, hi = 0.0, 0.4  # m along u: colliding at lo, at least gap away at hi
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if gap_to_base(Cylinder("can", tuple(c + mid * u), 0.03, 0.12, rpy)) < gap:
                lo = mid
            else:
                hi = mid
        scene = Scene(robot, (Cylinder("can", tuple(c + hi * u), 0.03, 0.12, rpy),), padding=0.0)
        model, exact = scene.checker.model, scene.queries()
        exact.place(Q0)
        (k, a, b), = [(k, a, b) for k, a, b in _mesh_pairs(scene)
                      if scene.geometry_objects[a].name == "robotiq_85_base_link_0"]
        stats = np.zeros(kn.N_STATS, dtype=np.int64)
        M = exact.gd.oMg[a]
        rb = model.obstacles.box_round[b]
        lb, hit = mesh_bound(M.rotation.copy(), M.translation.copy(), model.bvh, a,
                             model.obstacles, b, 0.02 + rb, rb, stats)
        d = exact.distance(k)
        assert not hit and stats[kn.STAT_MESH_BUDGET_OUT] == 0, (trial, stats.tolist())
        assert d - 1e-5 <= lb - rb <= d + 1e-9 and d < 0.01, (trial, lb - rb, d)
        tests.append(int(stats[kn.STAT_MESH_TRIANGLES]))
    assert max(tests) > 1500, tests
