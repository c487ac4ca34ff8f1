"""The whole job as explicit stages: load -> IK -> plan -> shortcut -> retime -> verify -> export.

Two inputs enter the same stages: a config (:func:`run`) and a MoveIt planning scene +
motion plan request with the robot they are for (:func:`run_moveit`, through
:func:`urrrt.io.moveit_input.moveit_config`: the same config, plus the robot already
loaded and the allowed-collision pairs of the scene's ACM).

Each run writes every output through :class:`urrrt.io.outdir.OutputDir`: into a
temporary folder next to ``out_dir``, renamed into place only when it is complete, so a
folder that looks like a result always is one, and only a folder urrrt wrote is ever
replaced.  On failure ``out_dir`` holds only ``report.json`` with ``"status": "failed"``
and the reason (a broken config raises before anything is written).

Outputs (see docs/tutorial.md): path.json, path.csv, trajectory.csv, trajectory.json,
scene.toml, program.script, program_servoj.script, joints.png, tool_path.png,
replay.html, report.json, and the marker .urrrt-output.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import logging
import math
import sys
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from urrrt.build import (
    build_obstacles,
    build_steps,
    build_tcp,
    build_tool,
    check_reach,
    load_robot,
    target_pose,
)
from urrrt.collision.scene import Scene
from urrrt.errors import SceneError, StageFailed, TrajectoryCollision, UrrrtError
from urrrt.io.config import Config, PoseConfig, load_config, to_toml, with_absolute_paths
from urrrt.io.export import save_path_csv, save_path_json, save_trajectory_csv, save_trajectory_json
from urrrt.io.files import atomic_write_text
from urrrt.io.legacy import load_legacy, looks_legacy
from urrrt.io.outdir import OutputDir
from urrrt.io.urscript import write_task_urscript, write_urscript
from urrrt.kinematics.robot import Robot
from urrrt.planning.goals import choose_start, explain_goal, select_goal, targets
from urrrt.planning.plan import plan
from urrrt.planning.shortcut import shortcut
from urrrt.timing.retime import retime
from urrrt.timing.verify import trajectory_clearance
from urrrt.transforms import path_length

log = logging.getLogger(__name__)

#: Packages whose versions go into report.json.
VERSIONED = ("urrrt", "pin", "coal", "numpy", "scipy", "toppra", "meshcat", "example-robot-data")


@dataclass(frozen=True)
class PipelineResult:
    """Outcome of :func:`run`.

    Attributes:
        status: "success" or "failed".
        reason: "" on success, else what failed and what to try.
        out_dir: the output folder.
        report: the content of report.json.
        plan: the :class:`urrrt.planning.plan.PlanResult` (None if planning was not reached).
        trajectory: the :class:`urrrt.timing.retime.Trajectory` (None unless retimed).
    """

    status: str
    reason: str
    out_dir: Path
    report: dict
    plan: object = None
    trajectory: object = None
    timings_s: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "success"

    @property
    def exit_code(self) -> int:
        return 0 if self.success else 1


def load_any(path: str | Path) -> Config:
    """A TOML config or a legacy input.txt (told apart by suffix, then content)."""
    return load_legacy(path) if looks_legacy(path) else load_config(path)


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _new_report(cfg: Config, extra: dict | None, read_s: float | None) -> tuple[dict, dict]:
    """report.json as it starts ("running"), and its timings dict (filled by the stages)."""
    timings: dict[str, float] = {} if read_s is None else {"read": read_s}
    report: dict = {"status": "running", "reason": "", "config_file": cfg.source,
                    "settings": _settings(cfg), "seed": cfg.planner.seed,
                    "versions": versions(), "timings_s": timings, **(extra or {})}
    return report, timings


def _settings(cfg: Config) -> dict:
    data = dataclasses.asdict(cfg)
    data.pop("source", None)
    return data


def _tqdm_progress(total: int, enabled: bool):
    """A planner progress callback drawing a tqdm bar on stderr, and its closer."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm  # only for a bar

    bar = tqdm(total=total, desc="plan", unit="it", file=sys.stderr, leave=False)

    def progress(info: dict) -> None:
        bar.n = min(int(info.get("iterations", bar.n)), total)
        sizes = info.get("tree_sizes", ())
        best = info.get("best_distance", math.inf)
        bar.set_postfix_str(f"trees {tuple(sizes)} best {best:.3f} rad", refresh=False)
        bar.refresh()

    return progress, bar.close


