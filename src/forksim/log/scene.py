"""Static scene for viewers: the model's geoms per body frame and the terrain as a mesh.

`scene_update(mj_model, terrain)` builds one foxglove.SceneUpdate:

- one SceneEntity per MuJoCo body that has visible geoms, in the frame named
  after the body (the frame `/tf` moves), `frame_locked` so it follows it;
  boxes -> cubes, spheres/ellipsoids -> spheres, cylinders -> cylinders,
  capsules -> a cylinder plus two end spheres, meshes -> their bounding box;
  planes and height fields are left out (the terrain mesh replaces them);
- one entity "terrain" in frame "world": the profile z(x) extruded across
  the course (laterally uniform, centred on y = 0) as a TriangleListPrimitive.

Only geoms in MuJoCo's default-visible groups 0-2 with non-zero alpha are
drawn (Menagerie puts collision-only geoms in group 3).
"""

from __future__ import annotations

import io
import os
import tempfile

import mujoco
from google.protobuf.descriptor import FieldDescriptor
import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.TriangleListPrimitive_pb2 import TriangleListPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from forksim.errors import LogError
from forksim.log.schemas import varint

WORLD_FRAME = "world"
TERRAIN_COLOR = (0.45, 0.36, 0.25, 1.0)  # chosen: trail-dirt brown
#: Most profile samples drawn; longer profiles are strided (display only).
MAX_TERRAIN_SAMPLES = 20000

_G = mujoco.mjtGeom


def body_name(model, body_id: int) -> str:
    """Frame id of a body: its name, "world" for body 0, "body<i>" if unnamed."""
    if body_id == 0:
        return WORLD_FRAME
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or f"body{body_id}"


def _pose(pos, quat_wxyz) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                orientation=Quaternion(x=x, y=y, z=z, w=w))


def _rotate(quat_wxyz, v) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=np.float64), np.asarray(quat_wxyz, dtype=np.float64))
    return out


def _geom_color(model, g: int) -> Color:
    rgba = model.geom_rgba[g]
    if model.geom_matid[g] >= 0:
        rgba = model.mat_rgba[model.geom_matid[g]]
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _geom_visible(model, g: int) -> bool:
    rgba = model.geom_rgba[g] if model.geom_matid[g] < 0 else model.mat_rgba[model.geom_matid[g]]
    return model.geom_group[g] <= 2 and rgba[3] > 0


def _add_geom(entity: SceneEntity, model, g: int) -> bool:
    """Append geom g's primitive(s) to entity; False for types that are not drawn."""
    kind = model.geom_type[g]
    size = model.geom_size[g]
    pos, quat = model.geom_pos[g], model.geom_quat[g]
    color = _geom_color(model, g)
    if kind == _G.mjGEOM_BOX:
        entity.cubes.add(pose=_pose(pos, quat), size=Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2]), color=color)
    elif kind == _G.mjGEOM_SPHERE:
        d = 2 * size[0]
        entity.spheres.add(pose=_pose(pos, quat), size=Vector3(x=d, y=d, z=d), color=color)
    elif kind == _G.mjGEOM_ELLIPSOID:
        entity.spheres.add(pose=_pose(pos, quat), size=Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2]), color=color)
    elif kind == _G.mjGEOM_CYLINDER:
        d = 2 * size[0]
        entity.cylinders.add(pose=_pose(pos, quat), size=Vector3(x=d, y=d, z=2 * size[1]), color=color,
                             bottom_scale=1.0, top_scale=1.0)
    elif kind == _G.mjGEOM_CAPSULE:
        d, half = 2 * size[0], size[1]
        entity.cylinders.add(pose=_pose(pos, quat), size=Vector3(x=d, y=d, z=2 * half), color=color,
                             bottom_scale=1.0, top_scale=1.0)
        for sign in (-1.0, 1.0):
            end = pos + _rotate(quat, (0.0, 0.0, sign * half))
            entity.spheres.add(pose=_pose(end, quat), size=Vector3(x=d, y=d, z=d), color=color)
    elif kind == _G.mjGEOM_MESH:
        aabb = model.geom_aabb[g]  # centre (3) and half sizes (3) in the geom frame
        centre = pos + _rotate(quat, aabb[:3])
        entity.cubes.add(pose=_pose(centre, quat), size=Vector3(x=2 * aabb[3], y=2 * aabb[4], z=2 * aabb[5]),
                         color=color)
    else:  # plane, height field, sdf: replaced by the terrain mesh or not drawable
        return False
    return True


