"""A logged ride's fork as the SST v3 file Sufni's DAQ would have written (`forksim export sufni`).

The counts are those of a linear travel sensor on the fork: it reads the stanchion's slide into
the lowers, the AXIAL fork travel, 0 at full extension. forksim's `/fork` `travel_m` is the same
quantity, so count = round(travel / length x (2^resolution - 1)), clamped to 0..4095.

Sufni turns counts back into travel with the setup its user enters (`LinearForkSensorConfiguration.cs`
and `LinearSensorCalibrationMath.cs` in Sufni.App at commit 1d19d767b3860f3216f9f3df11996c4aded55163):

    travel = count x length / (2^resolution - 1) x sin(head angle),  full travel = stroke x sin(head angle)

i.e. it shows VERTICAL WHEEL travel. Entered with this bike's real head angle, Sufni shows the
vertical wheel travel a DAQ on this bike would give; entered with head angle 90 deg it shows the
axial fork travel forksim reports (and that `replay --plot` analyses by Sufni's rules).
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass

import numpy as np

from forksim.errors import LogError, ParameterError
from forksim.export import sst

#: Counts are 12-bit: Sufni clamps linear counts to 0..4095 whatever resolution is entered.
RESOLUTION_BITS = 12
#: Chosen: the sensor length is the fork's stroke rounded UP to the next multiple of this (120 mm ->
#: 125 mm), as a linear sensor is bought a little longer than the stroke; the margin keeps the end
#: stop's few-mm overshoot at a bottom-out inside the count range.
SENSOR_LENGTH_STEP_MM = 25.0
#: Longest linear sensor accepted [mm], chosen: 1.5 x the longest bicycle fork stroke (downhill
#: forks, 200 mm), as a fork's sensor spans its stroke and a margin; a longer "sensor" is a typo
#: (1e308 mm made every count 0) or not a bicycle fork's.
SENSOR_LENGTH_MAX_MM = 300.0
SENSOR_LENGTH_WHY = "chosen: 1.5 x a downhill fork's 200 mm stroke"
FORK_TOPIC = "/fork"
#: The bike model's fork slide joint, along the steering axis (models/bike/README.md).
FORK_JOINT = "fork"
#: Sufni lists only files whose names end in upper-case ".SST" (the firmware names them %05u.SST).
SUFNI_SUFFIX = ".SST"


@dataclass(frozen=True)
class SufniSetup:
    """What a Sufni user enters for this bike's fork (a linear fork sensor)."""

    sensor_length_mm: float
    resolution_bits: int
    #: None when the log holds no model to read it from (a recovered log whose model.mjb attachment
    #: was skipped): the counts do not need it, only the setup the user enters does
    head_angle_deg: float | None
    fork_stroke_mm: float
    #: why the head angle is unknown (None when it is known)
    head_angle_unknown: str | None = None

    @property
    def mm_per_count(self) -> float:
        return self.sensor_length_mm / (2 ** self.resolution_bits - 1)

    def as_dict(self) -> dict:
        return {"sensor": "linear fork", "sensor_length_mm": self.sensor_length_mm,
                "resolution_bits": self.resolution_bits, "head_angle_deg": self.head_angle_deg,
                "fork_stroke_mm": self.fork_stroke_mm, "mm_per_count": self.mm_per_count,
                "counts_are": "axial fork travel",
                "sufni_shows": "vertical wheel travel = axial x sin(head angle); head angle 90 deg shows axial"}


def counts_from_travel(travel_mm, sensor_length_mm: float, resolution_bits: int = RESOLUTION_BITS) -> np.ndarray:
    """Linear-sensor counts of axial travel (0 at full extension), clamped to 0..4095."""
    full = min(2 ** resolution_bits - 1, sst.COUNT_MAX)
    c = np.rint(np.asarray(travel_mm, dtype=np.float64) * ((2 ** resolution_bits - 1) / sensor_length_mm))
    return np.clip(c, 0, full).astype(np.uint16)


def travel_from_counts(counts, sensor_length_mm: float, resolution_bits: int = RESOLUTION_BITS,
                       head_angle_deg: float = 90.0) -> np.ndarray:
    """Travel in mm as Sufni computes it from counts (counts clamped to 0..4095 first)."""
    c = np.clip(np.asarray(counts, dtype=np.float64), 0, sst.COUNT_MAX)
    return c * (sensor_length_mm / (2 ** resolution_bits - 1)) * math.sin(math.radians(head_angle_deg))


