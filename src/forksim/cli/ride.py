"""Ride the bike over a course with a fork damper in the loop; print a summary, log to MCAP."""

from __future__ import annotations

import hashlib
import json
import pathlib
import re

from forksim.cli.common import Parser, check_fork, flag_type, input_path, resolving
from forksim.errors import ForksimError, ParameterError, UsageError


#: The ride's config fields whose range is known only once the ride is set up (the course's length,
#: the damper's piston stroke), and the flag that sets each: a value out of that range is usage.
RANGE_FLAGS = {"start_x_m": "--start-x-m", "travel_m": "--travel-mm"}


def _parser():
    from forksim import schema
    from forksim.bike.config import POSTURES, RideConfig

    d = RideConfig()

    def bounded(field, scale=1.0):   # the flag's value checked against RideConfig's own rule
        return flag_type(RideConfig, field, scale=scale)

    ap = Parser(prog="forksim ride", description=__doc__)
    ap.add_argument("--terrain", default=d.terrain, help=f"preset name or .toml path (default {d.terrain})")
    ap.add_argument("--fork", default=d.fork,
                    help="damper: auto, auto-onset, auto-noqr, rigid, linear, two-stage, lockout, electronic, "
                         "a shipped tuned set (<damper>-tuned, e.g. linear-tuned: forksim compare --tuned) or "
                         f"package.module:Class (default {d.fork})")
    ap.add_argument("--params", default=None, type=input_path, help="damper params TOML (not with a tuned set, which brings its own)")
    ap.add_argument("--duration-s", type=bounded("duration_s"), default=d.duration_s,
                    help=f"simulated time (default {d.duration_s:g})")
    ap.add_argument("--speed-m-s", type=bounded("speed_m_s"), default=d.speed_m_s,
                    help=f"target speed (default {d.speed_m_s:g})")
    ap.add_argument("--start-x-m", type=bounded("start_x_m"), default=d.start_x_m,
                    help=f"where on the course the ride starts (default {d.start_x_m:g})")
    ap.add_argument("--seed", type=bounded("seed"), default=d.seed, help=f"terrain seed (default {d.seed})")
    ap.add_argument("--planar", action="store_true", help="roll and yaw removed (clean A/B comparisons)")
    ap.add_argument("--posture", choices=POSTURES, default=d.posture, help=f"rider posture (default {d.posture})")
    ap.add_argument("--power-w", type=bounded("power_w"), default=d.power_w,
                    help=f"pedalling power (default {d.power_w:g})")
    ap.add_argument("--cadence-rpm", type=bounded("cadence_rpm"), default=d.cadence_rpm,
                    help=f"cadence; 0 = steady drive (default {d.cadence_rpm:g})")
    ap.add_argument("--travel-mm", type=bounded("travel_m", 1000.0), default=d.travel_m * 1000,
                    help=f"fork travel (default {d.travel_m * 1000:g})")
    ap.add_argument("--sag", type=bounded("sag_fraction"), default=d.sag_fraction,
                    help=f"sag fraction of travel (default {d.sag_fraction:g})")
    ap.add_argument("--rider-mass-kg", type=bounded("rider_mass_kg"), default=d.rider_mass_kg,
                    help=f"rider mass, {schema.rule_of(RideConfig, 'rider_mass_kg').bounds_text()} kg: the rider "
                         f"model's masses and the spring's sag setup scale with it (default {d.rider_mass_kg:g})")
    ap.add_argument("--spring", choices=("air", "coil"), default=d.spring, help=f"main spring (default {d.spring})")
    ap.add_argument("--fork-friction-n", type=bounded("fork_friction_n"), default=d.fork_friction_n,
                    help=f"fork seal + bushing sliding friction; break-out is 1.6 times it (default {d.fork_friction_n:g})")
    ap.add_argument("--tyre-pressure-bar", type=bounded("tyre_pressure_bar"), default=d.tyre_pressure_bar,
                    help=f"tyre inflation pressure, gauge (default {d.tyre_pressure_bar:g})")
    ap.add_argument("--out", default=None, metavar="FILE.mcap",
                    help="MCAP log path, never replaced (default logs/<terrain>_<fork>_s<seed>_<config digest>.mcap, "
                         "with _2, _3, ... if taken)")
    ap.add_argument("--no-log", action="store_true", help="do not write a log")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _shipped_inputs(terrain: str) -> list:
    """The files a ride reads besides --params: its terrain file (a path, or the shipped preset of
    that name) and the shipped bike model; an output must not land on any of them."""
    from forksim import resources

    course = pathlib.Path(terrain) if pathlib.Path(terrain).is_file() else resources.preset_path("terrains", terrain)
    return [course, resources.model_xml("bike"), resources.model_xml("bike", "scene.xml")]


