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
import re
from collections.abc import Sequence
from typing import Any, Callable

from forksim import schema
from forksim.errors import InputError, UsageError
from forksim.outputs import EMPTY_VALUE


#: A command-line word that is a value, never a flag: a minus followed by a digit or a point
#: (-5, -1e30, -.5, -5,1e9), or a negative infinity or NaN spelled out (-inf, -Infinity, -NaN,
#: -inf,3 in a list).
#: No forksim flag starts so; argparse alone takes only plain negative numbers (-5, -0.5) as
#: values and reads -1e30, -5,1e9 or -inf as an unknown flag or a missing value.
NEGATIVE_VALUE = re.compile(r"-(?:\.?[0-9]|(?:inf|infinity|nan)(?:$|[,:]))", re.IGNORECASE)

#: What a number flag takes: a plain decimal literal, ASCII digits with an optional sign, point
#: and exponent, or inf / infinity / nan spelled out (any case). Python's float() and int() take
#: more (3_0 as 30, the full-width digit ３ as 3, surrounding spaces): a value a reader would not
#: read as that number is refused, as 0x10 is.
DECIMAL = re.compile(r"[+-]?(?:(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)",
                     re.IGNORECASE)
INTEGER = re.compile(r"[+-]?[0-9]+")


def attach_negative_values(argv: Sequence[str]) -> list[str]:
    """`argv` with each word that is a negative value (NEGATIVE_VALUE) joined to the flag before it
    (`--start-unix-s -1e30` -> `--start-unix-s=-1e30`), so that it reaches the flag's own range
    check whatever its form. A flag that takes no value then says so; words after `--` are kept."""
    out: list[str] = []
    for i, word in enumerate(argv):
        if word == "--":
            return out + list(argv[i:])
        prev = out[-1] if out else ""
        if (NEGATIVE_VALUE.match(word) and prev.startswith("-") and "=" not in prev
                and not NEGATIVE_VALUE.match(prev) and prev != "-"):
            out[-1] = f"{prev}={word}"
        else:
            out.append(word)
    return out


class Parser(argparse.ArgumentParser):
    """argparse whose errors raise UsageError (one line, exit 2 through the dispatcher) instead of
    printing the usage block; --help still prints and exits 0. A negative value reaches its flag
    however it is written (attach_negative_values): `--speeds-m-s -5,1e9` as `--speeds-m-s=-5,1e9`."""

    def add_argument(self, *names, **kwargs):  # noqa: D401 - argparse API
        return super().add_argument(*names, **_not_empty(kwargs))

    def add_argument_group(self, *args, **kwargs):  # noqa: D401 - argparse API
        group = super().add_argument_group(*args, **kwargs)
        plain = group.add_argument
        group.add_argument = lambda *names, **kw: plain(*names, **_not_empty(kw))
        return group

    def parse_known_args(self, args=None, namespace=None):  # noqa: D401 - argparse API
        import sys

        words = sys.argv[1:] if args is None else args
        return super().parse_known_args(attach_negative_values(list(words)), namespace)

    def error(self, message: str):  # noqa: D401 - argparse API
        flag, problem = None, message
        if message.startswith("argument "):
            flag, _, problem = message[len("argument "):].partition(": ")
            flag = max(flag.split("/"), key=len)  # "-o/--out" -> "--out"
        elif message.startswith("unrecognized arguments: "):
            flag, problem = message[len("unrecognized arguments: "):], "unknown argument (see --help)"
        raise UsageError(problem, flag)


def not_empty(text: str) -> str:
    """The type of every flag whose value is text (a path, a name): an empty one names nothing, and
    a verb that tests `if args.out:` would otherwise drop it silently."""
    if text == "":
        raise argparse.ArgumentTypeError(EMPTY_VALUE)
    return text


def input_path(text: str) -> str:
    """The type of every flag that names an input file which may be a shipped one (a model, a
    terrain, a sweep, a scenario, a params set): `not_empty`, then forksim.resources.shipped (a
    relative path that names nothing here but names a shipped file is that file)."""
    from forksim import resources

    return str(resources.shipped(not_empty(text)))


def _not_empty(kwargs: dict) -> dict:
    """add_argument's keywords, with `not_empty` as the type of a flag that stores its text as given."""
    if kwargs.get("type") is None and kwargs.get("action", "store") in ("store", "append"):
        return {**kwargs, "type": not_empty}
    return kwargs


