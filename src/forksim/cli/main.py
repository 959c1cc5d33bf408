"""`forksim <verb> ...`: find the verb's module in this package and run its main().

Each verb is a module `forksim.cli.<verb>` exposing `main(argv) -> int` and a
one-line module docstring used as its help. Verbs are discovered, so adding a
module adds a verb.

Exit status, the same for every verb (README, "Exit status"):

    0    done
    1    a problem found at run time: a bad file's content, an OS error (a full disk, a
         folder that cannot be written), a diverged simulation, a failed fit
    2    command-line usage: an unknown flag, a missing argument, a flag value of the
         wrong type or out of its range
    130  interrupted (SIGINT, Ctrl-C); 143 terminated (SIGTERM): what was open is closed, and a
         second signal meanwhile is ignored
    141  stdout closed early (piped into `head`): quietly, as a shell tool killed by SIGPIPE

Every error is one stderr line, "forksim <verb>: error: <file/field/flag>: <problem>".
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import importlib.util
import logging
import os
import pathlib
import pkgutil
import signal
import sys
import threading

import forksim.cli as _cli_pkg
from forksim.cli._signals import SIGNALS, FirstSignalRaises, interrupted_line, verb_of
from forksim.errors import ForksimError

_NOT_VERBS = {"main", "common"}

EXIT_BROKEN_PIPE = 128 + 13     # 141, SIGPIPE's number on every POSIX system


def verbs() -> list[str]:
    """Names of the available verbs, sorted."""
    return sorted(
        m.name for m in pkgutil.iter_modules(_cli_pkg.__path__)
        if not m.name.startswith("_") and m.name not in _NOT_VERBS
    )


def _summary_line(verb: str) -> str:
    """The first line of a verb module's docstring, read from its source without importing it
    (importing every verb would import MuJoCo, numba and scipy just to print the help)."""
    spec = importlib.util.find_spec(f"forksim.cli.{verb}")
    try:
        source = pathlib.Path(spec.origin).read_text(encoding="utf-8")
        doc = ast.get_docstring(ast.parse(source)) or ""
    except (OSError, SyntaxError, TypeError):
        return ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def _usage() -> str:
    lines = ["usage: forksim <verb> [options]   (forksim <verb> --help for more; forksim --version)", "",
             "verbs:"]
    for name in verbs():
        lines.append(f"  {name:<10} {_summary_line(name)}")
    return "\n".join(lines)


@contextlib.contextmanager
def _terminating_signals_raise(handler: FirstSignalRaises, restore: bool = True):
    """While a verb runs, the first SIGINT, SIGTERM or SIGHUP raises (FirstSignalRaises), so its
    logs and files close as they do for Ctrl-C; the previous handlers come back afterwards
    (restore; without it, for the command line's entry, the handler stays and drops every later
    signal until the process ends). A signal the process was started ignoring stays ignored
    (`nohup`, a shell's background job). The first signal may land while the handlers go in
    (run_verb catches it there); once the verb has returned, a later one is dropped: its exit
    status is decided."""
    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    old = {}
    old_hook = sys.unraisablehook
    try:
        for s in SIGNALS:
            if signal.getsignal(s) is not signal.SIG_IGN:
                old[s] = signal.signal(s, handler)
        sys.unraisablehook = handler.swallowed
        yield handler
    finally:
        handler.closed = True
        sys.unraisablehook = old_hook
        if restore:
            for s, h in old.items():
                signal.signal(s, h)


@contextlib.contextmanager
def _warnings_as_lines(verb: str):
    """Library warnings (the `forksim` logger) go to stderr as "forksim <verb>: warning: ..."."""
    logger = logging.getLogger("forksim")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"forksim {verb}: warning: %(message)s"))
    handler.setLevel(logging.WARNING)
    logger.addHandler(handler)
    try:
        yield
    finally:
        logger.removeHandler(handler)


def _os_error_line(exc: OSError) -> str:
    """An OSError as 'file: what happened' (both paths for a rename or a link)."""
    what = exc.strerror or str(exc)
    names = [n for n in (exc.filename, exc.filename2) if n is not None]
    return f"{' -> '.join(map(str, names))}: {what}" if names else what


#: How an error writing the verb's output names it: the OS's own error names no file.
STDOUT_NAME = "stdout"


def _named(exc: OSError) -> OSError:
    return OSError(exc.errno, exc.strerror or str(exc), STDOUT_NAME)


class _NamedStdout:
    """sys.stdout while a verb runs: the same stream, whose write and flush failures (a full disk,
    `> /dev/full`) name stdout; a closed pipe stays BrokenPipeError (exit 141, quietly)."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _named(exc) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _named(exc) from None

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _stdout_named():
    plain, sys.stdout = sys.stdout, _NamedStdout(sys.stdout)
    try:
        yield
    finally:
        sys.stdout = plain


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush is silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _interrupt_in(exc: BaseException) -> KeyboardInterrupt | None:
    """The interrupt an exception wraps: a signal that arrived while a C extension initialised
    surfaces as "ImportError: initialization failed" caused by it."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _kernel_cache_damage(exc: Exception) -> Exception | None:
    """forksim.jit.cache_damage(exc): the error a damaged numba cache entry means (an OSError never
    gets here). forksim.jit is loaded whenever compiled code ran; when it is not, the exception
    cannot be numba's cache's."""
    jit = sys.modules.get("forksim.jit")
    return jit.cache_damage(exc) if jit is not None else None


def run_verb(verb: str, argv: list[str], *, restore_signals: bool = True) -> int:
    """Run one verb's main(argv) under the exit-status convention (module docstring); the signal
    handlers stay until its exit line is printed (a second Ctrl-C is ignored meanwhile), and
    after it unless restore_signals (_terminating_signals_raise)."""
    try:
        with _terminating_signals_raise(FirstSignalRaises(), restore_signals) as handler:
            return _exit_status(verb, argv, handler)
    except KeyboardInterrupt as exc:    # (Interrupted is one) it landed while the handlers went in
        return _interrupted_status(verb, exc)


def _interrupted_status(verb: str | None, exc: BaseException) -> int:
    """Print the one line of a command ended by a signal (forksim.cli._signals.interrupted_line);
    its exit status (128 + signum)."""
    line, code = interrupted_line(verb, exc)
    print(line, file=sys.stderr)
    return code


def _exit_status(verb: str, argv: list[str], handler: FirstSignalRaises | None = None) -> int:
    try:
        try:
            with _warnings_as_lines(verb), _stdout_named():
                mod = importlib.import_module(f"forksim.cli.{verb}")   # a signal during its imports is caught too
                code = int(mod.main(argv) or 0)
                swallowed = handler and (handler.raised or handler.pending)
                if swallowed:
                    raise swallowed         # the interrupt was swallowed on its way (a destructor, a callback)
                sys.stdout.flush()      # a failure names stdout (_NamedStdout)
            return code
        except (ForksimError, OSError, KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:
            interrupt = _interrupt_in(exc) or (handler and (handler.raised or handler.pending))
            if interrupt is not None:
                raise interrupt from None
            damaged = _kernel_cache_damage(exc)
            if damaged is not None:
                raise damaged from None     # numba's cache, not a bug: one line (a ForksimError)
            raise               # a bug: its traceback is kept
    except ForksimError as exc:
        # a library message names its context ("ride: --start-x-m ..."): not twice when that is the verb
        print(f"forksim {verb}: error: {str(exc).removeprefix(f'{verb}: ')}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:     # a full disk, a read-only folder, ...: the OS said no, in one line
        if exc.filename == STDOUT_NAME:
            _quiet_stdout()         # the interpreter's last flush would fail again, with a traceback
        print(f"forksim {verb}: error: {_os_error_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:    # Ctrl-C, or Interrupted (SIGTERM, SIGHUP)
        return _interrupted_status(verb, exc)
    except SystemExit as exc:   # argparse's --help (0), or a verb that exits itself
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)


def main(argv: list[str] | None = None, *, restore_signals: bool = True) -> int:
    """`forksim <argv>`: its exit status. The signal handlers a verb runs under come back out
    afterwards unless restore_signals is False (the command line's entry, which then ignores every
    signal until it exits)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return _dispatch(argv, restore_signals)
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt as exc:    # a signal before a verb's handlers went in (finding the verbs)
        return _interrupted_status(verb_of(argv), exc)


def _dispatch(argv: list[str], restore_signals: bool = True) -> int:
    if not argv:            # no verb: usage, so the usage goes to stderr (stdout is for results)
        print(_usage(), file=sys.stderr)
        return 2
    if argv[0] in ("-h", "--help"):
        print(_usage())
        sys.stdout.flush()
        return 0
    if argv[0] in ("-V", "--version"):
        import forksim
        print(f"forksim {forksim.__version__}")
        sys.stdout.flush()
        return 0
    verb, rest = argv[0], argv[1:]
    if verb not in verbs():
        print(f"forksim: error: {verb}: unknown verb; choose from {', '.join(verbs())}", file=sys.stderr)
        return 2
    return run_verb(verb, rest, restore_signals=restore_signals)


def entry() -> None:
    code = main(restore_signals=False)     # the verb's handler stays, dropping signals, until the next lines
    # The verb has returned and closed what it wrote: its status is decided. A signal that lands
    # now, in the interpreter's teardown, must not turn that exit into a death by signal (seen: a
    # finished ride ending -2 on a late Ctrl-C).
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    if code in {128 + s for s in SIGNALS}:
        # CPython marks an interrupt raised inside code that exec() runs from a string (dataclasses
        # build their methods so while a module imports) as unhandled, though the CLI caught it, and
        # ends the process by SIGINT instead of with this status (-2, not 130; measured: 2 exits in
        # 24 with Ctrl-C during the imports). An exec() of a string that completes clears the mark.
        exec("pass")
        # The interrupt may have landed inside a compiler's or a C library's objects (numba's
        # llvmlite mid-compile); their destructors then fail during the teardown and Python prints
        # "Exception ignored in ..." with a traceback after the one line. The verb has reported and
        # closed what it wrote; what the teardown drops is not the user's.
        sys.unraisablehook = lambda unraisable: None
    sys.exit(code)


if __name__ == "__main__":
    entry()
