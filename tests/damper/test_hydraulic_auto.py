"""AutoTuningDamper (the Damper protocol on the bike set): behaviour, equilibrium, determinism."""

import numpy as np
import pytest

from forksim.damper.auto import AutoTuningDamper
from forksim.damper.integrate import BUF_SIZE, BUF_WORK, advance_buffer
from forksim.damper.params import BIKE
from forksim.damper.protocol import Damper
from forksim.errors import SimulationDiverged

DT = 1e-3


def _stroke(d, x0, rate, n, dt=DT):
    d.reset(x0)
    x, forces, states = x0, [], []
    for _ in range(n):
        x += rate * dt
        d.advance(dt, x, rate)
        forces.append(d.force_n())
        states.append(d.state())
    return np.array(forces), np.array(states)


def _col(d, name):
    return d.state_names.index(name)


def test_implements_damper_protocol_with_si_state_names():
    d = AutoTuningDamper()
    assert isinstance(d, Damper)
    assert len(d.state_names) == len(d.state())
    assert {"p_l_pa", "x_cn_m", "q1_m3_s", "q3_m3_s", "x_s_m", "locked_out", "qr_open"} <= set(d.state_names)


def test_reset_is_static_equilibrium():
    d = AutoTuningDamper()
    d.reset(0.03)
    s = dict(zip(d.state_names, d.state()))
    assert s["p_l_pa"] == s["p_u_pa"] and s["q1_m3_s"] == 0 and s["q3_m3_s"] == 0
    assert s["locked_out"] == 1.0 and s["qr_open"] == 0.0
    # gas chambers on their adiabats for this volume
    v_t = BIKE.v_t0_m3 - BIKE.film_area_m2 * s["x_s_m"]
    assert s["p_t_pa"] * v_t ** 1.4 == pytest.approx(BIKE.p_t0_pa * BIKE.v_t0_m3 ** 1.4, rel=1e-9)
    f0 = d.force_n()
    # staying put changes nothing
    for _ in range(50):
        d.advance(DT, 0.03, 0.0)
    assert d.force_n() == pytest.approx(f0, abs=0.5)
    assert f0 == pytest.approx(s["p_l_pa"] * BIKE.piston_area_top_m2 - s["p_b_pa"] * BIKE.piston_area_bottom_m2
                               - BIKE.atmospheric_pressure_pa * BIKE.rod_area_m2)


def test_locked_under_small_motion_with_hydraulic_stiffness():
    """10 mm/s for 2 ms: the spools stay shut and the force rises at the oil's stiffness."""
    d = AutoTuningDamper()
    d.reset(0.03)
    f0 = d.force_n()
    f, s = _stroke(d, 0.03, 0.01, 2)
    assert np.all(s[:, _col(d, "locked_out")] == 1.0)
    v_l = BIKE.v_l0_m3 - BIKE.piston_area_top_m2 * 0.03
    k_oil = BIKE.bulk_modulus_pa * BIKE.piston_area_top_m2 ** 2 / v_l
    rise = f[-1] - f0
    assert 0.85 * k_oil * 0.02e-3 < rise < 1.02 * k_oil * 0.02e-3
    # and the local damping handed to the coupling is the locked value beta A^2 / V dt
    assert d.rate_sensitivity_n_s_m() == pytest.approx(k_oil * DT, rel=0.1)


def test_pedalling_bob_is_locked_out():
    """A 150 N, 2 Hz bob (pedalling) on a sprung 10 kg mass: the compression circuit never
    opens; the fork tops up once through the rebound spool, then stops bobbing (< 1 mm)."""
    d = AutoTuningDamper()
    x0, k_spring = 0.03, 1.0e4            # 10 N/mm air spring at sag
    d.reset(x0)
    load = d.force_n() + k_spring * x0
    x, v, m = x0, 0.0, 10.0
    xs = []
    for i in range(2000):
        t = (i + 1) * DT
        f_ext = load + 150.0 * np.sin(2 * np.pi * 2.0 * t)
        s_k = d.rate_sensitivity_n_s_m() + k_spring * DT
        # implicit coupling as forksim.fork.coupling does it: F_{n+1} ~ F_n + S (v_{n+1} - v_n)
        f_n = d.force_n() + k_spring * x
        v = (m * v + DT * (f_ext - f_n + d.rate_sensitivity_n_s_m() * v)) / (m + DT * s_k)
        x += v * DT
        d.advance(DT, x, v)
        xs.append(x)
        assert d.state()[_col(d, "locked_out")] == 1.0
    assert np.ptp(xs[1000:]) < 1e-3
    assert x0 - 0.02 < min(xs) and max(xs) < x0 + 1e-3


