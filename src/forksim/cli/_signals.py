"""The signals that end a forksim command and how it says so: used by the command's entry
(forksim.cli._launch) and by every verb's run (forksim.cli.main). Not a verb."""

from __future__ import annotations

import signal

from forksim.errors import Interrupted

#: Signals that end the command the way Ctrl-C does, exit status 128 + signum.
SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)


def interrupted_line(verb: str | None, exc: BaseException) -> tuple[str, int]:
    """The one stderr line and the exit status (128 + signum) of a command ended by a signal:
    KeyboardInterrupt is Ctrl-C, Interrupted carries its signal."""
    who = f"forksim {verb}" if verb else "forksim"
    if isinstance(exc, Interrupted):
        return f"{who}: terminated ({signal.Signals(exc.signum).name})", 128 + exc.signum
    return f"{who}: interrupted", 128 + signal.SIGINT


def raise_for(signum, frame):
    """A signal handler: Ctrl-C as KeyboardInterrupt, the others as Interrupted(signum)."""
    raise KeyboardInterrupt() if signum == signal.SIGINT else Interrupted(signum)