def check_setup(sensor_length_mm: float, resolution_bits: int, head_angle_deg: float = 90.0) -> None:
    if not (math.isfinite(sensor_length_mm) and 0 < sensor_length_mm <= SENSOR_LENGTH_MAX_MM):
        raise ParameterError(f"sensor length must be in (0, {SENSOR_LENGTH_MAX_MM:g}] mm ({SENSOR_LENGTH_WHY}), "
                             f"got {sensor_length_mm}")
    if not 1 <= resolution_bits <= 16:
        raise ParameterError(f"sensor resolution must be 1..16 bits, got {resolution_bits}")
    if not (math.isfinite(head_angle_deg) and 0 < head_angle_deg <= 90):
        raise ParameterError(f"head angle must be in (0, 90] deg, got {head_angle_deg}")


def no_model(log) -> str | None:
    """Why the log holds no model to read the head angle from, or None when it holds one."""
    from forksim.log.recover import missing_attachment
    from forksim.log.writer import MODEL_ATTACHMENT

    return missing_attachment(log, MODEL_ATTACHMENT)


def head_angle_deg(log) -> float:
    """The bike's head angle from the logged model: the fork joint's axis above horizontal at the
    model's reference pose."""
    import mujoco

    from forksim.bike.logscene import model_from_bytes
    from forksim.log.writer import MODEL_ATTACHMENT

    missing = no_model(log)
    if missing:
        raise LogError(f"{log.path}: the head angle is unknown: {missing}")
    model = model_from_bytes(log.attachments[MODEL_ATTACHMENT])
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    try:
        ax = np.asarray(data.joint(FORK_JOINT).xaxis, dtype=np.float64)
    except KeyError:
        raise LogError(f"{log.path}: the logged model has no joint '{FORK_JOINT}'") from None
    return math.degrees(math.atan2(abs(ax[2]), math.hypot(ax[0], ax[1])))


class SensorTooShort(ParameterError):
    """A sensor length shorter than the logged fork's stroke: every sample past it would be clamped
    to the top count. Fields: the sensor's length and the fork's stroke, in mm."""

    def __init__(self, source: str, sensor_length_mm: float, stroke_mm: float):
        self.sensor_length_mm, self.stroke_mm = sensor_length_mm, stroke_mm
        super().__init__(source=source, problem=f"a {sensor_length_mm:g} mm sensor is shorter than the "
                                                f"logged fork's {stroke_mm:g} mm travel (every sample past "
                                                f"it would be clamped); give at least {stroke_mm:g} mm")


def bike_setup(log, *, sensor_length_mm: float | None = None, resolution_bits: int = RESOLUTION_BITS) -> SufniSetup:
    """The Sufni setup of the logged bike: head angle from the model (None, with the reason, when
    the log holds none), stroke from the ride config. A sensor shorter than the stroke is refused
    (SensorTooShort)."""
    cfg = log.config() or {}
    if not isinstance(cfg.get("travel_m"), (int, float)):
        raise LogError(f"{log.path}: no travel_m in the ride configuration (the fork's stroke)")
    stroke_mm = float(cfg["travel_m"]) * 1e3
    if sensor_length_mm is None:
        sensor_length_mm = (math.floor(stroke_mm / SENSOR_LENGTH_STEP_MM + 1e-9) + 1) * SENSOR_LENGTH_STEP_MM
    check_setup(sensor_length_mm, resolution_bits)
    if sensor_length_mm < stroke_mm:
        raise SensorTooShort(str(log.path), float(sensor_length_mm), stroke_mm)
    missing = no_model(log)
    return SufniSetup(sensor_length_mm=float(sensor_length_mm), resolution_bits=int(resolution_bits),
                      head_angle_deg=None if missing else round(head_angle_deg(log), 2),
                      fork_stroke_mm=stroke_mm, head_angle_unknown=missing)


@dataclass(frozen=True)
class Export:
    """What export_log wrote."""

    path: pathlib.Path
    samples: int
    rate_hz: int
    start_unix_s: int
    setup: SufniSetup
    clamped_low: int   # samples below full extension written as count 0
    clamped_high: int  # samples beyond the sensor's length written as the top count


