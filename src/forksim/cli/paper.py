"""Run the paper's damper scenario (Mao & Chen IV) and redraw Fig. 9.

`--reading lag` (default) runs the `paper` set, calibrated to the lag reading of the paper's
"0.05 s delay"; `--reading onset` runs the `paper-onset` set, calibrated to the onset reading
(the piston starts to move 0.05 s after t = 0). Both readings are printed for either set.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from forksim.damper.paper import CSV_COLUMNS, PaperScenario, headline, run_paper
from forksim.damper.params import get_params_set, load_params
from forksim.damper.plot import plot_fig9
from forksim import outputs
from forksim.cli.common import Parser, flag_type, input_path, only_with
from forksim.errors import ParameterError, UsageError


def _finite(obj):
    """NaN/inf -> None, so the JSON is valid."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


#: Why a reading is "n/a": the lag and the last cycle's peaks are read over the last FULL forcing
#: cycle, which a run of fewer than one cycle does not have (the JSON gives null).
NA_WHY = "fewer than one full forcing cycle (--cycles < 1): the lag reading and the last cycle need one"


def _num(x: float, fmt: str, scale: float = 1.0, unit: str = "") -> str:
    """x * scale formatted, or "n/a" for a reading the run could not make (NaN)."""
    return f"{x * scale:{fmt}}{unit}" if np.isfinite(x) else "n/a"


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim paper", description=__doc__.splitlines()[0])
    d = PaperScenario()
    ap.add_argument("--force-amplitude-n", type=flag_type(PaperScenario, "force_amplitude_n"),
                    default=d.force_amplitude_n, help=f"force amplitude F_0 (default {d.force_amplitude_n:g})")
    ap.add_argument("--omega-rad-s", type=flag_type(PaperScenario, "omega_rad_s"), default=d.omega_rad_s,
                    help=f"forcing frequency (default {d.omega_rad_s:g})")
    ap.add_argument("--cycles", type=flag_type(PaperScenario, "cycles"), default=d.cycles,
                    help=f"forcing periods (default {d.cycles:g})")
    ap.add_argument("--reading", choices=("lag", "onset"), default="lag",
                    help="which reading of the paper's 0.05 s delay the headline compares, and (without "
                         "--params) which set runs: lag -> paper, onset -> paper-onset (default lag)")
    ap.add_argument("--params", metavar="FILE", type=input_path, help="damper params TOML (default: the set of --reading)")
    ap.add_argument("--model", choices=("literal", "cavitation"), default="literal",
                    help="the paper's literal oil model, or oil floored near its vapour pressure")
    ap.add_argument("--integrator", choices=("fast", "reference"), default="fast",
                    help="fast: the compiled implicit integrator (default); reference: scipy's Radau at "
                         "rtol 1e-8, the check the fast one is tested against (about 40 times slower)")
    ap.add_argument("--out", default="logs/paper", metavar="DIR", help="folder for fig9.png (default logs/paper)")
    ap.add_argument("--csv", metavar="FILE.csv", help="write the time series as CSV")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    outputs.add_overwrite_flag(ap)
    a = ap.parse_args(argv)
    only_with(a, "--csv", {"--overwrite": False})     # fig9.png in --out is paper's own, replaced without it
    try:   # a combination of flags the scenario refuses is a usage error, named by its flag
        sc = PaperScenario(force_amplitude_n=a.force_amplitude_n, omega_rad_s=a.omega_rad_s, cycles=a.cycles,
                           cavitation=a.model == "cavitation")
    except ParameterError as e:
        raise UsageError(e.problem or str(e), f"--{e.key.replace('_', '-')}" if e.key else None) from None
    if a.params:
        from forksim.fork.registry import check_params_kind

        check_params_kind("auto", a.params, advice="forksim paper runs the auto-tuning damper's model: give a "
                                                    "params file of its keys (forksim params --set paper)")
    params = load_params(a.params) if a.params else get_params_set({"lag": "paper", "onset": "paper-onset"}[a.reading])
    out_dir = outputs.output_dir(a.out, inputs=[a.params], files=["fig9.png"], flag="--out")
    csv_path = (outputs.output_file(a.csv, inputs=[a.params], flag="--csv", replace=a.overwrite,
                                    suffixes=(".csv",), what="CSV file") if a.csv else None)
    run = run_paper(params, sc, integrator=a.integrator)
    m = run.metrics
    png = plot_fig9(run, out_dir / "fig9.png",
                    title=f"{params.name} params, {a.model} model, F0 = {sc.force_amplitude_n:g} N, "
                          f"w = {sc.omega_rad_s:g} rad/s")
    if csv_path is not None:
        with outputs.replacing(csv_path) as tmp:
            np.savetxt(tmp, run.table(), delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.9g")
    summary = {
        "params": params.name, "model": a.model, "integrator": a.integrator,
        "scenario": {"force_amplitude_n": sc.force_amplitude_n, "omega_rad_s": sc.omega_rad_s, "cycles": sc.cycles},
        "reading": a.reading,
        "headline": headline(m, a.reading),
        "delay_readings_s": {"lag_of_displacement_peak": m.delay_lag_s, "start_of_motion": m.delay_start_s},
        "last_cycle": {"peak_x_m_m": m.last_cycle_peak_x_m_m, "peak_v_m_m_s": m.last_cycle_peak_v_m_m_s},
        "min_abs_pressure_pa": m.min_abs_pressure_pa, "min_oil_pressure_pa": m.min_oil_pressure_pa,
        "cavitated": m.cavitated, "png": str(png), "csv": a.csv,
    }
    if a.json:
        print(json.dumps(_finite(summary), indent=2))
    else:
        for k, h in summary["headline"].items():
            print(f"{k:<14} ours {_num(h['ours'], '.5g')}  paper {h['paper']:.5g}  "
                  f"rel.err {_num(h['rel_error'], '+.2f', 100.0, ' %')}")
        print(f"{params.name} set; delay readings: lag of x_m peak {_num(m.delay_lag_s, '.4f', unit=' s')}, "
              f"start of motion {_num(m.delay_start_s, '.4f', unit=' s')} (the headline's delay: the "
              f"{a.reading} reading)")
        print(f"last cycle alone: peak x_m {_num(m.last_cycle_peak_x_m_m, '.2f', 1e3, ' mm')}, "
              f"peak velocity {_num(m.last_cycle_peak_v_m_m_s, '.3f', unit=' m/s')}")
        if not np.isfinite(m.delay_lag_s):
            print(f"n/a: {NA_WHY}")
        print(f"min abs pressure {m.min_abs_pressure_pa:.4g} Pa (oil {m.min_oil_pressure_pa:.4g} Pa), "
              f"cavitated: {m.cavitated}")
        print(f"wrote {png}" + (f" and {a.csv}" if a.csv else ""), file=sys.stderr)
    return 0
