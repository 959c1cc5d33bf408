"""The fast implicit integrator against scipy's Radau, and a fixed orifice against its closed form."""

import math

import numpy as np
import pytest

from forksim.damper.auto import AutoTuningDamper
from forksim.damper.paper import PaperScenario, run_paper
from forksim.damper.params import PAPER


def test_fast_matches_reference_on_paper_scenario_within_1_percent():
    sc = PaperScenario(cycles=1.0)
    fast = run_paper(PAPER, sc, integrator="fast").metrics
    ref = run_paper(PAPER, sc, integrator="reference", rtol=1e-7).metrics
    assert fast.peak_x_m_m == pytest.approx(ref.peak_x_m_m, rel=0.01)
    assert fast.peak_x_s_m == pytest.approx(ref.peak_x_s_m, rel=0.01)
    assert fast.peak_v_m_m_s == pytest.approx(ref.peak_v_m_m_s, rel=0.01)


@pytest.mark.parametrize("speed_m_s", [0.3, 1.0, -0.5])
def test_fixed_open_area_matches_steady_orifice_law(speed_m_s):
    """Valves held shut by huge preloads, one fixed bypass area: at constant piston speed the
    pressure drop settles to rho/2 (A_m1 v / (Cd A))^2."""
    area = 4.0e-6
    shut = {v: PAPER.valves[i].__class__(**{**PAPER.valves[i].__dict__, "preload_n": 1e4})
            for i, v in enumerate(("cn", "rn", "cb", "rb"))}
    p = PAPER.replace(bleed_area_m2=area, p_b0_pa=4e6, p_l0_pa=4e6, p_u0_pa=4e6, p_t0_pa=4e6,
                      v_t0_m3=5e-4, **shut)
    d = AutoTuningDamper(p, cavitation=True)
    x = 0.0 if speed_m_s > 0 else 0.03
    d.reset(x)
    dt = 1e-4
    for _ in range(int(0.025 / abs(speed_m_s) / dt)):
        x += speed_m_s * dt
        d.advance(dt, x, speed_m_s)
    s = dict(zip(d.state_names, d.state()))
    dp = s["p_l_pa"] - s["p_u_pa"]
    q = p.piston_area_top_m2 * abs(speed_m_s)
    expected = 0.5 * p.oil_density_kg_m3 * (q / (p.discharge_coefficient * area)) ** 2
    assert math.copysign(1.0, dp) == math.copysign(1.0, speed_m_s)
    assert abs(dp) == pytest.approx(expected, rel=0.01)
    assert (s["q1_m3_s"] - s["q3_m3_s"]) == pytest.approx(math.copysign(q, speed_m_s), rel=0.01)


# The compiled helpers keep every vector in one workspace array at offsets (numba counts a
# reference for each array a compiled call is handed); these pack separate arrays into one.
def _residual(I, z, zold, dt, prescribed, f_m, P, tab):
    """(ok, g): the residual of the iterate z from zold, through _be_solve's workspace layout."""
    ws = np.zeros(I.BE_WORK)
    ws[I._W_ZOLD:I._W_ZOLD + 16] = zold
    ws[I._W_ZT:I._W_ZT + 16] = z
    ok = I._residual(ws, dt, prescribed, f_m, P, tab)
    return ok, ws[I._W_G2:I._W_G2 + 16].copy()


def _arrow_factor(I, jac):
    """(ok, ws): the structured factor of jac, in a workspace [jac (row major), factor, b]."""
    ws = np.concatenate([jac.ravel(), np.zeros(I.ARROW_WORK + 16)])
    return I._arrow_factor(ws, 0, 256), ws


def _arrow_solve(I, ws, b):
    ob = 256 + I.ARROW_WORK
    ws[ob:ob + 16] = b
    I._arrow_solve(ws, 0, 256, ob)
    return ws[ob:ob + 16].copy()


def _lu_factor(I, a):
    """(ok, ws): the dense LU of a, in a workspace [LU (row major), pivots, b]."""
    ws = np.concatenate([a.ravel(), np.zeros(32)])
    return I._lu_factor(ws, 0, 256, 16), ws


def _lu_solve(I, ws, b):
    ws[272:288] = b
    I._lu_solve(ws, 0, 256, 272, 16)
    return ws[272:288].copy()


@pytest.mark.parametrize("prescribed", [True, False], ids=["prescribed", "force"])
@pytest.mark.parametrize("cavitation", [False, True])
def test_analytic_newton_matrix_matches_central_differences(cavitation, prescribed):
    """The implicit step's hand-written Jacobian against central differences of its residual,
    on states visited by a fast bike stroke (valves open, on stops, oil near vapour); in
    force mode the piston rows are checked too."""
    from forksim.damper import integrate as I

    d = AutoTuningDamper(cavitation=cavitation)
    d.reset(0.01)
    x, dt, n = 0.01, 1e-3, 16
    checked = 0
    for i in range(120):
        r = 1.2 * np.sin(2 * np.pi * 4 * i * dt)
        x += r * dt
        d.advance(dt, x, r)
        if i % 15:
            continue
        y = d.full_state
        z = np.empty(n)
        I.to_solver(y, d._P, z)
        zold = z.copy()
        ja = np.empty((n, n))
        I.jacobian_analytic(z, dt, prescribed, d._P, d._tab, ja)
        jfd = np.empty((n, n))
        for k in range(n):
            h = 1e-6 * max(abs(z[k]), I._SCALE[k])
            zp, zm = z.copy(), z.copy()
            zp[k] += h
            zm[k] -= h
            ok_p, g2 = _residual(I, zp, zold, dt, prescribed, 300.0, d._P, d._tab)
            ok_m, g3 = _residual(I, zm, zold, dt, prescribed, 300.0, d._P, d._tab)
            assert ok_p and ok_m
            jfd[:, k] = (g2 - g3) / (2 * h)
        if prescribed:
            jfd[:2, :] = np.eye(n)[:2, :]
        # compare in the states' natural scales
        s = I._SCALE
        err = np.abs(ja - jfd) * s[None, :] / s[:, None]
        big = np.abs(jfd) * s[None, :] / s[:, None]
        assert np.all(err <= 1e-4 * big + 1e-6), np.unravel_index(np.argmax(err - 1e-4 * big), err.shape)
        checked += 1
    assert checked == 8


