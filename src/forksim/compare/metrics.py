"""The comparison's metrics: a registry of definitions, each with its audit.

A metric is one `Metric`: its key (in RunRecord.metrics and results.json), a label and
unit for the report, which way is better ("lower", "higher", or None: reported, not
judged), `compute(window) -> float | None` (None: does not apply to this ride, e.g.
pedalling loss when coasting), and optionally `audit(window, value) -> Audit | None`: the
same quantity computed independently (another route to the same number: an energy or
force balance, another integration), so a metric is checked on every ride, not only
against itself. The suite runs every audit and the report lists the ones that fail.

Adding a metric is one definition:

    register(Metric("sag_spread_mm", "travel spread while pedalling", "mm", None,
                    compute=my_spread, audit=my_spread_check), after="bob_mm")

(forksim.compare.energy_metrics registers the whole-system pedalling cost this way.)

`compute` and `audit` read only a `Window` (the ride's `Signals` over the metric window,
and what the scenario asks), so they can be tested on analytic signals. Definitions and
reasons: docs/compare.md.
"""
from __future__ import annotations

import math

import numpy as np

from forksim.compare.force_audit import FORCE_BALANCE_TOLERANCE, force_audit  # noqa: F401 (the tolerance: its API)
from forksim.compare.registry import (Audit, Metric, Window, register, registered,  # noqa: F401 (the API)
                                      registered_keys)
from forksim.errors import ParameterError


# ---- the definitions -----------------------------------------------------------------------------

def _pedalling(w: Window):
    """Pedalling loss over whole crank revolutions, or None when the ride does not pedal."""
    from forksim.metrics import measures as M

    s = w.signals
    if not (w.pedalling and s.crank_angle_rad is not None and s.rider_power_w is not None):
        return None
    return M.pedalling_loss(s.t_s, s.damper_force_n, s.rate_m_s, s.crank_angle_rad, float(np.mean(s.rider_power_w)))


def _rider_power(w: Window):
    s = w.signals
    return float(np.mean(s.rider_power_w)) if (w.pedalling and s.rider_power_w is not None) else None


def _pedal_loss_j(w: Window):
    loss = _pedalling(w)
    return None if loss is None else loss.energy_per_rev_j


def _pedal_loss_pct(w: Window):
    loss = _pedalling(w)
    return None if loss is None else loss.percent_of_rider_power


def _audit_pedal_loss(w: Window, value: float) -> Audit | None:
    """The damper's work as the ride applies it, step by step: each step's force (the damper's
    force at the step's end, as the implicit coupling uses it) times the step's displacement from
    the travel channel, sum F_k (x_k - x_k-1), over the same whole revolutions, instead of the
    trapezoid of F v over time from the rate channel."""
    s = w.signals
    crank = np.unwrap(s.crank_angle_rad)
    turns = np.abs(crank - crank[0]) / (2 * np.pi)
    whole = int(np.floor(turns[-1] + 1e-9))
    end = int(np.searchsorted(turns, whole - 1e-9)) + 1
    f, x = s.damper_force_n[:end], s.travel_m[:end]
    work = float(np.sum(f[1:] * np.diff(x)))
    independent = work / float(turns[end - 1])
    # the two sums differ by half a step's work at each end and by O(dt) on a smooth motion: 2 % or
    # 5 mJ per revolution, chosen
    return Audit("pedal_loss_j_per_rev", "sum of F_k dx_k over the travel channel", value, independent,
                 max(0.02 * abs(value), 5e-3))


def _bob_mm(w: Window):
    from forksim.metrics import measures as M

    s = w.signals
    if not (w.pedalling and s.crank_angle_rad is not None):
        return None
    return 1e3 * M.bob_m(s.travel_m, s.crank_angle_rad)


def _wk(attr: str, kind: str):
    def compute(w: Window):
        from forksim.metrics import iso2631

        a = getattr(w.signals, attr)
        fs = w.signals.fs_hz
        return iso2631.weighted_rms(a, fs) if kind == "rms" else iso2631.vdv(a, fs)
    return compute


def _peak_bar_accel(w: Window):
    from forksim.compare.event_metrics import ride_peak_accel

    return ride_peak_accel(w.signals)          # CFC 60, gravity removed; None where events own the peaks


def _peak_fork_force(w: Window):
    from forksim.metrics import measures as M

    return M.peak_abs(w.signals.fork_force_n)


def _audit_peak_fork_force(w: Window, value: float) -> Audit | None:
    """The whole window's peak axial force against the force balance on the lower leg
    (forksim.compare.force_audit)."""
    return force_audit("peak_fork_force_n", w.signals, value)


