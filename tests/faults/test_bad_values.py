"""Bad values: every verb's flags given values of the wrong type, non-finite or out of range (exit 2,
one line naming the flag), and configuration values in files that are well-formed TOML but wrong
(exit 1, one line naming the file and the key). Nothing runs, nothing is written."""

from __future__ import annotations

import pytest

from faults_oracle import DELETE, Expect, attempt, edited_toml, write
from forksim.damper.params import BIKE, PAPER, dump_params

CLS = "bad values"

RIDE_NUMERIC = ("--duration-s", "--speed-m-s", "--start-x-m", "--power-w", "--cadence-rpm", "--travel-mm", "--sag")
NOT_NUMBERS = ("nan", "inf", "-1e9", "fast", "", "1e400")

FLAGS: list[tuple[str, list[str], str]] = []
for flag in RIDE_NUMERIC:
    for value in NOT_NUMBERS:
        FLAGS.append((f"ride {flag}={value!r}", ["ride", flag, value, "--no-log", "--no-progress"], flag))
FLAGS += [
    ("ride --seed=-1", ["ride", "--seed", "-1", "--no-log"], "--seed"),
    ("ride --seed=1.5", ["ride", "--seed", "1.5", "--no-log"], "--seed"),
    ("ride --seed=1e3", ["ride", "--seed", "1e3", "--no-log"], "--seed"),
    ("ride --seed=0x10", ["ride", "--seed", "0x10", "--no-log"], "--seed"),
    ("ride --posture=lying", ["ride", "--posture", "lying", "--no-log"], "--posture"),
    ("ride --spring=gas", ["ride", "--spring", "gas", "--no-log"], "--spring"),
    ("ride --duration-s=1e9", ["ride", "--duration-s", "1e9", "--no-log"], "--duration-s"),
    ("ride --travel-mm=500", ["ride", "--travel-mm", "500", "--no-log"], "--travel-mm"),
    ("ride --duration-s twice, bad last", ["ride", "--duration-s", "1", "--duration-s", "x", "--no-log"],
     "--duration-s"),
    ("ride --duration-s without value", ["ride", "--no-log", "--duration-s"], "--duration-s"),
    ("ride --frobnicate", ["ride", "--frobnicate"], "--frobnicate"),
    ("ride positional junk", ["ride", "junk"], "junk"),
    ("paper --force-amplitude-n=nan", ["paper", "--force-amplitude-n", "nan"], "--force-amplitude-n"),
    ("paper --force-amplitude-n=-5", ["paper", "--force-amplitude-n", "-5"], "--force-amplitude-n"),
    ("paper --force-amplitude-n=1e12", ["paper", "--force-amplitude-n", "1e12"], "--force-amplitude-n"),
    ("paper --omega-rad-s=0", ["paper", "--omega-rad-s", "0"], "--omega-rad-s"),
    ("paper --omega-rad-s=-1", ["paper", "--omega-rad-s", "-1"], "--omega-rad-s"),
    ("paper --omega-rad-s=1e-6", ["paper", "--omega-rad-s", "1e-6"], "--omega-rad-s"),
    ("paper --omega-rad-s=1e9", ["paper", "--omega-rad-s", "1e9"], "--omega-rad-s"),
    ("paper --cycles=0", ["paper", "--cycles", "0"], "--cycles"),
    ("paper --cycles=inf", ["paper", "--cycles", "inf"], "--cycles"),
    ("paper --cycles=1e9", ["paper", "--cycles", "1e9"], "--cycles"),
    ("paper --reading=both", ["paper", "--reading", "both"], "--reading"),
    ("paper --model=ideal", ["paper", "--model", "ideal"], "--model"),
    ("paper --integrator=euler", ["paper", "--integrator", "euler"], "--integrator"),
    ("compare --seeds=1000000", ["compare", "--seeds", "1000000"], "--seeds"),
    ("compare --seeds=0", ["compare", "--seeds", "0"], "--seeds"),
    ("compare --seeds=2.5", ["compare", "--seeds", "2.5"], "--seeds"),
    ("compare --first-seed=-1", ["compare", "--first-seed", "-1"], "--first-seed"),
    ("compare --workers=0", ["compare", "--workers", "0"], "--workers"),
    ("compare --scenario=nope", ["compare", "--scenario", "nope", "--out", "cmp"], "--scenario"),
    ("compare --damper=nope", ["compare", "--damper", "nope", "--out", "cmp"], "--damper"),
    ("sweep --workers=0", ["sweep", "s.toml", "--workers", "0"], "--workers"),
    ("sweep --workers=many", ["sweep", "s.toml", "--workers", "many"], "--workers"),
    ("sweep without spec", ["sweep"], "spec"),
    ("calibrate --max-evaluations=0", ["calibrate", "--max-evaluations", "0"], "--max-evaluations"),
    ("calibrate --max-evaluations=10001", ["calibrate", "--max-evaluations", "10001"], "--max-evaluations"),
    ("calibrate --max-evaluations=3.5", ["calibrate", "--max-evaluations", "3.5"], "--max-evaluations"),
    ("calibrate --tolerance=0", ["calibrate", "--tolerance", "0"], "--tolerance"),
    ("calibrate --tolerance=2", ["calibrate", "--tolerance", "2"], "--tolerance"),
    ("calibrate --tolerance=nan", ["calibrate", "--tolerance", "nan"], "--tolerance"),
    ("calibrate --columns=garbage", ["calibrate", "--dyno", "d.csv", "--columns", "garbage"], "--columns"),
    ("calibrate --columns=Speed=knots", ["calibrate", "--dyno", "d.csv", "--columns", "Speed=knots"], "--columns"),
    ("calibrate --set=nope", ["calibrate", "--set", "nope"], "--set"),
    ("params --set=nope", ["params", "--set", "nope"], "--set"),
    ("terrain --seed=-1", ["terrain", "flat", "--seed", "-1"], "--seed"),
    ("terrain --seed=x", ["terrain", "flat", "--seed", "x"], "--seed"),
    ("terrain unknown preset", ["terrain", "nowhere"], "nowhere"),
    ("ride --terrain=nowhere", ["ride", "--terrain", "nowhere", "--no-log"], "--terrain"),
    ("ride --fork=nope", ["ride", "--fork", "nope", "--no-log"], "--fork"),
    ("replay --fps=0", ["replay", "r.mcap", "--video", "v.mp4", "--fps", "0"], "--fps"),
    ("replay --fps=1000000", ["replay", "r.mcap", "--video", "v.mp4", "--fps", "1000000"], "--fps"),
    ("replay --fps=nan", ["replay", "r.mcap", "--video", "v.mp4", "--fps", "nan"], "--fps"),
    ("replay --width-px=15", ["replay", "r.mcap", "--width-px", "15"], "--width-px"),
    ("replay --width-px=100000", ["replay", "r.mcap", "--width-px", "100000"], "--width-px"),
    ("replay --height-px=0", ["replay", "r.mcap", "--height-px", "0"], "--height-px"),
    ("replay --high-speed-split-mm-s=0", ["replay", "r.mcap", "--high-speed-split-mm-s", "0"],
     "--high-speed-split-mm-s"),
    ("replay --high-speed-split-mm-s=nan", ["replay", "r.mcap", "--high-speed-split-mm-s", "nan"],
     "--high-speed-split-mm-s"),
    ("replay --sensor-length-mm=-1", ["replay", "r.mcap", "--sensor-length-mm", "-1"], "--sensor-length-mm"),
    ("replay --sensor-resolution-bits=99", ["replay", "r.mcap", "--sensor-resolution-bits", "99"],
     "--sensor-resolution-bits"),
    ("replay --measured-stroke-mm=0", ["replay", "r.mcap", "--measured-stroke-mm", "0"], "--measured-stroke-mm"),
    ("replay without log", ["replay"], "log"),
    ("export sufni --sensor-length-mm=-1", ["export", "sufni", "r.mcap", "-o", "x.SST", "--sensor-length-mm", "-1"],
     "--sensor-length-mm"),
    ("export sufni --sensor-length-mm=nan", ["export", "sufni", "r.mcap", "-o", "x.SST", "--sensor-length-mm",
                                             "nan"], "--sensor-length-mm"),
    ("export sufni --start-unix-s=x", ["export", "sufni", "r.mcap", "-o", "x.SST", "--start-unix-s", "x"],
     "--start-unix-s"),
    ("export sufni without -o", ["export", "sufni", "r.mcap"], "--out"),
    ("export unknown format", ["export", "gpx", "r.mcap"], "gpx"),
    ("recover without -o", ["recover", "r.mcap"], "--out"),
    ("validate bicycle --speeds-m-s=a:b", ["validate", "bicycle", "--speeds-m-s", "a:b"], "--speeds-m-s"),
    ("validate bicycle --speeds-m-s=0:10:0", ["validate", "bicycle", "--speeds-m-s", "0:10:0"], "--speeds-m-s"),
    ("validate bicycle --hold=fork", ["validate", "bicycle", "--hold", "fork"], "--hold"),
    ("validate bicycle --push-impulse-n-s=inf", ["validate", "bicycle", "--push-impulse-n-s", "inf"],
     "--push-impulse-n-s"),
    ("validate bicycle --method=guess", ["validate", "bicycle", "--method", "guess"], "--method"),
    ("validate unknown target", ["validate", "tricycle"], "tricycle"),
]


