"""Choose a fork damper by name: the built-ins, or a user's class as `package.module:Class`.

    make_damper("auto")                          # the paper's auto-tuning damper, `bike` params
    make_damper("auto-onset")                    # the same, valves refitted to the onset reading
    make_damper("auto-noqr")                     # the `bike` damper with the QR valves held shut (ablation)
    make_damper("electronic")                    # a sensor-switched lockout (damper protocol v2)
    make_damper("rigid")                         # a rigid fork: locked at its static travel
    make_damper("two-stage", "my_curve.toml")    # a passive damper with params from TOML
    make_damper("mypkg.dampers:MyDamper", "p.toml")

A params TOML is a flat table of keyword parameters (`damping_n_s_m = 1200.0`);
for "auto"/"auto-onset"/"auto-noqr" it is a DamperParams file read by
`forksim.damper.params.load_params`. A user's class is imported, constructed
with the TOML's keys as keyword arguments (or with none), and checked against
the Damper protocol before it is handed to the ride.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from forksim.damper.electronic import ElectronicDamper
from forksim.damper.passive import LinearDamper, LockoutDamper, TwoStageDamper
from forksim.damper.rigid import RigidDamper
from forksim.damper.protocol import Damper
from forksim import schema
from forksim.errors import ParameterError
from forksim.jit import cache_damage
from forksim.log.schemas import field_names_problem

#: Every built-in damper (a new one is added here and in _PASSIVE or _AUTO).
DAMPER_NAMES: tuple[str, ...] = ("auto", "auto-onset", "auto-noqr", "rigid", "linear", "two-stage", "lockout",
                                 "electronic")

#: Dampers built from keyword parameters (a flat params TOML).
_PASSIVE: dict[str, Callable[..., Damper]] = {
    "rigid": RigidDamper,
    "linear": LinearDamper,
    "two-stage": TwoStageDamper,
    "lockout": LockoutDamper,
    "electronic": ElectronicDamper,
}
#: The auto-tuning dampers: (default parameter set, QR valves on); a params TOML replaces the set.
_AUTO: dict[str, tuple[str, bool]] = {
    "auto": ("bike", True),
    "auto-onset": ("bike-onset", True),
    "auto-noqr": ("bike", False),
}

def _param_fields() -> dict[str, frozenset[str]]:
    """Each built-in damper's params keys (its params dataclass's fields), to name the damper a
    params file was written for when it is given to another."""
    import dataclasses

    from forksim.damper.electronic import ElectronicParams
    from forksim.damper.params import DamperParams
    from forksim.damper.passive import LinearParams, LockoutParams, TwoStageParams
    from forksim.damper.rigid import RigidParams

    classes = {"rigid": RigidParams, "linear": LinearParams, "two-stage": TwoStageParams,
               "lockout": LockoutParams, "electronic": ElectronicParams,
               **{name: DamperParams for name in _AUTO}}
    return {name: frozenset(f.name for f in dataclasses.fields(c)) for name, c in classes.items()}


def check_params_kind(spec: str, params_path: str | Path, advice: str | None = None, flag: str = "--params") -> None:
    """Refuse, in one line, a params file written for another built-in damper than `spec` (its keys
    are all another's and not all this one's), naming the damper it is for; `advice` replaces the
    ride's (which --fork to give)."""
    data = schema.read_toml(params_path, error=ParameterError, what="damper params file")
    keys = set(data) - {"name"}
    fields = _param_fields()
    if not keys or keys <= fields[spec]:
        return
    # the closest fits first (fewest fields the file leaves out)
    kinds = sorted((name for name, f in fields.items() if keys <= f and f != fields[spec]),
                   key=lambda name: len(fields[name] - keys))
    if kinds:
        also = f" (or {', '.join(kinds[1:])})" if len(kinds) > 1 else ""
        raise ParameterError(source=str(params_path), key=flag,
                             problem=f"is a params file for the {kinds[0]} damper{also}, not {spec}: "
                                     + (advice or f"give --fork {kinds[0]}, or a params file with {spec}'s keys"))


_METHODS = ("reset", "advance", "force_n", "rate_sensitivity_n_s_m", "state")


def load_toml_params(params_path: str | Path) -> dict[str, Any]:
    """A flat TOML table of keyword parameters; one-line errors naming the file."""
    data = schema.read_toml(params_path, error=ParameterError, what="damper params file")
    for key, value in data.items():
        if isinstance(value, dict):
            raise ParameterError(source=str(params_path), key=key,
                                 problem="is a table; expected a flat table of keyword parameters")
    return data


def _make_auto(spec: str, params_path: str | Mapping | None) -> Damper:
    try:  # lazy: the hydraulic model is heavy (numba) and not needed for passive forks
        from forksim.damper.auto import AutoTuningDamper
    except ImportError as e:
        raise ParameterError(f"damper '{spec}' is unavailable: forksim.damper.auto cannot be imported ({e})") from None
    from forksim.damper.params import get_params_set, load_params, params_from_dict

    set_name, qr_valves = _AUTO[spec]
    if isinstance(params_path, Mapping):
        params = params_from_dict(dict(params_path), source="damper params table")
    elif params_path is not None:
        params = load_params(params_path)
    else:
        params = get_params_set(set_name)
    return AutoTuningDamper(params, qr_valves=qr_valves)


def _construct(factory: Callable[..., Any], label: str, params_path: str | Mapping | None, *,
               user: bool = False) -> Any:
    if isinstance(params_path, Mapping):
        kwargs, params_path = dict(params_path), "a params table"
    else:
        kwargs = load_toml_params(params_path) if params_path is not None else {}
    # A user's constructor may raise anything for bad params; ours raise ParameterError or TypeError.
    caught = Exception if user else (TypeError, ValueError)
    try:
        return factory(**kwargs)
    except ParameterError as e:
        raise (e.at(str(params_path)) if params_path else e) from None
    except caught as e:
        where = f"params from {params_path}" if params_path else "no params"
        raise ParameterError(f"damper '{label}' cannot be constructed with {where}: "
                             f"{type(e).__name__}: {e}") from None


