"""Passive fork dampers for comparison with the auto-tuning one: linear, two-stage, lockout.

Their circuits are also the electronic lockout's (forksim.damper.electronic).

All three implement `forksim.damper.protocol.Damper`. Their force-velocity
curves are C1 (continuous slope), so `rate_sensitivity_n_s_m` is well defined
everywhere, including at zero rate where compression meets rebound.

Where the numbers come from (each also says so next to its default):

- Shape. A trail-fork damper has a low-speed circuit (a fixed port, often with
  a needle) and a high-speed circuit (a shim stack or spring-loaded valve over
  larger ports that opens with force); "with enough force, the shims flex ...
  and the ports are opened" (Bikerumor suspension setup series part 3, with
  RockShox, Fox, Manitou and Cane Creek engineers,
  bikerumor.com/2014/08/07/suspension-setup-series-3-...). Published dyno
  curves of such forks are digressive: steep up to a knee, then a much flatter
  slope. We model each direction as
  `F(v) = c_hs v + (c_ls - c_hs) v_k tanh(v / v_k)`: slope `c_ls` at low speed,
  `c_hs` far above the knee `v_k`.
- Knee velocity 0.2 m/s, chosen because it separates rider-induced motion
  (pedal bob and weight shifts move a fork at well under 0.1 m/s) from bump
  impacts (a square edge or landing drives it at 0.5-3 m/s: the bump-average
  velocity height / time-to-crest of shimrestacker.com/physics/response/bump-velocity),
  and it sits in the 0.1-0.35 m/s band where fork dyno curves bend.
- Magnitudes, sized from damping ratios on the setup the ride builds for the
  default rider (`SETUP_*`: 75 kg rider, the bike, the fork set to 25 % sag in the
  standing attack position, forksim.bike.setup; measured there: 32.0 kg carried
  along the fork's axis, air spring rate 8.47 kN/m at sag, so critical damping
  `2 sqrt(k m)` = 1041 N s/m; tests/fork/test_passive_dampers.py checks these
  against the ride): linear zeta 0.9; low-speed compression zeta 0.8 (supportive
  but not harsh), low-speed rebound zeta 1.1 (the usual "returns without
  overshoot" rebound setting), high-speed slopes 0.28 and 0.35 of those (the
  digressive shape), which gives ~0.5 kN of compression force at 1 m/s, the
  order of open-mode fork damping. One setup per rider: the ratios are the
  shape, these numbers the size (a heavier rider would scale them by sqrt(k m)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from forksim import schema
from forksim.errors import ParameterError, SimulationDiverged
from forksim.schema import param


#: The setup the passive dampers are sized for (module docstring): the default rider's fork as the
#: ride sets it up, measured (forksim.bike.setup.Ride: fork_load_n / g, reference spring's rate at sag).
SETUP_SPRUNG_MASS_KG = 32.0
SETUP_RATE_N_M = 8470.0
#: Critical damping of that setup, 2 sqrt(k m) = 1041 N s/m.
SETUP_CRITICAL_N_S_M = 2.0 * math.sqrt(SETUP_RATE_N_M * SETUP_SPRUNG_MASS_KG)
#: Damping ratios at sag (chosen, module docstring) and the digressive high/low-speed ratios.
LINEAR_ZETA, COMPRESSION_ZETA, REBOUND_ZETA = 0.9, 0.8, 1.1
COMPRESSION_HIGH_RATIO, REBOUND_HIGH_RATIO = 250.0 / 900.0, 450.0 / 1300.0
#: Upper bound of a damping coefficient, chosen: 1000 x a trail fork's (~1 kN s/m), far above any fork.
MAX_DAMPING_N_S_M = 1.0e6
DAMPING_WHY = "chosen: 1000 x a trail fork's damping"
#: Upper bound of a knee or blend velocity, chosen: 10 m/s, above any fork shaft speed on a bike.
MAX_SPEED_M_S = 10.0
SPEED_WHY = "chosen: above any fork shaft speed"


def _params_from_kwargs(cls: type, params: object, kwargs: dict, owner: str):
    """A damper's params dataclass from `params=` or from keyword fields (not both)."""
    if params is not None and kwargs:
        raise ParameterError(f"{owner}: give either params= or keyword fields, not both ({sorted(kwargs)})")
    if params is not None:
        if not isinstance(params, cls):
            raise ParameterError(f"{owner}: params must be {cls.__name__}, got {type(params).__name__}")
        return params
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ParameterError(source=owner, key=unknown[0], problem=f"unknown parameter; known: "
                                                                   f"{', '.join(sorted(known))}")
    return cls(**kwargs)


