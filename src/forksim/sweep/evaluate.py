"""Evaluate one sweep case: its configuration (forksim.sweep.config) -> metrics.

Two evaluators, both the real physics:
- `ride`: the MuJoCo bike and rider over the case's terrain with the case's
  damper, spring and rider (forksim.bike.ride.run_ride), reduced to the compare
  suite's signals and metrics (forksim.compare.signals.signals_from_telemetry,
  forksim.compare.metrics.ride_metrics) over the metric window (after `ride.settle_s`, and
  inside `ride.window_x_m` if given);
- `dyno`: the damper alone on a prescribed sinusoidal stroke, as a shock dyno
  drives it: energy dissipated per cycle and peak forces (cheap; a linear
  damper must dissipate pi c omega X^2 per cycle).

`evaluate_case` never raises for a user-facing problem: a ForksimError (a
diverged ride, a bad value) becomes the case's `error` and is cached like a
result, since the same configuration fails the same way again. Any other
exception is a bug: it is reported but not cached, so a rerun retries it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from forksim.errors import ForksimError, ParameterError
from forksim.sweep.config import AUTO_SPECS, RIDE_FIELD_PATHS, get_path, passive_class, ride_field_error

DYNO_METRICS = ("energy_per_cycle_j", "mean_power_w", "peak_compression_force_n", "peak_rebound_force_n",
                "peak_force_n")
#: Ride-level facts reported next to the compare metrics (from the ride summary).
RIDE_EXTRAS = ("upright", "on_course", "mean_speed_m_s")


# ---- the damper ---------------------------------------------------------------------------------

def _nested_params(cls: type, fields: dict[str, Any]):
    """A params dataclass from its plain data, its nested circuit tables (the electronic damper's
    `locked` and `open`) rebuilt as the dataclasses its defaults are."""
    defaults = cls()
    kwargs = {}
    for k, v in fields.items():
        sub = getattr(defaults, k, None)
        kwargs[k] = type(sub)(**v) if isinstance(v, dict) and dataclasses.is_dataclass(sub) else v
    return cls(**kwargs)


def damper_params(d: dict[str, Any]):
    """(spec, params object) for a config's damper section; ParameterError on a bad value, named by
    its path in the configuration (`damper.damping_n_s_m`, `damper.cn.preload_n`)."""
    spec = d["spec"]
    fields = {k: v for k, v in d.items() if k != "spec"}
    try:
        if spec in AUTO_SPECS:
            from forksim.damper.params import params_from_dict
            return spec, params_from_dict(fields, source="damper")
        cls = type(passive_class(spec)().params)
        return spec, passive_class(spec)(_nested_params(cls, fields)).params
    except TypeError as e:
        raise ParameterError(f"damper '{spec}': {e}") from None
    except ParameterError as e:
        if e.key is None or e.problem is None:
            raise
        raise ParameterError(key=f"damper.{e.key}", problem=e.problem) from None


def make_damper(d: dict[str, Any]):
    """A fresh damper for a config's damper section."""
    from forksim.fork.registry import check_damper

    spec, params = damper_params(d)
    if spec in AUTO_SPECS:
        from forksim.damper.auto import AutoTuningDamper
        return check_damper(AutoTuningDamper(params, qr_valves=(spec != "auto-noqr")), spec)
    return check_damper(passive_class(spec)(params), spec)


# ---- TOML for the ride's input files --------------------------------------------------------------

def flat_params(params) -> dict[str, Any]:
    """A passive params dataclass as the flat table its damper's params TOML holds: a nested
    circuit's fields prefixed with its name (`locked_blowoff_force_n`, ElectronicParams.from_flat)."""
    from forksim.sweep.config import plain

    out: dict[str, Any] = {}
    for k, v in plain(params).items():
        if isinstance(v, dict):
            out.update({f"{k}_{kk}": vv for kk, vv in v.items()})
        else:
            out[k] = v
    return out


