"""The results table (one row per case), the per-design summary, constraints and the Pareto front.

`cases.csv` has one row per case in case order, independent of the order in
which cases finished or whether they came from the cache, so an interrupted
and resumed sweep writes the same bytes as an uninterrupted one (floats are
written with repr, which round-trips exactly). Wall times are left out of it
for the same reason (they go in summary.json).

`designs.csv` has one row per design point and reference: the objective and
constraint values (mean over seeds, and over scenarios unless the objective
names one), `failed_cases`, `feasible` (no case failed and every constraint
holds) and `pareto` (no case failed, and not dominated by any other such
design point on the objectives).
"""

from __future__ import annotations

import csv
import io
import math
import pathlib
from typing import Any, Sequence

import numpy as np

from forksim import outputs
from forksim.sweep.cases import Case
from forksim.sweep.spec import Constraint, Objective, SweepSpec


def metric_order(keys: set[str]) -> list[str]:
    """Metric columns in a fixed order: the compare suite's, the ride extras, the dyno's, then others sorted."""
    from forksim.compare.metrics import metric_keys
    from forksim.sweep.evaluate import DYNO_METRICS, RIDE_EXTRAS

    known = list(metric_keys()) + list(RIDE_EXTRAS) + list(DYNO_METRICS)
    return [k for k in known if k in keys] + sorted(keys - set(known))


def case_rows(spec: SweepSpec, cases: Sequence[Case], results: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    metrics: set[str] = set()
    for r in results.values():
        metrics.update(r.get("metrics", {}))
    mcols = metric_order(metrics)
    pcols = [p.path for p in spec.parameters]
    header = ["case", "hash", "design", "point", "reference", "scenario", "seed"] + pcols + mcols + ["error"]
    rows = []
    for c in cases:
        r = results.get(c.hash, {"metrics": {}, "error": "not run"})
        m = r.get("metrics", {})
        rows.append([c.index, c.hash[:16], c.design, c.point, c.reference, c.scenario, c.seed]
                    + [c.params.get(p) for p in pcols] + [m.get(k) for k in mcols] + [r.get("error")])
    return header, rows


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def to_csv(header: list[str], rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([_cell(v) for v in row])
    return buf.getvalue()


def write_table(path_stem: pathlib.Path, header: list[str], rows: list[list[Any]]) -> list[pathlib.Path]:
    """<stem>.csv always; <stem>.parquet too when pyarrow is importable."""
    out = [path_stem.with_suffix(".csv")]
    outputs.write_text(out[0], to_csv(header, rows))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return out
    cols = {h: [row[i] for row in rows] for i, h in enumerate(header)}
    try:
        table = pa.table(cols)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        # a column mixing kinds (e.g. a categorical parameter's strings and numbers): as text, like the CSV
        table = pa.table({h: [None if v is None else _cell(v) for v in c] for h, c in cols.items()})
    pq.write_table(table, str(path_stem.with_suffix(".parquet")))
    out.append(path_stem.with_suffix(".parquet"))
    return out


def read_csv(path: str | pathlib.Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


# ---- designs: objectives, constraints, Pareto ------------------------------------------------------

def _mean(values: list[Any]) -> float | None:
    v = [float(x) for x in values if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)]
    return float(np.mean(v)) if v else None


def design_value(cases: Sequence[Case], results: dict[str, dict[str, Any]], design: str, metric: str,
                 scenario: str | None) -> float | None:
    """Mean of `metric` over the design's seeds (and scenarios unless one is named); None if never defined."""
    vals = [results.get(c.hash, {}).get("metrics", {}).get(metric) for c in cases
            if c.design == design and (scenario is None or c.scenario == scenario)]
    return _mean(vals)


def _bound_ok(value: float | None, c: Constraint, ref_values: dict[str, float | None]) -> bool:
    if value is None:
        return False
    for attr, ok in (("max", lambda v, b: v <= b), ("min", lambda v, b: v >= b)):
        b = getattr(c, attr)
        if b is not None and not ok(value, b):
            return False
        r = getattr(c, f"{attr}_reference")
        if r is not None:
            rb = ref_values.get(r)
            if rb is None or not ok(value, rb):
                return False
    return True


def non_dominated(obj: np.ndarray) -> np.ndarray:
    """Mask of rows not dominated by another (all objectives minimised; rows with NaN are never on it)."""
    ok = ~np.any(np.isnan(obj), axis=1)
    mask = ok.copy()
    for i in np.flatnonzero(ok):
        others = obj[ok]
        dominated = np.any(np.all(others <= obj[i], axis=1) & np.any(others < obj[i], axis=1))
        mask[i] = not dominated
    return mask


def designs_table(spec: SweepSpec, cases: Sequence[Case], results: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    designs: list[tuple[str, int | None, str | None, dict[str, Any]]] = []
    seen = set()
    for c in cases:
        if c.design not in seen:
            seen.add(c.design)
            designs.append((c.design, c.point, c.reference, c.params))
    objs: list[Objective] = list(spec.objectives)
    cons: list[Constraint] = list(spec.constraints)
    ov = {d[0]: [design_value(cases, results, d[0], o.metric, o.scenario) for o in objs] for d in designs}
    cv = {d[0]: [design_value(cases, results, d[0], c.metric, c.scenario) for c in cons] for d in designs}
    ref_vals = [{d[2]: cv[d[0]][j] for d in designs if d[2] is not None} for j in range(len(cons))]
    # A design with a failed case (a diverged ride, a setup that cannot be built) is neither
    # feasible nor ranked: its means would rest on the seeds that happened to work.
    failed = {d[0]: sum(1 for c in cases if c.design == d[0] and results.get(c.hash, {}).get("error", "not run"))
              for d in designs}
    feasible = {d[0]: failed[d[0]] == 0 and all(_bound_ok(cv[d[0]][j], c, ref_vals[j]) for j, c in enumerate(cons))
                for d in designs}
    pts = [d for d in designs if d[2] is None]
    pareto: dict[str, bool] = {}
    if objs and pts:    # with one objective, the designs not dominated are the best (ties all kept)
        sign = np.array([1.0 if o.sense == "min" else -1.0 for o in objs])
        A = np.array([[np.nan if (v is None or failed[d[0]]) else v for v in ov[d[0]]] for d in pts],
                     dtype=float) * sign
        for d, m in zip(pts, non_dominated(A)):
            pareto[d[0]] = bool(m)
    pcols = [p.path for p in spec.parameters]
    header = (["design", "point", "reference"] + pcols + [o.label for o in objs]
              + [f"constraint:{c.label}" for c in cons] + ["failed_cases", "feasible", "pareto"])
    rows = []
    for d, point, ref, params in designs:
        rows.append([d, point, ref] + [params.get(p) for p in pcols] + ov[d] + cv[d]
                    + [failed[d], feasible[d], pareto.get(d) if ref is None else None])
    return header, rows
