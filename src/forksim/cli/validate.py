"""Validate a MuJoCo bicycle against the Meijaard et al. (2007) Whipple benchmark."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import numpy as np

from forksim import outputs
from forksim.cli.common import Parser, exclusive, input_path, number, only_with, parse_number, resolving
from forksim.errors import ParameterError, UsageError
from forksim.validation import report as br
from forksim.validation import stability as bs
from forksim.validation import whipple as W


#: Most speeds in one validation, chosen: each is a linearization of a few tenths of a second; 400 cover
#: 0-10 m/s at 25 mm/s.
MAX_SPEEDS = 400


def _speeds(text: str):
    """--speeds-m-s / --push-speeds-m-s as an argparse type: br.parse_speeds, with the count bounded
    before anything is allocated."""
    import argparse

    if not text.strip():
        return np.zeros(0)
    for item in text.replace(":", ",").split(","):
        if item.strip():
            parse_number(item.strip())        # a plain decimal literal each, as every number flag
    if ":" in text:
        try:
            a, b, step = (float(x) for x in text.split(":"))
            n = (b - a) / step + 1 if step > 0 else 0
        except ValueError:
            n = 0
        if n > MAX_SPEEDS:
            raise argparse.ArgumentTypeError(f"{text!r} is {n:.3g} speeds, more than {MAX_SPEEDS} "
                                             f"(chosen: each is one linearization)")
    try:
        speeds = br.parse_speeds(text)
    except ParameterError as e:
        raise argparse.ArgumentTypeError(str(e).split(": ", 1)[-1]) from None
    if speeds.size > MAX_SPEEDS:
        raise argparse.ArgumentTypeError(f"{speeds.size} speeds, more than {MAX_SPEEDS}")
    return speeds


def _sweep_speeds(text: str):
    """--speeds-m-s as an argparse type: `_speeds`, at least one (the sweep is over them; only the
    push test may be given none)."""
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected at least one speed ('start:stop:step' or "
                                         f"'v1,v2,...' in m/s), got {text!r}")
    return _speeds(text)


def _hold(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        name, sep, val = it.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name] = float(parse_number(val))
        except (ValueError, argparse.ArgumentTypeError):
            raise UsageError(f"expected JOINT=QPOS (m or rad), got {it!r}", "--hold") from None
    return out


#: The flags that name one of the bicycle's own hinges (BikeJoints' roles).
HINGE_FLAGS = ("--steer", "--rear-wheel", "--front-wheel")


def _check_joint_flags(model, args) -> None:
    """A joint flag naming a joint the model lacks is usage (exit 2), as --hold's is: the flag
    named with its dashes and the joints it could name listed."""
    import mujoco

    def named(kind) -> list[str]:
        return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)
                if int(model.jnt_type[j]) == int(kind)]

    def missing(name: str) -> bool:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) < 0

    chain = set(bs.root_chain_names())
    hinges = [n for n in named(mujoco.mjtJoint.mjJNT_HINGE) if n not in chain]
    for flag in HINGE_FLAGS:
        name = getattr(args, flag[2:].replace("-", "_"))
        if missing(name):
            raise UsageError(f"the model has no joint {name!r}; its hinges: {', '.join(hinges) or 'none'}", flag)
    for name in args.free:
        if missing(name):
            own = {args.steer, args.rear_wheel, args.front_wheel}
            others = [n for n in hinges + named(mujoco.mjtJoint.mjJNT_SLIDE) if n not in own | chain]
            raise UsageError(f"the model has no joint {name!r}; the hinges and slides it could keep free: "
                             f"{', '.join(others) or 'none'}", "--free")


def _finite(x):
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _fmt(x: float | None) -> str:
    return "none" if x is None else ("inf" if not math.isfinite(x) else f"{x:.4f}")


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim validate", description=__doc__)
    sub = ap.add_subparsers(dest="what", metavar="MODEL", required=True)
    p = sub.add_parser("bicycle", help="lean/steer eigenvalues vs speed, weave/capsize speeds, push test")
    p.add_argument("--model", default=None, type=input_path,
                   help="MJCF scene with a floor (default: the shipped models/benchmark/scene.xml)")
    p.add_argument("--speeds-m-s", "--speeds", dest="speeds", type=_sweep_speeds, default="0:10:0.25",
                   help="'start:stop:step' or 'v1,v2,...' in m/s (default 0:10:0.25)")
    p.add_argument("--method", action="append", choices=sorted(br.METHODS),
                   help="linearization(s) to run (default: both)")
    p.add_argument("--hold", action="append", default=[], metavar="JOINT=QPOS",
                   help="pin a non-bicycle joint at this value, e.g. --ride-model --ride-tyres --hold fork=0.030 "
                        "(the ride's fork at sag; the default benchmark model has no joint to hold)")
    p.add_argument("--knife-edge-tyres", action="store_true",
                   help="give the wheels knife-edge MuJoCo contacts on the floor (for models whose "
                        "tyres are a force model, e.g. the shipped models/bike)")
    p.add_argument("--ride-model", action="store_true", default=None,
                   help="the ride's bike as the ride builds it (forksim.bike.model.build_model: seated, "
                        "120 mm, 75 kg, rider springs preloaded for the posture); overrides --model; with "
                        "--ride-tyres (its tyres are a force model, not MuJoCo contacts)")
    p.add_argument("--ride-tyres", action="store_true",
                   help="tyre forces from the ride's tyre model (forksim.bike.tire) on flat ground, "
                        "for models without MuJoCo tyre contacts (the shipped models/bike/bike.xml)")
    p.add_argument("--no-joint-damping", action="store_true",
                   help="zero the steer and wheel joints' damping (the lossless Whipple idealization)")
    p.add_argument("--free", action="append", default=[], metavar="JOINT",
                   help="keep this non-bicycle joint's own dynamics (e.g. a compliant rider's "
                        "rider_roll) instead of holding it rigid; repeatable")
    p.add_argument("--root", default="root",
                   help="free joint of the rear frame; without one, the chain root_x..root_pitch")
    p.add_argument("--steer", default="steer", help="steer hinge")
    p.add_argument("--rear-wheel", default="rear_wheel", help="rear wheel hinge")
    p.add_argument("--front-wheel", default="front_wheel", help="front wheel hinge")
    p.add_argument("--push-speeds-m-s", type=_speeds, default="3,5",
                   help="speeds of the nonlinear push test, '' for none (default 3,5)")
    p.add_argument("--push-impulse-n-s", type=number(gt=0.0, hi=1000.0, why="chosen: 100 x the default push"),
                   default=10.0,
                   help="lateral impulse on the rear frame (default 10 N s over 0.1 s)")
    p.add_argument("--plot", metavar="PNG", help="write the eigenvalue-vs-speed plot here")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-progress", action="store_true")
    outputs.add_overwrite_flag(p)
    args = ap.parse_args(argv)
    only_with(args, "--plot", {"--overwrite": False})
    if args.plot:
        outputs.figure_file(args.plot, inputs=[args.model], flag="--plot", replace=args.overwrite)

    speeds = args.speeds
    names = dict(steer=args.steer, rear_wheel=args.rear_wheel, front_wheel=args.front_wheel)
    hold = _hold(args.hold)
    exclusive(args, "--ride-tyres", "--knife-edge-tyres", "the tyres are one or the other")
    if args.ride_model:
        if args.knife_edge_tyres:
            raise UsageError("goes with --ride-tyres, not --knife-edge-tyres", "--ride-model")
        only_with(args, "--ride-tyres", {"--ride-model": None})   # without tyres the bike has no contacts
        from forksim.bike.model import build_model

        def load():
            return build_model().model
        args.model = "forksim.bike.model.build_model()"
    else:
        if args.model is None:
            args.model = str(br.benchmark_scene())

        def load():
            return br.load_model(args.model)
    model = load()
    _check_joint_flags(model, args)
    try:
        joints = bs.BikeJoints.detect(model, root=args.root, **names)
    except ParameterError as e:     # neither --root nor the root_* chain: the flag named nothing
        raise UsageError(str(e), "--root") from None

    def make_model():
        m = br.knife_edge_variant(args.model, joints) if args.knife_edge_tyres else load()
        return br.without_joint_damping(m, joints) if args.no_joint_damping else m

    make_ground = None
    if args.ride_tyres:
        from forksim.validation.tyre import RideTyres
        make_ground = RideTyres
    with resolving("--hold"):       # a joint name the model lacks: usage, listing the ones it has
        sw = br.sweep(args.model, speeds, joints=joints, hold=hold, make_model=make_model,
                      make_ground=make_ground, methods=tuple(args.method or ("simulated", "stiff")),
                      free=tuple(args.free),
                      progress=not args.no_progress)
    out = br.summary(sw)
    out["tyres"] = "ride" if args.ride_tyres else ("knife-edge" if args.knife_edge_tyres else "model")
    out["joint_damping"] = not args.no_joint_damping
    out["hold"], out["free"] = hold, list(args.free)
    out["push"] = []
    if args.push_speeds_m_s.size:
        m = make_model()
        opts = br.METHODS["simulated"]
        if make_ground is not None:
            opts = dataclasses.replace(opts, settle_s=br.TYRE_SETTLE_S)
        lin = bs.BicycleLinearizer(m, joints, opts, hold=hold, free=tuple(args.free),
                                   ground=make_ground(m) if make_ground else None)
        for v in args.push_speeds_m_s:
            r = bs.push_test(lin, float(v), impulse_n_s=args.push_impulse_n_s)
            out["push"].append({"speed_m_s": float(v), "impulse_n_s": r.impulse_n_s,
                                "recovered": r.recovered, "fell": r.fell,
                                "max_abs_lean_rad": float(abs(r.lean_rad).max()),
                                "final_abs_lean_rad": float(abs(r.lean_rad[-1])),
                                "duration_s": float(r.time_s[-1])})
    if make_ground is None and not args.free:
        # free-run identification: 4 observed states, so only for contact tyres and a rigid rider
        lin = bs.BicycleLinearizer(make_model(), joints, hold=hold, free=tuple(args.free))
        out["free_run"] = {}
        for v in (3.0, 5.0):
            got = W.classify(bs.identify_from_simulation(lin, v), v)
            want = W.classify(sw.reference.eigenvalues(v), v)
            out["free_run"][f"{v:g}"] = {
                k: {"mujoco": [got[k].real, got[k].imag], "reference": [want[k].real, want[k].imag],
                    "error_re": got[k].real / want[k].real - 1.0,
                    "error_im": got[k].imag / want[k].imag - 1.0 if want[k].imag else 0.0}
                for k in want if k in got}
    if args.plot:
        out["plot"] = str(br.plot(sw, args.plot))
    if args.json:   # strict JSON: a range open to the grid's end (inf) becomes null
        print(json.dumps(_finite(out), indent=2, allow_nan=False))
        return 0
    ref = out["reference"]
    print(f"model {out['model']}  (dt = {out['timestep_s'] * 1e3:g} ms)")
    print(f"{'':28s}{'weave m/s':>12s}{'capsize m/s':>13s}")
    if ref["is_benchmark"]:
        print(f"{'published (Meijaard 2007)':28s}{ref['published_weave_speed_m_s']:>12.4f}"
              f"{ref['published_capsize_speed_m_s']:>13.4f}")
    print(f"{'Whipple model of this MJCF':28s}{_fmt(ref['weave_speed_m_s']):>12s}"
          f"{_fmt(ref['capsize_speed_m_s']):>13s}")
    for name in sw.modes:
        e = out[name]
        print(f"{'MuJoCo ' + name:28s}{_fmt(e['weave_speed_m_s']):>12s}{_fmt(e['capsize_speed_m_s']):>13s}")
    for name in sw.modes:
        if not any(out[name]["eigenvalues"].values()):       # not four roots: list them all
            for v, roots in out[name]["roots"].items():
                print(f"  {name} v={v} m/s: " + "  ".join(f"{a:+.3f}{b:+.3f}i" for a, b in roots))
        for v, roots in out[name]["eigenvalues"].items():
            if not roots:
                continue
            txt = "  ".join(f"{k} {r['mujoco'][0]:+.4f}{r['mujoco'][1]:+.4f}i "
                            f"({100 * r['error_re']:+.2f}%, {100 * r['error_im']:+.2f}%)"
                            for k, r in roots.items())
            print(f"  {name} v={v} m/s: {txt}")
    for v, roots in out.get("free_run", {}).items():
        txt = "  ".join(f"{k} {r['mujoco'][0]:+.4f}{r['mujoco'][1]:+.4f}i "
                        f"({100 * r['error_re']:+.2f}%, {100 * r['error_im']:+.2f}%)" for k, r in roots.items())
        print(f"  free run v={v} m/s: {txt}")
    for r in out["push"]:
        verdict = "recovers" if r["recovered"] else ("falls" if r["fell"] else "neither")
        print(f"push {r['impulse_n_s']:g} N s at {r['speed_m_s']:g} m/s: {verdict} "
              f"(max |lean| {r['max_abs_lean_rad']:.3f} rad)")
    if args.plot:
        print(f"plot: {out['plot']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
