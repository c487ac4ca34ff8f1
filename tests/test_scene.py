"""urrrt.collision.scene: obstacle types, input errors, exact queries against an independent model.

The truth is :mod:`independent`: a GeometryModel rebuilt by the test from the URDF
and SRDF, obstacles built from their fields, and pinocchio.computeCollisions on it;
distances are checked against plain geometry (point-to-triangle distances, the
lowest mesh vertex above a plane).
"""

from __future__ import annotations

import os
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from independent import build_truth, cube_stl

from urrrt.collision.scene import Contact, Scene
from urrrt.collision.shapes import Box, Capsule, Cylinder, Floor, Mesh, Sphere, Tool
from urrrt.errors import SceneError
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot

BENCH = Path(__file__).resolve().parents[1] / "bench" / "ur5"
#: A collision-free configuration with the arm bent forward, tool pointing down (rad).
Q0 = np.array([0.3, -1.9, 1.6, -1.2, -1.57, 0.4])


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def random_q(robot: Robot, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(robot.q_lower, robot.q_upper, (n, 6))


def point_geometry_distance(p: np.ndarray, geom, M) -> float:
    """Exact distance (m) of world point p (3,) to a mesh or box placed at SE3 M."""
    p_local = M.rotation.T @ (p - M.translation)
    if isinstance(geom, coal.Box):
        h = np.asarray(geom.halfSide)
        return float(np.linalg.norm(np.maximum(np.abs(p_local) - h, 0.0)))
    verts = np.asarray(geom.vertices(), float)
    tris = np.array([[geom.tri_indices(i)[j] for j in range(3)] for i in range(geom.num_tris)])
    closest = trimesh.triangles.closest_point(verts[tris], np.tile(p_local, (len(tris), 1)))
    return float(np.linalg.norm(closest - p_local, axis=1).min())


# ------------------------------------------------------------- obstacle types
def all_types(tmp_path: Path) -> tuple:
    """One obstacle of every type, placed where the arm can reach them."""
    stl = cube_stl(tmp_path / "cube.stl", 0.05)
    return (
        Box("box", (0.45, 0.0, 0.3), (0.1, 0.3, 0.2), (0.1, 0.2, 0.3)),
        Sphere("ball", (-0.4, 0.3, 0.4), 0.12),
        Cylinder("post", (0.0, -0.45, 0.3), 0.05, 0.6, (0.3, 0.0, 0.0)),
        Capsule("pill", (-0.3, -0.3, 0.6), 0.06, 0.3, (0.0, 1.2, 0.0)),
        Floor("floor", -0.02),
        Mesh("cube", stl, (0.0, 0.5, 0.5), (0.0, 0.0, 0.7)),
    )


def test_every_obstacle_type_builds_and_agrees_with_independent_model(robot, tmp_path):
    obstacles = all_types(tmp_path)
    scene = Scene(robot, obstacles)
    assert scene.obstacle_names == ["box", "ball", "post", "pill", "floor", "cube"]
    truth = build_truth(robot, obstacles)
    Q = random_q(robot, 400, seed=1)
    valid = scene.is_valid_batch(Q)
    expected = np.array([not truth.collides(q) for q in Q])
    np.testing.assert_array_equal(valid, expected)
    assert 0.1 < valid.mean() < 0.9
    # every obstacle is hit somewhere, and contacts() names exactly the truth's pairs
    hit = set()
    for q in Q[~valid][:120]:
        got = {frozenset((c.first, c.second)) for c in scene.contacts(q)}
        assert got == truth.colliding_pairs(q)
        hit |= {n for pair in got for n in pair}
    assert set(scene.obstacle_names) <= hit


def test_mesh_obstacle_loads_and_matches_equivalent_box(robot, tmp_path):
    stl = cube_stl(tmp_path / "cube.stl", 0.04)
    mesh = Mesh("cube", stl, (0.35, 0.2, 0.3), (0.0, 0.3, 0.5))
    geom = mesh.geometry()
    assert isinstance(geom, coal.BVHModelBase) and geom.num_tris == 12
    verts = np.asarray(geom.vertices())
    np.testing.assert_allclose(verts.min(axis=0), -0.04, atol=1e-6)
    np.testing.assert_allclose(verts.max(axis=0), 0.04, atol=1e-6)
    big = Mesh("cube", stl, (0.35, 0.2, 0.3), (0.0, 0.3, 0.5), scale=2.0).geometry()
    np.testing.assert_allclose(np.asarray(big.vertices()).max(axis=0), 0.08, atol=1e-6)
    # outside contact, the distance to a mesh cube is the distance to the same box
    box = Box("cube", (0.35, 0.2, 0.3), (0.08, 0.08, 0.08), (0.0, 0.3, 0.5))
    s_mesh, s_box = Scene(robot, (mesh,)), Scene(robot, (box,))
    for q in random_q(robot, 60, seed=2):
        a = s_mesh.clearance(q, obstacles_only=True)
        b = s_box.clearance(q, obstacles_only=True)
        if b.distance > 1e-4:
            assert a.distance == pytest.approx(b.distance, abs=1e-5)
            assert (a.first, a.second) == (b.first, b.second)
        if abs(b.distance) > 1e-4:
            assert s_mesh.is_valid(q) == s_box.is_valid(q)


# --------------------------------------------------------------- input errors
@pytest.mark.parametrize(
    "obstacle, words",
    [
        (Box("b", (1, 1, 1), (0.1, -0.1, 0.1)), ["box 'b'", "size", "positive"]),
        (Box("b", (1, 1, 1), (0.1, 0.1)), ["box 'b' size", "3 finite numbers"]),
        (Box("b", (1, 1, float("nan")), (0.1, 0.1, 0.1)), ["xyz", "finite"]),
        (Sphere("s", (1, 1, 1), 0.0), ["sphere 's' radius", "positive"]),
        (Cylinder("c", (1, 1, 1), 0.1, -1.0), ["cylinder 'c' length", "positive"]),
        (Capsule("k", (1, 1, 1), float("nan"), 0.2), ["capsule 'k' radius", "positive"]),
        (Mesh("m", "/nonexistent/part.stl"), ["mesh 'm'", "does not exist"]),
    ],
)
def test_bad_obstacle_raises_scene_error_naming_it(robot, obstacle, words):
    with pytest.raises(SceneError) as err:
        Scene(robot, (obstacle,))
    for w in words:
        assert w in str(err.value)


def test_unreadable_mesh_names_file(robot, tmp_path):
    bad = tmp_path / "bad.stl"
    bad.write_text("this is not an STL file\n")
    with pytest.raises(SceneError, match=r"mesh 'm': coal could not load .*bad\.stl"):
        Scene(robot, (Mesh("m", bad),))


def test_duplicate_names_and_bad_padding(robot):
    a, b = Box("crate", (1, 0, 0), (0.1,) * 3), Sphere("crate", (0, 1, 0), 0.1)
    with pytest.raises(SceneError, match="unique; repeated: crate"):
        Scene(robot, (a, b))
    for bad in (-0.01, float("nan"), 0.6):
        with pytest.raises(SceneError, match="padding must be between 0 and 0.5 m"):
            Scene(robot, (), padding=bad)


def test_obstacle_touching_fixed_base_raises(robot):
    with pytest.raises(SceneError) as err:
        Scene(robot, (Box("pedestal", (0, 0, 0), (0.1, 0.1, 0.1)),))
    assert "fixed base" in str(err.value) and "base_link hits pedestal" in str(err.value)
    with pytest.raises(SceneError, match="base_link hits floor"):
        Scene(robot, (Floor("floor", 0.0),))
    Scene(robot, (Floor("floor", -0.01),))  # below the base mesh (z >= -0.003 m): fine


# ------------------------------------------------------ validity vs the truth
@pytest.mark.parametrize("name", ["table-000", "shelf-001", "clutter-002"])
@pytest.mark.parametrize("padding", [0.0, 0.02])
def test_is_valid_agrees_with_independent_collisions(robot, name, padding):
    problem = load_problem(BENCH / f"{name}.json")
    scene = Scene(robot, problem.obstacles, padding)
    truth = build_truth(robot, problem.obstacles, padding)
    Q = random_q(robot, 250, seed=3)
    Q[:, 2] = np.clip(Q[:, 2], robot.q_lower[2], robot.q_upper[2])
    valid = scene.is_valid_batch(Q)
    np.testing.assert_array_equal(valid, [not truth.collides(q) for q in Q])
    assert valid.any() and not valid.all()
    assert [scene.is_valid(q) for q in Q[:20]] == list(valid[:20])


def test_joint_limits_make_configurations_invalid(robot):
    scene = Scene(robot, ())
    q = Q0.copy()
    q[2] = robot.q_upper[2] + 0.01
    assert not scene.is_valid(q)
    assert "joint limit" in scene.explain(q) and "elbow_joint" in scene.explain(q)
    assert scene.explain(Q0) == ""


# ------------------------------------------------------------ contact queries
def test_first_contact_names_upper_arm_for_sphere_inside_it(robot):
    p_shoulder = robot.fk(Q0, "upper_arm_link")[:3, 3]
    p_elbow = robot.fk(Q0, "forearm_link")[:3, 3]
    probe = Sphere("probe", 0.5 * (p_shoulder + p_elbow), 0.02)
    scene = Scene(robot, (probe,))
    assert scene.first_contact(Q0) == Contact("upper_arm_link", "probe")
    assert "upper_arm_link hits probe" in scene.explain(Q0)
    assert Scene(robot, ()).first_contact(Q0) is None


def test_first_contact_at_tool0_is_a_true_colliding_pair(robot):
    p_tool0 = robot.fk(Q0)[:3, 3]
    obstacles = (Box("probe", p_tool0, (0.03, 0.03, 0.03)),)
    scene, truth = Scene(robot, obstacles), build_truth(robot, obstacles)
    first = scene.first_contact(Q0)
    expected = truth.colliding_pairs(Q0)
    assert first is not None and first.second == "probe"
    assert frozenset((first.first, first.second)) in expected
    assert {frozenset((c.first, c.second)) for c in scene.contacts(Q0)} == expected
    assert first.first in {"wrist_3_link", "ee_link"}


# ------------------------------------------------------------------ clearance
def test_clearance_to_floor_is_lowest_mesh_vertex(robot):
    z_floor = -0.2
    scene = Scene(robot, (Floor("floor", z_floor),))
    truth = build_truth(robot, ())
    for q in random_q(robot, 25, seed=4):
        verts = truth.vertices_world(q)
        # the fixed base is checked once when the scene is built, not per configuration
        lowest = [
            v[:, 2].min() if truth.gm.geometryObjects[i].parentJoint != 0 else np.inf
            for i, v in enumerate(verts)
        ]
        g = int(np.argmin(lowest))
        c = scene.clearance(q, obstacles_only=True)
        if lowest[g] > z_floor:
            assert c.distance == pytest.approx(lowest[g] - z_floor, abs=1e-6)
            assert (c.first, c.second) == (truth.link(g), "floor")
        else:
            assert c.distance <= 1e-6 and scene.first_contact(q) is not None


def test_clearance_to_sphere_is_point_to_mesh_distance(robot):
    T = robot.fk(Q0)
    radius = 0.03
    center = T[:3, 3] + 0.09 * T[:3, 2]  # in front of the flange
    scene = Scene(robot, (Sphere("ball", center, radius),))
    truth = build_truth(robot, ())
    pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, Q0)
    dists = [
        point_geometry_distance(center, truth.gm.geometryObjects[i].geometry, truth.gd.oMg[i])
        - radius
        for i in range(truth.n_robot)
    ]
    g = int(np.argmin(dists))
    c = scene.clearance(Q0, obstacles_only=True)
    assert c.distance == pytest.approx(dists[g], abs=1e-5)
    assert (c.first, c.second) == (truth.link(g), "ball")
    assert 0.01 < c.distance < 0.1
    # overall clearance includes self pairs and can only be smaller
    assert scene.clearance(Q0).distance <= c.distance


