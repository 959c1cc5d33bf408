"""The fork's bottom-out bumper: a progressive elastomer spring over the last part of the travel.

Air forks end their stroke on a bottom-out bumper (an elastomer or microcellular-urethane ring on
the shaft) before the lowers meet the crown; such bumpers act as progressive secondary springs
("the more an MPU bump stop is compressed, the progressively stiffer it gets", automotive bump
stops, Motor Trend's "The bump stops here"). No force-deflection curve of an MTB fork's bumper
was found, so the law and its numbers are chosen:

    F_b(d) = k1 d + k3 d^3,   d = travel - (full travel - BUMPER_LENGTH_M) > 0, else 0
    U_b(d) = k1 d^2 / 2 + k3 d^4 / 4

BUMPER_LENGTH_M (10 mm, forksim.metrics.events: bottom-out means this bumper engaged) is where it
engages: the last 10 mm of travel, chosen as about the free length of a fork's bottom-out bumper
and short enough that a ride which bottoms has used 92 % of its travel first. k1 = 50 kN/m and
k3 = 2.5e9 N/m^3 give 0.5 kN at 5 mm and 3.0 kN at full compression (stiffness 0.8 MN/m there),
chosen so that the bumper alone reacts ~3 kN, the axial force of the hardest landing the
comparison rides (a 1 m drop to flat), before the joint's hard stop (MuJoCo's joint limit) is
reached: the hard stop stays only as the last resort and its force is logged on its own.

Elastic (no hysteresis), so its energy is stored and returned, and the coupling treats it as the
spring is treated: force at the step's start plus its stiffness times dt as implicit damping
(`bumper_law` is that one implementation, used by both of the coupling's modes).
"""

from __future__ import annotations

from dataclasses import dataclass

from forksim import schema
from forksim.errors import ParameterError
from forksim.jit import njit
from forksim.schema import param
from forksim.metrics.events import BUMPER_LENGTH_M


@dataclass(frozen=True)
class BumperParams:
    """The bumper's law (module docstring); `engage_m` is set by the coupling from the travel."""

    linear_n_m: float = param(5.0e4, ge=0.0)
    cubic_n_m3: float = param(2.5e9, ge=0.0)
    length_m: float = param(BUMPER_LENGTH_M, ge=0.0)

    def __post_init__(self) -> None:
        schema.check(self, error=ParameterError, source="BumperParams")

    def force_n(self, depth_m: float) -> float:
        """Force at `depth_m` past engagement."""
        return bumper_law(depth_m, 0.0, self.linear_n_m, self.cubic_n_m3)[0]

    def energy_j(self, depth_m: float) -> float:
        """Energy stored at `depth_m` past engagement."""
        return bumper_energy(float(depth_m), self.linear_n_m, self.cubic_n_m3)


@njit
def bumper_law(x, engage_m, linear_n_m, cubic_n_m3):
    """(force, stiffness) of the bumper at travel x, engaging at engage_m."""
    d = x - engage_m
    if not d > 0.0:
        return 0.0, 0.0
    return linear_n_m * d + cubic_n_m3 * d * d * d, linear_n_m + 3.0 * cubic_n_m3 * d * d


@njit
def bumper_energy(depth_m, linear_n_m, cubic_n_m3):
    """U_b at `depth_m` past engagement (0 before it)."""
    if not depth_m > 0.0:
        return 0.0
    d2 = depth_m * depth_m
    return 0.5 * linear_n_m * d2 + 0.25 * cubic_n_m3 * d2 * d2
