"""Run a design sweep from a TOML spec: cached, resumable, local processes or a Dask cluster."""

from __future__ import annotations

import json
import pathlib
import sys

from forksim import outputs
from forksim.cli.common import Parser, dask_address, dask_client, exclusive, input_path, workers


#: The files a sweep writes in its output folder (checked against the spec before it runs).
SWEEP_FILES = ("cases.csv", "cases.parquet", "designs.csv", "designs.parquet", "summary.json", "pareto.png")


#: The shipped sweep --help names as an example (sweeps/spool-preload.toml).
SHIPPED_EXAMPLE = "spool-preload"
#: The flags that say how the cases run or what they draw: a dry run runs and draws nothing, so each
#: is refused beside --dry-run (it would be ignored).
RUN_ONLY = ("--workers", "--dask", "--no-plots")


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim sweep", description=__doc__)
    ap.add_argument("spec", type=input_path,
                    help=f"sweep spec TOML, or a shipped one by name (e.g. {SHIPPED_EXAMPLE}; `forksim sweep "
                         f"{SHIPPED_EXAMPLE} --dry-run` lists its cases); the format: docs/sweep.md in forksim's "
                         f"source repository")
    ap.add_argument("--out", default=None, help="output folder (default: logs/sweeps/<sweep name>)")
    ap.add_argument("--cache", default=None, help="case cache folder (default: <out>/cache)")
    ap.add_argument("--workers", type=workers(), default=None,
                    help="local worker processes, up to 4 per core (default 1: in this process)")
    ap.add_argument("--dask", metavar="ADDRESS", type=dask_address, default=None,
                    help="run the cases on a Dask distributed scheduler, e.g. tcp://host:8786")
    ap.add_argument("--no-plots", action="store_true", help="write the tables only")
    ap.add_argument("--dry-run", action="store_true", help="check the spec, count the cases and cached ones; run nothing")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    for flag in RUN_ONLY:
        exclusive(args, "--dry-run", flag, "a dry run runs nothing")
    args.workers = 1 if args.workers is None else args.workers

    from forksim.sweep import expand, load, run_sweep
    from forksim.sweep.cache import CaseCache

    spec = load(args.spec)
    out = pathlib.Path(args.out) if args.out else outputs.child(pathlib.Path("logs") / "sweeps", spec.name,
                                                                 what=f"{args.spec}: sweep.name")
    # every check first, making nothing (a dry run stops after them): a refusal leaves no folder behind
    files = sweep_files(spec)
    outputs.output_dir(out, inputs=[args.spec], files=files, flag="--out" if args.out else None, create=False)
    if args.cache:
        outputs.output_dir(args.cache, inputs=[args.spec], flag="--cache", create=False)
    if args.dry_run:
        cases = expand(spec)
        unique = {c.hash: c for c in cases}
        cache = CaseCache(args.cache or out / "cache", spec.evaluator)
        cached = sum(1 for c in unique.values() if cache.get(c) is not None)
        summary = {"sweep": spec.name, "cases": len(cases), "unique_cases": len(unique), "cached": cached}
        print(json.dumps(summary) if args.json else
              f"{spec.name}: {len(cases)} cases ({len(unique)} distinct), {cached} already cached")
        return 0
    with dask_client(args.dask) as client:          # the extra and the scheduler, before any folder
        cases = expand(spec)                        # and every case's check: a refused one makes none
        outputs.output_dir(out, inputs=[args.spec], files=files, flag="--out" if args.out else None)
        if args.cache:
            outputs.output_dir(args.cache, inputs=[args.spec], flag="--cache")
        res = run_sweep(spec, out, cache_dir=args.cache, workers=args.workers, client=client,
                        progress=not args.no_progress, plots=not args.no_plots, cases=cases)
    s = res.summary
    if args.json:
        print(json.dumps(s, default=str))
        return _status(s, out)
    ran = (f" on {s['executor']} ({_count(s['workers'], 'worker')})" if s["workers"]
           else "")     # every case came from the cache: nothing ran, no executor to name
    print(f"{spec.name}: {_count(s['cases'], 'case')}, {s['computed']} computed, {s['cached']} from cache, "
          f"{s['failed_cases']} failed, {s['wall_s']:.1f} s{ran}")
    for err in s["errors"][:3]:
        print(f"  failed: {err}")
    if s["feasible"] is not None:
        print(f"feasible designs (all constraints hold): {len(s['feasible'])}")
        for d in s["feasible"]:
            print("  " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()))
    front = ', '.join(d['design'] for d in s['pareto']) or 'none'
    if len(spec.objectives) == 1:   # one objective: its front is the best design, or the tied best
        print(f"best design(s) on {spec.objectives[0].label}: {front}")
    else:
        print(f"Pareto designs: {front}")
    print(f"results: {out}/cases.csv, {out}/designs.csv, plots in {out}")
    return _status(s, out)


def _status(summary: dict, out: pathlib.Path) -> int:
    """The sweep's exit status once its tables and plots are written (they stay): 1, with one
    stderr line, when a case failed (its error is in cases.csv), else 0."""
    n = summary["failed_cases"]
    if not n:
        return 0
    print(f"forksim sweep: {_count(n, 'case')} failed; see {out}/cases.csv (its error column)", file=sys.stderr)
    return 1


def sweep_files(spec) -> tuple[str, ...]:
    """What a sweep of `spec` writes in its output folder: its tables, summary and plots, with a
    metric plot per scenario (forksim.sweep.plots.metric_plot_name)."""
    from forksim.sweep.plots import metric_plot_name

    return SWEEP_FILES + tuple(metric_plot_name(s.name) for s in spec.scenarios)


def _count(n: int, noun: str) -> str:
    """'1 worker', '2 workers'."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
