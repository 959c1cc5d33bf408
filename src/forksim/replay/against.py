"""A simulated ride against a measured one (`forksim replay LOG --against MEASURED`).

The measured fork travel is an SST v3 file of Sufni's DAQ (counts, turned into axial travel with
the linear sensor's length and resolution given on the command line) or a CSV of time [s] and fork
travel [mm]. Both traces are brought to one sample rate (the lower of the two: no bandwidth is
invented; the faster one is low-pass filtered and decimated by scipy's polyphase resampler), read
by Sufni's rules (`forksim.replay.sufni`), each with its own fork's full travel (the simulated
fork's, the log's; the measured fork's stroke), and compared: median and 95th percentile travel,
share of high-speed compression, bottom-outs per minute (each fork's by its own end).
"""

from __future__ import annotations

import csv
import logging
import math
import pathlib
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from forksim.errors import ForksimError, ParameterError
from forksim.export import sst
from forksim.export.sufni import (RESOLUTION_BITS, SENSOR_LENGTH_MAX_MM, SENSOR_LENGTH_WHY, check_setup,
                                  travel_from_counts)
from forksim.replay import sufni

log = logging.getLogger(__name__)

#: Largest up/down factor of the polyphase resampler (chosen: exact for any pair of common DAQ rates).
MAX_RATIO_DENOMINATOR = 1000


class MeasuredError(ForksimError, ValueError):
    """A measured file that cannot be read as fork travel."""


@dataclass(frozen=True)
class Trace:
    """Fork travel (mm) sampled evenly at fs_hz, and where it came from."""

    travel_mm: np.ndarray
    fs_hz: float
    source: str

    @property
    def duration_s(self) -> float:
        return self.travel_mm.size / self.fs_hz


def _check_header(path, row) -> None:
    """A header line must name time then travel (e.g. `time_s,travel_mm`): a file of other columns
    (a dyno's `velocity_mm_s,force_n`) is refused rather than read as a ride."""
    names = [c.strip().lower() for c in row[:2]]
    if not (names[0].startswith("t") and ("travel" in names[1] or names[1].startswith(("x", "s")))):
        raise MeasuredError(f"{path}:1: the header names {row[:2]!r}; expected time [s] then fork travel [mm] "
                            f"(e.g. time_s,travel_mm)")


def _check_row(path, line: int, t_s: float, x_mm: float, last: tuple[int, float] | None) -> None:
    """One measured row: a finite time after the previous row's, a travel a fork sensor can read."""
    if not math.isfinite(t_s):
        raise MeasuredError(f"{path}:{line}: column 1, time [s]: not a finite number, got {t_s}")
    if not (math.isfinite(x_mm) and 0.0 <= x_mm <= SENSOR_LENGTH_MAX_MM):
        raise MeasuredError(f"{path}:{line}: column 2, fork travel [mm]: must be in [0, {SENSOR_LENGTH_MAX_MM:g}] "
                            f"(0 at full extension; the longest sensor, {SENSOR_LENGTH_WHY}), got {x_mm:g}")
    if last is not None and t_s <= last[1]:
        raise MeasuredError(f"{path}:{line}: column 1, time [s]: must increase, but {t_s:g} s follows "
                            f"{last[1]:g} s (line {last[0]})")


