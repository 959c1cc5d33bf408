"""`replay --plot` figures (their numbers checked analytically) and `replay --video` frames."""

from __future__ import annotations

import shutil

import matplotlib.image as mpimg
import numpy as np
import pytest

import forksim.log
from forksim.replay.plots import FILES, plot_telemetry, travel_spectrum, velocity_zones
from forksim.bike.config import RideConfig
from forksim.bike.ride import run_ride
from forksim.cli.main import main as cli
from forksim.errors import LogError


def test_velocity_zones_split_at_350_mm_s():
    v = np.array([0.1, 0.2, 0.35, 0.36, 1.0, -0.1, -0.35, -0.351, -2.0, 0.0])
    z = velocity_zones(v)
    assert z == {"low_speed_compression": 0.3, "high_speed_compression": 0.2,
                 "low_speed_rebound": 0.2, "high_speed_rebound": 0.2}


def test_travel_spectrum_finds_a_sinusoid():
    t = np.arange(20000) * 1e-3
    x = 0.05 + 0.012 * np.sin(2 * np.pi * 3.2 * t)
    f, amp = travel_spectrum(t, x)
    k = int(np.argmax(amp))
    assert f[k] == pytest.approx(3.2, abs=0.05)
    assert amp[k] == pytest.approx(0.012, rel=0.02)


@pytest.fixture(scope="module")
def ride_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("out") / "ride.mcap"
    run_ride(RideConfig(terrain="flat", duration_s=1.5, planar=True), log_path=path, progress=False)
    return path


def test_plot_writes_the_four_figures(ride_log, tmp_path):
    assert cli(["replay", str(ride_log), "--plot", str(tmp_path / "plots")]) == 0
    for name in FILES:
        img = mpimg.imread(tmp_path / "plots" / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
        assert img[..., :3].std() > 0.01  # not a blank canvas


def test_plot_refuses_a_log_without_the_fork_channel(tmp_path):
    with pytest.raises(LogError, match="no channel '/fork'"):
        plot_telemetry({"/bike": {"t_s": np.zeros(5)}}, tmp_path)


@pytest.mark.skipif(shutil.which("ffmpeg") is None and not __import__("importlib").util.find_spec("imageio_ffmpeg"),
                    reason="replay --video needs imageio-ffmpeg (or an ffmpeg binary)")
def test_video_renders_every_frame_of_the_ride(ride_log, tmp_path):
    import imageio_ffmpeg

    out = tmp_path / "ride.mp4"
    assert cli(["replay", str(ride_log), "--video", str(out), "--fps", "30", "--width-px", "96",
                "--height-px", "64", "--no-progress"]) == 0
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(meta["size"][1], meta["size"][0], 3) for f in reader]
    log = forksim.log.read(ride_log)
    # the 1.5 s ride at 30 fps: 45 frames, an MP4 as long as the ride (it was 43: the frames stopped
    # at the last pose, 1.401 s, logged 0.1 s apart)
    assert log.config()["duration_s"] == 1.5 and log.poses.t_s[-1] < 1.5 - 1 / 30
    assert meta["size"] == (96, 64) and len(frames) == 45
    assert all(f.std() > 5 for f in frames)  # the bike and terrain are drawn, not a black screen


@pytest.mark.skipif(shutil.which("ffmpeg") is None and not __import__("importlib").util.find_spec("imageio_ffmpeg"),
                    reason="replay --video needs imageio-ffmpeg (or an ffmpeg binary)")
def test_an_interrupted_render_leaves_no_partial_video(ride_log, tmp_path, monkeypatch):
    # Ctrl-C on the third frame of a real render: no MP4 under the name, nothing beside it, and a
    # video that was there (--overwrite) is the one that stays
    from forksim.replay import video as V

    frame, calls = V.VideoScene.frame, []

    def interrupted(self, t):
        calls.append(t)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return frame(self, t)

    monkeypatch.setattr(V.VideoScene, "frame", interrupted)
    out = tmp_path / "ride.mp4"
    args = ["replay", str(ride_log), "--video", str(out), "--fps", "10", "--width-px", "96", "--height-px", "64",
            "--no-progress"]
    with pytest.raises(KeyboardInterrupt):
        V.render_video(forksim.log.read(ride_log), out, fps=10, width_px=96, height_px=64, progress=False)
    assert list(tmp_path.iterdir()) == []
    out.write_bytes(b"the video I had")
    calls.clear()
    assert cli([*args, "--overwrite"]) == 130           # the verb's Ctrl-C exit
    assert out.read_bytes() == b"the video I had" and list(tmp_path.iterdir()) == [out]


def test_the_traces_shade_the_spans_the_summary_counts_as_locked_out(default_ride_log, tmp_path, monkeypatch):
    # the shading is the one rule applied to the fork's travel: its spans add up to the summary's
    # locked-out share (it was once given the shaft velocity)
    from forksim.metrics import events
    from forksim.replay import logged, plots

    shaded = []
    monkeypatch.setattr(plots, "_shade_locked", lambda ax, t, travel: shaded.append(plots.locked_spans(t, travel)))
    assert cli(["replay", str(default_ride_log), "--plot", str(tmp_path / "plots")]) == 0
    (spans,) = shaded
    log = forksim.log.read(default_ride_log)
    t = log.channels["/fork"]["t_s"]
    dt = float(np.median(np.diff(t)))
    shaded_s = sum(b - a + dt for a, b in spans)
    locked = logged.summary(log)["locked_fraction"]
    assert 0.2 < locked < 0.98                          # the trail: still much of the time, not always
    judged_s = (t.size - round(events.LOCKED_MIN_S / dt)) * dt   # the share is of the samples the rule judges
    assert shaded_s / judged_s == pytest.approx(locked, abs=2 * dt / judged_s)
