"""Suspension telemetry figures (`replay --plot`, `replay --against`).

forksim's own four, from the fork's logged travel and shaft velocity at the physics rate:

- travel histogram (mm, share of time);
- shaft-velocity histogram split into compression (v > 0) and rebound (v < 0), the low/high-speed
  boundary marked (`forksim.replay.sufni.HIGH_SPEED_SPLIT_MM_S`, 350 mm/s unless given) and the
  time share of each of the four zones;
- travel and velocity traces against time, the spans in which the fork was still (did not move:
  `forksim.metrics.events.locked_out`, labelled `STILL_RULE`) shaded;
- amplitude spectrum (FFT) of travel: Hann window, mean removed, mm.

Beside them, the same ride read by Sufni's rules (`forksim.replay.sufni`): its travel and velocity
histograms, its travel spectrum, and its airtimes and bottom-outs drawn over forksim's. And the
simulated-against-measured figure. Travel is compression, positive compressing, so v > 0 is
compression. Figures are drawn on matplotlib `Figure` objects (no pyplot, no backend chosen).
"""

from __future__ import annotations

import pathlib

import numpy as np

from forksim import outputs
from forksim.errors import LogError
from forksim.replay.sufni import HIGH_SPEED_SPLIT_MM_S

HIGH_SPEED_SPLIT_M_S = HIGH_SPEED_SPLIT_MM_S * 1e-3
FILES = ("travel_histogram.png", "velocity_histogram.png", "traces.png", "travel_fft.png")
SUFNI_FILES = ("sufni_travel_histogram.png", "sufni_velocity_histogram.png", "sufni_spectrum.png",
               "sufni_events.png")
AGAINST_FILE = "against.png"
#: The events figure's travel axis runs to this multiple of full travel (chosen: two lines of
#: counts fit above the full-travel line at the figure's size).
SUFNI_EVENTS_HEADROOM = 1.3
DPI = 110


def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(**kw)


def velocity_zones(rate_m_s: np.ndarray, split_m_s: float = HIGH_SPEED_SPLIT_M_S) -> dict[str, float]:
    """Share of samples in low/high-speed compression and rebound (the zero-velocity samples excluded)."""
    v = np.asarray(rate_m_s, dtype=np.float64)
    n = max(v.size, 1)
    return {
        "low_speed_compression": float(np.count_nonzero((v > 0) & (v <= split_m_s)) / n),
        "high_speed_compression": float(np.count_nonzero(v > split_m_s) / n),
        "low_speed_rebound": float(np.count_nonzero((v < 0) & (v >= -split_m_s)) / n),
        "high_speed_rebound": float(np.count_nonzero(v < -split_m_s) / n),
    }


