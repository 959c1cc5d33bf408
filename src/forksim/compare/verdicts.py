"""Verdicts: where a subject (the auto-tuning fork) wins, loses or ties against each other damper.

For each (scenario, judged metric, opponent) the paired difference over seeds
(forksim.compare.stats.paired_difference) decides: a **win** or **loss** when its 95 %
interval excludes zero (by the sign, and the metric's better direction), a **tie** when it
does not. With one seed (`--quick`) there is no interval: values within POINT_TIE_REL
tie, and the row is marked `single_seed`. A whole-ride peak is not judged on a course whose
event windows report it per event (forksim.compare.event_metrics.owned_by_events): the events'
own peaks are, and the one hit is counted once. The effect size is the relative difference
(subject - opponent) / |opponent|, signed so that positive means the subject is better.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

from forksim.compare import dampers as D
from forksim.compare.event_metrics import owned_by_events
from forksim.compare.metrics import all_metrics
from forksim.compare.stats import Difference, paired_difference, per_seed

#: With one seed, values within this relative band tie (chosen: 1 %, below any
#: difference a rider or a designer would act on).
POINT_TIE_REL = 0.01


def judge(diff: Difference, better: str) -> str:
    """'win', 'lose', 'tie' or 'n/a' for a subject-minus-opponent difference."""
    if diff.n == 0:
        return "n/a"
    if diff.n == 1:
        scale = max(abs(diff.subject_mean), abs(diff.opponent_mean))
        if abs(diff.mean) <= POINT_TIE_REL * scale:
            return "tie"
    elif not diff.excludes_zero:
        return "tie"
    return "win" if (diff.mean < 0) == (better == "lower") else "lose"


def effect(diff: Difference, better: str) -> float:
    """Relative difference, positive when the subject is better."""
    return -diff.relative if better == "lower" else diff.relative


def effect_text(effect: float, digits: int = 1, sep: str = " ") -> str:
    """An effect as the report prints it everywhere (the matrix in HTML and Markdown, the verdict
    table): signed percent, `digits` decimals, `sep` before the sign ("+11.9 %", "-9%"). One that
    rounds to zero is unsigned ("0.0 %", never "-0.0 %"); not finite is "n/a"."""
    if not math.isfinite(effect):
        return "n/a"
    pct = 100.0 * effect
    text = f"{pct:+.{digits}f}"
    if float(text) == 0.0:
        text = f"{0.0:.{digits}f}"
    return f"{text}{sep}%"


def floor_text(effect: float, digits: int = 1) -> str:
    """A positive effect in percent rounded toward zero, for "by at least ... %": never more than the
    figure the tables show for it (11.96 % is "at least 11.9", where the table shows +12.0)."""
    scale = 10 ** digits
    # the product rounded to 9 places first: 0.119 * 1000 is 118.99999999999999, whose floor is 118
    return f"{math.trunc(round(100.0 * effect * scale, 9)) / scale:.{digits}f}"


def verdicts(runs: Sequence, scenarios: Iterable[str], dampers: Sequence[str],
             subjects: Sequence[str] = D.SUBJECTS + D.TUNED_SUBJECTS) -> list[dict[str, Any]]:
    """One row per (subject, scenario, judged metric, opponent): the difference and the verdict."""
    rows = []
    for subject in subjects:
        if subject not in dampers:
            continue
        for scen in scenarios:
            rode = [r.metrics for r in runs if r.scenario == scen and r.error is None]
            for m in all_metrics():
                if m.better is None or any(owned_by_events(m.key, values) for values in rode):
                    continue
                mine = per_seed(runs, scen, subject, m.key)
                if not any(v is not None for v in mine.values()):
                    continue
                for opp in D.opponents(subject, dampers):
                    theirs = per_seed(runs, scen, opp, m.key)
                    diff = paired_difference(mine, theirs)
                    if diff.n == 0:
                        continue
                    rows.append({"subject": subject, "scenario": scen, "metric": m.key, "opponent": opp,
                                 "verdict": judge(diff, m.better), "effect": effect(diff, m.better),
                                 "single_seed": diff.n == 1, "difference": diff.to_dict()})
    return rows


def verdict_counts(rows: Iterable[dict[str, Any]]) -> dict[str, dict[str, dict[str, int]]]:
    """counts[subject][opponent] = {"win", "lose", "tie", "n/a"}."""
    out: dict[str, dict[str, dict[str, int]]] = {}
    for r in rows:
        c = out.setdefault(r["subject"], {}).setdefault(r["opponent"], {"win": 0, "lose": 0, "tie": 0, "n/a": 0})
        c[r["verdict"]] += 1
    return out


def changed_between(rows: Sequence[dict[str, Any]], a: str = "auto", b: str = "auto-onset") -> list[dict[str, Any]]:
    """(scenario, metric, opponent) whose verdict differs between subjects a and b (the two delay readings)."""
    by = {(r["scenario"], r["metric"], r["opponent"]): r for r in rows if r["subject"] == a}
    out = []
    for r in rows:
        if r["subject"] != b:
            continue
        o = by.get((r["scenario"], r["metric"], r["opponent"]))
        if o is not None and o["verdict"] != r["verdict"]:
            out.append({"scenario": r["scenario"], "metric": r["metric"], "opponent": r["opponent"],
                        a: o["verdict"], b: r["verdict"], f"{a}_effect": o["effect"], f"{b}_effect": r["effect"]})
    return out


def scenario_paragraph(rows: Sequence[dict[str, Any]], scenario: str, subject: str) -> str:
    """One short paragraph: where the subject beats every passive fork, where it loses and to whom,
    how it fares against the electronic lockout, and what its QR valves do (against the ablation)."""
    from forksim.compare.metrics import metric

    mine = [r for r in rows if r["subject"] == subject and r["scenario"] == scenario]
    if not mine:
        return ""
    passive = sorted({r["opponent"] for r in mine if D.passive(r["opponent"])},
                     key=lambda d: D.PASSIVE.index(D.base_damper(d)))
    electronic, ablation = D.electronic(subject), D.ablation(subject)
    by_metric: dict[str, dict[str, dict]] = {}
    for r in mine:
        by_metric.setdefault(r["metric"], {})[r["opponent"]] = r
    wins, losses, qr_good, qr_bad, el_good, el_bad = [], [], [], [], [], []
    for key, cells in by_metric.items():
        label = metric(key).label
        if passive and all(cells.get(o, {}).get("verdict") == "win" for o in passive):
            wins.append(f"{label} ({_margin([cells[o] for o in passive])})")
        lost = [o for o in passive if cells.get(o, {}).get("verdict") == "lose"]
        if lost:
            losses.append(f"{label} (to {', '.join(lost)})")
        for opp, good, bad in ((electronic, el_good, el_bad), (ablation, qr_good, qr_bad)):
            c = cells.get(opp)
            if c and c["verdict"] in ("win", "lose"):
                (good if c["verdict"] == "win" else bad).append(label)
    seed_note = " (one seed: no intervals)" if any(r["single_seed"] for r in mine) else ""
    # name who rode: "every passive fork" only when more than one did
    beaten = f"every passive fork ({', '.join(passive)})" if len(passive) > 1 else (passive[0] if passive else
                                                                                  "the passive forks (none rode)")
    text = (f"{subject} beats {beaten} on {'; '.join(wins) or 'no metric'}, "
            f"and loses to {'some of them' if len(passive) > 1 else 'it'} on {'; '.join(losses) or 'no metric'}.")
    if any(r["opponent"] == electronic for r in mine):
        text += (f" Against the electronic lockout it wins on {', '.join(el_good) or 'no metric'}"
                 f" and loses on {', '.join(el_bad) or 'no metric'}.")
    if ablation is not None and any(r["opponent"] == ablation for r in mine):
        text += (f" Its QR valves (against {ablation}) help on {', '.join(qr_good) or 'no metric'}"
                 f" and hurt on {', '.join(qr_bad) or 'no metric'}.")
    return text + seed_note


def _margin(cells: Sequence[dict[str, Any]]) -> str:
    """How much the subject beats the passive forks on one metric: with seeds to put intervals on,
    "by at least X %" (the least effect, rounded toward zero); with one seed the figures
    themselves, as the verdict table shows them ("by 11.9 %", "by 11.9 to 34.6 %")."""
    effects = sorted(c["effect"] for c in cells)
    if not any(c["single_seed"] for c in cells):
        return f"by at least {floor_text(effects[0])} %"
    low, high = (effect_text(e, sep="").lstrip("+").removesuffix("%") for e in (effects[0], effects[-1]))
    return f"by {low} %" if low == high else f"by {low} to {high} %"
