"""`forksim compare` flags: listing, and bad input refused in one line."""

from forksim.cli import main as cli


def test_list_prints_every_scenario(capsys):
    assert cli.main(["compare", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("climb-seated", "sprint-standing", "rock-garden", "edge-10cm-6ms", "drop-1.0m"):
        assert name in out


def test_bad_flags_give_one_line_and_exit_2(capsys):
    assert cli.main(["compare", "--scenario", "moon-landing"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scenario: unknown scenario 'moon-landing'" in err[0]
    assert cli.main(["compare", "--workers", "0"]) == 2
    assert "--workers: must be in [1, " in capsys.readouterr().err
    assert cli.main(["compare", "--seeds", "0"]) == 2
    assert "--seeds: must be in [1, 100], got 0" in capsys.readouterr().err


def test_compare_is_a_verb():
    assert "compare" in cli.verbs()


def test_a_small_real_comparison_end_to_end(tmp_path, capsys):
    import json

    out = tmp_path / "rep"
    rc = cli.main(["compare", "--scenario", "edge-5cm-6ms", "--damper", "linear", "--damper", "auto",
                   "--seeds", "2", "--workers", "2", "--out", str(out), "--json", "--no-progress"])
    assert rc == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert "compare:" not in captured.err and "dyno" not in captured.err     # --no-progress: no bars
    assert [r["error"] for r in data["runs"]] == [None] * 4
    assert data["stats"]["edge-5cm-6ms"]["auto"]["peak_fork_force_n"]["n"] == 2
    assert {(v["subject"], v["opponent"]) for v in data["verdicts"]} == {("auto", "linear")}
    assert [c["name"] for c in data["dyno"]] == ["linear", "auto"]
    for name in ("report.html", "report.md", "results.json"):
        assert (out / name).stat().st_size > 1000


def test_an_unknown_damper_is_refused_before_any_ride(capsys):
    rc = cli.main(["compare", "--scenario", "edge-5cm-6ms", "--damper", "no.such.module:Damper",
                   "--no-dyno", "--workers", "1", "--out", "/nonexistent-not-written"])
    assert rc == 2                  # the flag's value names no module: usage
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--damper: damper 'no.such.module:Damper': no module 'no.such.module' to import" in err


def test_a_scenario_file_is_read_and_a_bad_one_is_a_run_time_error(tmp_path, capsys):
    from forksim.compare.scenarios import scenario

    good = tmp_path / "mine.toml"
    good.write_text(scenario("edge-5cm-6ms").to_toml().replace('name = "edge-5cm-6ms"', 'name = "mine"'))
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("speed_m_s = 6.0", "speed_m_s = -6.0"))
    assert cli.main(["compare", "--scenario", str(bad), "--damper", "linear", "--no-dyno", "--workers", "1",
                     "--out", str(tmp_path / "never")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{bad}: rider.speed_m_s: must be > 0, got -6" in err[0]
    assert not (tmp_path / "never" / "report.html").exists()


def test_convergence_rides_the_impacts_and_the_report_links_its_table(tmp_path, capsys):
    import json

    out = tmp_path / "rep"
    rc = cli.main(["compare", "--quick", "--scenario", "edge-5cm-3ms", "--scenario", "climb-seated",
                   "--damper", "linear", "--damper", "auto", "--no-dyno", "--workers", "2", "--out", str(out),
                   "--convergence", "--json", "--no-progress"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    table = json.loads((out / "convergence.json").read_text())
    # the edge (not the climb) at the three steps, each damper: one row per metric per pair
    assert table["meta"]["rides"] == 6 and {c["scenario"] for c in table["checks"]} == {"edge-5cm-3ms"}
    assert {c["damper"] for c in table["checks"]} == {"linear", "auto"}
    assert data["convergence"]["checked"] == table["summary"]["checked"] == len(table["checks"]) > 0
    assert all(any(v is not None for v in c["values"]) for c in table["checks"])   # the rows it counts
    assert "[The table](convergence.md)" in (out / "report.md").read_text()
    assert "step_sensitive" in json.loads((out / "results.json").read_text())["verdicts"][0]


def test_convergence_needs_an_impact_scenario(tmp_path, capsys):
    rc = cli.main(["compare", "--scenario", "climb-seated", "--convergence", "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--convergence: none of the chosen scenarios' courses has a feature" in err[0]
    assert not (tmp_path / "x").exists()
