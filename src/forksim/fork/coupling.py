"""The fork's spring and damper on a MuJoCo slide joint, coupled implicitly: `ForkCoupling`.

The coupling law. With the joint's travel x_n and rate v_n at the start of step n,

    F_n = spring.force_n(x_n) + F_b(x_n)
    K   = spring.stiffness_n_m(x_n) (clipped at 0) + K_b(x_n) + K_d
    K_d = damper.position_stiffness_n_m()          (optional: the rigid fork's lock; else 0)
    D_f = friction.friction_damping_step(v_n, w, h)  (seal friction's secant, forksim.fork.friction)
      at the implicit step's predicted end rate on the curve, at most F_brk / |v_n|, from
        h = dt mu / (1 + dt mu D_other)            (the joint's mobility over the step: mu = (M^-1)_ff
                                                    at the ride's start, D_other = D_n - D_f)
        w = v_n + 2 Delta_{n-1} - Delta_{n-2}      (its friction-free end rate, extrapolated,
            + h (q_n - 2 q_{n-1} + q_{n-2})        plus what the step's applied load brings beyond that)
        Delta_{n-1} = v_n (1 + h_{n-1} D_f,{n-1}) - v_{n-1}   (the last step's friction-free change)
        q_n = the applied load on the lowers at step n's start (`applied_load`: xfrc_applied of the
              bodies the joint carries, along its axis; on the bike the front tyre's force)
    the damper's force over the step, linearised about the end rate u_hat:
      with the optional predictor (the auto-tuning, lockout and electronic dampers'):
        u_hat = 2 v_n - v_{n-1}                    (the start rate extrapolated by the last step's change)
        F_hat, S_hat = damper.predict(dt, x_n + u_hat dt, u_hat)   (its step there, not taken)
        where u_hat v_n < 0 (a direction change predicted):
        S_hat = (F_hat - F_v) / (u_hat - v_n),  F_v = damper.predict(dt, x_n + v_n dt, v_n)[0]
                                                   (the chord through its steps at both rates)
        elsewhere the trapezoid with the damper's force at the step's start, F_d,n (`trapezoid`):
        F_hat <- (F_d,n + F_hat) / 2,  S_hat <- S_hat / 2
      without it, or where it declines (None):
        u_hat = v_n,  F_hat = damper.force_n(),  S_hat = damper.rate_sensitivity_n_s_m()
    model.dof_damping[dof] = D_n = base + S_hat + K dt + D_f  (MuJoCo integrates joint damping implicitly)
    data.qfrc_applied[dof] = -(F_n + F_hat) + S_hat u_hat

so the net generalized force MuJoCo applies over the step is
`-(F_hat + S_hat (v_{n+1} - u_hat) + F_n + K dt v_{n+1} + D_f v_{n+1})`: the spring's and the
bottom-out bumper's (F_b, K_b: forksim.fork.bumper) force linearised and evaluated at the step's
END rate, plus the seal friction `D_f v_{n+1}`, implicit too (a stuck fork holds, a sliding one
feels its Coulomb level, forksim.fork.friction), and the damper's force: a predicted damper's
the mean of its start force and its linearised end force `F_d,{n+1}` (the trapezoidal rule),
any other damper's its end force. The end-rate terms are a backward-Euler (linearly implicit)
step, stable for any stiffness: the update factor of a stiff spring-damper `k, c` on mass `m`
becomes `1 / (1 + (c + k dt) dt / m)` in place of the explicit one whose modulus exceeds 1 when
`dt > ~2 / omega`. After the step the damper is advanced exactly once, at the step's end
rate over the step, ending at the step's end travel (clipped to the joint's range: MuJoCo's
limit is soft), as the Damper protocol says. `base` is any damping the MJCF gives the joint.

Why the predictor. A damper with internal states (an oil column, valves) changes its force even
at a constant rate: a locked column stiffens by beta A^2 / V per metre, a valve opens or shuts
within a step. Linearised about its last step (u_hat = v_n) the applied force leaves that change
out and lags the damper's own end-of-step force, the one the /fork row logs (by 4-11 % at the
peaks of the auto-tuning forks in the comparison's climb, sprint and square edge). Linearised
about its own step at the extrapolated end rate, the force applied agrees with the logged rows
(their trapezoid) within 0.5 % there (tests/compare/test_energy_audits.py; on the test stand,
tests/fork/test_coupling_predictor.py: within 1.1 % of the peak).
Why the trapezoid. The end force held over the whole step (backward Euler) over-applies a rising
force's impulse by half the step's rise: first order in dt. Where a locked column takes a landing
its force rises by hundreds of newtons a millisecond, and at 1 ms the fork compressed late and
passed more of the hit to the bar (drop-1.0m `auto`: landing bar peak 160 against 153 m/s^2 at
0.25 ms). The mean of the start and end forces is second order; the comparison's convergence
table went from 1230 to 1238 of 1251 metrics (docs/convergence.md). A predicted damper's stiffness
lives in its state (the column's pressure), which the trapezoid keeps damped: per step
|lambda|^2 = 1 / (1 + (omega dt)^2 / 2) on a locked column, as MuJoCo moves the travel by the end
rate. A memoryless damper keeps backward Euler, which is L-stable: the trapezoid rings at the step
rate on a stiff viscous law (the rigid fork's c = 1e4 N s/m on 2.8 kg: per step -0.28; its shaft
speed on the 10 cm edge then moved 10 % between steps), and the passive dampers converge without it.
Nor is the trapezoid taken at a predicted direction change: the damper's force bends there (the
chord's case), the trapezoid's second order does not hold, and its half slope let a fork stopping
into a lock chatter with period 2 (`auto-onset-tuned`, drop-0.6m, at the stop near 104 mm: the
force-balance audit 5.3 % off); the end force, backward Euler, damps it as before.
For a memoryless damper (F(v)) both give the same force; the predictor costs one more damper
step per physics step. At a predicted direction change it costs two: there the damper's force
bends (a column locked one way and open the other, a valve that acts one way), and the tangent
at u_hat, extrapolated back across the bend, left the force at the rate the step actually kept
out by up to a quarter. Where a nearly locked fork decelerated to a stop (drop-1.0m,
`auto-onset`, seed 1) that drove a period-2 chatter, and the logged peak force missed the
lowers' force balance by 5.1 %; with the chord the comparison's force-balance audits over
seeds 0-2 of every edge and drop agree within 0.7 % (tests/compare/test_energy_audits.py).
Why the load term in w. A touchdown loads the lowers within one step, from nothing, which the
last steps' rates cannot foretell: with w extrapolated from them alone, the seal's D_f stayed at
a held fork's secant through the first loaded step and carried 219 N (5.5 F_brk) over it on
drop-1.0m (`auto`, 1 ms; 110 N over the first 0.5 ms step), the fork's travel and the auto
damper's oil pressure starting a step late (1 MPa at 1.71 ms after touchdown against 1.02 ms at
0.25 ms). The load is known when the step's force is set (the tyre's force is written first),
so its change beyond the extrapolation enters w at the joint's mobility; the seal then holds
no more than F_brk there (tests/fork/test_friction.py, the test stand's 1 m drop).
The chord is exact at both ends and off between them by how far the force bends: on the test
stand's 0.3 m drop up to 1.1 % of the peak (1.9 % before the trapezoid; the tangent there:
0.5 %, on that path; the tangent's misses are the larger ones in the ride).
The joint's limit (MuJoCo's) is the hard stop behind the bumper; its force (`qfrc_constraint`
on the dof) is logged on its own and counted in the axial force.

The /fork row of a step (FORK_FIELDS) holds its end state: travel and rate, the spring's and
the bumper's force at the end travel, the damper's end force, the friction force the step
applied (`D_f v_{n+1}`), the hard stop's force over the step, their sum (the axial force), and
the energy the spring and the bumper hold at the end travel (NaN for a spring without energy_j).
Requires an integrator that treats joint damping implicitly: `implicitfast`, `implicit`,
or `Euler` with `eulerdamp` on (its default); RK4 is refused.

Two call orders, the same law:

- Split step (the ride): `step(n, row)` between mj_step1 and mj_step2 of every step n first
  finishes step n-1 (one damper advance, its /fork row) -- its end travel and rate are the
  state mj_step1 has just used -- then sets step n's force. MuJoCo computed the passive
  damping force `-D v_n` in mj_step1 with the D then in dof_damping, D_{n-1}; the D_n written
  here is the one mj_step2's implicit term uses, so qfrc_applied also carries
  `(D_{n-1} - D_n) v_n`: the step's force is exactly the law's. `finish_step(n, row)` after
  step n's mj_step2 finishes it at once instead (the ride does so at the end of each pass of
  steps and of the ride), and the next `step` then only sets the force.
- Whole step (the test stand, forksim.fork.rig): `before_step()`, `mujoco.mj_step`,
  `after_step(dt)`; after_step writes the next step's D (it depends only on the damper's
  last advance, the end travel and rate, and the step's start rate), so mj_step's passive
  force already uses it.

Two modes, one object. The Python mode calls the spring and the damper through their
Python members: any spring, any damper (a user's plugin, the passive dampers). Version-2
dampers (`forksim.damper.protocol.SensingDamper`) are sensed once per step before
`advance`: `Sensors(t_s, axle_accel_m_s2)`, the axle's acceleration along the slide axis
(positive toward compression, gravity removed) from the accelerometer named when the
coupling was made, as the step's velocity change (step_accel_m_s2). For the auto-tuning
damper on a built-in spring (exact types) the coupling also has a compiled mode,
`compiled()`: the same arithmetic in compiled functions (`fork_step`) that the ride's
compiled kernel calls, on the same arrays; the
spring laws are forksim.fork.springs' own compiled ones, the damper steps the damper's own
(`predict_buffer` and `advance_from_prediction`, what AutoTuningDamper.predict and .advance call,
on the damper's own buffers: the real step starts from the prediction, forksim.damper.integrate).
tests/fork/test_coupling_modes.py checks the two modes array for array.
"""

