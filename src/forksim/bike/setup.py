"""A ride set up and ready to step: the course, the compiled bike, the fork's spring and damper
at their static equilibrium, the rider's controller state (`Ride`; `run_ride` drives it).

The fork's setup is the rider's, made once (as riders set a fork up once, not per trail): the air
charge (or coil) that gives `sag_fraction` of the travel in the setup posture (`SETUP_POSTURE`, the
standing attack position) under the rider and bike of this ride, whatever posture the ride is
ridden in; a seated climb then sits higher in its travel, as it does on a real bike. Every fork
gets the same total static curve (equal setups): a damper with a gas spring of its own (the
auto-tuning damper's charged chambers) gets the air spring whose charge and positive volume put
air + gas on the plain fork's curve at sag and at full travel (forksim.fork.springs.
matched_air_spring; the residual over the stroke is `Ride.setup_match`). The seal friction
(`fork_friction_n`) is the same on every fork but the rigid one, which has no seals sliding."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from forksim.bike import controllers as ctl
from forksim.bike import kernel as kn
from forksim.bike.config import RideConfig
from forksim.bike.lips import find_lips
from forksim.bike.model import BuiltModel, build_model
from forksim.bike.rider import CRANK_LENGTH_M, posture_for
from forksim.bike import tire as tr
from forksim.bike.tire import TireModel, TireParams
from forksim.constants import AIR_DENSITY_KG_M3, G_M_S2
from forksim import schema
from forksim.errors import ParameterError
from forksim.fork.friction import FrictionParams

#: Aerodynamic drag area of an upright trail rider (MTB CdA ~ 0.45-0.6 m^2; chosen mid-range).
AERO_CDA_M2 = 0.5
#: The accelerometer a sensing damper reads (models/bike/bike.xml).
FORK_ACCELEROMETER = "fork_lowers_accel"
#: Joints whose damping the ride integrates by the trapezoidal rule (the force at the step's mean
#: rate, second order) instead of implicitfast's backward Euler (at its end rate, first order):
#: half in dof_damping, half applied at the start rate (forksim.bike.kernel._split_damping;
#: docs/bike.md). The rider's vertical joint, 800-1500 N s/m (standing, seated) between the 75 kg
#: rider and the 10 kg bike (c dt / m = 0.08-0.15 at 1 ms): backward Euler on it put the grip's
#: CFC 60 peak of the rear rim strike on the 10 cm edge at 6 m/s (linear) at 20.2 / 25.7 / 29.2
#: m/s^2 at 1 / 0.5 / 0.25 ms, the trapezoidal rule at 33.4 / 33.2 / 33.0. Also tried on the
#: other rider joints (probes of three edge and drop rides): nothing converged better and the same
#: rear hit did worse (29.2 / 31.1 / 32.0 m/s^2), so they stay backward Euler; their dampings are
#: small against their inertias (c dt / I <= 0.08). Stable: the rule is A-stable, and with c dt / m
#: far below 2 its amplification stays positive (no ringing).
TRAPEZOIDAL_DAMPING_JOINTS = ("rider_vertical",)
#: The posture the rider sets the fork's sag in (module docstring), chosen: the standing attack
#: position riders are told to set sag in, and the posture of the rough scenarios.
SETUP_POSTURE = "standing"
#: The sag grid an impossible equal setup is retried on, to say which sags work (chosen: 0.01,
#: the precision riders set sag to; the 41 tries across the sag's range took 14 ms of CPU).
SETUP_SAG_STEP = 0.01


class SetupError(ParameterError):
    """The fork cannot be put on the plain fork's static curve (equal setups) at this sag, travel
    and rider mass. `reason` says why (the damper's share of the load and the spring solve that
    failed); `working_sag` is the (lowest, highest) sag fraction that can be set up at the same
    travel and rider mass, None if none can; `gas_crowds_spring` when the sag is beyond the highest
    that works: the damper's gas, compressed deeper, leaves the spring too little of the load, and
    a heavier rider or a shorter travel also bring the setup back into reach. The message names
    the ride config's fields; `describe` names them as a caller's inputs (the CLI: its flags)."""

    def __init__(self, *, fork: str, spring: str, sag_fraction: float, travel_m: float, rider_mass_kg: float,
                 reason: str, working_sag: tuple[float, float] | None, gas_crowds_spring: bool):
        self.fork, self.spring, self.sag_fraction, self.travel_m = fork, spring, sag_fraction, travel_m
        self.rider_mass_kg, self.reason, self.working_sag = rider_mass_kg, reason, working_sag
        self.gas_crowds_spring = gas_crowds_spring
        super().__init__(f"equal setup: {self.describe()}", source="equal setup", key="sag_fraction",
                         problem=self.describe())

    def describe(self, sag: str = "sag_fraction", travel: str = "travel_m", rider: str | None = "rider_mass_kg") -> str:
        """The problem in words, the inputs named `sag`, `travel` (a name ending in -mm gets the
        travel in mm) and `rider` (None: an input the caller has no name for)."""
        travel_value = f"{self.travel_m * 1e3:g}" if travel.endswith("-mm") else f"{self.travel_m:g}"
        rider_text = f"a {self.rider_mass_kg:g} kg rider" + (f" ({rider})" if rider else "")
        head = (f"the {self.fork} fork ({self.spring} spring) cannot be set up at {sag} {self.sag_fraction:g} with "
                f"{travel} {travel_value} and {rider_text}: {self.reason}")
        if self.working_sag is None:
            fix = f"no {sag} in its allowed range works at this travel and rider mass"
        else:
            lo, hi = self.working_sag
            fix = f"{sag} {lo:g} to {hi:g} works at this travel and rider mass"
        if self.gas_crowds_spring:
            fix += f", and so would a heavier rider or a shorter {travel}"
        return f"{head}; {fix}"

    def at(self, source: str, prefix: str = "") -> ParameterError:
        """The same problem re-located (InputError.at), as a plain ParameterError."""
        return ParameterError(source=source, key=".".join(k for k in (prefix, self.key) if k), problem=self.problem)


class Ride:
    """A ride set up and ready to step (run_ride drives it; benchmarks reuse its parts)."""

    def __init__(self, config: RideConfig, *, tire: TireParams | None = None,
                 gains: ctl.ControllerGains | None = None, native_fork: tuple[float, float] | None = None):
        from forksim.terrain import generate

        self.config = config
        self.terrain_spec = config.terrain_spec()
        self.terrain = generate(self.terrain_spec, config.seed)
        self.built: BuiltModel = build_model(travel_m=config.travel_m, posture=config.posture,
                                             rider_mass_kg=config.rider_mass_kg, planar=config.planar)
        m = self.model = self.built.model
        m.opt.timestep = config.dt_s
        for name in TRAPEZOIDAL_DAMPING_JOINTS:     # the implicit half (module constant's docstring)
            m.dof_damping[m.joint(name).dofadr[0]] *= 0.5
        # MuJoCo's energy (gravity + springs, kinetic) each mj_step1, for the energy budget (kernel)
        m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.data = mujoco.MjData(m)
        self.tire = TireModel(tire or TireParams(pressure_bar=config.tyre_pressure_bar))
        self.gains = gains or ctl.ControllerGains()
        self.posture = posture_for(config.posture)
        self._index()
        self.static = self._static_loads()
        if config.posture == SETUP_POSTURE:
            self.setup_static = self.static
        else:
            setup = build_model(travel_m=config.travel_m, posture=SETUP_POSTURE, rider_mass_kg=config.rider_mass_kg,
                                planar=config.planar).model
            self.setup_static = fork_loads(setup)
        self.native_fork = native_fork
        if native_fork is None:
            self._make_fork()
        else:
            # Bare loop for the benchmark: a linear spring-damper as MuJoCo joint stiffness/damping.
            k, c = native_fork
            j = m.joint("fork")
            self.travel0_m = config.sag_fraction * config.travel_m
            m.jnt_stiffness[j.id] = k
            m.qpos_spring[j.qposadr[0]] = self.travel0_m + self.static["fork_load_n"] / k
            m.dof_damping[j.dofadr[0]] = c
            self.damper = self.spring = self.coupling = None
        self._initial_state()
        self.C = ctl.pack_controller(self.gains, target_speed_m_s=config.speed_m_s, power_w=config.power_w,
                                     cadence_rpm=config.cadence_rpm, wheel_radius_m=self.tire.params.radius_m,
                                     pedal_force_gain=self.posture.pedal_force_gain,
                                     bar_pull_fraction=self.posture.bar_pull_fraction,
                                     crank_length_m=CRANK_LENGTH_M,
                                     rider_roll_weight=self.static["rider_roll_weight"],
                                     friction_mu=self.tire.params.friction_mu,
                                     pitch_inertia_kg_m2=self.static["pitch_inertia_kg_m2"],
                                     weight_n=self.static["weight_n"])
        self.S = np.zeros(ctl.N_CSTATE)
        self.S[ctl.STATE.front_contact] = 1.0
        self.S[ctl.STATE.pitch_ref_rad] = float(self.data.qpos[self.model.joint("root_pitch").qposadr[0]])
        # Start the PI at the steady power: rolling resistance + drag at the target speed (the grade's
        # share is the controller's feed-forward, from the grade under the wheels at the start).
        v = config.speed_m_s
        p_ss = (self.tire.params.rolling_resistance * self.static["weight_n"] + 0.5 * AIR_DENSITY_KG_M3 * AERO_CDA_M2 * v * v) * v
        self.S[ctl.STATE.speed_integral_w] = p_ss - config.power_w
        xr, xf = (float(self.data.xpos[self.model.body(b).id][0]) for b in ("rear_wheel", "front_wheel"))
        self.S[ctl.STATE.grade_rad] = math.atan2(float(self.terrain.height_at(xf) - self.terrain.height_at(xr)), xf - xr)
        self.slip = np.zeros((2, 2))
        self.wheel_out = np.zeros((2, tr.N_OUT))
        self.cout = np.zeros(ctl.N_COUT)
        self.z = np.ascontiguousarray(self.terrain.z_m, dtype=np.float64)
        self.dx = float(self.terrain.dx_m)
        self.lips = np.ascontiguousarray(find_lips(self.terrain), dtype=np.float64)
        # Lips already behind the rear wheel at the start are passed.
        self.S[ctl.STATE.next_lip] = float(np.searchsorted(self.lips[:, 0], self.data.xpos[self.model.body("rear_wheel").id][0]
                                                  - ctl.LIP_CLEAR_M, side="right"))

    @property
    def course_end_x_m(self) -> float:
        """Where the ride ends: the front hub this far along the course puts the front of its tyre
        at the end of the generated profile (beyond it the profile is not the course)."""
        return float(self.terrain.length_m) - self.tire.params.radius_m

    def step_bundle(self, rows: np.ndarray, fork_rows: np.ndarray, *, fork=None, poses=None) -> kn.Step:
        """The kernel's Step bundle over MuJoCo's arrays and this ride's, bound once.

        rows: (n, kernel.N_KCOLS) telemetry rows; fork_rows: (n, /fork fields + damper state);
        fork: the coupling's CompiledFork (None: no fork in compiled code); poses: the log's
        pose capture (every k steps, xpos, xquat, pose buffer (m, nbody, 3), quaternion buffer
        (m, nbody, 4), step buffer (m,) int64, count (1,) int64, as LogPump.capture_arrays()), or
        None."""
        m, d = self.model, self.data
        mj = kn.new_mj_views(d.qpos, d.qvel, d.xpos, d.xmat, d.xquat, d.xipos, d.site_xpos, d.sensordata,
                             d.subtree_com, d.xfrc_applied, d.ctrl, d.qfrc_applied, m.dof_damping, d.warning.number,
                             d.qfrc_constraint)
        t = self.tire
        tyres = kn.new_tyres(t.packed, t.u, t.du, t.table_area, t.table_defl, self.z, self.dx, self.slip,
                             self.wheel_out, np.zeros((2, 3)))
        rider = ctl.new_rider(self.C, self.S, self.cout, np.zeros(ctl.N_SENSED), self.lips)
        if poses is None:
            log = kn.new_logs(rows, fork_rows, 0, np.zeros((1, 1, 3)), np.zeros((1, 1, 4)),
                              np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
        else:
            every, _xpos, _xquat, pos, quat, steps, count = poses
            log = kn.new_logs(rows, fork_rows, int(every), pos, quat, steps, count)
        consts = np.zeros(len(kn.CONST))
        consts[kn.CONST.dt_s], consts[kn.CONST.travel_m] = self.config.dt_s, self.config.travel_m
        consts[kn.CONST.aero_cda_m2], consts[kn.CONST.course_end_x_m] = AERO_CDA_M2, self.course_end_x_m
        if fork is None:
            from forksim.fork.coupling import inactive_compiled_fork
            fork = inactive_compiled_fork()
        nv = m.nv
        energy = kn.new_energy(d.M, m.M_rowadr, m.M_rownnz, m.M_colind, d.qfrc_smooth, d.qfrc_actuator, d.qfrc_spring,
                               d.qfrc_damper, d.qfrc_bias, d.qfrc_passive, d.cvel, d.energy, m.body_mass,
                               self.dof_groups(), np.zeros(nv), np.zeros(m.nM), np.zeros(nv), np.zeros(nv),
                               np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(2))
        self._bundle_arrays = (rows, fork_rows, poses)  # kept alive with the bundle
        return kn.new_step(mj, self.idx, tyres, rider, fork, log, consts, energy)

    def dof_groups(self) -> np.ndarray:
        """Each dof's group in the energy budget (kernel.GROUP_*): the rider's compliant joints, the
        fork, the bearings (wheel hubs, steering), the rest (the free root: no damping)."""
        m = self.model
        g = np.full(m.nv, kn.GROUP_NONE, dtype=np.int64)
        for j in range(m.njnt):
            name = m.joint(j).name
            dof = int(m.jnt_dofadr[j])
            if name in TRAPEZOIDAL_DAMPING_JOINTS:
                g[dof] = kn.GROUP_RIDER_SPLIT
            elif name.startswith("rider_"):
                g[dof] = kn.GROUP_RIDER
            elif name == "fork":
                g[dof] = kn.GROUP_FORK
            elif name in ("front_wheel", "rear_wheel", "steer"):
                g[dof] = kn.GROUP_BEARING
            elif float(m.dof_damping[dof]) != 0.0:
                raise ParameterError(f"ride: joint '{name}' has damping the energy budget does not place")
        return g

    # -- setup ----------------------------------------------------------------------------
    def _index(self) -> None:
        """The model index vector (kernel.MODEL_INDEX, by name); optional entries absent from a
        variant (the planar model drops the lateral joints and the steer actuator) are -1."""
        m = self.model
        find = {"body": lambda n: m.body(n).id, "site": lambda n: m.site(n).id,
                "q": lambda n: m.joint(n).qposadr[0], "v": lambda n: m.joint(n).dofadr[0],
                "sensor": lambda n: m.sensor(n).adr[0], "actuator": lambda n: m.actuator(n).id}
        required = ("body", "site", "sensor")
        idx = np.full(len(kn.I), -1, dtype=np.int64)
        for k, (kind, name) in enumerate(kn.MODEL_INDEX):
            try:
                idx[k] = int(find[kind](name))
            except KeyError:
                if kind in required:
                    raise
        self.idx = idx
        self.fork_qadr = int(idx[kn.I.q_fork])
        self.fork_dof = int(idx[kn.I.v_fork])

    def _static_loads(self) -> dict[str, float]:
        m = self.model
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        frame = m.body("frame").id
        loads = fork_loads(m, d)
        total, share, unsprung = loads["total_mass_kg"], loads["front_share"], loads["unsprung_mass_kg"]
        axis_z, fork_load = loads["fork_axis_z"], loads["fork_load_n"]
        w = total * G_M_S2
        n_front = share * w
        # Lean of the whole system per radian of rider roll (about the BB line) against the frame.
        rider = m.body("rider_hips").id
        z_bb = float(d.site("bb").xpos[2])
        w_roll = (float(m.body_subtreemass[rider]) * (float(d.subtree_com[rider][2]) - z_bb)
                  / (total * (float(d.subtree_com[frame][2]) - float(self.terrain.height_at(d.xpos[frame][0])))))
        # Pitch inertia of bike + rider about their CoM (the drop technique's angular-momentum target).
        com = d.subtree_com[frame]
        i_pitch = 0.0
        for b in range(frame, m.nbody):
            if m.body_rootid[b] != m.body_rootid[frame]:
                continue
            R = d.ximat[b].reshape(3, 3)
            i_world = R @ np.diag(m.body_inertia[b]) @ R.T
            r = d.xipos[b] - com
            i_pitch += i_world[1, 1] + m.body_mass[b] * (r[0] ** 2 + r[2] ** 2)
        return {"total_mass_kg": total, "rider_roll_weight": w_roll, "pitch_inertia_kg_m2": float(i_pitch),
                "weight_n": w, "front_share": share, "unsprung_mass_kg": unsprung,
                "front_normal_n": n_front, "rear_normal_n": w - n_front, "fork_load_n": fork_load,
                "fork_axis_z": axis_z}

    def _make_fork(self) -> None:
        from forksim.fork.registry import make_damper
        from forksim.fork import springs

        cfg, st = self.config, self.setup_static
        self.damper = make_damper(cfg.fork, cfg.params)
        # a damper with a piston stroke (the auto-tuning one) cannot ride a longer fork travel: said
        # here, before the ride, not as a divergence at its first step
        stroke = getattr(getattr(self.damper, "params", None), "piston_stroke_m", None)
        if stroke is not None and cfg.travel_m > stroke + 1e-9:
            raise ParameterError(source="ride", key="travel_m",
                                 problem=f"{cfg.travel_m * 1e3:g} mm is beyond the {cfg.fork} damper's piston stroke, "
                                         f"{stroke * 1e3:g} mm (piston_stroke_m): choose a travel up to "
                                         f"{stroke * 1e3:g} mm, or damper params with a longer stroke")
        total = st["total_mass_kg"]
        rider = cfg.rider_mass_kg
        bike = total - rider
        x_s = cfg.sag_fraction * cfg.travel_m
        # The plain fork's spring for the rider's sag in the setup posture (the reference every fork
        # is matched to); the front share that makes the springs' static load ((M s - m_us) g)
        # equal the axial load there.
        share = (st["fork_load_n"] / G_M_S2 + st["unsprung_mass_kg"]) / total

        def matched(sag_fraction: float):
            """The plain fork's spring at this sag, and this fork's spring matched to it."""
            x = sag_fraction * cfg.travel_m
            if cfg.spring == "air":
                reference = springs.air_spring_for_sag(rider, share, sag_fraction, cfg.travel_m, None,
                                                       bike_mass_kg=bike, unsprung_mass_kg=st["unsprung_mass_kg"])
                return reference, springs.matched_air_spring(reference, self.damper, x)
            base = springs.CoilSpring()
            # Coil rate chosen so the fork sits at the configured sag with the default preload
            # (riders pick a coil by rate for their weight the same way).
            rate = (st["fork_load_n"] - base.preload_n) / x
            if rate <= 0:
                raise ParameterError(f"coil preload {base.preload_n:g} N leaves no rate for sag "
                                     f"{sag_fraction:g} under {st['fork_load_n']:.0f} N")
            reference = springs.CoilSpring(rate_n_m=rate, preload_n=base.preload_n)
            return reference, springs.matched_coil_spring(reference, self.damper, x, cfg.travel_m)

        try:
            self.reference_spring, self.spring = matched(cfg.sag_fraction)
        except ParameterError as exc:
            raise self._setup_error(exc, matched) from None
        #: How closely this fork's total static curve follows the plain fork's (forksim.fork.springs).
        self.setup_match = springs.setup_match(self.spring, self.damper, self.reference_spring, x_s, cfg.travel_m)
        #: The seal friction (none for a fork without seals sliding: the rigid fork).
        self.friction = (FrictionParams.sliding(cfg.fork_friction_n) if getattr(self.damper, "has_seals", True)
                         else None)
        self.travel0_m = self._fork_equilibrium()

    def _setup_error(self, exc: ParameterError, matched) -> "SetupError":
        """The equal setup's failure at the configured sag, said in the ride's inputs, with the sags
        that do work at this travel and rider mass (tried on SETUP_SAG_STEP's grid across the
        sag's own range: each try is a closed-form solve and one root find, well under 1 ms)."""
        cfg, load = self.config, self.setup_static["fork_load_n"]
        rule = schema.rule_of(RideConfig, "sag_fraction")
        works = []
        for k in range(int(round((rule.le - rule.ge) / SETUP_SAG_STEP)) + 1):
            s = round(rule.ge + k * SETUP_SAG_STEP, 6)
            try:
                matched(s)
            except ParameterError:
                continue
            works.append(s)
        self.damper.reset(cfg.sag_fraction * cfg.travel_m)
        gas = float(self.damper.force_n())       # the damper's own static force at that sag
        reason = str(exc).removeprefix("equal setup: ")
        if abs(gas) > 1e-9:                      # a gas-charged damper: its share is why, mostly
            reason = f"the damper's gas pushes {gas:.0f} N of the fork's {load:.0f} N static load at that sag, and {reason}"
        return SetupError(fork=cfg.fork, spring=cfg.spring, sag_fraction=cfg.sag_fraction, travel_m=cfg.travel_m,
                          rider_mass_kg=cfg.rider_mass_kg, reason=reason,
                          working_sag=(works[0], works[-1]) if works else None,
                          gas_crowds_spring=bool(works) and cfg.sag_fraction > works[-1])

    def _fork_equilibrium(self) -> float:
        """Travel where spring + damper (at rest there) carry the static axial load (bisection)."""
        load = self.static["fork_load_n"]
        lo, hi = 0.0, self.config.travel_m
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            self.damper.reset(mid)
            f = float(self.spring.force_n(mid)) + float(self.damper.force_n())
            if f < load:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def _initial_state(self) -> None:
        """Static equilibrium at the start position, rolling at the target speed with no slip."""
        m, d, cfg, st = self.model, self.data, self.config, self.static
        R = self.tire.params.radius_m
        k = self.tire.params.vertical_stiffness_n_m
        qz = m.joint("root_z").qposadr[0]
        qp = m.joint("root_pitch").qposadr[0]
        qx = m.joint("root_x").qposadr[0]
        d.qpos[:] = 0.0
        d.qpos[qx] = cfg.start_x_m
        d.qpos[self.fork_qadr] = self.travel0_m
        fid, rid = m.body("front_wheel").id, m.body("rear_wheel").id
        ground_f = lambda: float(self.terrain.height_at(d.xpos[fid][0]))  # noqa: E731
        ground_r = lambda: float(self.terrain.height_at(d.xpos[rid][0]))  # noqa: E731
        target_f = R - st["front_normal_n"] / k
        target_r = R - st["rear_normal_n"] / k

        def resid(q):
            d.qpos[qz], d.qpos[qp] = q
            mujoco.mj_kinematics(m, d)
            return np.array([d.xpos[fid][2] - ground_f() - target_f, d.xpos[rid][2] - ground_r() - target_r])

        q = np.array([0.0, 0.0])
        for _ in range(20):
            r = resid(q)
            if np.max(np.abs(r)) < 1e-10:
                break
            J = np.empty((2, 2))
            for i in range(2):
                dq = np.zeros(2)
                dq[i] = 1e-6
                J[:, i] = (resid(q + dq) - r) / 1e-6
            q = q - np.linalg.solve(J, r)
        resid(q)
        v = cfg.speed_m_s
        d.qvel[:] = 0.0
        d.qvel[m.joint("root_x").dofadr[0]] = v
        d.qvel[m.joint("front_wheel").dofadr[0]] = v / target_f
        d.qvel[m.joint("rear_wheel").dofadr[0]] = v / target_r
        mujoco.mj_forward(m, d)

    # -- run --------------------------------------------------------------------------------
    def make_coupling(self, fast: bool | None = None):
        """The fork's ForkCoupling (compiled mode where it has one, unless fast=False), reset.
        Sensing dampers read the accelerometer at the front axle (models/bike/README.md)."""
        from forksim.fork.coupling import ForkCoupling
        self.coupling = ForkCoupling(self.model, self.data, "fork", self.damper, self.spring,
                                     accelerometer=FORK_ACCELEROMETER, fast=fast, friction=self.friction)
        self.coupling.reset()
        return self.coupling


def fork_loads(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> dict[str, float]:
    """The bike's static weight distribution and what the fork carries, along its slide axis, at
    the model's posture: total mass, front share, the unsprung mass below the fork, the fork's
    axial load and its axis' vertical component."""
    m = model
    if data is None:
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
    d = data
    frame = m.body("frame").id
    total = float(m.body_subtreemass[frame])
    xr = float(d.body("rear_wheel").xpos[0])
    xf = float(d.body("front_wheel").xpos[0])
    share = (float(d.subtree_com[frame][0]) - xr) / (xf - xr)
    unsprung = float(m.body_subtreemass[m.body("fork_lowers").id])
    axis_z = float(d.joint("fork").xaxis[2])
    fork_load = (share * total * G_M_S2 - unsprung * G_M_S2) * axis_z  # along the slide axis
    return {"total_mass_kg": total, "front_share": share, "unsprung_mass_kg": unsprung,
            "fork_load_n": fork_load, "fork_axis_z": axis_z}
