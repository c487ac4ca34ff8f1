"""Retiming: limits, collision-freedom of the retimed curve, optimality, verification.

Independent truths used here: the limits of the Robot (URDF / UR data sheet),
finite differences computed in this file, scipy's CubicSpline (the curve a naive
retimer would use), coal on the URDF meshes (Scene), and a toppra solve set up
here on a much finer grid.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint
from scipy.interpolate import CubicSpline

from urrrt.collision.scene import Scene, iter_dense
from urrrt.collision.shapes import Box
from urrrt.errors import RetimeError, SettingsError
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning.plan import plan
from urrrt.planning.shortcut import shortcut
from urrrt.timing.curves import BlendedPath, blend_radius, sample_curve
from urrrt.timing.retime import (
    MAX_SAMPLES,
    MIN_SCALE,
    RetimeSettings,
    remove_duplicates,
    retime,
    solve_toppra,
    verify_trajectory,
)

BENCH = Path(__file__).resolve().parent.parent / "bench" / "ur5"
#: One problem per family whose planning is fast (window problems take seconds).
BENCH_NAMES = ("cage-001", "clutter-000", "shelf-001", "table-000", "wall-001", "window-000")

# An L-shaped path: pan by -1.2 rad, then lift the arm by 0.9 rad.  The box stands
# on the outer side of the lifting motion, 2 cm from the arm; a cubic spline through
# the three waypoints overshoots the corner in pan by ~0.1 rad and hits it.
CORNER = np.array([0.0, -1.2, 1.2, -1.57, -1.57, 0.0])
L_PATH = np.array(
    [CORNER + [-1.2, 0, 0, 0, 0, 0], CORNER, CORNER + [0, -0.9, 0, 0, 0, 0]], dtype=float
)
L_BOX = Box("pillar", (0.4693, 0.1997, 0.6041), (0.06, 0.06, 0.06))


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def corner_scene(robot) -> Scene:
    return Scene(robot, [L_BOX])


@pytest.fixture(scope="module")
def bench_cases(robot):
    """(name, scene, shortcut path) for one fast problem per family, planned with plan()."""
    cases = []
    for name in BENCH_NAMES:
        problem = load_problem(BENCH / f"{name}.json")
        scene = Scene(robot, problem.obstacles)
        result = plan(scene, problem.start, problem.goal, rng=0)
        assert result.success, f"{name}: {result.reason}"
        path = shortcut(scene, result.path, rng=0).path
        cases.append((name, scene, path))
    return cases


def fd_velocity(traj) -> np.ndarray:
    return np.diff(traj.q, axis=0) * traj.rate_hz


def fd_acceleration(traj) -> np.ndarray:
    return (traj.q[2:] - 2 * traj.q[1:-1] + traj.q[:-2]) * traj.rate_hz**2


def assert_within_limits(traj, robot, v_scale=1.0, a_scale=1.0):
    v = robot.v_max * v_scale * (1 + 1e-6)
    a = robot.a_max * a_scale * (1 + 1e-6)
    assert np.all(np.abs(traj.qd) <= v)
    assert np.all(np.abs(traj.qdd) <= a)
    assert np.all(np.abs(fd_velocity(traj)) <= v + 1e-9)
    assert np.all(np.abs(fd_acceleration(traj)) <= a + 1e-6)
    assert np.all(traj.q >= robot.q_lower) and np.all(traj.q <= robot.q_upper)


def distance_to_polyline(q: np.ndarray, path: np.ndarray) -> float:
    """Joint-space distance (rad) from q to the polyline through path."""
    best = np.inf
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = b - a
        u = np.clip((q - a) @ d / (d @ d), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(q - (a + u * d))))
    return best


def toppra_optimum(curve, robot, v_scale=1.0, a_scale=1.0, n=10000) -> float:
    """Duration of a toppra solve on a fine uniform grid at the exact limits, s."""
    s_end = float(curve.path_interval[1])
    grid = np.linspace(0.0, s_end, n)
    if hasattr(curve, "s_breaks"):
        grid = np.unique(np.concatenate([grid, curve.s_breaks]))
    constraints = [
        toppra.constraint.JointVelocityConstraint(robot.v_max * v_scale),
        toppra.constraint.JointAccelerationConstraint(robot.a_max * a_scale),
    ]
    algo = toppra.algorithm.TOPPRA(constraints, curve, gridpoints=grid, solver_wrapper="seidel")
    algo.compute_parameterization(0.0, 0.0)
    sd = algo.problem_data.sd_vec
    ds = np.diff(grid)
    return float(np.sum(2 * ds / (sd[1:] + sd[:-1])))


# ------------------------------------------------------------- blended curve
def test_blended_path_properties():
    """Random polylines: C^1, unit speed, exact ends, blends near corners, on the segments."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        n = int(rng.integers(3, 8))
        waypoints = rng.uniform(-2.0, 2.0, size=(n, 6))
        deviation = float(rng.uniform(0.01, 0.2))
        radii = np.array(
            [blend_radius(*waypoints[i - 1 : i + 2], deviation) for i in range(1, n - 1)]
        )
        curve = BlendedPath(waypoints, radii)
        s = np.linspace(*curve.path_interval, 40001)
        q, dq = curve(s), curve(s, 1)
        assert np.array_equal(q[0], waypoints[0]) and np.array_equal(q[-1], waypoints[-1])
        np.testing.assert_allclose(np.linalg.norm(dq, axis=1), 1.0, atol=1e-12)
        h = s[1] - s[0]
        # Central differences match the derivative everywhere: no kinks (C^1).  With
        # |q''| <= 1 / R_min, the difference is off by at most h / (2 R_min).
        fd = (q[2:] - q[:-2]) / (2 * h)
        r_min = radii[radii > 0].min()
        assert np.max(np.abs(fd - dq[1:-1])) <= h / (2 * r_min) + 1e-9
        for i, (s0, s1) in curve.corner_spans.items():
            arc = curve(np.linspace(s0, s1, 101))
            # The closest arc point to the corner is the midpoint, at the deviation bound.
            closest = np.linalg.norm(arc - waypoints[i], axis=1)
            assert np.argmin(closest) == 50 and closest[50] <= deviation * (1 + 1e-9)
            assert max(distance_to_polyline(a, waypoints) for a in arc[::10]) <= deviation + 1e-9
        # Outside the arcs the curve is on the polyline.
        inside = np.zeros(len(s), bool)
        for s0, s1 in curve.corner_spans.values():
            inside |= (s >= s0) & (s <= s1)
        for qk in q[~inside][::500]:
            assert distance_to_polyline(qk, waypoints) < 1e-9


