"""Tests of the benchmark: problem files, the independent validation, a smoke run, the CLI.

The truth for validity is the problem set's own guarantees (bench/README.md):
start and goal are collision-free, the straight start->goal segment collides.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from urrrt.bench.runner import COLUMNS, BenchSettings, Outcome, RobotCache, run_bench
from urrrt.cli.main import main
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Sphere
from urrrt.errors import OutputError
from urrrt.io.outdir import MARKER, OutputDir
from urrrt.io.problems import (
    ProblemError,
    check_problem,
    load_mbm_problems,
    load_problem,
    load_problems,
)
from urrrt.kinematics.robot import Robot
from urrrt.timing.verify import verify_path

BENCH = Path(__file__).resolve().parents[1] / "bench" / "ur5"
#: One problem from each of three families, for the smoke runs.
SMOKE = ("table-000.json", "cage-000.json", "wall-000.json")


def smoke_problems():
    return [load_problem(BENCH / name) for name in SMOKE]


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def table(robot):
    problem = load_problem(BENCH / "table-000.json")
    return problem, Scene(robot, problem.obstacles, 0.0)


def _write(tmp_path: Path, data: object, name: str = "p.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


# ------------------------------------------------------------ problem files
def test_public_set_loads_with_families():
    problems = load_problems(BENCH)
    assert len(problems) == 60
    families = {p.family for p in problems}
    assert families == {"table", "shelf", "wall", "window", "cage", "clutter"}
    for p in problems:
        assert p.name == p.source.stem and p.start.shape == p.goal.shape == (6,)
        assert all(o.name for o in p.obstacles)


def test_problem_glob_and_limit():
    assert [p.name for p in load_problems(BENCH, "shelf-*.json", limit=2)] == [
        "shelf-000", "shelf-001"
    ]
    with pytest.raises(ProblemError, match="no problem file matches"):
        load_problems(BENCH, "nothing-*.json")


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda d: d.pop("goal"), "'goal'"),
        (lambda d: d.__setitem__("start", [0.0] * 5), "'start'"),
        (lambda d: d.__setitem__("start", [0.0] * 5 + ["x"]), "'start'"),
        (lambda d: d["obstacles"][1].pop("size"), "obstacles[1].'size'"),
        (lambda d: d["obstacles"][0].__setitem__("size", [1.0, -1.0, 1.0]), "obstacles[0].'size'"),
        (lambda d: d["obstacles"][0].__setitem__("type", "sphere"), "obstacles[0].'type'"),
        (lambda d: d.__setitem__("goall", 1), "'goall'"),
        (lambda d: d.pop("name"), "'name'"),
        (lambda d: d["obstacles"][0].__setitem__("size", [300.0, 20.0, 400.0]),
         "obstacles[0].'size' = [300.0, 20.0, 400.0] looks like millimetres"),
    ],
)
def test_malformed_problem_names_file_and_key(tmp_path, edit, key):
    data = json.loads((BENCH / "wall-000.json").read_text())
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(ProblemError) as err:
        load_problem(path)
    assert str(path) in str(err.value) and key in str(err.value)


def test_broken_json_names_file(tmp_path):
    path = _write(tmp_path, '{"name": "x", ')
    with pytest.raises(ProblemError, match="not valid JSON") as err:
        load_problem(path)
    assert str(path) in str(err.value)


# --------------------------------------------------------------- validation
def test_straight_path_is_rejected(table):
    problem, scene = table
    straight = np.array([problem.start, problem.goal])
    check = verify_path(scene, straight, problem.start, problem.goal)
    assert not check.ok and "collision" in check.reason


def test_validation_is_unpadded_and_catches_ends_and_limits(table, robot):
    problem, scene = table
    # A padded scene must be judged on the unpadded meshes: the last free state
    # before the straight segment's first collision is invalid only when padded.
    padded = scene.with_padding(0.02)
    dense = np.linspace(problem.start, problem.goal, 2000)
    free = dense[np.argmin([scene.is_valid(q) for q in dense]) - 1]
    assert scene.is_valid(free) and not padded.is_valid(free)
    assert verify_path(padded, [free, free], free, free).ok
    assert not padded.dense_check([free, free]).ok
    shifted = problem.goal.copy()
    shifted[0] += 2 * np.pi - 4 * np.pi * (shifted[0] > 0)  # same tool pose, other wrap
    assert not verify_path(scene, [problem.start, problem.start], problem.start, shifted).ok
    off = problem.start + 1e-5
    check = verify_path(scene, [problem.start, off], problem.start, problem.start)
    assert not check.ok and "goal" in check.reason
    beyond = problem.start.copy()
    beyond[2] = robot.q_upper[2] + 0.1
    check = verify_path(scene, [problem.start, beyond, problem.start], problem.start,
                          problem.start)
    assert not check.ok and "limit" in check.reason
    assert not verify_path(scene, np.zeros((1, 6)), problem.start, problem.start).ok


def test_validation_checks_between_waypoints(table):
    """Two free waypoints with a collision between them: the segment is rejected."""
    problem, scene = table
    dense = np.linspace(problem.start, problem.goal, 2000)
    free = np.array([scene.is_valid(q) for q in dense])
    first_hit = int(np.argmin(free))
    back_free = first_hit + int(np.argmax(free[first_hit:]))
    a, b = dense[first_hit - 1], dense[back_free]
    assert scene.is_valid(a) and scene.is_valid(b) and back_free > first_hit
    check = verify_path(scene, [a, b], a, b)
    assert not check.ok and check.reason.startswith("segment 0: collision")


# ---------------------------------------------------------------- smoke runs
def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_invalid_output_is_flagged(tmp_path):
    """A planner that returns the straight segment is reported invalid, not trusted."""

    def straight(scene, problem, seed):
        return Outcome(True, "SUCCESS", np.array([problem.start, problem.goal]), 1e-3, 0.0, 0)

    problems = smoke_problems()
    report = run_bench(problems, tmp_path, BenchSettings(seeds=1, padding=0.0, baseline="none",
                                                         warmup=False), runner=straight)
    rows = _read_csv(tmp_path / "results.csv")
    assert len(rows) == len(problems) == 3
    assert all(r["success"] == "1" and r["valid"] == "0" for r in rows)
    assert all("collision" in r["invalid_reason"] for r in rows)
    assert len(report.summary["invalid_paths"]) == 3


def test_smoke_run_urrrt(tmp_path):
    problems = smoke_problems()
    settings = BenchSettings(seeds=1, time_limit_s=5.0, baseline="none")
    report = run_bench(problems, tmp_path, settings)
    rows = _read_csv(tmp_path / "results.csv")
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == 3 and {r["family"] for r in rows} == {"table", "cage", "wall"}
    for row, raw in zip(rows, report.rows, strict=True):
        assert row["planner"] == "urrrt-rrt_connect"
        if row["success"] == "1":
            assert row["valid"] == "1", row["invalid_reason"]
            path = np.array(json.loads(
                (tmp_path / "paths" / f"{row['problem']}-0.json").read_text())["path"])
            assert path.shape == (int(row["n_waypoints"]), 6)
            length = np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))
            assert float(row["path_length_rad"]) == pytest.approx(length, rel=1e-5)
            assert 0 <= raw["shortcut_time_s"] <= raw["plan_time_s"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    overall = summary["planners"]["urrrt-rrt_connect"]["overall"]
    assert overall["runs"] == 3
    assert overall["success"] == sum(r["success"] == "1" for r in rows)
    times = sorted(float(r["plan_time_s"]) for r in rows)
    assert overall["median_ms"] == pytest.approx(times[1] * 1e3, rel=1e-4)
    assert summary["ratio"] is None and summary["invalid_paths"] == []
    scenes = summary["meta"]["scene_time_s"]  # one build per problem, as each row says
    assert scenes == pytest.approx([float(r["scene_time_s"]) for r in rows], rel=1e-5)
    assert (f"scene build (Scene + motion checker): first {scenes[0]:.3f} s, median "
            f"{np.median(scenes):.3f} s of 3") in (tmp_path / "summary.md").read_text()


def test_ompl_baseline_smoke(tmp_path):
    pytest.importorskip("ompl")

    def skip(scene, problem, seed):  # urrrt side not under test here
        return Outcome(False, "TIMEOUT", np.zeros((0, 6)), 1.0, 0.0, 0)

    problems = load_problems(BENCH, "table-000.json")
    report = run_bench(problems, tmp_path, BenchSettings(seeds=1, time_limit_s=10.0, padding=0.0,
                                                         warmup=False), runner=skip)
    base = [r for r in report.rows if r["planner"] == "ompl-rrtconnect"]
    assert len(base) == 1 and base[0]["success"] and base[0]["valid"], base[0]["invalid_reason"]
    assert base[0]["checks"] > 0
    path = json.loads((tmp_path / "paths" / "table-000-0.ompl-rrtconnect.json").read_text())
    assert np.allclose(path["path"][-1], problems[0].goal, atol=1e-9)
    ratio = report.summary["ratio"]["overall"]
    assert ratio["success"] == "0/1 vs 1/1"
    assert ratio["median_time_ratio"] == pytest.approx(1.0 / base[0]["plan_time_s"], rel=1e-6)
    assert "ompl-rrtconnect" in (tmp_path / "summary.md").read_text()


def test_cli_smoke(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["bench", str(BENCH), "--out", str(out), "--problems", "table-00[01].json",
                 "--seeds", "1", "--time-limit", "5", "--baseline", "none", "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert "| urrrt-rrt_connect | table |" in text
    assert len(_read_csv(out / "results.csv")) == 2
    assert (out / "summary.md").read_text().startswith("# urrrt bench: 2 problems")


def test_cli_exit_code_flags_invalid_paths(tmp_path, monkeypatch, capsys):
    import urrrt.bench.runner

    def straight(scene, problem, seed):
        return Outcome(True, "SUCCESS", np.array([problem.start, problem.goal]), 1e-3, 0.0, 0)

    monkeypatch.setattr(urrrt.bench.runner, "urrrt_runner", lambda settings: straight)
    code = main(["bench", str(BENCH), "--out", str(tmp_path), "--problems", "wall-000.json",
                 "--seeds", "2", "--padding", "0", "--baseline", "none", "--no-progress"])
    assert code == 3
    assert "2 returned path(s) are invalid" in capsys.readouterr().err
    assert "wall-000-1: segment 0: collision" in (tmp_path / "summary.md").read_text()


def test_cli_bad_problem_file_is_a_clean_error(tmp_path, capsys):
    _write(tmp_path, {"name": "x"}, "x.json")
    code = main(["bench", str(tmp_path), "--out", str(tmp_path / "o"), "--baseline", "none"])
    assert code == 1
    err = capsys.readouterr().err
    assert "x.json" in err and "'obstacles'" in err


def test_retime_columns(tmp_path, robot):
    """Retimed durations respect the speed limits: no joint can beat |dq| / v_max."""
    pytest.importorskip("toppra")
    problems = [load_problem(BENCH / "table-001.json")]
    settings = BenchSettings(seeds=1, time_limit_s=5.0, baseline="none", retime=True)
    report = run_bench(problems, tmp_path, settings)
    row = report.rows[0]
    assert row["valid"] and row["retime_ok"], row.get("retime_error")
    path = np.array(json.loads((tmp_path / "paths" / "table-001-0.json").read_text())["path"])
    travel = np.abs(np.diff(path, axis=0)).sum(axis=0)
    assert row["trajectory_duration_s"] >= np.max(travel / robot.v_max) - 1e-9
    header = list(_read_csv(tmp_path / "results.csv")[0])
    assert header[-5:] == ["retime_ok", "retime_time_s", "verify_time_s",
                           "trajectory_duration_s", "retime_error"]
    overall = report.summary["planners"]["urrrt-rrt_connect"]["overall"]
    assert overall["retime_ok"] == 1
    # the two parts add up to the retime call, and the verification did run
    assert 0 < row["verify_time_s"] and 0 < row["retime_time_s"]
    assert overall["median_verify_ms"] == pytest.approx(row["verify_time_s"] * 1e3)
    summary_md = (tmp_path / "summary.md").read_text()
    assert "| table | 1/1 |" in summary_md and "median verify" in summary_md


def test_retime_failure_is_recorded_not_raised(tmp_path, monkeypatch):
    import urrrt.bench.runner
    from urrrt.errors import RetimeError

    def broken(robot, path, scene=None, settings=None):
        raise RetimeError("toppra found no parameterisation")

    monkeypatch.setattr(urrrt.bench.runner, "retime", broken)

    def straight(scene, problem, seed):
        return Outcome(True, "SUCCESS", np.array([problem.start, problem.goal]), 1e-3, 0.0, 0)

    problems = [load_problem(BENCH / "table-000.json")]
    settings = BenchSettings(seeds=1, padding=0.0, baseline="none", retime=True, warmup=False)
    report = run_bench(problems, tmp_path, settings, runner=straight)
    row = report.rows[0]
    assert row["retime_ok"] is False and "no parameterisation" in row["retime_error"]
    assert np.isnan(row["trajectory_duration_s"])


def test_cli_problem_whose_scene_cannot_be_built_names_it_and_writes_nothing(tmp_path, capsys):
    data = json.loads((BENCH / "wall-000.json").read_text())
    # A box round the robot's fixed base: no configuration of that problem can be free.
    data["obstacles"].append({"name": "plinth", "type": "box", "center": [0.0, 0.0, 0.0],
                              "size": [0.3, 0.3, 0.1]})
    problems = tmp_path / "problems"
    problems.mkdir()
    shutil.copy(BENCH / "table-000.json", problems)
    path = _write(problems, data, "wall-000.json")
    out = tmp_path / "o"
    assert main(["bench", str(problems), "--out", str(out), "--baseline", "none"]) == 1
    err = capsys.readouterr().err
    assert f"{path}: problem 'wall-000': " in err and "plinth" in err
    assert not out.exists()


def test_cli_out_onto_a_file_is_a_clean_error(tmp_path, capsys):
    out = _write(tmp_path, "not a folder", "results")
    code = main(["bench", str(BENCH), "--out", str(out), "--limit", "1", "--seeds", "1",
                 "--baseline", "none", "--no-progress"])
    assert code == 1
    assert f"--out {out} is a file, not a folder" in capsys.readouterr().err
    assert out.read_text() == "not a folder"


# ------------------------------------------------------------ the output folder
def _straight(scene, problem, seed):
    """A runner that returns the straight segment at once (what it returns is not tested)."""
    return Outcome(True, "SUCCESS", np.array([problem.start, problem.goal]), 1e-3, 0.0, 0)


FAST = BenchSettings(seeds=1, padding=0.0, baseline="none", warmup=False)


@pytest.mark.parametrize("name, why", [("../../escaped", "climbs out of its folder with '..'"),
                                       ("ABSOLUTE", "is an absolute path")])
def test_a_problem_name_that_would_leave_out_is_refused(tmp_path, name, why):
    target = tmp_path / "abs" / "escaped"
    name = str(target) if name == "ABSOLUTE" else name
    # Built directly, not by the loader: run_bench itself must not let a name leave --out.
    problem = dataclasses.replace(load_problem(BENCH / "wall-000.json"), name=name)
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(OutputError) as err:
        run_bench([problem], out, FAST, runner=_straight)
    assert str(err.value).startswith(f"{problem.source}: problem name '{name[:20]}")
    assert why in str(err.value)
    assert not list(tmp_path.rglob("escaped*")) and not Path(f"{target}-0.json").exists()
    assert not out.exists()


def test_bench_refuses_files_it_did_not_write(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("my results")
    (out / "summary.md").write_text("my summary")
    with pytest.raises(OutputError, match=f"--out {out} exists and is not an urrrt output"):
        run_bench(smoke_problems(), out, FAST, runner=_straight)
    assert {p.name: p.read_text() for p in out.iterdir()} == {
        "results.csv": "my results", "summary.md": "my summary"}


def test_cli_bench_on_an_out_being_written_fails(tmp_path, capsys):
    out = tmp_path / "out"
    with OutputDir(out, "bench"):  # another run holds the folder
        code = main(["bench", str(BENCH), "--out", str(out), "--problems", "wall-000.json",
                     "--seeds", "1", "--baseline", "none", "--no-progress"])
    assert code == 1
    err = capsys.readouterr().err
    assert f"--out {out} is being written by another urrrt run (pid {os.getpid()}" in err
    assert not out.exists()


def test_a_rerun_replaces_the_earlier_bench_result_as_a_whole(tmp_path):
    out = tmp_path / "out"
    run_bench(smoke_problems(), out, FAST, runner=_straight)
    assert {p.name for p in (out / "paths").iterdir()} == {
        f"{Path(n).stem}-0.json" for n in SMOKE}
    run_bench([load_problem(BENCH / "wall-000.json")], out, FAST, runner=_straight)
    assert [p.name for p in (out / "paths").iterdir()] == ["wall-000-0.json"]  # no stale paths
    assert [r["problem"] for r in _read_csv(out / "results.csv")] == ["wall-000"]
    written = {str(p.relative_to(out)) + ("/" if p.is_dir() else "") for p in out.rglob("*")}
    assert set(json.loads((out / MARKER).read_text())["files"]) == written - {MARKER}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# ------------------------------------------------------ MotionBenchMaker folders
MBM_BOX = Path("/work/shared/mbm/ur5/box_ur5")
needs_mbm = pytest.mark.skipif(not MBM_BOX.is_dir(), reason="MotionBenchMaker set not present")


def _mbm_copy(tmp_path: Path, edit=None, number: str = "0001") -> Path:
    """A one-problem MBM folder holding box_ur5's pair ``number``, the request edited."""
    folder = tmp_path / "box_ur5"
    folder.mkdir()
    (folder / f"scene{number}.yaml").write_text((MBM_BOX / f"scene{number}.yaml").read_text())
    request = yaml.safe_load((MBM_BOX / f"request{number}.yaml").read_text())
    if edit is not None:
        edit(request)
    (folder / f"request{number}.yaml").write_text(yaml.safe_dump(request))
    return folder


