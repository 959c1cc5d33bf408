"""The ride's speed on a pinned benchmark ride: real-time factor of the logged ride, the cost per
step of the fork (coupling + damper) and of logging over a bare MuJoCo loop of the same model,
and the first ride on a fresh install (numba compiling every kernel).

The benchmark ride (`PINNED`) is defined here, its course written out in full, so that edits to
the shipped presets or the defaults do not move it: the mixed-trail course of 2026-12 (class C
ground, climb, two square edges, a rock garden, a descent, a 0.5 m drop), the auto-tuning damper
on the air spring, 60 s at 5 m/s, standing, 3-D. (Physics changes still change its trajectory;
what it measures is the cost of a step.)

The bare loop is the same compiled bike + rider without the fork's step: it runs the same
kernel (forksim.bike.kernel.pre_step: tyres, control, forces, telemetry rows) on the same Step
bundle with the fork left out, since without tyres the bike cannot stand, and writes no log. Its
fork is the ride's own fork forces replayed: the unlogged ride's fork step leaves two numbers a
step in MuJoCo (the fork dof's qfrc_applied and dof_damping, forksim.fork.coupling's law), one
recording ride keeps them, and the bare loop writes them back after each pre_step. So it rides
the unlogged ride's trajectory bit for bit (checked: the same final state), and the tyres and the
rider's control do the very work they do in the ride. The two writes' own cost is measured by a
copy of the loop that writes each twice (idempotent: the same trajectory) and taken off. So

    fork step + damper  = unlogged ride - (replayed bare loop - its writes)   (target <= 2.5 us a step)
    logging             = logged ride - unlogged ride                          (target <= 3 us a step)

Where the fork's figure goes: the same compiled fork step (forksim.fork.coupling.fork_step) on
the ride's own recorded inputs (travel, rate, hard-stop force, the tyre's xfrc_applied and the
body frames at each step), first alone in one compiled loop, then with a MuJoCo step of a second
copy of the model between calls (the loop without the fork step taken off). The replay leaves
the ride's /fork rows bit for bit (checked), so both do the ride's very damper work; the
difference is what the same code costs in place, among MuJoCo's code and data.

A second bare loop, the fork as a native MuJoCo linear spring-damper (joint stiffness and damping
near the air spring's rate at sag), rides its own trajectory; the fork's cost over it is printed
as a cross-check (how much a different trajectory moves the tyres' and the control's cost).

per step of the stepping loop (setup excluded: the model, terrain and bundles are built before
the clock starts, for both; the log's final flush and close are outside it too), summed over the
passes of BLOCK_STEPS steps from each pass's least CPU time over the rounds (each round rides the
same simulated seconds, so a busy machine is filtered second by second); the real-time factor
(target >= 40x) is of the whole logged ride, setup included, best round. Times are CPU time of
this process (the simulation is single-threaded), `rounds` interleaved rounds (ride, unlogged
ride, bare loop, ride, ...) in one run: the machine is shared and interference only ever adds
time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import mujoco
import numba
import numpy as np

from forksim.bike import kernel as kn
from forksim.bike.config import RideConfig
from forksim.bike.logpump import BLOCK_STEPS
from forksim.bike.ride import RideRun, load_kernels, run_ride
from forksim.bike.setup import Ride
from forksim.bike.telemetry import FORK_FIELDS
from forksim.fork import coupling as fc
from forksim.terrain import parse_spec

PINNED_TERRAIN = {
    "name": "bench-mixed-trail", "length_m": 340.0, "run_in_m": 10.0, "run_out_m": 20.0, "dx_m": 0.005,
    "roughness": {"iso_class": "C", "n_min_cycles_m": 0.05, "n_max_cycles_m": 10.0, "taper_m": 2.0},
    "features": [
        {"kind": "climb", "at_m": 30.0, "length_m": 60.0, "grade_pct": 6.0, "transition_m": 2.0},
        {"kind": "square_edge", "at_m": 110.0, "height_m": 0.08, "length_m": 1.0},
        {"kind": "rock_garden", "at_m": 130.0, "length_m": 35.0, "iso_class": "E", "taper_m": 2.0,
         "rocks_per_m": 0.8, "rock_height_m": [0.03, 0.08], "rock_length_m": [0.15, 0.40], "rock_shape": "mixed"},
        {"kind": "square_edge", "at_m": 185.0, "height_m": 0.05, "length_m": 1.0},
        {"kind": "descent", "at_m": 200.0, "length_m": 40.0, "grade_pct": 5.0, "transition_m": 2.0},
        {"kind": "drop", "at_m": 260.0, "height_m": 0.5, "landing_grade_pct": 20.0, "landing_length_m": 4.0},
    ],
}
PINNED_FIELDS = dict(seed=0, fork="auto", params=None, spring="air", sag_fraction=0.25, travel_m=0.120,
                     rider_mass_kg=75.0, posture="standing", cadence_rpm=85.0, power_w=150.0, speed_m_s=5.0,
                     duration_s=60.0, dt_s=0.001, planar=False, start_x_m=2.0)
#: The bare loop's native fork: the air spring's rate near sag and the passive linear damper's rate.
NATIVE_FORK = (9000.0, 1200.0)


def pinned_config(duration_s: float | None = None) -> RideConfig:
    """The benchmark ride (optionally shorter)."""
    fields = dict(PINNED_FIELDS)
    if duration_s is not None:
        fields["duration_s"] = duration_s
    return RideConfig(terrain=parse_spec(PINNED_TERRAIN, source="benchmarks/bench_ride.py"), **fields)


def _native_loop_cpu(cfg: RideConfig) -> tuple[float, list[float]]:
    """CPU s of the native-fork bare loop's steps (set up first, untimed), and of each pass of
    BLOCK_STEPS."""
    ride = Ride(cfg, native_fork=NATIVE_FORK)
    m, d, n_steps = ride.model, ride.data, cfg.n_steps
    rows = np.zeros((n_steps, kn.N_KCOLS))
    bundle = ride.step_bundle(rows, np.zeros((1, 1)))
    load_kernels(bundle)
    pre, step1, step2 = kn.pre_step, mujoco.mj_step1, mujoco.mj_step2
    passes = []
    c0 = time.process_time()
    for n0 in range(0, n_steps, BLOCK_STEPS):
        p0 = time.process_time()
        for n in range(n0, min(n0 + BLOCK_STEPS, n_steps)):
            step1(m, d)
            if pre(n, bundle) != kn.OK:
                raise RuntimeError(f"bare loop stopped at step {n}")
            step2(m, d)
        passes.append(time.process_time() - p0)
    return time.process_time() - c0, passes


def _fork_dof(ride: Ride) -> int:
    return int(ride.model.joint("fork").dofadr[0])


def record_fork_forces(cfg: RideConfig, inputs: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ride's stepping loop (RideRun's, compiled fork, no log), untimed, keeping after each
    pre_step the fork dof's qfrc_applied and dof_damping: (forces, dampings, final qpos). With
    `inputs` (a dict), also what each step's fork_step read and the ride's /fork rows, into it
    (_fork_in_place_cpu's replay)."""
    ride = Ride(cfg)
    coupling = ride.make_coupling(fast=True)
    m, d, n_steps = ride.model, ride.data, cfg.n_steps
    dof = _fork_dof(ride)
    rows = np.zeros((n_steps, kn.N_KCOLS))
    fork_rows = np.zeros((n_steps, len(FORK_FIELDS) + len(ride.damper.state_names)))
    bundle = ride.step_bundle(rows, fork_rows, fork=coupling.compiled())
    load_kernels(bundle)
    force, damping = np.zeros(n_steps), np.zeros(n_steps)
    keep = inputs is not None
    if keep:
        qa = int(m.joint("fork").qposadr[0])
        inputs.update(x=np.zeros(n_steps), v=np.zeros(n_steps), stop=np.zeros(n_steps),
                      xfrc=np.zeros((n_steps,) + d.xfrc_applied.shape), xmat=np.zeros((n_steps,) + d.xmat.shape))
    for n0 in range(0, n_steps, BLOCK_STEPS):
        end = min(n0 + BLOCK_STEPS, n_steps)
        for n in range(n0, end):
            mujoco.mj_step1(m, d)
            if keep:
                inputs["x"][n], inputs["v"][n] = d.qpos[qa], d.qvel[dof]
                inputs["stop"][n], inputs["xmat"][n] = d.qfrc_constraint[dof], d.xmat
            if kn.pre_step(n, bundle) != kn.OK:
                raise RuntimeError(f"recording ride stopped at step {n}")
            force[n], damping[n] = d.qfrc_applied[dof], m.dof_damping[dof]
            if keep:
                inputs["xfrc"][n] = d.xfrc_applied
            mujoco.mj_step2(m, d)
        coupling.finish_step(end - 1, fork_rows[end - 1])   # as RideRun does at a pass's end
    if keep:   # the state the last step reached, which its row's finish read
        inputs["rows"], inputs["x_end"], inputs["v_end"] = fork_rows, d.qpos[qa], d.qvel[dof]
    return force, damping, d.qpos.copy()


