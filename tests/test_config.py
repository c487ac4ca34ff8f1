"""Config validation: every error names the file, the key path and the valid range."""

from __future__ import annotations

import math
import os
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from urrrt.build import build_obstacles, build_scene, check_reach, load_robot, target_pose
from urrrt.errors import ConfigError, SceneError
from urrrt.io.config import Config, config_from_dict, load_config, to_toml
from urrrt.io.files import tomllib
from urrrt.io.reference import reference_markdown
from urrrt.kinematics.reach import arm_reach, reach_problem, stretched_distance
from urrrt.kinematics.robot import Robot
from urrrt.settings import range_text
from urrrt.timing.retime import RetimeSettings

ROOT = Path(__file__).resolve().parent.parent
BASE = {"start": {"joints": [0.0] * 6}, "goal": {"joints": [0.1] * 6}}


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def error_of(data: dict, source: str = "cell.toml") -> str:
    with pytest.raises(ConfigError) as info:
        config_from_dict({**BASE, **data}, source=source)
    return str(info.value)


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return Robot.load("ur5")


def test_minimal_file_loads_with_defaults(tmp_path):
    path = write(tmp_path, "[start]\njoints = [0, 0, 0, 0, 0, 0]\n[goal]\njoints_deg = "
                 "[90, 0, 0, 0, 0, 0]\n")
    cfg = load_config(path)
    assert cfg.source == str(path)
    assert cfg.goal.q()[0] == pytest.approx(math.pi / 2)
    assert cfg.planner == Config(start=cfg.start, goal=cfg.goal).planner


def test_unknown_key_names_file_key_and_valid_keys(tmp_path):
    path = write(tmp_path, "[start]\njoints = [0,0,0,0,0,0]\n[goal]\njoints = [0,0,0,0,0,0]\n"
                 "[planner]\nmax_iters = 10\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert str(path) in msg and "planner.max_iters" in msg and "unknown key" in msg
    assert "max_iter" in msg.split("valid keys here:")[1]


def test_wrong_type():
    msg = error_of({"planner": {"max_iter": "many"}})
    assert msg.startswith("cell.toml: planner.max_iter:") and "expected an integer" in msg
    assert "expected true or false" in error_of({"shortcut": {"enabled": 1}})
    assert "expected a list of 6 numbers" in error_of({"start": {"joints": [0.0] * 5}})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_number(value):
    msg = error_of({"planner": {"time_limit_s": value}})
    assert "planner.time_limit_s" in msg and "not a finite number" in msg
    assert "(0, 3600] (s)" in msg


def test_non_finite_in_toml_file(tmp_path):
    path = write(tmp_path, "padding = nan\n[start]\njoints = [0,0,0,0,0,0]\n[goal]\n"
                 "joints = [0,0,0,0,0,0]\n")
    with pytest.raises(ConfigError, match=r"padding: nan is not a finite number; valid: \[0, 0"):
        load_config(path)


def test_out_of_range_value_gives_range():
    assert "planner.goal_bias: 1.5 is out of range; valid: [0, 1]" in error_of(
        {"planner": {"goal_bias": 1.5}})
    meta = next(f.metadata for f in fields(RetimeSettings) if f.name == "velocity_scale")
    assert f"retime.velocity_scale: 0 is out of range; valid: {range_text(meta)}" in error_of(
        {"retime": {"velocity_scale": 0}})
    assert "one of 'rrt_connect', 'rrt'" in error_of({"planner": {"algorithm": "prm"}})


def test_obstacle_key_path_has_index():
    boxes = [{"type": "box", "size": [0.1, 0.1, 0.1]}] * 2
    msg = error_of({"obstacles": boxes + [{"type": "box", "size": [0.1, -0.2, 0.1]}]})
    assert "cell.toml: obstacles[2].size[1]: -0.2 is out of range; valid: > 0 (m)" in msg
    assert "obstacles[0].radius: missing" in error_of({"obstacles": [{"type": "sphere"}]})
    msg = error_of({"obstacles": [{"type": "sphere", "radius": 0.1, "size": [1, 1, 1]}]})
    assert "obstacles[0].size: not used by a sphere" in msg


def test_millimetre_lengths_get_their_own_error_with_the_fix():
    boxes = [{"type": "box", "size": [0.1, 0.1, 0.1]}] * 2
    msg = error_of({"obstacles": boxes + [{"type": "box", "size": [300, 200, 100]}]})
    assert "obstacles[2].size" in msg and "looks like millimetres" in msg
    assert "[0.3, 0.2, 0.1]" in msg
    msg = error_of({"goal": {"xyz": [400, 0, 250], "yaw": 0}})
    assert "goal.xyz" in msg and "millimetres" in msg and "[0.4, 0, 0.25]" in msg
    msg = error_of({"obstacles": [{"type": "sphere", "radius": 50}]})
    assert "obstacles[0].radius" in msg and "millimetres" in msg and "0.05" in msg


def test_pose_must_be_exactly_one_kind():
    assert "exactly one of joints" in error_of({"goal": {"joints": [0] * 6, "xyz": [0, 0, 0]}})
    assert "exactly one of yaw" in error_of({"goal": {"xyz": [0.3, 0, 0.2]}})
    assert "goal.yaw: only allowed with xyz" in error_of({"goal": {"joints": [0] * 6,
                                                                    "yaw": 0.0}})


def test_duplicate_obstacle_names():
    box = {"type": "box", "name": "shelf", "size": [0.1, 0.1, 0.1]}
    assert "obstacles[1].name: 'shelf' is used twice" in error_of({"obstacles": [box, box]})


def test_yaw_pose_points_tool_down_and_turns_x_by_yaw():
    cfg = config_from_dict({**BASE, "goal": {"xyz": [0.4, 0.1, 0.3], "yaw": 0.7}})
    T = cfg.goal.pose_matrix()
    assert np.allclose(T[:3, 2], [0, 0, -1])
    assert np.allclose(T[:3, 0], [math.cos(0.7), math.sin(0.7), 0])
    assert np.allclose(T[:3, 3], [0.4, 0.1, 0.3])
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3))


