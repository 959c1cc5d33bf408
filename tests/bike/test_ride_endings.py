"""Rides end honestly: at the end of their course, or at the true time of a failure with the
component that failed; a user damper that raises or breaks the protocol gives one clear error
naming it and the time, and the log written so far reads."""

import math

import numpy as np
import pytest

import forksim.log as flog
from forksim.bike.config import RideConfig
from forksim.bike.ride import END_OF_COURSE, FINISHED, run_ride
from forksim.bike.setup import Ride
from forksim.cli.main import main as cli_main
from forksim.errors import DamperError, ParameterError, SimulationDiverged
from forksim.log.writer import partial_path

DT = 1e-3


class LinearUser:
    """A user's linear damper (c = 1500 N s/m) with a fault from `fault_at_s` on (subclasses)."""

    state_names = ("force_n",)
    fault_at_s = 0.5

    def __init__(self):
        self.reset(0.0)

    def reset(self, travel_m):
        self._t = 0.0
        self._f = 0.0

    def advance(self, dt_s, travel_m, rate_m_s):
        self._t += dt_s
        self._f = 1500.0 * rate_m_s

    def faulty(self):
        return self._t >= self.fault_at_s - 1e-9

    def force_n(self):
        return self._f

    def rate_sensitivity_n_s_m(self):
        return 1500.0

    def state(self):
        return np.array([self._f])


class NaNSensitivity(LinearUser):
    fault_at_s = 1.5

    def rate_sensitivity_n_s_m(self):
        return math.nan if self.faulty() else 1500.0


class NegativeSensitivity(LinearUser):
    fault_at_s = 1.0

    def rate_sensitivity_n_s_m(self):
        return -800.0 if self.faulty() else 1500.0


class Raises(LinearUser):
    fault_at_s = 0.7

    def advance(self, dt_s, travel_m, rate_m_s):
        super().advance(dt_s, travel_m, rate_m_s)
        if self.faulty():
            raise ZeroDivisionError("float division by zero")


class GrowingState(LinearUser):
    fault_at_s = 0.3

    def state(self):
        return np.array([self._f, 0.0]) if self.faulty() else np.array([self._f])


def _ride(cls, tmp_path=None, duration_s=3.0):
    cfg = RideConfig(terrain="flat", fork=f"{__name__}:{cls.__name__}", duration_s=duration_s)
    return run_ride(cfg, log_path=None if tmp_path is None else tmp_path / "ride.mcap", progress=False)


def test_a_nan_rate_sensitivity_is_the_dampers_fault_at_its_time(tmp_path):
    with pytest.raises(SimulationDiverged) as info:
        _ride(NaNSensitivity, tmp_path)
    e = info.value
    assert e.time_s == pytest.approx(1.5, abs=DT)       # not t = 0.001 s
    assert e.component == "damper"
    assert "NaNSensitivity" in e.cause and "rate_sensitivity" in e.cause
    # the data comes with the exception as a field, up to the step before
    assert e.telemetry["/fork"]["t_s"][-1] == pytest.approx(1.5 - DT, abs=DT)
    log = flog.read(str(partial_path(tmp_path / "ride.mcap")))   # a diverged ride's log keeps its partial name
    assert log.completion.outcome == "diverged" and log.completion.t_end_s == e.time_s
    assert log.channels["/fork"]["t_s"][-1] <= e.time_s + 1e-9
    assert log.channels["/bike"]["t_s"].size >= 1400


def test_a_negative_rate_sensitivity_is_not_blamed_on_the_air_spring():
    with pytest.raises(SimulationDiverged) as info:
        _ride(NegativeSensitivity)
    e = info.value
    assert e.time_s == pytest.approx(1.0, abs=DT)
    assert e.component == "damper" and "NegativeSensitivity" in e.cause
    assert "air spring" not in e.cause


@pytest.mark.parametrize("cls,words", [(Raises, "advance() raised ZeroDivisionError"),
                                       (GrowingState, "state() returned 2 values")])