@numba.njit
def _fork_steps(fork, qa, dof, x, v, stop, xfrc, xmat, qpos, qvel, damping, qfrc, qc, rows, n0, n1, take):
    """fork_step over steps [n0, n1) on the recorded inputs (take: False = the loop alone)."""
    for i in range(n0, n1):
        qpos[qa], qvel[dof], qc[dof] = x[i], v[i], stop[i]
        if take and fc.fork_step(fork, i, qpos, qvel, damping, qfrc, qc, xfrc[i], xmat[i], rows) != fc.OK:
            return False
    return True


def _fork_in_place_cpu(cfg: RideConfig, inputs: dict, mode: str) -> list[float]:
    """CPU s of each pass of the ride's fork steps replayed from `inputs` (record_fork_forces):
    mode "alone" (one compiled loop a pass), "between" (a MuJoCo step of a second copy of the model,
    then one step's compiled call) or "between-bare" (the same without the fork step)."""
    ride = Ride(cfg)
    m, d, n_steps = ride.model, ride.data, cfg.n_steps
    coupling = ride.make_coupling(fast=True)
    fork = coupling.compiled()
    other = Ride(cfg)
    om, od = other.model, other.data
    qa, dof = int(m.joint("fork").qposadr[0]), _fork_dof(ride)
    qc = np.zeros(m.nv)
    rows = np.zeros_like(inputs["rows"])
    args = (inputs["x"], inputs["v"], inputs["stop"], inputs["xfrc"], inputs["xmat"], d.qpos, d.qvel,
            m.dof_damping, d.qfrc_applied, qc, rows)
    take = mode != "between-bare"
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    passes = []
    for n0 in range(0, n_steps, BLOCK_STEPS):
        end = min(n0 + BLOCK_STEPS, n_steps)
        p0 = time.process_time()
        if mode == "alone":
            ok = _fork_steps(fork, qa, dof, *args, n0, end, take)
        else:
            ok = True
            for n in range(n0, end):
                step1(om, od)
                step2(om, od)
                ok = _fork_steps(fork, qa, dof, *args, n, n + 1, take) and ok
        passes.append(time.process_time() - p0)
        if not ok:
            raise RuntimeError(f"the replayed fork step failed in the pass from step {n0}")
        if take:    # as RideRun does at a pass's end: the step's end state is the next step's start
            d.qpos[qa], d.qvel[dof] = ((inputs["x"][end], inputs["v"][end]) if end < n_steps
                                       else (inputs["x_end"], inputs["v_end"]))
            coupling.finish_step(end - 1, rows[end - 1])
    if take and not np.array_equal(rows, inputs["rows"]):
        raise RuntimeError("the replayed fork steps left the ride's /fork rows")
    return passes


