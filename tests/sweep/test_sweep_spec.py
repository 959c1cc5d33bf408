"""A malformed sweep spec is refused with one clear line before anything runs."""

from __future__ import annotations

import pathlib

import pytest

from forksim.cli.main import main as cli
from forksim.errors import ParameterError
from forksim.sweep import expand
from forksim.sweep import load
from forksim.sweep import parse

GOOD = """
[sweep]
name = "t"
evaluator = "dyno"
[base]
"damper.spec" = "linear"
[parameters]
"damper.damping_n_s_m" = { min = 500.0, max = 2000.0, n = 3 }
"""


def _write(tmp_path: pathlib.Path, text: str) -> pathlib.Path:
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, needle", [
    # unknown parameter (a typo: close matches are offered)
    (GOOD.replace("damper.damping_n_s_m", "damper.dampign_n_s_m"), "parameter 'damper.dampign_n_s_m': unknown"),
    # unknown section
    (GOOD.replace("damper.damping_n_s_m", "wheel.radius_m"), "parameter 'wheel.radius_m': unknown"),
    # a parameter of another damper
    (GOOD.replace("damper.damping_n_s_m", "damper.cn.preload_n"), "unknown in damper 'linear'"),
    # empty ranges
    (GOOD.replace("min = 500.0, max = 2000.0", "min = 2000.0, max = 500.0"), "empty range"),
    (GOOD.replace("min = 500.0, max = 2000.0, n = 3", "values = []"), "empty range"),
    (GOOD.replace("min = 500.0, max = 2000.0", "min = 500.0, max = 500.0"), "empty range"),
    # bad sampler
    (GOOD.replace('evaluator = "dyno"', 'evaluator = "dyno"\nsampler = "sobol"'), "bad sampler 'sobol'"),
    # grid needs n; lhs needs samples
    (GOOD.replace(", n = 3", ""), "grid sampler needs n"),
    (GOOD.replace('evaluator = "dyno"', 'evaluator = "dyno"\nsampler = "lhs"'), "needs samples"),
    # a value out of the model's own bounds (LinearParams refuses negative damping)
    (GOOD.replace("min = 500.0", "min = -500.0"), "damping_n_s_m"),
    # a wrong type
    (GOOD.replace("min = 500.0, max = 2000.0, n = 3", 'values = ["soft", "firm"]'), "expected a finite number"),
    # unknown keys
    (GOOD + "\n[extra]\nx = 1\n", "unknown key"),
    (GOOD.replace('name = "t"', 'name = "t"\nworkers = 4'), "sweep.workers: unknown key"),
    # an objective naming a metric the evaluator does not report
    (GOOD + '\n[[objectives]]\nmetric = "energy_j"\n', "unknown metric 'energy_j'"),
])
def test_malformed_spec_refused_in_one_line(tmp_path, text, needle):
    with pytest.raises(ParameterError) as ei:
        expand(load(_write(tmp_path, text)))
    msg = str(ei.value)
    assert needle in msg
    assert "\n" not in msg
    assert "spec.toml" in msg   # names the file


def test_ride_values_checked_before_running(tmp_path):
    # sag 0.6 is outside RideConfig's [0.05, 0.45]: refused at expansion, not mid-sweep
    text = """
[sweep]
name = "r"
[parameters]
"spring.sag_fraction" = { values = [0.2, 0.6] }
"""
    with pytest.raises(ParameterError, match=r"point 1 .*sag_fraction: must be in \[0.05, 0.45\], got 0.6"):
        expand(load(_write(tmp_path, text)))


def test_feature_alias_needs_that_feature(tmp_path):
    text = """
[sweep]
name = "r"
[parameters]
"terrain.square_edge_height_m" = { values = [0.05, 0.1] }
[[scenarios]]
name = "flat"
terrain = "flat"
"""
    with pytest.raises(ParameterError, match="has no feature with that field"):
        expand(load(_write(tmp_path, text)))