from __future__ import annotations

import logging
import math

import mujoco
import numpy as np
from numba import types
from numba.experimental import structref

from forksim.damper.auto import N_LOGGED, AutoTuningDamper, state_into
from forksim.damper.integrate import (BUF_FORCE, BUF_SENS, advance_buffer, advance_from_prediction,
                                      predict_buffer)
from forksim.damper.model import N_STATES
from forksim.damper.protocol import Damper, SensingDamper, Sensors
from forksim.errors import DamperError, ForksimError, ParameterError, SimulationDiverged
from forksim.fork.bumper import BumperParams, bumper_energy, bumper_law
from forksim.fork.friction import FrictionParams, friction_damping_step
from forksim.fork.springs import AirSpring, CoilSpring, Spring, spring_energy, spring_law
from forksim.jit import named_indices, njit

#: The /fork telemetry fields, in the order a row holds them; the damper's state follows.
FORK_FIELDS = ("travel_m", "rate_m_s", "spring_force_n", "damper_force_n", "friction_force_n", "bumper_force_n",
               "stop_force_n", "force_n", "spring_energy_j")
FORK = named_indices("ForkColumn", FORK_FIELDS)
N_FORK_FIELDS = len(FORK_FIELDS)

#: A damper force beyond this is a damper's fault, said as such (chosen: ten times the most a
#: built-in's bounds allow, passive.MAX_DAMPING_N_S_M at passive.MAX_SPEED_M_S); a force
#: MuJoCo cannot integrate would otherwise surface as its non-finite-state reset, unnamed.
MAX_DAMPER_FORCE_N = 1.0e8
#: What a damper member may not return although float() takes it: a text ("12") or a flag (True).
NOT_NUMBERS = (str, bytes, bytearray, bool, np.bool_)

#: The compiled mode's packed constants.
PARAM = named_indices("ForkParam", ("base_damping_n_s_m", "timestep_s", "range_lo_m", "range_hi_m",
                                    "stroke_lo_m", "stroke_hi_m", "substeps", "qpos_adr", "dof_adr", "fast",
                                    "friction_coulomb_n", "friction_breakout_n", "friction_breakout_m_s",
                                    "bumper_engage_m", "bumper_linear_n_m", "bumper_cubic_n_m3",
                                    "inverse_mass_1_kg", "lowers_body", "load_body_last", "axis_x", "axis_y",
                                    "axis_z"))
#: The coupling's own state, shared by both modes (the compiled mode's `fstate`): the seal
#: friction's damping of the step being taken (its force is that times the step's end rate), the
#: joint's rate at that step's start (the next step's predictor extrapolates from it), the step's
#: mobility h and the friction-free rate change of the step before it (the friction's prediction),
#: and the applied load on the lowers at the last two steps' starts (NaN: none yet).
FSTATE = named_indices("ForkState", ("friction_damping_n_s_m", "rate_prev_m_s", "mobility_m_n_s",
                                     "free_change_m_s", "load_prev_n", "load_prev2_n"))
#: Status of a compiled fork step (0 = fine); `ForkCoupling.error` says it in words.
OK, SPRING_BAD, TRAVEL_BAD, NOT_CONVERGED = 0, 1, 2, 3


def describe(damper) -> str:
    """A damper's name for messages: its class as module:Class (what --fork takes)."""
    cls = type(damper)
    return f"{cls.__module__}:{cls.__qualname__}"


def compilable(damper, spring) -> bool:
    """True when the coupling has a compiled mode for this damper and spring (exact types)."""
    return type(damper) is AutoTuningDamper and type(spring) in (AirSpring, CoilSpring)


# --- the compiled mode's bundle ---------------------------------------------------------------
@structref.register
class CompiledForkType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class CompiledFork(structref.StructRefProxy):
    """What the compiled mode reads and writes, bound once per ride (`ForkCoupling.compiled()`):

    params  PARAM layout (float64): the joint's base damping, timestep, range, the damper's
            stroke and substeps, the joint's qpos and dof addresses, fast (1: compiled mode),
            the seal friction's and the bumper's constants
    fstate  FSTATE layout: the coupling's own state (shared with its Python mode)
    law     the spring's packed constants (forksim.fork.springs.LAW)
    buf, trial, P, tab  the auto-tuning damper's live state, its predicted step (predict_buffer
            on buf) and packed parameters (compiled_parts)
    advanced     (1,) int64: how many steps the damper has been advanced through (the
            coupling's own counter, shared with its Python mode)

    A coupling in Python mode gives one with fast = 0 (and placeholder arrays), so a kernel
    compiled for this type serves both modes."""