def _replayed_loop_cpu(cfg: RideConfig, force: np.ndarray, damping: np.ndarray,
                       twice: bool) -> tuple[list[float], np.ndarray]:
    """CPU s of each pass of the bare loop replaying the recorded fork forces (each written twice
    when `twice`), and its final qpos."""
    ride = Ride(cfg)
    m, d, n_steps = ride.model, ride.data, cfg.n_steps
    dof = _fork_dof(ride)
    bundle = ride.step_bundle(np.zeros((n_steps, kn.N_KCOLS)), np.zeros((1, 1)))
    load_kernels(bundle)
    pre, step1, step2 = kn.pre_step, mujoco.mj_step1, mujoco.mj_step2
    qfrc, dof_damping = d.qfrc_applied, m.dof_damping
    passes = []
    for n0 in range(0, n_steps, BLOCK_STEPS):
        steps = range(n0, min(n0 + BLOCK_STEPS, n_steps))
        p0 = time.process_time()
        # two copies of the loop, not a branch or an inner loop per step: the difference between
        # them must be the second pair of writes alone
        if twice:
            for n in steps:
                step1(m, d)
                if pre(n, bundle) != kn.OK:
                    raise RuntimeError(f"bare loop stopped at step {n}")
                qfrc[dof] = force[n]
                dof_damping[dof] = damping[n]
                qfrc[dof] = force[n]
                dof_damping[dof] = damping[n]
                step2(m, d)
        else:
            for n in steps:
                step1(m, d)
                if pre(n, bundle) != kn.OK:
                    raise RuntimeError(f"bare loop stopped at step {n}")
                qfrc[dof] = force[n]
                dof_damping[dof] = damping[n]
                step2(m, d)
        passes.append(time.process_time() - p0)
    return passes, d.qpos.copy()


