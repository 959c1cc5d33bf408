"""The per-step hot path in one compiled call: tyres, rider control, applied forces, the fork in
its compiled mode, telemetry rows and body poses.

    mj_step1                      positions, velocities, their sensors
    kernel.pre_step(n, step)      this module (+ ForkCoupling.step in the coupling's Python mode)
    mj_step2                      accelerations, integration
    ...
    kernel.finish(n, step)        after the last step's mj_step2 (and ForkCoupling.finish_step)

`pre_step` takes one argument besides the step index: a `Step` bundle (a numba StructRef,
built once per ride by `forksim.bike.setup.Ride.step_bundle`) of named bundles:

    step.mj      MjViews: MuJoCo's own arrays (views, fixed for the life of MjData/MjModel)
    step.idx     the model index vector, laid out as I (bodies, sites, joints, sensors and
                 actuators by name; -1 = absent in this variant)
    step.tyres   Tyres: tyre parameters and tables, the terrain profile, slip state, outputs
    step.rider   forksim.bike.controllers.Rider: gains, controller state, outputs, what it senses
    step.fork    forksim.fork.coupling.CompiledFork: the fork's compiled mode (fast = 0: the
                 ride calls ForkCoupling.step in Python instead)
    step.log     Logs: the telemetry rows and the body-pose capture
    step.consts  CONST layout: dt, fork travel, drag area, where the course ends

Why one StructRef: numba's dispatcher unboxes every array argument of every call from
Python (~100 ns each, a new reference-counted wrapper per array); a StructRef holds its
arrays already wrapped, so the call costs one unboxing (~1 us) however many arrays it
holds, and each bundle names what it holds. Measured alternatives: docs/bike.md.

Telemetry columns are laid out from their names (KERNEL_FIELDS -> K, forksim.jit's
named_indices), as are the index vector (MODEL_INDEX -> I) and the controller's vectors.
"""

from __future__ import annotations

import math

import mujoco
from numba import types
from numba.experimental import structref

from forksim.bike import controllers as ctl
from forksim.bike import tire as tr
from forksim.constants import AIR_DENSITY_KG_M3, G_M_S2
from forksim.fork import coupling as fc
from forksim.jit import named_indices, njit

#: What the kernel finds in the model, by kind and MJCF name; the index vector's fields are
#: "<kind>_<name>". Joints give their qpos ("q") and dof ("v") addresses.
MODEL_INDEX = (
    ("body", "frame"), ("body", "front_wheel"), ("body", "rear_wheel"), ("body", "rider_hips"),
    ("body", "rider_torso"), ("body", "steer"),
    ("site", "bb"), ("site", "bar"), ("site", "shoulder"),
    ("q", "root_x"), ("q", "root_y"), ("q", "root_z"), ("q", "root_yaw"), ("q", "root_roll"), ("q", "root_pitch"),
    ("q", "steer"), ("q", "fork"), ("q", "rider_vertical"), ("q", "rider_fore_aft"), ("q", "rider_pitch"),
    ("q", "rider_roll"), ("q", "rider_bike_pitch"),
    ("v", "root_x"), ("v", "root_y"), ("v", "root_z"), ("v", "root_yaw"), ("v", "root_roll"), ("v", "root_pitch"),
    ("v", "steer"), ("v", "fork"), ("v", "rider_roll"), ("v", "rear_wheel"), ("v", "front_wheel"),
    ("sensor", "front_hub_vel"), ("sensor", "front_hub_angvel"), ("sensor", "rear_hub_vel"),
    ("sensor", "rear_hub_angvel"), ("sensor", "torso_accel"), ("sensor", "hand_accel"),
    ("actuator", "steer"), ("actuator", "rear_drive"), ("actuator", "front_brake"),
    ("actuator", "rider_technique"), ("actuator", "rider_shift"),
)
I = named_indices("ModelIndex", tuple(f"{kind}_{name}" for kind, name in MODEL_INDEX))

# Telemetry columns written by the kernel, one row per step (the state at its start).
WHEELS = ("front", "rear")
#: Per wheel, these of the tyre's outputs (forksim.bike.tire.OUT), as <wheel>_<field>.
WHEEL_FIELDS = ("normal_n", "long_n", "lat_n", "deflection_m", "normal_x", "normal_z", "local_deflection_m", "rim_n",
                "force_x_n", "force_z_n")
TIRE_FIELDS = tuple(f"{w}_{f}" for w in WHEELS for f in WHEEL_FIELDS)
BIKE_FIELDS = ("x_m", "y_m", "z_m", "yaw_rad", "lean_rad", "pitch_rad", "speed_m_s", "steer_rad",
               "lean_rate_rad_s", "front_hub_vx_m_s", "front_hub_vz_m_s")
RIDER_FIELDS = ("crank_rad", "pedal_force_n", "bar_pull_n", "power_w", "steer_torque_nm", "drive_torque_nm",
                "brake_torque_nm", "lean_target_rad", "hip_vertical_m", "hip_fore_aft_m", "torso_pitch_rad",
                "technique_torque_nm", "rider_bike_pitch_rad", "rider_roll_rad", "drop_phase")
ACCEL_FIELDS = ("torso_ax_m_s2", "torso_ay_m_s2", "torso_az_m_s2", "hand_ax_m_s2", "hand_ay_m_s2",
                "hand_az_m_s2")
