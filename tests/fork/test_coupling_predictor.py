"""The coupling's damper predictor: the force MuJoCo applies over a step is the mean of the damper's
force at the step's start and its own step (taken ahead at the extrapolated end rate), the forces
the fork logs, checked by a force balance on the test stand's lowers; the predictor leaves the
damper as it was."""

import math

import mujoco
import numpy as np
import pytest

from forksim.damper.auto import AutoTuningDamper
from forksim.damper.passive import LinearDamper
from forksim.errors import DamperError, ParameterError, SimulationDiverged
from forksim.fork import coupling as fc
from forksim.fork.registry import make_damper
from forksim.fork.rig import StandRig
from forksim.fork.springs import CoilSpring, air_spring_for_sag
from forksim.metrics.energy import applied_axial_force_n


class Unpredicted(AutoTuningDamper):
    """The auto-tuning damper without its predictor: the coupling linearises it about its last step."""

    predict = None


def stand_drop_mismatch(damper, height_m=0.3):
    """Drop the stand onto flat; per step after touchdown, |force balance on the lowers - the axial
    force the coupling applied, made from the logged rows| (the lowers: tyre force up, weight, the
    fork's axial force down; forksim.metrics.energy.applied_axial_force_n: a predicted damper's
    share is the mean of its step's start and end), and the peak force."""
    rig = StandRig(damper, air_spring_for_sag(damper=damper))
    rig.place(0.0, -height_m)
    out = rig.run(1.0)
    dt, m = rig.model.opt.timestep, rig.unsprung_mass_kg
    axle_v = out["sprung_velocity_m_s"] + out["rate_m_s"]
    # row i is the end of step i; the tyre force step i applied was computed after step i-1
    balance = out["tire_force_n"][:-1] - m * rig.g_m_s2 - m * np.diff(axle_v) / dt
    trapezoid = fc.trapezoid_rows(damper, out["rate_m_s"]) if fc.predicts(damper) else None
    applied = applied_axial_force_n(out["force_n"], out["damper_force_n"], trapezoid)[1:]
    # off the top-out stop (whose soft limit releases over the step the fork leaves it)
    moving = out["travel_m"][1:] > 1e-3
    assert np.count_nonzero(moving) > 100
    return float(np.max(np.abs(balance - applied)[moving])), float(np.max(np.abs(out["force_n"]))), out


def test_the_force_applied_is_the_logged_one_with_a_predicted_dampers_share_its_steps_mean():
    force, damper = np.array([10.0, 30.0, 20.0, 25.0, 15.0]), np.array([4.0, 8.0, 2.0, 6.0, 3.0])
    assert np.array_equal(applied_axial_force_n(force, damper), force)
    got = applied_axial_force_n(force, damper, np.array([True, True, True, False, True]))
    assert np.isnan(got[:2]).all()                 # the rule cannot be read for the first two rows
    assert got[2:] == pytest.approx([20.0 + 3.0, 25.0, 15.0 + 1.5])


def test_the_trapezoid_is_read_from_the_rates_as_the_coupling_takes_it():
    # rates at the rows (steps' ends): a step's start rate is the row before's; its predicted end
    # rate 2 v_n - v_{n-1} changing sign is a direction change, where the end force is kept
    rates = np.array([0.5, 0.4, 0.1, -0.3, -0.2, 0.3])
    assert fc.trapezoid_rows(LinearDamper(), rates).tolist() == [False] * 6    # no predict: none
    # row 2: start 0.4, before 0.5 -> u 0.3, same sign; row 3: 0.1, 0.4 -> -0.2, a change;
    # row 4: -0.3, 0.1 -> -0.7, same; row 5: -0.2, -0.3 -> -0.1, same
    assert fc.trapezoid_rows(AutoTuningDamper(), rates).tolist() == [False, False, True, False, True, True]


@pytest.mark.parametrize("name", ["auto", "auto-onset", "auto-noqr"])
def test_on_the_stand_the_force_applied_is_the_force_logged(name):
    # A 0.3 m drop: the locked oil column takes the landing, the valves open within a few steps.
    # Within 2 %: at a direction change the applied force is the chord between the damper's steps at
    # the two rates, off between them by how far the force bends (auto: 1.1 %, auto-onset 0.4 %,
    # auto-noqr 0.5 %; forksim.fork.coupling's docstring); without the predictor, 4.5 %.
    mismatch, peak, out = stand_drop_mismatch(make_damper(name))
    assert peak > 1500.0                       # a hard landing
    assert out["damper.locked_out"].min() == 0.0 < out["damper.locked_out"].max()
    assert mismatch <= 0.02 * peak, (name, mismatch, peak)


def test_on_the_stand_a_locked_columns_force_applied_is_the_force_logged():
    # The passive lockout's oil column (the electronic's locked circuit; the stand has no sensor for
    # the electronic itself): its force rises at k (v - q(F)) whatever the rate's change, which the
    # last step's F + S dv left out (12 %). Measured: 0.02 %.
    mismatch, peak, out = stand_drop_mismatch(make_damper("lockout"))
    assert peak > 1500.0
    assert mismatch <= 0.01 * peak, (mismatch, peak)


