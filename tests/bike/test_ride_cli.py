"""`forksim ride`: a short ride prints its summary and writes a log; bad input is one line, exit 1."""

import json
import pathlib

import pytest

import forksim.log as flog
from forksim.cli import main as dispatcher
from forksim.cli import ride as ride_cli


def test_short_ride_json_and_log(tmp_path, capsys):
    out = tmp_path / "r.mcap"
    rc = ride_cli.main(["--terrain", "square-edges", "--duration-s", "1.0", "--fork", "linear", "--seed", "2",
                        "--out", str(out), "--json", "--no-progress"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["terrain"] == "square-edges" and s["fork"] == "linear" and s["seed"] == 2
    assert s["log"] == str(out) and s["upright"] is True
    log = flog.read(str(out))
    assert log.channels["/fork"]["t_s"].size == 1000


def test_text_summary_names_every_item(tmp_path, capsys):
    rc = ride_cli.main(["--terrain", "flat", "--duration-s", "0.5", "--planar", "--posture", "seated",
                        "--power-w", "200", "--cadence-rpm", "80", "--travel-mm", "140", "--sag", "0.2",
                        "--speed-m-s", "4", "--out", str(tmp_path / "x.mcap"), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    for word in ("distance", "upright", "on course", "travel used", "bottom-outs", "peak fork force",
                 "still", "lockout valve", "QR valve open", "log:"):
        assert word in text


def test_default_log_names_differ_by_ride_and_never_replace_a_log(tmp_path):
    from forksim.bike.config import RideConfig

    a = RideConfig(terrain="mixed-trail", fork="auto", seed=0)
    name = ride_cli.default_log_name(a, str(tmp_path))
    assert name == str(tmp_path / f"mixed-trail_auto_s0_{ride_cli.config_digest(a)}.mcap")
    other = ride_cli.default_log_name(RideConfig(terrain="mixed-trail", fork="auto", seed=0, planar=True), str(tmp_path))
    assert other != name  # a flag that changes the physics changes the name
    (tmp_path / pathlib.Path(name).name).write_bytes(b"an earlier ride")
    assert ride_cli.default_log_name(a, str(tmp_path)) == name.replace(".mcap", "_2.mcap")
    user = RideConfig(terrain="/x/my course.toml", fork="pkg.mod:Cls", seed=3)
    assert pathlib.Path(ride_cli.default_log_name(user, str(tmp_path))).name.startswith("my-course_pkg.mod-Cls_s3_")


def test_a_ride_never_replaces_an_existing_log(tmp_path, capsys):
    out = tmp_path / "old.mcap"
    out.write_bytes(b"an earlier log")
    rc = dispatcher.main(["ride", "--out", str(out), "--duration-s", "0.1", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "exists" in err[0]
    assert out.read_bytes() == b"an earlier log"


@pytest.mark.parametrize("argv,needle", [
    (["--speed-m-s", "-3"], "--speed-m-s: must be in [2, 15], got -3"),
    (["--duration-s", "abc"], "--duration-s: expected a number, got 'abc'"),
    (["--duration-s", "1e9"], "--duration-s: must be in [0.001, 3600], got 1e+09"),
    (["--bogus"], "--bogus: unknown argument"),
    (["--travel-mm", "500"], "--travel-mm: must be in [60, 200], got 500"),
    (["--seed", "-1"], "--seed: must be >= 0, got -1"),
    (["--posture", "lying"], "--posture: invalid choice"),
])
def test_bad_flag_is_one_line_and_exit_2(argv, needle, capsys):
    rc = dispatcher.main(["ride", *argv, "--no-log", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and err.startswith("forksim ride: error: ") and needle in err, err


@pytest.mark.parametrize("argv,needle", [
    (["--terrain", "no-such-course"], "no-such-course"),
    (["--fork", "nope"], "nope"),
])
def test_bad_name_is_one_line_and_exit_2(argv, needle, capsys):
    """An unknown name given on the command line is usage (exit 2), naming its flag."""
    rc = dispatcher.main(["ride", *argv, "--no-log", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and needle in err and argv[0] in err, err


def test_bad_terrain_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\nlength_m = -5\n")
    rc = dispatcher.main(["ride", "--terrain", str(bad), "--no-log", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "bad.toml" in err, err


def test_a_shipped_tuned_set_rides_its_damper_with_the_sets_params(tmp_path, capsys):
    from forksim.compare.tuned import shipped_params

    out = tmp_path / "tuned.mcap"
    assert ride_cli.main(["--fork", "linear-tuned", "--terrain", "flat", "--planar", "--duration-s", "0.5",
                          "--out", str(out), "--no-progress"]) == 0
    assert "fork linear (tuned set linear-tuned)" in capsys.readouterr().out
    damper = flog.read(out).record_json("damper")
    assert damper["spec"] == "linear" and damper["params"] == shipped_params("linear-tuned")
    assert dispatcher.main(["ride", "--fork", "linear-tuned", "--params", "x.toml", "--no-log"]) == 2
    assert "brings its own params" in capsys.readouterr().err


def test_a_travel_beyond_the_auto_dampers_stroke_is_refused_before_the_ride(capsys):
    from forksim.cli.main import main as cli

    assert cli(["ride", "--fork", "auto", "--travel-mm", "200", "--duration-s", "1", "--no-log",
                "--no-progress"]) == 2     # the flag's value out of the damper's range: usage
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forksim ride: error: --travel-mm: 200 mm is beyond")
    assert "160 mm" in err[0] and "diverged" not in err[0]
