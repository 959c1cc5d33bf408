"""A sixth new user's findings (a wheel, run from a folder outside the checkout), each held to the
oracle (tests/cli/conftest.py: exit status, one stderr line naming the flag or file, nothing under
tmp_path changed) or to what the verb must then do: outputs named for what they are, shipped paths
found from anywhere, bounds on what a measured ride and a sensor can be, and lines that say it once."""

from __future__ import annotations

import os
import shutil
import tomllib

import pytest

from forksim import resources
from forksim.cli.main import main as cli
from forksim.export.sst import MAGIC as SST_MAGIC


@pytest.fixture(scope="module")
def ride_log(tmp_path_factory):
    """A real ride's finished log: 1 s on the flat, linear fork (120 mm), planar."""
    from forksim.bike.config import RideConfig
    from forksim.bike.ride import run_ride

    path = tmp_path_factory.mktemp("six_ride") / "r.mcap"
    run_ride(RideConfig(terrain="flat", fork="linear", planar=True, duration_s=1.0), log_path=path, progress=False)
    return path


@pytest.fixture
def log_here(ride_log, tmp_path):
    """The ride's log copied into the oracle's folder as r.mcap."""
    shutil.copy(ride_log, tmp_path / "r.mcap")
    return "r.mcap"


# ---- 1: a paper run too short for the piston to move --------------------------------------------