def test_base_frame_negates_x_and_y(ur5):
    data = {"frame": "base", "goal": {"xyz": [0.4, 0.1, 0.3], "yaw": 0.0},
            "obstacles": [{"type": "box", "center": [0.3, 0.2, 0.1], "size": [0.1, 0.2, 0.3]}]}
    cfg = config_from_dict({**BASE, **data})
    assert np.allclose(target_pose(cfg, ur5, cfg.goal)[:3, 3], [-0.4, -0.1, 0.3])
    box = build_obstacles(cfg, ur5)[0]
    assert np.allclose(box.center, [-0.3, -0.2, 0.1])


def test_reach_from_robot_geometry(ur5):
    shoulder, reach = arm_reach(ur5)
    # Independent bounds from the URDF: the stretched arm (q = 0) reaches at least this far,
    # and no configuration beats the sum of all joint-to-joint offsets.
    q0_distance = np.linalg.norm(ur5.fk(np.zeros(6))[:3, 3] - shoulder)
    frames = ur5.frames(np.zeros(6))
    chain = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
             "wrist_3_link", "tool0"]
    offsets = sum(np.linalg.norm(frames[b][:3, 3] - frames[a][:3, 3])
                  for a, b in zip(chain[1:], chain[2:], strict=False))
    assert q0_distance - 1e-9 <= reach <= offsets + 1e-9
    assert 0.8 < reach < 1.0  # UR datasheet: 850 mm working radius


def test_pose_beyond_reach_gives_distance_and_reach(ur5):
    cfg = config_from_dict({**BASE, "goal": {"xyz": [0.9, 0.5, 0.3], "yaw": 0.0}}, "far.toml")
    _, reach = arm_reach(ur5)
    dist = np.linalg.norm(np.array([0.9, 0.5, 0.3]) - [0, 0, ur5.fk(np.zeros(6), "shoulder_link")
                                                        [2, 3]])
    with pytest.raises(ConfigError) as info:
        check_reach(cfg, ur5)
    msg = str(info.value)
    assert msg.startswith("far.toml: goal.xyz:")
    assert f"{dist:.3f} m from the shoulder" in msg and f"reach of {reach:.3f} m" in msg
    check_reach(config_from_dict({**BASE, "goal": {"xyz": [0.4, 0.1, 0.3], "yaw": 0}}), ur5)


def test_reach_check_needs_the_maximum_only_beyond_the_stretched_arm(ur5):
    """Within the stretched arm's distance a pose is reachable without the numerical
    maximum; between it and the reach the maximum decides (reachable); beyond, refused."""
    shoulder, reach = arm_reach(ur5)
    _, stretched = stretched_distance(ur5)
    assert stretched < reach
    calls = []

    def counted():
        calls.append(1)
        return shoulder, reach

    def at(d):
        T = np.eye(4)
        T[:3, 3] = shoulder + d * np.array([0.6, 0.8, 0.0])
        return T

    assert reach_problem(ur5, at(stretched - 1e-6), counted) == "" and calls == []
    assert reach_problem(ur5, at(0.5 * (stretched + reach)), counted) == "" and len(calls) == 1
    assert f"reach of {reach:.3f} m" in reach_problem(ur5, at(reach + 1e-3))


