"""Running the comparison: every damper on every scenario and seed, through forksim.parallel.

    suite = run_suite(scenarios(), DAMPERS, seeds=range(5), workers=2)   # or dask_address=...
    forksim.compare.report.write_report(suite, "logs/compare")

Every damper rides the same scenarios on the same terrain seeds. Each ride becomes one
`RunRecord` (metrics, their audits, event time histories and histogram counts for the
report); `SuiteResult` holds the per-(scenario, damper) statistics over seeds
(forksim.compare.stats) and the verdicts of each subject (forksim.compare.verdicts). The
rides and the dyno curves run as tasks of one executor (serial, local processes, or
Dask), with one progress bar. Metric definitions: docs/compare.md.
"""

from __future__ import annotations

import numbers
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from forksim.compare import dampers as D
from forksim.compare.metrics import Window, all_metrics, ride_metrics
from forksim.compare.scenarios import Scenario, scenario
from forksim.compare.signals import Signals, event_traces, histograms, signals_from_telemetry
from forksim.compare.stats import Stat, t_interval
from forksim.compare.verdicts import verdict_counts, verdicts
from forksim.errors import ParameterError

DAMPERS = D.DAMPERS
#: Seeds per scenario of the full suite (chosen: 5 gives a t-interval about
#: 1.2 standard deviations wide, t(0.975, 4) = 2.78 over sqrt(5)).
DEFAULT_SEEDS = 5
#: The /damper field a sensing damper (protocol v2) counts its sensor samples in.
SENSOR_SAMPLES_FIELD = "sensor_samples"


@dataclass
class RunRecord:
    """One ride of the suite, reduced to what the report needs."""

    scenario: str
    damper: str
    seed: int
    metrics: dict[str, float | None]
    wall_s: float = 0.0
    sim_s: float = 0.0
    #: Time histories around each event: list of {"label", "t_s", <signal>: array, ...}.
    events: list[dict[str, Any]] = field(default_factory=list)
    #: Histogram counts on HIST_TRAVEL_EDGES_M / HIST_VELOCITY_EDGES_M_S (forksim.compare.signals).
    travel_counts: np.ndarray | None = None
    velocity_counts: np.ndarray | None = None
    #: Each metric's audit (forksim.compare.metrics.Audit.to_dict()).
    audits: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None

    def to_dict(self, with_traces: bool = False) -> dict[str, Any]:
        d = {"scenario": self.scenario, "damper": self.damper, "seed": self.seed,
             "metrics": self.metrics, "audits": self.audits, "wall_s": self.wall_s, "sim_s": self.sim_s,
             "error": self.error}
        if with_traces:
            d["events"] = [{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in e.items()}
                           for e in self.events]
        return d

    def same_result(self, other: "RunRecord") -> bool:
        """Equal metrics, audits, traces and histograms (timings aside): what determinism promises."""
        def arrays_equal(a, b):
            return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
        return (self.to_dict() | {"wall_s": 0, "sim_s": 0} == other.to_dict() | {"wall_s": 0, "sim_s": 0}
                and len(self.events) == len(other.events)
                and all(e.keys() == f.keys() and all(arrays_equal(np.asarray(e[k]), np.asarray(f[k]))
                                                     for k in e if k != "label")
                        for e, f in zip(self.events, other.events))
                and arrays_equal(self.travel_counts, other.travel_counts)
                and arrays_equal(self.velocity_counts, other.velocity_counts))


def aggregate(runs: Iterable[RunRecord]) -> dict[str, dict[str, dict[str, Stat]]]:
    """stats[scenario][damper][metric] over the seeds of the successful runs."""
    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for r in runs:
        if r.error is None:
            groups.setdefault((r.scenario, r.damper), []).append(r)
    out: dict[str, dict[str, dict[str, Stat]]] = {}
    for (scen, damp), rs in groups.items():
        out.setdefault(scen, {})[damp] = {
            m.key: t_interval([r.metrics.get(m.key) for r in rs]) for m in all_metrics()
            if any(r.metrics.get(m.key) is not None for r in rs)
        }
    return out


