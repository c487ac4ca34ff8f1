"""Decimated robot meshes for the replay: vertex clustering, cached on disk per mesh file.

The UR visual meshes are COLLADA files of 1,000-30,000 triangles each; inlined as they
are, they made replay.html 9.9 MB.  Vertex clustering (Rossignac and Borrel, 1993)
snaps every vertex to a cubic grid of :data:`VOXEL_M`, merges the vertices of a cell
into their mean and drops the triangles that collapse.  Every output vertex is the mean
of input vertices of one cell, so it lies within ``sqrt(3) x VOXEL_M`` of the surface
it replaces.  The result is kept in the disk cache (:mod:`urrrt.cache`, folder
``replay-meshes``), keyed by the file's path, size, modification time, scale and the
voxel: each mesh file is decimated once.  Lengths in m.
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from urrrt.cache import cache_file, read_npz, write_npz

#: Grid cell of the vertex clustering, m: about a pixel of a 1 m arm on a full-HD screen.
VOXEL_M = 0.004
#: Cache format version, part of every key.
_VERSION = 1


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray,
                     voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering of a triangle mesh.

    Args:
        vertices: (V, 3) m.  faces: (F, 3) vertex indices.  voxel: grid cell, m (> 0).

    Returns:
        (V', 3) float32 vertices, each the mean of the input vertices of one grid cell,
        and (F', 3) uint32 faces: the input faces mapped to their cells, without the
        ones that collapsed (two corners in one cell) or repeat another face.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    cells = np.floor(vertices / voxel).astype(np.int64)
    _, cell_of, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    cell_of = cell_of.reshape(-1)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, cell_of, vertices)
    merged = sums / counts[:, None]
    mapped = cell_of[faces]
    keep = ((mapped[:, 0] != mapped[:, 1]) & (mapped[:, 1] != mapped[:, 2])
            & (mapped[:, 2] != mapped[:, 0]))
    mapped = mapped[keep]
    _, first = np.unique(np.sort(mapped, axis=1), axis=0, return_index=True)
    mapped = mapped[np.sort(first)]
    used, remap = np.unique(mapped, return_inverse=True)
    return merged[used].astype(np.float32), remap.reshape(-1, 3).astype(np.uint32)


def _bvh_arrays(bvh) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices m and (F, 3) faces of a coal BVH mesh."""
    from urrrt.collision.bvh import mesh_triangles

    return np.asarray(bvh.vertices(), dtype=float), mesh_triangles(bvh)


def _cache_file(geom: pin.GeometryObject, voxel: float) -> Path | None:
    """The cache file of a geometry loaded from a mesh file (None: no file to key on, or
    the cache is off)."""
    path = Path(geom.meshPath) if geom.meshPath else None
    if path is None or not path.is_file():
        return None
    st = path.stat()
    scale = ",".join(f"{s:.9g}" for s in np.asarray(geom.meshScale, dtype=float))
    key = f"{_VERSION}|{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|{scale}|{voxel:.9g}"
    return cache_file("replay-meshes", key)


def decimated_mesh(geom: pin.GeometryObject,
                   voxel: float = VOXEL_M) -> tuple[np.ndarray, np.ndarray] | None:
    """The clustered (vertices, faces) of a mesh geometry (in its own frame, scale
    applied), from the cache when it holds them; None for a primitive shape.

    A cache that cannot be read or written is skipped (logged at debug level).
    """
    if not isinstance(geom.geometry, coal.BVHModelBase):
        return None
    cache = _cache_file(geom, voxel)
    stored = read_npz(cache)
    if stored is not None and {"vertices", "faces"} <= stored.keys():
        return stored["vertices"], stored["faces"]
    bvh = geom.geometry
    if bvh.num_tris == 0 and cache is not None:  # an object of replay_visual_model
        bvh = coal.MeshLoader().load(geom.meshPath, np.asarray(geom.meshScale, dtype=float))
    vertices, faces = cluster_vertices(*_bvh_arrays(bvh), voxel)
    write_npz(cache, {"vertices": vertices, "faces": faces})
    return vertices, faces


