"""The `forksim` command's first code (the console script's and `python -m forksim`'s entry).

It puts handlers on SIGINT, SIGTERM and SIGHUP before anything else is imported, so a signal in
the command's first milliseconds (while forksim.cli.main and its standard-library imports load)
ends it with one line and 128 + signum, as a signal during a verb does (forksim.cli.main), not
with a KeyboardInterrupt traceback or a silent death by SIGTERM. What is left before this code
runs is the interpreter's own start-up. Not a verb (its name starts with an underscore).
"""

from __future__ import annotations

import signal
import sys

from forksim.cli._signals import SIGNALS, FirstSignalRaises, interrupted_line, verb_of


def entry() -> None:
    """The handlers (a signal the process was started ignoring stays ignored: `nohup`), then the
    command (forksim.cli.main.entry), whose verb puts its own in. The first signal raises, a later
    one is dropped (a second Ctrl-C while the first's line is printed)."""
    handler = FirstSignalRaises()
    for s in SIGNALS:
        if signal.getsignal(s) is not signal.SIG_IGN:
            signal.signal(s, handler)
    try:
        from forksim.cli._environment import matplotlib_config

        matplotlib_config()
        from forksim.cli.main import entry as command
    except KeyboardInterrupt as exc:       # Interrupted too: it is one
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        line, code = interrupted_line(verb_of(sys.argv[1:]), exc)
        print(line, file=sys.stderr)
        sys.exit(code)
    command()