@pytest.fixture
def work(tmp_path):
    write(tmp_path / "d.csv", "velocity_m_s,force_n\n-1.0,-450\n-0.3,-200\n0.2,150\n0.6,300\n1.2,500\n")
    write(tmp_path / "keep.txt", "an earlier result\n")
    return tmp_path


@pytest.mark.parametrize("name,argv,flag", FLAGS, ids=[f[0] for f in FLAGS])
def test_a_bad_flag_value_is_usage_exit_2(work, capfd, name, argv, flag):
    verb = argv[0]
    attempt(CLS, name, argv, capfd, work, Expect(2, (flag,), verb=verb))
    assert sorted(p.name for p in work.iterdir()) == ["d.csv", "keep.txt"]   # nothing made


# ---- configuration values in well-formed files ---------------------------------------------------

NAN, INF = float("nan"), float("inf")
PARAMS_VALUES = [
    ("bulk_modulus_pa", 1.0), ("bulk_modulus_pa", NAN), ("bulk_modulus_pa", INF), ("bulk_modulus_pa", "stiff"),
    ("bulk_modulus_pa", [1.0, 2.0]), ("bulk_modulus_pa", True), ("bulk_modulus_pa", {"a": 1}),
    ("bulk_modulus_pa", DELETE), ("gamma", 1.0), ("gamma", -INF), ("discharge_coefficient", 2.0),
    ("oil_density_kg_m3", 0.001), ("p_t0_pa", 1e12), ("piston_mass_kg", 0.0), ("piston_area_top_m2", -3.9e-4),
    ("v_t0_m3", 0.0), ("piston_stroke_m", 1e6), ("film_mass_kg", -1.0), ("laminar_dp_pa", NAN), ("name", 42),
    ("bleed_area_m2", -2e-8), ("stop_frequency_rad_s", 0.0), ("atmospheric_pressure_pa", "1 atm"),
    ("viscosity_pa_s", 0.03),
    ("cn.preload_n", -1.0), ("cn.open_area_table", [[0.0]]), ("cn.open_area_table", []),
    ("cn.open_area_table", [[0.0, 0.0], [0.0015, NAN]]), ("cn.open_area_table", [[0.0015, 9e-6], [0.0, 0.0]]),
    ("rn.stroke_m", 0.0), ("rn.mass_kg", INF), ("cn.colour", "red"), ("rn.spring_n_m", "soft"), ("cn", 3.0),
    ("cb.pressure_area_m2", DELETE),
]


