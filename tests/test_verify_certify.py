"""The certified trajectory verification (urrrt.timing.certify, urrrt.timing.verify).

Truth: the independent pinocchio/coal model of tests/independent.py (built from the URDF
and the obstacles' fields, not through Scene), sampled densely, and dense sampling of
the curves themselves for the deviation bound.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from independent import build_truth

from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Sphere
from urrrt.errors import TrajectoryCollision
from urrrt.kinematics.robot import Robot
from urrrt.timing.certify import ChordChecker, CurveProof, certify_curve, prove_curve
from urrrt.timing.curves import BlendedPath, blend_radius, curvature, spline_path
from urrrt.timing.retime import RetimeSettings, _Clock, _retime_once, retime
from urrrt.timing.trajectory import remove_duplicates
from urrrt.timing.verify import certify_trajectory, trajectory_clearance, verify_trajectory

CORNER = np.array([0.0, -1.2, 1.2, -1.57, -1.57, 0.0])
#: pan by -1.2 rad, then lift by 0.9 rad (as in test_retime.py)
L_PATH = np.array([CORNER + [-1.2, 0, 0, 0, 0, 0], CORNER, CORNER + [0, -0.9, 0, 0, 0, 0]])


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def _dense_curve_free(truth, curve, step: float = 0.002) -> bool:
    s0, s1 = curve.path_interval
    q = curve(np.linspace(s0, s1, int(np.ceil((s1 - s0) / step)) + 1))
    return not any(truth.collides(qk) for qk in q)


def _min_distance(truth, q: np.ndarray) -> float:
    """Smallest exact distance over every pair (self pairs included) at q, m."""
    return min(truth.distances(q).values())


def test_trajectory_between_obstacles_is_proven_and_agrees_with_dense_truth(robot):
    """The arm swings between two boxes; the trajectory is proven free, and the curve and
    the chords between samples are free under the independent model at 0.002 rad."""
    obstacles = (Box("left", (-0.35, 0.45, 0.35), (0.2, 0.2, 0.7)),
                 Box("right", (-0.35, -0.45, 0.35), (0.2, 0.2, 0.7)))
    scene = Scene(robot, obstacles, padding=0.01)
    traj = retime(robot, L_PATH, scene, RetimeSettings(velocity_scale=1.0,
                                                       acceleration_scale=1.0))
    assert certify_trajectory(traj, scene) == len(traj.t) - 1
    truth = build_truth(robot, obstacles)
    assert all(_dense_curve_free(truth, piece) for piece in traj.pieces)
    for a, b in zip(traj.q[:-1], traj.q[1:], strict=True):
        assert not truth.collides(a) and not truth.collides(0.5 * (a + b))
    report = trajectory_clearance(scene, traj)
    # the figure is an exact distance at a sample, and no sample is closer (independent)
    k = int(round(report["at_t_s"] * traj.rate_hz))
    exact = [min(d for (a, o), d in truth.distances(q).items() if o in ("left", "right")
                 and not a.startswith("base_link")) for q in traj.q[::5]]
    assert report["lower_bound_m"] <= report["min_trajectory_m"] <= min(exact) + 1e-9
    assert scene.unpadded().clearance(traj.q[k], obstacles_only=True).distance == pytest.approx(
        report["min_trajectory_m"], abs=1e-9)


def _blend_obstacle(robot, deviation: float):
    """(curve, sphere): the L path blended by ``deviation`` rad, and a 2 cm sphere at the
    arc midpoint's wrist_3 position, which the polyline keeps clear of."""
    wp = remove_duplicates(L_PATH)
    curve = BlendedPath(wp, np.array([blend_radius(wp[0], wp[1], wp[2], deviation)]))
    s0, s1 = curve.corner_spans[1]
    p = robot.fk(curve(0.5 * (s0 + s1)), "wrist_3_link")[:3, 3]
    return curve, Sphere("ball", tuple(p), 0.02)


def test_a_blend_that_cuts_an_obstacle_is_rejected_naming_its_time(robot):
    curve, ball = _blend_obstacle(robot, 0.2)
    scene = Scene(robot, (ball,), padding=0.0)
    truth = build_truth(robot, (ball,))
    assert all(not truth.collides(q) for seg in (L_PATH[:2], L_PATH[1:])
               for q in np.linspace(seg[0], seg[1], 600))  # the polyline is free
    assert not _dense_curve_free(truth, curve)  # the blend is not
    settings = RetimeSettings(blend_deviation=0.2)
    # timed on that curve without the curve check (chords None), then verified
    traj = _retime_once(robot, L_PATH, remove_duplicates(L_PATH), None, "linear-blend", 0.2,
                        settings, _Clock(time.perf_counter(), 60.0))
    with pytest.raises(TrajectoryCollision, match=r"t=\d+\.\d+ s.*ball") as err:
        verify_trajectory(traj, robot, scene)
    # the named time lies on the arc, and the arm is in collision there (independent)
    idx, s = traj.piece_samples(0)
    s_arc0, s_arc1 = traj.pieces[0].corner_spans[1]
    on_arc = traj.t[idx[(s >= s_arc0) & (s <= s_arc1)]]
    assert on_arc[0] - 1 / traj.rate_hz <= err.value.time_s <= on_arc[-1] + 1 / traj.rate_hz
    # retime() itself narrows that blend until the trajectory is proven free
    fixed = retime(robot, L_PATH, scene, settings)
    assert all(_dense_curve_free(truth, piece) for piece in fixed.pieces)


