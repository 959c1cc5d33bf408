"""Tuned against tuned: who judges whom, the shipped tuned sets, and that each beats its as-shipped damper
on seeds the tuning never rode."""

import json

import numpy as np
import pytest

from forksim.cli import main as cli
from forksim.compare import dampers as D
from forksim.compare.tuned import shipped_names, shipped_params, shipped_record
from forksim.errors import ParameterError
from forksim.sweep import tuning as T

#: Held-out seeds of the check below: the comparison's first two (never a tuning seed).
HELD_OUT = (0, 1)


def test_tuned_subjects_meet_tuned_opponents_and_the_rigid_fork():
    dampers = list(D.DAMPERS) + [D.tuned_name(d) for d in T.problems()]
    assert D.opponents("auto-tuned", dampers) == ["rigid", "linear-tuned", "two-stage-tuned", "lockout-tuned",
                                                  "electronic-tuned"]
    assert D.opponents("auto", dampers) == ["rigid", "linear", "two-stage", "lockout", "electronic", "auto-noqr"]
    assert D.base_damper("auto-onset-tuned") == "auto-onset" and D.base_damper("linear") == "linear"
    assert D.electronic("auto-tuned") == "electronic-tuned" and D.ablation("auto-tuned") is None
    assert D.colour("linear-tuned", 0) != D.colour("linear", 0)


def test_a_tuned_name_without_its_params_is_refused():
    from forksim.compare.scenarios import scenario
    from forksim.compare.suite import ride_config, ride_scenario

    with pytest.raises(ParameterError, match="linear-tuned.*tuned params"):
        ride_config(scenario("edge-5cm-6ms"), "linear-tuned", 0)
    assert "tuned params" in ride_scenario(scenario("edge-5cm-6ms"), "linear-tuned", 0).error


