"""When something happens on a ride: every event kind and the rule that detects it, written once.

The ride summary, the log's `/events`, the comparison's metrics and the plots all take their
bottom-outs, top-outs, airtimes and valve states from here, so one ride shows one count of each.

Rules (the physics behind them, `docs/compare.md`):

- bottom-out: the fork's bottom-out bumper engaged, i.e. the fork came within `BUMPER_LENGTH_M`
  (the bumper's length, forksim.fork.bumper) of its full travel; a new one counts only after it
  has extended `REARM_M` away from the end again (one hit with chatter counts once).
- top-out: the same at the other end, within `TOP_OUT_WITHIN_M` of full extension.
- airtime: both tyres carry no load (no contact force: their logged normal force, which the tyre
  model clamps at 0, is <= 0) for at least `AIRTIME_MIN_S`; stamped at take-off, with its duration.
- rim strike: a tyre's rim reached the terrain through the casing (its logged rim force, which is
  non-zero only while the local deflection at the deepest terrain point exceeds the rim-strike
  clearance, forksim.bike.tire, is > 0); one event per contiguous strike, per wheel, at its start.
- lockout / QR: the damper's logged 0/1 valve flags (`locked_out`, `qr_open`) change state.
- still (the fork did not move), for every fork alike: its travel has stayed within a band of
  `LOCKED_BAND_M` over the past `LOCKED_MIN_S` (`locked_out`): its mean rate over any part of
  that time under `LOCKED_RATE_M_S`. A fork is still when it is locked out, and as much when its
  seals' friction holds it, when a linear fork bobs under 1.5 mm, or when it hangs topped out in
  the air, so the rule has one human label, `STILL_LABEL` with `STILL_MEANING`, used by the
  summary, the plots and their legends, the comparison's metric and its report; the code's and
  the formats' names (`locked_out`, `locked_fraction`, `locked_pct`) are the rule's, kept as they
  were. The valve flags stay their own figures (a valve can be shut while the fork still moves
  through its bleed or blow-off). The first `LOCKED_MIN_S` of a record has no whole window behind
  it and is not judged; the summary's share (`locked_fraction`) is of the samples that are.
- valve flags and openings, by name (`VALVE_FLAG_FIELDS`, `VALVE_OPENING_FIELDS`): the damper
  fields the ride's log copies on every change, the viewers show as state transitions, and the
  events and the summary read. A user's damper takes part by logging its flag under one of these
  names; any other 0/1 field is an ordinary state, sampled at its channel's rate.
- diverged, end of course, interrupted: how a ride ended, stamped when it did.

`EventDetector` applies the rules to rows as a ride produces them, carrying its state from one
block to the next, so a ride's log gets its events while it runs and the events of a whole ride
are those of its blocks, whatever their length. `detect` runs it once over whole arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from forksim.errors import ParameterError

LOCKOUT = "lockout"
QR = "qr"
BOTTOM_OUT = "bottom-out"
TOP_OUT = "top-out"
AIRTIME = "airtime"
RIM_STRIKE = "rim-strike"
DIVERGED = "diverged"
END_OF_COURSE = "end-of-course"
INTERRUPTED = "interrupted"
KINDS = (LOCKOUT, QR, BOTTOM_OUT, TOP_OUT, AIRTIME, RIM_STRIKE, DIVERGED, END_OF_COURSE, INTERRUPTED)

#: How loud each kind is (the log maps these to foxglove.Log levels); any other kind is "info".
SEVERITY = {BOTTOM_OUT: "warning", TOP_OUT: "warning", RIM_STRIKE: "warning", DIVERGED: "error",
            INTERRUPTED: "warning"}

#: The fork's bottom-out bumper engages this far from full travel (chosen, forksim.fork.bumper:
#: about a bumper's free length). The bumper's law and this rule both use it.
BUMPER_LENGTH_M = 0.010
#: A bottom-out is the bumper engaging.
BOTTOM_OUT_WITHIN_M = BUMPER_LENGTH_M
#: Chosen: 1 mm; a fork rests at sag, 20-30 mm in, so touching full extension is a top-out.
TOP_OUT_WITHIN_M = 0.001
#: Chosen: 20 mm from full travel, 10 mm below where the bumper engages: more than the fork's
#: chatter on the bumper, less than a rebound stroke.
REARM_M = 0.020
#: Chosen: 20 ms; shorter unloadings are a wheel skipping over a bump, not a flight.
AIRTIME_MIN_S = 0.02
#: The wheels whose rim strikes are detected (their /tire fields are <wheel>_rim_n).
RIM_WHEELS = ("front", "rear")
#: A valve flag is logged as 0 or 1; above this it is set.
FLAG_ON = 0.5
#: Still: the fork's travel moved less than this mean rate over LOCKED_MIN_S, chosen: 10 mm/s.
#: The open passive forks bob at 50-100 mm/s peak while pedalling (docs/compare.md); the fork's
#: velocity on flat ground is 0.012 mm/s RMS at steady drive, 0.19 mm/s at 85 rpm (README). Half of it (a 0.75 mm band)
#: no longer converges with the step: a passive fork settling after a hit creeps at a few mm/s.
LOCKED_RATE_M_S = 0.010
#: ... over this window, chosen: 150 ms. A bobbing fork slows, and is held by its seals, at each
#: reversal: a sinusoidal bob of amplitude A and peak rate V = 2 pi f A spans A (1 - cos(pi f W))
#: over a window W centred on a reversal, so it counts as locked there only if
#: V < 2 pi f LOCKED_BAND_M / (1 - cos(pi f W)): 35 mm/s at 2.8 Hz (85 rpm, two strokes a turn),
#: under the 50-100 mm/s an open fork bobs at (with 100 ms, 48 mm/s, the open linear fork on the
#: seated climb read 12 % locked; with 150 ms, 1.7 %). Under half a pedal stroke (0.35 s).
LOCKED_MIN_S = 0.150
#: The band the travel stays within: LOCKED_RATE_M_S over LOCKED_MIN_S, 1.5 mm (the travel's
#: range, max - min, over the window).
LOCKED_BAND_M = LOCKED_RATE_M_S * LOCKED_MIN_S
#: The rule's one human label (the module docstring: "locked out" would misname a bobbing or
#: friction-held fork) and what it means, in the rule's own numbers, for every text that shows it.
STILL_LABEL = "still"
_STILL_WORDS = f"moved under {LOCKED_BAND_M * 1e3:g} mm in {LOCKED_MIN_S * 1e3:.0f} ms"
STILL_MEANING = f"{_STILL_WORDS}: held by friction or a firm setup, or locked out"
#: The label with its rule, for a legend or a table row that has no room for STILL_MEANING's why.
STILL_RULE = f"{STILL_LABEL} ({_STILL_WORDS})"


@dataclass(frozen=True)
class Event:
    """One event: when (s), what kind (one of KINDS), and a line for a human."""

    t_s: float
    kind: str
    message: str


def severity(kind: str) -> str:
    """"info", "warning" or "error"."""
    return SEVERITY.get(kind, "info")


def _hysteresis_entries(near: np.ndarray, away: np.ndarray, state: int) -> tuple[np.ndarray, int]:
    """Indices where a two-threshold state machine enters `near` (re-armed by `away`), starting in
    `state` (1 = at the end, 0 = armed), and the state after the last sample."""
    if not near.any():         # the common block: nothing to enter, re-armed if away anywhere
        return np.empty(0, dtype=np.intp), 0 if away.any() else state
    s = np.where(near, 1, np.where(away, 0, -1))
    idx = np.where(s >= 0, np.arange(s.size), -1)
    np.maximum.accumulate(idx, out=idx)
    held = np.where(idx >= 0, s[np.maximum(idx, 0)], state)
    entries = np.flatnonzero(np.diff(held, prepend=state) == 1)
    return entries, int(held[-1]) if held.size else state


def bottom_out_starts(travel_m, travel_max_m: float) -> np.ndarray:
    """Indices of the samples where bottom-outs begin."""
    x = np.asarray(travel_m, dtype=float)
    return _hysteresis_entries(x >= travel_max_m - BOTTOM_OUT_WITHIN_M, x <= travel_max_m - REARM_M, 0)[0]


def bottom_outs(travel_m, travel_max_m: float) -> int:
    """How many times the fork bottomed out."""
    return int(bottom_out_starts(travel_m, travel_max_m).size)


def top_out_starts(travel_m) -> np.ndarray:
    """Indices of the samples where top-outs begin (the fork starts armed: at sag)."""
    x = np.asarray(travel_m, dtype=float)
    return _hysteresis_entries(x <= TOP_OUT_WITHIN_M, x >= REARM_M, 0)[0]


def rim_strike_starts(rim_force_n) -> np.ndarray:
    """Indices of the samples where a wheel's rim strikes begin (its rim force becomes > 0)."""
    on = np.asarray(rim_force_n, dtype=float) > 0.0
    return np.flatnonzero(np.diff(on.astype(np.int8), prepend=0) == 1)