#: The /energy channel (forksim.bike.energy for what each is and the budget they close): the
#: state at the step's start (kinetic_j, potential_j: gravity, elastic_j: the rider's springs,
#: tyre_spring_j: the tyres' casings and rims) and the work each force did over the step, in the
#: integrator's own terms (force as applied times the step's end velocity times dt), written a step
#: later like the accelerations.
ENERGY_STATE_FIELDS = ("kinetic_j", "potential_j", "elastic_j", "tyre_spring_j")
#: ... and the works over the step: the log sums these over windows of steps (forksim.bike.telemetry).
ENERGY_WORK_FIELDS = ("kinetic_change_j", "integrator_j", "rider_j", "brake_j", "aero_j", "tyre_j", "tyre_damping_j",
                      "rolling_j", "fork_j", "fork_stop_j", "rider_damping_j", "bearing_j", "spring_j", "bias_j",
                      "limit_j", "applied_j", "split_residual_j")
ENERGY_FIELDS = ENERGY_STATE_FIELDS + ENERGY_WORK_FIELDS
KERNEL_FIELDS = TIRE_FIELDS + BIKE_FIELDS + RIDER_FIELDS + ACCEL_FIELDS + ENERGY_FIELDS
K = named_indices("KernelColumn", KERNEL_FIELDS)
K_TIRE = K.front_normal_n
K_BIKE = K.x_m
K_RIDER = K.crank_rad
K_ACCEL = K.torso_ax_m_s2
K_ENERGY = K.kinetic_j
N_KCOLS = len(KERNEL_FIELDS)
_WHEEL_SOURCE = tuple(getattr(tr.OUT, f) for f in WHEEL_FIELDS)
#: Which forces a dof's joint damping belongs to in the energy budget (Energy.dof_group).
#: GROUP_RIDER_SPLIT: a rider joint whose damping the ride integrates by the trapezoidal rule
#: (forksim.bike.setup.TRAPEZOIDAL_DAMPING_JOINTS): half of it in dof_damping (implicit, at the
#: step's end rate), the other half applied here at the step's start rate (`_split_damping`).
GROUP_NONE, GROUP_BEARING, GROUP_FORK, GROUP_RIDER, GROUP_RIDER_SPLIT = 0, 1, 2, 3, 4
_WHEEL_COLUMN = (getattr(K, f"front_{WHEEL_FIELDS[0]}"), getattr(K, f"rear_{WHEEL_FIELDS[0]}"))

#: The Step bundle's scalar constants.
CONST = named_indices("StepConst", ("dt_s", "travel_m", "aero_cda_m2", "course_end_x_m"))

#: Half the lateral distance between the pedals (a 175 mm Q-factor plus pedal width, chosen).
HALF_STANCE_M = 0.09

# MuJoCo resets the state itself when it meets NaN/Inf in qpos, qvel or qacc (counted in
# data.warning): that is a divergence.
WARN_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
WARN_BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
WARN_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)

# Status codes (0 = carry on). END_OF_COURSE ends a ride normally; POSES_FULL is a bug (the
# log's pose buffer is sized for a pass of steps); FORK_STATUS + s is the fork's status s.
(OK, NONFINITE, FALLEN, FORK_RANGE, TIRE_DEPTH, MUJOCO_BAD, FLIPPED, END_OF_COURSE,
 POSES_FULL) = range(9)
FORK_STATUS = 16
#: Divergences the kernel detects: (component, what happened).
STATUS_TEXT = {NONFINITE: ("bike", "non-finite state"),
               FALLEN: ("rider", "bike fallen (|lean| > 60 deg)"),
               FORK_RANGE: ("fork", "fork travel more than 1 cm outside its range"),
               TIRE_DEPTH: ("tyre", "tyre deflection beyond half the wheel radius"),
               MUJOCO_BAD: ("MuJoCo", "non-finite forces or state (MuJoCo found NaN/Inf in qpos, qvel or qacc "
                                      "and reset)"),
               FLIPPED: ("rider", "bike flipped (|pitch| > 60 deg: over the bar or looped out)")}
#: The statuses that are a crash, not a numerical failure (forksim.errors.RiderCrashed).
CRASHES = (FALLEN, FLIPPED)


