"""Seal and bushing friction (forksim.fork.friction) on the test stand: break-out, then sliding at
the Coulomb level, its energy counted by the stand's budget."""

import numpy as np
import pytest

from forksim.damper.passive import LinearDamper
from forksim.fork.friction import (FrictionParams, friction_damping, friction_damping_step, friction_force,
                                  implicit_end_rate)
from forksim.fork.rig import StandRig, TireParams
from forksim.fork.springs import air_spring_for_sag

F_C, F_BRK = 25.0, 40.0
V_BRK = FrictionParams().breakout_velocity_m_s


def test_the_curve_peaks_at_the_breakout_force_and_slides_at_the_coulomb_level():
    v = np.linspace(0.0, 0.05, 200001)
    f = np.array([friction_force(s, F_C, F_BRK, V_BRK) for s in v])
    assert f.max() == pytest.approx(F_BRK, rel=1e-3)
    assert v[np.argmax(f)] == pytest.approx(V_BRK, rel=1e-2)      # the peak at v_brk (Simscape's form)
    assert f[-1] == pytest.approx(F_C, rel=1e-6)                   # 100 v_brk: the Coulomb level
    assert friction_force(-0.01, F_C, F_BRK, V_BRK) == -friction_force(0.01, F_C, F_BRK, V_BRK)
    # the coupling's damping is the secant F(|v|)/|v|, continuous into its slope at v = 0, >= 0
    d = [friction_damping(s, F_C, F_BRK, V_BRK) for s in (0.0, 1e-12, 1e-9, -0.02)]
    assert d[0] == pytest.approx(d[1], rel=1e-9)
    assert d[0] == pytest.approx(d[2], rel=1e-6)
    assert d[3] == pytest.approx(F_C / 0.02, rel=1e-6)
    assert friction_damping(0.3, 0.0, 0.0, V_BRK) == 0.0


def _ramp(rate_n_s=20.0, duration_s=4.0):
    """A fork at rest at its static travel, then a push on the sprung mass rising at rate_n_s."""
    rig = StandRig(LinearDamper(damping_n_s_m=1.0), air_spring_for_sag(), friction=FrictionParams(F_C, F_BRK),
                   tire=TireParams(damping_n_s_m=0.0))
    rig.place(rig.static_travel_m(), rig.static_tire_deflection_m())
    rig.run(0.5)
    state = (rig.energy_j(), rig.rig_z_m, rig.coupling.travel_m, float(rig.data.qvel[rig._rv]),
             float(rig.data.qvel[rig._fv]))
    t0 = float(rig.data.time)
    return rig, state, rig.run(duration_s, push=lambda t: rate_n_s * (t - t0))


def test_a_slowly_rising_load_breaks_the_fork_out_at_the_breakout_force_then_it_slides_at_coulomb():
    rig, (_, _, x_start, _, _), out = _ramp()
    x, push, ff, v = out["travel_m"] - x_start, out["push_n"], out["friction_force_n"], out["rate_m_s"]
    # held: below the break-out force the fork creeps by less than 0.15 mm, friction carrying the push
    held = push < 0.97 * F_BRK
    assert np.max(np.abs(x[held])) < 1.5e-4
    spring_share = out["spring_force_n"] - rig.spring.force_n(x_start)     # what the creep handed the spring
    np.testing.assert_allclose((ff + spring_share)[held][100:], push[held][100:], atol=0.3)
    # ... it breaks out at the break-out level: the friction never holds more, and 1 mm of travel
    # follows within ~0.25 s (5 N more of load)
    assert np.max(np.abs(ff)) < 1.03 * F_BRK
    moved = push[np.flatnonzero(x > 1e-3)[0]]
    assert F_BRK < moved < F_BRK + 5.0
    # ... then slides (stick-slip, as the spring takes the load) at the Coulomb level
    sliding = np.abs(v) > 10 * V_BRK
    assert np.count_nonzero(sliding) > 100
    assert np.mean(np.abs(ff[sliding])) == pytest.approx(F_C, rel=0.02)
    assert x[-1] > 3e-3                                     # the load did compress the fork


def test_the_energy_friction_dissipates_is_the_integral_of_its_force_times_rate():
    rig, (e0, z0, x0, vr0, vf0), out = _ramp()
    x, z = np.r_[x0, out["travel_m"]], np.r_[z0, out["sprung_z_m"]]
    vr, vf = np.r_[vr0, out["sprung_velocity_m_s"]], np.r_[vf0, out["rate_m_s"]]
    integral = np.trapezoid(out["friction_force_n"] * out["rate_m_s"], out["t_s"])
    # Independently, the stand's energy budget: the push's work less the stand's energy change, the
    # (1 N s/m) damper's work and the integrator's own terms: semi-implicit Euler's 1/2 dv' M dv, the
    # implicit spring's 1/2 K dx^2 (its K dt damping) and the end-of-step tyre's 1/2 k dpen^2.
    w_push = np.sum(out["push_n"] * -np.diff(z))
    d_e = out["energy_j"][-1] - e0
    w_damper = np.sum(out["damper_force_n"] * np.diff(x))
    dvr, dvf = np.diff(vr), np.diff(vf)
    m_s, m_l = rig.sprung_mass_kg, rig.unsprung_mass_kg
    integrator = np.sum(0.5 * m_s * dvr ** 2 + 0.5 * m_l * (dvr + dvf) ** 2)
    k = np.array([rig.spring.stiffness_n_m(s) for s in x[:-1]])
    implicit_spring = np.sum(0.5 * k * np.diff(x) ** 2)
    pen = -(z + x)                                       # the tyre's penetration, up to a constant
    tyre = np.sum(0.5 * rig.tire.stiffness_n_m * np.diff(pen) ** 2)
    dissipated = w_push - d_e - w_damper - integrator - implicit_spring - tyre
    assert integral > 0.05                               # ~0.12 J: a real slide
    assert dissipated == pytest.approx(integral, rel=5e-3)


