"""Moves a ride's telemetry rows, body poses, scene and events into its log as the ride runs,
and closes the log with how the ride ended.

    writer = RideLogWriter(path, ride_metadata(ride))
    pump = LogPump(writer, ride, ...)      # scene, model, channels: the first chunk, on disk
    each pass of steps: pump.pump(n)       # rows [.., n), their events; the chunk ends each second
    pump.close(n, completion_of(...))      # the rest, the completion marker

The log package takes arrays and bytes only; the MuJoCo parts (the scene's geometry, the
model's MJB) are made here and in forksim.bike.logscene.
"""

from __future__ import annotations

import contextlib
import signal

import numpy as np

from forksim.bike import kernel as kn
from forksim.bike import logscene
from forksim.bike.telemetry import ENERGY_WINDOW_STEPS, FORK_FIELDS, energy_windows, make_telemetry
from forksim.errors import DamperError, SimulationDiverged
from forksim.log import format as fmt
from forksim.metrics import events as ev

#: Body poses captured for the log's /tf; the writer's pose rate (forksim.log.writer.POSE_RATE_HZ)
#: decides what it keeps, so the capture runs at that rate.
POSE_BODIES = ("frame", "steer", "fork_lowers", "front_wheel", "rear_wheel", "rider_hips", "rider_torso")
#: Steps per pass of the stepping loop: the log gets its rows, the progress bar its update, once per
#: pass (one simulated second at the default step: one Block message per channel, one chunk).
BLOCK_STEPS = 1000
#: Base rates of the viewer copies `<topic>/samples` (the Block messages keep every sample), chosen
#: for what a Foxglove plot of each must show within the logging budget (each copy costs ~2.5 us;
#: halved from 100/50/50 Hz in 0.2 to meet it, benchmarks/bench_ride.py): fork travel and shaft
#: velocity 50 Hz (the ride's 2-5 Hz fork motion gets 10-25 points a cycle; a square edge's
#: 10-30 ms velocity peak 0-1, its exact shape is in the blocks); damper 25 Hz plus every sample
#: where a valve flag changes (the writer copies those), so a 2 ms quick-release opening still
#: shows as its two transitions; rider accelerations 25 Hz (3 points a cycle at 8 Hz, the top of
#: ISO 2631's weighting peak); tyres, bike, rider inputs and the energy windows 5 Hz (slow traces
#: beside the others).
SAMPLE_RATES_HZ = {"/fork": 50.0, "/damper": 25.0, "/rider_accel": 25.0, "/tire": 5.0, "/bike": 5.0,
                   "/rider": 5.0, "/energy": 5.0}


def completion_of(n_done: int, dt_s: float, exc: BaseException | None = None, *,
                  diverged: tuple[float, str] | None = None, outcome: str = fmt.FINISHED) -> fmt.Completion:
    """How a ride ended, for its log's marker: from the exception that ended it (a divergence, an
    interrupt, anything else: failed), from a divergence the step kernels reported as
    diverged=(t_s, cause), or else `outcome` (finished, or end-of-course)."""
    t_end = n_done * dt_s
    if isinstance(exc, SimulationDiverged):
        return fmt.Completion(fmt.DIVERGED, exc.time_s, n_done, exc.cause)
    if isinstance(exc, KeyboardInterrupt):  # Ctrl-C; the CLI raises forksim.errors.Interrupted for SIGTERM
        signum = getattr(exc, "signum", signal.SIGINT)
        return fmt.Completion(fmt.INTERRUPTED, t_end, n_done, signal.Signals(signum).name)
    if isinstance(exc, DamperError):    # its time once, as a divergence's: the failing step's
        return fmt.Completion(fmt.FAILED, exc.time_s, n_done, f"damper {exc.damper}: {exc.cause}")
    if exc is not None:
        return fmt.Completion(fmt.FAILED, t_end, n_done, f"{type(exc).__name__}: {exc}")
    if diverged is not None:
        return fmt.Completion(fmt.DIVERGED, diverged[0], n_done, diverged[1])
    return fmt.Completion(outcome, t_end, n_done)


_DEFERRED = {getattr(signal, name) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name)}


