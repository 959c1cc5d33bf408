"""One ride's telemetry as the comparison reads it: `Signals`, the metric window, event traces, histograms.

`signals_from_telemetry` maps a ride's telemetry (forksim.bike.telemetry) onto `Signals`,
every sample one instant; `Signals.window(mask)` cuts the metric window; `event_traces`
and `histograms` are what the report draws. Metrics read only `Signals`
(forksim.compare.metrics), so they can be checked on analytic signals.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from forksim.compare.energy_signals import energy_channels
from forksim.errors import ParameterError
from forksim.metrics import events as ev

#: Histogram bins, chosen: 2.5 mm over 0-200 mm (longer than any trail fork's
# travel), and 50 mm/s over +-4 m/s shaft speed (a 1 m drop lands at ~3 m/s).
HIST_TRAVEL_EDGES_M = np.linspace(0.0, 0.2, 81)
HIST_VELOCITY_EDGES_M_S = np.linspace(-4.0, 4.0, 161)


@dataclass(frozen=True)
class Signals:
    """The time series a ride's metrics need, SI, at one common rate (see `signals_from_telemetry`)."""

    t_s: np.ndarray
    course_x_m: np.ndarray          # front-wheel position along the course
    travel_m: np.ndarray
    rate_m_s: np.ndarray
    damper_force_n: np.ndarray      # damper alone, + resists compression
    fork_force_n: np.ndarray        # damper + spring
    front_fn_n: np.ndarray          # front tire normal force
    torso_az_m_s2: np.ndarray       # vertical acceleration at the rider's torso
    hands_az_m_s2: np.ndarray       # vertical acceleration at the grip
    travel_max_m: float
    crank_angle_rad: np.ndarray | None = None
    rider_power_w: np.ndarray | None = None   # the rider's pedalling power over time
    damper_pressures_pa: dict[str, np.ndarray] = field(default_factory=dict)
    locked_out: np.ndarray | None = None
    qr_open: np.ndarray | None = None
    #: Further channels by name (SI units in the name), for metrics added later: whatever
    #: `signals_from_telemetry` maps beyond the fields above. Cut by `window` like the rest.
    #: The event metrics read REAR_X / REAR_FN (the rear axle's course position, the rear tyre's
    #: normal force).
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    #: The course's terrain features (forksim.terrain specs): where its events are
    #: (forksim.metrics.event_windows).
    features: tuple = ()
    #: Undeformed tyre radius (the event rules' "wheel reaches the feature").
    wheel_radius_m: float = 0.37
    #: The fork's static sag on this ride: its travel at rest under the rider (the ride's
    #: `static_travel_m` metadata); None where unknown.
    static_travel_m: float | None = None

    def window(self, mask: np.ndarray) -> "Signals":
        """The same signals restricted to the samples where `mask` holds."""
        def cut(a):
            return None if a is None else np.asarray(a)[mask]
        return dataclasses.replace(
            self, **{f.name: cut(getattr(self, f.name)) for f in dataclasses.fields(self)
                     if isinstance(getattr(self, f.name), np.ndarray)},
            damper_pressures_pa={k: v[mask] for k, v in self.damper_pressures_pa.items()},
            extra={k: v[mask] for k, v in self.extra.items()})

    @property
    def fs_hz(self) -> float:
        """Sample rate (the physics rate)."""
        return 1.0 / float(np.median(np.diff(self.t_s)))


#: Event window, chosen: 0.5 s before the front wheel reaches a feature (the
#: fork at sag) to 1.5 s after (the rebound settled at ~2 Hz fork-mass mode).
EVENT_BEFORE_S, EVENT_AFTER_S = 0.5, 1.5
#: Event traces are decimated to this rate for the report (chosen: 500 Hz
#: keeps a 10 cm edge's ~20 ms force spike at 10 samples).
EVENT_RATE_HZ = 500.0


