"""A ride's telemetry: the row buffers the step kernels fill and the channels they become."""

from __future__ import annotations

import numpy as np

from forksim.bike import kernel as kn
from forksim.fork.coupling import FORK_FIELDS  # noqa: F401  (the /fork fields, as the coupling writes a row)


def make_telemetry(kt, fork_t, dmp_t, state_names, t_kernel_ns, t_fork_ns, n):
    """Telemetry dict topic -> field -> array (each topic also has t_s), first n rows.

    The field arrays are read-only column views of the ride's row buffers, not copies: copying
    ~70 columns cost ~25 ms per simulated minute, 2 % of a ride. np.ascontiguousarray() one
    where a contiguous or writable array is needed."""
    tk = t_kernel_ns[:n] * 1e-9
    tf = t_fork_ns[:n] * 1e-9
    tk.flags.writeable = tf.flags.writeable = False
    out: dict[str, dict[str, np.ndarray]] = {}

    def columns(rows, fields, k0, t):
        ch = {}
        for i, f in enumerate(fields):
            col = rows[:n, k0 + i]
            col.flags.writeable = False
            ch[f] = col
        ch["t_s"] = t
        return ch

    for topic, fields, k0 in (("/tire", kn.TIRE_FIELDS, kn.K_TIRE), ("/bike", kn.BIKE_FIELDS, kn.K_BIKE),
                              ("/rider", kn.RIDER_FIELDS, kn.K_RIDER), ("/rider_accel", kn.ACCEL_FIELDS, kn.K_ACCEL),
                              ("/energy", kn.ENERGY_FIELDS, kn.K_ENERGY)):
        out[topic] = columns(kt, fields, k0, tk)
    out["/fork"] = columns(fork_t, FORK_FIELDS, 0, tf)
    out["/damper"] = columns(dmp_t, state_names, 0, tf)
    return out


#: Steps per row of the logged /energy channel (a 10 ms window at the default 1 ms step). The
#: budget needs only the works summed over a window and the state at its ends, so the log holds
#: each window's works summed and its state at the window's start: a tenth of the bytes of the
#: per-step rows (~0.2 us a step of logging, benchmarks/bench_ride.py), the same budget.
ENERGY_WINDOW_STEPS = 10


def energy_windows(t_ns: np.ndarray, rows: np.ndarray, first: int = 0,
                   steps: int = ENERGY_WINDOW_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """The /energy channel as the log holds it: (t_ns, rows) of one row per window of `steps`
    steps, from per-step rows (n, len(ENERGY_FIELDS)) whose first row is step `first` (a multiple
    of `steps`). Each window's row is stamped with its first step's time and holds the state
    (ENERGY_STATE_FIELDS) at its start and the works (ENERGY_WORK_FIELDS) summed over its steps,
    in step order; a last window of fewer steps sums those it has. Used by the log and by
    `replay --verify` (forksim.replay.logged), so the two agree to the bit."""
    if first % steps:
        raise ValueError(f"energy_windows: first step {first} is not a multiple of {steps}")
    n, k = rows.shape
    starts = np.arange(0, n, steps)
    out = np.empty((starts.size, k))
    ns = len(kn.ENERGY_STATE_FIELDS)
    out[:, :ns] = rows[starts, :ns]
    whole = n // steps
    # works of the whole windows as (window, step, field): summed step by step, in step order
    works = np.ascontiguousarray(rows[:whole * steps, ns:]).reshape(whole, steps, k - ns)
    acc = works[:, 0].copy()
    for j in range(1, steps):
        acc += works[:, j]
    out[:whole, ns:] = acc
    if whole < starts.size:              # a last window of fewer steps: the same order
        tail = rows[whole * steps:, ns:]
        last = tail[0].copy()
        for j in range(1, tail.shape[0]):
            last += tail[j]
        out[whole, ns:] = last
    return np.asarray(t_ns)[starts], out
