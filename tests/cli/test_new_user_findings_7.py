"""A seventh new user's findings (a wheel, run from a folder outside the checkout), each held to the
oracle (tests/cli/conftest.py: exit status, one stderr line naming the flag, nothing under tmp_path
changed) or to what the verb must then do: numbers read as written, flags that act only with
another refused alone, no folder made for a run that is refused."""

from __future__ import annotations

import pytest


# ---- 4: a negative infinity or NaN reaches the flag's own check ---------------------------------

@pytest.mark.parametrize("argv,line", [
    (["ride", "--duration-s", "-inf"], "--duration-s: must be finite, got -inf"),
    (["ride", "--duration-s", "-NaN"], "--duration-s: must be finite, got nan"),
    (["ride", "--tyre-pressure-bar", "-Infinity"], "--tyre-pressure-bar: must be finite, got -inf"),
    (["replay", "r.mcap", "--fps", "-inf", "--video", "v.mp4"], "--fps: must be finite, got -inf"),
    (["terrain", "flat", "--seed", "-inf"], "--seed: expected an integer, got '-inf'"),
    (["validate", "bicycle", "--speeds-m-s", "-inf,3"], "--speeds-m-s: speeds must be in [0, 30] m/s"),
])
def test_a_negative_infinity_or_nan_is_the_flag_s_value(tmp_path, oracle, argv, line):
    oracle(argv, 2, f"error: {line}")


# ---- 5: a number flag takes a plain decimal literal -----------------------------------------------

@pytest.mark.parametrize("argv,flag,value", [
    (["ride", "--duration-s", "3_0"], "--duration-s", "3_0"),            # float() reads 30
    (["ride", "--duration-s", "\uff13"], "--duration-s", "\uff13"),       # the full-width 3: float() reads 3
    (["ride", "--duration-s", " 3"], "--duration-s", " 3"),
    (["ride", "--duration-s", "0x10"], "--duration-s", "0x10"),
    (["terrain", "flat", "--seed", "1_0"], "--seed", "1_0"),             # int() reads 10
    (["terrain", "flat", "--seed", "\u0661"], "--seed", "\u0661"),        # the Arabic-Indic 1
    (["replay", "r.mcap", "--video", "v.mp4", "--fps", "2_5"], "--fps", "2_5"),
    (["validate", "bicycle", "--speeds-m-s", "3_0,4"], "--speeds-m-s", "3_0"),
])
def test_a_number_flag_refuses_what_is_not_a_plain_decimal(tmp_path, oracle, argv, flag, value):
    kind = "an integer" if flag == "--seed" else "a number"
    oracle(argv, 2, f"error: {flag}: expected {kind}, got {value!r}")


@pytest.mark.parametrize("text,value", [
    ("30", 30.0), ("-3.5", -3.5), ("+.5", 0.5), ("5.", 5.0), ("1e3", 1000.0), ("1E-3", 0.001),
    ("inf", float("inf")), ("-Infinity", float("-inf")),
])
def test_a_plain_decimal_is_read_as_python_reads_it(text, value):
    from forksim.cli.common import parse_number

    assert parse_number(text) == value
    assert parse_number("-12", integer=True) == -12


def test_validate_s_hold_takes_a_plain_decimal_too(tmp_path, oracle):
    oracle(["validate", "bicycle", "--hold", "steer=1_0"], 2, "error: --hold: expected JOINT=QPOS", "'steer=1_0'")


# ---- 10: a flag that acts only with another, given alone ----------------------------------------

@pytest.mark.parametrize("argv,needed", [
    (["replay", "r.mcap", "--overwrite"], "--video or --foxglove-layout"),
    (["replay", "r.mcap", "--plot", "plots", "--overwrite"], "--video or --foxglove-layout"),  # plots: its own
    (["params", "--overwrite"], "--out"),
    (["terrain", "flat", "--overwrite"], "--plot"),
    (["paper", "--overwrite"], "--csv"),
    (["validate", "bicycle", "--overwrite"], "--plot"),
])
def test_overwrite_without_a_named_output_is_usage(tmp_path, oracle, argv, needed):
    oracle(argv, 2, f"error: --overwrite: acts only with {needed}")
    assert not (tmp_path / "plots").exists()


def test_overwrite_with_its_output_still_replaces(tmp_path, monkeypatch):
    from forksim.cli.main import main as cli
    from forksim.damper.params import BIKE, load_params

    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.toml").write_text("old\n")
    assert cli(["params", "--set", "bike", "--out", "p.toml", "--overwrite"]) == 0
    assert load_params(tmp_path / "p.toml") == BIKE


@pytest.mark.parametrize("flag", [["--workers", "2"], ["--no-plots"], ["--dask", "tcp://127.0.0.1:1"]])
def test_a_dry_run_refuses_the_flags_of_a_run(tmp_path, oracle, flag):
    oracle(["sweep", "spool-preload", "--dry-run", "--out", "swd", *flag], 2,
           f"error: --dry-run: excludes {flag[0]} (a dry run runs nothing)")
    assert not (tmp_path / "swd").exists()