@dataclass
class SuiteResult:
    """Everything the report shows: scenarios, runs, statistics, verdicts, dyno curves."""

    scenarios: list[dict[str, Any]]
    dampers: list[str]
    seeds: list[int]
    runs: list[RunRecord]
    dyno: list[Any] = field(default_factory=list)  # forksim.fork.dyno.DynoCurve
    meta: dict[str, Any] = field(default_factory=dict)
    #: damper name -> the params table it rode with (the tuned sets); the rest ride their defaults
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    stats: dict[str, dict[str, dict[str, Stat]]] = field(init=False)
    verdicts: list[dict[str, Any]] = field(init=False)

    def __post_init__(self):
        self.stats = aggregate(self.runs)
        self.verdicts = verdicts(self.runs, [s["name"] for s in self.scenarios], self.dampers)

    @property
    def subjects(self) -> list[str]:
        return [s for s in D.SUBJECTS + D.TUNED_SUBJECTS if s in self.dampers]

    def to_dict(self) -> dict[str, Any]:
        return {
            "meta": self.meta,
            "scenarios": self.scenarios,
            "dampers": self.dampers,
            "subjects": self.subjects,
            "seeds": self.seeds,
            "metrics": [m.to_dict() for m in all_metrics()],
            "stats": {s: {d: {k: v.to_dict() for k, v in ms.items()} for d, ms in bd.items()}
                      for s, bd in self.stats.items()},
            "verdicts": self.verdicts,
            "verdict_counts": verdict_counts(self.verdicts),
            "runs": [r.to_dict() for r in self.runs],
            "dyno": [c.to_dict() for c in self.dyno],
        }


# ---- one ride ----------------------------------------------------------------------------------

def ride_config(scenario: Scenario, damper: str, seed: int, overrides: Mapping[str, Any] | None = None,
                params: Mapping[str, Any] | None = None):
    """The RideConfig of one suite ride: planar (the ride's mode for clean A/B comparisons).

    overrides: RideConfig fields set on top (the sensitivity table's inputs, the convergence
    benchmark's dt_s); the scenario's own fields cannot be overridden this way.
    params: the damper's params table; a tuned set (`linear-tuned`) rides its registry damper
    (`linear`) with these, and must have them."""
    import dataclasses

    from forksim.bike.config import RideConfig

    if D.is_tuned(damper) and params is None:
        raise ParameterError(f"damper '{damper}': a tuned set rides with its tuned params, none given")
    base = dict(terrain=scenario.terrain_spec(), seed=int(seed), fork=D.base_damper(damper), posture=scenario.posture,
                cadence_rpm=scenario.cadence_rpm, power_w=scenario.power_w,
                speed_m_s=scenario.speed_m_s, duration_s=scenario.duration_s, planar=True)
    fields = {f.name for f in dataclasses.fields(RideConfig)}
    for k in overrides or {}:
        if k not in fields:
            raise ParameterError(f"ride override '{k}': not a RideConfig field")
        if k in base:
            raise ParameterError(f"ride override '{k}': set by the scenario, not an input to vary")
    if params is not None:
        base["params"] = dict(params)
    return RideConfig(**base, **dict(overrides or {}))


def metric_window(sig: Signals, scenario: Scenario) -> Signals:
    """The part of a ride the metrics read: after settle_s, and inside window_x_m if the scenario has one."""
    mask = sig.t_s >= sig.t_s[0] + scenario.settle_s
    if scenario.window_x_m is not None:
        x0, x1 = scenario.window_x_m
        mask &= (sig.course_x_m >= x0) & (sig.course_x_m <= x1)
    if np.count_nonzero(mask) < 100:
        raise ParameterError(f"scenario {scenario.name}: metric window holds {np.count_nonzero(mask)} "
                             f"samples (the ride did not reach it?)")
    return sig.window(mask)


