"""Tuned against tuned: each damper's free parameters tuned by the sweep engine against one objective.

    problem = problems()["linear"]
    result = tune(problem, "logs/compare/tuning", workers=2)      # cached: a rerun rides nothing new
    result.best_params         # the tuned params table (what `--params` reads)
    write_tuned(result, "logs/compare/tuned", command="forksim compare --tuned")

The search is the sweep's own machinery (forksim.sweep: spec, Latin hypercube sampler, cases
hashed and cached, executors, constraints, the designs table): `STAGES` rounds of a Latin
hypercube, the first over the whole box of bounds, each later one over a box half as wide
(in the unit coordinates of the bounds, geometric for a log range) centred on the best
feasible design so far. Every round is one `run_sweep`, so every ride is cached under its
configuration's hash and a rerun (or a killed run, resumed) rides only what is missing. The
as-shipped damper and the rigid fork ride every round as the sweep's references (cached
after the first).

The objective (lower is better), on the tuning seeds (`TUNING_SEEDS`, held out from the
seeds the comparison's verdicts use: `forksim compare` refuses to judge on them):

    J = PEDAL_WEIGHT_PER_PCT * 100 * (C / C_rigid - 1)
        + mean over the edge and the drop of (Wk / Wk_rigid)

C is the whole-system pedalling cost on the climb (`PEDAL_METRIC`: rider input per metre, the
kinetic and potential energy change over the window taken out), Wk the torso's ISO 2631-1 Wk
RMS acceleration (`COMFORT_METRIC`) on the 10 cm square edge at 6 m/s and the 0.6 m drop, each
a mean over the seeds and divided by the rigid fork's on the same seeds. So the first term is
what the suspension costs at the pedals, in percent of the rigid fork's cost and weighted; the
second the share of the rigid fork's vibration that reaches the rider. Constraints (the
sweep's, on the same means): no more bottom-outs than the as-shipped damper on the edge and the
drop; no more peak fork force there than the rigid fork's (a suspension that hits harder than
none at all, through its stop, is no design); travel used <= 100 % everywhere. A design that
breaks one, or whose ride fails on any seed, is not a candidate. (A bound of the as-shipped
damper's peak force on each hit was tried and dropped: stiffer damping lowers the drop's peak
and raises the edge's, so in the first real run no two-stage design met both.)

The weight is a designer's exchange rate, not physics (chosen, docs/compare.md): at 0.1 per
percent, 1 % more pedalling cost on the climb counts as much as a tenth of the rigid fork's
vibration on the hits. The as-shipped damper is a candidate too: a tuning that finds nothing
better keeps it, and its record says so.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass, field
from typing import Any, Sequence

from forksim.errors import ParameterError

#: Seeds the tuning rides, chosen: held out from the comparison's (forksim compare's seeds start
#: at 0 and number at most 100, so these never meet them unless --first-seed asks, which
#: `--tuned` refuses); two, so a design's mean is not one terrain's accident, and no more, to fit
#: a few minutes per damper on two cores.
TUNING_SEEDS: tuple[int, ...] = (1000, 1001)
#: (sweep scenario name, compare scenario): the climb the pedalling term reads, the hits the
#: comfort term reads. Chosen: the seated climb is the suite's pedalling case; the 10 cm edge at
#: 6 m/s and the 0.6 m drop are the hardest edge and the middle drop every damper lands (the
#: 1.0 m drop runs the auto fork onto its stop, a case for the verdicts, not for a search).
CLIMB, EDGE, DROP = "climb", "edge", "drop"
SCENARIOS: tuple[tuple[str, str], ...] = ((CLIMB, "climb-seated"), (EDGE, "edge-10cm-6ms"), (DROP, "drop-0.6m"))
HITS = (EDGE, DROP)
PEDAL_METRIC = "pedal_cost_j_m"
COMFORT_METRIC = "torso_wk_rms_m_s2"
#: Objective weight of the pedalling term per percent of the rigid fork's cost (module docstring).
PEDAL_WEIGHT_PER_PCT = 0.1
#: Rounds of the search and the shrink of the box from one to the next (chosen: three rounds
#: halving the box reach an eighth of each range around the best, finer than the seed-to-seed
#: noise of the objective makes meaningful).
STAGES = 3
SHRINK = 0.5
#: The sweep's reference names for the as-shipped damper and the zero of the objective.
AS_SHIPPED, RIGID = "as-shipped", "rigid"
#: Most design points per damper, chosen: a bound on work (each point is 6 rides, ~7 s of CPU).
MAX_EVALUATIONS = 400


def samples_per_stage(n_parameters: int) -> int:
    """Design points per round: 3 + 3 per free parameter (chosen: 6 for one parameter, 15 for the
    auto damper's four; a Latin hypercube's points cover each parameter's range in that many strata)."""
    return 3 + 3 * n_parameters


@dataclass(frozen=True)
class FreeParameter:
    """One tuned parameter: a sweep configuration path (forksim.sweep.config), bounds and why."""

    path: str
    label: str
    lo: float
    hi: float
    log: bool
    why: str

    def to_unit(self, x: float) -> float:
        if self.log:
            return (math.log(x) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (x - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        if self.log:
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class TuningProblem:
    damper: str
    parameters: tuple[FreeParameter, ...]

    @property
    def name(self) -> str:
        from forksim.compare.dampers import tuned_name
        return tuned_name(self.damper)


def _auto_parameters(set_name: str) -> tuple[FreeParameter, ...]:
    """Spool (cn) and QR (cb) preloads and fully-open areas, each within a factor of 2 of the set's."""
    from forksim.damper.params import get_params_set

    p = get_params_set(set_name)
    a_m1 = p.piston_area_top_m2
    out = []
    for v, what in (("cn", "spool"), ("cb", "QR valve")):
        valve = getattr(p, v)
        crack = valve.preload_n * a_m1 / valve.pressure_area_m2
        out.append(FreeParameter(
            f"damper.{v}.preload_n", f"{what} preload (N)", valve.preload_n / 2, valve.preload_n * 2, True,
            f"a factor of 2 either way of the shipped {valve.preload_n:.3g} N (it cracks at {crack:.0f} N of fork "
            f"force): from {crack / 2:.0f} N to {2 * crack:.0f} N"))
        n = len(valve.open_area_table) - 1
        area = valve.open_area_table[-1][1]
        out.append(FreeParameter(
            f"damper.{v}.open_area_table.{n}.1", f"{what} open area (m2)", area / 2, area * 2, True,
            f"a factor of 2 either way of the shipped fully-open {area * 1e6:.3g} mm2 (the force once open "
            f"goes as 1 / area^2: a quarter to four times the shipped)"))
    return tuple(out)


def _two_stage_compression(prefix: str) -> tuple[FreeParameter, ...]:
    """The two-stage curve's compression slopes and knee at `damper.<prefix>compression_*` (the
    two-stage damper's own, or the electronic damper's open circuit, which is that curve)."""
    from forksim.damper.passive import SETUP_CRITICAL_N_S_M as CC

    return (
        FreeParameter(f"damper.{prefix}compression_low_n_s_m", "compression low-speed slope (N s/m)", 0.4 * CC,
                      2.0 * CC, True, "damping ratio 0.4-2.0 at low speed (shipped 0.8); its lower bound "
                                      "stays above the high-speed slope's upper one, so the curve is "
                                      "digressive everywhere in the box"),
        FreeParameter(f"damper.{prefix}compression_high_n_s_m", "compression high-speed slope (N s/m)", 0.08 * CC,
                      0.4 * CC, True, "0.08-0.4 of critical (shipped 0.22): from a nearly flat blow-off "
                                      "to half the low-speed slope"),
        FreeParameter(f"damper.{prefix}compression_knee_m_s", "compression knee (m/s)", 0.05, 0.6, True,
                      "from a knee inside pedal bob's band (< 0.1 m/s) to the bump band's middle "
                      "(0.5-3 m/s); shipped 0.2"))


def _electronic_parameters() -> tuple[FreeParameter, ...]:
    """What a rider and a maker of a sensor-switched lockout set (docs/compare.md): the rider the
    sensitivity (the trigger threshold) and the open time after a trigger, the maker the open
    circuit's compression curve. The latency is the hardware's, the locked circuit the pedalling
    platform, the rebound the setup's return: they stay as shipped (docs/compare.md says why)."""
    from forksim.damper.passive import SETUP_RATE_N_M, SETUP_SPRUNG_MASS_KG

    period = 2.0 * math.pi * math.sqrt(SETUP_SPRUNG_MASS_KG / SETUP_RATE_N_M)
    return (
        FreeParameter("damper.threshold_m_s2", "trigger threshold (m/s2)", 8.0, 150.0, True,
                      "the rider's sensitivity: from twice the class A climb's ~4 m/s2 RMS at the axle (opens "
                      "on the climb's peaks) to beyond a 5 cm edge at 3 m/s (~100 m/s2); shipped 30"),
        FreeParameter("damper.open_hold_s", "open time after a trigger (s)", 0.1, 2.0, True,
                      f"the rider's open time: from a quarter of the sprung mass's {period:.2f} s period on the "
                      f"fork at the passive dampers' setup (the hit's compression stroke: the fork may lock "
                      f"before it rebounds) to 2 s, four times the shipped 0.5 s (five periods: the fork has "
                      f"settled, and longer only keeps it open on smooth ground)"),
    ) + _two_stage_compression("open.")


def problems() -> dict[str, TuningProblem]:
    """Every tunable damper's free parameters and bounds (each with why), by registry name."""
    from forksim.damper.passive import SETUP_CRITICAL_N_S_M as CC

    lin = (f"damping ratio 0.25-2.5 on the setup the passive dampers are sized for (critical "
           f"{CC:.0f} N s/m); the shipped 0.9 inside")
    return {
        "linear": TuningProblem("linear", (
            FreeParameter("damper.damping_n_s_m", "damping (N s/m)", 0.25 * CC, 2.5 * CC, True, lin),)),
        "two-stage": TuningProblem("two-stage", _two_stage_compression("")),
        "lockout": TuningProblem("lockout", (
            FreeParameter("damper.blowoff_force_n", "blow-off force (N)", 250.0, 2500.0, True,
                          "from pedalling's 50-200 N of damper force, just above it, to 2.5 times the "
                          "shipped 1 kN"),)),
        "electronic": TuningProblem("electronic", _electronic_parameters()),
        "auto": TuningProblem("auto", _auto_parameters("bike")),
        "auto-onset": TuningProblem("auto-onset", _auto_parameters("bike-onset")),
    }


def spec_data(problem: TuningProblem, stage: int, box: Sequence[tuple[float, float]], samples: int,
              seeds: Sequence[int]) -> dict[str, Any]:
    """The sweep spec (TOML-shaped data, checked by forksim.sweep.spec.parse) of one round."""
    params = {}
    for p, (u0, u1) in zip(problem.parameters, box):
        params[p.path] = {"min": p.from_unit(u0), "max": p.from_unit(u1), "log": p.log}
    cons = []
    for sc in HITS:
        cons += [{"metric": "bottom_outs", "scenario": sc, "max_reference": AS_SHIPPED},
                 {"metric": "peak_fork_force_n", "scenario": sc, "max_reference": RIGID}]
    cons += [{"metric": "travel_used_pct", "scenario": sc, "max": 100.0} for sc, _ in SCENARIOS]
    return {
        "sweep": {"name": f"{problem.name}-{stage}", "sampler": "lhs", "samples": samples, "sampler_seed": stage,
                  "seeds": list(seeds),
                  "description": f"forksim.sweep.tuning: round {stage} of {problem.damper}'s tuning"},
        "base": {"damper.spec": problem.damper},
        "parameters": params,
        "scenarios": [{"name": n, "suite": s} for n, s in SCENARIOS],
        "references": [{"name": AS_SHIPPED, "damper.spec": problem.damper}, {"name": RIGID, "damper.spec": "rigid"}],
        "objectives": [{"metric": PEDAL_METRIC, "scenario": CLIMB}] +
                      [{"metric": COMFORT_METRIC, "scenario": sc} for sc in HITS],
        "constraints": cons,
    }


def objective_terms(values: dict[str, float | None], rigid: dict[str, float | None],
                    scenarios: Sequence[str] = (CLIMB,) + HITS) -> dict[str, float] | None:
    """The objective and its terms from a design's objective means and the rigid fork's (labels
    as the sweep's: metric@scenario), over the terms whose scenarios were ridden (all three in a
    tuning; a smaller problem drops the missing ones); None where a value is missing."""
    pedal = f"{PEDAL_METRIC}@{CLIMB}" if CLIMB in scenarios else None
    comfort = [f"{COMFORT_METRIC}@{sc}" for sc in HITS if sc in scenarios]
    need = ([pedal] if pedal else []) + comfort
    if not need or any(values.get(k) is None or not rigid.get(k) for k in need):
        return None
    terms: dict[str, float] = {}
    j = 0.0
    if pedal:
        terms["pedal_pct_over_rigid"] = 100.0 * (values[pedal] / rigid[pedal] - 1.0)
        j += PEDAL_WEIGHT_PER_PCT * terms["pedal_pct_over_rigid"]
    if comfort:
        terms["comfort_ratio_to_rigid"] = sum(values[k] / rigid[k] for k in comfort) / len(comfort)
        j += terms["comfort_ratio_to_rigid"]
    return {"objective": j, **terms}


@dataclass
class Candidate:
    design: str                     # "<round>/<sweep design>", e.g. "2/p5", or "as-shipped"
    params: dict[str, float]        # free parameter path -> value
    terms: dict[str, float]
    values: dict[str, float | None]  # objective and constraint means (sweep labels)


@dataclass
class TuningResult:
    problem: TuningProblem
    seeds: tuple[int, ...]
    best: Candidate
    as_shipped: Candidate
    rigid: dict[str, float | None]
    stages: list[dict[str, Any]]
    evaluations: int
    rides: int
    best_config: dict[str, Any] = field(repr=False)
    pareto: list[dict[str, Any]] = field(default_factory=list)

    @property
    def improved(self) -> bool:
        return self.best.design != AS_SHIPPED

    @property
    def best_params(self) -> dict[str, Any]:
        """The tuned params table, as the damper's params TOML holds it."""
        from forksim import schema
        from forksim.sweep.evaluate import params_toml

        return schema.loads_toml(params_toml(self.best_config["damper"]), error=ParameterError,
                                 source=f"{self.problem.name} params")

    def record(self, command: str) -> dict[str, Any]:
        """The record of the tuning run written beside the tuned set."""
        import forksim
        from forksim.sweep.cases import environment

        env = environment()
        return {
            "name": self.problem.name, "damper": self.problem.damper, "command": command,
            "forksim": forksim.__version__, "code": env["code"], "dependencies": env["dependencies"],
            "seeds": list(self.seeds),
            "seeds_note": "held out from the comparison's verdicts (forksim compare refuses them with --tuned)",
            "scenarios": {n: s for n, s in SCENARIOS},
            "objective": {
                "formula": f"{PEDAL_WEIGHT_PER_PCT:g} * 100 * (C / C_rigid - 1) + mean over {', '.join(HITS)} "
                           f"of (Wk / Wk_rigid); lower is better",
                "C": f"{PEDAL_METRIC} on {CLIMB}", "Wk": f"{COMFORT_METRIC} on {', '.join(HITS)}",
                "means_over": "the tuning seeds", "pedal_weight_per_pct": PEDAL_WEIGHT_PER_PCT},
            "constraints": [f"bottom_outs on {sc} <= the as-shipped damper's" for sc in HITS]
                           + [f"peak_fork_force_n on {sc} <= the rigid fork's" for sc in HITS]
                           + [f"travel_used_pct on {sc} <= 100" for sc, _ in SCENARIOS]
                           + ["every ride of the design finished"],
            "search": {"strategy": f"{STAGES} rounds of a Latin hypercube (forksim.sweep, sampler lhs), each "
                                   f"over a box {SHRINK:g} times as wide as the last, centred on the best so far",
                       "stages": self.stages},
            "parameters": [{"path": p.path, "label": p.label, "min": p.lo, "max": p.hi, "log": p.log, "why": p.why,
                            "as_shipped": self.as_shipped.params[p.path], "tuned": self.best.params[p.path]}
                           for p in self.problem.parameters],
            "evaluations": self.evaluations, "rides": self.rides,
            "best": {"design": self.best.design, **self.best.terms, "values": self.best.values},
            "as_shipped": {**self.as_shipped.terms, "values": self.as_shipped.values},
            "rigid": self.rigid, "improved": self.improved, "pareto_last_round": self.pareto,
        }


def _design_rows(res) -> dict[str, dict[str, Any]]:
    """The sweep's designs table as {design: {column: value}}."""
    return {row[0]: dict(zip(res.design_header, row)) for row in res.design_rows}


def _values(row: dict[str, Any]) -> dict[str, float | None]:
    return {k.removeprefix("constraint:"): v for k, v in row.items()
            if "@" in k and (v is None or isinstance(v, (int, float)))}


def tune(problem: TuningProblem, out_dir: str | pathlib.Path, *, cache_dir: str | pathlib.Path | None = None,
         seeds: Sequence[int] = TUNING_SEEDS, stages: int = STAGES, samples: int | None = None,
         workers: int = 1, dask_address: str | None = None, client: Any = None, progress: bool = True,
         scenarios: Sequence[tuple[str, str]] | None = None) -> TuningResult:
    """Tune one damper (module docstring); each round's sweep outputs in out_dir/<name>-<round>/."""
    from forksim.sweep.config import get_path
    from forksim.sweep.runner import run_sweep
    from forksim.sweep.spec import parse

    n = samples if samples is not None else samples_per_stage(len(problem.parameters))
    if not (isinstance(stages, int) and stages >= 1 and isinstance(n, int) and n >= 1):
        raise ParameterError(f"tuning: stages and samples must be integers >= 1, got {stages!r}, {n!r}")
    if stages * n > MAX_EVALUATIONS:
        raise ParameterError(f"tuning {problem.damper}: {stages} rounds of {n} points are more than "
                             f"{MAX_EVALUATIONS} evaluations (chosen: a bound on work)")
    out = pathlib.Path(out_dir)
    cache = pathlib.Path(cache_dir) if cache_dir is not None else out / "cache"
    box = [(0.0, 1.0)] * len(problem.parameters)
    best: Candidate | None = None
    shipped: Candidate | None = None
    rigid: dict[str, float | None] = {}
    stage_log: list[dict[str, Any]] = []
    rides = 0
    pareto: list[dict[str, Any]] = []
    configs: dict[str, dict[str, Any]] = {}
    for stage in range(1, stages + 1):
        data = spec_data(problem, stage, box, n, seeds)
        if scenarios is not None:       # a smaller problem (the machinery's test): the same objective form
            data = _restrict(data, scenarios)
        spec = parse(data, source=f"tuning {problem.damper}")
        res = run_sweep(spec, out / spec.name, cache_dir=cache, workers=workers, dask_address=dask_address,
                        client=client, progress=progress, plots=False)
        rides += res.summary["computed"]
        rows = _design_rows(res)
        rigid = _values(rows[f"ref:{RIGID}"])
        by_design = {c.design: c for c in res.cases}
        found = []
        for d, row in rows.items():
            if d == f"ref:{RIGID}":
                continue
            terms = objective_terms(_values(row), rigid, [sc.name for sc in spec.scenarios])
            if terms is None or not row["feasible"]:
                continue
            name = AS_SHIPPED if d == f"ref:{AS_SHIPPED}" else f"{stage}/{d}"
            case = by_design[d]
            params = {p.path: float(get_path(case.config, p.path)) for p in problem.parameters}
            cand = Candidate(name, params, terms, _values(row))
            configs[name] = case.config
            if name == AS_SHIPPED:
                shipped = cand
            else:
                found.append(cand)
        if shipped is None:
            errors = [res.results[c.hash].get("error") for c in res.cases if c.design == f"ref:{AS_SHIPPED}"]
            why = next((e for e in errors if e), "it breaks a constraint")
            raise ParameterError(f"tuning {problem.damper}: the as-shipped damper is no candidate on the tuning "
                                 f"seeds ({why}); see {out / spec.name}/designs.csv")
        for c in [shipped] + found:
            if best is None or c.terms["objective"] < best.terms["objective"]:
                best = c
        pareto = [{"design": f"{stage}/{r['design']}", **{p.path: r[p.path] for p in problem.parameters}}
                  for r in res.summary["pareto"]]
        stage_log.append({"stage": stage, "samples": n,
                          "box": {p.path: [p.from_unit(u0), p.from_unit(u1)] for p, (u0, u1) in zip(problem.parameters, box)},
                          "feasible": len(found), "best_so_far": best.design,
                          "best_objective_so_far": best.terms["objective"], "computed_rides": res.summary["computed"]})
        half = 0.5 * SHRINK ** stage
        centre = [p.to_unit(best.params[p.path]) for p in problem.parameters]
        box = [(max(0.0, min(1.0 - 2 * half, c - half)), min(1.0, max(2 * half, c + half))) for c in centre]
    assert best is not None and shipped is not None
    return TuningResult(problem, tuple(int(s) for s in seeds), best, shipped, rigid, stage_log,
                        evaluations=stages * n + 1, rides=rides, best_config=configs[best.design], pareto=pareto)


def _restrict(data: dict[str, Any], scenarios: Sequence[tuple[str, str]]) -> dict[str, Any]:
    """The round's spec with other scenarios under the same sweep names (for a small problem)."""
    names = {n for n, _ in scenarios}
    out = dict(data)
    out["scenarios"] = [{"name": n, "suite": s} for n, s in scenarios]
    out["objectives"] = [o for o in data["objectives"] if o["scenario"] in names]
    out["constraints"] = [c for c in data["constraints"] if c["scenario"] in names]
    return out


# ---- the tuned sets as files ---------------------------------------------------------------------

def tuned_files(name: str) -> tuple[str, str]:
    """The file names of a tuned set and its record: `<name>.toml`, `<name>.record.json`."""
    return f"{name}.toml", f"{name}.record.json"


def write_tuned(result: TuningResult, out_dir: str | pathlib.Path, *, command: str) -> list[pathlib.Path]:
    """The tuned set as a params TOML a user can ride and its record beside it, each written whole
    or not at all (forksim.outputs)."""
    from forksim import outputs
    from forksim.sweep.evaluate import params_toml

    d = outputs.output_dir(out_dir)
    toml_name, record_name = tuned_files(result.problem.name)
    head = (f"# {result.problem.name}: {result.problem.damper} with the parameters its tuning found "
            f"(forksim.sweep.tuning; record: {record_name})\n"
            f"# ride it: forksim ride --fork {result.problem.damper} --params {toml_name}\n")
    text = head + params_toml(result.best_config["damper"])
    record = json.dumps(result.record(command), indent=1, sort_keys=True, allow_nan=False) + "\n"
    return [outputs.write_text(d / toml_name, text), outputs.write_text(d / record_name, record)]