# --------------------------------------------------------------- regression case
def test_corner_case_polyline_is_free_but_cubic_spline_collides(corner_scene):
    free = corner_scene.with_padding(0.0)
    assert free.dense_check(L_PATH, step=0.005).ok
    clearance = min(
        free.clearance(q, obstacles_only=True).distance
        for q in np.vstack(list(iter_dense(L_PATH, 0.05)))
    )
    assert clearance > 0.015  # m
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(L_PATH, axis=0), axis=1))])
    spline = CubicSpline(s, L_PATH)
    samples = spline(np.linspace(0.0, s[-1], 2000))
    check = free.dense_check(samples, step=0.005)
    assert not check.ok
    assert "pillar" in check.reason


@pytest.mark.parametrize("method", ["auto", "linear-blend", "spline"])
def test_retimed_corner_case_is_collision_free(robot, corner_scene, method):
    traj = retime(robot, L_PATH, corner_scene, RetimeSettings(method=method))
    free = corner_scene.with_padding(0.0)
    assert all(free.is_valid(q) for q in traj.q)
    # The continuous curve between samples too: toppra's q(t) is the curve itself.
    t_fine = np.linspace(0.0, traj.duration_s, 4000)
    assert free.dense_check(np.array([np.interp(t_fine, traj.t, c) for c in traj.q.T]).T).ok
    for piece in traj.pieces:
        s = np.linspace(*piece.path_interval, 3000)
        assert free.dense_check(piece(s), step=0.005).ok
    assert_within_limits(traj, robot)
    assert traj.method == ("linear-blend" if method == "auto" else method)


