"""`replay --foxglove-layout`: every path and frame in the layout exists in the log it was made for."""

from __future__ import annotations

import json

import numpy as np

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

import forksim.log
from forksim.bike.config import RideConfig
from forksim.bike.ride import run_ride
from forksim.cli.main import main as cli


def _schemas_and_first_messages(path):
    """topic -> (message class, first decoded message), straight from the MCAP file."""
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        classes = {}
        for ch in summary.channels.values():
            sc = summary.schemas[ch.schema_id]
            pool = descriptor_pool.DescriptorPool()
            files = list(descriptor_pb2.FileDescriptorSet.FromString(sc.data).file)
            while files:
                for fd in list(files):
                    try:
                        pool.Add(fd)
                        files.remove(fd)
                    except TypeError:  # a dependency not added yet
                        continue
            classes[ch.topic] = message_factory.GetMessageClass(pool.FindMessageTypeByName(sc.name))
        for _, ch, msg in reader.iter_messages():
            if ch.topic not in out:
                out[ch.topic] = (classes[ch.topic], classes[ch.topic].FromString(msg.data))
    return out


def _message_paths(layout):
    for pid, cfg in layout["configById"].items():
        for series in cfg.get("paths", []):
            yield pid, series["value"]


def _tf_child_frames(path):
    frames, parents = set(), set()
    with open(path, "rb") as f:
        reader = make_reader(f)
        from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

        for _, ch, msg in reader.iter_messages(topics=["/tf"]):
            for tf in FrameTransforms.FromString(msg.data).transforms:
                frames.add(tf.child_frame_id)
                parents.add(tf.parent_frame_id)
    return frames, parents


def _layout(log_path, tmp_path):
    out = tmp_path / "layout.json"
    assert cli(["replay", str(log_path), "--foxglove-layout", str(out)]) == 0
    return json.loads(out.read_text())


def test_every_message_path_resolves_in_the_default_ride(default_ride_log, tmp_path):
    layout = _layout(default_ride_log, tmp_path)
    schemas = _schemas_and_first_messages(default_ride_log)
    paths = list(_message_paths(layout))
    assert len(paths) >= 2 + 2 + 6  # travel, rate, the two valve flags, six rider accelerations
    for pid, path in paths:
        topic, _, field = path.partition(".")
        assert topic in schemas, f"{pid}: topic {topic} not in the log"
        cls, msg = schemas[topic]
        assert field in cls.DESCRIPTOR.fields_by_name, f"{pid}: {path} is not a field of {cls.DESCRIPTOR.full_name}"
        assert isinstance(getattr(msg, field), float)  # a number a Plot can draw
    kinds = {pid.split("!")[0] for pid in layout["configById"]}
    assert kinds == {"3D", "Plot", "StateTransitions", "RosOut"}
    assert layout["configById"]["RosOut!events"]["topicToRender"] in schemas


def test_layout_plots_the_logged_values(default_ride_log, tmp_path):
    layout = _layout(default_ride_log, tmp_path)
    log = forksim.log.read(default_ride_log)
    series = {p.split(".")[-1] for _, p in _message_paths(layout)}
    assert {"travel_m", "rate_m_s"} <= series
    flags = {s["value"].split(".")[-1] for s in layout["configById"]["StateTransitions!valves"]["paths"]}
    assert flags == {"locked_out", "qr_open"}  # the auto damper's 0/1 fields, not its pressures
    assert set(log.channels["/rider_accel"]) - {"t_s", "t_ns"} <= series


