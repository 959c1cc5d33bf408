"""In 3-D the rider balances and steers: the default ride and rides over each feature preset stay
upright and on the course line for three seeds (docs/bike.md), with the default auto fork."""

import pytest

from forksim.metrics.summary import ON_COURSE_M, UPRIGHT_LEAN_RAD
from forksim.bike.config import RideConfig
from forksim.bike.ride import run_ride

# (preset, start x, duration): each covers its features; the drop ride covers all three drops
# (0.3, 0.6 and 1.0 m to flat; landing and run-out included).
CASES = [("square-edges", 20.0, 20.0), ("drop-to-flat", 20.0, 24.0), ("rock-garden", 30.0, 17.0),
         ("mixed-trail", 2.0, 60.0)]  # the default ride, whole


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("terrain,start_x_m,duration_s", CASES)
def test_stays_upright_and_on_course(terrain, start_x_m, duration_s, seed):
    cfg = RideConfig(terrain=terrain, seed=seed, start_x_m=start_x_m, duration_s=duration_s)
    s = run_ride(cfg, progress=False).summary
    assert s["upright"] and s["on_course"], s
    assert s["max_abs_lean_deg"] < 10.0          # far inside the 30 deg "upright" bound
    assert s["max_abs_lateral_offset_m"] < 0.5 * ON_COURSE_M + 0.25
    assert s["distance_m"] > 0.7 * cfg.speed_m_s * duration_s  # and it kept riding
    assert UPRIGHT_LEAN_RAD > 0


@pytest.mark.slow
@pytest.mark.parametrize("posture", ["standing", "seated"])
def test_balances_at_the_lowest_speed_a_ride_accepts(posture):
    # RideConfig's speed_m_s floor is where the rider's balance was measured to hold: it must
    # keep the bike upright there on the default course (at 1.5 m/s it falls after 16-18 s)
    from forksim.schema import rule_of

    lowest = rule_of(RideConfig, "speed_m_s").ge
    cfg = RideConfig(speed_m_s=lowest, posture=posture, duration_s=30.0)
    s = run_ride(cfg, progress=False).summary
    assert s["upright"] and s["on_course"], s
    assert s["distance_m"] > 0.7 * lowest * cfg.duration_s