#: pinocchio's colour of a visual without a URDF colour (RGBA).
DEFAULT_COLOR = (0.9, 0.9, 0.9, 1.0)


def replay_visual_model(robot, voxel: float = VOXEL_M) -> pin.GeometryModel:
    """The robot's visual geometries for a replay, read from its URDF text without
    loading a mesh file when every mesh's decimated copy is in the cache.

    Each object has the name (``<link>_<k>``), parent joint and frame, placement (the
    link's body frame composed with the visual ``<origin>``), mesh file, scale and colour
    that :attr:`Robot.visual_model` gives; a mesh object holds an empty coal mesh, which
    :func:`decimated_mesh` replaces by the file's mesh when its cache entry is gone.
    Reading the COLLADA meshes of a UR arm takes ~0.3 s; this takes ~2 ms.  A URDF with
    a visual this does not read (a relative mesh path, an unknown shape or link) or a
    mesh not in the cache gets :attr:`Robot.visual_model`.
    """
    light = _urdf_visuals(robot)
    if light is None:
        return robot.visual_model
    for obj in light.geometryObjects:
        if isinstance(obj.geometry, coal.BVHModelBase):
            cache = _cache_file(obj, voxel)
            if cache is None or not cache.is_file():
                return robot.visual_model
    return light


def _urdf_visuals(robot) -> pin.GeometryModel | None:
    """:func:`replay_visual_model` from the URDF text, None for a visual it does not read."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(robot.urdf_xml)
    except ET.ParseError:
        return None
    colors = {m.get("name"): _rgba(m) for m in root.findall("material")}
    objs = []
    for link in root.findall("link"):
        visuals = link.findall("visual")
        if not visuals:
            continue
        fid = robot.model.getFrameId(link.get("name"), pin.FrameType.BODY)
        if fid >= len(robot.model.frames):
            return None
        frame = robot.model.frames[fid]
        for k, visual in enumerate(visuals):
            shape = _visual_shape(visual)
            if shape is None:
                return None
            geometry, path, scale = shape
            material = visual.find("material")
            rgba = None
            if material is not None:
                rgba = _rgba(material) or colors.get(material.get("name"))
            objs.append((fid, k, pin.GeometryObject(
                f"{link.get('name')}_{k}", frame.parentJoint, fid,
                frame.placement * _origin(visual), geometry, path, scale, False,
                np.array(rgba or DEFAULT_COLOR))))
    model = pin.GeometryModel()
    for _, _, obj in sorted(objs, key=lambda item: item[:2]):  # pinocchio's order: frames'
        model.addGeometryObject(obj)
    return model


def _rgba(material) -> tuple[float, ...] | None:
    color = material.find("color")
    if color is None or color.get("rgba") is None:
        return None
    return tuple(float(v) for v in color.get("rgba").split())


def _origin(element) -> pin.SE3:
    origin = element.find("origin")
    if origin is None:
        return pin.SE3.Identity()
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))


def _visual_shape(visual) -> tuple[coal.CollisionGeometry, str, np.ndarray] | None:
    """(coal geometry, mesh path, scale) of a URDF ``<visual>``; None if not read here."""
    geometry = visual.find("geometry")
    shapes = list(geometry) if geometry is not None else []
    if len(shapes) != 1:
        return None
    shape, ones = shapes[0], np.ones(3)
    if shape.tag == "mesh":
        path = shape.get("filename", "")
        if not Path(path).is_absolute() or not Path(path).is_file():
            return None
        scale = np.array([float(v) for v in shape.get("scale", "1 1 1").split()])
        return coal.BVHModelOBBRSS(), path, scale
    if shape.tag == "box":
        return coal.Box(*[float(v) for v in shape.get("size").split()]), "BOX", ones
    if shape.tag == "cylinder":
        return (coal.Cylinder(float(shape.get("radius")), float(shape.get("length"))),
                "CYLINDER", ones)
    if shape.tag == "sphere":
        return coal.Sphere(float(shape.get("radius"))), "SPHERE", ones
    return None
