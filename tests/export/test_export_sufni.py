"""`forksim export sufni`: SST v3 bytes as Sufni's DAQ writes them, counts that give back the travel."""

from __future__ import annotations

import json
import math
import re
import struct

import numpy as np
import pytest

import forksim.log
from forksim.cli.main import main as cli
from forksim.export import sst
from forksim.export.sufni import counts_from_travel, travel_from_counts


@pytest.fixture(scope="module")
def exported(default_ride_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("sst") / "00001.SST"
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(out)]) == 0
    return out


def test_file_is_header_and_four_bytes_per_sample(exported, default_ride_log):
    data = exported.read_bytes()
    fork = forksim.log.read(default_ride_log).channels["/fork"]
    n = fork["travel_m"].size
    assert len(data) == 16 + 4 * n
    assert data[0:3] == b"SST" and data[3] == 3
    rate = struct.unpack_from("<H", data, 4)[0]
    assert rate == round(1.0 / np.median(np.diff(fork["t_s"])))  # 1000 Hz at the 1 ms step
    assert data[6:8] == b"\0\0"
    assert struct.unpack_from("<q", data, 8)[0] == int(fork["t_ns"][0] // 1_000_000_000)
    pairs = np.frombuffer(data, dtype="<u2", offset=16).reshape(n, 2)
    assert pairs[:, 0].max() <= 4095 and pairs[:, 0].max() > 0
    assert np.all(pairs[:, 1] == 0xFFFF)  # rear absent


def test_counts_map_back_to_the_logged_travel_within_one_count(exported, default_ride_log, capsys):
    log = forksim.log.read(default_ride_log)
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(exported), "--json", "--overwrite"]) == 0
    setup = json.loads(capsys.readouterr().out)["setup"]
    rec = sst.read(exported)
    back_mm = travel_from_counts(rec.front, setup["sensor_length_mm"], setup["resolution_bits"])  # head angle 90
    logged_mm = log.channels["/fork"]["travel_m"] * 1e3
    mm_per_count = setup["sensor_length_mm"] / (2 ** setup["resolution_bits"] - 1)
    assert np.max(np.abs(back_mm - logged_mm)) <= mm_per_count
    assert setup["head_angle_deg"] == pytest.approx(65.5, abs=0.05)  # models/bike/README.md
    assert setup["sensor_length_mm"] >= setup["fork_stroke_mm"] == pytest.approx(120.0)


def test_export_is_byte_identical(exported, default_ride_log, tmp_path):
    again = tmp_path / "again.SST"
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(again)]) == 0
    assert again.read_bytes() == exported.read_bytes()


def test_export_prints_the_setup_and_what_the_counts_are(default_ride_log, tmp_path, capsys):
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(tmp_path / "ride.sst")]) == 0
    cap = capsys.readouterr()
    for text in ("sensor length", "resolution", "12 bits", "head angle", "65.5", "fork stroke", "120 mm",
                 "AXIAL fork travel", "VERTICAL WHEEL travel", "head angle 90"):
        assert text in cap.out
    # the lower-case name is written (an SST file all the same) and warned of, once, on stderr
    assert [line for line in cap.err.splitlines() if line] == [
        f"forksim export: warning: {tmp_path / 'ride.sst'}: Sufni lists only files ending in upper-case "
        ".SST (e.g. 00001.SST); rename it before importing it there"]
    assert sst.read(tmp_path / "ride.sst").samples > 0


def test_sufni_shows_vertical_travel_with_the_bikes_head_angle():
    counts = counts_from_travel([0.0, 60.0, 120.0], 125.0)
    vertical = travel_from_counts(counts, 125.0, 12, head_angle_deg=65.5)
    np.testing.assert_allclose(vertical, np.array([0.0, 60.0, 120.0]) * math.sin(math.radians(65.5)), atol=0.03)


def test_counts_are_clamped_to_twelve_bits():
    assert counts_from_travel([-3.0, 130.0], 125.0).tolist() == [0, 4095]


@pytest.mark.parametrize("damage, message", [
    (lambda d: b"XYZ" + d[3:], "not an SST file"),
    (lambda d: d[:3] + bytes([4]) + d[4:], "SST version 4"),
    (lambda d: d[:-2], "is not 16 + 4 x samples"),
    (lambda d: d[:10], "too short"),
    (lambda d: d[:4] + b"\0\0" + d[6:], "sample rate 0"),
])
def test_a_bad_measured_file_gets_one_line(exported, default_ride_log, tmp_path, capsys, damage, message):
    bad = tmp_path / "bad.SST"
    bad.write_bytes(damage(exported.read_bytes()))
    with pytest.raises(sst.SstError, match=re.escape(message)):
        sst.read(bad)
    if not message.startswith("not an SST"):  # a file without the magic is read as CSV instead
        rc = cli(["replay", str(default_ride_log), "--against", str(bad), "--sensor-length-mm", "125"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 1 and len(err) == 1 and message in err[0] and "bad.SST" in err[0]


def test_export_of_a_log_that_is_not_there_is_one_line(tmp_path, capsys):
    assert cli(["export", "sufni", str(tmp_path / "no.mcap"), "-o", str(tmp_path / "x.SST")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no.mcap" in err[0]
    assert not (tmp_path / "x.SST").exists()


def test_bad_flag_value_is_usage(default_ride_log, tmp_path):
    # usage: one stderr line, exit 2
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(tmp_path / "x.SST"),
                "--sensor-length-mm", "0"]) == 2


def test_the_start_time_is_bounded_to_the_header_s_int64():
    """The header's start time is struct's 'q': the largest it holds is written and read back; one
    more is refused in one line (it was struct.error's traceback)."""
    counts = np.array([0, 100, 4095], dtype=np.uint16)
    last = sst.SstRecording(rate_hz=1000, start_unix_s=sst.START_UNIX_S_MAX, front=counts, rear=None)
    assert sst.START_UNIX_S_MAX == struct.unpack("<q", b"\xff" * 7 + b"\x7f")[0]
    assert struct.unpack_from("<q", sst.encode(last), 8)[0] == sst.START_UNIX_S_MAX
    with pytest.raises(sst.SstError, match="start time must be in 0..9223372036854775807"):
        sst.encode(sst.SstRecording(rate_hz=1000, start_unix_s=2 ** 63, front=counts, rear=None))


def test_a_sensor_longer_than_any_fork_s_is_refused():
    from forksim.errors import ParameterError
    from forksim.export.sufni import SENSOR_LENGTH_MAX_MM, check_setup

    check_setup(SENSOR_LENGTH_MAX_MM, 12)
    with pytest.raises(ParameterError, match=r"sensor length must be in \(0, 300\] mm"):
        check_setup(1e308, 12)
