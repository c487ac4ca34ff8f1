"""How planning scales with the obstacle count: table problems with 10, 100, 1000 primitives.

Two series, each over the same table problems and seeds:

* ``boxes``: each table problem keeps its start, goal and obstacles and gets ``n`` small
  boxes (2 to 5 cm) resting on its table top, seeded.  Boxes closer than
  ``END_CLEARANCE`` beyond the padding to the arm at the start or the goal are dropped, so
  the same start/goal pairs stay valid with room to leave and reach them, and the scene
  with ``n`` boxes holds the first ``n`` of one list: each count adds boxes to the one
  before.  More boxes cover more of the table, so the problem itself changes.
* ``split``: the smallest count's boxes, each split into ``n / smallest`` sub-boxes that
  tile it exactly (:func:`split_box`): ``n`` primitives describing the same union of
  solids, so the same free space (padding included: a Minkowski sum with the padding ball
  distributes over the union) and the same problem; only the number of primitives grows,
  as when a cell comes from CAD or a point cloud.

Per series and count, the table reports the median time to build the scene (the Scene and
its motion checker, the robot's own packs already cached), the median time of planning
plus shortcutting, both as a ratio to the smallest count (and the median of the per-run
ratios, each run against the same problem and seed at the smallest count), the median CPU
time per bounded configuration (plan + shortcut CPU over the configurations the checker
bounded); :func:`write_scaling_csv` writes each run.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import logging
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from urrrt.bench.runner import BenchSettings, urrrt_runner
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box
from urrrt.errors import InvalidArgument
from urrrt.io.problems import Problem
from urrrt.kinematics.robot import Robot
from urrrt.transforms import pose_from_xyz_rpy

log = logging.getLogger(__name__)

#: Box counts of ``urrrt bench --scaling``.
SCALING_COUNTS = (10, 100, 1000)
#: The series of ``urrrt bench --scaling``: more boxes; the same boxes in more pieces.
SCALING_SERIES = ("boxes", "split")
#: Table top of the public table problems, m (the top of their 5 cm table at z = -0.055).
TABLE_TOP = -0.03
#: Half side of the square of the table top the boxes are put on, m, and the radius
#: around the robot's base kept clear.
TABLE_HALF, BASE_CLEAR = 0.75, 0.15
#: Least clearance (m, beyond the padding) of every added box from the arm at the start
#: and the goal: the problems keep room to leave and reach them.
END_CLEARANCE = 0.05


@dataclass(frozen=True)
class ScalingRun:
    """One plan + shortcut of one problem and seed in one scene of a series.

    Attributes:
        series: ``"boxes"`` or ``"split"``.
        n_boxes: added primitives.
        problem: the problem's name.  seed: the planner's seed.
        success: a path was found.
        plan_time_s: wall time of planning plus shortcutting, s.
        cpu_time_s: process CPU time of the same, s.
        configs: configurations the checker bounded during it.
    """

    series: str
    n_boxes: int
    problem: str
    seed: int
    success: bool
    plan_time_s: float
    cpu_time_s: float
    configs: int


@dataclass(frozen=True)
class ScalingRow:
    """One count of primitives of one series, over all problems and seeds.

    Attributes:
        n_boxes: added primitives (boxes, or sub-boxes of the smallest count's boxes).
        scene_time_s: median time to build the Scene and its checker, s.
        plan_time_s: median time of planning plus shortcutting, s.
        solved: runs that found a path, of ``runs``.
        runs: problems x seeds.
        series: ``"boxes"`` or ``"split"``.
        cpu_per_config_s: median over the runs of CPU time per bounded configuration, s.
        configs: median bounded configurations per run.
        plan_ratio_paired: median over the runs of the plan time over the same problem's
            and seed's plan time at the series' first count.
    """

    n_boxes: int
    scene_time_s: float
    plan_time_s: float
    solved: int
    runs: int
    series: str = "boxes"
    cpu_per_config_s: float = float("nan")
    configs: float = float("nan")
    plan_ratio_paired: float = float("nan")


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


def split_box(box: Box, k: int) -> tuple[Box, ...]:
    """``k`` boxes that tile ``box`` exactly (their union is the box, their interiors are
    disjoint): the box is cut across its longest side at the fraction ``k1 / k``
    (``k1 = k // 2``) and the two parts are split into ``k1`` and ``k - k1`` boxes, the same
    way.  Each sub-box keeps the box's orientation and is named ``<name>.<j>``; one piece
    is the box itself.  Exact up to the rounding of the world centres (about 1e-16 m).

    Raises:
        InvalidArgument: k is not a positive integer.
    """
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise InvalidArgument(f"split_box: the number of pieces must be an integer >= 1, "
                              f"got {k!r}")
    if k == 1:
        return (box,)
    half = 0.5 * np.asarray(box.size, dtype=float)
    pieces: list[tuple[np.ndarray, np.ndarray]] = []

    def cut(lo: np.ndarray, hi: np.ndarray, n: int) -> None:
        if n == 1:
            pieces.append((lo, hi))
            return
        n1 = n // 2
        ax = int(np.argmax(hi - lo))
        at = lo[ax] + (hi[ax] - lo[ax]) * n1 / n
        hi1, lo2 = hi.copy(), lo.copy()
        hi1[ax] = lo2[ax] = at
        cut(lo, hi1, n1)
        cut(lo2, hi, n - n1)

    cut(-half, half, int(k))
    T = pose_from_xyz_rpy(box.center, box.rpy)
    return tuple(
        Box(f"{box.name}.{j}", center=tuple(float(v) for v in T[:3, :3] @ (0.5 * (lo + hi))
                                             + T[:3, 3]),
            size=tuple(float(v) for v in hi - lo), rpy=tuple(box.rpy))
        for j, (lo, hi) in enumerate(pieces)
    )


@dataclass(frozen=True)
class ScalingReport:
    """What :func:`run_scaling` measured: a row per series and count, and every run."""

    rows: tuple[ScalingRow, ...]
    runs: tuple[ScalingRun, ...]


def run_scaling(problems: Sequence[Problem], robot: Robot, settings: BenchSettings,
                counts: Sequence[int] = SCALING_COUNTS, seed: int = 0,
                series: Sequence[str] = SCALING_SERIES) -> ScalingReport:
    """:class:`ScalingRow` per series and count for ``problems`` (planned on ``robot``).

    Each problem's boxes come from ``np.random.default_rng([seed, index])``; each scene
    plans every problem with seeds ``0 .. settings.seeds - 1``.  The ``split`` series
    splits the ``counts[0]`` boxes of each problem into ``n // counts[0]`` pieces each; its
    first count is the same scenes as the ``boxes`` series' first count, whose runs it
    shares when both series run.  A problem's scenes (every series and count) are planned
    back to back, problem after problem, so that a change of the machine's load during the
    run falls on all counts alike.

    Raises:
        InvalidArgument: an unknown series, or a ``split`` count that is not a multiple of
            the first count.
    """
    unknown = [s for s in series if s not in SCALING_SERIES]
    if unknown or not series:
        raise InvalidArgument(f"scaling series must be some of {', '.join(SCALING_SERIES)}, "
                              f"got {list(series)}")
    base = counts[0]
    if "split" in series and any(n % base for n in counts):
        raise InvalidArgument(f"the split series needs every count to be a multiple of the "
                              f"first ({base}), got {list(counts)}")
    runner = urrrt_runner(settings)
    boxes = [table_boxes(p, robot, max(counts), settings.padding,
                         np.random.default_rng([seed, i]))
             for i, p in enumerate(problems)]
    if settings.warmup and problems:
        runner(Scene(robot, problems[0].obstacles, settings.padding), problems[0], 0)
    shared = "boxes" in series  # the split series' first count is the boxes' first count
    cells = [(name, n) for name in series for n in counts
             if not (name == "split" and n == base and shared)]
    scene_s: dict[tuple[str, int], list[float]] = {c: [] for c in cells}
    runs: list[ScalingRun] = []
    for problem, extra in zip(problems, boxes, strict=True):
        # every scene of a problem back to back: a change of the machine's load hits all
        # counts alike instead of the later ones
        for name, n in cells:
            if name == "boxes":
                added = extra[:n]
            else:
                added = tuple(b for box in extra[:base] for b in split_box(box, n // base))
            t0 = time.perf_counter()
            scene = Scene(robot, tuple(problem.obstacles) + added, settings.padding)
            checker = scene.checker  # the checker is part of the scene's cost
            scene_s[name, n].append(time.perf_counter() - t0)
            for s in range(settings.seeds):
                c0, cpu0 = checker.stats.configs + checker.fast_configs, time.process_time()
                out = runner(scene, problem, s)
                cpu = time.process_time() - cpu0
                configs = checker.stats.configs + checker.fast_configs - c0
                runs.append(ScalingRun(name, n, problem.name, s, out.success,
                                       out.plan_time_s, cpu, configs))
    if "split" in series and shared:
        runs += [dataclasses.replace(r, series="split") for r in runs
                 if r.series == "boxes" and r.n_boxes == base]
    rows: list[ScalingRow] = []
    for name in series:
        first = {(r.problem, r.seed): r.plan_time_s for r in runs
                 if r.series == name and r.n_boxes == base}
        for n in counts:
            mine = [r for r in runs if r.series == name and r.n_boxes == n]
            rows.append(ScalingRow(
                n, statistics.median(scene_s["boxes" if (name, n) not in scene_s else name, n]),
                statistics.median(r.plan_time_s for r in mine),
                sum(r.success for r in mine), len(mine), name,
                statistics.median(r.cpu_time_s / max(r.configs, 1) for r in mine),
                statistics.median(r.configs for r in mine),
                statistics.median(r.plan_time_s / first[r.problem, r.seed] for r in mine)))
            log.info("scaling %s: %d primitives, scene %.3f s, plan %.4f s", name, n,
                     rows[-1].scene_time_s, rows[-1].plan_time_s)
    return ScalingReport(tuple(rows), tuple(runs))


def format_scaling(rows: Sequence[ScalingRow]) -> str:
    """The rows as a markdown table, with ratios to the first row of each series."""
    lines = [
        "## Scaling with the obstacle count (table problems + small boxes)",
        "",
        "Series `boxes`: n boxes on the table (more boxes, a harder problem); `split`: the "
        "10-box scene's boxes each cut into n/10 sub-boxes that tile it (the same solids "
        "and free space, n primitives).",
        "",
        "| series | primitives | scene build (median) | x | plan + shortcut (median) | x "
        "| x paired | CPU per configuration (median) | x | configurations (median) | solved |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    first: dict[str, ScalingRow] = {}
    for r in rows:
        r0 = first.setdefault(r.series, r)
        lines.append(
            f"| {r.series} | {r.n_boxes} | {1000 * r.scene_time_s:.1f} ms | "
            f"{r.scene_time_s / r0.scene_time_s:.2f} | {1000 * r.plan_time_s:.1f} ms | "
            f"{r.plan_time_s / r0.plan_time_s:.2f} | {r.plan_ratio_paired:.2f} | "
            f"{1e6 * r.cpu_per_config_s:.1f} us | "
            f"{r.cpu_per_config_s / r0.cpu_per_config_s:.2f} | {r.configs:.0f} | "
            f"{r.solved}/{r.runs} |"
        )
    return "\n".join(lines) + "\n"


#: Columns of the scaling bench's ``results.csv``, one row per run.
SCALING_COLUMNS = ("series", "n_boxes", "problem", "seed", "success", "plan_time_s",
                   "cpu_time_s", "configs")


def write_scaling_csv(path: Path, runs: Sequence[ScalingRun]) -> None:
    """Write the runs as CSV (columns :data:`SCALING_COLUMNS`) to ``path``."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(SCALING_COLUMNS)
    for r in runs:
        writer.writerow([r.series, r.n_boxes, r.problem, r.seed, int(r.success),
                         f"{r.plan_time_s:.6f}", f"{r.cpu_time_s:.6f}", r.configs])
    path.write_text(buf.getvalue())
