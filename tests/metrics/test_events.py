"""The event rules (forksim.metrics.events): each on a hand-made signal whose events are known, and
the streaming detector against the whole-array one for any block length."""

import numpy as np
import pytest

from forksim.metrics import events as ev

DT = 1e-3


def _ride(n=4000):
    t = np.arange(n) * DT
    travel = np.full(n, 0.03)
    travel[1000:1030] = 0.119          # bottom-out (within 3 mm of 120)
    travel[1030:1040] = 0.110          # chatter: not re-armed (within 15 mm)
    travel[1040:1050] = 0.1195         # same hit
    travel[2000:2010] = 0.0005         # top-out
    travel[3000:3010] = 0.119          # second bottom-out, after re-arming
    front = np.full(n, 400.0)
    rear = np.full(n, 500.0)
    front[1500:1700] = 0.0
    rear[1510:1690] = 0.0              # both off for 180 ms: one airtime from t = 1.51 s
    rear[2500:2510] = 0.0
    front[2500:2510] = 0.0             # 10 ms: a skip, not a flight
    locked = np.zeros(n)
    locked[100:900] = 1.0
    qr = np.zeros(n)
    qr[1000:1020] = 1.0
    tel = {"/fork": {"t_s": t, "travel_m": travel},
           "/damper": {"t_s": t, "locked_out": locked, "qr_open": qr},
           "/tire": {"t_s": t, "front_normal_n": front, "rear_normal_n": rear}}
    return tel


def test_rules_on_a_known_signal():
    tel = _ride()
    got = [(round(e.t_s, 3), e.kind) for e in ev.detect(tel, 0.12)]
    assert got == [(0.1, "lockout"), (0.9, "lockout"), (1.0, "bottom-out"), (1.0, "qr"), (1.02, "qr"),
                   (1.51, "airtime"), (2.0, "top-out"), (3.0, "bottom-out")]
    assert ev.bottom_outs(tel["/fork"]["travel_m"], 0.12) == 2
    assert ev.airtime_s(tel["/tire"]["t_s"], tel["/tire"]["front_normal_n"],
                        tel["/tire"]["rear_normal_n"]) == pytest.approx(0.18)


@pytest.mark.parametrize("block", [1, 7, 37, 180, 1000, 4000])
def test_streamed_events_equal_whole_ride_events(block):
    tel = _ride()
    whole = ev.detect(tel, 0.12)
    det = ev.EventDetector(0.12)
    streamed = []
    n = tel["/fork"]["t_s"].size
    for a in range(0, n, block):
        cut = {k: {f: v[a:a + block] for f, v in ch.items()} for k, ch in tel.items()}
        out = det.feed(cut["/fork"], cut["/damper"], cut["/tire"])
        assert all(e.t_s <= cut["/fork"]["t_s"][-1] for e in out)
        streamed += out
    streamed += det.finish()
    assert streamed == whole
    assert [e.t_s for e in streamed] == sorted(e.t_s for e in streamed)


def test_flight_open_at_the_end_is_reported_by_finish():
    tel = _ride(1600)   # ends mid-flight
    events = ev.detect(tel, 0.12)
    assert events[-1].kind == "airtime" and "0.090 s" in events[-1].message


# ---- locked out: the fork did not move ---------------------------------------------------------

W, BAND = ev.LOCKED_MIN_S, ev.LOCKED_BAND_M


def test_a_still_fork_is_locked_from_the_window_on_and_a_creep_by_its_mean_rate():
    t = np.arange(0.0, 2.0, DT)
    still = ev.locked_out(t, np.full_like(t, 0.03))
    k = int(round(W / DT))
    assert not still[:k].any() and still[k:].all()
    # a creep at constant rate v spans v W over the window: locked below LOCKED_RATE_M_S, not above
    assert ev.locked_out(t, 0.03 + 0.95 * ev.LOCKED_RATE_M_S * t)[k:].all()
    assert not ev.locked_out(t, 0.03 - 1.05 * ev.LOCKED_RATE_M_S * t).any()


