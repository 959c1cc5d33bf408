"""Lean and steer eigenvalues of a MuJoCo bicycle, linearized about upright straight running.

Works for any MJCF bicycle with named joints (`BikeJoints`): the rear frame on
a free joint or on a chain of six (x, y, z slides, yaw, roll, pitch hinges), a
steer hinge and two wheel hinges. The tyres are either MuJoCo contacts on a
flat floor or a force model (`ForceGround`, e.g. the ride's tyre model) that
writes `xfrc_applied` each step. Every other joint (fork slide, rider) is held
rigid at its nominal value, because the Whipple model has a rigid rider and
frame; a symmetric joint such as the fork slide does not couple into the
lateral modes at linear order anyway, only its nominal value (sag) matters.

The linearization:

1. Nominal state: upright, steer 0, forward speed v along world +x, each wheel
   spinning at v / (its hub height), settled for `settle_s` so the tyres carry
   the static load, then the lateral coordinates re-zeroed.
2. Jacobian: the continuous-time one of MuJoCo's forward dynamics (central
   differences of `qacc` in tangent-space positions and in velocities, Newton
   solver at tight tolerance), or the discrete one of a whole step
   (`mujoco.mjd_transitionFD`, or our own central differences of mj_step1 +
   tyre forces + mj_step2 with the tyre state; eigenvalues mapped by
   log(z)/dt, which carries the integrator's O(dt) error).
3. Lateral block: by the bicycle's mirror symmetry the Jacobian splits into a
   symmetric (pitch, bounce, speed) and a lateral (lean, yaw, steer, side slip)
   block. The lateral block, with lateral position y and heading psi removed
   (ignorable once the side velocity is taken relative to the heading,
   vy - v psi), holds the four Whipple roots plus one fast side-slip root per
   wheel contact (beyond `fast_cutoff_1_s`), or the tyre model's own roots.

docs/validation.md has the method's measurements.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Callable, Protocol, runtime_checkable

import mujoco
import numpy as np
from scipy.optimize import brentq

from forksim.validation.whipple import WhippleParams
from forksim.errors import ParameterError, SimulationDiverged


#: Armature (kg or kg m^2) that freezes a held joint; 1e8 keeps its motion below 1e-8 of the
#: others' while M stays well conditioned in double precision.
HOLD_ARMATURE = 1e8


#: Settling damping rate (1/s): the frame's height and pitch get damping 20 M_ii while the
#: bike settles onto its tyres (lightly damped force tyres would ring for seconds; the ride's
#: tyre, ~50 rad/s on its tyres, gets a damping ratio ~0.2), none after. Falling freely it
#: sinks at g / 20 = 0.5 m/s, so a 30 mm sag is reached in well under the 1 s of settling.
SETTLE_DAMPING_1_S = 20.0
REST_SETTLE_S = 1.0


@runtime_checkable
class ForceGround(Protocol):
    """Tyre forces computed outside MuJoCo (a tyre model), with a state of their own.

    For bicycles whose tyres are not MuJoCo contacts. The linearizer then steps
    mj_step1, `apply`, mj_step2 (as the ride does) and differentiates that whole
    step, the tyre state included.
    """

    #: Length of the tyre state (e.g. lagged slip forces).
    state_size: int
    #: Indices of state entries that flip sign under the mirror y -> -y (lateral forces).
    lateral_state: tuple[int, ...]
    #: Height of the flat ground, m.
    floor_z_m: float

    def initial_state(self) -> np.ndarray:
        """The state of tyres at rest."""

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray, dt_s: float) -> None:
        """After mj_step1: write the tyre forces into data.xfrc_applied, advance `state` in place."""


@dataclasses.dataclass
class Nominal:
    """A settled running state: MuJoCo's data and the tyre model's state (empty for contacts)."""

    data: mujoco.MjData
    ground_state: np.ndarray


#: The six joints a rear frame without a free joint floats on: world x, y, z slides, then yaw,
#: roll and pitch hinges, named ROOT_CHAIN_PREFIX + axis.
ROOT_CHAIN_PREFIX = "root_"
ROOT_CHAIN_AXES = ("x", "y", "z", "yaw", "roll", "pitch")


def root_chain_names(prefix: str = ROOT_CHAIN_PREFIX) -> tuple[str, ...]:
    """The root chain's joint names (BikeJoints.detect's)."""
    return tuple(prefix + k for k in ROOT_CHAIN_AXES)


@dataclasses.dataclass(frozen=True)
class BikeJoints:
    """Joint names of a bicycle model (MJCF).

    The rear frame floats either on one free joint (`root`) or on a chain of six
    (`root_chain`: world-x, world-y, world-z slides, then yaw, roll, pitch hinges,
    in the kinematic order of the model).
    """

    root: str = "root"              # free joint of the rear frame (unused with root_chain)
    steer: str = "steer"            # hinge of the front frame
    rear_wheel: str = "rear_wheel"  # hinge
    front_wheel: str = "front_wheel"  # hinge
    root_chain: tuple[str, str, str, str, str, str] | None = None   # (x, y, z, yaw, roll, pitch)

    @staticmethod
    def detect(model: mujoco.MjModel, root: str = "root", prefix: str = ROOT_CHAIN_PREFIX,
               **names: str) -> "BikeJoints":
        """A free joint named `root` if there is one, else the chain prefix+{x,y,z,yaw,roll,pitch}."""
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, root) >= 0:
            return BikeJoints(root=root, **names)
        chain = root_chain_names(prefix)
        if all(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0 for n in chain):
            return BikeJoints(root=root, root_chain=chain, **names)
        raise ParameterError(f"model has neither a free joint '{root}' nor the joints {', '.join(chain)}")


@dataclasses.dataclass(frozen=True)
class LinearizationOptions:
    """How to linearize: Jacobian route, finite-difference step, settling, root split."""

    method: str = "continuous"      # "continuous" (qacc Jacobian) or "discrete" (mjd_transitionFD)
    eps: float = 1e-6               # finite-difference step in state (rad, m, rad/s, m/s)
    settle_s: float = 0.05          # let the contacts take the static load before linearizing
    fast_cutoff_1_s: float = 200.0  # |lambda| above this is a contact (side-slip) root, not a Whipple one
    # None: the contacts as the model simulates them. A time constant (s): for the
    # "continuous" method only, every contact's solref time constant is set to it for the
    # linearization (MuJoCo's 2 dt floor lifted), the knife-edge, no-slip limit.
    stiff_contact_timeconst_s: float | None = None

    def __post_init__(self) -> None:
        if self.method not in ("continuous", "discrete"):
            raise ParameterError(f"method must be 'continuous' or 'discrete', got {self.method!r}")
        for name in ("eps", "fast_cutoff_1_s"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)}")
        tau = self.stiff_contact_timeconst_s
        if tau is not None and not (tau > 0.0 and self.method == "continuous"):
            raise ParameterError(
                f"stiff_contact_timeconst_s must be > 0 and needs method 'continuous', got {tau}")
        if not self.settle_s >= 0.0:
            raise ParameterError(f"settle_s must be >= 0, got {self.settle_s}")


@dataclasses.dataclass(frozen=True)
class LateralModes:
    """The lateral eigenvalues of one speed."""

    speed_m_s: float
    slow: np.ndarray        # the Whipple-like roots (|lambda| < cutoff), sorted by real part, 1/s
    fast: np.ndarray        # the contact (side-slip) roots beyond the cutoff, 1/s
    ignorable_coupling: float  # max |column| of y and heading in the lateral block (should be ~0)

    @property
    def max_real_1_s(self) -> float:
        """Largest real part over all lateral roots: < 0 means self-stable at this speed."""
        roots = np.concatenate([self.slow, self.fast])
        return float(np.max(roots.real)) if roots.size else math.nan


class BicycleLinearizer:
    """Linearizes one MuJoCo bicycle about upright straight-ahead running at any speed."""

    def __init__(self, model: mujoco.MjModel, joints: BikeJoints = BikeJoints(),
                 options: LinearizationOptions = LinearizationOptions(), *,
                 hold: dict[str, float] | None = None, ground: ForceGround | None = None,
                 free: tuple[str, ...] = ()):
        """`hold` overrides the nominal value (qpos) of held joints, e.g. {"fork": sag_m}.

        `free` names joints (a compliant rider's) that keep their own dynamics
        (springs, damping) instead of being held; lateral ones start at 0."""
        self.joints, self.options, self.ground = joints, options, ground
        if ground is not None and options.method != "discrete":
            raise ParameterError("a tyre force model (ground) needs method 'discrete', got "
                                 f"{options.method!r}")
        self.model = model
        m = self.model
        self._jid = {}

        def find(role: str, name: str, kind) -> int:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ParameterError(f"model has no joint '{name}' (the {role} joint)")
            if int(m.jnt_type[jid]) != int(kind):
                raise ParameterError(f"joint '{name}' ({role}) must be a {kind.name[6:].lower()} joint")
            return jid

        J = mujoco.mjtJoint
        for role in ("steer", "rear_wheel", "front_wheel"):
            self._jid[role] = find(role, getattr(joints, role), J.mjJNT_HINGE)
        if joints.root_chain is None:
            self._jid["root"] = find("root", joints.root, J.mjJNT_FREE)
            r = int(m.jnt_dofadr[self._jid["root"]])
            # free joint tangent: world x, y, z, then rotations about the body's own x, y, z
            self._dof = {"x": r, "y": r + 1, "z": r + 2, "roll": r + 3, "pitch": r + 4, "yaw": r + 5}
            self._root_joints = [self._jid["root"]]
        else:
            kinds = (J.mjJNT_SLIDE,) * 3 + (J.mjJNT_HINGE,) * 3
            ids = [find(f"root_chain[{k}]", n, kind)
                   for k, n, kind in zip(("x", "y", "z", "yaw", "roll", "pitch"), joints.root_chain, kinds)]
            self._dof = {k: int(m.jnt_dofadr[j])
                         for k, j in zip(("x", "y", "z", "yaw", "roll", "pitch"), ids)}
            self._root_joints = ids
            self._jid["root"] = ids[0]
        self._qpos_z = int(m.jnt_qposadr[self._jid["root"]] + 2 if joints.root_chain is None
                           else m.jnt_qposadr[self._root_joints[2]])    # frame height
        self._frame_body = int(m.jnt_bodyid[self._jid["root"]] if joints.root_chain is None
                               else m.jnt_bodyid[self._root_joints[-1]])
        self._wheel_bodies = [int(m.jnt_bodyid[self._jid[r]]) for r in ("rear_wheel", "front_wheel")]
        self._free = []
        for name in free:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ParameterError(f"free: model has no joint '{name}'")
            if int(m.jnt_type[jid]) not in (int(J.mjJNT_HINGE), int(J.mjJNT_SLIDE)):
                raise ParameterError(f"free: joint '{name}' must be a hinge or slide")
            self._free.append(jid)
        own = set(self._jid.values()) | set(self._root_joints)
        if own & set(self._free):
            raise ParameterError("free: the bicycle's own joints are always free")
        own |= set(self._free)
        self._held = [j for j in range(m.njnt) if j not in own]
        for j in self._held:
            if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ParameterError(
                    f"joint '{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)}': only hinge/slide "
                    "joints can be held rigid besides the bicycle's own")
        hold = dict(hold or {})
        self._hold_qpos = {}
        for j in self._held:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            self._hold_qpos[j] = float(hold.pop(name, m.qpos0[m.jnt_qposadr[j]]))
        if hold:    # a name the model lacks: with the names it has (the CLI makes it usage of --hold)
            holdable = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self._held)
            listed = ", ".join(holdable) or "none (it has only the bicycle's own joints)"
            raise ParameterError(f"no holdable joint named {', '.join(sorted(hold))}; this model's holdable "
                                 f"joints: {listed}", choices=holdable)
        # A rigid rider and frame: every other joint made immovable by a huge armature. As
        # the armature A -> inf the other coordinates see the Schur complement
        # M11 - M12 (M22 + A)^-1 M21 -> M11, the rigidly joined bodies' mass matrix, and the
        # held coordinate's own acceleration F / A -> 0. Smooth, unlike a zero-width limit
        # (a constraint that switches on and off under the finite differences).
        for j in self._held:
            dof = int(m.jnt_dofadr[j])
            m.dof_armature[dof] = HOLD_ARMATURE
            m.jnt_stiffness[j] = 0.0
            m.dof_damping[dof] = 0.0
            m.jnt_limited[j] = 0
        # Solver to convergence: at any tolerance > 0 a warm-started solve of a state nudged by a
        # finite-difference step (1e-6) can stop after zero iterations and return the nominal
        # qacc, silently zeroing that column of the Jacobian (measured: a damped rider joint's
        # damping vanished at tolerance 1e-12). Newton stops anyway once it cannot improve.
        m.opt.tolerance = 0.0
        m.opt.ls_tolerance = min(m.opt.ls_tolerance, 1e-6)
        m.opt.iterations = max(m.opt.iterations, 100)
        probe = mujoco.MjData(m)
        mujoco.mj_kinematics(m, probe)
        self._free_lateral = [j for j in self._free if self._is_lateral(j, probe)]
        self._rest = self._rest_state()

    # ------------------------------------------------------------------ nominal state
    def _zero_lateral(self, d: mujoco.MjData) -> None:
        """Upright, straight ahead: keep only the frame's pitch; y, steer and lateral rates 0."""
        m = self.model
        if self.joints.root_chain is None:
            q0 = int(m.jnt_qposadr[self._jid["root"]])
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, d.qpos[q0 + 3:q0 + 7])
            mat = mat.reshape(3, 3)
            pitch = math.atan2(mat[0, 2], mat[0, 0])
            d.qpos[q0 + 1] = 0.0
            d.qpos[q0 + 3:q0 + 7] = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
        else:
            for j in self._root_joints[1:2] + self._root_joints[3:5]:   # y, yaw, roll
                d.qpos[m.jnt_qposadr[j]] = 0.0
        for k in ("y", "roll", "yaw"):
            d.qvel[self._dof[k]] = 0.0
        s = self._jid["steer"]
        d.qpos[m.jnt_qposadr[s]] = 0.0
        d.qvel[m.jnt_dofadr[s]] = 0.0
        for j, q in self._hold_qpos.items():
            d.qpos[m.jnt_qposadr[j]] = q
            d.qvel[m.jnt_dofadr[j]] = 0.0
        for j in self._free_lateral:
            d.qpos[m.jnt_qposadr[j]] = 0.0
            d.qvel[m.jnt_dofadr[j]] = 0.0

    def _is_lateral(self, j: int, d: mujoco.MjData) -> bool:
        """A hinge with its axis in the x-z plane or a slide along y flips sign under the mirror."""
        kind, ay = int(self.model.jnt_type[j]), abs(d.xaxis[j][1])
        return (kind == int(mujoco.mjtJoint.mjJNT_HINGE) and ay < 0.5) or (
            kind == int(mujoco.mjtJoint.mjJNT_SLIDE) and ay > 0.5)

    def step(self, nom: Nominal) -> None:
        """One physics step: MuJoCo contacts, or mj_step1 + the tyre model + mj_step2."""
        m, d = self.model, nom.data
        if self.ground is None:
            mujoco.mj_step(m, d)
            return
        mujoco.mj_step1(m, d)
        self.ground.apply(m, d, nom.ground_state, m.opt.timestep)
        mujoco.mj_step2(m, d)

    def _settle(self, nom: Nominal, duration_s: float) -> None:
        """Step for duration_s, symmetric state kept exactly, frame height and pitch damped."""
        m = self.model
        dofs = [self._dof["z"], self._dof["pitch"]]
        saved = m.dof_damping[dofs].copy()
        m.dof_damping[dofs] = SETTLE_DAMPING_1_S * m.dof_M0[dofs]   # M's diagonal at qpos0
        try:
            for _ in range(int(round(duration_s / m.opt.timestep))):
                self.step(nom)
                self._zero_lateral(nom.data)
        finally:
            m.dof_damping[dofs] = saved
        if not np.all(np.isfinite(nom.data.qpos)):
            raise SimulationDiverged(nom.data.time, "bicycle diverged while settling on its wheels")

    def _new(self) -> Nominal:
        g = np.zeros(0) if self.ground is None else np.array(self.ground.initial_state(), dtype=float)
        return Nominal(data=mujoco.MjData(self.model), ground_state=g)

    def _rest_state(self) -> mujoco.MjData:
        """Standing still, upright, tyres at their static load."""
        m = self.model
        nom = self._new()
        d = nom.data
        if m.nkey > 0:
            mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qvel[:] = 0.0
        self._zero_lateral(d)
        # exact symmetry: it drops onto its wheels and does not fall over
        self._settle(nom, REST_SETTLE_S)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        if self.ground is None and d.ncon < 2:
            raise ParameterError(f"bicycle at rest has {d.ncon} contacts, expected one per wheel")
        return d

    def wheel_radii_m(self) -> tuple[float, float]:
        """Hub heights above the floor at rest: the rolling radii of rear and front wheel."""
        return tuple(float(self._rest.xpos[b][2] - self._floor_z()) for b in self._wheel_bodies)

    def _floor_z(self) -> float:
        if self.ground is not None:
            return float(self.ground.floor_z_m)
        d = self._rest
        zs = [d.contact[i].pos[2] for i in range(d.ncon)]
        return float(np.mean(zs)) if zs else 0.0

    def nominal(self, speed_m_s: float) -> Nominal:
        """Upright straight running at `speed_m_s`, settled, lateral state exactly zero."""
        if not (math.isfinite(speed_m_s) and speed_m_s >= 0.0):
            raise ParameterError(f"speed_m_s must be finite and >= 0, got {speed_m_s}")
        m = self.model
        nom = self._new()
        d = nom.data
        d.qpos[:] = self._rest.qpos

        def set_speed():
            d.qvel[:] = 0.0
            d.qvel[self._dof["x"]] = speed_m_s
            for role, r in zip(("rear_wheel", "front_wheel"), self.wheel_radii_m()):
                jid = self._jid[role]
                # rolling forward along +x is a spin about world +y (left)
                d.qvel[m.jnt_dofadr[jid]] = math.copysign(speed_m_s / r, self._rest.xaxis[jid][1])

        set_speed()
        self._settle(nom, self.options.settle_s)
        if self.ground is not None:
            # tyres lose speed to rolling resistance while their forces settle: restore it
            keep = d.qpos.copy()
            set_speed()
            d.qpos[:] = keep
        d.time = 0.0
        mujoco.mj_forward(m, d)
        return nom

    # ------------------------------------------------------------------ Jacobians
    def lateral_dofs(self, d: mujoco.MjData) -> list[int]:
        """DOFs that change sign under the mirror y -> -y, side slide and heading first.

        Side, roll, yaw of the frame; any other free (not held) hinge whose axis
        lies in the x-z plane and any slide along y.
        """
        m = self.model
        dofs = [self._dof["y"], self._dof["yaw"], self._dof["roll"]]
        for j in range(m.njnt):
            if j in self._root_joints or j in self._hold_qpos:   # held joints are frozen, no state
                continue
            if self._is_lateral(j, d):
                dofs.append(int(m.jnt_dofadr[j]))
        return dofs

    def _continuous_jacobian(self, d: mujoco.MjData) -> np.ndarray:
        """A of x' = A x, x = (tangent dq, dv), from central differences of mj_forward's qacc."""
        m, nv, eps = self.model, self.model.nv, self.options.eps
        q0, v0 = d.qpos.copy(), d.qvel.copy()
        warm = d.qacc.copy()
        dd = mujoco.MjData(m)

        def qacc(q, v):
            dd.qpos[:], dd.qvel[:] = q, v
            dd.qacc_warmstart[:] = warm
            mujoco.mj_forward(m, dd)
            return dd.qacc.copy()

        flags = m.opt.disableflags
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)   # each solve from scratch
        try:
            return self._fd_qacc(m, nv, eps, q0, v0, qacc)
        finally:
            m.opt.disableflags = flags

    @staticmethod
    def _fd_qacc(m, nv: int, eps: float, q0: np.ndarray, v0: np.ndarray, qacc) -> np.ndarray:
        """Central differences of qacc(q, v) in tangent positions and velocities: [[0, I], [Jq, Jv]]."""
        jq, jv = np.zeros((nv, nv)), np.zeros((nv, nv))
        for i in range(nv):
            dq = np.zeros(nv)
            dq[i] = 1.0
            qp, qm = q0.copy(), q0.copy()
            mujoco.mj_integratePos(m, qp, dq, eps)
            mujoco.mj_integratePos(m, qm, dq, -eps)
            jq[:, i] = (qacc(qp, v0) - qacc(qm, v0)) / (2 * eps)
            vp, vm = v0.copy(), v0.copy()
            vp[i] += eps
            vm[i] -= eps
            jv[:, i] = (qacc(q0, vp) - qacc(q0, vm)) / (2 * eps)
        a = np.zeros((2 * nv, 2 * nv))
        a[:nv, nv:] = np.eye(nv)     # frame's nominal angular velocity is zero: dq' = dv
        a[nv:, :nv], a[nv:, nv:] = jq, jv
        return a

    def _ground_jacobian(self, nom: Nominal) -> np.ndarray:
        """Central differences of one whole step (mj_step1, tyre model, mj_step2).

        State x = (tangent dq, dv, tyre state); returns the discrete transition matrix.
        """
        m, nv, eps = self.model, self.model.nv, self.options.eps
        ns = nom.ground_state.size
        n = 2 * nv + ns
        q0, v0, g0 = nom.data.qpos.copy(), nom.data.qvel.copy(), nom.ground_state.copy()
        base = nom.data

        def f(x: np.ndarray) -> np.ndarray:
            d = copy.copy(base)
            mujoco.mj_integratePos(m, d.qpos, x[:nv], 1.0)
            d.qvel[:] = v0 + x[nv:2 * nv]
            d.xfrc_applied[:] = 0.0
            trial = Nominal(data=d, ground_state=g0 + x[2 * nv:])
            self.step(trial)
            out = np.empty(n)
            mujoco.mj_differentiatePos(m, out[:nv], 1.0, q0, d.qpos)
            out[nv:2 * nv] = d.qvel
            out[2 * nv:] = trial.ground_state
            return out

        a = np.zeros((n, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = eps
            a[:, i] = (f(e) - f(-e)) / (2 * eps)
        return a

    def _discrete_jacobian(self, d: mujoco.MjData) -> np.ndarray:
        m, nv = self.model, self.model.nv
        integ = m.opt.integrator
        if integ == mujoco.mjtIntegrator.mjINT_RK4:   # mjd_transitionFD does not support RK4
            m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        try:
            a = np.zeros((2 * nv + m.na, 2 * nv + m.na))
            mujoco.mjd_transitionFD(m, d, self.options.eps, True, a, None, None, None)
        finally:
            m.opt.integrator = integ
        return a[:2 * nv, :2 * nv]

    def _stiff_contacts(self, tau: float) -> dict:
        """Set every contact time constant to tau (lifting MuJoCo's 2 dt floor); return the originals."""
        m = self.model
        saved = {"geom": m.geom_solref.copy(), "pair": m.pair_solref.copy(), "dt": m.opt.timestep,
                 "flags": m.opt.disableflags}
        for arr in (m.geom_solref, m.pair_solref):
            pos = arr[:, 0] > 0.0
            arr[pos, 0] = tau
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_REFSAFE
        m.opt.timestep = tau / 4.0
        return saved

    def _restore(self, saved: dict) -> None:
        m = self.model
        m.geom_solref[:], m.pair_solref[:] = saved["geom"], saved["pair"]
        m.opt.timestep, m.opt.disableflags = saved["dt"], saved["flags"]

    def lateral_modes(self, speed_m_s: float) -> LateralModes:
        """Eigenvalues of the lateral block at `speed_m_s` (continuous time, 1/s)."""
        nom = self.nominal(speed_m_s)
        d = nom.data
        tau = self.options.stiff_contact_timeconst_s
        if tau is None:
            return self._modes(nom)
        saved = self._stiff_contacts(tau)
        try:
            # Lift the tyres out of the soft contacts' static penetration (the stiff ones would
            # launch the bike), then let it settle onto the stiff ones: 200 time constants.
            pen = max((-d.contact[i].dist for i in range(d.ncon)), default=0.0)
            d.qpos[self._qpos_z] += max(pen, 0.0)
            for _ in range(800):
                mujoco.mj_step(self.model, d)
                self._zero_lateral(d)
            mujoco.mj_forward(self.model, d)
            return self._modes(nom)
        finally:
            self._restore(saved)

    def _modes(self, nom: Nominal) -> LateralModes:
        d = nom.data
        speed_m_s = float(d.qvel[self._dof["x"]])
        nv = self.model.nv
        discrete = self.options.method == "discrete"
        if self.ground is not None:
            a = self._ground_jacobian(nom)
            extra = [2 * nv + i for i in self.ground.lateral_state]
        else:
            a = self._discrete_jacobian(d) if discrete else self._continuous_jacobian(d)
            extra = []
        lat = self.lateral_dofs(d)
        idx = lat + [nv + i for i in lat] + extra
        al = a[np.ix_(idx, idx)]
        n = len(lat)
        # x_lat = P x_new: side velocity measured from the heading, vy = s + v psi.
        iy, ipsi, iroll, ivy = 0, 1, 2, n + 0     # lateral_dofs puts y, heading, roll first
        p = np.eye(2 * n + len(extra))
        p[ivy, ipsi] = speed_m_s
        if self.joints.root_chain is None:
            # the free joint turns about the frame's own axes: a world-vertical heading change
            # is a turn about its z and, if the frame is pitched, a little about its x
            zloc = d.xmat[self._frame_body].reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])
            p[ipsi, ipsi], p[iroll, ipsi] = zloc[2], zloc[0]
        anew = np.linalg.solve(p, al @ p)
        keep = [i for i in range(2 * n + len(extra)) if i not in (iy, ipsi)]
        coupling = float(np.max(np.abs(anew[np.ix_(keep, [iy, ipsi])])))
        if discrete:
            coupling /= self.model.opt.timestep
        ared = anew[np.ix_(keep, keep)]
        ev = np.linalg.eigvals(ared).astype(complex)
        if discrete:
            ev = np.log(ev) / self.model.opt.timestep
        slow = ev[np.abs(ev) < self.options.fast_cutoff_1_s]
        fast = ev[np.abs(ev) >= self.options.fast_cutoff_1_s]
        slow = slow[np.lexsort((slow.imag, slow.real))]
        return LateralModes(speed_m_s=float(speed_m_s), slow=slow, fast=np.sort_complex(fast),
                            ignorable_coupling=coupling)


