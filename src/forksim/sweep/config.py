"""A case's full configuration as plain, JSON-able data, and dotted paths into it.

A sweep case is one nested dict (the "configuration") that says everything
its evaluator needs; its sha256 is the cache key, so nothing that changes a
result may live outside it. Sections:

    damper   {"spec": "auto", <every field of that damper's params dataclass>}
             (a spec naming a shipped tuned set, "linear-tuned", starts from its values)
             valves of the auto-tuning damper nest: damper.cn.preload_n, and so do the
             electronic damper's circuits: damper.locked.blowoff_force_n, damper.open.<field>
    spring   {"kind": "air"|"coil", "sag_fraction", "travel_m"}
    fork     {"friction_n"}          the seal and bushing friction (RideConfig.fork_friction_n)
    tyre     {"pressure_bar"}        both tyres' inflation (RideConfig.tyre_pressure_bar)
    rider    {"mass_kg", "posture", "power_w", "cadence_rpm", "speed_m_s"}
    terrain  the TerrainSpec as TOML-shaped data (TerrainSpec.to_dict())
    ride     {"duration_s", "dt_s", "planar", "start_x_m", "settle_s", "window_x_m"}
    dyno     {"center_m", "amplitude_m", "frequency_hz", "cycles", "steps_per_cycle"}   (dyno evaluator)
    seed     the ride seed (terrain roughness and everything seeded downstream)

Paths are dotted keys (`damper.cn.preload_n`, `rider.mass_kg`); list items by
index (`terrain.features.1.height_m`). Terrain features also take a
kind-wide alias, `terrain.<kind>_<field>` (e.g. `terrain.square_edge_height_m`),
which sets that field on every feature of that kind.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import math
from typing import Any

from forksim.errors import ParameterError, TerrainError

EVALUATORS = ("ride", "dyno")
#: The auto-tuning dampers a sweep varies, each with the shipped parameter set it starts from
#: (forksim.fork.registry's: `auto-onset` is the valves refitted to the onset reading).
AUTO_SETS = {"auto": "bike", "auto-onset": "bike-onset", "auto-noqr": "bike"}
AUTO_SPECS = tuple(AUTO_SETS)

#: Each RideConfig field a ride case sets, and its path in the case's configuration: the one map the
#: default configuration is built from (the ride's own defaults), evaluate.ride_config reads a case
#: back through, and a ride's error is re-keyed with (a sweep names rider.mass_kg, not rider_mass_kg).
RIDE_FIELD_PATHS = {"spring": "spring.kind", "sag_fraction": "spring.sag_fraction", "travel_m": "spring.travel_m",
                    "fork_friction_n": "fork.friction_n", "tyre_pressure_bar": "tyre.pressure_bar",
                    "rider_mass_kg": "rider.mass_kg", "posture": "rider.posture", "power_w": "rider.power_w",
                    "cadence_rpm": "rider.cadence_rpm", "speed_m_s": "rider.speed_m_s",
                    "duration_s": "ride.duration_s", "dt_s": "ride.dt_s", "planar": "ride.planar",
                    "start_x_m": "ride.start_x_m", "seed": "seed"}

# Sweep defaults for the ride section, chosen: 10 s is long enough to pass a
# preset's first features at 5 m/s and short enough for hundreds of cases;
# 2 s of settling lets sag settle and the Wk filter forget t = 0 (as the
# compare suite).
DEFAULT_DURATION_S = 10.0
DEFAULT_SETTLE_S = 2.0
DEFAULT_TERRAIN = "flat"

# Dyno defaults, chosen: a 12.5 mm stroke at 4 Hz peaks at 0.31 m/s, the
# mid-speed range a trail fork sees on roots (forksim.fork.dyno uses the
# same amplitude up to 1 m/s); centred 40 mm in (near sag of a 120 mm fork);
# 3 cycles: the first two settle the valves, the last is measured.
DYNO_DEFAULTS = {"center_m": 0.04, "amplitude_m": 0.0125, "frequency_hz": 4.0, "cycles": 3,
                 "steps_per_cycle": 400}


def plain(x: Any) -> Any:
    """Tuples to lists, dataclasses to dicts, recursively: the JSON shape of a value."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return plain(dataclasses.asdict(x))
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    return x


@functools.lru_cache(maxsize=None)
def passive_class(spec: str) -> type:
    """The class of a built-in passive damper (constructed by the registry once, by its public name)."""
    from forksim.fork.registry import DAMPER_NAMES, make_damper

    if spec in AUTO_SPECS or spec not in DAMPER_NAMES:
        raise ParameterError(f"damper.spec: unknown damper {spec!r}; a sweep varies the built-ins: "
                             f"{', '.join(DAMPER_NAMES)}, or starts from a shipped tuned set (<damper>-tuned)")
    damper = make_damper(spec)
    if not dataclasses.is_dataclass(getattr(damper, "params", None)):
        raise ParameterError(f"damper '{spec}' exposes no params dataclass; a sweep cannot vary it")
    return type(damper)