def event_traces(sig: Signals, events: Sequence[tuple[str, float]], windows: Sequence = ()) -> list[dict[str, Any]]:
    """Time histories around each (label, course_x_m) event the front wheel reached.

    The bar acceleration is shown as its peaks are read (CFC 60, gravity removed); `windows`
    (forksim.metrics.event_windows.EventWindow) that overlap a trace are listed in it as
    "windows": [(kind, open, close)], times from the trace's zero."""
    from forksim.metrics.filters import filtered_accel

    out = []
    t = sig.t_s
    step = max(1, int(round(1.0 / (EVENT_RATE_HZ * float(np.median(np.diff(t)))))))
    bar = filtered_accel(sig.hands_az_m_s2, sig.fs_hz)
    for label, x_ev in events:
        hit = np.flatnonzero(sig.course_x_m >= x_ev)
        if hit.size == 0:
            continue
        t0 = t[hit[0]]
        sel = np.flatnonzero((t >= t0 - EVENT_BEFORE_S) & (t <= t0 + EVENT_AFTER_S))[::step]
        wins = [(w.kind, float(w.t_open_s - t0), float(w.t_close_s - t0)) for w in windows
                if w.t_close_s >= t0 - EVENT_BEFORE_S and w.t_open_s <= t0 + EVENT_AFTER_S]
        out.append({"label": label, "t_s": t[sel] - t0, "travel_m": sig.travel_m[sel],
                    "force_n": sig.fork_force_n[sel], "front_fn_n": sig.front_fn_n[sel],
                    "bar_accel_m_s2": bar[sel], "windows": wins})
    return out


def histograms(sig: Signals) -> tuple[np.ndarray, np.ndarray]:
    """Sample counts of travel and shaft velocity on the report's fixed bins."""
    tc = np.histogram(np.clip(sig.travel_m, HIST_TRAVEL_EDGES_M[0], HIST_TRAVEL_EDGES_M[-1]),
                      HIST_TRAVEL_EDGES_M)[0]
    vc = np.histogram(np.clip(sig.rate_m_s, HIST_VELOCITY_EDGES_M_S[0], HIST_VELOCITY_EDGES_M_S[-1]),
                      HIST_VELOCITY_EDGES_M_S)[0]
    return tc, vc


#: Extra channels signals_from_telemetry maps (Signals.extra keys).
REAR_X = "rear_course_x_m"
REAR_FN = "rear_fn_n"


@dataclass(frozen=True)
class AxleGeometry:
    """Where the axles sit in the frame (its origin, the bottom bracket, at zero pitch), from the
    compiled model: the front axle at zero travel and the fork's slide axis, the rear axle."""

    front_m: tuple[float, float]       # (x, z) of the front axle at zero travel
    fork_axis: tuple[float, float]     # (x, z) of the slide axis (travel moves the axle along it)
    rear_m: tuple[float, float]

    def course_x(self, frame_x_m, pitch_rad, travel_m=None) -> np.ndarray:
        """Course (world x) positions of the front axle (travel given) or the rear axle (None): the
        frame's x plus the axle's offset turned by the pitch (a rotation about +y:
        x = cos(p) dx + sin(p) dz)."""
        p = np.asarray(pitch_rad, dtype=float)
        if travel_m is None:
            dx, dz = self.rear_m
        else:
            dx = self.front_m[0] + self.fork_axis[0] * np.asarray(travel_m, dtype=float)
            dz = self.front_m[1] + self.fork_axis[1] * np.asarray(travel_m, dtype=float)
        return np.asarray(frame_x_m, dtype=float) + np.cos(p) * dx + np.sin(p) * dz


def ride_model(config):
    """The compiled bike of this ride's configuration (forksim.bike.model.build_model)."""
    from forksim.bike.model import build_model

    return build_model(travel_m=config.travel_m, posture=config.posture, rider_mass_kg=config.rider_mass_kg,
                       planar=config.planar).model


def axle_geometry(model) -> AxleGeometry:
    """The axles' geometry of a compiled bike (see AxleGeometry)."""
    import mujoco

    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    frame = d.body("frame").xpos
    front = d.body("front_wheel").xpos - frame
    rear = d.body("rear_wheel").xpos - frame
    axis = model.jnt_axis[model.joint("fork").id]
    return AxleGeometry(front_m=(float(front[0]), float(front[2])), fork_axis=(float(axis[0]), float(axis[2])),
                        rear_m=(float(rear[0]), float(rear[2])))


