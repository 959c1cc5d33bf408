"""The tuning machinery (forksim.sweep.tuning): its problems, its objective, and a small real tuning."""

import json
import math

import pytest

from forksim.compare.dampers import DAMPERS, tuned_name
from forksim.errors import ParameterError
from forksim.sweep import config as C
from forksim.sweep import tuning as T
from forksim.sweep.evaluate import validate


def test_every_damper_with_something_to_tune_has_a_problem():
    # rigid has nothing to tune; auto-noqr is the ablation of the as-shipped valves
    assert set(T.problems()) == set(DAMPERS) - {"rigid", "auto-noqr"}


@pytest.mark.parametrize("damper", sorted(T.problems()))
def test_bounds_hold_the_as_shipped_value_and_every_corner_builds(damper):
    problem = T.problems()[damper]
    shipped = C.build("ride", [{"damper.spec": damper}])
    for p in problem.parameters:
        assert p.lo < C.get_path(shipped, p.path) < p.hi, p.path
        assert p.why
        for u in (0.0, 0.37, 1.0):
            assert p.to_unit(p.from_unit(u)) == pytest.approx(u, abs=1e-12)
    # every corner of the box is a damper its model accepts (two-stage: digressive everywhere)
    n = len(problem.parameters)
    for corner in range(2 ** n):
        layer = {p.path: (p.hi if corner >> i & 1 else p.lo) for i, p in enumerate(problem.parameters)}
        validate("ride", C.build("ride", [{"damper.spec": damper}, layer]))


def test_the_electronic_lockout_tunes_its_riders_settings_and_its_open_circuit_as_the_two_stage():
    """The rider's sensitivity and open time, and the maker's open circuit: the two-stage curve, so
    the same compression parameters and bounds, on the circuit the built damper opens into."""
    import tomllib

    from forksim.fork.registry import make_damper
    from forksim.sweep.evaluate import params_toml

    problem = T.problems()["electronic"]
    paths = [p.path for p in problem.parameters]
    assert paths[:2] == ["damper.threshold_m_s2", "damper.open_hold_s"]
    two_stage = T.problems()["two-stage"].parameters
    assert [(p.path, p.lo, p.hi, p.log) for p in problem.parameters[2:]] == [
        (p.path.replace("damper.", "damper.open."), p.lo, p.hi, p.log) for p in two_stage]
    # a value set at a path is what the damper's open circuit rides with
    layer = {p.path: p.from_unit(0.25) for p in problem.parameters}
    cfg = C.build("ride", [{"damper.spec": "electronic"}, layer])
    d = make_damper("electronic", tomllib.loads(params_toml(cfg["damper"])))     # as a tuned set's TOML
    assert d.params.open.compression_knee_m_s == pytest.approx(layer["damper.open.compression_knee_m_s"])
    assert d.params.open_hold_s == pytest.approx(layer["damper.open_hold_s"])
    assert d.params.locked == make_damper("electronic").params.locked     # the locked circuit stays as shipped


def test_the_objective_is_zero_pedal_cost_and_one_comfort_for_the_rigid_fork():
    rigid = {f"{T.PEDAL_METRIC}@climb": 40.0, f"{T.COMFORT_METRIC}@edge": 4.0, f"{T.COMFORT_METRIC}@drop": 5.0}
    assert T.objective_terms(rigid, rigid)["objective"] == pytest.approx(1.0)
    # 1 % more pedalling cost and half the vibration on both hits
    design = {f"{T.PEDAL_METRIC}@climb": 40.4, f"{T.COMFORT_METRIC}@edge": 2.0, f"{T.COMFORT_METRIC}@drop": 2.5}
    terms = T.objective_terms(design, rigid)
    assert terms["pedal_pct_over_rigid"] == pytest.approx(1.0)
    assert terms["objective"] == pytest.approx(T.PEDAL_WEIGHT_PER_PCT * 1.0 + 0.5)
    assert T.objective_terms({**design, f"{T.COMFORT_METRIC}@drop": None}, rigid) is None
    # a smaller problem: only the terms of the scenarios it rides
    assert T.objective_terms(design, rigid, ["edge"])["objective"] == pytest.approx(0.5)


def test_a_search_larger_than_the_bound_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="more than 400 evaluations"):
        T.tune(T.problems()["linear"], tmp_path, stages=5, samples=100)


@pytest.mark.slow
def test_a_small_real_tuning_lowers_the_objective_and_exports_a_set_a_ride_reads(tmp_path):
    from forksim.fork.registry import make_damper

    problem = T.problems()["linear"]
    kw = dict(stages=2, samples=3, seeds=(1000,), scenarios=(("edge", "edge-10cm-6ms"),), progress=False)
    res = T.tune(problem, tmp_path / "tuning", **kw)
    assert res.improved
    assert res.best.terms["objective"] < res.as_shipped.terms["objective"]
    c = res.best.params["damper.damping_n_s_m"]
    assert problem.parameters[0].lo <= c <= problem.parameters[0].hi
    # the later round searched a box half as wide, around the first round's best
    b1, b2 = (res.stages[i]["box"]["damper.damping_n_s_m"] for i in (0, 1))
    p = problem.parameters[0]
    assert p.to_unit(b2[1]) - p.to_unit(b2[0]) == pytest.approx(0.5 * (p.to_unit(b1[1]) - p.to_unit(b1[0])))
    assert res.evaluations == 2 * 3 + 1 and res.rides == 2 * 3 + 2   # the as-shipped and rigid references
    # cached: a rerun rides nothing and finds the same set
    again = T.tune(problem, tmp_path / "tuning", **kw)
    assert again.rides == 0 and again.best.params == res.best.params
    toml, record = T.write_tuned(res, tmp_path / "tuned", command="pytest")
    assert toml.name == f"{tuned_name('linear')}.toml"
    assert make_damper("linear", str(toml)).params.damping_n_s_m == c
    rec = json.loads(record.read_text())
    assert rec["seeds"] == [1000] and rec["evaluations"] == 7 and rec["command"] == "pytest"
    assert rec["best"]["objective"] == res.best.terms["objective"]
    assert rec["parameters"][0]["tuned"] == c and rec["parameters"][0]["as_shipped"] == 937.0
    assert math.isfinite(rec["as_shipped"]["objective"])
