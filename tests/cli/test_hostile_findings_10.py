"""A hostile tester's findings on the command line: compare and sweep say a failed ride, audit or
case in their exit status (after writing everything), ride takes the rider's mass and shows the
course as it was named, paper's --integrator says what it chooses."""

from __future__ import annotations

import json

import numpy as np
import pytest

import forksim
from forksim.bike.config import RideConfig
from forksim.cli.main import main as cli
from forksim.compare import force_audit

COMPARE = ["compare", "--quick", "--scenario", "edge-5cm-6ms", "--no-dyno", "--workers", "1", "--no-progress"]


class FailsAtOneSecond:
    """A user's linear damper (c = 1500 N s/m) that raises one second into a ride."""

    state_names = ("force_n",)

    def __init__(self):
        self.reset(0.0)

    def reset(self, travel_m):
        self._t, self._f = 0.0, 0.0

    def advance(self, dt_s, travel_m, rate_m_s):
        self._t += dt_s
        if self._t > 1.0:
            raise RuntimeError("valve stuck")
        self._f = 1500.0 * rate_m_s

    def force_n(self):
        return self._f

    def rate_sensitivity_n_s_m(self):
        return 1500.0

    def state(self):
        return np.array([self._f])


def _err_lines(capsys) -> tuple[str, list[str]]:
    cap = capsys.readouterr()
    return cap.out, [line for line in cap.err.splitlines() if line.strip()]


@pytest.mark.slow
def test_compare_with_a_failed_ride_writes_its_report_then_exits_1(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = cli([*COMPARE, "--damper", "linear", "--damper", f"{__name__}:FailsAtOneSecond", "--out", str(out)])
    stdout, err = _err_lines(capsys)
    assert code == 1, err
    assert err == ["forksim compare: 1 ride(s) failed; see the report"]
    assert "2 rides (1 failed)" in stdout
    results = json.loads((out / "results.json").read_text())        # the whole report is there
    assert [r["error"] is not None for r in results["runs"]] == [False, True]
    assert (out / "report.html").stat().st_size > 0 and (out / "report.md").exists()


@pytest.mark.slow
def test_compare_with_a_failed_audit_writes_its_report_then_exits_1(tmp_path, capsys, monkeypatch):
    # the force balance held to a tolerance no number meets (below zero): every such audit fails,
    # computed as ever; the ride itself is sound
    monkeypatch.setattr(force_audit, "FORCE_BALANCE_TOLERANCE", -1.0)
    out = tmp_path / "cmp"
    code = cli([*COMPARE, "--damper", "linear", "--out", str(out)])
    _, err = _err_lines(capsys)
    results = json.loads((out / "results.json").read_text())
    failed = results["meta"]["failed_audits"]
    assert code == 1 and failed >= 1
    assert err == [f"forksim compare: {failed} metric audit(s) failed; see the report"]
    assert all(r["error"] is None for r in results["runs"])


@pytest.mark.slow
def test_sweep_with_a_failed_case_writes_its_tables_then_exits_1(tmp_path, capsys):
    # 40 % sag for a 50 kg rider cannot be set up (tests/sweep/test_sweep_results.py): one case fails
    spec = tmp_path / "f.toml"
    spec.write_text('[sweep]\nname = "f"\n'
                    '[base]\n"spring.sag_fraction" = 0.40\n"ride.duration_s" = 1.5\n"ride.settle_s" = 0.5\n'
                    '[parameters]\n"rider.mass_kg" = { values = [50.0, 90.0] }\n')
    out = tmp_path / "out"
    code = cli(["sweep", str(spec), "--out", str(out), "--no-progress"])
    stdout, err = _err_lines(capsys)
    assert code == 1, err
    assert err == [f"forksim sweep: 1 case failed; see {out}/cases.csv (its error column)"]
    assert "2 cases, 2 computed, 0 from cache, 1 failed" in stdout
    assert (out / "cases.csv").exists() and (out / "designs.csv").exists() and (out / "summary.json").exists()
    assert cli(["sweep", str(spec), "--out", str(out), "--no-progress", "--json"]) == 1    # cached: the same
    assert json.loads(capsys.readouterr().out)["failed_cases"] == 1


def test_ride_takes_the_riders_mass_within_the_configs_bounds(tmp_path, oracle):
    rule_lo, rule_hi = 40, 130       # RideConfig.rider_mass_kg's bounds (the flag's own check says them)
    oracle(["ride", "--rider-mass-kg", "20", "--no-log"], 2,
           f"--rider-mass-kg: must be in [{rule_lo}, {rule_hi}], got 20")
    oracle(["ride", "--rider-mass-kg", "131", "--no-log"], 2, "--rider-mass-kg: must be in")
    assert forksim.schema.rule_of(RideConfig, "rider_mass_kg").bounds_text() == f"in [{rule_lo}, {rule_hi}]"


def test_the_riders_mass_reaches_the_ride_and_its_log(tmp_path, capsys):
    log = tmp_path / "heavy.mcap"
    assert cli(["ride", "--terrain", "flat", "--duration-s", "0.3", "--rider-mass-kg", "95", "--no-progress",
                "--out", str(log)]) == 0
    config = RideConfig.from_dict({k: json.loads(v) for k, v in forksim.log.read(log).metadata["ride_config"].items()})
    assert config.rider_mass_kg == 95.0


def test_an_impossible_setup_names_the_rider_mass_flag(oracle):
    oracle(["ride", "--travel-mm", "160", "--sag", "0.45", "--fork", "auto", "--terrain", "flat", "--duration-s", "1",
            "--rider-mass-kg", "60", "--no-progress"], 2, "a 60 kg rider (--rider-mass-kg)")


def test_ride_shows_a_shipped_terrain_file_as_it_was_named(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)          # no terrains/ here: the relative path names the shipped file
    assert cli(["ride", "--terrain", "terrains/square-edges.toml", "--duration-s", "0.2", "--no-log",
                "--no-progress"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("ride: terrains/square-edges.toml, fork auto,"), first
    assert "site-packages" not in first and str(forksim.resources.folder("terrains")) not in first


def test_paper_help_says_what_each_integrator_is(capsys):
    assert cli(["paper", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    start = text.index("--integrator {fast,reference} fast:")
    assert "Radau" in text[start:start + 300] and "compiled" in text[start:start + 300]
