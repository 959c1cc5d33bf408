"""What the fork's motion says (registered metrics): time still, and ride height while pedalling.

- `locked_pct`: the share of the window in which the fork was still, i.e. did not move (labelled
  by the rule's one label, forksim.metrics.events.STILL_RULE; the key is the format's, kept)
  (forksim.metrics.events.locked_fraction, the ride summary's figure: its travel within
  LOCKED_BAND_M over the past LOCKED_MIN_S, over the samples the rule can judge), for every
  fork alike, whatever its valves say. The valve states stay their own figures
  (`lock_valve_pct`, `qr_open_pct`, forksim.compare.metrics). Reported, not judged: locking is
  good for pedalling and bad on a hit, and the metrics of each say which.
- `pedal_travel_mm`: mean fork travel over the pedalling window (pedalling scenarios only): the
  ride height the rider pedals at.
- `pedal_sag_shift_mm`: that mean travel minus the fork's static sag on the same ride (its travel
  at rest under the rider, `Signals.static_travel_m`): negative where pedalling lifts the fork
  (a locked fork pumped up, weight moved back on a climb), positive where it sinks. Reported, not
  judged: a fork riding higher changes the bike's geometry and weight transfer, which is neither
  better nor worse by itself, but the forks compared are not riding the same bike unless it is
  near zero.
"""

from __future__ import annotations

import numpy as np

from forksim.compare.registry import Metric, Window, register
from forksim.metrics import events as ev


def _locked(w: Window):
    s = w.signals
    share = ev.locked_fraction(s.t_s, s.travel_m)
    return None if share is None else 100.0 * share


def _pedal_travel(w: Window):
    return 1e3 * float(np.mean(w.signals.travel_m)) if w.pedalling else None


def _pedal_sag_shift(w: Window):
    s = w.signals
    if not w.pedalling or s.static_travel_m is None:
        return None
    return 1e3 * (float(np.mean(s.travel_m)) - s.static_travel_m)


def register_metrics() -> None:
    """Add these metrics to the registry (forksim.compare.metrics calls it once, in its order)."""
    register(Metric("locked_pct", f"time {ev.STILL_RULE}", "%", None, _locked), after="airborne_s")
    register(Metric("pedal_travel_mm", "travel in use while pedalling (mean; more sits lower)", "mm", None, _pedal_travel),
             after="bob_mm")
    register(Metric("pedal_sag_shift_mm", "travel in use while pedalling less static sag (- sits higher)", "mm", None,
                    _pedal_sag_shift), after="pedal_travel_mm")
