"""Damper integrator costs: the paper scenario per simulated second (fast vs reference) and
the AutoTuningDamper per 1 ms physics step with the fork moving: through its Python call, and
as the fork coupling's compiled mode makes it (`advance_buffer` from compiled code).

Each figure is the best of a few repeats (the machine is shared; the best is the least
disturbed measurement)."""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from forksim.damper.auto import AutoTuningDamper
from forksim.damper.integrate import advance_buffer
from forksim.damper.paper import PaperScenario, run_paper
from forksim.damper.params import BIKE, PAPER


def _best(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _fork_motion(n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Travel of a fork riding rough ground: 30 mm sag, 2 Hz +-15 mm, 11 Hz +-5 mm, and
    square-edge style 1.5 m/s compressions every 0.25 s (rates up to ~2 m/s)."""
    t = np.arange(1, n + 1) * dt
    x = 0.03 + 0.015 * np.sin(2 * np.pi * 2 * t) + 0.005 * np.sin(2 * np.pi * 11 * t)
    phase = (t % 0.25) / 0.25
    x += np.where(phase < 0.1, 0.02 * phase / 0.1, 0.02 * np.exp(-(phase - 0.1) * 12))
    x = np.clip(x, 0.001, BIKE.piston_stroke_m - 0.001)
    v = np.diff(np.concatenate([[0.03], x])) / dt
    return x, v


@numba.njit
def _compiled_ride(buf, xs, vs, dt, nsub, P, tab):
    for i in range(xs.shape[0]):
        if not advance_buffer(buf, dt, xs[i], vs[i], nsub, P, tab):
            return False
    return True


def run(quick: bool) -> list[dict]:
    rows = []
    reps = 2 if quick else 5
    # paper scenario, fast integrator (8 substeps per 0.37 ms output: the calibrated setting)
    sc = PaperScenario(cycles=3.0)
    run_paper(PAPER, PaperScenario(cycles=0.1))                      # compile / load cache
    sim_s = sc.cycles * sc.period_s
    t_fast = _best(lambda: run_paper(PAPER, sc), reps)
    rows.append({"name": "paper scenario, fast (BE, 46 us steps): wall per simulated s",
                 "value": t_fast / sim_s, "unit": "s/s"})
    sc1 = PaperScenario(cycles=3.0, sample_s=1e-3)
    t_fast1 = _best(lambda: run_paper(PAPER, sc1, substeps=1), reps)
    rows.append({"name": "paper scenario, fast at 1 ms steps: wall per simulated s",
                 "value": t_fast1 / sim_s, "unit": "s/s"})
    scr = PaperScenario(cycles=1.0)
    t_ref = _best(lambda: run_paper(PAPER, scr, integrator="reference"), 1)
    rows.append({"name": "paper scenario, reference (Radau rtol 1e-8): wall per simulated s",
                 "value": t_ref / (scr.cycles * scr.period_s), "unit": "s/s"})
    rows.append({"name": "paper scenario, reference / fast cost ratio",
                 "value": (t_ref / (scr.cycles * scr.period_s)) / (t_fast / sim_s), "unit": "x"})
    # bike: one advance per 1 ms physics step, fork moving
    dt = 1e-3
    n = 2000 if quick else 10000
    xs, vs = _fork_motion(n, dt)
    for label, kw in (("", {}), (", QR held shut", {"qr_valves": False})):
        d = AutoTuningDamper(**kw)

        def ride():
            d.reset(0.03)
            for x, v in zip(xs, vs):
                d.advance(dt, x, v)
                d.force_n()
                d.rate_sensitivity_n_s_m()

        ride()
        t = _best(ride, reps)
        rows.append({"name": f"AutoTuningDamper.advance+force+sens per 1 ms step{label}",
                     "value": t / n * 1e6, "unit": "us"})
        buf, _, P, tab, nsub, _, _ = d.compiled_parts()

        def compiled():
            d.reset(0.03)
            assert _compiled_ride(buf, xs, vs, dt, nsub, P, tab)

        compiled()
        t = _best(compiled, reps)
        rows.append({"name": f"advance_buffer from compiled code per 1 ms step{label}",
                     "value": t / n * 1e6, "unit": "us"})
    return rows


if __name__ == "__main__":
    for r in run(quick=True):
        print(f"{r['name']:<70} {r['value']:>10.4g} {r['unit']}")
