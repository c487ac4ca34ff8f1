"""Retiming and verification where a link passes within a millimetre of something.

The 1 mm chord margin of the certified verification cannot prove such a stretch; the
margin ladder, the planned segments and the fine bisection of urrrt.timing.certify must,
with no dense fallback.  Truth: the independent pinocchio/coal model of
tests/independent.py (URDF, SRDF and the obstacles' fields, not through Scene), sampled
densely along the curve and the chords between samples.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from independent import build_truth

from urrrt.build import build_obstacles, build_scene, build_tool
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Sphere
from urrrt.errors import TrajectoryCollision
from urrrt.io.legacy import load_legacy
from urrrt.kinematics.robot import Robot
from urrrt.timing.certify import DENSE_STEP
from urrrt.timing.retime import RetimeSettings, _Clock, _retime_once, retime
from urrrt.timing.trajectory import remove_duplicates
from urrrt.timing.verify import trajectory_clearance, verify_trajectory

LEGACY = Path(__file__).resolve().parents[1] / "configs" / "legacy_input.txt"
#: The path `urrrt plan configs/legacy_input.txt` planned and shortcut (rad): on its first
#: segment the UR5's ee_link box passes 0.5-2 mm from forearm_link.
LEGACY_PATH = np.array([
    [-2.769212665883717, -1.7008168545638154, -2.0619058997041253, 2.1919264274810555,
     -1.5707963267903355, 1.943176314500973],
    [-2.3284837604293545, -1.1688193065716634, -0.14639419047655233, 0.9230719448585466,
     -2.334343623797587, 0.9273506835094727],
    [-2.3997251101038812, -1.2104307138046153, -0.04405858679249463, 0.8752200078954612,
     -2.475961805138095, 0.9467173545179963],
    [-2.4709664597784076, -1.2520421210375672, 0.05827701689156309, 0.8273680709323757,
     -2.6175799864786033, 0.96608402552652],
    [-4.495298666053526, -1.209474070661198, 1.478922404643174, 1.3013479928237723,
     -4.712388980379909, 1.7886829679209573],
])
LINKS = [f"{n}_link_0" for n in ("base", "shoulder", "upper_arm", "forearm", "wrist_1",
                                  "wrist_2", "wrist_3", "ee")]
CORNER = np.array([0.0, -1.2, 1.2, -1.57, -1.57, 0.0])
#: pan by -1.2 rad, then lift by 0.9 rad (as in test_retime.py)
L_PATH = np.array([CORNER + [-1.2, 0, 0, 0, 0, 0], CORNER, CORNER + [0, -0.9, 0, 0, 0, 0]])


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


@pytest.fixture()
def dense_calls(monkeypatch) -> list:
    """Every dense check a Scene is asked for."""
    calls: list = []
    dense = Scene.dense_check

    def counting(self, path, step, *args, **kwargs):
        calls.append(len(path))
        return dense(self, path, step, *args, **kwargs)

    monkeypatch.setattr(Scene, "dense_check", counting)
    return calls


def _states(traj, step: float) -> np.ndarray:
    """The trajectory's curve at <= step rad (L2, so per joint too) between states."""
    out = []
    for piece in traj.pieces:
        s0, s1 = piece.path_interval
        n = int(np.ceil((s1 - s0) / step)) + 1  # arc-length parameter
        out.append(piece(np.linspace(s0, s1, n)))
    return np.vstack(out)


def _distance(truth, states: np.ndarray, firsts: list[str], second: str) -> float:
    """Smallest exact distance (m) between any geometry named in ``firsts`` and the one
    named ``second`` over the states."""
    names = [g.name for g in truth.gm.geometryObjects]
    b = names.index(second)
    pairs = [k for k, p in enumerate(truth.gm.collisionPairs)
             if {p.first, p.second} in ({names.index(a), b} for a in firsts)]
    best = np.inf
    for q in states:
        pin.updateGeometryPlacements(truth.model, truth.data, truth.gm, truth.gd, q)
        for k in pairs:
            best = min(best, pin.computeDistance(truth.gm, truth.gd, k).min_distance)
    return best


def test_legacy_demo_is_proven_without_dense_checks_and_is_free(robot, dense_calls):
    cfg = load_legacy(LEGACY)
    scene = build_scene(cfg, robot)
    traj = retime(robot, LEGACY_PATH, scene, cfg.retime)
    report = trajectory_clearance(scene, traj)
    assert dense_calls == [] and report["dense_checked_lines"] == 0
    truth = build_truth(robot, build_obstacles(cfg, robot), tool=build_tool(cfg))
    states = _states(traj, DENSE_STEP)
    assert not any(truth.collides(q) for q in states)
    # the near contact is real: within 2.5 mm and still apart
    assert 0.0 < _distance(truth, states, ["forearm_link_0"], "ee_link_0") < 2.5e-3


def _near_ball(robot, gap: float) -> Sphere:
    """A sphere radially outside the wrist's circle during the pan of L_PATH, ``gap`` m
    from the arm where the pan passes it (the arm turns rigidly about the base axis, so
    that is at the sphere's azimuth, half-way)."""
    q_mid = 0.5 * (L_PATH[0] + L_PATH[1])
    p = robot.fk(q_mid, "wrist_3_link")[:3, 3]
    radial = np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])
    center = p + 0.15 * radial
    probe = build_truth(robot, (Sphere("probe", tuple(center), 1e-3),))
    span = np.linspace(-0.02, 0.02, 41)[:, None] * np.eye(6)[0]  # 1e-3 rad steps of pan
    near = _distance(probe, q_mid + span, LINKS, "probe")
    return Sphere("ball", tuple(center), 1e-3 + near - gap)


@pytest.mark.parametrize("gap", [4e-4])
def test_a_pass_within_half_a_millimetre_is_proven_and_free(robot, dense_calls, gap):
    ball = _near_ball(robot, gap)
    scene = Scene(robot, (ball,), padding=0.0)
    traj = retime(robot, L_PATH, scene, RetimeSettings(velocity_scale=1.0,
                                                       acceleration_scale=1.0))
    assert dense_calls == []
    truth = build_truth(robot, (ball,))
    states = _states(traj, DENSE_STEP)
    assert not any(truth.collides(q) for q in states)
    assert not any(truth.collides(q) for q in 0.5 * (traj.q[1:] + traj.q[:-1]))
    assert 0.0 < _distance(truth, states, LINKS, "ball") < 1e-3


def test_a_pass_half_a_millimetre_into_the_ball_is_refused_naming_time_and_pair(robot):
    ball = _near_ball(robot, -5e-4)
    scene = Scene(robot, (ball,), padding=0.0)
    settings = RetimeSettings()
    # timed without the curve check (chords None), then verified
    traj = _retime_once(robot, L_PATH, remove_duplicates(L_PATH), None, "linear-blend", 0.05,
                        settings, _Clock(time.perf_counter(), 60.0))
    truth = build_truth(robot, (ball,))
    hits = [k for k, q in enumerate(traj.q) if truth.collides(q)]
    assert hits  # the samples themselves collide (independent)
    with pytest.raises(TrajectoryCollision, match=r"t=\d+\.\d+ s.*ball") as err:
        verify_trajectory(traj, robot, scene)
    h = 1.0 / traj.rate_hz
    assert traj.t[hits[0]] - 2 * h <= err.value.time_s <= traj.t[hits[-1]] + 2 * h
