"""Planning front end: validate the query, run a tree planner on a Scene, report.

``plan(scene, start, goal)`` returns a :class:`PlanResult` in every case: "no path
found" is a result with a reason, never ``None``.  Only exact, collision-free
paths from ``start`` to exactly one of the goals are reported as success.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from urrrt.collision.containment import contained
from urrrt.errors import UrrrtError
from urrrt.planning.compiled import compiled_rrt_connect
from urrrt.planning.restart import with_restarts
from urrrt.planning.rrt import rrt
from urrrt.planning.rrt_connect import rrt_connect
from urrrt.planning.tree import MAX_NODES, TreeResult
from urrrt.settings import setting, validate

log = logging.getLogger(__name__)

ALGORITHMS = ("rrt_connect", "rrt")
#: Smallest accepted ``step_size``, rad: the min_step of
#: :class:`urrrt.collision.checker.MotionChecker` (it rejects an uncertified segment whose
#: largest joint step is below it), so a shorter step only multiplies the nodes and the
#: work of a connect without letting the planner resolve anything finer.
MIN_STEP_SIZE = 1e-3


class PlanStatus(Enum):
    """Outcome of :func:`plan`."""

    SUCCESS = "success"
    START_INVALID = "start_invalid"
    GOAL_INVALID = "goal_invalid"
    TIMEOUT = "timeout"
    MAX_ITER = "max_iter"
    MAX_NODES = "max_nodes"


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of :func:`plan`; also the ``[planner]`` table of a config file.

    The defaults were tuned with ``urrrt bench`` on the public problem set (figures in
    ``docs/bench-results.md``).
    """

    algorithm: str = setting("rrt_connect", "Planner: RRT-Connect, or RRT with the MATLAB "
                             "project's semantics.", choices=ALGORITHMS)
    step_size: float = setting(2.0, "Largest joint-space extension step (L2 norm); at least "
                               "the motion checker's min_step, 0.001 rad, below which it "
                               "cannot tell two configurations apart.", unit="rad",
                               lo=MIN_STEP_SIZE, hi=math.pi)
    goal_bias: float = setting(0.05, "Probability of sampling the goal (RRT only).",
                               lo=0.0, hi=1.0)
    max_iter: int = setting(200_000, "Iteration limit (samples drawn).", lo=1, hi=10_000_000)
    time_limit_s: float = setting(10.0, "Wall-clock limit, checked at every sample and every "
                                  "step of a connect.", unit="s", lo=0.0, lo_open=True,
                                  hi=3600.0)
    local_bias: float = setting(0.75, "RRT-Connect only: probability of sampling near a node "
                                "of the smaller tree.", lo=0.0, hi=1.0)
    local_sigma: float = setting(0.5, "Standard deviation per joint of those samples.",
                                 unit="rad", lo=0.0, lo_open=True, hi=2 * math.pi)
    restart_iterations: int = setting(0, "RRT-Connect: 0, or the samples of a first round; a "
                                      "round that ends without a path is dropped and the "
                                      "search starts again from fresh trees with twice the "
                                      "samples (run times on narrow passages are "
                                      "heavy-tailed).", lo=0, hi=10_000_000)
    dd_radius: float = setting(1.0, "RRT-Connect, compiled search only: dynamic domain "
                               "(Yershova et al. 2005); 0 is off, else a node whose "
                               "extension was blocked accepts only the uniform samples "
                               "within this distance (L2) of it.", unit="rad", lo=0.0,
                               hi=2 * math.pi)
    sample_margin: float = setting(0.0, "RRT-Connect: 0, or draw the uniform samples in the "
                                   "box the start and goals span, widened by this much per "
                                   "joint and cut to the joint limits (local samples may "
                                   "leave it).", unit="rad", lo=0.0, hi=4 * math.pi)
    compiled: bool = setting(True, "RRT-Connect only: run the search loop in compiled code "
                             "(same certified edge checks); false runs the Python reference "
                             "implementation.")
    seed: int = setting(0, "Seed of the random generator when plan() is given none (runs "
                        "replay exactly).", lo=0, hi=2**63 - 1)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`plan`.

    Attributes:
        status: a :class:`PlanStatus`.
        path: (N, 6) waypoints, rad, from start to goals[goal_index]; (0, 6) on failure.
        iterations: samples drawn.
        tree_sizes: (start tree, goal tree) node counts.
        planning_time_s: wall-clock time of the call, s.
        reason: "" on success; otherwise what went wrong (which link hits which
            obstacle, or the best distance reached).
        best_distance: smallest remaining gap between the trees (rad, L2); 0 on success.
        goal_index: index of the goal reached in the goal set, or -1.
        n_checks: configurations bounded by the collision checker during the call.
        settings: the settings used.
    """

    status: PlanStatus
    path: np.ndarray
    iterations: int
    tree_sizes: tuple[int, ...]
    planning_time_s: float
    reason: str
    best_distance: float
    goal_index: int
    n_checks: int
    settings: PlannerSettings = field(default_factory=PlannerSettings)

    @property
    def success(self) -> bool:
        return self.status is PlanStatus.SUCCESS


def _as_goal_set(goal: np.ndarray) -> np.ndarray:
    goals = np.atleast_2d(np.asarray(goal, dtype=float))
    if goals.ndim != 2 or goals.shape[1] != 6 or len(goals) == 0 or not np.all(np.isfinite(goals)):
        raise UrrrtError(
            f"goal must be (6,) or (k, 6) finite joint angles in rad, got shape {goals.shape}"
        )
    return goals


def sample_box(lo: np.ndarray, hi: np.ndarray, start: np.ndarray, goals: np.ndarray,
               margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The box of the uniform samples: the one ``start`` (6,) and ``goals`` (k, 6) span,
    widened by ``margin`` (rad) per joint and cut to the limits ``lo``, ``hi`` (6,), rad.

    A UR joint has 4 pi of range, so every configuration has 2 pi copies on the wrist
    and base joints that a tree otherwise fills as well; a path only needs a joint beyond
    its endpoints' span to get around something.  The box only shapes the samples:
    local samples around a node are not cut to it, so a tree can still leave it, and
    every edge is certified as before.
    """
    ends = np.vstack([start, goals])
    return (np.maximum(lo, ends.min(axis=0) - margin),
            np.minimum(hi, ends.max(axis=0) + margin))


