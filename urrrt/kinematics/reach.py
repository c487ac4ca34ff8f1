"""How far the arm reaches: a quick, named refusal of Cartesian goals it cannot reach."""

from __future__ import annotations

import math

import numpy as np

from urrrt.kinematics.robot import Robot


def arm_reach(robot: Robot) -> tuple[np.ndarray, float]:
    """Shoulder point (3,) m in base_link and the farthest tool0 distance from it, m.

    The shoulder point is the shoulder-lift joint origin at q = 0 projected onto the
    base z axis (the distance to a point on that axis does not depend on q1).  The
    reach is maximised over q2..q5 numerically, starting from the stretched arm.
    """
    # scipy.optimize takes ~0.15 s to import: imported here, where the reach is computed,
    # so that importing urrrt (and the CLI) does not pay for it.
    from scipy.optimize import minimize

    points, _ = robot.joint_axes(np.zeros(6))
    shoulder = np.array([0.0, 0.0, points[1][2]])

    def neg_dist(x):
        return -np.linalg.norm(robot.fk(np.r_[0.0, x, 0.0])[:3, 3] - shoulder)

    best = -neg_dist(np.zeros(4))
    for x0 in (np.zeros(4), np.array([0.0, 0.0, 0.5, 0.5]), np.array([0.0, 0.0, -0.5, -0.5])):
        res = minimize(neg_dist, x0, method="Nelder-Mead", options={"xatol": 1e-6})
        best = max(best, -float(res.fun))
    return shoulder, float(best)


def reach_problem(robot: Robot, T_base_link_tool0: np.ndarray) -> str:
    """Why a tool0 pose (4, 4) m in base_link is out of reach ("" when it may be reachable)."""
    shoulder, reach = arm_reach(robot)
    p = np.asarray(T_base_link_tool0, dtype=float)[:3, 3]
    dist = float(np.linalg.norm(p - shoulder))
    if dist <= reach:
        return ""
    return (f"{[round(float(v), 6) for v in p]} is {dist:.3f} m from the shoulder "
            f"({', '.join(f'{v:.3f}' for v in shoulder)} m in base_link), beyond the "
            f"{robot.name} reach of {reach:.3f} m; move it closer (check the frame and the z "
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
