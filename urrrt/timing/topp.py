"""The toppra boundary: the constraints urrrt adds and one TOPP-RA solve.

Importing toppra takes about 0.9 s (it imports scipy.interpolate and matplotlib), so
this module is imported only inside :func:`urrrt.timing.retime.solve_toppra`, when a
path is actually retimed.  Units: rad, rad/s, rad/s^2, m/s.
"""

from __future__ import annotations

import functools

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

#: toppra's x bound where no joint moves (its constants.INFTY).
TOPPRA_INFTY = 1e16
#: Points sampled inside each toppra grid interval for the largest TCP rate on it.
TCP_RATE_SAMPLES = 8
#: Relative margin on the sampled largest TCP rate of an interval.
TCP_RATE_MARGIN = 0.02


class IntervalVelocityConstraint(toppra.constraint.JointVelocityConstraint):
    """toppra's joint velocity limit, made to hold *between* gridpoints on a BlendedPath.

    toppra bounds x = sd^2 at each gridpoint s_i by ``(v_j / |q'_j(s_i)|)^2``, and its
    parameterisation moves x linearly in s between gridpoints.  On an arc |q'_j| varies,
    so the joint speed sd |q'_j| can exceed v_j between two gridpoints (by about 0.1 % at
    the 0.05 rad arc spacing, which broke the limits where the speed limit binds on an
    arc, at low velocity scales).  Here x_i is bounded with the exact maximum of
    |q'_j| over both intervals next to s_i (:meth:`BlendedPath.max_abs_velocity`): x on
    an interval is at most its larger end value, so sd |q'_j| <= v_j everywhere.  On
    lines the bound is toppra's own.
    """

    def compute_constraint_params(self, path, gridpoints):
        m = path.max_abs_velocity(gridpoints)  # (N - 1, 6), rad/rad
        m = np.vstack([m[:1], np.maximum(m[:-1], m[1:]), m[-1:]])  # (N, 6) per gridpoint
        v = self.vlim[:, 1]
        with np.errstate(divide="ignore"):
            x_max = np.min(np.where(m > 0.0, (v / m) ** 2, TOPPRA_INFTY), axis=1)
        xbound = np.column_stack([np.zeros(len(gridpoints)), x_max])
        return None, None, None, None, None, None, xbound


class TcpSpeedConstraint(toppra.constraint.JointVelocityConstraint):
    """The TCP speed ``|dp/ds| sd <= v`` as a bound on x = sd^2 at every gridpoint.

    x moves linearly in s between gridpoints (toppra's constant-acceleration
    parameterisation), so on an interval x stays below its larger end value.  x_i is
    bounded by ``(v / m_i)^2`` with m_i the largest ``|dp/ds|`` over both intervals next
    to s_i: at the gridpoints themselves and :data:`TCP_RATE_SAMPLES` points inside each,
    raised by :data:`TCP_RATE_MARGIN` for the variation between those points.  At the
    gridpoints the bound is exact; the samples are checked afterwards by finite
    differences (:func:`urrrt.timing.verify.verify_tcp_speed`).

    Args:
        limit: a :class:`urrrt.timing.retime.TcpSpeedLimit`.
    """

    def __init__(self, limit) -> None:
        super().__init__(np.ones(6))
        self.limit = limit

    def compute_constraint_params(self, path, gridpoints):
        n = TCP_RATE_SAMPLES + 1
        u = np.arange(n + 1) / n
        s = (gridpoints[:-1, None] + u[None, :] * np.diff(gridpoints)[:, None]).reshape(-1)
        rates = self.limit.rates(path, s).reshape(len(gridpoints) - 1, n + 1)
        m = rates.max(axis=1) * (1.0 + TCP_RATE_MARGIN)  # (N - 1,) per interval
        m = np.concatenate([m[:1], np.maximum(m[:-1], m[1:]), m[-1:]])
        v = self.limit.speed_m_s
        with np.errstate(divide="ignore"):
            x_max = np.where(m > 0.0, (v / m) ** 2, TOPPRA_INFTY)
        xbound = np.column_stack([np.zeros(len(gridpoints)), x_max])
        return None, None, None, None, None, None, xbound


@functools.lru_cache(maxsize=32)
def joint_constraints(v_lim: tuple[float, ...], a_lim: tuple[float, ...],
                      interval_velocity: bool) -> tuple:
    """The joint velocity and acceleration constraints of one set of limits, built once:
    a toppra constraint is a function of the path and gridpoints it is given (nothing of a
    solve is stored on it), and building one formats its limits into strings (about a
    fifth of a short solve).

    Args:
        v_lim, a_lim: (6,) symmetric limits as tuples, rad/s and rad/s^2.
        interval_velocity: see :func:`solve`.
    """
    velocity = (IntervalVelocityConstraint if interval_velocity
                else toppra.constraint.JointVelocityConstraint)
    return (velocity(np.array(v_lim)), toppra.constraint.JointAccelerationConstraint(
        np.array(a_lim), discretization_scheme=toppra.constraint.DiscretizationType.Interpolation))


def solve(curve, v_lim: np.ndarray, a_lim: np.ndarray, grid: np.ndarray, interval_velocity: bool,
          tcp_limit=None) -> tuple[np.ndarray | None, object]:
    """One TOPP-RA solve from rest to rest (seidel solver wrapper).

    Args:
        curve: the geometric path, parameter in rad.
        v_lim, a_lim: (6,) symmetric limits, rad/s and rad/s^2 (used as given).
        grid: (N,) toppra gridpoints, rad.
        interval_velocity: bound the joint speed between gridpoints
            (:class:`IntervalVelocityConstraint`; needs ``curve.max_abs_velocity``).
        tcp_limit: a ``TcpSpeedLimit`` (used as given), or None.

    Returns:
        ``(sd, return_code)``: the (N,) path speeds at the gridpoints, rad/s, or None
        when toppra found no parameterisation, and toppra's return code.

    Raises:
        Exception: whatever toppra raises (ValueError, AssertionError, its own errors);
            the caller wraps it.
    """
    constraints = list(joint_constraints(tuple(np.asarray(v_lim, dtype=float).tolist()),
                                         tuple(np.asarray(a_lim, dtype=float).tolist()),
                                         interval_velocity))
    if tcp_limit is not None:
        constraints.append(TcpSpeedConstraint(tcp_limit))
    algo = toppra.algorithm.TOPPRA(constraints, curve, gridpoints=grid, solver_wrapper="seidel")
    algo.compute_parameterization(0.0, 0.0)
    data = algo.problem_data
    ok = data.return_code == toppra.algorithm.ParameterizationReturnCode.Ok
    return (np.asarray(data.sd_vec, dtype=float) if ok else None), data.return_code
