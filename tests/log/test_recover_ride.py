"""Real rides killed or interrupted at chosen simulated times by a damper that signals its own process
(killer.SignallingDamper, in a subprocess): the loss is read from the log, and is at most the flush
period (1 simulated second) plus one step, from the first second on."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import forksim.log
from forksim.cli.main import main as cli
from forksim.log.writer import partial_path

HERE = pathlib.Path(__file__).parent
DT_S = 0.001
FLUSH_PERIOD_S = 1.0


def _ride(tmp_path: pathlib.Path, at_s: float, sig: str, duration_s: float = 6.0):
    params = tmp_path / "signal.toml"
    params.write_text(f'at_s = {at_s!r}\nsignal = "{sig}"\ndamping_n_s_m = 1200.0\n')
    out = tmp_path / "ride.mcap"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-m", "forksim", "ride", "--terrain", "flat", "--planar",
                           "--duration-s", str(duration_s), "--fork", "killer:SignallingDamper", "--params",
                           str(params), "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=300, env=env,
                          # Ctrl-C at its default, as in a terminal: a suite run as a background job
                          # inherits SIGINT ignored, and forksim keeps a signal it started ignoring ignored
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    return proc, out


@pytest.mark.parametrize("at_s", [1.25, 3.7])
def test_a_killed_ride_loses_at_most_a_flush_period_and_a_step(tmp_path, at_s):
    proc, out = _ride(tmp_path, at_s, "SIGKILL")
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not out.exists()  # only a finished ride gets the final name
    killed = partial_path(out)
    fixed = tmp_path / "fixed.mcap"
    assert cli(["recover", str(killed), "-o", str(fixed)]) == 0
    log = forksim.log.read(fixed)
    fork = log.channels["/fork"]
    n = fork["t_ns"].size
    assert_array_equal(fork["t_ns"], (np.arange(n) + 1) * 1_000_000)  # fork rows are stamped at step end
    kept_s = fork["t_s"][-1]
    lost_s = at_s - kept_s
    assert 0.0 < lost_s <= FLUSH_PERIOD_S + DT_S + 1e-9, (at_s, kept_s)
    for topic in ("/tire", "/bike", "/rider"):  # every channel reaches as far
        assert log.channels[topic]["t_s"][-1] >= kept_s - DT_S
    assert log.completion is None and log.config()["fork"] == "killer:SignallingDamper"
    assert log.poses is not None and {"frame", "front_wheel"} <= set(log.poses.body_names)
    # replay says the ride is incomplete, and --allow-incomplete accepts it
    assert cli(["replay", str(fixed), "--json"]) == 1
    assert cli(["replay", str(fixed), "--allow-incomplete"]) == 0
    if at_s < 2.0:  # --verify re-simulates the recovered prefix (in a subprocess: the damper kills at at_s)
        proc = subprocess.run([sys.executable, "-m", "forksim", "replay", str(fixed), "--verify", "--json",
                               "--allow-incomplete", "--no-progress"], capture_output=True, text=True, timeout=300,
                              env={**os.environ, "PYTHONPATH": str(HERE)})
        assert proc.returncode == 0, proc.stderr
        verdict = json.loads(proc.stdout)["verify"]
        assert all(v["identical"] for v in verdict.values()), verdict
        assert json.loads(proc.stdout)["outcome"] == "incomplete"


def test_a_ride_killed_in_its_first_second_has_its_setup_on_disk(tmp_path, capsys):
    proc, out = _ride(tmp_path, 0.4, "SIGKILL")
    assert proc.returncode == -signal.SIGKILL
    killed = partial_path(out)
    with open(killed, "rb") as f:
        head = f.read()
    assert b"ride_config" in head and b"/scene" in head and b"/fork" in head  # metadata, scene, channels
    # 0.4 s lost (within the flush period): no telemetry on disk, so recover says so and exits 1
    assert cli(["recover", str(killed), "-o", str(tmp_path / "fixed.mcap")]) == 1
    assert "nothing to recover" in capsys.readouterr().err


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_an_interrupted_ride_closes_its_log_and_verifies_over_its_prefix(tmp_path, sig, code):
    at_s = 1.6
    proc, out = _ride(tmp_path, at_s, sig)
    assert proc.returncode == code, proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and ("interrupted" in err[0] or "SIGTERM" in err[0]), proc.stderr
    partial = partial_path(out)
    assert not out.exists() and str(partial) in proc.stdout
    log = forksim.log.read(partial)  # closed cleanly: no recover needed
    assert log.completion.outcome == "interrupted" and log.completion.cause == ("SIGTERM" if sig == "SIGTERM" else "SIGINT")
    assert log.completion.t_end_s == pytest.approx(at_s - DT_S)  # the step the signal hit did not finish
    assert log.channels["/fork"]["t_s"][-1] == pytest.approx(at_s - DT_S)
    assert log.events[-1].kind == "interrupted"
    proc2 = subprocess.run([sys.executable, "-m", "forksim", "replay", str(partial), "--verify", "--json",
                            "--no-progress"], capture_output=True, text=True, timeout=300,
                           env={**os.environ, "PYTHONPATH": str(HERE)})
    assert proc2.returncode == 1, proc2.stderr  # verified, but incomplete
    out_json = json.loads(proc2.stdout)
    assert out_json["outcome"] == "interrupted"
    verdict = out_json["verify"]
    assert verdict and all(v["identical"] for v in verdict.values()), verdict
    assert "prefix" in verdict["/fork"]["detail"]