def stable_range(growth: Callable[[float], float], speeds_m_s: np.ndarray,
                 xtol: float = 1e-4) -> tuple[float, float] | None:
    """(lower, upper) speeds between which growth(v) < 0, refined by Brent's method.

    `growth` is the largest real part at a speed. Returns None when no grid speed
    is stable; the upper bound is inf when stability lasts to the grid's end.
    """
    speeds = np.asarray(speeds_m_s, dtype=float)
    g = np.array([growth(v) for v in speeds])
    stable = g < 0.0
    if not stable.any():
        return None
    i0 = int(np.argmax(stable))
    lo = float(speeds[0]) if i0 == 0 else brentq(growth, speeds[i0 - 1], speeds[i0], xtol=xtol)
    rest = np.nonzero(~stable[i0:])[0]
    if rest.size == 0:
        return lo, math.inf
    i1 = i0 + int(rest[0])
    return lo, brentq(growth, speeds[i1 - 1], speeds[i1], xtol=xtol)


# ---------------------------------------------------------------------- nonlinear check
@dataclasses.dataclass(frozen=True)
class PushResult:
    speed_m_s: float
    impulse_n_s: float
    time_s: np.ndarray
    lean_rad: np.ndarray      # positive to the right (the paper's phi)
    steer_rad: np.ndarray
    fell: bool                # |lean| passed fall_lean_rad
    recovered: bool           # did not fall and ends upright (|lean| < upright_rad over the last second)