def test_a_failing_user_damper_gives_one_error_naming_it_and_the_time(tmp_path, cls, words, capsys):
    with pytest.raises(DamperError) as info:
        _ride(cls, tmp_path)
    e = info.value
    assert e.damper == f"{__name__}:{cls.__name__}"
    assert e.time_s == pytest.approx(cls.fault_at_s, abs=DT)
    assert words in str(e) and "\n" not in str(e)
    assert e.telemetry["/bike"]["t_s"].size > 200
    log = flog.read(str(partial_path(tmp_path / "ride.mcap")))   # what was written reads
    assert log.completion.outcome == "failed" and cls.__name__ in log.completion.cause
    assert 0 < log.channels["/fork"]["t_s"][-1] <= e.time_s
    # and the CLI says so in one line, exit 1
    code = cli_main(["ride", "--terrain", "flat", "--fork", f"{__name__}:{cls.__name__}", "--duration-s", "2",
                     "--no-progress", "--out", str(tmp_path / "cli.mcap")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and cls.__name__ in err[0] and "t = " in err[0]


def test_the_ride_ends_at_the_end_of_its_course(capsys):
    # The README's example: 160 m of course, 60 s at 6 m/s would be 360 m.
    cfg = RideConfig(terrain="drop-to-flat", planar=True, speed_m_s=6.0, seed=2, duration_s=60.0)
    res = run_ride(cfg, progress=False)
    s = res.summary
    ride = Ride(cfg)
    assert s["outcome"] == END_OF_COURSE and "end of the course" in s["end_cause"]
    assert s["ended_at_s"] < 30.0 and s["duration_s"] == pytest.approx(s["ended_at_s"])
    # the front hub is at the course's end when it stops, the whole bike still on the course
    x_bb_end = res.telemetry["/bike"]["x_m"][-1]
    assert x_bb_end + 0.7 == pytest.approx(ride.course_end_x_m, abs=0.1)   # BB-to-front-hub ~0.77 m
    assert s["distance_m"] < ride.terrain.length_m - cfg.start_x_m
    # the CLI prints how it ended
    assert cli_main(["ride", "--terrain", "drop-to-flat", "--planar", "--speed-m-s", "6", "--seed", "2",
                     "--no-log", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "ended           end-of-course at t = 26." in out and "359" not in out


def test_a_ride_that_runs_its_time_says_finished():
    res = run_ride(RideConfig(terrain="flat", duration_s=0.5), progress=False)
    assert (res.summary["outcome"], res.summary["ended_at_s"], res.summary["end_cause"]) == (FINISHED, 0.5, "")


def test_a_start_past_the_course_end_is_refused():
    with pytest.raises(ParameterError, match="past the end of the course"):
        run_ride(RideConfig(terrain="drop-0.3", start_x_m=95.0, duration_s=1.0), progress=False)


@pytest.mark.slow
def test_a_fall_is_a_crash_not_a_divergence(tmp_path, capsys):
    # a tester's finding: a linear fork sent through the rock garden at 15 m/s unpowered falls at
    # ~4.3 s, and the line said "simulation diverged"; the numbers were sound, the rider was down
    out = tmp_path / "fall.mcap"
    code = cli_main(["ride", "--terrain", "rock-garden", "--fork", "linear", "--speed-m-s", "15", "--power-w", "0",
                     "--duration-s", "8", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert len(err) == 1 and err[0].startswith("forksim ride: error: the rider crashed at t = "), err
    assert "bike fallen" in err[0] or "bike flipped" in err[0]
    log = flog.read(partial_path(out))
    assert log.completion.outcome == "diverged"        # log format 2: a crash is a divergence there
    lean = np.degrees(np.abs(log.channels["/bike"]["lean_rad"]))
    pitch = np.degrees(np.abs(log.channels["/bike"]["pitch_rad"]))
    assert max(lean.max(), pitch.max()) > 45.0         # it was falling when the ride stopped