def test_toml_round_trip(tmp_path):
    data = {"title": "cell", "padding": 0.02, "goal": {"xyz": [0.4, 0.1, 0.3], "rpy": [3.1, 0, 0]},
            "robot": {"tool": {"type": "box", "size": [0.05, 0.05, 0.1]}},
            "floor": {"z": -0.03},
            "obstacles": [{"type": "cylinder", "center": [0.5, 0, 0.2], "radius": 0.05,
                           "length": 0.4}, {"type": "sphere", "name": "ball", "radius": 0.1}],
            "planner": {"seed": 7, "time_limit_s": 2.5}}
    cfg = config_from_dict({**BASE, **data})
    path = write(tmp_path, to_toml(cfg))
    assert load_config(path) == cfg


def test_demo_config_loads_and_builds():
    cfg = load_config(ROOT / "configs" / "demo.toml")
    robot = load_robot(cfg)
    check_reach(cfg, robot)
    assert len(build_obstacles(cfg, robot)) >= 1


def test_reference_page_is_generated_from_the_dataclasses():
    page = (ROOT / "docs" / "config-reference.md").read_text()
    assert page == reference_markdown(), (
        "docs/config-reference.md is stale: run python -c 'from urrrt.io.reference import "
        "reference_markdown as r; open(\"docs/config-reference.md\", \"w\").write(r())'")


def test_a_floor_through_the_base_is_rejected_when_the_scene_is_built(ur5):
    cfg = config_from_dict({**BASE, "floor": {"z": 0.01}})
    with pytest.raises(SceneError, match="intersect the robot's fixed base.*floor"):
        build_scene(cfg, ur5)


def test_joint_angles_in_degrees_under_joints_are_caught():
    msg = error_of({"start": {"joints": [-60, -100, 100, -90, -90, 0]}})
    assert "start.joints: [-60, -100, 100, -90, -90, 0] is out of range" in msg
    assert "valid: each in [-2*pi, 2*pi] (rad)" in msg and "write joints_deg = " in msg
    msg = error_of({"goal": {"joints_deg": [0, 0, 0, 0, 0, 400]}})
    assert "goal.joints_deg[5]: 400 is out of range; valid: [-360, 360] (deg)" in msg


def test_missing_files_name_the_key(tmp_path, ur5):
    for data, key in (({"robot": {"urdf": "arm.urdf"}}, "robot.urdf"),
                      ({"robot": {"srdf": "arm.srdf"}}, "robot.srdf")):
        cfg = config_from_dict({**BASE, **data}, source=str(tmp_path / "cell.toml"))
        with pytest.raises(ConfigError, match=f"cell.toml: {key}: file .*arm.* does not exist"):
            load_robot(cfg)
    cfg = config_from_dict({**BASE, "obstacles": [{"type": "mesh", "path": "part.stl"}]},
                           source=str(tmp_path / "cell.toml"))
    with pytest.raises(ConfigError, match=r"obstacles\[0\].path: file .*part.stl does not"):
        build_obstacles(cfg, ur5)


def test_srdf_applies_to_a_built_in_name_too(tmp_path, ur5):
    # An SRDF that disables nothing keeps every self pair, so the model has more pairs
    # than the stock one (whose SRDF disables the adjacent and never-colliding pairs).
    srdf = tmp_path / "none.srdf"
    srdf.write_text('<?xml version="1.0"?>\n<robot name="ur5"></robot>\n')
    cfg = config_from_dict({**BASE, "robot": {"name": "ur5", "srdf": "none.srdf"}},
                           source=str(tmp_path / "cell.toml"))
    robot = load_robot(cfg)
    assert robot.srdf_path == srdf
    assert len(robot.collision_model.collisionPairs) > len(ur5.collision_model.collisionPairs)


