"""The report's files: self-contained HTML, Markdown with its figures, strict JSON."""

import base64
import io
import json
import re

import matplotlib.image as mpimg
import numpy as np
import pytest

from forksim.fork import dyno
from forksim.compare.signals import HIST_TRAVEL_EDGES_M, HIST_VELOCITY_EDGES_M_S
from forksim.compare.suite import RunRecord, SuiteResult
from forksim.compare.report import write_report


class _Viscous:
    state_names = ()

    def __init__(self, c):
        self.c, self.v = c, 0.0

    def reset(self, travel_m):
        self.v = 0.0

    def advance(self, dt_s, travel_m, rate_m_s):
        self.v = rate_m_s

    def force_n(self):
        return self.c * self.v

    def rate_sensitivity_n_s_m(self):
        return self.c

    def state(self):
        return np.zeros(0)


def _suite(counts: bool = False):
    rng = np.random.default_rng(1)
    runs = []
    dampers = ["linear", "auto", "auto-onset", "auto-noqr"]
    for scen in ("climb", "edge"):
        for d_i, d in enumerate(dampers):
            for seed in range(3):
                t = np.linspace(-0.5, 1.5, 400)
                travel = 0.03 + 0.02 * np.exp(-t**2 * 20) * (d_i + 1)
                vel = np.gradient(travel, t)
                force = {"linear": 1000.0, "auto": 2000.0, "auto-onset": 500.0, "auto-noqr": 3000.0}[d]
                metrics = {"peak_fork_force_n": force + rng.normal(0, 20),
                           "bob_mm": 5.0 + d_i + rng.normal(0, 0.1) if scen == "climb" else None,
                           "travel_used_pct": 40.0 + rng.normal(0, 1), "airborne_s": float("nan")}
                if counts:      # a count against none: auto bottoms out once on the edge, linear never
                    metrics["bottom_outs"] = float(d == "auto" and scen == "edge")
                    if d == "linear" and scen == "climb":     # a bob within the mm floor of none
                        metrics["bob_mm"] = 0.02
                runs.append(RunRecord(
                    scen, d, seed, metrics, wall_s=1.0, sim_s=5.0,
                    events=[{"label": "square edge", "t_s": t, "travel_m": travel, "force_n": 800 * vel,
                             "front_fn_n": 400 + 0 * t}],
                    travel_counts=np.histogram(travel, HIST_TRAVEL_EDGES_M)[0],
                    velocity_counts=np.histogram(vel, HIST_VELOCITY_EDGES_M_S)[0]))
    runs.append(RunRecord("edge", "linear", 7, {}, error="simulation diverged at t = 1.0 s: test"))
    curves = [dyno.run_dyno(_Viscous(c), n, velocities_m_s=(0.1, 1.0), sine_velocities_m_s=(0.1, 1.0))
              for n, c in (("linear", 800.0), ("auto", 300.0))]
    scen = [{"name": "climb", "description": "seated climb"}, {"name": "edge", "description": "an edge"}]
    return SuiteResult(scen, dampers, [0, 1, 2], runs, curves, {"workers": 2, "wall_s": 3.0})


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    suite = _suite()
    out = tmp_path_factory.mktemp("report")
    return suite, write_report(suite, out), out


def test_report_files_are_complete_and_self_contained(rendered):
    suite, paths, _ = rendered
    doc = open(paths["html"], encoding="utf-8").read()
    # no external resources: every src/href is inline data, no scripts
    refs = re.findall(r'(?:src|href)="([^"]*)"', doc)
    assert refs and all(r.startswith("data:image/png;base64,") for r in refs)
    assert "<script" not in doc and "http://" not in doc and "https://" not in doc
    # every embedded image decodes as a real PNG with pixels
    for r in refs:
        img = mpimg.imread(io.BytesIO(base64.b64decode(r.split(",", 1)[1])), format="png")
        assert img.shape[0] > 100 and img.shape[1] > 100
    # dyno (1) + per scenario events and histograms (2 x 2) + the Wk check (1)
    assert len(refs) == 6
    assert "FAILED: linear, seed 7" in doc
    # the verdict matrix comes first: one panel per subject and opponent, coloured where the
    # paired interval excludes zero (auto 2000 N loses to linear 1000 N: -100 %, full red)
    assert doc.index("Verdicts at a glance") < doc.index("Scenario by scenario") < doc.index("Dyno curves")
    assert doc.count('<table class="matrix">') == 4   # auto vs linear, auto-noqr; auto-onset vs the same
    assert re.search(r'<td class="lose" style="background:#d62728">-10\d%</td>', doc)
    assert '<td class="win" style="background:' in doc
    # the paragraph: auto (2000 N) loses peak force to linear (1000 N), beats auto-noqr (3000 N)
    # (only linear rode: the paragraph names it, not "every passive fork")
    assert ("edge: auto beats linear on no metric, and loses to it on peak axial fork force (to "
            "linear). Its QR valves (against auto-noqr) help on peak axial fork force") in doc
    # auto-onset (500 N) beats linear where auto loses: the readings' verdicts differ
    i = doc.index("The two readings of the paper")
    assert "peak axial fork force" in doc[i:i + 3000] and ">lose<" in doc[i:i + 3000] and ">win<" in doc[i:i + 3000]


def test_markdown_references_existing_figures(rendered):
    _, paths, tmp_path = rendered
    md = open(paths["markdown"], encoding="utf-8").read()
    figs = re.findall(r"!\[[^\]]*\]\((figures/[^)]+)\)", md)
    assert len(figs) == 6
    for f in figs:
        assert (tmp_path / f).stat().st_size > 0
    assert "| metric | unit | linear | auto | auto-onset | auto-noqr |" in md
    assert "**auto vs linear** (+ better, - worse; blank: tie)" in md


