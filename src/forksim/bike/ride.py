"""A ride: the bike and rider over a generated course, the fork damper in the loop, logged to MCAP.

    cfg = RideConfig(terrain="square-edges", fork="auto", duration_s=10.0)
    result = run_ride(cfg, log_path="logs/run.mcap")
    result.summary["upright"], result.summary["outcome"], result.telemetry["/fork"]["travel_m"]

Per physics step n (default 1 ms, implicitfast):
    mj_step1                       positions, velocities, their sensors
    kernel.pre_step(n, step)       tyres, rider control, applied forces, telemetry row, and the
                                   fork (ForkCoupling's compiled mode: step n-1's damper advance
                                   and /fork row, step n's fork force)
    ForkCoupling.step(n, row)      the same fork work in the coupling's Python mode (any other
                                   damper or spring)
    mj_step2                       accelerations, integration
and after each pass of steps ForkCoupling.finish_step (the pass's last damper advance and fork
row, so that every channel's rows of the pass are complete; the same Python call in both modes:
once a pass, and one compiled copy of the damper step fewer to build), after the last step
`kernel.finish` (its accelerations and pose).

A ride ends (forksim.log.format's outcomes, in the summary as `outcome`, `ended_at_s`, `end_cause`
and in the log's completion marker): "finished" after duration_s; "end-of-course" when the
front wheel reaches the end of the course first (`Ride.course_end_x_m`); "diverged", raised as
SimulationDiverged with the time of the failing step and the component that failed; "failed",
e.g. a user damper's failure, raised as DamperError; "interrupted" (SIGINT, SIGTERM).
Telemetry is kept at the physics rate for every channel (no decimation) and handed to the log
(forksim.bike.logpump) once per pass of `BLOCK_STEPS` steps,
and on any exit, including a divergence or an interrupt, before the log is closed.
"""

from __future__ import annotations

import contextlib
import logging
import time

import mujoco
import numpy as np

from forksim.bike import controllers as ctl
from forksim.bike import kernel as kn
from forksim.bike.config import RideConfig, RideResult
from forksim.bike.logpump import BLOCK_STEPS, LogPump, completion_of
from forksim.bike.metadata import ride_metadata
from forksim.bike.setup import Ride
from forksim.bike.telemetry import FORK_FIELDS, make_telemetry
from forksim.errors import DamperError, ParameterError, RiderCrashed, SimulationDiverged
from forksim.jit import install_key
from forksim.log import format as fmt
from forksim.log.format import END_OF_COURSE, FINISHED
from forksim.progress import bar as progress_bar


def run_ride(config: RideConfig, *, log_path=None, progress: bool = True,
             gains: ctl.ControllerGains | None = None, fast: bool | None = None) -> RideResult:
    """Ride `config`; with log_path, log everything to that MCAP file. See module docstring.

    gains: the rider's controller gains (default `ControllerGains()`), for studies and tests.
    fast: ForkCoupling's compiled mode where it has one (None, the default), never (False: the
    Python mode, which gives the same arrays), or required (True).
    progress: a bar on stderr while the ride steps, when stderr is a terminal (forksim.progress).
    log_path is checked before anything rides (check_log_path): a folder, a name that does not end
    in .mcap, or a log (or its partial log) that exists, is refused in one line.
    """
    if log_path is not None:
        check_log_path(log_path)
    helper = start_fork_compile()   # a fresh install's first ride: compile on both cores
    try:
        ride = Ride(config, gains=gains)
        run = RideRun(ride, log_path=log_path, progress=progress, fast=fast)
        run.compile_helper = helper
        return run.run()
    finally:
        if helper is not None and helper.poll() is None:
            helper.kill()
            helper.wait()