def travel_spectrum(t_s: np.ndarray, travel_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of travel: frequencies (Hz) and amplitudes (m), Hann-windowed."""
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(travel_m, dtype=np.float64)
    if x.size < 4:
        raise LogError(f"travel spectrum needs at least 4 samples, got {x.size}")
    dt = float(np.median(np.diff(t)))
    w = np.hanning(x.size)
    spec = np.fft.rfft((x - x.mean()) * w)
    amp = 2.0 * np.abs(spec) / w.sum()  # amplitude of a sinusoid, corrected for the window's gain
    return np.fft.rfftfreq(x.size, dt), amp


def _fork_arrays(channels: dict, topic: str | None, travel_field: str, rate_field: str):
    if topic is None:  # the ride logs "/fork"; accept "fork" too
        topic = next((t for t in ("/fork", "fork") if t in channels), "/fork")
    if topic not in channels:
        raise LogError(f"no channel '{topic}' to plot (has: {', '.join(sorted(channels)) or 'none'})")
    ch = channels[topic]
    for f in (travel_field, rate_field):
        if f not in ch:
            raise LogError(f"channel '{topic}' has no field '{f}' (has: {', '.join(sorted(ch))})")
    if ch[travel_field].size < 4:
        raise LogError(f"channel '{topic}' has {ch[travel_field].size} samples; too few to plot")
    return ch["t_s"], ch[travel_field], ch[rate_field]


def plot_telemetry(channels: dict, out_dir, *, topic: str | None = None, travel_field: str = "travel_m",
                   rate_field: str = "rate_m_s", travel_max_m: float | None = None,
                   split_m_s: float = HIGH_SPEED_SPLIT_M_S, title: str = "") -> list[pathlib.Path]:
    """Write the four PNGs of FILES into out_dir; returns their paths."""
    t, x, v = _fork_arrays(channels, topic, travel_field, rate_field)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    x_mm, v_mm = x * 1e3, v * 1e3
    split_mm = split_m_s * 1e3
    paths = [out / f for f in FILES]
    suffix = f" -- {title}" if title else ""

    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    hi = travel_max_m * 1e3 if travel_max_m else max(float(x_mm.max()), 1.0)
    bins = np.linspace(min(0.0, float(x_mm.min())), hi, 41)
    ax.hist(x_mm, bins=bins, weights=np.full(x_mm.size, 100.0 / x_mm.size), color="tab:blue")
    if travel_max_m:
        ax.axvline(travel_max_m * 1e3, color="k", ls="--", lw=1, label=f"full travel {travel_max_m * 1e3:.0f} mm")
        ax.legend()
    ax.set(xlabel="fork travel [mm]", ylabel="time [%]", title=f"Travel histogram{suffix}")
    ax.text(0.98, 0.95, f"mean {x_mm.mean():.1f} mm\nmax {x_mm.max():.1f} mm", transform=ax.transAxes,
            ha="right", va="top")
    fig.tight_layout()
    outputs.save_figure(fig, paths[0], dpi=DPI)

    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    vmax = max(float(np.abs(v_mm).max()), 1.5 * split_mm)
    edges = np.linspace(-vmax, vmax, 81)
    weights = np.full(v_mm.size, 100.0 / v_mm.size)
    ax.hist(v_mm[v_mm > 0], bins=edges, weights=weights[v_mm > 0], color="tab:red", label="compression")
    ax.hist(v_mm[v_mm < 0], bins=edges, weights=weights[v_mm < 0], color="tab:green", label="rebound")
    for s in (-split_mm, split_mm):
        ax.axvline(s, color="k", ls="--", lw=1)
    z = velocity_zones(v, split_m_s)
    ax.text(0.02, 0.95, f"HSR {100 * z['high_speed_rebound']:.1f}%\nLSR {100 * z['low_speed_rebound']:.1f}%",
            transform=ax.transAxes, va="top")
    ax.text(0.98, 0.95, f"HSC {100 * z['high_speed_compression']:.1f}%\nLSC {100 * z['low_speed_compression']:.1f}%",
            transform=ax.transAxes, va="top", ha="right")
    ax.set(xlabel=f"shaft velocity [mm/s] (compression > 0; low/high-speed split at +/-{split_mm:.0f} mm/s)",
           ylabel="time [%]", title=f"Shaft velocity histogram{suffix}")
    ax.legend(loc="center right")
    fig.tight_layout()
    outputs.save_figure(fig, paths[1], dpi=DPI)

    outputs.save_figure(traces_figure(t, x, v, split_m_s=split_m_s, title=title), paths[2], dpi=DPI)

    f, amp = travel_spectrum(t, x)
    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.semilogy(f[1:], np.maximum(amp[1:] * 1e3, 1e-9), lw=0.8)
    ax.set(xlabel="frequency [Hz]", ylabel="travel amplitude [mm]", title=f"Travel spectrum (FFT){suffix}",
           xlim=(0, min(50.0, float(f[-1]))))
    fig.tight_layout()
    outputs.save_figure(fig, paths[3], dpi=DPI)
    return paths


def traces_figure(t_s, travel_m, rate_m_s, *, split_m_s: float = HIGH_SPEED_SPLIT_M_S, title: str = ""):
    """traces.png: travel with the spans the fork was still shaded, and shaft velocity with the
    low/high-speed split; every line and shade in a legend."""
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(travel_m, dtype=np.float64)
    split_mm = split_m_s * 1e3
    fig = _figure(figsize=(10, 5.5))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    a1.plot(t, x * 1e3, lw=0.7)
    _shade_locked(a1, t, x)
    a1.set(ylabel="travel [mm]", title=f"Fork traces{' -- ' + title if title else ''}")
    a2.plot(t, np.asarray(rate_m_s, dtype=np.float64) * 1e3, lw=0.5, color="tab:purple")
    for k, s in enumerate((-split_mm, split_mm)):
        a2.axhline(s, color="k", ls="--", lw=0.8,
                   label=f"low/high-speed split +/-{split_mm:.0f} mm/s" if k == 0 else None)
    a2.legend(loc="upper right", fontsize=8)
    a2.set(xlabel="time [s]", ylabel="shaft velocity [mm/s]")
    fig.tight_layout()
    return fig


def locked_spans(t_s, travel_m) -> list[tuple[float, float]]:
    """(start, end) times of the spans in which the fork was still (did not move, by the one rule,
    forksim.metrics.events.locked_out)."""
    from forksim.metrics.events import locked_out

    t = np.asarray(t_s, dtype=np.float64)
    m = locked_out(t, travel_m)
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(np.flatnonzero(edges > 0), np.flatnonzero(edges < 0))]


def _shade_locked(ax, t, travel_m) -> None:
    from forksim.metrics.events import STILL_RULE

    spans = locked_spans(t, travel_m)
    for k, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color="tab:grey", alpha=0.2, lw=0, label=STILL_RULE if k == 0 else None)
    if spans:
        ax.legend(loc="upper right", fontsize=8)


# --- Sufni's reading of the ride ----------------------------------------------------------------------
def _bars(ax, edges, pct, **kw):
    ax.bar(edges[:-1], pct, width=np.diff(edges), align="edge", edgecolor="white", lw=0.4, **kw)


def _band_text(ax, bands: dict, split: float) -> None:
    ax.text(0.02, 0.95, f"HSR {bands['high_speed_rebound_pct']:.1f}%\nLSR {bands['low_speed_rebound_pct']:.1f}%",
            transform=ax.transAxes, va="top")
    ax.text(0.98, 0.95, f"HSC {bands['high_speed_compression_pct']:.1f}%\nLSC "
            f"{bands['low_speed_compression_pct']:.1f}%\nsplit +/-{split:g} mm/s",
            transform=ax.transAxes, va="top", ha="right")


def plot_sufni(analysis, agreement: dict, t_s, out_dir, *, title: str = "") -> list[pathlib.Path]:
    """Write the four PNGs of SUFNI_FILES: Sufni's histograms and spectrum of the ride, and its
    airtimes and bottom-outs over forksim's (agreement from forksim.replay.sufni_ride)."""
    from forksim.replay import sufni as S

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f for f in SUFNI_FILES]
    suffix = f" -- {title}" if title else ""
    a = analysis

    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    _bars(ax, a.travel_edges, a.travel_pct, color="tab:blue")
    ax.axvspan(a.max_travel_mm - S.BOTTOM_OUT_MM, a.max_travel_mm, color="tab:red", alpha=0.2,
               label=f"bottom-out zone (last {S.BOTTOM_OUT_MM:g} mm)")
    ax.set(xlabel="fork travel [mm] (axial; Sufni with head angle 90 deg)",
           ylabel="compression + rebound samples [%]",
           title=f"Sufni travel histogram ({S.TRAVEL_BINS} bins, strokes only){suffix}")
    ax.legend(loc="upper right")
    fig.tight_layout()
    outputs.save_figure(fig, paths[0], dpi=DPI)

    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    centres = 0.5 * (a.velocity_edges[:-1] + a.velocity_edges[1:])
    colors = np.where(centres >= 0, "tab:red", "tab:green")
    ax.bar(a.velocity_edges[:-1], a.velocity_pct, width=np.diff(a.velocity_edges), align="edge", color=colors,
           edgecolor="white", lw=0.4)
    for s in (-a.split_mm_s, a.split_mm_s):
        ax.axvline(s, color="k", ls="--", lw=1)
    _band_text(ax, a.bands, a.split_mm_s)
    ax.set(xlabel=f"velocity [mm/s] (Savitzky-Golay, {S.SG_WINDOW_S * 1e3:g} ms cubic; compression > 0)",
           ylabel="compression + rebound samples [%]",
           title=f"Sufni velocity histogram ({S.VELOCITY_STEP_MM_S:g} mm/s bins){suffix}")
    fig.tight_layout()
    outputs.save_figure(fig, paths[1], dpi=DPI)

    fig = _figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.plot(a.spectrum_hz, a.spectrum_mm2, lw=0.9, color="tab:purple")
    ax.set(xlabel="frequency [Hz]", ylabel="|FFT(travel - mean)|^2 [mm^2]", xlim=(0, S.FFT_MAX_HZ),
           title=f"Sufni travel spectrum (no window, >= {S.FFT_MIN_DURATION_S:g} s padded){suffix}")
    fig.tight_layout()
    outputs.save_figure(fig, paths[2], dpi=DPI)

    t = np.asarray(t_s, dtype=np.float64)
    fig = _figure(figsize=(10, 4.2))
    ax = fig.subplots()
    ax.plot(t, a.travel_mm, lw=0.7, color="0.3", label="fork travel")
    for k, (s, e) in enumerate(a.airtimes):
        ax.axvspan(t[0] + s, t[0] + e, ymin=0.5, ymax=1.0, color="tab:orange", alpha=0.35,
                   label="airtime (Sufni: travel)" if k == 0 else None)
    for k, (s, e) in enumerate(agreement.get("forksim_airtime_spans", [])):
        ax.axvspan(s, e, ymin=0.0, ymax=0.5, color="tab:blue", alpha=0.3,
                   label="airtime (forksim: tyre forces)" if k == 0 else None)
    if a.bottom_out_at:
        ax.plot(t[a.bottom_out_at], a.travel_mm[a.bottom_out_at], "v", color="tab:orange", ms=8,
                label="bottom-out (Sufni)")
    fb = agreement.get("forksim_bottom_out_times", [])
    if len(fb):
        ax.plot(fb, np.full(len(fb), a.max_travel_mm), "x", color="tab:blue", ms=9, mew=2,
                label="bottom-out (forksim)")
    ax.axhline(a.max_travel_mm, color="k", ls="--", lw=0.8, label=f"full travel {a.max_travel_mm:g} mm")
    air, bo = agreement["airtime"], agreement["bottom_outs"]
    # headroom above full travel for the counts, so their text crosses no line
    ax.set(xlabel="time [s]", ylabel="travel [mm]", ylim=(0, a.max_travel_mm * SUFNI_EVENTS_HEADROOM),
           title=f"Sufni's airtimes and bottom-outs beside forksim's{suffix}")
    ax.text(0.01, 0.97, f"airtime: forksim {air.get('forksim_s') or 0:.2f} s in {air.get('forksim_count') or 0}, "
            f"Sufni {air['sufni_s']:.2f} s in {air['sufni_count']}\n"
            f"bottom-outs: forksim {bo['forksim']}, Sufni {bo['sufni']}",
            transform=ax.transAxes, va="top", fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    outputs.save_figure(fig, paths[3], dpi=DPI)
    return paths


def plot_against(comparison, out_path, *, title: str = "") -> pathlib.Path:
    """Simulated and measured side by side: travel and velocity histograms, spectra, the figures."""
    from forksim.replay import sufni as S
    from forksim.replay.against import travels_text

    c = comparison
    out = pathlib.Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = _figure(figsize=(12, 8))
    (a1, a2), (a3, a4) = fig.subplots(2, 2)
    # each trace's bins span its own fork's full travel (forksim.replay.against.compare)
    for a, color, label, offset in ((c.simulated, "tab:blue", "simulated", 0.0),
                                    (c.measured, "tab:orange", "measured", 0.5)):
        w = np.diff(a.travel_edges)
        a1.bar(a.travel_edges[:-1] + w * offset, a.travel_pct, width=w * 0.45, align="edge", color=color,
               label=label)
        a1.axvline(a.max_travel_mm, color=color, ls="--", lw=1,
                   label=f"{label} full travel {a.max_travel_mm:g} mm")
    a1.set(xlabel="fork travel [mm]", ylabel="stroke samples [%]", title="Travel histograms (Sufni)",
           xlim=(0.0, 1.02 * max(c.simulated.max_travel_mm, c.measured.max_travel_mm)))
    a1.legend(fontsize=8)
    e = c.velocity_edges
    wv = np.diff(e)
    a2.bar(e[:-1], c.simulated_velocity_pct, width=wv * 0.45, align="edge", color="tab:blue", label="simulated")
    a2.bar(e[:-1] + wv * 0.5, c.measured_velocity_pct, width=wv * 0.45, align="edge", color="tab:orange",
           label="measured")
    for s in (-c.simulated.split_mm_s, c.simulated.split_mm_s):
        a2.axvline(s, color="k", ls="--", lw=1)
    a2.set(xlabel="velocity [mm/s] (compression > 0)", ylabel="stroke samples [%]",
           title="Velocity histograms (Sufni)")
    a2.legend()
    for a, color, label in ((c.simulated, "tab:blue", "simulated"), (c.measured, "tab:orange", "measured")):
        peak = float(a.spectrum_mm2.max()) or 1.0
        a3.plot(a.spectrum_hz, a.spectrum_mm2 / peak, color=color, lw=0.9, label=label)
    a3.set(xlabel="frequency [Hz]", ylabel="travel power / its peak", xlim=(0, S.FFT_MAX_HZ),
           title="Travel spectra (Sufni)")
    a3.legend()
    a4.axis("off")
    labels = {"median_travel_mm": "median travel [mm]", "p95_travel_mm": "95th pct travel [mm]",
              "high_speed_compression_pct": "high-speed compression [%]",
              "bottom_outs_per_min": "bottom-outs / min"}
    rows = [[labels[k], f"{f['simulated']:.2f}", f"{f['measured']:.2f}", f"{f['difference']:+.2f}"]
            for k, f in c.figures.items()]
    # the row labels' column as wide as the three figures' together, so the labels stay inside it
    table = a4.table(cellText=rows, colLabels=["", "simulated", "measured", "meas - sim"], loc="center",
                     colWidths=[0.40, 0.20, 0.20, 0.20], cellLoc="right")
    table.auto_set_font_size(False)
    table.set_fontsize(10)
    table.scale(1.0, 1.8)
    for (row, col), cell in table.get_celld().items():
        if col == 0:
            cell.set_text_props(ha="left")
            cell.PAD = 0.03
    a4.set_title(f"both at {c.fs_hz:g} Hz, split {c.simulated.split_mm_s:g} mm/s\n{travels_text(c)}", fontsize=10)
    fig.suptitle(f"Simulated against measured{' -- ' + title if title else ''}\nmeasured: {c.measured_source}",
                 fontsize=10)
    fig.tight_layout()
    outputs.save_figure(fig, out, dpi=DPI)
    return out
