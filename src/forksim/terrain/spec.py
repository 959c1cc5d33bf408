"""Terrain specifications: the frozen dataclasses a preset TOML file becomes, and their checks.

A spec says what the course is (length, grid, background roughness, features
in order along the course); `forksim.terrain.generate` turns it and a seed
into heights. Every check raises `TerrainError("<file>: <key>: <problem>")`
so a user sees, on one line, which file and key is wrong and why. The keys
are documented in docs/terrain.md.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from dataclasses import dataclass, field
from typing import Any, ClassVar

from forksim import resources, schema
from forksim.errors import TerrainError
from forksim.schema import param
from forksim.terrain.iso8608 import ISO_CLASSES


# ---- roughness -------------------------------------------------------------------------------

# Band defaults, chosen: 0.05 cycle/m (20 m wavelength) because longer waves are
# ridden as grade, not felt as roughness, by a bike at walking-to-riding speed
# (0.25 Hz at 5 m/s); 10 cycle/m (10 cm wavelength) because a 29 in tire's
# contact patch (~8-10 cm at 1.6 bar) swallows shorter waves. ISO 8608 itself fits
# 0.011-2.83 cycle/m; above 2.83 the w = 2 line is an extrapolation (documented).
DEFAULT_N_MIN_CYCLES_M = 0.05
DEFAULT_N_MAX_CYCLES_M = 10.0
# Cosine fade-in/out of a rough section, chosen: 2 m, about three wheel
# diameters, so a section boundary is no edge of its own.
DEFAULT_TAPER_M = 2.0


@dataclass(frozen=True)
class RoughnessSpec:
    """ISO 8608 roughness of the whole course (between run-in and run-out)."""

    iso_class: str = param(kind="str", choices=ISO_CLASSES, doc="ISO 8608 class letter A-H")
    n_min_cycles_m: float = param(DEFAULT_N_MIN_CYCLES_M, gt=0.0, doc="lowest spatial frequency, cycle/m")
    n_max_cycles_m: float = param(DEFAULT_N_MAX_CYCLES_M, gt=0.0, doc="highest spatial frequency, cycle/m")
    taper_m: float = param(DEFAULT_TAPER_M, ge=0.0, doc="cosine fade at each end of the rough section, m")


# ---- features --------------------------------------------------------------------------------

@dataclass(frozen=True)
class SquareEdge:
    """A square-edged bump: a vertical step up of height_m, flat for length_m, a vertical step down."""

    kind: ClassVar[str] = "square_edge"
    at_m: float = param(ge=0.0, doc="course position of the up-step, m")
    height_m: float = param(gt=0.0, le=1.0, doc="edge height, m")
    length_m: float = param(gt=0.0, doc="length of the raised top, m")

    @property
    def end_m(self) -> float:
        return self.at_m + self.length_m


@dataclass(frozen=True)
class StepUp:
    """A vertical step up of height_m; the course stays up."""

    kind: ClassVar[str] = "step_up"
    at_m: float = param(ge=0.0, doc="course position of the step, m")
    height_m: float = param(gt=0.0, le=1.0, doc="step height, m")

    @property
    def end_m(self) -> float:
        return self.at_m


@dataclass(frozen=True)
class StepDown:
    """A vertical step down of height_m; the course stays down."""

    kind: ClassVar[str] = "step_down"
    at_m: float = param(ge=0.0, doc="course position of the step, m")
    height_m: float = param(gt=0.0, le=1.0, doc="step height, m")

    @property
    def end_m(self) -> float:
        return self.at_m


@dataclass(frozen=True)
class Drop:
    """A vertical drop of height_m off a lip, to flat or onto a landing slope."""

    kind: ClassVar[str] = "drop"
    at_m: float = param(ge=0.0, doc="course position of the lip, m")
    height_m: float = param(gt=0.0, le=3.0, doc="vertical drop height, m")
    landing_grade_pct: float = param(0.0, ge=0.0, le=100.0, doc="downward grade of the landing, %")
    landing_length_m: float = param(0.0, ge=0.0, doc="length of the landing slope, m (0 = to flat)")

    @property
    def end_m(self) -> float:
        return self.at_m + self.landing_length_m


@dataclass(frozen=True)
class Climb:
    """A climb at grade_pct over length_m, easing in and out over transition_m."""

    kind: ClassVar[str] = "climb"
    at_m: float = param(ge=0.0, doc="course position where the climb starts, m")
    length_m: float = param(gt=0.0, doc="horizontal length, m")
    grade_pct: float = param(gt=0.0, le=100.0, doc="grade, % (rise/run * 100)")
    # Chosen: 2 m, a gentle vertical curve (the grade changes at ~3.5 %/m for 7 %).
    transition_m: float = param(2.0, ge=0.0, doc="length of each linear grade ramp at the ends, m")

    @property
    def end_m(self) -> float:
        return self.at_m + self.length_m


@dataclass(frozen=True)
class Descent(Climb):
    """A descent at grade_pct (a positive number) over length_m."""

    kind: ClassVar[str] = "descent"


@dataclass(frozen=True)
class RockGarden:
    """A rougher section (its own ISO class, replacing the background) plus optional rocks."""

    kind: ClassVar[str] = "rock_garden"
    at_m: float = param(ge=0.0, doc="course position where the section starts, m")
    length_m: float = param(gt=0.0, doc="section length, m")
    iso_class: str = param(kind="str", choices=ISO_CLASSES, doc="ISO 8608 class of the section")
    n_min_cycles_m: float = param(DEFAULT_N_MIN_CYCLES_M, gt=0.0, doc="lowest spatial frequency, cycle/m")
    n_max_cycles_m: float = param(DEFAULT_N_MAX_CYCLES_M, gt=0.0, doc="highest spatial frequency, cycle/m")
    taper_m: float = param(DEFAULT_TAPER_M, ge=0.0, doc="cosine crossfade at each end, m")
    rocks_per_m: float = param(0.0, ge=0.0, le=20.0, doc="mean number of rocks per metre (Poisson)")
    rock_height_m: tuple[float, float] = param((0.04, 0.12), kind="pair", gt=0.0, le=1.0,
                                            doc="[min, max] rock height, m (uniform)")
    rock_length_m: tuple[float, float] = param((0.15, 0.45), kind="pair", gt=0.0, le=5.0,
                                            doc="[min, max] rock length along the course, m (uniform)")
    rock_shape: str = param("mixed", kind="str", choices=("rounded", "rectangular", "mixed"),
                         doc="half-ellipse, box, or each rock either with probability 1/2")

    @property
    def end_m(self) -> float:
        return self.at_m + self.length_m

    @property
    def roughness(self) -> RoughnessSpec:
        return RoughnessSpec(self.iso_class, self.n_min_cycles_m, self.n_max_cycles_m, self.taper_m)


FeatureSpec = SquareEdge | StepUp | StepDown | Drop | Climb | Descent | RockGarden
FEATURE_KINDS: dict[str, type] = {
    c.kind: c for c in (SquareEdge, StepUp, StepDown, Drop, Climb, Descent, RockGarden)
}


# ---- the course ------------------------------------------------------------------------------

# Grid spacing, chosen: 5 mm. The tire model samples the profile around the
# wheel to envelop edges, so an edge must be a jump between neighbouring
# samples that is short against the ~8-10 cm contact patch; 5 mm keeps a 10 cm
# edge at 87 deg in the linear interpolant and costs 1.6 MB per km per array
# (docs/terrain.md has the 1 km timings). Bounds: 0.1 mm (memory) to 5 cm
# (above that an "edge" is a ramp the tire would roll up).
DEFAULT_DX_M = 0.005
#: Most grid samples a course may have, chosen: 100 km at the 5 mm grid; each of the profile's
#: arrays is then 160 MB, and a finer grid must come with a shorter course.
MAX_SAMPLES = 20_000_001


@dataclass(frozen=True)
class TerrainSpec:
    """A course: flat run-in at z = 0, features in order, flat run-out, optional roughness."""

    name: str = param(kind="str", doc="preset name (defaults to the file's stem)")
    length_m: float = param(gt=0.0, le=100_000.0, doc="course length, m",
                            why="chosen: 100 km, 20 million samples of 8 bytes per array at the 5 mm grid")
    description: str = param("", kind="str", doc="one line for humans")
    run_in_m: float = param(10.0, ge=0.0, doc="flat, smooth start at z = 0, m")
    run_out_m: float = param(10.0, ge=0.0, doc="flat, smooth end, m")
    dx_m: float = param(DEFAULT_DX_M, ge=1e-4, le=0.05, doc="grid spacing, m",
                        why="0.1 mm bounds the memory, 5 cm keeps an edge an edge to the tire")
    roughness: RoughnessSpec | None = param(None, kind="table", table=RoughnessSpec, optional=True,
                                             doc="[roughness] table, or none")
    features: tuple[FeatureSpec, ...] = param((), kind="any", doc="[[features]] tables, in order")
    #: Where the spec came from, for error messages; not part of the course.
    source: str = field(default="<spec>", compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The spec as TOML-shaped plain data (`parse_spec(spec.to_dict())` gives it back)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name in ("source", "roughness", "features"):
                continue
            out[f.name] = getattr(self, f.name)
        if self.roughness is not None:
            out["roughness"] = dataclasses.asdict(self.roughness)
        out["features"] = [
            {"kind": ft.kind, **{k: (list(v) if isinstance(v, tuple) else v)
                                 for k, v in dataclasses.asdict(ft).items()}}
            for ft in self.features
        ]
        return out


# ---- parsing ---------------------------------------------------------------------------------

def _err(source: str, key: str, problem: str) -> TerrainError:
    return TerrainError(source=source, key=key, problem=problem)


def parse_spec(data: dict[str, Any], source: str = "<dict>", default_name: str = "terrain") -> TerrainSpec:
    """Build and check a TerrainSpec from TOML-shaped data (as `tomllib.load` returns)."""
    if not isinstance(data, dict):
        raise _err(source, "(top level)", f"must be a table, got {type(data).__name__}")
    top = dict(data)
    top.setdefault("name", default_name)
    kwargs = schema.from_table(TerrainSpec, top, error=TerrainError, source=source, extra=("features",),
                               build=False)
    kwargs.pop("features", None)
    rough = kwargs.get("roughness")
    feats: list[FeatureSpec] = []
    raw_feats = top.get("features", [])
    if not isinstance(raw_feats, list):
        raise _err(source, "features", f"must be an array of tables ([[features]]), got {type(raw_feats).__name__}")
    for i, raw in enumerate(raw_feats):
        where = f"features[{i}]"
        if not isinstance(raw, dict):
            raise _err(source, where, f"must be a table, got {type(raw).__name__}")
        kind = raw.get("kind")
        if kind is None:
            raise _err(source, f"{where}.kind", f"missing (required): one of {', '.join(FEATURE_KINDS)}")
        if kind not in FEATURE_KINDS:
            raise _err(source, f"{where}.kind",
                       f"unknown feature kind {kind!r}; choose from {', '.join(FEATURE_KINDS)}")
        cls = FEATURE_KINDS[kind]
        body = {k: v for k, v in raw.items() if k != "kind"}
        defaults = None
        if cls is RockGarden and rough is not None:
            # A rock garden's band defaults to the course's band, so classes compare like for like.
            defaults = {"n_min_cycles_m": rough.n_min_cycles_m, "n_max_cycles_m": rough.n_max_cycles_m}
        feats.append(schema.from_table(cls, body, error=TerrainError, source=source, where=where,
                                       defaults=defaults))
    spec = TerrainSpec(**kwargs, features=tuple(feats), source=source)
    check_spec(spec)
    return spec


def _check_band(r: RoughnessSpec | RockGarden, dx_m: float, section_m: float, source: str, where: str) -> None:
    if r.n_min_cycles_m >= r.n_max_cycles_m:
        raise _err(source, f"{where}.n_min_cycles_m",
                   f"must be < n_max_cycles_m {r.n_max_cycles_m:g}, got {r.n_min_cycles_m:g}")
    nyq = 0.5 / dx_m
    if r.n_max_cycles_m > nyq:
        raise _err(source, f"{where}.n_max_cycles_m",
                   f"{r.n_max_cycles_m:g} cycle/m is not resolvable with dx_m {dx_m:g}: "
                   f"needs dx_m <= 1/(2 n_max) = {0.5 / r.n_max_cycles_m:g} m")
    if section_m * r.n_min_cycles_m < 1.0:
        raise _err(source, f"{where}.n_min_cycles_m",
                   f"{r.n_min_cycles_m:g} cycle/m needs a rough section >= 1/n_min = "
                   f"{1.0 / r.n_min_cycles_m:g} m to hold one wavelength, got {section_m:g} m")
    if 2.0 * r.taper_m > section_m:
        raise _err(source, f"{where}.taper_m",
                   f"two tapers of {r.taper_m:g} m do not fit in the {section_m:g} m section")


def _past_course_end(ft, length_m: float, course_end_m: float) -> str:
    """Why a feature that ends after the run-out's start is refused: where it lies, said against the
    course's end (its length) when it reaches past it, else against the run-out."""
    if ft.at_m >= length_m:
        return (f"{ft.kind} at {ft.at_m:g} m is past the course's end (length_m = {length_m:g} m); features "
                f"end before the run-out, at {course_end_m:g} m")
    if ft.end_m > length_m:
        return (f"{ft.kind} ends at {ft.end_m:g} m, past the course's end (length_m = {length_m:g} m; the "
                f"run-out starts at {course_end_m:g} m)")
    return f"{ft.kind} ends at {ft.end_m:g} m, inside the run-out (starts at {course_end_m:g} m)"