def _shown(value) -> str:
    return "(removed)" if value is DELETE else repr(value)


@pytest.mark.parametrize("key,value", PARAMS_VALUES, ids=[f"{k}={_shown(v)}" for k, v in PARAMS_VALUES])
def test_a_params_value_out_of_its_rule_is_one_line(work, capfd, key, value):
    write(work / "p.toml", edited_toml(dump_params(PAPER if "." not in key else BIKE), key, value))
    if "." in key:  # the valve tables, through a ride's auto fork (checked before it starts)
        argv = ["ride", "--params", "p.toml", "--no-log", "--no-progress", "--duration-s", "0.2"]
    else:
        argv = ["paper", "--params", "p.toml", "--cycles", "0.1", "--out", "paper"]
    attempt(CLS, f"params {key} = {_shown(value)}", argv, capfd, work, Expect(1, ("p.toml", key)))
    assert not (work / "paper").exists()


PASSIVE_VALUES = [
    ("linear", "damping_n_s_m", -1200.0), ("linear", "damping_n_s_m", NAN), ("linear", "damping_n_s_m", "1200"),
    ("linear", "damping", 1200.0), ("linear", "damping_n_s_m", {"x": 1}), ("linear", "damping_n_s_m", [1200.0]),
    ("two-stage", "compression_knee_m_s", -0.1), ("lockout", "blowoff_force_n", 0.0), ("electronic", "threshold_m_s2", -1.0),
    ("electronic", "latency_s", INF), ("electronic", "sensor_cutoff_hz", 0.0),
]