def frame_lean_rad(model: mujoco.MjModel, d: mujoco.MjData, body: int) -> float:
    """Lean of a body, positive to the right: minus its roll about the heading."""
    mat = d.xmat[body].reshape(3, 3)
    # z axis of the frame in the world; lean is its tilt toward -y (right), about the heading.
    zx, zy, zz = mat[0, 2], mat[1, 2], mat[2, 2]
    heading = math.atan2(mat[1, 0], mat[0, 0])
    lateral = -math.sin(heading) * zx + math.cos(heading) * zy   # toward the bike's left
    return -math.atan2(lateral, zz)


def push_test(linearizer: BicycleLinearizer, speed_m_s: float, *, impulse_n_s: float = 10.0,
              push_s: float = 0.1, duration_s: float = 10.0, fall_lean_rad: float = 1.0,
              upright_rad: float = 0.01) -> PushResult:
    """Run the uncontrolled bicycle at `speed_m_s` and push its rear frame to the left.

    The push is a horizontal force impulse_n_s / push_s along world +y (left in
    MuJoCo) for push_s at the rear frame's centre of mass; then nothing acts but
    gravity and the ground. Integrated with the model's own integrator and step.
    """
    if not duration_s > push_s > 0.0:
        raise ParameterError(f"need duration_s > push_s > 0, got {duration_s}, {push_s}")
    m = linearizer.model
    nom = linearizer.nominal(speed_m_s)
    d = nom.data
    frame = linearizer._frame_body
    steer = linearizer._jid["steer"]
    n = int(round(duration_s / m.opt.timestep))
    t, lean, steer_a = np.empty(n), np.empty(n), np.empty(n)
    force = impulse_n_s / push_s
    fell = False
    k = 0
    for k in range(n):
        d.xfrc_applied[frame, :] = 0.0
        if d.time < push_s:
            d.xfrc_applied[frame, 1] = force
        linearizer.step(nom)
        t[k], lean[k] = d.time, frame_lean_rad(m, d, frame)
        steer_a[k] = d.qpos[m.jnt_qposadr[steer]]
        if not np.isfinite(lean[k]):
            raise SimulationDiverged(d.time, f"non-finite lean in the push test at {speed_m_s} m/s")
        if abs(lean[k]) > fall_lean_rad:
            fell = True
            break
    t, lean, steer_a = t[:k + 1], lean[:k + 1], steer_a[:k + 1]
    last = t > t[-1] - 1.0
    recovered = (not fell) and bool(np.max(np.abs(lean[last])) < upright_rad)
    return PushResult(speed_m_s=float(speed_m_s), impulse_n_s=float(impulse_n_s), time_s=t,
                      lean_rad=lean, steer_rad=steer_a, fell=fell, recovered=recovered)