def check_log_path(log_path) -> None:
    """Refuse, before any ride, a log path the CLI's --out would refuse, in one line: a folder, a
    name that does not end in .mcap or ends in .partial.mcap (what a log is called until its ride
    has finished), all OutputError and checked before anything is made; then
    forksim.outputs.output_file's checks for a log (a parent that is a file, a folder that cannot
    be written) and forksim.log.writer.check_new_log's (a log or partial log that exists, LogError:
    a ride never replaces a file)."""
    import os
    import pathlib

    from forksim import outputs
    from forksim.errors import OutputError
    from forksim.log.writer import check_new_log

    if not isinstance(log_path, (str, os.PathLike)):
        raise TypeError(f"run_ride: log_path must be a path (str or os.PathLike) or None, got {log_path!r}")
    name = pathlib.Path(log_path).name
    if pathlib.Path(log_path).is_dir():
        raise OutputError(os.fspath(log_path), "is a folder; give the log's file path in it (e.g. ride.mcap)")
    if name.lower() == ".mcap" or not name.lower().endswith(".mcap"):
        raise OutputError(os.fspath(log_path), "a log's name ends in .mcap, after a name (e.g. ride.mcap)")
    if name.endswith(".partial.mcap"):
        raise OutputError(os.fspath(log_path), "a name ending in .partial.mcap is what a ride's log is called "
                                               "until it has finished; give the finished log's name")
    outputs.output_file(log_path, replace=True, what="log")     # a log's existence: check_new_log's rule
    check_new_log(log_path)


