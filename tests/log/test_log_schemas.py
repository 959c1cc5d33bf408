"""Every schema of a log by name, and every message decoded with mcap-protobuf-support's decoder."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from numpy.testing import assert_array_equal

from forksim.log.scene import terrain_mesh
from forksim.log.writer import BLOCK_SAMPLES, RideLogWriter

import log_synth

N = 1234

MJCF = """
<mujoco model="mini">
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="frame" pos="0 0 0.7">
      <freejoint name="root"/>
      <geom name="tube" type="capsule" size="0.02 0.3" rgba="0.8 0.1 0.1 1"/>
      <geom name="bb" type="box" size="0.05 0.04 0.03" pos="0 0 -0.2"/>
      <geom name="collision_only" type="sphere" size="0.1" group="3"/>
      <body name="fork_lowers" pos="0.5 0 -0.1">
        <joint name="fork" type="slide" axis="0 0 1"/>
        <geom name="leg" type="cylinder" size="0.016 0.2" rgba="0.1 0.1 0.1 1"/>
        <body name="front_wheel" pos="0 0 -0.2">
          <joint name="front_hub" type="hinge" axis="0 1 0"/>
          <geom name="tire" type="cylinder" size="0.37 0.03" euler="90 0 0"/>
          <geom name="hub" type="ellipsoid" size="0.03 0.04 0.03"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


class Profile:
    """A terrain-shaped input (the x_m, z_m profile the scene extrudes)."""

    def __init__(self):
        self.x_m = np.linspace(0.0, 20.0, 401)
        self.z_m = np.where(self.x_m > 10.0, 0.1, 0.0)


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("schemas") / "ride.mcap"
    model = mujoco.MjModel.from_xml_string(MJCF)
    with RideLogWriter(path, {"ride_config": {"seed": "0"}}) as w:
        w.set_scene(model, Profile())
        data = log_synth.write_ride(w, N)
        w.event(100_000_000, "qr", "quick-release valve open")
    return path, data, model


def _decoded(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        msgs = list(reader.iter_decoded_messages())
    return summary, msgs


def test_every_schema_by_name(log_path):
    summary, _ = _decoded(log_path[0])
    names = {s.name for s in summary.schemas.values()}
    expected = {f"forksim.log.{stem}{kind}" for stem in ("Fork", "Wheels", "Bike", "Rider")
                for kind in ("Block", "Sample")}
    expected |= {"foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.Log"}
    assert names == expected
    assert {s.encoding for s in summary.schemas.values()} == {"protobuf"}
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics["/tf"] == "foxglove.FrameTransforms"
    assert topics["/scene"] == "foxglove.SceneUpdate"
    assert topics["/events"] == "foxglove.Log"
    assert topics["fork"] == "forksim.log.ForkBlock" and topics["fork/samples"] == "forksim.log.ForkSample"
    assert {c.message_encoding for c in summary.channels.values()} == {"protobuf"}


def test_every_message_decodes(log_path):
    summary, msgs = _decoded(log_path[0])
    assert len(msgs) == summary.statistics.message_count
    for m in msgs:
        assert m.decoded_message.DESCRIPTOR.full_name == m.schema.name
        assert m.decoded_message.SerializeToString()  # a real, re-serializable message


def test_block_messages_carry_every_sample(log_path):
    path, data, _ = log_path
    _, msgs = _decoded(path)
    blocks = [m.decoded_message for m in msgs if m.channel.topic == "fork"]
    t = np.concatenate([np.asarray(b.t_ns) for b in blocks])
    assert_array_equal(t, np.arange(N) * log_synth.DT_NS)
    travel = np.concatenate([np.asarray(b.travel_m) for b in blocks])
    assert_array_equal(travel, data["fork"][:, 0])
    assert max(len(b.t_ns) for b in blocks) == BLOCK_SAMPLES


def test_sample_channel_is_the_decimated_copy(log_path):
    path, data, _ = log_path
    _, msgs = _decoded(path)
    samples = [m for m in msgs if m.channel.topic == "fork/samples"]
    idx = np.arange(0, N, 10)  # 100 Hz of a 1 kHz channel
    assert_array_equal([m.decoded_message.t_ns for m in samples], idx * log_synth.DT_NS)
    assert_array_equal([m.message.log_time for m in samples], idx * log_synth.DT_NS)
    for j, field in enumerate(log_synth.FORK_FIELDS):
        assert_array_equal([getattr(m.decoded_message, field) for m in samples], data["fork"][idx, j])


def test_tf_frames_are_the_bodies_under_world(log_path):
    _, msgs = _decoded(log_path[0])
    tfs = [m.decoded_message for m in msgs if m.channel.topic == "/tf"]
    assert len(tfs) == int(np.ceil(N / 20))
    for msg in tfs:
        assert [t.child_frame_id for t in msg.transforms] == list(log_synth.BODIES)
        assert {t.parent_frame_id for t in msg.transforms} == {"world"}
    q = tfs[7].transforms[0].rotation
    assert q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0)


def test_scene_has_the_model_geoms_per_body_and_the_terrain(log_path):
    path, _, model = log_path
    _, msgs = _decoded(path)
    (scene,) = [m.decoded_message for m in msgs if m.channel.topic == "/scene"]
    ents = {e.id: e for e in scene.entities}
    assert set(ents) == {"body/frame", "body/fork_lowers", "body/front_wheel", "terrain"}
    frame = ents["body/frame"]
    assert frame.frame_id == "frame" and frame.frame_locked
    # capsule -> cylinder + 2 end spheres; box -> cube of full sizes; group-3 sphere left out
    assert len(frame.cylinders) == 1 and len(frame.spheres) == 2 and len(frame.cubes) == 1
    assert (frame.cylinders[0].size.x, frame.cylinders[0].size.z) == pytest.approx((0.04, 0.6))
    assert (frame.cubes[0].size.x, frame.cubes[0].size.y, frame.cubes[0].size.z) == pytest.approx((0.1, 0.08, 0.06))
    assert frame.cubes[0].pose.position.z == pytest.approx(-0.2)
    assert [s.pose.position.z for s in frame.spheres] == pytest.approx([-0.3, 0.3])
    assert frame.cylinders[0].color.r == pytest.approx(0.8)
    wheel = ents["body/front_wheel"]
    assert wheel.cylinders[0].size.x == pytest.approx(0.74)
    # the tire is turned 90 deg about x: its axis is the wheel's y axis
    o = wheel.cylinders[0].pose.orientation
    assert (o.w, o.x) == pytest.approx((np.cos(np.pi / 4), np.sin(np.pi / 4)))
    terrain = ents["terrain"]
    assert terrain.frame_id == "world"
    tri = terrain.triangles[0]
    prof = Profile()
    assert len(tri.points) == 2 * prof.x_m.size
    assert len(tri.indices) == 6 * (prof.x_m.size - 1)
    z = np.array([p.z for p in tri.points])
    assert_array_equal(z[0::2], prof.z_m)
    assert {p.y for p in tri.points} == {-1.5, 1.5}


def test_terrain_mesh_triangles_face_up():
    verts, tri = terrain_mesh(np.linspace(0, 1, 5), np.zeros(5), 2.0)
    a, b, c = (verts[tri.reshape(-1, 3)[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    assert np.all(normals[:, 2] > 0)
