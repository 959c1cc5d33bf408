"""The comparison's Python API checks its inputs as `forksim compare` does, before any work:
write_report its folder (the CLI's output_dir rule, and the marker that lets either write it
again), run_suite its dampers (the registry's own check) and seeds (RideConfig's rule)."""

from __future__ import annotations

import pytest

import forksim
from forksim import outputs
from forksim.compare.report import REPORT_FILES
from forksim.compare.suite import RunRecord, SuiteResult
from forksim.errors import OutputError, ParameterError


def _tiny_suite() -> SuiteResult:
    runs = [RunRecord("edge", d, 0, {"peak_fork_force_n": f}) for d, f in (("linear", 1000.0), ("auto", 900.0))]
    return SuiteResult([{"name": "edge", "description": "an edge"}], ["linear", "auto"], [0], runs)


def test_write_report_refuses_a_folder_holding_a_users_report_and_keeps_it(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "report.md").write_text("my own notes\n")
    with pytest.raises(OutputError) as caught:
        forksim.write_report(_tiny_suite(), foreign)
    assert caught.value.path == str(foreign) and "holds report.md, which forksim did not write there" in str(caught.value)
    assert (foreign / "report.md").read_text() == "my own notes\n"
    assert sorted(p.name for p in foreign.iterdir()) == ["report.md"]     # nothing written beside it


def test_write_report_marks_its_folder_so_the_cli_and_a_later_call_may_write_it_again(tmp_path):
    out = tmp_path / "rep"
    paths = forksim.write_report(_tiny_suite(), out)
    assert {p for p in REPORT_FILES if (out / p).exists()} >= {"report.html", "report.md", "results.json"}
    listed = outputs.marked_names(out)
    assert listed is not None and set(REPORT_FILES) <= listed
    # `forksim compare --out rep` checks the folder with the same rule: it is forksim's now
    assert outputs.output_dir(out, files=REPORT_FILES, flag="--out", create=False) == out
    again = forksim.write_report(_tiny_suite(), out)
    assert again == paths


@pytest.mark.parametrize("suite,out_dir,words", [
    (None, "x", "suite must be a forksim.compare.suite.SuiteResult"),
    ({"runs": []}, "x", "got dict"),
    ("SUITE", None, "out_dir must be a folder path"),
])
def test_write_report_refuses_what_is_not_a_suite_before_making_any_folder(tmp_path, monkeypatch, suite, out_dir,
                                                                           words):
    monkeypatch.chdir(tmp_path)
    if suite == "SUITE":
        suite = _tiny_suite()
    with pytest.raises(TypeError, match=words):
        forksim.write_report(suite, out_dir)
    assert list(tmp_path.iterdir()) == []


def never_ride(*args):
    """A suite ride that must not happen (module level: the executors take only those)."""
    raise AssertionError(f"a ride started: {args}")


@pytest.mark.parametrize("dampers,seeds,words", [
    (["nope"], [0], "unknown damper 'nope'"),
    (["linear", "nosuchmodule_xyz:Damper"], [0], "no module 'nosuchmodule_xyz'"),
    (["forksim.errors:ForksimError"], [0], "does not implement the Damper protocol"),
    (["linear-tuned"], [0], "a tuned set rides with its tuned params, none given"),
    (["linear"], [-1], "run_suite: seeds[0]: must be >= 0, got -1"),
    (["linear"], [0, 1.5], "run_suite: seeds[1]: must be an integer, got 1.5"),
    (["linear"], [True], "run_suite: seeds[0]: must be a number, got bool True"),
])
def test_run_suite_refuses_bad_dampers_and_seeds_before_any_ride(dampers, seeds, words):
    scens = forksim.scenarios()[:1]
    with pytest.raises(ParameterError, match=words.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        forksim.run_suite(scens, dampers, seeds=seeds, progress=False, dyno=False, ride=never_ride)


def test_run_suite_takes_numpy_and_range_seeds_as_ints():
    import numpy as np

    from forksim.compare.suite import check_seeds

    assert check_seeds(range(2)) == [0, 1] and check_seeds(np.arange(3)) == [0, 1, 2]
    assert all(type(k) is int for k in check_seeds(np.arange(3)))


@pytest.mark.parametrize("dampers,seeds,words", [
    (["linear"], 3, "seeds must be a sequence of ints (range(3), not 3)"),
    ("linear", [0], "dampers must be a sequence of names (['linear'], not 'linear')"),
])
def test_run_suite_refuses_a_bare_count_or_name_as_a_type_error(dampers, seeds, words):
    with pytest.raises(TypeError) as ei:
        forksim.run_suite(forksim.scenarios()[:1], dampers, seeds=seeds, progress=False, ride=never_ride)
    assert words in str(ei.value)


def test_run_suite_takes_a_shipped_scenario_by_name():
    suite = forksim.run_suite(["edge-5cm-3ms"], ["linear"], seeds=[0], progress=False, dyno=False)
    assert [(r.scenario, r.error) for r in suite.runs] == [("edge-5cm-3ms", None)]
    assert suite.scenarios[0]["name"] == "edge-5cm-3ms" and suite.runs[0].metrics["peak_fork_force_n"] > 0
