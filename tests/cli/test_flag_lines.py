"""The one-line errors of flags, files and paths, word for word where the format is the point:
"forksim <verb>: error: --flag: problem", the file and the key a TOML problem is in, the path
the OS refused; a flag that would change nothing is refused, not ignored (the oracle,
tests/cli/conftest.py: exit status, one stderr line, no file changed)."""

from __future__ import annotations

import os

import pytest

from forksim.damper.params import BIKE, dump_params
from forksim.export.sst import MAGIC as SST_MAGIC


# ---- "--flag: problem" ---------------------------------------------------------------------------

@pytest.mark.parametrize("argv,line", [
    (["replay", "r.mcap", "--high-speed-split-mm-s", "0"],
     "forksim replay: error: --high-speed-split-mm-s: must be in (0, 2000], got 0"),
    (["replay", "r.mcap", "--high-speed-split-mm-s", "nan"],
     "forksim replay: error: --high-speed-split-mm-s: must be finite"),
    (["replay", "r.mcap", "--against", "m.csv", "--sensor-length-mm", "-1"],
     "forksim replay: error: --sensor-length-mm: must be in (0, 300], got -1"),
    (["replay", "r.mcap", "--against", "m.csv", "--measured-stroke-mm", "0"],
     "forksim replay: error: --measured-stroke-mm: must be in [25, 300], got 0"),
    (["replay", "r.mcap", "--against", "m.csv", "--sensor-resolution-bits", "17"],
     "forksim replay: error: --sensor-resolution-bits: must be in [1, 16], got 17"),
    (["replay", "r.mcap", "--against", "m.sst"],
     "forksim replay: error: --against: m.sst is an SST file: give its sensor with --sensor-length-mm"),
])
def test_a_replay_flag_s_line_is_flag_colon_problem(tmp_path, oracle, argv, line):
    (tmp_path / "m.sst").write_bytes(SST_MAGIC + bytes(32))
    out = oracle(argv, 2)
    assert out.err_lines[0].startswith(line), out.err_lines[0]


# ---- a flag that would change nothing ----------------------------------------------------------------

@pytest.mark.parametrize("argv,flag,needed", [
    (["replay", "r.mcap", "--width-px", "18"], "--width-px", "--video"),
    (["replay", "r.mcap", "--height-px", "64"], "--height-px", "--video"),
    (["replay", "r.mcap", "--fps", "10", "--json"], "--fps", "--video"),
    (["replay", "r.mcap", "--sensor-length-mm", "100"], "--sensor-length-mm", "--against"),
    (["replay", "r.mcap", "--sensor-resolution-bits", "12"], "--sensor-resolution-bits", "--against"),
    (["replay", "r.mcap", "--plot", "plots", "--measured-stroke-mm", "120"], "--measured-stroke-mm", "--against"),
])
def test_a_flag_that_acts_only_with_another_is_refused_without_it(tmp_path, oracle, argv, flag, needed):
    oracle(argv, 2, f"error: {flag}: acts only with {needed}")
    assert not (tmp_path / "plots").exists()


def test_an_odd_video_side_is_usage_before_anything_is_written(tmp_path, oracle):
    # it was refused by the renderer, exit 1, after the summary and the plots were written
    oracle(["replay", "r.mcap", "--video", "v.mp4", "--width-px", "17", "--plot", "plots"], 2,
           "--width-px: must be even")
    assert not (tmp_path / "plots").exists()


# ---- --fork / --damper: a value naming nothing is usage, a named module's fault is run time --------

