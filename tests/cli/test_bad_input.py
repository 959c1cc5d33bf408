"""Regression tests for the bad-input examples of "Nothing lost, nothing silent": each is one
stderr line naming the problem, the documented exit status, and no file changed (the oracle)."""

from __future__ import annotations


import pytest

from forksim.damper.params import BIKE, PAPER, dump_params

NON_UTF8 = "name = \"caf\xe9\"\n".encode("latin-1")        # é in Latin-1: not UTF-8
BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR"


@pytest.fixture
def files(tmp_path):
    """A params TOML, a terrain TOML, a dyno CSV and bad files beside them."""
    (tmp_path / "p.toml").write_text(dump_params(BIKE))
    (tmp_path / "t.toml").write_text('name = "t"\nlength_m = 60.0\n')
    (tmp_path / "d.csv").write_text("velocity_m_s,force_n\n-1.0,-450\n-0.3,-200\n0.2,150\n0.6,300\n1.2,500\n")
    (tmp_path / "latin1.toml").write_bytes(NON_UTF8)
    (tmp_path / "binary.toml").write_bytes(BINARY)
    (tmp_path / "latin1.csv").write_bytes("velocity_m_s,force_n\n0.5,100\n1,200 # \xb0C\n".encode("latin-1"))
    (tmp_path / "afile").write_text("not a folder\n")
    return tmp_path


# ---- output that destroys input ------------------------------------------------------------------

def test_ride_out_onto_its_params_is_refused(files, oracle):
    oracle(["ride", "--params", "p.toml", "--out", "p.toml", "--no-progress"], 1, "--out p.toml",
           "is the input p.toml")


def test_ride_out_onto_its_terrain_is_refused(files, oracle):
    oracle(["ride", "--terrain", "t.toml", "--out", "t.toml", "--no-progress"], 1, "is the input t.toml")


def test_ride_out_through_a_symlink_to_an_input_is_refused(files, oracle):
    (files / "link.mcap").symlink_to(files / "p.toml")
    oracle(["ride", "--params", "p.toml", "--out", "link.mcap", "--no-progress"], 1, "is the input p.toml")


def test_params_out_onto_its_set_is_refused(files, oracle):
    oracle(["params", "--set", "p.toml", "--out", "./p.toml"], 1, "is the input p.toml")


def test_calibrate_out_onto_its_dyno_csv_is_refused(files, oracle):
    oracle(["calibrate", "--dyno", "d.csv", "--out", "d.csv"], 1, "is the input d.csv")


def test_paper_csv_onto_its_params_is_refused(files, oracle):
    oracle(["paper", "--params", "p.toml", "--csv", "p.toml"], 1, "--csv p.toml", "is the input p.toml")


def test_terrain_plot_onto_its_preset_is_refused(files, oracle):
    oracle(["terrain", "t.toml", "--plot", "t.toml"], 1, "--plot t.toml", "is the input t.toml")


def test_recover_onto_its_log_is_refused(files, oracle):
    (files / "cut.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(64))
    oracle(["recover", "cut.mcap", "-o", "cut.mcap"], 1, "--out cut.mcap", "is the input cut.mcap")


def test_replay_outputs_onto_the_log_are_refused(files, oracle):
    (files / "r.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(64))
    oracle(["replay", "r.mcap", "--video", "r.mcap"], 1, "--video r.mcap", "is the input r.mcap")
    (files / "plots").mkdir()
    (files / "plots" / "traces.png").symlink_to(files / "r.mcap")
    oracle(["replay", "r.mcap", "--plot", "plots"], 1, "--plot plots", "would overwrite the input")


# ---- paths that cannot be written ------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["params", "--out", "afile/x.toml"],
    ["ride", "--duration-s", "0.1", "--out", "afile/x.mcap", "--no-progress"],
    ["paper", "--out", "afile/paper"],
    ["calibrate", "--out", "afile/x.toml"],
])
def test_a_parent_path_that_is_a_file_is_one_line(files, oracle, argv):
    oracle(argv, 1, "afile is a file, not a folder")


@pytest.mark.parametrize("where", ["/proc/forksim-test/x.toml", "/sys/forksim-test.toml", "/proc/x.toml"])
def test_an_unwritable_folder_is_one_line(files, oracle, where):
    # read-only system paths, not chmod: CI runs as root, which chmod does not stop
    oracle(["params", "--out", where], 1, f"--out {where}", "cannot create")


# ---- files that are not UTF-8 TOML/CSV -------------------------------------------------------------