def _check_sensed(telemetry: dict, damper: str) -> None:
    """A sensing damper the ride never sensed would silently ride as its default circuit: refuse it."""
    samples = telemetry.get("/damper", {}).get(SENSOR_SAMPLES_FIELD)
    if samples is not None and samples.size and float(np.max(samples)) <= 0.0:
        raise ParameterError(f"damper '{damper}' reads sensors (damper protocol v2), but this ride never "
                             f"called its sense(): its comparison would show only its default circuit")


def ride_scenario(scenario: Scenario, damper: str, seed: int,
                  overrides: Mapping[str, Any] | None = None, params: Mapping[str, Any] | None = None) -> RunRecord:
    """Ride one (scenario, damper, seed) and reduce it to a RunRecord (errors recorded, not raised).
    overrides: RideConfig fields on top of the scenario's; params: the damper's params table
    (ride_config)."""
    from forksim.bike.ride import run_ride
    from forksim.compare.event_metrics import windows
    from forksim.errors import ForksimError

    t0 = time.perf_counter()
    try:
        config = ride_config(scenario, damper, seed, overrides, params)
        result = run_ride(config, progress=False)
        _check_sensed(result.telemetry, damper)
        sig = signals_from_telemetry(result.telemetry, config, result.metadata)
        win = metric_window(sig, scenario)
        values, audits = ride_metrics(Window(win, scenario.pedalling))
        rec = RunRecord(scenario.name, damper, seed, values, sim_s=float(sig.t_s[-1] - sig.t_s[0]),
                        events=event_traces(sig, scenario.events, windows(win)),
                        audits=[a.to_dict() for a in audits])
        rec.travel_counts, rec.velocity_counts = histograms(win)
    except ForksimError as e:
        rec = RunRecord(scenario.name, damper, seed, {}, error=str(e))
    except Exception as e:  # noqa: BLE001 -- one broken ride must not sink the suite; reported
        rec = RunRecord(scenario.name, damper, seed, {}, error=f"{type(e).__name__}: {e}")
    rec.wall_s = time.perf_counter() - t0
    return rec


def dyno_task(damper: str, params: Mapping[str, Any] | None = None):
    """The dyno curves of one damper (forksim.fork.dyno; a tuned set with its params), or the error
    that stopped them."""
    from forksim.fork.dyno import run_dyno
    from forksim.fork.registry import make_damper

    try:
        return run_dyno(make_damper(D.base_damper(damper), dict(params) if params is not None else None), damper)
    except Exception as e:  # noqa: BLE001 -- reported in meta; the rides still count
        return f"{type(e).__name__}: {e}"


# ---- the suite ---------------------------------------------------------------------------------

def check_seeds(seeds: Iterable[Any]) -> list[int]:
    """The suite's seeds as ints, each held to RideConfig's own rule for a seed (an integer >= 0);
    else a ParameterError naming the first bad one, before any ride."""
    from forksim import schema
    from forksim.bike.config import RideConfig

    rule = schema.rule_of(RideConfig, "seed")
    out = []
    for i, k in enumerate(seeds):
        value = int(k) if isinstance(k, numbers.Integral) and not isinstance(k, bool) else k
        problem = rule.problem(value)
        if problem:
            raise ParameterError(source="run_suite", key=f"seeds[{i}]", problem=problem)
        out.append(value)
    return out


def check_dampers(dampers: Sequence[str], params: Mapping[str, Mapping[str, Any]] | None = None) -> None:
    """Refuse, before any ride, a damper the suite cannot ride: each is built once here by the
    registry (forksim.fork.registry.make_damper: an unknown name, a class path that names nothing,
    a class that breaks the Damper protocol), with its params table where it has one; a tuned set
    (`linear-tuned`) needs its table in `params`."""
    from forksim.fork.registry import make_damper

    for d in dampers:
        if not isinstance(d, str) or not d:
            raise ParameterError(source="run_suite", key="dampers",
                                 problem=f"each damper must be a name or 'package.module:Class', got {d!r}")
        table = (params or {}).get(d)
        if D.is_tuned(d) and table is None:
            raise ParameterError(source="run_suite", key="params",
                                 problem=f"damper '{d}': a tuned set rides with its tuned params, none given "
                                         f"(forksim.compare.tuned.shipped_params('{d}') gives a shipped set's)")
        make_damper(D.base_damper(d), dict(table) if table is not None else None)