def test_a_sinusoid_is_locked_by_its_amplitude_against_the_band_not_by_its_rate():
    t = np.arange(0.0, 2.0, DT / 4)
    f = 30.0                     # >= 3 periods per window: the range over any window is 2 A
    small = 0.03 + 0.45 * BAND * np.sin(2 * np.pi * f * t)     # range 0.9 BAND, peak rate >> 10 mm/s
    assert ev.locked_out(t, small)[t >= W].all()
    large = 0.03 + 0.55 * BAND * np.sin(2 * np.pi * f * t)     # range 1.1 BAND
    assert not ev.locked_out(t, large).any()


def test_a_pedal_bob_is_locked_at_its_reversals_only_below_the_stated_peak_rate():
    # the range over a window centred on a reversal is A (1 - cos(pi f W)): the bob counts as
    # locked there only if its peak rate V = 2 pi f A is under V_crit (events' LOCKED_MIN_S note)
    f = 2 * 85 / 60                       # two strokes per crank revolution at 85 rpm
    v_crit = 2 * np.pi * f * BAND / (1 - np.cos(np.pi * f * W))
    t = np.arange(0.0, 5.0, DT / 4)
    for v_peak, locked in ((1.02 * v_crit, False), (0.97 * v_crit, True), (0.080, False)):
        bob = 0.03 + v_peak / (2 * np.pi * f) * np.sin(2 * np.pi * f * t)
        assert ev.locked_out(t, bob).any() == locked, v_peak