def run(config: Config | str | Path, out_dir: str | Path, progress: bool = True) -> PipelineResult:
    """Run every stage and write the outputs into ``out_dir``.

    Args:
        config: a :class:`Config` or a path to a TOML / legacy input.txt file.
        out_dir: output folder; created, or replaced as a whole if it holds an earlier
            urrrt plan output and nothing else (see :class:`urrrt.io.outdir.OutputDir`).
        progress: draw tqdm progress bars on stderr.

    Returns:
        :class:`PipelineResult` (failed stages are results with a reason).

    Raises:
        ConfigError: the config is invalid (nothing is written).
        OutputError: out_dir may not be written: it holds files urrrt did not write, is a
            symbolic link, the current folder or one of its parents, or another run is
            writing it (nothing is written).
    """
    cfg = config if isinstance(config, Config) else load_any(config)
    return _run(cfg, out_dir, progress)


def run_moveit(scene_file: str | Path, request_file: str | Path, robot: str | Path,
               out_dir: str | Path, *, srdf: str | Path | None = None,
               padding: float | None = None, progress: bool = True) -> PipelineResult:
    """Plan a MoveIt problem (a ``PlanningScene`` and a ``MotionPlanRequest`` YAML file)
    through the same stages as a config, and write the same outputs into ``out_dir``.

    The scene is taken as complete (no floor), the padding is MoveIt's default (0 m)
    unless given, the ACM's allowed pairs are dropped from the scene, a joint goal is
    used as given and a pose goal of tool0 or a link fixed to it is planned to any free
    IK branch (:mod:`urrrt.io.moveit_input`).  report.json gets a ``moveit`` section;
    scene.toml holds the problem as a config (without the ACM's allowed pairs).

    Args:
        scene_file, request_file: the two YAML files.
        robot: a built-in robot name or the URDF the problem was made for.
        out_dir: output folder (as :func:`run`).
        srdf: the robot's SRDF (its disabled self-collision pairs), or None.
        padding: safety margin between robot and obstacles, m (None:
            :data:`urrrt.io.moveit_input.MOVEIT_PADDING`, MoveIt's 0).
        progress: draw tqdm progress bars on stderr.

    Raises:
        RobotLoadError: the robot or SRDF cannot be loaded (nothing is written).
        ProblemError: a malformed file, a request whose joint names are not the robot's,
            a start or goal the robot cannot take; the message names the file and the
            field (nothing is written).
        OutputError: as :func:`run`.
    """
    from urrrt.io.moveit import read_motion_plan_request, read_planning_scene
    from urrrt.io.moveit_input import MOVEIT_PADDING, moveit_config

    t0 = time.perf_counter()
    padding = MOVEIT_PADDING if padding is None else padding
    scene = read_planning_scene(scene_file)
    loaded = Robot.load(robot, srdf=srdf)
    request = read_motion_plan_request(request_file, loaded.joint_names)
    job = moveit_config(loaded, scene, request, robot_spec=str(robot), srdf=srdf, padding=padding)
    return _run(job.config, out_dir, progress, robot=loaded, allowed=job.allowed,
                extra={"moveit": job.report}, read_s=time.perf_counter() - t0)


def _run(cfg: Config, out_dir: str | Path, progress: bool, *, robot: Robot | None = None,
         allowed: frozenset[frozenset[str]] = frozenset(), extra: dict | None = None,
         read_s: float | None = None) -> PipelineResult:
    """Every stage on a validated config; ``robot``: the config's robot, already loaded;
    ``allowed``: :attr:`Scene.allowed`; ``extra``: more report.json sections; ``read_s``:
    the time spent reading the input before (reported as the ``read`` timing)."""
    if cfg.steps:
        return _run_task(cfg, out_dir, progress, robot, allowed, extra, read_s)
    report, timings = _new_report(cfg, extra, read_s)
    state: dict = {}
    with OutputDir(out_dir, OUTPUT_KIND) as out:
        try:
            _stages(cfg, out.tmp, report, timings, state, progress, robot, allowed)
            report["status"] = "success"
        except StageFailed as exc:
            report["status"], report["reason"] = "failed", str(exc)
            out.clear()
        _write_report(out.tmp / "report.json", report)
        out.commit()
    return PipelineResult(report["status"], report["reason"], Path(out_dir), report,
                          state.get("plan"), state.get("trajectory"), timings)