@pytest.mark.parametrize("argv,name", [
    (["terrain", "latin1.toml"], "latin1.toml"),
    (["terrain", "binary.toml"], "binary.toml"),
    (["params", "--set", "latin1.toml"], "latin1.toml"),
    (["paper", "--params", "binary.toml"], "binary.toml"),
    (["ride", "--fork", "linear", "--params", "latin1.toml", "--no-log", "--no-progress"], "latin1.toml"),
    (["ride", "--terrain", "binary.toml", "--no-log", "--no-progress"], "binary.toml"),
    (["sweep", "latin1.toml", "--dry-run"], "latin1.toml"),
    (["calibrate", "--dyno", "latin1.csv"], "latin1.csv"),
])
def test_a_file_that_is_not_utf8_text_is_one_line(files, oracle, argv, name):
    out = oracle(argv, 1, name)
    line = out.err_lines[0]
    assert "not UTF-8 text" in line or "binary data" in line


def test_an_empty_or_device_file_is_one_line(files, oracle):
    (files / "empty.csv").write_text("")
    oracle(["calibrate", "--dyno", "empty.csv"], 1, "empty.csv", "no data")
    oracle(["terrain", "/dev/zero"], 1, "/dev/zero")


# ---- fits that fail and say success ----------------------------------------------------------------

def test_calibrate_swapped_columns_are_refused(files, oracle):
    (files / "swapped.csv").write_text("velocity_m_s,force_n\n-450,-1.0\n-200,-0.3\n150,0.2\n300,0.6\n")
    oracle(["calibrate", "--dyno", "swapped.csv", "--out", "fit.toml"], 1, "swapped.csv: velocity:",
           "-450 m/s is past 20 m/s")
    assert not (files / "fit.toml").exists()


def test_calibrate_columns_named_in_either_order_and_unit(files, tmp_path):
    from forksim.damper.calibrate import parse_columns, read_dyno_csv

    v, f = read_dyno_csv(files / "d.csv")
    (files / "kn.csv").write_text("force_kn,velocity_mm_s\n" + "".join(f"{b / 1000},{a * 1000}\n" for a, b in zip(v, f)))
    v2, f2 = read_dyno_csv(files / "kn.csv")
    assert v2 == pytest.approx(v, rel=1e-12) and f2 == pytest.approx(f, rel=1e-12)
    (files / "own.csv").write_text("Speed,Load\n" + "".join(f"{a},{b}\n" for a, b in zip(v, f)))
    v3, f3 = read_dyno_csv(files / "own.csv", parse_columns("Speed=velocity_m_s,Load=force_n"))
    assert list(v3) == list(v) and list(f3) == list(f)


@pytest.mark.parametrize("body,needles", [
    ("velocity_m_s,force_n\n-1,0\n1,0\n", ("force:", "all 2 forces are zero")),
    ("velocity_m_s,force_n\n-1,300\n1,300\n", ("force:", "all 2 forces are 300 N")),
    ("velocity_m_s,force_n\n0.5,100\n0.5,200\n", ("velocity:", "all 2 points are at 0.5 m/s")),
    ("velocity_m_s,force_n\n-1,400\n1,-400\n", ("force:", "opposes its velocity")),
    ("v,f\n0.5,100\n1,200\n", ("column 'v': unknown",)),
    ("0.5,100\n1,200\n", ("no header",)),
    ("velocity_m_s,force_n\n0.5,100\n", ("needs 2..500",)),
    ("velocity_m_s,force_n\n0.5,100\nfast,200\n", ("bad.csv:3", "expected numbers")),
    ("velocity_m_s,force_n\n0.5,100\n1,nan\n", ("bad.csv:3", "finite")),
])
def test_calibrate_refuses_a_curve_it_cannot_fit(files, oracle, body, needles):
    (files / "bad.csv").write_text(body)
    oracle(["calibrate", "--dyno", "bad.csv", "--out", "fit.toml"], 1, "bad.csv", *needles)
    assert not (files / "fit.toml").exists()


def test_calibrate_a_fit_that_does_not_converge_writes_nothing(files, oracle, capsys):
    # a tolerance the shipped set does not meet and 3 evaluations cannot reach
    oracle(["calibrate", "--max-evaluations", "3", "--tolerance", "1e-9", "--out", "fit.toml"], 1,
           "more than the tolerance", "did not converge in 3 evaluations")
    assert not (files / "fit.toml").exists()


