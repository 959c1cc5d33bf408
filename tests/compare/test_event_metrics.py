"""Event-windowed peaks (forksim.compare.event_metrics) and the signals they read: on an analytic
ride, and on real rides (the accelerations against MuJoCo's accelerometers, the axle positions
against MuJoCo's kinematics, the peaks against their windows)."""

import numpy as np
import pytest

from forksim.compare import event_metrics as EM
from forksim.compare.convergence import REL_TOL
from forksim.compare.metrics import Window, ride_metrics
from forksim.compare.signals import HANDS_SENSOR, REAR_FN, REAR_X, Signals, axle_geometry, ride_model
from forksim.constants import G_M_S2
from forksim.metrics import event_windows as E
from forksim.metrics.filters import cfc
from forksim.terrain.spec import Drop, SquareEdge

DT, V, WB, R = 1e-3, 5.0, 1.2, 0.37


def _signals(features, spike_at_s=None):
    t = np.arange(0.0, 8.0, DT)
    fx = 10.0 + V * t
    hands = np.full(t.size, G_M_S2)
    if spike_at_s is not None:       # a one-sample spike: what a raw peak would read
        hands[int(round(spike_at_s / DT))] += 500.0
    return Signals(t_s=t, course_x_m=fx, travel_m=np.full(t.size, 0.03), rate_m_s=np.zeros(t.size),
                   damper_force_n=np.zeros(t.size), fork_force_n=np.full(t.size, 300.0),
                   front_fn_n=np.full(t.size, 400.0), torso_az_m_s2=np.full(t.size, G_M_S2), hands_az_m_s2=hands,
                   travel_max_m=0.12, extra={REAR_X: fx - WB, REAR_FN: np.full(t.size, 500.0)},
                   features=tuple(features), wheel_radius_m=R)


def test_peaks_read_the_cfc60_filtered_acceleration_in_their_own_window():
    edge = SquareEdge(at_m=25.0, height_m=0.1, length_m=3.0)
    t_up = (25.0 - R - 10.0) / V
    sig = _signals([edge], spike_at_s=t_up + 0.05)             # inside the up-edge window only
    m, _ = ride_metrics(Window(sig, pedalling=False))
    filtered = np.max(np.abs(cfc(sig.hands_az_m_s2, 1 / DT) - G_M_S2))
    assert m["up_edge_bar_accel_m_s2"] == pytest.approx(filtered, rel=2e-3)   # the filtered peak ...
    assert m["up_edge_bar_accel_m_s2"] < 0.5 * 500.0                            # ... not the raw 500
    assert m["rear_hit_bar_accel_m_s2"] < 1.0 and m["down_step_bar_accel_m_s2"] < 1.0
    assert m["landing_bar_accel_m_s2"] is None                                  # no drop on this course
    assert m["peak_bar_accel_m_s2"] is None        # events own the peaks: no whole-ride peak here
    assert m["up_edge_fork_force_n"] == pytest.approx(300.0) and m["up_edge_travel_pct"] == pytest.approx(25.0)


def test_a_course_without_events_reports_the_whole_ride_peak_through_the_same_filter():
    sig = _signals([], spike_at_s=4.0)
    m, _ = ride_metrics(Window(sig, pedalling=False))
    assert all(m[EM.metric_key(k, q)] is None for k in E.EVENT_KINDS for q, *_ in EM.QUANTITIES)
    assert m["peak_bar_accel_m_s2"] == pytest.approx(np.max(np.abs(cfc(sig.hands_az_m_s2, 1 / DT) - G_M_S2)),
                                                     rel=2e-3)


def test_every_reported_kind_is_a_registered_metric_after_the_peak_force():
    from forksim.compare.metrics import metric, metric_keys

    keys = metric_keys()
    first = keys.index(EM.metric_key(E.UP_EDGE, "bar_accel_m_s2"))
    assert keys[first - 1] == "peak_fork_force_n"
    for kind in E.EVENT_KINDS:
        for q, _, unit, better in EM.QUANTITIES:
            m = metric(EM.metric_key(kind, q))
            assert (m.unit, m.better) == (unit, better) and m.label.startswith(kind)


# ---- real rides -------------------------------------------------------------------------------------

def _ride(scenario_name, damper, dt=1e-3, **overrides):
    from forksim.bike.ride import run_ride
    from forksim.compare.scenarios import scenario
    from forksim.compare.signals import signals_from_telemetry
    from forksim.compare.suite import metric_window, ride_config

    sc = scenario(scenario_name)
    cfg = ride_config(sc, damper, 0, {"dt_s": dt, **overrides})
    res = run_ride(cfg, progress=False)
    sig = signals_from_telemetry(res.telemetry, cfg, res.metadata)
    return sc, cfg, res, sig, metric_window(sig, sc)