def _stages(cfg: Config, tmp: Path, report: dict, timings: dict, state: dict,
            progress: bool, loaded: Robot | None, allowed: frozenset[frozenset[str]]) -> None:
    def stage(name: str):
        return _Timer(name, timings)

    with stage("load"):
        robot = loaded if loaded is not None else load_robot(cfg)
        check_reach(cfg, robot)
        obstacles = build_obstacles(cfg, robot)  # a config error (missing mesh file) raises
        try:
            scene = Scene(robot, obstacles, cfg.padding, build_tool(cfg), allowed)
        except SceneError as exc:
            raise StageFailed(f"scene: {exc}") from exc
        scene.checker  # noqa: B018 - build the motion checker (and load its kernels) here
    report["robot"] = {"name": robot.name, "urdf": str(robot.urdf_path),
                       "v_max_rad_s": robot.v_max.tolist(), "a_max_rad_s2": robot.a_max.tolist(),
                       "velocity_source": robot.velocity_source,
                       "acceleration_source": robot.acceleration_source}

    with stage("ik"):
        ends = {}
        for name in ("start", "goal"):
            pose = getattr(cfg, name)
            if pose.is_cartesian:
                ends[name] = targets(scene, name, T=target_pose(cfg, robot, pose))
            else:
                ends[name] = targets(scene, name, q=pose.q())
        report["ik"] = {n: {"cartesian": t.cartesian, "branches": t.summary(),
                            "n_goal_configs": len(t.configs)} for n, t in ends.items()}
        for t in ends.values():
            if t.failure():
                raise StageFailed(t.failure())
        start = choose_start(ends["start"], cfg.start.branch_choice())
        if start.failure():
            raise StageFailed(start.failure())
        q_start = start.configs[0]
        report["ik"]["start"]["chosen"] = start.why
        report["ik"]["start"]["q"] = q_start.tolist()
        goal_cfg = typing.cast(PoseConfig, cfg.goal)  # a single move has a goal (validated)
        ends["goal"] = select_goal(ends["goal"], q_start, goal_cfg.branch_choice())
        if ends["goal"].failure():
            raise StageFailed(ends["goal"].failure())
        report["ik"]["goal"]["n_goal_configs"] = len(ends["goal"].configs)

    callback, close = _tqdm_progress(cfg.planner.max_iter, progress)
    rng = np.random.default_rng(cfg.planner.seed)
    with stage("plan"):
        try:
            result = plan(scene, q_start, ends["goal"].configs, cfg.planner, rng, callback)
        finally:
            close()
    state["plan"] = result
    report["plan"] = {"status": result.status.value, "reason": result.reason,
                      "iterations": result.iterations, "tree_sizes": list(result.tree_sizes),
                      "planning_time_s": result.planning_time_s,
                      "best_distance_rad": _num(result.best_distance),
                      "n_checks": result.n_checks}
    if not result.success:
        raise StageFailed(f"planning failed ({result.status.value}): {result.reason}")
    branch, goal_why = explain_goal(ends["goal"], result.goal_index)
    report["ik"]["goal"]["chosen"] = goal_why
    report["ik"]["goal"]["chosen_branch"] = branch
    report["ik"]["goal"]["q"] = result.path[-1].tolist()

    with stage("shortcut"):
        path = result.path
        path = shortcut(scene, path, rng, cfg.shortcut).path
        report["path"] = {"waypoints_planned": len(result.path), "waypoints": len(path),
                          "length_planned_rad": path_length(result.path),
                          "length_rad": path_length(path)}

    with stage("retime"):
        try:
            traj = retime(robot, path, scene, cfg.retime)
        except UrrrtError as exc:
            raise StageFailed(f"retiming failed: {exc}") from exc
    state["trajectory"] = traj
    report["trajectory"] = {"duration_s": traj.duration_s, "rate_hz": traj.rate_hz,
                            "samples": len(traj.t), "method": traj.method,
                            "max_abs_qd_rad_s": np.abs(traj.qd).max(axis=0).tolist(),
                            "max_abs_qdd_rad_s2": np.abs(traj.qdd).max(axis=0).tolist()}

    with stage("verify"):
        try:
            report["clearance"] = trajectory_clearance(scene, traj)
        except TrajectoryCollision as exc:
            raise StageFailed(f"verification failed: {exc}") from exc

    with stage("export"):
        report["files"] = export(cfg, robot, scene, path, traj, tmp)


