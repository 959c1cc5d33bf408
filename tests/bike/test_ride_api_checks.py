"""run_ride as a library call: it refuses a log path the CLI refuses before riding, and its
errors carry their data as fields: an unknown preset its source, key and problem, a failed
damper the partial log it kept, a runaway fork the damper that drove it and its last force."""

from __future__ import annotations

import numpy as np
import pytest

import forksim
from forksim.bike.config import RideConfig
from forksim.bike.ride import run_ride
from forksim.errors import DamperError, LogError, OutputError, SimulationDiverged, TerrainError
from forksim.log.writer import partial_path
from test_ride_endings import LinearUser

#: SignFlip's damping coefficient (a trail fork's order, chosen)
C_N_S_M = 900.0


class SignFlip(LinearUser):
    """A user's sign error: F = -c v, a damper that feeds energy in; nothing it returns is
    non-finite, so only the fork running out of its travel stops the ride."""

    def advance(self, dt_s, travel_m, rate_m_s):
        self._t += dt_s
        self._v = rate_m_s
        self._f = -C_N_S_M * rate_m_s


class RaisesAtHalfASecond(LinearUser):
    def advance(self, dt_s, travel_m, rate_m_s):
        super().advance(dt_s, travel_m, rate_m_s)
        if self.faulty():
            raise RuntimeError("valve stuck")


@pytest.mark.parametrize("name", ["noext", "ride.MCAP.txt", ".mcap", "ride.partial.mcap"])
def test_a_log_path_the_cli_refuses_is_refused_before_the_ride_and_nothing_is_made(tmp_path, name):
    path = tmp_path / "logs" / name
    with pytest.raises(OutputError) as caught:
        run_ride(RideConfig(terrain="flat", duration_s=0.1), log_path=path, progress=False)
    assert caught.value.path == str(path) and ".mcap" in caught.value.problem and "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []          # not even the logs/ folder


def test_a_folder_as_the_log_path_is_refused_as_a_folder(tmp_path):
    with pytest.raises(OutputError, match="is a folder; give the log's file path in it"):
        run_ride(RideConfig(terrain="flat", duration_s=0.1), log_path=tmp_path, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_log_is_refused_before_the_ride(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_bytes(b"mine")
    with pytest.raises(LogError) as caught:
        run_ride(RideConfig(terrain="flat", duration_s=0.1), log_path=path, progress=False)
    assert caught.value.path == str(path) and path.read_bytes() == b"mine"


def test_an_unknown_preset_names_the_config_field_and_the_shipped_names():
    with pytest.raises(TerrainError) as caught:
        run_ride(RideConfig(terrain="nope", duration_s=0.1), progress=False)
    e = caught.value
    assert (e.source, e.key) == ("ride", "terrain") and e.problem.startswith("'nope' is not a shipped terrain preset")
    assert str(e) == f"ride: terrain: {e.problem}" and "flat" in e.choices and "square-edges" in e.problem


def test_a_failed_damper_says_where_its_partial_log_went(tmp_path):
    path = tmp_path / "x.mcap"
    with pytest.raises(DamperError) as caught:
        run_ride(RideConfig(terrain="flat", fork=f"{__name__}:RaisesAtHalfASecond", duration_s=1.0),
                 log_path=path, progress=False)
    e = caught.value
    assert e.log_path == str(partial_path(path)) and str(e).endswith(f"; the log so far: {e.log_path}")
    log = forksim.log.read(e.log_path)       # the log it names is there and reads
    assert log.completion.outcome == "failed" and log.channels["/fork"]["t_s"][-1] <= e.time_s
    with pytest.raises(DamperError) as unlogged:         # no log: nothing to name
        run_ride(RideConfig(terrain="flat", fork=f"{__name__}:RaisesAtHalfASecond", duration_s=1.0), progress=False)
    assert unlogged.value.log_path is None and "log so far" not in str(unlogged.value)


def test_a_sign_flipped_damper_is_named_with_its_last_force_when_the_fork_runs_away():
    spec = f"{__name__}:SignFlip"
    with pytest.raises(SimulationDiverged) as caught:
        run_ride(RideConfig(terrain="square-edges", fork=spec, duration_s=2.0), progress=False)
    e = caught.value
    assert e.component == "fork" and e.damper == spec
    fork = e.telemetry["/fork"]
    # its last force is the last one the ride logged, and it is the sign error's: -c v of the
    # logged rate, energy fed into the fork (force and rate of the same sign would dissipate)
    assert e.damper_force_n == fork["damper_force_n"][-1]
    assert e.damper_force_n == pytest.approx(-C_N_S_M * fork["rate_m_s"][-1], rel=1e-9)
    assert np.sum(fork["damper_force_n"] * fork["rate_m_s"]) < 0.0
    assert f"(damper {spec}, whose last force was {e.damper_force_n:.4g} N)" in str(e) and "\n" not in str(e)


def test_a_crash_and_a_damper_divergence_name_no_runaway_damper():
    e = SimulationDiverged(1.0, "force_n() is 1e12 N", component="damper")
    assert e.damper is None and "whose last force" not in str(e)


def test_a_diverged_ride_says_where_its_partial_log_went(tmp_path):
    path = tmp_path / "runaway.mcap"
    with pytest.raises(SimulationDiverged) as caught:
        run_ride(RideConfig(terrain="square-edges", fork=f"{__name__}:SignFlip", duration_s=2.0),
                 log_path=path, progress=False)
    e = caught.value
    assert e.log_path == str(partial_path(path))
    log = forksim.log.read(e.log_path)       # the log it names is there and reads
    assert log.completion.outcome == "diverged" and log.channels["/fork"]["t_s"][-1] <= e.time_s
    with pytest.raises(SimulationDiverged) as unlogged:
        run_ride(RideConfig(terrain="square-edges", fork=f"{__name__}:SignFlip", duration_s=2.0), progress=False)
    assert unlogged.value.log_path is None