def _peak_pressure(w: Window):
    p = w.signals.damper_pressures_pa
    return 1e-6 * max(float(np.max(v)) for v in p.values()) if p else None


def _travel_used(w: Window):
    from forksim.metrics import measures as M

    return 100.0 * M.travel_used_fraction(w.signals.travel_m, w.signals.travel_max_m)


def _bottom_outs(w: Window):
    from forksim.metrics import events as ev

    return float(ev.bottom_outs(w.signals.travel_m, w.signals.travel_max_m))


def _fn_variation(w: Window):
    from forksim.metrics import measures as M

    fn = w.signals.front_fn_n
    on_ground = fn >= 1.0
    return M.normal_force_variation(fn[on_ground]) if np.count_nonzero(on_ground) > 10 else None


def _airborne(w: Window):
    from forksim.metrics import measures as M

    return M.airborne_time_s(w.signals.t_s, w.signals.front_fn_n)


def _fraction(attr: str):
    def compute(w: Window):
        from forksim.metrics import events as ev
        from forksim.metrics import measures as M

        flag = getattr(w.signals, attr)
        return None if flag is None else 100.0 * M.fraction_true(w.signals.t_s, ev.flag(flag))
    return compute


for _m in (
    Metric("rider_power_w", "rider power (mean)", "W", None, _rider_power),
    Metric("pedal_loss_j_per_rev", "damper-only pedalling loss per crank rev", "J", None, _pedal_loss_j,
           _audit_pedal_loss),
    Metric("pedal_loss_pct", "damper-only pedalling loss, % of rider power", "%", None, _pedal_loss_pct),
    Metric("bob_mm", "bob (median p2p travel per rev)", "mm", "lower", _bob_mm),
    Metric("torso_wk_rms_m_s2", "torso Wk RMS accel", "m/s^2", "lower", _wk("torso_az_m_s2", "rms")),
    Metric("torso_vdv_m_s175", "torso VDV", "m/s^1.75", "lower", _wk("torso_az_m_s2", "vdv")),
    Metric("hands_wk_rms_m_s2", "hands Wk RMS accel", "m/s^2", "lower", _wk("hands_az_m_s2", "rms")),
    Metric("hands_vdv_m_s175", "hands VDV", "m/s^1.75", "lower", _wk("hands_az_m_s2", "vdv")),
    Metric("peak_bar_accel_m_s2", "peak handlebar accel (CFC 60, courses without events)", "m/s^2", "lower",
           _peak_bar_accel),
    Metric("peak_fork_force_n", "peak axial fork force", "N", "lower", _peak_fork_force, _audit_peak_fork_force),
    Metric("peak_damper_pressure_mpa", "peak damper pressure", "MPa", "lower", _peak_pressure),
    Metric("travel_used_pct", "travel used", "%", None, _travel_used),
    Metric("bottom_outs", "bottom-outs", "", "lower", _bottom_outs, fmt=".0f"),
    Metric("front_fn_variation", "front normal-force variation (RMS/mean)", "", "lower", _fn_variation),
    Metric("airborne_s", "front wheel airborne", "s", None, _airborne),
    Metric("lock_valve_pct", "time with the lockout valve shut (flag)", "%", None, _fraction("locked_out")),
    Metric("qr_open_pct", "time with a QR (or blow-off) valve open", "%", None, _fraction("qr_open")),
):
    register(_m)
del _m

# The metrics defined in their own modules, added here in one fixed order (not on their import, so the
# report's order does not depend on which module a caller imported first).
from forksim.compare import energy_metrics, event_metrics, motion_metrics  # noqa: E402

for _module in (energy_metrics, event_metrics, motion_metrics):
    _module.register_metrics()
del _module


# ---- the complete registry -----------------------------------------------------------------------

def all_metrics() -> tuple[Metric, ...]:
    """Every registered metric, in report order."""
    return registered()


def metric_keys() -> tuple[str, ...]:
    return registered_keys()


def metric(key: str) -> Metric:
    for m in registered():
        if m.key == key:
            return m
    raise ParameterError(f"unknown metric '{key}'; known: {', '.join(metric_keys())}")


def ride_metrics(window: Window) -> tuple[dict[str, float | None], list[Audit]]:
    """Every registered metric of one ride window, and the audits of those that have one."""
    values: dict[str, float | None] = {}
    audits: list[Audit] = []
    for m in registered():
        v = m.compute(window)
        v = None if v is None or not math.isfinite(float(v)) else float(v)
        values[m.key] = v
        if v is not None and m.audit is not None:
            a = m.audit(window, v)
            if a is not None:
                audits.append(a)
    return values, audits