def test_axle_course_positions_match_mujoco_kinematics_at_a_pitched_pose():
    import mujoco

    from forksim.bike.config import RideConfig

    model = ride_model(RideConfig(planar=True))
    geo = axle_geometry(model)
    d = mujoco.MjData(model)
    for pitch, travel in ((0.0, 0.0), (0.3, 0.08), (-0.25, 0.11)):
        d.qpos[:] = 0.0
        d.qpos[model.joint("root_x").qposadr[0]] = 20.0
        d.qpos[model.joint("root_pitch").qposadr[0]] = pitch
        d.qpos[model.joint("fork").qposadr[0]] = travel
        mujoco.mj_kinematics(model, d)
        assert geo.course_x(20.0, pitch, travel) == pytest.approx(d.body("front_wheel").xpos[0], abs=1e-9)
        assert geo.course_x(20.0, pitch) == pytest.approx(d.body("rear_wheel").xpos[0], abs=1e-9)


def test_on_a_real_edge_each_event_has_its_window_and_the_up_edge_ranks_the_forks():
    peaks = {}
    for damper in ("auto", "linear"):
        sc, cfg, res, sig, win = _ride("edge-10cm-6ms", damper)
        wins = EM.windows(win)
        assert [w.kind for w in wins] == [E.UP_EDGE, E.REAR_HIT, E.DOWN_STEP, E.REAR_DOWN_STEP]
        # the up-edge opens as the front axle is one tyre radius short of the edge, before the tyre touches
        up = wins[0]
        i0 = np.searchsorted(win.t_s, up.t_open_s)
        assert win.course_x_m[i0] == pytest.approx(25.0 - sig.wheel_radius_m, abs=0.01)
        assert win.front_fn_n[i0] < 1.5 * np.median(win.front_fn_n)
        # the fork's hit lies inside the window: the force peaks after the opening, not at its ends
        m = up.mask(win.t_s)
        k = int(np.argmax(win.fork_force_n[m]))
        assert 0 < k < np.count_nonzero(m) - 1
        values, _ = ride_metrics(Window(win, pedalling=False))
        peaks[damper] = values
        # one reading of each quantity's peak: no event window's exceeds the whole ride's (the
        # up-edge's hit is the ride's)
        for kind in ("up_edge", "rear_hit", "down_step"):
            assert values[f"{kind}_fork_force_n"] <= values["peak_fork_force_n"], (damper, kind)
            assert values[f"{kind}_travel_pct"] <= values["travel_used_pct"], (damper, kind)
        assert values["up_edge_fork_force_n"] == values["peak_fork_force_n"]
    # measured, on the up-edge alone: the auto fork passes less of the hit to the bar
    assert peaks["auto"]["up_edge_bar_accel_m_s2"] < 0.85 * peaks["linear"]["up_edge_bar_accel_m_s2"]
    assert peaks["auto"]["up_edge_fork_force_n"] < peaks["linear"]["up_edge_fork_force_n"]


def test_a_drop_has_one_landing_window_opened_by_tyre_contact():
    sc, cfg, res, sig, win = _ride("drop-0.6m", "linear")
    (w,) = EM.windows(win)
    assert w.kind == E.LANDING
    i = int(np.searchsorted(win.t_s, w.t_open_s))
    both_off = (win.front_fn_n[i - 5:i] <= 0) & (win.extra[REAR_FN][i - 5:i] <= 0)
    assert both_off.all() and (win.front_fn_n[i] > 0 or win.extra[REAR_FN][i] > 0)
    values, _ = ride_metrics(Window(win, pedalling=False))
    assert values["landing_bar_accel_m_s2"] > 50.0 and values["landing_travel_pct"] > 40.0


def test_the_trajectory_acceleration_and_the_accelerometer_are_the_same_quantity_on_a_smooth_ride():
    # two routes to the grip's vertical acceleration: the second difference of the site's height
    # (what the metrics read) and MuJoCo's accelerometer turned to world vertical. Without seal
    # friction: a fork held by its seals is the locked case (large implicit joint damping, which
    # the accelerometer does not see; the next test), and on class A rolling the linear fork's
    # seals hold it most of the time (16 % RMS apart with the default 25 N)
    sc, cfg, res, sig, win = _ride("edge-5cm-3ms", "linear", fork_friction_n=0.0)
    quiet = win.t_s < win.t_s[0] + 2.0                       # before the edge: class A rolling
    kin, sensor = cfc(win.hands_az_m_s2, win.fs_hz), cfc(win.extra[HANDS_SENSOR], win.fs_hz)
    assert np.mean(win.hands_az_m_s2) == pytest.approx(G_M_S2, abs=0.02)
    diff = np.sqrt(np.mean((kin[quiet] - sensor[quiet]) ** 2))
    assert diff < 0.1 * np.sqrt(np.mean((sensor[quiet] - G_M_S2) ** 2))


