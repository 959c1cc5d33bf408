"""The signals that end a forksim command and how it says so: used by the command's entry
(forksim.cli._launch) and by every verb's run (forksim.cli.main). Not a verb."""

from __future__ import annotations

import os
import signal
import sys
import threading

from forksim.errors import Interrupted

#: How soon a signal swallowed by a C callback is delivered again (chosen: long enough for the
#: callback to have returned, short against a person waiting on Ctrl-C).
REDELIVER_S = 0.05

#: Signals that end the command the way Ctrl-C does, exit status 128 + signum.
SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)


def interrupted_line(verb: str | None, exc: BaseException) -> tuple[str, int]:
    """The one stderr line and the exit status (128 + signum) of a command ended by a signal:
    KeyboardInterrupt is Ctrl-C, Interrupted carries its signal."""
    who = f"forksim {verb}" if verb else "forksim"
    if isinstance(exc, Interrupted):
        return f"{who}: terminated ({signal.Signals(exc.signum).name})", 128 + exc.signum
    return f"{who}: interrupted", 128 + signal.SIGINT


def verb_of(argv: list[str]) -> str | None:
    """The verb a command line names, for its line before the verb is found (its first word when
    that can be a verb's module name), else None."""
    return argv[0] if argv and argv[0].isidentifier() else None


class FirstSignalRaises:
    """The handler of SIGINT, SIGTERM and SIGHUP while a command runs (the command's entry puts one
    in first, each verb's run its own): the first signal raises
    (KeyboardInterrupt for Ctrl-C, Interrupted for the others) so that the verb closes what is open;
    any later one is ignored, so a second Ctrl-C cannot cut that close short (a log left without
    its completion marker) or escape the exit status."""

    def __init__(self) -> None:
        self.raised: BaseException | None = None
        #: An interrupt a C callback swallowed, until its redelivered signal raises again (the
        #: verb's exit status is still the interrupt's if it returns first)
        self.pending: BaseException | None = None
        self.closed = False         # the verb has returned: later signals are dropped

    def __call__(self, signum, frame):
        if self.raised is not None or self.closed:
            return
        self.raised = KeyboardInterrupt() if signum == signal.SIGINT else Interrupted(signum)
        self.pending = None
        raise self.raised

    def swallowed(self, unraisable) -> None:
        """sys.unraisablehook while the verb runs: the interrupt raised inside a destructor or a C
        callback (llvmlite's, as a ride loads its compiled kernels) is swallowed there and printed
        as "Exception ignored". Keep it quiet and deliver the signal again shortly, from a timer
        thread, so that it raises in the verb's own code, which then closes what is open and stops;
        else the work would run on to its end (a 30-minute ride) and only its exit status would say
        it was interrupted (forksim.cli.main._exit_status still raises it at the end)."""
        if unraisable.exc_value is not self.raised or self.raised is None:
            sys.__unraisablehook__(unraisable)
            return
        signum = self.raised.signum if isinstance(self.raised, Interrupted) else signal.SIGINT
        self.pending, self.raised = self.raised, None      # re-armed: the redelivered signal raises
        timer = threading.Timer(REDELIVER_S, os.kill, (os.getpid(), signum))
        timer.daemon = True
        timer.start()
