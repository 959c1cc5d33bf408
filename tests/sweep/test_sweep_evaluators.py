"""The case evaluators against physics: the dyno against the linear damper's pi c w X^2, the ride against edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forksim.sweep import parse
from forksim.sweep import run_sweep


def test_dyno_linear_damper_dissipates_pi_c_omega_x2(tmp_path):
    spec = parse({"sweep": {"name": "lin", "evaluator": "dyno"}, "base": {"damper.spec": "linear"},
                  "parameters": {"damper.damping_n_s_m": {"values": [300.0, 1200.0]},
                                 "dyno.amplitude_m": {"values": [0.005, 0.02]},
                                 "dyno.frequency_hz": {"values": [1.5, 6.0]}}})
    res = run_sweep(spec, tmp_path, progress=False, plots=False)
    assert len(res.cases) == 8
    for c in res.cases:
        m = res.results[c.hash]["metrics"]
        cc, x, f = c.params["damper.damping_n_s_m"], c.params["dyno.amplitude_m"], c.params["dyno.frequency_hz"]
        w = 2 * math.pi * f
        assert m["energy_per_cycle_j"] == pytest.approx(math.pi * cc * w * x * x, rel=1e-9)
        assert m["peak_force_n"] == pytest.approx(cc * w * x, rel=1e-3)   # sampled peak of c X w cos


def test_dyno_auto_damper_dissipates_and_spool_preload_stiffens_it(tmp_path):
    # A stiffer spool preload holds the valve shut to a higher pressure: more compression force at
    # the same stroke, so more energy per cycle (the lockout the paper designs for).
    spec = parse({"sweep": {"name": "auto", "evaluator": "dyno"},
                  "base": {"dyno.amplitude_m": 0.01, "dyno.frequency_hz": 3.0, "dyno.cycles": 2,
                           "dyno.steps_per_cycle": 200},
                  "parameters": {"damper.cn.preload_n": {"values": [2.0, 8.0]}}})
    res = run_sweep(spec, tmp_path, progress=False, plots=False)
    e = [res.results[c.hash]["metrics"]["energy_per_cycle_j"] for c in res.cases]
    fc = [res.results[c.hash]["metrics"]["peak_compression_force_n"] for c in res.cases]
    assert res.summary["failed_cases"] == 0
    assert e[0] > 0 and e[1] > 0
    assert fc[1] > fc[0]


EDGE_COURSE = {"name": "one-edge", "length_m": 30.0, "run_in_m": 5.0, "run_out_m": 5.0,
               "features": [{"kind": "square_edge", "at_m": 12.0, "height_m": 0.05, "length_m": 1.0}]}


def test_ride_peak_force_grows_with_edge_height(tmp_path):
    spec = parse({
        "sweep": {"name": "edge"},
        "base": {"damper.spec": "linear", "ride.duration_s": 3.0, "ride.settle_s": 1.0,
                 "rider.power_w": 0.0, "rider.cadence_rpm": 0.0},
        "parameters": {"terrain.square_edge_height_m": {"values": [0.01, 0.04, 0.08]}},
        "scenarios": [{"name": "edge", "terrain": EDGE_COURSE}],
    })
    res = run_sweep(spec, tmp_path, progress=False, plots=True)
    assert res.summary["failed_cases"] == 0, res.summary["errors"]
    heights = [c.config["terrain"]["features"][0]["height_m"] for c in res.cases]
    assert heights == [0.01, 0.04, 0.08]   # the alias reached the course
    peak = [res.results[c.hash]["metrics"]["peak_fork_force_n"] for c in res.cases]
    travel = [res.results[c.hash]["metrics"]["travel_used_pct"] for c in res.cases]
    assert np.all(np.diff(peak) > 0) and np.all(np.diff(travel) > 0)
    png = (tmp_path / "metrics_edge.png").read_bytes()
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")   # the IHDR chunk
    assert height <= 3 * width   # one parameter: its metrics wrap into rows (a strip 9x as tall before)
    # coasting: no pedalling loss, so no design has all three default objectives and none is on the front
    assert all(res.results[c.hash]["metrics"]["pedal_loss_pct"] is None for c in res.cases)
    assert res.summary["pareto"] == []


@pytest.mark.parametrize("damper", ["linear", "auto"])
def test_sweep_case_equals_the_compare_suite_ride(tmp_path, damper):
    """A sweep case on a compare scenario with default parameters is exactly compare's ride."""
    from forksim.compare.scenarios import scenarios
    from forksim.compare.suite import ride_scenario

    scen = {s.name: s for s in scenarios()}["edge-10cm-6ms"]
    spec = parse({"sweep": {"name": "eq", "seeds": [0]}, "base": {"damper.spec": damper},
                  "scenarios": [{"name": "edge", "suite": "edge-10cm-6ms"}]})
    res = run_sweep(spec, tmp_path, progress=False, plots=False)
    ours = res.results[res.cases[0].hash]
    assert ours["error"] is None, ours["error"]
    theirs = ride_scenario(scen, damper, 0)
    assert theirs.error is None, theirs.error
    for key, value in theirs.metrics.items():
        assert ours["metrics"][key] == value, key


def test_metric_plot_grid_wraps_one_parameter_only():
    from forksim.sweep.plots import WRAP_COLUMNS, panel_grid

    assert panel_grid(29, 1) == (8, WRAP_COLUMNS)   # 29 metrics of one parameter: 8 rows of 4
    assert panel_grid(3, 1) == (1, 3)
    assert panel_grid(29, 2) == (29, 2)             # two parameters: a row per metric, as before