@pytest.mark.parametrize("fork,key,value", PASSIVE_VALUES, ids=[f"{f}:{k}={v!r}" for f, k, v in PASSIVE_VALUES])
def test_a_passive_damper_value_is_one_line(work, capfd, fork, key, value):
    write(work / "passive.toml", edited_toml("", key, value))
    attempt(CLS, f"{fork} params {key} = {value!r}", ["ride", "--fork", fork, "--params", "passive.toml", "--no-log",
                                                     "--no-progress", "--duration-s", "0.2"],
            capfd, work, Expect(1, ("passive.toml", key)))


TERRAIN_VALUES = [
    ("length_m = -1.0", "length_m"), ("length_m = 0.0", "length_m"), ("length_m = nan", "length_m"),
    ("length_m = 1e7", "length_m"), ('length_m = "long"', "length_m"), ("length_m = 100000.0\ndx_m = 0.0001", "dx_m"),
    ("length_m = 60.0\ndx_m = 0.0", "dx_m"), ("length_m = 60.0\nrun_in_m = 50.0\nrun_out_m = 20.0", "length_m"),
    ("length_m = 60.0\nfeatures = 3", "features"), ("length_m = 60.0\nwidth_m = 2.0", "width_m"),
    ("length_m = 60.0\n[roughness]\niso_class = \"Z\"", "roughness.iso_class"),
    ("length_m = 60.0\n[roughness]\niso_class = \"A\"\nn_min_cycles_m = 1e-12", "roughness.n_min_cycles_m"),
    ("length_m = 60.0\n[[features]]\nkind = \"loop\"\nat_m = 20.0", "features[0].kind"),
    ("length_m = 60.0\n[[features]]\nkind = \"square_edge\"\nat_m = 500.0\nheight_m = 0.1\nlength_m = 1.0",
     "features[0].at_m"),
    ("length_m = 60.0\n[[features]]\nkind = \"square_edge\"\nat_m = 20.0\nheight_m = nan\nlength_m = 1.0",
     "features[0].height_m"),
    ("length_m = 60.0\n[[features]]\nkind = \"drop\"\nat_m = 20.0\nheight_m = -5.0", "features[0]"),
    ("length_m = 60.0\n[[features]]\nkind = \"square_edge\"\nat_m = 20.0\nheight_m = 0.1\nlength_m = 1.0\n"
     "[[features]]\nkind = \"square_edge\"\nat_m = 15.0\nheight_m = 0.1\nlength_m = 1.0", "features[1].at_m"),
    ("length_m = 60.0\n[[features]]\nkind = \"rock_garden\"\nat_m = 20.0\nlength_m = 1e6\niso_class = \"E\"",
     "features[0]"),
]


