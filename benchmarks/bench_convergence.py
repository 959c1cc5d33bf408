"""Convergence benchmark: every compare metric at 1 ms against 0.5 ms and 0.25 ms steps.

    python benchmarks/bench_convergence.py                 # edge + drop scenarios, every damper
    python benchmarks/bench_convergence.py --out docs --workers 2
    python benchmarks/bench_convergence.py --scenario edge-10cm-6ms --damper auto
    python benchmarks/bench_convergence.py --out docs --finer     # the failures further down

`--finer` reads the table already in --out and rides only its failing (scenario, damper) pairs
at `FINER_STEPS_S` (1 ms halved four times), writing `convergence_finer.md` there: where each
failing metric settles, and which step first agrees with the finest within the rule's 3 %.

Rides each (scenario, damper) of the edge and drop scenarios (seed 0) at the three steps of
forksim.compare.convergence.STEPS_S (RideConfig.dt_s), applies its rule (3 %, or the unit's
absolute floor near zero; counts equal) and writes `convergence.md` and `convergence.json`
into --out (default logs/compare; a report links only the table its own run wrote, `forksim
compare --convergence`). Exit status 1 when a metric fails, 0 when all pass. `run(quick)` is the entry point of
benchmarks/bench.py: its rows are the counts and the CPU time (quick: the 10 cm edge at 6 m/s,
two dampers).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

#: The step ladder of --finer: the table's three steps and two more halvings.
FINER_STEPS_S = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)


def convergence(scenario_names, dampers, *, seed: int = 0, workers: int = 1, out: str | None = None):
    """The table's checks, its run's meta and the failed rides (forksim.compare.convergence_runs),
    written into `out` when given."""
    from forksim.compare.convergence_runs import run_convergence
    from forksim.compare.scenarios import scenario

    cs, meta, failed, _ = run_convergence([scenario(n) for n in scenario_names], dampers, seed, out,
                                          workers=workers, progress=False)
    return cs, meta, failed


def finer(out_dir: str, seed: int, workers: int) -> tuple[str, int]:
    """The failing rows of the table in out_dir, ridden down FINER_STEPS_S: convergence_finer.md
    there (its path), and how many rows still fail between the two finest steps."""
    import json
    import pathlib

    from forksim.compare.convergence import REL_TOL, TABLE_STEM, check

    table = pathlib.Path(out_dir) / f"{TABLE_STEM}.json"
    try:
        fails = [c for c in json.loads(table.read_text(encoding="utf-8"))["checks"] if not c["ok"]]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"--finer: no readable convergence table at {table} ({e}); run without --finer first")
    from forksim.compare.metrics import all_metrics

    units = {m.key: (m.unit, m.fmt) for m in all_metrics()}
    pairs = sorted({(c["scenario"], c["damper"]) for c in fails})
    from forksim.compare.convergence_runs import cpu_time_s, ride_steps
    from forksim.compare.scenarios import scenario

    t0, c0 = time.perf_counter(), cpu_time_s()
    records = ride_steps([(scenario(n), d) for n, d in pairs], seed, FINER_STEPS_S, workers=workers)
    by = {dt: {(r.scenario, r.damper): r for r in rs} for dt, rs in records.items()}
    steps = ", ".join(f"{1e3 * dt:g}" for dt in FINER_STEPS_S)
    lines = ["# The convergence table's failures, further down the step", "",
             f"Each failing row of {TABLE_STEM}.md ridden at {steps} ms (seed {seed}; "
             f"{sum(len(v) for v in records.values())} rides, {time.perf_counter() - t0:.0f} s wall, "
             f"{cpu_time_s() - c0:.0f} s CPU). \"settles at\": the coarsest step whose value agrees with every "
             f"finer one by the table's rule ({100 * REL_TOL:g} % or the unit's floor); \"still moving\" where "
             "not even the two finest agree.", "",
             "| scenario | damper | metric | " + " | ".join(f"{1e3 * dt:g} ms" for dt in FINER_STEPS_S)
             + " | settles at |", "|" + "---|" * (len(FINER_STEPS_S) + 4)]
    moving = 0
    for c in fails:
        runs = [by[dt].get((c["scenario"], c["damper"])) for dt in FINER_STEPS_S]
        vals = [None if r is None or r.error else r.metrics.get(c["metric"]) for r in runs]
        unit, fmt = units.get(c["metric"], ("", ""))
        settle = next((f"{1e3 * FINER_STEPS_S[i]:g} ms" for i in range(len(vals) - 1)
                       if check(c["scenario"], c["damper"], c["metric"], unit, fmt, vals[i:]).ok), None)
        moving += settle is None
        lines.append(f"| {c['scenario']} | {c['damper']} | {c['metric']} | "
                     + " | ".join("n/a" if v is None else f"{v:.4g}" for v in vals)
                     + f" | {settle or 'still moving'} |")
    path = pathlib.Path(out_dir) / f"{TABLE_STEM}_finer.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path), moving


def run(quick: bool) -> list[dict]:
    from forksim.compare.convergence_runs import impact_scenarios
    from forksim.compare.dampers import DAMPERS
    from forksim.compare.scenarios import scenarios

    if quick:
        names, dampers = ["edge-10cm-6ms"], ["linear", "auto"]
    else:
        names, dampers = [s.name for s in impact_scenarios(scenarios())], list(DAMPERS)
    cs, meta, _ = convergence(names, dampers, workers=os.cpu_count() or 1)
    present = [c for c in cs if any(v is not None for v in c.values)]
    return [{"name": "convergence: metrics checked (1 ms vs 0.5 and 0.25 ms)", "value": len(present), "unit": ""},
            {"name": "convergence: metrics failing", "value": sum(not c.ok for c in present), "unit": ""},
            {"name": f"convergence: {meta['rides']} rides, CPU time", "value": meta["cpu_s"], "unit": "s"}]


def main(argv: list[str] | None = None) -> int:
    from forksim.compare.convergence import markdown
    from forksim.compare.convergence_runs import impact_scenarios
    from forksim.compare.dampers import DAMPERS
    from forksim.compare.scenarios import scenarios

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="logs/compare", help="where convergence.md/.json go (default logs/compare)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="ride processes (default: all cores)")
    ap.add_argument("--scenario", action="append", default=[], help="scenario name(s) (default: edges and drops)")
    ap.add_argument("--damper", action="append", default=[], help="damper name(s) (default: every compare damper)")
    ap.add_argument("--seed", type=int, default=0, help="terrain seed (default 0)")
    ap.add_argument("--finer", action="store_true",
                    help="ride the failing rows of the table already in --out down to 0.0625 ms")
    args = ap.parse_args(argv)
    if args.finer:
        path, moving = finer(args.out, args.seed, max(1, args.workers))
        with open(path, encoding="utf-8") as f:
            print(f.read(), end="")
        return 1 if moving else 0
    names = args.scenario or [s.name for s in impact_scenarios(scenarios())]
    dampers = args.damper or list(DAMPERS)
    cs, meta, failed_rides = convergence(names, dampers, seed=args.seed, workers=max(1, args.workers), out=args.out)
    paths = {"markdown": f"{args.out}/convergence.md", "json": f"{args.out}/convergence.json"}
    text = markdown(cs, meta)
    bad = [line for line in text.splitlines() if "| **NO** |" in line]
    print("\n".join(text.splitlines()[:6] + bad))
    for dt, scen, damper, err in failed_rides:
        print(f"ride failed at dt {dt:g} s: {scen} {damper}: {err}", file=sys.stderr)
    print(f"table: {paths['markdown']} ({paths['json']})")
    return 1 if bad or failed_rides else 0


if __name__ == "__main__":
    sys.exit(main())
