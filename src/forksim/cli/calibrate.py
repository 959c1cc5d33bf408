"""Fit the damper's completion parameters to Fig. 9 (default) or a dyno CSV; write params TOML."""

from __future__ import annotations

import json
import math
import pathlib
import sys

from forksim import outputs
from forksim.cli.common import Parser, input_path, integer, number, only_with, resolving
from forksim.damper.calibrate import (DEFAULT_TOLERANCE, DYNO_COLUMNS, fit_dyno, fit_paper, parse_columns,
                                      read_dyno_csv)
from forksim.damper.params import dump_params, get_params_set

#: Most evaluations a calibration may ask for, chosen: 10 000 paper runs are about 10 minutes.
MAX_EVALUATIONS = 10_000


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim calibrate", description=__doc__.splitlines()[0])
    ap.add_argument("--set", default=None, type=input_path, help="start from paper, bike or a TOML path "
                    "(default: paper for Fig. 9, bike for --dyno)")
    ap.add_argument("--dyno", metavar="CSV", help="fit to a measured curve; the header names the columns with "
                    f"their units ({', '.join(DYNO_COLUMNS)})")
    ap.add_argument("--columns", metavar="HEADER=COLUMN,...", default=None,
                    help="map the --dyno CSV's own header names, e.g. 'Speed=velocity_mm_s,Load=force_kn' "
                         "(with --dyno)")
    ap.add_argument("--max-evaluations", type=integer(1, MAX_EVALUATIONS, why="chosen: about 10 minutes of runs"),
                    default=None, help="hard bound on model evaluations (default 400 for Fig. 9, 60 for --dyno)")
    ap.add_argument("--tolerance", type=number(gt=0.0, hi=1.0), default=DEFAULT_TOLERANCE,
                    help=f"largest relative residual on any target (default {DEFAULT_TOLERANCE:g})")
    ap.add_argument("--force", action="store_true",
                    help="write the params even if the fit did not converge or misses its targets")
    ap.add_argument("--out", default="logs/calibrate/params.toml", metavar="FILE.toml",
                    help="where the fitted params TOML goes (default logs/calibrate/params.toml)")
    ap.add_argument("--json", action="store_true", help="print the fit summary as JSON")
    outputs.add_overwrite_flag(ap)
    a = ap.parse_args(argv)
    only_with(a, "--dyno", {"--columns": None})
    with resolving("--columns"):
        columns = parse_columns(a.columns)
    with resolving("--set"):
        start = get_params_set(a.set or ("bike" if a.dyno else "paper"))
    set_file = a.set if a.set and pathlib.Path(a.set).is_file() else None
    out = outputs.output_file(a.out, inputs=[a.dyno, set_file], flag="--out", replace=a.overwrite,
                              suffixes=(".toml",), what="params file")
    kw = {} if a.max_evaluations is None else {"max_evaluations": a.max_evaluations}
    if a.dyno:
        v, f = read_dyno_csv(a.dyno, columns)     # checked before any evaluation runs
    from forksim.progress import bar as progress_bar

    with progress_bar(desc="calibrate", unit="run", enabled=None) as bar:
        res = fit_dyno(start, v, f, progress=bar, **kw) if a.dyno else fit_paper(start, progress=bar, **kw)
    problem = res.problem(a.tolerance)
    summary = {**res.summary(), "tolerance": a.tolerance, "problem": problem,
               "out": None if problem and not a.force else str(out)}
    if a.json:
        print(json.dumps(_strict(summary), indent=2, allow_nan=False))
    else:
        for k in res.targets:
            print(f"{k:<18} target {res.targets[k]:.5g}  fit {res.achieved[k]:.5g}  "
                  f"residual {100 * res.residuals[k]:+.2f} %")
        for k, v0, v1 in zip(res.names, res.start, res.fitted):
            print(f"  {k:<20} {v0:.6g} -> {v1:.6g}")
        print(f"{res.evaluations} evaluations; the optimizer "
              + ("converged" if res.success else "stopped on its budget, before its own stopping test"))
    if problem and not a.force:
        res.check(a.tolerance)       # CalibrationError: one line, exit 1, nothing written
    text = dump_params(res.params.replace(name=f"{start.name}-calibrated"))
    missed = res.problem(a.tolerance, advice=False)
    if missed:      # the file says it itself, wherever it is copied to
        text = f"# written with --force: {missed}\n{text}"
    outputs.write_text(out, text)
    if not a.json:
        print(f"wrote {out}" + (f" (forced: {missed})" if missed else ""), file=sys.stderr)
    return 0


def _strict(x):
    """Non-finite numbers -> None, so the JSON is strict."""
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