# ------------------------------------------------------------------- tasks
def _run_task(cfg: Config, out_dir: str | Path, progress: bool, loaded: Robot | None,
              allowed: frozenset[frozenset[str]], extra: dict | None,
              read_s: float | None) -> PipelineResult:
    """The stages of a task config (``[[steps]]``): load -> plan the steps -> retime ->
    verify -> export.  A failed stage writes nothing: ``out_dir`` is left as it was."""
    report, timings = _new_report(cfg, extra, read_s)
    state: dict = {}
    with OutputDir(out_dir, OUTPUT_KIND) as out:
        try:
            _task_stages(cfg, out.tmp, report, timings, state, loaded, allowed)
        except StageFailed as exc:
            log.info("task failed: %s", exc)
            return PipelineResult("failed", str(exc), Path(out_dir), {**report, "status":
                                  "failed", "reason": str(exc)}, state.get("task"), None,
                                  timings)
        report["status"] = "success"
        _write_report(out.tmp / "report.json", report)
        out.commit()
    return PipelineResult("success", "", Path(out_dir), report, state.get("task"),
                          state.get("trajectory"), timings)


def _task_stages(cfg: Config, tmp: Path, report: dict, timings: dict, state: dict,
                 loaded: Robot | None, allowed: frozenset[frozenset[str]]) -> None:
    from urrrt.planning.task import plan_task, retime_task, task_clearance  # tasks only

    def stage(name: str):
        return _Timer(name, timings)

    with stage("load"):
        robot = loaded if loaded is not None else load_robot(cfg)
        check_reach(cfg, robot)
        tcp = build_tcp(cfg)
        obstacles = build_obstacles(cfg, robot)
        try:
            scene = Scene(robot, obstacles, cfg.padding, build_tool(cfg), allowed)
        except SceneError as exc:
            raise StageFailed(f"scene: {exc}") from exc
        steps = build_steps(cfg, robot)
    report["robot"] = {"name": robot.name, "urdf": str(robot.urdf_path),
                       "tcp_pose_vector": tcp.pose_vector().tolist(),
                       "v_max_rad_s": robot.v_max.tolist(), "a_max_rad_s2": robot.a_max.tolist()}

    with stage("ik"):
        if cfg.start.is_cartesian:
            start = choose_start(targets(scene, "start", T=target_pose(cfg, robot, cfg.start)),
                                 cfg.start.branch_choice())
        else:
            start = targets(scene, "start", q=cfg.start.q())
        if start.failure():
            raise StageFailed(start.failure())
        q_start = start.configs[0]

    with stage("plan"):
        task = plan_task(scene, q_start, steps, tcp=tcp, planner=cfg.planner,
                         shortcut_settings=cfg.shortcut,
                         rng=np.random.default_rng(cfg.planner.seed))
    state["task"] = task
    report["steps"] = [_step_report(st) for st in task.steps]
    if not task.success:
        raise StageFailed(f"task failed at {task.reason}")

    with stage("retime"):
        try:
            timed = retime_task(task, cfg.retime)
        except UrrrtError as exc:
            raise StageFailed(f"retiming failed: {exc}") from exc
    traj = timed.trajectory
    state["trajectory"] = traj
    for st, (a, b), dev in zip(report["steps"], timed.ranges, timed.line_deviation, strict=True):
        st["samples"] = [a, b]
        st["t_s"] = [float(traj.t[a]), float(traj.t[b])]
        if dev is not None:
            st["line"]["max_sample_deviation_m"], st["line"]["max_sample_deviation_rad"] = dev
    report["trajectory"] = {"duration_s": traj.duration_s, "rate_hz": traj.rate_hz,
                            "samples": len(traj.t), "method": traj.method,
                            "tcp_speed_m_s": timed.tcp_speed_m_s,
                            "max_abs_qd_rad_s": np.abs(traj.qd).max(axis=0).tolist(),
                            "max_abs_qdd_rad_s2": np.abs(traj.qdd).max(axis=0).tolist()}

    with stage("verify"):
        try:
            clearances = task_clearance(task, timed)
        except UrrrtError as exc:
            raise StageFailed(f"verification failed: {exc}") from exc
    for st, c in zip(report["steps"], clearances, strict=True):
        if c:
            st["clearance"] = c
    moving = [c for c in clearances if c and c["min_trajectory_m"] is not None]
    best = min(moving, key=lambda c: c["min_trajectory_m"], default=None)
    report["clearance"] = {"min_trajectory_m": None if best is None else best["min_trajectory_m"],
                           "between": None if best is None else best["between"],
                           "padding_m": cfg.padding}

    with stage("export"):
        report["files"] = _export_task(cfg, robot, scene, task, timed, tmp)