def params_table(d: dict[str, Any]) -> dict[str, Any]:
    """A config's damper section as the params table its damper is built from (the content of its
    params TOML; `RideConfig.params` takes it as it is, so a ride needs no file that could vanish
    before the metrics re-read it)."""
    spec, params = damper_params(d)
    if spec in AUTO_SPECS:
        from forksim.damper.params import params_to_dict
        return params_to_dict(params)
    return flat_params(params)


def params_toml(d: dict[str, Any]) -> str:
    """The params TOML of a config's damper section: what `forksim ride --fork SPEC --params FILE` reads."""
    spec, params = damper_params(d)
    if spec in AUTO_SPECS:
        from forksim.damper.params import dump_params
        return dump_params(params)
    from forksim import schema
    return schema.dumps_toml(flat_params(params))


# ---- ride ---------------------------------------------------------------------------------------

def ride_config(cfg: dict[str, Any], params: dict[str, Any] | None):
    """The RideConfig a case rides (its bounds checked by RideConfig itself); params: the damper's
    params table (params_table)."""
    from forksim.bike.config import RideConfig
    from forksim.terrain import parse_spec

    fields = {field: get_path(cfg, path) for field, path in RIDE_FIELD_PATHS.items()}
    return RideConfig(terrain=parse_spec(cfg["terrain"], source="case terrain"), fork=cfg["damper"]["spec"],
                      params=params, **fields)


def _finite_or_none(v: Any) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def evaluate_ride(cfg: dict[str, Any]) -> dict[str, Any]:
    from forksim.bike.ride import run_ride
    from forksim.compare.metrics import Window, ride_metrics
    from forksim.compare.signals import signals_from_telemetry

    rc = ride_config(cfg, params_table(cfg["damper"]))
    result = run_ride(rc, progress=False)
    # The compare suite's own reduction, so a sweep's numbers mean what compare's mean.
    sig = signals_from_telemetry(result.telemetry, rc, result.metadata)
    r = cfg["ride"]
    mask = sig.t_s >= sig.t_s[0] + float(r["settle_s"])
    if r.get("window_x_m") is not None:
        x0, x1 = r["window_x_m"]
        mask &= (sig.course_x_m >= x0) & (sig.course_x_m <= x1)
    if np.count_nonzero(mask) < 100:
        raise ParameterError(f"metric window holds {np.count_nonzero(mask)} samples; lengthen ride.duration_s "
                             f"or move ride.window_x_m")
    metrics, _ = ride_metrics(Window(sig.window(mask), pedalling=rc.power_w > 0 and rc.cadence_rpm > 0))
    for k in RIDE_EXTRAS:
        metrics[k] = result.summary.get(k)
    return {k: _finite_or_none(v) for k, v in metrics.items()}


# ---- dyno ---------------------------------------------------------------------------------------

def evaluate_dyno(cfg: dict[str, Any]) -> dict[str, Any]:
    """Stroke the damper x = c + X sin(w t) (rate X w cos(w t)), one advance per step; measure the last cycle.

    Power into the damper is F_k v_k at each step's end (the rate the ride also
    hands the damper); summed over a whole cycle of uniform steps, sum cos^2 = N/2
    exactly, so a linear damper gives pi c w X^2 to rounding.
    """
    dy = cfg["dyno"]
    x0, amp, freq = float(dy["center_m"]), float(dy["amplitude_m"]), float(dy["frequency_hz"])
    cycles, spc = int(dy["cycles"]), int(dy["steps_per_cycle"])
    damper = make_damper(cfg["damper"])
    w = 2.0 * math.pi * freq
    dt = 1.0 / (freq * spc)
    damper.reset(x0)
    f_static = float(damper.force_n())
    n = cycles * spc
    k = np.arange(1, n + 1)
    x = x0 + amp * np.sin(w * k * dt)
    v = amp * w * np.cos(w * k * dt)
    force = np.empty(n)
    for i in range(n):
        damper.advance(dt, float(x[i]), float(v[i]))
        force[i] = damper.force_n()
    last = slice(n - spc, n)
    e = float(np.sum(force[last] * v[last]) * dt)
    fd = force[last] - f_static
    return {"energy_per_cycle_j": e, "mean_power_w": e * freq,
            "peak_compression_force_n": float(max(fd.max(), 0.0)), "peak_rebound_force_n": float(max(-fd.min(), 0.0)),
            "peak_force_n": float(np.max(np.abs(force[last])))}


