"""A fork on a test stand (models/rig/rig.xml): bounce and drop tests, exact energy bookkeeping.

The stand is two vertical slide joints: `rig_z` (the sprung mass's height
change) and `fork` (travel). The tyre is a one-sided spring-damper from the
axle to flat ground at z = 0, applied here as a body force, not a MuJoCo
contact, so every joule is accounted for:

    E = kinetic + gravity potential + spring.energy_j(travel) + bumper + tyre spring
        + the damper's own stored energy (if it has `stored_energy_j()`)

Fork force is applied by `ForkCoupling`, the same object the ride uses, with its bottom-out
bumper and, when given, its seal friction (`friction=`, forksim.fork.friction); a push on the
sprung mass (`push_n`, e.g. a slowly rising load) is the stand's load cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from forksim import resources
from forksim.constants import G_M_S2
from forksim.damper.protocol import Damper
from forksim.errors import ParameterError, SimulationDiverged
from forksim.fork.bumper import BumperParams
from forksim.fork.coupling import ForkCoupling
from forksim.fork.friction import FrictionParams
from forksim.fork.springs import Spring


@dataclass(frozen=True)
class TireParams:
    """Vertical tyre: linear radial spring and damper, one-sided (it cannot pull)."""

    radius_m: float = 0.37  # 29 x 2.4 in tyre: 622 mm bead seat / 2 + ~60 mm tall casing
    stiffness_n_m: float = 1.1e5  # chosen: ~110 N/mm, order of a 2.4 in MTB tyre near 1.6 bar
    damping_n_s_m: float = 80.0  # chosen: light (zeta ~ 0.08 of the 2.5 kg wheel hop); tyres damp little

    def __post_init__(self) -> None:
        for name in ("radius_m", "stiffness_n_m", "damping_n_s_m"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0.0 or (v == 0.0 and name != "damping_n_s_m"):
                raise ParameterError(f"TireParams.{name} must be > 0 (finite), got {v!r}")


class StandRig:
    """The test stand with a fork (damper + spring) on it; deterministic."""

    def __init__(self, damper: Damper, spring: Spring, *, tire: TireParams | None = None,
                 timestep_s: float | None = None, xml_path: str | Path | None = None,
                 friction: FrictionParams | None = None, bumper: BumperParams | None = BumperParams()):
        self.model = mujoco.MjModel.from_xml_path(str(xml_path or resources.model_xml("rig")))
        self.model.opt.gravity[:] = (0.0, 0.0, -G_M_S2)
        if timestep_s is not None:
            self.model.opt.timestep = timestep_s
        self.data = mujoco.MjData(self.model)
        self.tire = tire or TireParams()
        self._qpos, self._qvel, self._xfrc = self.data.qpos, self.data.qvel, self.data.xfrc_applied
        self.coupling = ForkCoupling(self.model, self.data, "fork", damper, spring, friction=friction, bumper=bumper)
        #: A downward push on the sprung mass (N), applied every step until changed.
        self.push_n = 0.0
        m = self.model
        self._sprung = m.body("sprung").id
        j_rig, j_fork = m.joint("rig_z"), m.joint("fork")
        # plain int addresses (joint views allocate on every attribute access)
        self._rq, self._rv = int(j_rig.qposadr[0]), int(j_rig.dofadr[0])
        self._fq, self._fv = int(j_fork.qposadr[0]), int(j_fork.dofadr[0])
        self._lowers = m.body("lowers").id
        self.sprung_mass_kg = float(m.body("sprung").mass[0])
        self.unsprung_mass_kg = float(m.body("lowers").mass[0])
        self.g_m_s2 = -float(m.opt.gravity[2])
        # axle height = axle0 + rig_z + travel (both joints slide along world z)
        self._axle0_m = float(m.body("sprung").pos[2] + m.body("lowers").pos[2])
        self._sprung0_m = float(m.body("sprung").pos[2])
        self.travel_range_m = tuple(float(r) for r in m.jnt_range[j_fork.id])

    # --- state ---------------------------------------------------------------------
    @property
    def damper(self) -> Damper:
        return self.coupling.damper

    @property
    def spring(self) -> Spring:
        return self.coupling.spring

    @property
    def rig_z_m(self) -> float:
        return float(self._qpos[self._rq])

    def axle_height_m(self) -> float:
        return self._axle0_m + self.rig_z_m + self.coupling.travel_m

    def place(self, travel_m: float, tire_deflection_m: float, *, rate_m_s: float = 0.0,
              sprung_velocity_m_s: float = 0.0) -> None:
        """Set the stand at a fork travel and a tyre deflection (negative: wheel in the air)."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._fq] = travel_m
        d.qpos[self._rq] = self.tire.radius_m - tire_deflection_m - self._axle0_m - travel_m
        d.qvel[self._fv] = rate_m_s
        d.qvel[self._rv] = sprung_velocity_m_s  # the axle then moves at rig_z' + travel'
        mujoco.mj_forward(self.model, d)
        self.coupling.reset()

    def static_travel_m(self) -> float:
        """Travel at which spring + the damper's static force carry the sprung weight (bisection)."""
        w = self.sprung_mass_kg * self.g_m_s2
        lo, hi = self.travel_range_m
        def residual(x: float) -> float:
            self.damper.reset(x)
            return self.spring.force_n(x) + self.damper.force_n() - w
        if residual(lo) > 0.0 or residual(hi) < 0.0:
            raise ParameterError(f"rig: the fork cannot carry {w:.1f} N inside its travel {lo:g}..{hi:g} m")
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if residual(mid) < 0.0 else (lo, mid)
            if hi - lo < 1e-12:
                break
        return 0.5 * (lo + hi)

    def static_tire_deflection_m(self) -> float:
        return (self.sprung_mass_kg + self.unsprung_mass_kg) * self.g_m_s2 / self.tire.stiffness_n_m

    # --- stepping -------------------------------------------------------------------
    def tire_force_n(self) -> float:
        t = self.tire
        pen_rate = -(self._qvel[self._rv] + self._qvel[self._fv])
        # Penetration predicted at the step's end: the spring then does the work its energy counts,
        # even on the step the tyre first touches down (the explicit onset would create 0.5 k (v dt)^2).
        pen = t.radius_m - self.axle_height_m() + pen_rate * self.model.opt.timestep
        if pen <= 0.0:
            return 0.0
        return max(0.0, t.stiffness_n_m * pen + t.damping_n_s_m * pen_rate)

    def step(self) -> None:
        self._xfrc[self._lowers, 2] = self.tire_force_n()     # first: the coupling reads the step's load
        self._xfrc[self._sprung, 2] = -self.push_n
        self.coupling.before_step()
        mujoco.mj_step(self.model, self.data)
        self.coupling.after_step(self.model.opt.timestep)
        if not (math.isfinite(self.coupling.travel_m) and math.isfinite(self.coupling.force_n)):
            raise SimulationDiverged(float(self.data.time), "fork state is not finite")

    def energy_j(self) -> float:
        """Total mechanical energy: kinetic + gravity + spring + tyre + damper-stored."""
        d, g = self.data, self.g_m_s2
        vz = d.qvel[self._rv]
        va = vz + d.qvel[self._fv]
        kinetic = 0.5 * self.sprung_mass_kg * vz**2 + 0.5 * self.unsprung_mass_kg * va**2
        z_s = self._sprung0_m + self.rig_z_m
        potential = g * (self.sprung_mass_kg * z_s + self.unsprung_mass_kg * self.axle_height_m())
        spring = self.spring.energy_j(self.coupling.travel_m) if hasattr(self.spring, "energy_j") else 0.0
        pen = max(0.0, self.tire.radius_m - self.axle_height_m())
        stored = self.damper.stored_energy_j() if hasattr(self.damper, "stored_energy_j") else 0.0
        bumper = self.coupling.bumper_energy_j(self.coupling.travel_m)
        return kinetic + potential + spring + bumper + 0.5 * self.tire.stiffness_n_m * pen**2 + stored

    def run(self, duration_s: float, push=None) -> dict[str, np.ndarray]:
        """Step for `duration_s`; per-step arrays (after each step) of the logged quantities.
        push: a function of the time at the step's start giving the push on the sprung mass (N),
        or None (push_n as set)."""
        n = int(round(duration_s / self.model.opt.timestep))
        names = self.damper.state_names
        out = {k: np.empty(n) for k in ("t_s", "travel_m", "rate_m_s", "force_n", "spring_force_n",
                                        "damper_force_n", "friction_force_n", "bumper_force_n", "stop_force_n",
                                        "tire_force_n", "push_n", "sprung_z_m", "sprung_velocity_m_s", "energy_j")}
        states = np.empty((n, len(names)))
        for i in range(n):
            if push is not None:
                self.push_n = float(push(float(self.data.time)))
            self.step()
            c = self.coupling
            out["t_s"][i] = self.data.time
            out["travel_m"][i] = c.travel_m
            out["rate_m_s"][i] = c.rate_m_s
            out["force_n"][i] = c.force_n
            out["spring_force_n"][i] = c.spring_force_n
            out["damper_force_n"][i] = c.damper_force_n
            out["friction_force_n"][i] = c.friction_force_n
            out["bumper_force_n"][i] = c.bumper_force_n
            out["stop_force_n"][i] = c.stop_force_n
            out["push_n"][i] = self.push_n
            out["tire_force_n"][i] = self.tire_force_n()
            out["sprung_z_m"][i] = self.rig_z_m
            out["sprung_velocity_m_s"][i] = self.data.qvel[self._rv]
            out["energy_j"][i] = self.energy_j()
            states[i] = self.damper.state()
        for j, name in enumerate(names):
            out[f"damper.{name}"] = states[:, j]
        return out