#: The joints that move the acceleration sensors' sites, each with the logged channel of its qpos
#: (forksim.bike.kernel logs these values as they are); the wheels' spin and the fork's slide do
#: not move the sites. Joints a model lacks (the planar bike has no yaw, roll, steer or rider roll)
#: are skipped.
SITE_JOINTS = {"root_x": ("/bike", "x_m"), "root_y": ("/bike", "y_m"), "root_z": ("/bike", "z_m"),
               "root_yaw": ("/bike", "yaw_rad"), "root_roll": ("/bike", "lean_rad"),
               "root_pitch": ("/bike", "pitch_rad"), "steer": ("/bike", "steer_rad"),
               "rider_vertical": ("/rider", "hip_vertical_m"), "rider_fore_aft": ("/rider", "hip_fore_aft_m"),
               "rider_roll": ("/rider", "rider_roll_rad"), "rider_bike_pitch": ("/rider", "rider_bike_pitch_rad"),
               "rider_pitch": ("/rider", "torso_pitch_rad")}
#: The model's acceleration-sensor sites: the grip and the torso (models/bike/bike.xml).
HAND_SITE, TORSO_SITE = "hand_imu", "torso_imu"
#: Extra channels: MuJoCo's accelerometers turned to world vertical (the second route to the
#: same accelerations; see vertical_accel).
HANDS_SENSOR, TORSO_SENSOR = "hands_az_sensor_m_s2", "torso_az_sensor_m_s2"


def site_heights(model, tel, rows: slice, sites=(HAND_SITE, TORSO_SITE)) -> np.ndarray:
    """World height of each site at the kernel rows `rows` (shape (len(sites), n)), by MuJoCo's
    forward kinematics (mj_kinematics) of the logged joint positions."""
    import mujoco

    d = mujoco.MjData(model)
    cols = []
    for joint, (topic, field_name) in SITE_JOINTS.items():
        try:
            adr = int(model.joint(joint).qposadr[0])
        except KeyError:
            continue
        cols.append((adr, np.asarray(tel[topic][field_name][rows], dtype=float)))
    ids = [int(model.site(name).id) for name in sites]
    n = cols[0][1].size
    out = np.empty((len(ids), n))
    qpos, xpos = d.qpos, d.site_xpos
    for i in range(n):
        for adr, col in cols:
            qpos[adr] = col[i]
        mujoco.mj_kinematics(model, d)
        out[:, i] = xpos[ids, 2]
    return out


def vertical_accel(z_m: np.ndarray, dt_s: float) -> np.ndarray:
    """Vertical proper acceleration (what a vertical accelerometer reads, g included) from a site's
    height at kernel rows 0..n: z'' + g by the central second difference, at rows 1..n (the last
    row, which has no successor, repeats its predecessor's value).

    Why from the trajectory and not from MuJoCo's accelerometer: the accelerometer reads the
    continuous-time acceleration of the state a step starts from (mj_forward), but the ride
    integrates the fork's spring and damper implicitly (forksim.fork.coupling: joint damping up to
    kN s/m on a locked circuit, implicitfast), so the acceleration the step applies differs from it
    by a part that grows with the step and the fork's stiffness: on a locked fork hitting a 10 cm
    edge the sensor's CFC 60 peak is 26 % higher at 1 ms than at 0.25 ms. MuJoCo's semi-implicit
    Euler step makes x[n+1] - 2 x[n] + x[n-1] = dt^2 a[n] exactly, so the second difference is the
    acceleration the ride really applied, and it converges with the step (docs/compare.md)."""
    from forksim.constants import G_M_S2

    z = np.asarray(z_m, dtype=float)
    a = (z[2:] - 2.0 * z[1:-1] + z[:-2]) / (dt_s * dt_s) + G_M_S2
    return np.concatenate([a, a[-1:]])


def _static_travel(metadata) -> float | None:
    """The fork's static sag from a ride's metadata (forksim.bike.metadata's spring record)."""
    import json

    try:
        return float(json.loads(metadata["spring"]["static_travel_m"]))
    except (KeyError, TypeError, ValueError):
        return None