def config_digest(config) -> str:
    """8 hex digits naming everything that defines a ride: its configuration and, when its damper
    params come from a file, that file's bytes (an edited file is another ride)."""
    h = hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True, default=str).encode())
    if isinstance(config.params, str):
        from forksim.schema import MAX_TEXT_BYTES

        try:  # no more than a params file may hold: the ride refuses a larger one (or /dev/zero) in one line
            with open(config.params, "rb") as f:
                h.update(f.read(MAX_TEXT_BYTES + 1))
        except OSError:
            pass  # the ride itself reports the unreadable file
    return h.hexdigest()[:8]


def default_log_name(config, folder: str = "logs", fork_name: str | None = None) -> str:
    """logs/<terrain>_<fork>_s<seed>_<config digest>.mcap, or with _2, _3, ... when that log (or its
    partial log) already exists: a ride never replaces an earlier one. fork_name: what the user
    called the fork, where it is not config.fork (a tuned set, `linear-tuned`)."""
    from forksim.log.writer import partial_path

    fork = fork_name or config.fork
    safe = re.sub(r"[^A-Za-z0-9._-]+", "-", f"{config.terrain_name}_{fork}_s{config.seed}_{config_digest(config)}")
    base = pathlib.Path(folder) / safe
    path, k = base.with_name(base.name + ".mcap"), 2
    while path.exists() or partial_path(path).exists():
        path, k = base.with_name(f"{base.name}_{k}.mcap"), k + 1
    return str(path)


def _tuned(summary: dict) -> str:
    return f" (tuned set {summary['tuned_set']})" if summary.get("tuned_set") else ""


def _format(summary: dict, log_path: str | None, terrain: str | None = None) -> str:
    """The summary as text; `terrain`: the course as the user named it (a shipped file found by a
    relative path is shown as given, not as its installed path), else the summary's."""
    s = summary
    lines = [
        f"ride: {terrain or s['terrain']}, fork {s['fork']}{_tuned(s)}, seed {s['seed']}, {'planar' if s['planar'] else '3-D'}",
        f"  distance        {s['distance_m']:8.1f} m in {s['duration_s']:.1f} s (mean {s['mean_speed_m_s']:.2f} m/s)",
        f"  upright         {'yes' if s['upright'] else 'NO'} (max |lean| {s['max_abs_lean_deg']:.1f} deg)",
        f"  on course       {'yes' if s['on_course'] else 'NO'} (max |offset| {s['max_abs_lateral_offset_m']:.2f} m)",
        f"  travel used     {s['max_travel_mm']:8.1f} mm ({100 * s['travel_used_fraction']:.0f} % of travel)",
        f"  bottom-outs     {s['bottom_outs']:8d} (times the bumper engaged)",
        f"  top-outs        {s['top_outs']:8d} (times the fork reached full extension)",
        f"  peak fork force {s['peak_fork_force_n']:8.0f} N (axial: spring, damper, friction, bumper, stop)",
    ]
    if "rim_strikes" in s:
        lines.append(f"  rim strikes     {s['rim_strikes']:8d}")
    from forksim.metrics import summary as sm

    lk = s.get("locked_fraction")
    if lk is None:      # no sample has the rule's whole window behind it
        from forksim.metrics.events import LOCKED_MIN_S

        lines.append(f"  {sm.STILL_LABEL:<15} n/a (a ride shorter than the rule's {LOCKED_MIN_S * 1e3:.0f} ms window)")
    else:
        lines.append(f"  {sm.STILL_LABEL:<15} {100 * lk:7.1f} % of the time ({sm.STILL_MEANING})")
    open_label = sm.OPEN_VALVE_LABELS.get(s.get("open_valve"), sm.OPEN_VALVE_LABELS["qr_open"])
    for key, label in (("lock_valve_fraction", sm.LOCK_VALVE_LABEL), ("qr_open_fraction", open_label)):
        v = s.get(key)
        lines.append(f"  {label:<15} {'n/a' if v is None else f'{100 * v:7.1f} % of the time'}")
    if "outcome" in s:
        from forksim.log.format import ending_line

        lines.append(f"  ended           {ending_line(s['outcome'], s['ended_at_s'], s['end_cause'])}")
    if log_path:
        lines.append(f"log: {log_path}")
    return "\n".join(lines)


