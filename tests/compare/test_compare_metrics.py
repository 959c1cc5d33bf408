"""A ride's signals -> the suite's metrics, on an analytic ride."""

import numpy as np
import pytest

from forksim.metrics import iso2631
from forksim.compare.metrics import Metric, Window, all_metrics, metric, register, ride_metrics
from forksim.compare.registry import unregister
from forksim.compare.signals import Signals, event_traces, histograms
from forksim.errors import ParameterError

RPM, POWER_W, C, X, K = 85.0, 300.0, 1800.0, 0.004, 9000.0


def _signals():
    t = np.arange(0.0, 12.0, 1e-3)
    wc = RPM / 60 * 2 * np.pi
    travel = 0.03 + X * np.sin(2 * wc * t)
    rate = 2 * wc * X * np.cos(2 * wc * t)
    damper = C * rate
    return Signals(
        t_s=t, course_x_m=3.0 * t, travel_m=travel, rate_m_s=rate, damper_force_n=damper,
        fork_force_n=damper + K * travel, front_fn_n=400.0 * (1 + 0.1 * np.sin(2 * np.pi * 5 * t)),
        torso_az_m_s2=9.81 + 1.2 * np.sin(2 * np.pi * 4 * t), hands_az_m_s2=9.81 + 3.0 * np.sin(2 * np.pi * 8 * t),
        travel_max_m=0.12, crank_angle_rad=np.mod(wc * t, 2 * np.pi),
        rider_power_w=POWER_W * (1 + 0.2 * np.cos(2 * wc * t)),  # mean POWER_W over whole revs,
        damper_pressures_pa={"p_l_pa": 2e6 + 1e5 * np.sin(t), "p_u_pa": np.full_like(t, 1e6)},
        locked_out=(t < 3.0).astype(float), qr_open=np.zeros_like(t))


def test_ride_metrics_on_an_analytic_pedalling_ride():
    m, audits = ride_metrics(Window(_signals(), pedalling=True))
    assert set(m) == {d.key for d in all_metrics()}
    # the pedalling-loss audit: the same work as the integral of F over the travel channel
    (a,) = [a for a in audits if a.metric == "pedal_loss_j_per_rev"]
    assert a.ok and a.independent == pytest.approx(m["pedal_loss_j_per_rev"], rel=1e-3)
    wc = RPM / 60 * 2 * np.pi
    per_rev = 2 * np.pi * C * (2 * wc) * X**2
    # 12 s is 17 whole revs and a part: the part is cut off
    assert m["pedal_loss_j_per_rev"] == pytest.approx(per_rev, rel=1e-4)
    assert m["pedal_loss_pct"] == pytest.approx(100 * per_rev / (POWER_W * 60 / RPM), rel=1e-4)
    assert m["bob_mm"] == pytest.approx(2e3 * X, rel=1e-3)
    assert m["torso_wk_rms_m_s2"] == pytest.approx(1.2 / np.sqrt(2) * iso2631.magnitude(4.0), rel=0.02)
    assert m["hands_wk_rms_m_s2"] == pytest.approx(3.0 / np.sqrt(2) * iso2631.magnitude(8.0), rel=0.02)
    assert m["peak_bar_accel_m_s2"] == pytest.approx(3.0, rel=1e-3)
    # C v + K x at its analytic maximum, K x_0 + X sqrt((2 wc C)^2 + K^2), to its largest 1 kHz sample
    assert m["peak_fork_force_n"] == pytest.approx(K * 0.03 + X * np.hypot(2 * wc * C, K), rel=1e-4)
    assert m["peak_fork_force_n"] == np.max(np.abs(_signals().fork_force_n))
    assert m["peak_damper_pressure_mpa"] == pytest.approx(2.1, rel=1e-3)
    assert m["travel_used_pct"] == pytest.approx(100 * 0.034 / 0.12, rel=1e-6)
    assert m["bottom_outs"] == 0
    assert m["front_fn_variation"] == pytest.approx(0.1 / np.sqrt(2), rel=1e-3)
    assert m["airborne_s"] == 0.0
    assert m["lock_valve_pct"] == pytest.approx(25.0, abs=0.01)   # the valve flag, its own figure
    assert m["locked_pct"] == 0.0          # ...but the fork bobs (71 mm/s peak) all along: never locked
    assert m["qr_open_pct"] == 0.0


def test_pedalling_metrics_absent_when_coasting_and_pressures_absent_for_passive():
    sig = _signals()
    import dataclasses
    passive = dataclasses.replace(sig, damper_pressures_pa={}, locked_out=None, qr_open=None)
    m, _ = ride_metrics(Window(passive, pedalling=False))
    for key in ("pedal_loss_pct", "bob_mm", "peak_damper_pressure_mpa", "lock_valve_pct", "qr_open_pct",
                "pedal_travel_mm", "pedal_sag_shift_mm"):
        assert m[key] is None
    assert m["locked_pct"] is not None      # locked out by motion: every fork alike


def test_event_traces_are_centred_on_the_front_wheel_reaching_the_feature():
    sig = _signals()
    ev = event_traces(sig, [("edge", 15.0), ("beyond the course", 1e3)])
    assert len(ev) == 1 and ev[0]["label"] == "edge"
    t = ev[0]["t_s"]
    assert t[0] == pytest.approx(-0.5, abs=2e-3) and t[-1] == pytest.approx(1.5, abs=2e-3)
    i0 = np.argmin(np.abs(t))
    assert ev[0]["travel_m"][i0] == pytest.approx(sig.travel_m[5000], abs=1e-12)  # x = 15 m at t = 5 s
    assert np.median(np.diff(t)) == pytest.approx(2e-3)


def test_histograms_count_every_sample():
    sig = _signals()
    tc, vc = histograms(sig)
    assert tc.sum() == vc.sum() == sig.t_s.size


def test_the_pedalling_audit_catches_a_rate_channel_that_disagrees_with_the_travel():
    import dataclasses
    sig = _signals()
    wrong = dataclasses.replace(sig, rate_m_s=1.5 * sig.rate_m_s, damper_force_n=C * 1.5 * sig.rate_m_s)
    _, audits = ride_metrics(Window(wrong, pedalling=True))
    (a,) = [a for a in audits if a.metric == "pedal_loss_j_per_rev"]
    assert not a.ok and a.value == pytest.approx(1.5 * a.independent, rel=1e-2)


def test_a_metric_is_one_registered_definition_with_its_place_and_no_duplicates():
    import forksim.compare.metrics as M
    before = M.metric_keys()
    m = Metric("test_mean_travel_mm", "mean travel", "mm", "lower",
               compute=lambda w: 1e3 * float(np.mean(w.signals.travel_m)))
    try:
        register(m, after="bob_mm")
        keys = M.metric_keys()
        assert keys.index("test_mean_travel_mm") == keys.index("bob_mm") + 1
        values, _ = ride_metrics(Window(_signals(), pedalling=True))
        assert values["test_mean_travel_mm"] == pytest.approx(30.0, rel=1e-3)
        with pytest.raises(ParameterError, match="already registered"):
            register(m)
    finally:
        unregister(m.key)
    assert M.metric_keys() == before
    with pytest.raises(ParameterError, match="better must be"):
        Metric("x", "x", "", "sideways", compute=lambda w: 0.0)
    assert metric("bob_mm").unit == "mm"