def test_padding_is_a_margin_on_obstacle_distance(robot):
    T = robot.fk(Q0)
    scene = Scene(robot, (Sphere("ball", T[:3, 3] + 0.09 * T[:3, 2], 0.03),))
    d = scene.clearance(Q0, obstacles_only=True).distance
    self_d = scene.clearance(Q0).distance
    assert scene.is_valid(Q0)
    assert scene.with_padding(d - 0.002).is_valid(Q0)
    assert not scene.with_padding(d + 0.002).is_valid(Q0)
    assert scene.with_padding(d + 0.002).first_contact(Q0).second == "ball"
    # self pairs are never padded: a padding far above the self clearance is fine alone
    assert self_d < 0.03 and Scene(robot, (), padding=0.2).is_valid(Q0)
    assert scene.with_padding(0.01).padding == 0.01 and scene.padding == 0.0


def test_tool_collides_where_bare_flange_does_not(robot):
    T = robot.fk(Q0)
    plate = Box("plate", T[:3, 3] + 0.10 * T[:3, 2], (0.05, 0.05, 0.05))
    tool = Tool(Cylinder("gripper", (0.0, 0.0, 0.06), 0.04, 0.12))
    bare, tooled = Scene(robot, (plate,)), Scene(robot, (plate,), tool=tool)
    assert bare.is_valid(Q0)
    assert not tooled.is_valid(Q0)
    assert tooled.first_contact(Q0) == Contact("tool:gripper", "plate")
    truth = build_truth(robot, (plate,), tool=tool)
    assert truth.collides(Q0)
    # the tool is attached to tool0: it moves with the flange
    Q = random_q(robot, 150, seed=5)
    np.testing.assert_array_equal(
        tooled.is_valid_batch(Q), [not truth.collides(q) for q in Q]
    )


