"""Replay a ride log: its summary again, telemetry plots, a video, or a re-simulation check."""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

import forksim.log
from forksim import outputs
from forksim.cli.common import Parser, given_flag, integer, number, only_with
from forksim.errors import ForksimError, LogError, ParameterError, UsageError
from forksim.log.recover import lost_attachments
from forksim.replay import logged as _replay
from forksim.replay.sufni import HIGH_SPEED_SPLIT_MM_S

# Video bounds, chosen: 240 frames per second is the fastest common slow-motion camera rate (every
# frame is a MuJoCo render); 3840 x 2160 is 4K UHD.
MAX_FPS = 240.0
MAX_WIDTH_PX, MAX_HEIGHT_PX = 3840, 2160
#: The video flags' values when --video is given without them (they act only with --video).
VIDEO_DEFAULTS = {"--fps": 30.0, "--width-px": 640, "--height-px": 360}
#: What --high-speed-split-mm-s acts on: the plots' histograms, the video's, the comparison's bands.
SPLIT_USERS = ("--plot", "--video", "--against")
#: The measured trace's flags' values when --against is given without them (they act only with it).
AGAINST_DEFAULTS = {"--sensor-length-mm": None, "--sensor-resolution-bits": 12, "--measured-stroke-mm": None}


def _even_px(hi: int):
    """An argparse type for a video side [px]: an even integer in 16..hi (H.264's 4:2:0 colour
    planes are half the picture on each side)."""
    import argparse

    parse = integer(16, hi, why="chosen: 4K UHD")

    def even(text: str) -> int:
        x = parse(text)
        if x % 2:
            raise argparse.ArgumentTypeError(f"must be even (the MP4's colour planes are half size), got {x}")
        return x

    even.__name__ = "integer"
    return even


