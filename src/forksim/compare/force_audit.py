"""The peak axial fork force's audit: a force balance on the fork's lower leg, over the samples a
metric reads (the whole window, or one event kind's windows).

The balance (forksim.metrics.energy.axial_force_balance_n) is the tyre's force along the slide
axis less the leg's mass (lowers and front wheel) times its acceleration, from the hub's
velocity, step by step: independent of the fork's own model. It measures the force over each
step, the force the coupling applied; a peak metric is the largest of the /fork rows' samples at
the steps' ends. Where the coupling applies a damper's force as the mean of its step's start and
end (forksim.fork.coupling.trapezoid), a sample exceeds that step's force by half the damper's
change over the step, the balance's resolution (forksim.metrics.energy.applied_axial_force_n):
the tolerance is FORCE_BALANCE_TOLERANCE of the value plus that resolution, the largest beside
the peak's sample (0 for the other dampers). At a spike about a step wide (a locked column's hit
at 1 ms) the resolution is wide, and the convergence table says how well the step resolves it.
"""

from __future__ import annotations

import numpy as np

from forksim.compare.energy_signals import FORCE_APPLIED, FORCE_BALANCE
from forksim.compare.registry import Audit
from forksim.compare.signals import Signals
from forksim.metrics.measures import peak_abs

#: The force balance's peak may differ from the metric by this fraction (chosen: 3 %, the margin a
#: fork designer's load case tolerates), beyond the step's resolution (module docstring).
FORCE_BALANCE_TOLERANCE = 0.03

METHOD = "force balance on the lower leg: tyre force less m a, along the axis (within 3 % plus the step's resolution)"


def force_audit(metric: str, s: Signals, value: float, mask: np.ndarray | None = None) -> Audit | None:
    """The audit of `metric`, the peak axial force `value` over the samples `mask` selects (all:
    None), against the balance's peak over the same samples (module docstring). None where the
    ride has no balance (a log from before it) or the mask selects none of it."""
    bal = s.extra.get(FORCE_BALANCE)
    applied = s.extra.get(FORCE_APPLIED)
    if bal is None or applied is None:
        return None
    sel = np.ones(len(s.t_s), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    bal = np.asarray(bal, dtype=float)[sel]
    if not np.any(np.isfinite(bal)):
        return None
    # read as the metric is; the balance's undefined samples (its first, a difference of the
    # hub's velocity) hold no peak
    independent = peak_abs(np.nan_to_num(bal, nan=0.0))
    force = np.asarray(s.fork_force_n, dtype=float)[sel]
    gap = np.abs(force - np.asarray(applied, dtype=float)[sel])
    i = int(np.argmax(np.abs(force)))
    resolution = float(np.max(np.nan_to_num(gap[max(i - 1, 0):i + 2], nan=0.0)))
    return Audit(metric, METHOD, value, independent, FORCE_BALANCE_TOLERANCE * abs(value) + resolution)