@pytest.mark.parametrize("body,key", TERRAIN_VALUES, ids=[b.replace("\n", ";")[:60] for b, _ in TERRAIN_VALUES])
def test_a_terrain_value_is_one_line(work, capfd, body, key):
    write(work / "course.toml", f'name = "course"\n{body}\n')
    attempt(CLS, f"terrain {body!r}", ["terrain", "course.toml"], capfd, work, Expect(1, ("course.toml", key)))


SWEEP_VALUES = [
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[parameters]\n"damper.damping_n_s_m" = { min = 100.0, max = 900.0, n = 0 }',
     "n"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[parameters]\n"damper.damping_n_s_m" = { min = 900.0, max = 100.0, n = 3 }',
     "min"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[parameters]\n"damper.colour" = { values = [1.0] }', "damper.colour"),
    ('[sweep]\nname = "s"\nevaluator = "wind-tunnel"', "evaluator"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\nsampler = "guess"', "sampler"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[parameters]\n"damper.damping_n_s_m" = { values = [] }',
     "damper.damping_n_s_m"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[[objectives]]\nmetric = "happiness"\nsense = "max"', "happiness"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[[objectives]]\nmetric = "peak_force_n"\nsense = "up"', "sense"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\ncolour = "red"', "colour"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\n[base]\n"dyno.frequency_hz" = -4.0', "frequency_hz"),
    ('[sweep]\nname = "s"\nevaluator = "dyno"\nsampler = "lhs"\nsamples = 100000000', "samples"),
    ('[sweep]\nname = "s"\nevaluator = "ride"\n[base]\n"ride.speed_m_s" = 1e6', "speed_m_s"),
]


@pytest.mark.parametrize("body,needle", SWEEP_VALUES, ids=[f"sweep-{i}" for i in range(len(SWEEP_VALUES))])
def test_a_sweep_spec_value_is_one_line(work, capfd, body, needle):
    write(work / "spec.toml", body + "\n")
    attempt(CLS, f"sweep {body!r}", ["sweep", "spec.toml", "--dry-run", "--out", "out"], capfd, work,
            Expect(1, ("spec.toml", needle)))
    assert not (work / "out").exists()


SCENARIO_VALUES = [
    ("rider.speed_m_s", -4.0), ("rider.posture", "lying"), ("rider.power_w", NAN), ("window.x_m", [95.0, 30.0]),
    ("window.duration_s", 1e9), ("colour", "red"), ("course.length_m", -110.0), ("course", DELETE),
    ("window.settle_s", 100.0), ("events", "a lot"),
]


@pytest.mark.parametrize("key,value", SCENARIO_VALUES, ids=[f"{k}={_shown(v)}" for k, v in SCENARIO_VALUES])
def test_a_scenario_value_is_one_line(work, capfd, key, value):
    from forksim import resources

    text = resources.preset_path("scenarios", "climb-seated").read_text()
    write(work / "scen.toml", edited_toml(text, key, value))
    attempt(CLS, f"scenario {key} = {_shown(value)}", ["compare", "--scenario", "scen.toml", "--damper", "linear",
                                                       "--seeds", "1", "--no-dyno", "--out", "cmp"],
            capfd, work, Expect(1, ("scen.toml", key.split(".")[-1])))
    assert not (work / "cmp").exists() or not any((work / "cmp").iterdir())