def read_csv(path) -> Trace:
    """A CSV of time [s], fork travel [mm] (a header line, if any, must name time then travel), put on an even grid at its
    median sample interval by linear interpolation. UTF-8 text (forksim.schema.read_text); refused
    in one line naming the file, its line and the column: rows that are not two numbers, a time that
    is not finite or does not increase, travel outside [0, SENSOR_LENGTH_MAX_MM] (what the longest
    fork sensor reads); then too few rows, and gaps that would make more than half of the even grid
    interpolated (a trace with its samples missing)."""
    from forksim import schema

    path = pathlib.Path(path)
    rows = []
    try:
        text = schema.read_text(path, error=ParameterError, what="measured CSV")
    except ParameterError as exc:
        raise MeasuredError(str(exc)) from None
    last = None     # (line, time) of the previous row
    for k, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip():
            continue
        if len(row) < 2:
            raise MeasuredError(f"{path}:{k}: expected two columns, time [s] and fork travel [mm], got {row!r}")
        try:
            t_k, x_k = float(row[0]), float(row[1])
        except ValueError:
            if rows or k > 1:
                raise MeasuredError(f"{path}:{k}: not numbers: {row[:2]!r} (time [s], fork travel [mm])") from None
            _check_header(path, row)
            continue
        _check_row(path, k, t_k, x_k, last)
        rows.append((t_k, x_k))
        last = (k, t_k)
    if len(rows) < sufni.SG_MIN_WINDOW:
        raise MeasuredError(f"{path}: {len(rows)} samples; at least {sufni.SG_MIN_WINDOW} needed")
    t, x = np.asarray(rows).T
    dt = np.diff(t)
    fs = 1.0 / float(np.median(dt))
    if abs(fs - round(fs)) <= 1e-6 * fs:  # times written with a few decimals: the DAQ's integer rate
        fs = float(round(fs))
    step = 1.0 / fs
    n_grid = (t[-1] - t[0]) / step + 1
    if n_grid > 2 * t.size:
        k = int(np.argmax(dt))
        raise MeasuredError(f"{path}: {t.size} samples span {t[-1] - t[0]:g} s, {n_grid:.3g} samples at the "
                            f"median rate {fs:g} Hz: more than half would be interpolated (the largest gap, "
                            f"{dt[k]:g} s, follows sample {k + 1} at {t[k]:g} s)")
    grid = t[0] + step * np.arange(int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
    return Trace(np.interp(grid, t, x), fs, f"{path} (CSV)")


def read_sst(path, *, sensor_length_mm: float, resolution_bits: int = RESOLUTION_BITS) -> Trace:
    """An SST v3 file's front channel as axial travel (count x length / (2^bits - 1))."""
    check_setup(sensor_length_mm, resolution_bits)
    rec = sst.read(path)
    if rec.front is None:
        raise MeasuredError(f"{path}: the SST file has no front (fork) channel")
    if rec.samples < sufni.SG_MIN_WINDOW:
        raise MeasuredError(f"{path}: {rec.samples} samples; at least {sufni.SG_MIN_WINDOW} needed")
    over = int(np.count_nonzero(rec.front > sst.COUNT_MAX))
    if over:  # Sufni clamps them (travel_from_counts): said, so a wrong file does not pass as a ride
        log.warning("%s: %d of %d counts are above %d and are read as %d, as Sufni does (spikes, or not "
                    "this sensor's file?)", path, over, rec.samples, sst.COUNT_MAX, sst.COUNT_MAX)
    return Trace(travel_from_counts(rec.front, sensor_length_mm, resolution_bits), float(rec.rate_hz),
                 f"{path} (SST v{sst.VERSION}, {rec.rate_hz} Hz)")


def is_sst(path) -> bool:
    """Whether the file starts with SST's magic (else it is read as CSV)."""
    try:
        with open(path, "rb") as f:
            return f.read(len(sst.MAGIC)) == sst.MAGIC
    except OSError as exc:
        raise MeasuredError(f"{path}: cannot read: {exc.strerror or exc}") from None


def resample(trace: Trace, fs_hz: float) -> Trace:
    """The trace at fs_hz: polyphase (anti-aliased) to the nearest rational rate, then linear to fs_hz."""
    if trace.fs_hz == fs_hz:
        return trace
    from scipy.signal import resample_poly

    ratio = Fraction(fs_hz / trace.fs_hz).limit_denominator(MAX_RATIO_DENOMINATOR)
    y = resample_poly(trace.travel_mm, ratio.numerator, ratio.denominator, padtype="line")
    fs_mid = trace.fs_hz * ratio.numerator / ratio.denominator
    t_mid = np.arange(y.size) / fs_mid
    t = np.arange(int(math.floor(t_mid[-1] * fs_hz + 1e-9)) + 1) / fs_hz
    return Trace(np.interp(t, t_mid, y), fs_hz, trace.source)


@dataclass(frozen=True)
class Comparison:
    simulated: sufni.SufniAnalysis
    measured: sufni.SufniAnalysis
    fs_hz: float
    velocity_edges: np.ndarray
    simulated_velocity_pct: np.ndarray
    measured_velocity_pct: np.ndarray
    figures: dict  # name -> {"simulated": x, "measured": y, "difference": y - x}
    measured_source: str


def figures(a: sufni.SufniAnalysis) -> dict:
    """The four compared figures of one trace (travel over all samples)."""
    duration = a.travel_mm.size / a.fs_hz
    return {"median_travel_mm": float(np.median(a.travel_mm)),
            "p95_travel_mm": float(np.percentile(a.travel_mm, 95.0)),
            "high_speed_compression_pct": a.bands["high_speed_compression_pct"],
            "bottom_outs_per_min": len(a.bottom_out_at) / duration * 60.0}


def compare(simulated: Trace, measured: Trace, *, max_travel_mm: float,
            split_mm_s: float = sufni.HIGH_SPEED_SPLIT_MM_S,
            simulated_travel_mm: float | None = None) -> Comparison:
    """Both traces at the lower of their rates, read by Sufni's rules, the measured one with its
    fork's stroke max_travel_mm, the simulated one with its fork's travel simulated_travel_mm (None:
    max_travel_mm, one fork's travel for both)."""
    if not (math.isfinite(max_travel_mm) and max_travel_mm > 0):
        raise ParameterError(f"measured fork stroke must be > 0 mm, got {max_travel_mm}")
    sim_travel_mm = max_travel_mm if simulated_travel_mm is None else simulated_travel_mm
    if not (math.isfinite(sim_travel_mm) and sim_travel_mm > 0):
        raise ParameterError(f"simulated fork travel must be > 0 mm, got {sim_travel_mm}")
    fs = min(simulated.fs_hz, measured.fs_hz)
    sim, meas = resample(simulated, fs), resample(measured, fs)
    for name, given, got in (("the simulated ride", simulated, sim), ("the measured trace", measured, meas)):
        if got.travel_mm.size < sufni.SG_MIN_WINDOW:   # Sufni's velocity filter needs its window
            need_hz = (sufni.SG_MIN_WINDOW - 1) / given.duration_s
            raise MeasuredError(
                f"{measured.source}: {measured.travel_mm.size} samples at {measured.fs_hz:g} Hz; both traces are "
                f"compared at the lower rate, {fs:g} Hz, where {name}'s {given.duration_s:g} s is "
                f"{got.travel_mm.size} samples, and Sufni's velocity needs at least {sufni.SG_MIN_WINDOW} "
                f"(give a trace sampled at {need_hz:.3g} Hz or faster)")
    a = sufni.analyse(sim.travel_mm, fs, sim_travel_mm, split_mm_s=split_mm_s)
    b = sufni.analyse(meas.travel_mm, fs, max_travel_mm, split_mm_s=split_mm_s)
    edges = sufni.velocity_edges(np.concatenate([a.velocity_mm_s, b.velocity_mm_s]))
    fa, fb = figures(a), figures(b)
    figs = {k: {"simulated": fa[k], "measured": fb[k], "difference": fb[k] - fa[k]} for k in fa}
    return Comparison(simulated=a, measured=b, fs_hz=fs, velocity_edges=edges,
                      simulated_velocity_pct=sufni.percent_histogram(
                          a.velocity_mm_s[sufni.stroke_samples(a.strokes, a.travel_mm.size)], edges),
                      measured_velocity_pct=sufni.percent_histogram(
                          b.velocity_mm_s[sufni.stroke_samples(b.strokes, b.travel_mm.size)], edges),
                      figures=figs, measured_source=measured.source)


def as_json(c: Comparison) -> dict:
    return {"measured": c.measured_source, "sample_rate_hz": c.fs_hz,
            # full_travel_mm: the measured fork's stroke, as before each fork was read by its own
            "full_travel_mm": c.measured.max_travel_mm, "simulated_travel_mm": c.simulated.max_travel_mm,
            "measured_stroke_mm": c.measured.max_travel_mm, "high_speed_split_mm_s": c.simulated.split_mm_s,
            "simulated_s": c.simulated.travel_mm.size / c.fs_hz, "measured_s": c.measured.travel_mm.size / c.fs_hz,
            **c.figures}


def travels_text(c: Comparison) -> str:
    """The full travels the two traces were read with, in words."""
    sim, meas = c.simulated.max_travel_mm, c.measured.max_travel_mm
    if sim == meas:
        return f"full travel {sim:g} mm (both forks)"
    return f"simulated fork's travel {sim:g} mm, measured fork's stroke {meas:g} mm"


def lines(c: Comparison) -> list[str]:
    out = [f"against {c.measured_source}, both at {c.fs_hz:g} Hz, Sufni's rules, {travels_text(c)}:",
           f"  {'':<28}{'simulated':>11}{'measured':>11}{'meas - sim':>12}"]
    labels = {"median_travel_mm": "median travel [mm]", "p95_travel_mm": "95th percentile travel [mm]",
              "high_speed_compression_pct": "high-speed compression [%]",
              "bottom_outs_per_min": "bottom-outs per minute"}
    for k, f in c.figures.items():
        out.append(f"  {labels[k]:<28}{f['simulated']:>11.2f}{f['measured']:>11.2f}{f['difference']:>+12.2f}")
    return out
