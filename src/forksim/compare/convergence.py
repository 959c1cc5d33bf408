"""Do the comparison's metrics converge with the step? The rule, the table, and its files.

The requirement: every compare metric at the ride's 1 ms step agrees with the same ride
at 0.5 ms and 0.25 ms within `REL_TOL` (3 %), or within the metric's absolute floor where its
value is near zero, and counts are equal. `benchmarks/bench_convergence.py` rides the edge and
drop scenarios at the three steps (RideConfig.dt_s) and writes the table with `write_table`;
the report links it (forksim.compare.report). A metric that fails is a definition that depends
on the step (a filter, a window, a one-sample threshold) and is fixed there, not here.

The floors, one per unit, each chosen as a difference no reader of the report would act on:

| unit | floor | why |
|---|---|---|
| m/s^2 | 0.5 | 5 % of g: below a distinct jolt at the hands or the torso |
| m/s^1.75 | 0.05 | VDV of a 0.05 m/s^2 RMS vibration over the window's seconds |
| N | 10 | 3 % of the fork's static load (about 300 N) |
| m/s | 0.01 | the lock-out rule's rate (forksim.metrics.events.LOCKED_RATE_M_S): a fork slower than that did not move |
| % | 0.5 | half a percentage point (0.6 mm of a 120 mm travel; 25 ms of a 5 s window) |
| mm | 0.1 | a tenth of a millimetre of travel |
| s | 0.005 | five 1 ms steps of a flight's start or end |
| MPa | 0.05 | 0.5 bar, under 1 % of the auto damper's peak oil pressures |
| (none) | 0.005 | half a percent of a ratio such as the normal-force variation |

A metric absent (None) at one step must be absent at all three.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from forksim import outputs

#: Relative tolerance (chosen: 3 %, below the smallest effect the verdicts call).
REL_TOL = 0.03
#: The steps compared: the ride's (first) against its halves.
STEPS_S = (1e-3, 5e-4, 2.5e-4)
#: Absolute floor per metric unit (see the module docstring's table for each reason).
ABS_FLOOR = {"m/s^2": 0.5, "m/s^1.75": 0.05, "N": 10.0, "m/s": 0.01, "%": 0.5, "mm": 0.1, "s": 0.005,
             "MPa": 0.05, "": 0.005, "W": 1.0, "J": 0.005}
#: Metrics that are counts (compared for equality).
COUNT_FORMAT = ".0f"
#: Where the table is written (beside the report: forksim compare's default --out).
TABLE_STEM = "convergence"
#: The files write_table writes.
TABLE_FILES = (f"{TABLE_STEM}.md", f"{TABLE_STEM}.json")


@dataclass(frozen=True)
class Check:
    """One metric of one (scenario, damper): its values at each step and whether they agree."""

    scenario: str
    damper: str
    metric: str
    values: tuple[float | None, ...]       # at STEPS_S
    tolerance: float | None                 # the allowed |v(1 ms) - v(finer)|; None for counts / absent
    ok: bool
    #: The same rule one step finer (0.5 ms against 0.25 ms): would the metric pass there?
    ok_half: bool = True

    @property
    def worst_rel(self) -> float | None:
        """Largest |v(1 ms) - v(finer)| / |v(finer)| (None where absent or zero)."""
        ref, *rest = self.values
        if ref is None or any(v is None for v in rest):
            return None
        rel = [abs(ref - v) / abs(v) for v in rest if v != 0]
        return max(rel) if rel else None

    @property
    def observed_order(self) -> float | None:
        """log2(|v(1) - v(1/2)| / |v(1/2) - v(1/4)|): about 1 where the value converges as the ride's
        first-order step does (the error is the simulation's), undefined or far from it where the
        value jumps (a rule or a threshold that moves with the step). None where not defined."""
        if len(self.values) != 3 or any(v is None for v in self.values):
            return None
        a, b, c = self.values
        d1, d2 = abs(a - b), abs(b - c)
        if d1 == 0 or d2 == 0:
            return None
        return math.log2(d1 / d2) if (a - b) * (b - c) > 0 else None

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "damper": self.damper, "metric": self.metric,
                "values": list(self.values), "tolerance": self.tolerance, "ok": self.ok,
                "worst_rel": self.worst_rel, "observed_order": self.observed_order, "ok_half": self.ok_half}


def _agree(ref: float, finer: Sequence[float], unit: str, fmt: str) -> bool:
    if fmt == COUNT_FORMAT:
        return all(v == ref for v in finer)
    floor = ABS_FLOOR.get(unit, 0.0)
    return all(abs(ref - v) <= max(REL_TOL * abs(v), floor) for v in finer)


def check(scenario: str, damper: str, metric_key: str, unit: str, fmt: str,
          values: Sequence[float | None]) -> Check:
    """The rule (module docstring) on one metric's values at the steps, the first the reference."""
    vals = tuple(None if v is None or not math.isfinite(float(v)) else float(v) for v in values)
    if all(v is None for v in vals):
        return Check(scenario, damper, metric_key, vals, None, True)
    if any(v is None for v in vals):
        return Check(scenario, damper, metric_key, vals, None, False, False)
    ref, *rest = vals
    half = _agree(vals[1], vals[2:], unit, fmt) if len(vals) > 2 else True
    if fmt == COUNT_FORMAT:
        return Check(scenario, damper, metric_key, vals, None, _agree(ref, rest, unit, fmt), half)
    tol = max([REL_TOL * abs(v) for v in rest] + [ABS_FLOOR.get(unit, 0.0)])
    return Check(scenario, damper, metric_key, vals, tol, _agree(ref, rest, unit, fmt), half)


def checks(records: Mapping[float, Sequence], metrics: Sequence) -> list[Check]:
    """Every metric of every (scenario, damper) ridden at every step.

    records: step -> RunRecords (forksim.compare.suite) of the same rides at that step;
    metrics: forksim.compare.metrics.Metric definitions. A ride that failed at one step fails
    every metric of it."""
    steps = sorted(records, reverse=True)
    by = {dt: {(r.scenario, r.damper): r for r in records[dt]} for dt in steps}
    out = []
    for key in by[steps[0]]:
        runs = [by[dt].get(key) for dt in steps]
        for m in metrics:
            vals = [None if r is None or r.error else r.metrics.get(m.key) for r in runs]
            c = check(key[0], key[1], m.key, m.unit, m.fmt, vals)
            if any(r is None or r.error for r in runs) and not all(r is not None and r.error for r in runs):
                c = Check(c.scenario, c.damper, c.metric, c.values, c.tolerance, False)
            out.append(c)
    return out


def summary(cs: Sequence[Check]) -> dict[str, Any]:
    """Counts for the report: metrics checked, failed, and the failures."""
    present = [c for c in cs if any(v is not None for v in c.values)]
    return {"checked": len(present), "failed": sum(not c.ok for c in present),
            "failed_at_half_step": sum(not c.ok_half for c in present),
            "rel_tol": REL_TOL, "steps_s": list(STEPS_S), "floors": ABS_FLOOR,
            "failures": [c.to_dict() for c in present if not c.ok]}


def _fmt(v: float | None) -> str:
    if v is None:
        return "n/a"
    return f"{v:.4g}"


def markdown(cs: Sequence[Check], meta: Mapping[str, Any] | None = None) -> str:
    """The table as Markdown: one row per (scenario, damper, metric) with a value, failures first."""
    s = summary(cs)
    steps = ", ".join(f"{1e3 * dt:g} ms" for dt in STEPS_S)
    lines = ["# Convergence of the comparison's metrics with the step", "",
             f"Every metric of the edge and drop scenarios ridden at {steps} (RideConfig.dt_s); a metric "
             f"passes when its 1 ms value is within {100 * REL_TOL:g} % of each finer one, or within its "
             "unit's absolute floor near zero (forksim.compare.convergence), and counts are equal.", "",
             f"**{s['checked'] - s['failed']} of {s['checked']} pass.** One step finer (0.5 ms against "
             f"0.25 ms, the same rule) {s['checked'] - s['failed_at_half_step']} of {s['checked']} would.", ""]
    if meta:
        lines += [f"Run: {', '.join(f'{k} {v}' for k, v in meta.items())}.", ""]
    lines += ["The order column is log2 of the ratio of successive differences: near 1 the value converges "
              "as the ride's first-order step does (what is left is the simulation's step error), blank where "
              "the differences change sign (the value jumps: a rule, a threshold).", ""]
    lines += ["| scenario | damper | metric | " + " | ".join(f"{1e3 * dt:g} ms" for dt in STEPS_S)
              + " | worst rel. diff | tolerance | order | ok | ok at 0.5 ms |", "|" + "---|" * (len(STEPS_S) + 8)]
    rows = sorted((c for c in cs if any(v is not None for v in c.values)), key=lambda c: (c.ok, c.scenario,
                                                                                            c.damper, c.metric))
    for c in rows:
        rel = c.worst_rel
        lines.append(f"| {c.scenario} | {c.damper} | {c.metric} | " + " | ".join(_fmt(v) for v in c.values)
                     + f" | {'n/a' if rel is None else f'{100 * rel:.2f} %'} | {_fmt(c.tolerance)} | "
                       f"{'' if c.observed_order is None else f'{c.observed_order:.1f}'} | "
                       f"{'yes' if c.ok else '**NO**'} | {'yes' if c.ok_half else 'no'} |")
    return "\n".join(lines) + "\n"


def write_table(cs: Sequence[Check], out_dir: str | pathlib.Path, meta: Mapping[str, Any] | None = None) -> dict:
    """Write convergence.md and convergence.json into out_dir; return their paths."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"markdown": out / TABLE_FILES[0], "json": out / TABLE_FILES[1]}
    outputs.write_text(paths["markdown"], markdown(cs, meta))
    # one check per line: a table of ~1000 rows stays readable and diffs line by line
    head = json.dumps({"meta": dict(meta or {}), "summary": summary(cs)}, allow_nan=False)[:-1]
    # the rows the summary counts: a metric that applies at no step (None at all three) is left out
    rows = ",\n".join(json.dumps(c.to_dict(), allow_nan=False) for c in cs if any(v is not None for v in c.values))
    outputs.write_text(paths["json"], f'{head}, "checks": [\n{rows}\n]}}\n')
    return {k: str(v) for k, v in paths.items()}


def failing_metrics(table_summary: Mapping[str, Any] | None) -> set[tuple[str, str, str]]:
    """(scenario, damper, metric) of every failure in a table's summary (read_summary's)."""
    if not table_summary:
        return set()
    return {(f["scenario"], f["damper"], f["metric"]) for f in table_summary.get("failures", [])}


def read_summary(out_dir: str | pathlib.Path) -> dict[str, Any] | None:
    """The summary of a table written into out_dir, or None when there is none (or it is unreadable)."""
    p = pathlib.Path(out_dir) / f"{TABLE_STEM}.json"
    try:
        return json.loads(p.read_text(encoding="utf-8"))["summary"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
