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

Why implicit. At 1 ms an explicit force this steep near v = 0 (slope ~ 3e5 N s/m on the fork's
~2.6 kg reduced mass: slope dt / m ~ 100, against a stability limit of 2) would ring. The
coupling therefore applies friction as joint damping, which MuJoCo's implicitfast integrator
treats implicitly: the secant `D_f = F(|v_n|) / |v_n|` of the curve at the step's start rate
(its slope where v_n = 0), so the step's friction force is `D_f v_{n+1}`. It can never reverse
the motion or put energy in (D_f >= 0: it dissipates `D_f v_{n+1}^2 dt` each step, which is the
logged force times the step's displacement), it holds a stuck fork (D_f ~ 5.5e5 N s/m), and a
sliding one feels F(|v_n|) v_{n+1} / |v_n| ~ F_C (the secant lags the curve by a step: while the
rate grows or falls fast, e.g. in the first steps of a break-out, the force reads F times the
step's rate ratio; on average over a slide it is F_C within 2 %, tests/fork/test_friction.py). Measured against the alternative, MuJoCo's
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