def rim_strikes(rim_force_n) -> int:
    """How many times a wheel's rim struck the terrain."""
    return int(rim_strike_starts(rim_force_n).size)


def airborne(front_normal_n, rear_normal_n) -> np.ndarray:
    """Per sample: both tyres unloaded."""
    return (np.asarray(front_normal_n) <= 0.0) & (np.asarray(rear_normal_n) <= 0.0)


def flag(values) -> np.ndarray:
    """A logged 0/1 valve flag (or a valve's opening in [0, 1]) as booleans: on above FLAG_ON."""
    return np.asarray(values) > FLAG_ON


#: The valve flags (0/1) a damper logs, by name: a lockout valve shut (the auto dampers' and the
#: electronic lockout's `locked_out`), a quick-release valve open (the auto dampers' `qr_open`).
#: The one rule of which damper fields are flags: the ride's log copies each of their changes to
#: the viewer channel (EventDetector's valve_flags, which forksim.bike.logpump hands the writer as
#: its change_fields), the viewers show them as state
#: transitions, the events and the summary read them. A user's damper logs its flag under one of
#: these names to take part (docs/fork.md); a 0/1 field by any other name is sampled at the
#: channel's rate like any state, so it is not offered as a state panel whose transitions it lacks.
VALVE_FLAG_FIELDS = ("locked_out", "qr_open")
#: The valve openings in [0, 1] a damper logs: the lockouts' blow-off (it opens over a force band,
#: forksim.damper.passive.lockout_flow), plotted, not shown as a state.
VALVE_OPENING_FIELDS = ("blowoff_open",)
#: Every logged valve state.
VALVE_STATE_FIELDS = VALVE_FLAG_FIELDS + VALVE_OPENING_FIELDS