# ---------------------------------------------------------------------- analytic twin
def whipple_params_from_model(linearizer: BicycleLinearizer) -> WhippleParams:
    """The Whipple parameters of a MuJoCo bicycle at rest (upright, steer 0, held joints at nominal).

    Lumps bodies into the paper's four: the rear-wheel subtree R, the front-wheel
    subtree F, the rest of the steer joint's subtree H, everything else B
    (frame, rider). Wheels are taken as knife edges of radius = hub height; the
    steer axis and trail from the steer joint's axis and anchor. Converts to the
    paper's frame (x forward, z down, origin at the rear contact).
    """
    lz = linearizer
    m, d = lz.model, lz._rest
    floor = lz._floor_z()

    def subtree(body: int) -> set[int]:
        out = {body}
        for b in range(m.nbody):
            p = b
            while p > 0:
                if p == body:
                    out.add(b)
                    break
                p = int(m.body_parentid[p])
        return out

    rear = subtree(int(m.jnt_bodyid[lz._jid["rear_wheel"]]))
    front = subtree(int(m.jnt_bodyid[lz._jid["front_wheel"]]))
    fork = subtree(int(m.jnt_bodyid[lz._jid["steer"]])) - front
    frame = set(range(1, m.nbody)) - rear - front - fork
    x0 = float(d.xpos[int(m.jnt_bodyid[lz._jid["rear_wheel"]])][0])   # rear contact below the hub

    def lump(bodies: set[int]) -> tuple[float, np.ndarray, np.ndarray]:
        mass = sum(float(m.body_mass[b]) for b in bodies)
        com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
        inertia = np.zeros((3, 3))
        for b in bodies:
            rot = d.ximat[b].reshape(3, 3)
            r = d.xipos[b] - com
            inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T
            inertia += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        # to the paper's axes (half turn about x): y and z flip, so I_xz and I_xy flip sign
        flip = np.diag([1.0, -1.0, -1.0])
        pos = np.array([com[0] - x0, -com[1], -(com[2] - floor)])
        return mass, pos, flip @ inertia @ flip

    mR, pR, IR = lump(rear)
    mF, pF, IF = lump(front)
    mH, pH, IH = lump(fork)
    mB, pB, IB = lump(frame)
    s = lz._jid["steer"]
    axis, anchor = d.xaxis[s].copy(), d.xanchor[s].copy()
    if axis[2] > 0:
        axis = -axis                          # pointing down, as the paper's steer axis
    t = (floor - anchor[2]) / axis[2]
    x_axis_ground = anchor[0] + t * axis[0] - x0
    w = pF[0]
    return WhippleParams(
        wheelbase_m=float(w), trail_m=float(x_axis_ground - w),
        steer_tilt_rad=float(math.atan2(axis[0], -axis[2])), gravity_m_s2=float(-m.opt.gravity[2]),
        rear_radius_m=float(-pR[2]), rear_mass_kg=mR, rear_ixx=float(IR[0, 0]), rear_iyy=float(IR[1, 1]),
        frame_x_m=float(pB[0]), frame_z_m=float(pB[2]), frame_mass_kg=mB,
        frame_ixx=float(IB[0, 0]), frame_iyy=float(IB[1, 1]), frame_izz=float(IB[2, 2]),
        frame_ixz=float(IB[0, 2]),
        fork_x_m=float(pH[0]), fork_z_m=float(pH[2]), fork_mass_kg=mH,
        fork_ixx=float(IH[0, 0]), fork_iyy=float(IH[1, 1]), fork_izz=float(IH[2, 2]),
        fork_ixz=float(IH[0, 2]),
        front_radius_m=float(-pF[2]), front_mass_kg=mF, front_ixx=float(IF[0, 0]), front_iyy=float(IF[1, 1]))


