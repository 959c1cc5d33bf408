"""The fork's coupling and damper step in compiled code, for the auto-tuning damper on a built-in spring.

`forksim.fork.coupling.ForkCoupling` is the reference: it sets the fork's force and
implicit damping before mj_step2 and advances the damper once after it, through
Python calls to the spring and the damper (~10 us a step, a third of the ride).
For the common case -- `AutoTuningDamper` on an `AirSpring` or a `CoilSpring` -- this
module does the same arithmetic in two compiled calls that also write the step's
`/fork` and `/damper` telemetry rows:

    fork_before   F_n = damper force + spring(x_n), S = damper dF/dv, K = spring'(x_n)
                  dof_damping = base + S + max(K, 0) dt ;  qfrc_applied = -F_n + S v_n
    fork_after    advance_buffer(...) at the clipped end travel and the end rate (the very
                  call AutoTuningDamper.advance makes), dof_damping at the end state (ready for
                  the next mj_step1, as ForkCoupling.after_step does), the rows, and the next
                  step's fork_before (its inputs cannot change before then).
So a step is mj_step1, kernel.pre_step, mj_step2, fork_after: one compiled fork call.

The coupling law is interfaces.md's, unchanged; the spring laws are those of
`forksim.fork.springs` written out with the same operations in the same order, and
tests/bike/test_forkstep.py checks a fused ride against the ForkCoupling ride
array for array (assert_array_equal). Any other damper or spring (a user's plugin, the
passive dampers) rides through ForkCoupling.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from forksim.bike import kernel as _kernel  # noqa: F401  (importing it first clears stale numba caches)
from forksim.damper.auto import N_LOGGED, AutoTuningDamper, state_into
from forksim.damper.integrate import advance_buffer
from forksim.damper.model import N_STATES
from forksim.errors import SimulationDiverged
from forksim.fork.springs import AirSpring, CoilSpring
from forksim.jit import NO_REFCOUNT

OK, SPRING_BAD, TRAVEL_BAD, NOT_CONVERGED, POSES_FULL = 0, 1, 2, 3, 4
#: /fork fields (travel, rate, spring, damper, total force) ahead of the damper state in a telemetry row.
N_FORK_FIELDS = 5
AIR, COIL = 0.0, 1.0
# Packed fork parameters F (then the packed spring from F_SPRING on: one array, fewer arguments;
# each argument of a compiled call costs ~55 ns to unbox, about a tenth of a fork step).
F_BASE, F_TS, F_RLO, F_RHI, F_NSUB, F_LO, F_HI, F_QADR, F_DOF, F_DT = range(10)
F_SPRING = 10
N_SPRING = 9


def fusable(damper, spring) -> bool:
    """True when this damper and spring have compiled twins here (exact types, not subclasses)."""
    return type(damper) is AutoTuningDamper and type(spring) in (AirSpring, CoilSpring)


def pack_spring(spring) -> np.ndarray:
    """The spring's force-law constants, as forksim.fork.springs computes them."""
    if type(spring) is CoilSpring:
        return np.array([COIL, spring.rate_n_m, spring.preload_n, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # (N_SPRING values each)
    if type(spring) is AirSpring:
        return np.array([AIR, spring.polytropic_index, spring.piston_area_m2,
                         spring.piston_area_m2 - spring.shaft_area_m2, spring.positive_pressure0_pa,
                         spring.negative_pressure0_pa, spring.positive_volume_m3, spring.negative_volume_m3,
                         spring.atmosphere_pa * spring.shaft_area_m2])
    raise TypeError(f"no compiled spring for {type(spring).__name__}")


@numba.njit(**NO_REFCOUNT)
def spring_force(SP, x, o=0):
    """(force, stiffness, ok) of the spring packed at SP[o:o + N_SPRING] at travel x
    (AirSpring/CoilSpring.force_n and stiffness_n_m, the same operations in the same order)."""
    if SP[o] == COIL:
        return SP[o + 2] + SP[o + 1] * x, SP[o + 1], True
    n = SP[o + 1]
    ap = SP[o + 2]
    an = SP[o + 3]
    p0 = SP[o + 4]
    q0 = SP[o + 5]
    v0 = SP[o + 6]
    w0 = SP[o + 7]
    f_atm = SP[o + 8]
    vp = v0 - ap * x
    vn = w0 + an * x
    if not (vp > 0.0 and vn > 0.0):
        return math.nan, math.nan, False
    f = p0 * (v0 / vp) ** n * ap - q0 * (w0 / vn) ** n * an - f_atm
    kp = n * p0 * (v0 / vp) ** n * ap * ap / vp
    kn = n * q0 * (w0 / vn) ** n * an * an / vn
    return f, kp + kn, True


@numba.njit(**NO_REFCOUNT)
def _set_fork_force(F, x, v, dof, damping, qfrc, buf):
    """The coupling law at (x, v): implicit damping and applied force; returns (fs, fd, spring ok)."""
    fs, k, ok = spring_force(F, x, F_SPRING)
    if not ok:
        return fs, 0.0, False
    fd = buf[N_STATES]
    s = buf[N_STATES + 1]
    damping[dof] = F[F_BASE] + s + max(k, 0.0) * F[F_TS]
    qfrc[dof] = -(fs + fd) + s * v
    return fs, fd, True


@numba.njit(**NO_REFCOUNT)
def fork_before(qpos, qvel, damping, qfrc, buf, F):
    """ForkCoupling.before_step: the fork's force and implicit damping for this step."""
    qadr = int(F[F_QADR])
    dof = int(F[F_DOF])
    x = qpos[qadr]
    v = qvel[dof]
    _, _, ok = _set_fork_force(F, x, v, dof, damping, qfrc, buf)
    return OK if ok else SPRING_BAD


@intrinsic
def _as_pointer(typingctx, address):
    """int64 -> void*, so a compiled call can rebuild array views from their addresses."""
    if not isinstance(address, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(address), codegen


@numba.njit(cache=True, inline="always")
def _vector(A, k, dtype=np.float64):
    """The vector of dtype whose address and length are A[k], A[k + 1]."""
    return numba.carray(_as_pointer(A[k]), (A[k + 1],), dtype)


#: Where the pose capture starts in fork_after_bound's address array (after fork_after's arrays):
#: every k steps (0: none), then xpos, xquat, the pose buffers, the step buffer and the count.
A_CAPTURE = 21


@numba.njit(cache=True)  # builds array views: needs reference counting
def _capture_poses(n, A):
    """Every body's xpos and xquat after step n into the log's pose buffers (as the ride's
    Python capture does when the fork is not fused)."""
    xpos, xquat = _vector(A, A_CAPTURE + 1), _vector(A, A_CAPTURE + 3)
    pos, quat = _vector(A, A_CAPTURE + 5), _vector(A, A_CAPTURE + 7)
    steps, count = _vector(A, A_CAPTURE + 9, np.int64), _vector(A, A_CAPTURE + 11, np.int64)
    k = count[0]
    if k >= steps.shape[0]:
        return False
    steps[k] = n
    for i in range(xpos.shape[0]):
        pos[k * xpos.shape[0] + i] = xpos[i]
    for i in range(xquat.shape[0]):
        quat[k * xquat.shape[0] + i] = xquat[i]
    count[0] = k + 1
    return True


@numba.njit(cache=True)  # builds array views: needs reference counting
def fork_after_bound(n, A):
    """fork_after(n, ...) with its arrays given by address (A = FusedFork.bound(tel, poses)),
    then, every A[A_CAPTURE] steps, the body poses for the log.

    numba's dispatcher costs ~90 ns per array argument on every call; one array of addresses
    instead of nine saves ~0.8 us of a ~20 us physics step, and capturing poses here saves a
    Python call per capture."""
    # A: qpos, qvel, damping, qfrc, buf, P (address, length) at 0-11; tab (address, 3 dims) at
    # 12-15; F at 16-17; tel (address, 2 dims) at 18-20 -- after_args' order; then the capture
    tab = numba.carray(_as_pointer(A[12]), (A[13], A[14], A[15]), np.float64)
    tel = numba.carray(_as_pointer(A[18]), (A[19], A[20]), np.float64)
    status = fork_after(n, _vector(A, 0), _vector(A, 2), _vector(A, 4), _vector(A, 6), _vector(A, 8),
                        _vector(A, 10), tab, _vector(A, 16), tel)
    if status == OK and A[A_CAPTURE] > 0 and n % A[A_CAPTURE] == 0:
        if not _capture_poses(n, A):
            return POSES_FULL
    return status


@numba.njit(**NO_REFCOUNT)
def fork_after(n, qpos, qvel, damping, qfrc, buf, P, tab, F, tel):
    """ForkCoupling.after_step of step n (one damper advance, the implicit damping for the next
    mj_step1), the /fork and /damper rows of step n, and ForkCoupling.before_step of step n+1.

    before_step n+1 can run here: it reads only the travel and rate, which nothing changes between
    this mj_step2 and the next one (mj_step1 and the tyre kernel leave qpos, qvel and qfrc_applied
    alone), so this saves a compiled call per step and gives the same numbers.
    tel row n: the 5 /fork fields, then the damper's logged state."""
    qadr = int(F[F_QADR])
    dof = int(F[F_DOF])
    x = qpos[qadr]
    v = qvel[dof]
    xd = min(max(x, F[F_RLO]), F[F_RHI])
    if not (F[F_LO] <= xd <= F[F_HI]):
        return TRAVEL_BAD
    if not advance_buffer(buf, F[F_DT], xd, v, int(F[F_NSUB]), P, tab):
        return NOT_CONVERGED
    fs, fd, ok = _set_fork_force(F, x, v, dof, damping, qfrc, buf)  # before_step of step n+1
    if not ok:
        return SPRING_BAD
    tel[n, 0] = x
    tel[n, 1] = v
    tel[n, 2] = fs
    tel[n, 3] = fd
    tel[n, 4] = fs + fd
    state_into(buf[:N_STATES], P, tab, tel[n, N_FORK_FIELDS:])
    return OK


class FusedFork:
    """The compiled twin of a (reset) ForkCoupling; see the module docstring."""

    def __init__(self, coupling, dt_s: float):
        damper, spring = coupling.damper, coupling.spring
        if not fusable(damper, spring):
            raise TypeError("FusedFork needs an AutoTuningDamper on an AirSpring or CoilSpring")
        if len(damper.state_names) != N_LOGGED:
            raise TypeError("AutoTuningDamper state layout changed")
        self.coupling, self.damper, self.spring = coupling, damper, spring
        m, d = coupling.model, coupling.data
        buf, P, tab, nsub, lo, hi = damper.compiled_parts()
        qadr, dof = coupling.qpos_adr, coupling.dof
        jid = int(m.joint(coupling.joint_name).id)
        # ForkCoupling clips the damper's travel to the joint's range (MuJoCo's limit is soft).
        self.range = (tuple(float(r) for r in m.jnt_range[jid]) if m.jnt_limited[jid]
                      else (-math.inf, math.inf))
        F = np.zeros(F_SPRING + N_SPRING)
        # the joint's own damping from the MJCF, as the coupling read it before setting its own
        F[F_BASE], F[F_TS] = float(coupling._base_damping), m.opt.timestep
        F[F_RLO], F[F_RHI] = self.range
        F[F_NSUB], F[F_LO], F[F_HI] = nsub, lo, hi
        F[F_QADR], F[F_DOF], F[F_DT] = qadr, dof, dt_s
        F[F_SPRING:] = pack_spring(spring)
        self.F = F
        self.before_args = (d.qpos, d.qvel, m.dof_damping, d.qfrc_applied, buf, F)
        self._after_head = (d.qpos, d.qvel, m.dof_damping, d.qfrc_applied, buf, P, tab, F)
        self.dt_s = float(dt_s)

    def after_args(self, tel: np.ndarray) -> tuple:
        """fork_after's arguments after the step index; tel: rows of /fork fields + damper state."""
        return self._after_head + (tel,)

    def bound(self, tel: np.ndarray, poses=None) -> np.ndarray:
        """fork_after_bound's address array for after_args(tel): address and shape of each array,
        then the pose capture: poses = (every k steps, xpos, xquat, pose buffer (m, nbody, 3),
        quaternion buffer (m, nbody, 4), step buffer (m,) int64, count (1,) int64), or None.

        The arrays must outlive its use: MuJoCo's are fixed for the life of MjData/MjModel, the
        damper's for the damper's, and self keeps tel and the pose buffers."""
        def entry(a, dtype):
            if a.dtype != dtype or not a.flags.c_contiguous:
                raise TypeError(f"fork_after_bound needs C-contiguous {np.dtype(dtype).name} arrays")
            return [a.ctypes.data, *a.shape]

        A = []
        for a in self.after_args(tel):
            A += entry(a, np.float64)
        assert len(A) == A_CAPTURE
        if poses is None:
            A.append(0)
        else:
            every, *arrays = poses
            A.append(int(every))
            for a, dtype in zip(arrays, (np.float64,) * 4 + (np.int64,) * 2):
                A += entry(a.reshape(-1), dtype)
        self._bound_arrays = (tel, poses)
        return np.array(A, dtype=np.int64)

    def error(self, status: int, time_s: float) -> Exception:
        """The SimulationDiverged that ForkCoupling would have raised for this status."""
        if status == POSES_FULL:  # a bug, not the ride: the log's buffer is sized for a pass of steps
            return RuntimeError("fork step: more pose captures than the log's pose buffer holds")
        c = self.coupling
        x = float(c.data.qpos[c.qpos_adr])
        v = float(c.data.qvel[c.dof])
        xd = min(max(x, self.range[0]), self.range[1])
        cause = f"fork step status {status}"
        try:
            if status == SPRING_BAD:
                self.spring.force_n(x)
            elif status == TRAVEL_BAD:
                self.damper.advance(self.dt_s, xd, v)   # refuses the travel with its own words
            elif status == NOT_CONVERGED:
                raise self.damper.convergence_error(xd, v)
        except SimulationDiverged as e:
            cause = e.cause
        return SimulationDiverged(float(time_s), cause)