def terrain_mesh(x_m, z_m, width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (2n, 3) and triangle indices (6(n-1),) of the profile extruded over |y| <= width/2."""
    x = np.asarray(x_m, dtype=np.float64)
    z = np.asarray(z_m, dtype=np.float64)
    if x.ndim != 1 or x.shape != z.shape or x.size < 2:
        raise LogError(f"terrain: x_m and z_m must be equal 1-D arrays of >= 2 samples, got {x.shape} and {z.shape}")
    if x.size > MAX_TERRAIN_SAMPLES:
        stride = int(np.ceil(x.size / MAX_TERRAIN_SAMPLES))
        keep = np.arange(0, x.size, stride)
        if keep[-1] != x.size - 1:  # always end at the course's end
            keep = np.r_[keep, x.size - 1]
        x, z = x[keep], z[keep]
    n = x.size
    half = width_m / 2
    verts = np.empty((2 * n, 3))
    verts[0::2] = np.c_[x, np.full(n, -half), z]
    verts[1::2] = np.c_[x, np.full(n, half), z]
    i = np.arange(n - 1) * 2
    # two counter-clockwise (seen from +z) triangles per segment
    tri = np.c_[i, i + 2, i + 1, i + 1, i + 2, i + 3].reshape(-1)
    return verts, tri.astype(np.int64)


def _varints(values: np.ndarray) -> bytes:
    """Protobuf varints of non-negative ints < 2**35, vectorised (packed repeated uint32 payload)."""
    v = np.asarray(values, dtype=np.uint64)
    groups = np.stack([(v >> np.uint64(7 * k)) & np.uint64(0x7F) for k in range(5)], axis=1).astype(np.uint8)
    nbytes = 1 + sum((v >= np.uint64(1 << (7 * k))).astype(np.int64) for k in range(1, 5))
    keep = np.arange(5)[None, :] < nbytes[:, None]
    more = np.arange(5)[None, :] < (nbytes[:, None] - 1)
    groups[more] |= 0x80
    return groups[keep].tobytes()


def _field_tag(cls, name: str, wire: int) -> bytes:
    return varint((cls.DESCRIPTOR.fields_by_name[name].number << 3) | wire)


def _terrain_entity_bytes(verts: np.ndarray, tri: np.ndarray) -> bytes:
    """The terrain SceneEntity serialized, its points and indices encoded with numpy.

    Filling ~10^5 Point3 messages one by one costs ~0.1 s; the wire format of a
    repeated Point3 is uniform (tag, length 27, three tagged doubles), so it is
    laid out as one array. Serialized protobuf messages concatenate (repeated
    fields append), which is how the hand-encoded parts join the rest.
    """
    r, g, b, a = TERRAIN_COLOR
    base = TriangleListPrimitive(pose=_pose((0, 0, 0), (1, 0, 0, 0)), color=Color(r=r, g=g, b=b, a=a))
    coord_tags = [_field_tag(Point3, c, 1) for c in "xyz"]
    point = b"".join(t + bytes(8) for t in coord_tags)
    head = _field_tag(TriangleListPrimitive, "points", 2) + varint(len(point))
    stride = len(head) + len(point)
    rec = np.zeros((verts.shape[0], stride), dtype=np.uint8)
    rec[:] = np.frombuffer(head + point, dtype=np.uint8)
    off = len(head)
    for k, t in enumerate(coord_tags):
        off += len(t)
        rec[:, off:off + 8] = np.ascontiguousarray(verts[:, k], dtype="<f8").view(np.uint8).reshape(-1, 8)
        off += 8
    # foxglove declares indices fixed32 (schemas 0.4); older schema builds used uint32 varints
    if TriangleListPrimitive.DESCRIPTOR.fields_by_name["indices"].type == FieldDescriptor.TYPE_FIXED32:
        idx = np.ascontiguousarray(tri, dtype="<u4").tobytes()
    else:
        idx = _varints(tri)
    prim = (base.SerializeToString() + rec.tobytes()
            + _field_tag(TriangleListPrimitive, "indices", 2) + varint(len(idx)) + idx)
    ent = SceneEntity(frame_id=WORLD_FRAME, id="terrain", frame_locked=True).SerializeToString()
    return ent + _field_tag(SceneEntity, "triangles", 2) + varint(len(prim)) + prim


def scene_update_bytes(mj_model, terrain, *, width_m: float = 3.0) -> bytes:
    """The serialized SceneUpdate of the model's visible geoms and the terrain (see module docstring)."""
    update = SceneUpdate()
    entities: dict[int, SceneEntity] = {}
    for g in range(mj_model.ngeom):
        if not _geom_visible(mj_model, g):
            continue
        b = int(mj_model.geom_bodyid[g])
        ent = entities.get(b)
        if ent is None:
            ent = SceneEntity(frame_id=body_name(mj_model, b), id=f"body/{body_name(mj_model, b)}",
                              frame_locked=True)
        if _add_geom(ent, mj_model, g):
            entities[b] = ent
    update.entities.extend(entities[b] for b in sorted(entities))
    data = update.SerializeToString()
    if terrain is not None:
        verts, tri = terrain_mesh(terrain.x_m, terrain.z_m, width_m)
        ent = _terrain_entity_bytes(verts, tri)
        data += _field_tag(SceneUpdate, "entities", 2) + varint(len(ent)) + ent
    return data


def scene_update(mj_model, terrain, *, width_m: float = 3.0) -> SceneUpdate:
    """scene_update_bytes as a foxglove.SceneUpdate message object."""
    return SceneUpdate.FromString(scene_update_bytes(mj_model, terrain, width_m=width_m))


def model_bytes(mj_model) -> bytes:
    """The compiled model as MuJoCo binary (MJB), so a replay can render it without the MJCF."""
    buf = np.zeros(mujoco.mj_sizeModel(mj_model), dtype=np.uint8)
    mujoco.mj_saveModel(mj_model, None, buf)
    return buf.tobytes()


def model_from_bytes(data: bytes):
    """Load an MJB written by model_bytes (MuJoCo loads binaries from a path only)."""
    fd, tmp = tempfile.mkstemp(suffix=".mjb")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        return mujoco.MjModel.from_binary_path(tmp)
    finally:
        os.unlink(tmp)


def terrain_bytes(terrain) -> bytes:
    """The terrain profile (x_m, z_m) as an .npz, for renderers that need the ground."""
    out = io.BytesIO()
    if terrain is None:
        np.savez(out, x_m=np.zeros(0), z_m=np.zeros(0))
    else:
        np.savez(out, x_m=np.asarray(terrain.x_m, dtype=np.float64), z_m=np.asarray(terrain.z_m, dtype=np.float64))
    return out.getvalue()
