"""The self-pair piece bound (urrrt.collision.pieces, kernels/pieces.py) against coal.

Truth is coal itself on the same robot meshes (pinocchio.computeDistance on the
independent URDF model of :mod:`independent`), the geometric fact the pieces promise
(every triangle lies, with its three corners, in one piece's hull), and dense exact
checks of the whole checker.  The robot is MotionBenchMaker's UR5 with the Robotiq
gripper, whose base and upper arm face each other a few mm apart.
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pinocchio as pin
import pytest
from independent import build_truth, dense_free
from scipy.spatial import ConvexHull

from urrrt.collision import kernels as kn
from urrrt.collision.bvh import mesh_triangles
from urrrt.collision.checker import pack_pieces
from urrrt.collision.kernels.layout import unpack_args
from urrrt.collision.kernels.pieces import piece_bound
from urrrt.collision.pieces import MeshPieces, mesh_pieces
from urrrt.collision.scene import Scene
from urrrt.kinematics.robot import Robot

MBM = Path("/work/shared/mbm")
URDF = MBM / "ur5_robotiq" / "ur5.urdf"
pytestmark = pytest.mark.skipif(not URDF.is_file(), reason="MotionBenchMaker robot not found")
#: Bounds asked of the piece tier in the tests (m): far enough to be tightened fully.
FAR = 1.0


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load(str(URDF), srdf=URDF.with_suffix(".srdf"))


@pytest.fixture(scope="module")
def scene(robot) -> Scene:
    return Scene(robot, (), padding=0.0)


@numba.njit
def _piece_bound_at(p, args, target):
    """piece_bound of pair p at node 0 (whose geometry poses sphere_bounds_at set)."""
    model, ws = unpack_args(args)
    return piece_bound(0, p, model, ws, target)


def _uncontained(pieces: MeshPieces, tri: np.ndarray) -> int:
    """Number of triangles (T, 3, 3) none of whose pieces holds all three corners."""
    held = np.zeros(len(tri), dtype=bool)
    for k in range(len(pieces.piece_size)):
        eq = ConvexHull(pieces.hull(k)).equations  # outward normals: n . x + c <= 0 inside
        inside = (tri @ eq[:, :3].T + eq[:, 3] <= 1e-9).all(axis=2).all(axis=1)
        held |= inside
    return int((~held).sum())


def _meshes(scene):
    gm = scene.geom_model
    for g in range(scene.n_robot_geoms):
        geo = gm.geometryObjects[g].geometry
        if hasattr(geo, "num_tris") and geo.num_tris > 0:
            verts = np.asarray(geo.vertices(), dtype=float)
            yield g, verts, mesh_triangles(geo)


def test_every_triangle_lies_in_one_piece_and_dropping_a_piece_is_caught(scene):
    n_meshes = 0
    for _, verts, tris in _meshes(scene):
        pieces = mesh_pieces(verts, tris)
        assert _uncontained(pieces, verts[tris]) == 0
        n_meshes += 1
        if len(pieces.piece_size) > 1:  # drop the first piece
            broken = pieces._replace(piece_start=pieces.piece_start[1:],
                                     piece_size=pieces.piece_size[1:])
            assert _uncontained(broken, verts[tris]) > 0
    assert n_meshes >= 6


def _self_pairs(scene, truth):
    """(kernel pair, truth collision pair) of every self pair of two meshes."""
    pairs, checker = scene.checker.model.pairs, scene.checker
    names = [o.name for o in scene.geom_model.geometryObjects]
    t_names = [o.name for o in truth.gm.geometryObjects]
    out = []
    for p in np.flatnonzero(pairs.kind == kn.PAIR_SELF):
        a, b = int(pairs.a[p]), int(pairs.b[p])
        if checker.model.pieces.piece_count[a] and checker.model.pieces.piece_count[b]:
            cp = pin.CollisionPair(t_names.index(names[a]), t_names.index(names[b]))
            out.append((int(p), truth.gm.findCollisionPair(cp)))
    return out


def test_piece_bound_never_exceeds_coal_and_beats_the_hull(robot, scene):
    """Random configurations within the limits, and the base / upper arm pair in
    near-contact (shoulder lift swept to its limit): bound <= coal's distance."""
    truth = build_truth(robot)
    checker = scene.checker
    args = checker.kernel_args
    pairs = _self_pairs(scene, truth)
    assert len(pairs) >= 3
    rng = np.random.default_rng(5)
    lo, hi = checker.model.robot.q_lo, checker.model.robot.q_hi
    n_close = n_tighter = n_checked = 0
    for _ in range(60):
        q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        if rng.random() < 0.5:  # the upper arm folded down towards the base
            q[1] = rng.uniform(-0.2, 0.25) + (0.0 if rng.random() < 0.5 else -np.pi)
        pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, q)
        kn.sphere_bounds_at(q, args)
        for p, k in pairs:
            if pin.computeCollision(truth.gm, truth.gd, k):
                exact = 0.0
            else:
                exact = pin.computeDistance(truth.gm, truth.gd, k).min_distance
            bound = _piece_bound_at(p, args, FAR)
            assert bound <= exact + 1e-9, (q.tolist(), p, bound, exact)
            n_checked += 1
            if 0.0 < exact < 0.01:
                n_close += 1
                n_tighter += bound > 0.0
    assert n_checked >= 150 and n_close >= 10, (n_checked, n_close)
    assert n_tighter >= 0.5 * n_close, (n_tighter, n_close)


def test_checker_with_pieces_is_sound_near_self_contact(robot, scene):
    """Every segment the checker calls free with the upper arm near the base passes a
    dense exact check on the independent URDF model; the piece tier takes part."""
    truth = build_truth(robot)
    checker = scene.checker
    checker.reset_stats()
    rng = np.random.default_rng(3)
    lo, hi = checker.model.robot.q_lo, checker.model.robot.q_hi
    n_free = n_segments = 0
    for _ in range(400):
        if n_segments == 16:
            break
        qa = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        qa[1] = rng.uniform(-0.2, 0.25)  # the upper arm level with the base
        d = rng.normal(size=6)
        qb = qa + d / np.linalg.norm(d) * rng.uniform(0.05, 0.3)
        if truth.collides(qa) or truth.collides(qb):
            continue
        n_segments += 1
        if scene.check_motion(qa, qb):
            n_free += 1
            assert dense_free(truth, qa, qb, 0.004), (qa.tolist(), qb.tolist())
    assert n_free >= 3, n_free
    assert checker._work.stats[kn.STAT_PIECE_BOUNDS] > 0, checker._work.stats.tolist()


def test_no_mesh_packs_an_empty_piece_table():
    pack = pack_pieces([None, None])
    assert pack.piece_count.tolist() == [0, 0]