class RideRun:
    """One ride of a set-up `Ride` (what run_ride does; tests may set the ride up first)."""

    def __init__(self, ride: Ride, *, log_path=None, progress: bool = True, fast: bool | None = None):
        self.ride = ride
        self.config = config = ride.config
        self.coupling = ride.make_coupling(fast=fast)
        n = config.n_steps
        self.state_names = tuple(ride.damper.state_names)
        self.rows = np.zeros((n, kn.N_KCOLS))
        # /fork fields then the damper's state, one row per step (the fork step fills a row at once)
        self.fork_rows = np.zeros((n, len(FORK_FIELDS) + len(self.state_names)))
        # Row n holds the state at the START of step n (t = n dt) for kernel channels, and the fork
        # after the step's damper advance (t = (n+1) dt) for fork/damper channels: both are stamped
        # with their own time.
        dt_ns = int(round(config.dt_s * 1e9))
        self.t_kernel_ns = np.arange(n, dtype=np.int64) * dt_ns
        self.t_fork_ns = self.t_kernel_ns + dt_ns
        self.metadata = ride_metadata(ride)
        self.log_path = log_path
        self.progress = progress
        self._n_safe = None
        self._python_advances = 0   # damper advances made through ForkCoupling.finish_step
        #: CPU time of the stepping loop (passes and their log pumps), once run() has run, and of
        #: each pass (for benchmarks: per-pass minima over repeated rides filter out a busy machine)
        self.stepping_cpu_s = float("nan")
        self.pass_cpu_s: list[float] = []
        #: a process compiling the fork's kernels meanwhile (start_fork_compile), or None
        self.compile_helper = None
        if ride.course_end_x_m <= float(ride.data.xpos[ride.model.body("front_wheel").id][0]):
            raise ParameterError(source="ride", key="start_x_m",
                                 problem=f"{config.start_x_m:g} puts the front wheel past the end of the course "
                                         f"({ride.terrain.length_m:g} m long)")

    # -- the ride -------------------------------------------------------------------------------
    def run(self) -> RideResult:
        from forksim.metrics.summary import summarize

        config, ride = self.config, self.ride
        writer = logger = bar = None
        if self.log_path is not None:
            from forksim.log.writer import RideLogWriter
            writer = RideLogWriter(str(self.log_path), self.metadata)
        n_done = 0
        try:
            if writer is not None:
                logger = LogPump(writer, ride, self.state_names, self.rows, self.fork_rows[:, :len(FORK_FIELDS)],
                                 self.fork_rows[:, len(FORK_FIELDS):], self.t_kernel_ns, self.t_fork_ns,
                                 block_steps=BLOCK_STEPS)
            if self.progress:
                bar = progress_bar(total=config.n_steps, unit="step", desc=f"ride {config.terrain_name}",
                                   unit_scale=True, mininterval=0.5, enabled=True)
            bundle = ride.step_bundle(self.rows, self.fork_rows, fork=self.coupling.compiled(),
                                      poses=logger.capture_arrays() if logger is not None else None)
            if bar is not None:  # numba compiles the step kernels once per install, loads them after
                from forksim.jit import cache_location

                bar.set_description_str(f"ride {config.terrain_name} ({kernels_note(cache_location())})")
            load_kernels(bundle, self.compile_helper)
            if bar is not None:
                bar.set_description_str(f"ride {config.terrain_name}")
            c0 = time.process_time()
            with mujoco_warnings_logged():
                outcome, n_done = self._steps(bundle, logger, bar)
            self.stepping_cpu_s = time.process_time() - c0
        except SimulationDiverged as exc:
            n_done = self._n_safe if self._n_safe is not None else self._n_before(exc.time_s)
            tel = self._telemetry(n_done)
            self._close(logger, writer, bar, n_done, completion_of(n_done, config.dt_s, exc))
            named = {}
            if exc.component in RUNAWAY_COMPONENTS and not isinstance(exc, RiderCrashed):
                forces = tel["/fork"]["damper_force_n"]
                named = dict(damper=config.fork, damper_force_n=float(forces[-1]) if forces.size else None)
            kept = writer.path if writer is not None and writer.path.exists() else None
            raise type(exc)(exc.time_s, exc.cause, exc.component, telemetry=tel, log_path=kept, **named) from None
        except DamperError as exc:
            n_done = self._n_before(exc.time_s)
            tel = self._telemetry(n_done)
            self._close(logger, writer, bar, n_done, completion_of(n_done, config.dt_s, exc))
            kept = writer.path if writer is not None and writer.path.exists() else None
            raise DamperError(exc.damper, exc.time_s, exc.cause, telemetry=tel, log_path=kept) from exc.__cause__
        except BaseException as exc:
            # steps whose mj_step2 ran (MuJoCo's clock); the last one's fork row is not written yet
            n_done = max(min(int(round(float(ride.data.time) / config.dt_s)), config.n_steps) - 1, 0)
            self._close(logger, writer, bar, n_done, completion_of(n_done, config.dt_s, exc))
            raise
        if self.coupling.fast:  # the damper's clock (it labels its errors): the compiled steps' share
            ride.damper.add_time((n_done - self._python_advances) * config.dt_s)
        telemetry = self._telemetry(n_done)
        summary = summarize(telemetry, config.to_dict())
        summary.update(outcome.summary_fields())
        self._close(logger, writer, bar, n_done, outcome)
        return RideResult(summary=summary, telemetry=telemetry, config=config, metadata=self.metadata)

    def _steps(self, bundle, logger, bar) -> tuple[fmt.Completion, int]:
        """Every step, a pass of BLOCK_STEPS at a time, then the last step's finish. Returns how
        the ride ended and the steps done; raises SimulationDiverged or DamperError."""
        m, d, dt = self.ride.model, self.ride.data, self.config.dt_s
        n_steps = self.config.n_steps
        step1, step2, pre = mujoco.mj_step1, mujoco.mj_step2, kn.pre_step
        python_fork = None if self.coupling.fast else self.coupling.step
        rows = self.fork_rows
        status = kn.OK
        n = shown = 0
        clock = time.process_time
        while n < n_steps and status == kn.OK:
            c0 = clock()
            end = min(n + BLOCK_STEPS, n_steps)
            if python_fork is None:
                for n in range(n, end):
                    step1(m, d)
                    status = pre(n, bundle)
                    if status:
                        break
                    step2(m, d)
                else:
                    n = end
            else:
                for n in range(n, end):
                    step1(m, d)
                    status = pre(n, bundle)
                    if status:
                        break
                    python_fork(n, rows[n - 1] if n else None)
                    step2(m, d)
                else:
                    n = end
            if status == kn.OK:
                # the pass's last fork row now, not at the next pass's first step: every channel
                # then has rows [0, n) for the log (the accelerations' last, as ever, one step later)
                self._python_advances += self.coupling.finish_step(n - 1, rows[n - 1])
                if logger is not None:
                    logger.pump(n)
            if bar is not None:
                bar.update(n - shown)
                shown = n
            self.pass_cpu_s.append(clock() - c0)
        if status == kn.OK or status == kn.END_OF_COURSE:
            if n == 0:
                raise ParameterError("ride: the course ends before the ride starts")
            self._finish(bundle, n - 1)
            if status == kn.OK:
                return fmt.Completion(FINISHED, n * dt, n), n
            return fmt.Completion(END_OF_COURSE, n * dt, n, f"front wheel at the end of the course "
                                                            f"(x = {self.ride.course_end_x_m:.1f} m)"), n
        self._n_safe = max(n - 1, 0)  # the failing step's rows, and the fork's of the step before, are left out
        raise self._kernel_error(status, n)

    def _finish(self, bundle, n: int) -> None:
        """After step n's mj_step2, the last of the ride: its accelerations, energy works, pose and
        fork row. mj_step1 first computes the positions and velocities of the state step n reached
        (no integration; after an end of course it has run already, and runs again to the same
        result), which the energy works and the pose read."""
        mujoco.mj_step1(self.ride.model, self.ride.data)
        status = kn.finish(n, bundle)
        if status:
            self._n_safe = n
            raise self._kernel_error(status, n)
        # (done already when the ride ran its whole duration: the last pass finished it)
        self._python_advances += self.coupling.finish_step(n, self.fork_rows[n])

    def _kernel_error(self, status: int, n: int) -> BaseException:
        """The exception for a compiled step's status at step n."""
        dt = self.config.dt_s
        if status >= kn.FORK_STATUS:
            return self.coupling.error(status - kn.FORK_STATUS, n)
        if status == kn.POSES_FULL:  # a bug, not the ride: the log's buffer is sized for a pass of steps
            return RuntimeError("ride: more pose captures than the log's pose buffer holds")
        component, cause = kn.STATUS_TEXT[status]
        # MuJoCo reset the state during step n-1 when the kernel sees its warning at step n
        t = (n - 1) * dt if status == kn.MUJOCO_BAD else n * dt
        crashed = RiderCrashed if status in kn.CRASHES else SimulationDiverged
        return crashed(max(t, 0.0), cause, component=component)

    def _n_before(self, time_s: float) -> int:
        """Steps whose every row is complete before a failure at time_s (the failing step's
        state, and its fork row, are left out)."""
        return max(min(int(round(time_s / self.config.dt_s)) - 1, self.config.n_steps), 0)

    def _telemetry(self, n: int) -> dict:
        fork_t = self.fork_rows[:, :len(FORK_FIELDS)]
        dmp_t = self.fork_rows[:, len(FORK_FIELDS):]
        return make_telemetry(self.rows, fork_t, dmp_t, self.state_names, self.t_kernel_ns, self.t_fork_ns, n)

    def _close(self, logger, writer, bar, n_done: int, completion: fmt.Completion) -> None:
        """Flush what was simulated and close the log with how the ride ended (its completion
        marker), whatever happened."""
        if bar is not None:
            bar.close()
        if logger is not None:
            logger.close(n_done, completion)
        elif writer is not None:
            writer.close(completion)


