"""Damper protocol v2 on the bike: a sensing damper is sensed once per step, before it advances,
with the axle's acceleration along the slide axis (gravity removed) over the step it advances:
the change of the axle's velocity over that step / dt.

MuJoCo's accelerometer reports the continuous-time acceleration of the state at the step's start,
while under implicitfast the velocity step also carries the joint damping integrated implicitly
(the fork's D = S + K dt is large when it locks), so at the hits the raw reading is off the
trajectory's by ~20 % RMS at 1 ms and overstates the peak (890 against 725 m/s^2 on this ride);
the coupling adds that implicit part back
(ForkCoupling.step_accel_m_s2), and the reading then follows the velocity's step to 1 %."""

import numpy as np
import pytest

from forksim.bike.config import RideConfig
from forksim.bike.ride import RideRun
from forksim.bike.setup import Ride
from forksim.damper.passive import LinearDamper


class RecordingDamper(LinearDamper):
    """A linear damper that senses; the test gives it the MjData to record the axle's velocity."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.calls = []          # (kind, t_s, value)
        self.data = None

    def sense(self, sensors):
        d = self.data
        # the axle's world velocity (the front hub's sensor: the hub is the lowers' origin) along
        # the slide axis (the lowers' frame z' = the joint axis), at the time mj_step1 just computed
        v = d.sensordata[self.hub_adr:self.hub_adr + 3].copy()
        axis = d.xmat[self.lowers].reshape(3, 3) @ self.axis_local
        self.calls.append(("sense", sensors.t_s, sensors.axle_accel_m_s2, (v, axis)))

    def advance(self, dt_s, travel_m, rate_m_s):
        self.calls.append(("advance", None, None, None))
        super().advance(dt_s, travel_m, rate_m_s)


def test_a_sensing_damper_reads_the_axle_acceleration():
    # Square edges at speed: the axle accelerates hard at each edge.
    cfg = RideConfig(terrain="square-edges", fork=f"{__name__}:RecordingDamper", start_x_m=64.0, duration_s=1.5,
                     speed_m_s=6.0)
    run = RideRun(Ride(cfg), progress=False)
    ride = run.ride
    assert not run.coupling.fast                       # a sensing damper rides the Python mode
    dmp = ride.damper
    m = ride.model
    dmp.data = ride.data
    dmp.hub_adr = int(m.sensor("front_hub_vel").adr[0])
    dmp.lowers = m.body("fork_lowers").id
    dmp.axis_local = m.jnt_axis[m.joint("fork").id].copy()
    run.run()
    kinds = [c[0] for c in dmp.calls]
    # exactly once per step, before each advance
    assert kinds[0::2] == ["sense"] * cfg.n_steps and kinds[1::2] == ["advance"] * cfg.n_steps
    sensed = [c for c in dmp.calls if c[0] == "sense"]
    t = np.array([c[1] for c in sensed])
    a = np.array([c[2] for c in sensed])
    v_next = np.array([c[3][0] for c in sensed])    # the axle's world velocity at the END of the step sensed
    axis = np.array([c[3][1] for c in sensed])      # the slide axis then
    np.testing.assert_allclose(t, np.arange(cfg.n_steps) * cfg.dt_s, atol=1e-12)
    # the axle velocity's change over the step the damper advances, along the slide axis:
    # a_k = (v_{k+1} - v_k) . z / dt (the axis's own turn, v . dz/dt, is not an acceleration along it)
    a_fd = np.einsum("ij,ij->i", np.diff(v_next, axis=0), axis[1:]) / cfg.dt_s
    a_s = a[1:]
    assert np.max(np.abs(a_s)) > 300.0           # the edges shake the axle
    err = a_s - a_fd
    # to 1 % (the correction's Jacobian is the step end's, not its start's): RMS 0.25 %, worst 0.4 %
    # of the peak, where the raw accelerometer is off by ~20 % RMS (module docstring)
    assert np.sqrt(np.mean(err ** 2)) < 0.01 * np.sqrt(np.mean(a_s ** 2))
    assert np.max(np.abs(err)) < 0.01 * np.max(np.abs(a_s))
    assert np.corrcoef(a_s, a_fd)[0, 1] > 0.999
    # the best alignment is the step itself (not one step early or late)
    lagged = [np.corrcoef(a[1 + k:len(a) - 1 + k] if k < 0 else a[1 + k:], a_fd[:len(a_fd) - abs(k)])[0, 1]
              for k in (-1, 1)]
    assert max(lagged) < np.corrcoef(a_s, a_fd)[0, 1]
    # gravity removed: rolling on flat ground the axle's acceleration is about zero, not g
    quiet = np.abs(a_fd) < 1.0
    assert quiet.sum() > 200 and np.median(np.abs(a_s[quiet])) < 0.5
    assert pytest.approx(0.0, abs=0.5) == np.median(a_s)


class SwitchingDamper(LinearDamper):
    """Linear, its rate switched in sense() by the axle's acceleration: soft while the axle is jolted,
    stiff otherwise (an instant switch, its force jumping with the rate)."""

    def __init__(self, smooth: bool = False, **kw):
        super().__init__(**kw)
        self.smooth = smooth
        self.stiff = True

    def sense(self, sensors):
        stiff = abs(sensors.axle_accel_m_s2) < 30.0
        if not self.smooth:
            self.stiff = stiff

    def force_n(self):
        return (8.0 if self.stiff else 1.0) * super().force_n()

    def rate_sensitivity_n_s_m(self):
        return (8.0 if self.stiff else 1.0) * super().rate_sensitivity_n_s_m()


class PredictingSwitchingDamper(SwitchingDamper):
    """The same, with predict(): the end of the step under the law it has when asked."""

    def predict(self, dt_s, travel_m, rate_m_s):
        k = 8.0 if self.stiff else 1.0
        return k * self.params.damping_n_s_m * rate_m_s, k * self.params.damping_n_s_m


@pytest.mark.parametrize("cls, smooth", [("SwitchingDamper", False), ("SwitchingDamper", True),
                                         ("PredictingSwitchingDamper", False)],
                         ids=["switching", "steady", "switching-predicted"])
def test_a_law_switched_in_sense_is_named_once_where_the_step_applied_another(cls, smooth, caplog):
    """A sensing damper, with or without predict(): a law switched in sense() is the law of that
    step's advance, while the step's force was set before it; the ride says so once (the first such
    step), and says nothing for a damper that keeps its law."""
    from forksim.bike.ride import run_ride

    cfg = RideConfig(terrain="square-edges", fork=f"{__name__}:{cls}", params={"smooth": smooth},
                     start_x_m=64.0, duration_s=1.5, speed_m_s=6.0)
    with caplog.at_level("WARNING", logger="forksim"):
        run_ride(cfg, progress=False, log_path=None)
    lines = [r.getMessage() for r in caplog.records if "acts from the next step" in r.getMessage()]
    if smooth:
        assert lines == []
    else:
        assert len(lines) == 1 and cls in lines[0] and "docs/fork.md" in lines[0]
