"""The damper registry: built-in names, params from TOML, a user's class, clear refusals."""

from pathlib import Path

import pytest

from forksim.damper.passive import LinearDamper, LockoutDamper, TwoStageDamper, TwoStageParams
from forksim.errors import ParameterError
from forksim.fork.registry import DAMPER_NAMES, make_damper

HERE = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def repo_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))  # not "tests.fork...": mcap 1.1 ships a "tests" package


def test_names_are_the_agreed_ones():
    assert DAMPER_NAMES == ("auto", "auto-onset", "auto-noqr", "rigid", "linear", "two-stage", "lockout",
                            "electronic")


@pytest.mark.parametrize("spec, cls", [("linear", LinearDamper), ("two-stage", TwoStageDamper),
                                       ("lockout", LockoutDamper)])
def test_builtin_passive_dampers_by_name(spec, cls):
    d = make_damper(spec)
    assert type(d) is cls
    assert make_damper(spec) is not d  # a fresh damper each time: no shared state between rides


def test_passive_params_from_toml(tmp_path):
    f = tmp_path / "soft.toml"
    f.write_text("compression_low_n_s_m = 600.0\nrebound_low_n_s_m = 900.0\n")
    d = make_damper("two-stage", str(f))
    assert d.params == TwoStageParams(compression_low_n_s_m=600.0, rebound_low_n_s_m=900.0)
    f.write_text("damping_n_s_m = 2500\n")
    assert make_damper("linear", str(f)).rate_sensitivity_n_s_m() == 2500.0


def test_bad_params_files_are_refused_naming_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("compression_low = 600.0\n")
    with pytest.raises(ParameterError, match=r"bad.toml: compression_low: unknown parameter"):
        make_damper("two-stage", str(f))
    f.write_text("damping_n_s_m = -4.0\n")
    with pytest.raises(ParameterError, match=r"bad.toml: damping_n_s_m: must be in \(0, 1e\+06\], got -4"):
        make_damper("linear", str(f))
    f.write_text("damping_n_s_m = = 3\n")
    with pytest.raises(ParameterError, match=r"bad.toml: \(syntax\): invalid TOML"):
        make_damper("linear", str(f))
    with pytest.raises(ParameterError, match=r"nothere.toml: damper params file not found"):
        make_damper("linear", str(tmp_path / "nothere.toml"))
    f.write_text("[damper]\ndamping_n_s_m = 3\n")
    with pytest.raises(ParameterError, match=r"bad.toml: damper: is a table"):
        make_damper("linear", str(f))


def test_users_class_by_module_path_with_params(tmp_path):
    d = make_damper("user_damper:OrificeDamper")
    assert type(d).__name__ == "OrificeDamper"
    f = tmp_path / "orifice.toml"
    f.write_text("orifice_area_m2 = 8.0e-6\n")
    wide = make_damper("user_damper:OrificeDamper", str(f))
    for damper in (d, wide):
        damper.advance(1e-3, 0.03, 1.0)
    assert wide.force_n() == pytest.approx(d.force_n() / 4, rel=1e-12)  # orifice force ~ 1 / area^2


@pytest.mark.parametrize("spec, message", [
    ("user_damper:NotADamper", r"does not implement the Damper protocol: missing method\(s\) "
                                          r"advance, rate_sensitivity_n_s_m, state"),
    ("user_damper:Nope", r"module 'user_damper' has no attribute 'Nope'"),
    ("no_such_pkg.mod:Cls", r"no module 'no_such_pkg.mod' to import"),
    ("two_stage", r"unknown damper 'two_stage': expected one of auto, auto-onset, auto-noqr, rigid, linear, two-stage, lockout, electronic"),
    ("bad spec:", r"expected 'package.module:Class'"),
])
def test_bad_specs_are_refused_in_one_line(spec, message):
    with pytest.raises(ParameterError, match=message) as e:
        make_damper(spec)
    assert "\n" not in str(e.value)


def test_a_module_that_fails_while_importing_is_one_line_not_a_traceback(tmp_path, monkeypatch):
    # make_damper is what replay --verify and the sweep call without the CLI's check first
    (tmp_path / "broken_damper.py").write_text("raise RuntimeError('half-written file')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ParameterError, match=r"module 'broken_damper' failed while importing: "
                                              r"RuntimeError: half-written file") as e:
        make_damper("broken_damper:Damper")
    assert e.value.choices is None    # the file's content: run time, not usage


def test_users_constructor_error_becomes_a_parameter_error(tmp_path):
    f = tmp_path / "neg.toml"
    f.write_text("orifice_area_m2 = -1.0\n")
    with pytest.raises(ParameterError, match=r"OrificeDamper.*ValueError: OrificeDamper.orifice_area_m2 must be > 0"):
        make_damper("user_damper:OrificeDamper", str(f))
    f.write_text("colour = 'red'\n")
    with pytest.raises(ParameterError, match=r"cannot be constructed with params from .*neg.toml: TypeError"):
        make_damper("user_damper:OrificeDamper", str(f))


def test_auto_dampers_by_name():
    from forksim.damper.auto import AutoTuningDamper
    from forksim.damper.params import BIKE
    auto, noqr = make_damper("auto"), make_damper("auto-noqr")
    assert isinstance(auto, AutoTuningDamper) and isinstance(noqr, AutoTuningDamper)
    assert auto.params == BIKE and noqr.params == BIKE
    assert auto.qr_valves is True and noqr.qr_valves is False


def test_auto_params_from_toml_round_trip(tmp_path):
    from forksim.damper.params import BIKE, dump_params
    f = tmp_path / "bike.toml"
    f.write_text(dump_params(BIKE))
    assert make_damper("auto", str(f)).params == BIKE


@pytest.mark.parametrize("spec, text, names", [
    ("auto", "damping_n_s_m = 700.0\n", "for the linear damper (or rigid), not auto: give --fork linear"),
    ("linear", "blow_off_n = 300.0\nopen_damping_n_s_m = 400.0\n", None),
    ("electronic", "compression_low_n_s_m = 900.0\n", "for the two-stage damper, not electronic"),
])
def test_a_params_file_of_another_dampers_kind_names_the_damper_it_is_for(tmp_path, spec, text, names):
    from forksim.fork.registry import check_params_kind, _param_fields

    p = tmp_path / "p.toml"
    p.write_text(text)
    keys = set(__import__("tomllib").loads(text))
    if names is None:                      # keys of no built-in at all: left to the damper's own check
        assert not any(keys <= f for f in _param_fields().values())
        check_params_kind(spec, p)
        return
    with pytest.raises(ParameterError) as e:
        make_damper(spec, str(p))
    assert names in str(e.value) and str(p) in str(e.value)


def test_a_params_file_of_the_same_kind_passes_the_kind_check(tmp_path):
    from forksim.fork.registry import check_params_kind

    p = tmp_path / "p.toml"
    p.write_text("damping_n_s_m = 700.0\n")
    check_params_kind("linear", p)
    assert make_damper("linear", str(p)).params.damping_n_s_m == 700.0