def test_tuned_verdicts_may_not_ride_the_tuning_seeds(capsys):
    rc = cli.main(["compare", "--tuned", "--first-seed", str(T.TUNING_SEEDS[0]), "--out", "/nonexistent-never"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--first-seed" in err[0] and "tuning" in err[0]


def test_an_unknown_tuned_set_is_a_usage_error_before_any_ride(capsys):
    for name, says in (("rigid-tuned", "no shipped tuned set"), ("pogo-tuned", "unknown damper 'pogo-tuned'"), ("auto-tunedd", "a shipped tuned set (auto-onset-tuned, auto-tuned")):
        rc = cli.main(["compare", "--damper", name, "--scenario", "edge-5cm-6ms", "--out", "/nonexistent-never"])
        assert rc == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--damper" in err[0] and says in err[0], err


def test_every_tunable_damper_ships_a_tuned_set_with_its_record():
    assert set(shipped_names()) == {D.tuned_name(d) for d in T.problems()}
    for name in shipped_names():
        rec = shipped_record(name)
        params = shipped_params(name)
        assert rec["name"] == name and rec["damper"] == D.base_damper(name)
        assert set(rec["seeds"]) == set(T.TUNING_SEEDS) and not set(rec["seeds"]) & set(range(100))
        assert rec["command"].startswith("forksim compare") and "--tuned" in rec["command"]
        assert rec["best"]["objective"] <= rec["as_shipped"]["objective"]
        assert rec["evaluations"] >= T.STAGES * T.samples_per_stage(len(rec["parameters"]))
        # the TOML holds what the record says the tuning found
        for p in rec["parameters"]:
            node = {"damper": params}
            path = p["path"].split(".")
            if D.base_damper(name) == "electronic":     # a flat table: circuits prefixed (from_flat)
                path = ["damper", "_".join(path[1:])]
            for k in path:
                node = node[int(k)] if isinstance(node, list) else node[k]
            assert node == pytest.approx(p["tuned"], rel=1e-12), (name, p["path"])
            assert p["min"] <= p["tuned"] <= p["max"]


def _objective(runs, damper, rigid):
    """The tuning's objective and constraint values from compare rides on the held-out seeds."""
    def mean(scenario, key, d=damper):
        return float(np.mean([runs[(scenario, d, k)].metrics[key] for k in HELD_OUT]))

    sc = dict(T.SCENARIOS)
    values = {f"{T.PEDAL_METRIC}@{T.CLIMB}": mean(sc[T.CLIMB], T.PEDAL_METRIC)}
    values |= {f"{T.COMFORT_METRIC}@{h}": mean(sc[h], T.COMFORT_METRIC) for h in T.HITS}
    ref = {k: (mean(sc[k.split("@")[1]], k.split("@")[0], rigid)) for k in values}
    cons = {f"bottom_outs@{h}": mean(sc[h], "bottom_outs") for h in T.HITS}
    cons |= {f"peak_fork_force_n@{h}": mean(sc[h], "peak_fork_force_n") for h in T.HITS}
    cons |= {f"travel_used_pct@{n}": mean(s, "travel_used_pct") for n, s in T.SCENARIOS}
    rigid_peaks = {f"peak_fork_force_n@{h}": mean(sc[h], "peak_fork_force_n", rigid) for h in T.HITS}
    return T.objective_terms(values, ref)["objective"], cons, rigid_peaks


@pytest.mark.slow
def test_each_shipped_tuned_set_beats_its_as_shipped_damper_on_held_out_seeds():
    """Every improved set lowers the objective on seeds its tuning never rode, within the tuning's
    constraints; a set whose tuning found nothing better is its damper as shipped."""
    from forksim.compare.scenarios import scenario
    from forksim.compare.suite import run_suite

    names = [s for _, s in T.SCENARIOS]
    tuned = sorted(shipped_names())
    dampers = ["rigid"] + [D.base_damper(t) for t in tuned] + tuned
    suite = run_suite([scenario(n) for n in names], dampers, HELD_OUT, workers=2, dyno=False, progress=False,
                      params={t: shipped_params(t) for t in tuned})
    assert [r.error for r in suite.runs] == [None] * len(suite.runs)
    runs = {(r.scenario, r.damper, r.seed): r for r in suite.runs}
    report = {}
    for t in tuned:
        j_tuned, c_tuned, rigid_peaks = _objective(runs, t, "rigid")
        j_shipped, c_shipped, _ = _objective(runs, D.base_damper(t), "rigid")
        report[t] = (j_shipped, j_tuned)
        if shipped_record(t)["improved"]:
            assert j_tuned < j_shipped, (t, j_shipped, j_tuned)
        else:   # the tuning found nothing better and kept the as-shipped set: the same rides
            assert j_tuned == j_shipped, (t, j_shipped, j_tuned)
        for key, v in c_tuned.items():       # the tuning's constraints (forksim.sweep.tuning.spec_data)
            if key.startswith("travel_used_pct"):
                assert v <= 100.0, (t, key, v)
            elif key.startswith("bottom_outs"):
                assert v <= c_shipped[key], (t, key, v, c_shipped[key])
            else:
                assert v <= rigid_peaks[key], (t, key, v, rigid_peaks[key])
    print(json.dumps(report, indent=1))


def test_a_comparison_of_shipped_tuned_sets_end_to_end(tmp_path, capsys):
    out = tmp_path / "rep"
    rc = cli.main(["compare", "--scenario", "edge-5cm-6ms", "--damper", "rigid", "--damper", "linear-tuned",
                   "--damper", "auto-tuned", "--damper", "auto", "--seeds", "1", "--workers", "1", "--no-dyno",
                   "--out", str(out), "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert [r["error"] for r in data["runs"]] == [None] * 4
    assert {(v["subject"], v["opponent"]) for v in data["verdicts"]} == {
        ("auto-tuned", "rigid"), ("auto-tuned", "linear-tuned"), ("auto", "rigid")}
    assert [t["name"] for t in data["meta"]["tuning"]] == ["linear-tuned", "auto-tuned"]
    md = (out / "report.md").read_text()
    assert "The tuned sets" in md and "auto-tuned vs linear-tuned" in md
    # the tuned set rode with its own parameters, not the as-shipped ones
    by = {r["damper"]: r["metrics"] for r in data["runs"]}
    assert by["auto-tuned"]["peak_fork_force_n"] != by["auto"]["peak_fork_force_n"]


def test_the_qr_ablation_is_auto_s_alone():
    # auto-noqr is the `auto` valve set with its QR valves shut: against auto-onset (refitted valves)
    # the difference is the calibration's as well, so no sentence credits auto-onset's QR valves
    assert D.ablation("auto") == "auto-noqr"
    assert D.ablation("auto-onset") is None
