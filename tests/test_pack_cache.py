"""The disk cache of the robot mesh packs (urrrt/collision/pack_cache.py): what it reads
back is the pack a fresh build gives, bit for bit."""

from __future__ import annotations

import dataclasses
import shutil

import coal
import numpy as np
import pinocchio as pin
import pytest

from urrrt.collision import pack_cache
from urrrt.collision.checker import GeometryPack, geometry_pack
from urrrt.kinematics.robot import Robot


@pytest.fixture(scope="module")
def robot():
    return Robot.load("ur5")


@pytest.fixture()
def cache_dir(cache_root):
    return cache_root / pack_cache.KIND


def _flat(value, prefix=""):
    """Every leaf of a pack record, by dotted name."""
    if value is None or isinstance(value, (float, np.ndarray)):
        return {prefix: value}
    names = ([f.name for f in dataclasses.fields(value)] if dataclasses.is_dataclass(value)
             else value._fields)
    out = {}
    for name in names:
        out.update(_flat(getattr(value, name), f"{prefix}.{name}" if prefix else name))
    return out


def _assert_identical(a: GeometryPack, b: GeometryPack) -> None:
    fa, fb = _flat(a), _flat(b)
    assert fa.keys() == fb.keys()
    for name, va in fa.items():
        vb = fb[name]
        if isinstance(va, np.ndarray):
            assert isinstance(vb, np.ndarray), name
            assert (va.dtype, va.shape) == (vb.dtype, vb.shape), name
            assert va.tobytes() == vb.tobytes(), name
            assert vb.flags.c_contiguous and vb.flags.aligned, name  # numba's array type
        else:
            assert type(va) is type(vb) and va == vb, name


def _counting(calls: list):
    def build(geom):
        calls.append(geom)
        return geometry_pack(geom)
    return build


def test_packs_read_back_are_identical_to_fresh_builds(robot, cache_dir):
    objs = robot.collision_model.geometryObjects
    fresh = [geometry_pack(o.geometry) for o in objs]
    n_files = sum(pack_cache.mesh_key(o) is not None for o in objs)
    assert n_files == 7  # the UR5's seven URDF meshes
    assert sum(pack_cache.pack_key(o) is not None for o in objs) == len(objs) == 8

    calls: list = []
    first = pack_cache.cached_packs(objs, _counting(calls), GeometryPack)
    assert len(calls) == len(objs) and len(list(cache_dir.iterdir())) == len(objs)
    calls.clear()
    second = pack_cache.cached_packs(objs, _counting(calls), GeometryPack)
    assert calls == []  # every pack read back, the box's too
    for a, b, c in zip(fresh, first, second, strict=True):
        _assert_identical(a, b)
        _assert_identical(a, c)


def test_a_damaged_file_is_rebuilt_and_rewritten(robot, cache_dir):
    objs = robot.collision_model.geometryObjects
    pack_cache.cached_packs(objs, geometry_pack, GeometryPack)
    files = sorted(cache_dir.iterdir())
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 3])  # partial
    files[1].write_bytes(b"garbage")
    calls: list = []
    again = pack_cache.cached_packs(objs, _counting(calls), GeometryPack)
    assert len(calls) == len(objs) - len(files) + 2 == 2
    for obj, pack in zip(objs, again, strict=True):
        _assert_identical(pack, geometry_pack(obj.geometry))
    calls.clear()
    pack_cache.cached_packs(objs, _counting(calls), GeometryPack)  # the rewritten files read
    assert calls == []


def test_a_file_of_another_layout_is_rebuilt(robot, cache_dir):
    obj = robot.collision_model.geometryObjects[0]
    path = pack_cache.cache_file(pack_cache.KIND, pack_cache.mesh_key(obj))
    arrays = pack_cache.encode(geometry_pack(obj.geometry))
    arrays.pop("hull")  # a field missing
    pack_cache.write_npz(path, {"key": np.array(pack_cache.mesh_key(obj)), **arrays})
    calls: list = []
    (pack,) = pack_cache.cached_packs([obj], _counting(calls), GeometryPack)
    assert len(calls) == 1
    _assert_identical(pack, geometry_pack(obj.geometry))


