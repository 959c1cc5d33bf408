"""One way to check every input: TOML files, configurations and flags, with one-line errors.

A dataclass field states its rule with `param(...)`: the kind of value (a number, an
integer, a string, a boolean, a [min, max] pair, a list of pairs, a nested table), its
bounds, its choices, and `why` a bound holds where it is not plain physics. The same
rule then checks

- a TOML table: `from_table(cls, table, ...)` refuses unknown and missing keys and values
  of the wrong type, converts (ints to floats, lists to tuples, tables to dataclasses);
- a constructed object: `check(obj, ...)` refuses non-finite values, values out of
  bounds and values not among the choices (called from `__post_init__`, so a value set
  in code is held to the same rule as one read from a file);
- a command-line flag: `forksim.cli.common.flag_type` turns a rule into an argparse
  type, in the flag's own units.

Every refusal is one line, "<source>: <key>: <problem>", raised as the caller's
`InputError` subclass with the three parts as fields. Files are read with
`read_toml` / `read_text` (one line for a missing, unreadable, binary, non-UTF-8 (UTF-16
named as such; UTF-8 with a byte-order mark is read), oversized, malformed or absurdly
nested file) and TOML is written with tomli-w (`dumps_toml`).
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import math
import pathlib
import re
import tomllib
from dataclasses import dataclass
from typing import Any

from forksim.errors import InputError

#: Largest input text file read, chosen: 16 MiB. The largest shipped TOML is a few kB and a
#: 10 000-row dyno CSV about 300 kB; past this a "config" is a wrong path (a log, a device).
MAX_TEXT_BYTES = 16 * 1024 * 1024

KINDS = ("float", "int", "str", "bool", "pair", "pairs", "table", "any")


@dataclass(frozen=True)
class Rule:
    """What one field accepts. Bounds apply to numbers and to both ends of a pair."""

    kind: str = "float"
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[Any, ...] | None = None
    optional: bool = False          # None is accepted (and means "not given")
    table: type | None = None       # kind "table": the dataclass the table becomes
    why: str = ""                   # the reason for a bound that is a choice, not physics
    doc: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"schema rule kind must be one of {KINDS}, got {self.kind!r}")

    def shown(self, x: float) -> str:
        """A number as a message shows it (integers whole; a Python int exactly, 2^63 - 1 not 9.22e18)."""
        if isinstance(x, int) and not isinstance(x, bool):
            return str(x)
        return str(int(x)) if self.kind == "int" and math.isfinite(x) and x == int(x) else f"{x:g}"

    def bounds_text(self, scale: float = 1.0) -> str:
        """The bounds in words, e.g. "in [0.05, 0.45]" or "> 0" (values multiplied by `scale`)."""
        lo = self.ge if self.ge is not None else self.gt
        hi = self.le if self.le is not None else self.lt
        if lo is not None and hi is not None:
            left = "[" if self.ge is not None else "("
            right = "]" if self.le is not None else ")"
            return f"in {left}{self.shown(_times(lo, scale))}, {self.shown(_times(hi, scale))}{right}"
        for op, b in ((">", self.gt), (">=", self.ge), ("<=", self.le), ("<", self.lt)):
            if b is not None:
                return f"{op} {self.shown(_times(b, scale))}"
        return ""

    def number_problem(self, x: float, scale: float = 1.0) -> str | None:
        """Why the number x (in SI; shown times `scale`) is refused, or None."""
        if not math.isfinite(x):
            return f"must be finite, got {x * scale}"
        ok = ((self.gt is None or x > self.gt) and (self.ge is None or x >= self.ge)
              and (self.le is None or x <= self.le) and (self.lt is None or x < self.lt))
        if ok:
            return None
        reason = f" ({self.why})" if self.why else ""
        return f"must be {self.bounds_text(scale)}, got {self.shown(_times(x, scale))}{reason}"

    def problem(self, value: Any) -> str | None:
        """Why a value of this field is refused (type, finiteness, bounds, choices), or None."""
        if value is None:
            return None if self.optional else "missing (required)"
        if self.kind in ("float", "int"):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"must be a number, got {_shown(value)}"
            if self.kind == "int" and not isinstance(value, int):
                return f"must be an integer, got {_shown(value)}"
            if self.choices is None:
                return self.number_problem(float(value))
        elif self.kind == "str" and not isinstance(value, str):
            return f"must be a string, got {_shown(value)}"
        elif self.kind == "bool" and not isinstance(value, bool):
            return f"must be true or false, got {_shown(value)}"
        elif self.kind == "pair":
            if not (isinstance(value, (tuple, list)) and len(value) == 2
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
                return f"must be a [min, max] pair of numbers, got {_shown(value)}"
            for v in value:
                p = self.number_problem(float(v))
                if p:
                    return p
            if value[0] > value[1]:
                return f"min must be <= max, got [{value[0]:g}, {value[1]:g}]"
        elif self.kind == "pairs":
            if not (isinstance(value, (tuple, list)) and all(
                    isinstance(p, (tuple, list)) and len(p) == 2
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p) for p in value)):
                return f"must be a list of [number, number] pairs, got {_shown(value)}"
            bad = [v for p in value for v in p if not math.isfinite(v)]
            if bad:
                return f"must hold finite numbers, got {bad[0]}"
        if self.choices is not None and value not in self.choices:
            return f"must be one of {', '.join(map(str, self.choices))}, got {_shown(value)}"
        return None


def _times(x: float, scale: float) -> float:
    """x in the flag's units; an int unscaled stays an int (exact in messages)."""
    return x if scale == 1.0 else x * scale