# --------------------------------------------------------------------------- linear
@dataclass(frozen=True)
class LinearParams:
    """`F = c v` in both directions."""

    damping_n_s_m: float = param(float(round(LINEAR_ZETA * SETUP_CRITICAL_N_S_M)), gt=0.0, le=MAX_DAMPING_N_S_M,
                                 why=DAMPING_WHY)
    # ^ sized: zeta 0.9 on the default rider's setup (937 N s/m)

    def __post_init__(self) -> None:
        schema.check(self, error=ParameterError, source="LinearParams")


class LinearDamper:
    """A linear viscous damper, `force = c * rate`; memoryless."""

    state_names = ("force_n", "rate_m_s")

    def __init__(self, params: LinearParams | None = None, **kwargs: float):
        self.params = _params_from_kwargs(LinearParams, params, kwargs, "LinearDamper")
        self._rate = 0.0

    def reset(self, travel_m: float) -> None:
        self._rate = 0.0

    def advance(self, dt_s: float, travel_m: float, rate_m_s: float) -> None:
        self._rate = float(rate_m_s)

    def force_n(self) -> float:
        return self.params.damping_n_s_m * self._rate

    def rate_sensitivity_n_s_m(self) -> float:
        return self.params.damping_n_s_m

    def state(self) -> np.ndarray:
        return np.array([self.force_n(), self._rate])


# --------------------------------------------------------------------------- two-stage
@dataclass(frozen=True)
class TwoStageParams:
    """Digressive low/high-speed circuits, compression and rebound (module docstring)."""

    compression_low_n_s_m: float = param(float(round(COMPRESSION_ZETA * SETUP_CRITICAL_N_S_M)), gt=0.0,
                                         le=MAX_DAMPING_N_S_M, why=DAMPING_WHY)
    # ^ sized: zeta 0.8 at sag (833 N s/m, module docstring)
    compression_high_n_s_m: float = param(float(round(COMPRESSION_HIGH_RATIO * COMPRESSION_ZETA * SETUP_CRITICAL_N_S_M)),
                                          gt=0.0, le=MAX_DAMPING_N_S_M, why=DAMPING_WHY)
    # ^ chosen shape: 0.28 of low speed, digressive (231 N s/m)
    compression_knee_m_s: float = param(0.20, gt=0.0, le=MAX_SPEED_M_S, why=SPEED_WHY)
    # ^ chosen: pedal bob < 0.1 m/s < knee < bump impacts
    rebound_low_n_s_m: float = param(float(round(REBOUND_ZETA * SETUP_CRITICAL_N_S_M)), gt=0.0, le=MAX_DAMPING_N_S_M,
                                     why=DAMPING_WHY)
    # ^ sized: zeta 1.1 at sag (1145 N s/m)
    rebound_high_n_s_m: float = param(float(round(REBOUND_HIGH_RATIO * REBOUND_ZETA * SETUP_CRITICAL_N_S_M)), gt=0.0,
                                      le=MAX_DAMPING_N_S_M, why=DAMPING_WHY)
    # ^ chosen shape: 0.35 of low speed (396 N s/m)
    rebound_knee_m_s: float = param(0.20, gt=0.0, le=MAX_SPEED_M_S, why=SPEED_WHY)
    # ^ chosen: as compression
    blend_m_s: float = param(0.01, gt=0.0, le=MAX_SPEED_M_S, why=SPEED_WHY)
    # ^ chosen: width over which compression hands over to rebound at v = 0 (C1 join)

    def __post_init__(self) -> None:
        c = "TwoStageParams"
        schema.check(self, error=ParameterError, source=c)
        for side in ("compression", "rebound"):
            lo, hi = getattr(self, f"{side}_low_n_s_m"), getattr(self, f"{side}_high_n_s_m")
            if hi > lo:
                raise ParameterError(
                    f"{c}.{side}_high_n_s_m must be <= {side}_low_n_s_m = {lo:g} (digressive), got {hi:g}")
        if self.blend_m_s > 0.5 * min(self.compression_knee_m_s, self.rebound_knee_m_s):
            raise ParameterError(f"{c}.blend_m_s must be <= half the smaller knee "
                                 f"({0.5 * min(self.compression_knee_m_s, self.rebound_knee_m_s):g}), "
                                 f"got {self.blend_m_s:g}")
        # The blended curve must rise everywhere (a falling damper curve would create energy).
        v = np.linspace(-6.0, 6.0, 4001)
        slope = two_stage_force(self, v)[1]
        if np.min(slope) <= 0.0:
            raise ParameterError(f"{c}: force must rise with rate; compression and rebound low-speed "
                                 f"slopes too far apart for blend_m_s = {self.blend_m_s:g} "
                                 f"(min slope {np.min(slope):g} N s/m)")


