"""Export a ride log for another tool: `forksim export sufni LOG -o ride.SST` (Sufni's SST v3)."""

from __future__ import annotations

import json
import sys

import forksim.log
from forksim import outputs
from forksim.cli.common import Parser, integer, number
from forksim.errors import ParameterError
from forksim.export.sst import START_UNIX_S_MAX
from forksim.export.sufni import SENSOR_LENGTH_MAX_MM, SENSOR_LENGTH_WHY, SUFNI_SUFFIX


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim export", description=__doc__)
    sub = ap.add_subparsers(dest="format", required=True, metavar="FORMAT")
    sp = sub.add_parser("sufni", help="the fork channel as a Sufni SST v3 file (front: linear fork sensor)",
                        description="Write the log's fork travel as the raw counts of Sufni's DAQ (SST v3), "
                                    "and print the setup to enter in the Sufni app.")
    sp.add_argument("log", help="a ride's .mcap log")
    sp.add_argument("-o", "--out", required=True, metavar="FILE.SST",
                    help="SST file to write (Sufni lists only names ending in upper-case .SST, e.g. 00001.SST)")
    sp.add_argument("--sensor-length-mm", type=number(gt=0.0, hi=SENSOR_LENGTH_MAX_MM, why=SENSOR_LENGTH_WHY),
                    default=None, help=f"linear sensor length, up to {SENSOR_LENGTH_MAX_MM:g} mm (default: the "
                                       "stroke rounded up to the next 25 mm)")
    sp.add_argument("--start-unix-s", type=integer(0, START_UNIX_S_MAX, why="the SST header's int64"), default=None,
                    help="start time to write, 0..2^63-1 (default: the log's, its first fork sample; forksim logs "
                         "count from 0, so 1970-01-01)")
    sp.add_argument("--json", action="store_true", help="print what was written and the setup as JSON")
    outputs.add_overwrite_flag(sp)
    args = ap.parse_args(argv)
    # the suffix read as the SST format's (any case); the line says what Sufni itself lists, as the
    # warning on a lower-case name does
    outputs.output_file(args.out, inputs=[args.log], flag="--out", replace=args.overwrite,
                        suffixes=(".sst",), what="Sufni SST file",
                        ends_in=f"{SUFNI_SUFFIX} (Sufni lists only upper case; .sst is written with a warning)")

    from forksim.export import sufni as _sufni

    log = forksim.log.read(args.log)
    try:
        out = _sufni.export_log(log, args.out, sensor_length_mm=args.sensor_length_mm,
                                start_unix_s=args.start_unix_s)
    except _sufni.SensorTooShort as e:   # the flag's value against the log: run time, exit 1
        raise ParameterError(f"--sensor-length-mm {args.sensor_length_mm:g}: {e.problem} "
                             f"({args.log})") from None
    if args.json:
        print(json.dumps({"sst": str(out.path), "samples": out.samples, "sample_rate_hz": out.rate_hz,
                          "start_unix_s": out.start_unix_s, "clamped_low": out.clamped_low,
                          "clamped_high": out.clamped_high, "setup": out.setup.as_dict()}, indent=2))
    else:
        print(f"sst: {out.path} ({out.samples} samples at {out.rate_hz} Hz, {out.samples / out.rate_hz:.1f} s; "
              f"rear channel absent)")
        for line in _sufni.setup_lines(out.setup):
            print(line)
    # a lower-case .sst is still an SST file (replay --against reads it): written, and said once
    if not out.path.name.endswith(_sufni.SUFNI_SUFFIX):
        print(f"forksim export: warning: {out.path}: Sufni lists only files ending in upper-case "
              f"{_sufni.SUFNI_SUFFIX} (e.g. 00001.SST); rename it before importing it there", file=sys.stderr)
    if out.setup.head_angle_unknown:
        print(f"forksim export: warning: {args.log}: the head angle is unknown, {out.setup.head_angle_unknown}; "
              f"{out.path} holds the travel, which needs none (enter head angle 90 deg in Sufni to see "
              f"it as forksim logs it)", file=sys.stderr)
    from forksim.replay import logged

    if not logged.complete(log):     # the file holds what was simulated: written, exit 0, but said
        from forksim.log.format import ending_line

        e = logged.ending(log)
        print(f"forksim export: warning: {args.log}: the ride did not run as configured "
              f"({ending_line(e['outcome'], e['ended_at_s'], e['end_cause'])}); {out.path} holds its "
              f"{out.samples / out.rate_hz:.1f} s up to there", file=sys.stderr)
    if out.clamped_low or out.clamped_high:
        print(f"forksim export: warning: {out.clamped_low} samples above full extension and {out.clamped_high} "
              f"beyond the {out.setup.sensor_length_mm:g} mm sensor were clamped to the count range",
              file=sys.stderr)
    return 0