def test_every_frame_the_3d_panel_names_is_a_tf_child(default_ride_log, tmp_path):
    layout = _layout(default_ride_log, tmp_path)
    children, parents = _tf_child_frames(default_ride_log)
    panel = layout["configById"]["3D!ride"]
    named = {panel["followTf"]} | {k.removeprefix("frame:") for k in panel["transforms"]}
    assert named <= children and named
    assert panel["followTf"].rsplit("/", 1)[-1] == "frame"  # the camera follows the bike's frame
    assert panel["fixedFrame"] in parents  # the world the bodies' poses are given in
    assert "/scene" in panel["topics"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


def test_a_linear_damper_gets_no_valve_panel(tmp_path):
    path = tmp_path / "linear.mcap"
    run_ride(RideConfig(fork="linear", terrain="flat", duration_s=1.0, planar=True), log_path=path, progress=False)
    layout = _layout(path, tmp_path)
    assert "StateTransitions!valves" not in layout["configById"]
    schemas = _schemas_and_first_messages(path)
    for _, p in _message_paths(layout):
        topic, _, field = p.partition(".")
        assert field in schemas[topic][0].DESCRIPTOR.fields_by_name


def test_a_lockout_ride_plots_its_blowoff_opening(tmp_path):
    """The lockout's blow-off logs its opening in [0, 1], which takes values between as the valve
    opens over its force band: where it opened, the layout plots it (it was dropped, not being
    0/1), and the video overlay bands it."""
    from forksim.replay.overlay import Overlay

    path = tmp_path / "lockout.mcap"
    run_ride(RideConfig(fork="lockout", terrain="drop-to-flat", duration_s=6.0, planar=True), log_path=path,
             progress=False)
    log = forksim.log.read(path)
    opening = log.channels["/damper"]["blowoff_open"]
    assert 0.0 < opening.max() <= 1.0 and ((opening > 0.0) & (opening < 1.0)).any()
    config = _layout(path, tmp_path)["configById"]
    assert [p["value"].split(".")[-1] for p in config["Plot!valve_openings"]["paths"]] == ["blowoff_open"]
    schemas = _schemas_and_first_messages(path)
    for _, p in _message_paths({"configById": config}):
        topic, _, field = p.partition(".")
        assert field in schemas[topic][0].DESCRIPTOR.fields_by_name
    bands = dict(Overlay(log, 320, 240, travel_max_m=0.12, split_m_s=0.1).flags)
    assert bands["blowoff_open"].any() and not bands["blowoff_open"].all()


def test_layout_of_a_missing_log_is_one_line(tmp_path, capsys):
    assert cli(["replay", str(tmp_path / "none.mcap"), "--foxglove-layout", str(tmp_path / "l.json")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.mcap" in err[0]


class _Blinking:
    """A user's damper whose valve opens for one 1 ms step every 50 ms, logged as FLAG (0/1)."""

    FLAG = "open"

    def __init__(self):
        self.state_names = ("force_n", self.FLAG)
        self.n, self.v = 0, 0.0

    def reset(self, travel_m):
        self.n, self.v = 0, 0.0

    def advance(self, dt_s, travel_m, rate_m_s):
        self.n += 1
        self.v = rate_m_s

    def _open(self):
        return self.n % 50 == 25

    def force_n(self):
        return 900.0 * self.v

    def rate_sensitivity_n_s_m(self):
        return 900.0

    def state(self):
        return np.array([self.force_n(), 1.0 if self._open() else 0.0])


class UserOpenField(_Blinking):
    FLAG = "open"


class UserQrFlag(_Blinking):
    FLAG = "qr_open"


def _sample_values(path, topic, field):
    """Every value of one field in a viewer copy, in order, decoded from the MCAP file."""
    out = []
    with open(path, "rb") as f:
        from mcap_protobuf.decoder import DecoderFactory

        for _, _, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=[topic]):
            out.append(getattr(msg, field))
    return np.array(out)


def test_a_user_flag_is_a_state_panel_only_under_a_valve_flag_s_name(tmp_path):
    """One rule (forksim.metrics.events.VALVE_FLAG_FIELDS) decides which damper fields are valve
    flags, for the log's copies and the layout alike: a user's flag logged as `qr_open` has every
    1 ms opening in /damper/samples and gets the state panel; the same flag logged as `open` is
    sampled at 25 Hz, so it gets no state panel whose transitions it would lack."""
    from forksim.log.format import CHANGES_KEY
    from forksim.replay.layout import channels

    for cls, panel in ((UserQrFlag, True), (UserOpenField, False)):
        (tmp := tmp_path / cls.__name__).mkdir()
        path = tmp / "ride.mcap"
        run_ride(RideConfig(fork=f"test_layout:{cls.__name__}", terrain="flat", duration_s=1.0, planar=True),
                 log_path=path, progress=False)
        field = cls.FLAG
        full = forksim.log.read(path).channels["/damper"][field]
        openings = int(np.count_nonzero(np.diff(full) > 0))
        assert openings >= 19                       # one every 50 ms over the second
        copied = json.loads(channels(path)["/damper/samples"].metadata[CHANGES_KEY])
        samples = _sample_values(path, "/damper/samples", field)
        config = _layout(path, tmp)["configById"]
        if panel:
            assert copied == [field]
            assert int(np.count_nonzero(np.diff(samples) > 0)) == openings   # every opening copied
            states = [p["value"].split(".")[-1] for p in config["StateTransitions!valves"]["paths"]]
            assert states == [field]
        else:
            assert copied == []
            assert int(np.count_nonzero(np.diff(samples) > 0)) < openings    # 25 Hz misses most
            assert "StateTransitions!valves" not in config
            assert all(not p.endswith("." + field) for _, p in _message_paths({"configById": config}))
