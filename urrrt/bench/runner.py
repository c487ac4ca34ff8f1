"""The planning benchmark: run planners on problems, verify the paths, write the results.

A run goes problem by problem.  Each robot (a name, or a URDF + SRDF) is loaded once
(:class:`RobotCache`).  For each problem a :class:`~urrrt.collision.scene.Scene`
is built once (its build time is reported, not counted as planning), then for
each seed the planner runs and its output is shortcut.  ``plan_time_s`` is the
wall time from the call of the planner until the shortcut path is ready.  Every
output is then re-checked independently (:func:`urrrt.timing.verify.verify_path`): dense exact
checks at <= 0.005 rad on the *unpadded* meshes, endpoints equal to the
problem's start and goal within 1e-6 rad, joint limits.

Problem files (``bench/README.md``, or a MotionBenchMaker folder of MoveIt YAML) are
read by :mod:`urrrt.io.problems`; the
summary is :mod:`urrrt.bench.summary`.  All joint values are rad, lengths m,
times s (the summary reports ms where it says so).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from urrrt.bench.outcome import Outcome, Runner
from urrrt.bench.summary import format_summary, summarise
from urrrt.collision.scene import DEFAULT_PADDING, Scene
from urrrt.errors import ProblemError, RetimeError, UrrrtError
from urrrt.io.files import atomic_write_text
from urrrt.io.moveit_input import MOVEIT_PADDING
from urrrt.io.outdir import OutputDir, safe_name
from urrrt.io.problems import Problem, check_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning.plan import PlannerSettings, plan
from urrrt.planning.shortcut import ShortcutSettings, shortcut
from urrrt.timing.retime import retime
from urrrt.timing.verify import DENSE_STEP, verify_path
from urrrt.transforms import path_length

log = logging.getLogger(__name__)

#: Planner name of the OMPL baseline rows.
OMPL_NAME = "ompl-rrtconnect"

COLUMNS = (
    "problem", "family", "planner", "seed", "success", "status", "plan_time_s",
    "shortcut_time_s", "path_length_rad", "n_waypoints", "checks", "valid", "invalid_reason",
    "load_time_s", "scene_time_s",
)
#: ``retime_time_s``: curve, its certified check (with the padding), TOPP-RA and sampling;
#: ``verify_time_s``: the trajectory's verification inside retime (limits, and the collision
#: proof on the unpadded scene, :func:`urrrt.timing.verify.verify_trajectory`), s.
RETIME_COLUMNS = ("retime_ok", "retime_time_s", "verify_time_s", "trajectory_duration_s",
                  "retime_error")


# ------------------------------------------------------------------ running
@dataclass(frozen=True)
class BenchSettings:
    """Settings of a benchmark run.

    Attributes:
        planner: urrrt planner algorithm ("rrt_connect" or "rrt").
        seeds: urrrt runs seeds 0..seeds-1 per problem.
        time_limit_s: planning time limit per run, s (urrrt and baseline).
        padding: scene padding used for planning, m; the same default as a config's
            ``padding`` (:data:`urrrt.collision.scene.DEFAULT_PADDING`).  MoveIt problems
            are meant to be planned with MoveIt's default, 0
            (:data:`urrrt.io.moveit_input.MOVEIT_PADDING`, what ``urrrt bench`` uses for
            a MotionBenchMaker folder).
        baseline: "ompl" or "none".
        baseline_seeds: baseline seeds per problem (None: same as ``seeds``).
        retime: also retime urrrt's paths with :func:`urrrt.timing.retime.retime`.
        warmup: run one untimed plan first (JIT compilation, caches), and with
            ``retime`` retime its path (the import of toppra).
        shortcut_iterations: random shortcut attempts after planning (None: the
            :class:`urrrt.planning.shortcut.ShortcutSettings` default).
    """

    planner: str = "rrt_connect"
    seeds: int = 3
    time_limit_s: float = 10.0
    padding: float = DEFAULT_PADDING
    baseline: str = "ompl"
    baseline_seeds: int | None = None
    retime: bool = False
    warmup: bool = True
    shortcut_iterations: int | None = None


class RobotCache:
    """Robots loaded once per (name or URDF, SRDF), each with the time its load took (s)."""

    def __init__(self) -> None:
        self._loaded: dict[tuple[str, str | None], tuple[Robot, float]] = {}

    def get(self, robot: str, srdf: str | Path | None = None) -> tuple[Robot, float]:
        """The robot :meth:`Robot.load` gives for ``robot`` (and ``srdf``), and its load time.

        Raises:
            RobotLoadError: as :meth:`Robot.load`.
        """
        key = (str(robot), None if srdf is None else str(srdf))
        if key not in self._loaded:
            t0 = time.perf_counter()
            loaded = Robot.load(robot, srdf=srdf)
            self._loaded[key] = (loaded, time.perf_counter() - t0)
        return self._loaded[key]

    def load_times(self) -> dict[str, float]:
        """Load time (s) of each robot, keyed ``<robot>`` or ``<robot> + <srdf file name>``."""
        return {(k if s is None else f"{k} + {Path(s).name}"): v[1]
                for (k, s), v in self._loaded.items()}


@dataclass(frozen=True)
class BenchReport:
    """Result of :func:`run_bench`: the rows (dicts keyed by :data:`COLUMNS`) and the summary."""

    rows: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)


def urrrt_runner(settings: BenchSettings) -> Runner:
    """The runner of urrrt's planner + shortcut with the library defaults, but for the
    algorithm, time limit and shortcut attempts the bench settings name."""
    psettings = PlannerSettings(algorithm=settings.planner, time_limit_s=settings.time_limit_s)
    ssettings = ShortcutSettings()
    if settings.shortcut_iterations is not None:
        ssettings = dataclasses.replace(ssettings, iterations=settings.shortcut_iterations)

    def run(scene: Scene, problem: Problem, seed: int) -> Outcome:
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        result = plan(scene, problem.start, problem.goal, psettings, rng=rng)
        path, t_short = np.asarray(result.path, dtype=float).reshape(-1, 6), 0.0
        if result.success:
            t1 = time.perf_counter()
            path = np.asarray(shortcut(scene, path, rng, ssettings).path, dtype=float)
            t_short = time.perf_counter() - t1
        elapsed = time.perf_counter() - t0
        status = result.status.name
        return Outcome(bool(result.success), status, path, elapsed, t_short,
                       result.n_checks)

    return run


#: The kind of output :func:`run_bench` writes (recorded in the folder's marker).
OUTPUT_KIND = "bench"


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` (its folder created first) through :func:`atomic_write_text`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)


def path_file_name(problem: Problem, planner: str, seed: int, baseline: bool) -> str:
    """The name of a run's file in ``paths/``: ``<problem>-<seed>.json`` for urrrt,
    ``<problem>-<seed>.<planner>.json`` for the baseline.

    Raises:
        OutputError: naming the problem file, when the name cannot be one file name
            (the problem name holds '/' or '..', is absolute, too long, ...).
    """
    safe_name(problem.name, f"{problem.source}: problem name")
    name = f"{problem.name}-{seed}" + (f".{planner}.json" if baseline else ".json")
    return safe_name(name, f"{problem.source}: file name of problem {problem.name!r}")


def write_results_csv(path: Path, rows: Sequence[dict], retime: bool) -> None:
    """Write the rows as CSV (columns :data:`COLUMNS`, plus :data:`RETIME_COLUMNS`), atomically."""
    columns = COLUMNS + (RETIME_COLUMNS if retime else ())
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _csv_value(row.get(k, "")) for k in columns})
    atomic_write(path, buf.getvalue())


def _csv_value(value: object) -> object:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return "" if not np.isfinite(value) else f"{value:.6g}"
    return value


def _retime_fields(robot: Robot, scene: Scene, path: np.ndarray) -> dict:
    t0 = time.perf_counter()
    try:
        traj = retime(robot, path, scene)
    except RetimeError as exc:
        return {"retime_ok": False, "retime_time_s": time.perf_counter() - t0,
                "verify_time_s": float("nan"), "trajectory_duration_s": float("nan"),
                "retime_error": str(exc)}
    total = time.perf_counter() - t0
    return {"retime_ok": True, "retime_time_s": total - traj.verify_time_s,
            "verify_time_s": traj.verify_time_s,
            "trajectory_duration_s": float(traj.duration_s), "retime_error": ""}


def _record(problem: Problem, planner: str, seed: int, out: Outcome, scene: Scene,
            load_time_s: float, scene_time_s: float) -> dict:
    row = {
        "problem": problem.name, "family": problem.family, "planner": planner, "seed": seed,
        "success": out.success, "status": out.status, "plan_time_s": out.plan_time_s,
        "shortcut_time_s": out.shortcut_time_s, "checks": out.checks,
        "load_time_s": load_time_s, "scene_time_s": scene_time_s,
        "path_length_rad": float("nan"), "n_waypoints": 0, "valid": False,
        "invalid_reason": "",
    }
    if out.success:
        check = verify_path(scene, out.path, problem.start, problem.goal)
        row.update(path_length_rad=path_length(out.path), n_waypoints=len(out.path),
                   valid=check.ok, invalid_reason=check.reason)
    return row


def run_bench(
    problems: Sequence[Problem],
    out_dir: str | Path,
    settings: BenchSettings = BenchSettings(),
    *,
    runner: Runner | None = None,
    baseline_runner: Runner | None = None,
    progress: Callable[[dict], None] | None = None,
    robots: RobotCache | None = None,
) -> BenchReport:
    """Run the benchmark and write ``results.csv``, ``paths/``, ``summary.json``, ``summary.md``.

    The output folder is written through :class:`urrrt.io.outdir.OutputDir`: built in a
    temporary folder and renamed into place when the run is complete; an existing folder is
    replaced only if it holds an earlier bench output and nothing else.

    Args:
        problems: the problems (see :func:`load_problems`).
        out_dir: output folder.
        settings: see :class:`BenchSettings`.
        runner: urrrt's runner (default :func:`urrrt_runner` of ``settings``).
        baseline_runner: the baseline's runner (default: OMPL RRTConnect when
            ``settings.baseline == "ompl"``, none for "none").
        progress: called with each finished row (dict), e.g. to drive a progress bar.
        robots: robots loaded already (e.g. to read an MBM folder); the others are
            loaded into it.

    Raises:
        UrrrtError: bad settings, a problem whose robot or scene cannot be built, or
            whose start or goal is outside the robot's joint limits.
        OutputError: a problem name that cannot be a file name (it holds '/', '..', ...),
            or an ``out_dir`` that may not be written (see :class:`OutputDir`).  Nothing
            is written then.
    """
    if settings.seeds < 1:
        raise UrrrtError(f"seeds must be >= 1, got {settings.seeds}")
    if not settings.time_limit_s > 0:
        raise UrrrtError(f"time limit must be > 0 s, got {settings.time_limit_s}")
    if settings.baseline not in ("ompl", "none"):
        raise UrrrtError(f"baseline must be 'ompl' or 'none', got {settings.baseline!r}")
    runner = runner or urrrt_runner(settings)
    if baseline_runner is None and settings.baseline == "ompl":
        from urrrt.bench.ompl import ompl_runner

        baseline_runner = ompl_runner(settings.time_limit_s)
    padding = float(settings.padding)
    n_base = settings.seeds if settings.baseline_seeds is None else settings.baseline_seeds
    jobs = [(f"urrrt-{settings.planner}", runner, settings.seeds)]
    if baseline_runner is not None and n_base > 0:
        jobs.append((OMPL_NAME, baseline_runner, n_base))
    for problem in problems:  # before any work: the longest file name of each problem
        for i, (planner, _, n_seeds) in enumerate(jobs):
            path_file_name(problem, planner, n_seeds - 1, i > 0)

    with OutputDir(out_dir, OUTPUT_KIND) as out:
        robots = robots if robots is not None else RobotCache()
        prepared = [_prepare(problem, robots, padding) for problem in problems]
        out.path("paths").mkdir()
        rows: list[dict] = []
        warmup_s = None
        for problem, robot, load_time_s, scene, scene_time_s in prepared:
            if settings.warmup and warmup_s is None:
                t0 = time.perf_counter()
                first = runner(scene, problem, 0)
                if settings.retime and first.success:  # imports toppra (0.6 s) untimed
                    _retime_fields(robot, scene, first.path)
                warmup_s = time.perf_counter() - t0
            for i, (planner, run, n_seeds) in enumerate(jobs):
                for seed in range(n_seeds):
                    outcome = run(scene, problem, seed)
                    row = _record(problem, planner, seed, outcome, scene, load_time_s,
                                  scene_time_s)
                    if outcome.success:
                        name = path_file_name(problem, planner, seed, i > 0)
                        atomic_write(out.path("paths", name),
                                     json.dumps({"path": outcome.path.tolist()}))
                        if settings.retime and i == 0:
                            row.update(_retime_fields(robot, scene, outcome.path))
                    rows.append(row)
                    if progress is not None:
                        progress(row)
        write_results_csv(out.path("results.csv"), rows, settings.retime)
        meta = {
            "planner": jobs[0][0], "baseline": OMPL_NAME if len(jobs) > 1 else None,
            "seeds": settings.seeds, "baseline_seeds": n_base if len(jobs) > 1 else 0,
            "time_limit_s": settings.time_limit_s,
            "padding_m": padding, "padding_note": _padding_note(problems, padding),
            "validation_step_rad": DENSE_STEP, "n_problems": len(problems),
            "load_time_s": robots.load_times(), "warmup_s": warmup_s,
            "scene_time_s": [item[4] for item in prepared],
        }
        summary = summarise(rows, meta)
        atomic_write(out.path("summary.json"),
                     json.dumps(summary, indent=1, default=_json_default))
        atomic_write(out.path("summary.md"), format_summary(summary))
        out.commit()
    return BenchReport(rows, summary)


def _padding_note(problems: Sequence[Problem], padding: float) -> str:
    """What the summary's header line says of the padding ("" for JSON problems)."""
    if problems and all(p.source.suffix == ".yaml" for p in problems):
        return ("MoveIt's default for MoveIt problems" if padding == MOVEIT_PADDING
                else "MoveIt problems, padded as asked")
    return ""


def _prepare(problem: Problem, robots: RobotCache, padding: float) -> tuple:
    """(problem, robot, load_time_s, scene, scene_time_s): every scene is built before any
    run, so a problem that cannot become a scene stops the bench before it writes anything.

    Raises:
        UrrrtError: naming the problem file, when its robot or scene cannot be built.
        ProblemError: its start or goal is outside the robot's joint limits.
    """
    try:
        robot, load_time_s = robots.get(problem.robot, problem.srdf)
        check_problem(problem, robot)
        t0 = time.perf_counter()
        scene = Scene(robot, problem.obstacles, padding, allowed=problem.allowed)
        _ = scene.checker  # building the motion checker is part of building the scene
    except ProblemError:
        raise
    except UrrrtError as exc:
        raise UrrrtError(f"{problem.source}: problem {problem.name!r}: {exc}") from exc
    return problem, robot, load_time_s, scene, time.perf_counter() - t0


def _json_default(value: object) -> object:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"cannot serialise {type(value).__name__}")