# ---- validation and the entry point -----------------------------------------------------------------

def validate(evaluator: str, cfg: dict[str, Any]) -> None:
    """Build everything a case needs without running it; ParameterError naming the bad value."""
    damper_params(cfg["damper"])
    if evaluator == "dyno":
        dy = cfg["dyno"]
        for key in ("amplitude_m", "frequency_hz"):
            if not dy[key] > 0:
                raise ParameterError(f"dyno.{key} must be > 0, got {dy[key]!r}")
        for key, lo in (("cycles", 2), ("steps_per_cycle", 16)):
            if not (isinstance(dy[key], int) and dy[key] >= lo):
                raise ParameterError(f"dyno.{key} must be an integer >= {lo}, got {dy[key]!r}")
        if dy["center_m"] - dy["amplitude_m"] < 0:
            raise ParameterError(f"dyno.center_m - dyno.amplitude_m must be >= 0 (no extension past top-out), "
                                 f"got {dy['center_m'] - dy['amplitude_m']:g}")
        return
    try:
        rc = ride_config(cfg, None)
    except ParameterError as e:
        raise ride_field_error(e) from None
    except ForksimError as e:
        raise ParameterError(str(e)) from None
    r = cfg["ride"]
    if not 0 <= r["settle_s"] < rc.duration_s:
        raise ParameterError(f"ride.settle_s must be in [0, ride.duration_s = {rc.duration_s:g}), got {r['settle_s']!r}")
    wx = r.get("window_x_m")
    if wx is not None and not (isinstance(wx, list) and len(wx) == 2 and wx[0] < wx[1]):
        raise ParameterError(f"ride.window_x_m must be [x0, x1] with x0 < x1 (or absent), got {wx!r}")


def _case_error(e: ParameterError) -> str:
    """A case's error line in the case configuration's names: an impossible setup names the sag,
    the travel and the rider by their paths, a RideConfig field's error its path (ride_field_error)."""
    from forksim.bike.setup import SetupError    # deferred: it imports MuJoCo, and only a ride raises it

    if isinstance(e, SetupError):
        return f"SetupError: equal setup: {e.describe('spring.sag_fraction', 'spring.travel_m', 'rider.mass_kg')}"
    e = ride_field_error(e)
    return f"{type(e).__name__}: {e}"


def evaluate_case(evaluator: str, cfg: dict[str, Any]) -> dict[str, Any]:
    """{"metrics", "error", "cacheable", "wall_s", "cpu_s"} for one case; see module doc for errors."""
    t0, c0 = time.perf_counter(), time.process_time()
    out: dict[str, Any] = {"metrics": {}, "error": None, "cacheable": True}
    try:
        out["metrics"] = evaluate_ride(cfg) if evaluator == "ride" else evaluate_dyno(cfg)
    except ParameterError as e:
        out["error"] = _case_error(e)
    except ForksimError as e:
        out["error"] = f"{type(e).__name__}: {e}"
    except Exception as e:  # noqa: BLE001 -- one broken case must not sink the sweep; reported, not cached
        out["error"] = f"{type(e).__name__}: {e}"
        out["cacheable"] = False
    out["wall_s"] = time.perf_counter() - t0
    out["cpu_s"] = time.process_time() - c0   # this process's CPU: wall/cpu shows contention
    return out