def test_the_key_follows_the_mesh_content_not_its_timestamp(robot, tmp_path):
    src = robot.collision_model.geometryObjects[0]
    mesh = tmp_path / ("copy" + "".join(src.meshPath.rpartition(".")[1:]))
    shutil.copyfile(src.meshPath, mesh)
    obj = pin.GeometryObject(src.name, src.parentJoint, src.placement, src.geometry)
    obj.meshPath, obj.meshScale = str(mesh), src.meshScale
    key = pack_cache.mesh_key(obj)
    assert key is not None and key == pack_cache.mesh_key(src)  # same bytes, same key
    mesh.touch()
    assert pack_cache.mesh_key(obj) == key
    mesh.write_bytes(mesh.read_bytes() + b"\n")
    assert pack_cache.mesh_key(obj) != key
    obj.meshPath = str(tmp_path / "gone.stl")
    assert pack_cache.mesh_key(obj) is None


def test_the_key_follows_the_scale_and_the_builder_code(robot, monkeypatch):
    src = robot.collision_model.geometryObjects[0]
    obj = pin.GeometryObject(src.name, src.parentJoint, src.placement, src.geometry)
    obj.meshPath, obj.meshScale = src.meshPath, src.meshScale * 1.001
    assert pack_cache.mesh_key(obj) != pack_cache.mesh_key(src)
    key = pack_cache.mesh_key(src)
    assert pack_cache.mesh_key(src, code="another digest") != key
    monkeypatch.setattr(pack_cache, "PACK_FORMAT", pack_cache.PACK_FORMAT + 1)
    assert pack_cache.mesh_key(src) != key


def test_no_file_is_written_when_the_cache_is_off(robot, cache_dir, monkeypatch):
    monkeypatch.setenv("URRRT_NO_CACHE", "1")
    objs = robot.collision_model.geometryObjects
    packs = pack_cache.cached_packs(objs, geometry_pack, GeometryPack)
    assert len(packs) == len(objs) and not cache_dir.exists()


def test_a_primitive_key_follows_its_type_and_exact_parameters(robot):
    box = next(o for o in robot.collision_model.geometryObjects if isinstance(o.geometry,
                                                                              coal.Box))
    key = pack_cache.pack_key(box)
    assert key is not None and pack_cache.mesh_key(box) is None
    half = np.array(box.geometry.halfSide, dtype=float)
    for other in (coal.Box(*(2 * np.nextafter(half, np.inf))),  # one ulp larger
                  coal.Sphere(float(half[0])), coal.Cylinder(float(half[0]), float(half[1]))):
        obj = pin.GeometryObject(box.name, box.parentJoint, box.placement, other)
        assert pack_cache.pack_key(obj) not in (None, key)
    same = pin.GeometryObject("another", 0, pin.SE3.Identity(), coal.Box(*(2 * half)))
    assert pack_cache.pack_key(same) == key  # the pack is in the shape's own frame
    assert pack_cache.pack_key(box, code="another digest") != key
    assert pack_cache.pack_key(pin.GeometryObject("x", 0, pin.SE3.Identity(),
                                                  coal.TriangleP(*np.eye(3)))) is None


def test_a_planted_pack_of_another_primitive_is_rebuilt_not_read(robot, cache_dir):
    box = next(o for o in robot.collision_model.geometryObjects if isinstance(o.geometry,
                                                                              coal.Box))
    other = pin.GeometryObject("big", 0, pin.SE3.Identity(), coal.Box(1.0, 2.0, 3.0))
    path = pack_cache.cache_file(pack_cache.KIND, pack_cache.pack_key(box))
    pack_cache.write_npz(path, {"key": np.array(pack_cache.pack_key(other)),
                                **pack_cache.encode(geometry_pack(other.geometry))})
    calls: list = []
    (pack,) = pack_cache.cached_packs([box], _counting(calls), GeometryPack)
    assert len(calls) == 1
    _assert_identical(pack, geometry_pack(box.geometry))
