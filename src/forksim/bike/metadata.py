"""A ride's configuration as MCAP metadata records: everything needed to read the log and to
re-simulate it from the log alone (`forksim replay --verify`), with no object addresses in it,
so the same ride gives the same bytes.

Records (one JSON value per key unless noted): `ride_config` (one key per RideConfig field),
`terrain` (`spec`: the course as TOML-shaped data, `parse_spec` takes it back), `damper` (`spec`,
`class` as module.qualname, `source_sha256` of a user's class's file, `params`: the table of parameters `make_damper` builds it from: a
DamperParams table for the auto-tuning damper, the constructor's keyword arguments for the
others and for a user's class), `spring` (`class`, `params`), `tire`, `fork_setup` (the seal
friction, the plain fork's spring every fork is matched to and how closely this one's static curve
follows it, forksim.bike.setup), `model` (the compiled model's hash), `versions`.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import tomllib
from collections.abc import Mapping

import mujoco
import numpy as np

import forksim


def _qualname(obj) -> str:
    cls = type(obj)
    return f"{cls.__module__}.{cls.__qualname__}"


def damper_params(ride) -> dict:
    """The parameters the ride's damper was built from, as the table make_damper takes."""
    cfg, damper = ride.config, ride.damper
    params = getattr(damper, "params", None)
    if cfg.fork in ("auto", "auto-noqr"):
        from forksim.damper.params import dump_params

        return tomllib.loads(dump_params(params))
    if isinstance(cfg.params, Mapping):
        return dict(cfg.params)
    if cfg.params is not None:
        from forksim.fork.registry import load_toml_params

        return load_toml_params(cfg.params)
    if dataclasses.is_dataclass(params) and ":" not in cfg.fork:
        return dataclasses.asdict(params)  # a built-in passive damper at its defaults
    return {}  # a user's class built with no parameters


def _source_digest(obj) -> dict[str, str]:
    """{"source_sha256": ...} of the file defining a user's damper class, so that `replay --verify`
    names a changed plugin; {} for forksim's own classes (its version says) or a class without a file."""
    cls = type(obj)
    if cls.__module__.split(".")[0] == "forksim":
        return {}
    import hashlib
    import inspect

    try:
        with open(inspect.getfile(cls), "rb") as f:
            return {"source_sha256": json.dumps(hashlib.sha256(f.read()).hexdigest())}
    except (TypeError, OSError):
        return {}


def _plain(value):
    """numpy scalars as Python numbers; anything else JSON cannot take is refused (no reprs)."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"ride metadata: cannot store a {type(value).__name__}")


def _params_of(obj) -> dict:
    return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else {}


def ride_metadata(ride) -> dict[str, dict[str, str]]:
    cfg = ride.config

    def js(x):
        return json.dumps(x, sort_keys=True, default=_plain)

    versions = {"python": platform.python_version(), "forksim": forksim.__version__,
                "mujoco": mujoco.__version__, "numpy": np.__version__}
    for mod in ("numba", "scipy"):  # already imported by the ride; the log's header names its writer
        try:
            versions[mod] = __import__(mod).__version__
        except Exception:  # pragma: no cover - version probe only
            pass
    config = cfg.to_dict()
    return {
        "ride_config": {k: js(v) for k, v in config.items()},
        "terrain": {"spec": js(ride.terrain_spec.to_dict()), "seed": str(cfg.seed),
                    "length_m": repr(float(ride.terrain.length_m)), "dx_m": repr(float(ride.terrain.dx_m))},
        "damper": {"spec": js(cfg.fork), "class": js(_qualname(ride.damper)), "params": js(damper_params(ride)),
                   "state_names": js(list(ride.damper.state_names)), **_source_digest(ride.damper)},
        "spring": {"class": js(_qualname(ride.spring)), "params": js(_params_of(ride.spring)),
                   "static_travel_m": js(float(ride.travel0_m))},
        "tire": {k: js(v) for k, v in dataclasses.asdict(ride.tire.params).items()},
        "fork_setup": {"friction": js(_params_of(ride.friction) if ride.friction is not None else None),
                       "reference_spring": js(_params_of(ride.reference_spring)),
                       "match": js(ride.setup_match.to_dict()),
                       "setup_fork_load_n": js(float(ride.setup_static["fork_load_n"]))},
        "model": {"sha256": ride.built.sha256, "planar": js(cfg.planar), "nq": js(int(ride.model.nq)),
                  "static": js(ride.static)},
        "versions": versions,
    }