def test_the_certified_curve_check_refuses_the_blend_and_accepts_the_polyline(robot):
    curve, ball = _blend_obstacle(robot, 0.2)
    chords = ChordChecker(Scene(robot, (ball,), padding=0.0))
    failed = certify_curve(chords, curve)
    assert failed is not None and failed.margin_m > 0  # a chord of the arc
    s0, s1 = curve.corner_spans[1]
    assert failed.s0 < s1 and failed.s1 > s0
    polyline = BlendedPath(L_PATH[:2], np.zeros(0))
    assert certify_curve(chords, polyline) is None


@pytest.mark.parametrize("kind", ["blend", "spline"])
def test_deviation_bound_holds_on_dense_samples(kind):
    """kappa L^2 / 8 bounds the distance of the curve from the chord of any interval
    (dense independent sampling of the curve; the chord point at the same fraction)."""
    rng = np.random.default_rng(3)
    worst_ratio = 0.0
    for _ in range(6):
        wp = rng.uniform(-1.5, 1.5, (5, 6))
        if kind == "blend":
            radii = np.array([blend_radius(wp[i - 1], wp[i], wp[i + 1], 0.3)
                              for i in range(1, 4)])
            curve = BlendedPath(wp, radii)
        else:
            curve = spline_path(wp)
        s_end = float(curve.path_interval[1])
        for _ in range(20):
            a, b = np.sort(rng.uniform(0.0, s_end, 2))
            b = min(s_end, a + rng.uniform(0.01, 0.5) * (b - a + 0.05))
            kappa = float(curvature(curve, np.array([a, b]))[0])
            u = np.linspace(0.0, 1.0, 401)
            q = curve(a + u * (b - a))
            chord = q[0] + u[:, None] * (q[-1] - q[0])
            dev = float(np.max(np.linalg.norm(q - chord, axis=1)))
            bound = kappa * (b - a) ** 2 / 8.0
            assert dev <= bound + 1e-12
            if bound > 0:
                worst_ratio = max(worst_ratio, dev / bound)
    assert worst_ratio > 0.5  # the bound is not vacuous


def test_a_margin_checker_keeps_the_margin_on_every_pair(robot):
    """What MotionChecker.derived(margin) certifies keeps at least the margin on every pair,
    self pairs included (independent exact distances along the segment)."""
    obstacles = (Box("crate", (0.45, 0.1, 0.3), (0.2, 0.2, 0.6)),)
    scene = Scene(robot, obstacles, padding=0.0)
    margin = 0.005  # below the 19.8 mm that wrist_2_link and ee_link always keep
    checker = scene.checker.derived(margin=margin)
    truth = build_truth(robot, obstacles)
    rng = np.random.default_rng(7)
    certified = rejected_by_margin = 0
    for _ in range(30):
        q_a = CORNER + rng.normal(0.0, 0.6, 6)
        q_b = q_a + rng.normal(0.0, 0.25, 6)
        if not (robot.within_limits(q_a) and robot.within_limits(q_b)):
            continue
        if checker.check_motion(q_a, q_b):
            certified += 1
            worst = min(_min_distance(truth, q_a + t * (q_b - q_a))
                        for t in np.linspace(0.0, 1.0, 21))
            assert worst > margin
        elif scene.check_motion(q_a, q_b):
            rejected_by_margin += 1
    assert certified > 5 and rejected_by_margin > 0


def test_samples_too_far_apart_on_an_arc_are_split_and_still_proven(robot, monkeypatch):
    """At 10 Hz and full speed, consecutive samples on a tight blend are farther apart
    than the 1 mm margin covers: the arc between them and the straight step between them
    are proven separately; the result agrees with the independent model."""
    import urrrt.timing.certify as certify

    calls = []
    split = certify._split

    def counting(*args, **kwargs):
        calls.append(args[2:4])
        return split(*args, **kwargs)

    monkeypatch.setattr(certify, "_split", counting)
    obstacles = (Box("crate", (-0.5, -0.45, 0.2), (0.2, 0.2, 0.4)),)
    scene = Scene(robot, obstacles, padding=0.0)
    traj = retime(robot, L_PATH, scene, RetimeSettings(
        velocity_scale=1.0, acceleration_scale=1.0, rate_hz=10.0, blend_deviation=0.01))
    calls.clear()
    certify_trajectory(traj, scene)
    assert calls  # the split path ran
    truth = build_truth(robot, obstacles)
    assert all(_dense_curve_free(truth, piece) for piece in traj.pieces)
    for a, b in zip(traj.q[:-1], traj.q[1:], strict=True):
        assert all(not truth.collides(a + t * (b - a)) for t in np.linspace(0, 1, 11))


