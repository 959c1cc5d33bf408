"""forksim: a self-tuning bicycle suspension fork (Mao & Chen) simulated on a MuJoCo bike.

The public Python API (everything else may change between releases):

    import forksim
    result = forksim.run_ride(forksim.RideConfig(terrain="square-edges", fork="auto"))
    log = forksim.log.read("logs/ride.mcap")
    suite = forksim.run_suite(forksim.scenarios(), forksim.DAMPERS, seeds=range(3))

- the damper protocol: `Damper`, `SensingDamper`, `Sensors`, `PROTOCOL_VERSION`;
- rides: `RideConfig`, `RideResult`, `run_ride`;
- logs: `forksim.log.read` (and `forksim.log.RideLog`);
- the comparison: `scenarios`, `DAMPERS`, `run_suite`, `write_report`;
- errors: `ForksimError` and its children (`InputError`, `ParameterError`, `TerrainError`,
  `UsageError`, `OutputError`, `CalibrationError`, `ResourceError`, `LogError`,
  `SimulationDiverged`, `RiderCrashed`, `DamperError`), each carrying its data as fields.

Names (and `__version__`) are loaded on first use, so `import forksim` stays light (no MuJoCo, no
numba, no importlib.metadata).
"""

from __future__ import annotations

import importlib

#: public name -> the module that defines it
_API = {
    "Damper": "forksim.damper.protocol",
    "SensingDamper": "forksim.damper.protocol",
    "Sensors": "forksim.damper.protocol",
    "PROTOCOL_VERSION": "forksim.damper.protocol",
    "RideConfig": "forksim.bike.config",
    "RideResult": "forksim.bike.config",
    "run_ride": "forksim.bike.ride",
    "scenarios": "forksim.compare.scenarios",
    "DAMPERS": "forksim.compare.dampers",
    "run_suite": "forksim.compare.suite",
    "write_report": "forksim.compare.report",
    # every ForksimError class in forksim.errors (tests/test_errors.py holds the list to it)
    **{name: "forksim.errors" for name in (
        "ForksimError", "InputError", "ParameterError", "TerrainError", "UsageError", "OutputError",
        "CalibrationError", "ResourceError", "LogError", "SimulationDiverged", "RiderCrashed", "DamperError")},
}

__all__ = sorted(_API) + ["log", "__version__"]


def _version() -> str:
    """The installed distribution's version (pyproject.toml is its one definition)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("forksim")
    except PackageNotFoundError:  # pragma: no cover - a tree that was never installed
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name == "log":
        return importlib.import_module("forksim.log")
    try:
        module = _API[name]
    except KeyError:
        raise AttributeError(f"module 'forksim' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
