"""The ride summary: a pure function of the logged telemetry arrays and the ride config.

`forksim ride` computes it from the arrays it logs, and `forksim replay`
recomputes it from the MCAP log, so both print the same numbers.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from forksim.metrics import events as ev
from forksim.metrics import measures

#: The labels a rider reads the summary's fork figures by (the ride's and replay's summary).
#: `locked_fraction` is the travel rule (forksim.metrics.events.locked_out), whatever the valves
#: say, under the rule's one label (events.STILL_LABEL, defined beside the rule): a coil fork held
#: by its seals' friction reads "still" as a locked one does. The open-valve figure is labelled by
#: the valve the damper logged: the auto dampers' QR valve, or the lockouts' blow-off (which plays
#: its part, events.valve_flags).
STILL_LABEL, STILL_MEANING = ev.STILL_LABEL, ev.STILL_MEANING
LOCK_VALVE_LABEL = "lockout valve"
OPEN_VALVE_LABELS = {"qr_open": "QR valve open", "blowoff_open": "blow-off open"}

#: Stayed upright: |lean| never above this (a trail rider rarely leans past ~30 deg on a straight course).
UPRIGHT_LEAN_RAD = math.radians(30.0)
#: Stayed on course: never further than this from the course line y = 0 (a singletrack's half-width).
ON_COURSE_M = 0.5

def summarize(telemetry: Mapping[str, Mapping[str, np.ndarray]], config: Mapping[str, Any]) -> dict[str, Any]:
    """Distance, speed, upright/on-course, travel used, bottom-outs, peak force, time still (the
    fork did not move, `forksim.metrics.events.locked_out`), the lockout and QR valve (or blow-off)
    flags' time; `open_valve` names the logged field that figure is of ("qr_open", "blowoff_open"
    or None: OPEN_VALVE_LABELS)."""
    bike = telemetry["/bike"]
    fork = telemetry["/fork"]
    travel_m = float(config["travel_m"])
    x = np.asarray(bike["x_m"], dtype=float)
    t = np.asarray(bike["t_s"], dtype=float)
    n = x.size
    # samples x step (the step as configured: the time column's differences carry float noise)
    dt = float(config.get("dt_s") or (t[1] - t[0] if n > 1 else 0.0))
    duration = n * dt if n > 1 else 0.0
    distance = float(x[-1] - x[0]) if n else 0.0
    lean = np.abs(np.asarray(bike["lean_rad"], dtype=float))
    y = np.abs(np.asarray(bike["y_m"], dtype=float))
    max_lean = float(lean.max()) if n else 0.0
    max_y = float(y.max()) if n else 0.0
    ft = np.asarray(fork["travel_m"], dtype=float)
    ff = np.asarray(fork["force_n"], dtype=float)
    out: dict[str, Any] = {
        "terrain": terrain.get("name") if isinstance(terrain := config.get("terrain"), dict) else terrain,
        "fork": config.get("fork"),
        "seed": config.get("seed"),
        "planar": bool(config.get("planar", False)),
        "duration_s": duration,
        "distance_m": distance,
        "mean_speed_m_s": distance / duration if duration > 0 else 0.0,
        "max_abs_lean_deg": math.degrees(max_lean),
        "max_abs_lateral_offset_m": max_y,
        "upright": bool(max_lean <= UPRIGHT_LEAN_RAD),
        "on_course": bool(max_y <= ON_COURSE_M),
        "max_travel_mm": float(ft.max() * 1000.0) if ft.size else 0.0,
        "travel_used_fraction": measures.travel_used_fraction(ft, travel_m) if ft.size else 0.0,
        "bottom_outs": ev.bottom_outs(ft, travel_m),
        "top_outs": int(ev.top_out_starts(ft).size),
        "peak_fork_force_n": measures.peak_abs(ff),      # the comparison's reading of the same peak
        "locked_fraction": ev.locked_fraction(fork["t_s"], ft),   # of the samples the rule judges
    }
    tire = telemetry.get("/tire")
    if tire is not None:
        out["airtime_s"] = ev.airtime_s(tire["t_s"], tire["front_normal_n"], tire["rear_normal_n"])
        if "front_rim_n" in tire:
            out["rim_strikes"] = sum(ev.rim_strikes(tire[f"{w}_rim_n"]) for w in ev.RIM_WHEELS)
    damper = telemetry.get("/damper", {})
    for values, name in zip(ev.valve_flags(damper), ("lock_valve_fraction", "qr_open_fraction")):
        out[name] = float(np.mean(ev.flag(values))) if values is not None and values.size else None
    out["open_valve"] = ev.open_valve_field(damper)
    return out