def _step_report(st) -> dict:
    """The report.json section of one task step."""
    out: dict = {"index": st.index, "kind": st.kind, "label": st.label,
                 "status": "success" if st.success else "failed", "reason": st.reason,
                 "waypoints": len(st.path), "planning_time_s": st.planning_time_s,
                 "attached": [p.shape.name for p in st.scene.attached],
                 "q_end": st.path[-1].tolist()}
    if st.kind == "wait":
        out["wait_s"] = st.duration_s
    if st.line is not None:
        detail = st.detail
        out["line"] = {"T_start": st.line.T_0.tolist(), "T_goal": st.line.T_1.tolist(),
                       "length_m": st.line.length_m, "fraction_reached": detail.fraction_reached,
                       "max_deviation_m": detail.max_deviation_m,
                       "max_deviation_rad": detail.max_deviation_rad,
                       "bound_m": detail.settings.max_deviation_m,
                       "bound_rad": detail.settings.max_deviation_rad}
    elif st.detail is not None:
        out["plan"] = {"status": st.detail.status.value, "iterations": st.detail.iterations,
                       "planning_time_s": st.detail.planning_time_s}
    return out


def _export_task(cfg: Config, robot, scene, task, timed, out: Path) -> list[str]:
    """Write every output file of a task into ``out``; returns their names."""
    traj = timed.trajectory
    (out / "paths").mkdir()
    for st in task.steps:
        save_path_json(st.path, out / "paths" / f"step-{st.index}.json")
    save_path_json(task.path, out / "path.json")
    save_path_csv(task.path, out / "path.csv")
    save_trajectory_csv(traj, out / "trajectory.csv")
    save_trajectory_json(traj, out / "trajectory.json")
    atomic_write_text(out / "scene.toml", _scene_toml(cfg))
    if cfg.output.urscript:
        write_task_urscript(task, timed, out / "program.script", robot, title=cfg.title,
                            obstacle_names=scene.obstacle_names)
    if cfg.output.servoj:
        write_urscript(traj, out / "program_servoj.script", robot, style="servoj")
    if cfg.output.plots:
        from urrrt.viz.plots import plot_joints, plot_tool_path  # matplotlib: only when asked

        plot_joints(traj, robot, out / "joints.png")
        plot_tool_path(traj, robot, scene, out / "tool_path.png", tcp=task.tcp,
                       ranges=timed.ranges, labels=[st.label for st in task.steps])
    if cfg.output.replay:
        from urrrt.viz.viewer import write_replay_html  # meshcat: only when asked

        timeline = [(a, b, st.scene) for (a, b), st in zip(timed.ranges, task.steps, strict=True)]
        write_replay_html(scene, traj, task.path, out / "replay.html", timeline=timeline)
    names = [p.relative_to(out).as_posix() for p in sorted(out.rglob("*")) if p.is_file()]
    return names + ["report.json"]