def test_linear_blend_stays_near_the_checked_polyline(robot, corner_scene):
    traj = retime(robot, L_PATH, corner_scene, RetimeSettings(blend_deviation=0.05))
    dist = [distance_to_polyline(q, L_PATH) for q in traj.q]
    assert max(dist) <= 0.05 + 1e-9
    assert max(dist) > 1e-3  # it does blend (does not stop at the corner)
    assert len(traj.pieces) == 1


# ------------------------------------------------------------- bench problems
def test_bench_trajectories_within_limits_and_collision_free(robot, bench_cases):
    for name, scene, path in bench_cases:
        traj = retime(robot, path, scene)
        assert_within_limits(traj, robot)
        free = scene.with_padding(0.0)
        assert all(free.is_valid(q) for q in traj.q), name
        for piece in traj.pieces:
            q = piece(np.linspace(*piece.path_interval, 2000))
            assert free.dense_check(q, step=0.005).ok, name
        np.testing.assert_allclose(traj.q[0], path[0], atol=1e-6, rtol=0)
        np.testing.assert_allclose(traj.q[-1], path[-1], atol=1e-6, rtol=0)


def test_bench_duration_close_to_toppra_optimum(robot, bench_cases):
    splines = 0
    for name, scene, path in bench_cases[:3]:
        for method in ("linear-blend", "spline"):
            full = RetimeSettings(velocity_scale=1.0, acceleration_scale=1.0, method=method)
            if method == "spline":
                # The spline leaves the certified segments; where its curve cannot be proven
                # free with the verifier's 1 mm chord margin it is refused, never returned.
                try:
                    traj = retime(robot, path, scene, full)
                except RetimeError as exc:
                    assert "use method='linear-blend'" in str(exc), (name, str(exc))
                    continue
                splines += 1
            else:
                traj = retime(robot, path, scene, full)
            optimum = sum(toppra_optimum(p, robot) for p in traj.pieces)
            # Rounding each piece up to whole 8 ms periods adds at most one period each.
            slack = len(traj.pieces) / traj.rate_hz
            assert traj.duration_s <= 1.02 * optimum + slack, (name, method)
            assert traj.duration_s >= 0.99 * optimum, (name, method)
    assert splines >= 1  # the spline branch is exercised, not only its refusal


def test_scaled_limits_rate_and_slower(robot, bench_cases):
    name, scene, path = bench_cases[3]
    fast = retime(robot, path, scene)
    slow = retime(robot, path, scene,
                  RetimeSettings(velocity_scale=0.25, acceleration_scale=0.5, rate_hz=500.0))
    assert_within_limits(slow, robot, 0.25, 0.5)
    np.testing.assert_allclose(np.diff(slow.t), 0.002, atol=1e-12)
    assert slow.duration_s > fast.duration_s
    assert np.max(np.abs(slow.qd)) > 0.9 * 0.25 * np.max(robot.v_max)  # uses the scaled limit


# ---------------------------------------------------------------- edge cases
def test_near_duplicate_waypoints_are_removed(robot, corner_scene):
    noisy = np.vstack(
        [L_PATH[0], L_PATH[0] + 1e-9, L_PATH[1], L_PATH[1], L_PATH[2] - 1e-8, L_PATH[2]]
    )
    kept = remove_duplicates(noisy)
    assert len(kept) == 3
    assert np.array_equal(kept[-1], L_PATH[2])
    traj = retime(robot, noisy, corner_scene)
    np.testing.assert_allclose(traj.q[-1], L_PATH[2], atol=1e-6, rtol=0)


def test_reversal_stops_and_splits_into_pieces(robot):
    scene = Scene(robot, [])
    q0 = np.array([0.0, -1.5, 1.0, -1.0, -1.5, 0.0])
    path = np.array([q0, q0 + [0.6, 0, 0, 0, 0, 0], q0 + [0.2, 0, 0, 0, 0, 0]])
    traj = retime(robot, path, scene)
    assert len(traj.pieces) == 2
    assert np.max(traj.q[:, 0] - q0[0]) == pytest.approx(0.6, abs=1e-9)  # reaches the corner
    assert_within_limits(traj, robot)


