"""Suspension metrics against closed-form answers."""

import numpy as np
import pytest

from forksim.metrics import events
from forksim.metrics import measures as metrics
from forksim.errors import ParameterError


def _sine(amp_m, omega, duration_s, dt=1e-4):
    t = np.linspace(0.0, duration_s, int(round(duration_s / dt)) + 1)
    return t, amp_m * np.sin(omega * t), amp_m * omega * np.cos(omega * t)


def test_linear_damper_dissipates_pi_c_omega_x2_per_cycle():
    c, amp, omega = 1500.0, 0.012, 2 * np.pi * 2.8
    cycles = 7
    t, x, v = _sine(amp, omega, cycles * 2 * np.pi / omega)
    work = metrics.damper_work_j(t, c * v, v)
    assert work / cycles == pytest.approx(np.pi * c * omega * amp**2, rel=1e-4)


def test_a_spring_stores_but_does_not_dissipate_over_a_cycle():
    t, x, v = _sine(0.02, 10.0, 2 * np.pi / 10.0 * 3)
    assert abs(metrics.damper_work_j(t, 8000.0 * x + 300.0, v)) < 1e-6


def test_pedalling_loss_per_revolution_and_percent_of_rider_power():
    # 85 rpm, two power strokes per revolution -> bob at 2x crank frequency.
    rpm, power_w, c, amp = 85.0, 300.0, 2000.0, 0.004
    crank_omega = rpm / 60 * 2 * np.pi
    revs = 12
    t, x, v = _sine(amp, 2 * crank_omega, revs * 2 * np.pi / crank_omega)
    crank = np.mod(crank_omega * t, 2 * np.pi)  # wrapped, as a sensor gives it
    loss = metrics.pedalling_loss(t, c * v, v, crank, power_w)
    per_rev = 2 * np.pi * c * (2 * crank_omega) * amp**2  # two bob cycles per rev
    rider_per_rev = power_w * 60.0 / rpm
    assert loss.revolutions == pytest.approx(revs, rel=1e-6)
    assert loss.energy_per_rev_j == pytest.approx(per_rev, rel=1e-4)
    assert loss.rider_energy_per_rev_j == pytest.approx(rider_per_rev, rel=1e-6)
    assert loss.percent_of_rider_power == pytest.approx(100 * per_rev / rider_per_rev, rel=1e-4)
    assert loss.mean_power_w == pytest.approx(per_rev * rpm / 60, rel=1e-4)


def test_pedalling_loss_cuts_to_whole_revolutions_so_stored_gas_energy_cancels():
    # A damper with a gas spring inside (force k x + c v) over 7.4 revolutions:
    # only the 7 whole ones count, and there the spring's work is zero.
    rpm, c, k, amp = 90.0, 1000.0, 20000.0, 0.005
    crank_omega = rpm / 60 * 2 * np.pi
    t, x, v = _sine(amp, 2 * crank_omega, 7.4 * 2 * np.pi / crank_omega)
    loss = metrics.pedalling_loss(t, k * (x + 0.03) + c * v, v, crank_omega * t, 250.0)
    assert loss.revolutions == pytest.approx(7.0, abs=1e-3)
    assert loss.energy_per_rev_j == pytest.approx(2 * np.pi * c * 2 * crank_omega * amp**2, rel=1e-3)


def test_pedalling_loss_refuses_less_than_one_revolution():
    t = np.linspace(0, 0.3, 100)
    with pytest.raises(ParameterError, match="revolutions"):
        metrics.pedalling_loss(t, t, t, t, 250.0)
    with pytest.raises(ParameterError, match="rider_power_w"):
        metrics.pedalling_loss(t, t, t, 30 * t, 0.0)