def _ride_cpu(cfg: RideConfig, logged: bool) -> tuple[float, float, list[float], np.ndarray]:
    """(CPU s of the whole ride, setup and closing the log included; CPU s of its stepping loop,
    RideRun.stepping_cpu_s: the passes and their log pumps; each pass's CPU s; the final qpos)."""
    with tempfile.TemporaryDirectory(prefix="forksim-bench-") as tmp:
        path = os.path.join(tmp, "bench.mcap") if logged else None
        c0 = time.process_time()
        run = RideRun(Ride(cfg), log_path=path, progress=False)
        run.run()
        total = time.process_time() - c0
    return total, run.stepping_cpu_s, run.pass_cpu_s, run.ride.data.qpos.copy()


def first_ride_s() -> tuple[float, float]:
    """(wall s, CPU s) of `forksim ride --duration-s 2` in a fresh process with an empty numba
    cache: what a fresh install's first ride costs, compiling every kernel it uses."""
    with tempfile.TemporaryDirectory(prefix="forksim-bench-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        before = os.times()
        w0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "forksim", "ride", "--duration-s", "2", "--no-progress",
                        "--out", os.path.join(cache, "first.mcap")], env=env, check=True,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - w0
        after = os.times()
    return wall, (after.children_user - before.children_user) + (after.children_system - before.children_system)


