"""Suspension metrics on telemetry arrays: pure numpy, SI in, SI out.

Each function takes plain arrays (time in s, travel in m, force in N, ...)
so it can be checked on analytic inputs; `forksim.compare.suite` maps a
ride's telemetry onto them. Definitions, with the reasons for each choice,
are in docs/compare.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forksim.errors import ParameterError


def _arr(name: str, x, n: int | None = None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ParameterError(f"{name} must be 1-D, got shape {a.shape}")
    if n is not None and a.size != n:
        raise ParameterError(f"{name} has {a.size} samples, expected {n} (same as t_s)")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} contains non-finite values")
    return a


def _time(t_s) -> np.ndarray:
    t = _arr("t_s", t_s)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ParameterError("t_s must hold >= 2 strictly increasing samples")
    return t


def damper_work_j(t_s, force_n, rate_m_s) -> float:
    """Work done on the damper, integral of force_n * rate_m_s dt (J, trapezoid).

    With force positive resisting compression and rate positive compressing,
    this is the energy the fork takes from the bike; over whole cycles its
    stored (gas) part cancels and what remains is dissipated.
    """
    t = _time(t_s)
    p = _arr("force_n", force_n, t.size) * _arr("rate_m_s", rate_m_s, t.size)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))


@dataclass(frozen=True)
class PedallingLoss:
    """Energy the fork dissipates while pedalling."""

    revolutions: float
    energy_per_rev_j: float
    rider_energy_per_rev_j: float
    percent_of_rider_power: float
    mean_power_w: float  # mean power into the fork


def pedalling_loss(t_s, force_n, rate_m_s, crank_angle_rad, rider_power_w: float) -> PedallingLoss:
    """Fork energy per crank revolution and as a percentage of rider power.

    The window is cut to whole crank revolutions (from the unwrapped crank
    angle): bob is periodic with the crank, so over whole revolutions the
    fork returns to its starting travel and the energy a gas spring inside
    the damper stores and returns cancels, leaving what is dissipated. The
    rider's energy per revolution is rider_power_w * T / revolutions.
    """
    t = _time(t_s)
    crank = np.unwrap(_arr("crank_angle_rad", crank_angle_rad, t.size))
    f = _arr("force_n", force_n, t.size)
    v = _arr("rate_m_s", rate_m_s, t.size)
    if not (np.isfinite(rider_power_w) and rider_power_w > 0):
        raise ParameterError(f"rider_power_w must be > 0, got {rider_power_w}")
    turns = np.abs(crank - crank[0]) / (2 * np.pi)
    whole = int(np.floor(turns[-1] + 1e-9))
    if whole < 1:
        raise ParameterError(f"pedalling window holds {turns[-1]:.2f} crank revolutions, need >= 1")
    end = int(np.searchsorted(turns, whole - 1e-9)) + 1  # first sample at or past the last whole turn
    t, f, v, turns = t[:end], f[:end], v[:end], turns[:end]
    revs = float(turns[-1])
    work = damper_work_j(t, f, v)
    duration = t[-1] - t[0]
    rider_per_rev = rider_power_w * duration / revs
    return PedallingLoss(
        revolutions=float(revs),
        energy_per_rev_j=work / revs,
        rider_energy_per_rev_j=float(rider_per_rev),
        percent_of_rider_power=100.0 * work / (rider_power_w * duration),
        mean_power_w=work / duration,
    )


def per_revolution_p2p_m(travel_m, crank_angle_rad) -> np.ndarray:
    """Peak-to-peak fork travel within each complete crank revolution."""
    x = _arr("travel_m", travel_m)
    crank = np.unwrap(_arr("crank_angle_rad", crank_angle_rad, x.size))
    turns = np.abs(crank - crank[0]) / (2 * np.pi)
    rev = np.floor(turns + 1e-9).astype(int)  # 1e-9: a window of exactly N turns holds N
    out = []
    for k in range(int(rev.max())):  # the last, partial revolution is dropped
        seg = x[rev == k]
        if seg.size:
            out.append(seg.max() - seg.min())
    return np.asarray(out)


def bob_m(travel_m, crank_angle_rad) -> float:
    """Bob: median per-revolution peak-to-peak fork travel while pedalling (m).

    The median ignores the odd revolution with a terrain hit in it.
    """
    p2p = per_revolution_p2p_m(travel_m, crank_angle_rad)
    if p2p.size == 0:
        raise ParameterError("bob needs at least one complete crank revolution")
    return float(np.median(p2p))


def peak_abs(x) -> float:
    """max |x|, the largest sample: the peak of a raw signal (the fork's force, its travel), whose
    kinks (a valve cracking, the lock, the bumper) a parabola through three samples would overshoot
    (by 1.2 % on a landing's stop, where the force dips between two samples); a filtered, band-limited
    signal's peak is read between samples (peak_interpolated). The whole ride and each event window
    read a quantity the same way, so no window's peak can exceed the ride's."""
    a = _arr("signal", x)
    return float(np.max(np.abs(a))) if a.size else 0.0


def peak_interpolated(x) -> float:
    """max x of a sampled smooth signal, read at the vertex of the parabola through the largest
    sample and its neighbours (the sampled maximum of a peak that falls between two samples is low
    by up to (dt/2)^2 |x''| / 2: about 1 % at 1 ms on a filtered impact peak 3 ms wide, and the
    error shrinks with the step, so the sampled maximum moves with it). A maximum at either end of
    the record, or on a flat top (equal neighbours), is returned as sampled."""
    a = _arr("signal", x)
    if a.size == 0:
        return 0.0
    i = int(np.argmax(a))
    if i == 0 or i == a.size - 1:
        return float(a[i])
    y0, y1, y2 = float(a[i - 1]), float(a[i]), float(a[i + 1])
    curv = y0 - 2.0 * y1 + y2
    if curv >= 0.0 or y0 == y1 or y2 == y1:     # a flat top (a signal held at a stop): as sampled
        return y1
    return y1 - 0.125 * (y2 - y0) ** 2 / curv


def travel_used_fraction(travel_m, travel_max_m: float) -> float:
    """Largest travel reached (the largest sample, as every raw signal's peak: peak_abs), as a
    fraction of the fork's travel."""
    if not (np.isfinite(travel_max_m) and travel_max_m > 0):
        raise ParameterError(f"travel_max_m must be > 0, got {travel_max_m}")
    return float(np.max(_arr("travel_m", travel_m))) / travel_max_m


def normal_force_variation(normal_force_n) -> float:
    """RMS of the normal force's deviation from its mean, over its mean (-)."""
    f = _arr("normal_force_n", normal_force_n)
    m = f.mean()
    if m <= 0:
        raise ParameterError(f"mean normal force must be > 0, got {m}")
    return float(np.sqrt(np.mean((f - m) ** 2)) / m)


def time_true_s(t_s, mask) -> float:
    """Total time during which `mask` holds, each sample weighted by its step (s)."""
    t = _time(t_s)
    m = np.asarray(mask, dtype=bool)
    if m.shape != t.shape:
        raise ParameterError(f"mask has shape {m.shape}, expected {t.shape}")
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    return float(np.sum(dt[m]))


def airborne_time_s(t_s, normal_force_n, *, threshold_n: float = 1.0) -> float:
    """Time the wheel is off the ground: normal force below threshold_n (s)."""
    f = _arr("normal_force_n", normal_force_n)
    return time_true_s(t_s, f < threshold_n)


def fraction_true(t_s, mask) -> float:
    """Fraction of the window's time during which `mask` holds (-)."""
    t = _time(t_s)
    total = time_true_s(t, np.ones_like(t, dtype=bool))
    return time_true_s(t, mask) / total