@contextlib.contextmanager
def _signals_deferred():
    """Ctrl-C and SIGTERM wait until a pass of rows is in the log: an interrupt between two
    channels' rows would leave them out of step (or written twice by the close that follows)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


#: The event a ride's ending adds to /events (finished and failed rides add none: the marker says it).
_ENDING_EVENTS = {fmt.DIVERGED: ev.DIVERGED, fmt.END_OF_COURSE: ev.END_OF_COURSE, fmt.INTERRUPTED: ev.INTERRUPTED}


class LogPump:
    """Moves telemetry rows into the writer in blocks, plus poses, scene and events."""

    def __init__(self, writer, ride, state_names, kt, fork_t, dmp_t, t_kernel_ns, t_fork_ns, *,
                 block_steps: int = BLOCK_STEPS):
        from forksim.log.writer import POSE_RATE_HZ

        self.w = writer
        self.ride = ride
        self.fork_t, self.dmp_t = fork_t, dmp_t
        self.tk, self.tf = t_kernel_ns, t_fork_ns
        self._dt_ns = int(round(ride.config.dt_s * 1e9))
        m = ride.model
        self.data = ride.data
        self._detector = ev.EventDetector(ride.config.travel_m)
        self.h = {}
        for topic, fields in (("/tire", kn.TIRE_FIELDS), ("/bike", kn.BIKE_FIELDS), ("/rider", kn.RIDER_FIELDS),
                              ("/rider_accel", kn.ACCEL_FIELDS)):
            self.h[topic] = writer.add_channel(topic, tuple(fields), sample_rate_hz=SAMPLE_RATES_HZ.get(topic))
        # /energy as windows: each window's works summed, its state at its start (telemetry.energy_windows)
        self.h["/energy"] = writer.add_channel("/energy", kn.ENERGY_FIELDS, sample_rate_hz=SAMPLE_RATES_HZ["/energy"],
                                               window_steps=ENERGY_WINDOW_STEPS,
                                               summed_fields=kn.ENERGY_WORK_FIELDS)
        self.h_fork = writer.add_channel("/fork", FORK_FIELDS, sample_rate_hz=SAMPLE_RATES_HZ["/fork"])
        flags = tuple(f for f in self._detector.valve_flags if f in state_names)
        self.h_dmp = writer.add_channel("/damper", tuple(state_names), sample_rate_hz=SAMPLE_RATES_HZ["/damper"],
                                        change_fields=flags, schema_stem=type(ride.damper).__name__)
        # attachments first: the SDK ends a chunk before each, and the first chunk should be whole
        writer.attach(fmt.MODEL_ATTACHMENT, "application/x-mujoco-mjb", logscene.model_bytes(m))
        writer.attach(fmt.TERRAIN_ATTACHMENT, "application/x-npz", logscene.terrain_bytes(ride.terrain))
        writer.set_scene(logscene.scene(m, ride.terrain))
        self.pose_ids = np.array([m.body(b).id for b in POSE_BODIES])
        self._xpos, self._xquat = self.data.xpos, self.data.xquat  # views into MjData: fixed for its life
        # the pose at t = 0 (the set-up state), so the first chunk moves every scene frame
        writer.write_poses([0], POSE_BODIES, self._xpos[self.pose_ids][None], self._xquat[self.pose_ids][None])
        writer.begin()
        self.pose_every = max(1, int(round(1.0 / (POSE_RATE_HZ * ride.config.dt_s))))
        # Captured poses until the next pump: whole xpos/xquat rows into preallocated buffers (one
        # small copy each per capture), the logged bodies picked out once per pump.
        cap = block_steps // self.pose_every + 2
        self._pose_step = np.zeros(cap, dtype=np.int64)
        self._pose_pos = np.zeros((cap, m.nbody, 3))
        self._pose_quat = np.zeros((cap, m.nbody, 4))
        self._n_poses = np.zeros(1, dtype=np.int64)  # an array: the compiled fork step counts too
        self._event_rows = 0
        # what the event detector reads, as views of the whole ride's rows
        tel = make_telemetry(kt, fork_t, dmp_t, state_names, t_kernel_ns, t_fork_ns, t_kernel_ns.size)
        self._event_fields = {"/damper": {f: tel["/damper"][f] for f in (*flags, "t_s")},
                              "/fork": {f: tel["/fork"][f] for f in ("travel_m", "t_s")},
                              "/tire": {f: tel["/tire"][f] for f in ("front_normal_n", "rear_normal_n",
                                                                      "front_rim_n", "rear_rim_n", "t_s")}}
        self.b_tire = kt[:, kn.K_TIRE:kn.K_TIRE + len(kn.TIRE_FIELDS)]
        self.b_bike = kt[:, kn.K_BIKE:kn.K_BIKE + len(kn.BIKE_FIELDS)]
        self.b_rider = kt[:, kn.K_RIDER:kn.K_RIDER + len(kn.RIDER_FIELDS)]
        self.b_acc = kt[:, kn.K_ACCEL:kn.K_ACCEL + len(kn.ACCEL_FIELDS)]
        self.b_energy = kt[:, kn.K_ENERGY:kn.K_ENERGY + len(kn.ENERGY_FIELDS)]
        # Per channel: its rows, their times, how many rows it holds back between pumps, and whether
        # the held-back row is settled when a ride stops early. /fork and /damper are stamped at
        # the step's end (t = (n+1) dt), so their last row belongs to the next second's chunk; the
        # accelerations of step n are known only after step n + 1 (a finished ride computes the
        # last one, kernel.finish). Last, the steps per logged row: /energy's windows are written
        # once complete (a finished ride's last one however many steps it has; a ride stopped
        # early leaves its incomplete last window out, as it leaves out its unsettled rows).
        self._channels = {self.h["/tire"]: (self.b_tire, self.tk, 0, True, 1),
                          self.h["/bike"]: (self.b_bike, self.tk, 0, True, 1),
                          self.h["/rider"]: (self.b_rider, self.tk, 0, True, 1),
                          self.h_fork: (self.fork_t, self.tf, 1, True, 1),
                          self.h_dmp: (self.dmp_t, self.tf, 1, True, 1),
                          self.h["/rider_accel"]: (self.b_acc, self.tk, 1, False, 1),
                          self.h["/energy"]: (self.b_energy, self.tk, 1, False, ENERGY_WINDOW_STEPS)}
        self._done = dict.fromkeys(self._channels, 0)

    def pump(self, n: int, poses: bool = True, final: bool = False, settled_only: bool = False) -> None:
        """Write rows [done, n) of every channel, and the events those rows settle (so a killed or
        diverged ride's log has them too); then commit: the chunk ends when a simulated second is
        complete. Until `final`, channels hold back their last row (see __init__); with
        `settled_only` (a ride that stopped early) only the unsettled ones do."""
        with _signals_deferred():
            self._pump(n, poses, final, settled_only)

    def _pump(self, n: int, poses: bool, final: bool, settled_only: bool) -> None:
        w = self.w
        for h, (block, times, lag, settled, window) in self._channels.items():
            held = 0 if final and (settled or not settled_only) else lag
            lo, hi = self._done[h], max(n - held, 0)
            if window > 1 and held:          # whole windows only, until every row is settled
                hi = lo + (hi - lo) // window * window
            if hi > lo:
                if window > 1:
                    w.write_block(h, *energy_windows(times[lo:hi], block[lo:hi], lo, window))
                else:
                    w.write_block(h, times[lo:hi], block[lo:hi])
                self._done[h] = hi
        k = int(self._n_poses[0])
        if poses and k:
            ids = self.pose_ids
            t = self.tf[self._pose_step[:k]]
            w.write_poses(t, POSE_BODIES, self._pose_pos[:k][:, ids], self._pose_quat[:k][:, ids])
            self._n_poses[0] = 0
        self._events(n, final)
        w.commit(n * self._dt_ns)

    def close(self, n_done: int, completion: fmt.Completion):
        """The remaining rows and events, an event for how the ride ended, the completion marker;
        returns where the log is (its final path if the ride ran as configured)."""
        with _signals_deferred():
            try:
                if n_done > 0:
                    self._pump(n_done, True, True, not completion.complete)
                kind = _ENDING_EVENTS.get(completion.outcome)
                if kind is not None:
                    t_ns = int(round(completion.t_end_s * 1e9))
                    self.w.event(t_ns, kind, completion.cause or completion.outcome, ev.severity(kind))
            finally:
                path = self.w.close(completion)
        return path

    def capture_arrays(self) -> tuple:
        """The pose capture for the ride's compiled kernel (forksim.bike.kernel, the Step bundle): what
        capture_pose does, every `pose_every` steps, into the same buffers."""
        return (self.pose_every, self._xpos, self._xquat, self._pose_pos, self._pose_quat, self._pose_step,
                self._n_poses)

    def capture_pose(self, n: int) -> None:
        """Body poses after step n (called every `pose_every` steps; written at the next pump)."""
        k = int(self._n_poses[0])
        self._pose_step[k] = n
        self._pose_pos[k] = self._xpos
        self._pose_quat[k] = self._xquat
        self._n_poses[0] = k + 1

    def _events(self, n: int, final: bool) -> None:
        """Write the events that rows [0, n) settle (forksim.metrics.events.EventDetector holds back
        what a later row can still change), and at the end of the ride the rest."""
        lo = self._event_rows
        out = []
        if n > lo:
            block = {topic: {f: a[lo:n] for f, a in fields.items()} for topic, fields in self._event_fields.items()}
            out = self._detector.feed(block["/fork"], block["/damper"], block["/tire"])
            self._event_rows = n
        if final:
            out += self._detector.finish()
        self.w.events([(int(round(e.t_s * 1e9)), e.kind, e.message, ev.severity(e.kind)) for e in out])