def test_dense_check_finds_collision_on_crossing_segment(robot):
    problem = load_problem(BENCH / "table-000.json")
    scene = Scene(robot, problem.obstacles)
    straight = np.array([problem.start, problem.goal])
    res = scene.dense_check(straight, step=0.01)
    assert not res.ok and res.index == 0 and "collision" in res.reason
    assert not build_truth(robot, problem.obstacles).collides(problem.start)
    assert build_truth(robot, problem.obstacles).collides(res.q)
    assert scene.dense_check(straight[:1]).ok


# ------------------------------------------------------------ mesh file checks
def _stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """An ASCII STL of the given triangles, vertices written as given (nan included)."""
    lines = ["solid part"]
    for face in faces:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += ["vertex " + " ".join(repr(float(x)) for x in p) for p in vertices[face]]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join(lines + ["endsolid part"]) + "\n")
    return path


def test_mesh_drawn_in_millimetres_is_refused_and_loads_at_scale_0_001(tmp_path):
    # A 100 mm cube centred 400 mm from its origin, written in millimetres.
    box = trimesh.creation.box(extents=(100.0, 100.0, 100.0))
    vertices = np.asarray(box.vertices) + [400.0, 0.0, 0.0]
    stl = _stl(tmp_path / "part_mm.stl", vertices, np.asarray(box.faces))
    with pytest.raises(SceneError) as err:
        Mesh("part", stl).geometry()
    msg = str(err.value)
    assert "mesh 'part'" in msg and "part_mm.stl" in msg
    assert "450 m" in msg and "looks like millimetres: set scale = 0.001" in msg
    geom = Mesh("part", stl, scale=0.001).geometry()
    loaded = np.asarray(geom.vertices())
    assert np.allclose(np.sort(loaded, axis=0), np.sort(np.unique(vertices, axis=0) / 1000,
                                                         axis=0))


