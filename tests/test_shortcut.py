"""urrrt.planning.shortcut: pruning and random shortcutting never break or lengthen a path.

Truth: exact segment/rectangle intersection on the 2-D maze of test_planners, and
:mod:`independent` (coal on the URDF meshes, unpadded) for UR5 paths.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from independent import build_truth, dense_free
from test_planners import GOAL, MAZE, START, make_check, run

from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning.plan import plan, rrt_connect
from urrrt.planning.shortcut import (
    MAX_SMOOTH_WAYPOINTS,
    PRUNE_SCAN,
    ShortcutSettings,
    prune,
    random_shortcut,
    shortcut,
    smooth,
)
from urrrt.transforms import path_length

BENCH = Path(__file__).resolve().parents[1] / "bench" / "ur5"


def edges(path):
    return zip(path[:-1], path[1:], strict=True)


def test_path_length_is_sum_of_euclidean_steps():
    path = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 10.0]])
    assert path_length(path) == pytest.approx(5.0 + 0.0 + 6.0)
    assert path_length(path[:1]) == 0.0 and path_length(np.zeros((0, 2))) == 0.0


# ------------------------------------------------------------------- 2-D maze
def test_prune_drops_collinear_waypoints_but_keeps_corners():
    check = make_check(MAZE)
    corner = np.array([1.0, 9.0])  # up the left corridor, then right over the first wall
    leg1 = np.linspace(START, corner, 6)
    leg2 = np.linspace(corner, [4.0, 9.0], 3)  # (2.5, 9) is hidden from START by the wall
    path = np.vstack([leg1, leg2[1:]])
    assert all(check(a, b) for a, b in edges(path))
    out, checks = prune(path, check)
    np.testing.assert_array_equal(out, [START, corner, [4.0, 9.0]])
    assert checks >= 1
    free = np.linspace([1.0, 1.0], [1.5, 7.0], 9)  # a straight free line
    np.testing.assert_array_equal(prune(free, check)[0], free[[0, -1]])


@pytest.mark.parametrize("seed", range(8))
def test_prune_on_maze_jumps_to_a_visible_waypoint_whose_successor_is_hidden(seed):
    """Each kept waypoint i jumps to an input waypoint j with i -> j free (exact maze
    check) and i -> j + 1 blocked (or j last), never nearer than a linear scan's stop;
    within the scan of the farthest PRUNE_SCAN waypoints, j is the farthest visible one."""
    check = make_check(MAZE)
    path = run(rrt_connect, seed=seed).path
    out, checks = prune(path, check)
    idx = [int(np.flatnonzero((path == q).all(axis=1))[0]) for q in out]
    assert idx[0] == 0 and idx[-1] == len(path) - 1 and idx == sorted(set(idx))
    for i, j in zip(idx[:-1], idx[1:], strict=True):
        assert check(path[i], path[j])
        assert j == len(path) - 1 or not check(path[i], path[j + 1])
        first_blocked = next((k for k in range(i + 2, len(path))
                              if not check(path[i], path[k])), len(path))
        assert j >= first_blocked - 1
        if len(path) - 1 - j < PRUNE_SCAN:
            assert not any(check(path[i], path[k]) for k in range(j + 1, len(path)))
    assert path_length(out) <= path_length(path) + 1e-12
    # the scan of the PRUNE_SCAN farthest waypoints, then the bisection, per jump
    assert checks <= (len(out) - 1) * (PRUNE_SCAN + int(np.log2(len(path))) + 2)


@pytest.mark.parametrize("seed", range(8))
def test_random_shortcut_on_maze_keeps_path_free_and_not_longer(seed):
    check = make_check(MAZE)
    path = run(rrt_connect, seed=seed).path
    out, _ = random_shortcut(path, check, np.random.default_rng(seed), iterations=80)
    np.testing.assert_array_equal(out[0], START)
    np.testing.assert_array_equal(out[-1], GOAL)
    assert all(check(a, b) for a, b in edges(out))
    assert path_length(out) <= path_length(path) + 1e-12
    again, _ = random_shortcut(path, check, np.random.default_rng(seed), iterations=80)
    np.testing.assert_array_equal(out, again)


# ------------------------------------------------------------------------ UR5
@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


@pytest.mark.parametrize("name, padding", [("table-003", 0.0), ("window-002", 0.0),
                                           ("cage-004", 0.01)])
def test_shortcut_ur5_paths_stay_valid_shorter_and_reproducible(robot, name, padding):
    problem = load_problem(BENCH / f"{name}.json")
    scene = Scene(robot, problem.obstacles, padding)
    res = plan(scene, problem.start, problem.goal, rng=0)
    assert res.success, res.reason
    path = res.path
    out = shortcut(scene, path, rng=3)
    assert out.length_before == pytest.approx(path_length(path))
    assert out.length_after == pytest.approx(path_length(out.path))
    assert out.length_after <= out.length_before + 1e-12
    np.testing.assert_array_equal(out.path[0], problem.start)
    np.testing.assert_array_equal(out.path[-1], problem.goal)
    truth = build_truth(robot, problem.obstacles, padding)
    assert all(dense_free(truth, a, b, 0.005) for a, b in edges(out.path))
    assert scene.with_padding(0.0).dense_check(out.path, step=0.005).ok
    assert out.time_s >= 0.0 and out.segments_checked >= 1
    again = shortcut(scene, path, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(out.path, again.path)


def test_prune_collinear_ur5_path_in_free_space(robot):
    scene = Scene(robot, (Box("far", (2.5, 0.0, 0.5), (0.2, 0.2, 0.2)),))
    q_a = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    q_b = q_a + np.array([1.0, 0.2, -0.3, 0.0, 0.5, -1.0])
    path = np.linspace(q_a, q_b, 7)
    out, _ = prune(path, scene.check_motion)
    np.testing.assert_array_equal(out, [q_a, q_b])
    res = shortcut(scene, path, rng=0)
    np.testing.assert_array_equal(res.path, [q_a, q_b])
    assert res.length_after == pytest.approx(res.length_before)


def test_short_paths_and_disabled_passes_return_input(robot):
    scene = Scene(robot, ())
    q = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    two = np.array([q, q + 0.1])
    res = shortcut(scene, two, rng=0)
    np.testing.assert_array_equal(res.path, two)
    assert res.segments_checked == 0
    three = np.array([q, q + [0.1, 0, 0, 0, 0, 0], q + [0.1, 0.1, 0, 0, 0, 0]])
    res = shortcut(scene, three, rng=0, settings=ShortcutSettings(prune=False, iterations=0))
    np.testing.assert_array_equal(res.path, three)


@pytest.mark.parametrize("seed", [0, 1])
def test_smooth_cuts_corners_on_the_maze_keeping_the_path_free(seed):
    from urrrt.planning.shortcut import smooth

    check = make_check(MAZE)
    path = run(rrt_connect, seed=seed).path
    out, checks = smooth(path, check, passes=3)
    np.testing.assert_array_equal(out[0], START)
    np.testing.assert_array_equal(out[-1], GOAL)
    assert all(check(a, b) for a, b in edges(out))
    assert path_length(out) <= path_length(path) + 1e-12
    assert checks >= 1


def test_smooth_cuts_a_free_corner_exactly():
    from urrrt.planning.shortcut import smooth

    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    out, _ = smooth(path, lambda a, b: True, passes=1)
    np.testing.assert_allclose(out, [[0, 0], [0.75, 0], [1, 0.25], [1, 1]])
    blocked, _ = smooth(path, lambda a, b: False, passes=1)
    np.testing.assert_array_equal(blocked, path)


def test_shortcut_with_smoothing_on_the_ur5_stays_valid(robot):
    problem = load_problem(BENCH / "shelf-004.json")
    scene = Scene(robot, problem.obstacles)
    res = plan(scene, problem.start, problem.goal, rng=0)
    plain = shortcut(scene, res.path, rng=1)
    smoothed = shortcut(scene, res.path, rng=1, settings=ShortcutSettings(smooth_passes=2))
    assert smoothed.length_after <= plain.length_after + 1e-12
    np.testing.assert_array_equal(smoothed.path[-1], problem.goal)
    truth = build_truth(robot, problem.obstacles, 0.0)
    assert all(dense_free(truth, a, b, 0.005) for a, b in edges(smoothed.path))


# ----------------------------------------------------------------- work bounds
class _SlowFreeScene:
    """A scene whose segments up to ``reach`` long are free (longer ones blocked), each
    check taking ``delay_s``."""

    def __init__(self, delay_s: float, reach: float = np.inf) -> None:
        self.delay_s = delay_s
        self.reach = reach
        self.calls = 0

    def check_motion(self, a, b) -> bool:
        self.calls += 1
        time.sleep(self.delay_s)
        return bool(np.linalg.norm(np.subtract(b, a)) <= self.reach)


def test_time_limit_covers_pruning_and_keeps_a_valid_path():
    """Pruning 3000 collinear waypoints, free only 0.1 long, takes ~43 jumps of ~12
    checks at 5 ms a check, ~2.5 s; the shortcut time limit stops it, and what was not
    pruned is kept as it was."""
    path = np.linspace([0.0, 0.0], [3.0, 3.0], 3000)
    scene = _SlowFreeScene(0.005, reach=0.1)
    t0 = time.perf_counter()
    res = shortcut(scene, path, rng=0, settings=ShortcutSettings(time_limit_s=0.3))
    assert time.perf_counter() - t0 < 1.5
    out = res.path
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])
    # every kept waypoint is an input waypoint, in order: the path is the same line
    idx = [int(np.argmin(np.linalg.norm(path - q, axis=1))) for q in out]
    assert idx == sorted(idx) and all(np.allclose(path[i], q) for i, q in zip(idx, out,
                                                                              strict=True))
    assert res.length_after <= res.length_before + 1e-9
    assert 1 < len(out) < len(path)  # some pruning was done, not all of it
    assert all(np.linalg.norm(b - a) <= scene.reach for a, b in edges(out))


def test_prune_and_smooth_stop_at_their_time_limit():
    path = np.linspace([0.0, 0.0], [3.0, 3.0], 2000)
    scene = _SlowFreeScene(0.002)
    t0 = time.perf_counter()
    out, checks = prune(path, scene.check_motion, time_limit_s=0.2)
    assert time.perf_counter() - t0 < 1.0 and checks == scene.calls < 2000
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])
    zigzag = np.array([[x, x % 2] for x in range(400)], dtype=float)
    t0 = time.perf_counter()
    out, _ = smooth(zigzag, scene.check_motion, passes=3, time_limit_s=0.2)
    assert time.perf_counter() - t0 < 1.0
    np.testing.assert_array_equal(out[[0, -1]], zigzag[[0, -1]])
    assert path_length(out) <= path_length(zigzag)


def test_smoothing_stops_before_the_waypoint_cap():
    """Each pass doubles the corners of a zigzag: 20 passes would make ~4 million
    waypoints.  Smoothing stops before a pass could exceed MAX_SMOOTH_WAYPOINTS."""
    zigzag = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
    free = make_check(np.zeros((0, 4)))
    out, _ = smooth(zigzag, free, passes=20)
    assert MAX_SMOOTH_WAYPOINTS // 2 < len(out) <= MAX_SMOOTH_WAYPOINTS
    np.testing.assert_array_equal(out[[0, -1]], zigzag[[0, -1]])
    assert path_length(out) < path_length(zigzag)
    assert all(free(a, b) for a, b in edges(out))


def test_random_shortcut_checks_only_candidates_that_save_the_margin():
    """On a path with one shallow corner (a straight cut saves under 1 % of any stretch
    across it), min_saving 0.05 leaves nothing worth a check; 0 checks and cuts."""
    path = np.array([[0.0, 0.0], [1.0, 0.05], [2.0, 0.0]])
    calls = []

    def free(a, b):
        calls.append(1)
        return True

    out, checks = random_shortcut(path, free, np.random.default_rng(0), 50, min_saving=0.05)
    assert checks == len(calls) == 0
    np.testing.assert_array_equal(out, path)
    out, checks = random_shortcut(path, free, np.random.default_rng(0), 50)
    assert checks == len(calls) > 0 and path_length(out) < path_length(path)
