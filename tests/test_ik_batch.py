"""Batch IK (:func:`urrrt.kinematics.ik.ik_batch`) against independent truth: Pinocchio FK of
the URDF, the scalar IK pose by pose, a brute-force nearest 2 pi copy, and the compiled
reference ``ur_analytic_ik`` on the model it implements (Universal Robots' published DH)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest

from urrrt.errors import IKError
from urrrt.kinematics.ik import ik, ik_batch, nearest_ik, ur_geometry
from urrrt.kinematics.robot import Robot
from urrrt.planning.goals import branch_labels

#: CB-series arms (example-robot-data URDFs) and an e-Series arm (Universal Robots' URDF).
ROBOTS = ("ur3", "ur5", "ur10", "ur5e")
_ROBOTS = {name: Robot.load(name) for name in ROBOTS}


def _poses(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    Q = np.random.default_rng(seed).uniform(robot.q_lower, robot.q_upper, size=(n, 6))
    return Q, np.array([robot.fk(q) for q in Q])


def _pin_fk(robot: Robot, q: np.ndarray) -> np.ndarray:
    """tool0 pose by Pinocchio directly (own Data), (4, 4) m."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return pin.updateFramePlacement(robot.model, data, robot.model.getFrameId("tool0")).homogeneous


def _ang(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Max joint difference modulo 2 pi, rad (broadcast over leading axes)."""
    return np.max(np.abs((a - b + np.pi) % (2 * np.pi) - np.pi), axis=-1)


@pytest.mark.parametrize("name", ROBOTS)
def test_batch_solutions_reproduce_the_pose_and_contain_q(name):
    robot = _ROBOTS[name]
    Q, T = _poses(robot, 150, seed=1)
    batch = ik_batch(robot, T)
    assert batch.q.shape == (150, 8, 6) and batch.valid.shape == (150, 8)
    assert np.all(np.isnan(batch.q[~batch.valid]))
    assert np.all(batch.count >= 2)
    for i in range(len(T)):
        sols = batch.solutions(i)
        for s in sols:
            dp = np.linalg.norm(_pin_fk(robot, s)[:3, 3] - T[i][:3, 3])
            dr = np.linalg.norm(pin.log3(_pin_fk(robot, s)[:3, :3].T @ T[i][:3, :3]))
            assert dp < 1e-9 and dr < 1e-9
            assert robot.within_limits(s)
        if abs(math.sin(Q[i, 4])) > 1e-3 and abs(math.sin(Q[i, 2])) > 1e-3:
            assert np.min(_ang(sols, Q[i])) < 1e-7


@pytest.mark.parametrize("name", ROBOTS)
def test_batch_equals_scalar_ik_pose_by_pose_in_any_order(name):
    """No state leaks from one pose of a batch to the next: the reversed batch gives the same."""
    robot = _ROBOTS[name]
    _, T = _poses(robot, 60, seed=2)
    T[10, :3, 3] = (3.0, 0.0, 0.5)  # unreachable in the middle of the batch
    batch, back = ik_batch(robot, T), ik_batch(robot, T[::-1])
    for i in range(len(T)):
        single = ik(robot, T[i])
        np.testing.assert_allclose(batch.solutions(i), single, atol=1e-12)
        np.testing.assert_array_equal(back.valid[len(T) - 1 - i], batch.valid[i])
    assert batch.count[10] == 0


def test_slot_is_the_branch_and_the_wrist_label_follows_it():
    """Slot 4 i1 + 2 i5 + i3: the two slots of one (i1, i5) share theta1, theta5 and theta6;
    goals.branch_labels calls slots with i5 = 0 'flip' and i5 = 1 'noflip' on every arm."""
    for robot in _ROBOTS.values():
        _, T = _poses(robot, 80, seed=3)
        batch = ik_batch(robot, T)
        both = batch.valid[:, 0::2] & batch.valid[:, 1::2]
        pairs = np.abs(batch.q[:, 0::2, [0, 4, 5]] - batch.q[:, 1::2, [0, 4, 5]])
        assert np.all(pairs[both] < 1e-12)
        for i, k in zip(*np.nonzero(batch.valid), strict=True):
            wrist = branch_labels(robot, batch.q[i, k])[2]
            assert wrist == ("flip" if (k // 2) % 2 == 0 else "noflip")
            theta5 = ur_geometry(robot).theta(batch.q[i, k])[4]
            assert (math.sin(theta5) >= 0) == ((k // 2) % 2 == 0)


def test_singular_and_unreachable_poses_in_one_batch():
    robot = _ROBOTS["ur5"]
    g = ur_geometry(robot)
    q_wrist = np.array([0.3, -1.0, 1.2, 0.4, 0.0, 0.7])  # theta5 = 0: axes 4 and 6 aligned
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.5)  # beyond |a2| + |a3|
    axis = robot.fk(np.zeros(6))
    axis[:3, 3] = (0.0, 0.0, 0.3)  # wrist centre d6 < |d4| from the base axis
    T = np.stack([robot.fk(q_wrist), far, axis, robot.fk(q_wrist)])
    ref = np.zeros((4, 6))
    ref[3, 5] = -0.5
    batch = ik_batch(robot, T, q_ref=ref)
    # shoulder branch of q: wrist branches merged (2 elbows); the other shoulder: 4
    assert list(batch.count) == [6, 0, 0, 6]
    assert g.d6 < abs(g.d4)
    for i, q6 in ((0, 0.0), (3, -0.5)):
        sols = batch.solutions(i)
        singular = sols[np.abs(np.sin(sols[:, 4])) < 1e-9]
        assert len(singular) == 2
        np.testing.assert_allclose(singular[:, 5], q6, atol=1e-12)
        for s in sols:
            assert np.max(np.abs(_pin_fk(robot, s) - T[i])) < 1e-9


@pytest.mark.parametrize(
    ("T", "message"),
    [
        (np.eye(4), r"\(N, 4, 4\)"),
        (np.stack([np.eye(4), np.full((4, 4), np.nan)]), "pose 1 contains NaN"),
        (np.stack([np.eye(4), np.eye(4), np.diag([1.0, 1.0, -1.0, 1.0])]), "pose 2 is not a rot"),
        (np.stack([np.eye(4), np.diag([2.0, 1.0, 1.0, 1.0])]), "pose 1 is not a rotation"),
    ],
)
def test_malformed_batch_names_the_pose(T, message):
    with pytest.raises(IKError, match=message):
        ik_batch(_ROBOTS["ur5"], T)


@pytest.mark.parametrize("name", ("ur5", "ur5e"))
def test_nearest_ik_is_the_nearest_of_all_2pi_copies(name):
    """Per-joint nearest copy == brute force over every copy that fits the limits."""
    robot = _ROBOTS[name]
    rng = np.random.default_rng(4)
    Q, T = _poses(robot, 30, seed=5)
    for q, t in zip(Q, T, strict=True):
        q_ref = q + rng.normal(0.0, 1.5, 6)
        shifts = 2 * np.pi * np.arange(-3, 4)
        brute = []
        for s in ik(robot, t):
            per_joint = [v + shifts[(lo - 1e-10 <= v + shifts) & (v + shifts <= hi + 1e-10)]
                         for v, lo, hi in zip(s, robot.q_lower, robot.q_upper, strict=True)]
            brute += [np.array(c) for c in itertools.product(*per_joint)]
        best = min(np.linalg.norm(np.clip(b, robot.q_lower, robot.q_upper) - q_ref)
                   for b in brute)
        got = nearest_ik(robot, t, q_ref)
        assert np.linalg.norm(got - q_ref) == pytest.approx(best, abs=1e-12)
        assert robot.within_limits(got)
        # include_2pi lists exactly the brute-force copies
        assert len(ik(robot, t, include_2pi=True)) == len(brute)


# ------------------------------------------------------------ the compiled reference
def _dh_robot(tmp_path, name: str) -> Robot:
    from urrrt.bench.ik import dh_urdf

    path = tmp_path / f"{name}_published_dh.urdf"
    path.write_text(dh_urdf(name))
    return Robot.load(path)


def test_reference_frames_are_ur_base_and_tool0(tmp_path):
    """ur_analytic_ik's FK is our published-DH URDF's FK seen from base = Rz(pi) base_link."""
    ur_analytic_ik = pytest.importorskip("ur_analytic_ik")
    for name in ("ur5", "ur10e"):
        robot = _dh_robot(tmp_path, name)
        for q in np.random.default_rng(6).uniform(-np.pi, np.pi, size=(20, 6)):
            T_base = getattr(ur_analytic_ik, name).forward_kinematics(*q)
            T_base_link = np.diag([-1.0, -1.0, 1.0, 1.0]) @ T_base
            np.testing.assert_allclose(robot.fk(q), T_base_link, atol=1e-12)


@pytest.mark.parametrize("name", ("ur3", "ur5", "ur10", "ur5e", "ur10e"))
def test_batch_matches_ur_analytic_ik_on_every_pose(tmp_path, name):
    pytest.importorskip("ur_analytic_ik")
    from urrrt.bench.ik import _reference, _reference_solutions, match

    solve, _, _ = _reference(name)
    robot = _dh_robot(tmp_path, name)
    _, T = _poses(robot, 300, seed=7)
    m = match("published DH", robot, T, _reference_solutions(solve, robot, T))
    assert m.count_agree == m.matched == 300
    assert m.max_diff_rad < 1e-9


def test_bench_ik_section(tmp_path):
    """`urrrt bench - --ik N` writes only the IK section; '-' without --ik is refused."""
    from urrrt.cli.main import main

    assert main(["bench", "-", "--out", str(tmp_path / "o"), "--ik", "300"]) == 0
    text = (tmp_path / "o" / "summary.md").read_text()
    assert "## IK throughput" in text and "urrrt ik_batch" in text
    if "ur_analytic_ik" in text:
        assert "| published DH | 300/300 | 300/300 |" in text
    assert main(["bench", "-", "--out", str(tmp_path / "p")]) != 0
