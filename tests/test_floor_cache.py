"""The disk cache of the self-pair floors (urrrt/collision/floor_cache.py): a fresh Robot
reads back the floors a build gives, bit for bit; any input they depend on changes the
key; a damaged or mismatched file is rebuilt, never trusted."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from urrrt.collision import checker, floor_cache
from urrrt.collision.scene import Scene
from urrrt.kinematics.robot import Robot


@pytest.fixture()
def cache_dir(cache_root):
    return cache_root / floor_cache.KIND


def _floors(robot):
    """Both floor sets of a bare scene of ``robot``: one-joint floors, cell joint, cells."""
    scene = Scene(robot)
    lever = checker.lever_arms(scene)
    W = []
    for pair in scene.geom_model.collisionPairs:
        ja = scene.geom_model.geometryObjects[pair.first].parentJoint
        jb = scene.geom_model.geometryObjects[pair.second].parentJoint
        hi_g, lo_j = (pair.first, jb) if ja >= jb else (pair.second, ja)
        w = lever[hi_g].copy()
        w[:lo_j] = 0.0
        W.append(w)
    joint, cells = checker.self_pair_cell_floors(scene)
    return checker.self_pair_floors(scene, np.array(W)), joint, cells


def _no_build(*args, **kwargs):
    raise AssertionError("floors rebuilt although the cache holds them")


def test_fresh_robot_reads_the_floors_bit_for_bit(cache_dir, monkeypatch):
    built = _floors(Robot.load("ur5"))
    assert len(list(cache_dir.glob("*.npz"))) == 2
    assert np.isfinite(built[0]).any() and (built[1] >= 0).any()
    monkeypatch.setattr(checker, "_one_joint_floor", _no_build)
    monkeypatch.setattr(checker, "_revolved_cells", _no_build)
    read = _floors(Robot.load("ur5"))
    for a, b in zip(built, read, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _key(robot, weight=b""):
    gm = robot.collision_model
    pairs = [(p.first, p.second) for p in gm.collisionPairs]
    return floor_cache.floor_key(robot.model, robot.q_lower, robot.q_upper, gm, pairs,
                                 checker._floor_constants(), weight)


def test_every_input_that_matters_changes_the_key(cache_dir):
    robot = Robot.load("ur5")
    base = _key(robot)
    assert base is not None and base == _key(Robot.load("ur5"))
    keys = {base}

    model = robot.model.copy()
    model.upperPositionLimit[1] -= 1e-9  # a joint limit
    keys.add(floor_key_of(robot, model=model))

    model = robot.model.copy()
    placement = model.jointPlacements[3].copy()
    placement.translation = placement.translation + np.array([0.0, 0.0, 1e-9])
    model.jointPlacements[3] = placement  # the kinematic chain
    keys.add(floor_key_of(robot, model=model))

    gm = robot.collision_model.copy()
    obj = gm.geometryObjects[2]
    obj.placement = obj.placement * pin.SE3(np.eye(3), np.array([1e-9, 0.0, 0.0]))
    keys.add(floor_key_of(robot, gm=gm))  # a geometry placement

    gm = robot.collision_model.copy()
    gm.geometryObjects[3].meshScale = np.array([1.0, 1.0, 1.0 + 1e-9])
    keys.add(floor_key_of(robot, gm=gm))  # a mesh scale

    gm = robot.collision_model.copy()
    box = [o for o in gm.geometryObjects if o.geometry.__class__.__name__ == "Box"][0]
    box.geometry = coal.Box(*(2.0 * np.asarray(box.geometry.halfSide) + 1e-9))
    keys.add(floor_key_of(robot, gm=gm))  # a primitive's size

    keys.add(_key(robot, b"other weights"))
    constants = dict(checker._floor_constants(), FLOOR_TOL=2e-6)
    gm = robot.collision_model
    keys.add(floor_cache.floor_key(robot.model, robot.q_lower, robot.q_upper, gm,
                                   [(p.first, p.second) for p in gm.collisionPairs], constants))
    assert len(keys) == 8  # the base key and seven changed inputs, all different


def floor_key_of(robot, model=None, gm=None):
    model = robot.model if model is None else model
    gm = robot.collision_model if gm is None else gm
    pairs = [(p.first, p.second) for p in gm.collisionPairs]
    return floor_cache.floor_key(model, np.array(model.lowerPositionLimit),
                                 np.array(model.upperPositionLimit), gm, pairs,
                                 checker._floor_constants())


def test_no_cache_root_builds_in_memory(monkeypatch, tmp_path):
    monkeypatch.setenv("URRRT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("URRRT_NO_CACHE", "1")
    assert _key(Robot.load("ur5")) is None
    assert np.isfinite(_floors(Robot.load("ur5"))[0]).any()
    assert not (tmp_path / "cache").exists()


def test_a_damaged_or_foreign_file_is_rebuilt(cache_dir, monkeypatch):
    built = _floors(Robot.load("ur5"))
    files = sorted(cache_dir.glob("*.npz"))
    assert len(files) == 2
    # one file is truncated, the other holds too high floors under another key
    files[0].write_bytes(files[0].read_bytes()[:100])
    with np.load(files[1]) as data:
        arrays = {name: data[name] for name in data.files}
    arrays["key"] = np.array("some other key")
    for name in ("floors", "cells"):
        if name in arrays:
            arrays[name] = arrays[name] + 1.0
    np.savez(files[1], **arrays)
    calls = {"one": 0, "cells": 0}
    one, cells = checker._one_joint_floor, checker._revolved_cells

    def count_one(*args, **kwargs):
        calls["one"] += 1
        return one(*args, **kwargs)

    def count_cells(*args, **kwargs):
        calls["cells"] += 1
        return cells(*args, **kwargs)

    monkeypatch.setattr(checker, "_one_joint_floor", count_one)
    monkeypatch.setattr(checker, "_revolved_cells", count_cells)
    again = _floors(Robot.load("ur5"))
    assert calls["one"] > 0 and calls["cells"] > 0
    for a, b in zip(built, again, strict=True):
        assert a.tobytes() == b.tobytes()
    # rewritten: a third fresh robot reads them
    monkeypatch.setattr(checker, "_one_joint_floor", _no_build)
    monkeypatch.setattr(checker, "_revolved_cells", _no_build)
    for a, b in zip(built, _floors(Robot.load("ur5")), strict=True):
        assert a.tobytes() == b.tobytes()
