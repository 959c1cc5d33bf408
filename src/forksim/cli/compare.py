"""Compare every damper on the standard suite (Monte Carlo over seeds) and write a report."""

from __future__ import annotations

import json
import os
import sys

from forksim.cli.common import (Parser, check_fork, dask_address, dask_client, exclusive, input_path, integer,
                                resolving, workers)
from forksim.errors import ForksimError, UsageError

#: Most seeds per scenario, chosen: 100 seeds x 10 scenarios x 7 dampers are 7000 rides, hours on a
#: workstation; a 95 % interval narrows as 1/sqrt(n), so past 100 seeds more buy little.
MAX_SEEDS = 100
SEEDS_WHY = "chosen: 100 seeds are 7000 rides; the interval narrows as 1/sqrt(n)"


#: Where the report goes without --out.
DEFAULT_OUT = "logs/compare"
#: The flags of a comparison run: --list runs none, so each is refused beside it (it would be ignored).
RUN_FLAGS = ("--scenario", "--damper", "--quick", "--seeds", "--first-seed", "--workers", "--dask", "--out",
             "--no-dyno", "--tuned", "--sensitivity", "--convergence")


def _parser() -> Parser:
    from forksim.compare.dampers import DAMPERS
    from forksim.compare.suite import DEFAULT_SEEDS

    ap = Parser(prog="forksim compare", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="one seed per scenario (a first look; not with --seeds)")
    ap.add_argument("--seeds", type=integer(1, MAX_SEEDS, why=SEEDS_WHY), default=None,
                    help=f"terrain seeds per scenario, 1..{MAX_SEEDS} (default {DEFAULT_SEEDS}; 1 with --quick)")
    ap.add_argument("--first-seed", type=integer(0), default=None, help="first terrain seed (default 0)")
    ap.add_argument("--workers", type=workers(), default=None,
                    help="parallel ride processes, up to 4 per core (default: all cores, os.cpu_count())")
    ap.add_argument("--dask", metavar="ADDRESS", type=dask_address, default=None,
                    help="run the rides on a Dask cluster (scheduler address, e.g. tcp://host:8786)")
    ap.add_argument("--scenario", action="append", default=[], type=input_path, metavar="NAME_OR_FILE",
                    help="run only this scenario, a shipped name or a scenario .toml (repeatable); see --list")
    ap.add_argument("--damper", action="append", default=[], metavar="NAME",
                    help=f"run only this damper (repeatable; default {', '.join(DAMPERS)}); "
                         f"<damper>-tuned rides the shipped tuned set; package.module:Class rides your own "
                         f"damper class with its defaults (e.g. --damper mypkg.mydamper:QuadDamper)")
    ap.add_argument("--out", default=None, help=f"report directory (default {DEFAULT_OUT}, not committed)")
    ap.add_argument("--no-dyno", action="store_true", help="skip the dyno curves")
    ap.add_argument("--tuned", action="store_true",
                    help="first tune each tunable damper's free parameters (forksim.sweep.tuning, cached in "
                         "OUT/tuning), export each tuned set to OUT/tuned, then compare them as <damper>-tuned "
                         "beside the as-shipped dampers; with --damper, only those dampers are tuned "
                         "(--tuned --damper electronic tunes the electronic lockout alone)")
    ap.add_argument("--sensitivity", action="store_true",
                    help="also ride the suite again with each uncertain input (forksim.compare.sensitivity.INPUTS) "
                         "set low and high, and show how the verdicts move")
    ap.add_argument("--convergence", action="store_true",
                    help="also ride the edge and drop scenarios among those chosen at 1, 0.5 and 0.25 ms (first "
                         "seed, every damper), write the convergence table (convergence.md) into OUT and mark "
                         "each verdict that rests on a metric the step moves by more than 3 %%")
    ap.add_argument("--list", action="store_true", help="list the scenarios and exit (with --json: as JSON)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (as the other verbs)")
    return ap


def _tune(dampers: list[str], out, workers: int, client, argv: list[str], progress: bool = True):
    """Tune every tunable damper among `dampers` (a tuned name tunes its damper; cached in
    out/tuning) and export each tuned set to out/tuned: (tuned names, name -> params table, records)."""
    import shlex

    from forksim.compare.dampers import base_damper, tuned_name
    from forksim.sweep.tuning import problems, tune, write_tuned

    command = shlex.join(["forksim", "compare", *argv])
    names, params, records = [], {}, []
    for d in dict.fromkeys(base_damper(d) for d in dampers):
        problem = problems().get(d)
        if problem is None:
            continue
        result = tune(problem, out / "tuning", workers=workers, client=client, progress=progress)
        files = write_tuned(result, out / "tuned", command=command)
        print(f"tuned {problem.damper}: objective {result.as_shipped.terms['objective']:.4f} as shipped -> "
              f"{result.best.terms['objective']:.4f} ({result.evaluations} evaluations); {files[0]}",
              file=sys.stderr)
        names.append(tuned_name(d))
        params[tuned_name(d)] = result.best_params
        records.append(result.record(command))
    return names, params, records


