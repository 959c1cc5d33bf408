"""How the verdicts move with the least certain inputs: the sensitivity table.

Each input in `INPUTS` is a RideConfig field the comparison cannot pin down from a source
(a setup a rider chooses, a parameter with only a chosen default). The suite's rides are ridden
again with that one field set to its low and then its high value (every scenario, damper and
seed of the suite, the rest unchanged: `forksim.compare.suite.ride_scenario`'s overrides), the
verdicts are drawn again (forksim.compare.verdicts) and set against the suite's: the table lists,
per input and value, how many verdicts changed and which.

    base = run_suite(scens, dampers, seeds, workers=2)
    table = run_sensitivity(base, scens, workers=2)       # forksim compare --sensitivity
    write_report(base, out, sensitivity=table)

Adding an input is one line in INPUTS (its field, low, high and why those values).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

from forksim.errors import ParameterError


@dataclass(frozen=True)
class SensitivityInput:
    """One uncertain input: a RideConfig field, the values it is ridden at, and why those."""

    field: str
    low: float
    high: float
    why: str

    def __post_init__(self):
        from forksim.bike.config import RideConfig

        names = {f.name for f in dataclasses.fields(RideConfig)}
        if self.field not in names:
            raise ParameterError(f"sensitivity input '{self.field}': not a RideConfig field")
        if not self.low < self.high:
            raise ParameterError(f"sensitivity input '{self.field}': low must be < high, got {self.low}, {self.high}")

    @property
    def levels(self) -> tuple[float, float]:
        return (self.low, self.high)


#: The inputs the table varies, one line each (the ride's own defaults sit between low and high).
INPUTS: tuple[SensitivityInput, ...] = (
    SensitivityInput("sag_fraction", 0.20, 0.30,
                     "chosen: either side of the ride's 25 %, inside the 15-30 % trail forks are set to "
                     "(RideConfig.sag_fraction)"),
    SensitivityInput("rider_mass_kg", 65.0, 85.0,
                     "chosen: +-10 kg around the 75 kg rider the model is scaled from, each fork set up for "
                     "that rider's sag"),
    SensitivityInput("fork_friction_n", 10.0, 60.0,
                     "chosen: the sweep forksim.fork.friction's chosen 25 N default (no published MTB fork "
                     "figure) sits in: light seals to a dry, unserviced fork"),
    SensitivityInput("tyre_pressure_bar", 1.3, 2.0,
                     "chosen: either side of the ride's 1.6 bar, the span trail pressures for a 29 x 2.4 in "
                     "tyre cover for 70-85 kg riders (forksim.bike.tire.TireParams.pressure_bar)"),
)


@dataclass
class SensitivityResult:
    """Per input and value: the verdicts that differ from the suite's."""

    inputs: list[dict[str, Any]]
    rows: list[dict[str, Any]] = field(default_factory=list)   # one per (input, value)
    meta: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"inputs": self.inputs, "rows": self.rows, "meta": self.meta}


def changed_verdicts(base: Sequence[dict], varied: Sequence[dict]) -> tuple[int, list[dict[str, Any]]]:
    """(verdicts compared, those whose verdict differs) between two verdict lists
    (forksim.compare.verdicts rows), matched on (subject, scenario, metric, opponent)."""
    def key(v):
        return v["subject"], v["scenario"], v["metric"], v["opponent"]

    theirs = {key(v): v for v in varied}
    n, out = 0, []
    for v in base:
        w = theirs.get(key(v))
        if w is None:
            continue
        n += 1
        if w["verdict"] != v["verdict"]:
            out.append({"subject": v["subject"], "scenario": v["scenario"], "metric": v["metric"],
                        "opponent": v["opponent"], "base": v["verdict"], "varied": w["verdict"],
                        "base_effect": v["effect"], "varied_effect": w["effect"]})
    return n, out


def sensitivity_task(scenario, damper: str, seed: int, overrides: dict[str, float], params=None):
    """One ride of the table (a module-level function, so worker processes can import it); params:
    the damper's own table (a tuned set's), as the base suite rode it."""
    from forksim.compare.suite import ride_scenario

    return ride_scenario(scenario, damper, seed, overrides, params)


def run_sensitivity(base, scens: Sequence, *, inputs: Sequence[SensitivityInput] = INPUTS, workers: int = 1,
                    dask_address: str | None = None, client: Any = None, progress: bool = True) -> SensitivityResult:
    """Ride the suite `base` (a SuiteResult) again for each input at its low and high value, and
    compare each variant's verdicts with the base's. scens: the Scenario objects the base rode."""
    from forksim.progress import bar as progress_bar

    from forksim.compare.verdicts import verdicts
    from forksim.parallel.executors import make_executor

    names = [s["name"] for s in base.scenarios]
    by_name = {s.name: s for s in scens}
    if set(names) - set(by_name):
        raise ParameterError(f"sensitivity: scenarios {sorted(set(names) - set(by_name))} of the suite not given")
    tasks = [((inp.field, value, name, d, k), sensitivity_task,
              (by_name[name], d, k, {inp.field: value}, base.params.get(d)))
             for inp in inputs for value in inp.levels for name in names for d in base.dampers for k in base.seeds]
    executor = make_executor(workers, dask_address, client)
    t0 = time.perf_counter()
    records: dict[tuple, Any] = {}
    bar = progress_bar(total=len(tasks), desc="sensitivity", unit="ride", enabled=progress)
    try:
        for key, rec in executor.run(tasks):
            records[key] = rec
            bar.update(1)
    finally:
        bar.close()
        executor.close()
    result = SensitivityResult(inputs=[dataclasses.asdict(i) for i in inputs],
                               meta={"rides": len(tasks), "wall_s": time.perf_counter() - t0,
                                     "executor": executor.name, "workers": executor.workers})
    for inp in inputs:
        for value in inp.levels:
            runs = [records[(inp.field, value, name, d, k)] for name in names for d in base.dampers for k in base.seeds]
            n, changed = changed_verdicts(base.verdicts, verdicts(runs, names, base.dampers))
            result.rows.append({"input": inp.field, "value": value, "verdicts": n, "changed": changed,
                                "failed_rides": sum(r.error is not None for r in runs)})
    return result