def _digressive(v, c_ls: float, c_hs: float, v_k: float):
    """`c_hs v + (c_ls - c_hs) v_k tanh(v / v_k)` and its slope."""
    t = np.tanh(v / v_k)
    return c_hs * v + (c_ls - c_hs) * v_k * t, c_hs + (c_ls - c_hs) * (1.0 - t * t)


def two_stage_force(p: TwoStageParams, v):
    """Force (N) and d force / d rate (N s/m) of the two-stage curve at rate(s) `v` (m/s).

    The compression curve rules for v >> blend, the rebound curve for v << -blend;
    a tanh weight joins them smoothly around zero rate.
    """
    fc, dc = _digressive(v, p.compression_low_n_s_m, p.compression_high_n_s_m, p.compression_knee_m_s)
    fr, dr = _digressive(v, p.rebound_low_n_s_m, p.rebound_high_n_s_m, p.rebound_knee_m_s)
    tw = np.tanh(v / p.blend_m_s)
    w = 0.5 * (1.0 + tw)
    dw = 0.5 * (1.0 - tw * tw) / p.blend_m_s
    return w * fc + (1.0 - w) * fr, w * dc + (1.0 - w) * dr + dw * (fc - fr)


def two_stage_step(p: TwoStageParams, v: float) -> tuple[float, float]:
    """Force and slope of the two-stage curve at one rate: a scalar copy of `two_stage_force`
    (math, not numpy: this runs every physics step)."""
    tc, tr, tw = math.tanh(v / p.compression_knee_m_s), math.tanh(v / p.rebound_knee_m_s), math.tanh(v / p.blend_m_s)
    fc = p.compression_high_n_s_m * v + (p.compression_low_n_s_m - p.compression_high_n_s_m) * p.compression_knee_m_s * tc
    dc = p.compression_high_n_s_m + (p.compression_low_n_s_m - p.compression_high_n_s_m) * (1.0 - tc * tc)
    fr = p.rebound_high_n_s_m * v + (p.rebound_low_n_s_m - p.rebound_high_n_s_m) * p.rebound_knee_m_s * tr
    dr = p.rebound_high_n_s_m + (p.rebound_low_n_s_m - p.rebound_high_n_s_m) * (1.0 - tr * tr)
    w = 0.5 * (1.0 + tw)
    dw = 0.5 * (1.0 - tw * tw) / p.blend_m_s
    return w * fc + (1.0 - w) * fr, w * dc + (1.0 - w) * dr + dw * (fc - fr)