def damper_defaults(spec: str) -> dict[str, Any]:
    """{"spec": spec, **params} for a built-in damper name (its default params), or for a shipped
    tuned set (`linear-tuned`): its damper with the set's params, so a sweep varies around the
    tuned set (the section's spec is then the set's damper, `linear`: the same damper and values
    are the same case, whichever name they came by)."""
    if not isinstance(spec, str):
        raise ParameterError(f"damper.spec must be a damper name, got {spec!r}")
    from forksim.compare.dampers import base_damper, is_tuned

    if is_tuned(spec):
        from forksim.compare.tuned import shipped_params
        from forksim.fork.registry import make_damper

        table = shipped_params(spec)          # ParameterError naming the shipped sets if none
        return _section(base_damper(spec), make_damper(base_damper(spec), table).params)
    if spec in AUTO_SPECS:
        from forksim.damper.params import get_params_set
        return _section(spec, get_params_set(AUTO_SETS[spec]))
    # The passive dampers keep their params dataclass on .params (fresh, default).
    return _section(spec, passive_class(spec)().params)


def _section(spec: str, params_obj: Any) -> dict[str, Any]:
    params = plain(params_obj)
    if spec in AUTO_SPECS:
        for v in ("cn", "rn", "cb", "rb"):   # a valve's name is its key; not a parameter
            params[v].pop("name", None)
    return {"spec": spec, **params}


def terrain_data(terrain: Any, where: str) -> dict[str, Any]:
    """A preset name/path or an inline TOML-shaped table -> checked TerrainSpec data."""
    from forksim.terrain import load_preset, parse_spec

    try:
        if isinstance(terrain, str):
            spec = load_preset(terrain)
        elif isinstance(terrain, dict):
            spec = parse_spec(terrain, source=where, default_name=str(terrain.get("name", "terrain")))
        else:
            raise ParameterError(f"{where}: terrain must be a preset name, a path or a table, got {terrain!r}")
    except TerrainError as e:   # an inline table's errors name `where` already (its source)
        if isinstance(terrain, dict):
            raise ParameterError(str(e), source=e.source, key=e.key, problem=e.problem) from None
        raise ParameterError(f"{where}: {e}") from None
    return plain(spec.to_dict())


def default_config(evaluator: str, damper_spec: str = "auto") -> dict[str, Any]:
    """The configuration every case starts from, before the spec's overrides."""
    if evaluator not in EVALUATORS:
        raise ParameterError(f"evaluator must be one of {', '.join(EVALUATORS)}, got {evaluator!r}")
    cfg: dict[str, Any] = {"damper": damper_defaults(damper_spec)}
    if evaluator == "dyno":
        cfg["dyno"] = dict(DYNO_DEFAULTS)
        return cfg
    from forksim.bike.config import RideConfig

    r = RideConfig()   # the ride's own defaults, so the two never drift apart
    for field, path in RIDE_FIELD_PATHS.items():
        *sections, key = path.split(".")
        node = cfg
        for section in sections:
            node = node.setdefault(section, {})
        node[key] = getattr(r, field)
    cfg["terrain"] = terrain_data(DEFAULT_TERRAIN, "default terrain")
    cfg["ride"].update(duration_s=DEFAULT_DURATION_S, settle_s=DEFAULT_SETTLE_S, window_x_m=None)
    return cfg


def ride_field_error(e: ParameterError) -> ParameterError:
    """A ride's ParameterError about one of its RideConfig fields, re-keyed with that field's path in
    the case configuration (RIDE_FIELD_PATHS); any other error as it is."""
    path = RIDE_FIELD_PATHS.get(e.key or "")
    if path is None or e.problem is None:
        return e
    return ParameterError(key=path, problem=e.problem)


# ---- dotted paths ------------------------------------------------------------------------------

def _feature_alias(cfg: dict[str, Any], parts: list[str]) -> list[list[str]] | None:
    """`terrain.<kind>_<field>` -> the concrete paths of that field on every feature of that kind."""
    from forksim.terrain import FEATURE_KINDS

    if len(parts) != 2 or parts[0] != "terrain":
        return None
    for kind in sorted(FEATURE_KINDS, key=len, reverse=True):   # "rock_garden" before shorter kinds
        if parts[1].startswith(kind + "_"):
            fname = parts[1][len(kind) + 1:]
            feats = cfg.get("terrain", {}).get("features", [])
            hits = [["terrain", "features", str(i), fname] for i, f in enumerate(feats)
                    if f.get("kind") == kind and fname in f]
            return hits
    return None


