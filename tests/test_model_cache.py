"""The disk cache of the robots' collision geometry (urrrt/kinematics/model_cache.py): a
robot loaded from it is the robot Pinocchio builds from the URDF (same model, same
geometry objects and meshes, the same coal distances at random configurations); every
input changes the key; an entry of another key, or a damaged one, is rebuilt, never read."""

from __future__ import annotations

import dataclasses
import shutil

import coal
import numpy as np
import pinocchio as pin
import pytest

from urrrt.collision.bvh import mesh_triangles
from urrrt.kinematics import model_cache
from urrrt.kinematics import robot as robot_module
from urrrt.kinematics.robot import Robot, builtin_urdf, erd_root
from urrrt.kinematics.urdf import prepare_urdf

ARMS = ("ur5", "ur5e")


@pytest.fixture()
def cache_dir(cache_root):
    return cache_root / model_cache.KIND


def _prepared(name):
    return prepare_urdf(builtin_urdf(name), (), fallback_dirs=(erd_root().parent.parent,))


def _builder(prepared, calls):
    model = pin.buildModelFromXML(prepared.xml)

    def build():
        calls.append(prepared.path)
        return pin.buildGeomFromUrdfString(model, prepared.xml, pin.GeometryType.COLLISION)
    return build


def _with_copied_mesh(prepared, folder):
    """``prepared`` with its first collision mesh read from a copy in ``folder``."""
    src = prepared.collision_meshes[0]
    mesh = folder / ("copy" + "".join(src.rpartition(".")[1:]))
    shutil.copyfile(src, mesh)
    moved = dataclasses.replace(prepared, xml=prepared.xml.replace(src, str(mesh)),
                                collision_meshes=(str(mesh), *prepared.collision_meshes[1:]))
    return moved, mesh


def _no_build(*args, **kwargs):
    raise AssertionError("the collision geometry was rebuilt although the cache holds it")


def _assert_same_model(a: pin.Model, b: pin.Model) -> None:
    assert list(a.names) == list(b.names) and list(a.parents) == list(b.parents)
    for j in range(a.njoints):
        assert a.joints[j].shortname() == b.joints[j].shortname()
        assert np.array_equal(a.jointPlacements[j].homogeneous, b.jointPlacements[j].homogeneous)
        ia, ib = a.inertias[j], b.inertias[j]
        assert ia.mass == ib.mass and np.array_equal(ia.lever, ib.lever)
        assert np.array_equal(ia.inertia, ib.inertia)
    assert [f.name for f in a.frames] == [f.name for f in b.frames]
    for fa, fb in zip(a.frames, b.frames, strict=True):
        assert (fa.parentJoint, fa.parentFrame, fa.type) == (fb.parentJoint, fb.parentFrame,
                                                            fb.type)
        assert np.array_equal(fa.placement.homogeneous, fb.placement.homogeneous)
    for attr in ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit"):
        assert np.array_equal(getattr(a, attr), getattr(b, attr)), attr


def _assert_same_geometry(a: pin.GeometryModel, b: pin.GeometryModel) -> None:
    assert a.ngeoms == b.ngeoms
    for oa, ob in zip(a.geometryObjects, b.geometryObjects, strict=True):
        assert (oa.name, oa.parentJoint, oa.parentFrame, oa.meshPath) == \
            (ob.name, ob.parentJoint, ob.parentFrame, ob.meshPath)
        assert np.array_equal(oa.placement.homogeneous, ob.placement.homogeneous)
        assert np.array_equal(oa.meshScale, ob.meshScale)
        ga, gb = oa.geometry, ob.geometry
        assert type(ga) is type(gb)
        if isinstance(ga, coal.BVHModelBase):
            assert np.array_equal(ga.vertices(), gb.vertices())
            assert (ga.num_tris, ga.getNumBVs()) == (gb.num_tris, gb.getNumBVs())
            assert np.array_equal(mesh_triangles(ga), mesh_triangles(gb))
        elif isinstance(ga, coal.Box):
            assert np.array_equal(ga.halfSide, gb.halfSide)
    assert [(p.first, p.second) for p in a.collisionPairs] == \
        [(p.first, p.second) for p in b.collisionPairs]


def _distances(model, geom, qs):
    """(Q, P) coal distances of every collision pair of ``geom`` at each q, m."""
    data, gdata = model.createData(), geom.createData()
    out = []
    for q in qs:
        pin.computeDistances(model, data, geom, gdata, q)
        out.append([r.min_distance for r in gdata.distanceResults])
    return np.array(out)


@pytest.mark.parametrize("name", ARMS)
def test_a_robot_read_from_the_cache_is_the_robot_pinocchio_builds(name, cache_dir,
                                                                    monkeypatch):
    monkeypatch.setenv("URRRT_NO_CACHE", "1")
    fresh = Robot.load(name)
    assert not cache_dir.exists()
    monkeypatch.delenv("URRRT_NO_CACHE")
    first = Robot.load(name)  # built and stored
    assert len(list(cache_dir.glob("*.npz"))) == 1 and len(list(cache_dir.glob("*.bin"))) == 1
    with monkeypatch.context() as m:
        m.setattr(robot_module.pin, "buildGeomFromUrdfString", _no_build)
        cached = Robot.load(name)  # read back
    for robot in (first, cached):
        _assert_same_model(fresh.model, robot.model)
        _assert_same_geometry(fresh.collision_model, robot.collision_model)
        assert robot.joint_names == fresh.joint_names
        assert np.array_equal(robot.T_root_base_link, fresh.T_root_base_link)
    rng = np.random.default_rng(11)
    qs = rng.uniform(fresh.q_lower, fresh.q_upper, size=(40, 6))
    d_fresh = _distances(fresh.model, fresh.collision_model, qs)
    d_cached = _distances(cached.model, cached.collision_model, qs)
    assert d_fresh.shape[1] == len(fresh.collision_model.collisionPairs) > 0
    assert (d_fresh <= 0).any() and (d_fresh > 0).any()  # both verdicts occur
    assert np.array_equal(d_fresh, d_cached)


