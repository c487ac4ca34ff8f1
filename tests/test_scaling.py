"""The obstacle-count scaling of the benchmark: the added boxes and the table."""

from __future__ import annotations

import numpy as np
import pytest
from independent import build_truth

from urrrt.bench.runner import BenchSettings
from urrrt.bench.scaling import (
    END_CLEARANCE,
    TABLE_HALF,
    TABLE_TOP,
    format_scaling,
    run_scaling,
    table_boxes,
)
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
    rows = run_scaling([problem], robot, settings, counts=(5, 50))
    assert [r.n_boxes for r in rows] == [5, 50]
    assert all(r.runs == 1 and r.scene_time_s > 0 and r.plan_time_s > 0 for r in rows)
    text = format_scaling(rows)
    assert "| 5 |" in text and "| 50 |" in text and "| 1.00 |" in text