def test_the_implicit_end_rate_solves_the_step_on_the_curve_held_below_breakout_sliding_beyond():
    h = 1e-3 * 0.59                        # the bike's fork at 1 ms: (M^-1)_ff ~ 0.59 1/kg
    for load in (5.0, 25.0, 39.0, 60.0, 300.0):
        w = h * load                       # a fork at rest, `load` N on its seal for one step
        v = implicit_end_rate(w, h, F_C, F_BRK, V_BRK)
        assert v + h * friction_force(v, F_C, F_BRK, V_BRK) == pytest.approx(w, rel=1e-9)
        if load < F_BRK:                   # held: the seal carries the load (less the creep's v / h)
            assert 0.0 < v <= V_BRK
            assert load - 1.0 < friction_force(v, F_C, F_BRK, V_BRK) <= load
        else:                              # broken out: the excess over the curve accelerates the fork
            assert v > V_BRK
            assert friction_force(v, F_C, F_BRK, V_BRK) < F_BRK
        assert implicit_end_rate(-w, h, F_C, F_BRK, V_BRK) == -v
    # the step's damping: >= 0, and its force at the step's start never above the break-out
    for v0, w in ((0.0, 0.0), (1e-4, h * 30.0), (3e-3, 1e-5), (-0.2, -0.19), (2e-4, h * 80.0)):
        d = friction_damping_step(v0, w, h, F_C, F_BRK, V_BRK)
        assert d >= 0.0
        assert d * abs(v0) <= F_BRK * (1 + 1e-12)
    assert friction_damping_step(1e-4, 1e-3, h, 0.0, 0.0, V_BRK) == 0.0


def _load_step(dt_s, rate_n_s=16_000.0, duration_s=0.06):
    """A fork at rest on the stand at `dt_s`, then a push rising at `rate_n_s` (16 N/ms: how fast the
    seal's load rose when the ride's rear wheel struck the 10 cm edge at 6 m/s)."""
    rig = StandRig(LinearDamper(damping_n_s_m=1.0), air_spring_for_sag(), friction=FrictionParams(F_C, F_BRK),
                   tire=TireParams(damping_n_s_m=0.0), timestep_s=dt_s)
    rig.place(rig.static_travel_m(), rig.static_tire_deflection_m())
    rig.run(0.3)
    t0 = float(rig.data.time)
    out = rig.run(duration_s, push=lambda t: rate_n_s * (t - t0))
    out["t_s"] = out["t_s"] - t0
    return out


def test_a_fast_load_step_breaks_the_fork_out_at_the_breakout_force_at_the_same_time_at_every_step():
    """The seal never holds more than F_brk, and the fork breaks out when the load passes it, at 1 ms
    as at 0.25 ms (the start rate's secant alone held 77 N at 1 ms and slid 4 ms later than at
    0.25 ms: forksim.fork.friction's docstring)."""
    slides_at = {}
    for dt in (1e-3, 2.5e-4):
        out = _load_step(dt)
        ff, v = out["friction_force_n"], out["rate_m_s"]
        assert np.max(np.abs(ff)) <= 1.01 * F_BRK
        sliding = np.abs(v) > 10 * V_BRK
        slides_at[dt] = out["t_s"][np.flatnonzero(sliding)[0]]
        assert np.mean(np.abs(ff[sliding])) == pytest.approx(F_C, rel=0.02)
    assert abs(slides_at[1e-3] - slides_at[2.5e-4]) <= 1e-3 + 1e-9      # within the 1 ms step


def _touchdown(dt_s, speed_m_s=4.4):
    """The stand dropped onto its tyre at `speed_m_s` (a 1 m drop), the fork extended and at rest in
    the air: at touchdown the tyre loads the lowers within a step, from nothing."""
    rig = StandRig(LinearDamper(damping_n_s_m=1.0), air_spring_for_sag(), friction=FrictionParams(F_C, F_BRK),
                   tire=TireParams(damping_n_s_m=0.0), timestep_s=dt_s)
    rig.place(0.0, -0.02, sprung_velocity_m_s=-speed_m_s)
    return rig.run(0.03)


def test_a_touchdown_breaks_the_held_fork_out_within_the_step_the_tyre_load_arrives():
    """The load a touchdown brings arrives within one step, which the last steps' rates cannot
    foretell; the coupling adds the step's applied load on the lowers to the friction's predicted
    end rate (forksim.fork.coupling), so the seal holds no more than F_brk on that step either and
    the fork slides from the same instant at 1 ms as at 0.25 ms (extrapolating the rates alone, the
    seal held 5.5 F_brk over the first loaded 1 ms step of the ride's 1 m drop)."""
    slides_at = {}
    for dt in (1e-3, 2.5e-4):
        out = _touchdown(dt)
        loaded = np.flatnonzero(out["tire_force_n"] > 0.0)
        assert loaded.size and loaded[0] >= 2                 # the tyre met the ground during the run
        assert np.max(np.abs(out["friction_force_n"])) <= 1.01 * F_BRK
        sliding = out["rate_m_s"] > 10 * V_BRK
        slides_at[dt] = out["t_s"][np.flatnonzero(sliding)[0]] - out["t_s"][loaded[0]]
    assert abs(slides_at[1e-3] - slides_at[2.5e-4]) <= 1e-3 + 1e-9      # within the 1 ms step