@needs_mbm
def test_mbm_problems_are_named_by_folder_and_number_and_carry_the_robot(robot):
    problems = load_mbm_problems(MBM_BOX, robot, "ur5", pattern="request00[0-1][0-9].yaml")
    assert [p.name for p in problems] == [f"box_ur5-{i:04d}" for i in range(1, 20)]
    first = problems[0]
    raw = yaml.safe_load((MBM_BOX / "request0001.yaml").read_text())
    np.testing.assert_array_equal(first.start, raw["start_state"]["joint_state"]["position"][:6])
    assert first.family == "box_ur5" and first.robot == "ur5" and first.srdf is None
    assert first.source == MBM_BOX / "request0001.yaml"
    assert {o.name for o in first.obstacles} == {
        o["id"] for o in yaml.safe_load((MBM_BOX / "scene0001.yaml").read_text())["world"]
        ["collision_objects"]}
    assert first.allowed  # the ACM's 88 SRDF pairs that the stock UR5 has links for
    assert len(load_mbm_problems(MBM_BOX, robot, "ur5", limit=3)) == 3


@needs_mbm
def test_an_mbm_start_outside_the_limits_names_the_request_field(tmp_path, robot):
    def far(request):
        request["start_state"]["joint_state"]["position"][1] = 7.0  # beyond the UR5's 2 pi

    folder = _mbm_copy(tmp_path, far)
    with pytest.raises(ProblemError, match=r"request0001.yaml: start_state.joint_state.position: "
                       r"joint 2 \(shoulder_lift_joint\) = 7 rad"):
        load_mbm_problems(folder, robot, "ur5")
    problem = dataclasses.replace(load_mbm_problems(MBM_BOX, robot, "ur5", limit=1)[0],
                                  goal=np.full(6, 7.0))
    with pytest.raises(ProblemError, match=r"key 'goal_constraints\[0\].joint_constraints'"):
        check_problem(problem, robot)