def run_suite(scens: Sequence[Scenario], dampers: Sequence[str], seeds: Sequence[int], *,
              workers: int = 1, dask_address: str | None = None, client: Any = None, dyno: bool = True,
              progress: bool = True, ride: Callable[..., RunRecord] = ride_scenario,
              params: Mapping[str, Mapping[str, Any]] | None = None) -> SuiteResult:
    """Every damper on every scenario and seed, and the dyno curves, on one executor.

    `ride` (a module-level function, so worker processes can import it) rides one task;
    the default is the real ride. `scens`: Scenario objects, or shipped names / scenario files.
    `params`: damper name -> params table, for the dampers that
    ride with their own (the tuned sets, `linear-tuned`); the table travels with each task, so
    workers need no shared disk. Records come back in (scenario, damper, seed) order
    whatever order the executor finishes them in.
    """
    from forksim.progress import bar as progress_bar

    from forksim.parallel.executors import make_executor

    if isinstance(seeds, numbers.Integral) or isinstance(dampers, str):
        what = "seeds must be a sequence of ints (range(3), not 3)" if isinstance(seeds, numbers.Integral) \
            else f"dampers must be a sequence of names (['{dampers}'], not '{dampers}')"
        raise TypeError(f"run_suite: {what}")
    scens = [scenario(s) if isinstance(s, str) else s for s in scens]   # a shipped name or a file, as the CLI
    seeds = check_seeds(seeds)
    if not scens or not dampers or not seeds:
        raise ParameterError("the suite needs at least one scenario, one damper and one seed")
    check_dampers(dampers, params)
    executor = make_executor(workers, dask_address, client)
    # Longest rides first, so the last to finish are short ones (better packing).
    rides = sorted(((s, d, int(k)) for s in scens for d in dampers for k in seeds), key=lambda x: -x[0].duration_s)
    params = {d: dict(p) for d, p in (params or {}).items() if d in dampers}
    tasks = [(("ride", s.name, d, k), ride, (s, d, k) + ((None, params[d]) if d in params else ()))
             for s, d, k in rides]
    if dyno:
        tasks += [(("dyno", d), dyno_task, (d, params.get(d))) for d in dampers if D.base_damper(d) not in D.NO_DYNO]
    t0 = time.perf_counter()
    records: dict[tuple[str, str, int], RunRecord] = {}
    curves: dict[str, Any] = {}
    dyno_errors: dict[str, str] = {}
    bar = progress_bar(total=len(tasks), desc="compare", unit="task", enabled=progress)
    try:
        for key, result in executor.run(tasks):
            if key[0] == "ride":
                records[key[1:]] = result
            elif isinstance(result, str):
                dyno_errors[key[1]] = result
            else:
                curves[key[1]] = result
            bar.update(1)
    finally:
        bar.close()
        executor.close()
    runs = [records[(s.name, d, int(k))] for s in scens for d in dampers for k in seeds]
    meta = {"executor": executor.name, "workers": executor.workers, "wall_s": time.perf_counter() - t0,
            "cpu_count": os.cpu_count(), "ride_wall_s": sum(r.wall_s for r in runs),
            "sim_s": sum(r.sim_s for r in runs), "dyno_errors": dyno_errors,
            "failed_audits": sum(not a["ok"] for r in runs for a in r.audits)}
    return SuiteResult([s.to_dict() for s in scens], list(dampers), [int(k) for k in seeds], runs,
                       [curves[d] for d in dampers if d in curves], meta, params)
