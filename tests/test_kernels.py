"""The numba kernels of the certified checker against independent truth.

Truth here is coal itself on the same convex hulls (pinocchio.computeDistance on the
hull GeometryModel), a brute-force support function, pinocchio's forward kinematics
on a model rebuilt from the URDF (:mod:`independent`), and the combinatorics of
bisection.  The kernels are called directly on the checker's packed model, each test
with a workspace of its own, the way MotionChecker calls them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from independent import build_truth

from urrrt.collision import kernels as kn
from urrrt.collision.checker import MotionChecker, hull_model
from urrrt.collision.kernels import layout
from urrrt.collision.kernels.bounds import plane_bound
from urrrt.collision.kernels.cache import DIGEST_NAME, drop_stale
from urrrt.collision.kernels.geometry import geom_poses
from urrrt.collision.kernels.gjk import GJK_TOL, hull_support
from urrrt.collision.pairs import PairQueries
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Floor
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot

BENCH = Path(__file__).resolve().parents[1] / "bench" / "ur5"


@pytest.fixture(scope="module")
def scene() -> Scene:
    problem = load_problem(BENCH / "window-002.json")
    return Scene(Robot.load("ur5"), problem.obstacles)


def _bounded_configs(scene, ws, n, seed):
    """Random configurations near the problem's goal, bounded into node 0 of ws."""
    rng = np.random.default_rng(seed)
    goal = load_problem(BENCH / "window-002.json").goal
    for _ in range(n):
        q = np.clip(goal + rng.normal(0.0, 0.4, 6), scene.robot.q_lower, scene.robot.q_upper)
        kn.check_config(q, kn.pack_args(scene.checker.model, ws), False)
        yield q


def _hull_bound(model, ws, p):
    """The kernel's tighter bound (exact floor, converged GJK) of pair p at node 0."""
    pairs = model.pairs
    return plane_bound(pairs.kind[p], pairs.a[p], pairs.b[p], pairs.padding[p], ws.geom_R[0],
                       ws.geom_t[0], ws.sphere_w[0], ws.arg_s[0, p], ws.arg_u[0, p], model.hulls,
                       model.obstacles, np.inf)


def test_hill_climbing_support_equals_brute_force(scene):
    """On a convex polytope a vertex no neighbour improves on is the maximum."""
    hulls = scene.checker.model.hulls
    rng = np.random.default_rng(3)
    R, t = np.eye(3), np.zeros(3)
    for g in range(len(hulls.geom_start)):
        verts = hulls.v[hulls.geom_start[g] : hulls.geom_start[g] + hulls.geom_count[g]]
        for _ in range(200):
            d = rng.normal(size=3)
            warm = hulls.geom_start[g] + rng.integers(hulls.geom_count[g])
            _, *out = hull_support(R, t, hulls, g, d[0], d[1], d[2], warm)
            assert np.array(out) @ d == pytest.approx(np.max(verts @ d), abs=1e-12)


def test_gjk_bound_never_exceeds_coal_hull_distance_and_is_tight(scene):
    model = scene.checker.model
    ws = kn.make_workspace(model, 2)
    hull = PairQueries(scene.robot.model, hull_model(scene), scene.obstacle_geometry,
                       scene.pair_table, 0.0)
    gaps, checked = [], 0
    for q in _bounded_configs(scene, ws, 150, seed=1):
        hull.place(q)
        for p in range(len(model.pairs.kind)):
            if model.pairs.kind[p] == kn.PAIR_PLANE:
                continue
            bound = _hull_bound(model, ws, p)
            exact = hull.distance(p)
            assert bound <= max(exact, 0.0) + 1e-9
            if exact > 0.0:
                gaps.append(exact - bound)
            checked += 1
    assert checked > 1000
    assert max(gaps) <= GJK_TOL + 1e-9  # converged bounds are within the tolerance


def test_floor_bound_is_the_lowest_mesh_vertex():
    robot = Robot.load("ur5")
    scene = Scene(robot, (Floor("floor", -0.2),))
    model = scene.checker.model
    ws = kn.make_workspace(model, 2)
    gd = pin.GeometryData(scene.geom_model)
    rng = np.random.default_rng(5)
    data = robot.model.createData()
    checked = 0
    for _ in range(50):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        kn.check_config(q, kn.pack_args(model, ws), False)
        pin.updateGeometryPlacements(robot.model, data, scene.geom_model, gd, q)
        for p in range(len(model.pairs.kind)):
            if model.pairs.kind[p] != kn.PAIR_PLANE:
                continue
            g = int(model.pairs.a[p])
            obj = scene.geom_model.geometryObjects[g]
            M = gd.oMg[g]
            if hasattr(obj.geometry, "vertices"):
                verts = np.asarray(obj.geometry.vertices()) @ M.rotation.T + M.translation
                lowest = verts[:, 2].min()
            else:
                continue
            bound = _hull_bound(model, ws, p)
            assert bound == pytest.approx(lowest + 0.2, abs=1e-9)
            checked += 1
    assert checked > 0


