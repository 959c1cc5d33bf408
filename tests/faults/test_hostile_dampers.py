"""Hostile user dampers (tests/faults/hostile.py, plugged in with --fork hostile:<Class>): members
that raise (an exception, a RecursionError, a MemoryError), return NaN, infinity, a string, None
or an array where a number belongs, a negative rate sensitivity, a state() that changes its length
or shape mid-ride; classes that break the protocol before the ride starts.

The oracle: exit 1 and one stderr line naming the damper, the member that failed and the true
simulated time of the fault (not the first step, not the air spring); the ride's log written so
far closed under its partial name, readable, with a "failed" or "diverged" completion marker at
that time; no file that was there touched. A damper that only uses other number types rides. A
user damper's logs are byte-identical between runs (its constructor parameters are recorded, not
its object's address)."""

from __future__ import annotations

import numpy as np
import pytest

import forksim.log
from faults_oracle import Expect, attempt, write
from forksim.log.writer import partial_path

CLS = "hostile dampers"
DT_S = 0.001

#: (fault, when, the words the line must hold)
MID_RIDE = [
    ("advance raises", 0.3, ("advance()", "ZeroDivisionError")),
    ("advance recursion", 0.25, ("advance()", "RecursionError")),
    ("advance memory", 0.2, ("advance()", "MemoryError")),
    ("advance exits", 0.25, ("advance()", "SystemExit")),          # was exit 3 and no line
    ("force raises", 0.3, ("force_n()", "KeyError")),
    ("force NaN", 0.3, ("force_n()", "nan")),
    ("force inf", 0.35, ("force_n()", "inf")),
    ("force huge", 0.3, ("force_n()", "1000000000000.0", "beyond any fork")),  # was MuJoCo's unnamed reset
    ("force string", 0.3, ("force_n()", "'fast'")),
    ("force None", 0.3, ("force_n()", "None")),
    ("force numeric string", 0.3, ("force_n()", "'12'", "must return numbers")),   # float("12") rode
    ("force bool", 0.3, ("force_n()", "True", "must return numbers")),
    ("force array", 0.3, ("force_n()",)),
    ("sensitivity NaN", 1.5, ("rate_sensitivity_n_s_m()", "nan")),      # issue 13: was blamed at t = 0.001 s
    ("sensitivity negative", 1.0, ("rate_sensitivity_n_s_m()", "-800")),  # issue 13: was blamed on the air spring
    ("sensitivity inf", 0.3, ("rate_sensitivity_n_s_m()", "inf")),
    ("state grows", 0.3, ("state()", "(3,)")),                          # issue 13: was a traceback
    ("state shrinks", 0.3, ("state()", "(1,)")),
    ("state strings", 0.3, ("state()", "numbers")),
    ("state 2-D", 0.3, ("state()", "(2, 1)")),
    ("state raises", 0.3, ("state()", "IndexError")),
    ("sense raises", 0.3, ("sense()", "RuntimeError")),
]

#: (class, params TOML, the words the line must hold): refused before the ride starts
AT_SET_UP = [
    ("Hostile", 'fault = "init raises"\n', ("hostile:Hostile", "valve-map.csv")),
    ("Hostile", 'fault = "reset raises"\n', ("hostile:Hostile", "reset", "valve map")),
    ("Hostile", 'fault = "no such fault"\n', ("hostile:Hostile", "no such fault")),
    ("Hostile", 'colour = "red"\n', ("hostile:Hostile", "colour")),
    ("NoForce", "", ("hostile:NoForce", "force_n")),
    ("ListNames", "", ("hostile:ListNames", "state_names")),
    ("NegativeAtRest", "", ("hostile:NegativeAtRest", "rate_sensitivity_n_s_m", ">= 0")),
    # state_names the /damper channel cannot take as they are: refused, named, never renamed
    ("Named", 'names = ["force_n", "force_n"]\n', ("hostile:Named", "state_names", "'force_n' named twice")),
    ("Named", 'names = ["t_s", "rate_m_s"]\n', ("hostile:Named", "state_names", "'t_s' is reserved")),
    ("Named", 'names = ["", "rate_m_s"]\n', ("hostile:Named", "state_names", "'' is not an ASCII identifier")),
    ("Named", 'names = ["force n", "rate_m_s"]\n', ("hostile:Named", "'force n' is not an ASCII identifier",
                                                    "[A-Za-z_][A-Za-z0-9_]*")),
    ("Named", 'names = ["1st", "rate_m_s"]\n', ("hostile:Named", "'1st' is not an ASCII identifier")),
    ("Named", 'names = ["kraft_\u00e9", "rate_m_s"]\n', ("hostile:Named", "'kraft_\u00e9' is not an ASCII")),
    ("Named", 'names = ["lambda", "rate_m_s"]\n', ("hostile:Named", "'lambda' is not", "Python keyword")),
]


