"""The report's figures: matplotlib, rendered to PNG (the CLI and the report set the backend)."""

from __future__ import annotations

import base64
import html
import io
import pathlib
from typing import Any

import numpy as np

from forksim import outputs
from forksim.compare.dampers import colour as _colour
from forksim.compare.signals import HIST_TRAVEL_EDGES_M, HIST_VELOCITY_EDGES_M_S


class Figures:
    """Renders matplotlib figures to PNG once; hands out base64 for HTML and files for Markdown."""

    def __init__(self, out_dir: pathlib.Path):
        self.dir = out_dir / "figures"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.png: dict[str, bytes] = {}

    def add(self, name: str, fig) -> str:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90)
        import matplotlib.pyplot as plt

        plt.close(fig)
        data = buf.getvalue()
        self.png[name] = data
        with outputs.replacing(self.dir / f"{name}.png") as tmp:
            tmp.write_bytes(data)
        return name

    def img_html(self, name: str, alt: str) -> str:
        b64 = base64.b64encode(self.png[name]).decode("ascii")
        return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def dyno_figure(curves):
    """Constant-velocity F-V curves (left) and the F-V loop of each damper's fastest sinusoid (right)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for i, c in enumerate(curves):
        col = _colour(c.name, i)
        axes[0].plot(c.velocity_m_s, c.force_n, "o-", ms=3, color=col, label=c.name)
        if c.loop_rate_m_s.size:
            axes[1].plot(c.loop_rate_m_s, c.loop_force_n, color=col, lw=1, label=c.name)
    axes[0].set(xlabel="shaft velocity, m/s (+ compression)", ylabel="damping force, N",
                title="F-V curve: constant-velocity strokes from rest, gas force zeroed")
    axes[1].set(xlabel="shaft velocity, m/s", ylabel="force, N",
                title="F-V loop of the fastest sinusoid (carries each stroke's history)")
    for ax in axes:
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def wk_figure():
    """|Wk(f)| as realised here against the tabulated values of ISO 2631-1 Table 3."""
    from forksim.metrics import iso2631

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    f = np.logspace(-1, 2.5, 400)
    ax.loglog(f, iso2631.magnitude(f), label="Wk, Annex A transfer function (used here)")
    ax.loglog(iso2631.TABLE3_WK_HZ, np.array(iso2631.TABLE3_WK_X1000) / 1000.0, "o", ms=4,
              label="ISO 2631-1 Table 3")
    ax.set(xlabel="frequency, Hz", ylabel="|Wk|", title="ISO 2631-1 Wk weighting", ylim=(0.01, 2))
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


_TRACE_ROWS = (("travel_m", "travel, mm", 1e3), ("force_n", "fork force, N", 1.0),
               ("front_fn_n", "front normal force, N", 1.0),
               ("bar_accel_m_s2", "bar accel z - g, m/s^2 (CFC 60)", 1.0))
#: The events figure's legend column, inches (chosen: fits "rear-down-step window" at 7 pt).
EVENTS_LEGEND_IN = 1.5
#: Shading of each event kind's window in the time histories (forksim.metrics.event_windows).
_WINDOW_COLOURS = {"up-edge": "#1f77b4", "rear-hit": "#ff7f0e", "down-step": "#2ca02c", "landing": "#9467bd",
                   "rear-down-step": "#bbbbbb"}


def events_figure(scenario: str, runs_by_damper: dict[str, Any]):
    """Time histories around each event of one seed, one line per damper."""
    plt = _plt()
    n_ev = max((len(r.events) for r in runs_by_damper.values()), default=0)
    if n_ev == 0:
        return None
    rows = [row for row in _TRACE_ROWS
            if any(row[0] in e for r in runs_by_damper.values() for e in r.events)]
    # the legend sits beside the panels, in a column of its own, so it covers no trace
    fig, axes = plt.subplots(len(rows), n_ev, figsize=(4.2 * n_ev + 1 + EVENTS_LEGEND_IN, 2.1 * len(rows) + 0.6),
                             squeeze=False, sharex="col")
    handles: dict[str, Any] = {}        # the dampers' lines, then the windows' shades
    windows: dict[str, Any] = {}
    for i, (damper, run) in enumerate(runs_by_damper.items()):
        for j, ev in enumerate(run.events):
            for k, (key, label, scale) in enumerate(rows):
                if key in ev:
                    line, = axes[k][j].plot(ev["t_s"], np.asarray(ev[key]) * scale, color=_colour(damper, i),
                                            lw=1, label=damper)
                    handles.setdefault(damper, line)
                axes[k][j].set_ylabel(label, fontsize=8)
                axes[k][j].grid(alpha=0.3)
            if i == 0:      # the first damper's event windows, shaded in every row
                for kind, a, b in ev.get("windows", ()):
                    for k in range(len(rows)):
                        span = axes[k][j].axvspan(a, b, color=_WINDOW_COLOURS.get(kind, "#dddddd"), alpha=0.12,
                                                  lw=0, label=f"{kind} window")
                    windows.setdefault(f"{kind} window", span)
            axes[0][j].set_title(ev.get("label", f"event {j + 1}"), fontsize=9)
            axes[-1][j].set_xlabel("time from event, s")
    fig.suptitle(f"{scenario}: time histories around each event (seed {next(iter(runs_by_damper.values())).seed})",
                 fontsize=10)
    width = fig.get_figwidth()
    fig.tight_layout(rect=(0.0, 0.0, 1.0 - EVENTS_LEGEND_IN / width, 1.0))
    handles.update(windows)
    fig.legend(list(handles.values()), list(handles), loc="upper left", fontsize=7, frameon=False,
               bbox_to_anchor=(1.0 - EVENTS_LEGEND_IN / width, 0.95))
    return fig


def hist_figure(scenario: str, runs_by_damper: dict[str, list[Any]]):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    tc = 0.5 * (HIST_TRAVEL_EDGES_M[1:] + HIST_TRAVEL_EDGES_M[:-1])
    vc = 0.5 * (HIST_VELOCITY_EDGES_M_S[1:] + HIST_VELOCITY_EDGES_M_S[:-1])
    any_data, top_mm = False, 0.0
    for i, (damper, runs) in enumerate(runs_by_damper.items()):
        t = sum((r.travel_counts for r in runs if r.travel_counts is not None), np.zeros(tc.size))
        v = sum((r.velocity_counts for r in runs if r.velocity_counts is not None), np.zeros(vc.size))
        if t.sum() > 0:
            any_data = True
            axes[0].step(tc * 1e3, 100 * t / t.sum(), where="mid", color=_colour(damper, i), label=damper)
            top_mm = max(top_mm, 1e3 * HIST_TRAVEL_EDGES_M[np.flatnonzero(t)[-1] + 1])
        if v.sum() > 0:
            axes[1].step(vc, 100 * v / v.sum(), where="mid", color=_colour(damper, i), label=damper)
    if not any_data:
        plt.close(fig)
        return None
    axes[0].set(xlabel="fork travel, mm", ylabel="% of time", title=f"{scenario}: travel histogram",
                xlim=(0.0, top_mm + 10.0))
    axes[1].set(xlabel="shaft velocity, m/s (+ compression; clipped at +-4)", ylabel="% of time", yscale="log",
                title=f"{scenario}: velocity histogram")
    for x in (-0.35, 0.35):  # the usual high/low-speed split
        axes[1].axvline(x, color="k", lw=0.5, ls=":")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