# ---------------------------------------------------------------------- free-run identification
def identify_from_simulation(linearizer: BicycleLinearizer, speed_m_s: float, *, duration_s: float = 1.5,
                             sample_s: float = 0.005, skip_s: float = 0.02, eps: float = 1e-4) -> np.ndarray:
    """The four lean/steer roots identified from free forward simulation, no linearization.

    Four runs from the nominal state, each nudged in one of lean, steer, lean
    rate, steer rate (eps rad or rad/s); the samples of (lean, steer, lean rate,
    steer rate) every `sample_s` (after `skip_s` of contact transients) give a
    least-squares map x_{k+1} = F x_k (dynamic mode decomposition), whose
    eigenvalues, log(z) / sample_s, are returned sorted by real part. This
    checks the Jacobian route against the model's own integrator (RK4 for the
    benchmark).
    """
    m = linearizer.model
    frame = linearizer._frame_body
    steer_q = int(m.jnt_qposadr[linearizer._jid["steer"]])
    steer_v = int(m.jnt_dofadr[linearizer._jid["steer"]])
    roll_v = linearizer._dof["roll"]
    every = max(int(round(sample_s / m.opt.timestep)), 1)
    n_skip = int(round(skip_s / m.opt.timestep))
    n = int(round(duration_s / m.opt.timestep))
    xs, ys = [], []
    for k in range(4):
        nom = linearizer.nominal(speed_m_s)
        d = nom.data
        if k == 0:   # lean: turn the frame about its own x axis
            dq = np.zeros(m.nv)
            dq[roll_v] = eps
            mujoco.mj_integratePos(m, d.qpos, dq, 1.0)
        elif k == 1:
            d.qpos[steer_q] += eps
        elif k == 2:
            d.qvel[roll_v] += eps
        else:
            d.qvel[steer_v] += eps
        samples = []
        for i in range(1, n + 1):
            linearizer.step(nom)
            if i >= n_skip and i % every == 0:
                samples.append([frame_lean_rad(m, d, frame), d.qpos[steer_q], -d.qvel[roll_v], d.qvel[steer_v]])
        s = np.array(samples).T / eps
        xs.append(s[:, :-1])
        ys.append(s[:, 1:])
    x, y = np.hstack(xs), np.hstack(ys)
    f = y @ np.linalg.pinv(x)
    ev = np.log(np.linalg.eigvals(f).astype(complex)) / (every * m.opt.timestep)
    return ev[np.lexsort((ev.imag, ev.real))]
