"""A ride that diverges stops with the time and the cause, and leaves a readable log."""

import numpy as np
import pytest

import forksim.log as flog
from forksim.bike.config import RideConfig
from forksim.bike.ride import run_ride
from forksim.errors import SimulationDiverged
from forksim.log.writer import partial_path
from test_ride_endings import LinearUser  # the same user damper, here with a NaN bug


class BrokenDamper(LinearUser):
    """A user's damper with a bug: after 0.5 s its force becomes NaN (plugged in as module:Class)."""

    def advance(self, dt_s, travel_m, rate_m_s):
        self._t += dt_s
        self._f = 1500.0 * rate_m_s if self._t < 0.5 else float("nan")


def test_divergence_raises_with_time_and_cause_and_the_log_reads(tmp_path):
    path = tmp_path / "broken.mcap"
    cfg = RideConfig(terrain="flat", fork="test_ride_diverge:BrokenDamper", duration_s=3.0)
    with pytest.raises(SimulationDiverged) as info:
        run_ride(cfg, log_path=path, progress=False)
    exc = info.value
    assert exc.time_s == pytest.approx(0.5, abs=1e-3)   # the step its force turned NaN
    assert exc.component == "damper" and "BrokenDamper" in exc.cause and "nan" in exc.cause
    log = flog.read(str(partial_path(path)))  # a diverged ride's log keeps its partial name
    assert log.completion.outcome == "diverged" and log.completion.t_end_s == exc.time_s
    assert log.completion.cause == exc.cause
    fork = log.channels["/fork"]
    # What came before is all there, up to the divergence.
    assert fork["t_s"].size >= 499     # every step before the one whose force turned NaN
    assert fork["t_s"][-1] <= exc.time_s + 1e-9
    assert np.all(np.isfinite(fork["travel_m"]))
    assert log.channels["/bike"]["t_s"].size >= 499
    assert any(getattr(e, "kind", None) == "diverged" or "diverged" in str(e) for e in log.events)
    assert log.metadata["ride_config"]["fork"] == '"test_ride_diverge:BrokenDamper"'


def test_a_full_log_round_trips_the_summary(tmp_path):
    from forksim.metrics.summary import summarize

    path = tmp_path / "ride.mcap"
    cfg = RideConfig(terrain="square-edges", fork="auto", duration_s=3.0, start_x_m=66.0)
    res = run_ride(cfg, log_path=path, progress=False)
    log = flog.read(str(path))
    tel = {t: log.channels[t] for t in res.telemetry}
    from forksim.replay.logged import as_logged   # /energy as the log's windows of the ride's rows

    for topic, fields in as_logged(log, res.telemetry).items():
        for f, arr in fields.items():
            np.testing.assert_allclose(tel[topic][f], arr, rtol=0, atol=1e-9, err_msg=f"{topic}/{f}")
    # the summary is the log's, plus how the ride ended (the log's completion marker)
    assert {**summarize(tel, cfg.to_dict()), **log.completion.summary_fields()} == res.summary
    assert res.summary["outcome"] == "finished"
    assert log.metadata["model"]["sha256"] == res.metadata["model"]["sha256"]
    kinds = {getattr(e, "kind", None) for e in log.events}
    assert "qr" in kinds  # the QR valve opened on the 10 cm edge, and the log says so
