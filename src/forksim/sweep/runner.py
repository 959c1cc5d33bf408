"""Run a sweep: expand and validate every case, take finished ones from the cache, compute the rest, report.

    spec = forksim.sweep.load("sweeps/spool-preload.toml")
    res = run_sweep(spec, "out/spool", workers=2)          # or dask_address="tcp://host:8786"
    res.summary["computed"], res.summary["cached"]

Outputs in out_dir: cases.csv (+ .parquet with pyarrow), designs.csv,
summary.json, metrics_<scenario>.png, pareto.png. The cache defaults to
out_dir/cache; each result is stored the moment it arrives, so a sweep killed
at any point and rerun recomputes only what had not finished.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from dataclasses import dataclass, field
from typing import Any

from forksim import outputs
from forksim.errors import ParameterError
from forksim.sweep.cache import CaseCache
from forksim.sweep.cases import Case, expand
from forksim.parallel.executors import make_executor
from forksim.progress import bar as progress_bar
from forksim.sweep.evaluate import evaluate_case
from forksim.sweep.results import case_rows, designs_table, metric_order, write_table
from forksim.sweep.spec import SweepSpec


@dataclass
class SweepResult:
    spec: SweepSpec
    cases: list[Case]
    results: dict[str, dict[str, Any]]       # by case hash
    header: list[str]
    rows: list[list[Any]]
    design_header: list[str]
    design_rows: list[list[Any]]
    summary: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


def _cost(case: Case) -> float:
    """Relative cost, to start the longest cases first (better packing across workers)."""
    cfg = case.config
    if "ride" in cfg:
        return float(cfg["ride"]["duration_s"]) / float(cfg["ride"]["dt_s"])
    return float(cfg["dyno"]["cycles"] * cfg["dyno"]["steps_per_cycle"])


def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, *, cache_dir: str | os.PathLike | None = None,
              workers: int = 1, dask_address: str | None = None, client: Any = None, progress: bool = True,
              plots: bool = True, cases: list | None = None) -> SweepResult:
    """Run every case of `spec` (`cases`: its expansion, `expand(spec)`, where the caller made it
    already, e.g. before making the output folder), cached in cache_dir, tables and plots into
    out_dir."""
    t0 = time.perf_counter()
    if cases is None:
        cases = expand(spec)                  # validates everything before anything runs
    if workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {workers}")
    out = pathlib.Path(out_dir)
    cache = CaseCache(cache_dir if cache_dir is not None else out / "cache", spec.evaluator)
    unique: dict[str, Case] = {}
    for c in cases:
        unique.setdefault(c.hash, c)
    results: dict[str, dict[str, Any]] = {}
    for h, c in unique.items():
        r = cache.get(c)
        if r is not None:
            results[h] = r
    n_cached = len(results)
    todo = sorted((c for h, c in unique.items() if h not in results), key=lambda c: (-_cost(c), c.index))
    n_computed = 0
    n_uncacheable = 0
    executor = make_executor(workers, dask_address, client) if todo else None
    cpu_s = wall_cases_s = 0.0
    if executor is not None:
        bar = progress_bar(total=len(unique), initial=n_cached, desc=f"sweep {spec.name}", unit="case",
                           smoothing=0.1, enabled=progress)
        try:
            for h, r in executor.run((c.hash, evaluate_case, (spec.evaluator, c.config)) for c in todo):
                results[h] = r
                n_computed += 1
                wall_cases_s += float(r.get("wall_s", 0.0))
                cpu_s += float(r.get("cpu_s", 0.0))
                if r.get("cacheable", True):
                    cache.put(unique[h], r)
                else:
                    n_uncacheable += 1
                bar.update(1)
        finally:
            bar.close()
            executor.close()
    out.mkdir(parents=True, exist_ok=True)
    header, rows = case_rows(spec, cases, results)
    dheader, drows = designs_table(spec, cases, results)
    files = [str(p) for p in write_table(out / "cases", header, rows)]
    files += [str(p) for p in write_table(out / "designs", dheader, drows)]
    if plots:
        from forksim.sweep import plots as P

        metrics: set[str] = set()
        for r in results.values():
            metrics.update(r.get("metrics", {}))
        numeric = [m for m in metric_order(metrics) if m not in ("upright", "on_course")]
        files += [str(p) for p in P.metric_plots(out, [p.path for p in spec.parameters], numeric, cases, results)]
        pp = P.pareto_plot(out, dheader, drows, [o.label for o in spec.objectives])
        if pp is not None:
            files.append(str(pp))
    col = {h: i for i, h in enumerate(dheader)}
    pcols = [p.path for p in spec.parameters]

    def design_dict(r):
        return {"design": r[0], **{p: r[col[p]] for p in pcols},
                **{o.label: r[col[o.label]] for o in spec.objectives}}

    errors = sorted({r["error"] for r in results.values() if r.get("error")})
    summary = {
        "sweep": spec.name, "source": spec.source, "evaluator": spec.evaluator, "sampler": spec.sampler,
        "cases": len(cases), "unique_cases": len(unique), "cached": n_cached, "computed": n_computed,
        "rejected_cache_entries": [f"{f}: {why}" for f, why in cache.rejected],
        "not_cached_errors": n_uncacheable, "failed_cases": sum(1 for c in cases if results.get(c.hash, {}).get("error")),
        "errors": errors[:20], "executor": executor.name if executor else "none (all cached)",
        "workers": executor.workers if executor else 0, "wall_s": time.perf_counter() - t0,
        "case_wall_s": wall_cases_s, "case_cpu_s": cpu_s, "out_dir": str(out), "cache_dir": str(cache.root),
        "feasible": [design_dict(r) for r in drows if r[2] is None and r[col["feasible"]]] if spec.constraints else None,
        "pareto": [design_dict(r) for r in drows if r[col["pareto"]]],
        "files": files,
    }
    outputs.write_text(out / "summary.json", json.dumps(summary, indent=2, default=str) + "\n")
    files.append(str(out / "summary.json"))
    return SweepResult(spec, cases, results, header, rows, dheader, drows, summary, files)
