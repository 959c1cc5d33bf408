"""Malformed presets are refused with one line: '<file>: <key>: <problem>'."""

import pytest

from forksim.cli.main import main as cli_main
from forksim.errors import ForksimError, TerrainError
from forksim.terrain import generate, load_preset, parse_spec

GOOD = """\
name = "t"
length_m = 100.0
[roughness]
iso_class = "C"
[[features]]
kind = "square_edge"
at_m = 30.0
height_m = 0.05
length_m = 1.0
[[features]]
kind = "drop"
at_m = 50.0
height_m = 0.3
"""

CASES = [
    # (replace this, with this, key named, problem words)
    ('length_m = 100.0', 'length_m = = 100.0', "(syntax)", "line 2"),
    ('name = "t"', 'name = "t"\nlenght_m = 3', "lenght_m", "unknown key"),
    ('at_m = 30.0', 'at_m = 30.0\nheigth_m = 0.1', "features[0].heigth_m", "unknown key"),
    ('length_m = 100.0', 'length_m = "long"', "length_m", "must be a number"),
    ('height_m = 0.05', 'height_m = true', "features[0].height_m", "must be a number"),
    ('height_m = 0.05', 'height_m = -0.05', "features[0].height_m", "must be in (0, 1], got -0.05"),
    ('length_m = 1.0', 'length_m = -1.0', "features[0].length_m", "must be > 0"),
    ('iso_class = "C"', 'iso_class = "Z"', "roughness.iso_class", "must be one of A, B, C"),
    ('iso_class = "C"', 'iso_class = 3', "roughness.iso_class", "must be a string"),
    ('at_m = 50.0', 'at_m = 30.5', "features[1].at_m", "overlaps features[0]"),
    ('kind = "drop"', 'kind = "jump"', "features[1].kind", "unknown feature kind 'jump'"),
    ('at_m = 50.0', 'at_m = 95.0', "features[1].at_m", "inside the run-out"),
    # past the course's end, it said "ends at 1501 m, inside the run-out (starts at ...)"
    ('at_m = 50.0', 'at_m = 1500.0', "features[1].at_m", "drop at 1500 m is past the course's end (length_m = 100 m)"),
    ('kind = "drop"\nat_m = 50.0', 'kind = "square_edge"\nlength_m = 1.0\nat_m = 99.5', "features[1].at_m",
     "square_edge ends at 100.5 m, past the course's end (length_m = 100 m; the run-out starts at"),
    ('at_m = 30.0', 'at_m = 5.0', "features[0].at_m", "overlaps run_in_m"),
    ('height_m = 0.3', '', "features[1].height_m", "missing"),
    ('iso_class = "C"', 'iso_class = "C"\nn_max_cycles_m = 200.0', "roughness.n_max_cycles_m",
     "not resolvable with dx_m 0.005: needs dx_m <= 1/(2 n_max) = 0.0025"),
    ('iso_class = "C"', 'iso_class = "C"\nn_min_cycles_m = 20.0', "roughness.n_min_cycles_m", "must be < n_max"),
    ('length_m = 100.0', 'length_m = 100.0\ndx_m = 0.2', "dx_m", "must be in [0.0001, 0.05], got 0.2"),
    ('length_m = 100.0', 'length_m = 15.0', "length_m", "must exceed run_in_m + run_out_m"),
    ('[roughness]\niso_class = "C"', 'roughness = 3', "roughness", "must be a table"),
]


@pytest.mark.parametrize("old,new,key,problem", CASES)
def test_malformed_preset_names_file_key_problem(tmp_path, old, new, key, problem):
    assert old in GOOD
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(TerrainError) as exc:
        load_preset(str(path))
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: {key}: "), msg
    assert problem in msg, msg


def test_good_text_is_good(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    spec = load_preset(str(path))
    assert [f.kind for f in spec.features] == ["square_edge", "drop"]


def test_rock_garden_keys_checked(tmp_path):
    path = tmp_path / "rg.toml"
    path.write_text('name = "rg"\nlength_m = 100.0\n[[features]]\nkind = "rock_garden"\nat_m = 20.0\n'
                    'length_m = 40.0\niso_class = "E"\nrocks_per_m = 1.0\nrock_height_m = [0.2, 0.1]\n')
    with pytest.raises(TerrainError, match=r"rg.toml: features\[0\].rock_height_m: min must be <= max"):
        load_preset(str(path))
    path.write_text(path.read_text().replace("[0.2, 0.1]", '"big"'))
    with pytest.raises(TerrainError, match=r"features\[0\].rock_height_m: must be a \[min, max\] pair"):
        load_preset(str(path))


def test_unknown_preset_and_missing_file():
    with pytest.raises(TerrainError, match="terrain: preset: 'no-such' is not a shipped terrain preset; "
                                           "choose from .*flat") as caught:
        load_preset("no-such")
    e = caught.value        # its parts as fields, the shipped names as its choices
    assert (e.source, e.key) == ("terrain", "preset") and e.problem.startswith("'no-such' is not")
    assert "flat" in e.choices
    with pytest.raises(TerrainError, match="/nope/x.toml: terrain file not found"):
        load_preset("/nope/x.toml")


def test_bad_seed_and_spec_from_python():
    spec = load_preset("flat")
    for seed in (-1, 1.5, "3", True):
        with pytest.raises(TerrainError, match="seed: must be a non-negative integer"):
            generate(spec, seed)
    with pytest.raises(TerrainError, match=r"<dict>: features\[0\].grade_pct: must be in \(0, 100\]"):
        parse_spec({"name": "x", "length_m": 50.0, "features": [
            {"kind": "climb", "at_m": 20.0, "length_m": 10.0, "grade_pct": -3.0}]})


def test_cli_prints_one_line_and_exits_1(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace("height_m = 0.05", "height_m = -0.05"))
    assert cli_main(["terrain", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{path}: features[0].height_m: must be in (0, 1]" in err
    assert issubclass(TerrainError, ForksimError)


def test_specs_built_in_python_are_checked_too():
    import dataclasses

    spec = load_preset("square-edges")
    bad = dataclasses.replace(spec, features=(dataclasses.replace(spec.features[0], height_m="5 cm"),))
    with pytest.raises(TerrainError, match=r"square-edges.toml: features\[0\].height_m: must be a number"):
        generate(bad, 0)
    nan = dataclasses.replace(spec, length_m=float("nan"))
    with pytest.raises(TerrainError, match="length_m: must be finite"):
        generate(nan, 0)


def test_nan_in_a_toml_file_is_refused(tmp_path):
    path = tmp_path / "nan.toml"
    path.write_text(GOOD.replace("height_m = 0.05", "height_m = nan"))
    with pytest.raises(TerrainError, match=r"nan.toml: features\[0\].height_m: must be finite"):
        load_preset(str(path))
