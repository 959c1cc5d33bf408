"""Locked out by motion and ride height while pedalling (forksim.compare.motion_metrics)."""

import dataclasses

import numpy as np
import pytest

from forksim.compare.metrics import Window, ride_metrics
from forksim.compare.signals import Signals
from forksim.metrics import events as ev

DT = 1e-3


def _signals(travel, rate, static=0.03, locked_flag=None):
    t = np.arange(travel.size) * DT
    n = t.size
    return Signals(t_s=t, course_x_m=3.0 * t, travel_m=travel, rate_m_s=rate, damper_force_n=np.zeros(n),
                   fork_force_n=np.zeros(n), front_fn_n=np.full(n, 400.0), torso_az_m_s2=np.full(n, 9.81),
                   hands_az_m_s2=np.full(n, 9.81), travel_max_m=0.12, crank_angle_rad=np.mod(8.9 * t, 2 * np.pi),
                   rider_power_w=np.full(n, 300.0), locked_out=locked_flag, static_travel_m=static)


def test_ride_height_while_pedalling_against_static_sag():
    t = np.arange(0, 10.0, DT)
    travel = 0.018 + 0.002 * np.sin(2 * np.pi * 2.8 * t)        # pumped up 12 mm above a 30 mm sag
    sig = _signals(travel, np.gradient(travel, t))
    m, _ = ride_metrics(Window(sig, pedalling=True))
    assert m["pedal_travel_mm"] == pytest.approx(18.0, abs=0.01)
    assert m["pedal_sag_shift_mm"] == pytest.approx(-12.0, abs=0.01)
    coasting, _ = ride_metrics(Window(sig, pedalling=False))
    assert coasting["pedal_travel_mm"] is None and coasting["pedal_sag_shift_mm"] is None
    unknown, _ = ride_metrics(Window(dataclasses.replace(sig, static_travel_m=None), pedalling=True))
    assert unknown["pedal_travel_mm"] == pytest.approx(18.0, abs=0.01) and unknown["pedal_sag_shift_mm"] is None


def test_locked_out_is_motion_for_every_fork_and_the_valve_flag_its_own_figure():
    n = 6000
    rate = np.zeros(n)
    rate[3000:] = 0.08 * np.sin(2 * np.pi * 2.8 * np.arange(n - 3000) * DT)   # still, then bobbing
    travel = 0.03 + np.concatenate([[0.0], np.cumsum(rate[:-1]) * DT])
    flag = np.ones(n)                                          # the valve says locked all along
    m, _ = ride_metrics(Window(_signals(travel, rate, locked_flag=flag), pedalling=False))
    # (the still span runs on into the bob until its travel has moved LOCKED_BAND_M: 80 mm/s sin(w t)
    # integrates to (80 mm/s / w) (1 - cos(w t)); its reversals span more than the band per window,
    # so the bob is never locked)
    w = 2 * np.pi * 2.8
    run_on_s = np.arccos(1.0 - ev.LOCKED_BAND_M * w / 0.08) / w
    # over the samples the rule judges: all but the first LOCKED_MIN_S (the ride summary's share)
    locked = 3000 + (run_on_s - ev.LOCKED_MIN_S) / DT
    assert m["locked_pct"] == pytest.approx(100 * locked / (n - ev.LOCKED_MIN_S / DT), abs=0.05)
    assert m["lock_valve_pct"] == pytest.approx(100.0)
    passive, _ = ride_metrics(Window(_signals(travel, rate), pedalling=False))   # no valve: same rule
    assert passive["locked_pct"] == m["locked_pct"] and passive["lock_valve_pct"] is None


@pytest.mark.slow
def test_on_the_seated_climb_the_auto_fork_rides_above_its_sag_and_is_locked_where_the_linear_bobs():
    from forksim.compare.scenarios import scenario
    from forksim.compare.suite import ride_scenario

    sc = scenario("climb-seated")
    auto, linear = (ride_scenario(sc, d, 0) for d in ("auto", "linear"))
    assert auto.error is None and linear.error is None
    a, b = auto.metrics, linear.metrics
    # (the linear fork's seals hold it for a moment at each reversal of its bob, 43 ms median under
    # 1 mm/s, shorter than the rule's window: 1.7 % of the climb reads locked)
    assert a["locked_pct"] > 80.0 and b["locked_pct"] < 5.0
    # equal setups: both forks sit at nearly the same static travel seated (their curves are equal at
    # the standing sag and at bottom-out, and within 3 % between: 22.5 and 22.8 mm), so the shifts
    # differ as the heights do
    assert (a["pedal_travel_mm"] - a["pedal_sag_shift_mm"]) == pytest.approx(
        b["pedal_travel_mm"] - b["pedal_sag_shift_mm"], abs=0.5)
    assert a["pedal_sag_shift_mm"] < b["pedal_sag_shift_mm"] < 0.0      # both ride higher, the auto most