def test_geometry_poses_and_joint_axes_match_pinocchio_on_the_urdf():
    """The packed chain's FK against pinocchio's on a model rebuilt from the URDF."""
    robot = Robot.load("ur5")
    scene = Scene(robot, ())
    truth = build_truth(robot)
    rp = scene.checker.model.robot
    G, nj = len(rp.geom_joint), len(rp.joint_R)
    gR, gt = np.empty((G, 3, 3)), np.empty((G, 3))
    ax, ap = np.empty((nj, 3)), np.empty((nj, 3))
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        geom_poses(q, rp, gR, gt, ax, ap)
        pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, q)
        for g in range(G):
            M = truth.gd.oMg[g]
            np.testing.assert_allclose(gR[g], M.rotation, atol=1e-12)
            np.testing.assert_allclose(gt[g], M.translation, atol=1e-12)
        J = pin.computeJointJacobians(truth.model, truth.data, q)  # (6, nv), world frame
        for k in range(nj):
            np.testing.assert_allclose(ax[k], J[3:, k], atol=1e-12)  # angular part: the axis
            np.testing.assert_allclose(ap[k], truth.data.oMi[k + 1].translation, atol=1e-12)


def test_segment_grazing_the_floor_is_rejected_at_min_step():
    """Turning the base joint keeps every point's height, so 0.1 mm above a floor the
    segment is free but cannot be certified above min_step: it is rejected
    (conservative), never called free, and counted."""
    robot = Robot.load("ur5")
    q0 = np.array([0.0, -0.4, 1.9, -1.5, -1.57, 0.0])  # the wrist hangs low
    q1 = q0.copy()
    q1[0] += 0.4
    probe = Scene(robot, (Floor("probe", -1.0),))
    lowest = -1.0 + probe.clearance(q0, obstacles_only=True).distance
    assert lowest < -0.01  # below the base, so the floor can sit just under the arm
    scene = Scene(robot, (Floor("floor", lowest - 1e-4),))
    for t in np.linspace(0.0, 1.0, 9):
        q = q0 + t * (q1 - q0)
        assert scene.clearance(q, obstacles_only=True).distance == pytest.approx(1e-4, abs=2e-6)
    before = scene.checker.stats.rejected_min_step
    assert not scene.check_motion(q0, q1)
    assert scene.checker.stats.rejected_min_step == before + 1


def test_pairs_handed_to_coal_resume_the_kernel_soundly(scene):
    """Segments the bounds cannot decide alone (the hull touches an obstacle but no
    surface point is inside it) are finished by coal's exact verdict on that pair and
    a resumed kernel; every one then called free is free under the dense exact check.

    The checker here has its exact mesh tier switched off (no mesh has a tree), so that
    the pairs it would decide go to coal."""
    c = MotionChecker(scene)
    c.model.bvh.geom_root[:] = -1
    ws = kn.make_workspace(c.model, c.max_nodes)
    args = kn.pack_args(c.model, ws)
    free_scene = scene.with_padding(0.0)
    rng = np.random.default_rng(11)
    goal = load_problem(BENCH / "window-002.json").goal
    undecided = decided_free = 0
    for _ in range(400):
        qa = np.clip(goal + rng.normal(0, 0.3, 6), scene.robot.q_lower, scene.robot.q_upper)
        qb = np.clip(qa + rng.normal(0, 0.2, 6), scene.robot.q_lower, scene.robot.q_upper)
        first = kn.certify_motion(qa, qb, args, c.min_step, c.refine_gap, False)
        if first != kn.UNDECIDED or ws.state[kn.ST_PAIR] < 0:
            continue
        undecided += 1
        verdict = c.check_motion(qa, qb)
        assert verdict == scene.check_motion(qa, qb)  # the same with the mesh tier
        if verdict:
            decided_free += 1
            assert free_scene.dense_check([qa, qb], step=0.002).ok
    assert undecided >= 5 and decided_free >= 1


def _ur5_and_two_moves(*boxes):
    """The UR5's checker with a far box (and ``boxes``), a start and two joint moves (rad)."""
    scene = Scene(Robot.load("ur5"), (Box("far", (2.5, 0.0, 0.5), (0.2, 0.2, 0.2)),) + boxes)
    q_a = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    return (scene.checker, q_a, np.array([1.5, 0.3, -0.8, 0.0, 0.5, -1.0]),
            np.array([-0.7, -0.4, 0.9, 0.6, 0.0, 0.4]))