@contextlib.contextmanager
def resolving(flag: str):
    """While the value of `flag` is looked up by name (a preset, a damper, a params set): a name
    that is none of the known ones (an InputError with `choices`) is command-line usage, exit 2,
    naming the flag (in the place of the error's own source and key); a file the value names that
    turns out bad stays a run-time error (exit 1).

        with resolving("--terrain"):
            spec = config.terrain_spec()
    """
    try:
        yield
    except InputError as e:
        if e.choices is None:
            raise
        # the flag is where the name was given: it takes the place of the error's source and key
        raise UsageError(e.problem if e.problem is not None else str(e), flag) from None


def parse_number(text: str, integer: bool = False) -> float | int:
    """The number a flag's value `text` is (DECIMAL, or INTEGER when `integer`), else the
    ArgumentTypeError argparse shows as `--flag: expected a number, got '3_0'`. Every number a
    command line gives goes through here, lists' items too."""
    if (INTEGER if integer else DECIMAL).fullmatch(text):
        return int(text) if integer else float(text)
    raise argparse.ArgumentTypeError(f"expected {'an integer' if integer else 'a number'}, got {text!r}")


def flag_type(cls: Any, field: str, *, scale: float = 1.0) -> Callable[[str], Any]:
    """An argparse type for a flag that sets dataclass field `field` of `cls`, whose value the flag
    gives times `scale` (e.g. --travel-mm for travel_m: scale 1000). Returns the flag's value."""
    rule = schema.rule_of(cls, field)
    integer = rule.kind == "int"

    def parse(text: str):
        x = parse_number(text, integer)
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
        x = float(parse_number(text))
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
        x = int(parse_number(text, True))
        problem = rule.number_problem(x)        # as an int: 2^63 is not rounded onto a bound
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return x

    parse.__name__ = "integer"
    return parse


def workers() -> Callable[[str], int]:
    """The argparse type of --workers (compare, sweep): local processes, 1..max_workers()."""
    from forksim.parallel.executors import WORKERS_WHY, max_workers

    return integer(1, max_workers(), why=WORKERS_WHY)


def dask_address(text: str) -> str:
    """The argparse type of --dask (compare, sweep): a scheduler address (forksim.parallel.executors.
    address_problem); a malformed one is usage, before anything connects or is made."""
    from forksim.parallel.executors import address_problem

    problem = address_problem(not_empty(text))
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text


@contextlib.contextmanager
def dask_client(address: str | None):
    """The --dask scheduler's client, connected before the verb makes its output folder: a missing
    'cluster' extra or a scheduler that does not answer refuses the run with nothing made. None
    without --dask. Closed on leaving.

        with dask_client(args.dask) as client:
            out = outputs.output_dir(...)
            run_sweep(spec, out, client=client, ...)
    """
    if address is None:
        yield None
        return
    from forksim.parallel.executors import DaskExecutor

    executor = DaskExecutor(address)
    try:
        yield executor.client
    finally:
        executor.close()


def only_with(args: argparse.Namespace, needed: str | Sequence[str], defaults: dict[str, Any]) -> None:
    """Flags that act only together with the flag `needed`, or with any of several (each added
    with default None; a switch with action="store_true", default=None): one given without
    `needed` is refused as usage, naming both (it would change nothing, silently); one not given
    takes its value from `defaults`.

        only_with(args, "--video", {"--fps": 30.0, "--width-px": 640, "--height-px": 360})
        only_with(args, ("--plot", "--video", "--against"), {"--high-speed-split-mm-s": 200.0})
    """
    needs = (needed,) if isinstance(needed, str) else tuple(needed)
    given = any(given_flag(args, n) for n in needs)
    named = " or ".join(needs)
    for flag, default in defaults.items():
        dest = _dest(flag)
        if getattr(args, dest) is None:
            setattr(args, dest, default)
        elif not given:
            were = "was" if len(needs) == 1 else "were"
            raise UsageError(f"acts only with {named}, which {were} not given; give {named} or leave {flag} out",
                             flag)


def exclusive(args: argparse.Namespace, flag: str, other: str, why: str) -> None:
    """Two flags that contradict each other: both given is usage, naming both and `why`.

        exclusive(args, "--quick", "--seeds", "--quick is one seed per scenario")
    """
    if given_flag(args, flag) and given_flag(args, other):
        raise UsageError(f"excludes {other} ({why}); give one of them", flag)


def given_flag(args: argparse.Namespace, flag: str) -> bool:
    """Whether `flag` was given: its value is not its "absent" default (None, False, an empty list)."""
    value = getattr(args, _dest(flag))
    return value is not None and value is not False and value != []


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
