"""The log's /energy windows (forksim.bike.telemetry.energy_windows) against the per-step rows they
come from: the state at each window's start is the row's, each window's works are its steps'
works summed, so any budget over window boundaries is the per-step budget; and the windows do not
depend on how the rows are cut into passes (the log pump's)."""

from __future__ import annotations

import numpy as np
import pytest

from forksim.bike import kernel as kn
from forksim.bike.telemetry import ENERGY_WINDOW_STEPS, energy_windows

NS = len(kn.ENERGY_STATE_FIELDS)


def _rows(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return np.arange(n, dtype=np.int64) * 1_000_000, rng.normal(size=(n, len(kn.ENERGY_FIELDS))) * 10.0


@pytest.mark.parametrize("n", [1, 9, 10, 11, 1000, 1237])
def test_windows_hold_the_window_start_state_and_the_summed_works(n):
    t, rows = _rows(n)
    w = ENERGY_WINDOW_STEPS
    tw, win = energy_windows(t, rows)
    starts = np.arange(0, n, w)
    assert np.array_equal(tw, t[starts])
    assert np.array_equal(win[:, :NS], rows[starts, :NS])
    for k, a in enumerate(starts):
        np.testing.assert_allclose(win[k, NS:], rows[a:a + w, NS:].sum(axis=0), rtol=1e-13, atol=1e-12)
    # the invariant the budget stands on: the works over any run of whole windows
    np.testing.assert_allclose(win[:, NS:].sum(axis=0), rows[:, NS:].sum(axis=0), rtol=1e-12, atol=1e-10)


def test_windows_are_the_same_however_the_rows_are_cut():
    t, rows = _rows(3000, seed=2)
    whole = energy_windows(t, rows)[1]
    cuts = [0, 990, 2000, 2010, 3000]        # the pump's passes: multiples of the window
    parts = np.vstack([energy_windows(t[a:b], rows[a:b], a)[1] for a, b in zip(cuts, cuts[1:])])
    assert np.array_equal(parts, whole)      # bit for bit: the log and replay --verify agree


def test_a_pass_not_on_a_window_boundary_is_refused():
    t, rows = _rows(20)
    with pytest.raises(ValueError, match="multiple"):
        energy_windows(t[3:], rows[3:], 3)


def test_the_budget_over_windows_is_the_per_step_budget():
    """forksim.metrics.energy.budget's works and state changes from windows equal the per-step
    ones between the same instants (a real ride's rows)."""
    from forksim.bike.config import RideConfig
    from forksim.bike.ride import run_ride

    res = run_ride(RideConfig(terrain="flat", duration_s=0.5, planar=True), progress=False)
    en = res.telemetry["/energy"]
    rows = np.column_stack([en[f] for f in kn.ENERGY_FIELDS])
    t_ns = np.round(en["t_s"] * 1e9).astype(np.int64)
    _, win = energy_windows(t_ns, rows)
    w = ENERGY_WINDOW_STEPS
    m = (rows.shape[0] - 1) // w               # windows whose end instant is a logged sample
    for i, name in enumerate(kn.ENERGY_FIELDS):
        if i < NS:   # state change from the first to the last window start
            assert win[m, i] - win[0, i] == rows[m * w, i] - rows[0, i]
        else:        # works of the steps between them
            np.testing.assert_allclose(win[:m, i].sum(), rows[:m * w, i].sum(), rtol=1e-12,
                                       atol=1e-12 * np.abs(rows[:, i]).sum() + 1e-15, err_msg=name)
