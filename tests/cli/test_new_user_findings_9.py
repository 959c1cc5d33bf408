"""A ninth new user's findings: flags an impossible setup depends on, locations said once, usage
said as usage, summary labels a rider reads right, help that points where a wheel user can look.
Each held to the oracle (tests/cli/conftest.py: exit status, one stderr line holding the words,
nothing under tmp_path changed) or to what the verb must then print."""

from __future__ import annotations

import shutil

import pytest

from forksim import resources
from forksim.bike.config import RideConfig
from forksim.bike.setup import Ride, SetupError
from forksim.cli.main import main as cli
from forksim.cli.sweep import SHIPPED_EXAMPLE
from forksim.errors import ParameterError
from forksim.metrics.events import LOCKED_MIN_S, LOCKED_RATE_M_S


# ---- 1: an equal setup no charge can make -----------------------------------------------------------

SAG_RIDE = ["ride", "--travel-mm", "160", "--sag", "0.45", "--fork", "auto", "--terrain", "drop-to-flat",
            "--duration-s", "16", "--no-progress"]


def test_an_impossible_setup_names_the_flags_and_the_sags_that_work(tmp_path, oracle):
    out = oracle(SAG_RIDE, 2, "--sag: the auto fork (air spring) cannot be set up at --sag 0.45 with --travel-mm 160",
                 "a 75 kg rider", "--sag 0.05 to 0.36 works", "a heavier rider or a shorter --travel-mm")
    assert "sag_fraction" not in out.err_lines[0]           # the flags' names, not the config's
    assert not list(tmp_path.rglob("*.mcap"))                # refused before any log was opened


def test_the_sags_it_names_are_the_ones_that_set_up():
    # independently of the search: the highest sag it names sets the fork up, on the plain fork's
    # curve, at that sag; one step past it does not
    base = dict(fork="auto", travel_m=0.16, terrain="drop-to-flat")
    with pytest.raises(SetupError) as info:
        Ride(RideConfig(sag_fraction=0.45, **base))
    e = info.value
    assert isinstance(e, ParameterError) and e.key == "sag_fraction"
    assert e.working_sag == (0.05, 0.36) and e.gas_crowds_spring
    # what a sweep's error column holds: the config's names
    assert "sag_fraction 0.45 with travel_m 0.16 and a 75 kg rider (rider_mass_kg)" in str(e)
    ride = Ride(RideConfig(sag_fraction=0.36, **base))
    assert abs(ride.setup_match.sag_residual_n) <= 1.0
    assert ride.spring.pressure_gauge_pa > 0.0
    with pytest.raises(SetupError):
        Ride(RideConfig(sag_fraction=0.37, **base))


# ---- 2: a sweep's inline terrain, its place said once ---------------------------------------------

SWEEP = """[sweep]
name = "s2"
sampler = "grid"
[parameters]
"spring.sag_fraction" = {{ values = [0.2, 0.3] }}
[[scenarios]]
name = "edge"
"ride.duration_s" = 2.0
[scenarios.terrain]
name = "edge"
length_m = 30.0
[[scenarios.terrain.features]]
kind = "step_up"
{feature}height_m = 0.05
"""


@pytest.mark.parametrize("feature,words", [("x_m = 10.0\nat_m = 10.0\n", "features[0].x_m: unknown key; allowed"),
                                           ("", "features[0].at_m: missing (required)")])
def test_a_bad_inline_terrain_names_its_place_once(tmp_path, oracle, feature, words):
    (tmp_path / "s2.toml").write_text(SWEEP.format(feature=feature))
    out = oracle(["sweep", "s2.toml", "--dry-run"], 1, f"s2.toml: scenario 'edge': terrain: {words}")
    assert out.err_lines[0].count("s2.toml") == 1 and out.err_lines[0].count("terrain") == 1


# ---- 3: usage said as usage -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def ride_log(tmp_path_factory):
    """A real ride's finished log: 1 s on the flat, lockout fork, planar."""
    from forksim.bike.ride import run_ride

    path = tmp_path_factory.mktemp("nine_ride") / "r.mcap"
    run_ride(RideConfig(terrain="flat", fork="lockout", planar=True, duration_s=1.0), log_path=path, progress=False)
    return path


