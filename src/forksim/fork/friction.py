"""Seal and bushing friction of a telescopic fork, with break-out (stiction), made implicit.

The force law is the smoothed Stribeck + Coulomb curve of MathWorks Simscape's Translational
Friction block (its reference [1]: Armstrong and Canudas de Wit, "Friction Modeling and
Compensation", The Control Handbook, CRC Press 1995), without its viscous term:

    F(v) = sqrt(2 e) (F_brk - F_C) exp(-(v / v_St)^2) (v / v_St) + F_C tanh(v / v_Coul)
    v_St = v_brk sqrt(2),   v_Coul = v_brk / 10

F rises from 0 through its steepest slope at v = 0, peaks at the break-out force F_brk at
v = v_brk and falls to the Coulomb (sliding) level F_C beyond: a fork held by less than F_brk
creeps at the tiny rate the slope at zero allows (F / slope), and one pushed past F_brk breaks
away and slides at F_C. The peak is the "breakaway friction" ("the sum of the Coulomb and
Stribeck frictions at the vicinity of zero velocity", Simscape's page).

Why implicit. At 1 ms an explicit force this steep near v = 0 (slope ~ 5e5 N s/m on the fork's
~1.7 kg effective mass: slope dt / m ~ 300, against a stability limit of 2) would ring. The
coupling therefore applies friction as joint damping, which MuJoCo's implicitfast integrator
treats implicitly: the step's friction force is `D_f v_{n+1}` with D_f >= 0 a secant of the curve,
`D_f = F(s) / s` (its slope at s = 0). It can never reverse the motion or put energy in (it
dissipates `D_f v_{n+1}^2 dt` each step, which is the logged force times the step's
displacement), it holds a stuck fork (D_f ~ 5.5e5 N s/m), and a sliding one feels ~F_C.

Which secant: at the end rate v* the step is predicted to reach on the curve, at most
F_brk / |v_n| (`friction_damping_step`). The start rate's secant, used before, lags a break-out
by several steps: while the load on a held fork rises past F_brk, the creep rate grows only by
the ratio load / F(v_n) per step, and as long as D_f stays large the seal carries the whole load
(94 N, 2.4 F_brk, before a 1 ms ride's fork slid on the 10 cm edge; 59 N at 0.25 ms): a delay
of a number of steps, so its error falls only with the step. v* is the implicit step's own
answer for the curve: the fork's end rate is `w / (1 + h D_f)` (the Sherman-Morrison form of
the implicit step for one dof's damping), w the end rate without friction and h = dt mu / (1 +
dt mu D_other) its mobility (mu: the joint's inverse effective mass, (M^-1)_ff; D_other: the
joint's other implicit damping), so friction on the curve means `v* + h F(v*) = w`
(`implicit_end_rate`). The coupling predicts w from its last steps and the step's applied load on
the lowers, which a touchdown changes within a step (forksim.fork.coupling).
Where the predicted load stays below F_brk, v* is a held rate (|v*| <= v_brk) and D_f holds the
fork; where it passes F_brk there is no held rate, v* lies on the sliding branch, and the step
lets go at once with the force F(v*) ~ F_C (tests/fork/test_friction.py: the seal never holds
more than F_brk on a load step, and the fork breaks out at the same time at 1 ms and 0.25 ms).
The bound F_brk / |v_n| (where a sliding fork is predicted to stop within the step) keeps the
force the step starts with, D_f v_n, at most F_brk: the continuous-time acceleration a sensor
reads at the step's start (forksim.fork.coupling.ForkCoupling.axle_accel_m_s2) then sees no
friction spike (unbounded, the secant of a stop, ~5e5 N s/m, times the start rate of 3 mm/s
read 500 m/s^2 on the locked electronic fork's lowers). The solve is a safeguarded Newton from
the sliding (or the zero-rate slope's) answer, 2-4 curve evaluations: 0.25 us a step against the
start-rate secant's 0.03 us (CPU, best of 7, this machine). Measured against the alternative, MuJoCo's
joint `frictionloss` (solved by its constraint solver, implicit too) with the Stribeck excess
added: on the test stand both hold the fork until ~40 N and slide at ~25 N, but frictionloss
made the bike's step 1.5 us slower (the solver runs every step for its row) and its force is
mixed with the end stop's in `qfrc_constraint`; docs/fork.md.

Numbers (`FrictionParams`): no published N value for an MTB fork's seal and bushing friction
was found; F_C = 25 N sliding, F_brk = 1.6 F_C = 40 N break-out, chosen: 7-12 % of the fork's
static load at sag (the ride's ~260 N), a stick band of about +-5 mm on the ~7 N/mm air spring
(the scatter riders see in sag readings), small against ride loads; air forks have several
sliding seals (Vorsprung Suspension, "What is fork stiction?"). v_brk = 0.5 mm/s, chosen: far
below pedal-bob rates (10-50 mm/s) so bob slides at F_C, while a fork held below F_brk creeps
by less than 0.15 mm on the test stand under a load rising at 20 N/s. `fork_friction_n` in the ride's config sets F_C; F_brk follows the ratio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from forksim import schema
from forksim.errors import ParameterError
from forksim.jit import njit
from forksim.schema import param

#: Break-out over sliding friction, chosen: 40 N over 25 N (module docstring).
BREAKOUT_RATIO = 1.6
#: Break-out velocity, chosen (module docstring).
BREAKOUT_VELOCITY_M_S = 0.5e-3
#: sqrt(2 e): makes the Stribeck term peak at F_brk - F_C where v = v_brk.
_SQRT_2E = math.sqrt(2.0 * math.e)


@dataclass(frozen=True)
class FrictionParams:
    """Seal and bushing friction along the slide axis (module docstring for the numbers)."""

    coulomb_n: float = param(25.0, ge=0.0)
    breakout_n: float = param(25.0 * BREAKOUT_RATIO, ge=0.0)
    breakout_velocity_m_s: float = param(BREAKOUT_VELOCITY_M_S, gt=0.0)

    def __post_init__(self) -> None:
        schema.check(self, error=ParameterError, source="FrictionParams")
        if self.breakout_n < self.coulomb_n:
            raise ParameterError(source="FrictionParams", key="breakout_n",
                                 problem=f"must be >= coulomb_n = {self.coulomb_n:g}, got {self.breakout_n:g}")

    @classmethod
    def sliding(cls, coulomb_n: float) -> "FrictionParams":
        """Friction sliding at `coulomb_n`, breaking out at BREAKOUT_RATIO times that."""
        return cls(coulomb_n=float(coulomb_n), breakout_n=float(coulomb_n) * BREAKOUT_RATIO)

    @property
    def active(self) -> bool:
        return self.breakout_n > 0.0


@njit
def friction_force(v, coulomb_n, breakout_n, breakout_velocity_m_s):
    """The Stribeck + Coulomb curve F(v) (odd in v; positive v gives a positive force)."""
    v_st = breakout_velocity_m_s * math.sqrt(2.0)
    v_coul = 0.1 * breakout_velocity_m_s
    r = v / v_st
    return _SQRT_2E * (breakout_n - coulomb_n) * math.exp(-r * r) * r + coulomb_n * math.tanh(v / v_coul)


@njit
def friction_damping(v, coulomb_n, breakout_n, breakout_velocity_m_s):
    """D_f = F(|v|) / |v| for a step starting at rate v: the curve's secant, and its slope at
    v = 0 (module docstring). >= 0; 0 without friction."""
    if breakout_n <= 0.0:
        return 0.0
    s = abs(v)
    if s == 0.0:             # the limit of F(s) / s: the slope at zero
        v_st = breakout_velocity_m_s * math.sqrt(2.0)
        v_coul = 0.1 * breakout_velocity_m_s
        return _SQRT_2E * (breakout_n - coulomb_n) / v_st + coulomb_n / v_coul
    return friction_force(s, coulomb_n, breakout_n, breakout_velocity_m_s) / s


#: Iterations of the end-rate solve (safeguarded Newton; 2-4 suffice, the bound is a guard).
_MAX_ITERATIONS = 60
#: Its tolerance on the rate, relative to v_brk (chosen: far below any secant's sensitivity).
_RATE_TOL = 1e-9


@njit
def _curve_slope(v, coulomb_n, breakout_n, breakout_velocity_m_s):
    """dF/dv of friction_force at v >= 0."""
    v_st = breakout_velocity_m_s * math.sqrt(2.0)
    v_coul = 0.1 * breakout_velocity_m_s
    r = v / v_st
    t = math.tanh(v / v_coul)
    return (_SQRT_2E * (breakout_n - coulomb_n) * math.exp(-r * r) * (1.0 - 2.0 * r * r) / v_st
            + coulomb_n * (1.0 - t * t) / v_coul)


@njit
def _root(a, h, lo, hi, v, coulomb_n, breakout_n, breakout_velocity_m_s):
    """A rate in [lo, hi] with v + h F(v) = a, given lo below it and hi at or above it, from the
    guess v: Newton's step where it stays inside the bracket, else bisection."""
    tol = _RATE_TOL * breakout_velocity_m_s
    if not lo < v < hi:
        v = 0.5 * (lo + hi)
    for _ in range(_MAX_ITERATIONS):
        g = v + h * friction_force(v, coulomb_n, breakout_n, breakout_velocity_m_s) - a
        if g < 0.0:
            lo = v
        else:
            hi = v
        if hi - lo < tol:
            break
        slope = 1.0 + h * _curve_slope(v, coulomb_n, breakout_n, breakout_velocity_m_s)
        nxt = v - g / slope if slope > 0.0 else lo - 1.0
        if abs(nxt - v) < tol:         # Newton has converged (the bracket's far side need not move)
            return min(max(nxt, lo), hi)
        v = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    return v


