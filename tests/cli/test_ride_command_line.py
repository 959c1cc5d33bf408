"""`forksim ride`'s command line as a seventh new user found it: a failed ride's JSON without a
log, a log named as an unfinished one, and a library message's context named once."""

from __future__ import annotations

import json
import sys

import pytest

TESTS = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.fixture
def nan_damper(tmp_path, monkeypatch):
    """A user damper whose force turns NaN at 0.3 s (tests/faults/hostile.py), on the import path."""
    monkeypatch.syspath_prepend(str(TESTS / "faults"))
    (tmp_path / "p.toml").write_text('fault = "force NaN"\n')
    yield "hostile:Hostile"
    sys.modules.pop("hostile", None)


def test_a_failed_ride_without_a_log_still_says_so_in_json(oracle, nan_damper):
    # it printed nothing on stdout with --no-log; with a log it printed {"log", "complete", "error"}
    out = oracle(["ride", "--fork", nan_damper, "--params", "p.toml", "--terrain", "flat", "--planar",
                  "--duration-s", "1", "--no-log", "--no-progress", "--json"], 1, "force_n()", "nan")
    doc = json.loads(out.out)
    assert doc["log"] is None and doc["complete"] is False and "nan" in doc["error"]


@pytest.mark.parametrize("name", ["z.partial.mcap", "logs/run.partial.mcap"])
def test_a_log_named_as_an_unfinished_one_is_usage(oracle, name):
    oracle(["ride", "--out", name, "--duration-s", "1", "--no-progress"], 2, "--out", ".partial.mcap")


def test_a_start_past_the_course_is_the_flag_s_usage_and_names_the_verb_once(oracle):
    # "forksim ride: error: ride: --start-x-m 339 ..." said ride twice, and exited 1: the flag's value
    # is out of its range (the course's, known once the terrain is), which is usage
    out = oracle(["ride", "--start-x-m", "339", "--no-log", "--no-progress"], 2, "--start-x-m: 339",
                 "past the end of the course")
    assert not out.err_lines[0].startswith("forksim ride: error: ride:"), out.err_lines[0]