def test_single_configuration(robot):
    q = np.array([0.0, -1.5, 1.0, -1.0, -1.5, 0.0])
    traj = retime(robot, np.array([q, q]), Scene(robot, []))
    assert traj.duration_s == 0.0 and traj.q.shape == (1, 6)


def spline_collision(scene) -> np.ndarray:
    """A configuration where the cubic spline through L_PATH hits the pillar, rad."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(L_PATH, axis=0), axis=1))])
    check = scene.dense_check(CubicSpline(s, L_PATH)(np.linspace(0.0, s[-1], 2000)))
    assert not check.ok
    return check.q


def test_colliding_input_path_is_refused(robot, corner_scene):
    through = np.array([L_PATH[0], spline_collision(corner_scene), L_PATH[2]])
    with pytest.raises(RetimeError, match="not collision-free"):
        retime(robot, through, corner_scene)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"method": "cubic"}, "method"),
        ({"velocity_scale": 0.0}, "velocity_scale"),
        ({"acceleration_scale": 1.5}, "acceleration_scale"),
        ({"rate_hz": 0.0}, "rate_hz"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(SettingsError, match=match):
        RetimeSettings(**kwargs)


def test_path_outside_joint_limits_is_refused(robot):
    bad = L_PATH.copy()
    bad[1, 2] = 3.3  # elbow limit is pi
    with pytest.raises(RetimeError, match="joint limits"):
        retime(robot, bad, None)


# --------------------------------------------------------------- verification
@pytest.fixture(scope="module")
def corner_traj(robot, corner_scene):
    return retime(robot, L_PATH, corner_scene)


def test_verify_accepts_the_result(robot, corner_scene, corner_traj):
    verify_trajectory(corner_traj, robot, corner_scene)


def test_verify_rejects_too_fast_samples(robot, corner_traj):
    fast = dataclasses.replace(
        corner_traj, rate_hz=corner_traj.rate_hz * 1.5, t=corner_traj.t / 1.5
    )
    with pytest.raises(RetimeError, match="finite difference|velocity mismatch"):
        verify_trajectory(fast, robot, None)


def test_verify_rejects_inflated_derivatives(robot, corner_traj):
    with pytest.raises(RetimeError, match="velocity"):
        verify_trajectory(dataclasses.replace(corner_traj, qd=corner_traj.qd * 1.3), robot, None)
    with pytest.raises(RetimeError, match="acceleration"):
        verify_trajectory(dataclasses.replace(corner_traj, qdd=corner_traj.qdd * 1.01), robot, None)


def test_verify_rejects_a_sample_in_collision(robot, corner_scene, corner_traj):
    q = corner_traj.q.copy()
    bad = spline_collision(corner_scene)
    k = len(q) // 2
    q[k] = bad
    tampered = dataclasses.replace(corner_traj, q=q)
    with pytest.raises(RetimeError):
        verify_trajectory(tampered, robot, corner_scene)
    # Collision alone (the finite differences skipped): use a path/time-consistent copy.
    with pytest.raises(RetimeError, match="collides"):
        verify_trajectory(
            dataclasses.replace(
                corner_traj,
                q=np.full_like(q, 0) + bad,
                qd=np.zeros_like(q),
                qdd=np.zeros_like(q),
                path=np.array([bad, bad]),
            ),
            robot,
            corner_scene,
        )


def test_verify_rejects_missed_goal(robot, corner_traj):
    path = corner_traj.path.copy()
    path[-1, 0] += 1e-5
    with pytest.raises(RetimeError, match="goal"):
        verify_trajectory(dataclasses.replace(corner_traj, path=path), robot, None)


def test_blend_that_grazes_between_dense_states_is_not_certified():
    """Regression (bench cage-006, seed 0): the first blend passes a dense curve check at
    0.005 rad, but a 125 Hz sample between two checked states penetrates panel0a by
    ~7 um.  The certified curve check must refuse that blend, and retime() must narrow
    it until the curve and every sample are free (dense exact truth at 0.001 rad)."""
    import json
    from pathlib import Path

    from urrrt.io.problems import load_problem
    from urrrt.timing.certify import ChordChecker, certify_curve

    robot = Robot.load("ur5")
    problem = load_problem(Path(__file__).parents[1] / "bench" / "ur5" / "cage-006.json")
    scene = Scene(robot, problem.obstacles)
    data = Path(__file__).parent / "data" / "cage-006-blend-graze.json"
    path = np.array(json.loads(data.read_text())["path"])
    free = scene.with_padding(0.0)
    assert free.dense_check(path, 0.001).ok
    wp = remove_duplicates(path)
    radii = np.array([blend_radius(wp[i - 1], wp[i], wp[i + 1], 0.05)
                      for i in range(1, len(wp) - 1)])
    blended = BlendedPath(wp, radii)
    s, q = sample_curve(blended, 0.001)
    assert not free.dense_check(q, 0.001).ok  # the graze is real
    assert certify_curve(ChordChecker(free), blended) is not None
    traj = retime(robot, path, scene)
    assert all(free.is_valid(q) for q in traj.q)
    for piece in traj.pieces:
        assert free.dense_check(sample_curve(piece, 0.001)[1], 0.001).ok


# ------------------------------------------------------------------ work bounds
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"velocity_scale": 1e-6}, r"velocity_scale = 1e-06: is out of range; valid: \[0.01, 1\]"),
        ({"velocity_scale": 0.001}, r"velocity_scale = 0.001: .*\[0.01, 1\]"),
        ({"acceleration_scale": 1e-6}, r"acceleration_scale = 1e-06: .*\[0.01, 1\]"),
        ({"rate_hz": 1000.0}, r"rate_hz = 1000.0: .*\[10, 500\] \(Hz\)"),
        ({"rate_hz": 5.0}, r"rate_hz = 5.0: .*\[10, 500\] \(Hz\)"),
        ({"time_limit_s": 0.0}, r"time_limit_s = 0.0: .*\(0, 3600\] \(s\)"),
    ],
)
def test_ranges_that_bound_the_work(kwargs, match):
    with pytest.raises(SettingsError, match=match):
        RetimeSettings(**kwargs)


def test_lowest_scale_derivation_fits_the_sample_cap():
    """MIN_SCALE's docstring: the slowest joint of a built-in arm turning through its
    whole range at the lowest scales fits MAX_SAMPLES at the default rate."""
    arms = [Robot.load(n) for n in ("ur3", "ur5", "ur10")]
    arm = min(arms, key=lambda r: float(np.min(r.v_max)))
    j = int(np.argmin(arm.v_max))
    v, a = arm.v_max[j] * MIN_SCALE, arm.a_max[j] * MIN_SCALE
    travel = arm.q_upper[j] - arm.q_lower[j]  # 4 pi
    duration = travel / v + v / a  # cruise, plus the time lost speeding up and slowing down
    samples = duration * RetimeSettings().rate_hz + 1
    assert (arm.name, round(duration)) == ("ur10", 601)
    assert samples <= MAX_SAMPLES < 10 * samples  # at a tenth of the scale it would not fit


def test_max_abs_velocity_is_the_exact_maximum_over_each_interval():
    rng = np.random.default_rng(3)
    for _ in range(5):
        wp = rng.uniform(-1.5, 1.5, (5, 6))
        radii = np.array([blend_radius(wp[i - 1], wp[i], wp[i + 1], 0.3) for i in range(1, 4)])
        curve = BlendedPath(wp, radii)
        s = np.unique(np.concatenate([np.sort(rng.uniform(0, curve.path_interval[1], 40)),
                                      curve.s_breaks]))
        exact = curve.max_abs_velocity(s)
        for i in range(len(s) - 1):
            fine = np.abs(curve(np.linspace(s[i], s[i + 1], 2001), 1)).max(axis=0)
            assert np.all(fine <= exact[i] + 1e-12)
            assert np.all(exact[i] <= fine + 1e-6)  # 2001 samples miss a peak by < 1e-6


def test_joint_speed_holds_between_gridpoints_at_the_lowest_scale(robot):
    """Where the speed limit binds on an arc, toppra's bound at the gridpoints alone let
    the speed between them exceed the limit (by 3e-4 on the second of these curves)."""
    rng = np.random.default_rng(0)
    v = robot.v_max * MIN_SCALE
    a = robot.a_max * MIN_SCALE
    for _ in range(6):
        wp = rng.uniform(-1.5, 1.5, (4, 6))
        radii = np.array([blend_radius(wp[i - 1], wp[i], wp[i + 1], 0.05) for i in range(1, 3)])
        curve = BlendedPath(wp, radii)
        traj = solve_toppra(curve, v, a)
        t = np.linspace(0.0, traj.path_interval[1], 200_001)
        assert np.all(np.abs(traj(t, 1)) <= v * (1 + 1e-6))


def test_too_many_samples_are_refused_before_any_is_allocated(robot):
    """A 12-waypoint zigzag across the joint ranges at the lowest scales and the highest
    rate would be ~10 million samples (1.5 GB of arrays); its duration's lower bound
    refuses it at once."""
    import tracemalloc

    rng = np.random.default_rng(1)
    path = rng.uniform(robot.q_lower * 0.9, robot.q_upper * 0.9, (12, 6))
    slow = RetimeSettings(velocity_scale=MIN_SCALE, acceleration_scale=MIN_SCALE,
                          rate_hz=500.0)
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(RetimeError, match=r"would take at least .* s at these scales .*"
                                          r"more than the 100000 .*raise velocity_scale"):
        retime(robot, path, None, slow)
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert elapsed < 2.0 and peak < 10e6


def test_exact_duration_over_the_cap_is_refused(robot):
    """One joint moving 6.27 rad at 1 %: the speed-only lower bound (199.6 s, 99,800
    samples at 500 Hz) fits the cap, toppra's exact duration (~200.8 s) does not."""
    q0 = np.array([-3.135, -1.57, 1.57, -1.57, -1.57, 0.0])
    path = np.array([q0, q0 + [6.27, 0, 0, 0, 0, 0]])
    slow = RetimeSettings(velocity_scale=MIN_SCALE, acceleration_scale=MIN_SCALE,
                          rate_hz=500.0)
    with pytest.raises(RetimeError, match=r"would take 20\d\.\d+ s .*: 100\d\d\d samples at "
                                          r"500 Hz, more than the 100000"):
        retime(robot, path, None, slow)
    half = np.array([q0, q0 + [3.0, 0, 0, 0, 0, 0]])
    traj = retime(robot, half, None, slow)  # ~96 s, 48,000 samples: within the cap
    assert len(traj.t) <= MAX_SAMPLES
    assert_within_limits(traj, robot, MIN_SCALE, MIN_SCALE)


def test_retime_stops_at_its_time_limit(robot, corner_scene):
    with pytest.raises(RetimeError, match=r"time limit of 1e-06 s while .*raise "
                                          r"retime.time_limit_s"):
        retime(robot, L_PATH, corner_scene, RetimeSettings(time_limit_s=1e-6))


def test_verification_has_a_clock_and_a_sample_cap(robot, corner_scene, corner_traj):
    with pytest.raises(RetimeError, match="verification stopped at its time limit"):
        verify_trajectory(corner_traj, robot, corner_scene, time_limit_s=0.0)
    verify_trajectory(corner_traj, robot, corner_scene, time_limit_s=60.0)
    m = MAX_SAMPLES + 1
    still = dataclasses.replace(
        corner_traj, t=np.arange(m) / corner_traj.rate_hz, q=np.tile(L_PATH[0], (m, 1)),
        qd=np.zeros((m, 6)), qdd=np.zeros((m, 6)), path=L_PATH[[0, 0]])
    with pytest.raises(RetimeError, match="100001 samples, more than the 100000"):
        verify_trajectory(still, robot, None)
