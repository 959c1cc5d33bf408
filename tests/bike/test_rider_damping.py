"""The rider's vertical damping is integrated by the trapezoidal rule (forksim.bike.setup
TRAPEZOIDAL_DAMPING_JOINTS): half of the model's damping implicit, half applied at the step's start
rate, so the step's force is the damper's at the step's mean rate; the rear rim strike's jolt at
the grip then no longer depends on the step."""

import numpy as np
import pytest

from forksim.bike import kernel as kn
from forksim.bike.config import RideConfig
from forksim.bike.model import build_model
from forksim.bike.ride import RideRun
from forksim.bike.setup import TRAPEZOIDAL_DAMPING_JOINTS, Ride
from forksim.damper.passive import LinearDamper


class WatchingDamper(LinearDamper):
    """A linear damper that records, at each advance (after the kernel set the next step's
    forces), the split joint's applied force, damping and rate."""

    def __init__(self):
        super().__init__()
        self.seen = []
        self.data = self.model = None

    def advance(self, dt_s, travel_m, rate_m_s):
        if self.data is not None:
            dof = int(self.model.joint("rider_vertical").dofadr[0])
            self.seen.append((float(self.data.qfrc_applied[dof]), float(self.model.dof_damping[dof]),
                              float(self.data.qvel[dof])))
        super().advance(dt_s, travel_m, rate_m_s)


def test_half_the_vertical_damping_is_implicit_and_half_applied_at_the_start_rate():
    cfg = RideConfig(terrain="square-edges", fork=f"{__name__}:WatchingDamper", start_x_m=64.0, duration_s=0.5,
                     speed_m_s=6.0, planar=True)
    run = RideRun(Ride(cfg), progress=False)
    ride = run.ride
    mjcf = build_model(travel_m=cfg.travel_m, posture=cfg.posture, rider_mass_kg=cfg.rider_mass_kg,
                       planar=cfg.planar).model
    for name in TRAPEZOIDAL_DAMPING_JOINTS:
        dof = int(mjcf.joint(name).dofadr[0])
        assert mjcf.dof_damping[dof] > 0.0
        assert ride.model.dof_damping[dof] == pytest.approx(0.5 * mjcf.dof_damping[dof], rel=1e-12)
        assert ride.dof_groups()[dof] == kn.GROUP_RIDER_SPLIT
    ride.damper.data, ride.damper.model = ride.data, ride.model
    run.run()
    f, d, v = np.array(ride.damper.seen[:-1]).T     # the last advance is the ride's finish, after its last step
    assert np.max(np.abs(v)) > 0.05                          # the body moves on the edges
    np.testing.assert_allclose(f, -d * v, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_the_rear_hits_jolt_at_the_grip_agrees_at_1_ms_and_a_quarter_of_it():
    """Backward Euler on this damper put the 1 ms peak 31 % under the 0.25 ms one (20.2 against 29.2
    m/s^2, linear on the 10 cm edge at 6 m/s); the comparison's convergence rule asks for 3 %."""
    from forksim.compare.scenarios import scenario
    from forksim.compare.suite import ride_scenario

    peaks = [ride_scenario(scenario("edge-10cm-6ms"), "linear", 0, {"dt_s": dt}).metrics["rear_hit_bar_accel_m_s2"]
             for dt in (1e-3, 2.5e-4)]
    assert peaks[0] == pytest.approx(peaks[1], rel=0.03)
    assert peaks[1] > 25.0                                   # the rim strike's jolt, not a quiet window
