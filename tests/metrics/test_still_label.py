"""The travel rule "moved under 1.5 mm in 150 ms" has one human label, defined beside the rule
(forksim.metrics.events.STILL_LABEL), and every text that shows the rule's figure uses it: the
ride summary, replay's traces.png legend and the comparison's metric label (its report:
tests/compare/test_report_render.py; the ride's printed summary: tests/cli)."""

import numpy as np

from forksim.compare.metrics import metric
from forksim.metrics import events as ev
from forksim.metrics import summary as sm
from forksim.replay.plots import traces_figure


def _rule_words() -> str:
    """The rule in its own numbers, as a reader would write it from the constants."""
    return f"moved under {ev.LOCKED_BAND_M * 1e3:g} mm in {ev.LOCKED_MIN_S * 1e3:.0f} ms"


def test_the_label_carries_the_rule_s_numbers():
    assert _rule_words() in ev.STILL_MEANING and _rule_words() in ev.STILL_RULE
    assert ev.STILL_RULE.startswith(ev.STILL_LABEL)
    assert (sm.STILL_LABEL, sm.STILL_MEANING) == (ev.STILL_LABEL, ev.STILL_MEANING)   # the summary's is the rule's


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def test_traces_png_labels_the_still_spans_and_the_split_lines():
    # 1 s at 1 kHz: still for 0.4 s, a 20 mm stroke, still again
    t = np.arange(1000) * 1e-3
    x = 0.03 + 0.02 * np.clip((t - 0.4) / 0.1, 0.0, 1.0) * (t < 0.6)
    v = np.gradient(x, t)
    fig = traces_figure(t, x, v, split_m_s=0.35)
    travel_ax, rate_ax = fig.axes
    assert _legend_texts(travel_ax) == [ev.STILL_RULE]
    assert not any("locked" in s for s in _legend_texts(travel_ax))
    assert _legend_texts(rate_ax) == ["low/high-speed split +/-350 mm/s"]
    # one shade per still span of the rule: before the stroke and after it
    starts = np.flatnonzero(np.diff(np.concatenate([[0], ev.locked_out(t, x).astype(np.int8)])) == 1)
    assert len(travel_ax.patches) == starts.size == 2


def test_the_comparison_labels_the_metric_by_the_rule():
    label = metric("locked_pct").label
    assert ev.STILL_RULE in label and "locked" not in label