FIELDS_COMPILED_FORK = ("params", "law", "buf", "P", "tab", "advanced", "fstate", "trial")
structref.define_proxy(CompiledFork, CompiledForkType, FIELDS_COMPILED_FORK)
_F1 = types.Array(types.float64, 1, "C")
COMPILED_FORK = CompiledForkType([("params", _F1), ("law", _F1), ("buf", _F1), ("P", _F1),
                                  ("tab", types.Array(types.float64, 3, "C")),
                                  ("advanced", types.Array(types.int64, 1, "C")), ("fstate", _F1),
                                  ("trial", _F1)])


@njit
def _new_compiled_fork(params, law, buf, P, tab, advanced, fstate, trial):
    f = structref.new(COMPILED_FORK)
    f.params = params
    f.law = law
    f.buf = buf
    f.P = P
    f.tab = tab
    f.advanced = advanced
    f.fstate = fstate
    f.trial = trial
    return f


def inactive_compiled_fork() -> CompiledFork:
    """A CompiledFork with fast = 0: kernels compiled for the type skip the fork (Python mode,
    or a native MuJoCo fork)."""
    return _new_compiled_fork(np.zeros(len(PARAM)), np.zeros(1), np.zeros(N_STATES + 2), np.zeros(1),
                              np.zeros((1, 1, 1)), np.zeros(1, dtype=np.int64), np.zeros(len(FSTATE)), np.zeros(1))


@njit(inline="always")
def predicted_rate(v, v_prev):
    """u_hat, the step's end rate the damper's force is linearised about: the step's start rate v
    extrapolated by the last step's change (v_prev: the last step's start rate). Both modes."""
    return 2.0 * v - v_prev


@njit(inline="always")
def direction_change(u, v):
    """Whether the step starting at rate v, its end rate predicted at u (predicted_rate), changes
    direction: where the coupling takes the chord (`chord`) and keeps the damper's end force (no
    `trapezoid`). Both modes, and on arrays (`trapezoid_rows`)."""
    return u * v < 0.0


def predicts(damper) -> bool:
    """Whether the coupling predicts this damper's step (it has a `predict` member), and so applies
    its force over each step as the trapezoid of its start and end forces (`trapezoid`; a step that
    changes direction, or whose prediction it declines, excepted)."""
    return callable(getattr(damper, "predict", None))


def trapezoid_rows(damper, rate_m_s) -> np.ndarray:
    """For a ride's /fork rows (each a step's end, `rate_m_s` their rates): whether the coupling
    applied the damper's trapezoid over the step ending at each row (`predicts` and no
    `direction_change`; a declined prediction, rare, is not seen here). A step's start rate is the
    row before's rate, and the rate before it the row before that's, so the first two rows are
    not known: False."""
    v = np.asarray(rate_m_s, dtype=float)
    out = np.zeros(v.shape, dtype=bool)
    if predicts(damper) and v.size > 2:
        start, before = v[1:-1], v[:-2]
        out[2:] = ~direction_change.py_func(predicted_rate.py_func(start, before), start)
    return out


@njit(inline="always")
def trapezoid(f_start, f_end, s_end):
    """The damper's (force, rate sensitivity) over a step whose end force f_end (with its
    sensitivity s_end to the end rate) the damper predicted: the mean of the step's start force
    f_start and its end force, the trapezoidal rule (module docstring). Both modes."""
    return 0.5 * (f_start + f_end), 0.5 * s_end


@njit(inline="always")
def chord(f_u, u, f_v, v):
    """S_hat where the predicted rate u changes direction from the start rate v (u v < 0): the
    slope of the chord through the damper's predicted steps at u and at v, not its tangent at u. A
    damper's force bends between the two directions (a lock or a valve acting one way), and the
    tangent taken on one side and extrapolated across the bend misses the other side's force by
    up to a quarter (module docstring). Both modes."""
    return (f_u - f_v) / (u - v)


@njit
def friction_law(fstate, v, d_other, dt, inverse_mass, coulomb_n, breakout_n, breakout_velocity_m_s, load_n):
    """The seal friction's D_f for the step starting at rate v with the applied load `load_n` on
    the lowers (module docstring), with the mobility h and the last step's friction-free rate
    change Delta it was found from: (D_f, h, Delta), for the caller to commit into fstate. Both
    modes."""
    h = dt * inverse_mass / (1.0 + dt * inverse_mass * d_other)
    delta = v * (1.0 + fstate[FSTATE.mobility_m_n_s] * fstate[FSTATE.friction_damping_n_s_m]) - fstate[FSTATE.rate_prev_m_s]
    w = v + 2.0 * delta - fstate[FSTATE.free_change_m_s]
    q1, q2 = fstate[FSTATE.load_prev_n], fstate[FSTATE.load_prev2_n]
    if math.isfinite(q1) and math.isfinite(q2):      # the load this step brings beyond the extrapolation
        w += h * (load_n - 2.0 * q1 + q2)
    return friction_damping_step(v, w, h, coulomb_n, breakout_n, breakout_velocity_m_s), h, delta


@njit(inline="always")
def _commit_friction(fstate, v, df, h, delta, load_n):
    fstate[FSTATE.friction_damping_n_s_m] = df
    fstate[FSTATE.rate_prev_m_s] = v
    fstate[FSTATE.mobility_m_n_s] = h
    fstate[FSTATE.free_change_m_s] = delta
    fstate[FSTATE.load_prev2_n] = fstate[FSTATE.load_prev_n]
    fstate[FSTATE.load_prev_n] = load_n


@njit
def applied_load(params, xfrc_applied, xmat):
    """The applied load on the lowers along the slide axis (N, positive toward compression): the
    forces xfrc_applied holds for the bodies the fork joint carries (its body's subtree, bodies
    lowers_body..load_body_last), projected on the joint's axis in the world (a slide joint's
    generalized force; their torques have none). On the bike, the front tyre's force. Both modes."""
    b = int(params[PARAM.lowers_body])
    ax, ay, az = params[PARAM.axis_x], params[PARAM.axis_y], params[PARAM.axis_z]
    wx = xmat[b, 0] * ax + xmat[b, 1] * ay + xmat[b, 2] * az
    wy = xmat[b, 3] * ax + xmat[b, 4] * ay + xmat[b, 5] * az
    wz = xmat[b, 6] * ax + xmat[b, 7] * ay + xmat[b, 8] * az
    q = 0.0
    for i in range(b, int(params[PARAM.load_body_last]) + 1):
        q += xfrc_applied[i, 0] * wx + xfrc_applied[i, 1] * wy + xfrc_applied[i, 2] * wz
    return q