@njit
def implicit_end_rate(w, h, coulomb_n, breakout_n, breakout_velocity_m_s):
    """v* with v* + h F(v*) = w: the end rate of an implicit step whose friction-free end rate is w
    and whose mobility is h (m/s per N; module docstring). Odd in w. A rate up to v_brk (held) where
    one solves it, else one beyond (the fork has broken out: no held rate carries the load)."""
    a = abs(w)
    if breakout_n <= 0.0 or a == 0.0 or not h > 0.0:
        return w
    vb = breakout_velocity_m_s
    if a <= vb + h * friction_force(vb, coulomb_n, breakout_n, vb):     # guess: the slope at 0's answer
        v = _root(a, h, 0.0, vb, a / (1.0 + h * _curve_slope(0.0, coulomb_n, breakout_n, vb)),
                  coulomb_n, breakout_n, vb)
    else:                    # F >= 0: the rate is at most w; guess: the sliding level's answer
        v = _root(a, h, vb, max(a, vb), a - h * coulomb_n, coulomb_n, breakout_n, vb)
    return v if w > 0.0 else -v


@njit
def friction_damping_step(v, w, h, coulomb_n, breakout_n, breakout_velocity_m_s):
    """D_f of a step starting at rate v whose friction-free end rate is predicted to be w, at
    mobility h: the secant at |v*| = |implicit_end_rate(w, h)|, at most F_brk / |v| (module
    docstring). >= 0; 0 without friction."""
    if breakout_n <= 0.0:
        return 0.0
    d = friction_damping(implicit_end_rate(w, h, coulomb_n, breakout_n, breakout_velocity_m_s),
                         coulomb_n, breakout_n, breakout_velocity_m_s)
    s = abs(v)
    return min(d, breakout_n / s) if s > 0.0 else d