def test_a_matrix_cell_reads_the_same_in_markdown_and_html(rendered):
    # the Markdown cells read "++12%" and "--9%" where the HTML showed "+12%" and "-9%"
    _, paths, _ = rendered
    doc = open(paths["html"], encoding="utf-8").read()
    md = open(paths["markdown"], encoding="utf-8").read()
    shown = re.findall(r'<td class="(?:win|lose)[^"]*" style="[^"]*">([^<]+)</td>', doc)
    assert shown and all(re.fullmatch(r"[+-]\d+%", t) for t in shown), shown
    cells = [c.strip() for line in md.splitlines() if line.startswith("| ") for c in line.split("|")]
    assert all(t in cells for t in shown)
    assert not re.search(r"(\+\+|--)\d|[+-]0\.0 %", md), "a doubled sign or a signed zero"


def test_a_count_against_none_is_signed_as_the_legend_says(tmp_path):
    # auto's one bottom-out against linear's none has no relative effect: the cell shows the count's
    # difference, signed "+ better, - worse" as the legend above it says (it read "+1 (lose)")
    paths = write_report(_suite(counts=True), tmp_path)
    md = open(paths["markdown"], encoding="utf-8").read()
    panel = md[md.index("**auto vs linear**"):md.index("**auto vs auto-noqr**")]
    assert "-1 (lose)" in panel and "+1 (lose)" not in panel
    # and against a value within the unit's floor of zero (linear's 0.02 mm of bob, auto's ~6 mm):
    # the difference in mm, not a percentage of next to nothing (-29900 %)
    row = next(line for line in panel.splitlines() if line.startswith("| climb |"))
    assert re.search(r"\| -5\.\d+ mm \(lose\) \|", row), row


def test_json_is_strict_and_holds_the_statistics(rendered):
    suite, paths, _ = rendered
    text = open(paths["json"], encoding="utf-8").read()
    data = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    s = data["stats"]["edge"]["auto"]["peak_fork_force_n"]
    assert s["n"] == 3 and s["mean"] == suite.stats["edge"]["auto"]["peak_fork_force_n"].mean
    assert data["verdict_counts"]["auto"]["linear"]["lose"] == 3  # peak force twice, bob on the climb
    assert data["verdict_counts"]["auto"]["auto-noqr"]["win"] == 3
    assert data["verdict_counts"]["auto-onset"]["linear"]["win"] == 2  # peak force on both scenarios
    assert data["dyno"][0]["points"][1]["compression_force_n"] == pytest.approx(800.0)
    assert data["subjects"] == ["auto", "auto-onset"]
    assert len(data["runs"]) == len(suite.runs)


def test_the_report_reads_the_travel_rule_by_its_one_label(rendered):
    from forksim.metrics.events import STILL_LABEL, STILL_MEANING

    _, paths, _ = rendered
    md = open(paths["markdown"], encoding="utf-8").read()
    assert f"## How the peaks and the time {STILL_LABEL} are read" in md
    assert f"'{STILL_LABEL}' means the fork did not move ({STILL_MEANING})" in md
    assert "Locked out means" not in md and "time locked out" not in md


def test_the_title_says_what_the_report_compares(rendered):
    _, paths, _ = rendered
    md = open(paths["markdown"], encoding="utf-8").read()
    assert md.startswith("# forksim: auto and auto-onset against linear and auto-noqr\n")


def test_a_report_without_a_subject_says_why_it_has_no_verdicts(tmp_path):
    # a user's damper against linear: the verdicts are drawn for the auto family, which did not ride
    full = _suite()
    runs = [r for r in full.runs if r.damper in ("linear", "auto-noqr")]
    suite = SuiteResult(full.scenarios, ["linear", "auto-noqr"], full.seeds, runs, full.dyno, full.meta)
    assert suite.verdicts == []
    paths = write_report(suite, tmp_path)
    md = open(paths["markdown"], encoding="utf-8").read()
    assert md.startswith("# forksim: linear and auto-noqr compared\n")
    glance = md[md.index("## Verdicts at a glance"):]
    glance = glance[:glance.index("\n## ", 5)]
    assert "No verdicts: they are drawn for the subjects, the auto-tuning fork (auto, auto-onset" in glance
    assert "this comparison rode none of them (dampers: linear, auto-noqr)" in glance
    doc = open(paths["html"], encoding="utf-8").read()
    assert "<title>forksim: linear and auto-noqr compared</title>" in doc and "No verdicts:" in doc


def test_a_report_pairing_a_shipped_subject_with_tuned_sets_only_says_so(tmp_path):
    # auto (as shipped) beside linear-tuned: an as-shipped subject is judged against as-shipped dampers
    full = _suite()
    runs = [RunRecord(r.scenario, "linear-tuned" if r.damper == "linear" else r.damper, r.seed, r.metrics,
                      error=r.error) for r in full.runs if r.damper in ("linear", "auto")]
    suite = SuiteResult(full.scenarios, ["auto", "linear-tuned"], full.seeds, runs, full.dyno, full.meta)
    assert suite.verdicts == []
    md = open(write_report(suite, tmp_path)["markdown"], encoding="utf-8").read()
    assert "No verdicts: an as-shipped subject is judged against the as-shipped dampers" in md
    assert "failed rides" not in md[md.index("No verdicts"):md.index("No verdicts") + 400]