# ------------------------------------------------------------ reusing a curve's proof
def test_proof_covers_a_step_only_within_the_slack_of_every_chord_it_meets():
    """CurveProof.covers against a brute force over random tilings and steps: a step is
    covered iff every chord whose span it meets keeps ``margin / lever - deviation`` of
    room for the step's own deviation (a straight chord, margin 0, none)."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        c = int(rng.integers(1, 12))
        ends = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 3.0, c - 1)), [3.0]])
        margin = np.where(rng.uniform(size=c) < 0.3, 0.0, rng.uniform(1e-5, 1e-3, c))
        lever = float(rng.uniform(0.5, 2.0))
        deviation = np.where(margin > 0, rng.uniform(0.0, 1.0, c) * margin / lever, 0.0)
        proof = CurveProof(None, None, lever, ends[:-1], ends[1:], deviation, margin)
        s = np.sort(np.concatenate([rng.uniform(0.0, 3.0, 40), ends[rng.integers(0, c, 3)]]))
        step_dev = np.where(rng.uniform(size=len(s) - 1) < 0.2, 0.0,
                            rng.uniform(0.0, 4e-4, len(s) - 1))
        got = proof.covers(s, step_dev, lever)
        for k in range(len(s) - 1):
            a, b = s[k], s[k + 1]
            meets = [i for i in range(c) if ends[i + 1] > a and ends[i] < b] if b > a else \
                [i for i in range(c) if ends[i] <= a < ends[i + 1]][:1]
            room = min(margin[i] / lever - deviation[i] if margin[i] > 0 else 0.0
                       for i in meets)
            assert got[k] == (step_dev[k] <= room), (k, a, b, meets)


def test_verification_reuses_a_proof_only_of_the_same_curve_on_the_same_geometry(robot):
    """A blend that cuts the ball, proven on the scene without it: that proof does not
    hold for the ball's scene, so the verification proves the samples itself and names
    the collision; on its own scene the proof holds."""
    curve, ball = _blend_obstacle(robot, 0.2)
    scene = Scene(robot, (ball,), padding=0.0)
    empty = Scene(robot, (), padding=0.0)
    settings = RetimeSettings(blend_deviation=0.2)
    traj = _retime_once(robot, L_PATH, remove_duplicates(L_PATH), None, "linear-blend", 0.2,
                        settings, _Clock(time.perf_counter(), 60.0))
    piece = traj.pieces[0]
    proof = prove_curve(ChordChecker(empty), piece)
    assert isinstance(proof, CurveProof)
    assert proof.holds_for(piece, empty) and not proof.holds_for(piece, scene)
    assert not proof.holds_for(BlendedPath(piece.waypoints_q, piece.radii), empty)
    with pytest.raises(TrajectoryCollision, match="ball"):
        verify_trajectory(traj, robot, scene, proofs=(proof,))
    verify_trajectory(traj, robot, empty, proofs=(proof,))


def test_a_reused_proof_leaves_few_chords_and_agrees_with_dense_truth(robot, monkeypatch):
    """retime hands the verification its curves' proofs: the samples' steps they cover
    need no chord of their own (most of them), and every step is free under the
    independent model."""
    obstacles = (Box("left", (-0.35, 0.45, 0.35), (0.2, 0.2, 0.7)),
                 Box("right", (-0.35, -0.45, 0.35), (0.2, 0.2, 0.7)))
    scene = Scene(robot, obstacles, padding=0.01)
    traj = retime(robot, L_PATH, scene)
    padded = ChordChecker(scene)
    free = ChordChecker(scene.unpadded(), padded.base, dense_lines=True)
    proofs = tuple(prove_curve(padded, piece, fallback=free) for piece in traj.pieces)
    assert all(isinstance(pr, CurveProof) for pr in proofs)
    checks = []
    original = ChordChecker.check

    def counting(self, q_a, q_b, margin):
        checks.append(margin)
        return original(self, q_a, q_b, margin)

    monkeypatch.setattr(ChordChecker, "check", counting)
    assert certify_trajectory(traj, scene, chords=free) == len(traj.t) - 1
    alone = len(checks)
    checks.clear()
    assert certify_trajectory(traj, scene, chords=free, proofs=proofs) == len(traj.t) - 1
    assert len(checks) < 0.5 * alone
    truth = build_truth(robot, obstacles)
    for a, b in zip(traj.q[:-1], traj.q[1:], strict=True):
        assert not truth.collides(a) and not truth.collides(0.5 * (a + b))
