"""Fig. 9 of the paper, redrawn from a `PaperRun`: time histories, F-D / F-V loops, F/v vs v."""

from __future__ import annotations

import pathlib

import numpy as np

from forksim import outputs
from forksim.damper.model import IV_M, IX_M, IX_S


def equivalent_damping(run, min_velocity_fraction: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(v, F_m / v) over the samples whose |v| exceeds a fraction of the peak (the paper drops
    the near-zero-velocity points as transients)."""
    v = run.y[:, IV_M]
    keep = np.abs(v) > min_velocity_fraction * np.max(np.abs(v))
    return v[keep], run.force_n[keep] / v[keep]


def plot_fig9(run, path: str | pathlib.Path, title: str = "") -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, f, y = run.t_s, run.force_n, run.y
    x, v, xs = y[:, IX_M], y[:, IV_M], y[:, IX_S]

    def nrm(a):
        m = np.max(np.abs(a))
        return a / m if m > 0 else a

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6))
    ax[0].plot(t, nrm(f), label=f"F_m (max {f.max():.1f} N)")
    ax[0].plot(t, nrm(x), label=f"x_m (max {x.max() * 1e3:.2f} mm)")
    ax[0].plot(t, nrm(xs), "--", label=f"x_s (max {xs.max() * 1e3:.2f} mm)")
    ax[0].plot(t, nrm(v), ":", label=f"x_m' (max {v.max():.3f} m/s)")
    ax[0].set(xlabel="t [s]", ylabel="normalized", title="(a) time histories")
    ax[0].legend(fontsize=8, loc="lower left")
    ax[1].plot(nrm(x), nrm(f), label="F_m - D")
    ax[1].plot(nrm(v), nrm(f), label="F_m - V")
    ax[1].set(xlabel="normalized displacement / velocity", ylabel="normalized F_m", title="(b) F-D and F-V")
    ax[1].legend(fontsize=8)
    vv, c = equivalent_damping(run)
    ax[2].plot(vv, c, ".", ms=2)
    ax[2].set(xlabel="x_m' [m/s]", ylabel="F_m / x_m' [N s/m]", title="(c) equivalent damping")
    if c.size:
        ax[2].set_ylim(np.percentile(c, 1) - 100, np.percentile(c, 99) + 100)
    else:   # a run too short for the piston to move (--cycles 1e-4: one sample at rest)
        ax[2].text(0.5, 0.5, "n/a: the piston never moved", ha="center", va="center",
                   transform=ax[2].transAxes)
    for a in ax:
        a.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    outputs.save_figure(fig, p, dpi=110)
    plt.close(fig)
    return p