@pytest.mark.slow
def test_the_trajectory_acceleration_converges_with_the_step_where_the_accelerometer_does_not():
    # a locked fork on a 10 cm edge: the rigid fork's lock is a large joint damping (its stiffness
    # times the step) integrated implicitly, which MuJoCo's accelerometer (the continuous-time
    # acceleration of the step's start) does not see. At 3.0 bar the front tyre stays off its rim,
    # so the peak is the fork's alone. (The lockout's oil column, now linearised about its predicted
    # step, no longer shows it: 114.4 against 116.9 m/s^2 through the accelerometer.)
    out = {}
    for dt in (1e-3, 2.5e-4):
        sc, cfg, res, sig, win = _ride("edge-10cm-6ms", "rigid", dt, tyre_pressure_bar=3.0)
        up = EM.windows(win)[0]
        m = up.mask(win.t_s)
        kin = np.max(np.abs(cfc(win.hands_az_m_s2, win.fs_hz) - G_M_S2)[m])
        sensor = np.max(np.abs(cfc(win.extra[HANDS_SENSOR], win.fs_hz) - G_M_S2)[m])
        out[dt] = (kin, sensor)
    # by the convergence rule (forksim.compare.convergence.REL_TOL): the trajectory's peak passes
    # (295.9 against 288.9 m/s^2), the accelerometer's fails (365.5 against 304.0: 20 % apart)
    assert out[1e-3][0] == pytest.approx(out[2.5e-4][0], rel=REL_TOL)
    assert abs(out[1e-3][1] / out[2.5e-4][1] - 1) > 2 * REL_TOL


def test_ride_records_carry_the_event_windows_in_their_time_histories():
    from forksim.compare.scenarios import scenario
    from forksim.compare.suite import ride_scenario

    rec = ride_scenario(scenario("edge-5cm-6ms"), "linear", 0)
    assert rec.error is None, rec.error
    (trace,) = rec.events
    kinds = [k for k, _, _ in trace["windows"]]
    assert kinds[:3] == [E.UP_EDGE, E.REAR_HIT, E.DOWN_STEP]
    assert all(a < b for _, a, b in trace["windows"])
    # the trace's zero is the front axle at the edge: the up-edge opened R short of it, at 6 m/s
    assert trace["windows"][0][1] == pytest.approx(-0.37 / 6.0, abs=0.01)


def test_a_drop_without_a_flight_opens_its_landing_where_the_front_axle_passes_the_lip():
    w = EM.windows(_signals([Drop(at_m=25.0, height_m=0.5)]))   # both tyres loaded throughout
    assert [x.kind for x in w] == [E.LANDING]
    assert w[0].t_open_s == pytest.approx((25.0 - 10.0) / V, abs=1e-9)


def test_a_whole_ride_peak_an_edge_s_window_reports_is_judged_once():
    # the whole-ride "peak axial fork force" and "up-edge: peak fork force" were the same number on an
    # edge course, both judged: one hit counted twice in "wins 13 losses 1 ties 2"
    from forksim.compare.suite import RunRecord, aggregate
    from forksim.compare.verdicts import verdicts

    edge = SquareEdge(at_m=25.0, height_m=0.1, length_m=3.0)
    t_up = (25.0 - R - 10.0) / V
    runs = []
    for damper, force in (("auto", 900.0), ("linear", 1500.0)):
        for scen, features in (("edge", [edge]), ("climb", [])):
            sig = _signals(features)
            sig.fork_force_n[int(round((t_up + 0.05) / DT))] = force        # the hit, in the up-edge window
            m, _ = ride_metrics(Window(sig, pedalling=False))
            runs.append(RunRecord(scen, damper, 0, m))
    edge_m = runs[0].metrics
    assert edge_m["peak_fork_force_n"] == edge_m["up_edge_fork_force_n"] == 900.0   # the same number
    assert EM.owned_by_events("peak_fork_force_n", edge_m)
    assert not EM.owned_by_events("peak_fork_force_n", runs[1].metrics)
    judged = {(r["scenario"], r["metric"]) for r in verdicts(runs, ["edge", "climb"], ["linear", "auto"])}
    assert ("edge", "up_edge_fork_force_n") in judged and ("edge", "peak_fork_force_n") not in judged
    assert ("climb", "peak_fork_force_n") in judged                     # no events: the whole ride is judged
    assert aggregate(runs)["edge"]["auto"]["peak_fork_force_n"].mean == 900.0   # still in the tables