def _fresh_workspace(c):
    ws = kn.make_workspace(c.model, c.max_nodes)
    return ws, kn.pack_args(c.model, ws)


def test_bisection_counters_follow_the_tree_and_the_end_node_is_reused():
    """A certified segment is a binary tree of sub-segments: with m midpoints bounded,
    2 + m configurations and 1 + 2m segments are counted.  The next segment from the
    same end reuses that node: one configuration fewer, and the same verdict as a
    fresh workspace."""
    c, q_a, d_b, d_c = _ur5_and_two_moves()
    q_b = q_a + d_b
    q_c = q_b + d_c
    ws, args = _fresh_workspace(c)
    assert kn.certify_motion(q_a, q_b, args, c.min_step, c.refine_gap, False) == kn.FREE
    configs, segments = ws.stats[kn.STAT_CONFIGS], ws.stats[kn.STAT_SEGMENTS]
    midpoints = configs - 2
    assert midpoints > 0  # the segment needed bisection, so the tree is not trivial
    assert segments == 1 + 2 * midpoints
    assert ws.stats[kn.STAT_END_REUSED] == 0
    ws.stats[:] = 0
    reused = kn.certify_motion(q_b, q_c, args, c.min_step, c.refine_gap, False)
    fresh_ws, fresh_args = _fresh_workspace(c)
    fresh = kn.certify_motion(q_b, q_c, fresh_args, c.min_step, c.refine_gap, False)
    assert reused == fresh == kn.FREE
    assert ws.stats[kn.STAT_END_REUSED] == 1 and fresh_ws.stats[kn.STAT_END_REUSED] == 0
    assert ws.stats[kn.STAT_CONFIGS] == fresh_ws.stats[kn.STAT_CONFIGS] - 1
    assert ws.stats[kn.STAT_SEGMENTS] == fresh_ws.stats[kn.STAT_SEGMENTS]


def test_a_segment_from_the_last_segments_start_keeps_that_node():
    """Segments from one waypoint (the shortcut's pruning) bound the start once: the
    second costs one configuration fewer than on a fresh workspace, with the same
    verdict; a check_config in between overwrites node 0, and the start is bounded again."""
    c, q_a, d_b, d_c = _ur5_and_two_moves(Box("near", (0.45, 0.0, 0.5), (0.1, 0.4, 0.1)))
    q_b = q_a + d_b
    q_c = q_a + d_c
    ws, args = _fresh_workspace(c)
    kn.certify_motion(q_a, q_b, args, c.min_step, c.refine_gap, False)
    ws.stats[:] = 0
    kept = kn.certify_motion(q_a, q_c, args, c.min_step, c.refine_gap, False)
    fresh_ws, fresh_args = _fresh_workspace(c)
    fresh = kn.certify_motion(q_a, q_c, fresh_args, c.min_step, c.refine_gap, False)
    assert kept == fresh
    assert ws.stats[kn.STAT_START_KEPT] == 1 and fresh_ws.stats[kn.STAT_START_KEPT] == 0
    assert ws.stats[kn.STAT_CONFIGS] == fresh_ws.stats[kn.STAT_CONFIGS] - 1
    kn.check_config(q_b, args, False)  # node 0 now holds q_b
    ws.stats[:] = 0
    again = kn.certify_motion(q_a, q_c, args, c.min_step, c.refine_gap, False)
    assert again == fresh and ws.stats[kn.STAT_START_KEPT] == 0


def test_a_segment_ending_in_collision_costs_one_configuration():
    """The far end is bounded first: a segment from a free configuration into a box is
    rejected after bounding that end alone (a planner's segment starts at a tree node,
    known free), and one that starts in the box is still rejected, after both ends."""
    robot = Robot.load("ur5")
    q_free = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    q_hit = q_free + np.array([2.0, 0.4, -0.6, 0.0, 0.3, 0.0])
    tool = robot.fk(q_hit)[:3, 3]  # a small box around the tool at q_hit
    scene = Scene(robot, (Box("at_the_tool", tuple(tool), (0.08, 0.08, 0.08)),))
    assert scene.is_valid(q_free) and not scene.is_valid(q_hit)  # exact (coal) truth
    c = scene.checker
    ws = kn.make_workspace(c.model, c.max_nodes)
    args = kn.pack_args(c.model, ws)
    assert kn.certify_motion(q_free, q_hit, args, c.min_step, c.refine_gap, False) == kn.COLLIDES
    assert ws.stats[kn.STAT_CONFIGS] == 1
    ws.stats[:] = 0
    assert kn.certify_motion(q_hit, q_free, args, c.min_step, c.refine_gap, False) == kn.COLLIDES
    assert ws.stats[kn.STAT_CONFIGS] == 2
    assert not scene.check_motion(q_free, q_hit) and not scene.check_motion(q_hit, q_free)


