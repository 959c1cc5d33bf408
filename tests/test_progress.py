"""forksim.progress: every long loop's bar is on stderr, only on a terminal, and erased however
its loop ends."""

import io
import sys

import pytest

from forksim.progress import bar


class Terminal(io.StringIO):
    """A stderr that says it is a terminal (what tqdm asks before it draws)."""

    def isatty(self):
        return True


def test_a_bar_is_drawn_on_stderr_and_erased_when_its_loop_raises(monkeypatch):
    err, out = Terminal(), io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(sys, "stdout", out)
    with pytest.raises(KeyboardInterrupt):
        with bar(range(10), desc="ride", unit="step", enabled=True, mininterval=0) as steps:
            for i in steps:
                if i == 4:
                    raise KeyboardInterrupt
    drawn = err.getvalue()
    assert "ride" in drawn and "4/10" in drawn and out.getvalue() == ""
    # closing blanked the line and returned to its start (a bar left standing ends in its text
    # and a newline): "...\r<spaces>\r"
    *_, last, after = drawn.split("\r")
    assert after == "" and last.strip() == "" and last


def test_a_bar_on_a_stderr_that_is_no_terminal_writes_nothing(monkeypatch):
    # `2>err.txt`: a bar's carriage-return redraws were left in the file before the error line
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with bar(range(10), desc="ride", unit="step", enabled=True, mininterval=0) as steps:
        assert sum(1 for _ in steps) == 10     # the loop still runs through its bar
    assert err.getvalue() == ""


def test_a_disabled_bar_writes_nothing(monkeypatch):
    err = Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    with bar(total=3, desc="compare", enabled=False) as b:
        b.update(3)
    assert err.getvalue() == ""