@njit(inline="always")
def _predict_at(fork, x, rate):
    """The damper's step from the start travel x at end rate `rate` on the copy fork.trial
    (AutoTuningDamper.predict's arithmetic), ending at x + rate dt clipped to the joint's range;
    False where that end lies outside the damper's stroke or the step does not converge."""
    p = fork.params
    dt = p[PARAM.timestep_s]
    xe = min(max(x + rate * dt, p[PARAM.range_lo_m]), p[PARAM.range_hi_m])
    return (p[PARAM.stroke_lo_m] <= xe <= p[PARAM.stroke_hi_m] and math.isfinite(rate) and
            predict_buffer(fork.buf, fork.trial, dt, xe, rate, int(p[PARAM.substeps]), fork.P, fork.tab))


@njit(inline="always")
def _prediction(fork, x, v):
    """The damper's (F_hat, S_hat, u_hat) for the step starting at (x, v) (module docstring): its
    predicted step at u_hat (at a predicted direction change, S_hat the chord through its steps at
    v and u_hat; elsewhere F_hat, S_hat their trapezoid with the step's start force), or its last step's force
    and sensitivity at u_hat = v where the prediction is refused (travel outside the damper's
    stroke, a step that does not converge)."""
    u = predicted_rate(v, fork.fstate[FSTATE.rate_prev_m_s])
    crossing = direction_change(u, v)
    fv = 0.0
    if crossing:            # the step at v first: the one at u is the one _advance starts from
        if not _predict_at(fork, x, v):
            return fork.buf[BUF_FORCE], fork.buf[BUF_SENS], v
        fv = fork.trial[BUF_FORCE]
    if _predict_at(fork, x, u):
        fu = fork.trial[BUF_FORCE]
        if crossing:
            return fu, chord(fu, u, fv, v), u
        f, s = trapezoid(fork.buf[BUF_FORCE], fu, fork.trial[BUF_SENS])
        return f, s, u
    return fork.buf[BUF_FORCE], fork.buf[BUF_SENS], v


@njit
def set_force(fork, x, v, load, dof_damping, qfrc, compensate):
    """The coupling law for a step starting at (x, v) with the applied load `load` on the lowers
    (applied_load): D and qfrc_applied of the fork's dof. compensate: mj_step1 already ran with
    the D in dof_damping (split step). Returns (spring force, bumper force, ok); ok is False when
    the spring refuses x."""
    p = fork.params
    dof = int(p[PARAM.dof_adr])
    fs, k, ok = spring_law(fork.law, x)
    if not ok:
        return fs, 0.0, False
    fb, kb = bumper_law(x, p[PARAM.bumper_engage_m], p[PARAM.bumper_linear_n_m], p[PARAM.bumper_cubic_n_m3])
    fd, s, u = _prediction(fork, x, v)
    dt = p[PARAM.timestep_s]
    d_other = p[PARAM.base_damping_n_s_m] + s + max(k, 0.0) * dt + kb * dt
    df, h, delta = friction_law(fork.fstate, v, d_other, dt, p[PARAM.inverse_mass_1_kg], p[PARAM.friction_coulomb_n],
                                p[PARAM.friction_breakout_n], p[PARAM.friction_breakout_m_s], load)
    d_new = d_other + df
    f = -(fs + fb + fd) + s * u
    if compensate:
        f = f + (dof_damping[dof] - d_new) * v
    dof_damping[dof] = d_new
    qfrc[dof] = f
    _commit_friction(fork.fstate, v, df, h, delta, load)
    return fs, fb, True


@njit(inline="always")
def _advance(fork, x, v):
    """One damper advance over the step that ended at (x, v). Returns a status."""
    p = fork.params
    xd = min(max(x, p[PARAM.range_lo_m]), p[PARAM.range_hi_m])
    if not (p[PARAM.stroke_lo_m] <= xd <= p[PARAM.stroke_hi_m]):
        return TRAVEL_BAD
    if not advance_from_prediction(fork.buf, fork.trial, p[PARAM.timestep_s], xd, v, int(p[PARAM.substeps]),
                                   fork.P, fork.tab):
        return NOT_CONVERGED
    return OK


@njit(inline="always")
def _write_row(fork, x, v, fs, fb, ff, fstop, row):
    fd = fork.buf[BUF_FORCE]
    row[FORK.travel_m] = x
    row[FORK.rate_m_s] = v
    row[FORK.spring_force_n] = fs
    row[FORK.damper_force_n] = fd
    row[FORK.friction_force_n] = ff
    row[FORK.bumper_force_n] = fb
    row[FORK.stop_force_n] = fstop
    row[FORK.force_n] = fs + fd + ff + fb + fstop
    p = fork.params
    d = x - p[PARAM.bumper_engage_m]
    eb = bumper_energy(d, p[PARAM.bumper_linear_n_m], p[PARAM.bumper_cubic_n_m3])
    row[FORK.spring_energy_j] = spring_energy(fork.law, x) + eb
    state_into(fork.buf[:N_STATES], fork.P, fork.tab, row[N_FORK_FIELDS:])


@njit
def fork_step(fork, n, qpos, qvel, dof_damping, qfrc, qfrc_constraint, xfrc_applied, xmat, rows):
    """ForkCoupling.step(n, rows[n - 1]) in compiled code (between mj_step1 and mj_step2, after the
    step's applied forces, xfrc_applied, are set)."""
    p = fork.params
    dof = int(p[PARAM.dof_adr])
    x = qpos[int(p[PARAM.qpos_adr])]
    v = qvel[dof]
    behind = n > fork.advanced[0]        # step n - 1 not yet finished (ForkCoupling.finish_step)
    ff = 0.0
    if behind:
        status = _advance(fork, x, v)
        if status != OK:
            return status
        fork.advanced[0] = n
        ff = fork.fstate[FSTATE.friction_damping_n_s_m] * v   # step n-1's friction, before set_force
    fs, fb, ok = set_force(fork, x, v, applied_load(p, xfrc_applied, xmat), dof_damping, qfrc, True)
    if not ok:
        return SPRING_BAD
    if behind:
        _write_row(fork, x, v, fs, fb, ff, -qfrc_constraint[dof], rows[n - 1])
    return OK


def compile_fast_mode() -> None:
    """Compile (or load) the compiled mode's kernels for the types a ride passes them: what a
    fresh install's first ride can do in a second process while the first sets up
    (forksim.bike.ride.load_kernels)."""
    f1, f2, f3 = (types.Array(types.float64, k, "C") for k in (1, 2, 3))
    f8, i8 = types.float64, types.int64
    advance_buffer.compile((f1, f8, f8, f8, i8, f1, f3))
    predict_buffer.compile((f1, f1, f8, f8, f8, i8, f1, f3))
    advance_from_prediction.compile((f1, f1, f8, f8, f8, i8, f1, f3))
    state_into.compile((f1, f1, f3, f1))
    spring_law.compile((f1, types.float64))
    bumper_law.compile((f8, f8, f8, f8))
    bumper_energy.compile((f8, f8, f8))
    spring_energy.compile((f1, f8))
    friction_law.compile((f1, f8, f8, f8, f8, f8, f8, f8, f8))
    applied_load.compile((f1, f2, f2))
    fork_step.compile((COMPILED_FORK, types.int64, f1, f1, f1, f1, f1, f2, f2, f2))


