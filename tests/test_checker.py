"""urrrt.collision.checker: the certified motion checker must never call a colliding segment free.

Truth is :mod:`independent` (a GeometryModel rebuilt from the URDF/SRDF and the
obstacle fields, coal on the meshes) sampled at <= 0.002 rad per joint, plain
kinematics for the motion bound (mesh vertices moved by pinocchio FK), and the
geometric facts each ``pack_*`` function promises (spheres cover the triangles, rounded
boxes contain the obstacles, hulls contain the meshes, surface points lie on them).
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pytest
from independent import build_truth, cube_stl, dense_free, shape_geometry
from scipy.spatial import ConvexHull

from urrrt.collision import kernels as kn
from urrrt.collision.checker import (
    _one_joint_floor,
    _split_triangles,
    hull_model,
    pack_hulls,
    pack_obstacles,
    pack_robot,
    pack_surface,
)
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Capsule, Cylinder, Floor, Mesh, Sphere, Tool
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot

BENCH = Path(__file__).resolve().parents[1] / "bench" / "ur5"
#: One problem per family (cage and window are the tightest).
SOUNDNESS = ("table-001", "shelf-002", "wall-003", "window-004", "cage-003", "clutter-006")
Q0 = np.array([0.3, -1.9, 1.6, -1.2, -1.57, 0.4])


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def random_segments(robot, truth, center, n, rng, max_len=1.0, spread=0.3):
    """n segments (q_a, q_b) with collision-free ends, starting near center (rad).

    Random direction, L2 length up to max_len; ends are resampled until both are free
    in ``truth`` so that the segments test the motion check, not the endpoint check.
    """
    out = []
    while len(out) < n:
        qa = np.clip(center + rng.normal(0.0, spread, 6), robot.q_lower, robot.q_upper)
        if truth.collides(qa):
            continue
        for _ in range(20):
            d = rng.normal(size=6)
            qb = np.clip(qa + d / np.linalg.norm(d) * rng.uniform(0.05, max_len),
                         robot.q_lower, robot.q_upper)
            if not truth.collides(qb):
                out.append((qa, qb))
                break
    return out


def hard_segments(robot, truth, center, n, rng, spread=0.6):
    """Segments with free ends that cross an obstacle, and segments that start at contact.

    Walks random lines near ``center`` at 0.01 rad; around the first blocked stretch it
    returns (a) a segment whose ends are free states up to 0.3 rad before and after it,
    (b) a random segment (<= 1 rad) starting at the last free state before it, which is
    within ~1 cm of contact.
    """
    out = []
    for _ in range(50 * n):
        if len(out) >= 2 * n:
            break
        qa, qb = (np.clip(center + rng.normal(0.0, spread, 6), robot.q_lower, robot.q_upper)
                  for _ in range(2))
        if truth.collides(qa):
            continue
        m = int(np.ceil(np.abs(qb - qa).max() / 0.01))
        qs = qa + np.linspace(0.0, 1.0, m + 1)[:, None] * (qb - qa)
        i0 = next((i for i in range(1, m + 1) if truth.collides(qs[i])), None)
        if i0 is None:
            continue
        i1 = next((i for i in range(i0 + 1, m + 1) if not truth.collides(qs[i])), None)
        if i1 is None:
            continue
        lo = max(0, i0 - 1 - int(rng.integers(0, 30)))
        hi = min(m, i1 + int(rng.integers(0, 30)))
        if not truth.collides(qs[lo]) and not truth.collides(qs[hi]):
            out.append((qs[lo], qs[hi]))
        d = rng.normal(size=6)
        q_end = np.clip(qs[i0 - 1] + d / np.linalg.norm(d) * rng.uniform(0.05, 1.0),
                        robot.q_lower, robot.q_upper)
        if not truth.collides(q_end):
            out.append((qs[i0 - 1], q_end))
    return out


def mixed_scene(tmp_path: Path) -> tuple:
    """Obstacles of every type around the arm (the floor is below the base)."""
    return (
        Box("box", (0.45, 0.0, 0.3), (0.1, 0.3, 0.2), (0.1, 0.2, 0.3)),
        Sphere("ball", (-0.4, 0.3, 0.4), 0.12),
        Cylinder("post", (0.0, -0.45, 0.3), 0.05, 0.6, (0.3, 0.0, 0.0)),
        Capsule("pill", (-0.3, -0.3, 0.6), 0.06, 0.3, (0.0, 1.2, 0.0)),
        Floor("floor", -0.05),
        Mesh("cube", cube_stl(tmp_path / "cube.stl", 0.05), (0.0, 0.5, 0.5), (0.0, 0.0, 0.7)),
    )


TOOL = Tool(Box("gripper", (0.0, 0.0, 0.05), (0.06, 0.03, 0.1)))


# ------------------------------------------------------------------ soundness
@pytest.mark.parametrize("name", SOUNDNESS)
@pytest.mark.parametrize("padding", [0.0, 0.02])
def test_certified_free_segments_are_free_under_dense_exact_check(robot, name, padding):
    problem = load_problem(BENCH / f"{name}.json")
    scene = Scene(robot, problem.obstacles, padding)
    truth = build_truth(robot, problem.obstacles, padding)
    rng = np.random.default_rng(sum(map(ord, name)) + int(padding * 1000))
    segments = []
    for center in (problem.start, problem.goal):
        segments += random_segments(robot, truth, center, 8, rng)
        segments += hard_segments(robot, truth, center, 5, rng)
    n_free = n_blocked_inside = 0
    for qa, qb in segments:
        truly_free = dense_free(truth, qa, qb, 0.002)
        n_blocked_inside += not truly_free
        if scene.check_motion(qa, qb):
            n_free += 1
            assert truly_free, (name, padding, qa.tolist(), qb.tolist())
    # the sample holds free segments and segments blocked between two free ends
    assert n_free >= 4 and n_blocked_inside >= 5, (n_free, n_blocked_inside)


def test_certified_free_with_every_obstacle_type_and_a_tool(robot, tmp_path):
    obstacles = mixed_scene(tmp_path)
    scene = Scene(robot, obstacles, 0.01, tool=TOOL)
    truth = build_truth(robot, obstacles, 0.01, tool=TOOL)
    rng = np.random.default_rng(7)
    segments = random_segments(robot, truth, Q0, 10, rng, spread=0.6)
    segments += hard_segments(robot, truth, Q0, 6, rng, spread=1.0)
    n_free = n_blocked_inside = 0
    for qa, qb in segments:
        truly_free = dense_free(truth, qa, qb, 0.002)
        n_blocked_inside += not truly_free
        if scene.check_motion(qa, qb):
            n_free += 1
            assert truly_free, (qa.tolist(), qb.tolist())
    assert n_free >= 4 and n_blocked_inside >= 5, (n_free, n_blocked_inside)


def test_padded_free_implies_unpadded_free(robot):
    problem = load_problem(BENCH / "cage-002.json")
    padded, bare = Scene(robot, problem.obstacles, 0.02), Scene(robot, problem.obstacles)
    truth = build_truth(robot, problem.obstacles)
    rng = np.random.default_rng(11)
    n_padded = n_bare = 0
    segments = random_segments(robot, truth, problem.start, 20, rng, max_len=0.6)
    for qa, qb in segments + hard_segments(robot, truth, problem.start, 8, rng):
        p = padded.check_motion(qa, qb)
        n_padded += p
        n_bare += bare.check_motion(qa, qb)
        if p:  # what is certified with a margin is free without it
            assert bare.check_motion(qa, qb)
    assert n_bare >= n_padded >= 2


# ------------------------------------------------------------- sphere bounds
def test_sphere_bounds_never_exceed_exact_distance_minus_padding(robot, tmp_path):
    obstacles = mixed_scene(tmp_path)
    padding = 0.015
    scene = Scene(robot, obstacles, padding, tool=TOOL)
    truth = build_truth(robot, obstacles, padding, tool=TOOL)
    checker = scene.checker
    objs = scene.geometry_objects
    names = [(objs[p.first].name, objs[p.second].name) for p in scene.collision_pairs]
    assert checker.n_pairs == len(names)
    is_obstacle = np.array([p.second >= scene.n_robot_geoms for p in scene.collision_pairs])
    assert is_obstacle.any() and not is_obstacle.all()
    pad = np.where(is_obstacle, padding, 0.0)
    rng = np.random.default_rng(5)
    close = 0
    for q in rng.uniform(robot.q_lower, robot.q_upper, (150, 6)):
        lb = checker.sphere_bounds(q)
        exact = truth.distances(q)
        d = np.array([exact[n] for n in names])
        assert np.all(lb <= np.maximum(d, 0.0) - pad + 1e-6), names[int(np.argmax(lb - d))]
        close += int(np.sum((d > 0) & (d < 0.05)))
    assert close > 50  # the property was exercised near contact, not only far away


def test_one_joint_self_pair_floor_holds_over_the_whole_joint_range(robot):
    """The UR5's one one-joint self pair (wrist_2_link against ee_link, wrist 3 moves
    them) gets a positive floor, no other self pair gets one, and the independent model's
    exact distance over 2,000 wrist 3 angles (other joints random) never falls below it."""
    scene = Scene(robot, ())
    truth = build_truth(robot)
    pairs = scene.checker.model.pairs
    objs = scene.geometry_objects
    self_pairs = np.flatnonzero(pairs.kind == kn.PAIR_SELF)
    floored = [p for p in self_pairs if np.isfinite(pairs.floor[p])]
    assert [(objs[pairs.a[p]].name, objs[pairs.b[p]].name) for p in floored] == [
        ("wrist_2_link_0", "ee_link_0")]
    (p,) = floored
    assert 0.0 < pairs.floor[p] < 0.0198
    name = (objs[pairs.a[p]].name, objs[pairs.b[p]].name)
    rng = np.random.default_rng(11)
    q = rng.uniform(robot.q_lower, robot.q_upper, (2000, 6))
    q[:, 5] = np.linspace(robot.q_lower[5], robot.q_upper[5], 2000)
    d = np.array([truth.distances(qk)[name] for qk in q])
    assert d.min() >= pairs.floor[p]
    # free everywhere: a whole sweep of wrist 3 is certified (the other pairs are far)
    qa, qb = Q0.copy(), Q0.copy()
    qa[5], qb[5] = robot.q_lower[5], robot.q_upper[5]
    assert scene.check_motion(qa, qb)


class _FakeQueries:
    """A PairQueries stand-in whose pair 0 is d(q[0]) m apart (colliding below 0)."""

    def __init__(self, d):
        self.d, self.q = d, None

    def place(self, q):
        self.q = q.copy()

    def collide(self, k):
        return self.d(self.q[0]) <= 0.0

    def distance(self, k):
        return self.d(self.q[0])


def test_one_joint_floor_is_below_the_distance_and_refuses_a_contact():
    """On a known 1-D distance with slope at most w, the floor is positive and at most
    its minimum; a distance that reaches 0 somewhere gets no floor."""
    w = 0.02
    fake = _FakeQueries(lambda t: 0.02 + 0.005 * np.sin(3.0 * t))  # |d'| <= 0.015 <= w
    floor = _one_joint_floor(fake, 0, 0, w, np.zeros(6), -2 * np.pi, 2 * np.pi)
    assert 0.0 < floor <= 0.015
    touching = _FakeQueries(lambda t: 0.02 * abs(t - 1.0))  # 0 at t = 1 rad
    assert _one_joint_floor(touching, 0, 0, w, np.zeros(6), -2 * np.pi, 2 * np.pi) == -np.inf


def test_lever_arms_bound_the_motion_of_every_mesh_vertex(robot):
    """|p(q_b) - p(q_a)| <= W . |q_b - q_a| for every vertex, per pair (SSL 2005 bound)."""
    scene = Scene(robot, (Box("far", (2.0, 0.0, 0.5), (0.1, 0.1, 0.1)),), tool=TOOL)
    truth = build_truth(robot, scene.obstacles, tool=TOOL)
    checker = scene.checker
    objs = scene.geometry_objects
    assert [o.name for o in objs[: scene.n_robot_geoms]] == [
        o.name for o in truth.gm.geometryObjects[: truth.n_robot]
    ]
    joint = [o.parentJoint for o in objs]
    rng = np.random.default_rng(9)
    ratios = []
    for _ in range(60):
        qa = rng.uniform(robot.q_lower, robot.q_upper)
        qb = qa + rng.normal(0.0, 0.3, 6)
        dq = np.abs(qb - qa)
        va = truth.vertices_world(qa)
        Ma = [truth.gd.oMg[i].copy() for i in range(truth.n_robot)]
        vb = truth.vertices_world(qb)
        Mb = [truth.gd.oMg[i].copy() for i in range(truth.n_robot)]
        for k, pair in enumerate(scene.collision_pairs):
            reach = checker.model.pairs.weight[k] @ dq
            a, b = pair.first, pair.second
            if b >= scene.n_robot_geoms:  # robot geometry a against a static obstacle
                moved = np.linalg.norm(vb[a] - va[a], axis=1).max()
            else:  # the deeper geometry, seen from the shallower one's frame
                hi, lo = (a, b) if joint[a] >= joint[b] else (b, a)
                pa = (va[hi] - Ma[lo].translation) @ Ma[lo].rotation
                pb = (vb[hi] - Mb[lo].translation) @ Mb[lo].rotation
                moved = np.linalg.norm(pb - pa, axis=1).max()
            assert moved <= reach + 1e-9, (k, moved, reach)
            if reach > 0:
                ratios.append(moved / reach)
    assert max(ratios) > 0.5  # the bound is not vacuous: some motions come close to it


def test_lever_arms_of_the_ur5(robot):
    """The largest lever arm is the reach of the arm: shoulder to the tip of the ee_link.

    Source: the UR5 URDF offsets (upper arm 0.425 m, forearm 0.392 m, wrist offsets) add
    up to a bit more than 1 m from the shoulder-pan axis, plus the flange radius.
    """
    lever = Scene(robot, ()).checker.lever
    assert lever.shape == (8, 6)
    assert np.all(lever[0] == 0.0)  # base_link does not move
    assert 1.0 < lever.max() < 1.4
    # joint j does not move links before it
    for g, j in enumerate([0, 1, 2, 3, 4, 5, 6, 6]):
        assert np.all(lever[g, j:] == 0.0) and np.all(lever[g, :j] > 0.0)



def test_pairs_of_one_reach_class_have_the_same_reach_bound(robot):
    """certify_motion computes one reach per class (kernels.certify.class_reaches reads only
    the pair's weight row and moving geometry): the pairs of a class must agree on both,
    two classes must not (else the grouping is not the finest), and a robot geometry's
    pairs with the obstacles share one class (what makes the classes few)."""
    obstacles = tuple(Box(f"b{k}", (0.5, -0.4 + 0.4 * k, 0.3), (0.1, 0.1, 0.1))
                      for k in range(3))
    pairs = Scene(robot, obstacles, tool=TOOL).checker.model.pairs
    rep = pairs.class_pair[pairs.reach_class]
    assert np.array_equal(pairs.weight, pairs.weight[rep])
    assert np.array_equal(pairs.moving, pairs.moving[rep])
    assert np.array_equal(pairs.reach_class[pairs.class_pair], np.arange(len(pairs.class_pair)))
    keys = {(tuple(pairs.weight[c]), int(pairs.moving[c])) for c in pairs.class_pair}
    assert len(keys) == len(pairs.class_pair)
    box = pairs.kind == kn.PAIR_BOX
    for a in np.unique(pairs.a[box]):
        assert len(np.unique(pairs.reach_class[box & (pairs.a == a)])) == 1
    assert len(pairs.class_pair) < len(pairs.kind)

# ------------------------------------------------------------- exact validity
def test_checker_is_valid_equals_scene_is_valid(robot, tmp_path):
    obstacles = mixed_scene(tmp_path)
    for padding in (0.0, 0.02):
        scene = Scene(robot, obstacles, padding, tool=TOOL)
        Q = np.random.default_rng(3).uniform(robot.q_lower, robot.q_upper, (300, 6))
        Q[:10, 2] = robot.q_upper[2] + 0.1  # out of the elbow limit
        got = np.array([scene.checker.is_valid(q) for q in Q])
        np.testing.assert_array_equal(got, scene.is_valid_batch(Q))
        assert got.any() and not got.all() and not got[:10].any()


# ---------------------------------------------------------------- sanity cases
def test_segment_with_large_clearance_is_certified(robot):
    scene = Scene(robot, (Box("far", (2.5, 0.0, 0.5), (0.2, 0.2, 0.2)),))
    q_up = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    q_b = q_up + np.array([1.0, 0.0, 0.0, 0.0, 0.5, -1.0])
    scene.checker.reset_stats()
    assert scene.check_motion(q_up, q_b)
    stats = scene.checker.stats
    assert stats.rejected_min_step == 0 and stats.exact_collisions == 0
    assert stats.configs < 100
    assert scene.check_motion(q_up, q_up)
    assert scene.check_path(np.array([q_up, q_b, q_up]))


def test_segment_crossing_a_box_is_rejected(robot):
    T = robot.fk(Q0)
    obstacles = (Box("crate", T[:3, 3], (0.08, 0.08, 0.08)),)
    scene, truth = Scene(robot, obstacles), build_truth(robot, obstacles)
    qa, qb = Q0 + [-0.6, 0, 0, 0, 0, 0], Q0 + [0.6, 0, 0, 0, 0, 0]
    assert scene.is_valid(qa) and scene.is_valid(qb)
    assert not dense_free(truth, qa, qb, 0.005)
    assert not scene.check_motion(qa, qb)
    assert not scene.check_motion(qb, qa)
    assert not scene.check_path(np.array([qa, qb]))


def test_invalid_endpoints_are_rejected(robot):
    T = robot.fk(Q0)
    scene = Scene(robot, (Box("crate", T[:3, 3], (0.08, 0.08, 0.08)),))
    q_free = Q0 + [0.8, 0, 0, 0, 0, 0]
    assert not scene.check_motion(Q0, q_free) and not scene.check_motion(q_free, Q0)
    out = q_free.copy()
    out[2] = robot.q_upper[2] + 0.05
    assert not scene.check_motion(q_free, out)


# ------------------------------------------------------------------ packing
def _mesh(truth, g):
    """(vertices (V, 3) m, triangles (T, 3)) of robot geometry g of the truth model."""
    geom = truth.gm.geometryObjects[g].geometry
    verts = np.asarray(geom.vertices(), dtype=float)
    tris = np.array([[geom.tri_indices(i)[j] for j in range(3)] for i in range(geom.num_tris)])
    return verts, tris


def test_pack_robot_spheres_cover_every_triangle(robot):
    """Every point of every triangle (a barycentric grid of 66 points, corners and edges
    included) lies in one of its geometry's covering spheres; the outer sphere holds
    every covering sphere; the long triangles no longer set the radii (the UR5's upper
    arm and forearm were covered by 0.14 m spheres when whole triangles went to slabs)."""
    scene = Scene(robot, (), tool=TOOL)
    truth = build_truth(robot, tool=TOOL)
    rp = pack_robot(scene)
    assert len(rp.geom_joint) == scene.n_robot_geoms == truth.n_robot
    n = 10
    bary = np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)]) / n
    n_meshes = 0
    for g in range(scene.n_robot_geoms):
        s = slice(rp.sphere_start[g], rp.sphere_start[g] + rp.sphere_count[g])
        assert np.all(rp.sphere_geom[s] == g) and rp.sphere_geom[rp.outer[g]] == g
        c, r = rp.sphere_c[s], rp.sphere_r[s]
        o = rp.outer[g]
        gap = rp.sphere_r[o] - (np.linalg.norm(c - rp.sphere_c[o], axis=1) + r)
        assert np.all(gap >= -1e-12)
        if not isinstance(truth.gm.geometryObjects[g].geometry, coal.BVHModelBase):
            continue
        n_meshes += 1
        verts, tris = _mesh(truth, g)
        pts = np.einsum("kc,tcx->tkx", bary, verts[tris]).reshape(-1, 3)
        d = np.linalg.norm(pts[:, None, :] - c[None], axis=-1)
        assert np.all(np.any(d <= r + 1e-12, axis=1)), g
        assert r.max() < 0.1, g
    assert n_meshes == 7  # the UR5's link meshes, base to wrist 3


def _areas(tri: np.ndarray) -> np.ndarray:
    """(T,) m^2 areas of triangles (T, 3, 3)."""
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def test_split_triangles_tile_each_triangle_with_short_pieces():
    """The pieces of a triangle have no edge longer than asked, lie in it (barycentric
    coordinates in [0, 1]) and add up to its area."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        tri = rng.normal(size=(1, 3, 3)) * rng.uniform(0.01, 0.5)
        longest = rng.uniform(0.01, 0.1)
        pieces = _split_triangles(tri, longest)
        edge = np.linalg.norm(pieces[:, [1, 2, 0]] - pieces, axis=2)
        assert edge.max() <= longest
        assert np.isclose(_areas(pieces).sum(), _areas(tri)[0], rtol=1e-9)
        # corners in the triangle: solve p = a + u (b - a) + v (c - a) in least squares
        a, b, c = tri[0]
        basis = np.stack([b - a, c - a], axis=1)
        uv, *_ = np.linalg.lstsq(basis, (pieces.reshape(-1, 3) - a).T, rcond=None)
        assert np.all(uv >= -1e-9) and np.all(uv.sum(axis=0) <= 1 + 1e-9)
        assert np.allclose(basis @ uv + a[:, None], pieces.reshape(-1, 3).T, atol=1e-12)


def test_pack_obstacles_rounded_boxes_contain_their_obstacles(robot, tmp_path):
    """Outside an obstacle, its distance is at least the distance to its rounded box,
    and equal for the obstacles the rounded box represents exactly; floors keep z."""
    obstacles = mixed_scene(tmp_path)
    scene = Scene(robot, obstacles)
    pack, slots = pack_obstacles(scene)
    rng = np.random.default_rng(4)
    req, probe = coal.DistanceRequest(), coal.Sphere(1e-6)
    n_box = 0
    for i, obs in enumerate(obstacles):
        kind, k = slots[scene.n_robot_geoms + i]
        if isinstance(obs, Floor):
            assert kind == kn.PAIR_PLANE and pack.plane_z[k] == obs.z
            continue
        assert kind == kn.PAIR_BOX
        n_box += 1
        exact = isinstance(obs, Box | Sphere | Capsule)
        assert bool(pack.box_exact[k]) == exact
        geom, pose = shape_geometry(obs)  # built from the obstacle's fields only
        T = coal.Transform3s(pose.rotation, pose.translation)
        c, R, half, rounding = pack.box_c[k], pack.box_R[k], pack.box_half[k], pack.box_round[k]
        n_out = 0
        for p in c + rng.normal(0.0, 0.3, (300, 3)):
            res = coal.DistanceResult()
            d = coal.distance(geom, T, probe, coal.Transform3s(np.eye(3), p), req, res) + 1e-6
            if d <= 1e-6:
                continue  # inside or on the obstacle
            n_out += 1
            e = np.abs(R.T @ (p - c)) - half
            to_box = np.linalg.norm(np.maximum(e, 0.0)) if np.any(e > 0) else e.max()
            assert to_box - rounding <= d + 1e-6, (obs.name, p)
            if exact:
                assert to_box - rounding == pytest.approx(d, abs=1e-5), (obs.name, p)
        assert n_out > 100
    assert n_box == len(obstacles) - 1


def test_pack_hulls_contain_the_meshes_and_are_made_of_their_vertices(robot):
    scene = Scene(robot, (), tool=TOOL)
    truth = build_truth(robot, tool=TOOL)
    hulls = pack_hulls(scene, hull_model(scene))
    for g in range(scene.n_robot_geoms):
        s0, n = hulls.geom_start[g], hulls.geom_count[g]
        hv = hulls.v[s0 : s0 + n]
        geom = truth.gm.geometryObjects[g].geometry
        if isinstance(geom, coal.BVHModelBase):
            verts, _ = _mesh(truth, g)
        else:  # the tool box: its corners
            verts = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            verts = verts * np.asarray(geom.halfSide)
        # every hull vertex is a vertex of the mesh
        nearest = np.min(np.linalg.norm(hv[:, None] - verts[None], axis=-1), axis=1)
        assert nearest.max() <= 1e-9, g
        # every mesh vertex is inside the hull: A x + b <= 0 for every facet
        eq = ConvexHull(hv).equations
        assert np.max(verts @ eq[:, :3].T + eq[:, 3]) <= 1e-9, g
        # the vertex graph joins vertices of the same hull, both ways
        for i in range(s0, s0 + n):
            nb = hulls.nb_idx[hulls.nb_ptr[i] : hulls.nb_ptr[i + 1]]
            assert len(nb) >= 3 and np.all((nb >= s0) & (nb < s0 + n))
            for j in nb:
                assert i in hulls.nb_idx[hulls.nb_ptr[j] : hulls.nb_ptr[j + 1]]


def test_pack_surface_points_lie_on_the_meshes_and_groups_enclose_them(robot):
    scene = Scene(robot, ())
    truth = build_truth(robot)
    surf = pack_surface(scene)
    rng = np.random.default_rng(8)
    req, probe, I3 = coal.DistanceRequest(), coal.Sphere(1e-6), coal.Transform3s()
    for g in range(scene.n_robot_geoms):
        first = surf.geom_group_start[g]
        groups = range(first, first + surf.geom_group_count[g])
        pts = []
        for h in groups:
            chunk = surf.v[surf.group_start[h] : surf.group_start[h] + surf.group_count[h]]
            assert np.linalg.norm(chunk - surf.group_c[h], axis=1).max() <= surf.group_r[h]
            pts.append(chunk)
        pts = np.concatenate(pts)
        geom = truth.gm.geometryObjects[g].geometry
        if isinstance(geom, coal.BVHModelBase):
            verts, _ = _mesh(truth, g)
            assert len(pts) >= len(np.unique(verts, axis=0))  # the vertices and more
        else:  # the ee_link box: its 8 corners
            assert len(pts) == 8
        for p in pts[rng.choice(len(pts), 200)]:
            res = coal.DistanceResult()
            coal.distance(geom, I3, probe, coal.Transform3s(np.eye(3), p), req, res)
            assert res.min_distance <= 1e-9, (g, p)  # the probe at p touches the surface