def _stick_slip(dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A fork held by its seals for 380 ms, then slipping 4 mm in 20 ms, period after period, with a
    seal chatter of 20 um at 200 Hz while held (its rate peaks at 25 mm/s, over LOCKED_RATE_M_S)."""
    t = np.arange(0.0, 4.0, dt_s)
    phase = np.mod(t, 0.4)
    slip = np.clip((phase - 0.38) / 0.02, 0.0, 1.0)
    x = 0.02 + 0.004 * (np.floor(t / 0.4) + slip) + 2e-5 * np.sin(2 * np.pi * 200 * t) * (phase < 0.38)
    return t, x


def test_a_stick_slip_signal_gives_one_locked_fraction_at_every_sample_rate():
    # unlocked from BAND into a slip (less the chatter's 0.04 mm, at 200 mm/s) until the window has
    # left all but that last part of it: 20 ms + W - 2 (BAND - 0.04 mm) / 0.2 m/s of each 400 ms;
    # the samples round each end by up to a step (0.25 % of a period at 1 ms)
    ramp_s = (BAND - 4e-5) / 0.2
    expected = 1.0 - (0.02 + W - 2 * ramp_s) / 0.4
    fractions = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        t, x = _stick_slip(dt)
        assert np.max(np.abs(np.gradient(x, t))[np.mod(t, 0.4) < 0.37]) > ev.LOCKED_RATE_M_S
        m = ev.locked_out(t, x)
        fractions.append(np.mean(m[(t >= 0.4) & (t < 3.6 - 1e-9)]))   # eight whole periods
    assert fractions == pytest.approx([expected] * 3, abs=0.004)
    assert max(fractions) - min(fractions) < 0.003


def test_locked_time_is_continuous_in_the_length_of_a_still_span():
    # a span a little longer than the window adds a little, not the whole span: no jump with the step.
    # Moving at 0.5 m/s on either side, the window also holds up to BAND / 0.5 m/s of that motion:
    # locked from W - BAND / 0.5 m/s after the span opens to BAND / 0.5 m/s after it closes
    for dt in (1e-3, 2.5e-4):
        t = np.arange(0.0, 1.0, dt)
        for extra_s in (0.005, 0.006):
            span = (t >= 0.2) & (t < 0.2 + W + extra_s)
            rate = np.where(span, 0.0, 0.5)
            x = np.concatenate([[0.0], np.cumsum(rate[:-1]) * dt])
            locked_s = np.count_nonzero(ev.locked_out(t, x)) * dt
            assert locked_s == pytest.approx(extra_s + 2 * BAND / 0.5, abs=dt + 1e-12)


def test_locked_out_takes_any_sample_spacing_and_checks_its_input():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 2000))
    x = np.cumsum(rng.normal(0.0, 1e-4, t.size))
    m = ev.locked_out(t, x)
    for i in range(t.size):          # the rule written out, sample by sample
        w = x[(t >= t[i] - W - 1e-9) & (t <= t[i])]
        assert m[i] == (t[i] - t[0] >= W - 1e-9 and w.max() - w.min() < BAND)
    from forksim.errors import ParameterError
    with pytest.raises(ParameterError, match="travel_m"):
        ev.locked_out(t, x[:-1])


def test_the_summary_reports_the_motion_rule_beside_the_valve_flag():
    from forksim.metrics.summary import summarize

    tel = _ride()
    n = tel["/fork"]["t_s"].size
    tel["/fork"]["travel_m"] = np.where(np.arange(n) < n // 2, 0.03, 0.03 + 0.1 * (np.arange(n) - n // 2) * DT)
    tel["/fork"]["force_n"] = np.zeros(n)
    tel["/bike"] = {"t_s": tel["/fork"]["t_s"], "x_m": np.zeros(n), "y_m": np.zeros(n), "lean_rad": np.zeros(n)}
    s = summarize(tel, {"travel_m": 0.12, "terrain": "flat", "fork": "linear", "seed": 0})
    # still, then moving at 0.1 m/s: locked from the window on until the motion has gone BAND, a
    # share of the samples the rule judges (all but the first window's)
    judged = n - W / DT
    assert s["locked_fraction"] == pytest.approx((n // 2 + (BAND / 0.1 - W) / DT) / judged, abs=2 / n)
    assert s["lock_valve_fraction"] == pytest.approx(800 / n)                 # the valve flag: its own figure


@pytest.mark.parametrize("duration_s", [0.5, 3.0, 60.0])
def test_a_fork_that_never_moved_reads_locked_all_the_time_whatever_the_ride_s_length(duration_s):
    # a rigid fork on a 3 s ride read 95 %: the share divided by every sample, the first window's too,
    # which the rule cannot judge; counted over the samples it judges, a still fork is 100 % locked
    t = np.arange(0.0, duration_s, DT)
    still = np.full_like(t, 0.03)
    assert ev.locked_fraction(t, still) == 1.0
    assert np.count_nonzero(ev.judged(t)) == t.size - round(W / DT)
    assert ev.locked_fraction(t, 0.03 + 0.1 * t) == 0.0            # moving at 100 mm/s throughout


def test_no_share_locked_for_a_record_shorter_than_the_window():
    t = np.arange(0.0, 0.9 * W, DT)
    assert not ev.judged(t).any()
    assert ev.locked_fraction(t, np.full_like(t, 0.03)) is None
    assert ev.locked_fraction(np.zeros(0), np.zeros(0)) is None


def test_the_share_locked_is_the_judged_samples_locked_on_a_measured_record_of_uneven_spacing():
    # an independent count: for each sample with W of record behind it, the travel's range over
    # the samples of [t - W, t], by a plain loop
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 3000))
    x = 0.03 + np.where(np.sin(2 * np.pi * 0.7 * t) > 0, 0.0, 0.02 * np.sin(2 * np.pi * 3 * t))
    locked = judged = 0
    for k in range(t.size):
        if t[k] - t[0] < W - 1e-9:
            continue
        judged += 1
        window = x[(t >= t[k] - W - 1e-9) & (t <= t[k])]
        locked += window.max() - window.min() < BAND
    assert ev.locked_fraction(t, x) == pytest.approx(locked / judged, abs=1e-12)


def test_the_summary_reads_a_still_fork_on_a_3_s_ride_as_locked_all_the_time():
    from forksim.metrics.summary import summarize

    n = 3000
    t = np.arange(n) * DT
    tel = {"/fork": {"t_s": t, "travel_m": np.full(n, 0.03), "force_n": np.full(n, 600.0)},
           "/bike": {"t_s": t, "x_m": 5.0 * t, "y_m": np.zeros(n), "lean_rad": np.zeros(n)}}
    s = summarize(tel, {"travel_m": 0.12, "terrain": "flat", "fork": "rigid", "seed": 0, "dt_s": DT})
    assert s["locked_fraction"] == 1.0          # was 0.95: the first 150 ms counted as moving
    short = {k: {f: v[:100] for f, v in c.items()} for k, c in tel.items()}
    assert summarize(short, {"travel_m": 0.12, "dt_s": DT})["locked_fraction"] is None


def test_the_summary_reads_the_peak_force_as_the_comparison_does():
    # the ride summary took the largest signed sample and the comparison the largest |sample|: a
    # fork pulled harder in rebound (a top-out) than it pushed read differently in the two
    from forksim.metrics.summary import summarize

    n = 3000
    t = np.arange(n) * DT
    force = np.where(t < 1.0, 300.0, -50.0)
    force[2000] = -900.0                        # the top-out's pull
    tel = {"/fork": {"t_s": t, "travel_m": np.full(n, 0.03), "force_n": force},
           "/bike": {"t_s": t, "x_m": 5.0 * t, "y_m": np.zeros(n), "lean_rad": np.zeros(n)}}
    assert summarize(tel, {"travel_m": 0.12, "dt_s": DT})["peak_fork_force_n"] == 900.0


def test_the_summary_reads_a_lockouts_valves_as_the_comparison_does():
    # a tester's finding: `forksim ride --fork lockout` printed "lockout valve n/a, QR valve open
    # n/a" while the comparison reports its blow-off as the QR valve and the lockout as shut the
    # rest of the time (one rule now, forksim.metrics.events.valve_flags)
    from forksim.metrics.summary import summarize

    n = 3000
    t = np.arange(n) * DT
    blowoff = (np.arange(n) % 10 == 0).astype(float)          # open 10 % of the time
    base = {"/fork": {"t_s": t, "travel_m": np.full(n, 0.03), "force_n": np.full(n, 600.0)},
            "/bike": {"t_s": t, "x_m": 5.0 * t, "y_m": np.zeros(n), "lean_rad": np.zeros(n)}}
    lockout = summarize({**base, "/damper": {"t_s": t, "blowoff_open": blowoff}}, {"travel_m": 0.12, "dt_s": DT})
    assert lockout["qr_open_fraction"] == pytest.approx(0.1)
    assert lockout["lock_valve_fraction"] == pytest.approx(0.9)
    circuit = np.where(t < 1.0, 0.0, 1.0)                     # the electronic lockout's circuit: locked after 1 s
    electronic = summarize({**base, "/damper": {"t_s": t, "locked_out": circuit, "blowoff_open": blowoff}},
                           {"travel_m": 0.12, "dt_s": DT})
    assert electronic["lock_valve_fraction"] == pytest.approx(2 / 3)
    assert electronic["qr_open_fraction"] == pytest.approx(0.1)
    linear = summarize({**base, "/damper": {"t_s": t, "force_n": np.zeros(n)}}, {"travel_m": 0.12, "dt_s": DT})
    assert linear["lock_valve_fraction"] is None and linear["qr_open_fraction"] is None


def test_valve_states_are_decided_by_name_not_by_values():
    # a user's 0/1 field by another name is no flag; a flag or an opening is one whatever its values
    rec = {"t_s": np.arange(3.0), "open": np.array([0.0, 1.0, 0.0]), "qr_open": np.array([0.0, 0.0, 0.0]),
           "blowoff_open": np.array([0.0, 0.0, 0.0]), "force_n": np.array([0.0, 1.0, 0.0])}
    assert ev.valve_states(rec) == (["qr_open"], ["blowoff_open"])
    assert ev.EventDetector(0.12).valve_flags == ev.VALVE_FLAG_FIELDS   # the log's copies and events read them


def test_a_bottom_out_event_says_the_rule():
    x = np.array([0.03, 0.115, 0.03])
    out = ev.detect({"/fork": {"travel_m": x, "t_s": np.arange(3.0)}, "/tire": {
        "t_s": np.arange(3.0), "front_normal_n": np.ones(3), "rear_normal_n": np.ones(3)}}, 0.12)
    assert [e.message for e in out] == [ev.bottom_out_message(0.12)]
    assert f"within {ev.BOTTOM_OUT_WITHIN_M * 1e3:.0f} mm of full travel 120 mm" in out[0].message
