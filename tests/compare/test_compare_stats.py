"""Confidence intervals, paired differences and verdicts of the comparison."""

import math

import numpy as np
import pytest

from forksim.compare.stats import paired_difference, t_interval
from forksim.compare.suite import RunRecord, aggregate
from forksim.compare.verdicts import changed_between, judge, verdicts


def test_t_interval_matches_the_textbook_value():
    s = t_interval([1.0, 2.0, 3.0])
    # mean 2, sample std 1, t(0.975, 2 dof) = 4.3027
    assert (s.n, s.mean, s.std) == (3, 2.0, 1.0)
    assert s.hi - s.mean == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    assert s.mean - s.lo == pytest.approx(s.hi - s.mean)


def test_t_interval_covers_the_true_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(2000):
        s = t_interval(rng.normal(5.0, 2.0, 6))
        hits += s.lo <= 5.0 <= s.hi
    assert 0.93 < hits / 2000 < 0.97


def test_single_seed_and_missing_values():
    one = t_interval([4.0])           # one value: its mean, no interval and no spread
    assert (one.n, one.mean) == (1, 4.0) and all(math.isnan(x) for x in (one.lo, one.hi, one.std))
    assert t_interval([None, float("nan")]).n == 0
    assert t_interval([1.0, None, 3.0]).n == 2


def test_paired_difference_sees_a_shift_that_overlapping_intervals_hide():
    # seed-to-seed spread 10x the shift: the two dampers' own intervals overlap, the paired one does not
    rng = np.random.default_rng(3)
    base = rng.normal(1000.0, 50.0, 5)
    a = {k: float(v) for k, v in enumerate(base)}
    b = {k: float(v) + 5.0 + 0.1 * k for k, v in enumerate(base)}
    sa, sb = t_interval(list(a.values())), t_interval(list(b.values()))
    assert sa.lo <= sb.hi and sb.lo <= sa.hi
    d = paired_difference(a, b)
    assert d.n == 5 and d.excludes_zero and d.mean == pytest.approx(-5.2)
    assert d.relative == pytest.approx(-5.2 / np.mean(list(b.values())))
    assert judge(d, "lower") == "win" and judge(d, "higher") == "lose"


def test_paired_difference_uses_only_seeds_both_rode():
    d = paired_difference({0: 1.0, 1: 2.0, 2: None, 3: 4.0}, {0: 1.5, 1: 2.5, 2: 9.0})
    assert d.n == 2 and d.mean == pytest.approx(-0.5)
    assert not paired_difference({0: 1.0}, {1: 1.0}).n


def test_judge_ties_when_the_interval_includes_zero_and_on_one_seed_within_1_percent():
    tie = paired_difference({0: 1.0, 1: 2.0, 2: 3.0}, {0: 1.1, 1: 1.9, 2: 3.05})
    assert not tie.excludes_zero and judge(tie, "lower") == "tie"
    assert judge(paired_difference({0: 1.0}, {0: 1.005}), "lower") == "tie"
    assert judge(paired_difference({0: 1.0}, {0: 2.0}), "lower") == "win"


def test_one_seed_has_no_interval_in_results_json_and_the_point_rule_s_verdict():
    # it had lo = hi = mean, "excludes_zero": false and "verdict": "win" side by side, std 0.0 at n = 1
    import json

    from forksim.compare.report import jsonable

    runs = [RunRecord("edge", "auto", 0, {"peak_fork_force_n": 1000.0}),
            RunRecord("edge", "linear", 0, {"peak_fork_force_n": 2000.0})]
    row = next(r for r in verdicts(runs, ["edge"], ["linear", "auto"]) if r["metric"] == "peak_fork_force_n")
    diff = json.loads(json.dumps(jsonable(row["difference"]), allow_nan=False))
    assert diff["n"] == 1 and diff["mean"] == -1000.0
    assert diff["lo"] is None and diff["hi"] is None and diff["excludes_zero"] is None
    assert row["single_seed"] and row["verdict"] == "win"       # 50 % better: past the 1 % point tie
    stat = json.loads(json.dumps(jsonable(aggregate(runs)["edge"]["auto"]["peak_fork_force_n"].to_dict())))
    assert stat == {"n": 1, "mean": 1000.0, "lo": None, "hi": None, "std": None}