def test_bob_of_a_known_sine_about_sag():
    crank_omega = 90 / 60 * 2 * np.pi
    t = np.linspace(0, 10.0, 10001)
    x = 0.03 + 0.005 * np.sin(2 * crank_omega * t + 0.4)
    crank = crank_omega * t
    assert metrics.bob_m(x, crank) == pytest.approx(0.010, rel=1e-3)
    p2p = metrics.per_revolution_p2p_m(x, crank)
    assert p2p.size == 15  # 15 whole revolutions in 10 s at 90 rpm
    # one hit in one revolution does not move the median
    x[3000:3050] += 0.05
    assert metrics.bob_m(x, crank) == pytest.approx(0.010, rel=1e-3)


def test_normal_force_variation_of_a_known_signal():
    t = np.arange(0, 4.0, 1e-3)
    f0, e = 420.0, 0.15
    f = f0 * (1 + e * np.sin(2 * np.pi * 5 * t))
    assert metrics.normal_force_variation(f) == pytest.approx(e / np.sqrt(2), rel=1e-3)


def test_airborne_time_and_fractions():
    t = np.arange(0, 2.0, 1e-3)
    f = np.where((t >= 0.5) & (t < 0.8), 0.0, 400.0)
    assert metrics.airborne_time_s(t, f) == pytest.approx(0.3, abs=1.5e-3)
    assert metrics.fraction_true(t, t < 0.5) == pytest.approx(0.25, abs=1e-3)


def test_bottom_outs_count_hits_once_with_hysteresis():
    t = np.arange(0, 3.0, 1e-3)
    x = np.full_like(t, 0.03)
    travel = 0.12
    # hit 1 with chatter, hit 2 after a real rebound, then a near miss: a bottom-out is the bumper
    # engaging (its last 10 mm), re-armed 20 mm from the end
    x[500:520] = travel
    x[520:525] = travel - 0.012  # chatter off the bumper: not re-armed
    x[525:540] = travel
    x[1500:1510] = travel - 0.009
    x[2500:2510] = travel - 0.011
    assert events.bottom_outs(x, travel) == 2
    assert list(events.bottom_out_starts(x, travel)) == [500, 1500]
    assert metrics.travel_used_fraction(x, travel) == pytest.approx(1.0)


def test_peak_abs_and_bad_inputs():
    assert metrics.peak_abs([1.0, -7.5, 3.0]) == 7.5          # a raw signal's peak: its largest sample
    # a filtered one's, between samples: the vertex of the parabola through 1, 7.5, 3
    assert metrics.peak_interpolated([1.0, 7.5, 3.0]) == pytest.approx(7.5 + 0.125 * 2.0 ** 2 / 11.0)
    with pytest.raises(ParameterError, match="force_n has 2 samples"):
        metrics.damper_work_j([0.0, 1.0, 2.0], [1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="strictly increasing"):
        metrics.damper_work_j([0.0, 0.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ParameterError, match="mean normal force"):
        metrics.normal_force_variation([0.0, 0.0])


def test_a_peak_between_samples_is_read_at_its_vertex():
    from forksim.metrics.measures import peak_interpolated

    t = np.arange(0.0, 0.05, 1e-3)
    for t0 in (0.0200, 0.0203, 0.0207):
        x = 100.0 * np.exp(-0.5 * ((t - t0) / 0.003) ** 2)      # a 3 ms wide impact peak
        assert peak_interpolated(x) == pytest.approx(100.0, rel=2e-3)
        assert np.max(x) < 100.0 * (1 - 1e-3) or t0 == 0.0200  # the sampled max is low off-sample
    assert peak_interpolated(np.array([1.0, 2.0, 1.5, 1.0])) == pytest.approx(2.0 + 0.25 / 12)  # the vertex
    assert peak_interpolated(np.array([1.0, 2.0, 2.0, 1.0])) == 2.0      # a flat top (held at a stop)
    assert peak_interpolated(np.array([3.0, 2.0, 1.0])) == 3.0           # at an end: as sampled
    assert peak_interpolated(np.zeros(0)) == 0.0