def test_state_and_statistics_slots_are_distinct_and_one_counter_per_pair_kind():
    states = [getattr(layout, n) for n in dir(layout) if n.startswith("ST_")]
    stats = [getattr(layout, n) for n in dir(layout) if n.startswith("STAT_")]
    assert sorted(states) == list(range(layout.N_STATE))
    assert sorted(stats) == list(range(layout.N_STATS))
    for kind, slot in [
        (kn.PAIR_BOX, kn.STAT_UNDECIDED_BOX),
        (kn.PAIR_PLANE, kn.STAT_UNDECIDED_PLANE),
        (kn.PAIR_SELF, kn.STAT_UNDECIDED_SELF),
    ]:
        assert kn.STAT_UNDECIDED_BOX + kind == slot  # eval_node counts by kind


def test_a_changed_kernel_source_drops_the_package_cache(tmp_path):
    """numba only notices edits to a kernel's own file; any edit in the package must
    drop every cached kernel of it, and nothing else."""
    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    (src / "gjk.py").write_text("x = 1\n")
    (src / "certify.py").write_text("y = 2\n")
    files = [
        "certify.certify_motion-131.py311.nbi",
        "certify.certify_motion-131.py311.1.nbc",
        "gjk.hull_support-40.py311.nbi",
    ]

    def fill():
        cache.mkdir(exist_ok=True)
        for name in files + ["other.f-1.py311.nbi"]:
            (cache / name).write_bytes(b"")

    fill()
    assert drop_stale(src, cache)  # no digest yet: stale
    assert sorted(p.name for p in cache.iterdir()) == sorted([DIGEST_NAME, "other.f-1.py311.nbi"])
    fill()
    assert not drop_stale(src, cache)  # unchanged sources: the cache stays
    assert all((cache / name).exists() for name in files)
    (src / "gjk.py").write_text("x = 3\n")  # a helper module changed, not certify.py
    assert drop_stale(src, cache)
    assert not any((cache / name).exists() for name in files)
    assert (cache / "other.f-1.py311.nbi").exists()
    assert not drop_stale(src, cache)


def test_the_entry_point_answers_as_each_kernel_under_one_signature(scene):
    """Python calls the kernels through ``kernels.entry.run``: on twin workspaces, the
    same calls in the same order give each kernel's own verdicts, bounds and counters;
    and the search, the shortcut and a derived checker call it with the same argument
    types, so numba compiles (and loads) one signature."""
    from urrrt.collision.kernels import entry as ke
    from urrrt.planning.compiled import compiled_rrt_connect
    from urrrt.planning.shortcut import ShortcutSettings, compiled_shortcut

    c = MotionChecker(scene)
    ws, args = _fresh_workspace(c)
    rng = np.random.default_rng(5)
    goal = load_problem(BENCH / "window-002.json").goal
    lo, hi = scene.robot.q_lower, scene.robot.q_upper
    verdicts = set()
    for _ in range(40):
        qa = np.clip(goal + rng.normal(0, 0.4, 6), lo, hi)
        qb = np.clip(qa + rng.normal(0, 0.3, 6), lo, hi)
        st = c.run_kernel(ke.OP_CHECK_CONFIG, qa)
        assert st == kn.check_config(qa, args, False)
        assert np.array_equal(c.sphere_bounds(qa), kn.sphere_bounds_at(qa, args))
        st = c.run_kernel(ke.OP_CERTIFY_MOTION, qa, qb)
        assert st == kn.certify_motion(qa, qb, args, c.min_step, c.refine_gap, False)
        verdicts.add(int(st))
    assert {kn.FREE, kn.COLLIDES} <= verdicts  # both answers were compared
    assert np.array_equal(c._work.stats, ws.stats)
    q0 = np.clip(goal + 0.05, lo, hi)
    q1 = np.clip(goal - 0.05, lo, hi)
    found = compiled_rrt_connect(c, q0, q1[None], step_size=0.3, max_iter=200,
                                 time_limit_s=60.0, rng=np.random.default_rng(0))
    assert found.path is not None
    compiled_shortcut(c, np.array([q0, 0.5 * (q0 + q1), q1]), np.random.default_rng(0),
                      ShortcutSettings(iterations=4), np.inf)
    c.derived(margin=0.01).check_motion(q0, q1)
    # read-only configurations, as Ray hands a task's arrays over: the same answers, and
    # still one signature (a read-only array is another numba type)
    r0, r1 = q0.copy(), q1.copy()
    r0.flags.writeable = r1.flags.writeable = False
    assert c.is_valid(r0) == c.is_valid(q0)
    assert c.check_motion(r0, r1) == c.check_motion(q0, q1)
    assert np.array_equal(c.sphere_bounds(r0), c.sphere_bounds(q0))
    assert len(ke.run.signatures) == 1
