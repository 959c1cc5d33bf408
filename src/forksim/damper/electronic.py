"""An electronic, sensor-switched lockout: the kind of fork damper sold today (Fox Live Valve).

What the product does, as its maker and the press describe it: accelerometers on the fork
lower (and the frame) are read about 1000 times a second; the damper sits in a firm
(locked) mode by default and a solenoid opens it when the lower's accelerometer sees a
bump, Fox claiming a 3 ms response; it has two states only, open and firm, and returns to
firm once the ground is smooth again (Bike Magazine, "Fox releases Live Valve", 2018;
MountainBike.es, "Fox Live Valve explicado en 7 puntos": processing 3 ms, a full solenoid
change within 25 ms). This module is the idealised version of that logic, with the two
circuits of forksim's passive dampers:

- locked (firm): the manual lockout's circuit (`LockoutParams`: an oil column with a
  bleed, the open rebound circuit and a blow-off above 1 kN), the same Maxwell model and
  step as `LockoutDamper`;
- open: the two-stage digressive curve (`TwoStageParams`), the same as `TwoStageDamper`.

So with its default circuits `electronic` is `lockout` on smooth ground and `two-stage` on
rough ground, and the comparison shows what the switching alone buys.

The accelerometer: `Sensors.axle_accel_m_s2` (the lower's acceleration along the slide axis,
gravity removed) is the axle's acceleration at the sense's time `t_s`: in the ride, the change of
the axle's velocity over the step that starts at `t_s`, over dt (ForkCoupling.step_accel_m_s2),
which for the ride's integrator (forces of the step's start state, joint damping implicit) is the
acceleration of the state at `t_s`; the controller reads it through the accelerometer's output filter, a
first-order low-pass at `sensor_cutoff_hz` (an MEMS part of the kind band-limits its output with
one RC pole before the sample: `ElectronicParams`). Between two senses the filter's input is the
straight line through their two readings (a first-order hold) and the filter is integrated exactly
for it: with tau = 1 / (2 pi f_c), h the time between the senses and m = (u1 - u0) / h the line's
slope, y(t + h) = u1 - tau m + (y(t) - u0 + tau m) exp(-h / tau). That is exact for an input
linear in time whatever the step, so the output at a sample time differs between steps only by
the input's curvature (second order in the step; tests/damper/test_electronic.py rides a ramp and
a sine at 1 ms and 0.25 ms). Holding each reading over the step after it instead (a zero-order
hold) delays the input by half a step, 0.5 ms at 1 ms against 0.125 ms at 0.25 ms; with MuJoCo's
continuous-time reading in place of the step's velocity change (which overstates the hits at 1 ms),
that moved the trigger on the comparison's up-edges by one or two 1 kHz samples and their peaks by
4-8 % between steps (docs/convergence.md).
A per-sample IIR would also move its corner with the step. The filter's state is the damper's
(`reset` clears it): it advances in `sense`, by the time since the last `sense`, up to that
sense's reading (the output at t_s includes the reading at t_s).

The switch (damper protocol v2, `sense`): every `sample_period_s` the controller reads the
filtered acceleration; a sample with |a| >= `threshold_m_s2` is a trigger. The circuit is open from
`latency_s` after a trigger until `open_hold_s` after that, otherwise locked. Circuits
change at step boundaries: a step runs open when its start is at or after
trigger + latency, so the circuit follows a trigger exactly `latency_s` later when the
latency is a whole number of steps (at 1 ms, 3 ms), and within one step otherwise. A
damper that is never sensed (a version-1 ride, or the dyno without sensors) stays locked.
At a switch the force is continuous: the open circuit's force is the curve's at the new
rate; the locked circuit starts from the force the fork had.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields

import numpy as np

from forksim.damper.passive import LockoutParams, TwoStageParams, lockout_flow, lockout_step, two_stage_step
from forksim.damper.protocol import Sensors
from forksim.errors import InputError, ParameterError


@dataclass(frozen=True)
class ElectronicParams:
    """The controller's switch and its two circuits (module docstring)."""

    # chosen (no maker publishes a threshold in g; Live Valve offers 5 unlabelled sensitivity
    # levels): 30 m/s^2, ~3 g. A class A surface (ISO 8608, Gd(n0) = 16e-6 m^3, band to
    # 10 cycle/m) ridden at 3.7 m/s moves the axle by ~4 m/s^2 RMS ((2 pi)^4 Gd0 n0^2 v fc^3 / 3
    # with fc = 10 cycle/m x v), so a seated climb stays locked (30 m/s^2 is 7.5 standard
    # deviations); a 5 cm square edge at 3 m/s lifts the axle 50 mm within ~30 ms (~100 m/s^2).
    threshold_m_s2: float = 30.0
    # The accelerometer's output filter: one pole (an RC low-pass), as MEMS accelerometers of the
    # kind band-limit their analog output for anti-aliasing (Analog Devices ADXL316 data sheet
    # Rev. C, "Setting the bandwidth using CX, CY, and CZ": f_-3dB = 1 / (2 pi 32 kOhm C); its
    # Table 4 lists 50 Hz for C = 0.10 uF). Cut-off chosen: 50 Hz, the top of the 0-50 Hz band in
    # which measured off-road bicycle loading lies (docs/compare.md, "Why CFC 60"), so the bumps
    # that must trigger pass (a 5 cm edge at 3 m/s lifts the axle within ~30 ms: gain 0.95 at
    # 17 Hz), and a tenth of the 1 kHz sample's 500 Hz Nyquist (gain 0.10 there, 0.24 at 200 Hz):
    # a one-step spike of the model's acceleration is not a bump. It adds tau ln(a / (a - threshold))
    # to the latency after a step of a (tau = 3.18 ms: 0.52 ms at 200 m/s^2, 2.2 ms at 60 m/s^2).
    sensor_cutoff_hz: float = 50.0
    latency_s: float = 0.003         # Fox's claimed response, "just 3 milliseconds" (Bike Magazine 2018)
    sample_period_s: float = 0.001   # Live Valve reads its sensors "1,000 times per second" (ibid.)
    # chosen: 0.5 s, long enough to keep the fork open for the rear wheel's hit after the front's
    # (1.2 m wheelbase at 3 m/s: 0.4 s) and a landing's rebound (~0.3 s), shorter than the
    # 25 m of smooth run-out after each feature of the suite (the maker publishes no timer)
    open_hold_s: float = 0.5
    locked: LockoutParams = field(default_factory=LockoutParams)   # the passive lockout's circuit
    open: TwoStageParams = field(default_factory=TwoStageParams)   # the two-stage curve

    def __post_init__(self) -> None:
        who = "ElectronicParams"
        for name, lo in (("threshold_m_s2", 0.0), ("sensor_cutoff_hz", 0.0), ("sample_period_s", 0.0),
                         ("open_hold_s", 0.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > lo:
                raise ParameterError(f"{who}.{name} must be a finite number > {lo:g}, got {v!r}")
        v = self.latency_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ParameterError(f"{who}.latency_s must be a finite number >= 0, got {v!r}")
        if not isinstance(self.locked, LockoutParams):
            raise ParameterError(f"{who}.locked must be LockoutParams, got {type(self.locked).__name__}")
        if not isinstance(self.open, TwoStageParams):
            raise ParameterError(f"{who}.open must be TwoStageParams, got {type(self.open).__name__}")

    @classmethod
    def from_flat(cls, **kwargs: float) -> "ElectronicParams":
        """From a flat table (a params TOML): the switch's fields by name, a circuit's fields
        prefixed `locked_` or `open_` (e.g. `locked_blowoff_force_n = 900.0`)."""
        own = {f.name for f in fields(cls) if f.name not in ("locked", "open")}
        circuits = {"locked": {f.name for f in fields(LockoutParams)}, "open": {f.name for f in fields(TwoStageParams)}}
        top, sub = {}, {"locked": {}, "open": {}}
        for k, v in kwargs.items():
            prefix, _, rest = k.partition("_")
            if k in own:
                top[k] = v
            elif prefix in circuits and rest in circuits[prefix]:
                sub[prefix][rest] = v
            else:
                known = sorted(own) + [f"{c}_{n}" for c, ns in circuits.items() for n in sorted(ns)]
                raise ParameterError(f"ElectronicDamper: unknown parameter '{k}'; known: {', '.join(known)}")
        return cls(**top, locked=LockoutParams(**sub["locked"]), open=TwoStageParams(**sub["open"]))


STATE_NAMES = ("force_n", "rate_m_s", "locked_out", "blowoff_open", "axle_accel_m_s2", "sensor_accel_m_s2",
               "sensor_samples")


class ElectronicDamper:
    """The sensor-switched lockout (module docstring); a version-2 damper (it has `sense`)."""

    state_names = STATE_NAMES

    def __init__(self, params: ElectronicParams | None = None, **kwargs: float):
        if params is not None and kwargs:
            raise ParameterError(f"ElectronicDamper: give either params= or keyword fields, not both ({sorted(kwargs)})")
        if params is not None and not isinstance(params, ElectronicParams):
            raise ParameterError(f"ElectronicDamper: params must be ElectronicParams, got {type(params).__name__}")
        self.params = params if params is not None else ElectronicParams.from_flat(**kwargs)
        # pending triggers: sample times whose effect (trigger + latency) has not arrived yet
        self._pending: deque[float] = deque()
        self.reset(0.0)

    # -- the switch ------------------------------------------------------------------------
    def sense(self, sensors: Sensors) -> None:
        """Sample the accelerometer when a sample is due, then set the circuit for this step."""
        p = self.params
        t = float(sensors.t_s)
        eps = 1e-9 * max(1.0, abs(t))
        self._filter_to(t, float(sensors.axle_accel_m_s2))
        if self._sample_due(t):
            a = self._filtered
            self._samples += 1
            if abs(a) >= p.threshold_m_s2:
                self._pending.append(t)
            nxt = (t if self._next_sample_s is None else self._next_sample_s) + p.sample_period_s
            while nxt <= t + eps:        # steps longer than the sample period: sample every step
                nxt += p.sample_period_s
            self._next_sample_s = nxt
        self._sensed_s = t
        while self._pending and self._pending[0] + p.latency_s <= t + eps:
            self._effective_trigger_s = self._pending.popleft()
        want_open = self._open_at(t, self._effective_trigger_s)
        if want_open and self._locked:
            self._locked = False
        elif not want_open and not self._locked:
            self._locked = True          # the oil column takes the force the fork had
            self._lock_force = self._force

    def _filtered_at(self, t: float, accel: float | None = None) -> float:
        """The accelerometer filter's output at t, its input the line from the last sense's reading
        to `accel` at t (the exact solution of tau y' = u - y for u linear in time: module docstring);
        `accel` None holds the last reading (what a predictor can know before t's reading arrives).
        The state is left as is."""
        u0 = self._accel
        u1 = u0 if accel is None else accel
        if self._filtered_s is None:
            return self._filtered
        h = t - self._filtered_s
        if h < 0.0:
            raise InputError(f"ElectronicDamper.sense: time went back from {self._filtered_s!r} s to "
                                 f"{t!r} s without a reset")
        if h == 0.0:
            return self._filtered
        tau = 1.0 / (2.0 * math.pi * self.params.sensor_cutoff_hz)
        lag = tau * (u1 - u0) / h           # tau m: how far a ramp's output trails its input
        return u1 - lag + (self._filtered - u0 + lag) * math.exp(-h / tau)

    def _filter_to(self, t: float, accel: float) -> None:
        if self._filtered_s is None:     # the first reading: the filter starts at rest, as the lower is
            self._accel, self._filtered_s = accel, t
            return
        self._filtered = self._filtered_at(t, accel)
        self._accel, self._filtered_s = accel, t

    def _sample_due(self, t: float) -> bool:
        return self._next_sample_s is None or t >= self._next_sample_s - 1e-9 * max(1.0, abs(t))

    @property
    def sensor_accel_m_s2(self) -> float:
        """What the controller reads: the accelerometer's filtered output at the last sense."""
        return self._filtered

    def _open_at(self, t: float, trigger_s: float | None) -> bool:
        """The switch's rule: open from `latency_s` after the trigger in effect until `open_hold_s` later."""
        p = self.params
        eps = 1e-9 * max(1.0, abs(t))
        return trigger_s is not None and t < trigger_s + p.latency_s + p.open_hold_s - eps

    def _circuit_at(self, t: float) -> bool:
        """Whether the step starting at t runs open: what `sense` at t will decide, from the triggers
        already sampled and the sample due at t. That sample acts `latency_s` later, so only a zero
        latency lets it change this step, and then the reading at t, which has not arrived, decides
        it: the filter is extrapolated with the last reading held, so at zero latency a crossing
        that the new reading alone makes or unmakes is mispredicted (the step applies the other
        circuit's force for that one step; at the default 3 ms the prediction is exact)."""
        p = self.params
        eps = 1e-9 * max(1.0, abs(t))
        triggers = list(self._pending)
        if self._sample_due(t) and abs(self._filtered_at(t)) >= p.threshold_m_s2:
            triggers.append(t)
        trigger = self._effective_trigger_s
        for s in triggers:
            if s + p.latency_s > t + eps:
                break
            trigger = s
        return self._open_at(t, trigger)

    @property
    def is_open(self) -> bool:
        return not self._locked

    # -- Damper protocol ---------------------------------------------------------------------
    def reset(self, travel_m: float) -> None:
        self._locked = True              # firm by default, as the product is
        self._force = self._lock_force = 0.0
        self._rate = 0.0
        self._sens = 0.0
        self._opening = float(lockout_flow(self.params.locked, 0.0)[2])
        self._accel = 0.0                # the last sense's reading (where the filter's input line starts)
        self._filtered = 0.0             # the filter's output: at rest, as the lower is
        self._filtered_s: float | None = None
        self._samples = 0
        self._next_sample_s: float | None = None
        self._effective_trigger_s: float | None = None
        self._sensed_s: float | None = None    # the last sense's time (the step it set the circuit of)
        self._pending.clear()

    def advance(self, dt_s: float, travel_m: float, rate_m_s: float) -> None:
        v = float(rate_m_s)
        if self._locked:
            f, _, opening, sens = lockout_step(self.params.locked, self._lock_force, v, dt_s)
            self._lock_force = f
        else:
            (f, sens), opening = two_stage_step(self.params.open, v), 0.0
        self._force, self._rate, self._sens, self._opening = f, v, sens, opening

    def predict(self, dt_s: float, travel_m: float, rate_m_s: float) -> tuple[float, float]:
        """(force_n, rate_sensitivity_n_s_m) at the end of the next step, without taking it (the
        protocol's predictor): in the circuit that step will run in (the next `sense` comes one step
        after the last), the locked column's step or the open curve at the rate."""
        v = float(rate_m_s)
        is_open = self._circuit_at(self._sensed_s + dt_s) if self._sensed_s is not None else not self._locked
        if is_open:
            return two_stage_step(self.params.open, v)
        f0 = self._lock_force if self._locked else self._force     # a switch takes the force the fork had
        f, _, _, sens = lockout_step(self.params.locked, f0, v, dt_s)
        return f, sens

    def force_n(self) -> float:
        return self._force

    def rate_sensitivity_n_s_m(self) -> float:
        return self._sens

    def state(self) -> np.ndarray:
        return np.array([self._force, self._rate, 1.0 if self._locked else 0.0, self._opening, self._accel,
                         self._filtered, float(self._samples)])
