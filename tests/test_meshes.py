"""Replay meshes (urrrt/viz/meshes.py): the visual geometries read from the URDF text are
the ones pinocchio's URDF parser gives, and the decimated meshes come from the cache."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pytest

from urrrt.kinematics.robot import Robot
from urrrt.viz import meshes

ROBOTIQ = Path("/work/shared/mbm/ur5_robotiq/ur5.urdf")
ROBOTS = ["ur5", "ur5e", "ur10e"] + ([str(ROBOTIQ)] if ROBOTIQ.is_file() else [])


@pytest.fixture()
def cache(cache_root):
    return cache_root / "replay-meshes"


def _shape(geom) -> tuple:
    if isinstance(geom, coal.BVHModelBase):
        return ("mesh",)
    if isinstance(geom, coal.Box):
        return ("box", *np.round(geom.halfSide, 12))
    if isinstance(geom, coal.Cylinder):
        return ("cylinder", round(geom.radius, 12), round(geom.halfLength, 12))
    if isinstance(geom, coal.Sphere):
        return ("sphere", round(geom.radius, 12))
    return (type(geom).__name__,)


@pytest.mark.parametrize("name", ROBOTS)
def test_urdf_visuals_are_pinocchios(name):
    robot = Robot.load(name)
    light = meshes._urdf_visuals(robot)
    truth = robot.visual_model
    assert light is not None and light.ngeoms == truth.ngeoms > 0
    for a, b in zip(light.geometryObjects, truth.geometryObjects, strict=True):
        assert (a.name, a.parentJoint, a.parentFrame, a.meshPath) == (
            b.name, b.parentJoint, b.parentFrame, b.meshPath)
        np.testing.assert_allclose(a.placement.homogeneous, b.placement.homogeneous, atol=1e-12)
        np.testing.assert_allclose(a.meshScale, b.meshScale, rtol=1e-12)
        np.testing.assert_allclose(a.meshColor, b.meshColor, atol=1e-6)  # urdfdom: float32
        assert _shape(a.geometry) == _shape(b.geometry)


def test_the_light_model_is_used_only_with_every_mesh_cached(cache):
    robot = Robot.load("ur5")
    assert meshes.replay_visual_model(robot) is robot.visual_model  # empty cache
    full = [meshes.decimated_mesh(o) for o in robot.visual_model.geometryObjects]
    light = meshes.replay_visual_model(robot)
    assert light is not robot.visual_model
    for obj, (v, f) in zip(light.geometryObjects, full, strict=True):
        v2, f2 = meshes.decimated_mesh(obj)
        assert np.array_equal(v, v2) and np.array_equal(f, f2)
    for path in cache.iterdir():  # entries gone after the check: the mesh file is read
        path.unlink()
    for obj, (v, f) in zip(light.geometryObjects, full, strict=True):
        v2, f2 = meshes.decimated_mesh(obj)
        assert len(f2) > 0 and np.array_equal(v, v2) and np.array_equal(f, f2)


def test_cluster_vertices_keeps_every_vertex_near_its_cell(cache):
    robot = Robot.load("ur5")
    obj = robot.visual_model.geometryObjects[1]
    v, f = meshes._bvh_arrays(obj.geometry)
    v2, f2 = meshes.cluster_vertices(v, f, meshes.VOXEL_M)
    assert 0 < len(f2) < len(f) and f2.max() < len(v2)
    cells = np.floor(v / meshes.VOXEL_M)
    lo, hi = cells.min(axis=0) * meshes.VOXEL_M, (cells.max(axis=0) + 1) * meshes.VOXEL_M
    assert np.all(v2 >= lo - 1e-9) and np.all(v2 <= hi + 1e-9)