def _wheel_radius(metadata) -> float:
    import json

    from forksim.bike.tire import TireParams

    try:
        return float(json.loads(metadata["tire"]["radius_m"]))
    except (KeyError, TypeError, ValueError):
        return TireParams().radius_m


def signals_from_telemetry(tel: dict[str, dict[str, np.ndarray]], config, metadata=None) -> Signals:
    """Map a ride's telemetry (forksim.bike.telemetry.make_telemetry) onto Signals.

    Kernel channels (/tire, /bike, /rider, /rider_accel) hold the state at the
    START of step n, the /fork and /damper channels its END; kernel row n+1 is
    paired with fork row n so every sample is one instant. The vertical
    accelerations at the grip and the torso are those of the ride's trajectory
    (vertical_accel: the second difference of each sensor site's height from the
    logged joint positions, plus g). MuJoCo's accelerometers, turned to world
    vertical (the torso sensor's frame pitched by the bike's pitch + the
    posture's trunk lean + the trunk's hinge, the hand sensor's by the bike's
    pitch; planar rides), are kept in extra (HANDS_SENSOR, TORSO_SENSOR) as the
    second route to the same quantity. The axles' course positions
    come from the frame's position and pitch and the fork's travel (AxleGeometry). metadata (the
    ride's, forksim.bike.metadata) gives the fork's static sag and the tyre radius; without it
    they are unknown and the default tyre's.
    """
    from forksim.bike.rider import posture_for

    fork, dmp = tel["/fork"], tel["/damper"]
    n = fork["t_s"].size - 1
    if n < 10:
        raise ParameterError(f"ride telemetry holds {n + 1} samples, too few to analyse")
    k = slice(1, n + 1)   # kernel rows paired with fork rows [0, n)
    f = slice(0, n)
    bike, rider, acc, tire = tel["/bike"], tel["/rider"], tel["/rider_accel"], tel["/tire"]
    pitch = bike["pitch_rad"][k]
    th = pitch + posture_for(config.posture).torso_lean_rad + rider["torso_pitch_rad"][k]
    torso_sensor = np.cos(th) * acc["torso_az_m_s2"][k] - np.sin(th) * acc["torso_ax_m_s2"][k]
    hand_sensor = np.cos(pitch) * acc["hand_az_m_s2"][k] - np.sin(pitch) * acc["hand_ax_m_s2"][k]
    model = ride_model(config)
    dt = float(fork["t_s"][1] - fork["t_s"][0])
    z_hand, z_torso = site_heights(model, tel, slice(0, n + 1))
    hand_z, torso_z = vertical_accel(z_hand, dt), vertical_accel(z_torso, dt)
    geo = axle_geometry(model)
    travel = fork["travel_m"][f]
    course_x = geo.course_x(bike["x_m"][k], pitch, travel)
    extra = {REAR_X: geo.course_x(bike["x_m"][k], pitch), REAR_FN: tire["rear_normal_n"][k],
             HANDS_SENSOR: hand_sensor, TORSO_SENSOR: torso_sensor, **energy_channels(tel, config, k, f, model, metadata)}
    pressures = {name: dmp[name][f] for name in dmp if name.startswith("p_") and name.endswith("_pa")}
    locked, qr = (None if v is None else v[f] for v in ev.valve_flags(dmp))
    return Signals(
        t_s=fork["t_s"][f], course_x_m=course_x, travel_m=travel, rate_m_s=fork["rate_m_s"][f],
        damper_force_n=fork["damper_force_n"][f], fork_force_n=fork["force_n"][f],
        front_fn_n=tire["front_normal_n"][k], torso_az_m_s2=torso_z, hands_az_m_s2=hand_z,
        travel_max_m=float(config.travel_m),
        crank_angle_rad=rider["crank_rad"][k] if config.cadence_rpm > 0 else None,
        rider_power_w=rider["power_w"][k] if config.power_w > 0 else None, damper_pressures_pa=pressures,
        locked_out=locked, qr_open=qr, extra=extra, features=tuple(config.terrain_spec().features),
        wheel_radius_m=_wheel_radius(metadata), static_travel_m=_static_travel(metadata))


