"""The convergence rule and its table (forksim.compare.convergence), and the report's link to it."""

import json

import pytest

from forksim.compare import convergence as C
from forksim.compare.metrics import metric
from forksim.compare.suite import RunRecord


def test_the_rule_relative_floor_counts_and_absence():
    assert C.check("s", "d", "m", "N", "auto", [1000.0, 1020.0, 1029.0]).ok          # 2.8 % of 1029
    assert not C.check("s", "d", "m", "N", "auto", [1000.0, 1020.0, 1040.0]).ok      # 3.8 %
    assert C.check("s", "d", "m", "N", "auto", [5.0, 12.0, 14.0]).ok                 # near zero: 10 N floor
    assert not C.check("s", "d", "m", "N", "auto", [5.0, 12.0, 16.0]).ok
    assert C.check("s", "d", "m", "", ".0f", [2.0, 2.0, 2.0]).ok                      # a count: equal ...
    assert not C.check("s", "d", "m", "", ".0f", [2.0, 2.0, 3.0]).ok                  # ... or it fails
    assert C.check("s", "d", "m", "N", "auto", [None, None, None]).ok                 # absent at every step
    assert not C.check("s", "d", "m", "N", "auto", [None, 1.0, 1.0]).ok               # absent at one only


def test_the_observed_order_tells_a_step_error_from_a_jump():
    assert C.check("s", "d", "m", "N", "auto", [180.0, 194.0, 201.0]).observed_order == pytest.approx(1.0)
    assert C.check("s", "d", "m", "N", "auto", [87.0, 84.0, 85.0]).observed_order is None


def _rec(dt_value, error=None):
    return RunRecord("edge", "linear", 0, {"peak_fork_force_n": dt_value, "bottom_outs": 1.0}, error=error)


def test_checks_over_rides_at_three_steps_and_the_files(tmp_path):
    ms = [metric("peak_fork_force_n"), metric("bottom_outs")]
    records = {1e-3: [_rec(1000.0)], 5e-4: [_rec(1020.0)], 2.5e-4: [_rec(1060.0)]}
    cs = C.checks(records, ms)
    assert [(c.metric, c.ok) for c in cs] == [("peak_fork_force_n", False), ("bottom_outs", True)]
    failed_ride = C.checks({1e-3: [_rec(1000.0)], 5e-4: [_rec(0.0, error="diverged")], 2.5e-4: [_rec(1000.0)]}, ms)
    assert not any(c.ok for c in failed_ride)
    paths = C.write_table(cs, tmp_path, {"seed": 0})
    md = (tmp_path / "convergence.md").read_text()
    assert "**1 of 2 pass.**" in md and md.index("**NO**") < md.index("| yes |")      # failures first
    data = json.loads((tmp_path / "convergence.json").read_text())
    assert data["summary"]["failed"] == 1 and data["checks"][0]["values"] == [1000.0, 1020.0, 1060.0]
    assert C.read_summary(tmp_path)["checked"] == 2 and paths["json"].endswith("convergence.json")
    assert C.read_summary(tmp_path / "nowhere") is None


def _tiny_suite():
    from forksim.compare.suite import SuiteResult

    runs = [RunRecord("edge", d, 0, {"peak_fork_force_n": f}) for d, f in (("linear", 1000.0), ("auto", 900.0))]
    return SuiteResult([{"name": "edge", "description": "an edge"}], ["linear", "auto"], [0], runs)


def test_the_report_links_its_own_runs_table_and_no_other(tmp_path):
    from forksim.compare.report import write_report

    paths = write_report(_tiny_suite(), tmp_path / "without")
    html = open(paths["html"], encoding="utf-8").read()
    assert "Not run with this report: forksim compare --convergence" in html and 'href="convergence.md"' not in html
    out = tmp_path / "with"
    cs = C.checks({1e-3: [_rec(1000.0)], 5e-4: [_rec(1020.0)], 2.5e-4: [_rec(1060.0)]},
                  [metric("peak_fork_force_n"), metric("bottom_outs")])
    C.write_table(cs, out)
    # a table another run left in the folder is not this report's: not linked, nothing marked
    stale = write_report(_tiny_suite(), out)
    assert 'href="convergence.md"' not in open(stale["html"], encoding="utf-8").read()
    assert "convergence" not in json.loads(open(stale["json"], encoding="utf-8").read())
    paths = write_report(_tiny_suite(), out, convergence=C.summary(cs))
    html = open(paths["html"], encoding="utf-8").read()
    md = open(paths["markdown"], encoding="utf-8").read()
    assert 'href="convergence.md"' in html and "[The table](convergence.md)" in md
    assert "1 of 2 metrics" in md and "failing: peak_fork_force_n" in md


def test_the_report_marks_a_verdict_resting_on_a_metric_the_step_moves(tmp_path):
    """auto (900 N) beats linear (1000 N) on peak force; where the table fails linear's peak force
    on that scenario, the verdict carries the mark in the matrix and the verdict list, and
    results.json says so; where the table passes, nothing is marked."""
    from forksim.compare.report import STEP_MARK, write_report

    ms = [metric("peak_fork_force_n")]
    moving, steady = tmp_path / "moving", tmp_path / "steady"
    C.write_table(C.checks({1e-3: [_rec(1000.0)], 5e-4: [_rec(1020.0)], 2.5e-4: [_rec(1060.0)]}, ms), moving)
    C.write_table(C.checks({1e-3: [_rec(1000.0)], 5e-4: [_rec(1001.0)], 2.5e-4: [_rec(1002.0)]}, ms), steady)
    paths = write_report(_tiny_suite(), moving, convergence=C.read_summary(moving))
    md = open(paths["markdown"], encoding="utf-8").read()
    panel = md[md.index("**auto vs linear**"):]
    row = next(line for line in panel.splitlines() if line.startswith("| edge |"))
    assert f"% {STEP_MARK}" in row and "1 verdict(s) rest on a metric that moves" in md
    verdicts = json.loads(open(paths["json"], encoding="utf-8").read())["verdicts"]
    force = [v for v in verdicts if v["metric"] == "peak_fork_force_n"]
    assert force and all(v["step_sensitive"] for v in force) and force[0]["verdict"] == "win"
    paths = write_report(_tiny_suite(), steady, convergence=C.read_summary(steady))
    assert STEP_MARK not in open(paths["markdown"], encoding="utf-8").read()
    assert not any(v["step_sensitive"] for v in json.loads(open(paths["json"], encoding="utf-8").read())["verdicts"])
