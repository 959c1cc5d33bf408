"""Event-windowed peaks: each terrain event of a ride reported on its own (registered metrics).

For every reported event kind (forksim.metrics.event_windows: `up-edge`, `down-step`,
`rear-hit`, `landing`) and each quantity below, one metric: the peak inside that event's
window (the filtered accelerations read between samples, forksim.metrics.measures.peak_interpolated;
the raw force, shaft speed and travel as their largest sample, peak_abs), the largest over the
course's events of that kind (the suite's courses have one each).
The windows come from the course's features and the wheels' course positions (and tyre contact
for landings) by the rules in forksim.metrics.event_windows; accelerations pass the SAE J211-1
CFC 60 filter (forksim.metrics.filters) over the whole metric window before the peak is read.

| quantity | key | judged |
|---|---|---|
| handlebar acceleration | `<kind>_bar_accel_m_s2`: max abs(a_z - g), CFC 60 | lower is better |
| torso acceleration | `<kind>_torso_accel_m_s2`: the same at the torso sensor | lower is better |
| fork force | `<kind>_fork_force_n`: max abs(fork force) | lower is better |
| shaft speed | `<kind>_shaft_speed_m_s`: max travel rate in compression (what the hit drives; the fork's extension before a touchdown is not the event's) | reported |
| travel used | `<kind>_travel_pct`: max travel, % of the fork's travel | reported |

(`<kind>` with "-" written "_".) A ride without that event (a climb, or a drop for the edge
kinds) gives None.

Where a course has events, a whole-ride peak is one of its events' peaks (whichever hit was
hardest), so the events own it (`owned_by_events`, the one rule, EVENT_OWNED_PEAKS): it is not
judged on that course, where judging it beside the event's own peak would count one result twice
(forksim.compare.verdicts). The whole-ride force and travel stay in the metric tables; the
handlebar's (`ride_peak_accel`, the whole-window peak of `peak_bar_accel_m_s2` through the same
filter) is not even computed there, as its hardest hit is rarely the edge the course is named for.
"""

from __future__ import annotations

import weakref
from typing import Callable, Mapping

import numpy as np

from forksim.compare.force_audit import force_audit
from forksim.compare.registry import Audit, Metric, Window, register
from forksim.compare.signals import REAR_FN, REAR_X, Signals
from forksim.metrics import event_windows as E
from forksim.metrics.filters import filtered_accel
from forksim.metrics.measures import peak_abs, peak_interpolated, travel_used_fraction

#: (quantity, label, unit, better); the keys are f"{kind}_{quantity}".
QUANTITIES = (
    ("bar_accel_m_s2", "peak handlebar accel (CFC 60)", "m/s^2", "lower"),
    ("torso_accel_m_s2", "peak torso accel (CFC 60)", "m/s^2", "lower"),
    ("fork_force_n", "peak fork force", "N", "lower"),
    ("shaft_speed_m_s", "peak compression shaft speed", "m/s", None),
    ("travel_pct", "travel used", "%", None),
)


def metric_key(kind: str, quantity: str) -> str:
    return f"{kind.replace('-', '_')}_{quantity}"


#: The whole-ride peaks that the event windows report per event: the whole-ride metric's key -> the
#: event quantity (QUANTITIES) that reports the same peak within each event.
EVENT_OWNED_PEAKS = {"peak_bar_accel_m_s2": "bar_accel_m_s2", "peak_fork_force_n": "fork_force_n",
                     "travel_used_pct": "travel_pct"}


def owned_by_events(key: str, metrics: Mapping[str, float | None]) -> bool:
    """Whether metric `key` of a ride with these metric values is a whole-ride peak its events own
    (EVENT_OWNED_PEAKS, and the ride had an event that reports that quantity): not to be judged."""
    quantity = EVENT_OWNED_PEAKS.get(key)
    return quantity is not None and any(metrics.get(metric_key(kind, quantity)) is not None
                                        for kind in E.EVENT_KINDS)


