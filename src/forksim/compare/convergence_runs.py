"""The convergence table's rides: the edge and drop scenarios at each of the table's steps.

    run_convergence(scens, dampers, seed, out_dir, workers=2)    # forksim compare --convergence
    ride_steps(pairs, seed, steps, workers=2)                     # benchmarks/bench_convergence.py

Each (scenario, damper) is ridden at every step (RideConfig.dt_s) through the parallel executors
the suite's rides use (local processes or a Dask cluster), the table's rule
(forksim.compare.convergence) is applied, and convergence.md / convergence.json are written into
out_dir, where the report links them and marks each verdict that rests on a failing metric.
"""

from __future__ import annotations

import os
import time
from typing import Any, Mapping, Sequence

from forksim.compare.convergence import STEPS_S, checks, write_table

#: The scenarios the table covers: those whose course has one of these features, single hits whose
#: peaks and event windows can depend on the step (a climb's or a sprint's means converge at any step
#: the ride can take, and a rock garden is a rough course judged by its means).
IMPACT_FEATURES = ("square_edge", "step_up", "step_down", "drop")


def impact_scenarios(scens: Sequence) -> list:
    """The scenarios among `scens` (Scenario objects) whose course has an edge, a step or a drop
    (IMPACT_FEATURES), whatever they are called."""
    return [s for s in scens if any(f.kind in IMPACT_FEATURES for f in s.terrain_spec().features)]


def cpu_time_s() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def ride_steps(pairs: Sequence[tuple[Any, str]], seed: int, steps: Sequence[float] = STEPS_S, *,
               params: Mapping[str, Any] | None = None, workers: int = 1, dask_address: str | None = None,
               client: Any = None, progress: bool = False) -> dict[float, list]:
    """RunRecords per step, {dt_s: [RunRecord, ...]}, of each (Scenario, damper name) pair ridden
    at each step; params: damper name -> its params table (a tuned set's)."""
    from forksim.compare.suite import ride_scenario
    from forksim.parallel.executors import make_executor
    from forksim.progress import bar as progress_bar

    tasks = [((dt, s.name, d), ride_scenario, (s, d, seed, {"dt_s": dt}, (params or {}).get(d)))
             for dt in steps for s, d in pairs]
    tasks.sort(key=lambda t: t[0][0])     # finest first: the longest rides start first (better packing)
    out: dict[float, list] = {dt: [] for dt in steps}
    executor = make_executor(workers, dask_address, client)
    bar = progress_bar(total=len(tasks), desc="convergence", unit="ride", enabled=progress)
    try:
        for (dt, _, _), rec in executor.run(tasks):
            out[dt].append(rec)
            bar.update(1)
    finally:
        bar.close()
        executor.close()
    return out


def run_convergence(scens: Sequence, dampers: Sequence[str], seed: int, out_dir, *,
                    params: Mapping[str, Any] | None = None, workers: int = 1, dask_address: str | None = None,
                    client: Any = None, progress: bool = True) -> tuple[list, dict, list, dict]:
    """Ride every damper on the impact scenarios among `scens` at the table's steps, apply its rule
    and write the table into out_dir (None: nowhere): (checks, meta, failed rides as (dt, scenario,
    damper, error), the files written, {} for none)."""
    from forksim.compare.metrics import all_metrics

    t0, c0 = time.perf_counter(), cpu_time_s()
    pairs = [(s, d) for s in impact_scenarios(scens) for d in dampers]
    records = ride_steps(pairs, seed, params=params, workers=workers, dask_address=dask_address,
                         client=client, progress=progress)
    cs = checks(records, all_metrics())
    failed = sorted({(dt, r.scenario, r.damper, r.error) for dt, rs in records.items() for r in rs if r.error})
    meta = {"seed": seed, "rides": sum(len(v) for v in records.values()), "workers": workers,
            "wall_s": round(time.perf_counter() - t0, 1), "cpu_s": round(cpu_time_s() - c0, 1)}
    return cs, meta, failed, (write_table(cs, out_dir, meta) if out_dir is not None else {})
