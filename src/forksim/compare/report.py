"""The comparison report: one self-contained HTML file, plus Markdown and JSON.

`write_report(suite, out_dir)` writes

- `report.html`: every plot embedded as a base64 PNG, inline CSS, no scripts and no
  external resources, so it opens anywhere (checked in headless Chromium by
  scripts/check_report_browser.py);
- `report.md` with the same tables, its plots as `figures/*.png` beside it;
- `results.json`: the suite's numbers (`SuiteResult.to_dict`).

In this order: the verdict matrix (scenarios by metrics, one panel per subject and
opponent, each cell coloured by the effect size where the paired 95 % interval excludes
zero, blank where it does not); one short paragraph per scenario; which verdicts change
between the two readings of the paper's delay (`auto` against `auto-onset`); then the
details: dyno curves, per scenario the metric table, time histories and histograms,
failed audits, the Wk check and the full verdict list.
"""

from __future__ import annotations

import html
import json
import math
import os
import pathlib
from typing import Any

import numpy as np

from forksim import outputs
from forksim.compare import dampers as D
from forksim.compare import figures as F
from forksim.compare.metrics import all_metrics, metric
from forksim.compare.sensitivity import SensitivityResult
from forksim.compare.stats import Stat
from forksim.compare.suite import SuiteResult
from forksim.compare.convergence import ABS_FLOOR, REL_TOL, TABLE_FILES, failing_metrics
from forksim.metrics.event_windows import EVENT_WINDOW_MAX_S
from forksim.metrics.events import STILL_LABEL, STILL_MEANING
from forksim.metrics.filters import PEAK_ACCEL_CFC
from forksim.compare.verdicts import changed_between, effect_text, scenario_paragraph, verdict_counts

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1200px;
color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}h3{margin-top:1.4em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right;vertical-align:top}
th{background:#f2f2f2}td.l,th.l{text-align:left}
td.win{background:#d8f0d8}td.lose{background:#f6d6d6}td.tie{background:#eee}
table.matrix td{min-width:3.2em;text-align:center}table.matrix th.v{writing-mode:vertical-rl;white-space:nowrap}
td.one{border-style:dashed}
img{max-width:100%;height:auto;border:1px solid #ddd;margin:.4em 0}
.small{color:#666;font-size:.85em}
"""

#: Effect size (relative difference) at which a matrix cell reaches full colour (chosen: 50 %).
FULL_COLOUR_EFFECT = 0.5


def _num(x: float | None, fmt: str) -> str:
    """Format a value; 'auto' gives 3 significant figures without exponents for |x| < 1e6."""
    if x is None or not math.isfinite(x):
        return "n/a"
    if fmt != "auto":
        return format(x, fmt)
    ax = abs(x)
    if ax >= 1e6 or (0 < ax < 1e-3):
        return f"{x:.3g}"
    return f"{x:.0f}" if ax >= 100 else f"{x:.3g}"


def _stat_text(s: Stat, fmt: str) -> str:
    if s.n == 0:
        return "n/a"
    if s.n == 1:
        return f"{_num(s.mean, fmt)} (1 seed)"
    return f"{_num(s.mean, fmt)} [{_num(s.lo, fmt)}, {_num(s.hi, fmt)}]"


def effect_colour(effect: float) -> str:
    """Green (subject better) or red (worse), saturating at FULL_COLOUR_EFFECT, as an HTML colour."""
    t = min(1.0, abs(effect) / FULL_COLOUR_EFFECT) if math.isfinite(effect) else 1.0
    base = (46, 160, 67) if effect > 0 else (214, 39, 40)
    r, g, b = (round(255 + (c - 255) * (0.15 + 0.85 * t)) for c in base)
    return f"#{r:02x}{g:02x}{b:02x}"


def _metric_table(suite: SuiteResult, scen: str) -> tuple[list[str], list[list[str]]]:
    by = suite.stats.get(scen, {})
    dampers = [d for d in suite.dampers if d in by]
    header = ["metric", "unit"] + dampers
    rows = []
    for m in all_metrics():
        if not any(m.key in by[d] and by[d][m.key].n > 0 for d in dampers):
            continue
        rows.append([m.label, m.unit] + [_stat_text(by[d][m.key], m.fmt) if m.key in by[d] else "n/a"
                                         for d in dampers])
    return header, rows


def _html_table(header: list[str], rows: list[list[Any]], cls: str = "") -> str:
    out = [f'<table class="{cls}"><tr>' if cls else "<table><tr>"]
    out += [f'<th class="{"l" if i == 0 else ""}">{html.escape(h)}</th>' for i, h in enumerate(header)]
    out.append("</tr>")
    for row in rows:
        out.append("<tr>")
        for i, cell in enumerate(row):
            text, klass = cell if isinstance(cell, tuple) else (cell, "")
            klass = (klass + (" l" if i == 0 else "")).strip()
            out.append(f'<td class="{klass}">{html.escape(str(text))}</td>')
        out.append("</tr>")
    out.append("</table>")
    return "".join(out)


def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    def txt(c):
        return (c[0] if isinstance(c, tuple) else str(c)).replace("|", "\\|")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(txt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _matrix_metrics(suite: SuiteResult) -> list[str]:
    keys = {v["metric"] for v in suite.verdicts}
    return [m.key for m in all_metrics() if m.key in keys]


#: The mark of a verdict that rests on a metric the convergence table fails (the step moves it).
STEP_MARK = "\u2020"


def step_sensitive(v: dict, moving: set[tuple[str, str, str]]) -> bool:
    """Does verdict v rest on a metric that fails the convergence table (`failing_metrics`) for its
    subject or its opponent on its scenario?"""
    return any((v["scenario"], d, v["metric"]) in moving for d in (v["subject"], v["opponent"]))


def _matrix(suite: SuiteResult, subject: str, opponent: str,
            moving: set[tuple[str, str, str]] = frozenset()) -> tuple[str, str]:
    """One panel of the verdict matrix, as HTML and as Markdown; a win or loss resting on a metric in
    `moving` (the convergence table's failures) carries STEP_MARK."""
    keys = _matrix_metrics(suite)
    cells = {(v["scenario"], v["metric"]): v for v in suite.verdicts
             if v["subject"] == subject and v["opponent"] == opponent}
    scen = [s["name"] for s in suite.scenarios]
    h = [f'<table class="matrix"><tr><th class="l">{html.escape(subject)} vs {html.escape(opponent)}</th>']
    h += [f'<th class="v">{html.escape(metric(k).label)}</th>' for k in keys]
    h.append("</tr>")
    md = ["| scenario | " + " | ".join(metric(k).label for k in keys) + " |", "|" + "---|" * (len(keys) + 1)]
    for sc in scen:
        h.append(f'<tr><td class="l">{html.escape(sc)}</td>')
        row = []
        for k in keys:
            v = cells.get((sc, k))
            if v is None:
                h.append('<td class="na"></td>')
                row.append("")
                continue
            # the relative difference; against a zero (a count of none), or a value within the unit's
            # floor of it (a rigid fork's 0.02 mm of bob: a percentage of that means nothing), the
            # difference itself, signed as the legend says (+ better): a count's rise reads -1
            better_sign = -1.0 if metric(k).better == "lower" else 1.0
            relative = (math.isfinite(v["effect"])
                        and abs(v["difference"]["opponent_mean"]) > ABS_FLOOR.get(metric(k).unit, 0.0))
            text = (effect_text(v["effect"], digits=0, sep="") if relative
                    else f"{better_sign * v['difference']['mean']:+.3g} {metric(k).unit}".strip())
            one = " one" if v["single_seed"] else ""
            if v["verdict"] in ("win", "lose") and step_sensitive(v, moving):
                text += f" {STEP_MARK}"
            if v["verdict"] in ("win", "lose"):
                h.append(f'<td class="{v["verdict"]}{one}" style="background:{effect_colour(v["effect"])}">'
                         f'{html.escape(text)}</td>')
                # the HTML cell's text; a raw difference (against none) names the verdict as well, as
                # the colour does: its number is a count or a unit, not the percentage the rest show
                row.append(text if relative else f"{text} ({v['verdict']})")
            else:
                h.append(f'<td class="tie{one}" style="background:#fff"></td>')
                row.append("")
        h.append("</tr>")
        md.append(f"| {sc} | " + " | ".join(row) + " |")
    h.append("</table>")
    return "".join(h), "\n".join(md)


def _dyno_rows(suite: SuiteResult) -> tuple[list[str], list[list[str]]]:
    vel = [p.velocity_m_s for p in suite.dyno[0].points]
    rows = []
    for i, v in enumerate(vel):
        row = [f"{v:g}"]
        for c in suite.dyno:
            row.append(f"{c.points[i].compression_force_n:.0f} / {c.points[i].rebound_force_n:.0f}"
                       if i < len(c.points) else "n/a")
        rows.append(row)
    return ["velocity, m/s"] + [c.name for c in suite.dyno], rows


#: An oil pressure below this marks a dyno reading as taken with a cavitated chamber (chosen:
#: 10 kPa, above the auto sets' floor, vapour 2 kPa plus the 5 kPa knee, and two orders of
#: magnitude below their 8-9 bar working pressure).
CAVITATED_BELOW_PA = 1.0e4


def _cavitated_sines(suite: SuiteResult) -> list[str]:
    """Sine points read while an oil chamber sat at vapour pressure."""
    out = []
    for c in suite.dyno:
        for p in c.sine_points:
            if math.isfinite(p.min_oil_pressure_pa) and p.min_oil_pressure_pa < CAVITATED_BELOW_PA:
                out.append(f"{c.name} at {p.peak_velocity_m_s:g} m/s (compression {p.compression_force_n:.0f} N, "
                           f"rebound {p.rebound_force_n:.0f} N, oil down to {p.min_oil_pressure_pa / 1e3:.1f} kPa)")
    return out


def _sensitivity_rows(table) -> tuple[list[str], list[list[str]]]:
    """The sensitivity table: per input and value, the verdicts that change (forksim.compare.sensitivity)."""
    rows = []
    for r in table.rows:
        changes = [f"{c['subject']} vs {c['opponent']}, {c['scenario']}, {metric(c['metric']).label}: "
                   f"{c['base']} -> {c['varied']}" for c in r["changed"]]
        shown = "; ".join(changes[:SENSITIVITY_LISTED]) + (f"; and {len(changes) - SENSITIVITY_LISTED} more"
                                                            if len(changes) > SENSITIVITY_LISTED else "")
        rows.append([r["input"], f"{r['value']:g}", f"{len(r['changed'])} of {r['verdicts']}"
                     + (f" ({r['failed_rides']} rides failed)" if r["failed_rides"] else ""), shown or "none"])
    return ["input", "value", "verdicts changed", "which (base -> varied)"], rows


#: Changed verdicts listed per row of the sensitivity table (chosen: a table row stays readable).
SENSITIVITY_LISTED = 8


#: What write_report writes into its folder (the figures as one folder of them: their names follow
#: the scenarios), for the folder's check before the rides (forksim.outputs.output_dir).
REPORT_FILES = ("report.html", "report.md", "results.json", "figures")


def write_report(suite: SuiteResult, out_dir: str | pathlib.Path, *, sensitivity=None,
                 convergence: dict | None = None) -> dict[str, str]:
    """Write report.html, report.md (+ figures/) and results.json into out_dir; return their paths.

    sensitivity: a forksim.compare.sensitivity.SensitivityResult to show (forksim compare
    --sensitivity). convergence: the summary (forksim.compare.convergence.summary) of the
    convergence table this run wrote into out_dir (forksim compare --convergence): the report links
    the table and marks the verdicts resting on its failing metrics (STEP_MARK; `step_sensitive` in
    results.json). Only this run's table: a table another run left in the folder is not read.

    out_dir is checked as `forksim compare --out` checks it, before anything is made
    (forksim.outputs.output_dir with REPORT_FILES: a folder holding a report.md, results.json, ...
    that forksim did not write there is refused, OutputError); the folder's .forksim-output marker
    then lists the report's files, so a later run (or `forksim compare --out`) may write them again."""
    if not isinstance(suite, SuiteResult):
        raise TypeError(f"write_report: suite must be a forksim.compare.suite.SuiteResult (what run_suite "
                        f"returns), got {type(suite).__name__}")
    if not isinstance(out_dir, (str, os.PathLike)):
        raise TypeError(f"write_report: out_dir must be a folder path (str or os.PathLike), got {out_dir!r}")
    if convergence is not None and not (isinstance(convergence, dict) and {"checked", "failed", "failures",
                                                                         "rel_tol"} <= set(convergence)):
        raise TypeError("write_report: convergence must be a convergence table's summary "
                        "(forksim.compare.convergence.summary) or None")
    if sensitivity is not None and not isinstance(sensitivity, SensitivityResult):
        raise TypeError(f"write_report: sensitivity must be a forksim.compare.sensitivity.SensitivityResult "
                        f"or None, got {type(sensitivity).__name__}")
    out = outputs.output_dir(out_dir, files=REPORT_FILES)
    figs = F.Figures(out)
    h: list[str] = []  # HTML body parts
    md: list[str] = []

    def section(title: str, level: int = 2):
        h.append(f"<h{level}>{html.escape(title)}</h{level}>")
        md.append(f"\n{'#' * level} {title}\n")

    def para(text: str, cls: str = ""):
        h.append(f'<p class="{cls}">{html.escape(text)}</p>' if cls else f"<p>{html.escape(text)}</p>")
        md.append(text + "\n")

    def table(header, rows):
        h.append(_html_table(header, rows))
        md.append(_md_table(header, rows) + "\n")

    def linked(text: str, label: str, href: str, after: str = ""):
        """A paragraph ending in a link to a file beside the report."""
        h.append(f"<p>{html.escape(text)} <a href=\"{html.escape(href)}\">{html.escape(label)}</a>"
                 f"{html.escape(after)}</p>")
        md.append(f"{text} [{label}]({href}){after}\n")

    def figure(name: str, fig, alt: str):
        if fig is None:
            return
        figs.add(name, fig)
        h.append(figs.img_html(name, alt))
        md.append(f"![{alt}](figures/{name}.png)\n")

    meta = suite.meta
    single = len(suite.seeds) < 2
    para(f"Seeds per scenario: {len(suite.seeds)} ({', '.join(map(str, suite.seeds))}); "
         f"dampers: {', '.join(suite.dampers)}; rides: {len(suite.runs)} "
         f"({sum(r.error is not None for r in suite.runs)} failed); "
         f"executor: {meta.get('executor', '?')} ({meta.get('workers', '?')} workers); "
         f"wall time: {meta.get('wall_s', float('nan')):.1f} s.")

    conv = convergence
    moving = failing_metrics(conv)
    marked = sum(v["verdict"] in ("win", "lose") and step_sensitive(v, moving) for v in suite.verdicts)

    # ---- 1. the verdict matrix -----------------------------------------------------------------
    section("Verdicts at a glance")
    if not suite.verdicts:
        para(no_verdicts_text(suite))
    else:
        para("Each panel: one subject against one opponent, scenarios by metrics. A cell is coloured where "
             "the 95 % Student-t interval of the paired per-seed difference excludes zero: green where the "
             "subject is better, red where it is worse, deeper with the size of the effect (the relative "
             f"difference, full colour at {100 * FULL_COLOUR_EFFECT:.0f} %); blank where the interval "
             "includes zero (a tie) or the metric does not apply."
             + (" One seed only: there are no intervals, cells (dashed) show point differences beyond 1 %."
                if single else ""))
        for subject in suite.subjects:
            for opp in D.opponents(subject, suite.dampers):
                if not any(v["subject"] == subject and v["opponent"] == opp for v in suite.verdicts):
                    continue
                hm, mm = _matrix(suite, subject, opp, moving)
                h.append(hm)
                md.append(f"\n**{subject} vs {opp}** (+ better, - worse; blank: tie)\n\n{mm}\n")
        if marked:
            para(f"{STEP_MARK}: {marked} verdict(s) rest on a metric that moves more than "
                 f"{100 * REL_TOL:g} % between the ride's 1 ms step and finer ones, for the subject or the "
                 "opponent on that scenario (the convergence table beside this report): the step, not only "
                 "the fork, sets part of that difference.")

    # ---- 2. one paragraph per scenario -----------------------------------------------------------
    if suite.verdicts:
        section("Scenario by scenario")
        for sc in suite.scenarios:
            texts = [t for t in (scenario_paragraph(suite.verdicts, sc["name"], s) for s in suite.subjects) if t]
            if texts:
                para(f"{sc['name']}: " + " ".join(texts))

    # ---- 3. the two readings of the paper's delay --------------------------------------------------
    pairs = [(a, b) for a, b in (("auto", "auto-onset"), (D.tuned_name("auto"), D.tuned_name("auto-onset")))
             if {a, b} <= set(suite.subjects)]
    if pairs:
        section("The two readings of the paper's delay")
        para("auto is calibrated to the lag reading of the paper's '0.05 s delay' (the displacement peak "
             "lags the force peak by 0.05 s), auto-onset to the onset reading (the piston starts to move "
             "0.05 s after t = 0); docs/damper.md. Verdicts that differ between them:")
    for a, b in pairs:
        ch = changed_between(suite.verdicts, a, b)
        if len(pairs) > 1:
            para(f"{a} and {b}:")
        if ch:
            table(["scenario", "metric", "opponent", a, b],
                  [[c["scenario"], metric(c["metric"]).label, c["opponent"], (c[a], c[a]),
                    (c[b], c[b])] for c in ch])
        else:
            para("None: every verdict is the same under both readings.")

    # ---- 3a. the tuned sets ----------------------------------------------------------------------------
    tuning = suite.meta.get("tuning") or []
    if tuning:
        section("The tuned sets")
        para("Each damper's free parameters tuned by forksim.sweep.tuning on seeds held out from the "
             "ones above, against one objective (lower is better) under constraints (docs/compare.md, "
             "'Tuned against tuned'); the objective and its terms are means over the tuning seeds. "
             "The sets ride as <damper>-tuned; each is exported as a params TOML with its record.")
        table(["tuned set", "parameter", "as shipped", "tuned", "bounds"],
              [[t["name"], p["label"], f"{p['as_shipped']:.4g}", f"{p['tuned']:.4g}",
                f"{p['min']:.4g} .. {p['max']:.4g}"] for t in tuning for p in t["parameters"]])
        table(["tuned set", "objective as shipped", "objective tuned", "evaluations", "tuning seeds"],
              [[t["name"], f"{t['as_shipped']['objective']:.4f}", f"{t['best']['objective']:.4f}",
                str(t["evaluations"]), ", ".join(map(str, t["seeds"]))] for t in tuning])

    # ---- 3b. how the verdicts move with the least certain inputs -------------------------------------
    section("How the verdicts move with the least certain inputs")
    if sensitivity is not None:
        para("Every ride of the suite ridden again with one input set low, then high (the rest unchanged); "
             "the verdicts drawn again and set against the ones above (forksim.compare.sensitivity). Inputs: "
             + "; ".join(f"{i['field']} {i['low']:g} / {i['high']:g} ({i['why']})" for i in sensitivity.inputs)
             + ".")
        table(*_sensitivity_rows(sensitivity))
    else:
        para("Not run with this report: forksim compare --sensitivity rides the suite again for each input "
             "of forksim.compare.sensitivity.INPUTS at its low and high value.")

    # ---- 4. the details --------------------------------------------------------------------------------
    counts = verdict_counts(suite.verdicts)
    if counts:
        section("Verdict counts")
        table(["subject", "opponent", "wins", "losses", "ties"],
              [[s, o, c["win"], c["lose"], c["tie"]] for s, by in counts.items() for o, c in by.items()])

    if suite.dyno:
        section("Dyno curves")
        para("Each damper on a software dyno (forksim.fork.dyno). Left and table: constant-velocity strokes, "
             "each from rest, force averaged over 10 mm about the 40 mm centre, static gas force zeroed. "
             "Right: the F-V loop of the fastest sinusoid, in which each half stroke inherits the state the "
             "previous one left.")
        figure("dyno", F.dyno_figure(suite.dyno), "dyno curves of every damper")
        table(*_dyno_rows(suite))
        para("Cells: compression force / rebound force, N.")
        cav = _cavitated_sines(suite)
        if cav:
            para("Sinusoid readings taken with an oil chamber at vapour pressure (cavitation: the oil column "
                 "is broken, so the zeroed gas force does not hold and a compression reading can fall below "
                 "zero until the vapour is swept): " + "; ".join(cav) + ".")
    if meta.get("dyno_errors"):
        para("Dyno failed: " + "; ".join(f"{k}: {v}" for k, v in meta["dyno_errors"].items()))

    section(f"How the peaks and the time {STILL_LABEL} are read")
    para("Each terrain event is reported on its own, in a window fixed by rule (forksim.metrics.event_windows): "
         "up-edge and rear-hit from the wheel's axle one tyre radius short of the edge, down-step and landing "
         "from the tyre's touchdown after its flight; each window runs to the next event's opening, at most "
         f"{EVENT_WINDOW_MAX_S:g} s (shaded in the time histories). Accelerations are the vertical accelerations of "
         f"the ride's trajectory at the grip and the torso through the SAE J211-1 CFC {PEAK_ACCEL_CFC:g} filter, "
         "gravity removed; the whole-ride handlebar peak is reported only where a course has no events. "
         f"'{STILL_LABEL}' means the fork did not move ({STILL_MEANING}), for every fork alike: a fork topped "
         "out in the air, or a linear fork bobbing less than that, is still too; the valve flags, which say "
         "whether a valve was shut, are their own rows. docs/compare.md has the reasons.")

    failed = [r for r in suite.runs if r.error is not None]
    for sc in suite.scenarios:
        name = sc["name"]
        section(f"Scenario: {name}")
        para(sc.get("description", ""))
        header, rows = _metric_table(suite, name)
        if rows:
            section("Metrics (mean [95 % CI] over seeds)", 3)
            table(header, rows)
        runs = [r for r in suite.runs if r.scenario == name and r.error is None]
        if runs:
            first_seed = min(r.seed for r in runs)
            one_seed = {d: r for d in suite.dampers for r in runs if r.damper == d and r.seed == first_seed}
            all_seeds = {d: [r for r in runs if r.damper == d] for d in suite.dampers}
            section("Time histories around events", 3)
            figure(f"{name}_events", F.events_figure(name, one_seed), f"{name} time histories")
            section("Travel and shaft-velocity histograms (all seeds)", 3)
            figure(f"{name}_hist", F.hist_figure(name, all_seeds), f"{name} histograms")
        for r in failed:
            if r.scenario == name:
                para(f"FAILED: {r.damper}, seed {r.seed}: {r.error}")

    bad = [(r, a) for r in suite.runs for a in r.audits if not a["ok"]]
    n_audits = sum(len(r.audits) for r in suite.runs)
    section("Metric audits")
    para(f"{n_audits - len(bad)} of {n_audits} audits agree (each checks a metric against an independent "
         f"computation of the same quantity, forksim.compare.metrics).")
    if bad:
        table(["scenario", "damper", "seed", "metric", "check", "value", "independent", "tolerance"],
              [[r.scenario, r.damper, r.seed, a["metric"], a["method"], _num(a["value"], "auto"),
                _num(a["independent"], "auto"), _num(a["tolerance"], "auto")] for r, a in bad])

    section("Convergence with the step")
    if conv is not None:
        linked(f"{conv['checked'] - conv['failed']} of {conv['checked']} metrics of the edge and drop scenarios "
               f"agree at the ride's 1 ms step with 0.5 ms and 0.25 ms within {100 * conv['rel_tol']:g} % (or "
               "their unit's floor near zero; counts equal).", "The table", TABLE_FILES[0],
               f" (and {TABLE_FILES[1]}) lists each, failures first"
               + (f"; failing: {', '.join(sorted({f['metric'] for f in conv['failures']}))}; "
                  f"{marked} verdict(s) above rest on them ({STEP_MARK})." if conv["failures"] else "."))
    else:
        para("Not run with this report: forksim compare --convergence also rides the edge and drop scenarios "
             "at 1, 0.5 and 0.25 ms, writes the table here and marks the verdicts that rest on a metric the "
             "step moves. The release's own is docs/convergence.md in forksim's repository (its summary: "
             "docs/compare.md, \"Convergence with the step\").")

    section("Method check: the Wk weighting")
    para("Accelerations are weighted with Wk (ISO 2631-1:1997 Annex A) by FFT with the exact analogue "
         "response; the curve is checked against the standard's Table 3 (dots) in the test suite.")
    figure("wk", F.wk_figure(), "Wk weighting against ISO 2631-1 Table 3")

    if suite.verdicts:
        section("All verdicts")
        table(["subject", "scenario", "metric", "opponent", "verdict", "effect", "difference [95 % CI]"],
              [[v["subject"], v["scenario"], metric(v["metric"]).label, v["opponent"], (v["verdict"], v["verdict"]),
                effect_text(v["effect"]) + (f" {STEP_MARK}" if v["verdict"] in ("win", "lose")
                                             and step_sensitive(v, moving) else ""),
                _diff_text(v["difference"], metric(v["metric"]).fmt)]
               for v in suite.verdicts])

    title = report_title(suite)
    doc = ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
           f"<h1>{html.escape(title)}</h1>" + "\n".join(h) +
           "<p class=\"small\">Generated by forksim compare; metric definitions in docs/compare.md.</p>"
           "</body></html>\n")
    paths = {"html": str(out / "report.html"), "markdown": str(out / "report.md"),
             "json": str(out / "results.json")}
    outputs.write_text(paths["html"], doc)
    outputs.write_text(paths["markdown"], f"# {title}\n" + "\n".join(md))
    data = suite.to_dict()
    if sensitivity is not None:
        data["sensitivity"] = sensitivity.to_dict()
    if conv is not None:
        # the table beside the report, and on each verdict whether it rests on a metric failing it
        data["convergence"] = conv
        data["verdicts"] = [{**v, "step_sensitive": step_sensitive(v, moving)} for v in data["verdicts"]]
    outputs.write_text(paths["json"], json.dumps(jsonable(data), indent=1, allow_nan=False) + "\n")
    return paths


def report_title(suite: SuiteResult) -> str:
    """The report's title, for what it compares: its subjects against the dampers they are judged
    against, or, with no subject among the dampers, the dampers themselves."""
    def listed(names) -> str:
        names = list(names)
        return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]

    subjects = list(suite.subjects)
    others = [d for d in suite.dampers if d not in subjects]
    if subjects and others:
        return f"forksim: {listed(subjects)} against {listed(others)}"
    return f"forksim: {listed(suite.dampers)} compared" if suite.dampers else "forksim: no dampers compared"


def no_verdicts_text(suite: SuiteResult) -> str:
    """Why a report has no verdict matrix, said where the matrix would be."""
    rode = ", ".join(suite.dampers) or "none"
    if not suite.subjects:
        return (f"No verdicts: they are drawn for the subjects, the auto-tuning fork ({', '.join(D.SUBJECTS)}, "
                f"and their tuned sets), against every other damper that rode; this comparison rode none of "
                f"them (dampers: {rode}). Add --damper auto to judge it against these; the tables below give "
                "each damper's metrics side by side, unjudged.")
    if len(suite.dampers) == len(suite.subjects):
        return (f"No verdicts: the subjects ({', '.join(suite.subjects)}) rode with no other damper to be "
                "judged against (a subject is not judged against another subject).")
    if not any(D.opponents(sub, suite.dampers) for sub in suite.subjects):
        return (f"No verdicts: an as-shipped subject is judged against the as-shipped dampers, a tuned one "
                f"against the tuned sets and the rigid fork (docs/compare.md, \"Tuned against tuned\"); "
                f"none of the subjects ({', '.join(suite.subjects)}) rode with one of its opponents "
                f"(dampers: {rode}).")
    return ("No verdicts: no subject and opponent had a metric in common on a scenario that rode without "
            "failing (see the failed rides below).")


def _diff_text(d: dict, fmt: str) -> str:
    if d["n"] < 2:
        return f"{_num(d['mean'], fmt)} (1 seed)"
    return f"{_num(d['mean'], fmt)} [{_num(d['lo'], fmt)}, {_num(d['hi'], fmt)}]"


def jsonable(x: Any) -> Any:
    """Plain JSON: numpy scalars to Python, NaN/inf to None (strict JSON has no NaN)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
