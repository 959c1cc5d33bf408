"""The exit-status convention, end to end in a real process: usage 2, run time 1, SIGINT 130,
SIGTERM 143, a closed pipe quiet (README, "Exit status")."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from forksim.cli.main import main as cli

FORKSIM = [sys.executable, "-m", "forksim"]


def test_output_piped_into_head_exits_quietly(tmp_path):
    # `forksim terrain | head -n 0`: the pipe is closed before the verb writes (`head -1` races the
    # verb's one write of its whole list into the pipe's buffer, and then it exits 0)
    proc = subprocess.run(f"{' '.join(FORKSIM)} terrain | head -n 0; exit ${{PIPESTATUS[0]}}", shell=True,
                          executable="/bin/bash", capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.stdout == ""
    assert proc.stderr == "" and proc.returncode == 141


def test_help_piped_into_head_exits_quietly(tmp_path):
    proc = subprocess.run(f"{' '.join(FORKSIM)} --help | head -1; exit ${{PIPESTATUS[0]}}", shell=True,
                          executable="/bin/bash", capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.stderr == "" and proc.returncode in (0, 141)


@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                           (signal.SIGINT, 130, "interrupted")])
def test_a_signal_ends_a_verb_with_128_plus_its_number(tmp_path, sig, code, word):
    # a calibration of 10 000 paper runs takes minutes: the signal arrives mid-fit
    proc = subprocess.Popen([*FORKSIM, "calibrate", "--max-evaluations", "10000", "--out", "fit.toml"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TQDM_DISABLE": "1"},
                            # as in a terminal: a suite run in the background inherits SIGINT ignored
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        time.sleep(6.0)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    lines = [line for line in err.splitlines() if line.startswith("forksim")]
    assert lines == [f"forksim calibrate: {word}"], err
    assert "Traceback" not in err and not (tmp_path / "fit.toml").exists()


def test_unknown_verb_and_bare_command_are_usage(capsys):
    assert cli(["frobnicate"]) == 2
    assert capsys.readouterr().err.strip() == ("forksim: error: frobnicate: unknown verb; choose from "
                                               + ", ".join(__import__("forksim.cli.main").cli.main.verbs()))
    assert cli([]) == 2


def test_help_is_exit_0_and_lists_every_verb_without_importing_them(capsys):
    import forksim.cli.main as m

    before = set(sys.modules)
    assert cli(["--help"]) == 0
    text = capsys.readouterr().out
    assert all(f"  {v} " in text for v in m.verbs())
    assert not any(name.startswith("forksim.cli.") and name not in before for name in sys.modules
                   if name not in ("forksim.cli.main", "forksim.cli.common"))
    assert cli(["ride", "--help"]) == 0


def test_an_os_error_at_run_time_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    # the OS refuses after the checks passed: the disk fills as the params file is written
    import errno
    import pathlib

    def full_disk(self, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    monkeypatch.setattr(pathlib.Path, "write_text", full_disk)
    rc = cli(["params", "--out", str(tmp_path / "p.toml")])
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and err == [f"forksim params: error: {tmp_path / 'p.toml'}: {os.strerror(errno.ENOSPC)}"]


def test_ride_flags_hold_the_configs_own_bounds(capsys):
    # one definition: a flag's range is RideConfig's rule, shown in the flag's units
    from forksim import schema
    from forksim.bike.config import RideConfig
    from forksim.errors import ParameterError

    flags = {"--speed-m-s": ("speed_m_s", 1.0), "--duration-s": ("duration_s", 1.0), "--sag": ("sag_fraction", 1.0),
             "--travel-mm": ("travel_m", 1000.0), "--power-w": ("power_w", 1.0), "--cadence-rpm": ("cadence_rpm", 1.0)}
    for flag, (field, scale) in flags.items():
        rule = schema.rule_of(RideConfig, field)
        for bound, step in ((rule.ge, -1.0), (rule.le, +1.0)):
            RideConfig(**{field: bound})                              # the bound itself is allowed...
            outside = bound + step * max(abs(bound), 1.0) * 0.01
            try:
                RideConfig(**{field: outside})
                raise AssertionError(f"{field} = {outside} accepted")
            except ParameterError as e:
                assert e.key == field
            assert cli(["ride", flag, repr(outside * scale), "--no-log", "--no-progress"]) == 2
            err = capsys.readouterr().err.strip()
            assert err.startswith(f"forksim ride: error: {flag}: must be {rule.bounds_text(scale)}, got "), err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_after_the_verb_finished_keeps_its_exit_status(tmp_path, sig):
    # the signal lands in the interpreter's teardown (an atexit callback): the verb is done, so
    # the process still exits 0, quietly, not by the signal
    script = ("import atexit, os, signal, sys\n"
              "from forksim.cli.main import entry\n"
              f"atexit.register(lambda: os.kill(os.getpid(), {int(sig)}))\n"
              "sys.argv = ['forksim', '--version']\n"
              "entry()\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.returncode == 0 and proc.stderr == "", (proc.returncode, proc.stderr)
    assert proc.stdout.startswith("forksim ")


def _as_a_terminal_shows(err: str) -> list[str]:
    """stderr's lines as a terminal leaves them: each line's text after its last carriage return
    (a progress bar redraws its line with them), blank ones dropped."""
    return [shown for line in err.split("\n") if (shown := line.rsplit("\r", 1)[-1]).strip()]


def test_an_interrupt_mid_progress_bar_leaves_only_the_one_line(tmp_path):
    # validate's bar was left half-drawn: "forksim validate: interrupted" landed at its end, and the
    # bar was drawn again after it (closed only when the interpreter collected it). Bars are drawn
    # only on a terminal: stderr is a pseudo-terminal here, read through its master side.
    import fcntl
    import pty
    import re
    import struct
    import termios

    env = {k: v for k, v in os.environ.items() if k != "TQDM_DISABLE"}
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))   # a terminal's size: tqdm's width
    proc = subprocess.Popen([*FORKSIM, "validate", "bicycle", "--speeds-m-s", "0:10:0.05", "--push-speeds-m-s", ""],
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=slave, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(slave)
    err = b""

    def read_until_closed():
        nonlocal err
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:         # EIO: every writer of the terminal has closed it
                return
            if not chunk:
                return
            err += chunk

    try:
        deadline = time.monotonic() + 120
        while not re.search(rb"linearizing: +\d+%.*\| *[1-9]\d*/\d+", err) and time.monotonic() < deadline:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            err += chunk
        assert proc.poll() is None, err.decode()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        read_until_closed()
    finally:
        proc.kill()
        os.close(master)
    assert proc.returncode == 130, err.decode()
    # a terminal turns each "\n" into "\r\n": the lines as shown, each after its last "\r"
    shown = err.decode().replace("\r\n", "\n")
    assert _as_a_terminal_shows(shown) == ["forksim validate: interrupted"], shown[-600:]


def test_a_progress_bar_writes_nothing_to_a_redirected_stderr(tmp_path):
    # `forksim ride ... 2>e.txt` left 414 bytes of "\r"-redrawn bar before the one error line
    import pathlib

    faults = pathlib.Path(__file__).parents[1] / "faults"      # hostile.py: a damper that raises at 0.3 s
    env = {k: v for k, v in os.environ.items() if k != "TQDM_DISABLE"} | {"PYTHONPATH": str(faults)}
    (tmp_path / "p.toml").write_text('fault = "advance raises"\nat_s = 0.3\n')
    with open(tmp_path / "e.txt", "w") as err:
        proc = subprocess.run([*FORKSIM, "ride", "--terrain", "flat", "--duration-s", "1", "--no-log",
                               "--fork", "hostile:Hostile", "--params", "p.toml"],
                              cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=err, env=env, timeout=300)
    text = (tmp_path / "e.txt").read_text()
    assert proc.returncode == 1, text
    assert text.startswith("forksim ride: error: damper hostile:Hostile failed at t = 0.3") and text.count("\n") == 1, \
        repr(text)


@pytest.mark.parametrize("sig,nth_install,code,word", [
    (signal.SIGINT, 1, 130, "forksim paper: interrupted"),                 # the handlers going in
    (signal.SIGTERM, 2, 143, "forksim paper: terminated (SIGTERM)"),
    (signal.SIGTERM, 4, 0, None),                                           # coming out: the verb is done
])
def test_a_signal_while_the_handlers_change_is_one_line_or_dropped(tmp_path, sig, nth_install, code, word):
    # CI found `ride` ending in a KeyboardInterrupt traceback: its SIGINT came after the CLI's
    # SIGINT handler went in and before the verb's own try began. Here the signal is sent from
    # inside the CLI's nth signal.signal() call, so it lands at that point every time.
    script = ("import os, signal, sys\n"
              "real, calls = signal.signal, []\n"
              "def landing(s, h):\n"
              "    old = real(s, h)\n"
              "    calls.append(s)\n"
              f"    if len(calls) == {nth_install}:\n"
              f"        os.kill(os.getpid(), {int(sig)})\n"
              "    return old\n"
              "from forksim.cli.main import entry\n"
              "signal.signal = landing\n"
              "sys.argv = ['forksim', 'paper', '--help']\n"
              "entry()\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert proc.stderr.strip().splitlines() == ([word] if word else []), proc.stderr


@pytest.mark.parametrize("start", ["from forksim.cli._launch import entry\nsys.meta_path.insert(0, Hook())\nentry()\n",
                                   "import runpy\nsys.meta_path.insert(0, Hook())\n"
                                   "runpy.run_module('forksim', run_name='__main__')\n"], ids=["console script", "python -m"])
@pytest.mark.parametrize("sig,code,word", [(signal.SIGINT, 130, "forksim paper: interrupted"),
                                           (signal.SIGTERM, 143, "forksim paper: terminated (SIGTERM)")])
def test_a_signal_while_the_command_imports_its_cli_is_one_line(tmp_path, start, sig, code, word):
    # a tester's finding: a signal in the command's first ~50 ms (forksim.cli.main's imports, before
    # any handler) was a KeyboardInterrupt traceback, or a silent death by SIGTERM. The console
    # script's entry (forksim.cli._launch) puts handlers in first; here the signal is sent from an
    # import hook as forksim.cli.main starts to import, so it lands there every time.
    script = ("import os, signal, sys\n"
              "class Hook:\n"
              "    def find_spec(self, name, path=None, target=None):\n"
              "        if name == 'forksim.cli.main':\n"
              f"            os.kill(os.getpid(), {int(sig)})\n"
              "        return None\n"
              "sys.argv = ['forksim', 'paper', '--help']\n" + start)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert proc.stderr.strip().splitlines() == [word], proc.stderr