#: The components of the divergences a runaway fork shows up as (forksim.bike.kernel.STATUS_TEXT:
#: the fork out of its travel, a non-finite state, MuJoCo's reset): a damper force of the wrong
#: sign or size drives the fork there before any of the damper's own numbers is non-finite, so
#: their error names the damper and its last logged force. (A "damper" divergence names it itself.)
RUNAWAY_COMPONENTS = tuple(kn.STATUS_TEXT[s][0] for s in (kn.FORK_RANGE, kn.NONFINITE, kn.MUJOCO_BAD))


#: The start of MuJoCo's text for the warnings the kernel reports as the ride's divergence
#: (kernel.STATUS_TEXT: NaN/Inf in qpos, qvel or qacc)
_DIVERGENCE_WARNING = "Nan, Inf or huge value in"


@contextlib.contextmanager
def mujoco_warnings_logged():
    """MuJoCo's warnings while the ride steps go to the `forksim` logger instead of MuJoCo's default
    (a line on stderr and MUJOCO_LOG.TXT appended in the working folder); those the kernel turns
    into the ride's divergence error are left to that error's one line. The previous handler
    comes back afterwards."""
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if not message.startswith(_DIVERGENCE_WARNING):
            logging.getLogger(__name__).warning("MuJoCo: %s", message.strip())

    mujoco.set_mju_user_warning(handler)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