@pytest.mark.parametrize("verb", [["sweep", "spool-preload"], ["compare", "--quick"]])
@pytest.mark.parametrize("address", ["foo", "host:", ":8786", "host:99999", "tcp//host:8786", "host:port"])
def test_a_malformed_dask_address_is_usage(tmp_path, oracle, verb, address):
    oracle([*verb, "--dask", address, "--out", "o"], 2, "error: --dask: expected a scheduler address",
           repr(address))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["tcp://host:8786", "tls://10.0.0.1:8786", "inproc://x/1/2", "host:8786",
                                     "[::1]:8786", "localhost:1"])
def test_a_dask_address_in_either_form_is_taken(address):
    from forksim.parallel.executors import address_problem

    assert address_problem(address) is None


# ---- 13: a run refused for its --dask leaves no folder -------------------------------------------

@pytest.fixture
def no_distributed(monkeypatch):
    """This process without the 'cluster' extra: `import distributed` fails, as where it is not installed."""
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)


@pytest.mark.parametrize("argv", [["sweep", "spool-preload", "--out", "swd"],
                                  ["sweep", "spool-preload", "--out", "swd", "--cache", "cache"],
                                  ["compare", "--quick", "--out", "swd"]])
def test_a_missing_cluster_extra_makes_no_output_folder(tmp_path, oracle, no_distributed, argv):
    oracle([*argv, "--dask", "tcp://127.0.0.1:1"], 1, "--dask needs the 'distributed' package",
           "forksim[cluster]")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_scheduler_that_does_not_answer_makes_no_output_folder(tmp_path, oracle):
    pytest.importorskip("distributed")          # the cluster extra (not forksim's own)
    oracle(["sweep", "spool-preload", "--out", "swd", "--dask", "tcp://127.0.0.1:1"], 1,
           "--dask tcp://127.0.0.1:1: cannot connect to the scheduler")
    assert not (tmp_path / "swd").exists()


# ---- 11: the refusal of a name and the warning on a lower-case one agree ---------------------------

@pytest.fixture(scope="module")
def ride_log(tmp_path_factory):
    """A real ride's finished log: 1 s on the flat, linear fork, planar."""
    from forksim.bike.config import RideConfig
    from forksim.bike.ride import run_ride

    path = tmp_path_factory.mktemp("seven_ride") / "r.mcap"
    run_ride(RideConfig(terrain="flat", fork="linear", planar=True, duration_s=1.0), log_path=path, progress=False)
    return path


def test_export_s_refusal_names_the_suffix_its_warning_accepts(tmp_path, oracle, ride_log, capsys):
    import shutil

    from forksim.cli.main import main as cli

    shutil.copy(ride_log, tmp_path / "r.mcap")
    refused = oracle(["export", "sufni", "r.mcap", "-o", "x.csv"], 2).err_lines[0]
    assert refused.endswith("error: --out: 'x.csv': a Sufni SST file's name ends in .SST (Sufni lists only upper "
                            "case; .sst is written with a warning)"), refused
    assert cli(["export", "sufni", "r.mcap", "-o", "a.sst"]) == 0           # what the refusal says: written ...
    warned = [line for line in capsys.readouterr().err.splitlines() if "a.sst" in line]
    assert len(warned) == 1 and "warning" in warned[0] and "upper-case .SST" in warned[0], warned   # ... warned
    assert (tmp_path / "a.sst").stat().st_size > 0


# ---- 15: replay names a tuned set as the ride did ------------------------------------------------

@pytest.mark.parametrize("fork", ["electronic-tuned", "electronic"])
def test_replay_s_first_line_is_the_ride_s(tmp_path, monkeypatch, capsys, fork):
    from forksim.cli.main import main as cli

    monkeypatch.chdir(tmp_path)
    assert cli(["ride", "--terrain", "flat", "--fork", fork, "--duration-s", "0.3", "--planar", "--out", "r.mcap",
                "--no-progress"]) == 0
    rode = capsys.readouterr().out.splitlines()[0]
    assert cli(["replay", "r.mcap"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == rode
    assert ("(tuned set electronic-tuned)" in rode) == (fork == "electronic-tuned"), rode


def test_a_dry_run_s_checks_of_a_new_folder_leave_nothing(tmp_path, monkeypatch, capsys):
    # the checks before a run now prove a folder can be made by making it, as the run would, and
    # take it away again: a dry run (and a run refused later) leaves no folder
    from forksim.cli.main import main as cli

    monkeypatch.chdir(tmp_path)
    assert cli(["sweep", "spool-preload", "--dry-run", "--out", "a/b/out", "--cache", "c/cache"]) == 0
    assert "cases" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


# ---- left open in that round: a sweep whose case its expansion refuses leaves no folder -----------

def test_a_sweep_whose_case_is_refused_makes_no_output_folder(tmp_path, oracle):
    # the spec loads (its keys and types are right); its second point's damping is out of range,
    # which only expanding the cases finds: refused before the output folder is made
    (tmp_path / "bad.toml").write_text('[sweep]\nname = "s"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
                                       '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, -5.0] }\n')
    oracle(["sweep", "bad.toml", "--out", "swd", "--no-progress"], 1, "bad.toml: point 1", "damping_n_s_m")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]