def test_every_input_changes_the_key(tmp_path):
    prepared = _prepared("ur5")
    key = model_cache.geometry_key(prepared)
    assert model_cache.geometry_key(_prepared("ur5")) == key
    assert model_cache.geometry_key(_prepared("ur10")) != key
    longer = prepared.xml.replace("<robot ", "<robot urrrt_test=\"1\" ", 1)
    assert model_cache.geometry_key(dataclasses.replace(prepared, xml=longer)) != key
    # a copied mesh: its own path, then its content, not its timestamp, is in the key
    moved, mesh = _with_copied_mesh(prepared, tmp_path)
    moved_key = model_cache.geometry_key(moved)
    assert moved_key != key
    mesh.touch()
    assert model_cache.geometry_key(moved) == moved_key
    mesh.write_bytes(mesh.read_bytes() + b"\n")
    assert model_cache.geometry_key(moved) != moved_key


def test_the_key_follows_the_versions_and_the_code(monkeypatch):
    prepared = _prepared("ur5")
    key = model_cache.geometry_key(prepared)
    for target, attr, value in ((model_cache, "MODEL_FORMAT", model_cache.MODEL_FORMAT + 1),
                                (model_cache.pin, "__version__", "0.0.0"),
                                (model_cache.coal, "__version__", "0.0.0"),
                                (model_cache, "sources_digest", lambda sources: "another")):
        with monkeypatch.context() as m:
            m.setattr(target, attr, value)
            assert model_cache.geometry_key(prepared) != key, attr
    assert model_cache.geometry_key(prepared) == key


def test_the_collision_meshes_are_those_pinocchio_reads():
    prepared = _prepared("ur5")
    model = pin.buildModelFromXML(prepared.xml)
    geom = pin.buildGeomFromUrdfString(model, prepared.xml, pin.GeometryType.COLLISION)
    assert list(prepared.collision_meshes) == [o.meshPath for o in geom.geometryObjects
                                               if isinstance(o.geometry, coal.BVHModelBase)]


def test_a_planted_entry_of_another_key_is_rebuilt_not_read(cache_dir):
    ur5, ur10 = _prepared("ur5"), _prepared("ur10")
    calls: list = []
    model_cache.cached_geometry(ur5, _builder(ur5, calls))
    (ur5_index,) = cache_dir.glob("*.npz")
    ur10_index = model_cache.cache_file(model_cache.KIND, model_cache.geometry_key(ur10))
    shutil.copyfile(ur5_index, ur10_index)  # the UR5's entry under the UR10's name
    geom = model_cache.cached_geometry(ur10, _builder(ur10, calls))
    assert calls == [ur5.path, ur10.path]
    fresh = _builder(ur10, [])()
    _assert_same_geometry(fresh, geom)
    # the UR10's own key, but naming the UR5's model file: rejected
    ur5_bin = str(model_cache.read_npz(ur5_index)["model"])
    model_cache.write_npz(ur10_index, {"key": np.array(model_cache.geometry_key(ur10)),
                                       "model": np.array(ur5_bin)})
    geom = model_cache.cached_geometry(ur10, _builder(ur10, calls))
    assert calls == [ur5.path, ur10.path, ur10.path]
    _assert_same_geometry(fresh, geom)
    geom = model_cache.cached_geometry(ur10, _no_build)  # the rewritten entry is read
    _assert_same_geometry(fresh, geom)
    assert len(list(cache_dir.glob("*.bin"))) == 2  # one model per key: older ones deleted


def test_a_damaged_or_missing_model_file_is_rebuilt(cache_dir):
    prepared = _prepared("ur5")
    calls: list = []
    model_cache.cached_geometry(prepared, _builder(prepared, calls))
    (model_file,) = cache_dir.glob("*.bin")
    data = model_file.read_bytes()
    model_file.write_bytes(data[: len(data) // 3])
    fresh = _builder(prepared, [])()
    _assert_same_geometry(fresh, model_cache.cached_geometry(prepared,
                                                             _builder(prepared, calls)))
    assert len(calls) == 2
    for f in cache_dir.glob("*.bin"):
        f.unlink()
    _assert_same_geometry(fresh, model_cache.cached_geometry(prepared,
                                                             _builder(prepared, calls)))
    assert len(calls) == 3
    (index,) = cache_dir.glob("*.npz")
    index.write_bytes(b"garbage")
    _assert_same_geometry(fresh, model_cache.cached_geometry(prepared,
                                                             _builder(prepared, calls)))
    assert len(calls) == 4
    _assert_same_geometry(fresh, model_cache.cached_geometry(prepared, _no_build))


def test_no_file_is_written_when_the_cache_is_off(cache_dir, monkeypatch):
    monkeypatch.setenv("URRRT_NO_CACHE", "1")
    prepared = _prepared("ur5")
    calls: list = []
    model_cache.cached_geometry(prepared, _builder(prepared, calls))
    assert len(calls) == 1 and not cache_dir.exists()


def test_a_mesh_changed_while_it_is_read_is_not_stored(cache_dir, tmp_path):
    prepared = _prepared("ur5")
    moved, mesh = _with_copied_mesh(prepared, tmp_path)
    build = _builder(moved, [])

    def build_then_edit():
        geom = build()
        mesh.write_bytes(mesh.read_bytes() + b"\n")  # after the key was taken
        return geom
    model_cache.cached_geometry(moved, build_then_edit)
    assert not cache_dir.exists() or not list(cache_dir.iterdir())
