"""Run a design sweep from a TOML spec: cached, resumable, local processes or a Dask cluster."""

from __future__ import annotations

import json
import pathlib

from forksim import outputs
from forksim.cli.common import Parser, integer


#: The files a sweep writes in its output folder (checked against the spec before it runs).
SWEEP_FILES = ("cases.csv", "cases.parquet", "designs.csv", "designs.parquet", "summary.json", "pareto.png")


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim sweep", description=__doc__)
    ap.add_argument("spec", help="sweep spec TOML (see docs/sweep.md and sweeps/*.toml)")
    ap.add_argument("--out", default=None, help="output folder (default: logs/sweeps/<sweep name>)")
    ap.add_argument("--cache", default=None, help="case cache folder (default: <out>/cache)")
    ap.add_argument("--workers", type=integer(1), default=1, help="local worker processes (default 1: in this process)")
    ap.add_argument("--dask", metavar="ADDRESS", default=None,
                    help="run the cases on a Dask distributed scheduler, e.g. tcp://host:8786")
    ap.add_argument("--no-plots", action="store_true", help="write the tables only")
    ap.add_argument("--dry-run", action="store_true", help="check the spec, count the cases and cached ones; run nothing")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)

    from forksim.sweep import expand, load, run_sweep
    from forksim.sweep.cache import CaseCache

    spec = load(args.spec)
    out = pathlib.Path(args.out) if args.out else outputs.child(pathlib.Path("logs") / "sweeps", spec.name,
                                                                 what=f"{args.spec}: sweep.name")
    if args.dry_run:   # writes nothing, but names an output the real run would refuse
        from forksim.errors import OutputError

        for path, flag in ((out, "--out" if args.out else None), (args.cache and pathlib.Path(args.cache), "--cache")):
            if path and path.exists() and not path.is_dir():
                raise OutputError(f"{flag} {path}" if flag else str(path), "is a file, not a folder")
        cases = expand(spec)
        unique = {c.hash: c for c in cases}
        cache = CaseCache(args.cache or out / "cache", spec.evaluator)
        cached = sum(1 for c in unique.values() if cache.get(c) is not None)
        summary = {"sweep": spec.name, "cases": len(cases), "unique_cases": len(unique), "cached": cached}
        print(json.dumps(summary) if args.json else
              f"{spec.name}: {len(cases)} cases ({len(unique)} distinct), {cached} already cached")
        return 0
    outputs.output_dir(out, inputs=[args.spec], files=SWEEP_FILES, flag="--out" if args.out else None)
    if args.cache:
        outputs.output_dir(args.cache, inputs=[args.spec], flag="--cache")
    res = run_sweep(spec, out, cache_dir=args.cache, workers=args.workers, dask_address=args.dask,
                    progress=not args.no_progress, plots=not args.no_plots)
    s = res.summary
    if args.json:
        print(json.dumps(s, default=str))
        return 0
    print(f"{spec.name}: {s['cases']} cases, {s['computed']} computed, {s['cached']} from cache, "
          f"{s['failed_cases']} failed, {s['wall_s']:.1f} s on {s['executor']} ({s['workers']} workers)")
    for err in s["errors"][:3]:
        print(f"  failed: {err}")
    if s["feasible"] is not None:
        print(f"feasible designs (all constraints hold): {len(s['feasible'])}")
        for d in s["feasible"]:
            print("  " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()))
    print(f"Pareto designs: {', '.join(d['design'] for d in s['pareto']) or 'none'}")
    print(f"results: {out}/cases.csv, {out}/designs.csv, plots in {out}")
    return 0
