"""Pareto front and constraints on known inputs."""

from __future__ import annotations

import numpy as np
import pytest

from forksim.sweep import parse
from forksim.sweep import run_sweep
from forksim.sweep.results import non_dominated


def test_non_dominated_on_a_known_set():
    obj = np.array([[1.0, 5.0],    # front
                    [2.0, 2.0],    # front
                    [5.0, 1.0],    # front
                    [3.0, 3.0],    # dominated by [2, 2]
                    [2.0, 2.0],    # a tie with row 1: neither dominates
                    [np.nan, 0.0],  # undefined: never on the front
                    [6.0, 6.0]])   # dominated
    assert non_dominated(obj).tolist() == [True, True, True, False, True, False, False]


def test_constraints_against_a_bound_and_a_reference(tmp_path):
    # Linear dampers on the dyno: energy per cycle = pi c w X^2 grows with c; peak force = c w X.
    spec = parse({
        "sweep": {"name": "cons", "evaluator": "dyno"},
        "base": {"damper.spec": "linear", "dyno.cycles": 2, "dyno.steps_per_cycle": 64},
        "parameters": {"damper.damping_n_s_m": {"values": [200.0, 400.0, 800.0, 1600.0]}},
        "references": [{"name": "ref", "damper.spec": "linear", "damper.damping_n_s_m": 1000.0}],
        "objectives": [{"metric": "energy_per_cycle_j", "sense": "max"}, {"metric": "peak_force_n"}],
        "constraints": [{"metric": "peak_force_n", "max_reference": "ref"},
                        {"metric": "energy_per_cycle_j", "min": 3.0}],
    })
    res = run_sweep(spec, tmp_path, progress=False, plots=True)
    col = {h: i for i, h in enumerate(res.design_header)}
    feas = {r[0]: r[col["feasible"]] for r in res.design_rows}
    # pi * 200 N s/m * 8 pi /s * (0.0125 m)^2 = 2.47 J < 3 J; 1600 N s/m exceeds the 1000 N s/m reference's force
    assert feas == {"p0": False, "p1": True, "p2": True, "p3": False, "ref:ref": True}
    # more energy costs more force: every design trades one for the other, all on the front
    assert all(r[col["pareto"]] for r in res.design_rows if r[2] is None)
    assert [d["design"] for d in res.summary["feasible"]] == ["p1", "p2"]
    assert (tmp_path / "pareto.png").stat().st_size > 1000


def test_a_design_that_cannot_be_set_up_is_reported_and_never_feasible(tmp_path):
    # 40 % sag for a 50 kg rider: the auto damper's gas force alone carries the fork load, so the
    # air spring would need a negative charge; the ride refuses it (a ForksimError), cached as such.
    spec = parse({"sweep": {"name": "f"},
                  "base": {"spring.sag_fraction": 0.40, "ride.duration_s": 1.5, "ride.settle_s": 0.5},
                  "parameters": {"rider.mass_kg": {"values": [50.0, 90.0]}}})
    res = run_sweep(spec, tmp_path, progress=False, plots=False)
    col = {h: i for i, h in enumerate(res.design_header)}
    light, heavy = res.design_rows
    assert light[col["failed_cases"]] == 1 and not light[col["feasible"]] and not light[col["pareto"]]
    assert heavy[col["failed_cases"]] == 0 and heavy[col["feasible"]]
    assert len(res.summary["errors"]) == 1
    # the ride's own line, in the sweep's paths: the sag that failed and the ones that work
    error = res.summary["errors"][0]
    assert error.startswith("SetupError: equal setup: the auto fork (air spring) cannot be set up at "
                            "spring.sag_fraction 0.4 with spring.travel_m 0.12 and a 50 kg rider (rider.mass_kg)")
    assert "spring.sag_fraction 0.05 to " in error and "rider_mass_kg" not in error
    again = run_sweep(spec, tmp_path, progress=False, plots=False)
    assert again.summary["computed"] == 0 and again.rows == res.rows   # the failure was cached too


def test_parquet_holds_the_csv_table_when_pyarrow_is_there(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    from forksim.sweep.results import read_csv

    spec = parse({"sweep": {"name": "pq", "evaluator": "dyno"}, "base": {"damper.spec": "linear"},
                  "parameters": {"damper.damping_n_s_m": {"values": [100.0, 250.5]}}})
    run_sweep(spec, tmp_path, progress=False, plots=False)
    table = pq.read_table(tmp_path / "cases.parquet").to_pylist()
    rows = read_csv(tmp_path / "cases.csv")
    assert len(table) == len(rows) == 2
    for t, r in zip(table, rows):
        assert t["hash"] == r["hash"]
        assert repr(t["energy_per_cycle_j"]) == r["energy_per_cycle_j"]


def test_with_one_objective_the_front_is_the_best_design(tmp_path, capsys):
    # Linear dampers on the dyno: peak force = c w X grows with c, so the least damping is the best
    # (least force) design, and the only one on the front; the CLI names it as the best, not "none".
    from forksim.cli.main import main as cli

    (tmp_path / "one.toml").write_text(
        '[sweep]\nname = "one"\nevaluator = "dyno"\n'
        '[base]\n"damper.spec" = "linear"\n"dyno.cycles" = 2\n"dyno.steps_per_cycle" = 64\n'
        '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 200.0, 800.0] }\n'
        '[[objectives]]\nmetric = "peak_force_n"\n')
    assert cli(["sweep", str(tmp_path / "one.toml"), "--out", str(tmp_path / "out"), "--no-plots",
                "--no-progress"]) == 0
    out = capsys.readouterr().out
    best = [line for line in out.splitlines() if line.startswith("best design(s) on ")]
    assert len(best) == 1 and best[0].endswith(": p1"), out
    assert "Pareto designs" not in out
    import csv

    rows = list(csv.DictReader((tmp_path / "out" / "designs.csv").open()))
    forces = {r["design"]: float(r[next(k for k in r if "peak_force_n" in k)]) for r in rows}
    assert min(forces, key=forces.get) == "p1"
    assert {r["design"]: r["pareto"] for r in rows} == {"p0": "false", "p1": "true", "p2": "false"}


def test_with_one_objective_ties_for_best_are_all_on_the_front():
    assert non_dominated(np.array([[3.0], [1.0], [1.0], [np.nan], [2.0]])).tolist() == [False, True, True, False, False]