@needs_mbm
def test_an_mbm_pose_goal_is_refused_by_the_bench(tmp_path, robot):
    def pose_goal(request):
        request["goal_constraints"] = [{
            "position_constraints": [{"link_name": "tool0", "constraint_region": {
                "primitives": [{"type": "sphere", "dimensions": [0.01]}],
                "primitive_poses": [{"position": [0.4, 0.0, 0.4],
                                     "orientation": [0, 0, 0, 1]}]}}],
            "orientation_constraints": [{"link_name": "tool0",
                                         "orientation": [1, 0, 0, 0]}]}]

    with pytest.raises(ProblemError, match="pose goal of 'tool0'; the benchmark plans to exact"):
        load_mbm_problems(_mbm_copy(tmp_path, pose_goal), robot, "ur5")


def test_the_robot_cache_loads_each_robot_and_srdf_once():
    robots = RobotCache()
    first, t_first = robots.get("ur5")
    again, t_again = robots.get("ur5")
    assert first is again and t_first == t_again > 0
    srdf = first.srdf_path
    other, _ = robots.get("ur5", srdf)
    assert other is not first and other.srdf_path == srdf
    assert set(robots.load_times()) == {"ur5", f"ur5 + {srdf.name}"}


@needs_mbm
def test_run_bench_on_mbm_problems_applies_their_allowed_pairs(tmp_path, robot):
    """An MBM problem whose start touches an obstacle: blocked, unless the problem allows
    exactly that contact (the scene is built with the problem's allowed pairs)."""
    problem = load_mbm_problems(MBM_BOX, robot, "ur5", limit=1)[0]
    p_flange = robot.fk(problem.start, "tool0")[:3, 3]
    blocked = dataclasses.replace(problem, obstacles=problem.obstacles + (
        Sphere("probe", tuple(p_flange), 0.02),))
    contacts = {frozenset((c.first, c.second))
                for c in Scene(robot, blocked.obstacles).contacts(problem.start)}
    assert contacts and all("probe" in c for c in contacts)
    allowed = dataclasses.replace(blocked, allowed=blocked.allowed | contacts)
    report = run_bench([blocked, dataclasses.replace(allowed, name="box_ur5-allowed")],
                       tmp_path / "out", FAST)
    by_name = {r["problem"]: r for r in report.rows}
    assert not by_name["box_ur5-0001"]["success"]
    assert by_name["box_ur5-allowed"]["success"] and by_name["box_ur5-allowed"]["valid"]