def test_mesh_with_a_nan_vertex_says_which(tmp_path):
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    vertices = np.asarray(box.vertices, dtype=float).copy()
    vertices[3] = np.nan
    stl = _stl(tmp_path / "nan.stl", vertices, np.asarray(box.faces))
    with pytest.raises(SceneError, match=r"mesh 'm' \(.*nan\.stl\): vertex \d+ is \[nan, nan, "
                                         r"nan\], not finite"):
        Mesh("m", stl).geometry()


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_mesh_path_that_is_not_a_regular_file_is_named_as_such(tmp_path, kind):
    if kind == "folder":
        path, words = tmp_path, "is a folder, not a regular file"
    elif kind == "fifo":
        path, words = tmp_path / "pipe.stl", "is a FIFO (named pipe), not a regular file"
        os.mkfifo(path)
    else:
        path, words = Path("/dev/null"), "is a device, not a regular file"
    with pytest.raises(SceneError) as err:
        Mesh("m", path).geometry()  # never opened: a FIFO would block
    assert f"mesh 'm': file {path} {words}" in str(err.value)


def test_mesh_with_no_triangles_is_refused(tmp_path):
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"\0" * 80 + (0).to_bytes(4, "little"))  # binary STL, 0 triangles
    with pytest.raises(SceneError, match=r"mesh 'm'.*empty\.stl"):
        Mesh("m", empty).geometry()


def test_scenes_of_one_robot_share_its_packed_trees_and_boxes_bit_for_bit(robot):
    """The robot part of a scene's mesh-tree pack and of its local boxes is joined once per
    Robot; every scene gets exactly what a pack from scratch gives, the tool's part its own."""
    from urrrt.collision import bvh
    from urrrt.collision.checker import robot_geometry_packs
    from urrrt.collision.pairs import local_boxes

    a = Scene(robot, [Box("a", (0.4, 0.2, 0.3), (0.1, 0.1, 0.1))])
    b = Scene(robot, [Sphere("b", (0.3, -0.3, 0.4), 0.05), Cylinder("c", (-0.4, 0, 0.2), 0.05,
                                                                     0.3)],
              tool=Tool(Cylinder("gripper", (0, 0, 0.06), 0.04, 0.12)))
    for scene in (a, b):
        pack = scene.checker.model.bvh
        trees = [gp.tree for gp in robot_geometry_packs(scene)]
        fresh, roots = bvh._pack_trees([t for t in trees if t is not None])
        for name, arr in fresh.items():
            got = getattr(pack, name)
            assert got.dtype == arr.dtype and np.array_equal(got, arr), name
        assert pack.geom_root.tolist() == [roots.pop(0) if t is not None else -1
                                           for t in trees]
        assert roots == [] and pack.geom_root[-1] == -1  # the ee_link box, the tool: none
        c, h = local_boxes([o.geometry for o in scene.geom_model.geometryObjects])
        assert np.array_equal(scene._boxes[0], c) and np.array_equal(scene._boxes[1], h)
        assert len(c) == scene.n_robot_geoms
    assert a.checker.model.bvh.tri is b.checker.model.bvh.tri  # joined once
    assert np.isinf(b._boxes[1]).sum() == 0 and not np.array_equal(a._boxes[1][-1],
                                                                   b._boxes[1][-1])