def _why_invalid(scene, checker, q: np.ndarray) -> str:
    """Why the end q (6,) rad of a motion is invalid ("" when valid): outside the limits,
    in collision, or one solid wholly inside another (:mod:`urrrt.collision.containment`;
    a certified motion cannot leave that state, so only the ends are tested)."""
    if not checker.is_valid(q):
        return scene.explain(q)
    inside = contained(scene, q)
    if inside:
        return ("one solid inside another (surfaces apart, so the collision check passes; "
                "no motion can get out): " + "; ".join(str(c) for c in inside))
    return ""


def plan(
    scene,
    start: np.ndarray,
    goal: np.ndarray,
    settings: PlannerSettings | None = None,
    rng: np.random.Generator | int | None = None,
    progress: Callable[[dict], None] | None = None,
) -> PlanResult:
    """Plan a collision-free joint-space path on a :class:`urrrt.collision.scene.Scene`.

    Args:
        scene: robot, obstacles, padding.
        start: (6,) start configuration, rad.
        goal: (6,) goal or (k, 6) goal set, rad.  The path ends *exactly* at one of
            them (a joint shifted by 2 pi is a different configuration).
        settings: :class:`PlannerSettings`.
        rng: a Generator, or a seed; None means ``settings.seed`` (runs replay by default).
        progress: optional callback, called with a dict (iterations, tree_sizes,
            best_distance) during long searches.

    Returns:
        :class:`PlanResult`.  Every edge of a successful path was certified free by
        :meth:`urrrt.collision.scene.Scene.check_motion`.
    """
    settings = settings or PlannerSettings()
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(settings.seed if rng is None else rng)
    checker = scene.checker  # built (and its kernels loaded) once per scene, not timed
    if settings.compiled and settings.algorithm == "rrt_connect":
        checker.load_kernels()  # once per process, not timed
    t0 = time.perf_counter()
    start = np.asarray(start, dtype=float).reshape(-1)
    if start.shape != (6,) or not np.all(np.isfinite(start)):
        raise UrrrtError(f"start must be 6 finite joint angles in rad, got {start!r}")
    goals = _as_goal_set(goal)

    def configs() -> int:  # the compiled fast path counts its configurations separately
        return checker.stats.configs + checker.fast_configs

    configs0 = configs()
    empty = np.zeros((0, 6))

    def fail(status: PlanStatus, reason: str, it=0, sizes=(0, 0), best=np.inf) -> PlanResult:
        return PlanResult(
            status,
            empty,
            it,
            sizes,
            time.perf_counter() - t0,
            reason,
            best,
            -1,
            configs() - configs0,
            settings,
        )

    start_why = _why_invalid(scene, checker, start)
    if start_why:
        return fail(PlanStatus.START_INVALID, "start is invalid: " + start_why)
    goal_why = [_why_invalid(scene, checker, g) for g in goals]
    valid_goals = [g for g, why in zip(goals, goal_why, strict=True) if not why]
    if not valid_goals:
        reasons = "; ".join(f"goal {i}: {why}" for i, why in enumerate(goal_why))
        return fail(PlanStatus.GOAL_INVALID, "no goal is valid: " + reasons)
    vgoals = np.array(valid_goals)

    lo, hi = scene.robot.q_lower, scene.robot.q_upper
    box = None
    if settings.algorithm == "rrt_connect" and settings.sample_margin > 0.0:
        box = lo, hi = sample_box(lo, hi, start, vgoals, settings.sample_margin)

    def sample(r: np.random.Generator) -> np.ndarray:
        return r.uniform(lo, hi)

    common = dict(
        sample=sample,
        check_motion=checker.check_motion,
        step_size=settings.step_size,
        rng=rng,
    )
    if settings.algorithm == "rrt":
        raw = rrt(start, vgoals, goal_bias=settings.goal_bias, max_iter=int(settings.max_iter),
                  time_limit_s=settings.time_limit_s, progress=progress, **common)
    else:
        def one_round(max_iter: int, time_limit_s: float,
                      report: Callable[[dict], None] | None) -> TreeResult:
            if settings.compiled:
                return compiled_rrt_connect(
                    checker, start, vgoals, step_size=settings.step_size, max_iter=max_iter,
                    time_limit_s=time_limit_s, rng=rng, progress=report,
                    local_bias=settings.local_bias, local_sigma=settings.local_sigma,
                    dd_radius=settings.dd_radius, sample_box=box)
            return rrt_connect(start, vgoals, local_bias=settings.local_bias,
                               local_sigma=settings.local_sigma, max_iter=max_iter,
                               time_limit_s=time_limit_s, progress=report, **common)

        raw = with_restarts(one_round, max_iter=int(settings.max_iter),
                            time_limit_s=settings.time_limit_s,
                            first_round=int(settings.restart_iterations), progress=progress)
    if raw.path is None:
        status = PlanStatus(raw.failure)
        what, hint = {
            PlanStatus.TIMEOUT: (f"time limit of {settings.time_limit_s:g} s reached",
                                 "a longer time_limit_s"),
            PlanStatus.MAX_ITER: (f"iteration limit of {settings.max_iter} reached",
                                  "a longer time_limit_s"),
            PlanStatus.MAX_NODES: (f"tree size limit of {MAX_NODES} nodes reached (a memory "
                                   "bound)", "a larger step_size"),
        }[status]
        reason = (
            f"{what} after {raw.iterations} iterations; trees {raw.tree_sizes}; best "
            f"remaining gap {raw.best_distance:.3f} rad (try {hint}, less padding, or check "
            "the goal is reachable)"
        )
        return fail(status, reason, raw.iterations, raw.tree_sizes, raw.best_distance)
    path = raw.path
    gi = int(np.argmin(np.abs(goals - path[-1]).max(axis=1)))
    path[-1] = goals[gi]
    path[0] = start
    return PlanResult(
        PlanStatus.SUCCESS,
        path,
        raw.iterations,
        raw.tree_sizes,
        time.perf_counter() - t0,
        "",
        0.0,
        gi,
        configs() - configs0,
        settings,
    )


__all__ = [
    "PlanResult",
    "PlanStatus",
    "PlannerSettings",
    "plan",
    "rrt",
    "rrt_connect",
    "ALGORITHMS",
    "MIN_STEP_SIZE",
]
