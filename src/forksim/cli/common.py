"""What every verb's command line shares: a parser whose usage errors are one line and exit 2,
and flag types that check a value against the same rule the library holds it to.

    ap = Parser(prog="forksim ride", description=...)
    ap.add_argument("--speed-m-s", type=flag_type(RideConfig, "speed_m_s"), default=...)
    ap.add_argument("--travel-mm", type=flag_type(RideConfig, "travel_m", scale=1000.0))
    ap.add_argument("--seeds", type=integer(1, 100, why="..."))
    with resolving("--terrain"): ...      # an unknown preset name: usage, exit 2

A value of the wrong type or out of its range is refused while the command line is parsed,
naming the flag and the range in the flag's own units: `--travel-mm: must be in [60, 200],
got 500`. The dispatcher (forksim.cli.main) prints it as one line and exits 2.
"""

from __future__ import annotations

import argparse
import contextlib
from typing import Any, Callable

from forksim import schema
from forksim.errors import InputError, UsageError


class Parser(argparse.ArgumentParser):
    """argparse whose errors raise UsageError (one line, exit 2 through the dispatcher) instead of
    printing the usage block; --help still prints and exits 0."""

    def error(self, message: str):  # noqa: D401 - argparse API
        flag, problem = None, message
        if message.startswith("argument "):
            flag, _, problem = message[len("argument "):].partition(": ")
            flag = max(flag.split("/"), key=len)  # "-o/--out" -> "--out"
        elif message.startswith("unrecognized arguments: "):
            flag, problem = message[len("unrecognized arguments: "):], "unknown argument (see --help)"
        raise UsageError(problem, flag)


@contextlib.contextmanager
def resolving(flag: str):
    """While the value of `flag` is looked up by name (a preset, a damper, a params set): a name
    that is none of the known ones (an InputError with `choices`) is command-line usage, exit 2,
    naming the flag; a file the value names that turns out bad stays a run-time error (exit 1).

        with resolving("--terrain"):
            spec = config.terrain_spec()
    """
    try:
        yield
    except InputError as e:
        if e.choices is None:
            raise
        raise UsageError(str(e), flag) from None


def _number(text: str, integer: bool) -> float | int:
    try:
        return int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {'an integer' if integer else 'a number'}, "
                                         f"got {text!r}") from None


def flag_type(cls: Any, field: str, *, scale: float = 1.0) -> Callable[[str], Any]:
    """An argparse type for a flag that sets dataclass field `field` of `cls`, whose value the flag
    gives times `scale` (e.g. --travel-mm for travel_m: scale 1000). Returns the flag's value."""
    rule = schema.rule_of(cls, field)
    integer = rule.kind == "int"

    def parse(text: str):
        x = _number(text, integer)
        problem = rule.number_problem(float(x) / scale, scale)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return x

    parse.__name__ = field       # argparse names the type in some messages
    return parse


def number(lo: float | None = None, hi: float | None = None, *, gt: float | None = None,
           why: str = "") -> Callable[[str], float]:
    """An argparse type for a finite number in [lo, hi] (or > gt)."""
    rule = schema.Rule(ge=lo, le=hi, gt=gt, why=why)

    def parse(text: str) -> float:
        x = float(_number(text, False))
        problem = rule.number_problem(x)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return x

    parse.__name__ = "number"
    return parse


def integer(lo: int | None = None, hi: int | None = None, *, why: str = "") -> Callable[[str], int]:
    """An argparse type for an integer in [lo, hi]."""
    rule = schema.Rule(kind="int", ge=lo, le=hi, why=why)

    def parse(text: str) -> int:
        x = int(_number(text, True))
        problem = rule.number_problem(float(x))
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return x

    parse.__name__ = "integer"
    return parse


def only_with(args: argparse.Namespace, needed: str, defaults: dict[str, Any]) -> None:
    """Flags that act only together with the flag `needed` (each added with default None): one
    given without `needed` is refused as usage, naming it (it would change nothing, silently);
    one not given takes its value from `defaults`.

        only_with(args, "--video", {"--fps": 30.0, "--width-px": 640, "--height-px": 360})
    """
    given = getattr(args, _dest(needed)) is not None
    for flag, default in defaults.items():
        dest = _dest(flag)
        if getattr(args, dest) is None:
            setattr(args, dest, default)
        elif not given:
            raise UsageError(f"acts only with {needed}, which was not given; give {needed} or leave {flag} out",
                             flag)


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def check_fork(spec: str) -> None:
    """A --fork / --damper value the command line accepts: a built-in damper, a shipped tuned set
    (`linear-tuned`) or 'package.module:Class' naming a class or factory that exists; else the
    one-line error, listing the tuned sets too, that `resolving` makes usage (exit 2): the value
    names nothing. What the named module or class then does wrong is that file's content, run time
    (exit 1): a module that fails while importing is reported here, a damper that breaks the
    protocol by the registry when it is built."""
    from forksim.compare.dampers import base_damper, is_tuned
    from forksim.compare.tuned import shipped_names
    from forksim.errors import ParameterError
    from forksim.fork.registry import DAMPER_NAMES, check_spec, import_class

    choices = (*DAMPER_NAMES, *shipped_names())
    try:
        check_spec(base_damper(spec) if is_tuned(spec) else spec)
    except ParameterError:
        raise ParameterError(f"unknown damper '{spec}': expected one of {', '.join(DAMPER_NAMES)}, a shipped "
                             f"tuned set ({', '.join(shipped_names())}) or 'package.module:Class'",
                             choices=choices) from None
    if spec not in DAMPER_NAMES and not is_tuned(spec):
        import_class(spec, choices)