def _known_paths(node: Any, prefix: str = "") -> list[str]:
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_known_paths(v, f"{prefix}{k}."))
    elif isinstance(node, list) and node and isinstance(node[0], dict):
        for i, v in enumerate(node):
            out.extend(_known_paths(v, f"{prefix}{i}."))
    else:
        out.append(prefix[:-1])
    return out


def resolve(cfg: dict[str, Any], path: str) -> list[list[str]]:
    """The concrete key paths `path` names in `cfg` (several for a feature alias); ParameterError if none."""
    if not isinstance(path, str) or not path or any(not p for p in path.split(".")):
        raise ParameterError(f"parameter path must be dotted keys like 'damper.cn.preload_n', got {path!r}")
    parts = path.split(".")
    alias = _feature_alias(cfg, parts)
    if alias is not None:
        if not alias:
            kinds = sorted({f.get("kind") for f in cfg.get("terrain", {}).get("features", [])})
            raise ParameterError(f"parameter '{path}': the terrain '{cfg['terrain'].get('name')}' has no feature "
                                 f"with that field (its features: {', '.join(kinds) or 'none'})")
        return alias
    node: Any = cfg
    for i, p in enumerate(parts):
        if isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(node, list) and p.isdigit() and int(p) < len(node):
            node = node[int(p)]
        else:
            known = _known_paths(cfg)
            close = difflib.get_close_matches(path, known, n=3, cutoff=0.6)
            section = parts[0]
            hint = (f"did you mean {', '.join(close)}?" if close else
                    f"known under '{section}': " + ", ".join(k for k in known if k.startswith(section + "."))[:300]
                    if section in cfg else f"sections are {', '.join(cfg)}")
            what = f"damper '{cfg['damper']['spec']}'" if section == "damper" else "the configuration"
            raise ParameterError(f"parameter '{path}': unknown in {what}; {hint}")
    if isinstance(node, dict) or (isinstance(node, list) and node and isinstance(node[0], dict)):
        hint = "; a whole course goes in [[scenarios]] as terrain = ..." if path == "terrain" else ""
        raise ParameterError(f"parameter '{path}' names a table, not a value; give one of its keys{hint}")
    return [parts]


def _check_type(path: str, old: Any, new: Any) -> Any:
    num = (int, float)
    if isinstance(old, bool) or isinstance(new, bool):
        if not (isinstance(old, bool) and isinstance(new, bool)) and old is not None:
            raise ParameterError(f"parameter '{path}': expected {type(old).__name__}, got {new!r}")
        return new
    if isinstance(old, num) and old is not None:
        if isinstance(new, bool) or not isinstance(new, num) or not math.isfinite(new):
            raise ParameterError(f"parameter '{path}': expected a finite number, got {new!r}")
        if isinstance(old, int):
            if not float(new).is_integer():
                raise ParameterError(f"parameter '{path}': expected an integer, got {new!r}")
            return int(new)
        return float(new)
    if isinstance(old, str) and not isinstance(new, str):
        raise ParameterError(f"parameter '{path}': expected a string, got {new!r}")
    return plain(new)


def set_path(cfg: dict[str, Any], path: str, value: Any) -> None:
    """Set `path` (see module doc) to `value` in place, checking the path and the value's type."""
    for parts in resolve(cfg, path):
        node: Any = cfg
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node[p]
        last = parts[-1]
        key = int(last) if isinstance(node, list) else last
        node[key] = _check_type(path, node[key], value)


def get_path(cfg: dict[str, Any], path: str) -> Any:
    parts = resolve(cfg, path)[0]
    node: Any = cfg
    for p in parts:
        node = node[int(p)] if isinstance(node, list) else node[p]
    return node


def build(evaluator: str, layers: list[dict[str, Any]], terrain: Any = None, where: str = "") -> dict[str, Any]:
    """Default config <- terrain <- each layer of {dotted path: value} in order (later wins).

    `damper.spec` is applied first (it decides which damper fields exist);
    `terrain` (preset name, path or table) replaces the default course.
    """
    spec = "auto"
    for layer in layers:
        if "damper.spec" in layer:
            spec = layer["damper.spec"]
            if not isinstance(spec, str):
                raise ParameterError(f"{where}damper.spec must be a damper name, got {spec!r}")
    try:
        cfg = default_config(evaluator, spec)
    except ParameterError as e:
        raise ParameterError(f"{where}{e}") from None
    if terrain is not None:
        if evaluator != "ride":
            raise ParameterError(f"{where}terrain given, but the {evaluator} evaluator rides no terrain")
        cfg["terrain"] = terrain_data(terrain, f"{where}terrain")
    for layer in layers:
        for path, value in layer.items():
            if path == "damper.spec":
                continue
            try:
                set_path(cfg, path, value)
            except ParameterError as e:
                raise ParameterError(f"{where}{e}") from None
    return cfg


def copy_config(cfg: dict[str, Any]) -> dict[str, Any]:
    return copy.deepcopy(cfg)