# --- bundles -----------------------------------------------------------------------------------
class _Type(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


@structref.register
class MjViewsType(_Type):
    pass


@structref.register
class TyresType(_Type):
    pass


@structref.register
class LogsType(_Type):
    pass


@structref.register
class EnergyType(_Type):
    pass


@structref.register
class StepType(_Type):
    pass


class MjViews(structref.StructRefProxy):
    """MuJoCo's arrays the kernel reads and writes (views, bound once; see new_mj_views)."""


class Tyres(structref.StructRefProxy):
    """params (tire.TireModel.packed), u, du, table_area, table_defl (the tyre's tables), z
    (terrain heights on the grid x = i dx), dx, slip (2, 2), out (2, tire.N_OUT), axle (2, 3)
    scratch."""


class Logs(structref.StructRefProxy):
    """rows (n, N_KCOLS) kernel telemetry, fork_rows (n, /fork fields + damper state), the pose
    capture: pose_every (0 = none), pose_pos (m, nbody, 3), pose_quat (m, nbody, 4),
    pose_step (m,) int64, pose_count (1,) int64."""


class Energy(structref.StructRefProxy):
    """What the energy budget reads (`new_energy`): MuJoCo's mass matrix (M, CSR layout M_rowadr,
    M_rownnz, M_colind), its generalized forces (qfrc_smooth, qfrc_actuator, qfrc_spring,
    qfrc_damper, qfrc_bias, qfrc_passive), body velocities (cvel), energies (energy: gravity +
    springs, kinetic; the model's energy flag is on), body masses, each dof's group (GROUP_*);
    snapshots of step n's start taken at its pre_step (v_prev, M_prev, spring_prev, damper_prev,
    bias_prev, passive_prev, d_old: the joint damping step n's mj_step1 used), scratch y, and aux
    (the drag force at the trunk, x and y)."""


class Step(structref.StructRefProxy):
    """mj, idx, tyres, rider, fork, log, consts, energy: see the module docstring."""


_F1 = types.Array(types.float64, 1, "C")
_F2 = types.Array(types.float64, 2, "C")
_F3 = types.Array(types.float64, 3, "C")
_I1 = types.Array(types.int64, 1, "C")
MJ_FIELDS = (("qpos", _F1), ("qvel", _F1), ("xpos", _F2), ("xmat", _F2), ("xquat", _F2), ("xipos", _F2),
             ("site_xpos", _F2), ("sensordata", _F1), ("subtree_com", _F2), ("xfrc_applied", _F2), ("ctrl", _F1),
             ("qfrc_applied", _F1), ("dof_damping", _F1), ("warning", types.Array(types.int32, 1, "A")),
             ("qfrc_constraint", _F1))
TYRE_FIELDS = (("params", _F1), ("u", _F1), ("du", _F1), ("table_area", _F1), ("table_defl", _F1), ("z", _F1),
               ("dx", types.float64), ("slip", _F2), ("out", _F2), ("axle", _F2))
LOG_FIELDS = (("rows", _F2), ("fork_rows", _F2), ("pose_every", types.int64), ("pose_pos", _F3),
              ("pose_quat", _F3), ("pose_step", _I1), ("pose_count", _I1))
_I32 = types.Array(types.int32, 1, "C")
ENERGY_BUNDLE_FIELDS = (("M", _F1), ("M_rowadr", _I32), ("M_rownnz", _I32), ("M_colind", _I32), ("qfrc_smooth", _F1),
                        ("qfrc_actuator", _F1), ("qfrc_spring", _F1), ("qfrc_damper", _F1), ("qfrc_bias", _F1),
                        ("qfrc_passive", _F1), ("cvel", _F2), ("energy", _F1), ("body_mass", _F1),
                        ("dof_group", _I1), ("v_prev", _F1), ("M_prev", _F1), ("spring_prev", _F1),
                        ("damper_prev", _F1), ("bias_prev", _F1), ("passive_prev", _F1), ("d_old", _F1),
                        ("y", _F1), ("aux", _F1))
MJ = MjViewsType(list(MJ_FIELDS))
ENERGY = EnergyType(list(ENERGY_BUNDLE_FIELDS))
TYRES = TyresType(list(TYRE_FIELDS))
LOGS = LogsType(list(LOG_FIELDS))
STEP = StepType([("mj", MJ), ("idx", _I1), ("tyres", TYRES), ("rider", ctl.RIDER), ("fork", fc.COMPILED_FORK),
                 ("log", LOGS), ("consts", _F1), ("energy", ENERGY)])
structref.define_proxy(MjViews, MjViewsType, [f for f, _ in MJ_FIELDS])
structref.define_proxy(Tyres, TyresType, [f for f, _ in TYRE_FIELDS])
structref.define_proxy(Logs, LogsType, [f for f, _ in LOG_FIELDS])
structref.define_proxy(Energy, EnergyType, [f for f, _ in ENERGY_BUNDLE_FIELDS])
structref.define_proxy(Step, StepType, ["mj", "idx", "tyres", "rider", "fork", "log", "consts", "energy"])


@njit
def new_mj_views(qpos, qvel, xpos, xmat, xquat, xipos, site_xpos, sensordata, subtree_com, xfrc_applied, ctrl,
                 qfrc_applied, dof_damping, warning, qfrc_constraint):
    b = structref.new(MJ)
    b.qpos = qpos
    b.qvel = qvel
    b.xpos = xpos
    b.xmat = xmat
    b.xquat = xquat
    b.xipos = xipos
    b.site_xpos = site_xpos
    b.sensordata = sensordata
    b.subtree_com = subtree_com
    b.xfrc_applied = xfrc_applied
    b.ctrl = ctrl
    b.qfrc_applied = qfrc_applied
    b.dof_damping = dof_damping
    b.warning = warning
    b.qfrc_constraint = qfrc_constraint
    return b


@njit
def new_tyres(params, u, du, table_area, table_defl, z, dx, slip, out, axle):
    b = structref.new(TYRES)
    b.params = params
    b.u = u
    b.du = du
    b.table_area = table_area
    b.table_defl = table_defl
    b.z = z
    b.dx = dx
    b.slip = slip
    b.out = out
    b.axle = axle
    return b


@njit
def new_logs(rows, fork_rows, pose_every, pose_pos, pose_quat, pose_step, pose_count):
    b = structref.new(LOGS)
    b.rows = rows
    b.fork_rows = fork_rows
    b.pose_every = pose_every
    b.pose_pos = pose_pos
    b.pose_quat = pose_quat
    b.pose_step = pose_step
    b.pose_count = pose_count
    return b


@njit
def new_energy(M, M_rowadr, M_rownnz, M_colind, qfrc_smooth, qfrc_actuator, qfrc_spring, qfrc_damper, qfrc_bias,
               qfrc_passive, cvel, energy, body_mass, dof_group, v_prev, M_prev, spring_prev, damper_prev, bias_prev,
               passive_prev, d_old, y, aux):
    b = structref.new(ENERGY)
    b.M = M
    b.M_rowadr = M_rowadr
    b.M_rownnz = M_rownnz
    b.M_colind = M_colind
    b.qfrc_smooth = qfrc_smooth
    b.qfrc_actuator = qfrc_actuator
    b.qfrc_spring = qfrc_spring
    b.qfrc_damper = qfrc_damper
    b.qfrc_bias = qfrc_bias
    b.qfrc_passive = qfrc_passive
    b.cvel = cvel
    b.energy = energy
    b.body_mass = body_mass
    b.dof_group = dof_group
    b.v_prev = v_prev
    b.M_prev = M_prev
    b.spring_prev = spring_prev
    b.damper_prev = damper_prev
    b.bias_prev = bias_prev
    b.passive_prev = passive_prev
    b.d_old = d_old
    b.y = y
    b.aux = aux
    return b


@njit
def new_step(mj, idx, tyres, rider, fork, log, consts, energy):
    b = structref.new(STEP)
    b.mj = mj
    b.idx = idx
    b.tyres = tyres
    b.rider = rider
    b.fork = fork
    b.log = log
    b.consts = consts
    b.energy = energy
    return b


def compile_callees() -> None:
    """Compile (or load) the tyre and controller kernels pre_step calls, for its types (so they can
    be built while another process builds the fork's; forksim.bike.ride.load_kernels)."""
    f1 = types.Array(types.float64, 1, "C")
    tr.wheel_force.compile((f1, f1, f1, f1, f1, types.float64) + (f1,) * 5 + (types.float64, f1, f1))
    ctl.rider_control.compile((types.float64, ctl.RIDER))


# --- the step ------------------------------------------------------------------------------
@njit(inline="always")
def _q(arr, i):
    return arr[i] if i >= 0 else 0.0


@njit
def _apply_at(xfrc, body, xipos, px, py, pz, fx, fy, fz):
    """Add a world force applied at point p to a body's xfrc_applied (force at CoM + moment)."""
    rx = px - xipos[body, 0]
    ry = py - xipos[body, 1]
    rz = pz - xipos[body, 2]
    xfrc[body, 0] += fx
    xfrc[body, 1] += fy
    xfrc[body, 2] += fz
    xfrc[body, 3] += ry * fz - rz * fy
    xfrc[body, 4] += rz * fx - rx * fz
    xfrc[body, 5] += rx * fy - ry * fx


@njit(inline="always")
def _capture_pose(log, mj, n):
    """Every body's xpos and xquat, labelled step n, into the log's pose buffers."""
    k = log.pose_count[0]
    if k >= log.pose_step.shape[0]:
        return False
    log.pose_step[k] = n
    pos, quat, xpos, xquat = log.pose_pos, log.pose_quat, mj.xpos, mj.xquat
    for b in range(xpos.shape[0]):   # element by element: numpy's broadcasting assignment costs ~6 s to compile
        for j in range(3):
            pos[k, b, j] = xpos[b, j]
        for j in range(4):
            quat[k, b, j] = xquat[b, j]
    log.pose_count[0] = k + 1
    return True


@njit(inline="always")
def _accel_row(mj, idx, rows, n):
    """Row n's accelerations: mj_step2 computes acceleration sensors for the state the step
    started from."""
    ta = idx[I.sensor_torso_accel]
    ha = idx[I.sensor_hand_accel]
    for j in range(3):
        rows[n, K.torso_ax_m_s2 + j] = mj.sensordata[ta + j]
        rows[n, K.hand_ax_m_s2 + j] = mj.sensordata[ha + j]


@njit(inline="always")
def _tyres(st, n):
    """Both tyres' forces on the wheel bodies, and their telemetry columns of row n."""
    mj, idx, ty = st.mj, st.idx, st.tyres
    xpos, xmat, sd, xfrc, rows = mj.xpos, mj.xmat, mj.sensordata, mj.xfrc_applied, st.log.rows
    e_tyre = 0.0
    for w in range(2):
        body = idx[I.body_front_wheel] if w == 0 else idx[I.body_rear_wheel]
        sv = idx[I.sensor_front_hub_vel] if w == 0 else idx[I.sensor_rear_hub_vel]
        sw = idx[I.sensor_front_hub_angvel] if w == 0 else idx[I.sensor_rear_hub_angvel]
        m = xmat[body]
        a = ty.axle[w]
        a[0] = m[1]
        a[1] = m[4]
        a[2] = m[7]
        o = ty.out[w]
        tx, ty_, tz = tr.wheel_force(xpos[body], a, sd[sv:sv + 3], sd[sw:sw + 3], ty.z, ty.dx, ty.u, ty.du,
                                     ty.table_area, ty.table_defl, ty.params, st.consts[CONST.dt_s], ty.slip[w], o)
        xfrc[body, 0] = o[tr.OUT.force_x_n]
        xfrc[body, 1] = o[tr.OUT.force_y_n]
        xfrc[body, 2] = o[tr.OUT.force_z_n]
        xfrc[body, 3] = tx
        xfrc[body, 4] = ty_
        xfrc[body, 5] = tz
        k = _WHEEL_COLUMN[w]
        for j in range(len(_WHEEL_SOURCE)):
            rows[n, k + j] = o[_WHEEL_SOURCE[j]]
        # the casing's and the rim's elastic energy (the energy budget's tyre store)
        P = ty.params
        rim = o[tr.OUT.local_deflection_m] - P[tr.P_DRIM]
        e_tyre += 0.5 * P[tr.P_K] * o[tr.OUT.deflection_m] ** 2 + (0.5 * P[tr.P_KRIM] * rim * rim if rim > 0.0 else 0.0)
    rows[n, K.tyre_spring_j] = e_tyre


@njit(inline="always")
def _sense(st):
    """What the rider senses now, into rider.sensed; returns (yaw, lean, speed, steer, lean rate)."""
    mj, idx, ty = st.mj, st.idx, st.tyres
    qpos, qvel, sd, xmat, xpos = mj.qpos, mj.qvel, mj.sensordata, mj.xmat, mj.xpos
    m = st.rider.sensed
    yaw = _q(qpos, idx[I.q_root_yaw])
    lean = _q(qpos, idx[I.q_root_roll])
    vx = qvel[idx[I.v_root_x]]
    vy = _q(qvel, idx[I.v_root_y])
    speed = vx * math.cos(yaw) + vy * math.sin(yaw)
    steer = _q(qpos, idx[I.q_steer])
    lean_rate = _q(qvel, idx[I.v_root_roll])
    fs = idx[I.sensor_front_hub_angvel]
    rs = idx[I.sensor_rear_hub_angvel]
    fw = xmat[idx[I.body_front_wheel]]
    rw = xmat[idx[I.body_rear_wheel]]
    # Balance acts on the lean of the whole bike + rider: the frame's lean plus the rider's roll
    # against it, weighted by the rider's share of the mass moment (rider_roll_weight).
    w_r = st.rider.gains[ctl.GAIN.rider_roll_weight]
    frame = idx[I.body_frame]
    m[ctl.SENSED.speed_m_s] = speed
    m[ctl.SENSED.y_m] = _q(qpos, idx[I.q_root_y])
    m[ctl.SENSED.vy_m_s] = vy
    m[ctl.SENSED.yaw_rad] = yaw
    m[ctl.SENSED.lean_rad] = lean + w_r * _q(qpos, idx[I.q_rider_roll])
    m[ctl.SENSED.lean_rate_rad_s] = lean_rate + w_r * _q(qvel, idx[I.v_rider_roll])
    m[ctl.SENSED.steer_rad] = steer
    m[ctl.SENSED.steer_rate_rad_s] = _q(qvel, idx[I.v_steer])
    m[ctl.SENSED.rear_spin_rad_s] = sd[rs] * rw[1] + sd[rs + 1] * rw[4] + sd[rs + 2] * rw[7]
    m[ctl.SENSED.front_spin_rad_s] = sd[fs] * fw[1] + sd[fs + 1] * fw[4] + sd[fs + 2] * fw[7]
    m[ctl.SENSED.front_load_n] = ty.out[0, tr.OUT.normal_n]
    m[ctl.SENSED.pitch_rad] = qpos[idx[I.q_root_pitch]]
    m[ctl.SENSED.pitch_rate_rad_s] = qvel[idx[I.v_root_pitch]]
    m[ctl.SENSED.x_front_m] = xpos[idx[I.body_front_wheel], 0]
    m[ctl.SENSED.x_rear_m] = xpos[idx[I.body_rear_wheel], 0]
    m[ctl.SENSED.rear_load_n] = ty.out[1, tr.OUT.normal_n]
    m[ctl.SENSED.com_x_m] = mj.subtree_com[frame, 0]
    m[ctl.SENSED.com_z_m] = mj.subtree_com[frame, 2]
    m[ctl.SENSED.rear_contact_x_m] = ty.out[1, tr.OUT.contact_x_m]
    m[ctl.SENSED.rear_contact_z_m] = ty.out[1, tr.OUT.contact_z_m]
    m[ctl.SENSED.front_contact_x_m] = ty.out[0, tr.OUT.contact_x_m]
    m[ctl.SENSED.front_contact_z_m] = ty.out[0, tr.OUT.contact_z_m]
    return yaw, lean, speed, steer, lean_rate, vx, vy


@njit(inline="always")
def _rider_forces(st, vx, vy):
    """The controller's outputs as actuator controls and applied forces: the leg-force pair (BB
    down, hips up), the bar pull (bar up, torso down), and the air drag at the trunk."""
    mj, idx = st.mj, st.idx
    out, S = st.rider.out, st.rider.state
    ctrl, xfrc, xpos, xipos, sx, xmat = mj.ctrl, mj.xfrc_applied, mj.xpos, mj.xipos, mj.site_xpos, mj.xmat
    if idx[I.actuator_steer] >= 0:
        ctrl[idx[I.actuator_steer]] = out[ctl.OUT.steer_torque_nm]
    ctrl[idx[I.actuator_rear_drive]] = out[ctl.OUT.rear_torque_nm]
    ctrl[idx[I.actuator_front_brake]] = out[ctl.OUT.front_torque_nm]
    ctrl[idx[I.actuator_rider_technique]] = out[ctl.OUT.technique_torque_nm]
    ctrl[idx[I.actuator_rider_shift]] = out[ctl.OUT.shift_force_n]
    frame = idx[I.body_frame]
    hips = idx[I.body_rider_hips]
    torso = idx[I.body_rider_torso]
    sb = idx[I.body_steer]
    fr = xmat[frame]
    for b in (frame, hips, torso, sb):
        for k in range(6):
            xfrc[b, k] = 0.0
    fp = out[ctl.OUT.pedal_force_n]
    fb = out[ctl.OUT.bar_force_n]
    bb = idx[I.site_bb]
    bar = idx[I.site_bar]
    sh = idx[I.site_shoulder]
    # Leg force along the leg line, hip -> pedal (colinear pair: no net moment on bike + rider).
    # The pushing foot alternates sides, y_f = q sin(theta) beside the mid-plane; with the rider
    # free to roll against the bike this rocks the bike at the cadence, as riders do.
    yf = HALF_STANCE_M * math.sin(S[ctl.STATE.crank_rad])
    pfx = sx[bb, 0] + yf * fr[1]
    pfy = sx[bb, 1] + yf * fr[4]
    pfz = sx[bb, 2] + yf * fr[7]
    hx = xpos[hips, 0] + yf * fr[1]
    hy = xpos[hips, 1] + yf * fr[4]
    hz = xpos[hips, 2] + yf * fr[7]
    ux = pfx - hx
    uy = pfy - hy
    uz = pfz - hz
    ul = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux /= ul
    uy /= ul
    uz /= ul
    _apply_at(xfrc, frame, xipos, pfx, pfy, pfz, fp * ux, fp * uy, fp * uz)
    _apply_at(xfrc, hips, xipos, hx, hy, hz, -fp * ux, -fp * uy, -fp * uz)
    # Bar pull along the arm line, bar -> shoulder (colinear pair).
    ax_ = sx[sh, 0] - sx[bar, 0]
    ay_ = sx[sh, 1] - sx[bar, 1]
    az_ = sx[sh, 2] - sx[bar, 2]
    al = math.sqrt(ax_ * ax_ + ay_ * ay_ + az_ * az_)
    ax_ /= al
    ay_ /= al
    az_ /= al
    _apply_at(xfrc, sb, xipos, sx[bar, 0], sx[bar, 1], sx[bar, 2], fb * ax_, fb * ay_, fb * az_)
    _apply_at(xfrc, torso, xipos, sx[sh, 0], sx[sh, 1], sx[sh, 2], -fb * ax_, -fb * ay_, -fb * az_)
    vmag = math.sqrt(vx * vx + vy * vy)
    drag = 0.5 * AIR_DENSITY_KG_M3 * st.consts[CONST.aero_cda_m2] * vmag  # still air; at the trunk's CoM
    xfrc[torso, 0] -= drag * vx
    xfrc[torso, 1] -= drag * vy
    st.energy.aux[0] = -drag * vx
    st.energy.aux[1] = -drag * vy


@njit(inline="always")
def _body_power(mj, en, b, xfrc):
    """Power of body b's applied wrench (force at its CoM, torque) at its current velocity: F . v_com
    + tau . omega, with v_com from cvel (the velocity of the root subtree's CoM point) and omega."""
    cv = en.cvel
    xi = mj.xipos
    c = mj.subtree_com
    root = 1                                  # every bike body hangs from the frame (body 1)
    rx = xi[b, 0] - c[root, 0]
    ry = xi[b, 1] - c[root, 1]
    rz = xi[b, 2] - c[root, 2]
    wx, wy, wz = cv[b, 0], cv[b, 1], cv[b, 2]
    vx = cv[b, 3] + wy * rz - wz * ry
    vy = cv[b, 4] + wz * rx - wx * rz
    vz = cv[b, 5] + wx * ry - wy * rx
    return (xfrc[b, 0] * vx + xfrc[b, 1] * vy + xfrc[b, 2] * vz + xfrc[b, 3] * wx + xfrc[b, 4] * wy
            + xfrc[b, 5] * wz), vx, vy, vz, wx, wy, wz


@njit(inline="always")
def _energy_step(st, r):
    """Row r's step works (J), at the start of step r + 1 (after its mj_step1: qvel is v_{r+1}, cvel
    the bodies' velocities there; qfrc_smooth, qfrc_actuator, qfrc_constraint, qfrc_applied,
    xfrc_applied and the tyres' outputs are still step r's; the snapshots hold step r's start).
    Each force's work is its generalized force as MuJoCo applied it over the step times v_{r+1} dt,
    joint damping in implicitfast's form (-D_old v_r - D_new (v_{r+1} - v_r)); kinetic_change_j and
    integrator_j are v_{r+1}' M_r dv and dv' M_r dv / 2 (dv = v_{r+1} - v_r), whose difference, the
    kinetic energy's change at M_r, the works sum to (forksim.bike.energy)."""
    mj, en, idx, rows = st.mj, st.energy, st.idx, st.log.rows
    dt = st.consts[CONST.dt_s]
    v, vp, y = mj.qvel, en.v_prev, en.y
    nv = v.shape[0]
    for i in range(nv):
        y[i] = 0.0
    Mp, adr, nnz, col = en.M_prev, en.M_rowadr, en.M_rownnz, en.M_colind
    for i in range(nv):                       # y = M_r dv (lower-triangle CSR, symmetric)
        dvi = v[i] - vp[i]
        for k in range(adr[i], adr[i] + nnz[i]):
            j = col[k]
            y[i] += Mp[k] * (v[j] - vp[j])
            if j != i:
                y[j] += Mp[k] * dvi
    kin = 0.0
    integ = 0.0
    rider = 0.0
    brake = 0.0
    fork_w = 0.0
    fork_stop = 0.0
    rdamp = 0.0
    bearing = 0.0
    spring = 0.0
    bias = 0.0
    limit = 0.0
    xfrc_all = 0.0
    f_dof = idx[I.v_fork]
    rear = idx[I.v_rear_wheel]
    front = idx[I.v_front_wheel]
    D = mj.dof_damping
    for i in range(nv):
        vi = v[i]
        dvi = vi - vp[i]
        kin += vi * y[i]
        integ += 0.5 * dvi * y[i]
        damp = -en.d_old[i] * vp[i] - D[i] * dvi            # joint damping over the step (implicitfast)
        rdamp += (en.damper_prev[i] + en.d_old[i] * vp[i]) * vi   # the rest of qfrc_damper: the arms' tendon
        spring += en.spring_prev[i] * vi
        bias -= en.bias_prev[i] * vi
        xfrc_all += (en.qfrc_smooth[i] - en.passive_prev[i] - en.qfrc_actuator[i] - mj.qfrc_applied[i]
                     + en.bias_prev[i]) * vi
        c = mj.qfrc_constraint[i] * vi
        g = en.dof_group[i]
        if i == f_dof:
            fork_w += (mj.qfrc_applied[i] + damp) * vi
            fork_stop += c
        else:
            limit += c
            if g == GROUP_RIDER or g == GROUP_RIDER_SPLIT:
                rdamp += (damp + mj.qfrc_applied[i]) * vi     # (+ the split joints' explicit half)
            elif g == GROUP_BEARING:
                bearing += damp * vi
        a = en.qfrc_actuator[i] * vi
        if (i == rear and en.qfrc_actuator[i] < 0.0) or i == front:
            brake += a
        else:
            rider += a
    # The applied wrenches, body by body: tyres on the wheels, the rider's pairs, the drag at the trunk.
    xfrc, ty = mj.xfrc_applied, st.tyres
    tyre = 0.0
    tdamp = 0.0
    rolling = 0.0
    for w in range(2):
        b = idx[I.body_front_wheel] if w == 0 else idx[I.body_rear_wheel]
        p, vx, vy, vz, wx, wy, wz = _body_power(mj, en, b, xfrc)
        o = ty.out[w]
        a = ty.axle[w]
        roll = o[tr.OUT.rolling_moment_nm] * (a[0] * wx + a[1] * wy + a[2] * wz)
        rolling += roll
        tyre += p - roll
        tdamp += o[tr.OUT.damping_n] * (o[tr.OUT.normal_x] * vx + o[tr.OUT.normal_z] * vz)
    pairs = 0.0
    for b in (idx[I.body_frame], idx[I.body_rider_hips], idx[I.body_steer]):
        pairs += _body_power(mj, en, b, xfrc)[0]
    p, vx, vy, vz, wx, wy, wz = _body_power(mj, en, idx[I.body_rider_torso], xfrc)
    aero = en.aux[0] * vx + en.aux[1] * vy
    pairs += p - aero
    row = rows[r]
    row[K.kinetic_change_j] = kin
    row[K.integrator_j] = integ
    row[K.rider_j] = (rider + pairs) * dt
    row[K.brake_j] = brake * dt
    row[K.aero_j] = aero * dt
    row[K.tyre_j] = tyre * dt
    row[K.tyre_damping_j] = tdamp * dt
    row[K.rolling_j] = rolling * dt
    row[K.fork_j] = fork_w * dt
    row[K.fork_stop_j] = fork_stop * dt
    row[K.rider_damping_j] = rdamp * dt
    row[K.bearing_j] = bearing * dt
    row[K.spring_j] = spring * dt
    row[K.bias_j] = bias * dt
    row[K.limit_j] = limit * dt
    row[K.applied_j] = xfrc_all * dt
    row[K.split_residual_j] = (xfrc_all - tyre - rolling - pairs - aero) * dt


@njit(inline="always")
def _energy_snapshot(st, n):
    """Step n's start: its state energies into row n, and what step n's works need a step later."""
    mj, en, rows = st.mj, st.energy, st.log.rows
    v = mj.qvel
    for i in range(v.shape[0]):
        en.v_prev[i] = v[i]
        en.spring_prev[i] = en.qfrc_spring[i]
        en.damper_prev[i] = en.qfrc_damper[i]
        en.bias_prev[i] = en.qfrc_bias[i]
        en.passive_prev[i] = en.qfrc_passive[i]
        en.d_old[i] = mj.dof_damping[i]
    for k in range(en.M.shape[0]):
        en.M_prev[k] = en.M[k]
    pe = 0.0
    for b in range(en.body_mass.shape[0]):
        pe += en.body_mass[b] * G_M_S2 * mj.xipos[b, 2]
    rows[n, K.kinetic_j] = en.energy[1]
    rows[n, K.potential_j] = pe
    rows[n, K.elastic_j] = en.energy[0] - pe       # MuJoCo's potential is gravity + the springs'


@njit(inline="always")
def _split_damping(st):
    """The explicit half of the trapezoidally integrated joints' damping, -c/2 v_n (dof_damping holds
    the other half, c/2, which implicitfast applies at v_{n+1}): the step's force is then
    -c (v_n + v_{n+1}) / 2, the damper at the step's mean rate."""
    g, qfrc, D, v = st.energy.dof_group, st.mj.qfrc_applied, st.mj.dof_damping, st.mj.qvel
    for i in range(g.shape[0]):
        if g[i] == GROUP_RIDER_SPLIT:
            qfrc[i] = -D[i] * v[i]


@njit
def pre_step(n, st):
    """Step n between mj_step1 and mj_step2: tyres, control, forces, the fork (compiled mode),
    telemetry row n (and row n-1's accelerations), the pose after step n-1. Returns a status."""
    mj, idx, log = st.mj, st.idx, st.log
    qpos, qvel, rows = mj.qpos, mj.qvel, log.rows
    w = mj.warning
    if w[WARN_BADQPOS] + w[WARN_BADQVEL] + w[WARN_BADQACC] > 0:
        return MUJOCO_BAD
    # The course ends where the front tyre would leave the generated profile.
    if mj.xpos[idx[I.body_front_wheel], 0] >= st.consts[CONST.course_end_x_m]:
        return END_OF_COURSE
    # Energy: step n-1's works (before step n's forces replace its), then step n's start.
    if n > 0:
        _energy_step(st, n - 1)
    _energy_snapshot(st, n)
    _tyres(st, n)
    yaw, lean, speed, steer, lean_rate, vx, vy = _sense(st)
    ctl.rider_control(st.consts[CONST.dt_s], st.rider)
    _rider_forces(st, vx, vy)
    _split_damping(st)
    out, S = st.rider.out, st.rider.state
    rows[n, K.x_m] = qpos[idx[I.q_root_x]]
    rows[n, K.y_m] = _q(qpos, idx[I.q_root_y])
    rows[n, K.z_m] = qpos[idx[I.q_root_z]]
    rows[n, K.yaw_rad] = yaw
    rows[n, K.lean_rad] = lean
    rows[n, K.pitch_rad] = qpos[idx[I.q_root_pitch]]
    rows[n, K.speed_m_s] = speed
    rows[n, K.steer_rad] = steer
    rows[n, K.lean_rate_rad_s] = lean_rate
    fh = idx[I.sensor_front_hub_vel]
    rows[n, K.front_hub_vx_m_s] = mj.sensordata[fh]
    rows[n, K.front_hub_vz_m_s] = mj.sensordata[fh + 2]
    rows[n, K.crank_rad] = S[ctl.STATE.crank_rad]
    rows[n, K.pedal_force_n] = out[ctl.OUT.pedal_force_n]
    rows[n, K.bar_pull_n] = out[ctl.OUT.bar_force_n]
    rows[n, K.power_w] = out[ctl.OUT.power_w]
    rows[n, K.steer_torque_nm] = out[ctl.OUT.steer_torque_nm] if idx[I.actuator_steer] >= 0 else 0.0
    rows[n, K.drive_torque_nm] = out[ctl.OUT.rear_torque_nm]
    rows[n, K.brake_torque_nm] = out[ctl.OUT.front_torque_nm]
    rows[n, K.lean_target_rad] = out[ctl.OUT.lean_target_rad]
    rows[n, K.hip_vertical_m] = qpos[idx[I.q_rider_vertical]]
    rows[n, K.hip_fore_aft_m] = qpos[idx[I.q_rider_fore_aft]]
    rows[n, K.torso_pitch_rad] = qpos[idx[I.q_rider_pitch]]
    rows[n, K.technique_torque_nm] = out[ctl.OUT.technique_torque_nm]
    rows[n, K.rider_bike_pitch_rad] = qpos[idx[I.q_rider_bike_pitch]]
    rows[n, K.rider_roll_rad] = _q(qpos, idx[I.q_rider_roll])
    rows[n, K.drop_phase] = out[ctl.OUT.drop_phase]
    if n > 0:
        _accel_row(mj, idx, rows, n - 1)
        every = log.pose_every
        if every > 0 and (n - 1) % every == 0 and not _capture_pose(log, mj, n - 1):
            return POSES_FULL
    # --- divergence checks -------------------------------------------------------------
    x = qpos[idx[I.q_fork]]
    if not (math.isfinite(x) and math.isfinite(speed) and math.isfinite(lean) and math.isfinite(qpos[idx[I.q_root_z]])):
        return NONFINITE
    if abs(lean) > 1.0472:
        return FALLEN
    if abs(qpos[idx[I.q_root_pitch]]) > 1.0472:
        return FLIPPED
    if x < -0.01 or x > st.consts[CONST.travel_m] + 0.01:
        return FORK_RANGE
    r_half = 0.5 * st.tyres.params[tr.P_R]
    if st.tyres.out[0, tr.OUT.deflection_m] > r_half or st.tyres.out[1, tr.OUT.deflection_m] > r_half:
        return TIRE_DEPTH
    # --- the fork, compiled mode (its Python mode runs after this call, in the same order) ---
    if st.fork.params[fc.PARAM.fast] != 0.0:
        s = fc.fork_step(st.fork, n, qpos, qvel, mj.dof_damping, mj.qfrc_applied, mj.qfrc_constraint,
                         mj.xfrc_applied, mj.xmat, log.fork_rows)
        if s != fc.OK:
            return FORK_STATUS + s
    return OK


@njit
def finish(n, st):
    """After the last step n's mj_step2 and a mj_step1 of the state it reached (positions and
    velocities there, no integration): row n's accelerations, its energy works and the pose after
    step n (the fork's last advance is ForkCoupling.finish_step, in either mode). Returns a status."""
    mj, log = st.mj, st.log
    _accel_row(mj, st.idx, log.rows, n)
    _energy_step(st, n)
    if log.pose_every > 0 and n % log.pose_every == 0 and not _capture_pose(log, mj, n):
        return POSES_FULL
    return OK
