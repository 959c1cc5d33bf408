"""Fork benchmarks: passive damper advance cost, the coupling's overhead on the test stand, and
the coupling's two modes per 1 ms step (the auto-tuning damper on the air spring, the
benchmark's fork motion from bench_damper): the compiled mode's `fork_step` from compiled code
(what the ride's kernel pays: coupling law with the damper's predicted step, spring law, damper step,
the /fork + /damper row) against the damper's two steps alone (the predicted one, then the real
one warm-started from it, as the coupling takes them) and one cold damper step, and the Python
mode's `ForkCoupling.step`."""

from __future__ import annotations

import math
import time

import mujoco
import numba
import numpy as np

from bench_damper import _fork_motion
from forksim import resources
from forksim.damper.auto import AutoTuningDamper
from forksim.damper.integrate import advance_buffer, advance_from_prediction, predict_buffer
from forksim.fork import coupling as fc
from forksim.fork.registry import make_damper
from forksim.fork.rig import StandRig
from forksim.fork.springs import air_spring_for_sag

_SLIDE = """<mujoco><option timestep="0.001" integrator="implicitfast"/><worldbody><body name="lower">
<joint name="fork" type="slide" axis="0 0 1" range="0 0.16"/><inertial pos="0 0 0" mass="3" diaginertia="1 1 1"/>
</body></worldbody></mujoco>"""


@numba.njit
def _fork_steps(fork, xs, vs, qpos, qvel, damping, qfrc, qfrc_constraint, xfrc, xmat, rows):
    for i in range(xs.shape[0]):
        qpos[0] = xs[i]
        qvel[0] = vs[i]
        if fc.fork_step(fork, i, qpos, qvel, damping, qfrc, qfrc_constraint, xfrc, xmat, rows) != fc.OK:
            return False
    return True


@numba.njit
def _damper_steps(buf, xs, vs, P, tab):
    for i in range(xs.shape[0]):
        if not advance_buffer(buf, 1e-3, xs[i], vs[i], 1, P, tab):
            return False
    return True


@numba.njit
def _damper_pairs(buf, trial, xs, vs, P, tab):
    """The coupling's damper work per step: the predicted step at u_hat = 2 v_n - v_{n-1} (from the
    travel now), then the real step to (xs[i], vs[i]) from it."""
    v, v_prev = 0.0, 0.0
    for i in range(xs.shape[0]):
        x = xs[i - 1] if i else xs[0]
        u = 2.0 * v - v_prev
        predict_buffer(buf, trial, 1e-3, x + u * 1e-3, u, 1, P, tab)
        if not advance_from_prediction(buf, trial, 1e-3, xs[i], vs[i], 1, P, tab):
            return False
        v_prev, v = v, vs[i]
    return True


def _modes(n: int, reps: int) -> list[dict]:
    """us per step: compiled fork_step, the damper's two steps alone, one cold damper step, the
    Python mode's step."""
    xs, vs = _fork_motion(n, 1e-3)
    m = mujoco.MjModel.from_xml_string(_SLIDE)
    d = mujoco.MjData(m)
    damper = AutoTuningDamper()
    c = fc.ForkCoupling(m, d, "fork", damper, air_spring_for_sag(damper=damper))
    fork = c.compiled()
    buf, trial, P, tab, *_ = damper.compiled_parts()
    rows = np.zeros((n, fc.N_FORK_FIELDS + len(damper.state_names)))

    def reset():   # the damper at rest at the motion's first travel, no step finished yet
        d.qpos[0], d.qvel[0] = xs[0], 0.0
        c.reset()

    reset()
    start = buf.copy()

    def compiled():
        reset()
        assert _fork_steps(fork, xs, vs, d.qpos, d.qvel, m.dof_damping, d.qfrc_applied, d.qfrc_constraint,
                           d.xfrc_applied, d.xmat, rows)

    def pairs():
        buf[:] = start
        trial[:] = 0.0
        assert _damper_pairs(buf, trial, xs, vs, P, tab)

    def alone():
        buf[:] = start
        assert _damper_steps(buf, xs, vs, P, tab)

    def python():
        reset()
        for i in range(n):
            d.qpos[0], d.qvel[0] = xs[i], vs[i]
            c.step(i, rows[i - 1] if i else None)

    best = {"compiled": math.inf, "pairs": math.inf, "alone": math.inf, "python": math.inf}
    for fn in (compiled, pairs, alone, python):
        fn()
    for _ in range(reps):
        for name, fn in (("compiled", compiled), ("pairs", pairs), ("alone", alone), ("python", python)):
            t0 = time.process_time()
            fn()
            best[name] = min(best[name], time.process_time() - t0)
    us = {k: v / n * 1e6 for k, v in best.items()}
    return [{"name": "ForkCoupling compiled mode: fork_step per 1 ms step (law + spring + damper + row)",
             "value": us["compiled"], "unit": "us"},
            {"name": "  of which the damper's two steps (predict_buffer + advance_from_prediction)",
             "value": us["pairs"], "unit": "us"},
            {"name": "  coupling law, spring law and the row", "value": us["compiled"] - us["pairs"], "unit": "us"},
            {"name": "one cold damper step (advance_buffer), for scale", "value": us["alone"], "unit": "us"},
            {"name": "ForkCoupling Python mode: step() per 1 ms step (same damper)", "value": us["python"],
             "unit": "us"}]


def _per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for i in range(n):
        fn(i)
    return (time.perf_counter() - t0) / n * 1e6


def run(quick: bool) -> list[dict]:
    n = 5_000 if quick else 50_000
    rows = _modes(2000, 5 if quick else 40)
    for spec in ("linear", "two-stage", "lockout", "auto"):
        d = make_damper(spec)
        d.reset(0.03)
        # a fork moving: 20 mm at 3 Hz about sag, rate at the step's end
        def adv(i, d=d):
            t = i * 1e-3
            d.advance(1e-3, 0.03 + 0.02 * math.sin(18.85 * t), 0.377 * math.cos(18.85 * t))
        rows.append({"name": f"{spec} damper advance per 1 ms step", "value": _per_call_us(adv, n), "unit": "us"})
    # bare MuJoCo step of the stand vs the stand with coupling + tyre
    m = mujoco.MjModel.from_xml_path(str(resources.model_xml("rig")))
    dd = mujoco.MjData(m)
    rows.append({"name": "bare mj_step of the rig", "value": _per_call_us(lambda i: mujoco.mj_step(m, dd), n),
                 "unit": "us"})
    for spec in ("two-stage", "lockout"):
        damper = make_damper(spec)
        rig = StandRig(damper, air_spring_for_sag(damper=damper))
        rig.place(0.0, -0.3)  # a drop: the fork works
        rows.append({"name": f"rig step with {spec} fork (coupling + tyre + damper)",
                     "value": _per_call_us(lambda i: rig.step(), min(n, 1500)), "unit": "us"})
    return rows
