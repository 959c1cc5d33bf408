"""Round trips through a real RideLogWriter and forksim.log.read: values, metadata, events, poses,
the completion marker, and a log that is never written over an existing file."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import forksim.log
from forksim.errors import LogError
from forksim.log.format import Completion
from forksim.log.writer import POSE_RATE_HZ, RideLogWriter, partial_path

import log_synth

N = 2345  # not a multiple of the block length: partial blocks at flushes and close


@pytest.fixture(scope="module")
def ride(tmp_path_factory):
    path = tmp_path_factory.mktemp("ride") / "ride.mcap"
    meta = {"ride_config": {"terrain": '"flat"', "seed": "3"}, "versions": {"forksim": "0.1.0", "mujoco": "x"}}
    w = RideLogWriter(path, meta)
    data = log_synth.write_ride(w, N)
    w.events([(500_000_000, "lockout", "lockout engaged", "info"),
              (1_234_000_000, "bottom-out", "fork bottomed out (120.0 mm)", "warning")])
    where = w.close(Completion("finished", N * 1e-3, N))
    return path, meta, data, where


def test_values_round_trip_exactly(ride):
    path, _, data, _ = ride
    log = forksim.log.read(path)
    assert set(log.channels) == set(log_synth.CHANNELS)
    t_ns = np.arange(N, dtype=np.int64) * log_synth.DT_NS
    for name, fields in log_synth.CHANNELS.items():
        ch = log.channels[name]
        assert set(ch) == set(fields) | {"t_s", "t_ns"}
        assert_array_equal(ch["t_ns"], t_ns)
        assert_array_equal(ch["t_s"], t_ns * 1e-9)
        for j, field in enumerate(fields):
            assert ch[field].dtype == np.float64
            assert_array_equal(ch[field], data[name][:, j], err_msg=f"{name}.{field}")


def test_metadata_and_completion_round_trip(ride):
    path, meta, _, _ = ride
    log = forksim.log.read(path)
    for name, record in meta.items():
        assert log.metadata[name] == record
    assert log.metadata["forksim.log"]["format_version"] == "2"
    assert log.config() == {"terrain": "flat", "seed": 3}
    assert log.completion == Completion("finished", N * 1e-3, N)
    assert log.completion.complete and log.recovered is None


def test_a_finished_log_is_renamed_from_its_partial_name(ride):
    path, _, _, where = ride
    assert where == path and path.exists() and not partial_path(path).exists()
    assert partial_path(path).name == "ride.partial.mcap"


def test_events_sorted_by_time(ride):
    log = forksim.log.read(ride[0])
    assert [(e.t_s, e.kind) for e in log.events] == [(0.5, "lockout"), (1.234, "bottom-out")]
    assert log.events[1].message == "fork bottomed out (120.0 mm)"


def test_poses_at_the_pose_rate_with_body_frames(ride):
    log = forksim.log.read(ride[0])
    pos, quat = log_synth.poses(N)
    p = log.poses
    assert p.body_names == log_synth.BODIES
    assert p.frame_ids == tuple(f"body/{b}" for b in log_synth.BODIES)
    step = int(round(1e3 / POSE_RATE_HZ))  # the first pose of each pose period, at a 1 ms step
    assert_array_equal(p.t_ns, np.arange(0, N, step) * log_synth.DT_NS)
    assert_array_equal(p.pos, pos[::step])
    assert_array_equal(p.quat_wxyz, quat[::step])


@pytest.mark.parametrize("names,words", [
    (("p[l] Pa",), "'p[l] Pa' is not an ASCII identifier"), (("2nd",), "'2nd' is not"),
    (("class",), "'class' is not an ASCII identifier [A-Za-z_][A-Za-z0-9_]*, not a Python keyword"),
    (("kraft_\u00e9",), "'kraft_\u00e9' is not"), (("x", "x"), "'x' named twice")])
def test_field_names_a_reader_would_see_renamed_are_refused(tmp_path, names, words):
    # they were written under protobuf identifiers (p_l__Pa, f_2nd, class_) that other readers show
    with pytest.raises(LogError, match=re.escape(f"channel '/fork/state': {words}")):
        with RideLogWriter(tmp_path / "odd.mcap", {}) as w:
            w.add_channel("/fork/state", names)


def test_an_interrupted_log_keeps_its_partial_name_and_says_why(tmp_path):
    path = tmp_path / "cut.mcap"
    with pytest.raises(KeyboardInterrupt):
        with RideLogWriter(path, {}) as w:
            h = w.add_channel("/fork", ("travel_m",))
            w.begin()
            w.write_block(h, np.arange(1500) * log_synth.DT_NS, np.zeros((1500, 1)))
            raise KeyboardInterrupt("SIGINT")
    assert not path.exists()
    log = forksim.log.read(partial_path(path))
    assert log.completion.outcome == "interrupted" and not log.completion.complete
    assert log.completion.t_end_s == pytest.approx(1.499)
    assert log.channels["/fork"]["t_ns"].size == 1500


def test_a_log_never_replaces_a_file(tmp_path):
    old = tmp_path / "old.mcap"
    old.write_bytes(b"an earlier log")
    with pytest.raises(LogError, match=r"old\.mcap: exists"):
        RideLogWriter(old, {})
    partial_path(tmp_path / "new.mcap").write_bytes(b"a killed ride's log")
    with pytest.raises(LogError, match=r"new\.partial\.mcap: exists \(the partial log of an earlier ride\)"):
        RideLogWriter(tmp_path / "new.mcap", {})
    assert old.read_bytes() == b"an earlier log"
    assert partial_path(tmp_path / "new.mcap").read_bytes() == b"a killed ride's log"


def test_read_errors_are_one_line_naming_the_file(tmp_path):
    with pytest.raises(LogError, match="no such file"):
        forksim.log.read(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    with pytest.raises(LogError, match=r"junk\.mcap: not an MCAP file"):
        forksim.log.read(junk)
    with pytest.raises(LogError, match="is a directory"):
        forksim.log.read(tmp_path)


def test_same_input_same_bytes(tmp_path):
    paths = []
    for i in range(2):
        path = tmp_path / f"run{i}.mcap"
        w = RideLogWriter(path, {"ride_config": {"seed": "1"}})
        log_synth.write_ride(w, 1700)
        w.event(900_000_000, "qr", "quick-release valve open")
        w.close(Completion("finished", 1.7, 1700))
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()