def _ride(params: str, cls: str = "Hostile", duration_s: float = 0.5, out: str = "ride.mcap") -> list[str]:
    return ["ride", "--terrain", "flat", "--planar", "--duration-s", f"{duration_s:g}", "--fork", f"hostile:{cls}",
            "--params", "p.toml", "--out", out, "--no-progress"]


@pytest.mark.parametrize("fault,at_s,words", MID_RIDE, ids=[m[0] for m in MID_RIDE])
def test_a_damper_that_fails_mid_ride_is_named_with_the_true_time(tmp_path, capfd, fault, at_s, words):
    write(tmp_path / "p.toml", f'fault = "{fault}"\nat_s = {at_s!r}\n')
    write(tmp_path / "older.mcap", b"an earlier ride's log\n")     # beside it, untouched
    at_text = f"t = {at_s:.3f}" if fault != "sense raises" else f"t = {at_s + DT_S:.3f}"  # sense: the step it opens
    partial = partial_path(tmp_path / "ride.mcap")

    def log_closed_at_the_fault(r):
        if "spring" in r.lines[-1]:
            return "a damper's fault blamed on the spring"
        log = forksim.log.read(partial)
        c = log.completion
        if c is None or c.outcome not in ("failed", "diverged"):
            return f"completion marker {c}"
        if not at_s - 2 * DT_S - 1e-9 <= c.t_end_s <= at_s + DT_S + 1e-9:
            return f"the marker says the ride ended at {c.t_end_s} s, the fault came at {at_s} s"
        fork = log.channels["/fork"]["t_s"]
        if fork[-1] > at_s + 1e-9 or fork[-1] < at_s - 3 * DT_S:
            return f"/fork ends at {fork[-1]} s, the fault came at {at_s} s"
        if not np.all(np.isfinite(log.channels["/fork"]["damper_force_n"])):
            return "the log holds the damper's non-finite force"
        if (tmp_path / "ride.mcap").exists():
            return "a failed ride's log has its final name"
        return None

    attempt(CLS, f"{fault} at {at_s:g} s", _ride("", duration_s=at_s + 0.2), capfd, tmp_path,
            Expect(1, ("hostile:Hostile", at_text, *words), check=log_closed_at_the_fault), timeout_s=180)


@pytest.mark.parametrize("cls,params,words", AT_SET_UP, ids=[f"{c}: {p.strip() or 'no params'}" for c, p, _ in AT_SET_UP])
def test_a_damper_that_breaks_the_protocol_is_refused_before_the_ride(tmp_path, capfd, cls, params, words):
    write(tmp_path / "p.toml", params)
    attempt(CLS, f"{cls}: {params.strip() or 'no params'}", _ride(params, cls), capfd, tmp_path,
            Expect(1, words, check=lambda r: None if not list(tmp_path.glob("*.mcap")) else "a log was written"))


def test_a_damper_returning_numpy_numbers_rides(tmp_path, capfd):
    write(tmp_path / "p.toml", "damping_n_s_m = 1200.0\n")
    attempt(CLS, "numpy float32 force, int64 sensitivity", _ride("", "NumpyNumbers", 0.3), capfd, tmp_path,
            Expect(0, check=lambda r: None if forksim.log.read(tmp_path / "ride.mcap").completion.outcome == "finished"
                   else "not finished"))


@pytest.mark.parametrize("cls,params", [("Hostile", "damping_n_s_m = 1300.0\n"),
                                        ("WithArray", "table = [[0.0, 0.0], [2.0, 2600.0]]\n")])
def test_a_user_dampers_logs_are_byte_identical(tmp_path, capfd, cls, params):
    """Issue 13: a user damper's log metadata stored its memory address."""
    write(tmp_path / "p.toml", params)
    attempt(CLS, f"{cls}: first log", _ride(params, cls, 0.3, "a.mcap"), capfd, tmp_path, Expect(0))

    def identical(r):
        a, b = (tmp_path / "a.mcap").read_bytes(), (tmp_path / "b.mcap").read_bytes()
        if a != b:
            return "two runs of the same ride wrote different logs"
        if b" at 0x" in a:
            return "the log holds an object address"
        damper = forksim.log.read(tmp_path / "a.mcap").metadata["damper"]
        return None if f"hostile:{cls}" in str(damper) else f"damper record {damper}"

    attempt(CLS, f"{cls}: second log, byte-identical", _ride(params, cls, 0.3, "b.mcap"), capfd, tmp_path,
            Expect(0, check=identical))
