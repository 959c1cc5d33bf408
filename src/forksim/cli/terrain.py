"""Generate a terrain preset and print its length, features and roughness (--plot PNG, --json)."""

from __future__ import annotations

import json
import pathlib

import numpy as np

from forksim import outputs, resources
from forksim import terrain as T
from forksim.cli.common import Parser, input_path, integer, only_with, resolving


def summary(t: T.Terrain) -> dict:
    """What `forksim terrain --json` prints: course facts and the roughness layer's RMS."""
    spec, r = t.spec, t.roughness_z_m
    rough = r[r != 0.0]
    out = {
        "name": spec.name, "source": spec.source, "seed": t.seed, "length_m": t.length_m,
        "dx_m": t.dx_m, "samples": int(t.x_m.size),
        "z_min_m": float(t.z_m.min()), "z_max_m": float(t.z_m.max()), "z_end_m": float(t.z_m[-1]),
        "roughness_class": spec.roughness.iso_class if spec.roughness else None,
        "roughness_rms_m": float(np.sqrt(np.mean(rough**2))) if rough.size else 0.0,
        "roughness_expected_rms_m": (T.expected_rms_m(spec.roughness.iso_class, spec.roughness.n_min_cycles_m,
                                                      spec.roughness.n_max_cycles_m) if spec.roughness else 0.0),
        "features": [{"kind": f.kind, "x_start_m": f.x_start_m, "x_end_m": f.x_end_m, "height_m": f.height_m}
                     for f in t.features],
    }
    return out


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim terrain", description=__doc__)
    ap.add_argument("preset", nargs="?", type=input_path, help=f"preset name ({', '.join(T.preset_names())}) or a .toml path; "
                    "omit to list the presets")
    ap.add_argument("--seed", type=integer(0), default=0, help="random seed (default 0)")
    ap.add_argument("--plot", metavar="PNG", help="write the profile and roughness PSD to this PNG")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    outputs.add_overwrite_flag(ap)
    args = ap.parse_args(argv)
    only_with(args, "--plot", {"--overwrite": False})
    if args.preset is None:
        for name in T.preset_names():
            print(f"{name:<14} {T.load_preset(name).description}")
        return 0
    with resolving("preset"):
        spec = T.load_preset(args.preset)
    if args.plot:
        source = (pathlib.Path(args.preset) if pathlib.Path(args.preset).is_file()
                  else resources.preset_path("terrains", args.preset))
        outputs.figure_file(args.plot, inputs=[source], flag="--plot", replace=args.overwrite)
    t = T.generate(spec, args.seed)
    s = summary(t)
    if args.plot:
        s["plot"] = T.plot_profile(t, args.plot)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(f"{s['name']} (seed {t.seed}): {s['length_m']:g} m, dx {t.dx_m * 1e3:g} mm, {s['samples']} samples; "
          f"z from {s['z_min_m']:.3f} to {s['z_max_m']:.3f} m, ends at {s['z_end_m']:.3f} m")
    if s["roughness_class"]:
        print(f"roughness: ISO 8608 class {s['roughness_class']}, RMS {s['roughness_rms_m'] * 1e3:.1f} mm "
              f"(class over its band: {s['roughness_expected_rms_m'] * 1e3:.1f} mm; rock gardens included)")
    elif s["roughness_rms_m"] > 0:
        print(f"roughness: only in rock gardens, RMS {s['roughness_rms_m'] * 1e3:.1f} mm")
    else:
        print("roughness: none")
    for f in s["features"]:
        span = f"{f['x_start_m']:g}-{f['x_end_m']:g} m" if f["x_end_m"] > f["x_start_m"] else f"{f['x_start_m']:g} m"
        # Feature.height_m: a rock garden's is its peak-to-valley, a climb's the elevation it gains
        what = {"rock_garden": "peak-to-valley", "climb": "elevation gained", "descent": "elevation lost"}
        print(f"  {f['kind']:<12} at {span:<14} {what.get(f['kind'], 'height')} {f['height_m']:.3f} m")
    if args.plot:
        print(f"plot: {s['plot']}")
    return 0