@pytest.mark.parametrize("there", [True, False])
def test_a_plot_folder_named_like_a_file_is_usage_whether_it_exists(tmp_path, oracle, ride_log, there):
    shutil.copy(ride_log, tmp_path / "r.mcap")
    if there:
        (tmp_path / "x.png").write_bytes(b"a figure the user had")
    oracle(["replay", "r.mcap", "--plot", "x.png"], 2,
           "--plot: 'x.png': ", "a folder's name does not end in a file's suffix (.png)")


def test_a_travel_past_the_dampers_stroke_is_usage_starting_with_the_flag(tmp_path, oracle):
    out = oracle(["ride", "--travel-mm", "200", "--fork", "auto", "--no-progress"], 2,
                 "200 mm is beyond the auto damper's piston stroke, 160 mm", "up to 160 mm")
    assert out.err_lines[0].startswith("forksim ride: error: --travel-mm: ")
    assert not list(tmp_path.rglob("*.mcap"))


# ---- 4: what the summary's fork lines are called ----------------------------------------------------

def _fork_lines(text: str) -> dict[str, str]:
    """The summary's lines by their label (the words before the figure)."""
    rows = {}
    for line in text.splitlines():
        label, _, rest = line.strip().partition("  ")
        rows[label] = rest.strip()
    return rows


def test_a_fork_held_still_by_friction_reads_still_not_locked_out(tmp_path, capsys):
    assert cli(["ride", "--terrain", "flat", "--planar", "--duration-s", "1", "--fork", "linear", "--spring",
                "coil", "--sag", "0.45", "--out", str(tmp_path / "c.mcap"), "--no-progress"]) == 0
    rows = _fork_lines(capsys.readouterr().out)
    assert "locked out" not in rows
    rule = f"moved under {LOCKED_RATE_M_S * LOCKED_MIN_S * 1e3:g} mm in {LOCKED_MIN_S * 1e3:.0f} ms"   # the travel's range
    assert rule in rows["still"] and "% of the time" in rows["still"]
    assert rows["QR valve open"] == "n/a"       # a linear fork has neither valve


def test_the_lockouts_valve_is_its_blow_off_in_the_ride_and_in_replay(tmp_path, capsys, ride_log):
    assert cli(["ride", "--terrain", "flat", "--planar", "--duration-s", "1", "--fork", "electronic",
                "--out", str(tmp_path / "e.mcap"), "--no-progress"]) == 0
    electronic = _fork_lines(capsys.readouterr().out)
    assert cli(["replay", str(ride_log)]) == 0
    lockout = _fork_lines(capsys.readouterr().out)
    for rows in (electronic, lockout):
        assert "blow-off open" in rows and "QR valve open" not in rows
        assert rows["blow-off open"].endswith("% of the time")


def test_the_auto_forks_valve_is_its_qr_valve(tmp_path, capsys):
    assert cli(["ride", "--terrain", "flat", "--planar", "--duration-s", "0.5", "--fork", "auto",
                "--out", str(tmp_path / "a.mcap"), "--no-progress"]) == 0
    rows = _fork_lines(capsys.readouterr().out)
    assert "QR valve open" in rows and "blow-off open" not in rows


# ---- 6: help a wheel user can follow ----------------------------------------------------------------

def test_compare_help_shows_a_user_damper_class(capsys):
    assert cli(["compare", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "package.module:Class rides your own damper class with its defaults" in text
    assert "--damper mypkg.mydamper:QuadDamper" in text


def test_sweep_help_names_the_shipped_specs_and_where_the_docs_are(capsys):
    assert cli(["sweep", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "docs/sweep.md in forksim's source repository" in text
    assert f"`forksim sweep {SHIPPED_EXAMPLE} --dry-run`" in text
    assert SHIPPED_EXAMPLE in resources.preset_names("sweeps")     # the example is a shipped sweep


@pytest.mark.parametrize("verb", [[], ["ride"], ["replay"], ["compare"], ["sweep"], ["export", "sufni"],
                                  ["params"], ["paper"], ["calibrate"], ["recover"], ["validate", "bicycle"],
                                  ["terrain"]])
def test_no_help_points_at_a_repository_file_as_if_it_were_installed(capsys, verb):
    assert cli([*verb, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for i in [k for k in range(len(text)) if text.startswith("docs/", k)]:
        assert "source repository" in text[i:i + 80], text[i:i + 80]