def load_params(model: mujoco.MjModel, joint_id: int) -> np.ndarray:
    """applied_load's constants for a slide joint: (its body, the last body of its subtree, its axis
    in that body's frame), PARAM's lowers_body..axis_z. MuJoCo numbers bodies depth first, so a
    body's subtree is the run of ids from it up to the next body that is not its descendant."""
    body = int(model.jnt_bodyid[joint_id])
    last = body
    while last + 1 < model.nbody:
        b = last + 1
        while b > body and b != 0:
            b = int(model.body_parentid[b])
        if b != body:
            break
        last += 1
    return np.array([body, last, *model.jnt_axis[joint_id]], dtype=float)


def inverse_mass(model: mujoco.MjModel, data: mujoco.MjData, dof: int) -> float:
    """(M^-1)_ff of one dof at data's pose (on a scratch MjData: data is not touched): the
    reciprocal of the joint's effective mass with every other dof free, what the friction's
    mobility is made from (module docstring). Chosen once per coupling: on the bike it moves by
    under 1 % over a ride (0.587-0.597 1/kg on the 1 m drop)."""
    scratch = mujoco.MjData(model)
    scratch.qpos[:] = data.qpos
    mujoco.mj_fwdPosition(model, scratch)
    e = np.zeros((1, model.nv))
    e[0, dof] = 1.0
    y = np.zeros((1, model.nv))
    mujoco.mj_solveM(model, scratch, y, e)
    return float(y[0, dof])


