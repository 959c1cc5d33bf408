"""Where a ride's energy went over a window: the budget of the rider's work, in the integrator's
own discrete terms. Pure numpy: arrays in, an `EnergyBudget` out.

The ride's kernel logs, per physics step (forksim.bike.kernel ENERGY_FIELDS, the /energy channel),
the state energies at the step's start and the work every force did over the step as MuJoCo's
implicitfast integrator applied it: its generalized force (joint damping as
`-D_old v_n - D_new (v_{n+1} - v_n)`, the implicit step's) times the step's end velocity times dt.
For that integrator `(M_n + dt D) (v_{n+1} - v_n) = dt f_n`, so

    v_{n+1}' M_n dv = sum of the works                       (kinetic_change_j; checked each step)
    v_{n+1}' M_n dv = [KE'_{n+1} - KE_n] + dv' M_n dv / 2    (KE' at M_n; the last term integrator_j)

Over a window the rider's work then splits exactly into

    rider = dKE + dPE + d(stored) + dissipated + numerical (+ closure)

- stored: the rider's springs (MuJoCo's spring energy), the tyres (casing and rim), the fork's air
  spring and bumper (/fork `spring_energy_j`), the damper's own store (its gas, oil and film; the
  rigid fork's lock; a lockout's oil column): returned, not lost;
- dissipated: the fork's damper (the fork's work less its stores and its friction: the gas work
  is stored, not dissipated), the seal friction (its force times each step's travel), the rider's
  body (the damping of its compliant joints and arms), the tyres (their work less their store:
  radial damping and slip), and the rest (aero drag, rolling resistance, wheel and steering
  bearings, brakes, the joints' limits);
- numerical: what the integrator itself takes or gives: dv' M dv / 2 each step, the gravity and
  Coriolis work against dPE and the mass matrix's change, the explicit springs' work against their
  stored energy (small, and zero on average for a symplectic step);
- closure: what is left, the split of the applied wrenches body by body against MuJoCo's
  generalized forces, and the per-step identity's rounding. `closure_j` is the audit's number.

Sample convention (forksim.compare.signals): sample k is the instant T_k; the state energies are at
T_k, the works in sample k are those of the step from T_k to T_{k+1}; the fork's rows hold the
state at T_k, and their friction force is that of the step ending at T_k.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from forksim.errors import ParameterError

#: The /energy works whose negatives are each dissipation group's (the tyres' and the fork's lose
#: their stores first).
REST_WORKS = ("aero_j", "rolling_j", "bearing_j", "brake_j", "limit_j", "fork_stop_j")


@dataclass(frozen=True)
class EnergyBudget:
    """One window's budget (module docstring); energies in J over the window."""

    duration_s: float
    distance_m: float
    rider_j: float
    kinetic_j: float
    potential_j: float
    stored_j: dict[str, float] = field(default_factory=dict)
    dissipated_j: dict[str, float] = field(default_factory=dict)
    detail_j: dict[str, float] = field(default_factory=dict)     # parts of the groups, for the report
    numerical_j: float = 0.0
    closure_j: float = 0.0

    @property
    def corrected_input_j(self) -> float:
        """The rider's work less what went into kinetic, potential and stored energy: what the
        ride dissipated (plus the integrator's numerical share and the closure)."""
        return self.rider_j - self.kinetic_j - self.potential_j - sum(self.stored_j.values())

    @property
    def dissipated_total_j(self) -> float:
        return sum(self.dissipated_j.values())

    def per_metre(self, joules: float) -> float:
        return joules / self.distance_m

    def to_dict(self) -> dict:
        return {"duration_s": self.duration_s, "distance_m": self.distance_m, "rider_j": self.rider_j,
                "kinetic_j": self.kinetic_j, "potential_j": self.potential_j, "stored_j": dict(self.stored_j),
                "dissipated_j": dict(self.dissipated_j), "detail_j": dict(self.detail_j),
                "numerical_j": self.numerical_j, "closure_j": self.closure_j}


def budget(t_s, x_m, energy: Mapping[str, np.ndarray], travel_m, friction_force_n, spring_energy_j,
           damper_stored_j) -> EnergyBudget:
    """The budget from sample 0 to the last sample of these window arrays (module docstring for
    the convention). energy: the /energy fields by name; travel_m, friction_force_n,
    spring_energy_j: the /fork fields; damper_stored_j: the damper's store at each sample (0 for a
    damper that stores nothing)."""
    t = np.asarray(t_s, dtype=float)
    n = t.size
    if n < 3:
        raise ParameterError(f"energy budget: a window of {n} samples is too short")
    e = {k: np.asarray(v, dtype=float) for k, v in energy.items()}
    for name, arr in e.items():
        if arr.shape != t.shape:
            raise ParameterError(f"energy budget: {name} has {arr.size} samples, t_s has {n}")
    x = np.asarray(travel_m, dtype=float)
    ff = np.asarray(friction_force_n, dtype=float)
    w = slice(0, n - 1)                               # the steps from T_0 to T_{n-1}

    def work(name: str) -> float:
        return float(np.sum(e[name][w]))

    def change(arr) -> float:
        a = np.asarray(arr, dtype=float)
        return float(a[-1] - a[0])

    d_ke, d_pe = change(e["kinetic_j"]), change(e["potential_j"])
    stored = {"rider springs": change(e["elastic_j"]), "tyres": change(e["tyre_spring_j"]),
              "fork spring + bumper": change(spring_energy_j), "damper": change(damper_stored_j)}
    friction = float(np.sum(ff[1:] * np.diff(x)))
    into_fork = -work("fork_j")
    rest = {name[:-2]: -work(name) for name in REST_WORKS}
    dissipated = {"fork damper": into_fork - stored["fork spring + bumper"] - stored["damper"] - friction,
                  "friction": friction,
                  "rider body": -work("rider_damping_j"),
                  "tyres": -work("tyre_j") - stored["tyres"],
                  "rest": sum(rest.values())}
    detail = {"tyres: radial damping": -work("tyre_damping_j"), **{f"rest: {k}": v for k, v in rest.items()}}
    integ = work("integrator_j")
    kinetic_at_m_n = work("kinetic_change_j") - integ     # KE' - KE summed: dKE less the mass matrix's change
    numerical = (integ + (-work("bias_j") - d_pe - (d_ke - kinetic_at_m_n))
                 + (-work("spring_j") - stored["rider springs"]))
    rider = work("rider_j")
    closure = rider - (d_ke + d_pe + sum(stored.values()) + sum(dissipated.values()) + numerical)
    distance = float(np.asarray(x_m, dtype=float)[-1] - np.asarray(x_m, dtype=float)[0])
    return EnergyBudget(duration_s=float(t[-1] - t[0]), distance_m=distance, rider_j=rider, kinetic_j=d_ke,
                        potential_j=d_pe, stored_j=stored, dissipated_j=dissipated, detail_j=detail,
                        numerical_j=numerical, closure_j=closure)