class TwoStageDamper:
    """A conventional digressive trail-fork damper; memoryless in rate."""

    state_names = ("force_n", "rate_m_s")

    def __init__(self, params: TwoStageParams | None = None, **kwargs: float):
        self.params = _params_from_kwargs(TwoStageParams, params, kwargs, "TwoStageDamper")
        self.reset(0.0)

    def reset(self, travel_m: float) -> None:
        self._rate, self._force, self._slope = 0.0, 0.0, float(two_stage_force(self.params, 0.0)[1])

    def advance(self, dt_s: float, travel_m: float, rate_m_s: float) -> None:
        self._rate = float(rate_m_s)
        self._force, self._slope = two_stage_step(self.params, self._rate)

    def force_n(self) -> float:
        return self._force

    def rate_sensitivity_n_s_m(self) -> float:
        return self._slope

    def state(self) -> np.ndarray:
        return np.array([self._force, self._rate])


# --------------------------------------------------------------------------- lockout
@dataclass(frozen=True)
class LockoutParams:
    """A manual lockout: compression port shut behind a stiff oil column, a blow-off valve.

    Maxwell model: the oil column (stiffness k) in series with the flow circuits.
    The circuits pass a flow, expressed as the fork rate `q(F)` it allows under
    force F: a tiny compression bleed, the open rebound circuit, and a blow-off
    valve that opens above `blowoff_force_n`. Then `dF/dt = k (rate - q(F))`.
    """

    hydraulic_stiffness_n_m: float = param(6.0e6, gt=0.0, le=1.0e9, why="chosen: ~170 x the 6 MN/m cartridge")
    # ^ beta A_m1^2 / V_l0 of the paper's cartridge (docs/fork.md)
    bleed_damping_n_s_m: float = param(3.0e4, gt=0.0, le=1.0e8, why="chosen: ~3000 x the default bleed")
    # ^ chosen: 150 N of pedal bob creeps 5 mm/s, ~1 mm per pedal stroke at 90 rpm
    rebound_damping_n_s_m: float = param(float(round(REBOUND_ZETA * SETUP_CRITICAL_N_S_M)), gt=0.0)
    # ^ sized: = two-stage low-speed rebound (lockout shuts compression only)
    blowoff_force_n: float = param(1000.0, gt=0.0, le=1.0e5, why="chosen: 100 x the default")
    # ^ chosen: ~3x the fork's 314 N static load: above pedalling and braking, below impacts
    blowoff_damping_n_s_m: float = param(500.0, gt=0.0)
    # ^ chosen: blow-off port slope, between two-stage high and low speed
    transition_n: float = param(40.0, gt=0.0)
    # ^ chosen: half-width of the C1 force band over which a circuit cracks open

    def __post_init__(self) -> None:
        c = "LockoutParams"
        schema.check(self, error=ParameterError, source=c)
        for name, hi, what in (("rebound_damping_n_s_m", self.bleed_damping_n_s_m, "bleed_damping_n_s_m"),
                               ("blowoff_damping_n_s_m", self.bleed_damping_n_s_m, "bleed_damping_n_s_m"),
                               ("transition_n", 0.5 * self.blowoff_force_n, "blowoff_force_n / 2")):
            if getattr(self, name) > hi:
                raise ParameterError(source=c, key=name, problem=f"must be <= {what} = {hi:g}, "
                                                                 f"got {getattr(self, name):g}")


def _ramp(u: float, h: float) -> tuple[float, float]:
    """C1 ramp: 0 below -h, u above h, a parabola between; value and slope."""
    if u <= -h:
        return 0.0, 0.0
    if u >= h:
        return u, 1.0
    return (u + h) ** 2 / (4.0 * h), (u + h) / (2.0 * h)


def lockout_flow(p: LockoutParams, force_n: float) -> tuple[float, float, float]:
    """Rate `q(F)` the circuits pass under force F, dq/dF, and the blow-off opening in [0, 1].

    q rises monotonically with F (slope >= 1 / bleed), so the implicit step has one root.
    """
    h = p.transition_n
    rb, drb = _ramp(-force_n - h, h)  # rebound circuit: shut at F >= 0, fully open below -2h (so q(0) = 0: at rest)
    bo, dbo = _ramp(force_n - p.blowoff_force_n, h)
    g_reb = 1.0 / p.rebound_damping_n_s_m - 1.0 / p.bleed_damping_n_s_m
    q = force_n / p.bleed_damping_n_s_m - g_reb * rb + bo / p.blowoff_damping_n_s_m
    dq = 1.0 / p.bleed_damping_n_s_m + g_reb * drb + dbo / p.blowoff_damping_n_s_m
    return q, dq, dbo