@pytest.mark.parametrize("cycles", ["1e-4", "1e-9"])
def test_paper_below_one_sample_of_motion_draws_fig9_and_says_n_a(tmp_path, capsys, cycles):
    assert cli(["paper", "--cycles", cycles, "--out", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "p" / "fig9.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    delay = next(line for line in out.splitlines() if line.startswith("delay_s"))
    assert "ours n/a" in delay and "nan" not in out


# ---- 2: no speeds to sweep ------------------------------------------------------------------------

@pytest.mark.parametrize("speeds", ["", " "])
def test_validate_without_speeds_is_usage(tmp_path, oracle, speeds):
    oracle(["validate", "bicycle", "--no-progress", "--speeds-m-s", speeds], 2,
           "--speeds-m-s: expected at least one speed")


# ---- 7: a folder named like a file ----------------------------------------------------------------

@pytest.mark.parametrize("argv,flag,name", [
    (["replay", "r.mcap", "--plot", "x.png"], "--plot", "x.png"),
    (["paper", "--out", "x.png"], "--out", "x.png"),
    (["paper", "--out", "sub/fig.PDF"], "--out", "sub/fig.PDF"),
    (["compare", "--out", "report.html", "--quick"], "--out", "report.html"),
    (["sweep", "spool-preload", "--out", "s.json", "--dry-run"], "--out", "s.json"),
    (["sweep", "spool-preload", "--cache", "c.mcap", "--dry-run"], "--cache", "c.mcap"),
])
def test_an_output_folder_named_like_a_file_is_usage_and_makes_nothing(tmp_path, oracle, argv, flag, name):
    oracle(argv, 2, f"{flag}: '{name}': a folder's name does not end in a file's suffix")
    assert not (tmp_path / name).exists() and not (tmp_path / "sub").exists()


def test_a_folder_with_a_dot_that_is_no_file_suffix_is_a_folder(tmp_path, capsys):
    assert cli(["paper", "--cycles", "1e-4", "--out", str(tmp_path / "run.2026-12")]) == 0
    assert (tmp_path / "run.2026-12" / "fig9.png").is_file()


# ---- 9: the shipped files by their repository paths, from any folder ------------------------------

def test_a_shipped_path_is_found_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for rel in ("models/benchmark/scene.xml", "terrains/square-edges.toml", "sweeps/spool-preload.toml"):
        assert resources.shipped(rel) == resources.folder(rel.split("/")[0]) / rel.split("/", 1)[1]
    (tmp_path / "terrains").mkdir()
    (tmp_path / "terrains" / "square-edges.toml").write_text("# the user's own\n")
    assert str(resources.shipped("terrains/square-edges.toml")) == "terrains/square-edges.toml"   # as given
    for rel in ("terrains/none.toml", "models/../../etc/passwd", "logs/x.toml"):
        assert str(resources.shipped(rel)) == rel          # names nothing shipped: left as given
    assert resources.shipped("/models/benchmark/scene.xml").is_absolute()


@pytest.mark.parametrize("argv,expect", [
    (["terrain", "terrains/square-edges.toml"], "square-edges (seed 0): 200 m"),
    (["validate", "bicycle", "--model", "models/benchmark/scene.xml", "--speeds-m-s", "4",
      "--push-speeds-m-s", "", "--no-progress"], "published (Meijaard 2007)"),
    (["sweep", "sweeps/spool-preload.toml", "--dry-run"], "cases"),
])
def test_every_verb_reads_a_shipped_path_from_another_folder(tmp_path, monkeypatch, capsys, argv, expect):
    monkeypatch.chdir(tmp_path)
    assert cli(argv) == 0
    assert expect in capsys.readouterr().out


def test_validate_help_names_the_shipped_model(capsys):
    assert cli(["validate", "bicycle", "--help"]) == 0
    assert "the shipped models/benchmark/scene.xml" in " ".join(capsys.readouterr().out.split())


# ---- 10: a sensor shorter than the fork ---------------------------------------------------------

@pytest.mark.parametrize("length", ["50", "0.001"])
def test_export_refuses_a_sensor_shorter_than_the_logged_fork(tmp_path, oracle, log_here, length):
    oracle(["export", "sufni", log_here, "-o", "x.SST", "--sensor-length-mm", length], 1,
           f"--sensor-length-mm {length}: ", "shorter than the logged fork's 120 mm travel", "r.mcap")
    assert not (tmp_path / "x.SST").exists()


# ---- 12, 13, 14: what a measured ride can be --------------------------------------------------------

@pytest.fixture
def measured_sst(tmp_path, ride_log):
    """The ride's own export as a 'measured' SST (125 mm sensor), m.SST in tmp_path."""
    assert cli(["export", "sufni", str(ride_log), "-o", str(tmp_path / "m.SST")]) == 0
    return "m.SST"


@pytest.mark.parametrize("stroke", ["10", "1e30", "301"])
def test_the_measured_stroke_is_bounded(tmp_path, oracle, log_here, measured_sst, stroke):
    oracle(["replay", log_here, "--against", measured_sst, "--sensor-length-mm", "125", "--measured-stroke-mm",
            stroke], 2, "--measured-stroke-mm: must be in [25, 300]", "shortest suspension fork")


def test_a_stroke_longer_than_the_sst_sensor_is_usage(tmp_path, oracle, log_here, measured_sst):
    oracle(["replay", log_here, "--against", measured_sst, "--sensor-length-mm", "125", "--measured-stroke-mm",
            "200"], 2, "--measured-stroke-mm: 200 mm exceeds the SST's 125 mm sensor")


def test_a_stroke_the_measured_trace_exceeds_is_refused(tmp_path, oracle, log_here, capsys):
    (tmp_path / "m.csv").write_text("time_s,travel_mm\n" + "".join(f"{0.01 * k:.2f},{40 + k}\n" for k in range(20)))
    oracle(["replay", log_here, "--against", "m.csv", "--measured-stroke-mm", "50"], 1,
           "--measured-stroke-mm 50: the measured m.csv reaches 59.0 mm")


def test_too_few_samples_at_the_common_rate_names_the_file_and_its_counts(tmp_path, oracle, log_here):
    (tmp_path / "m6.csv").write_text("time_s,travel_mm\n0,10\n1,20\n2,30\n3,3\n4,5\n5,6\n")
    oracle(["replay", log_here, "--against", "m6.csv"], 1, "m6.csv (CSV): 6 samples at 1 Hz",
           "the simulated ride's 1 s is 1 samples", "at least 5")
    oracle(["replay", log_here, "--against", "m6.csv", "--plot", "plots"], 1, "m6.csv (CSV): 6 samples")
    assert list((tmp_path / "plots").iterdir()) == []       # refused before any figure was drawn


def test_an_sst_named_file_without_the_magic_says_so(tmp_path, oracle, log_here):
    data = bytearray(SST_MAGIC + bytes([3]) + bytes(12) + bytes(40))
    data[0] ^= 0xFF
    (tmp_path / "bad.SST").write_bytes(bytes(data))
    for extra in ([], ["--sensor-length-mm", "125"]):
        oracle(["replay", log_here, "--against", "bad.SST", *extra], 1, "bad.SST: not an SST file (magic")


# ---- 15, 27: a log that cannot be read, a symlink loop ----------------------------------------------

@pytest.mark.skipif(not os.path.exists("/proc/self/mem"), reason="needs /proc (Linux)")
def test_an_unreadable_log_is_named(tmp_path, oracle):
    oracle(["replay", "/proc/self/mem"], 1, "/proc/self/mem: cannot read: ")


def test_a_symlink_loop_is_named_so(tmp_path, oracle):
    os.symlink("b.mcap", tmp_path / "a.mcap")
    os.symlink("a.mcap", tmp_path / "b.mcap")
    oracle(["replay", "a.mcap"], 1, "a.mcap: a symlink loop")
    oracle(["ride", "--out", "a.mcap", "--no-progress"], 1, "--out a.mcap: is a symlink loop")


# ---- 16, 17: calibrate ------------------------------------------------------------------------------

DYNO = "velocity_m_s,force_n\n-1.0,-600\n-0.5,-400\n0.5,420\n1.0,650\n"


def test_a_column_mapping_the_csv_lacks_is_refused(tmp_path, oracle):
    (tmp_path / "d.csv").write_text(DYNO)
    oracle(["calibrate", "--dyno", "d.csv", "--columns", "Speed=velocity_mm_s"], 1,
           "d.csv:1: --columns Speed=velocity_mm_s: the header has no column 'Speed'", "velocity_m_s, force_n")


@pytest.mark.slow
def test_a_forced_fit_says_how_it_missed_and_the_file_says_it_too(tmp_path, capsys):
    (tmp_path / "d.csv").write_text(DYNO)
    out = tmp_path / "mine.toml"
    assert cli(["calibrate", "--dyno", str(tmp_path / "d.csv"), "--out", str(out), "--force",
                "--max-evaluations", "2"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("wrote")]
    assert len(err) == 1 and "(forced: the fit misses" in err[0] and "--force" not in err[0]
    first = out.read_text().splitlines()[0]
    assert first.startswith("# written with --force: the fit misses ") and "%, more than the tolerance 5 %" in first
    assert tomllib.loads(out.read_text())["name"] == "bike-calibrated"


# ---- 18, 19: flags that act on nothing, one rule for a joint a flag names -------------------------------

@pytest.mark.parametrize("extra,flag", [(["--scenario", "nope"], "--scenario"), (["--damper", "auto"], "--damper"),
                                        (["--seeds", "3"], "--seeds"), (["--out", "rep"], "--out"),
                                        (["--first-seed", "0"], "--first-seed")])
def test_compare_list_refuses_the_flags_of_a_run(tmp_path, oracle, extra, flag):
    oracle(["compare", "--list", *extra], 2, f"--list: excludes {flag}", "runs nothing")


@pytest.mark.parametrize("flag", ["--free", "--steer", "--front-wheel", "--rear-wheel"])
def test_a_joint_flag_naming_no_joint_is_usage(tmp_path, oracle, flag):
    oracle(["validate", "bicycle", flag, "nope", "--speeds-m-s", "5", "--no-progress"], 2,
           f"{flag}: the model has no joint 'nope'")


# ---- 25: what the first ride's bar says while numba compiles -------------------------------------------

def test_the_kernel_note_says_compiling_on_a_cold_cache_and_loading_on_a_warm_one(tmp_path):
    from forksim.bike.ride import _WARM_STAMP, kernels_note

    assert kernels_note(str(tmp_path)) == "compiling kernels: first run after an install, ~30-60 s"
    (tmp_path / _WARM_STAMP).touch()
    assert kernels_note(str(tmp_path)) == "loading compiled kernels"
    assert kernels_note(None).startswith("compiling kernels: no writable cache folder")


# ---- 29: one time in a damper's failure --------------------------------------------------------------

def test_a_damper_failure_ends_the_log_with_one_time():
    from forksim.bike.logpump import completion_of
    from forksim.errors import DamperError
    from forksim.log.format import ending_line

    exc = DamperError("mods:Stuck", 0.501, "advance() raised ValueError: valve stuck")
    c = completion_of(500, 0.001, exc)
    line = ending_line(c.outcome, c.t_end_s, c.cause)
    assert line == "failed at t = 0.501 s: damper mods:Stuck: advance() raised ValueError: valve stuck"


# ---- 30: the sweep's plurals, and no executor when nothing ran ---------------------------------------------

def test_the_sweep_line_counts_in_words_and_names_no_executor_when_all_was_cached(tmp_path, capsys):
    spec = tmp_path / "one.toml"
    spec.write_text('[sweep]\nname = "one"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
                    '"dyno.cycles" = 2\n"dyno.steps_per_cycle" = 64\n'
                    '[parameters]\n"damper.damping_n_s_m" = { values = [400.0] }\n')
    argv = ["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-plots", "--no-progress"]
    assert cli(argv) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("one: 1 case, 1 computed, 0 from cache, 0 failed, ") and first.endswith("(1 worker)")
    assert cli(argv) == 0
    again = capsys.readouterr().out.splitlines()[0]
    assert again.startswith("one: 1 case, 0 computed, 1 from cache, 0 failed, ") and again.endswith(" s")
    assert " on " not in again and "worker" not in again


# ---- 28: a key given twice in one of an array's tables -------------------------------------------------

def test_a_key_given_twice_in_a_feature_names_the_feature(tmp_path, oracle):
    step = 'kind = "step"\nat_m = {}\nheight_m = 0.05\n'
    (tmp_path / "t.toml").write_text('name = "d"\nlength_m = 50\n'
                                     + "".join("[[features]]\n" + step.format(at) for at in (5, 10, 20))
                                     + "height_m = 0.06\n")
    oracle(["terrain", "t.toml"], 1, "t.toml: features[2].height_m: given twice (the second time at line 15)")
