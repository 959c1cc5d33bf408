"""What defines a ride (`RideConfig`, serialisable) and what a ride returns (`RideResult`)."""

from __future__ import annotations

import dataclasses
import pathlib
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from forksim import schema
from forksim.errors import ParameterError
from forksim.schema import param
from forksim.terrain import TerrainSpec, load_preset, parse_spec

SPRINGS = ("air", "coil")
POSTURES = ("seated", "standing")


@dataclass(frozen=True)
class RideConfig:
    """Everything that defines a ride; to_dict()/from_dict() round-trip through JSON.

    terrain: a preset name, a path to a terrain TOML, or the course itself as a TerrainSpec
    (what the comparison and the sweeps pass; to_dict() writes it as its TOML-shaped data).
    """

    terrain: str | TerrainSpec = param("mixed-trail", kind="any", doc="preset name, .toml path or TerrainSpec")
    seed: int = param(0, kind="int", ge=0, doc="terrain seed (everything seeded downstream)")
    fork: str = param("auto", kind="str", doc="damper spec for forksim.fork.registry.make_damper")
    params: str | Mapping[str, Any] | None = param(None, kind="any", optional=True,
                                                   doc="damper params: a TOML file, or its table (as a log stores it)")
    spring: str = param("air", kind="str", choices=SPRINGS, doc="air (sag set from rider weight) or coil")
    sag_fraction: float = param(0.25, ge=0.05, le=0.45,
                                why="chosen: a wide margin around the 15-30 % trail forks are set to")
    travel_m: float = param(0.120, ge=0.06, le=0.20, why="chosen: cross-country (60 mm) to downhill (200 mm) forks")
    rider_mass_kg: float = param(75.0, ge=40.0, le=130.0,
                                 why="chosen: the rider model is scaled from 75 kg; farther out it extrapolates")
    posture: str = param("standing", kind="str", choices=POSTURES,
                         doc="attack position: what a trail rider rides rough ground in")
    cadence_rpm: float = param(85.0, ge=0.0, le=140.0, why="chosen: above a sprinter's cadence",
                               doc="0 = steady drive torque (no crank harmonics)")
    power_w: float = param(150.0, ge=0.0, le=1500.0, why="chosen: about an elite sprinter's peak",
                           doc="feed-forward pedalling power; the speed PI trims it")
    # measured (2026-12-17): at 1.5 m/s the rider's balance loses the bike after 16-18 s on flat and
    # mixed-trail (seeds 0-1), 1.8 m/s holds on flat, 2 m/s holds 60 s on the default course seated
    # and standing
    speed_m_s: float = param(5.0, ge=2.0, le=15.0,
                             why="measured: below 2 m/s the rider's balance loses the bike within ~20 s; "
                                 "15 m/s is 54 km/h", doc="target speed")
    duration_s: float = param(60.0, ge=0.001, le=3600.0, why="chosen: one simulated hour bounds a ride's work")
    dt_s: float = param(0.001, ge=1e-5, le=2e-3, why="chosen: the damper and tyre are validated at 1 ms steps "
                                                     "and below")
    planar: bool = param(False, kind="bool", doc="roll and yaw removed (clean A/B comparisons)")
    fork_friction_n: float = param(25.0, ge=0.0, le=200.0,
                                   why="chosen: none to several times the 25 N default (forksim.fork.friction)",
                                   doc="fork seal + bushing sliding friction; break-out is 1.6 times it")
    tyre_pressure_bar: float = param(1.6, ge=0.8, le=4.0,
                                     why="chosen: a very soft to a very hard 29 x 2.4 in trail tyre",
                                     doc="both tyres' inflation pressure (gauge): sets their vertical stiffness")
    start_x_m: float = param(2.0, ge=0.0, le=1e5, why="the longest course (TerrainSpec.length_m)",
                             doc="bottom-bracket position on the course at t = 0")

    def __post_init__(self) -> None:
        schema.check(self, error=ParameterError, source="ride")
        if not (isinstance(self.terrain, TerrainSpec) or (isinstance(self.terrain, str) and self.terrain)):
            raise ParameterError(source="ride", key="terrain", problem=f"must be a preset name, a path or a "
                                                                       f"TerrainSpec, got {self.terrain!r}")
        if not self.fork:
            raise ParameterError(source="ride", key="fork", problem="must name a damper, got ''")
        if self.params is not None and not isinstance(self.params, (str, Mapping)):
            raise ParameterError(source="ride", key="params",
                                 problem=f"must be a params file path or a table of parameters, got {self.params!r}")

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if isinstance(self.terrain, TerrainSpec):
            d["terrain"] = self.terrain.to_dict()
        if isinstance(self.params, Mapping):
            d["params"] = dict(self.params)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "ride config") -> "RideConfig":
        """The config from its to_dict() data (a log's metadata, a JSON file); one-line refusals."""
        kwargs = schema.from_table(cls, d, error=ParameterError, source=source, build=False)
        if isinstance(kwargs.get("terrain"), dict):
            kwargs["terrain"] = parse_spec(kwargs["terrain"], source=f"{source}: terrain")
        try:
            return cls(**kwargs)
        except ParameterError as e:
            raise e.at(source) from None

    def terrain_spec(self) -> TerrainSpec:
        """The course: the spec itself, or the preset or file it names, parsed and checked."""
        if isinstance(self.terrain, TerrainSpec):
            return self.terrain
        return load_preset(self.terrain, source="ride", key="terrain")

    @property
    def terrain_name(self) -> str:
        """A short name of the course for humans and file names: the preset, file stem or spec name."""
        if isinstance(self.terrain, TerrainSpec):
            return self.terrain.name
        return pathlib.Path(self.terrain).stem if self.terrain.endswith(".toml") else self.terrain

    @property
    def n_steps(self) -> int:
        return int(round(self.duration_s / self.dt_s))


@dataclass
class RideResult:
    summary: dict[str, Any]
    telemetry: dict[str, dict[str, np.ndarray]]
    config: RideConfig
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