def _fork_and_params(args):
    """--fork and --params as the ride takes them: a shipped tuned set (`linear-tuned`) rides its
    damper (`linear`) with the set's params table, so the log records what rode."""
    from forksim.compare.dampers import base_damper, is_tuned

    if not is_tuned(args.fork):
        return args.fork, args.params
    if args.params is not None:
        raise UsageError(f"a tuned set ({args.fork}) brings its own params; give --params with "
                         f"--fork {base_damper(args.fork)} instead", "--params")
    from forksim.compare.tuned import shipped_params

    with resolving("--fork"):
        return base_damper(args.fork), shipped_params(args.fork)


def main(argv: list[str]) -> int:
    from forksim.bike.config import RideConfig

    args = _parser().parse_args(argv)
    if args.no_log and args.out:
        raise UsageError("--no-log writes no log, so there is nothing to write to --out; give one of them", "--out")
    if args.out and pathlib.Path(args.out).name.endswith(".partial.mcap"):
        raise UsageError(f"{args.out}: a name ending in .partial.mcap is what a ride's log is called until it "
                         "has finished; give the finished log's name", "--out")
    fork, params = _fork_and_params(args)
    terrain = input_path(args.terrain)      # a relative path naming a shipped file: that file
    config = RideConfig(terrain=terrain, seed=args.seed, fork=fork, params=params,
                        spring=args.spring, sag_fraction=args.sag, travel_m=args.travel_mm / 1000.0,
                        posture=args.posture, cadence_rpm=args.cadence_rpm, power_w=args.power_w,
                        speed_m_s=args.speed_m_s, duration_s=args.duration_s, planar=args.planar,
                        start_x_m=args.start_x_m, fork_friction_n=args.fork_friction_n,
                        tyre_pressure_bar=args.tyre_pressure_bar, rider_mass_kg=args.rider_mass_kg)
    with resolving("--terrain"):
        config.terrain_spec()
    with resolving("--fork"):
        check_fork(args.fork)
    log_path = None
    if not args.no_log:
        from forksim import outputs
        from forksim.log.writer import check_new_log

        log_path = args.out or default_log_name(config, fork_name=args.fork)
        outputs.output_file(log_path, inputs=[args.params, *_shipped_inputs(terrain)],
                            flag="--out" if args.out else None, replace=True,   # a log: check_new_log's rule
                            suffixes=(".mcap",), what="log")
        check_new_log(log_path)
    from forksim.bike.ride import run_ride      # after the checks: its kernels take seconds to load
    from forksim.bike.setup import SetupError

    try:
        result = run_ride(config, log_path=log_path, progress=not args.no_progress)
    except SetupError as exc:      # raised while the ride is set up, before its log is opened
        words = exc.describe(sag="--sag", travel="--travel-mm", rider="--rider-mass-kg")
        if exc.working_sag is not None:     # the flag's value is out of the range this fork can take
            raise UsageError(words, "--sag") from None
        error = ParameterError(f"equal setup: {words}")
        _report_partial(log_path, error, args.json)
        raise error from None
    except (ForksimError, KeyboardInterrupt) as exc:
        if isinstance(exc, ParameterError) and exc.key in RANGE_FLAGS:  # a flag's value out of the range
            raise UsageError(exc.problem, RANGE_FLAGS[exc.key]) from None  # the course or damper allows
        _report_partial(log_path, exc, args.json)
        raise
    summary = result.summary  # with how the ride ended (finished, or end-of-course)
    if args.fork != config.fork:     # a tuned set: its damper rode, under the set's name
        summary = {**summary, "tuned_set": args.fork}
    if args.json:
        from forksim.replay.logged import strict_json

        print(strict_json({**summary, "log": log_path}))
    else:
        print(_format(summary, log_path, terrain=args.terrain))
    return 0


def _why_incomplete(exc: BaseException) -> str:
    """How the ride ended, in the words of its log's completion marker (not a class name)."""
    from forksim.bike.logpump import completion_of

    c = completion_of(0, 0.0, exc)
    return f"{c.outcome} ({c.cause})" if c.outcome == "interrupted" and c.cause else c.outcome


def _report_partial(log_path: str | None, exc: BaseException, as_json: bool) -> None:
    """On stdout, where the log of a ride that did not finish is (the one stderr line is the error's)."""
    from forksim.log.writer import partial_path

    partial = str(partial_path(log_path)) if log_path is not None and partial_path(log_path).exists() else None
    if as_json:     # a machine reading stdout learns the ride failed, log or none (--no-log)
        print(json.dumps({"log": partial, "complete": False, "error": str(exc) or type(exc).__name__}))
    elif partial is not None:
        print(f"log (incomplete: {_why_incomplete(exc)}): {partial}")