def test_cli_refuses_before_anything_runs(tmp_path, capsys):
    spec = _write(tmp_path, GOOD.replace('evaluator = "dyno"', 'evaluator = "dyno"\nsampler = "halton"'))
    out = tmp_path / "out"
    rc = cli(["sweep", str(spec), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 1
    assert len(err.splitlines()) == 1 and "bad sampler 'halton'" in err
    assert not out.exists()   # nothing ran, nothing written


def test_good_spec_expands(tmp_path):
    spec = load(_write(tmp_path, GOOD))
    cases = expand(spec)
    assert [c.params["damper.damping_n_s_m"] for c in cases] == [500.0, 1250.0, 2000.0]
    assert all(c.config["damper"]["spec"] == "linear" for c in cases)
    assert len({c.hash for c in cases}) == 3


def test_unquoted_dotted_keys_are_paths():
    spec = parse({"sweep": {"name": "u", "evaluator": "dyno"}, "base": {"damper": {"spec": "linear"}},
                  "parameters": {"damper": {"damping_n_s_m": {"values": [100.0, 200.0]}}}})
    assert [p.path for p in spec.parameters] == ["damper.damping_n_s_m"]
    assert dict(spec.base) == {"damper.spec": "linear"}


@pytest.mark.parametrize("path", sorted((pathlib.Path(__file__).resolve().parents[2] / "sweeps").glob("*.toml")),
                         ids=lambda p: p.name)
def test_example_specs_are_valid(path):
    cases = expand(load(path))
    assert cases and len({c.hash for c in cases}) == len(cases)


def test_a_shipped_example_sweep_loads_by_name_or_shipped_path_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                         # no sweeps/ here: the wheel's own copy is found
    by_name, by_path = load("spool-preload"), load("sweeps/spool-preload.toml")
    assert by_name.name == by_path.name == "spool-preload" and len(expand(by_name)) == len(expand(by_path))
    with pytest.raises(ParameterError, match="elsewhere/spool-preload.toml: sweep spec not found"):
        load("elsewhere/spool-preload.toml")           # another folder's path is the user's, not ours


def test_a_sweep_starts_from_a_shipped_tuned_set(tmp_path):
    """`damper.spec = "linear-tuned"` rides linear with the shipped set's values, the same cases
    (hashes) as naming linear with those values; a varied parameter overrides the set's value."""
    from forksim.compare.tuned import shipped_params

    tuned_c = shipped_params("linear-tuned")["damping_n_s_m"]
    base = GOOD.replace('"damper.spec" = "linear"', '"damper.spec" = "linear-tuned"')
    fixed = base.replace('"damper.damping_n_s_m" = { min = 500.0, max = 2000.0, n = 3 }',
                         '"dyno.frequency_hz" = { values = [2.0, 4.0] }')
    cases = expand(load(_write(tmp_path, fixed)))
    assert [c.config["damper"] for c in cases] == [{"spec": "linear", "damping_n_s_m": tuned_c}] * 2
    explicit = expand(load(_write(tmp_path, fixed.replace('"damper.spec" = "linear-tuned"',
                                                          f'"damper.spec" = "linear"\n"damper.damping_n_s_m" = {tuned_c!r}'))))
    assert [c.hash for c in cases] == [c.hash for c in explicit]
    varied = expand(load(_write(tmp_path, base)))
    assert [c.config["damper"]["damping_n_s_m"] for c in varied] == [500.0, 1250.0, 2000.0]


def test_a_sweep_from_an_unknown_tuned_set_names_the_shipped_ones(tmp_path):
    with pytest.raises(ParameterError) as ei:
        expand(load(_write(tmp_path, GOOD.replace('"damper.spec" = "linear"', '"damper.spec" = "stiff-tuned"'))))
    msg = str(ei.value)
    assert "\n" not in msg and "stiff-tuned" in msg and "linear-tuned" in msg


def test_a_ride_value_out_of_bounds_is_named_by_its_sweep_path(tmp_path):
    text = """
[sweep]
name = "r"
[parameters]
"rider.mass_kg" = { values = [70.0, 500.0] }
"""
    with pytest.raises(ParameterError) as ei:
        expand(load(_write(tmp_path, text)))
    msg = str(ei.value)
    assert "rider.mass_kg: must be in [40, 130], got 500" in msg and "rider_mass_kg" not in msg


def test_friction_and_tyre_pressure_are_swept_into_the_ride(tmp_path):
    """The least certain inputs (the comparison's sensitivity table's) are sweep parameters: each
    case's RideConfig carries them, and their defaults are the ride's."""
    from forksim.bike.config import RideConfig
    from forksim.sweep.evaluate import ride_config

    text = """
[sweep]
name = "u"
sampler = "grid"
[parameters]
"fork.friction_n" = { values = [0.0, 60.0] }
"tyre.pressure_bar" = { values = [1.4, 2.2] }
"""
    cases = expand(load(_write(tmp_path, text)))
    rides = [ride_config(c.config, None) for c in cases]
    assert sorted((r.fork_friction_n, r.tyre_pressure_bar) for r in rides) == [
        (0.0, 1.4), (0.0, 2.2), (60.0, 1.4), (60.0, 2.2)]
    d = RideConfig()
    base = expand(load(_write(tmp_path, GOOD.replace('evaluator = "dyno"', 'evaluator = "ride"'))))[0].config
    assert (base["fork"]["friction_n"], base["tyre"]["pressure_bar"]) == (d.fork_friction_n, d.tyre_pressure_bar)


@pytest.mark.parametrize("spec, path, value", [("linear", "damper.damping_n_s_m", -1.0),
                                               ("auto", "damper.cn.preload_n", -1.0),
                                               ("lockout", "damper.blowoff_force_n", -1.0)])
def test_a_damper_value_out_of_bounds_is_named_by_its_sweep_path(tmp_path, spec, path, value):
    text = GOOD.replace('"damper.spec" = "linear"', f'"damper.spec" = "{spec}"').replace(
        '"damper.damping_n_s_m" = { min = 500.0, max = 2000.0, n = 3 }', f'"{path}" = {{ values = [{value}] }}')
    with pytest.raises(ParameterError) as ei:
        expand(load(_write(tmp_path, text)))
    msg = str(ei.value)
    assert f"scenario 'base': {path}: must be in" in msg and "Params:" not in msg