#: The outputs replay writes to a file the user names, the ones --overwrite lets it replace (--plot is
#: a folder of replay's own files, replaced without it).
NAMED_OUTPUTS = ("--video", "--foxglove-layout")


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim replay", description=__doc__)
    ap.add_argument("log", help="a ride's .mcap log")
    ap.add_argument("--json", action="store_true", help="print the summary (and --verify result) as JSON")
    ap.add_argument("--plot", metavar="DIR", help="write suspension telemetry PNGs into DIR")
    ap.add_argument("--video", metavar="FILE.mp4", help="render the ride from its logged poses to an MP4")
    ap.add_argument("--fps", type=number(gt=0.0, hi=MAX_FPS, why="chosen: a slow-motion camera's rate"),
                    help=f"video frame rate [1/s], up to {MAX_FPS:g} (default {VIDEO_DEFAULTS['--fps']:g})")
    ap.add_argument("--width-px", type=_even_px(MAX_WIDTH_PX),
                    help=f"video width [px], even, 16..{MAX_WIDTH_PX} (default {VIDEO_DEFAULTS['--width-px']})")
    ap.add_argument("--height-px", type=_even_px(MAX_HEIGHT_PX),
                    help=f"video height [px], even, 16..{MAX_HEIGHT_PX} (default {VIDEO_DEFAULTS['--height-px']})")
    ap.add_argument("--verify", action="store_true",
                    help="re-simulate from the specs stored in the log and compare telemetry channel by channel "
                         "(over the log's prefix if the ride ended early)")
    ap.add_argument("--allow-incomplete", action="store_true",
                    help="exit 0 for a ride that did not run as configured (diverged, interrupted, or a log "
                         "without its completion marker)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    _add_sufni_arguments(ap)
    outputs.add_overwrite_flag(ap)
    args = ap.parse_args(argv)
    _check_sufni_arguments(args)           # before the defaults fill in what was not given
    only_with(args, "--video", VIDEO_DEFAULTS)
    only_with(args, "--against", AGAINST_DEFAULTS)
    only_with(args, SPLIT_USERS, {"--high-speed-split-mm-s": HIGH_SPEED_SPLIT_MM_S})
    only_with(args, NAMED_OUTPUTS, {"--overwrite": False})
    read = [args.log, args.against]               # what this replay reads: no output may land there
    if args.plot:
        from forksim.replay.plots import AGAINST_FILE, FILES, SUFNI_FILES

        outputs.output_dir(args.plot, inputs=read, files=(*FILES, *SUFNI_FILES, AGAINST_FILE), flag="--plot")
    if args.video:
        from forksim import extras

        outputs.output_file(args.video, inputs=read, flag="--video", replace=args.overwrite,
                            suffixes=(".mp4",), what="video")
        extras.require("video", "imageio_ffmpeg", "forksim replay --video")   # before any plot is written
    if args.foxglove_layout:
        outputs.output_file(args.foxglove_layout, inputs=read, flag="--foxglove-layout", replace=args.overwrite,
                            suffixes=(".json",), what="Foxglove layout")
    if args.video:  # before anything imports mujoco, which picks its GL backend at import
        os.environ.setdefault("MUJOCO_GL", "egl")
    # the measured trace is read before anything is written: a bad --against writes nothing
    args.measured_trace = _read_measured(args) if args.against else None

    log = forksim.log.read(args.log)
    # compared before any output: a stroke the trace exceeds, too few samples, refused first
    args.comparison = _comparison(log, args) if args.against else None
    summary = _replay.summary(log)
    summary.update(_tuned_set(log))
    checks = None
    if args.verify:
        checks = _replay.verify(log, progress=not args.no_progress)
    if args.json:
        out = dict(summary)
        out["log"] = args.log  # as `forksim ride --json` reports it
        if checks is not None:
            out["verify"] = {c.topic: {"identical": c.identical, "detail": c.detail} for c in checks}
        out.update(_sufni_json(log, args))
        print(_replay.strict_json(out))
    else:
        from forksim.cli.ride import _format  # the ride's own summary layout

        print(_format(summary, args.log))
        if checks is not None:
            print("verify (re-simulated from the logged configuration):")
            for c in checks:
                print("  " + c.line())
    if args.plot:
        from forksim.replay.plots import plot_telemetry

        cfg = log.config() or {}
        travel = _travel_m(cfg)
        paths = plot_telemetry(log.channels, args.plot, travel_max_m=travel, title=log.path.stem,
                               split_m_s=args.high_speed_split_mm_s * 1e-3)
        if not args.json:
            print(f"plots: {', '.join(str(p) for p in paths)}")
    _sufni_outputs(log, args)
    if args.video:
        try:
            from forksim.replay.video import render_video
        except Exception as exc:  # noqa: BLE001 -- mujoco fails at import when its GL backend is missing
            gl = os.environ.get("MUJOCO_GL", "")
            raise LogError(f"--video: cannot load MuJoCo's renderer with MUJOCO_GL={gl!r} "
                           f"({type(exc).__name__}: {exc}); try MUJOCO_GL=egl, or MUJOCO_GL=osmesa "
                           "(Debian: apt install libosmesa6)") from None

        n = render_video(log, args.video, fps=args.fps, width_px=args.width_px, height_px=args.height_px,
                         split_m_s=args.high_speed_split_mm_s * 1e-3, progress=not args.no_progress)
        if not args.json:
            print(f"video: {args.video} ({n} frames at {args.fps:g} fps)")
    if checks is not None and not all(c.identical for c in checks):
        bad = next(c for c in checks if not c.identical)
        versions = next(c.detail for c in checks if c.topic == "[versions]")
        hint = ("" if versions.startswith("same") else
                f"; {versions}: the versions verify is tested with are in {_replay.TESTED_VERSIONS_FILE}")
        raise ForksimError(f"{args.log}: verify: {bad.topic} differs ({bad.detail}){hint}")
    if not _replay.complete(log) and not args.allow_incomplete:
        from forksim.log.format import ending_line

        ended = ending_line(summary["outcome"], summary["ended_at_s"], summary["end_cause"])
        raise ForksimError(f"{args.log}: the ride did not run as configured ({ended}); "
                           "exit 1 (--allow-incomplete accepts it)")
    lost = lost_attachments(log)     # said last, once: an error above already names it where it matters
    if lost:
        print(f"forksim replay: warning: {args.log}: {lost}", file=sys.stderr)
    return 0


# --- Foxglove layout, Sufni's rules, measured against simulated ------------------------------------
def _add_sufni_arguments(ap: argparse.ArgumentParser) -> None:
    from forksim.replay.sufni import SPLIT_MAX_MM_S

    ap.add_argument("--foxglove-layout", metavar="PATH.json",
                    help="write a Foxglove layout for this log (3D, fork travel and rate, valve states, "
                         "rider accelerations, events)")
    ap.add_argument("--high-speed-split-mm-s", default=None,
                    type=number(gt=0.0, hi=SPLIT_MAX_MM_S, why="Sufni's own bound"),
                    help=f"low/high-speed boundary of the velocity histograms and bands [mm/s], with --plot, "
                         f"--video or --against (default {HIGH_SPEED_SPLIT_MM_S:g}; Sufni's own default is 200)")
    g = ap.add_argument_group("measured against simulated")
    g.add_argument("--against", metavar="MEASURED",
                   help="a measured ride: Sufni SST v3 file (needs --sensor-length-mm) or CSV of time [s], "
                        "fork travel [mm]; prints the differences, draws against.png into --plot DIR")
    from forksim.export.sufni import SENSOR_LENGTH_MAX_MM, SENSOR_LENGTH_WHY

    g.add_argument("--sensor-length-mm", type=number(gt=0.0, hi=SENSOR_LENGTH_MAX_MM, why=SENSOR_LENGTH_WHY),
                   help=f"the SST file's linear fork sensor length [mm], up to {SENSOR_LENGTH_MAX_MM:g} (SST only)")
    g.add_argument("--sensor-resolution-bits", type=integer(1, 16, why="an SST sample is 16 bits"),
                   help=f"the SST file's sensor resolution [bits] (SST only; default "
                        f"{AGAINST_DEFAULTS['--sensor-resolution-bits']})")
    g.add_argument("--measured-stroke-mm",
                   type=number(MEASURED_STROKE_MIN_MM, SENSOR_LENGTH_MAX_MM, why=MEASURED_STROKE_WHY),
                   help=f"the measured fork's stroke [mm], {MEASURED_STROKE_MIN_MM:g}..{SENSOR_LENGTH_MAX_MM:g}, "
                        f"for Sufni's bottom-out rule (default: the log's travel); at least the measured "
                        f"trace's deepest travel, at most an SST's --sensor-length-mm")


#: Shortest --measured-stroke-mm [mm], chosen: below the shortest suspension forks made (gravel
#: forks, 30 mm of travel); a shorter "stroke" is a typo, and Sufni's bottom-out rule (deeper than
#: stroke - 3 mm) would read most of such a ride as bottomed out.
MEASURED_STROKE_MIN_MM = 25.0
MEASURED_STROKE_WHY = ("chosen: from below the shortest suspension fork's 30 mm (gravel) to 1.5 x a "
                       "downhill fork's 200 mm")


#: The flags that describe an SST file's sensor: refused with a CSV, which holds travel already.
SST_ONLY = ("--sensor-length-mm", "--sensor-resolution-bits")


def _check_sufni_arguments(args) -> None:
    """What the flags' types cannot see alone: an SST file needs its sensor's length; a CSV, whose
    travel is in mm already, takes no sensor flag (it would change nothing)."""
    if args.against and os.path.exists(args.against):
        from forksim.replay.against import is_sst

        if is_sst(args.against):
            if args.sensor_length_mm is None:
                raise UsageError(f"{args.against} is an SST file: give its sensor with --sensor-length-mm", "--against")
            stroke = args.measured_stroke_mm
            if stroke is not None and stroke > args.sensor_length_mm:   # the sensor spans the stroke
                raise UsageError(f"{stroke:g} mm exceeds the SST's {args.sensor_length_mm:g} mm sensor "
                                 f"(--sensor-length-mm), which spans the fork's stroke; give at most "
                                 f"{args.sensor_length_mm:g}", "--measured-stroke-mm")
            return
        if args.against.lower().endswith(".sst"):   # named SST but not one: its reader says what it is
            return
        for flag in SST_ONLY:
            if given_flag(args, flag):
                raise UsageError(f"describes an SST file's sensor, but --against {args.against} is a CSV of "
                                 f"travel in mm; leave {flag} out", flag)


def _read_measured(args):
    from forksim.export import sst
    from forksim.replay import against

    if not against.is_sst(args.against) and args.against.lower().endswith(".sst"):
        sst.read(args.against)      # named SST but not one: its reader says why (bad magic, too short)
    if against.is_sst(args.against):
        return against.read_sst(args.against, sensor_length_mm=args.sensor_length_mm,
                                resolution_bits=args.sensor_resolution_bits)
    return against.read_csv(args.against)


def _comparison(log, args):
    from forksim.replay import against, sufni_ride

    t, x_mm, fs = sufni_ride.fork_trace(log)
    simulated = against.Trace(x_mm, fs, str(log.path))
    return against.compare(simulated, args.measured_trace, max_travel_mm=_measured_stroke_mm(log, args),
                           split_mm_s=args.high_speed_split_mm_s,
                           simulated_travel_mm=sufni_ride.full_travel_m(log) * 1e3)


def _measured_stroke_mm(log, args) -> float:
    """The stroke the measured trace is read with (--measured-stroke-mm, default the log's travel);
    a given one the trace travels deeper than is refused (exit 1)."""
    from forksim.replay import sufni_ride

    if args.measured_stroke_mm is None:     # the log's: a trace past it reads as bottomed out, as in Sufni
        return sufni_ride.full_travel_m(log) * 1e3
    stroke = args.measured_stroke_mm
    deepest = float(np.max(args.measured_trace.travel_mm))
    if deepest > stroke:    # the measured fork travelled further than the stroke it was given
        raise ParameterError(f"--measured-stroke-mm {stroke:g}: the measured {args.against} reaches "
                             f"{deepest:.1f} mm of travel, beyond the stroke; give the measured fork's "
                             f"stroke, at least {deepest:.1f} mm")
    return stroke


def _sufni_json(log, args) -> dict:
    """What --json adds: Sufni's reading of the ride (with --plot), the comparison (with --against)."""
    out = {}
    if args.plot:
        from forksim.replay.sufni_ride import ride_json

        out["sufni"] = ride_json(log, split_mm_s=args.high_speed_split_mm_s)
    if args.against:
        from forksim.replay.against import as_json

        out["against"] = as_json(args.comparison)
    return out


def _sufni_outputs(log, args) -> None:
    """The Foxglove layout, Sufni's figures (with --plot), the comparison (with --against)."""
    if args.foxglove_layout:
        from forksim.replay.layout import write_layout

        path = write_layout(log, args.foxglove_layout)
        if not args.json:
            print(f"foxglove layout: {path} (Foxglove: Layouts -> Import from file, then open {log.path})")
    if args.plot:
        from forksim.replay.plots import plot_sufni
        from forksim.replay.sufni_ride import ride_analysis

        analysis, agree, t = ride_analysis(log, split_mm_s=args.high_speed_split_mm_s)
        paths = plot_sufni(analysis, agree, t, args.plot, title=log.path.stem)
        if not args.json:
            air, bo = agree["airtime"], agree["bottom_outs"]
            print(f"sufni rules: airtime {air['sufni_s']:.2f} s in {air['sufni_count']} "
                  f"(forksim, from tyre forces: {air.get('forksim_s') or 0:.2f} s in {air.get('forksim_count') or 0}"
                  + (f", overlap {air['overlap_of_union']:.2f}" if "overlap_of_union" in air else "")
                  + f"); bottom-outs {bo['sufni']} (forksim {bo['forksim']}); "
                  f"HSC {analysis.bands['high_speed_compression_pct']:.1f} % at {analysis.split_mm_s:g} mm/s")
            print(f"sufni plots: {', '.join(str(p) for p in paths)}")
    if args.against:
        from forksim.replay import against
        from forksim.replay.plots import AGAINST_FILE, plot_against

        comparison = args.comparison
        if not args.json:
            print("\n".join(against.lines(comparison)))
        if args.plot:
            path = plot_against(comparison, os.path.join(args.plot, AGAINST_FILE), title=log.path.stem)
            if not args.json:
                print(f"against plot: {path}")


def _tuned_set(log) -> dict:
    """{"tuned_set": name} when the logged ride rode a shipped tuned set (its damper with the set's
    params table, as `forksim ride --fork electronic-tuned` logs it), so that replay's summary names
    it as the ride's did; else {}."""
    from forksim.compare.tuned import tuned_set_of

    cfg = log.config() or {}
    name = tuned_set_of(cfg.get("fork"), cfg.get("params"))
    return {"tuned_set": name} if name else {}


def _travel_m(cfg: dict) -> float | None:
    """The fork's full travel from the ride config, if it names one (travel_m at any depth)."""
    stack = [cfg]
    while stack:
        d = stack.pop()
        if isinstance(d, dict):
            for k, v in d.items():
                if k in ("travel_m", "fork_travel_m") and isinstance(v, (int, float)):
                    return float(v)
                stack.append(v)
    return None
