"""Sweep plots: each metric against each parameter (one figure per scenario), and the Pareto front.

The Pareto figure shows every pair of objectives (a 2-D projection of the
front); the non-dominated designs (on all objectives at once) are drawn in red,
dominated ones in grey, infeasible ones (a constraint fails) hollow, and the
references as labelled stars.
"""

from __future__ import annotations

import itertools
import math
import pathlib
import re
from typing import Any, Sequence

import numpy as np

from forksim import outputs
from forksim.sweep.cases import Case


#: Reference markers: no red and no grey, which mark the front and the dominated designs.
_REF_COLOURS = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:cyan", "tab:olive")


def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _num(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return math.nan
    return float(v)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def metric_plot_name(scenario: str) -> str:
    """The file name of a scenario's metric plot (metric_plots), in the sweep's folder."""
    return f"metrics_{_safe(scenario)}.png"


#: Chosen: at most this many panels across when a sweep varies one parameter (its metrics then
#: wrap into rows), so a sweep of ~30 metrics reads on a screen instead of as a 5 m strip.
WRAP_COLUMNS = 4


def panel_grid(n_metrics: int, n_params: int) -> tuple[int, int]:
    """(rows, columns) of a metric plot: one row per metric and a column per parameter, except
    for one parameter, whose metrics wrap into rows of up to WRAP_COLUMNS panels."""
    if n_params == 1:
        cols = min(WRAP_COLUMNS, n_metrics)
        return math.ceil(n_metrics / cols), cols
    return n_metrics, n_params


def metric_plots(out_dir: pathlib.Path, param_paths: Sequence[str], metrics: Sequence[str], cases: Sequence[Case],
                 results: dict[str, dict[str, Any]]) -> list[pathlib.Path]:
    """metrics_<scenario>.png: rows = metrics, columns = parameters (one parameter: its metrics
    wrapped, panel_grid); references as dashed lines."""
    if not param_paths:
        return []
    plt = _mpl()
    out = []
    for scen in dict.fromkeys(c.scenario for c in cases):
        sc = [c for c in cases if c.scenario == scen]
        val = {c.index: results.get(c.hash, {}).get("metrics", {}) for c in sc}
        shown = [m for m in metrics if any(math.isfinite(_num(val[c.index].get(m))) for c in sc)]
        if not shown:
            continue
        rows, cols = panel_grid(len(shown), len(param_paths))
        wrapped = len(param_paths) == 1
        # constrained layout keeps the title clear of the top row's panels at any height
        fig, axes = plt.subplots(rows, cols, squeeze=False, layout="constrained",
                                 figsize=(3.0 * cols + 0.6, 2.1 * rows + 0.6))
        for ax in axes.flat[len(shown) * len(param_paths):]:
            ax.set_visible(False)
        pts = [c for c in sc if c.reference is None]
        refs = [c for c in sc if c.reference is not None]
        for i, m in enumerate(shown):
            for j, p in enumerate(param_paths):
                ax = axes[divmod(i, cols)] if wrapped else axes[i, j]
                xs = [_num(c.params.get(p)) for c in pts]
                ys = [_num(val[c.index].get(m)) for c in pts]
                if all(math.isnan(x) for x in xs):   # a categorical parameter: plot by value index
                    cats = list(dict.fromkeys(str(c.params.get(p)) for c in pts))
                    xs = [cats.index(str(c.params.get(p))) for c in pts]
                    ax.set_xticks(range(len(cats)), cats, fontsize=6)
                ax.plot(xs, ys, "o", ms=3, color="tab:blue")
                for k, name in enumerate(dict.fromkeys(c.reference for c in refs)):
                    rv = [_num(val[c.index].get(m)) for c in refs if c.reference == name]
                    rv = [v for v in rv if math.isfinite(v)]
                    if rv:
                        ax.axhline(float(np.mean(rv)), ls="--", lw=1, color=_REF_COLOURS[k % len(_REF_COLOURS)],
                                   label=name)
                if wrapped:
                    ax.set_title(m, fontsize=7)
                    ax.set_xlabel(p, fontsize=7)
                else:
                    if i == len(shown) - 1:
                        ax.set_xlabel(p, fontsize=7)
                    if j == 0:
                        ax.set_ylabel(m, fontsize=7)
                ax.tick_params(labelsize=6)
                if i == 0 and j == 0 and refs:
                    ax.legend(fontsize=6)
        fig.suptitle(f"scenario {scen}: metrics against parameters", fontsize=9)
        path = out_dir / metric_plot_name(scen)
        outputs.save_figure(fig, path, dpi=90)
        plt.close(fig)
        out.append(path)
    return out


def pareto_plot(out_dir: pathlib.Path, header: list[str], rows: list[list[Any]], objective_labels: Sequence[str]
                ) -> pathlib.Path | None:
    """pareto.png: every pair of objectives; non-dominated designs highlighted."""
    if len(objective_labels) < 2:
        return None
    plt = _mpl()
    col = {h: i for i, h in enumerate(header)}
    pairs = list(itertools.combinations(objective_labels, 2))
    fig, axes = plt.subplots(1, len(pairs), squeeze=False, figsize=(4.2 * len(pairs), 3.8))
    pts = [r for r in rows if r[col["reference"]] is None]
    refs = [r for r in rows if r[col["reference"]] is not None]
    for ax, (a, b) in zip(axes[0], pairs):
        for on, color, label in ((False, "0.6", "dominated"), (True, "tab:red", "non-dominated")):
            for feas, face in ((True, color), (False, "none")):
                sel = [r for r in pts if bool(r[col["pareto"]]) == on and bool(r[col["feasible"]]) == feas]
                if sel:
                    ax.scatter([_num(r[col[a]]) for r in sel], [_num(r[col[b]]) for r in sel], s=22,
                               facecolors=face, edgecolors=color,
                               label=f"{label}{'' if feas else ', infeasible'}", zorder=3 if on else 2)
        for k, r in enumerate(refs):
            ax.scatter([_num(r[col[a]])], [_num(r[col[b]])], marker="*", s=110, color=_REF_COLOURS[k % len(_REF_COLOURS)],
                       label=f"ref {r[col['reference']]}", zorder=4)
        ax.set_xlabel(a, fontsize=8)
        ax.set_ylabel(b, fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=6)
    fig.suptitle("Pareto front (2-D projections; red = not dominated on all objectives)", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = out_dir / "pareto.png"
    outputs.save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path