class ForkCoupling:
    """Applies spring + damper to one slide joint (see the module docstring for the law and
    the call orders).

    accelerometer: name of an accelerometer sensor on the fork's lowers whose site z axis is
    the slide axis (the bike's `fork_lowers_accel`), for dampers that sense; None: no sensing
    (a sensing damper is then refused). fast: None = the compiled mode when `compilable`,
    False = always the Python mode, True = the compiled mode or a ParameterError.
    friction: the seal and bushing friction (forksim.fork.friction; None: none). bumper: the
    bottom-out bumper, engaging `bumper.length_m` before the joint's upper limit (the default
    BumperParams(); None: none, and none on a joint without limits).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, joint_name: str,
                 damper: Damper, spring: Spring, *, accelerometer: str | None = None,
                 fast: bool | None = None, friction: FrictionParams | None = None,
                 bumper: BumperParams | None = BumperParams()):
        try:
            joint = model.joint(joint_name)
        except KeyError:
            raise ParameterError(f"fork joint '{joint_name}' not found in the model") from None
        if int(joint.type[0]) != mujoco.mjtJoint.mjJNT_SLIDE:
            raise ParameterError(f"fork joint '{joint_name}' must be a slide joint, got type {int(joint.type[0])}")
        integ = mujoco.mjtIntegrator(model.opt.integrator)
        eulerdamp = not (model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
        implicit_damping = integ in (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST) \
            or (integ == mujoco.mjtIntegrator.mjINT_EULER and eulerdamp)
        if not implicit_damping:
            raise ParameterError(f"fork coupling needs an integrator that treats joint damping implicitly "
                                 f"(implicitfast, implicit, or Euler with eulerdamp enabled), got {integ.name}"
                                 f"{'' if eulerdamp else ' with eulerdamp disabled'}")
        self.model, self.data = model, data
        self.damper, self.spring = damper, spring
        self.damper_name = describe(damper)
        self.joint_name = joint_name
        self.dof = int(joint.dofadr[0])
        self.qpos_adr = int(joint.qposadr[0])
        self._base_damping = float(model.dof_damping[self.dof])  # any damping the MJCF itself gives the joint
        jid = int(joint.id)
        self._range = tuple(float(r) for r in model.jnt_range[jid]) if model.jnt_limited[jid] else None
        self.friction = friction if friction is not None else FrictionParams(0.0, 0.0)
        self.bumper = bumper if (bumper is not None and self._range is not None) else None
        b = self.bumper
        # the laws' constants, as the compiled mode's PARAM holds them (no bumper: engaging at +inf)
        self._fr = (self.friction.coulomb_n, self.friction.breakout_n, self.friction.breakout_velocity_m_s)
        self._bp = ((self._range[1] - b.length_m, b.linear_n_m, b.cubic_n_m3) if b is not None
                    else (math.inf, 0.0, 0.0))
        self._state_size = len(tuple(damper.state_names))
        self._sensing = isinstance(damper, SensingDamper)
        #: A sensing damper: the end force the coupling set each step's law for (F, S, u: force
        #: F + S (v_end - u) at the step's end), checked against the end force it then reports
        #: (_check_switch)
        self._watch_switch = self._sensing
        self._end_law: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
        self._switch_warned = False
        self._accel = None
        if accelerometer is not None:
            try:
                sensor = model.sensor(accelerometer)
            except KeyError:
                raise ParameterError(f"fork coupling: no sensor '{accelerometer}' in the model") from None
            if int(sensor.type[0]) != mujoco.mjtSensor.mjSENS_ACCELEROMETER:
                raise ParameterError(f"fork coupling: sensor '{accelerometer}' is not an accelerometer")
            self._accel = (int(sensor.adr[0]) + 2, int(sensor.objid[0]))
            # step_accel_m_s2's work arrays and views, bound once (it runs every step)
            self._jac_site, self._dq, self._jdq = np.zeros((3, model.nv)), np.zeros(model.nv), np.zeros(3)
            self._qacc, self._site_xmat = data.qacc, data.site_xmat
        self._qvel_start = data.qvel.copy()              # every dof's velocity at the step's start
        if self._sensing and self._accel is None:
            raise ParameterError(f"damper {self.damper_name} reads sensors (sense()), but this fork has no "
                                 f"accelerometer to feed it")
        can = compilable(damper, spring)
        if fast and not can:
            raise ParameterError(f"fork coupling: no compiled mode for {self.damper_name} on "
                                 f"{type(spring).__name__} (only AutoTuningDamper on AirSpring/CoilSpring)")
        self.fast = can if fast is None else bool(fast)
        # views into MuJoCo's arrays, bound once: this runs every physics step
        self._qpos, self._qvel = data.qpos, data.qvel
        self._qfrc, self._damping = data.qfrc_applied, model.dof_damping
        self._dt = float(model.opt.timestep)
        self._spring_force = 0.0
        self._damper_force = 0.0
        self._bumper_force = 0.0
        self._friction_force = 0.0
        self._stop_force = 0.0
        self._sens = 0.0
        #: The damper's optional position stiffness (forksim.damper.protocol), 0 without it.
        self._damper_stiffness = getattr(damper, "position_stiffness_n_m", None)
        self._damper_k = 0.0
        #: The damper's optional predictor (forksim.damper.protocol), None without it.
        self._predict = damper.predict if predicts(damper) else None
        if self._predict is not None and self._damper_stiffness is not None:
            raise ParameterError(f"damper {self.damper_name} has both predict() and position_stiffness_n_m(): "
                                 f"a predicted step already moves the travel, so the stiffness would count twice")
        self._qfrc_constraint = data.qfrc_constraint
        self._advanced = np.zeros(1, dtype=np.int64)  # steps finished (shared with the compiled mode)
        self._fstate = np.zeros(len(FSTATE))           # the coupling's state (shared with the compiled mode)
        self._fstate[FSTATE.rate_prev_m_s] = self.rate_m_s
        self._inverse_mass = inverse_mass(model, data, self.dof)
        self._load_scratch = np.zeros(len(PARAM))       # applied_load's constants, in PARAM's slots
        self._load_scratch[PARAM.lowers_body:PARAM.axis_z + 1] = load_params(model, jid)
        self._xfrc, self._xmat = data.xfrc_applied, data.xmat
        self._compiled = None

    # --- the ride's split step ---------------------------------------------------------------
    def reset(self) -> None:
        """Put the damper at rest at the joint's current travel, and set D for the first step."""
        self._advanced[0] = 0
        self._call("reset", self.damper.reset, self._damper_travel(), time_s=0.0)
        self._update_forces(0.0)
        self._fstate[:] = 0.0                                   # no last step: predict at the rate now
        self._fstate[FSTATE.rate_prev_m_s] = self.rate_m_s
        self._fstate[FSTATE.load_prev_n] = self._fstate[FSTATE.load_prev2_n] = math.nan   # no load history
        self._qvel_start[:] = self.data.qvel
        self._set_force(self.travel_m, self.rate_m_s, compensate=False)

    def step(self, n: int, row: np.ndarray | None) -> None:
        """Between mj_step1 and mj_step2 of step n: finish step n-1 unless finish_step did (its row
        into `row`), then set step n's force. Python mode (the compiled mode runs `fork_step`)."""
        x, v = self.travel_m, self.rate_m_s
        t = n * self._dt
        behind = n > self._advanced[0]
        if behind:
            self._advance(n - 1, x, v)
            self._advanced[0] = n
            self._step_forces(v)
        fs = self._set_force(x, v, compensate=True, time_s=t)
        if behind:
            self._write_row(x, v, fs, row, t)

    def finish_step(self, n: int, row: np.ndarray) -> bool:
        """After step n's mj_step2: its damper advance and row now rather than at the next
        step(n + 1) (a pass's last step, so that a pass's rows are complete; the ride's last step),
        in either mode (the compiled mode's damper state is the damper's own). Nothing if done.
        Returns whether it advanced the damper."""
        if n + 1 <= self._advanced[0]:
            return False
        x, v = self.travel_m, self.rate_m_s
        t = (n + 1) * self._dt
        self._advance(n, x, v)
        self._advanced[0] = n + 1
        self._step_forces(v)
        fs = self._spring_at(x, t)[0]
        self._bumper_force = bumper_law(x, *self._bp)[0]
        self._write_row(x, v, fs, row, t)
        return True

    # --- the whole step (the test stand) ---------------------------------------------------
    def before_step(self) -> None:
        """Before mujoco.mj_step: this step's force, from the damper's and spring's state now (so an
        edit of the damper between steps is seen)."""
        t = float(self.data.time)
        self._update_forces(t)
        self._set_force(self.travel_m, self.rate_m_s, compensate=False, time_s=t)

    def after_step(self, dt_s: float | None = None) -> None:
        """After mujoco.mj_step: one damper advance, then D for the next step."""
        dt = self._dt if dt_s is None else float(dt_s)
        t = float(self.data.time)
        x, v = self.travel_m, self.rate_m_s
        self._advance_dt(dt, t - dt, x, v)
        self._step_forces(v)
        self._spring_force, k = self._spring_at(x, t)
        self._bumper_force, kb = bumper_law(x, *self._bp)
        s = self._prediction(x, v, t)[1]      # what before_step's law will predict (nothing is committed here)
        d_other = self._base_damping + s + (max(k, 0.0) + kb + self._damper_k) * self._dt
        df = friction_law(self._fstate, v, d_other, self._dt, self._inverse_mass, *self._fr, self.applied_load_n)[0]
        self._damping[self.dof] = d_other + df

    # --- the law, in Python ------------------------------------------------------------------
    def _set_force(self, x: float, v: float, *, compensate: bool, time_s: float = 0.0) -> float:
        """set_force's arithmetic, through the spring's Python members. Returns the spring force."""
        fs, k = self._spring_at(x, time_s)
        fb, kb = bumper_law(x, *self._bp)
        self._end_law = None
        fd, s, u = self._prediction(x, v, time_s)
        if self._end_law is None:           # no trapezoid: the law applied is the end force's
            self._end_law = (fd, s, u)
        dt = self._dt
        d_other = self._base_damping + s + (max(k, 0.0) + kb + self._damper_k) * dt
        load = self.applied_load_n
        df, h, delta = friction_law(self._fstate, v, d_other, dt, self._inverse_mass, *self._fr, load)
        d_new = d_other + df
        f = -(fs + fb + fd) + s * u
        if compensate:
            f = f + (float(self._damping[self.dof]) - d_new) * v
        self._damping[self.dof] = d_new
        self._qfrc[self.dof] = f
        _commit_friction(self._fstate, v, df, h, delta, load)
        self._spring_force = fs
        self._bumper_force = fb
        return fs

    def _prediction(self, x: float, v: float, time_s: float) -> tuple[float, float, float]:
        """_prediction's choice through the damper's Python members: (F_hat, S_hat, u_hat) for the
        step starting at (x, v) (module docstring)."""
        if self._predict is None:
            return self._damper_force, self._sens, v
        u = float(predicted_rate(v, float(self._fstate[FSTATE.rate_prev_m_s])))
        fv = 0.0
        crossing = bool(direction_change(u, v))
        if crossing:
            got = self._predicted(x, v, time_s)
            if got is None:
                return self._damper_force, self._sens, v
            fv = got[0]
        got = self._predicted(x, u, time_s)
        if got is None:
            return self._damper_force, self._sens, v
        fd, s = got
        if crossing:
            return fd, float(chord(fd, u, fv, v)), u
        self._end_law = (fd, s, u)          # the predicted end force, before the trapezoid's mean
        fd, s = trapezoid(self._damper_force, fd, s)
        return float(fd), float(s), u

    def _predicted(self, x: float, u: float, time_s: float) -> tuple[float, float] | None:
        """The damper's predicted step from (x, rate) at end rate u: (force, sensitivity), or None."""
        got = self._call("predict", self._predict, self._dt, self._damper_travel(x + u * self._dt), u, time_s=time_s)
        if got is None:
            return None
        try:
            fd, s = got
        except (TypeError, ValueError):
            raise DamperError(self.damper_name, time_s, f"predict() must return (force, sensitivity) or None, "
                              f"got {got!r}") from None
        return self._checked(fd, s, time_s, "predict()'s force", "predict()'s rate sensitivity")

    def _step_forces(self, v_end: float) -> None:
        """The friction and the hard stop's forces over the step that just ended at rate v_end (the
        friction's damping was set for it; MuJoCo's constraint force is that step's until the next
        mj_step2)."""
        self._friction_force = float(self._fstate[FSTATE.friction_damping_n_s_m]) * v_end
        self._stop_force = -float(self._qfrc_constraint[self.dof])

    def _spring_at(self, x: float, time_s: float) -> tuple[float, float]:
        try:
            return float(self.spring.force_n(x)), float(self.spring.stiffness_n_m(x))
        except SimulationDiverged as e:  # the spring does not know the time: add it
            raise SimulationDiverged(time_s, e.cause, component="spring") from None

    def _advance(self, n: int, x: float, v: float) -> None:
        self._advance_dt(self._dt, n * self._dt, x, v)

    def _advance_dt(self, dt: float, t0: float, x: float, v: float) -> None:
        """One damper advance over [t0, t0 + dt] ending at (x, v): sensed first, outputs checked."""
        t = t0 + dt
        d = self.damper
        if self._sensing:
            self._call("sense", d.sense, Sensors(t_s=t0, axle_accel_m_s2=self.step_accel_m_s2(dt)), time_s=t)
            self._qvel_start[:] = self._qvel
        self._call("advance", d.advance, dt, self._damper_travel(x), v, time_s=t)
        self._update_forces(t)
        if self._watch_switch:
            self._check_switch(v, t)

    def _check_switch(self, v: float, time_s: float) -> None:
        """Warn once a ride where a sensing damper reports an end force far above the one the
        step's law set for its end (the last step's force, or the predicted one, linearised to this
        step's end rate: exact for a damper that keeps its law, to second order in the rate change
        for a curved one). A law switched in sense() is the law of that step's advance(), while the
        step's force was set before it: the row then logs a force no step applied, and a peak reads
        it (docs/fork.md, section 4, Sensing). A switch that lowers the force (a lockout opening)
        logs less than was applied and inflates no peak: not warned."""
        fd, s, u = self._end_law
        applied = fd + s * (v - u)
        gap = abs(self._damper_force) - abs(applied)
        # chosen: half the applied force and at least 200 N (2/3 of the fork's static load): a
        # curved law's second-order term stays far below that over one step of a ride
        if not self._switch_warned and gap > max(0.5 * abs(applied), 200.0):
            self._switch_warned = True
            logging.getLogger(__name__).warning(
                "damper %s at t = %.4f s: reports %.0f N at the step's end, but the step applied %.0f N (a law "
                "switched in sense() acts from the next step; keep its force continuous across the switch, "
                "docs/fork.md section 4, Sensing)", self.damper_name, time_s, self._damper_force, applied)

    def _update_forces(self, time_s: float) -> None:
        fd = self._call("force_n", self.damper.force_n, time_s=time_s)
        s = self._call("rate_sensitivity_n_s_m", self.damper.rate_sensitivity_n_s_m, time_s=time_s)
        self._damper_force, self._sens = self._checked(fd, s, time_s)
        if self._damper_stiffness is not None:
            kd = self._call("position_stiffness_n_m", self._damper_stiffness, time_s=time_s)
            try:
                kd = float(kd)
            except (TypeError, ValueError):
                kd = math.nan
            if not (math.isfinite(kd) and kd >= 0.0):
                raise DamperError(self.damper_name, time_s, f"position_stiffness_n_m() must return a finite "
                                  f"number >= 0, got {kd!r}")
            self._damper_k = kd

    def _checked(self, fd, s, time_s: float, force_name: str = "force_n()",
                 sens_name: str = "rate_sensitivity_n_s_m()") -> tuple[float, float]:
        """A damper's force and rate sensitivity as floats: numbers, the force finite, the sensitivity
        finite and >= 0, or the error naming the damper, the member that gave them and the time."""
        try:
            if isinstance(fd, NOT_NUMBERS) or isinstance(s, NOT_NUMBERS):
                raise TypeError     # float("12") and float(True) succeed: a text or a flag is no force
            fd, s = float(fd), float(s)
        except (TypeError, ValueError):
            raise DamperError(self.damper_name, time_s, f"{force_name} and {sens_name} must return numbers, got "
                              f"{fd!r} and {s!r}") from None
        if not math.isfinite(fd) or abs(fd) > MAX_DAMPER_FORCE_N:
            raise SimulationDiverged(time_s, f"{self.damper_name}: {force_name} is {fd!r} N"
                                     + ("" if not math.isfinite(fd) else f", beyond any fork's ({MAX_DAMPER_FORCE_N:g} N)"),
                                     component="damper")
        if not (s >= 0.0 and math.isfinite(s)):
            raise SimulationDiverged(time_s, f"{self.damper_name}: {sens_name} is {s!r} (must be finite and >= 0)",
                                     component="damper")
        return fd, s

    def _write_row(self, x: float, v: float, fs: float, row: np.ndarray | None, time_s: float) -> None:
        if row is None:
            return
        fd = self._damper_force
        row[FORK.travel_m] = x
        row[FORK.rate_m_s] = v
        row[FORK.spring_force_n] = fs
        row[FORK.damper_force_n] = fd
        row[FORK.friction_force_n] = self._friction_force
        row[FORK.bumper_force_n] = self._bumper_force
        row[FORK.stop_force_n] = self._stop_force
        row[FORK.force_n] = fs + fd + self._friction_force + self._bumper_force + self._stop_force
        row[FORK.spring_energy_j] = self._spring_energy(x) + self.bumper_energy_j(x)
        state = self._call("state", self.damper.state, time_s=time_s)
        try:
            state = np.asarray(state, dtype=float)
        except (TypeError, ValueError):
            raise DamperError(self.damper_name, time_s, "state() must return numbers") from None
        if state.shape != (self._state_size,):
            raise DamperError(self.damper_name, time_s, f"state() returned {state.size} values (shape "
                              f"{state.shape}), state_names names {self._state_size}")
        row[N_FORK_FIELDS:N_FORK_FIELDS + self._state_size] = state

    def _call(self, what: str, fn, *args, time_s: float):
        """A damper member called from the ride: its failures name the damper and the time."""
        try:
            return fn(*args)
        except SimulationDiverged as e:
            raise SimulationDiverged(time_s, e.cause, component="damper") from None
        except DamperError:
            raise
        except ForksimError as e:
            raise DamperError(self.damper_name, time_s, f"{what}() failed: {e}") from e
        except (Exception, SystemExit) as e:  # a user's plugin: one line, not its traceback (a sys.exit()
            # in it too: it would end the ride with its own status and no word; Ctrl-C stays Ctrl-C)
            raise DamperError(self.damper_name, time_s, f"{what}() raised {type(e).__name__}: {e}") from e

    def _damper_travel(self, x: float | None = None) -> float:
        x = self.travel_m if x is None else x
        if self._range is not None:
            x = min(max(x, self._range[0]), self._range[1])
        return x

    # --- sensors -------------------------------------------------------------------------
    def axle_accel_m_s2(self) -> float:
        """The accelerometer's reading along the slide axis with gravity added back: the axle's
        acceleration toward compression, at the start of the step about to be advanced (MuJoCo
        computes acceleration sensors in mj_step2, for the state the step started from). It is
        MuJoCo's continuous-time acceleration: under implicitfast the velocity step also carries
        the implicitly integrated joint damping, so at hard hits on a locked fork the discrete
        step's mean acceleration is ~15 % lower (tests/bike/test_ride_sensing.py). The gravity
        term uses the site's current axis, rotated since by the frame's rate times dt (~0.02
        m/s^2 at 2 rad/s)."""
        adr, site = self._accel
        z = self.data.site_xmat[site]
        g = self.model.opt.gravity
        return float(self.data.sensordata[adr] + g[0] * z[2] + g[1] * z[5] + g[2] * z[8])

    def step_accel_m_s2(self, dt_s: float) -> float:
        """The axle's mean acceleration along the slide axis over the step just ridden (its velocity's
        change over the step / dt_s, toward compression), what a sensing damper is given: the
        accelerometer's reading (axle_accel_m_s2) with the velocity step's implicit part added,
        z . J_site (dqvel / dt - qacc), J_site the sensor site's translational Jacobian and qacc
        MuJoCo's continuous-time acceleration the reading was computed from. The step's velocity
        change is what the ride's trajectory does: under implicitfast it also carries the joint
        damping integrated implicitly, large when the fork locks (D = S + K dt), so at the hits the
        reading overstates it by up to twice at 1 ms and by less at finer steps, a step-dependent
        bias that moved the electronic damper's trigger by a sample (docs/convergence.md). The
        difference is taken with the site's Jacobian and axis as they are now (the step's start or
        end: O(dt) on a correction that is itself O(D dt / m)); it follows the finite difference of
        the axle's velocity to 0.25 % RMS (tests/bike/test_ride_sensing.py). The ride's forces over
        the step are its start state's, so this is the acceleration at the step's start as the
        trajectory takes it (what forksim.damper.electronic reads as its reading at t_s)."""
        site = self._accel[1]
        mujoco.mj_jacSite(self.model, self.data, self._jac_site, None, site)
        dq, jdq, z = self._dq, self._jdq, self._site_xmat[site]
        np.subtract(self._qvel, self._qvel_start, out=dq)
        dq /= dt_s
        dq -= self._qacc                                     # the step's implicit part, per dof
        np.dot(self._jac_site, dq, out=jdq)                  # ... at the site, world frame
        return self.axle_accel_m_s2() + float(z[2] * jdq[0] + z[5] * jdq[1] + z[8] * jdq[2])

    # --- the compiled mode ---------------------------------------------------------------------
    def compiled(self) -> CompiledFork:
        """The bundle the compiled kernels take (fast = 0 in Python mode), bound once."""
        if self._compiled is None and not self.fast:
            self._compiled = inactive_compiled_fork()
        if self._compiled is None:
            params = np.zeros(len(PARAM))
            params[PARAM.base_damping_n_s_m], params[PARAM.timestep_s] = self._base_damping, self._dt
            params[PARAM.range_lo_m], params[PARAM.range_hi_m] = self._range or (-math.inf, math.inf)
            params[PARAM.qpos_adr], params[PARAM.dof_adr] = self.qpos_adr, self.dof
            if len(tuple(self.damper.state_names)) != N_LOGGED:
                raise TypeError("AutoTuningDamper's state layout changed")
            buf, trial, P, tab, nsub, lo, hi = self.damper.compiled_parts()
            params[PARAM.substeps], params[PARAM.stroke_lo_m], params[PARAM.stroke_hi_m] = nsub, lo, hi
            params[PARAM.fast] = 1.0
            (params[PARAM.friction_coulomb_n], params[PARAM.friction_breakout_n],
             params[PARAM.friction_breakout_m_s]) = self._fr
            params[PARAM.bumper_engage_m], params[PARAM.bumper_linear_n_m], params[PARAM.bumper_cubic_n_m3] = self._bp
            params[PARAM.inverse_mass_1_kg] = self._inverse_mass
            params[PARAM.lowers_body:PARAM.axis_z + 1] = self._load_scratch[PARAM.lowers_body:PARAM.axis_z + 1]
            self._compiled = _new_compiled_fork(params, np.array(self.spring.compiled_law()), buf, P, tab,
                                                self._advanced, self._fstate, trial)
        return self._compiled

    def error(self, status: int, n: int) -> SimulationDiverged:
        """The SimulationDiverged the Python mode would raise for fork_step's status at step n."""
        t = n * self._dt
        x, v = self.travel_m, self.rate_m_s
        cause, component = f"fork step status {status}", "damper"
        try:
            if status == SPRING_BAD:
                component = "spring"
                self.spring.force_n(x)
            elif status == TRAVEL_BAD:
                self.damper.advance(self._dt, self._damper_travel(x), v)   # refuses the travel in its own words
            elif status == NOT_CONVERGED:
                raise self.damper.convergence_error(self._damper_travel(x), v)
        except SimulationDiverged as e:
            cause = e.cause
        return SimulationDiverged(t, cause, component=component)

    # --- for logging ---------------------------------------------------------------
    @property
    def travel_m(self) -> float:
        return float(self._qpos[self.qpos_adr])

    @property
    def rate_m_s(self) -> float:
        return float(self._qvel[self.dof])

    @property
    def spring_force_n(self) -> float:
        """Spring force at the travel the last force was set for (positive resists compression)."""
        return self._spring_force

    @property
    def damper_force_n(self) -> float:
        """Damper force at the end of the last step."""
        return self._damper_force

    @property
    def friction_force_n(self) -> float:
        """Seal friction force over the last step (positive resists compression)."""
        return self._friction_force

    @property
    def bumper_force_n(self) -> float:
        """Bottom-out bumper force at the travel the last force was set for."""
        return self._bumper_force

    @property
    def stop_force_n(self) -> float:
        """The hard stop's (MuJoCo joint limit's) force over the last step."""
        return self._stop_force

    @property
    def applied_load_n(self) -> float:
        """The applied load on the lowers along the slide axis now (applied_load: xfrc_applied of
        the bodies the joint carries, positive toward compression)."""
        return float(applied_load(self._load_scratch, self._xfrc, self._xmat))

    @property
    def bumper_engage_m(self) -> float:
        """Travel where the bumper engages (inf: no bumper)."""
        return self._bp[0]

    def bumper_energy_j(self, travel_m: float) -> float:
        """Energy stored in the bumper at `travel_m` (the compiled mode's arithmetic, in Python)."""
        return bumper_energy(travel_m - self._bp[0], self._bp[1], self._bp[2])

    def _spring_energy(self, x: float) -> float:
        energy = getattr(self.spring, "energy_j", None)
        if energy is None:
            return math.nan
        try:
            return float(energy(x))
        except SimulationDiverged:
            return math.nan

    @property
    def force_n(self) -> float:
        """Total axial force: spring + damper + friction + bumper + hard stop, positive resisting
        compression (spring and bumper at the travel of the last force set, friction and stop over
        the last step)."""
        return (self._spring_force + self._damper_force + self._friction_force + self._bumper_force
                + self._stop_force)
