"""The obstacle-count scaling of the benchmark: the added boxes and the table."""

from __future__ import annotations

import numpy as np
import pytest
from independent import build_truth, dense_free, rpy_matrix

from urrrt.bench.runner import BenchSettings
from urrrt.bench.scaling import (
    END_CLEARANCE,
    TABLE_HALF,
    TABLE_TOP,
    format_scaling,
    run_scaling,
    split_box,
    table_boxes,
)
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box
from urrrt.errors import InvalidArgument
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def problem():
    return load_problem("bench/ur5/table-001.json")


def test_table_boxes_rest_on_the_table_and_keep_clear_of_start_and_goal(robot, problem):
    boxes = table_boxes(problem, robot, 80, 0.01, np.random.default_rng(0))
    assert len(boxes) == 80 and len({b.name for b in boxes}) == 80
    for b in boxes:
        assert b.center[2] - b.size[2] / 2 == pytest.approx(TABLE_TOP)
        assert max(abs(b.center[0]), abs(b.center[1])) < TABLE_HALF
    truth = build_truth(robot, boxes, 0.0)
    names = {b.name for b in boxes}
    for q in (problem.start, problem.goal):
        near = min(d for (a, o), d in truth.distances(q).items()
                   if o in names and not a.startswith("base_link"))
        assert near >= 0.01 + END_CLEARANCE - 1e-6
    again = table_boxes(problem, robot, 80, 0.01, np.random.default_rng(0))
    assert again == boxes


def test_run_scaling_reports_each_count_with_ratios(robot, problem):
    settings = BenchSettings(seeds=1, time_limit_s=5.0, baseline="none", warmup=False)
    report = run_scaling([problem], robot, settings, counts=(5, 50))
    rows = report.rows
    assert [(r.series, r.n_boxes) for r in rows] == [("boxes", 5), ("boxes", 50),
                                                     ("split", 5), ("split", 50)]
    assert all(r.runs == 1 and r.scene_time_s > 0 and r.plan_time_s > 0 for r in rows)
    assert rows[2].plan_time_s == rows[0].plan_time_s  # the same scene: the runs are shared
    assert len(report.runs) == 4 and all(r.configs > 0 for r in report.runs)
    text = format_scaling(rows)
    assert "| boxes | 5 |" in text and "| split | 50 |" in text and "| 1.00 |" in text


def _inside(points: np.ndarray, box, tol: float) -> np.ndarray:
    """(N,) True where a point (N, 3) m is inside ``box`` grown by ``tol`` m, from its
    own centre, size and rpy (the rotation of tests/independent.py)."""
    local = (points - np.asarray(box.center)) @ rpy_matrix(box.rpy)
    return np.all(np.abs(local) <= 0.5 * np.asarray(box.size) + tol, axis=1)


@pytest.mark.parametrize("k", [1, 2, 7, 10, 100])
def test_split_box_tiles_the_box_exactly(k):
    rng = np.random.default_rng(k)
    box = Box("b", center=tuple(rng.uniform(-0.5, 0.5, 3)), size=tuple(rng.uniform(0.02, 0.05, 3)),
              rpy=tuple(rng.uniform(-np.pi, np.pi, 3)))
    pieces = split_box(box, k)
    assert len(pieces) == k and len({p.name for p in pieces}) == k
    # the volumes add up to the box's, every piece lies in the box: the interiors are disjoint
    assert sum(np.prod(p.size) for p in pieces) == pytest.approx(np.prod(box.size), rel=1e-12)
    for p in pieces:
        assert p.rpy == box.rpy
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        world = np.asarray(p.center) + (corners * 0.5 * np.asarray(p.size)) @ rpy_matrix(p.rpy).T
        assert _inside(world, box, 1e-12).all()
    # every point of the box is in a piece, and a random one in exactly one interior
    local = rng.uniform(-0.5, 0.5, (4000, 3)) * np.asarray(box.size)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    local = np.vstack([local, 0.5 * corners * np.asarray(box.size)])
    points = np.asarray(box.center) + local @ rpy_matrix(box.rpy).T
    inside = np.array([_inside(points, p, 1e-12) for p in pieces])
    assert inside.any(axis=0).all()
    strictly = np.array([_inside(points[:4000], p, -1e-9) for p in pieces])
    assert (strictly.sum(axis=0) <= 1).all()


def test_split_box_rejects_a_bad_count():
    box = Box("b", center=(0, 0, 0), size=(0.1, 0.1, 0.1))
    for k in (0, -3, 2.5, True):
        with pytest.raises(InvalidArgument, match="integer >= 1"):
            split_box(box, k)


def test_split_scene_has_the_unsplit_scenes_verdicts(robot, problem):
    """10 boxes cut into 1000 sub-boxes (grouped): the same validity as the 10 boxes at
    every configuration, which is coal's on the original boxes; every segment the split
    scene certifies free is free in coal on the original boxes."""
    boxes = table_boxes(problem, robot, 10, 0.01, np.random.default_rng([0, 1]))
    whole = tuple(problem.obstacles) + boxes
    split = tuple(problem.obstacles) + tuple(p for b in boxes for p in split_box(b, 100))
    s_whole, s_split = Scene(robot, whole, 0.01), Scene(robot, split, 0.01)
    assert len(s_split.checker.model.obstacles.group_box) > 1  # the broad phase is on
    truth = build_truth(robot, whole, 0.01)
    near_truth = build_truth(robot, boxes, 0.0)
    names = {b.name for b in boxes}
    rng = np.random.default_rng(3)
    n_near = n_hit = 0
    qs = []
    for _ in range(400):
        center = problem.start if rng.uniform() < 0.5 else problem.goal
        q = np.clip(center + rng.normal(0.0, 0.4, 6), robot.q_lower, robot.q_upper)
        near = min(d for (a, o), d in near_truth.distances(q).items() if o in names)
        if near > 0.03 and rng.uniform() < 0.8:
            continue
        qs.append(q)
        free = not truth.collides(q)
        assert s_whole.is_valid(q) == free
        assert s_split.is_valid(q) == free
        n_near += near <= 0.03
        n_hit += near <= 0.01
    assert n_near >= 20 and n_hit >= 5  # configurations at and inside the padded boxes
    free_qs = [q for q in qs if not truth.collides(q)]
    n_free = 0
    for qa, qb in zip(free_qs[:-1], free_qs[1:], strict=True):
        if s_split.check_motion(qa, qb):
            n_free += 1
            assert dense_free(truth, qa, qb, 0.002)
    assert n_free >= 5