def windows(s: Signals) -> list[E.EventWindow]:
    """The ride's event windows (forksim.metrics.event_windows), from its signals."""
    if not s.features or REAR_X not in s.extra or REAR_FN not in s.extra:
        return []
    return E.event_windows(s.t_s, s.course_x_m, s.extra[REAR_X], s.front_fn_n, s.extra[REAR_FN], s.features,
                           wheel_radius_m=s.wheel_radius_m)


def event_peaks(s: Signals) -> dict[str, float]:
    """Every event metric of one ride's window signals (metric key -> value; absent: no such event)."""
    wins = [w for w in windows(s) if w.kind in E.EVENT_KINDS]
    if not wins:
        return {}
    fs = s.fs_hz
    bar, torso = np.abs(filtered_accel(s.hands_az_m_s2, fs)), np.abs(filtered_accel(s.torso_az_m_s2, fs))
    shaft = np.maximum(s.rate_m_s, 0.0)
    travel = np.asarray(s.travel_m)
    # the filtered accelerations read between samples; the raw fork force, shaft speed and travel
    # as their largest sample, by the whole ride's own functions (measures.peak_abs,
    # travel_used_fraction), so that no window's peak can exceed the ride's, to the last bit
    series = {"bar_accel_m_s2": lambda m: peak_interpolated(bar[m]),
              "torso_accel_m_s2": lambda m: peak_interpolated(torso[m]),
              "fork_force_n": lambda m: peak_abs(s.fork_force_n[m]),
              "shaft_speed_m_s": lambda m: peak_abs(shaft[m]),
              "travel_pct": lambda m: 100.0 * travel_used_fraction(travel[m], s.travel_max_m)}
    out: dict[str, float] = {}
    for w in wins:
        m = w.mask(s.t_s)
        if not np.any(m):
            continue
        for q, peak in series.items():
            key = metric_key(w.kind, q)
            out[key] = max(out.get(key, -np.inf), peak(m))
    return out


# One ride's peaks are read by every event metric in turn: computed once per Signals object.
_last: tuple[weakref.ref, dict[str, float]] | None = None


def _peaks_of(s: Signals) -> dict[str, float]:
    global _last
    if _last is not None and _last[0]() is s:
        return _last[1]
    peaks = event_peaks(s)
    _last = (weakref.ref(s), peaks)
    return peaks


def _event_metric(key: str) -> Callable[[Window], float | None]:
    def compute(w: Window):
        return _peaks_of(w.signals).get(key)
    return compute


def _event_force_audit(kind: str, key: str) -> Callable[[Window, float], Audit | None]:
    """An event kind's peak fork force against the force balance over that kind's windows
    (forksim.compare.force_audit), as the whole window's peak is audited."""
    def audit(w: Window, value: float):
        s = w.signals
        masks = [ew.mask(s.t_s) for ew in windows(s) if ew.kind == kind]
        if not masks:
            return None
        return force_audit(key, s, value, np.logical_or.reduce(masks))
    return audit


def ride_peak_accel(s: Signals) -> float | None:
    """Peak handlebar acceleration over the whole window (CFC 60, gravity removed), for rides whose
    course has no terrain events; None where events own the peaks (the event metrics report them,
    owned_by_events)."""
    if windows(s):
        return None
    return peak_interpolated(np.abs(filtered_accel(s.hands_az_m_s2, s.fs_hz)))


def register_metrics() -> None:
    """Add one metric per event kind and quantity, after the whole-ride peak force
    (forksim.compare.metrics calls it once, in its order)."""
    after = "peak_fork_force_n"
    for kind in E.EVENT_KINDS:
        for q, label, unit, better in QUANTITIES:
            key = metric_key(kind, q)
            audit = _event_force_audit(kind, key) if q == "fork_force_n" else None
            register(Metric(key, f"{kind}: {label}", unit, better, _event_metric(key), audit=audit), after=after)
            after = key