def check_spec(spec: TerrainSpec) -> None:
    """Check bounds, band resolvability and feature order; raise TerrainError('file: key: problem')."""
    src = spec.source
    schema.check(spec, error=TerrainError, source=src)
    samples = spec.length_m / spec.dx_m + 1
    if samples > MAX_SAMPLES:
        raise _err(src, "dx_m", f"length_m {spec.length_m:g} at dx_m {spec.dx_m:g} is {samples:.3g} samples, more "
                   f"than {MAX_SAMPLES} (chosen: 100 km at the 5 mm grid); use a coarser grid or a shorter course")
    if spec.run_in_m + spec.run_out_m >= spec.length_m:
        raise _err(src, "length_m", f"must exceed run_in_m + run_out_m = "
                   f"{spec.run_in_m + spec.run_out_m:g}, got {spec.length_m:g}")
    course_end = spec.length_m - spec.run_out_m
    if spec.roughness is not None:
        _check_band(spec.roughness, spec.dx_m, course_end - spec.run_in_m, src, "roughness")
    prev_end, prev_at, prev_where = spec.run_in_m, -math.inf, "run_in_m"
    for i, ft in enumerate(spec.features):
        where = f"features[{i}]"
        schema.check(ft, error=TerrainError, source=src, where=where)
        if ft.at_m < prev_end or ft.at_m <= prev_at:
            raise _err(src, f"{where}.at_m", f"{ft.kind} at {ft.at_m:g} m overlaps {prev_where} "
                       f"(ends at {prev_end:g} m); features must be in order, apart")
        if ft.end_m > course_end:
            raise _err(src, f"{where}.at_m", _past_course_end(ft, spec.length_m, course_end))
        if ft.end_m > ft.at_m and ft.end_m - ft.at_m < 2 * spec.dx_m:
            raise _err(src, f"{where}.length_m", f"must be >= 2 dx_m = {2 * spec.dx_m:g} m")
        if isinstance(ft, Climb) and 2.0 * ft.transition_m > ft.length_m:
            raise _err(src, f"{where}.transition_m",
                       f"two transitions of {ft.transition_m:g} m do not fit in length_m {ft.length_m:g}")
        if isinstance(ft, RockGarden):
            _check_band(ft, spec.dx_m, ft.length_m, src, where)
            if ft.rocks_per_m > 0 and ft.rock_length_m[1] > ft.length_m:
                raise _err(src, f"{where}.rock_length_m",
                           f"max {ft.rock_length_m[1]:g} m exceeds the section length {ft.length_m:g} m")
        prev_end, prev_at, prev_where = ft.end_m, ft.at_m, f"features[{i}] ({ft.kind})"


def preset_names() -> tuple[str, ...]:
    """Names of the shipped terrain presets (the repository's terrains/ folder), sorted."""
    return resources.preset_names("terrains")


def load_preset(name_or_path: str, *, source: str = "terrain", key: str = "preset") -> TerrainSpec:
    """A preset by name (terrains/<name>.toml) or a TOML file by path, parsed and checked. A name
    that is no shipped preset is a TerrainError with `source` and `key` saying where the name was
    given (a ride's config: "ride", "terrain") and the shipped names as its `choices`."""
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s or "\\" in s:
        path = pathlib.Path(s)
    else:
        path = resources.preset_path("terrains", s)
        if path is None:
            raise TerrainError(source=source, key=key,
                               problem=f"{s!r} is not a shipped terrain preset; choose from "
                                       f"{', '.join(preset_names())} or give a .toml path",
                               choices=preset_names())
    data = schema.read_toml(path, error=TerrainError, what="terrain file")
    return parse_spec(data, source=str(path), default_name=path.stem)
