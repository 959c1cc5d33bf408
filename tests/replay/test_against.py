"""`replay --against`: a synthetic "measured" ride of known shape, and the ride itself as measured."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from forksim.cli.main import main as cli
from forksim.replay import against


def _write_csv(path, t, x, header=True):
    with open(path, "w") as f:
        if header:
            f.write("time_s,travel_mm\n")
        for a, b in zip(t, x):
            f.write(f"{a:.6f},{b:.6f}\n")


def _against_json(log, measured, capsys, *extra):
    assert cli(["replay", str(log), "--json", "--against", str(measured), *extra]) == 0
    return json.loads(capsys.readouterr().out)["against"]


def test_known_sine_gives_its_median_percentile_and_speed_share(default_ride_log, tmp_path, capsys):
    fs, c, amp, f = 500.0, 50.0, 40.0, 2.0
    t = np.arange(int(30 * fs)) / fs
    csv = tmp_path / "measured.csv"
    _write_csv(csv, t, c + amp * np.sin(2 * np.pi * f * t))
    res = _against_json(default_ride_log, csv, capsys)
    assert res["sample_rate_hz"] == fs  # the lower of the two rates (the log is at 1 kHz)
    m = {k: v["measured"] for k, v in res.items() if isinstance(v, dict)}
    assert m["median_travel_mm"] == pytest.approx(c, abs=0.05)
    assert m["p95_travel_mm"] == pytest.approx(c + amp * math.sin(0.45 * math.pi), abs=0.05)
    peak = amp * 2 * np.pi * f  # the 13-sample filter at 500 Hz passes 2 Hz within 0.3 %
    hsc = 100 * (0.5 - math.asin(350.0 / peak) / math.pi)
    assert m["high_speed_compression_pct"] == pytest.approx(hsc, abs=0.8)
    assert m["bottom_outs_per_min"] == 0.0
    for k in m:
        assert res[k]["difference"] == pytest.approx(res[k]["measured"] - res[k]["simulated"])


def test_bottom_outs_per_minute_by_sufnis_rule(default_ride_log, tmp_path, capsys):
    fs, f = 1000.0, 1.5
    t = np.arange(int(20 * fs)) / fs
    csv = tmp_path / "deep.csv"
    _write_csv(csv, t, 62 + 57 * np.sin(2 * np.pi * f * t), header=False)  # 119 mm peaks, 120 mm travel
    res = _against_json(default_ride_log, csv, capsys)
    # each peak counts in the compression that reaches it and again in the rebound that starts above the
    # threshold (Sufni adds both strokes' bottom-outs)
    assert res["bottom_outs_per_min"]["measured"] == pytest.approx(2 * f * 60, abs=3 * 60 / 20)


def test_the_ride_against_itself_differs_by_at_most_a_count(default_ride_log, tmp_path, capsys):
    sst_path = tmp_path / "self.SST"
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(sst_path), "--sensor-length-mm", "125"]) == 0
    capsys.readouterr()
    res = _against_json(default_ride_log, sst_path, capsys, "--sensor-length-mm", "125")
    count = 125.0 / 4095
    assert abs(res["median_travel_mm"]["difference"]) <= count
    assert abs(res["p95_travel_mm"]["difference"]) <= count
    assert res["bottom_outs_per_min"]["difference"] == 0.0


def test_against_draws_the_figure(default_ride_log, tmp_path):
    t = np.arange(5000) / 1000.0
    csv = tmp_path / "m.csv"
    _write_csv(csv, t, 40 + 20 * np.sin(2 * np.pi * 1.7 * t))
    plots = tmp_path / "plots"
    assert cli(["replay", str(default_ride_log), "--against", str(csv), "--plot", str(plots)]) == 0
    import matplotlib.image as mpimg

    img = mpimg.imread(plots / "against.png")
    assert img.shape[0] > 400 and img[..., :3].std() > 0.05


def test_resample_keeps_a_slow_signal(default_ride_log):
    t = np.arange(3000) / 1000.0
    x = 30 + 10 * np.sin(2 * np.pi * 2.0 * t)
    r = against.resample(against.Trace(x, 1000.0, "x"), 400.0)
    tt = np.arange(r.travel_mm.size) / 400.0
    inner = slice(40, -40)
    np.testing.assert_allclose(r.travel_mm[inner], (30 + 10 * np.sin(2 * np.pi * 2.0 * tt))[inner], atol=0.02)


def test_sst_without_its_sensor_is_a_usage_error(default_ride_log, tmp_path):
    sst_path = tmp_path / "s.SST"
    assert cli(["export", "sufni", str(default_ride_log), "-o", str(sst_path)]) == 0
    # usage: one stderr line, exit 2
    assert cli(["replay", str(default_ride_log), "--against", str(sst_path)]) == 2


@pytest.mark.parametrize("content, message", [
    ("time_s,travel_mm\n0,1\n0.001,x\n", "not numbers"),
    ("0,1\n0.001\n", "expected two columns"),
    ("0,1\n0.002,1\n0.001,1\n0.003,1\n0.004,1\n0.005,1\n", "bad.csv:3: column 1, time [s]: must increase"),
    ("0,1\n0.001,1\n", "2 samples"),
    ("velocity_mm_s,force_n\n1000,5\n2000,6\n", "expected time [s] then fork travel [mm]"),   # a dyno's file
])
def test_bad_csv_is_one_line(default_ride_log, tmp_path, capsys, content, message):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    assert cli(["replay", str(default_ride_log), "--against", str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "bad.csv" in err[0]


def test_a_bad_measured_file_is_refused_before_any_plot_is_written(default_ride_log, tmp_path, capsys):
    plots = tmp_path / "plots"
    assert cli(["replay", str(default_ride_log), "--plot", str(plots), "--against", str(tmp_path / "none.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.csv" in err[0]
    assert not plots.exists() or not any(plots.iterdir())


def test_each_fork_is_read_with_its_own_full_travel(default_ride_log, tmp_path, capsys):
    """--measured-stroke-mm is the measured fork's: the simulated 120 mm fork keeps its own travel.
    The same trace, peaking at 119 mm, bottoms out (Sufni: deeper than full travel - 3 mm) in a
    120 mm fork and not in a 130 mm one, and the figures say which travel each was read with."""
    fs, f = 1000.0, 1.5
    t = np.arange(int(20 * fs)) / fs
    x = 62 + 57 * np.sin(2 * np.pi * f * t)
    same = against.Trace(x, fs, "sim")
    c = against.compare(same, against.Trace(x, fs, "meas"), max_travel_mm=130.0, simulated_travel_mm=120.0)
    assert (c.simulated.max_travel_mm, c.measured.max_travel_mm) == (120.0, 130.0)
    assert c.figures["bottom_outs_per_min"]["simulated"] > 0 == c.figures["bottom_outs_per_min"]["measured"]
    assert c.simulated.travel_edges[-1] == 120.0 and c.measured.travel_edges[-1] == 130.0
    assert "simulated fork's travel 120 mm, measured fork's stroke 130 mm" in against.lines(c)[0]
    # through the command line: the log's fork is 120 mm
    csv = tmp_path / "m.csv"
    _write_csv(csv, t, 40 + 20 * np.sin(2 * np.pi * 1.7 * t))
    res = _against_json(default_ride_log, csv, capsys, "--measured-stroke-mm", "130")
    assert (res["simulated_travel_mm"], res["measured_stroke_mm"], res["full_travel_mm"]) == (120.0, 130.0, 130.0)