_LOCKOUT_MAX_NEWTON = 60


def lockout_step(p: LockoutParams, force_n: float, rate_m_s: float, dt_s: float) -> tuple[float, float, float, float]:
    """One backward-Euler step of `dF/dt = k (rate - q(F))` from force_n: (F, q, blow-off opening,
    dF/drate of the step), solved by safeguarded Newton (the residual rises with F: one root)."""
    kdt = p.hydraulic_stiffness_n_m * dt_s
    f0, v = float(force_n), float(rate_m_s)
    lo, hi = -math.inf, math.inf
    q0, dq0, _ = lockout_flow(p, f0)
    f = f0 + kdt * (v - q0) / (1.0 + kdt * dq0)
    tol = 1e-12 * (1.0 + abs(f0) + kdt * abs(v))  # Newton is quadratic: tight costs ~1 iteration
    for _ in range(_LOCKOUT_MAX_NEWTON):
        q, dq, _ = lockout_flow(p, f)
        r = f - f0 - kdt * (v - q)
        if r > 0.0:
            hi = min(hi, f)
        else:
            lo = max(lo, f)
        f_new = f - r / (1.0 + kdt * dq)
        if not (lo < f_new < hi) and math.isfinite(lo) and math.isfinite(hi):
            f_new = 0.5 * (lo + hi)
        if abs(f_new - f) <= tol:
            f = f_new
            break
        f = f_new
    else:
        raise SimulationDiverged(math.nan, f"lockout step did not converge (F = {f:g} N, rate = {v:g} m/s)")
    q, dq, opening = lockout_flow(p, f)
    return f, q, opening, kdt / (1.0 + kdt * dq)


class LockoutDamper:
    """A locked-out fork: stiff below the blow-off force, then a blow-off circuit.

    The force is a state: each step is backward Euler on `dF/dt = k (v - q(F))`
    (`lockout_step`: L-stable, so the 6e6 N/m oil column cannot ring numerically). The
    rate sensitivity is the exact derivative of that step, `k dt / (1 + k dt q'(F))`.
    """

    state_names = ("force_n", "rate_m_s", "flow_rate_m_s", "blowoff_open", "stored_energy_j")

    def __init__(self, params: LockoutParams | None = None, **kwargs: float):
        self.params = _params_from_kwargs(LockoutParams, params, kwargs, "LockoutDamper")
        self.reset(0.0)

    def reset(self, travel_m: float) -> None:
        self._force = 0.0
        self._rate = 0.0
        q, dq, opening = lockout_flow(self.params, 0.0)
        self._flow, self._opening = q, opening
        self._sens = 0.0

    def advance(self, dt_s: float, travel_m: float, rate_m_s: float) -> None:
        f, q, opening, sens = lockout_step(self.params, self._force, float(rate_m_s), dt_s)
        self._force, self._rate, self._flow, self._opening, self._sens = f, float(rate_m_s), q, opening, sens

    def predict(self, dt_s: float, travel_m: float, rate_m_s: float) -> tuple[float, float]:
        """(force_n, rate_sensitivity_n_s_m) at the end of the step `advance` would take, without
        taking it (the protocol's predictor): the oil column's force moves at a constant rate, so the
        force applied over a step is linearised about this step, not the last."""
        f, _, _, sens = lockout_step(self.params, self._force, float(rate_m_s), dt_s)
        return f, sens

    def force_n(self) -> float:
        return self._force

    def rate_sensitivity_n_s_m(self) -> float:
        return self._sens

    def stored_energy_j(self) -> float:
        """Elastic energy in the compressed oil column, F^2 / (2 k)."""
        return self._force**2 / (2.0 * self.params.hydraulic_stiffness_n_m)

    def state(self) -> np.ndarray:
        return np.array([self._force, self._rate, self._flow, self._opening, self.stored_energy_j()])