def test_calibrate_accepts_a_fit_within_tolerance_before_the_optimizer_stops(files, capsys, monkeypatch):
    # the shipped paper set already meets the Fig. 9 targets: 3 evaluations cannot converge the
    # simplex, but the fit is what was asked for, so it is written (the optimizer's state is reported)
    import json

    from forksim.cli.main import main as cli

    monkeypatch.chdir(files)
    assert cli(["calibrate", "--max-evaluations", "3", "--out", "fit.toml", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["success"] is False and s["problem"] is None
    assert max(abs(r) for r in s["relative_residuals"].values()) <= 0.05
    assert (files / "fit.toml").exists()


def test_calibrate_max_evaluations_is_a_hard_bound(files, capsys, monkeypatch):
    import json

    from forksim.cli.main import main as cli
    from forksim.damper.params import load_params

    monkeypatch.chdir(files)
    for argv in (["--max-evaluations", "3", "--tolerance", "1e-9"],
                 ["--dyno", "d.csv", "--max-evaluations", "3", "--tolerance", "1e-9"]):
        assert cli(["calibrate", *argv, "--force", "--overwrite", "--out", "fit.toml", "--json"]) == 0
        s = json.loads(capsys.readouterr().out)
        assert s["evaluations"] == 3 and s["success"] is False and s["problem"]
        assert load_params(files / "fit.toml").name.endswith("-calibrated")


def test_calibrate_a_fit_that_misses_its_tolerance_exits_1(files, oracle):
    # a curve no spool setting reaches (ten times the bike set's forces), with a converged fit allowed
    (files / "hard.csv").write_text("velocity_m_s,force_n\n-1.0,-4500\n0.3,2000\n1.2,5000\n")
    oracle(["calibrate", "--dyno", "hard.csv", "--max-evaluations", "40", "--out", "fit.toml"], 1, "the fit")
    assert not (files / "fit.toml").exists()


# ---- no bounds where work explodes, absurd parameters -----------------------------------------------

@pytest.mark.parametrize("argv,needles", [
    (["paper", "--omega-rad-s", "1e-6"], ("--omega-rad-s:", "samples", "more than")),
    (["paper", "--omega-rad-s", "1e9"], ("--omega-rad-s: must be in (0, 1000], got 1e+09",)),
    (["paper", "--omega-rad-s", "0"], ("--omega-rad-s: must be in (0, 1000], got 0",)),
    (["paper", "--cycles", "1e9"], ("--cycles: must be in (0, 200]",)),
    (["paper", "--force-amplitude-n", "nan"], ("--force-amplitude-n: must be finite",)),
    (["compare", "--seeds", "1000000"], ("--seeds: must be in [1, 100], got 1000000",)),
    (["compare", "--seeds", "0"], ("--seeds: must be in [1, 100], got 0",)),
    (["replay", "any.mcap", "--video", "v.mp4", "--fps", "1000000"], ("--fps: must be in (0, 240]",)),
    (["replay", "any.mcap", "--video", "v.mp4", "--width-px", "100000"], ("--width-px: must be in [16, 3840]",)),
    (["calibrate", "--max-evaluations", "0"], ("--max-evaluations: must be in [1, 10000], got 0",)),
    (["sweep", "s.toml", "--workers", "0"], ("--workers: must be in [1, ", "got 0", "per core")),
    (["ride", "--frobnicate"], ("--frobnicate: unknown argument",)),
    (["recover", "x.mcap"], ("the following arguments are required: -o/--out",)),
])
def test_flag_out_of_range_or_unknown_is_usage_exit_2(files, oracle, argv, needles):
    oracle(argv, 2, *needles)


@pytest.mark.parametrize("key,value,needle", [
    ("bulk_modulus_pa", 1.0, "bulk_modulus_pa: must be in [1e+08, 1e+10], got 1"),
    ("gamma", 1.0, "gamma: must be in (1, 1.66667], got 1"),
    ("discharge_coefficient", 2.0, "discharge_coefficient: must be in (0, 1], got 2"),
    ("oil_density_kg_m3", 1e-3, "oil_density_kg_m3: must be in [500, 2000], got 0.001"),
    ("p_t0_pa", 1e12, "p_t0_pa: must be in (0, 1e+08], got 1e+12"),
])
def test_physically_absurd_params_are_one_line(files, oracle, key, value, needle):
    text = dump_params(PAPER)
    line = next(l for l in text.splitlines() if l.startswith(f"{key} = "))
    (files / "absurd.toml").write_text(text.replace(line, f"{key} = {value!r}"))
    oracle(["paper", "--params", "absurd.toml", "--cycles", "0.1"], 1, "absurd.toml: ", needle)


def test_a_sweep_name_cannot_leave_its_output_root(files, oracle):
    (files / "escape.toml").write_text('[sweep]\nname = "../../escape"\nevaluator = "dyno"\n'
                                       '[base]\n"damper.spec" = "linear"\n')
    oracle(["sweep", "escape.toml"], 1, "escape.toml: sweep.name: must be a plain name")
    assert not (files.parent / "escape").exists() and not (files / "logs").exists()
    (files / "scen.toml").write_text('[sweep]\nname = "ok"\n[[scenarios]]\nname = "a/b"\n')
    oracle(["sweep", "scen.toml", "--dry-run"], 1, "scenarios[0].name: must be a plain name")


def test_a_sweep_of_too_many_cases_is_one_line(files, oracle):
    (files / "big.toml").write_text('[sweep]\nname = "big"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
                                    '[parameters]\n"damper.damping_n_s_m" = { min = 100.0, max = 900.0, n = 1000 }\n'
                                    '"dyno.frequency_hz" = { min = 1.0, max = 9.0, n = 1000 }\n')
    oracle(["sweep", "big.toml", "--dry-run"], 1, "1000000 cases, more than the limit 100000")


def test_outputs_onto_shipped_presets_and_models_are_refused(files, oracle, monkeypatch):
    import shutil

    from forksim import resources

    # the shipped folders as copies inside tmp_path: refused writes are checked on them by SHA-256,
    # and a regression could not damage the installation
    real = {kind: resources.folder(kind) for kind in ("terrains", "models")}
    for kind, src in real.items():
        shutil.copytree(src, files / "shipped" / kind)
    monkeypatch.setattr(resources, "folder", lambda kind: files / "shipped" / kind)
    flat = resources.preset_path("terrains", "flat")
    bike = resources.model_xml("bike")
    oracle(["ride", "--terrain", "flat", "--out", str(flat), "--no-progress"], 1, "is the input", "flat.toml")
    oracle(["ride", "--out", str(bike), "--no-progress"], 1, "is the input", "bike.xml")
    oracle(["terrain", "flat", "--plot", str(flat)], 1, "is the input", "flat.toml")


@pytest.mark.parametrize("argv", [
    ["params", "--set", "bike", "--out", "{f}.toml"],
    ["paper", "--csv", "{f}.csv", "--out", "{d}"],
    ["terrain", "flat", "--plot", "{f}.png"],
])
def test_an_existing_output_file_is_refused_without_overwrite(tmp_path, capsys, argv):
    from forksim.cli.main import main as cli

    target = tmp_path / "mine"
    for path in (target, tmp_path / "mine.png", tmp_path / "mine.toml", tmp_path / "mine.csv"):
        path.write_bytes(b"a file the user had")
    args = [a.format(f=target, d=tmp_path / "out") for a in argv]
    assert cli(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists; give --overwrite" in err[0] and "mine" in err[0]
    assert {p.read_bytes() for p in tmp_path.glob("mine*")} == {b"a file the user had"}
    assert cli([*args, "--overwrite"]) == 0                                 # and replaced when asked
    written = tmp_path / {"terrain": "mine.png", "params": "mine.toml", "paper": "mine.csv"}[args[0]]
    assert written.read_bytes() != b"a file the user had"


@pytest.mark.parametrize("flag", ["--out", "--cache"])
@pytest.mark.parametrize("name,code", [("se.toml", 2), ("se", 1)])
def test_a_sweep_dry_run_names_an_output_folder_that_is_a_file(tmp_path, capsys, flag, name, code):
    from forksim.cli.main import main as cli

    # named like a file (se.toml): usage, as when no such file is there; a plain name: run time
    f = tmp_path / name
    f.write_text("not a folder\n")
    assert cli(["sweep", "spool-preload", flag, str(f), "--dry-run"]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0] and "is a file, not a folder" in err[0]
    assert f.read_text() == "not a folder\n"


def test_no_log_with_out_is_a_usage_error(tmp_path, capsys):
    from forksim.cli.main import main as cli

    assert cli(["ride", "--no-log", "--out", str(tmp_path / "x.mcap"), "--duration-s", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--no-log" in err[0] and "--out" in err[0]
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize("argv, flag", [(["paper", "--params", "{p}", "--out", "{d}"], "--params"),
                                        (["params", "--set", "{p}"], "--set")])
def test_paper_and_params_name_a_params_file_of_another_damper(tmp_path, capsys, argv, flag):
    from forksim.cli.main import main as cli

    p = tmp_path / "lin.toml"
    p.write_text("damping_n_s_m = 700.0\n")
    assert cli([a.format(p=p, d=tmp_path / "out") for a in argv]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{flag}: is a params file for the linear damper" in err[0] and "lin.toml" in err[0]
