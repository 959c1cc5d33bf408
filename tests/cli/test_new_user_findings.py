"""A new user's findings, each held to the oracle (tests/cli/conftest.py: exit status, one stderr
line naming the flag or file, nothing under tmp_path changed): flags that contradict or act on
nothing, values argparse kept from their range check, outputs named for another format or for
nothing, bounds where there were none, and lines that did not say what failed."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from forksim.cli.common import attach_negative_values
from forksim.cli.main import main as cli
from forksim.damper.params import PAPER, dump_params
from forksim.export.sst import MAGIC as SST_MAGIC


@pytest.fixture
def csv_rows(tmp_path):
    """write(name, rows): a measured CSV (time_s, travel_mm) in tmp_path."""
    def write(name: str, rows: list[tuple[str, str]]) -> str:
        (tmp_path / name).write_text("time_s,travel_mm\n" + "".join(f"{t},{x}\n" for t, x in rows))
        return name
    return write


GOOD_ROWS = [(f"{0.01 * k:.2f}", f"{20 + k}") for k in range(8)]


# ---- 1, 7: flags that contradict each other, or act on nothing given ------------------------------

@pytest.mark.parametrize("argv,needles", [
    (["compare", "--quick", "--seeds", "3"], ("--quick: excludes --seeds", "one seed per scenario")),
    (["calibrate", "--columns", "Speed=velocity_mm_s"], ("--columns: acts only with --dyno",)),
    (["replay", "r.mcap", "--high-speed-split-mm-s", "100"],
     ("--high-speed-split-mm-s: acts only with --plot or --video or --against",)),
    (["validate", "bicycle", "--ride-model"], ("--ride-model: acts only with --ride-tyres",)),
    (["validate", "bicycle", "--ride-tyres", "--knife-edge-tyres"], ("--ride-tyres: excludes --knife-edge-tyres",)),
])
def test_contradicting_or_idle_flags_are_usage_naming_both(tmp_path, oracle, argv, needles):
    oracle(argv, 2, *needles)


@pytest.mark.parametrize("flag,value", [("--sensor-length-mm", "125"), ("--sensor-resolution-bits", "10")])
def test_an_sst_sensor_flag_with_a_csv_is_usage_naming_both(tmp_path, oracle, csv_rows, flag, value):
    csv_rows("m.csv", GOOD_ROWS)
    oracle(["replay", "r.mcap", "--against", "m.csv", flag, value], 2, f"{flag}: ", "--against m.csv", "CSV")


def test_compare_list_json_is_json(tmp_path, capsys):
    from forksim.compare.scenarios import scenarios

    assert cli(["compare", "--list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in listed] == [s.name for s in scenarios()]
    assert all(s["description"] for s in listed)


# ---- 2: values beyond their field, negative and scientific values reach the range check --------------

@pytest.mark.parametrize("argv,needles", [
    (["export", "sufni", "in.mcap", "-o", "z.SST", "--start-unix-s", str(2 ** 63)],
     ("--start-unix-s: must be in [0, 9223372036854775807], got 9223372036854775808", "int64")),
    (["export", "sufni", "in.mcap", "-o", "z.SST", "--start-unix-s", "-5"], ("--start-unix-s: must be in [0, ",)),
    (["export", "sufni", "in.mcap", "-o", "z.SST", "--start-unix-s", "-1e30"],
     ("--start-unix-s: expected an integer, got '-1e30'",)),
    (["validate", "bicycle", "--speeds-m-s", "-5,1e9"], ("--speeds-m-s: speeds must be in [0, 30] m/s",)),
    (["ride", "--speed-m-s", "-1e3", "--no-progress"], ("--speed-m-s: must be", "got -1000")),
    (["paper", "--force-amplitude-n", "-.5"], ("--force-amplitude-n: must be",)),
])
def test_out_of_range_values_in_any_form_are_usage_naming_the_flag(tmp_path, oracle, argv, needles):
    oracle(argv, 2, *needles)


def test_negative_values_are_joined_to_their_flag_and_nothing_else():
    assert attach_negative_values(["--a", "-1e30", "-o", "-.5", "--b", "-x", "--c=-1", "-2", "--", "--d", "-3"]) == \
        ["--a=-1e30", "-o=-.5", "--b", "-x", "--c=-1", "-2", "--", "--d", "-3"]


# ---- 3: outputs named for another format, for only a suffix, or for nothing ------------------------

def test_an_output_of_another_format_is_refused_before_it_is_found_to_exist(tmp_path, oracle):
    (tmp_path / "x.json").write_text("{}\n")
    for extra in ([], ["--overwrite"]):
        oracle(["params", "--out", "x.json", *extra], 2, "--out: 'x.json': a params file's name ends in .toml")


@pytest.mark.parametrize("argv,needles", [
    (["ride", "--out", ".mcap", "--no-progress"], ("--out: '.mcap' is only the suffix", "a name before .mcap")),
    (["params", "--out", ".toml"], ("--out: '.toml' is only the suffix",)),
    (["ride", "--out", "", "--no-progress"], ("--out: an empty path",)),
    (["params", "--out", ""], ("--out: an empty path",)),
    (["replay", "r.mcap", "--plot", ""], ("--plot: an empty path",)),
    (["replay", ""], ("log: an empty path",)),
])
def test_an_output_named_for_nothing_is_usage(tmp_path, oracle, argv, needles):
    oracle(argv, 2, *needles)


# ---- 4: a sensor longer than any bicycle fork's ---------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["export", "sufni", "in.mcap", "-o", "z.SST", "--sensor-length-mm", "1e308"],
    ["replay", "r.mcap", "--against", "m.sst", "--sensor-length-mm", "301"],
])
def test_the_sensor_length_is_bounded(tmp_path, oracle, argv):
    (tmp_path / "m.sst").write_bytes(SST_MAGIC + bytes(32))
    oracle(argv, 2, "--sensor-length-mm: must be in (0, 300]", "200 mm stroke")


# ---- 5: a measured CSV's values are checked row by row, before its row count ------------------------

@pytest.mark.parametrize("rows,needles", [
    (GOOD_ROWS[:2] + [("0.02", "-50")] + GOOD_ROWS[3:], ("m.csv:4: column 2, fork travel [mm]", "got -50")),
    (GOOD_ROWS[:5] + [("0.05", "1e9")] + GOOD_ROWS[6:], ("m.csv:7: column 2", "[0, 300]", "got 1e+09")),
    ([("0.00", "20"), ("nan", "21"), ("0.02", "22")], ("m.csv:3: column 1, time [s]: not a finite number",)),
    ([("0.00", "20"), ("0.01", "-3"), ("0.02", "22")], ("m.csv:3: column 2", "got -3")),
    ([("0.00", "20"), ("0.02", "21"), ("0.01", "22")], ("m.csv:4: column 1", "must increase", "(line 3)")),
    (GOOD_ROWS[:3], ("m.csv: 3 samples; at least 5 needed",)),
])
def test_a_measured_csv_names_the_row_and_column_first(tmp_path, oracle, csv_rows, rows, needles):
    csv_rows("m.csv", rows)
    oracle(["replay", "r.mcap", "--against", "m.csv"], 1, *needles)


# ---- 6: damper params beyond any fork --------------------------------------------------------------------

@pytest.mark.parametrize("table,key,value,needle", [
    ("cn", "preload_n", 1e30, "cn.preload_n: must be in [0, 130000], got 1e+30"),
    ("rb", "pressure_area_m2", 1.0, "rb.pressure_area_m2: must be in (0, 0.0013], got 1"),
    (None, "v_t0_m3", 5.0, "v_t0_m3: must be in (0, 0.02], got 5"),
    (None, "film_damping_n_s_m", 1e12, "film_damping_n_s_m: must be in [0, 1e+06]"),
])
def test_damper_params_beyond_any_fork_are_refused_naming_the_key(tmp_path, oracle, table, key, value, needle):
    lines, section = [], None
    for line in dump_params(PAPER).splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        if section == table and line.startswith(f"{key} = "):
            line = f"{key} = {value!r}"
        lines.append(line)
    (tmp_path / "bad.toml").write_text("\n".join(lines) + "\n")
    for argv in (["params", "--set", "bad.toml"], ["ride", "--params", "bad.toml", "--no-log", "--no-progress"]):
        oracle(argv, 1, "bad.toml: ", needle, "chosen")


# ---- 8: validate bicycle's lines ------------------------------------------------------------------------

def test_a_model_that_is_not_xml_gives_mujoco_s_whole_message(tmp_path, oracle):
    import mujoco

    (tmp_path / "bike.toml").write_text('name = "bike"\n')
    with pytest.raises(ValueError) as raised:
        mujoco.MjModel.from_xml_path(str(tmp_path / "bike.toml"))
    whole = " ".join(str(raised.value).split())     # MuJoCo's own message, on however many lines
    oracle(["validate", "bicycle", "--model", "bike.toml"], 1, f"does not compile: {whole}")


def test_a_model_that_is_a_folder_is_named_so(tmp_path, oracle):
    (tmp_path / "logs").mkdir()
    oracle(["validate", "bicycle", "--model", "logs"], 1, "'logs' is a folder")


def test_hold_names_the_flag_and_the_joints_it_could_hold(tmp_path, oracle):
    oracle(["validate", "bicycle", "--hold", "fork=0.03", "--speeds-m-s", "5", "--no-progress"], 2,
           "--hold: no holdable joint named fork", "holdable joints: none")


def test_the_hold_help_example_names_a_joint_the_ride_model_holds():
    """The --hold help's example (--ride-model --ride-tyres --hold fork=0.030) names a joint the
    ride's bike has and the validation holds: building its linearizer accepts it."""
    from forksim.bike.model import build_model
    from forksim.errors import ParameterError
    from forksim.validation import report as br
    from forksim.validation import stability as bs
    from forksim.validation.tyre import RideTyres

    m = build_model().model
    joints = bs.BikeJoints.detect(m)
    lin = bs.BicycleLinearizer(m, joints, br.METHODS["simulated"], hold={"fork": 0.030}, ground=RideTyres(m))
    assert lin is not None
    with pytest.raises(ParameterError) as refused:
        bs.BicycleLinearizer(m, joints, br.METHODS["simulated"], hold={"forks": 0.030}, ground=RideTyres(m))
    assert "fork" in refused.value.choices