def _arrow_case(case):
    """(damper, state, rate) at a state the prescribed-mode solve meets: the damper moved
    through a short stroke at the case's rate (the rate it keeps for the next step)."""
    kw, x0, rate, n = {"rest": ({}, 0.03, 0.0, 0), "compressing_qr_open": ({}, 0.05, 2.0, 10),
                       "rebound": ({}, 0.06, -0.5, 10), "qr_valves_off": ({"qr_valves": False}, 0.05, 2.0, 10),
                       "cavitating": ({}, 0.05, -2.0, 15),
                       "literal_model": ({"cavitation": False}, 0.05, 1.0, 10)}[case]
    d = AutoTuningDamper(**kw)
    d.reset(x0)
    x = x0
    for _ in range(n):
        x += rate * 1e-3
        d.advance(1e-3, x, rate)
    return d, d.full_state, rate


@pytest.mark.parametrize("case", ["rest", "compressing_qr_open", "rebound", "qr_valves_off", "cavitating",
                                  "literal_model"])
def test_structured_prescribed_solve_matches_dense_lu(case):
    """Prescribed mode's structured (arrow) solve against the dense LU with partial pivoting,
    on the Newton matrix of the next step from a real state, for the Newton right-hand side
    (-residual at the predictor) and the rate-sensitivity ones (IFT, chained over two substeps).

    The dense LU is run on the matrix in the states' natural scales (model.STATE_SCALE): on the
    raw matrix (condition ~1e14-1e18) its own error is ~1e-9 relative, far above the structured
    solve's (which eliminates within blocks of like units), so the raw one is checked at 1e-6."""
    from forksim.damper import integrate as I

    d, y, rate = _arrow_case(case)
    P, tab, s, n, dt = d._P, d._tab, I._SCALE, 16, 1e-3
    s_ = dict(zip(d.state_names, d.state()))
    if case == "compressing_qr_open":
        assert s_["qr_open"] == 1.0 and s_["p_l_pa"] > s_["p_u_pa"]
    if case == "rebound":
        assert s_["p_u_pa"] > s_["p_l_pa"] and s_["q3_m3_s"] > 0.0
    if case == "cavitating":
        assert s_["p_l_pa"] < d.params.vapour_pressure_pa + d.params.cavitation_knee_pa
    zold = np.empty(n)
    I.to_solver(y, P, zold)
    zs = zold.copy()
    zs[0], zs[1] = y[0] + rate * dt, rate
    ok, g = _residual(I, zs, zold, dt, True, 0.0, P, tab)
    assert ok
    jac = np.empty((n, n))
    I.jacobian_analytic(zs, dt, True, P, tab, jac)
    assert np.all(jac[~I.ARROW_PATTERN] == 0.0)          # the structure the solve relies on
    if case == "qr_valves_off":
        for ix in (8, 10):                               # cb, rb: identity rows, no coupling
            assert np.array_equal(jac[ix:ix + 2], np.eye(n)[ix:ix + 2])
            assert np.all(jac[:, ix] == np.eye(n)[:, ix])
    ok, arw = _arrow_factor(I, jac)
    assert ok
    ok, lu_scaled = _lu_factor(I, jac * s[None, :] / s[:, None])
    assert ok
    ok, lu_raw = _lu_factor(I, jac)
    assert ok

    def check(b):
        x = _arrow_solve(I, arw, b)
        ref = _lu_solve(I, lu_scaled, b / s) * s
        x_raw = _lu_solve(I, lu_raw, b)
        size = np.max(np.abs(ref) / s)
        assert np.max(np.abs(x - ref) / s) <= 1e-12 * size
        assert np.max(np.abs(x - x_raw) / s) <= 1e-6 * size
        return x

    check(-g)
    w1 = check(np.r_[dt / 2, 1.0, np.zeros(n - 2)])     # first of two substeps: dy/du = 0 at the start
    check(np.r_[dt, 1.0, w1[2:]])


def test_structured_prescribed_solve_refuses_singular_matrices_as_dense_lu_does():
    """A zero valve row, a zero hub row or a zero p_b pivot: both factorizations say singular."""
    from forksim.damper import integrate as I

    d, y, rate = _arrow_case("compressing_qr_open")
    n = 16
    z = np.empty(n)
    I.to_solver(y, d._P, z)
    jac = np.empty((n, n))
    I.jacobian_analytic(z, 1e-3, True, d._P, d._tab, jac)
    for row, cols in ((5, slice(None)), (13, slice(None)), (12, 12)):
        bad = jac.copy()
        bad[row, cols] = 0.0
        assert not _arrow_factor(I, bad)[0]
        assert not _lu_factor(I, bad)[0]