def auto_damper_stored_j(params, travel_m, p_b_pa, p_l_pa, p_u_pa, p_t_pa, x_s_m, v_s_m_s) -> np.ndarray:
    """Energy held inside the auto-tuning damper (forksim.damper.auto's states, `params` its
    DamperParams): adiabatic gas in the bottom and top chambers (p V / (gamma - 1)), compressed oil
    (p^2 V / (2 beta)), the separation film's kinetic energy, less the atmosphere's work on the rod
    (p_a A_rod x). The valves' kinetic energy (grams at mm/s) is left out."""
    p = params
    x = np.asarray(travel_m, dtype=float)
    xs = np.asarray(x_s_m, dtype=float)
    v_b = p.v_b0_m3 + p.piston_area_bottom_m2 * x
    v_t = p.v_t0_m3 - p.film_area_m2 * xs
    v_l = p.v_l0_m3 - p.piston_area_top_m2 * x
    v_u = p.v_u0_m3 + p.film_area_m2 * xs
    gas = (np.asarray(p_b_pa) * v_b + np.asarray(p_t_pa) * v_t) / (p.gamma - 1.0)
    oil = (np.asarray(p_l_pa) ** 2 * v_l + np.asarray(p_u_pa) ** 2 * v_u) / (2.0 * p.bulk_modulus_pa)
    film = 0.5 * p.film_mass_kg * np.asarray(v_s_m_s, dtype=float) ** 2
    return gas + oil + film - p.atmospheric_pressure_pa * p.rod_area_m2 * x


def applied_axial_force_n(force_n, damper_force_n, trapezoid=None) -> np.ndarray:
    """The axial force the fork coupling applied over each step, from its /fork rows (each the
    step's end): the logged axial force, with the damper's share the mean of its force at the
    step's start and end on the rows where `trapezoid` (a bool per row:
    forksim.fork.coupling.trapezoid_rows) holds, as logged elsewhere (None: everywhere). The rows
    the coupling's rule cannot be read for (trapezoid_rows' first two) are NaN. What
    axial_force_balance_n measures, step for step."""
    f = np.asarray(force_n, dtype=float)
    if trapezoid is None:
        return f.copy()
    fd = np.asarray(damper_force_n, dtype=float)
    out = f.copy()
    half_change = np.zeros(f.shape)
    half_change[1:] = 0.5 * np.diff(fd)
    t = np.asarray(trapezoid, dtype=bool)
    out[t] -= half_change[t]
    out[:2] = np.nan
    return out


def axial_force_balance_n(tyre_force_x_n, tyre_force_z_n, hub_vx_m_s, hub_vz_m_s, pitch_rad, axis_x: float,
                          axis_z: float, lower_mass_kg: float, dt_s: float, g_m_s2: float) -> np.ndarray:
    """The fork's axial force by a force balance on its lower leg (lowers + front wheel), step by
    step, from the tyre's force and the hub's velocity alone (arrays at each step's start, planar):
    along the slide axis u (the frame's axis (axis_x, axis_z) turned by the pitch),

        F_axial,n = (F_tyre,n + m g - m (v_{n+1} - v_n) / dt) . u_n

    (the bushings carry only forces across u). Element n is step n's; the last is NaN."""
    fx = np.asarray(tyre_force_x_n, dtype=float)
    fz = np.asarray(tyre_force_z_n, dtype=float)
    vx = np.asarray(hub_vx_m_s, dtype=float)
    vz = np.asarray(hub_vz_m_s, dtype=float)
    p = np.asarray(pitch_rad, dtype=float)
    ux = np.cos(p) * axis_x + np.sin(p) * axis_z
    uz = -np.sin(p) * axis_x + np.cos(p) * axis_z
    out = np.full(fx.shape, np.nan)
    ax = np.diff(vx) / dt_s
    az = np.diff(vz) / dt_s
    m = lower_mass_kg
    out[:-1] = (fx[:-1] - m * ax) * ux[:-1] + (fz[:-1] - m * g_m_s2 - m * az) * uz[:-1]
    return out
