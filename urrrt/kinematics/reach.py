"""How far the arm reaches: a quick, named refusal of Cartesian goals it cannot reach."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from urrrt.kinematics.robot import Robot


def stretched_distance(robot: Robot) -> tuple[np.ndarray, float]:
    """Shoulder point (3,) m in base_link and the tool0 distance from it at q = 0, m.

    The shoulder point is the shoulder-lift joint origin at q = 0 projected onto the
    base z axis (the distance to a point on that axis does not depend on q1).  The
    stretched arm takes this distance, so it is a lower bound on :func:`arm_reach`.
    """
    points, _ = robot.joint_axes(np.zeros(6))
    shoulder = np.array([0.0, 0.0, points[1][2]])
    return shoulder, _distance(robot, shoulder, np.zeros(4))


def _distance(robot: Robot, shoulder: np.ndarray, x: np.ndarray) -> float:
    """tool0 distance (m) from ``shoulder`` at q = (0, x, 0), x (4,) rad."""
    return float(np.linalg.norm(robot.fk(np.r_[0.0, x, 0.0])[:3, 3] - shoulder))


def arm_reach(robot: Robot) -> tuple[np.ndarray, float]:
    """Shoulder point (3,) m in base_link and the farthest tool0 distance from it, m.

    The shoulder point is :func:`stretched_distance`'s.  The reach is maximised over
    q2..q5 numerically, starting from the stretched arm (never below its distance).
    """
    # scipy.optimize takes ~0.15 s to import: imported here, where the reach is computed,
    # so that importing urrrt (and the CLI) does not pay for it.
    from scipy.optimize import minimize

    shoulder, best = stretched_distance(robot)

    def neg_dist(x):
        return -_distance(robot, shoulder, x)

    for x0 in (np.zeros(4), np.array([0.0, 0.0, 0.5, 0.5]), np.array([0.0, 0.0, -0.5, -0.5])):
        res = minimize(neg_dist, x0, method="Nelder-Mead", options={"xatol": 1e-6})
        best = max(best, -float(res.fun))
    return shoulder, float(best)


def reach_problem(robot: Robot, T_base_link_tool0: np.ndarray,
                  reach: Callable[[], tuple[np.ndarray, float]] | None = None) -> str:
    """Why a tool0 pose (4, 4) m in base_link is out of reach ("" when it may be reachable).

    A pose no farther from the shoulder than the stretched arm's tool0 is within reach
    (:func:`stretched_distance`), so only a farther one needs :func:`arm_reach`'s
    numerical maximum: ``reach()`` when given (so that a caller checking several poses
    computes it once), else ``arm_reach(robot)``.
    """
    shoulder, stretched = stretched_distance(robot)
    p = np.asarray(T_base_link_tool0, dtype=float)[:3, 3]
    dist = float(np.linalg.norm(p - shoulder))
    if dist <= stretched:
        return ""
    shoulder, reach_m = arm_reach(robot) if reach is None else reach()
    if dist <= reach_m:
        return ""
    return (f"{[round(float(v), 6) for v in p]} is {dist:.3f} m from the shoulder "
            f"({', '.join(f'{v:.3f}' for v in shoulder)} m in base_link), beyond the "
            f"{robot.name} reach of {reach_m:.3f} m; move it closer (check the frame and the z "
            "value)")


def limits_problem(robot: Robot, q: np.ndarray) -> str:
    """Why joint angles q (6,) rad break the robot's joint limits ("" when they do not):
    the first joint outside, by index and name, with its limits in rad."""
    for i, (v, lo, hi) in enumerate(zip(np.asarray(q, dtype=float).tolist(),
                                        robot.q_lower.tolist(), robot.q_upper.tolist(),
                                        strict=True)):
        if not lo <= v <= hi:
            deg = math.degrees
            return (f"joint {i + 1} ({robot.joint_names[i]}) = {v:.6g} rad ({deg(v):.6g} deg) "
                    f"is outside its limits [{lo:.6g}, {hi:.6g}] rad ([{deg(lo):.6g}, "
                    f"{deg(hi):.6g}] deg) in the {robot.name} URDF")
    return ""