def _runs():
    runs = []
    for seed in range(4):
        runs.append(RunRecord("edge", "auto", seed, {"peak_fork_force_n": 1000.0 + seed, "travel_used_pct": 50.0}))
        runs.append(RunRecord("edge", "auto-onset", seed, {"peak_fork_force_n": 2500.0 + seed}))
        runs.append(RunRecord("edge", "linear", seed, {"peak_fork_force_n": 2000.0 + 2 * seed, "travel_used_pct": 60.0}))
    runs.append(RunRecord("edge", "linear", 9, {"peak_fork_force_n": 1.0}, error="diverged"))
    return runs


def test_aggregate_and_verdict_rows_skip_failed_runs_and_unjudged_metrics():
    runs = _runs()
    stats = aggregate(runs)
    assert stats["edge"]["linear"]["peak_fork_force_n"].n == 4
    assert stats["edge"]["linear"]["peak_fork_force_n"].mean == pytest.approx(2003.0)
    rows = verdicts(runs, ["edge"], ["linear", "auto", "auto-onset"])
    assert [(r["subject"], r["metric"], r["opponent"], r["verdict"]) for r in rows] == [
        ("auto", "peak_fork_force_n", "linear", "win"), ("auto-onset", "peak_fork_force_n", "linear", "lose")]
    win = rows[0]
    assert win["effect"] == pytest.approx(1001.5 / 2003.0) and not win["single_seed"]
    assert changed_between(rows) == [{"scenario": "edge", "metric": "peak_fork_force_n", "opponent": "linear",
                                      "auto": "win", "auto-onset": "lose", "auto_effect": win["effect"],
                                      "auto-onset_effect": rows[1]["effect"]}]


def _win(opponent, effect, single_seed):
    return {"subject": "auto", "scenario": "edge", "metric": "peak_fork_force_n", "opponent": opponent,
            "verdict": "win", "effect": effect, "single_seed": single_seed}


@pytest.mark.parametrize("effects,single_seed,margin", [
    ((0.1196, 0.346), False, "by at least 11.9 %"),     # the table shows +12.0 %: "at least 12" overstated it
    ((0.146, 0.298), False, "by at least 14.6 %"),      # it said 15
    ((0.0469,), False, "by at least 4.6 %"),
    ((0.119, 0.5), False, "by at least 11.9 %"),        # 0.119 * 1000 is 118.999...: not floored to 11.8
    ((0.1196,), True, "by 12.0 %"),                     # one seed: the figure itself, as the table's
    ((0.1196, 0.346), True, "by 12.0 to 34.6 %"),
])
def test_the_paragraph_s_margin_never_exceeds_the_table_s_figure(effects, single_seed, margin):
    from forksim.compare.verdicts import scenario_paragraph

    rows = [_win(opp, e, single_seed) for opp, e in zip(("linear", "two-stage"), effects)]
    text = scenario_paragraph(rows, "edge", "auto")
    assert f"peak axial fork force ({margin})" in text, text


@pytest.mark.parametrize("effect,digits,sep,text", [
    (0.1196, 1, " ", "+12.0 %"), (-0.0912, 0, "", "-9%"), (0.12, 0, "", "+12%"),
    (-0.0004, 1, " ", "0.0 %"), (-0.004, 0, "", "0%"), (float("nan"), 1, " ", "n/a"),
])
def test_one_effect_formatter_signs_once_and_never_minus_zero(effect, digits, sep, text):
    from forksim.compare.verdicts import effect_text

    assert effect_text(effect, digits, sep) == text