# ------------------------------------------- issue 13: units, huge values, round trips
def test_rpy_in_degrees_is_refused_with_the_radian_values():
    msg = error_of({"obstacles": [{"type": "box", "size": [0.1, 0.1, 0.1], "rpy": [0, 0, 90]}]})
    assert "cell.toml: obstacles[0].rpy: [0, 0, 90] is out of range" in msg
    assert "valid: each in [-2*pi, 2*pi] (rad)" in msg and "look like degrees" in msg
    assert f"[0, 0, {math.pi / 2:.6g}]" in msg  # 90 deg = pi/2 rad
    msg = error_of({"robot": {"tool": {"type": "sphere", "radius": 0.05,
                                       "rpy": [180, 0, 0]}}})
    assert "robot.tool.rpy: [180, 0, 0] is out of range" in msg
    assert f"[{math.pi:.6g}, 0, 0]" in msg
    cfg = config_from_dict({**BASE, "obstacles": [{"type": "box", "size": [0.1, 0.1, 0.1],
                                                   "rpy": [0.0, 0.0, 6.0]}]})
    assert cfg.obstacles[0].rpy == (0.0, 0.0, 6.0)  # 6 rad < 2 pi: a valid angle


def test_a_yaw_in_degrees_gets_the_radian_value():
    msg = error_of({"goal": {"xyz": [0.4, 0.1, 0.3], "yaw": 90}})
    assert "goal.yaw: 90 is out of range" in msg and f"write {math.pi / 2:.6g}" in msg


def test_the_degrees_hint_is_given_only_where_it_would_be_valid():
    msg = error_of({"planner": {"dd_radius": 90}})
    assert f"write {math.pi / 2:.6g}" in msg
    msg = error_of({"planner": {"dd_radius": -1.0}})
    assert "-1 is out of range" in msg or "-1.0 is out of range" in msg
    assert "degrees" not in msg  # -1 degree is out of range too


@pytest.mark.parametrize("digits", [400, 5000])
def test_a_number_too_long_for_a_float_is_one_line(tmp_path, digits):
    for where in ("padding = {n}\n", "[planner]\ntime_limit_s = {n}\n"):
        text = "[start]\njoints = [0,0,0,0,0,0]\n[goal]\njoints = [0,0,0,0,0,0]\n"
        path = write(tmp_path, where.format(n="7" * digits) + text if where.startswith("p")
                     else text + where.format(n="7" * digits))
        with pytest.raises(ConfigError) as info:
            load_config(path)
        msg = str(info.value)
        assert msg.startswith(f"{path}: ") and "\n" not in msg and len(msg) < 300
        assert "does not fit a 64-bit float" in msg or "more than 4300 digits" in msg


def test_a_huge_integer_inside_a_list_is_one_line():
    msg = error_of({"start": {"joints": [10**400, 0, 0, 0, 0, 0]}})
    assert "start.joints[0]: <an integer of about 401 digits> does not fit a 64-bit float" in msg
    msg = error_of({"obstacles": [{"type": "box", "size": [10**400, 0.1, 0.1]}]})
    assert "obstacles[0].size[0]" in msg and "does not fit a 64-bit float" in msg


def test_arrays_nested_100000_deep_are_one_line(tmp_path):
    path = write(tmp_path, "title = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ConfigError, match=r"scene\.toml: not valid TOML: arrays or tables "
                                          "nested too deeply"):
        load_config(path)


def test_a_long_value_is_cut_in_the_message():
    msg = error_of({"frame": "x" * 100_000})
    assert "frame: 'xxxx" in msg and "..." in msg and len(msg) < 300
    msg = error_of({"planner": {"x" * 100_000: 1}})
    assert "unknown key" in msg and len(msg) < 600


def test_control_characters_in_keys_and_values_are_shown_escaped():
    msg = error_of({"obstacles": [{"type": "box", "size": [0.1] * 3, "\x1b]0;t\x07": 1}]})
    assert "\x1b" not in msg and "\x07" not in msg and "\\x1b]0;t\\x07" in msg
    msg = error_of({"frame": "\x1b[2J\nbase"})
    assert msg.isprintable() and "\\x1b[2J\\nbase" in msg


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf[start]\njoints = [0,0,0,0,0,0]\n[goal]\n"
                     b"joints = [0,0,0,0,0,0]\n")
    assert load_config(path).start.q().tolist() == [0.0] * 6