def run(quick: bool) -> list[dict]:
    duration = 10.0 if quick else PINNED_FIELDS["duration_s"]
    rounds = 2 if quick else 5
    run_ride(pinned_config(0.2), progress=False)  # load the compiled kernels once
    cfg = pinned_config(duration)
    n = cfg.n_steps
    inputs: dict = {}
    force, damping, _ = record_fork_forces(cfg, inputs)
    best = dict(logged=np.inf, logged_loop=np.inf, unlogged_loop=np.inf, native=np.inf)
    # per pass of steps, the least CPU any round took: the same simulated second in every round,
    # so interference (a shared machine) is filtered second by second rather than ride by ride
    passes = dict(logged=None, unlogged=None, replayed=None, replayed_twice=None, native=None,
                  alone=None, between=None, between_bare=None)

    def keep(name, p):
        passes[name] = np.array(p) if passes[name] is None else np.minimum(passes[name], p)

    for _ in range(rounds):
        total, loop, p, _ = _ride_cpu(cfg, logged=True)
        best["logged"], best["logged_loop"] = min(best["logged"], total), min(best["logged_loop"], loop)
        keep("logged", p)
        _, loop, p, ride_end = _ride_cpu(cfg, logged=False)
        best["unlogged_loop"] = min(best["unlogged_loop"], loop)
        keep("unlogged", p)
        for twice in (False, True):
            p, bare_end = _replayed_loop_cpu(cfg, force, damping, twice)
            if not np.array_equal(bare_end, ride_end):
                raise RuntimeError("the replayed bare loop left the ride's trajectory")
            keep("replayed_twice" if twice else "replayed", p)
        loop, p = _native_loop_cpu(cfg)
        best["native"] = min(best["native"], loop)
        keep("native", p)
        for mode in ("alone", "between", "between-bare"):
            keep(mode.replace("-", "_"), _fork_in_place_cpu(cfg, inputs, mode))
    us = {k: v / n * 1e6 for k, v in best.items()}
    per_pass = {k: float(np.sum(v)) / n * 1e6 for k, v in passes.items()}
    writes_us = per_pass["replayed_twice"] - per_pass["replayed"]
    bare_us = per_pass["replayed"] - writes_us
    fork_us = per_pass["unlogged"] - bare_us
    log_us = per_pass["logged"] - per_pass["unlogged"]
    rows = [
        {"name": f"pinned ride ({duration:g} s, auto fork, 3-D, logged): real-time factor (CPU, incl. setup)",
         "value": duration / best["logged"], "unit": "x"},
        {"name": "logged ride: CPU per step (loop; best round / sum of best passes)", "value": us["logged_loop"],
         "unit": "us"},
        {"name": "  sum of best passes", "value": per_pass["logged"], "unit": "us"},
        {"name": "unlogged ride: CPU per step (loop; best round)", "value": us["unlogged_loop"], "unit": "us"},
        {"name": "  sum of best passes", "value": per_pass["unlogged"], "unit": "us"},
        {"name": "bare loop (the ride's fork forces replayed, its trajectory): CPU per step (best passes)",
         "value": per_pass["replayed"], "unit": "us"},
        {"name": "  its two writes a step (the loop writing each twice, less once)", "value": writes_us, "unit": "us"},
        {"name": "  without them", "value": bare_us, "unit": "us"},
        {"name": "fork step + damper over the bare loop (best passes; target <= 2.5)", "value": fork_us, "unit": "us"},
        {"name": "  the fork step alone on the ride's own inputs (one compiled loop)", "value": per_pass["alone"],
         "unit": "us"},
        {"name": "  the same with a MuJoCo step of the model between calls (that loop's own cost taken off)",
         "value": per_pass["between"] - per_pass["between_bare"], "unit": "us"},
        {"name": "logging over the unlogged ride (best passes; target <= 3)", "value": log_us, "unit": "us"},
        {"name": "unlogged ride / bare loop (best passes)", "value": per_pass["unlogged"] / bare_us, "unit": "x"},
        {"name": "logged ride / bare loop (best passes)", "value": per_pass["logged"] / bare_us, "unit": "x"},
        {"name": "bare loop: real-time factor (CPU, best passes)", "value": 1e6 * cfg.dt_s / bare_us, "unit": "x"},
        {"name": "cross-check, native linear fork (its own trajectory): CPU per step (best passes)",
         "value": per_pass["native"], "unit": "us"},
        {"name": "  fork step + damper over it", "value": per_pass["unlogged"] - per_pass["native"], "unit": "us"},
        {"name": f"(best of {rounds} interleaved rounds)", "value": rounds, "unit": "rounds"},
    ]
    if not quick:
        wall, cpu = first_ride_s()
        rows.append({"name": "first ride on a fresh install (2 s ride, compile included): wall", "value": wall,
                     "unit": "s"})
        rows.append({"name": "first ride on a fresh install: CPU", "value": cpu, "unit": "s"})
    return rows


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(f"{row['name']:<90} {row['value']:10.3g} {row['unit']}")