def _shown(value: Any) -> str:
    """A value as a message shows it: its type and a short repr."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}" if not isinstance(value, (int, float)) or isinstance(value, bool) \
        else text


def param(default: Any = dataclasses.MISSING, *, kind: str = "float", gt: float | None = None,
          ge: float | None = None, le: float | None = None, lt: float | None = None,
          choices: tuple[Any, ...] | None = None, optional: bool = False, table: type | None = None,
          why: str = "", doc: str = "") -> Any:
    """A dataclass field carrying its Rule (read by `from_table`, `check` and the CLI's flags)."""
    rule = Rule(kind, gt, ge, le, lt, choices, optional, table, why, doc)
    return dataclasses.field(default=default, metadata={"rule": rule})


def rule_of(cls_or_obj: Any, name: str) -> Rule:
    """The Rule of field `name` of a dataclass (or instance)."""
    for f in dataclasses.fields(cls_or_obj):
        if f.name == name and "rule" in f.metadata:
            return f.metadata["rule"]
    raise KeyError(f"{getattr(cls_or_obj, '__name__', type(cls_or_obj).__name__)} has no checked field {name!r}")


def rules(cls_or_obj: Any) -> dict[str, Rule]:
    """Every checked field's Rule, in field order."""
    return {f.name: f.metadata["rule"] for f in dataclasses.fields(cls_or_obj) if "rule" in f.metadata}


def check(obj: Any, *, error: type[InputError], source: str, where: str = "") -> None:
    """Refuse any checked field of `obj` that breaks its rule (nested tables too, under their key)."""
    prefix = f"{where}." if where else ""
    for name, rule in rules(obj).items():
        value = getattr(obj, name)
        p = rule.problem(value)
        if p:
            raise error(source=source, key=prefix + name, problem=p)
        if rule.kind == "table" and value is not None:
            check(value, error=error, source=source, where=prefix + name)


def _convert(rule: Rule, value: Any, *, error: type[InputError], source: str, key: str) -> Any:
    """A TOML value for `rule`: type-checked, ints to floats, lists to tuples, tables built."""
    if value is None:
        return None
    if rule.kind == "table":
        if rule.table is None:
            raise AssertionError(f"rule of {key} has kind 'table' but no table class")
        return from_table(rule.table, value, error=error, source=source, where=key)
    if rule.kind in ("float", "int", "str", "bool", "pair", "pairs"):
        # type only here; bounds are the constructor's (check), so code and files share them
        typed = dataclasses.replace(rule, gt=None, ge=None, le=None, lt=None, choices=None, optional=True)
        p = typed.problem(value)
        if p:
            raise error(source=source, key=key, problem=p)
    if rule.kind == "float":
        return float(value)
    if rule.kind == "pair":
        return (float(value[0]), float(value[1]))
    if rule.kind == "pairs":
        return tuple((float(a), float(b)) for a, b in value)
    return value


def from_table(cls: type, table: Any, *, error: type[InputError], source: str, where: str = "",
               extra: tuple[str, ...] = (), defaults: dict[str, Any] | None = None,
               build: bool = True) -> Any:
    """Dataclass `cls` from a TOML table: unknown and missing keys and wrong types refused.

    `extra`: keys the caller handles itself (left out of the result); `defaults`: values for
    keys the table does not give. Returns the object (its own checks run, and a refusal is
    re-located to `source` and `where`), or with build=False the keyword arguments.
    """
    if not isinstance(table, dict):
        raise error(source=source, key=where or "(top level)", problem=f"must be a table, got {_shown(table)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and "rule" in f.metadata}
    prefix = f"{where}." if where else ""
    known = set(fields) | set(extra)
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(str(key), sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise error(source=source, key=prefix + str(key),
                        problem=f"unknown key{hint}; allowed: {', '.join(sorted(known))}")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        rule: Rule = f.metadata["rule"]
        if name in table:
            kwargs[name] = _convert(rule, table[name], error=error, source=source, key=prefix + name)
        elif defaults and name in defaults:
            kwargs[name] = defaults[name]
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise error(source=source, key=prefix + name, problem="missing (required)")
    if not build:
        return kwargs
    try:
        return cls(**kwargs)
    except InputError as e:
        raise e.at(source, where) from None


# ---- files ----------------------------------------------------------------------------------

def read_text(path: str | pathlib.Path, *, error: type[InputError], what: str = "file",
              max_bytes: int = MAX_TEXT_BYTES) -> str:
    """A UTF-8 text file's content; one line naming the file for anything else."""
    p = pathlib.Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(max_bytes + 1)
    except FileNotFoundError:
        raise error(source=str(p), problem=f"{what} not found") from None
    except IsADirectoryError:
        raise error(source=str(p), problem=f"is a folder, expected a {what}") from None
    except OSError as exc:
        raise error(source=str(p), problem=f"cannot read {what}: {exc.strerror or exc}") from None
    if len(raw) > max_bytes:
        raise error(source=str(p), problem=f"larger than {max_bytes // (1024 * 1024)} MiB; "
                                           f"not a {what} (a wrong path?)")
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise error(source=str(p), problem=f"UTF-16 text (it starts with UTF-16's byte-order mark); save the "
                                           f"{what} as UTF-8")
    if raw.startswith(b"\xef\xbb\xbf"):   # UTF-8 with the byte-order mark some editors write: still UTF-8
        raw = raw[3:]
    nul = raw.find(b"\0")
    if nul >= 0:
        raise error(source=str(p), problem=f"binary data (a NUL byte at offset {nul}), expected a {what} "
                                           f"as UTF-8 text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(source=str(p), problem=f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                                           f"{exc.start}); save the {what} as UTF-8") from None


def loads_toml(text: str, *, error: type[InputError], source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        try:
            duplicate = _duplicate_key(text, str(exc))
        except (tomllib.TOMLDecodeError, ValueError, SyntaxError):   # a key this reading misses
            duplicate = None
        if duplicate is not None:
            key, line = duplicate
            raise error(source=source, key=key, problem=f"given twice (the second time at line {line}); TOML "
                                                        f"allows each key and table once") from None
        raise error(source=source, key="(syntax)", problem=f"invalid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise error(source=source, key="(syntax)", problem="arrays or tables nested too deeply to be a "
                                                          "configuration") from None


#: tomllib's messages for a key or table given twice (Python 3.11-3.13; they name no key, or not
#: in dotted form) and where they stand: "(at line L, column C)".
_TWICE = re.compile(r"^(?:Cannot overwrite a value|Cannot declare \((?P<declared>.*)\) twice|"
                    r"Duplicate inline table key '(?P<inline>[^']*)') \(at line (?P<line>\d+), column \d+\)$")
_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*')"""
_KEY = rf"{_KEY_PART}(?:\s*\.\s*{_KEY_PART})*"
_HEADER = re.compile(rf"^\s*\[\[?\s*(?P<key>{_KEY})\s*\]\]?")
_ASSIGNED = re.compile(rf"^\s*(?P<key>{_KEY})\s*=")


def _dotted(key_text: str) -> list[str]:
    """A TOML key as written (bare, quoted, dotted) as its parts, read by tomllib itself."""
    parts, table = [], tomllib.loads(f"{key_text} = 0")
    while isinstance(table, dict):
        (name, table), = table.items()
        parts.append(name)
    return parts


def _duplicate_key(text: str, message: str) -> tuple[str, int] | None:
    """(the dotted key, its line) when tomllib refused `text` for a key or table given twice."""
    m = _TWICE.match(message)
    if m is None:
        return None
    line_no = int(m["line"])
    if m["declared"] is not None:                       # a [table] declared twice: tomllib names it
        return ".".join(ast.literal_eval(f"({m['declared']})")), line_no
    lines = text.splitlines()
    line = lines[line_no - 1] if 0 < line_no <= len(lines) else ""
    header = _HEADER.match(line)
    if header is not None:                              # [a.b] where a.b is already a value
        return ".".join(_dotted(header["key"])), line_no
    assigned = _ASSIGNED.match(line)
    if assigned is None:
        return None
    table: list[str] = []                               # the [table] the line is in
    for k in range(line_no - 2, -1, -1):
        h = _HEADER.match(lines[k])
        if h is not None:
            table = _dotted(h["key"])
            if lines[k].lstrip().startswith("[["):      # one of an array's tables: which one
                table = [*table[:-1], f"{table[-1]}[{_array_index(lines[:k + 1], table)}]"]
            break
    inline = [m["inline"]] if m["inline"] is not None else []
    return ".".join([*table, *_dotted(assigned["key"]), *inline]), line_no


def _array_index(lines: list[str], key: list[str]) -> int:
    """The index, in its array, of the [[key]] table whose header is the last of `lines`: the
    [[key]] headers before it, counted from its parent table's last header."""
    n = 0
    for line in lines:
        h = _HEADER.match(line)
        if h is None:
            continue
        parts = _dotted(h["key"])
        if parts == key and line.lstrip().startswith("[["):
            n += 1
        elif len(parts) < len(key) and key[:len(parts)] == parts:    # a new parent: a new array
            n = 0
    return n - 1


def read_toml(path: str | pathlib.Path, *, error: type[InputError], what: str = "TOML file") -> dict[str, Any]:
    """A TOML file parsed to plain data; one line naming the file for any problem with it."""
    return loads_toml(read_text(path, error=error, what=what), error=error, source=str(path))


def plain_toml(data: Any) -> Any:
    """Data as TOML can hold it: None dropped (TOML has no null), tuples to lists, recursively."""
    if isinstance(data, dict):
        return {str(k): plain_toml(v) for k, v in data.items() if v is not None}
    if isinstance(data, (list, tuple)):
        return [plain_toml(v) for v in data]
    return data


def dumps_toml(data: dict[str, Any], header: str = "") -> str:
    """TOML text for plain data (tomli-w); `header` becomes leading comment lines."""
    import tomli_w

    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return comment + tomli_w.dumps(plain_toml(data))
