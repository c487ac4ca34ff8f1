"""How planning scales with the obstacle count: table problems with 10, 100, 1000 more boxes.

Each table problem keeps its start, goal and obstacles and gets ``n`` small boxes (2 to 5
cm) resting on its table top, seeded.  Boxes closer than ``END_CLEARANCE`` beyond the
padding to the arm at the start or the goal are dropped, so the same start/goal pairs stay
valid with room to leave and reach them, and the scene with ``n``
boxes holds the first ``n`` of one list: each count adds boxes to the one before.  Per
count, the table reports the median time to build the scene (the Scene and its motion
checker, the robot's own packs already cached), the median time of planning plus
shortcutting, and both as a ratio to the smallest count.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from urrrt.bench.runner import BenchSettings, urrrt_runner
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box
from urrrt.io.problems import Problem
from urrrt.kinematics.robot import Robot

log = logging.getLogger(__name__)

#: Box counts of ``urrrt bench --scaling``.
SCALING_COUNTS = (10, 100, 1000)
#: Table top of the public table problems, m (the top of their 5 cm table at z = -0.055).
TABLE_TOP = -0.03
#: Half side of the square of the table top the boxes are put on, m, and the radius
#: around the robot's base kept clear.
TABLE_HALF, BASE_CLEAR = 0.75, 0.15
#: Least clearance (m, beyond the padding) of every added box from the arm at the start
#: and the goal: the problems keep room to leave and reach them.
END_CLEARANCE = 0.05


@dataclass(frozen=True)
class ScalingRow:
    """One count of boxes, over all problems and seeds.

    Attributes:
        n_boxes: added boxes.
        scene_time_s: median time to build the Scene and its checker, s.
        plan_time_s: median time of planning plus shortcutting, s.
        solved: runs that found a path, of ``runs``.
        runs: problems x seeds.
    """

    n_boxes: int
    scene_time_s: float
    plan_time_s: float
    solved: int
    runs: int


def table_boxes(problem: Problem, robot: Robot, n: int, padding: float,
                rng: np.random.Generator) -> tuple[Box, ...]:
    """``n`` boxes on the table top, each at least ``padding + END_CLEARANCE`` m from the
    arm at the problem's start and goal; the first ``k`` of them are the boxes of any
    smaller count k."""
    out: list[Box] = []
    chunk, made = max(64, n // 4), 0
    while len(out) < n:
        size = rng.uniform(0.02, 0.05, (chunk, 3))
        r = np.sqrt(rng.uniform(0.0, 1.0, chunk)) * TABLE_HALF * np.sqrt(2.0)
        phi = rng.uniform(-np.pi, np.pi, chunk)
        xy = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        yaw = rng.uniform(-np.pi, np.pi, chunk)
        keep = (np.abs(xy).max(axis=1) < TABLE_HALF) & (r > BASE_CLEAR)
        cand = [
            Box(f"clutter{made + k}", center=(float(x), float(y), TABLE_TOP + s[2] / 2),
                size=tuple(float(v) for v in s), rpy=(0.0, 0.0, float(w)))
            for k, ((x, y), s, w) in enumerate(zip(xy[keep], size[keep], yaw[keep], strict=True))
        ]
        made += len(cand)
        probe = Scene(robot, tuple(cand), padding + END_CLEARANCE)
        hit = {c.second for q in (problem.start, problem.goal) for c in probe.contacts(q)}
        out += [b for b in cand if b.name not in hit]
    return tuple(out[:n])


def run_scaling(problems: Sequence[Problem], robot: Robot, settings: BenchSettings,
                counts: Sequence[int] = SCALING_COUNTS, seed: int = 0) -> list[ScalingRow]:
    """:class:`ScalingRow` per count of boxes for ``problems`` (planned on ``robot``).

    Each problem's boxes come from ``np.random.default_rng([seed, index])``; each count
    plans every problem with seeds ``0 .. settings.seeds - 1``.
    """
    runner = urrrt_runner(settings)
    boxes = [table_boxes(p, robot, max(counts), settings.padding,
                         np.random.default_rng([seed, i])) for i, p in enumerate(problems)]
    if settings.warmup and problems:
        runner(Scene(robot, problems[0].obstacles, settings.padding), problems[0], 0)
    rows = []
    for n in counts:
        scene_s, plan_s, solved = [], [], 0
        for problem, extra in zip(problems, boxes, strict=True):
            t0 = time.perf_counter()
            scene = Scene(robot, tuple(problem.obstacles) + extra[:n], settings.padding)
            scene.checker  # noqa: B018 - the checker is part of the scene's cost
            scene_s.append(time.perf_counter() - t0)
            for s in range(settings.seeds):
                out = runner(scene, problem, s)
                plan_s.append(out.plan_time_s)
                solved += out.success
        rows.append(ScalingRow(n, statistics.median(scene_s), statistics.median(plan_s),
                               solved, len(plan_s)))
        log.info("scaling: %d boxes, scene %.3f s, plan %.4f s", n, rows[-1].scene_time_s,
                 rows[-1].plan_time_s)
    return rows


def format_scaling(rows: Sequence[ScalingRow]) -> str:
    """The rows as a markdown table, with ratios to the first row."""
    lines = [
        "## Scaling with the obstacle count (table problems + small boxes)",
        "",
        "| boxes | scene build (median) | x | plan + shortcut (median) | x | solved |",
        "|---|---|---|---|---|---|",
    ]
    s0, p0 = rows[0].scene_time_s, rows[0].plan_time_s
    for r in rows:
        lines.append(
            f"| {r.n_boxes} | {1000 * r.scene_time_s:.1f} ms | {r.scene_time_s / s0:.2f} | "
            f"{1000 * r.plan_time_s:.1f} ms | {r.plan_time_s / p0:.2f} | {r.solved}/{r.runs} |"
        )
    return "\n".join(lines) + "\n"