def test_joint_space_goal_outside_the_joint_limits_names_the_joint(ur5):
    import yourdfpy

    elbow = yourdfpy.URDF.load(str(ur5.urdf_path), build_scene_graph=False,
                               load_meshes=False).joint_map["elbow_joint"].limit
    beyond = float(elbow.upper) + 0.2  # inside [-2 pi, 2 pi], beyond the URDF's elbow limit
    cfg = config_from_dict({**BASE, "goal": {"joints": [0, 0, beyond, 0, 0, 0]}}, "cell.toml")
    with pytest.raises(ConfigError) as info:
        check_reach(cfg, ur5)
    msg = str(info.value)
    assert msg.startswith("cell.toml: goal.joints: joint 3 (elbow_joint)")
    assert f"[{float(elbow.lower):.6g}, {float(elbow.upper):.6g}] rad" in msg
    deg = math.degrees(beyond)
    cfg = config_from_dict({**BASE, "start": {"joints_deg": [0, 0, deg, 0, 0, 0]}}, "c.toml")
    with pytest.raises(ConfigError, match=r"c\.toml: start\.joints_deg: joint 3 \(elbow_joint"):
        check_reach(cfg, ur5)
    check_reach(config_from_dict({**BASE, "goal": {"joints": [0, 0, float(elbow.upper), 0, 0,
                                                              0]}}), ur5)  # on the limit: fine


def _mm_cube(path: Path) -> Path:
    """A 100 mm cube 400 mm from its origin, drawn in millimetres (ASCII STL)."""
    import trimesh

    box = trimesh.creation.box(extents=(100.0, 100.0, 100.0))
    box.apply_translation([400.0, 0.0, 0.0])
    box.export(path)
    return path


def test_mesh_in_millimetres_is_a_config_error_with_the_scale_to_set(tmp_path, ur5):
    _mm_cube(tmp_path / "part.stl")
    data = {"obstacles": [{"type": "mesh", "name": "part", "path": "part.stl"}]}
    cfg = config_from_dict({**BASE, **data}, source=str(tmp_path / "cell.toml"))
    with pytest.raises(ConfigError) as info:
        build_obstacles(cfg, ur5)
    msg = str(info.value)
    assert msg.startswith(f"{tmp_path / 'cell.toml'}: obstacles[0]: mesh 'part'")
    assert "looks like millimetres: set scale = 0.001" in msg
    data["obstacles"][0]["scale"] = 0.001
    cfg = config_from_dict({**BASE, **data}, source=str(tmp_path / "cell.toml"))
    assert build_obstacles(cfg, ur5)[0].name == "part"


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_mesh_path_that_is_not_a_file_says_what_it_is(tmp_path, ur5, kind):
    path = {"folder": str(tmp_path), "fifo": str(tmp_path / "pipe.stl"),
            "device": "/dev/null"}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    cfg = config_from_dict({**BASE, "obstacles": [{"type": "mesh", "path": path}]},
                           source=str(tmp_path / "cell.toml"))
    with pytest.raises(ConfigError) as info:
        build_obstacles(cfg, ur5)
    what = {"folder": "a folder", "fifo": "a FIFO (named pipe)", "device": "a device"}[kind]
    assert f"obstacles[0].path: file {path} is {what}, not a regular file" in str(info.value)


# Any text a user can write in a title or a name (no surrogates: TOML holds Unicode text).
texts = st.text(st.characters(blacklist_categories=("Cs",)), max_size=40)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(title=texts, names=st.lists(texts.filter(bool), max_size=4, unique=True),
       tool=texts, xs=st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3),
       angle=st.floats(-2 * math.pi, 2 * math.pi))
def test_to_toml_round_trips_any_text_and_number(title, names, tool, xs, angle):
    obstacles = [{"type": "box", "name": n, "center": xs, "size": [0.1, 0.2, 0.3],
                  "rpy": [angle, 0.0, -angle]} for n in names]
    cfg = config_from_dict({**BASE, "title": title, "obstacles": obstacles,
                            "goal": {"xyz": xs, "rpy": [angle, 0.0, 0.0]},
                            "robot": {"tool": {"type": "sphere", "name": tool,
                                               "radius": 0.05}}})
    text = to_toml(cfg, header=f"from {title}\n{tool}")
    assert config_from_dict(tomllib.loads(text)) == cfg


def test_to_toml_writes_newlines_quotes_and_escapes_as_toml_escapes(tmp_path):
    title = 'a "quoted"\nline\r\twith \\ and \x1b]0;t\x07 and \U0001f916'
    cfg = config_from_dict({**BASE, "title": title})
    text = to_toml(cfg, header="source: we\"ird\nname\x1b.txt")
    assert text.count("\n") == to_toml(config_from_dict(BASE)).count("\n") + 2
    assert "\x1b" not in text and "\x07" not in text and "\r" not in text
    assert load_config(write(tmp_path, text)).title == title
