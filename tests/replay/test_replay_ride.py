"""A real ride logged, read back and replayed: summary equal to the ride's, telemetry bit for bit,
every message decodable, and `replay --verify` identical in a fresh process."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from numpy.testing import assert_array_equal

import forksim.log
from forksim.bike.config import RideConfig
from forksim.bike.ride import run_ride
from forksim.cli.main import main as cli
from forksim.replay import logged as replay


@pytest.fixture(scope="module")
def ride(tmp_path_factory):
    path = tmp_path_factory.mktemp("ride") / "flat.mcap"
    result = run_ride(RideConfig(terrain="flat", duration_s=2.0, planar=True), log_path=path, progress=False)
    return path, result


def test_logged_telemetry_equals_the_rides(ride):
    """Every channel bit for bit; /energy as the log's windows of the ride's rows (what --verify
    compares), whose works add up to the ride's per-step works."""
    path, result = ride
    log = forksim.log.read(path)
    assert set(log.channels) == set(result.telemetry)
    expected = replay.as_logged(log, result.telemetry)
    for topic, channel in expected.items():
        for field, arr in channel.items():
            assert_array_equal(log.channels[topic][field], arr, err_msg=f"{topic}.{field}")
    energy, per_step = log.channels["/energy"], result.telemetry["/energy"]
    steps = int(log.channel_metadata["/energy"][forksim.log.format.WINDOW_KEY])
    assert steps > 1 and energy["t_s"].size == -(-per_step["t_s"].size // steps)
    assert_array_equal(energy["kinetic_j"], per_step["kinetic_j"][::steps])
    for name in json.loads(log.channel_metadata["/energy"][forksim.log.format.SUMS_KEY]):
        np.testing.assert_allclose(energy[name].sum(), per_step[name].sum(), rtol=1e-12,
                                   atol=1e-12 * np.abs(per_step[name]).sum(), err_msg=name)


def test_replay_summary_equals_the_rides(ride, capsys):
    path, result = ride
    ended = {"outcome": "finished", "ended_at_s": 2.0, "end_cause": ""}
    assert replay.summary(forksim.log.read(path)) == {**result.summary, **ended}
    assert cli(["replay", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {**json.loads(replay.strict_json(result.summary)), **ended,
                                                   "log": str(path)}


def test_replay_prints_what_forksim_ride_printed(tmp_path, capsys):
    path, path2 = tmp_path / "cli.mcap", tmp_path / "cli_json.mcap"
    args = ["--terrain", "flat", "--planar", "--duration-s", "1.5", "--no-progress"]
    assert cli(["ride", *args, "--out", str(path)]) == 0
    ride_text = capsys.readouterr().out
    assert "ended           finished at t = 1.500 s" in ride_text
    assert cli(["ride", *args, "--out", str(path2), "--json"]) == 0  # a ride never replaces a log: a new path
    ride_json = json.loads(capsys.readouterr().out)
    assert cli(["replay", str(path)]) == 0
    assert capsys.readouterr().out == ride_text
    assert cli(["replay", str(path2), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == ride_json
    assert path.read_bytes() == path2.read_bytes()  # the same ride, the same bytes


def test_config_round_trips_through_the_log(ride):
    path, result = ride
    assert RideConfig.from_dict(forksim.log.read(path).config()) == result.config


def test_every_message_of_a_ride_decodes(ride):
    with open(ride[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        names = {s.name for s in summary.schemas.values()}
        sizes = [m.decoded_message.ByteSize() for m in reader.iter_decoded_messages()]
    assert len(sizes) == summary.statistics.message_count
    # the first chunk's empty block of each telemetry channel (/fork /damper /tire /bike /rider
    # /rider_accel /energy)
    assert sum(1 for b in sizes if b == 0) == 7
    assert {"foxglove.FrameTransforms", "foxglove.SceneUpdate"} <= names  # no events on flat ground: no Log
    stems = {n.rsplit(".", 1)[1].rsplit("_", 1)[0] for n in names if n.startswith("forksim.log.v2.")}
    assert {"ForkBlock", "ForkSample", "AutoTuningDamperBlock", "AutoTuningDamperSample", "RiderAccelBlock"} <= stems


def test_verify_in_a_fresh_process_reports_identical(tmp_path):
    path = tmp_path / "default.mcap"
    run_ride(RideConfig(duration_s=3.0), log_path=path, progress=False)  # the default course, 3D, auto fork
    proc = subprocess.run([sys.executable, "-m", "forksim", "replay", str(path), "--verify", "--json",
                           "--no-progress"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    verdict = json.loads(proc.stdout)["verify"]
    assert verdict and all(v["identical"] for v in verdict.values()), verdict


def test_verify_names_the_channel_that_differs(ride):
    path, result = ride
    log = forksim.log.read(path)
    tampered = {t: dict(c) for t, c in result.telemetry.items()}
    tampered["/fork"]["travel_m"] = tampered["/fork"]["travel_m"].copy()
    tampered["/fork"]["travel_m"][700] += 1e-12
    checks = {c.topic: c for c in replay.compare(log.channels, tampered)}
    assert not checks["/fork"].identical and "'travel_m'" in checks["/fork"].detail and "sample 700" in checks["/fork"].detail
    assert checks["/tire"].identical


def test_replay_of_a_log_without_ride_config_is_one_clear_line(tmp_path, capsys):
    from forksim.log.writer import RideLogWriter

    path = tmp_path / "bare.mcap"
    with RideLogWriter(path, {}) as w:
        h = w.add_channel("/fork", ("travel_m",))
        w.begin()
        w.write_block(h, [0], np.zeros((1, 1)))
    assert cli(["replay", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "no ride configuration" in err[0]


def test_replay_of_a_log_without_telemetry_is_one_clear_line(tmp_path, capsys):
    from forksim.log.writer import RideLogWriter

    path = tmp_path / "empty.mcap"
    with RideLogWriter(path, {"ride_config": {k: json.dumps(v) for k, v in RideConfig().to_dict().items()}}):
        pass
    assert cli(["replay", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "cannot recompute the ride summary" in err[0]


def test_ride_log_is_viewable_chunked_and_every_scene_frame_is_moved_by_tf(ride):
    with open(ride[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        scene = [m.decoded_message for m in reader.iter_decoded_messages(topics=["/scene"])]
        tf = [m for m in reader.iter_decoded_messages(topics=["/tf"])]
    assert len(summary.chunk_indexes) >= 3  # the set-up chunk, then one per simulated second
    assert len(scene) == 1 and tf
    frames = {e.frame_id for e in scene[0].entities} - {"world"}
    moved = {t.child_frame_id for msg in tf for t in msg.decoded_message.transforms}
    assert frames and frames <= moved and all(f.startswith("body/") for f in frames)
    assert tf[0].message.log_time == 0  # every frame has a pose from the first chunk on
    assert {t.child_frame_id for t in tf[0].decoded_message.transforms} >= frames
    terrain = [e for e in scene[0].entities if e.id == "terrain"][0]
    assert len(terrain.triangles[0].indices) > 0


class BrokenDamper:
    """A user's damper whose force turns NaN after 0.5 s (as `test_replay_ride:BrokenDamper`)."""

    state_names = ("force_n",)

    def __init__(self, damping_n_s_m: float = 1500.0):
        self.c = damping_n_s_m
        self._t = self._f = 0.0

    def reset(self, travel_m):
        self._t = self._f = 0.0

    def advance(self, dt_s, travel_m, rate_m_s):
        self._t += dt_s
        self._f = self.c * rate_m_s if self._t < 0.5 else float("nan")

    def force_n(self):
        return self._f

    def rate_sensitivity_n_s_m(self):
        return self.c

    def state(self):
        return np.array([self._f])


def test_a_diverged_ride_replays_as_diverged_with_strict_json(tmp_path, capsys):
    from forksim.errors import SimulationDiverged
    from forksim.log.writer import partial_path

    path = tmp_path / "broken.mcap"
    cfg = RideConfig(terrain="flat", fork="test_replay_ride:BrokenDamper", duration_s=2.0, planar=True)
    with pytest.raises(SimulationDiverged) as info:
        run_ride(cfg, log_path=path, progress=False)
    log_path = partial_path(path)  # a diverged ride keeps its partial name
    assert not path.exists() and log_path.exists()
    assert cli(["replay", str(log_path), "--json"]) == 1
    captured = capsys.readouterr()


    def refuse(name):
        raise AssertionError(f"bare {name} in the JSON")

    out = json.loads(captured.out, parse_constant=refuse)  # strict JSON: no NaN or Infinity
    assert out["outcome"] == "diverged" and out["ended_at_s"] == pytest.approx(info.value.time_s)
    assert out["end_cause"] == info.value.cause
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "did not run as configured" in err[0] and "diverged" in err[0]
    assert cli(["replay", str(log_path), "--allow-incomplete"]) == 0
    text = capsys.readouterr().out
    assert "ended           diverged at t = " in text
    # its export is a valid SST of what was simulated (exit 0), said in one warning line
    assert cli(["export", "sufni", str(log_path), "-o", str(tmp_path / "d.SST")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forksim export: warning: ") and "diverged at t = " in err[0]
    assert (tmp_path / "d.SST").stat().st_size > 16
    # --verify re-simulates the divergence from the stored specs: same samples, same time and cause
    checks = {c.topic: c for c in replay.verify(forksim.log.read(log_path), progress=False)}
    assert all(c.identical for c in checks.values()), [c.line() for c in checks.values() if not c.identical]
    assert "[ending]" in checks


def test_verify_uses_the_specs_stored_in_the_log_not_the_files(tmp_path):
    params = tmp_path / "linear.toml"
    params.write_text("damping_n_s_m = 1300.0\n")
    course = tmp_path / "course.toml"
    course.write_text('name = "bumps"\nlength_m = 60.0\n[[features]]\nkind = "square_edge"\nat_m = 20.0\n'
                      'height_m = 0.05\nlength_m = 1.0\n')
    path = tmp_path / "edited.mcap"
    cfg = RideConfig(terrain=str(course), fork="linear", params=str(params), duration_s=1.5, planar=True)
    run_ride(cfg, log_path=path, progress=False)
    params.write_text("damping_n_s_m = 50.0\n")  # edited after the ride
    course.unlink()                               # and the course file is gone
    log = forksim.log.read(path)
    assert json.loads(log.metadata["damper"]["params"]) == {"damping_n_s_m": 1300.0}
    checks = replay.verify(log, progress=False)
    assert checks and all(c.identical for c in checks), [c.line() for c in checks if not c.identical]


def test_a_rides_log_is_byte_identical_between_runs_with_a_users_damper(tmp_path):
    params = tmp_path / "broken.toml"
    params.write_text("damping_n_s_m = 1400.0\n")
    paths = []
    for i in range(2):
        path = tmp_path / f"run{i}.mcap"
        cfg = RideConfig(terrain="flat", fork="test_replay_ride:BrokenDamper", params=str(params), duration_s=0.4,
                         planar=True)
        run_ride(cfg, log_path=path, progress=False)
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    damper = forksim.log.read(paths[0]).metadata["damper"]
    assert json.loads(damper["class"]) == "test_replay_ride.BrokenDamper"
    assert json.loads(damper["params"]) == {"damping_n_s_m": 1400.0} and "0x" not in "".join(damper.values())


def test_verify_names_a_users_damper_whose_file_changed_since_the_ride(tmp_path, monkeypatch):
    plugin = tmp_path / "my_fork_plugin.py"
    plugin.write_text("from forksim.damper.passive import LinearDamper\n\n\nclass Mine(LinearDamper):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "mine.mcap"
    run_ride(RideConfig(terrain="flat", fork="my_fork_plugin:Mine", duration_s=0.3, planar=True), log_path=path,
             progress=False)
    log = forksim.log.read(path)
    assert "source_sha256" in log.metadata["damper"]
    checks = {c.topic: c for c in replay.verify(log, progress=False)}
    assert checks["[damper]"].identical and all(c.identical for c in checks.values())
    plugin.write_text(plugin.read_text() + "    # edited after the ride\n")
    checks = {c.topic: c for c in replay.verify(log, progress=False)}
    detail = checks["[damper]"].detail
    assert not checks["[damper]"].identical and "source_sha256" in detail and "my_fork_plugin.Mine" in detail
    assert checks["/fork"].identical                 # the same code still runs in this process


def test_a_built_in_dampers_record_has_no_source_digest(ride):
    assert "source_sha256" not in forksim.log.read(ride[0]).metadata["damper"]   # forksim's version says


def test_the_default_rides_log_is_byte_identical_between_runs(tmp_path):
    paths = [tmp_path / f"default{i}.mcap" for i in range(2)]
    for path in paths:
        run_ride(RideConfig(duration_s=1.2), log_path=path, progress=False)
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_replay_outputs_never_replace_the_log_they_read(ride, capsys):
    path = ride[0]
    before = path.read_bytes()
    for flag in ("--video", "--foxglove-layout"):
        assert cli(["replay", str(path), flag, str(path)]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is the input" in err[0] and flag in err[0]
    assert path.read_bytes() == before


def test_verify_names_the_libraries_whose_version_differs_from_the_logged_rides(ride):
    path, result = ride
    log = forksim.log.read(path)
    assert replay.version_changes(log, result.metadata) == ""          # the same process: same versions
    older = dict(log.metadata, versions=dict(log.metadata["versions"], numpy="0.0.1", mujoco="0.0.1"))
    changed = replay.version_changes(dataclasses.replace(log, metadata=older), result.metadata)
    assert changed.startswith("mujoco 0.0.1 (now ") and ", numpy 0.0.1 (now " in changed


class EnvDamper(BrokenDamper):
    """A user's linear damper whose damping is read from FORKSIM_TEST_DAMPING when it is built: the
    user's code changed between the ride and its --verify (as `test_replay_ride:EnvDamper`). Unlike
    BrokenDamper, its force stays finite."""

    def __init__(self):
        import os

        super().__init__(float(os.environ.get("FORKSIM_TEST_DAMPING", "1500")))

    def advance(self, dt_s, travel_m, rate_m_s):
        self._f = self.c * rate_m_s


def test_a_verify_that_differs_is_one_error_line(tmp_path, capsys, monkeypatch):
    path = tmp_path / "env.mcap"
    monkeypatch.setenv("FORKSIM_TEST_DAMPING", "1500")
    run_ride(RideConfig(terrain="flat", fork="test_replay_ride:EnvDamper", duration_s=0.5, planar=True),
             log_path=path, progress=False)
    monkeypatch.setenv("FORKSIM_TEST_DAMPING", "900")
    capsys.readouterr()
    assert cli(["replay", str(path), "--verify", "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"forksim replay: error: {path}: verify: "), err
    assert "differs" in err[0]