def main(argv: list[str]) -> int:
    from forksim import outputs
    from forksim.compare.dampers import DAMPERS
    from forksim.compare.report import REPORT_FILES, jsonable, write_report
    from forksim.compare.scenarios import scenario, scenarios
    from forksim.compare.suite import DEFAULT_SEEDS, run_suite
    from forksim.compare.verdicts import verdict_counts

    args = _parser().parse_args(argv)
    exclusive(args, "--quick", "--seeds", "--quick is one seed per scenario")
    for flag in RUN_FLAGS:
        exclusive(args, "--list", flag, "--list lists the shipped scenarios and runs nothing")
    args.first_seed = 0 if args.first_seed is None else args.first_seed
    args.out = DEFAULT_OUT if args.out is None else args.out
    if args.list:
        if args.json:
            print(json.dumps([{"name": s.name, "description": s.description} for s in scenarios()], indent=1))
            return 0
        for s in scenarios():
            print(f"{s.name:<18} {s.description}")
        return 0
    chosen = []
    for n in args.scenario:
        with resolving("--scenario"):    # a scenario file's content stays a run-time problem, exit 1
            chosen.append(scenario(n))
    chosen = chosen or scenarios()
    dampers = list(dict.fromkeys(args.damper)) or list(DAMPERS)
    from forksim.compare.dampers import base_damper, is_tuned
    from forksim.compare.tuned import shipped_params, shipped_record
    from forksim.fork.registry import make_damper

    for d in dampers:
        with resolving("--damper"):
            check_fork(d)
    if args.convergence:
        from forksim.compare.convergence_runs import IMPACT_FEATURES, impact_scenarios

        if not impact_scenarios(chosen):
            raise UsageError(f"none of the chosen scenarios' courses has a feature the convergence table "
                             f"covers ({', '.join(IMPACT_FEATURES)})", "--convergence")
    n_seeds = args.seeds if args.seeds is not None else (1 if args.quick else DEFAULT_SEEDS)
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    seeds = list(range(args.first_seed, args.first_seed + n_seeds))
    if args.tuned:
        from forksim.sweep.tuning import TUNING_SEEDS

        clash = sorted(set(seeds) & set(TUNING_SEEDS))
        if clash:
            raise UsageError(f"seeds {clash} are the tuning's (forksim.sweep.tuning.TUNING_SEEDS); the verdicts "
                             f"must ride seeds held out from them: choose another --first-seed", "--first-seed")
    params, records = {}, []
    for d in dampers:  # refuse an unknown or broken damper before any ride starts
        if is_tuned(d) and not args.tuned:
            with resolving("--damper"):
                params[d] = shipped_params(d)
            records.append(shipped_record(d))
        else:
            make_damper(base_damper(d))
    with dask_client(args.dask) as client:     # the extra and the scheduler, before the report folder
        from forksim.compare.convergence import TABLE_FILES

        out = outputs.output_dir(args.out, files=REPORT_FILES + (TABLE_FILES if args.convergence else ()),
                                 flag="--out")
        if args.tuned:
            tuned_dampers, tuned_params, tuned_records = _tune(dampers, out, workers, client, argv,
                                                               not args.no_progress)
            params.update(tuned_params)
            records = [r for r in records if r["name"] not in tuned_params] + tuned_records
            dampers += [d for d in tuned_dampers if d not in dampers]
        suite = run_suite(chosen, dampers, seeds, workers=workers, client=client, dyno=not args.no_dyno,
                          params=params, progress=not args.no_progress)
        if records:
            suite.meta["tuning"] = records
        if all(r.error is not None for r in suite.runs):
            raise ForksimError(f"every ride failed; the first: {suite.runs[0].scenario}/{suite.runs[0].damper}: "
                               f"{suite.runs[0].error}")
        table = conv = None
        if args.sensitivity:
            from forksim.compare.sensitivity import run_sensitivity

            table = run_sensitivity(suite, chosen, workers=workers, client=client,
                                    progress=not args.no_progress)
        if args.convergence:
            from forksim.compare.convergence import summary
            from forksim.compare.convergence_runs import run_convergence

            cs, _, conv_failed, _ = run_convergence(chosen, dampers, seeds[0], out, params=params, workers=workers,
                                                    client=client, progress=not args.no_progress)
            conv = summary(cs)
            for dt, scen, damper, err in conv_failed:
                print(f"forksim compare: convergence ride failed at dt {dt:g} s: {scen}/{damper}: {err}",
                      file=sys.stderr)
    paths = write_report(suite, args.out, sensitivity=table, convergence=conv)
    failed = sum(r.error is not None for r in suite.runs)
    if args.json:
        data = (suite.to_dict() | ({"sensitivity": table.to_dict()} if table is not None else {})
                | ({"convergence": conv} if conv is not None else {}))
        print(json.dumps(jsonable(data), indent=1, allow_nan=False))
    else:
        print(f"{len(suite.runs)} rides ({failed} failed) in {suite.meta['wall_s']:.1f} s "
              f"on {suite.meta['executor']} ({suite.meta['workers']} worker(s))")
        for subject, by in verdict_counts(suite.verdicts).items():
            for opp, c in by.items():
                print(f"  {subject:<10} vs {opp:<10} wins {c['win']:>3}  losses {c['lose']:>3}  ties {c['tie']:>3}")
        if conv is not None:
            print(f"  convergence: {conv['checked'] - conv['failed']} of {conv['checked']} metrics agree at 1 ms "
                  f"with 0.5 and 0.25 ms")
        if table is not None:
            for row in table.rows:
                print(f"  sensitivity: {row['input']} = {row['value']:g}: {len(row['changed'])} of "
                      f"{row['verdicts']} verdicts change")
        print(f"report: {paths['html']}  (also {paths['markdown']}, {paths['json']}"
              + (f", the convergence table {out / TABLE_FILES[0]}" if conv is not None else "") + ")")
    # the whole report is written first (what was written stays); a failed ride or a failed metric
    # audit then makes the run's status 1, each with its line; a convergence ride that failed is a
    # finding of the table (its line above), not the comparison's failure
    if failed:
        print(f"forksim compare: {failed} ride(s) failed; see the report", file=sys.stderr)
    if suite.meta["failed_audits"]:
        print(f"forksim compare: {suite.meta['failed_audits']} metric audit(s) failed; see the report",
              file=sys.stderr)
    return 1 if failed or suite.meta["failed_audits"] else 0
