"""The shipped tuned sets: `forksim compare --tuned`'s output, kept in the repository's `tuned/`.

    shipped_names()                    # ("auto-onset-tuned", "auto-tuned", "electronic-tuned", ...)
    shipped_params("linear-tuned")     # the params table `linear-tuned` rides with
    shipped_record("linear-tuned")     # the record of the tuning run that made it
    tuned_set_of("linear", params)     # "linear-tuned" when a ride's damper and params are that set's

Each set is `tuned/<name>.toml` (a params TOML: `forksim ride --fork linear --params
tuned/linear-tuned.toml`) with `tuned/<name>.record.json` beside it (seeds, objective,
constraints, evaluations, best value, the command), found with forksim.resources. They are
the output of one real `forksim compare --tuned` run (forksim.sweep.tuning), not numbers
written by hand; `forksim compare --damper linear-tuned` and `forksim ride --fork linear-tuned`
ride the shipped set.
"""

from __future__ import annotations

import json
from typing import Any

from forksim import resources, schema
from forksim.compare.dampers import base_damper, is_tuned
from forksim.errors import ParameterError

#: Suffix of a record beside its set (forksim.sweep.tuning.tuned_files writes the same names).
RECORD_SUFFIX = ".record.json"


def shipped_names() -> tuple[str, ...]:
    """The tuned sets this installation ships, sorted."""
    return tuple(n for n in resources.preset_names("tuned") if is_tuned(n))


def _path(name: str, suffix: str):
    if not is_tuned(name) or name not in shipped_names():
        raise ParameterError(f"damper '{name}': no shipped tuned set of that name; shipped: "
                             f"{', '.join(shipped_names()) or 'none'} (or run forksim compare --tuned)",
                             choices=shipped_names())
    return resources.folder("tuned") / f"{name}{suffix}"


def shipped_params(name: str) -> dict[str, Any]:
    """The params table of a shipped tuned set (checked: its damper builds with it)."""
    from forksim.fork.registry import make_damper

    path = _path(name, ".toml")
    data = schema.read_toml(path, error=ParameterError, what="tuned params file")
    make_damper(base_damper(name), data)
    return data


def shipped_record(name: str) -> dict[str, Any]:
    """The record of the tuning run that produced a shipped set."""
    path = _path(name, RECORD_SUFFIX)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ParameterError(f"{path}: unreadable tuning record ({e})") from None


def tuned_set_of(fork: str, params: Any) -> str | None:
    """The shipped tuned set a ride of damper `fork` with this params table rode (a log's `fork` and
    `params`, as `forksim ride --fork linear-tuned` records them: the set's damper and its table),
    or None: the set whose damper is `fork` and whose table is `params`, key for key."""
    if not isinstance(params, dict):
        return None
    for name in shipped_names():
        if base_damper(name) == fork and shipped_params(name) == params:
            return name
    return None