# ---- 9: stdout, a module that exits, no verb ------------------------------------------------------------

@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_a_full_stdout_is_named(tmp_path):
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "forksim.cli.main", "params"], stdout=full,
                              stderr=subprocess.PIPE, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 1
    assert done.stderr.splitlines() == ["forksim params: error: stdout: No space left on device"]


def test_a_damper_module_that_exits_while_importing_is_one_line(tmp_path, oracle, monkeypatch):
    (tmp_path / "mods").mkdir()
    (tmp_path / "mods" / "exits_on_import.py").write_text("import sys\nsys.exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    oracle(["ride", "--fork", "exits_on_import:Damper", "--no-log", "--no-progress"], 1,
           "module 'exits_on_import' called sys.exit(3) while importing")


def test_forksim_alone_prints_its_usage_on_stderr(capsys):
    assert cli([]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("usage: forksim <verb>") and "verbs:" in cap.err


# ---- 10: sweep --------------------------------------------------------------------------------------------

def test_a_dry_run_refuses_the_folder_the_real_run_would(tmp_path, oracle):
    oracle(["sweep", "spool-preload", "--out", "/proc/sw", "--dry-run"], 1, "--out /proc/sw: cannot create")


def test_a_dry_run_makes_no_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli(["sweep", "spool-preload", "--out", "new/sw", "--dry-run"]) == 0
    assert "cases" in capsys.readouterr().out
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("verb", [["compare"], ["sweep", "spool-preload"]])
def test_workers_are_bounded(tmp_path, oracle, verb):
    oracle([*verb, "--workers", "100000"], 2, "--workers: must be in [1, ", "per core")


# ---- 11: a reading the run could not make ------------------------------------------------------------------

def test_paper_prints_n_a_for_the_lag_of_half_a_cycle(tmp_path, capsys):
    assert cli(["paper", "--cycles", "0.5", "--out", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out
    delay = next(line for line in out.splitlines() if line.startswith("delay_s"))
    assert "ours n/a" in delay and "rel.err n/a" in delay
    assert "n/a: fewer than one full forcing cycle" in out