@pytest.fixture
def user_modules(tmp_path, monkeypatch):
    (tmp_path / "mods").mkdir()
    (tmp_path / "mods" / "plain.py").write_text("class NotADamper:\n    pass\n\nRATE = 3.0\n")
    (tmp_path / "mods" / "raises_on_import.py").write_text("raise RuntimeError('no valve map')\n")
    (tmp_path / "mods" / "needs_missing.py").write_text("import forksim_no_such_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    return tmp_path


@pytest.mark.parametrize("spec,needle", [
    ("os:path", "'path' in module 'os' is not a class or factory"),
    ("plain:RATE", "'RATE' in module 'plain' is not a class or factory"),
    ("plain:Missing", "module 'plain' has no attribute 'Missing'"),
    ("forksim_no_such_module:Damper", "no module 'forksim_no_such_module' to import"),
    ("plain.sub:Damper", "no module 'plain.sub' to import"),
    ("a:b:c", "expected 'package.module:Class'"),
])
def test_a_fork_spec_that_names_no_class_is_usage(user_modules, oracle, spec, needle):
    oracle(["ride", "--fork", spec, "--duration-s", "0.1", "--out", "x.mcap", "--no-progress"], 2,
           f"error: --fork: damper '{spec}': {needle}")
    oracle(["compare", "--damper", spec, "--out", "cmp"], 2, f"error: --damper: damper '{spec}': {needle}")
    assert not (user_modules / "x.mcap").exists() and not (user_modules / "cmp").exists()


@pytest.mark.parametrize("spec,needle", [
    ("raises_on_import:Damper", "failed while importing: RuntimeError: no valve map"),
    ("needs_missing:Damper", "cannot import 'forksim_no_such_dependency'"),
    ("plain:NotADamper", "does not implement the Damper protocol"),
])
def test_a_fork_module_whose_content_fails_is_run_time(user_modules, oracle, spec, needle):
    oracle(["ride", "--fork", spec, "--duration-s", "0.1", "--no-log", "--no-progress"], 1,
           f"damper '{spec}'", needle)


# ---- a key given twice in a TOML ---------------------------------------------------------------------

def test_a_key_given_twice_is_named_with_its_file_and_table(tmp_path, oracle):
    (tmp_path / "t.toml").write_text('name = "t"\nlength_m = 60.0\nlength_m = 80.0\n')
    oracle(["terrain", "t.toml"], 1, "t.toml: length_m: given twice (the second time at line 3)")
    (tmp_path / "p.toml").write_text(dump_params(BIKE) + "\n[cn]\npreload_n = 3.0\n")
    line = len((tmp_path / "p.toml").read_text().splitlines()) - 1
    oracle(["ride", "--params", "p.toml", "--no-log"], 1, f"p.toml: cn: given twice (the second time at line {line})")
    (tmp_path / "s.toml").write_text('[sweep]\nname = "s"\nevaluator = "dyno"\n[base]\n'
                                     '"damper.spec" = "linear"\n"damper.spec" = "two-stage"\n')
    oracle(["sweep", "s.toml", "--out", "sw"], 1, "s.toml: base.damper.spec: given twice (the second time at line 6)")


# ---- an output named for another format ----------------------------------------------------------------

@pytest.mark.parametrize("argv", [["params", "--out", "x.json"], ["params", "--out", "x"],
                                  ["calibrate", "--out", "fit.json"]])
def test_a_params_file_is_written_only_under_a_toml_name(tmp_path, oracle, argv):
    oracle(argv, 2, f"error: --out: '{argv[-1]}': a params file's name ends in .toml")
    assert not (tmp_path / argv[-1]).exists()


@pytest.mark.parametrize("argv, what, suffix", [
    (["ride", "--duration-s", "0.1", "--out", "ride.txt"], "log", ".mcap"),
    (["recover", "damaged.mcap", "-o", "fixed.txt"], "log", ".mcap"),
    (["replay", "r.mcap", "--video", "r.gif"], "video", ".mp4"),
    (["replay", "r.mcap", "--foxglove-layout", "layout.yaml"], "Foxglove layout", ".json"),
    (["paper", "--cycles", "0.1", "--csv", "fig9.tsv"], "CSV file", ".csv"),
    (["export", "sufni", "r.mcap", "-o", "00001.BIN"], "Sufni SST file",
     ".SST (Sufni lists only upper case; .sst is written with a warning)"),
])
def test_an_output_of_one_format_is_refused_under_another_name(tmp_path, oracle, argv, what, suffix):
    # usage (2), before any work: a log named .txt would hold MCAP, a layout named .yaml JSON
    oracle(argv, 2, f"'{argv[-1]}': a {what}'s name ends in {suffix}")
    assert not (tmp_path / argv[-1]).exists()


def test_params_out_writes_a_toml_name_in_any_case(tmp_path, oracle, capsys):
    from forksim.cli.main import main as cli
    from forksim.damper.params import load_params

    assert cli(["params", "--set", "bike", "--out", "bike.TOML"]) == 0
    assert load_params(tmp_path / "bike.TOML") == BIKE


# ---- the path the OS refused ---------------------------------------------------------------------------

@pytest.mark.parametrize("where,refused", [
    ("/proc/forksim-test/sub/x.toml", "/proc/forksim-test"),    # the folder's parent is refused, not the folder
    ("/sys/forksim-test/x.toml", "/sys/forksim-test"),
])
def test_an_os_refusal_names_the_folder_it_refused_and_why(tmp_path, oracle, where, refused):
    with pytest.raises(OSError) as os_says:        # what the OS answers, asked directly
        os.mkdir(refused)
    oracle(["params", "--out", where], 1, f"--out {where}: cannot create the folder {refused}: "
                                          f"{os_says.value.strerror}")


def test_an_os_refusal_of_a_file_names_its_folder_not_the_probe(tmp_path, oracle):
    with pytest.raises(OSError) as os_says:
        open("/proc/forksim-test-probe", "x").close()
    oracle(["params", "--out", "/proc/x.toml"], 1, f"--out /proc/x.toml: cannot create a file in /proc: "
                                                   f"{os_says.value.strerror}")


def test_a_dyno_header_mapped_twice_is_usage(tmp_path, oracle):
    (tmp_path / "d.csv").write_text("Speed,Load\n0.5,300\n1.0,500\n")
    oracle(["calibrate", "--dyno", "d.csv", "--columns", "Speed=velocity_m_s,Load=force_kn,load=force_n"], 2,
           "--columns", "header 'load' given twice (Load=force_kn and load=force_n)")