def export(cfg: Config, robot, scene, path: np.ndarray, traj, out: Path) -> list[str]:
    """Write every output file into ``out``; returns their names."""

    save_path_json(path, out / "path.json")
    save_path_csv(path, out / "path.csv")
    save_trajectory_csv(traj, out / "trajectory.csv")
    save_trajectory_json(traj, out / "trajectory.json")
    atomic_write_text(out / "scene.toml", _scene_toml(cfg))
    if cfg.output.urscript:
        write_urscript(traj, out / "program.script", robot, style="movej", scene=scene)
    if cfg.output.servoj:
        write_urscript(traj, out / "program_servoj.script", robot, style="servoj")
    if cfg.output.plots:
        from urrrt.viz.plots import plot_joints, plot_tool_path  # matplotlib: only when asked

        plot_joints(traj, robot, out / "joints.png")
        plot_tool_path(traj, robot, scene, out / "tool_path.png")
    if cfg.output.replay:
        from urrrt.viz.viewer import write_replay_html  # meshcat: only when asked

        write_replay_html(scene, traj, path, out / "replay.html")
    return sorted(p.name for p in out.iterdir()) + ["report.json"]


def _scene_toml(cfg: Config) -> str:
    """The config as TOML, so ``urrrt show DIR`` rebuilds the same scene (its files named
    by absolute paths: scene.toml lies in DIR, not next to the config)."""
    return to_toml(with_absolute_paths(cfg), header=f"from {cfg.source}")


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class _Timer:
    def __init__(self, name: str, timings: dict):
        self.name, self.timings = name, timings

    def __enter__(self):
        self.t0 = time.perf_counter()
        log.info("stage %s", self.name)
        return self

    def __exit__(self, *exc) -> None:
        self.timings[self.name] = time.perf_counter() - self.t0


# ------------------------------------------------------------- file handling
#: The kind of output :func:`run` writes (recorded in the folder's marker).
OUTPUT_KIND = "plan"


def _write_report(path: Path, report: dict) -> None:
    path.write_text(json.dumps(report, indent=2, default=_json_default) + "\n", encoding="utf-8")


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def summary(result: PipelineResult) -> str:
    """The short text `urrrt plan` prints."""
    r = result.report
    lines = [f"status: {result.status}"]
    if not result.success:
        lines.append(f"reason: {result.reason}")
    if "plan" in r:
        lines.append(f"planning time: {r['plan']['planning_time_s']:.3f} s "
                     f"({r['plan']['iterations']} iterations)")
    if "path" in r:
        lines.append(f"path length: {r['path']['length_rad']:.3f} rad "
                     f"({r['path']['waypoints']} waypoints, "
                     f"{r['path']['length_planned_rad']:.3f} rad before shortcutting)")
    for st in r.get("steps", ()):
        line = f"step {st['index']} {st['label']}: {st['status']}"
        if "line" in st:
            line += (f" (line {st['line']['length_m'] * 1000:.0f} mm, deviation "
                     f"{st['line']['max_deviation_m'] * 1000:.2f} mm)")
        lines.append(line)
    if "trajectory" in r:
        lines.append(f"trajectory duration: {r['trajectory']['duration_s']:.3f} s")
    if "clearance" in r:
        c = r["clearance"]
        d = c["min_trajectory_m"]
        lines.append("minimum clearance: " + ("no obstacles" if d is None else
                     f"{d * 1000:.1f} mm ({c['between'][0]} - {c['between'][1]})"))
    ik_report = r.get("ik", {})
    for name in ("start", "goal"):
        q = ik_report.get(name, {}).get("q")
        if q is not None:
            lines.append(f"{name} joints: [{', '.join(f'{v:.1f}' for v in np.degrees(q))}] deg")
    if "chosen" in ik_report.get("goal", {}):
        lines.append(f"goal: {ik_report['goal']['chosen'].split('; dropped')[0]}")
    lines.append(f"output: {result.out_dir}")
    return "\n".join(lines)
