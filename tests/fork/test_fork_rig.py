"""Forks on the test stand (models/rig): energy lost every cycle, a locked-out drop, a user's damper."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from forksim.damper.passive import LinearDamper, LockoutDamper, TwoStageDamper
from forksim.fork.registry import make_damper
from forksim import resources
from forksim.fork.rig import StandRig
from forksim.fork.springs import air_spring_for_sag

HERE = Path(__file__).resolve().parent
USER_SPEC = "user_damper:OrificeDamper"


@pytest.fixture
def repo_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))  # not "tests.fork...": mcap 1.1 ships a "tests" package


def upward_crossings(v):
    return np.where((v[:-1] < 0.0) & (v[1:] >= 0.0))[0] + 1


def bounce(damper, *, extra_travel_m=0.0, extra_tire_m=0.012, duration_s=1.5):
    """Release the fork on the stand from a displaced state around its static point."""
    rig = StandRig(damper, air_spring_for_sag(damper=damper))
    x0 = rig.static_travel_m()
    rig.place(x0 + extra_travel_m, rig.static_tire_deflection_m() + extra_tire_m)
    e0 = rig.energy_j()
    out = rig.run(duration_s)
    return rig, np.r_[e0, out["energy_j"]], out


def assert_energy_lost_every_cycle(e, out, min_cycles):
    # Per step: never more energy than the step before (exact bookkeeping, see forksim.fork.rig).
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    # Per cycle of the sprung mass's bounce: strictly less energy at each successive cycle start.
    starts = upward_crossings(out["sprung_velocity_m_s"])
    assert len(starts) >= min_cycles
    assert np.all(np.diff(out["energy_j"][starts]) < 0.0)


RINGING = {  # softer settings so the stand rings for several cycles (the defaults are ~critically damped)
    "linear c=150": (lambda: LinearDamper(damping_n_s_m=150.0), 0.02),
    "two-stage light": (lambda: TwoStageDamper(compression_low_n_s_m=250.0, compression_high_n_s_m=60.0,
                                               rebound_low_n_s_m=300.0, rebound_high_n_s_m=80.0), 0.02),
    "lockout": (LockoutDamper, 0.0),  # locked at sag: the bike bounces on its tyre against the oil column
}


@pytest.mark.parametrize("name", RINGING)
def test_fork_bounced_on_the_stand_loses_energy_every_cycle(name):
    make, extra_travel_m = RINGING[name]
    rig, e, out = bounce(make(), extra_travel_m=extra_travel_m)
    assert_energy_lost_every_cycle(e, out, min_cycles=3)


@pytest.mark.parametrize("spec", ["linear", "two-stage", "lockout"])
def test_default_dampers_settle_without_creating_energy(spec):
    rig, e, out = bounce(make_damper(spec), extra_travel_m=0.03)
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    assert e[-1] < e[0]
    assert np.max(np.abs(out["rate_m_s"][-100:])) < 5e-3  # settled (lockout creeps on its bleed)


def drop(damper, height_m=0.3, duration_s=1.5):
    """The rig dropped from `height_m` (tyre to ground) onto flat, fork topped out."""
    rig = StandRig(damper, air_spring_for_sag(damper=damper))
    rig.place(0.0, -height_m)
    e0 = rig.energy_j()
    out = rig.run(duration_s)
    return rig, np.r_[e0, out["energy_j"]], out


def assert_no_chatter_nor_growth(out, touchdown):
    """No sign flips of the rate at the physics rate, and no growing oscillation.

    Chatter is the rate alternating in sign on consecutive steps (a period-2 numerical mode; real
    modes of the rig, down to the locked oil column against the wheel at ~100-200 Hz, span >= 5
    steps), counted where |rate| > 0.1 mm/s, from 100 ms after touchdown. Growth: from 500 ms
    after touchdown (second landing included), the rate's envelope over 100 ms windows never
    grows by more than 5 % and ends below half of where it started.
    """
    v = out["rate_m_s"][touchdown + 100:]
    s, a = np.sign(v), np.abs(v)
    alternating = (s[:-2] != s[1:-1]) & (s[1:-1] != s[2:]) & (np.minimum(np.minimum(a[:-2], a[1:-1]), a[2:]) > 1e-4)
    assert not np.any(alternating), f"chatter at steps {np.where(alternating)[0][:10] + touchdown + 100}"
    a = np.abs(out["rate_m_s"][touchdown + 500:])
    env = a[: len(a) // 100 * 100].reshape(-1, 100).max(axis=1)
    assert len(env) >= 5
    assert np.all(env[1:] <= 1.05 * env[:-1] + 1e-6), f"growing oscillation, envelope {env}"
    assert env[-1] < 0.5 * env[0]


def assert_clean_landing(e, out, rig):
    x = out["travel_m"]
    assert np.max(np.diff(e)) <= 1e-9 * e[0]  # no energy gain at any step, landing included
    touchdown = int(np.argmax(out["tire_force_n"] > 0.0))
    assert touchdown > 0
    # successive travel peaks after the landing decay
    after = x[touchdown:]
    peaks = [i for i in range(1, len(after) - 1) if after[i - 1] < after[i] >= after[i + 1]]
    peak_values = after[peaks]
    assert len(peak_values) >= 1 and np.all(np.diff(peak_values) < 0.0)
    assert_no_chatter_nor_growth(out, touchdown)
    assert x.max() < rig.travel_range_m[1]  # the blow-off saved the fork from bottoming


def test_locked_out_fork_takes_a_drop_without_chatter_or_growing_oscillation():
    damper = LockoutDamper()
    rig, e, out = drop(damper)
    assert rig.model.opt.timestep == 1e-3
    assert_clean_landing(e, out, rig)
    assert out["damper.blowoff_open"].max() == 1.0  # the landing blew the lockout off...
    assert out["damper.blowoff_open"][-200:].max() == 0.0  # ...and it closed again


def test_users_damper_class_rides_the_stand_and_logs_like_the_builtins(repo_on_path):
    damper = make_damper(USER_SPEC)
    assert type(damper).__module__ == "user_damper"
    rig, e, out = bounce(damper, extra_travel_m=0.02)
    assert_energy_lost_every_cycle(e, out, min_cycles=3)
    for name in damper.state_names:  # its own state is logged, by its own names
        assert out[f"damper.{name}"].shape == out["t_s"].shape
    np.testing.assert_allclose(out["damper.force_n"], out["damper_force_n"])
    # logged rate is the difference of logged travel over dt (the step's end rate)
    np.testing.assert_allclose(np.diff(out["travel_m"]) / 1e-3, out["rate_m_s"][1:], atol=1e-9)
    rig, e, out = drop(make_damper(USER_SPEC))
    assert np.max(np.diff(e)) <= 1e-9 * e[0]


def test_stand_runs_are_deterministic():
    a = drop(make_damper("lockout"), duration_s=0.6)[2]
    b = drop(make_damper("lockout"), duration_s=0.6)[2]
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_rig_model_loads_and_steps_without_warnings():
    m = mujoco.MjModel.from_xml_path(str(resources.model_xml("rig")))
    d = mujoco.MjData(m)
    scene = mujoco.MjModel.from_xml_path(str(resources.model_xml("rig").with_name("scene.xml")))
    assert scene.nq == m.nq == 2
    rig = StandRig(make_damper("two-stage"), air_spring_for_sag())
    rig.place(rig.static_travel_m(), rig.static_tire_deflection_m())
    rig.run(1.0)
    assert all(w.number == 0 for w in rig.data.warning)
    assert m.joint("fork").range.tolist() == [0.0, 0.12] and d.qpos.shape == (2,)


# --- the auto-tuning damper --------------------------------------------------------------------
def _auto():
    return make_damper("auto")


def auto_stored_energy_j(damper, out):
    """Energy held inside the auto damper, from its logged state: adiabatic gas in the bottom and top
    chambers (p V / (gamma - 1)), compressed oil (p^2 V / (2 beta)), the film's kinetic energy, and the
    atmosphere's push on the rod (-p_a A_m3 x). Valve kinetic energy (grams at mm/s) is left out.
    Used only while AutoTuningDamper has no stored_energy_j() of its own (the rig then counts that)."""
    if hasattr(damper, "stored_energy_j"):
        return 0.0
    p, x = damper.params, out["travel_m"]
    v_b = p.v_b0_m3 + p.piston_area_bottom_m2 * x
    v_t = p.v_t0_m3 - p.film_area_m2 * out["damper.x_s_m"]
    v_l = p.v_l0_m3 - p.piston_area_top_m2 * x
    v_u = p.v_u0_m3 + p.film_area_m2 * out["damper.x_s_m"]
    gas = (out["damper.p_b_pa"] * v_b + out["damper.p_t_pa"] * v_t) / (p.gamma - 1.0)
    oil = (out["damper.p_l_pa"] ** 2 * v_l + out["damper.p_u_pa"] ** 2 * v_u) / (2.0 * p.bulk_modulus_pa)
    film = 0.5 * p.film_mass_kg * out["damper.v_s_m_s"] ** 2
    return gas + oil + film - p.atmospheric_pressure_pa * p.rod_area_m2 * x


def test_auto_fork_bounced_on_the_stand_loses_energy_every_cycle():
    damper = _auto()
    rig, _, out = bounce(damper, extra_travel_m=0.02)
    e = out["energy_j"] + auto_stored_energy_j(damper, out)
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    starts = upward_crossings(out["sprung_velocity_m_s"])
    assert len(starts) >= 3
    assert np.all(np.diff(e[starts]) < 0.0)


def test_auto_fork_locked_out_takes_a_drop_without_chatter():
    damper = _auto()
    rig, _, out = drop(damper)
    assert rig.model.opt.timestep == 1e-3
    e = out["energy_j"] + auto_stored_energy_j(damper, out)
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    touchdown = int(np.argmax(out["tire_force_n"] > 0.0))
    assert_no_chatter_nor_growth(out, touchdown)
    assert out["damper.qr_open"].max() == 1.0  # the landing opened a quick-release valve...
    assert out["damper.locked_out"][-100:].min() == 1.0  # ...and the fork is locked out again at rest
