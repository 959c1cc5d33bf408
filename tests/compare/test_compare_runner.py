"""The suite runner on forksim.parallel: serial equals processes, order and failures are kept, dyno rides along."""

import dataclasses

import numpy as np
import pytest

from forksim.compare import dampers as D
from forksim.compare import suite as compare
from forksim.compare.metrics import Window, ride_metrics
from forksim.compare.scenarios import scenarios
from forksim.compare.signals import Signals
from forksim.errors import ParameterError, SimulationDiverged
from forksim.fork import registry


def _analytic_ride(scenario, damper, seed):
    """A stand-in ride for the runner's plumbing: analytic signals that depend on damper and seed."""
    rng = np.random.default_rng(seed)
    c = {"linear": 1000.0, "two-stage": 600.0}[damper]
    if seed == 99:
        raise SimulationDiverged(1.25, "test divergence")
    t = np.arange(0, 4.0, 1e-3)
    x = 0.03 + 0.01 * np.sin(2 * np.pi * 2 * t) * (1 + 0.05 * rng.normal())
    v = np.gradient(x, t)
    sig = Signals(t, 4.0 * t, x, v, c * v, c * v + 9000 * x, 400 + 10 * np.sin(9 * t),
                  9.81 + np.sin(20 * t), 9.81 + np.sin(30 * t), 0.12)
    values, audits = ride_metrics(Window(sig, pedalling=False))
    return compare.RunRecord(scenario.name, damper, seed, values, audits=[a.to_dict() for a in audits])


def wrapped_ride(scenario, damper, seed):
    try:
        return _analytic_ride(scenario, damper, seed)
    except SimulationDiverged as e:
        return compare.RunRecord(scenario.name, damper, seed, {}, error=str(e))


def _scen():
    base = scenarios()
    return [dataclasses.replace(base[3]), dataclasses.replace(base[7])]


def test_process_suite_equals_serial_and_keeps_order():
    scen = _scen()
    kw = dict(dyno=False, progress=False, ride=wrapped_ride)
    one = compare.run_suite(scen, ["linear", "two-stage"], [0, 1, 2], workers=1, **kw)
    two = compare.run_suite(scen, ["linear", "two-stage"], [0, 1, 2], workers=2, **kw)
    assert one.meta["executor"] == "serial" and two.meta["executor"] == "processes"
    assert [(r.scenario, r.damper, r.seed) for r in one.runs] == [(r.scenario, r.damper, r.seed) for r in two.runs]
    assert all(a.same_result(b) for a, b in zip(one.runs, two.runs))
    assert one.runs[0].scenario == scen[0].name and one.runs[0].seed == 0
    assert one.stats[scen[0].name]["linear"]["peak_fork_force_n"].n == 3
    assert two.meta["workers"] == 2


def test_a_failed_ride_is_recorded_not_fatal_and_dyno_curves_come_back():
    suite = compare.run_suite(_scen()[:1], ["linear", "two-stage"], [0, 99], workers=2, progress=False,
                              ride=wrapped_ride)
    failed = [r for r in suite.runs if r.error]
    assert len(failed) == 2 and "test divergence" in failed[0].error
    assert suite.stats[_scen()[0].name]["linear"]["peak_fork_force_n"].n == 1
    assert [c.name for c in suite.dyno] == ["linear", "two-stage"]
    assert suite.dyno[0].points[0].compression_force_n > 0


def test_bad_suite_arguments_are_refused():
    with pytest.raises(ParameterError, match=r"workers must be in 1\.\."):
        compare.run_suite(_scen(), ["linear"], [0], workers=0)
    with pytest.raises(ParameterError, match="at least one"):
        compare.run_suite(_scen(), [], [0])


def test_a_sensing_damper_the_ride_never_sensed_is_refused():
    tel = {"/damper": {compare.SENSOR_SAMPLES_FIELD: np.zeros(50)}}
    with pytest.raises(ParameterError, match="never called its sense"):
        compare._check_sensed(tel, "electronic")
    compare._check_sensed({"/damper": {compare.SENSOR_SAMPLES_FIELD: np.arange(50.0)}}, "electronic")
    compare._check_sensed({"/damper": {}}, "linear")


def test_the_comparison_rides_every_registry_damper_and_judges_both_delay_readings():
    assert set(registry.DAMPER_NAMES) <= set(D.DAMPERS)
    assert D.DAMPERS == ("rigid", "linear", "two-stage", "lockout", "electronic", "auto", "auto-onset", "auto-noqr")
    assert D.SUBJECTS == ("auto", "auto-onset")
    assert D.opponents("auto", D.DAMPERS) == ["rigid", "linear", "two-stage", "lockout", "electronic", "auto-noqr"]
