"""A seventh new user's findings (a wheel, run from a folder outside the checkout), each held to the
oracle (tests/cli/conftest.py: exit status, one stderr line naming the flag, nothing under tmp_path
changed) or to what the verb must then do: numbers read as written, flags that act only with
another refused alone, no folder made for a run that is refused."""

from __future__ import annotations

import pytest


# ---- 4: a negative infinity or NaN reaches the flag's own check ---------------------------------

@pytest.mark.parametrize("argv,line", [
    (["ride", "--duration-s", "-inf"], "--duration-s: must be finite, got -inf"),
    (["ride", "--duration-s", "-NaN"], "--duration-s: must be finite, got nan"),
    (["ride", "--tyre-pressure-bar", "-Infinity"], "--tyre-pressure-bar: must be finite, got -inf"),
    (["replay", "r.mcap", "--fps", "-inf", "--video", "v.mp4"], "--fps: must be finite, got -inf"),
    (["terrain", "flat", "--seed", "-inf"], "--seed: expected an integer, got '-inf'"),
    (["validate", "bicycle", "--speeds-m-s", "-inf,3"], "--speeds-m-s: speeds must be in [0, 30] m/s"),
])
def test_a_negative_infinity_or_nan_is_the_flag_s_value(tmp_path, oracle, argv, line):
    oracle(argv, 2, f"error: {line}")


# ---- 5: a number flag takes a plain decimal literal -----------------------------------------------

@pytest.mark.parametrize("argv,flag,value", [
    (["ride", "--duration-s", "3_0"], "--duration-s", "3_0"),            # float() reads 30
    (["ride", "--duration-s", "\uff13"], "--duration-s", "\uff13"),       # the full-width 3: float() reads 3
    (["ride", "--duration-s", " 3"], "--duration-s", " 3"),
    (["ride", "--duration-s", "0x10"], "--duration-s", "0x10"),
    (["terrain", "flat", "--seed", "1_0"], "--seed", "1_0"),             # int() reads 10
    (["terrain", "flat", "--seed", "\u0661"], "--seed", "\u0661"),        # the Arabic-Indic 1
    (["replay", "r.mcap", "--video", "v.mp4", "--fps", "2_5"], "--fps", "2_5"),
    (["validate", "bicycle", "--speeds-m-s", "3_0,4"], "--speeds-m-s", "3_0"),
])
def test_a_number_flag_refuses_what_is_not_a_plain_decimal(tmp_path, oracle, argv, flag, value):
    kind = "an integer" if flag == "--seed" else "a number"
    oracle(argv, 2, f"error: {flag}: expected {kind}, got {value!r}")


@pytest.mark.parametrize("text,value", [
    ("30", 30.0), ("-3.5", -3.5), ("+.5", 0.5), ("5.", 5.0), ("1e3", 1000.0), ("1E-3", 0.001),
    ("inf", float("inf")), ("-Infinity", float("-inf")),
])
def test_a_plain_decimal_is_read_as_python_reads_it(text, value):
    from forksim.cli.common import parse_number

    assert parse_number(text) == value
    assert parse_number("-12", integer=True) == -12


def test_validate_s_hold_takes_a_plain_decimal_too(tmp_path, oracle):
    oracle(["validate", "bicycle", "--hold", "steer=1_0"], 2, "error: --hold: expected JOINT=QPOS", "'steer=1_0'")
