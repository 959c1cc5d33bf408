"""Parameter sets: validation names the field, value and bound; TOML round-trips exactly."""

import dataclasses
import math

import pytest

from forksim.cli.main import main as cli
from forksim.damper.params import BIKE, PAPER, dump_params, load_params, loads_params
from forksim.errors import ParameterError


@pytest.mark.parametrize("pset", [PAPER, BIKE], ids=["paper", "bike"])
def test_toml_round_trip_is_identical(pset, tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(dump_params(pset))
    back = load_params(path)
    assert back == pset
    assert dump_params(back) == dump_params(pset)


def test_cli_params_exports_what_loads_back(tmp_path):
    out = tmp_path / "bike.toml"
    assert cli(["params", "--set", "bike", "--out", str(out)]) == 0
    assert load_params(out) == BIKE


@pytest.mark.parametrize("field,value,bound", [
    ("v_l0_m3", 0.0, "in (0, "), ("piston_area_top_m2", -1e-4, "in (0, "), ("film_mass_kg", 0.0, "in (0, "),
    ("bulk_modulus_pa", math.inf, "finite"), ("oil_density_kg_m3", math.nan, "finite"),
])
def test_bad_scalar_refused_with_field_value_bound(field, value, bound):
    with pytest.raises(ParameterError) as e:
        PAPER.replace(**{field: value})
    msg = str(e.value)
    assert field in msg and bound in msg


def test_stroke_beyond_chamber_refused():
    with pytest.raises(ParameterError, match=r"piston_stroke_m: must be < 0\.1 m.*lower chamber.*got 0\.12"):
        PAPER.replace(piston_stroke_m=0.12)


def test_bad_valve_refused():
    with pytest.raises(ParameterError, match=r"valve 'cn': mass_kg: must be in \(0, 10\], got -1"):
        dataclasses.replace(PAPER.cn, mass_kg=-1.0)
    with pytest.raises(ParameterError, match=r"open_area_table: point 1: area must be in \[0, 0.05\]"):
        dataclasses.replace(PAPER.cn, open_area_table=((0.0, 0.0), (1e-3, -1e-6)))


def test_unknown_and_missing_toml_keys_refused():
    text = dump_params(PAPER)
    with pytest.raises(ParameterError, match="<string>: spring_rate: unknown key"):
        loads_params(text.replace("name = ", "spring_rate = 3.0\nname = ", 1))
    with pytest.raises(ParameterError, match=r"<string>: cn\.colour: unknown key"):
        loads_params(text.replace("[cn]\n", "[cn]\ncolour = 1.0\n"))
    with pytest.raises(ParameterError, match="<string>: gamma: missing"):
        loads_params("\n".join(l for l in text.splitlines() if not l.startswith("gamma ")))


def test_cli_bad_params_file_one_line_exit_1(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(dump_params(PAPER).replace("v_u0_m3 = ", "v_u0_m3 = -", 1))
    assert cli(["paper", "--params", str(bad), "--cycles", "0.1", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "v_u0_m3" in err[0] and "in (0, " in err[0]


def test_bike_set_allows_default_ride_travel():
    assert BIKE.usable_travel_m >= 0.120
    assert PAPER.usable_travel_m < PAPER.v_l0_m3 / PAPER.piston_area_top_m2


def test_the_size_bounds_leave_the_shipped_sets_and_the_calibration_s_reach_inside():
    """The upper bounds on sizes, masses, springs and dampings are chosen beyond any fork: areas and
    lengths the widest and longest fork's (gravity 3 g), every other shipped value at least 10 times inside; what the calibration fits (valve preloads,
    open areas and dampings, V_t0) stays inside over the fit's whole reach (its least-squares bounds
    are log(x0) +- 4), so no shipped set or fit meets them."""
    import dataclasses

    from forksim import schema
    from forksim.damper import params as P

    chosen = {P.AREA_WHY, P.LENGTH_WHY, P.VOLUME_WHY, P.MASS_WHY, P.FORCE_WHY, P.SPRING_WHY, P.DAMPING_WHY,
              P.GRAVITY_WHY, P.STOP_WHY}
    fitted = {"preload_n", "damping_n_s_m", "v_t0_m3"}
    assert P.MAX_FORCE_N == pytest.approx(P.MAX_PRESSURE_PA * P.MAX_AREA_M2)   # 100 MPa on the 40 mm bore
    assert P.MAX_AREA_M2 >= math.pi * 0.040 ** 2 / 4
    checked = 0
    for name in ("paper", "bike", "paper-onset", "bike-onset"):
        s = P.get_params_set(name)
        for obj in (s, *(getattr(s, v) for v in P.VALVE_NAMES)):
            for field, rule in schema.rules(obj).items():
                if rule.why in chosen:
                    margin = (math.exp(4.0) if field in fitted else
                              1.0 if rule.why in (P.AREA_WHY, P.LENGTH_WHY, P.GRAVITY_WHY) else 10.0)
                    assert getattr(obj, field) * margin <= rule.le, (name, field)
                    checked += 1
            if isinstance(obj, P.ValveParams):
                assert max(a for _, a in obj.open_area_table) * math.exp(4.0) <= P.MAX_OPEN_AREA_M2
    assert checked == 4 * (18 + 4 * 6)      # the 18 fields of the leg and 6 of each valve bounded so
    assert not [f.name for f in dataclasses.fields(P.DamperParams)
                if "rule" in f.metadata and f.metadata["rule"].kind == "float"
                and f.metadata["rule"].le is None and f.metadata["rule"].lt is None]
