"""The exceptions forksim raises for problems a user can fix, and the exit status each means.

The CLI catches `ForksimError`, prints its message as one line
("forksim <verb>: error: <message>") and exits with the error's `exit_code`:
2 for command-line usage (`UsageError`), 1 for everything found at run time.
Anything else is a bug and keeps its traceback. Each exception carries its data
as fields (where the problem is and what it is), so code that catches one can
re-locate it (`InputError.at`) or read it without parsing the message.
"""

from __future__ import annotations

import os


class ForksimError(Exception):
    """Base class: a user-facing problem with a one-line explanation."""

    #: the CLI's exit status for this error: 1, a problem found at run time
    exit_code = 1


class InputError(ForksimError, ValueError):
    """A value in a file, a configuration or an argument is wrong.

    Built either from one message, or from its parts: `source` (the file or object
    the value came from), `key` (the dotted key inside it) and `problem` (what was
    expected and what arrived); the message is then "<source>: <key>: <problem>".
    `choices` is set when the value was a name that is none of these known names (an
    unknown preset or damper): given on a command line, that is usage (exit 2).
    """

    def __init__(self, message: str | None = None, *, source: str | None = None, key: str | None = None,
                 problem: str | None = None, choices: tuple[str, ...] | None = None):
        self.source, self.key, self.problem = source, key, problem
        self.choices = None if choices is None else tuple(choices)
        if message is None:
            message = ": ".join(part for part in (source, key, problem) if part)
        super().__init__(message)

    def at(self, source: str, prefix: str = "") -> "InputError":
        """The same problem re-located: found in `source`, under key prefix `prefix`."""
        if self.problem is None:        # a plain message: keep it whole behind the new source
            return type(self)(f"{source}: {prefix + ': ' if prefix else ''}{self}")
        key = ".".join(k for k in (prefix, self.key) if k) or None
        return type(self)(source=source, key=key, problem=self.problem)


class ParameterError(InputError):
    """A parameter is missing, unknown, non-finite or out of its bounds."""


class TerrainError(InputError):
    """A terrain preset or generated profile is malformed."""


class UsageError(ForksimError):
    """The command line itself is wrong: an unknown flag, a missing argument, a flag value of
    the wrong type or out of its range. Exit status 2, as argparse and POSIX tools use."""

    exit_code = 2

    def __init__(self, problem: str, flag: str | None = None):
        self.flag, self.problem = flag, problem
        super().__init__(f"{flag}: {problem}" if flag else problem)


class OutputError(ForksimError):
    """An output path cannot be used: it is one of the command's inputs, its parent is a file,
    or its folder cannot be written."""

    def __init__(self, path: str, problem: str):
        self.path, self.problem = path, problem
        super().__init__(f"{path}: {problem}")


class CalibrationError(ForksimError):
    """A fit missed its targets by more than the tolerance."""

    def __init__(self, problem: str, *, evaluations: int, worst_residual: float | None):
        self.problem, self.evaluations, self.worst_residual = problem, evaluations, worst_residual
        super().__init__(problem)


class ResourceError(ForksimError):
    """A file forksim ships (a model, a preset) is missing: the installation is incomplete."""


class LogError(ForksimError):
    """An MCAP log cannot be read, is truncated, or lacks a channel; or a log cannot be written.

    problem: what is wrong; path: the log (or folder) it is about, when there is one (the message
    is then "<path>: <problem>"). A problem with no file (a writer called out of order, bad
    metadata handed to it) has path None."""

    def __init__(self, problem: str, *, path: str | os.PathLike | None = None):
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(problem if self.path is None else f"{self.path}: {problem}")


class SimulationDiverged(ForksimError):
    """The simulation left its physical envelope (non-finite or runaway state).

    time_s: simulated time of the failure; cause: what was seen; component: the part that
    failed (e.g. "damper", "air spring", "MuJoCo"), when known; telemetry: what was
    simulated before the failure, for diagnosis (the ride sets it). damper and damper_force_n:
    the fork's damper (its spec, `mypkg.dampers:MyDamper`) and the last force it gave, when the
    ride's fork ran away (a damper whose force has the wrong sign or size drives the fork out of
    its travel before any number is non-finite): the one line names them. log_path: where the ride's
    log of the steps before the failure was kept (`logs/x.partial.mcap`), None when it wrote none
    (the CLI names it on stdout, so the line does not)."""

    def __init__(self, time_s: float, cause: str, component: str | None = None, *, telemetry=None,
                 damper: str | None = None, damper_force_n: float | None = None,
                 log_path: str | os.PathLike | None = None):
        self.time_s, self.cause, self.component = time_s, cause, component
        self.telemetry = telemetry
        self.damper, self.damper_force_n = damper, damper_force_n
        self.log_path = None if log_path is None else str(log_path)
        super().__init__(self._message())

    def _message(self) -> str:
        where = f"{self.component}: " if self.component else ""
        return f"simulation diverged at t = {self.time_s:.4f} s: {where}{self.cause}{self._damper_text()}"

    def _damper_text(self) -> str:
        if self.damper is None:
            return ""
        force = "" if self.damper_force_n is None else f", whose last force was {self.damper_force_n:.4g} N"
        return f" (damper {self.damper}{force})"


class RiderCrashed(SimulationDiverged):
    """The ride ended in a crash: the bike fell over or flipped (the kernel's lean and pitch
    limits). The numbers are sound, the rider is down; it is a SimulationDiverged so that every
    caller ends the ride the same way (its log's outcome is `diverged`, with this cause)."""

    def _message(self) -> str:
        return f"the rider crashed at t = {self.time_s:.4f} s: {self.cause}"


class DamperError(ForksimError):
    """A fork damper (typically a user's plugin) failed during a ride: a member raised, or its
    output broke the Damper protocol. damper: its class (module:Class); time_s: the step's
    simulated time; cause: what went wrong; telemetry: what the ride simulated up to then;
    log_path: where the ride's log of the steps before the failure was kept (its partial name,
    `logs/x.partial.mcap`), None when the ride wrote no log."""

    def __init__(self, damper: str, time_s: float, cause: str, *, telemetry: dict | None = None,
                 log_path: str | os.PathLike | None = None):
        self.damper = damper
        self.time_s = time_s
        self.cause = cause
        self.telemetry = telemetry
        self.log_path = None if log_path is None else str(log_path)
        kept = f"; the log so far: {self.log_path}" if self.log_path is not None else ""
        super().__init__(f"damper {damper} failed at t = {time_s:.4f} s: {cause}{kept}")


class Interrupted(KeyboardInterrupt):
    """A termination signal (SIGTERM, SIGHUP) turned into an exception, so that whatever is open
    closes as it does for Ctrl-C; the CLI exits with 128 + signum (143 for SIGTERM)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"signal {signum}")