def test_fast_compression_opens_spool_and_quick_release():
    d = AutoTuningDamper()
    f, s = _stroke(d, 0.03, 2.0, 15)
    assert s[-1, _col(d, "locked_out")] == 0.0
    assert s[:, _col(d, "qr_open")].max() == 1.0
    d.reset(0.03)
    f_static = d.force_n()
    assert f[-1] - f_static < 1200.0           # the QR caps the force of a square-edge hit
    # without the QR valves the same hit is much harsher
    d2 = AutoTuningDamper(qr_valves=False)
    f2, s2 = _stroke(d2, 0.03, 2.0, 15)
    assert s2[:, _col(d2, "qr_open")].max() == 0.0
    assert f2[-1] > f[-1] + 200.0


def test_damping_is_digressive_above_lockout():
    d = AutoTuningDamper()
    d.reset(0.05)
    fs = d.force_n()
    force = {}
    for v in (0.1, 0.5, 1.0, 2.0):
        f, _ = _stroke(d, 0.05 - 0.01, v, int(0.02 / v / 1e-4), dt=1e-4)
        force[v] = f[-1] - fs
    assert 250.0 < force[0.1] < force[0.5] < force[1.0] < force[2.0]
    assert force[2.0] / 2.0 < force[1.0] / 1.0 < force[0.5] / 0.5     # F/v falls


def test_same_inputs_give_identical_states():
    """Also with the step's workspace (the tail of the buffer) full of NaN at the start:
    every scratch value is written before it is read."""
    rng = np.random.default_rng(7)
    rates = 0.8 * rng.standard_normal(400)

    def run(poison):
        d = AutoTuningDamper()
        d.reset(0.04)
        if poison:
            d._buf[BUF_WORK:] = np.nan
        x, out = 0.04, []
        for r in rates:
            x = min(max(x + r * DT, 0.0), 0.15)
            d.advance(DT, x, r)
            out.append(np.concatenate([d.state(), [d.force_n(), d.rate_sensitivity_n_s_m()]]))
        return np.array(out)

    first = run(False)
    np.testing.assert_array_equal(first, run(False))
    np.testing.assert_array_equal(first, run(True))


def test_advance_buffer_refuses_a_buffer_without_its_workspace():
    d = AutoTuningDamper()
    buf, _, P, tab, nsub, _, _ = d.compiled_parts()
    assert len(buf) == BUF_SIZE
    with pytest.raises(ValueError, match="BUF_SIZE"):
        advance_buffer(buf[:BUF_WORK].copy(), DT, 0.03, 0.0, nsub, P, tab)


def test_travel_beyond_stroke_is_refused():
    d = AutoTuningDamper()
    with pytest.raises(SimulationDiverged, match="outside the damper stroke"):
        d.reset(BIKE.piston_stroke_m + 0.01)


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("x0,rate", [(0.03, 0.005), (0.05, 0.6), (0.05, 2.0), (0.06, -0.4)])
def test_rate_sensitivity_matches_finite_difference(substeps, x0, rate):
    """d(force at step end)/d(rate), with the end travel moving with the rate, against a
    central difference of two advances from the same state."""
    d = AutoTuningDamper(substeps=substeps)
    _stroke(d, x0 - 5 * rate * DT, rate, 5)           # arrive at x0 moving at `rate`
    y0 = d.full_state
    x = y0[0]
    d.advance(DT, x + rate * DT, rate)
    sens = d.rate_sensitivity_n_s_m()
    f = []
    h = 1e-4 * max(abs(rate), 0.01)
    for r in (rate + h, rate - h):
        d._y[:] = y0
        d._buf[16 + 2:] = 0.0
        d.advance(DT, x + r * DT, r)
        f.append(d.force_n())
    fd = (f[0] - f[1]) / (2 * h)
    assert sens == pytest.approx(max(fd, 0.0), rel=0.03, abs=2.0)