def import_class(spec: str, choices: tuple[str, ...] | None = None) -> Any:
    """The class or factory 'package.module:Class' names. Raises the one-line ParameterError: with
    `choices` (which the CLI's `resolving` makes usage, exit 2) where the path names nothing (a
    malformed path, no such module or attribute, one that is not callable); without, as a problem
    of that file's content (run time), where the module itself fails while it imports."""

    def names_nothing(problem: str) -> ParameterError:
        return ParameterError(f"damper '{spec}': {problem}", choices=choices)

    module_name, _, attr = spec.partition(":")
    if not (module_name and attr.isidentifier() and all(p.isidentifier() for p in module_name.split("."))):
        raise names_nothing("expected 'package.module:Class' (a dotted module name, one ':', the class)")
    try:
        found = importlib.util.find_spec(module_name)
        module = importlib.import_module(module_name) if found is not None else None
    except ModuleNotFoundError as e:
        if e.name is None or not (module_name == e.name or module_name.startswith(e.name + ".")):
            # the module itself was found; it imports a missing one
            raise ParameterError(f"damper '{spec}': module '{module_name}' cannot import {e.name!r}: "
                                 f"install it") from None
        found = None
    except Exception as e:          # noqa: BLE001 -- the module's own code failed: its file's content
        raise ParameterError(f"damper '{spec}': module '{module_name}' failed while importing: "
                             f"{type(e).__name__}: {e}") from None
    except SystemExit as e:         # sys.exit() in a module's top level: its content too, not forksim's exit
        raise ParameterError(f"damper '{spec}': module '{module_name}' called sys.exit({e.code!r}) while "
                             f"importing") from None
    if found is None:
        raise names_nothing(f"no module '{module_name}' to import: install it, or put its folder on PYTHONPATH "
                            f"(for a package in this folder: PYTHONPATH=. forksim ...)")
    if not hasattr(module, attr):
        raise names_nothing(f"module '{module_name}' has no attribute '{attr}'")
    cls = getattr(module, attr)
    if not callable(cls):
        raise names_nothing(f"'{attr}' in module '{module_name}' is not a class or factory")
    return cls


def check_damper(damper: Any, label: str) -> Damper:
    """Refuse an object that does not honour the Damper protocol, naming what is missing."""
    missing = [m for m in _METHODS if not callable(getattr(damper, m, None))]
    if missing:
        raise ParameterError(f"damper '{label}' does not implement the Damper protocol: missing method(s) "
                             f"{', '.join(missing)}")
    names = getattr(damper, "state_names", None)
    if not isinstance(names, tuple) or not all(isinstance(n, str) for n in names):
        raise ParameterError(f"damper '{label}': state_names must be a tuple of str, got {names!r}")
    problem = field_names_problem(names)     # the /damper channel's fields: checked before any log opens
    if problem:
        raise ParameterError(f"damper '{label}': state_names: {problem}")
    # One probe at rest: the ride would call exactly these.
    try:
        damper.reset(0.0)
        f = float(damper.force_n())
        s = float(damper.rate_sensitivity_n_s_m())
        st = np.asarray(damper.state(), dtype=np.float64)
    except Exception as e:  # a user's bug; report it as such, in one line
        cache_fault = cache_damage(e)
        if cache_fault is not None:     # numba could not read or write its cache: not the damper's fault
            raise cache_fault from None
        raise ParameterError(f"damper '{label}' failed its protocol probe (reset(0); force_n(); state()): "
                             f"{type(e).__name__}: {e}") from None
    if not (math.isfinite(f) and math.isfinite(s)):
        raise ParameterError(f"damper '{label}': force_n()/rate_sensitivity_n_s_m() at rest must be finite, "
                             f"got {f!r}, {s!r}")
    if s < 0.0:
        raise ParameterError(f"damper '{label}': rate_sensitivity_n_s_m() must be >= 0 (dissipative), got {s:g}")
    if st.ndim != 1 or st.shape[0] != len(names):
        raise ParameterError(f"damper '{label}': state() has shape {st.shape}, state_names has {len(names)} names")
    return damper


def make_damper(spec: str, params_path: str | Mapping | None = None) -> Damper:
    """A fresh damper for `spec` (a name in DAMPER_NAMES or 'package.module:Class'); params_path is
    a params TOML or the table it holds (what a ride's log stores, for `replay --verify`)."""
    if not isinstance(spec, str) or not spec:
        raise ParameterError(f"damper spec must be a non-empty string, got {spec!r}")
    if spec in DAMPER_NAMES and params_path is not None and not isinstance(params_path, Mapping):
        check_params_kind(spec, params_path)
    if spec in _AUTO:
        damper = _make_auto(spec, params_path)
    elif spec in _PASSIVE:
        damper = _construct(_PASSIVE[spec], spec, params_path)
    elif ":" in spec:
        cls = import_class(spec)
        damper = _construct(cls, spec, params_path, user=True)
    else:
        check_spec(spec)
    return check_damper(damper, spec)


def check_spec(spec: str) -> None:
    """Refuse a spec that is neither a built-in's name nor a 'package.module:Class' path, before
    anything is built (a class path is checked when it is imported)."""
    if spec not in DAMPER_NAMES and ":" not in str(spec):
        raise ParameterError(f"unknown damper '{spec}': expected one of {', '.join(DAMPER_NAMES)} "
                             f"or 'package.module:Class'", choices=DAMPER_NAMES)
