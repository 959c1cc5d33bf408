"""The fork-damper plugin point: what the ride asks of any damper.

A damper is advanced exactly once per physics step. MuJoCo's semi-implicit
Euler moves the fork at the step's *end* rate for the whole step, so the
damper is told that the fork travelled at constant `rate_m_s` over the last
`dt_s` and ended at `travel_m`. It then reports:

- `force_n`: the axial force it puts on the fork at the end of the step,
  positive resisting compression (pushing toward extension); for the paper's
  damper `p_l A_m1 - p_b A_m2 - p_a A_m3`.
- `rate_sensitivity_n_s_m`: d(force_n)/d(rate_m_s) over that step, the
  local damping (>= 0 for a dissipative damper). The coupling adds it to the
  joint's implicit damping, so a stiff (locked-out) damper stays stable at a
  1 ms step: for a fork locked by oil compressibility this is about
  `beta A_m1^2 / V_l * dt_s`; for a linear damper it is `c`.
- `state()`: a float64 array of logged values, named by `state_names`
  (SI units in the names, e.g. `p_l_pa`, `x_cn_m`, `q1_m3_s`). The names are the log's /damper
  fields as they are: each an ASCII identifier that is no Python keyword, none `t_s` or `t_ns`,
  none twice (forksim.log.schemas.field_names_problem; the registry refuses others when the
  damper is made, forksim.fork.registry.check_damper).

Travel is fork compression in metres (0 at full extension, positive
compressing); rate is its time derivative. A user's damper is any class with
these members and a constructor taking keyword parameters (or none); it is
selected with `--fork package.module:Class`.

Version 2 of the protocol (`PROTOCOL_VERSION`) adds one optional member for a
damper that switches on what sensors read, as an electronic lockout does:
`sense(sensors)`, called once per step before `advance` with the `Sensors` of
that step. A damper without it (every version-1 damper) is never sensed and
rides as before. A law switched in `sense` is the law of that step's `advance`, while the step's
force was set before it: keep the force continuous across a switch, or the step logs a force no
step applied (docs/fork.md, section 4, "Sensing"; the ride warns once where it sees one).

Also optional, in either version: `position_stiffness_n_m()`, d(force_n)/d(travel_m) at the
last state, for a damper whose force is held by its deflection (the rigid fork's lock). The
coupling then treats that stiffness as it treats the spring's, at the step's end travel, so a
stiff lock is integrated by backward Euler and its logged force is the force it applied. A
damper without it is a function of its rate and its own states, as before.

Also optional, in either version: `predict(dt_s, travel_m, rate_m_s)`, the `(force_n,
rate_sensitivity_n_s_m)` at the end of the step `advance(dt_s, travel_m, rate_m_s)` would take,
without taking it (the damper's state is left as it was), or None where it cannot say. The
coupling then linearises the damper's force over each step about that predicted step, at the
step's start rate extrapolated by the last step's change, instead of about the last step: for a
damper whose force moves at a constant rate (an oil column that stiffens with travel, valves that
open within a step) the force applied is then its end-of-step force (forksim.fork.coupling).
A damper has either `predict` or `position_stiffness_n_m`, not both (a predicted step already
moves the travel); the auto-tuning, lockout and electronic dampers have `predict`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

#: The damper protocol's version: 1 = the members of `Damper`; 2 adds the optional `sense`.
PROTOCOL_VERSION = 2


@dataclass(frozen=True)
class Sensors:
    """What a sensor-switched damper may read at the start of a step (SI units).

    t_s: simulated time.
    axle_accel_m_s2: acceleration of the fork's lower leg (the axle) along the fork's slide axis
        at t_s, positive toward compression, gravity removed: what an accelerometer on the lower
        reads. The ride gives the axle velocity's change over the step starting at t_s, over dt
        (the acceleration of its start state, as the ride's integrator applies it:
        forksim.fork.coupling.ForkCoupling.step_accel_m_s2).
    """

    t_s: float
    axle_accel_m_s2: float


@runtime_checkable
class Damper(Protocol):
    """One fork damper, advanced once per physics step."""

    #: Names of the values `state()` returns, in order; SI units in the names.
    state_names: tuple[str, ...]

    def reset(self, travel_m: float) -> None:
        """Put the damper at rest (no flow, equilibrium pressures) at `travel_m`."""

    def advance(self, dt_s: float, travel_m: float, rate_m_s: float) -> None:
        """Advance internal states over one step of constant fork rate, ending at `travel_m`."""

    def force_n(self) -> float:
        """Axial force at the end of the last step; positive resists compression."""

    def rate_sensitivity_n_s_m(self) -> float:
        """d(force_n)/d(rate_m_s) over the last step, for implicit coupling."""

    def state(self) -> np.ndarray:
        """Logged values at the end of the last step, ordered as `state_names`."""


@runtime_checkable
class SensingDamper(Damper, Protocol):
    """A version-2 damper that reads sensors each step (see the module docstring)."""

    def sense(self, sensors: Sensors) -> None:
        """Read this step's sensors; called once per step, before `advance`."""
