"""The comparison's whole-system metrics checked by independent routes on real rides: the climb's
energy budget (every force's work against the rider's), and the peak axial fork force against a
force balance on the fork's lower leg at a drop's landing, and for the auto-tuning forks wherever
their force rises against a locked oil column or a valve opens within a step."""

import itertools

import numpy as np
import pytest

from forksim.bike.ride import run_ride
from forksim.compare import suite
from forksim.compare.dampers import DAMPERS
from forksim.compare.energy_metrics import CLOSURE_TOLERANCE, window_budget
from forksim.compare.energy_signals import FORCE_APPLIED, FORCE_BALANCE
from forksim.compare.metrics import FORCE_BALANCE_TOLERANCE, Window, ride_metrics
from forksim.compare.scenarios import scenario
from forksim.compare.signals import signals_from_telemetry


def _window(name: str, damper: str, seed: int = 0):
    sc = scenario(name)
    cfg = suite.ride_config(sc, damper, seed)
    result = run_ride(cfg, progress=False)
    sig = signals_from_telemetry(result.telemetry, cfg, result.metadata)
    return Window(suite.metric_window(sig, sc), sc.pedalling)


@pytest.fixture(scope="module")
def climbs():
    return {d: _window("climb-seated", d) for d in DAMPERS}


@pytest.mark.slow
def test_the_climbs_energy_budget_closes_for_every_fork(climbs):
    for damper, w in climbs.items():
        b = window_budget(w)
        assert b is not None, damper
        assert abs(b.closure_j) <= CLOSURE_TOLERANCE * b.rider_j, (damper, b.closure_j, b.rider_j)
        # the window is steady: under 1 % of the rider's work into kinetic energy
        assert abs(b.kinetic_j) < 0.01 * b.rider_j, (damper, b.kinetic_j)
        # the pedalling cost is what the rider put in less what went into dKE, dPE and the stores
        values, audits = ride_metrics(w)
        assert values["pedal_cost_j_m"] == pytest.approx(b.corrected_input_j / b.distance_m, rel=1e-12)
        audit = next(a for a in audits if a.metric == "pedal_cost_j_m")
        assert audit.ok, audit
        # a fork's own dissipation is >= 0 and the gas work is not in it (a locked fork dissipates ~0)
        assert b.dissipated_j["fork damper"] >= -1e-3 * b.rider_j, damper
        assert b.dissipated_j["friction"] >= 0.0, damper
        for part in ("rider body", "tyres", "rest"):
            assert b.dissipated_j[part] > 0.0, (damper, part)


@pytest.mark.slow
def test_between_two_forks_the_rider_pays_what_the_extra_dissipation_costs(climbs):
    # corrected rider input (rider's work less dKE, dPE and the stores, per second) against the summed
    # dissipation, fork pair by fork pair: within 10 % of the difference or 0.05 W
    power = {}
    for damper, w in climbs.items():
        b = window_budget(w)
        power[damper] = (b.corrected_input_j / b.duration_s, b.dissipated_total_j / b.duration_s)
    spread = max(p[1] for p in power.values()) - min(p[1] for p in power.values())
    assert spread > 0.1                     # the forks do differ (by a few tenths of a watt)
    for a, c in itertools.combinations(DAMPERS, 2):
        d_input = power[a][0] - power[c][0]
        d_dissipated = power[a][1] - power[c][1]
        assert abs(d_input - d_dissipated) <= max(0.1 * abs(d_dissipated), 0.05), (a, c, d_input, d_dissipated)