#: The file that says this installation's ride kernels are in forksim's cache folder. Its name
#: carries forksim.jit.install_key(): installs of the same forksim share the folder but not
#: numba's entries in it (they depend on the install's path, Python, CPU), so each has its stamp.
_WARM_STAMP = f"ride-kernels-{install_key()}.ok"


def kernels_cached(where: str | None) -> bool:
    """Whether forksim's numba cache folder `where` (forksim.jit.cache_location()) holds this
    installation's ride step kernels: a ride of it there has loaded them (load_kernels stamps)."""
    import pathlib

    return where is not None and (pathlib.Path(where) / _WARM_STAMP).exists()


def kernels_note(where: str | None) -> str:
    """What the progress bar says while the step kernels are made ready: compiling (a cold cache:
    the first ride's compile, measured at 41 s on two cores, start_fork_compile) or loading."""
    if where is None:
        return "compiling kernels: no writable cache folder, so every run, ~30-60 s"
    if not kernels_cached(where):
        return "compiling kernels: first run after an install, ~30-60 s"
    return "loading compiled kernels"


#: The compile helper's program (start_fork_compile). It asks the kernel for SIGTERM when the ride
#: that started it dies (Linux's PR_SET_PDEATHSIG, 1; elsewhere it has none), and leaves at once
#: if that ride is gone already: a ride killed with SIGKILL (nothing can clean up after it) left
#: the helper compiling on for ~20 s. Its cache writes are whole or absent (forksim.jit).
_HELPER_CODE = """\
import ctypes, os, signal, sys
try:
    ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)
except (AttributeError, OSError):
    pass
if os.getppid() != {parent}:
    sys.exit(0)
from forksim.fork.coupling import compile_fast_mode
compile_fast_mode()
"""


def start_fork_compile():
    """On a fresh install (forksim's numba cache exists but holds no ride kernels yet), start a
    second process compiling the fork's compiled mode (forksim.fork.coupling.compile_fast_mode:
    about half the first ride's compiling, and part of the kernel whichever fork rides) into the
    shared cache, while this one sets the ride up and compiles the tyre and rider kernels: two
    cores share the first ride's compile (measured 67 s -> 41 s, docs/bike.md). None when the
    kernels are cached already, or there is no cache to share."""
    import os
    import subprocess
    import sys

    from forksim.jit import cache_location

    where = cache_location()
    if where is None or kernels_cached(where):
        return None
    try:
        return subprocess.Popen([sys.executable, "-c", _HELPER_CODE.format(parent=os.getpid())],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=dict(os.environ))
    except OSError:
        return None   # then this process compiles everything itself


def load_kernels(bundle, helper=None) -> None:
    """Compile (first run) or load from forksim's numba cache the step kernels for this bundle's
    types, without running them: what the first step would do, before a progress bar counts.
    helper: the start_fork_compile process, waited for before the kernel that calls the fork's
    code is built (it then loads the fork's from the cache)."""
    import pathlib

    import numba

    from forksim.jit import cache_location

    if helper is not None:
        kn.compile_callees()
        try:
            helper.wait(timeout=900)
        except Exception:  # a stuck helper: compile here instead
            helper.kill()
    sig = (numba.int64, numba.typeof(bundle))
    kn.pre_step.compile(sig)
    kn.finish.compile(sig)
    where = cache_location()
    if where is not None:
        try:
            (pathlib.Path(where) / _WARM_STAMP).touch()
        except OSError:
            pass