def valve_states(damper) -> tuple[list[str], list[str]]:
    """A /damper record's valve states, for the viewers (the Foxglove layout, the video overlay):
    (flags: its VALVE_FLAG_FIELDS, openings: its VALVE_OPENING_FIELDS), the fields it has samples
    of, in its order."""
    have = [k for k, v in damper.items() if np.asarray(v).size]
    return ([k for k in have if k in VALVE_FLAG_FIELDS], [k for k in have if k in VALVE_OPENING_FIELDS])


def open_valve_field(damper) -> str | None:
    """The field of a damper's logged state that its open-valve figure is read from (valve_flags):
    the auto dampers' `qr_open`, else a lockout's `blowoff_open`, which plays its part; None
    for a damper with neither."""
    return next((f for f in ("qr_open", "blowoff_open") if f in damper), None)


def valve_flags(damper) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(lockout valve shut, QR valve open) of a damper's logged state (its /damper fields, 0/1 per
    sample; None where the damper has no such valve), for every figure of them (the ride summary,
    the comparison): the auto dampers log both (`locked_out`, `qr_open`); a lockout's blow-off
    valve (`blowoff_open`) plays the QR valve's part, and the manual lockout, which logs no
    `locked_out`, is shut whenever its blow-off is not open; the electronic lockout logs its circuit
    as `locked_out` and its blow-off."""
    locked = np.asarray(damper["locked_out"], dtype=float) if "locked_out" in damper else None
    field = open_valve_field(damper)
    qr = None if field is None else np.asarray(damper[field], dtype=float)
    if field == "blowoff_open" and locked is None:
        locked = 1.0 - qr
    return locked, qr


def locked_out(t_s, travel_m) -> np.ndarray:
    """Per sample: the fork is still (STILL_LABEL), i.e. has not moved: its travel's range (max - min) over
    the past LOCKED_MIN_S (the samples from t - LOCKED_MIN_S to t) is under LOCKED_BAND_M, whatever
    its valves say. The first LOCKED_MIN_S of the record, with no whole window behind it, is not.

    Why the travel's range and not the per-sample rate: the seal friction's stick-slip
    (forksim.fork.friction) makes a held fork's rate flicker through any small threshold for a step
    or two at a time, and how often moves with the step (a locked fork read 83.8, 82.2 and 53.3 %
    locked at 1, 0.5 and 0.25 ms on a 0.3 m drop by |rate| < 10 mm/s for 50 ms); the travel itself
    converges, and so does its range over a fixed time. A still span counts from LOCKED_MIN_S into
    it, so the locked time is continuous in the span's length (a span a sample longer adds a
    sample). t_s: increasing times (any spacing: a measured record too); travel_m: the travel."""
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(travel_m, dtype=float)
    if x.shape != t.shape or t.ndim != 1:
        raise ParameterError(f"locked_out: t_s and travel_m must be 1-D of one length, got {t.shape} and {x.shape}")
    out = np.zeros(x.shape, dtype=bool)
    full = judged(t)
    if not np.any(full):
        return out
    i = np.flatnonzero(full)
    start = np.searchsorted(t, t[i] - LOCKED_MIN_S - _T_TOL_S, side="left")
    hi, lo = _window_extremes(x, start, i)
    out[i] = hi - lo < LOCKED_BAND_M
    return out


#: Times closer than this are one instant (a log's times are whole nanoseconds).
_T_TOL_S = 1e-9


def judged(t_s) -> np.ndarray:
    """Per sample: `locked_out` can judge it, i.e. a whole LOCKED_MIN_S of the record lies behind
    it (t - t[0] >= LOCKED_MIN_S); the samples before are neither locked nor moving."""
    t = np.asarray(t_s, dtype=float)
    return t - t[0] >= LOCKED_MIN_S - _T_TOL_S if t.size else np.zeros(t.shape, dtype=bool)


def locked_fraction(t_s, travel_m) -> float | None:
    """The share of the samples `locked_out` judges (`judged`) in which the fork was still: the
    ride summary's "still" (STILL_LABEL). A fork that never moved reads 1 whatever the ride's length
    (over all samples a 3 s rigid ride read 0.95: its first LOCKED_MIN_S cannot count). None for a
    record shorter than LOCKED_MIN_S, where no sample is judged."""
    n = int(np.count_nonzero(judged(t_s)))
    return float(np.count_nonzero(locked_out(t_s, travel_m)) / n) if n else None


def _window_extremes(x: np.ndarray, start: np.ndarray, stop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """max and min of x[start[k] .. stop[k]] (inclusive) for every k, by a sparse table: level j
    holds the extremes of the 2^j samples from each index, and a window is two overlapping blocks."""
    length = stop - start + 1
    level = np.floor(np.log2(length)).astype(int)
    hi = np.empty(start.size)
    lo = np.empty(start.size)
    tmax, tmin = x, x
    for j in range(int(level.max()) + 1):
        if j:
            h = 1 << (j - 1)
            tmax = np.maximum(tmax[:-h], tmax[h:])
            tmin = np.minimum(tmin[:-h], tmin[h:])
        k = np.flatnonzero(level == j)
        if k.size:
            a, b = start[k], stop[k] - (1 << j) + 1
            hi[k] = np.maximum(tmax[a], tmax[b])
            lo[k] = np.minimum(tmin[a], tmin[b])
    return hi, lo


def airtime_spans(t_s, front_normal_n, rear_normal_n) -> list[tuple[float, float]]:
    """(take-off time, duration) of every flight of at least AIRTIME_MIN_S."""
    return [(e.t_s, d) for e, d in _airtimes(np.asarray(t_s, float), airborne(front_normal_n, rear_normal_n))]


def airtime_s(t_s, front_normal_n, rear_normal_n) -> float:
    """Total time in flights of at least AIRTIME_MIN_S."""
    return float(sum(d for _, d in airtime_spans(t_s, front_normal_n, rear_normal_n)))


def _airtimes(t: np.ndarray, air: np.ndarray):
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    edges = np.diff(np.concatenate([[0], air.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges > 0), np.flatnonzero(edges < 0)):
        dur = (b - a) * dt
        if dur >= AIRTIME_MIN_S - 1e-12:
            yield Event(float(t[a]), AIRTIME, f"both wheels off the ground for {dur:.3f} s"), dur


class EventDetector:
    """The rules above over a ride's rows, block by block (see the module docstring).

    feed(): one block of rows (the channels' fields as arrays of equal length, their times in
    t_s); returns the events that no later row can change, in time order. An airtime still open
    at the block's end holds back every event from its take-off on until it lands, so events
    come out in time order. finish(): the rest.
    """

    def __init__(self, travel_max_m: float, valve_flags: tuple[str, ...] = VALVE_FLAG_FIELDS):
        self.travel_max_m = float(travel_max_m)
        self.valve_flags = tuple(valve_flags)
        self._bottom = 0            # 1 while at the end stop (not re-armed)
        self._top = 0
        self._flags: dict[str, bool | None] = dict.fromkeys(self.valve_flags)
        self._rim = {wheel: False for wheel in RIM_WHEELS}   # a strike open at the last block's end
        self._air_t0: float | None = None   # take-off time of an open flight
        self._air_n = 0                     # its samples so far
        self._dt = 0.0
        self._t_last: float | None = None
        self._held: list[Event] = []

    def feed(self, fork: Mapping[str, np.ndarray], damper: Mapping[str, np.ndarray],
             tire: Mapping[str, np.ndarray]) -> list[Event]:
        """fork: travel_m, t_s; damper: the valve flags present, t_s; tire: front_normal_n,
        rear_normal_n, t_s, and the rim forces (front_rim_n, rear_rim_n) where logged. Each
        mapping's arrays are this block's rows."""
        new: list[Event] = []
        x, tf = np.asarray(fork["travel_m"], float), np.asarray(fork["t_s"], float)
        full = self.travel_max_m
        starts, self._bottom = _hysteresis_entries(x >= full - BOTTOM_OUT_WITHIN_M, x <= full - REARM_M,
                                                   self._bottom)
        new += [Event(float(tf[i]), BOTTOM_OUT, bottom_out_message(full)) for i in starts]
        starts, self._top = _hysteresis_entries(x <= TOP_OUT_WITHIN_M, x >= REARM_M, self._top)
        new += [Event(float(tf[i]), TOP_OUT, "fork fully extended") for i in starts]
        td = np.asarray(damper.get("t_s", ()), float)
        for name in self.valve_flags:
            if name not in damper or td.size == 0:
                continue
            s = flag(damper[name])
            prev = self._flags[name]
            if prev is not None and (s.all() if prev else not s.any()):
                continue               # no change in this block
            seq = s if prev is None else np.concatenate([[prev], s])
            t = td if prev is None else np.concatenate([[np.nan], td])
            for i in np.flatnonzero(np.diff(seq.astype(np.int8))) + 1:
                new.append(_valve_event(name, float(t[i]), bool(seq[i])))
            self._flags[name] = bool(s[-1])
        tt = np.asarray(tire["t_s"], float)
        for wheel in RIM_WHEELS:
            rim = tire.get(f"{wheel}_rim_n")
            if rim is None or tt.size == 0:
                continue
            on = np.asarray(rim, float) > 0.0
            if not self._rim[wheel] and not on.any():
                continue               # no strike in this block
            for i in np.flatnonzero(np.diff(on.astype(np.int8), prepend=np.int8(self._rim[wheel])) == 1):
                new.append(Event(float(tt[i]), RIM_STRIKE, f"{wheel} rim struck the terrain"))
            self._rim[wheel] = bool(on[-1])
        new += self._flights(np.asarray(tire["t_s"], float), airborne(tire["front_normal_n"],
                                                                     tire["rear_normal_n"]))
        self._held += new
        self._held.sort(key=lambda e: e.t_s)
        if self._air_t0 is None:
            out, self._held = self._held, []
        else:
            k = sum(1 for e in self._held if e.t_s < self._air_t0)
            out, self._held = self._held[:k], self._held[k:]
        return out

    def _flights(self, t: np.ndarray, air: np.ndarray) -> list[Event]:
        out = []
        if t.size == 0:
            return out
        if t.size > 1:
            self._dt = float(t[1] - t[0])
        elif self._t_last is not None:
            self._dt = float(t[0] - self._t_last)
        self._t_last = float(t[-1])
        if self._air_t0 is None and not air.any():
            return out                 # no flight open or begun in this block
        edges = np.diff(np.concatenate([[int(self._air_t0 is not None)], air.astype(np.int8)]))
        ups, downs = list(np.flatnonzero(edges > 0)), list(np.flatnonzero(edges < 0))
        if self._air_t0 is not None:          # a flight open since an earlier block
            ups.insert(0, None)
        for k, a in enumerate(ups):
            if a is not None:
                self._air_t0, self._air_n = float(t[a]), 0
            b = downs[k] if k < len(downs) else None
            n = (b if b is not None else t.size) - (a or 0)
            self._air_n += n
            if b is None:
                break
            out += self._close_flight()
        return out

    def _close_flight(self) -> list[Event]:
        dur = self._air_n * self._dt
        t0, self._air_t0, self._air_n = self._air_t0, None, 0
        if dur >= AIRTIME_MIN_S - 1e-12:
            return [Event(t0, AIRTIME, f"both wheels off the ground for {dur:.3f} s")]
        return []

    def finish(self) -> list[Event]:
        """The held events and a flight still open at the end of the ride."""
        out = self._held + (self._close_flight() if self._air_t0 is not None else [])
        self._held = []
        return sorted(out, key=lambda e: e.t_s)


def bottom_out_message(travel_max_m: float) -> str:
    """A bottom-out event's message, for a fork of travel_max_m: the rule in its numbers."""
    return f"fork within {BOTTOM_OUT_WITHIN_M * 1e3:.0f} mm of full travel {travel_max_m * 1e3:.0f} mm"


def _valve_event(name: str, t_s: float, on: bool) -> Event:
    if name == "locked_out":
        return Event(t_s, LOCKOUT, "lockout engaged" if on else "lockout released")
    if name == "qr_open":
        return Event(t_s, QR, "quick-release valve open" if on else "quick-release valve closed")
    return Event(t_s, name, f"{name} {'on' if on else 'off'}")


def detect(telemetry: Mapping[str, Mapping[str, np.ndarray]], travel_max_m: float) -> list[Event]:
    """Every event of a whole ride's telemetry (/fork, /damper, /tire), in time order."""
    det = EventDetector(travel_max_m)
    out = det.feed(telemetry["/fork"], telemetry.get("/damper", {}), telemetry["/tire"])
    return out + det.finish()
