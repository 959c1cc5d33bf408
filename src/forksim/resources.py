"""The files forksim ships: MJCF models, terrain presets, example sweeps, comparison scenarios and
the tuned damper sets (`forksim compare --tuned`'s output, each with its tuning record).

They live in the repository's top-level `models/`, `terrains/`, `sweeps/`, `scenarios/` and
`tuned/` folders; `src/forksim/data/` holds a link to each, so a wheel carries them inside the package
and an editable checkout finds the same folders. Everything is found through
`importlib.resources` on the installed package, never by walking up from a source file.

    resources.model_xml("bike")            # .../forksim/data/models/bike/bike.xml
    resources.preset_path("terrains", "square-edges")
    resources.preset_names("scenarios")
    resources.shipped("models/benchmark/scene.xml")   # that path, or the shipped file it names

`shipped` is the one rule for a path a user types: a relative path that does not exist but names
a shipped file by its repository path (models/..., terrains/..., sweeps/..., scenarios/...,
tuned/...) is that shipped file, so the README's examples run from any folder.
"""

from __future__ import annotations

import importlib.resources
import pathlib

from forksim.errors import ResourceError

#: The resource folders, each a top-level folder of the repository.
KINDS = ("models", "terrains", "sweeps", "scenarios", "tuned")


def folder(kind: str) -> pathlib.Path:
    """The installed folder of one kind of resource, as a filesystem path (MuJoCo and the TOML
    readers need real files; a wheel installs them unzipped)."""
    if kind not in KINDS:
        raise ValueError(f"resource kind must be one of {KINDS}, got {kind!r}")
    root = importlib.resources.files("forksim").joinpath("data", kind)
    path = pathlib.Path(str(root))
    if not path.is_dir():
        raise ResourceError(f"forksim's {kind}/ folder is missing from the installation ({path}); "
                            f"reinstall forksim")
    return path


def model_xml(name: str, file: str | None = None) -> pathlib.Path:
    """models/<name>/<file> (default <name>.xml): an MJCF file of a shipped model."""
    path = folder("models") / name / (file or f"{name}.xml")
    if not path.is_file():
        raise ResourceError(f"model {name!r}: {path} is missing from the installation; reinstall forksim")
    return path


def preset_names(kind: str) -> tuple[str, ...]:
    """Names (file stems) of the TOML presets of a kind, sorted."""
    return tuple(sorted(p.stem for p in folder(kind).glob("*.toml")))


def preset_path(kind: str, name: str) -> pathlib.Path | None:
    """The TOML preset `name` of a kind, or None when there is none of that name."""
    path = folder(kind) / f"{name}.toml"
    return path if path.is_file() else None


def shipped(path: str | pathlib.Path) -> pathlib.Path:
    """`path`, unless it is relative, names nothing and starts with a resource folder (KINDS):
    then the shipped file (or folder) of that repository path, when there is one. A file of the
    user's of that name always wins; `..` never leaves the resource folder."""
    p = pathlib.Path(path)
    parts = p.parts
    if p.is_absolute() or not parts or parts[0] not in KINDS or ".." in parts or p.exists():
        return p
    candidate = folder(parts[0]).joinpath(*parts[1:])
    return candidate if candidate.exists() else p