@pytest.mark.parametrize("latency_s", [0.003, 0.0])
def test_the_electronic_predicts_the_circuit_its_next_step_runs_in(latency_s):
    from forksim.damper.electronic import ElectronicDamper, ElectronicParams
    from forksim.damper.protocol import Sensors

    d = ElectronicDamper(ElectronicParams(latency_s=latency_s))
    d.reset(0.03)
    dt, v = 1e-3, 0.4
    t = 0.0
    # a 200 m/s^2 reading at t = 1 ms, 0 before and after: the filtered reading crosses the threshold
    # by the 2 ms sample, which opens the circuit the latency later (at zero latency, the step
    # that sample starts: the predictor extrapolates the filter with the last reading held, and here
    # the next reading does not move the crossing)
    for n in range(12):
        d.sense(Sensors(t_s=t, axle_accel_m_s2=200.0 if n == 1 else 0.0))
        d.advance(dt, 0.03, v)
        t = (n + 1) * dt
        predicted = d.predict(dt, 0.03, v)
        d_next = __import__("copy").deepcopy(d)
        d_next.sense(Sensors(t_s=t, axle_accel_m_s2=0.0))
        d_next.advance(dt, 0.03, v)
        assert predicted == pytest.approx((d_next.force_n(), d_next.rate_sensitivity_n_s_m()), rel=1e-12), n
    assert d.is_open


def test_without_the_predictor_the_applied_force_lags_the_damper():
    # The linear prediction F_n + S (v' - v) leaves out how the damper's force moves at constant rate
    # (a locked column's stiffness times the step's travel, a valve opening): 4.5 % of the peak, 4.1
    # times the predictor's worst (1.1 %, at a direction change: the chord's bend).
    with_predictor = stand_drop_mismatch(AutoTuningDamper())[0]
    mismatch, peak, _ = stand_drop_mismatch(Unpredicted())
    assert mismatch > 0.03 * peak
    assert mismatch > 2.0 * with_predictor


def test_predict_is_the_step_advance_would_take_and_changes_nothing():
    d = AutoTuningDamper()
    d.reset(0.03)
    d.advance(1e-3, 0.0312, 1.2)               # compressing: the spool opens
    before = (d.full_state, d.force_n(), d.rate_sensitivity_n_s_m())
    predicted = d.predict(1e-3, 0.0330, 1.8)
    np.testing.assert_array_equal(d.full_state, before[0])
    assert (d.force_n(), d.rate_sensitivity_n_s_m()) == before[1:]
    d.advance(1e-3, 0.0330, 1.8)
    assert predicted == (d.force_n(), d.rate_sensitivity_n_s_m())
    assert d.predict(1e-3, 1.0, 1.0) is None   # outside the damper's stroke: no prediction


def _fork_model():
    xml = """<mujoco><option timestep="0.001" integrator="implicitfast"/>
      <worldbody><body name="lower"><joint name="fork" type="slide" axis="0 0 1" range="0 0.15"/>
      <inertial pos="0 0 0" mass="3" diaginertia="0.01 0.01 0.01"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m)


def test_a_damper_with_both_a_predictor_and_a_position_stiffness_is_refused():
    class Both(LinearDamper):
        def predict(self, dt_s, travel_m, rate_m_s):
            return 0.0, 0.0

        def position_stiffness_n_m(self):
            return 1e6

    m, d = _fork_model()
    with pytest.raises(ParameterError, match="count twice"):
        fc.ForkCoupling(m, d, "fork", Both(), CoilSpring())


@pytest.mark.parametrize("answer, error", [((math.nan, 1.0), SimulationDiverged), ((1.0, -1.0), SimulationDiverged),
                                           ("no", DamperError)])
def test_a_bad_prediction_names_the_damper(answer, error):
    class Bad(LinearDamper):
        def predict(self, dt_s, travel_m, rate_m_s):
            return answer

    m, d = _fork_model()
    d.qpos[0] = 0.02
    mujoco.mj_forward(m, d)
    c = fc.ForkCoupling(m, d, "fork", Bad(), CoilSpring(), fast=False)
    with pytest.raises(error, match="Bad.*predict"):
        c.reset()


def test_a_predictor_that_declines_leaves_the_linear_law():
    # predict() -> None: the coupling uses the last step's force and sensitivity, as for a damper
    # without a predictor (the same trajectory, bit for bit).
    class Declines(LinearDamper):
        def predict(self, dt_s, travel_m, rate_m_s):
            return None

    runs = []
    for damper in (LinearDamper(), Declines()):
        m, d = _fork_model()
        d.qpos[0], d.qvel[0] = 0.02, 1.2
        mujoco.mj_forward(m, d)
        c = fc.ForkCoupling(m, d, "fork", damper, CoilSpring(), fast=False)
        c.reset()
        for _ in range(200):
            c.before_step()
            mujoco.mj_step(m, d)
            c.after_step()
        runs.append((float(d.qpos[0]), float(d.qvel[0])))
    assert runs[0] == runs[1]
