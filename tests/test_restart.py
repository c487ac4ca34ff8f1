"""urrrt.planning.restart: rounds of doubling sample budgets, on a fake planner, the 2-D
maze and a narrow slot problem.

Truths: the budgets are exact arithmetic (first round, doubling, the rest of
``max_iter``); the maze's segments are checked by exact clipping
(:func:`test_planners.make_check`); the slot path by :mod:`independent` (coal on the
URDF meshes, no padding) at 0.005 rad.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from independent import build_truth, dense_free
from test_planners import GOAL, MAZE, START, make_check, run

from urrrt.collision.scene import Scene
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning.plan import PlannerSettings, plan
from urrrt.planning.restart import RESTART_GROWTH, with_restarts
from urrrt.planning.rrt_connect import rrt_connect
from urrrt.planning.tree import TreeResult

SLOT = Path(__file__).resolve().parents[1] / "bench" / "slot"


def fake(solve_in_round: int | None, seen: list):
    """A planner that uses its whole budget (records it) and succeeds in one round."""
    def one_round(max_iter, time_limit_s, progress):
        seen.append(max_iter)
        if progress is not None:
            progress({"iterations": max_iter, "tree_sizes": (1, 1), "best_distance": 1.0})
        if len(seen) == solve_in_round:
            return TreeResult(np.zeros((2, 2)), 3, (2, 2), 0.0, "")
        return TreeResult(None, max_iter, (5, 5), 10.0 / len(seen), "max_iter")
    return one_round


def test_rounds_double_until_a_path_and_count_every_sample():
    seen: list[int] = []
    got: list[dict] = []
    res = with_restarts(fake(4, seen), max_iter=10**6, time_limit_s=10.0, first_round=100,
                        progress=got.append)
    assert seen == [100, 200, 400, 800] and RESTART_GROWTH == 2.0
    assert res.path is not None and res.iterations == 100 + 200 + 400 + 3
    assert res.best_distance == 0.0 and res.failure == ""
    assert [d["iterations"] for d in got] == [100, 300, 700, 1500]


def test_the_last_round_takes_what_is_left_of_max_iter():
    seen: list[int] = []
    res = with_restarts(fake(None, seen), max_iter=1000, time_limit_s=10.0, first_round=300)
    assert seen == [300, 600, 100]
    assert res.path is None and res.failure == "max_iter" and res.iterations == 1000
    assert res.best_distance == pytest.approx(10.0 / 3)  # the smallest gap of any round
    seen.clear()
    with_restarts(fake(None, seen), max_iter=1000, time_limit_s=10.0, first_round=0)
    assert seen == [1000]


def test_a_timeout_ends_the_rounds():
    def one_round(max_iter, time_limit_s, progress):
        return TreeResult(None, 7, (3, 1), 2.0, "timeout")

    res = with_restarts(one_round, max_iter=10**6, time_limit_s=1.0, first_round=10)
    assert res.failure == "timeout" and res.iterations == 7


@pytest.mark.parametrize("seed", [0, 1])
def test_restarted_rrt_connect_solves_the_maze_with_free_edges_and_replays(seed):
    def one_round(max_iter, time_limit_s, progress):
        return run(rrt_connect, seed=seed, max_iter=max_iter, time_limit_s=time_limit_s,
                   rng=rng, progress=progress)

    rng = np.random.default_rng(seed)
    res = with_restarts(one_round, max_iter=20_000, time_limit_s=10.0, first_round=2)
    assert res.path is not None and res.iterations > 2  # the maze takes more than 2 samples
    np.testing.assert_array_equal(res.path[0], START)
    np.testing.assert_array_equal(res.path[-1], GOAL)
    check = make_check(MAZE)
    assert all(check(a, b) for a, b in zip(res.path[:-1], res.path[1:], strict=True))
    rng = np.random.default_rng(seed)
    again = with_restarts(one_round, max_iter=20_000, time_limit_s=10.0, first_round=2)
    np.testing.assert_array_equal(res.path, again.path)
    assert res.iterations == again.iterations


@pytest.fixture(scope="module")
def slot():
    robot = Robot.load("ur5")
    problem = load_problem(SLOT / "slot-1-000014.json")
    return robot, problem, Scene(robot, problem.obstacles, 0.01)


def test_restarted_search_through_a_slot_is_free_in_the_limits_and_replays(slot):
    robot, problem, scene = slot
    settings = PlannerSettings(restart_iterations=20)
    res = plan(scene, problem.start, problem.goal, settings, rng=3)
    assert res.success, res.reason
    assert res.iterations > 20  # a restart happened: the slot takes more than 20 samples
    path = res.path
    np.testing.assert_array_equal(path[0], problem.start)
    np.testing.assert_array_equal(path[-1], problem.goal)
    assert np.all(path >= robot.q_lower) and np.all(path <= robot.q_upper)
    truth = build_truth(robot, problem.obstacles)
    assert all(dense_free(truth, a, b, 0.005) for a, b in zip(path[:-1], path[1:], strict=True))
    again = plan(scene, problem.start, problem.goal, settings, rng=3)
    np.testing.assert_array_equal(path, again.path)
    assert again.iterations == res.iterations