def recording(log, setup: SufniSetup, *, start_unix_s: int | None = None) -> tuple[sst.SstRecording, int, int]:
    """The SST recording of the log's fork channel (rear absent), and how many samples were clamped."""
    ch = log.channel(FORK_TOPIC)
    if "travel_m" not in ch:
        raise LogError(f"{log.path}: channel '{FORK_TOPIC}' has no field 'travel_m'")
    t_ns = np.asarray(ch["t_ns"], dtype=np.int64)
    if t_ns.size < 2:
        raise LogError(f"{log.path}: '{FORK_TOPIC}' has {t_ns.size} samples; an SST file needs a sample rate")
    steps = np.unique(np.diff(t_ns))
    if steps.size != 1:
        raise LogError(f"{log.path}: '{FORK_TOPIC}' samples are not evenly spaced (steps {steps[:3].tolist()} ns ...); "
                       "SST has one sample rate")
    rate = 1e9 / float(steps[0])
    if abs(rate - round(rate)) > 1e-6 or not 1 <= round(rate) <= sst.RATE_MAX_HZ:
        raise LogError(f"{log.path}: the fork is sampled at {rate:g} Hz; SST stores an integer rate in "
                       f"1..{sst.RATE_MAX_HZ} Hz (ride with a step of 1/N s)")
    x_mm = np.asarray(ch["travel_m"], dtype=np.float64) * 1e3
    counts = counts_from_travel(x_mm, setup.sensor_length_mm, setup.resolution_bits)
    top = min(2 ** setup.resolution_bits - 1, sst.COUNT_MAX)
    low = int(np.count_nonzero(x_mm < -0.5 * setup.mm_per_count))
    high = int(np.count_nonzero(x_mm > (top + 0.5) * setup.mm_per_count))
    # MCAP log times count from the log's epoch; forksim's is the ride's start, written as Unix time
    start = int(t_ns[0] // 1_000_000_000) if start_unix_s is None else int(start_unix_s)
    return sst.SstRecording(rate_hz=int(round(rate)), start_unix_s=start, front=counts, rear=None), low, high


def export_log(log, out_path, *, sensor_length_mm: float | None = None, start_unix_s: int | None = None) -> Export:
    """Write the log's fork channel as an SST v3 file; returns what was written."""
    setup = bike_setup(log, sensor_length_mm=sensor_length_mm)
    rec, low, high = recording(log, setup, start_unix_s=start_unix_s)
    path = sst.write(out_path, rec)
    return Export(path=path, samples=rec.samples, rate_hz=rec.rate_hz, start_unix_s=rec.start_unix_s,
                  setup=setup, clamped_low=low, clamped_high=high)


def setup_lines(setup: SufniSetup) -> list[str]:
    """The setup as a Sufni user enters it, and what the counts mean, for `forksim export`."""
    lines = [
        "Sufni setup (front: linear fork sensor):",
        f"  sensor length      {setup.sensor_length_mm:g} mm",
        f"  resolution         {setup.resolution_bits} bits ({setup.mm_per_count:.4f} mm per count)",
        f"  fork stroke        {setup.fork_stroke_mm:g} mm",
    ]
    if setup.head_angle_deg is None:
        return lines + [
            "  head angle         unknown (the log holds no model of the bike)",
            "The counts are AXIAL fork travel (the stanchion's slide, as forksim logs it).",
            "Sufni shows VERTICAL WHEEL travel = axial x sin(head angle): enter head angle 90 deg to see "
            "the axial travel forksim reports.",
        ]
    proj = math.sin(math.radians(setup.head_angle_deg))
    return lines + [
        f"  head angle         {setup.head_angle_deg:g} deg (this bike)",
        "The counts are AXIAL fork travel (the stanchion's slide, as forksim logs it).",
        f"Sufni shows VERTICAL WHEEL travel = axial x sin(head angle): with {setup.head_angle_deg:g} deg, "
        f"x {proj:.3f} (full travel {setup.fork_stroke_mm * proj:.1f} mm),",
        "as a DAQ on this bike would; enter head angle 90 deg instead to see the axial travel forksim reports.",
    ]