@pytest.mark.slow
@pytest.mark.parametrize("damper", DAMPERS)
def test_the_peak_axial_fork_force_on_a_drop_is_the_force_balance_on_the_lower_leg(damper):
    w = _window("drop-1.0m", damper)
    s = w.signals
    force = np.abs(s.fork_force_n)
    balance = np.abs(s.extra[FORCE_BALANCE])
    i, j = int(np.argmax(force)), int(np.nanargmax(balance))
    assert abs(s.t_s[i] - s.t_s[j]) <= 0.002, damper         # the same instant: the landing
    airborne = np.flatnonzero(s.front_fn_n[:i] <= 0.0)
    assert airborne.size, damper                             # the front wheel was in the air before it
    touchdown = float(s.t_s[airborne[-1] + 1])
    assert 0.0 <= s.t_s[i] - touchdown < 0.2, damper           # within 0.2 s of the front tyre's touchdown
    assert force[i] == pytest.approx(balance[j], rel=FORCE_BALANCE_TOLERANCE), damper
    values, audits = ride_metrics(w)
    assert values["peak_fork_force_n"] == force[i]              # a raw signal's peak: its largest sample
    assert next(a for a in audits if a.metric == "peak_fork_force_n").ok, damper


def _applied_peak(w) -> float:
    """The peak of the force the coupling applied over each step, made from the logged rows
    (forksim.metrics.energy.applied_axial_force_n): what the balance measures, step for step."""
    return float(np.nanmax(np.abs(w.signals.extra[FORCE_APPLIED])))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["climb-seated", "sprint-standing", "edge-10cm-6ms"])
@pytest.mark.parametrize("damper", ["auto", "auto-onset", "auto-noqr"])
def test_the_auto_forks_peak_axial_force_is_the_force_balance_on_the_lower_leg(name, damper):
    # Pedalling against the locked column (climb, sprint) and the square edge's hit (a valve opening
    # within a step): the force the coupling applied over each step (the balance) is the logged one
    # with the damper's share the mean of its step's start and end (forksim.fork.coupling.trapezoid).
    w = _window(name, damper)
    values, audits = ride_metrics(w)
    audit = next(a for a in audits if a.metric == "peak_fork_force_n")
    assert audit.ok, audit
    assert audit.value == values["peak_fork_force_n"]              # the audit checks the metric itself
    assert _applied_peak(w) == pytest.approx(audit.independent, rel=0.005), damper


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("damper", ["auto", "auto-onset"])
def test_on_other_seeds_the_auto_forks_landing_force_is_the_force_balance(damper, seed):
    # auto-onset, seed 1: the nearly locked fork decelerates to a stop on the bumper's edge. The
    # damper's tangent at the extrapolated (rebound) rate, taken across the lock, made a period-2
    # chatter, and the logged peak missed the balance by 5.1 %; the chord at a direction change
    # (forksim.fork.coupling.chord) holds it within 0.1 %.
    w = _window("drop-1.0m", damper, seed)
    values, audits = ride_metrics(w)
    audit = next(a for a in audits if a.metric == "peak_fork_force_n")
    assert audit.ok, audit
    assert _applied_peak(w) == pytest.approx(audit.independent, rel=0.01), (damper, seed)
    # and the landing's peak, as reported, within the 3 % of the balance's
    assert values["peak_fork_force_n"] == pytest.approx(audit.independent, rel=FORCE_BALANCE_TOLERANCE), (damper, seed)


@pytest.mark.slow
@pytest.mark.parametrize("damper", ["linear", "auto"])
def test_an_events_peak_fork_force_is_audited_over_its_windows(damper):
    # a tester's finding: on the edges and drops the judged fork-force peaks are the events' own
    # (the whole ride's is not judged there), and they had no audit
    w = _window("edge-10cm-6ms", damper)
    values, audits = ride_metrics(w)
    event = {a.metric: a for a in audits if a.metric.endswith("_fork_force_n") and a.metric != "peak_fork_force_n"}
    assert {"up_edge_fork_force_n", "down_step_fork_force_n"} <= set(event), sorted(event)
    for key, a in event.items():
        assert a.value == values[key] and a.ok, a           # the metric itself, against the balance
    # the whole ride's peak is the up-edge's: both audits read the same balance peak there
    whole = next(a for a in audits if a.metric == "peak_fork_force_n")
    assert event["up_edge_fork_force_n"].independent == pytest.approx(whole.independent)
