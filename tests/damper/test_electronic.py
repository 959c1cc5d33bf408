"""The electronic lockout on its own: prescribed sensor signals, its two circuits, its latency."""

import numpy as np
import pytest

from forksim.damper.electronic import ElectronicDamper, ElectronicParams
from forksim.damper.passive import LockoutDamper, TwoStageDamper
from forksim.damper.protocol import SensingDamper, Sensors
from forksim.errors import InputError, ParameterError
from forksim.fork import dyno
from forksim.fork.registry import make_damper


def _ride(damper, accel, dt, rate):
    """Step the damper through prescribed sensor readings and rates; the circuit state after each step."""
    open_, force = [], []
    for k, (a, v) in enumerate(zip(accel, rate)):
        damper.sense(Sensors(t_s=k * dt, axle_accel_m_s2=float(a)))
        damper.advance(dt, 0.03, float(v))
        open_.append(damper.is_open)
        force.append(damper.force_n())
    return np.array(open_), np.array(force)


def _tau(p):
    return 1.0 / (2.0 * np.pi * p.sensor_cutoff_hz)


def _filtered(dt, signal, duration_s, params=None):
    """The controller's filtered reading after each sense of a damper read `signal(t)` at every step start."""
    d = ElectronicDamper(params)
    t = np.arange(int(round(duration_s / dt))) * dt
    y = np.empty(t.size)
    for k, tk in enumerate(t):
        d.sense(Sensors(t_s=float(tk), axle_accel_m_s2=float(signal(tk))))
        d.advance(dt, 0.03, 0.0)
        y[k] = d.sensor_accel_m_s2
        assert dict(zip(d.state_names, d.state()))["sensor_accel_m_s2"] == y[k]
    return t, y


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_the_accelerometer_filter_is_the_one_pole_response_to_a_ramp_exactly_at_any_step(dt):
    # The input between two readings is the line through them (first-order hold), which a ramp is:
    # the output at each sense is the continuous filter's, r (s - tau (1 - exp(-s / tau))) s after
    # the ramp starts, to round-off, whatever the step.
    tau, r, t_in = _tau(ElectronicParams()), 4000.0, 0.005
    t, y = _filtered(dt, lambda tk: r * max(tk - t_in, 0.0), 0.02)
    s = np.maximum(t - t_in, 0.0)
    np.testing.assert_allclose(y, r * (s - tau * (1.0 - np.exp(-s / tau))), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_a_sinusoid_through_the_filter_has_the_gain_and_phase_of_one_pole(dt):
    # Steady state of a 30 Hz sinusoid read at each step start: the exact discrete transfer of the
    # first-order hold, (b1 z + b0) / (z - e) with e = exp(-dt / tau), c = tau / dt,
    # b1 = 1 - c + c e, b0 = c - e - c e, z = exp(i w dt); within (w dt)^2 / 10 of the continuous
    # pole 1 / (1 + i w tau) in gain and phase (no half-step delay: a zero-order hold lags w dt / 2).
    tau, f = _tau(ElectronicParams()), 30.0
    w = 2 * np.pi * f
    t, y = _filtered(dt, lambda tk: np.sin(w * tk), 0.5)
    m = t > 0.2                                                 # 60 tau: transient gone
    basis = np.c_[np.sin(w * t[m]), np.cos(w * t[m])]
    (c_s, c_c), *_ = np.linalg.lstsq(basis, y[m], rcond=None)
    h = c_s + 1j * c_c                                          # y = Im(h exp(i w t))
    e, z, c = np.exp(-dt / tau), np.exp(1j * w * dt), tau / dt
    discrete = ((1 - c + c * e) * z + (c - e - c * e)) / (z - e)
    continuous = 1.0 / (1.0 + 1j * w * tau)
    assert abs(h - discrete) < 1e-9
    assert abs(h) == pytest.approx(abs(continuous), rel=(w * dt) ** 2 / 10)
    assert np.angle(h) == pytest.approx(np.angle(continuous), abs=(w * dt) ** 2 / 10)


def test_the_filtered_reading_at_the_samples_is_the_same_at_1_ms_and_at_0_25_ms_steps():
    # What the 1 kHz controller samples must not depend on the ride's step: on a 40 Hz sine (a
    # bump's band) the first-order hold's output at the common sample times differs between 1 ms
    # and 0.25 ms steps by the input's curvature only (0.40 %), < 0.5 % of the amplitude. Holding each
    # reading over the step after it (a zero-order hold, y' = e y + (1 - e) u, computed here on its
    # own) lags the input by half a step, so the same two steps differ by ~8 %.
    tau, w = _tau(ElectronicParams()), 2 * np.pi * 40.0
    coarse, fine = 1e-3, 2.5e-4
    t1, y1 = _filtered(coarse, lambda tk: np.sin(w * tk), 0.2)
    t4, y4 = _filtered(fine, lambda tk: np.sin(w * tk), 0.2)
    np.testing.assert_allclose(t4[::4], t1, atol=1e-12)
    assert np.max(np.abs(y1 - y4[::4])) < 5e-3

    def zero_order_hold(dt):
        t = np.arange(int(round(0.2 / dt))) * dt
        e, y, out = np.exp(-dt / tau), 0.0, []
        for tk in t:
            out.append(y)                       # the output at tk, before tk's reading acts
            y = e * y + (1 - e) * np.sin(w * tk)
        return np.array(out)

    assert np.max(np.abs(zero_order_hold(coarse) - zero_order_hold(fine)[::4])) > 0.05


@pytest.mark.parametrize("latency_s, dt", [(0.003, 1e-3), (0.025, 1e-3), (0.003, 2.5e-4), (0.0, 1e-3)])
def test_it_opens_exactly_its_latency_after_the_sample_that_sees_the_filtered_crossing(latency_s, dt):
    d = ElectronicDamper(ElectronicParams(latency_s=latency_s))
    assert isinstance(d, SensingDamper)
    p = d.params
    n = int(round(0.1 / dt))
    t = np.arange(n) * dt
    t_cross, a = 0.0201, 200.0             # the raw acceleration steps to 200 m/s^2 between samples
    accel = np.where(t >= t_cross, a, 0.0)
    is_open, _ = _ride(d, accel, dt, np.zeros(n))
    t_open = t[np.argmax(is_open)]         # start of the first step that runs open
    # the first reading at or after the crossing is a, the one before 0: the filter's input ramps
    # from 0 to a over the step before t_in (first-order hold), which leaves its output at
    # y_in = a - a c (1 - exp(-dt / tau)), c = tau / dt; from there it rises as a - (a - y_in)
    # exp(-s / tau) and crosses the threshold tau ln((a - y_in) / (a - threshold)) later; the
    # 1 kHz controller sees it at its next sample
    tau = _tau(p)
    t_in = np.ceil(t_cross / dt - 1e-9) * dt
    y_in = a - a * tau / dt * (1.0 - np.exp(-dt / tau))
    assert y_in < p.threshold_m_s2
    t_filtered = t_in + tau * np.log((a - y_in) / (a - p.threshold_m_s2))
    t_sample = np.ceil(t_filtered / p.sample_period_s - 1e-9) * p.sample_period_s
    assert t_open == pytest.approx(t_sample + latency_s, abs=1e-9)
    assert not is_open[t < t_sample + latency_s - 1e-9].any()
    # from the filtered signal's crossing: never sooner than the latency, never later than
    # latency + one sample
    assert latency_s <= t_open - t_filtered + 1e-9 <= latency_s + p.sample_period_s + 1e-9


def test_it_stays_open_for_its_hold_time_after_the_last_trigger_then_relocks():
    p = ElectronicParams(open_hold_s=0.2)
    d = ElectronicDamper(p)
    dt, n = 1e-3, 800
    t = np.arange(n) * dt
    bump = ((t >= 0.1) & (t < 0.11)) | ((t >= 0.25) & (t < 0.26))
    accel = np.where(bump, -80.0, 3.0)                     # two 10 ms bumps on a rough floor
    is_open, _ = _ride(d, accel, dt, np.zeros(n))
    # what the controller reads at each sense: the line between readings through the pole
    tau = _tau(p)
    e, y = np.exp(-dt / tau), np.zeros(n)
    for k in range(1, n):
        lag = tau * (accel[k] - accel[k - 1]) / dt
        y[k] = accel[k] - lag + (y[k - 1] - accel[k - 1] + lag) * e
    triggers = t[np.abs(y) >= p.threshold_m_s2]
    assert triggers[0] > 0.1 and triggers[-1] > 0.26       # the filter lags the raw bumps
    opened = t[is_open]
    assert opened[0] == pytest.approx(triggers[0] + p.latency_s)
    assert opened[-1] == pytest.approx(triggers[-1] + p.latency_s + p.open_hold_s - dt)   # the second bump extends it
    assert np.all(np.diff(opened) == pytest.approx(dt))                                    # one open span


def test_locked_it_is_the_lockout_and_open_it_is_the_two_stage_curve():
    dt = 1e-3
    rng = np.random.default_rng(0)
    rate = 0.3 * rng.standard_normal(300)
    e, lock = ElectronicDamper(), LockoutDamper()
    lock.reset(0.03)
    _, f = _ride(e, np.zeros(rate.size), dt, rate)         # never triggered: locked throughout
    ref = []
    for v in rate:
        lock.advance(dt, 0.03, v)
        ref.append(lock.force_n())
    np.testing.assert_allclose(f, ref, rtol=0, atol=1e-9)
    e2, two = ElectronicDamper(ElectronicParams(latency_s=0.0)), TwoStageDamper()
    is_open, f2 = _ride(e2, np.full(rate.size, 100.0), dt, rate)
    k = int(np.argmax(is_open))                                # once the filtered reading crosses
    assert 0 < k <= 3 and is_open[k:].all()
    for v, fv in zip(rate[k:], f2[k:]):
        two.advance(dt, 0.03, v)
        assert fv == pytest.approx(two.force_n(), abs=1e-9)
    assert e2.rate_sensitivity_n_s_m() == pytest.approx(two.rate_sensitivity_n_s_m())


@pytest.mark.parametrize("rate", [0.05, -0.2])
def test_relocking_starts_the_oil_column_from_the_force_the_fork_had(rate):
    from forksim.damper.passive import lockout_step

    d = ElectronicDamper(ElectronicParams(latency_s=0.0, open_hold_s=0.01))
    dt, n = 1e-3, 40
    accel = np.r_[np.full(5, 100.0), np.zeros(n - 5)]
    is_open, f = _ride(d, accel, dt, np.full(n, rate))
    k0 = int(np.argmax(is_open))                            # the open span's first step
    k = k0 + int(np.argmin(is_open[k0:]))                   # the first locked step after it
    assert is_open[k - 1] and not is_open[k]
    assert f[k] == pytest.approx(lockout_step(d.params.locked, f[k - 1], rate, dt)[0], rel=1e-12)


def test_never_sensed_it_stays_locked_and_says_so():
    d = make_damper("electronic")
    d.reset(0.03)
    for _ in range(50):
        d.advance(1e-3, 0.03, 0.5)
    st = dict(zip(d.state_names, d.state()))
    assert st["locked_out"] == 1.0 and st["sensor_samples"] == 0.0


def test_on_the_dyno_a_fast_ram_start_opens_it_and_slow_strokes_leave_it_locked():
    curve = dyno.run_dyno(make_damper("electronic"), "electronic", velocities_m_s=(0.1, 1.0, 5.0),
                          sine_velocities_m_s=(0.025, 3.0))
    two = dyno.run_dyno(TwoStageDamper(), "two-stage", velocities_m_s=(0.1, 1.0, 5.0), sine_velocities_m_s=(3.0,))
    lock = dyno.run_dyno(LockoutDamper(), "lockout", velocities_m_s=(0.1,), sine_velocities_m_s=())
    # The stroke's start is a velocity step, an impulse of v to the accelerometer: through the
    # filter it peaks near v / tau (31 m/s^2 at 0.1 m/s, 27 at the dyno's 1 ms step), so 1 and
    # 5 m/s trip it (the two-stage curve) and 0.1 m/s stays on the locked circuit.
    for p, q in zip(curve.points[1:], two.points[1:]):
        assert p.compression_force_n == pytest.approx(q.compression_force_n, rel=0.02)
        assert p.rebound_force_n == pytest.approx(q.rebound_force_n, rel=0.02)
    assert curve.points[0].compression_force_n == pytest.approx(lock.points[0].compression_force_n, rel=0.02)
    assert curve.points[0].compression_force_n > 5 * two.points[0].compression_force_n
    slow, fast = curve.sine_points
    # 0.025 m/s on 5 mm: 0.125 m/s^2 peak, far below the threshold: the lockout holds (blow-off region)
    assert slow.compression_force_n > 10 * two.points[0].compression_force_n / 4
    # 3 m/s on 25 mm: 360 m/s^2: open, the two-stage curve (its own loop at that speed)
    (two_fast,) = two.sine_points
    assert fast.compression_force_n == pytest.approx(two_fast.compression_force_n, rel=0.05)


def test_params_from_a_flat_table_and_bad_values_refused():
    d = ElectronicDamper(threshold_m_s2=50.0, locked_blowoff_force_n=900.0, open_compression_low_n_s_m=800.0)
    assert d.params.threshold_m_s2 == 50.0 and d.params.locked.blowoff_force_n == 900.0
    assert d.params.open.compression_low_n_s_m == 800.0
    with pytest.raises(ParameterError, match="unknown parameter 'threshold'"):
        ElectronicDamper(threshold=5.0)
    with pytest.raises(ParameterError, match="latency_s must be a finite number >= 0, got -0.001"):
        ElectronicParams(latency_s=-0.001)
    with pytest.raises(ParameterError, match="threshold_m_s2 must be a finite number > 0"):
        ElectronicParams(threshold_m_s2=0.0)
    with pytest.raises(ParameterError, match="sensor_cutoff_hz must be a finite number > 0, got nan"):
        ElectronicParams(sensor_cutoff_hz=float("nan"))


def test_sensing_back_in_time_without_a_reset_is_refused_and_a_reset_clears_the_filter():
    d = ElectronicDamper()
    d.sense(Sensors(t_s=0.0, axle_accel_m_s2=100.0))
    d.sense(Sensors(t_s=0.002, axle_accel_m_s2=100.0))
    assert d.sensor_accel_m_s2 > 0.0
    with pytest.raises(InputError, match="time went back from 0.002 s to 0.001 s without a reset"):
        d.sense(Sensors(t_s=0.001, axle_accel_m_s2=0.0))
    d.reset(0.03)
    d.sense(Sensors(t_s=0.0, axle_accel_m_s2=0.0))
    assert d.sensor_accel_m_s2 == 0.0 and dict(zip(d.state_names, d.state()))["sensor_accel_m_s2"] == 0.0
