"""urrrt.planning.compiled and urrrt.collision.kernels.search: RRT-Connect in numba.

Truths: a pure-Python SplitMix64 (the published algorithm on Python integers) for the
random stream; :mod:`independent` (coal on the URDF meshes, no padding) and the checker's
own certified ``check_motion`` for the paths; the Python reference planner for success
on the same problems.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from independent import build_truth, dense_free

from urrrt.collision.kernels import search as ks
from urrrt.collision.scene import Scene
from urrrt.errors import UrrrtError
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning import compiled
from urrrt.planning.compiled import compiled_rrt_connect
from urrrt.planning.plan import PlannerSettings, PlanStatus, plan, sample_box

BENCH = Path(__file__).resolve().parents[1] / "bench"
MASK = 2**64 - 1


def splitmix64(state: int) -> tuple[int, int]:
    """(new state, output) of SplitMix64 (Steele, Lea, Flood 2014) on Python integers."""
    state = (state + 0x9E3779B97F4A7C15) & MASK
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return state, z ^ (z >> 31)


@pytest.mark.parametrize("seed", [0, 1, 2**63 + 12345, MASK])
def test_random_stream_is_splitmix64(seed):
    rng = np.array([seed], dtype=np.uint64)
    got = ks.random_stream(rng, 200)
    state, want = seed, []
    for _ in range(200):
        state, z = splitmix64(state)
        want.append((z >> 11) / 2.0**53)
    np.testing.assert_array_equal(got, want)
    assert int(rng[0]) == state
    assert np.all((got >= 0.0) & (got < 1.0))


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def problem_scene(robot, name, padding=0.0):
    problem = load_problem(BENCH / name)
    return problem, Scene(robot, problem.obstacles, padding)


@pytest.mark.parametrize("name", ["ur5/wall-004.json", "ur5/window-005.json"])
def test_compiled_path_is_free_under_the_exact_meshes(robot, name):
    problem, scene = problem_scene(robot, name)
    res = plan(scene, problem.start, problem.goal, PlannerSettings(compiled=True), rng=0)
    assert res.success, res.reason
    path = res.path
    np.testing.assert_array_equal(path[0], problem.start)
    np.testing.assert_array_equal(path[-1], problem.goal)
    assert len(path) >= 3  # the straight segment collides
    assert res.n_checks > 0 and res.iterations >= 1
    # every edge is free for the checker's own certified check and for a dense exact check
    assert all(scene.checker.check_motion(a, b) for a, b in zip(path[:-1], path[1:], strict=True))
    truth = build_truth(robot, problem.obstacles)
    assert all(dense_free(truth, a, b, 0.005) for a, b in zip(path[:-1], path[1:], strict=True))
    # the Python reference planner solves the same problem
    ref = plan(scene, problem.start, problem.goal, PlannerSettings(compiled=False), rng=0)
    assert ref.success, ref.reason


def test_compiled_search_replays_from_its_seed(robot):
    problem, scene = problem_scene(robot, "ur5/shelf-003.json")
    a = plan(scene, problem.start, problem.goal, rng=4)
    b = plan(Scene(robot, problem.obstacles), problem.start, problem.goal,
             rng=np.random.default_rng(4))
    c = plan(scene, problem.start, problem.goal, rng=5)
    assert a.success and b.success and c.success
    np.testing.assert_array_equal(a.path, b.path)
    assert a.iterations == b.iterations
    assert a.path.shape != c.path.shape or not np.array_equal(a.path, c.path)


def test_trees_grow_past_their_first_capacity(robot, monkeypatch):
    monkeypatch.setattr(compiled, "FIRST_CAPACITY", 2)
    problem, scene = problem_scene(robot, "ur5/cage-006.json")
    res = compiled_rrt_connect(scene.checker, problem.start, problem.goal[None],
                               step_size=0.5, max_iter=100_000, time_limit_s=10.0,
                               rng=np.random.default_rng(0), local_bias=0.5, local_sigma=1.0)
    assert res.path is not None and sum(res.tree_sizes) > 4
    assert all(scene.checker.check_motion(a, b) for a, b in zip(res.path[:-1], res.path[1:],
                                                                strict=True))


def test_edges_the_bounds_cannot_decide_blocked_still_give_free_paths(robot):
    problem, scene = problem_scene(robot, "ur5/window-005.json")
    res = compiled_rrt_connect(scene.checker, problem.start, problem.goal[None],
                               step_size=2.0, max_iter=100_000, time_limit_s=10.0,
                               rng=np.random.default_rng(1), local_bias=0.5, local_sigma=1.0,
                               use_coal=False)
    assert res.path is not None
    truth = build_truth(robot, problem.obstacles)
    assert all(dense_free(truth, a, b, 0.005) for a, b in zip(res.path[:-1], res.path[1:],
                                                              strict=True))


def test_limits_end_the_compiled_search_with_their_reason(robot):
    problem, scene = problem_scene(robot, "slot/slot-1-000000.json", padding=0.01)
    res = plan(scene, problem.start, problem.goal, PlannerSettings(max_iter=3), rng=0)
    assert res.status is PlanStatus.MAX_ITER and res.iterations == 3
    assert "iteration limit of 3" in res.reason and res.path.shape == (0, 6)
    assert 0.0 < res.best_distance <= np.linalg.norm(problem.goal - problem.start) + 1e-9
    t0 = time.perf_counter()
    res = plan(scene, problem.start, problem.goal,
               PlannerSettings(time_limit_s=0.05, step_size=0.01), rng=0)
    assert time.perf_counter() - t0 < 0.5
    assert res.status is PlanStatus.TIMEOUT and "time limit of 0.05 s" in res.reason
    assert np.isfinite(res.best_distance) and res.best_distance > 0
    res = compiled_rrt_connect(scene.checker, problem.start, problem.goal[None],
                               step_size=0.05, max_iter=100_000, time_limit_s=10.0,
                               rng=np.random.default_rng(0), max_nodes=5)
    assert res.path is None and res.failure == "max_nodes" and max(res.tree_sizes) == 5


def test_bridge_samples_only_shape_the_search_every_edge_stays_certified(robot):
    problem, scene = problem_scene(robot, "ur5/window-005.json")
    res = compiled_rrt_connect(scene.checker, problem.start, problem.goal[None],
                               step_size=2.0, max_iter=100_000, time_limit_s=10.0,
                               rng=np.random.default_rng(2), local_bias=0.5, local_sigma=0.5,
                               bridge_bias=1.0)
    assert res.path is not None
    np.testing.assert_array_equal(res.path[0], problem.start)
    np.testing.assert_array_equal(res.path[-1], problem.goal)
    truth = build_truth(robot, problem.obstacles)
    assert all(dense_free(truth, a, b, 0.005) for a, b in zip(res.path[:-1], res.path[1:],
                                                              strict=True))


def test_progress_reports_the_search_as_it_grows(robot):
    problem, scene = problem_scene(robot, "slot/slot-1-000015.json", padding=0.01)
    seen: list[dict] = []
    one_round = PlannerSettings(time_limit_s=1.0, restart_iterations=0)
    res = plan(scene, problem.start, problem.goal, one_round, rng=0, progress=seen.append)
    assert seen, res.status
    its = [d["iterations"] for d in seen]
    assert its == sorted(its) and len(set(i // 200 for i in its)) == len(its)
    assert its[-1] <= res.iterations and all(d["best_distance"] > 0 for d in seen)
    assert all(1 <= d["tree_sizes"][0] <= res.tree_sizes[0] for d in seen)
    # with restarts the iterations count every round's samples; the trees start again
    seen.clear()
    # (local_bias and dd_radius pinned: with these draws the start tree has grown past
    # the size the new round's reaches by its first report, which shows the restart)
    rounds = PlannerSettings(max_iter=700, restart_iterations=250, time_limit_s=60.0,
                             local_bias=0.5, dd_radius=0.0)
    res = plan(scene, problem.start, problem.goal, rounds, rng=0, progress=seen.append)
    assert res.status is PlanStatus.MAX_ITER and res.iterations == 700  # rounds 250 + 450
    its = [d["iterations"] for d in seen]
    assert its == sorted(its) and its[-1] <= res.iterations and its[-1] > 250 + 200
    # the second round's trees started again from the roots
    assert any(b["tree_sizes"][0] < a["tree_sizes"][0]
               for a, b in zip(seen[:-1], seen[1:], strict=True))


def test_dynamic_domain_rejects_only_samples_beyond_a_blocked_nodes_radius(robot):
    problem, scene = problem_scene(robot, "slot/slot-1-000015.json", padding=0.01)

    def run(dd_radius: float):
        seen: list[dict] = []
        res = compiled_rrt_connect(scene.checker, problem.start, problem.goal[None],
                                   step_size=2.0, max_iter=1000, time_limit_s=60.0,
                                   rng=np.random.default_rng(3), local_bias=0.75,
                                   local_sigma=0.5, dd_radius=dd_radius,
                                   progress=seen.append)
        return res, seen

    off, seen_off = run(0.0)
    # a radius beyond the joint box's diagonal rejects nothing: the same course as off
    huge, seen_huge = run(10.0 * float(np.linalg.norm(robot.q_upper - robot.q_lower)))
    assert (off.iterations, off.tree_sizes) == (huge.iterations, huge.tree_sizes)
    assert off.path is None or np.array_equal(off.path, huge.path)
    assert all(d["dd_rejected"] == 0 for d in seen_off + seen_huge)
    # a small one rejects uniform samples (no edge is checked for them); the edges
    # kept are still the certified ones
    small, seen_small = run(0.3)
    assert seen_small and seen_small[-1]["dd_rejected"] > 0
    if small.path is not None:
        assert all(scene.checker.check_motion(a, b)
                   for a, b in zip(small.path[:-1], small.path[1:], strict=True))
    with pytest.raises(UrrrtError, match="dd_radius"):
        PlannerSettings(dd_radius=-1.0)


def test_sample_margin_boxes_the_uniform_samples_around_the_endpoints(robot):
    problem, scene = problem_scene(robot, "slot/slot-1-000015.json", padding=0.01)
    lo, hi = robot.q_lower, robot.q_upper
    goals = np.array([problem.goal, problem.start + 0.5])
    b_lo, b_hi = sample_box(lo, hi, problem.start, goals, 1.0)
    ends = np.vstack([problem.start, goals])
    # the box holds both ends, reaches exactly 1 rad past them and never leaves the limits
    assert np.all(b_lo <= ends.min(axis=0)) and np.all(ends.max(axis=0) <= b_hi)
    assert np.allclose(b_lo, np.maximum(lo, ends.min(axis=0) - 1.0))
    assert np.allclose(b_hi, np.minimum(hi, ends.max(axis=0) + 1.0))
    assert np.all(lo <= b_lo) and np.all(b_hi <= hi)
    # a margin of 4 pi covers the +-2 pi limits from any end: the search of margin 0
    off = plan(scene, problem.start, problem.goal, PlannerSettings(
        time_limit_s=60.0, max_iter=1500, sample_margin=0.0), rng=2)
    full = plan(scene, problem.start, problem.goal, PlannerSettings(
        time_limit_s=60.0, max_iter=1500, sample_margin=4 * np.pi), rng=2)
    assert (off.iterations, off.tree_sizes, off.n_checks) == (full.iterations,
                                                              full.tree_sizes, full.n_checks)
    # a narrow box changes the course, not the certificate of the edges kept
    boxed = plan(scene, problem.start, problem.goal, PlannerSettings(
        time_limit_s=60.0, max_iter=1500, sample_margin=0.3), rng=2)
    assert (boxed.iterations, boxed.tree_sizes) != (off.iterations, off.tree_sizes)
    if boxed.success:
        assert np.array_equal(boxed.path[0], problem.start)
        assert np.array_equal(boxed.path[-1], problem.goal)
        assert all(scene.checker.check_motion(a, b)
                   for a, b in zip(boxed.path[:-1], boxed.path[1:], strict=True))
    with pytest.raises(UrrrtError, match="sample_margin"):
        PlannerSettings(sample_margin=-1.0)
