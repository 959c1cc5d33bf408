"""Integrators of the damper model behind one interface: a fast implicit one and a reference.

`_be_solve` is the pure compiled step: backward Euler, solved by Newton in solver
coordinates (the oil rows in the oil potential, see model.oil_potential) with the
analytic Jacobian (`jacobian_analytic`; a grouped finite-difference one is kept as
`_jacobian` for checking), simplified Newton (the matrix is reused while it converges
fast; an update within the tolerance is taken without the residual after it, which only the
line search reads: 6.3 -> 4.9 residuals a ride step, the same trajectory bit for bit on the benchmark ride), a predictor (the states extrapolated from the last steps), a backtracking line
search, and step halving when Newton still fails. Convergence is measured in the states'
natural scales (`model.STATE_SCALE`). It runs in one of two modes:

- force mode (the paper scenario): the piston is a state driven by F_m; the Newton
  matrix is solved by dense LU with partial pivoting (`_lu_factor`, `_lu_solve`);
- prescribed mode (the bike): the piston's travel and rate over the step are given
  (constant rate, ending at x_end) and only the other 14 states are solved for. It
  also returns d(force at step end)/d(rate), from the same Newton matrix (implicit
  function theorem), for the fork's implicit coupling. The matrix is then an arrow
  (`ARROW_PATTERN`): each valve's (x, v) block and the shaft/film (x_s, v_s, p_t) block
  are leaves that couple only to the hub (p_l, p_u), and p_b depends only on itself and
  the prescribed piston, so `_arrow_factor` eliminates the leaves onto the hub's 2x2
  Schur complement once per matrix build and `_arrow_solve` solves each Newton step and
  the sensitivity in ~100 flops. It is more accurate than the dense LU on this badly
  scaled matrix (it agrees with the dense LU run in the natural scales to ~1e-15, see
  the tests); a zero pivot in it falls back to the dense LU, which then decides.

The bike's per-step chain (`advance_buffer` -> `advance_prescribed` -> `_be_solve` ->
residual, matrix, solves) allocates nothing: its scratch is the tail of the damper's
buffer (`BUF_SIZE`). numba counts references to every array a compiled call is handed and to
every slice or view it makes (an atomic increment and decrement each, which its pruning pass
leaves in functions with this many branches), so the chain's helpers take ONE workspace array
and integer offsets into it (the `_W_` layout of `_be_solve`'s, the `_B_` offsets of a buffer),
plus the packed parameters, never slices of it; the small helpers of the Newton loop are
inlined (`inline="always"`). Its functions use numba's "numpy" error model (IEEE division:
no zero-divisor test and exit before every division, ~8 % of the step; the damper's
parameters are validated positive where they divide, so no result changes, and a division by
zero would give inf or nan, which the Newton loop's finiteness test refuses). The step's cost
is measured in benchmarks/bench_damper.py and bench_fork.py (docs/damper.md).

The fork coupling takes each step twice: predicted at an extrapolated rate on a copy of the
buffer (`predict_buffer`), then for real from the same state (`advance_from_prediction`), whose
Newton starts from the prediction (its end state moved along its sensitivity, its factored
matrix) and converges by the same test: the same step to the solver tolerance, at 0.65-0.75
of a cold step's cost (docs/damper.md, "The fork's two steps a physics step").

Backward Euler is L-stable, so the 20 kHz film/oil mode and the valve stops, which
force classic RK4 below ~1e-5 s, are damped at any step; it is first order, so the
paper scenario uses substeps (chosen by measurement against the reference, see
docs/damper.md).

`FastIntegrator` and `ReferenceIntegrator` (scipy solve_ivp, Radau, rtol 1e-8)
share `run_force(packed, y0, t_eval, force)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forksim.damper.model import (IP_B, IP_L, IP_T, IP_U, IX_M, IX_S, K_A1, K_A2, K_A3, K_ABLEED, K_AS, K_BETA,
                                  K_CD, K_CAV, K_CM, K_CS, K_GAMMA, K_KM, K_MM, K_MS, K_PA, K_VALVE0, K_VB0, K_VL0,
                                  K_VT0, K_VU0, N_STATES, STATE_SCALE, STOP_WIDTH_M, V_AREA, V_C, V_CSTOP, V_K,
                                  V_KSTOP, V_MASS, V_ON, V_SDP, V_STROKE, VALVE_BLOCK, beta_eff, oil_potential,
                                  oil_pressure, open_area, open_area_slope, phi, phi_slope, rhs, rhs_at,
                                  volumes_ok_at)
from forksim.errors import SimulationDiverged
from forksim.jit import named_indices, njit

_SCALE = STATE_SCALE.copy()
_SCALE_C = STATE_SCALE.copy()      # frozen into compiled code as a constant
NEWTON_TOL = 1e-5         # in state scales: 10 nm, 10 um/s, 1 Pa (tighter changed no figure, measured)
NEWTON_MAXIT = 20
FULL_NEWTON = 0           # 1: rebuild the matrix every iteration
ANALYTIC_JACOBIAN = 1     # 0: finite differences (8 grouped residual evaluations)
MAX_HALVINGS = 12

# advance_buffer's buf: the 16 states, the force, the rate sensitivity, the predictor's history
# (the last step's mean rate of change, then the one before's), then the compiled chain's
# workspace (so a physics step allocates nothing)
BUF_FORCE = N_STATES
BUF_SENS = N_STATES + 1
BUF_YDOT = N_STATES + 2
BUF_WORK = 3 * N_STATES + 2
# the structured factor of prescribed mode (_arrow_factor): per valve j at 12 j: A_j^-1 (4),
# T_j = A_j^-1 J[leaf, hub] (4), K_j = J[hub, leaf] A_j^-1 (4); the shaft's at 48: S^-1 (9),
# T_S (2 columns of 3), K_S (2 rows of 3); the hub's 2x2 LU at 69: swap flag, u00, u01, l10, u11
_A_SH = 48
_A_HUB = _A_SH + 21
ARROW_WORK = _A_HUB + 5
# _be_solve's workspace (one array, so numba counts one reference for it): 12 vectors (the last
# four its inputs y, ydot, w and its output z), the 4 flow slopes, the pivots (stored as floats), the
# structured factor (_arrow_factor), the matrix (row major)
(_W_F, _W_G, _W_G2, _W_ZT, _W_YT, _W_ZOLD, _W_ZS, _W_DZ, _W_Y, _W_YDOT, _W_W,
 _W_Z) = (k * N_STATES for k in range(12))
_W_DQ = 12 * N_STATES
_W_PIV = _W_DQ + 4
_W_ARW = _W_PIV + N_STATES
_W_JAC = _W_ARW + ARROW_WORK
_W_DENSE = _W_JAC + N_STATES * N_STATES   # 1.0: the factor in jac, piv is the dense LU; 0.0: the arrow's
_W_WARM = _W_DENSE + 1    # set by the caller: 1.0 = start from the iterate and factor in ws (_be_solve)
BE_WORK = _W_WARM + 1
# advance_prescribed's: w (dz/du of the accepted substeps), y at the step start, then _be_solve's,
# then the step's record (_P_REC, REC layout), which with y at the start, _be_solve's last iterate
# and factor and w is what a step from the same start over the same interval can start from
# (advance_from_prediction)
_P_W, _P_Y0 = 0, N_STATES
_P_BE = 2 * N_STATES
_P_REC = _P_BE + BE_WORK
#: the record of advance_prescribed's last step: done (1.0: it converged; 0.0: none, failed or
#: spent), its dt, end rate, end travel and substeps, and one_solve (1.0: one solve over the whole
#: interval, so its iterate, factor and w describe the step)
REC = named_indices("StepRecord", ("done", "dt_s", "rate_m_s", "travel_m", "substeps", "one_solve"))
PRESCRIBED_WORK = _P_REC + len(REC)
BUF_SIZE = BUF_WORK + PRESCRIBED_WORK
# the same, as offsets in a buffer
_B_W, _B_Y0, _B_BE, _B_REC = (BUF_WORK + o for o in (_P_W, _P_Y0, _P_BE, _P_REC))
#: where a buffer's step record starts (a prediction is forgotten by zeroing its `done`)
BUF_RECORD = _B_REC


@njit(error_model="numpy")
def _lu_factor(ws, oj, op, n):
    """In-place LU with partial pivoting of the n x n matrix ws[oj:oj + n n] (row major), its pivots
    into ws[op:op + n] (as floats); returns False if singular."""
    for k in range(n):
        p = k
        big = abs(ws[oj + n * k + k])
        for i in range(k + 1, n):
            if abs(ws[oj + n * i + k]) > big:
                big = abs(ws[oj + n * i + k])
                p = i
        if big == 0.0:
            return False
        ws[op + k] = p
        if p != k:
            for c in range(n):
                t = ws[oj + n * k + c]
                ws[oj + n * k + c] = ws[oj + n * p + c]
                ws[oj + n * p + c] = t
        inv = 1.0 / ws[oj + n * k + k]
        for i in range(k + 1, n):
            ws[oj + n * i + k] *= inv
            lik = ws[oj + n * i + k]
            if lik != 0.0:
                for c in range(k + 1, n):
                    ws[oj + n * i + c] -= lik * ws[oj + n * k + c]
    return True


@njit(error_model="numpy")
def _lu_solve(ws, oj, op, ob, n):
    """ws[ob:ob + n] <- the solve with _lu_factor's factor at oj, op."""
    for k in range(n):
        p = int(ws[op + k])
        if p != k:
            t = ws[ob + k]
            ws[ob + k] = ws[ob + p]
            ws[ob + p] = t
    for i in range(n):
        s = ws[ob + i]
        for c in range(i):
            s -= ws[oj + n * i + c] * ws[ob + c]
        ws[ob + i] = s
    for i in range(n - 1, -1, -1):
        s = ws[ob + i]
        for c in range(i + 1, n):
            s -= ws[oj + n * i + c] * ws[ob + c]
        ws[ob + i] = s / ws[oj + n * i + i]


# -- the structured solve of prescribed mode ------------------------------------------------
# With x_m, v_m prescribed (rows 0-1 identity) the Newton matrix is an arrow: leaf blocks
# that couple only to the hub (p_l, p_u) -- each valve's (x, v), the shaft/film
# (x_s, v_s, p_t) -- and p_b, which depends only on itself and x_m, v_m. ARROW_PATTERN is
# every entry the structured solve reads; jacobian_analytic writes nothing outside it (a
# test checks this on real states). Eliminating the leaves leaves a 2x2 system in the hub.
_VALVE_COLS = ((4, 5), (6, 7), (8, 9), (10, 11))
_SHAFT_COLS = (2, 3, IP_T)
_HUB = (IP_L, IP_U)


def _arrow_pattern() -> np.ndarray:
    m = np.zeros((N_STATES, N_STATES), dtype=bool)
    m[0, 0] = m[1, 1] = True
    m[IP_B, [0, 1, IP_B]] = True
    leaves = [list(c) for c in _VALVE_COLS] + [list(_SHAFT_COLS)]
    for c in leaves:
        m[np.ix_(c, c)] = True
        m[np.ix_(c, _HUB)] = True
        m[np.ix_(_HUB, c)] = True
    m[np.ix_(_HUB, [0, 1, IP_L, IP_U])] = True
    return m


ARROW_PATTERN = _arrow_pattern()


@njit(error_model="numpy")
def _arrow_factor(ws, oj, oa):
    """Factor the prescribed-mode Newton matrix at ws[oj:oj + 256] (row major; ARROW_PATTERN, not
    modified) into ws[oa:oa + ARROW_WORK]: the leaves' inverses, their couplings to the hub, and the hub's 2x2 Schur
    complement, LU with partial pivoting. False if a pivot is zero (a leaf or the reduced hub
    singular), where the caller falls back to the dense LU."""
    l, u = IP_L, IP_U
    # the hub's Schur complement, accumulated in m00..m11
    m00 = ws[oj + N_STATES * l + l]
    m01 = ws[oj + N_STATES * l + u]
    m10 = ws[oj + N_STATES * u + l]
    m11 = ws[oj + N_STATES * u + u]
    if ws[oj + N_STATES * IP_B + IP_B] == 0.0:
        return False
    for j in range(4):
        ix = 4 + 2 * j
        o = 12 * j
        p = ws[oj + N_STATES * ix + ix]
        q = ws[oj + N_STATES * ix + ix + 1]
        r = ws[oj + N_STATES * (ix + 1) + ix]
        s = ws[oj + N_STATES * (ix + 1) + ix + 1]
        det = p * s - q * r
        if det == 0.0:
            return False
        rd = 1.0 / det
        i00 = s * rd
        i01 = -q * rd
        i10 = -r * rd
        i11 = p * rd
        ws[oa + o] = i00
        ws[oa + o + 1] = i01
        ws[oa + o + 2] = i10
        ws[oa + o + 3] = i11
        # T = A^-1 J[leaf, hub]
        c0l = ws[oj + N_STATES * ix + l]
        c0u = ws[oj + N_STATES * ix + u]
        c1l = ws[oj + N_STATES * (ix + 1) + l]
        c1u = ws[oj + N_STATES * (ix + 1) + u]
        t00 = i00 * c0l + i01 * c1l
        t01 = i00 * c0u + i01 * c1u
        t10 = i10 * c0l + i11 * c1l
        t11 = i10 * c0u + i11 * c1u
        ws[oa + o + 4] = t00
        ws[oa + o + 5] = t01
        ws[oa + o + 6] = t10
        ws[oa + o + 7] = t11
        # K = J[hub, leaf] A^-1 (the leaf's share of the reduced right-hand side)
        hlx = ws[oj + N_STATES * l + ix]
        hlv = ws[oj + N_STATES * l + ix + 1]
        hux = ws[oj + N_STATES * u + ix]
        huv = ws[oj + N_STATES * u + ix + 1]
        ws[oa + o + 8] = hlx * i00 + hlv * i10
        ws[oa + o + 9] = hlx * i01 + hlv * i11
        ws[oa + o + 10] = hux * i00 + huv * i10
        ws[oa + o + 11] = hux * i01 + huv * i11
        m00 -= hlx * t00 + hlv * t10
        m01 -= hlx * t01 + hlv * t11
        m10 -= hux * t00 + huv * t10
        m11 -= hux * t01 + huv * t11
    # shaft/film block S on (x_s, v_s, p_t): inverse by cofactors
    c0, c1, c2 = 2, 3, IP_T
    s00, s01, s02 = ws[oj + N_STATES * c0 + c0], ws[oj + N_STATES * c0 + c1], ws[oj + N_STATES * c0 + c2]
    s10, s11, s12 = ws[oj + N_STATES * c1 + c0], ws[oj + N_STATES * c1 + c1], ws[oj + N_STATES * c1 + c2]
    s20, s21, s22 = ws[oj + N_STATES * c2 + c0], ws[oj + N_STATES * c2 + c1], ws[oj + N_STATES * c2 + c2]
    k00 = s11 * s22 - s12 * s21
    k10 = s12 * s20 - s10 * s22
    k20 = s10 * s21 - s11 * s20
    det = s00 * k00 + s01 * k10 + s02 * k20
    if det == 0.0:
        return False
    o = _A_SH
    rd = 1.0 / det
    ws[oa + o] = k00 * rd
    ws[oa + o + 1] = (s02 * s21 - s01 * s22) * rd
    ws[oa + o + 2] = (s01 * s12 - s02 * s11) * rd
    ws[oa + o + 3] = k10 * rd
    ws[oa + o + 4] = (s00 * s22 - s02 * s20) * rd
    ws[oa + o + 5] = (s02 * s10 - s00 * s12) * rd
    ws[oa + o + 6] = k20 * rd
    ws[oa + o + 7] = (s01 * s20 - s00 * s21) * rd
    ws[oa + o + 8] = (s00 * s11 - s01 * s10) * rd
    for h in range(2):
        hc = IP_L + h
        # T_S[:, h] = S^-1 J[shaft, hub h], at o + 9 + 3 h
        e0, e1, e2 = ws[oj + N_STATES * c0 + hc], ws[oj + N_STATES * c1 + hc], ws[oj + N_STATES * c2 + hc]
        for i in range(3):
            ws[oa + o + 9 + 3 * h + i] = (ws[oa + o + 3 * i] * e0 + ws[oa + o + 3 * i + 1] * e1
                                          + ws[oa + o + 3 * i + 2] * e2)
    for h in range(2):
        hr = IP_L + h
        # K_S[h, :] = J[hub h, shaft] S^-1, at o + 15 + 3 h
        e0, e1, e2 = ws[oj + N_STATES * hr + c0], ws[oj + N_STATES * hr + c1], ws[oj + N_STATES * hr + c2]
        for i in range(3):
            ws[oa + o + 15 + 3 * h + i] = e0 * ws[oa + o + i] + e1 * ws[oa + o + 3 + i] + e2 * ws[oa + o + 6 + i]
    jl, ju = oj + N_STATES * l, oj + N_STATES * u      # rows l and u of J
    m00 -= ws[jl + c0] * ws[oa + o + 9] + ws[jl + c1] * ws[oa + o + 10] + ws[jl + c2] * ws[oa + o + 11]
    m01 -= ws[jl + c0] * ws[oa + o + 12] + ws[jl + c1] * ws[oa + o + 13] + ws[jl + c2] * ws[oa + o + 14]
    m10 -= ws[ju + c0] * ws[oa + o + 9] + ws[ju + c1] * ws[oa + o + 10] + ws[ju + c2] * ws[oa + o + 11]
    m11 -= ws[ju + c0] * ws[oa + o + 12] + ws[ju + c1] * ws[oa + o + 13] + ws[ju + c2] * ws[oa + o + 14]
    # the hub's 2x2, partial pivoting
    swap = abs(m10) > abs(m00)
    if swap:
        m00, m01, m10, m11 = m10, m11, m00, m01
    if m00 == 0.0:
        return False
    l10 = m10 / m00
    u11 = m11 - l10 * m01
    if u11 == 0.0:
        return False
    o = _A_HUB
    ws[oa + o] = 1.0 if swap else 0.0
    ws[oa + o + 1] = m00
    ws[oa + o + 2] = m01
    ws[oa + o + 3] = l10
    ws[oa + o + 4] = u11
    return True


@njit(error_model="numpy")
def _arrow_solve(ws, oj, oa, ob):
    """Solve J x = b in place, b at ws[ob:ob + 16], with _arrow_factor's factor at oa of the
    unfactored matrix J at oj."""
    l, u = IP_L, IP_U
    x0 = ws[ob + 0]                                   # rows 0-1: identity
    x1 = ws[ob + 1]
    jb = oj + N_STATES * IP_B                          # row p_b of J
    ws[ob + IP_B] = (ws[ob + IP_B] - ws[jb + 0] * x0 - ws[jb + 1] * x1) / ws[jb + IP_B]
    # reduced right-hand side of the hub: b_hub - J[hub, 0:2] x_m,v_m - sum K_leaf b_leaf
    rl = ws[ob + l] - ws[oj + N_STATES * l + 0] * x0 - ws[oj + N_STATES * l + 1] * x1
    ru = ws[ob + u] - ws[oj + N_STATES * u + 0] * x0 - ws[oj + N_STATES * u + 1] * x1
    for j in range(4):
        ix = 4 + 2 * j
        o = 12 * j
        bx = ws[ob + ix]
        bv = ws[ob + ix + 1]
        rl -= ws[oa + o + 8] * bx + ws[oa + o + 9] * bv
        ru -= ws[oa + o + 10] * bx + ws[oa + o + 11] * bv
        ws[ob + ix] = ws[oa + o] * bx + ws[oa + o + 1] * bv       # A^-1 b, corrected below
        ws[ob + ix + 1] = ws[oa + o + 2] * bx + ws[oa + o + 3] * bv
    o = _A_SH
    b0 = ws[ob + 2]
    b1 = ws[ob + 3]
    b2 = ws[ob + IP_T]
    rl -= ws[oa + o + 15] * b0 + ws[oa + o + 16] * b1 + ws[oa + o + 17] * b2
    ru -= ws[oa + o + 18] * b0 + ws[oa + o + 19] * b1 + ws[oa + o + 20] * b2
    ws[ob + 2] = ws[oa + o] * b0 + ws[oa + o + 1] * b1 + ws[oa + o + 2] * b2
    ws[ob + 3] = ws[oa + o + 3] * b0 + ws[oa + o + 4] * b1 + ws[oa + o + 5] * b2
    ws[ob + IP_T] = ws[oa + o + 6] * b0 + ws[oa + o + 7] * b1 + ws[oa + o + 8] * b2
    # the hub
    oh = _A_HUB
    if ws[oa + oh] != 0.0:
        rl, ru = ru, rl
    ru -= ws[oa + oh + 3] * rl
    hu = ru / ws[oa + oh + 4]
    hl = (rl - ws[oa + oh + 2] * hu) / ws[oa + oh + 1]
    ws[ob + l] = hl
    ws[ob + u] = hu
    # the leaves: x_leaf = A^-1 b_leaf - T x_hub
    for j in range(4):
        ix = 4 + 2 * j
        oj = 12 * j
        ws[ob + ix] -= ws[oa + oj + 4] * hl + ws[oa + oj + 5] * hu
        ws[ob + ix + 1] -= ws[oa + oj + 6] * hl + ws[oa + oj + 7] * hu
    ws[ob + 2] -= ws[oa + o + 9] * hl + ws[oa + o + 12] * hu
    ws[ob + 3] -= ws[oa + o + 10] * hl + ws[oa + o + 13] * hu
    ws[ob + IP_T] -= ws[oa + o + 11] * hl + ws[oa + o + 14] * hu


@njit(inline="always")
def _newton_solve(ws, dense):
    """dz <- J^-1 dz in _be_solve's workspace ws, with whichever factor it made there: dense LU (in its
    jac, piv) or structured (arw). (Fixed offsets: numba compiles a function once per set of literal
    arguments, so one vector for every solve keeps one compiled copy of each solve.)"""
    if dense:
        _lu_solve(ws, _W_JAC, _W_PIV, _W_DZ, N_STATES)
    else:
        _arrow_solve(ws, _W_JAC, _W_ARW, _W_DZ)


@njit(inline="always")
def _sensitivity(ws, tau_end, dense):
    """Prescribed mode: w <- dz/du, J dz/du = -dG/du: the piston rows carry x_end(u) = start + u tau_end,
    the others the previous substep's sensitivity (w, kept in solver coordinates)."""
    ws[_W_DZ] = tau_end
    ws[_W_DZ + 1] = 1.0
    for i in range(2, N_STATES):
        ws[_W_DZ + i] = ws[_W_W + i]
    _newton_solve(ws, dense)
    for i in range(N_STATES):
        ws[_W_W + i] = ws[_W_DZ + i]


@njit(inline="always")
def to_solver_at(y, oy, P, z, oz):
    """Solver coordinates z[oz:oz + 16] of the state y[oy:oy + 16]: p_l, p_u replaced by their oil
    potentials (y and z may be one array)."""
    for i in range(N_STATES):
        z[oz + i] = y[oy + i]
    z[oz + IP_L] = oil_potential(y[oy + IP_L], P)
    z[oz + IP_U] = oil_potential(y[oy + IP_U], P)


@njit(inline="always")
def from_solver_at(z, oz, P, y, oy):
    """The inverse of to_solver_at."""
    for i in range(N_STATES):
        y[oy + i] = z[oz + i]
    y[oy + IP_L] = oil_pressure(z[oz + IP_L], P)
    y[oy + IP_U] = oil_pressure(z[oz + IP_U], P)


@njit(inline="always")
def to_solver(y, P, z):
    """Solver coordinates: the state with p_l, p_u replaced by their oil potentials."""
    to_solver_at(y, 0, P, z, 0)


@njit(error_model="numpy")
def _residual(ws, dt, prescribed, f_m, P, tab):
    """Backward-Euler residual g(z) in solver coordinates, of the trial iterate z = ws[_W_ZT] from the
    step start at ws[_W_ZOLD] (ws: _be_solve's workspace): rhs at z into its f, the residual into
    g2, the physical state of z into yt. False if invalid. (One set of offsets, so one compiled copy.)

    Oil rows: psi_new - psi_old - dt beta (inflow - V')/V, i.e. dt * p' * beta/beta_eff;
    identical to p_new - p_old - dt p' for the literal model.
    """
    from_solver_at(ws, _W_ZT, P, ws, _W_YT)
    if not volumes_ok_at(ws[_W_YT + IX_M], ws[_W_YT + IX_S], P):
        return False
    rhs_at(ws, _W_YT, f_m, P, tab, ws, _W_F)
    for i in range(N_STATES):
        ws[_W_G2 + i] = ws[_W_ZT + i] - ws[_W_ZOLD + i] - dt * ws[_W_F + i]
    beta = P[K_BETA]
    for i in (IP_L, IP_U):
        ws[_W_G2 + i] = ws[_W_ZT + i] - ws[_W_ZOLD + i] - dt * ws[_W_F + i] * beta / beta_eff(ws[_W_YT + i], P)
    if prescribed:
        ws[_W_G2] = 0.0
        ws[_W_G2 + 1] = 0.0
    return True


@njit(inline="always")
def _residual_at_iterate(ws, dt, prescribed, f_m, P, tab):
    """_residual at the iterate zs, the residual into g."""
    for i in range(N_STATES):
        ws[_W_ZT + i] = ws[_W_ZS + i]
    if not _residual(ws, dt, prescribed, f_m, P, tab):
        return False
    for i in range(N_STATES):
        ws[_W_G + i] = ws[_W_G2 + i]
    return True


@njit(inline="always")
def _scaled_norm(ws, o):
    """max |v_i| / scale_i of v = ws[o:o + 16], in the states' natural scales."""
    m = 0.0
    for i in range(N_STATES):
        r = abs(ws[o + i]) / _SCALE_C[i]
        if r > m:
            m = r
    return m


@njit(error_model="numpy")
def _be_solve(ws, dt, prescribed, f_m, x_end, v_end, tau_end, P, tab):
    """One backward-Euler step from y over dt; solution in z (both physical). Newton works
    in solver coordinates (oil potentials), starting from the predictor y + dt ydot
    (ydot: the predictor rate; zeros for none). Returns Newton iterations (0: a warm start that
    already passed the convergence test), or -1.

    In prescribed mode rows 0-1 are x_m = x_end, v_m = v_end, and w (in: dy/du at the
    step start, u = the step's rate) becomes dz/du, where x_end = x_step_start + u tau_end:
    implicit function theorem, J dz/du = (tau_end, 1, dy/du[2:]).

    ws: one array of BE_WORK floats holding y, ydot, z, w and the scratch (the _W_ layout; nothing
    is allocated here, and numba counts a reference for the one array only), and one input:
    ws[_W_WARM] (the caller sets it) 0.0 = Newton starts at the predictor; 1.0 = a warm start, from
    the iterate already in ws (its zs, solver coordinates) with the factored matrix already in ws
    (jac, piv, arw and the dense flag, as a solve left them), rebuilt only when convergence slows,
    as ever (ydot is not read). The convergence test is the same either way, so the solution is
    the same to the solver tolerance. (A flag in ws, not an argument: one compiled copy serves both.)
    """
    n = N_STATES
    warm = ws[_W_WARM] != 0.0
    to_solver_at(ws, _W_Y, P, ws, _W_ZOLD)
    if not warm:
        for i in range(n):
            ws[_W_YT + i] = ws[_W_Y + i] + dt * ws[_W_YDOT + i]
        to_solver_at(ws, _W_YT, P, ws, _W_ZS)
    if prescribed:
        ws[_W_ZS] = x_end
        ws[_W_ZS + 1] = v_end
    if warm:
        if not _residual_at_iterate(ws, dt, prescribed, f_m, P, tab):
            return -1
    elif not _residual_at_iterate(ws, dt, prescribed, f_m, P, tab):
        for i in range(n):           # predictor left the valid states: start from y
            ws[_W_ZS + i] = ws[_W_ZOLD + i]
        if prescribed:
            ws[_W_ZS] = x_end
            ws[_W_ZS + 1] = v_end
        if not _residual_at_iterate(ws, dt, prescribed, f_m, P, tab):
            return -1
    norm = _scaled_norm(ws, _W_G)
    # from here on yt = from_solver(zs) (the residual's physical state) at the top of each iteration
    fresh = False          # is jac evaluated at the current iterate?
    have_jac = warm        # a warm start brings its factored matrix
    fresh_ok = warm
    dense = ws[_W_DENSE] != 0.0 if warm else True   # which factor: dense LU in jac, or the structured one in arw
    if warm and norm < 0.1 * NEWTON_TOL:
        # the warm start already passes the loop's residual test: accept it, with its
        # sensitivity from the factored matrix it brought (as an accepted iterate's would be)
        if prescribed:
            _sensitivity(ws, tau_end, dense)
        for i in range(n):
            ws[_W_Z + i] = ws[_W_YT + i]
        return 0
    for it in range(NEWTON_MAXIT):
        if not have_jac or not fresh_ok:
            # simplified Newton: the matrix is rebuilt only when convergence slows
            if ANALYTIC_JACOBIAN:
                _jacobian_into(ws, _W_ZS, _W_YT, _W_JAC, _W_DQ, dt, prescribed, P, tab)
                # prescribed mode: the structured solve, unless a leaf or the hub is singular
                dense = not (prescribed and _arrow_factor(ws, _W_JAC, _W_ARW))
                ws[_W_DENSE] = 1.0 if dense else 0.0
                if dense and not _lu_factor(ws, _W_JAC, _W_PIV, n):
                    return -1
            else:
                dense = True
                ws[_W_DENSE] = 1.0
                if not _jacobian(ws, dt, prescribed, f_m, P, tab):
                    return -1
                from_solver_at(ws, _W_ZS, P, ws, _W_YT)
            have_jac = True
            fresh = True
        for i in range(n):
            ws[_W_DZ + i] = -ws[_W_G + i]
        _newton_solve(ws, dense)
        step = _scaled_norm(ws, _W_DZ)
        if not math.isfinite(step):
            return -1
        if step < NEWTON_TOL:
            # the update is within the tolerance, so the iterate plus it is the solution (the
            # loop's own test below, at lam = 1), taken without the residual there: only the
            # line search would read it
            for i in range(n):
                ws[_W_ZT + i] = ws[_W_ZS + i] + ws[_W_DZ + i]
            from_solver_at(ws, _W_ZT, P, ws, _W_YT)
            if volumes_ok_at(ws[_W_YT + IX_M], ws[_W_YT + IX_S], P):
                if prescribed:
                    _sensitivity(ws, tau_end, dense)
                for i in range(n):
                    ws[_W_ZS + i] = ws[_W_ZT + i]
                    ws[_W_Z + i] = ws[_W_YT + i]
                return it + 1
        # backtracking line search on the scaled residual (contacts and valve
        # switching make the residual only piecewise smooth)
        lam = 1.0
        accepted = False
        new_norm = norm
        for ls in range(8):
            for i in range(n):
                ws[_W_ZT + i] = ws[_W_ZS + i] + lam * ws[_W_DZ + i]
            if _residual(ws, dt, prescribed, f_m, P, tab):
                new_norm = _scaled_norm(ws, _W_G2)
                if new_norm <= (1.0 - 1e-4 * lam) * norm or new_norm < NEWTON_TOL or ls == 7:
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            if fresh:
                return -1
            fresh_ok = False      # retry this iterate with a new matrix
            from_solver_at(ws, _W_ZS, P, ws, _W_YT)
            continue
        for i in range(n):
            ws[_W_ZS + i] = ws[_W_ZT + i]
            ws[_W_G + i] = ws[_W_G2 + i]
        fresh_ok = FULL_NEWTON == 0 and lam == 1.0 and new_norm < 0.3 * norm
        fresh = False
        norm = new_norm
        if lam * step < NEWTON_TOL or norm < 0.1 * NEWTON_TOL:
            if prescribed:
                _sensitivity(ws, tau_end, dense)   # the last matrix was built one (converged) iterate ago
            for i in range(n):
                ws[_W_Z + i] = ws[_W_YT + i]          # = from_solver(zs)
            return it + 1
    return -1


# Column groups for the finite-difference Jacobian: columns in one group touch disjoint
# rows (see the dependency list in model.rhs), so one residual evaluation per group
# gives all their columns: 8 evaluations instead of 16.
#   velocities {v_m, v_s, v_cn, v_rn, v_cb, v_rb}; {x_m, x_s}; {x_cn, p_b, p_t};
#   x_rn; x_cb; x_rb; p_l; p_u
_GROUP_OF = np.array([1, 0, 1, 0, 2, 0, 3, 0, 4, 0, 5, 0, 2, 6, 7, 2], dtype=np.int64)
_N_GROUPS = 8
# rows each column touches (besides its own): -1 padded
_ROWS_OF = np.array([
    [1, 12, 13, -1, -1, -1],     # x_m -> v_m, p_b, p_l
    [0, 12, 13, -1, -1, -1],     # v_m -> x_m, p_b, p_l
    [3, 14, 15, -1, -1, -1],     # x_s -> v_s, p_u, p_t
    [2, 14, 15, -1, -1, -1],     # v_s -> x_s, p_u, p_t
    [5, 13, 14, -1, -1, -1],     # x_cn -> v_cn, p_l, p_u
    [4, -1, -1, -1, -1, -1],     # v_cn -> x_cn
    [7, 13, 14, -1, -1, -1],
    [6, -1, -1, -1, -1, -1],
    [9, 13, 14, -1, -1, -1],
    [8, -1, -1, -1, -1, -1],
    [11, 13, 14, -1, -1, -1],
    [10, -1, -1, -1, -1, -1],
    [1, -1, -1, -1, -1, -1],     # p_b -> v_m
    [1, 5, 7, 9, 11, 14],        # p_l -> v_m, valve velocities, p_u
    [3, 5, 7, 9, 11, 13],        # p_u -> v_s, valve velocities, p_l
    [3, -1, -1, -1, -1, -1],     # p_t -> v_s
], dtype=np.int64)


@njit(error_model="numpy")
def _jacobian(ws, dt, prescribed, f_m, P, tab):
    """Finite-difference Jacobian of the residual at the iterate ws[_W_ZS] (its residual at _W_G),
    LU-factored in place (the workspace's jac, piv); its zt, yt, f2, g2 and dz: scratch."""
    n = N_STATES
    for i in range(n):
        for k in range(n):
            ws[_W_JAC + n * i + k] = 0.0
    for grp in range(_N_GROUPS):
        for i in range(n):
            ws[_W_ZT + i] = ws[_W_ZS + i]
        sign = 1.0
        for attempt in range(2):
            for k in range(n):
                if _GROUP_OF[k] == grp:
                    ws[_W_DZ + k] = sign * 1e-7 * max(abs(ws[_W_ZS + k]), _SCALE_C[k])
                    ws[_W_ZT + k] = ws[_W_ZS + k] + ws[_W_DZ + k]
            if _residual(ws, dt, prescribed, f_m, P, tab):
                break
            if attempt == 1:
                return False
            sign = -1.0
        for k in range(n):
            if _GROUP_OF[k] == grp:
                h = ws[_W_DZ + k]
                ws[_W_JAC + n * k + k] = (ws[_W_G2 + k] - ws[_W_G + k]) / h
                for r in range(6):
                    i = _ROWS_OF[k, r]
                    if i >= 0:
                        ws[_W_JAC + n * i + k] = (ws[_W_G2 + i] - ws[_W_G + i]) / h
    if prescribed:
        for k in range(n):
            ws[_W_JAC + k] = 0.0
            ws[_W_JAC + n + k] = 0.0
        ws[_W_JAC] = 1.0
        ws[_W_JAC + n + 1] = 1.0
    return _lu_factor(ws, _W_JAC, _W_PIV, n)


@njit(error_model="numpy")
def jacobian_analytic(zs, dt, prescribed, P, tab, jac):
    """d(residual)/dz at zs (solver coordinates), written out from model.rhs; see
    tests/damper/test_hydraulic_integrators.py for its check against finite differences."""
    n = N_STATES
    ws = np.zeros(BE_WORK)
    for i in range(n):
        ws[_W_ZS + i] = zs[i]
    from_solver_at(ws, _W_ZS, P, ws, _W_YT)
    _jacobian_into(ws, _W_ZS, _W_YT, _W_JAC, _W_DQ, dt, prescribed, P, tab)
    for i in range(n):
        for k in range(n):
            jac[i, k] = ws[_W_JAC + n * i + k]


@njit(error_model="numpy")
def _jacobian_into(ws, oz, oy, oj, odq, dt, prescribed, P, tab):
    """jacobian_analytic of the iterate at ws[oz:oz + 16] into ws[oj:oj + 256] (row major), given
    y = from_solver(zs) at oy (the residual has it) and 4 floats of scratch at odq."""
    n = N_STATES
    for i in range(n):
        for k in range(n):
            ws[oj + N_STATES * i + k] = 0.0
        ws[oj + N_STATES * i + i] = 1.0
    a1, a2, a_s, beta, gam = P[K_A1], P[K_A2], P[K_AS], P[K_BETA], P[K_GAMMA]
    x_m, v_m, x_s, v_s = ws[oy + 0], ws[oy + 1], ws[oy + 2], ws[oy + 3]
    p_b, p_l, p_u, p_t = ws[oy + IP_B], ws[oy + IP_L], ws[oy + IP_U], ws[oy + IP_T]
    e_l = beta_eff(p_l, P) / beta          # dp/dpsi
    e_u = beta_eff(p_u, P) / beta
    if not prescribed:
        mm = P[K_MM]
        ws[oj + N_STATES * 0 + 1] = -dt
        ws[oj + N_STATES * 1 + 1] = 1.0 + dt * P[K_CM] / mm
        ws[oj + N_STATES * 1 + 0] = dt * P[K_KM] / mm
        ws[oj + N_STATES * 1 + IP_L] = dt * a1 / mm * e_l
        ws[oj + N_STATES * 1 + IP_B] = -dt * a2 / mm
    ms = P[K_MS]
    ws[oj + N_STATES * 2 + 3] = -dt
    ws[oj + N_STATES * 3 + 3] = 1.0 + dt * P[K_CS] / ms
    ws[oj + N_STATES * 3 + IP_U] = -dt * a_s / ms * e_u
    ws[oj + N_STATES * 3 + IP_T] = dt * a_s / ms
    w = STOP_WIDTH_M
    for j in range(4):
        b = K_VALVE0 + VALVE_BLOCK * j
        ix = 4 + 2 * j
        if P[b + V_ON] == 0.0:
            continue
        m = P[b + V_MASS]
        x = ws[oy + ix]
        v = ws[oy + ix + 1]
        kst = P[b + V_KSTOP]
        cst = P[b + V_CSTOP]
        dfdx = -P[b + V_K]
        dfdv = -P[b + V_C]
        u = -x
        r = math.sqrt(u * u + w * w)
        dfdx += -kst * 0.5 * (1.0 + u / r) + cst * v * 0.5 * w * w / (r * r * r)
        dfdv += -cst * 0.5 * (1.0 + u / r)
        u = x - P[b + V_STROKE]
        r = math.sqrt(u * u + w * w)
        dfdx += -(kst * 0.5 * (1.0 + u / r) + cst * v * 0.5 * w * w / (r * r * r))
        dfdv += -cst * 0.5 * (1.0 + u / r)
        sa = P[b + V_SDP] * P[b + V_AREA]    # s_dp * pressure area
        ws[oj + N_STATES * ix + ix + 1] = -dt
        ws[oj + N_STATES * (ix + 1) + ix] = -dt / m * dfdx
        ws[oj + N_STATES * (ix + 1) + ix + 1] = 1.0 - dt / m * dfdv
        ws[oj + N_STATES * (ix + 1) + IP_L] = -dt / m * sa * e_l
        ws[oj + N_STATES * (ix + 1) + IP_U] = dt / m * sa * e_u
    # gas chambers
    d_b = P[K_VB0] + a2 * x_m
    ws[oj + N_STATES * IP_B + IP_B] = 1.0 + dt * gam * a2 * v_m / d_b
    ws[oj + N_STATES * IP_B + 1] = dt * gam * p_b * a2 / d_b
    ws[oj + N_STATES * IP_B + 0] = -dt * gam * p_b * a2 * v_m * a2 / (d_b * d_b)
    d_t = P[K_VT0] - a_s * x_s
    ws[oj + N_STATES * IP_T + IP_T] = 1.0 - dt * gam * a_s * v_s / d_t
    ws[oj + N_STATES * IP_T + 3] = -dt * gam * p_t * a_s / d_t
    ws[oj + N_STATES * IP_T + 2] = -dt * gam * p_t * a_s * v_s * a_s / (d_t * d_t)
    # oil chambers (rows in the oil potential)
    cd = P[K_CD]
    dp = p_l - p_u
    for j in range(4):
        ws[odq + j] = 0.0
    # (valve indices from loops, as in model.flows: one compiled open_area and open_area_slope)
    if dp > 0.0:
        a_1 = 0.0
        for j in (0, 2):
            a_1 += open_area(j, ws[oy + 4 + 2 * j], P, tab)
        a_1 += P[K_ABLEED]
        qn = cd * a_1 * phi(dp, P)
        dq_dp = cd * a_1 * phi_slope(dp, P)
        ph = phi(dp, P)
        for j in (0, 2):
            ws[odq + j] = cd * ph * open_area_slope(j, ws[oy + 4 + 2 * j], P, tab)
    else:
        a_3 = 0.0
        for j in (1, 3):
            a_3 += open_area(j, ws[oy + 4 + 2 * j], P, tab)
        a_3 += P[K_ABLEED]
        qn = -cd * a_3 * phi(-dp, P)
        dq_dp = cd * a_3 * phi_slope(-dp, P)
        ph = phi(-dp, P)
        for j in (1, 3):
            ws[odq + j] = -cd * ph * open_area_slope(j, ws[oy + 4 + 2 * j], P, tab)
    # rows g = psi - psi_old - dt beta R / V, R_l = a (a F + A_m1 v_m), R_u = b (-b F - A_s v_s),
    # F = L_l' = -qn / c, a = 1 - psi_l/beta, b = 1 - psi_u/beta, c = the upstream one of a, b
    # (cavitating model, see model.rhs); a = b = c = 1 for the literal model
    cav = P[K_CAV] != 0.0
    a = 1.0 - ws[oz + IP_L] / beta if cav else 1.0
    b = 1.0 - ws[oz + IP_U] / beta if cav else 1.0
    da = -1.0 / beta if cav else 0.0            # da/dpsi_l = db/dpsi_u
    c = a if dp > 0.0 else b
    dc_l = da if dp > 0.0 else 0.0
    dc_u = 0.0 if dp > 0.0 else da
    f_ref = -qn / c
    df_l = -dq_dp * e_l / c + qn / (c * c) * dc_l
    df_u = dq_dp * e_u / c + qn / (c * c) * dc_u
    d_l = P[K_VL0] - a1 * x_m
    cl = dt * beta / d_l
    r_l = a * (a * f_ref + a1 * v_m)
    ws[oj + N_STATES * IP_L + IP_L] = 1.0 - cl * (2.0 * a * da * f_ref + a * a * df_l + da * a1 * v_m)
    ws[oj + N_STATES * IP_L + IP_U] = -cl * a * a * df_u
    ws[oj + N_STATES * IP_L + 1] = -cl * a * a1
    ws[oj + N_STATES * IP_L + 0] = -cl * r_l * a1 / d_l
    d_u = P[K_VU0] + a_s * x_s
    cu = dt * beta / d_u
    r_u = b * (-b * f_ref - a_s * v_s)
    ws[oj + N_STATES * IP_U + IP_U] = 1.0 - cu * (-2.0 * b * da * f_ref - b * b * df_u - da * a_s * v_s)
    ws[oj + N_STATES * IP_U + IP_L] = cu * b * b * df_l
    ws[oj + N_STATES * IP_U + 3] = cu * b * a_s
    ws[oj + N_STATES * IP_U + 2] = cu * r_u * a_s / d_u
    for j in range(4):
        ws[oj + N_STATES * IP_L + 4 + 2 * j] = cl * a * a * ws[odq + j] / c
        ws[oj + N_STATES * IP_U + 4 + 2 * j] = -cu * b * b * ws[odq + j] / c
    if prescribed:
        for k in range(n):
            ws[oj + N_STATES * 0 + k] = 0.0
            ws[oj + N_STATES * 1 + k] = 0.0
        ws[oj + N_STATES * 0 + 0] = 1.0
        ws[oj + N_STATES * 1 + 1] = 1.0


@njit(inline="always")
def _step_end(buf, src, oy0, ow, dt, P):
    """A prescribed step's outputs into buf: the predictor's history (advance_prescribed) shifted, the
    step's mean rate of change from the step start src[oy0:oy0 + 16] in front, and buf[BUF_SENS] =
    d(force at the end)/du from w = dz/du at src[ow:ow + 16] (solver coordinates: dp_l/du = (beta_eff
    / beta) dpsi_l/du). src is buf or the prediction's trial."""
    for i in range(N_STATES):
        buf[BUF_YDOT + N_STATES + i] = buf[BUF_YDOT + i]
        buf[BUF_YDOT + i] = (buf[i] - src[oy0 + i]) / dt
    buf[BUF_SENS] = P[K_A1] * src[ow + IP_L] * beta_eff(buf[IP_L], P) / P[K_BETA] - P[K_A2] * src[ow + IP_B]


@njit(inline="always")
def advance_prescribed(buf, dt, x_end, v_end, nsub, P, tab):
    """Advance buf's state buf[:16] in place over dt with the piston moving at v_end, ending at x_end.

    nsub backward-Euler substeps (the piston interpolated linearly from buf[0] to x_end); a substep
    whose Newton fails is halved, up to MAX_HALVINGS times. Returns False if it could not converge.
    buf[BUF_SENS] = d(force at the end)/d(v_end) of the whole step, chained through the substeps.
    buf[BUF_YDOT:BUF_WORK] (in/out, 32 floats): the last step's mean rate of change of the states,
    then the one before's; Newton starts each substep from the rate extrapolated from the two
    (2 hist[:16] - hist[16:], the states' quadratic extrapolation; a quarter of the linear one's error
    at the ride's median step, so fewer Newton iterations), and this step's mean rate then shifts in.
    buf[BUF_WORK:] is the workspace (PRESCRIBED_WORK floats), which ends with the step's record.
    """
    be = buf[_B_BE:_B_REC]           # _be_solve's workspace: one view for the whole step
    buf[_B_REC + REC.done] = 0.0
    for i in range(N_STATES):
        buf[_B_W + i] = 0.0
        buf[_B_Y0 + i] = buf[i]
        be[_W_YDOT + i] = 2.0 * buf[BUF_YDOT + i] - buf[BUF_YDOT + N_STATES + i]   # the predictor rate
    x0 = buf[0]
    use_pred = True
    h = dt / nsub
    tau = 0.0
    solves = 0
    for s in range(nsub):
        xe = x0 + (x_end - x0) * (s + 1) / nsub
        done = 0.0
        level = 0
        while done < h * (1.0 - 1e-12):
            hh = min(h / (1 << level), h - done)
            xs = buf[0]
            xe_sub = xs + (xe - xs) * hh / (h - done)
            for i in range(N_STATES):
                be[_W_Y + i] = buf[i]
                be[_W_W + i] = buf[_B_W + i]
            be[_W_WARM] = 0.0
            it = _be_solve(be, hh, True, 0.0, xe_sub, v_end, tau + hh, P, tab)
            if it < 0 and use_pred:
                use_pred = False          # retry without the predictor before halving
                for i in range(N_STATES):
                    be[_W_YDOT + i] = 0.0
                continue
            if it < 0:
                level += 1
                if level > MAX_HALVINGS:
                    return False
                continue
            for i in range(N_STATES):
                buf[i] = be[_W_Z + i]
                buf[_B_W + i] = be[_W_W + i]
            done += hh
            tau += hh
            solves += 1
    _step_end(buf, buf, _B_Y0, _B_W, dt, P)
    buf[_B_REC + REC.done] = 1.0
    buf[_B_REC + REC.dt_s] = dt
    buf[_B_REC + REC.rate_m_s] = v_end
    buf[_B_REC + REC.travel_m] = x_end
    buf[_B_REC + REC.substeps] = nsub
    buf[_B_REC + REC.one_solve] = 1.0 if solves == 1 else 0.0
    return True


@njit(inline="always")
def _warm_step(buf, trial, dt, x_end, v_end, P, tab):
    """advance_prescribed's step (one substep) of buf over dt, started from the step recorded in trial
    (as a one-solve advance_prescribed from the same state over the same dt left it; the caller
    checks): Newton starts at its end state moved along its sensitivity, z_p + (dz/du)_p (v_end -
    u_p), with its factored matrix (simplified Newton across the two solves; the same convergence
    test). Uses trial's workspace. False (buf untouched) where this Newton fails: the caller steps
    cold."""
    be = trial[_B_BE:_B_REC]
    du = v_end - trial[_B_REC + REC.rate_m_s]
    for i in range(N_STATES):
        be[_W_ZS + i] += trial[_B_W + i] * du     # the recorded step's last iterate, moved
        be[_W_W + i] = 0.0
        be[_W_Y + i] = buf[i]
    be[_W_WARM] = 1.0
    if _be_solve(be, dt, True, 0.0, x_end, v_end, dt, P, tab) < 0:
        return False
    for i in range(N_STATES):
        buf[i] = be[_W_Z + i]
    _step_end(buf, trial, _B_Y0, _B_BE + _W_W, dt, P)
    return True


@njit(inline="always")
def _buffer_outputs(buf, P):
    """buf[16] = the force of the states in buf[:16], buf[17] = max(0, d force / d rate)."""
    buf[BUF_FORCE] = buf[IP_L] * P[K_A1] - buf[IP_B] * P[K_A2] - P[K_PA] * P[K_A3]
    buf[BUF_SENS] = max(0.0, buf[BUF_SENS])


@njit(error_model="numpy")
def advance_buffer(buf, dt, x_end, v_end, nsub, P, tab):
    """advance_prescribed on buf[:16], then buf[16] = force, buf[17] = max(0, d force / d rate);
    buf[18:50] carries the predictor's history between steps (advance_prescribed),
    buf[50:BUF_SIZE] is the workspace.

    One compiled call per physics step with few arguments (the Python wrapper's cost
    is mostly argument unboxing), and no allocation."""
    if buf.shape[0] < BUF_SIZE:
        raise ValueError("advance_buffer: buf must hold integrate.BUF_SIZE floats")
    ok = advance_prescribed(buf, dt, x_end, v_end, nsub, P, tab)
    _buffer_outputs(buf, P)
    return ok


@njit(error_model="numpy")
def predict_buffer(buf, trial, dt, x_end, v_end, nsub, P, tab):
    """The step advance_buffer(buf, ...) would take, taken on trial (buf is left as it was): buf's
    states, force, sensitivity and predictor history copied into trial, then advance_buffer on it. Its
    workspace then records the step, which advance_from_prediction(buf, trial, ...) starts from."""
    if trial.shape[0] < BUF_SIZE:
        raise ValueError("predict_buffer: trial must hold integrate.BUF_SIZE floats")
    for i in range(BUF_WORK):
        trial[i] = buf[i]
    return advance_buffer(trial, dt, x_end, v_end, nsub, P, tab)


@njit(error_model="numpy")
def advance_from_prediction(buf, trial, dt, x_end, v_end, nsub, P, tab):
    """advance_buffer(buf, dt, x_end, v_end, nsub, P, tab), warm-started from the step
    predict_buffer(buf, trial, ...) took last from buf's present state over the same dt at a rate
    near v_end (the fork coupling's predicted step): Newton starts at the prediction's end state
    moved along its sensitivity, with its factored matrix, and converges by the same test, so the
    step is advance_buffer's to the solver tolerance (NEWTON_TOL), at 0.65-0.75 of its cost.
    At the predicted step's own travel and rate it is the prediction, copied (the same step,
    bit for bit). Without such a prediction (another start state, dt or substep count, none
    since) or where the warm Newton fails, it is advance_buffer itself. The prediction is spent
    either way."""
    if buf.shape[0] < BUF_SIZE or trial.shape[0] < BUF_SIZE:
        raise ValueError("advance_from_prediction: buf and trial must hold integrate.BUF_SIZE floats")
    usable = (trial[_B_REC + REC.done] != 0.0 and trial[_B_REC + REC.dt_s] == dt
              and trial[_B_REC + REC.substeps] == nsub)
    trial[_B_REC + REC.done] = 0.0
    if usable:
        for i in range(N_STATES):
            if trial[_B_Y0 + i] != buf[i]:
                usable = False
    if usable and trial[_B_REC + REC.travel_m] == x_end and trial[_B_REC + REC.rate_m_s] == v_end:
        for i in range(BUF_WORK):       # the predicted step is this step
            buf[i] = trial[i]
        return True
    if usable and trial[_B_REC + REC.one_solve] != 0.0 and _warm_step(buf, trial, dt, x_end, v_end, P, tab):
        _buffer_outputs(buf, P)
        return True
    return advance_buffer(buf, dt, x_end, v_end, nsub, P, tab)


@njit(error_model="numpy")
def run_force_sine(y, t0, t_eval, nsub, f0, omega, phase, P, tab, out):
    """Force mode over the output grid t_eval (F = f0 sin(omega t + phase)); rows into out, y (in/out)
    the state.

    Returns the index of the first output row it could not reach (len(t_eval) if all).
    """
    ws = np.zeros(BE_WORK)      # y, its predictor rate ydot, the solve's z and scratch (_be_solve)
    for i in range(N_STATES):
        ws[_W_Y + i] = y[i]
    t = t0
    for k in range(t_eval.shape[0]):
        t_target = t_eval[k]
        if t_target > t:
            h = (t_target - t) / nsub
            for s in range(nsub):
                done = 0.0
                level = 0
                use_pred = True
                while done < h * (1.0 - 1e-12):
                    hh = min(h / (1 << level), h - done)
                    te = t + done + hh
                    f_m = f0 * math.sin(omega * te + phase)
                    ws[_W_WARM] = 0.0
                    it = _be_solve(ws, hh, False, f_m, 0.0, 0.0, 0.0, P, tab)
                    if it < 0 and use_pred:
                        use_pred = False
                        for i in range(N_STATES):
                            ws[_W_YDOT + i] = 0.0
                        continue
                    if it < 0:
                        level += 1
                        if level > MAX_HALVINGS:
                            for i in range(N_STATES):
                                y[i] = ws[_W_Y + i]
                            return k
                        continue
                    for i in range(N_STATES):
                        ws[_W_YDOT + i] = (ws[_W_Z + i] - ws[_W_Y + i]) / hh
                        ws[_W_Y + i] = ws[_W_Z + i]
                    use_pred = True
                    done += hh
                t += h
            t = t_target
        for i in range(N_STATES):
            out[k, i] = ws[_W_Y + i]
    for i in range(N_STATES):
        y[i] = ws[_W_Y + i]
    return t_eval.shape[0]


@dataclass(frozen=True)
class SineForce:
    """F_m = amplitude sin(omega t + phase) (paper III.B)."""

    amplitude_n: float
    omega_rad_s: float
    phase_rad: float = 0.0

    def __call__(self, t):
        return self.amplitude_n * np.sin(self.omega_rad_s * t + self.phase_rad)


class FastIntegrator:
    """Compiled backward Euler with `substeps` substeps per output interval."""

    name = "fast"

    def __init__(self, substeps: int = 8):
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.substeps = int(substeps)

    def run_force(self, packed, y0: np.ndarray, t_eval: np.ndarray, force: SineForce) -> np.ndarray:
        P, tab = packed
        y = np.array(y0, dtype=float)
        out = np.empty((len(t_eval), N_STATES))
        reached = run_force_sine(y, float(t_eval[0]), np.asarray(t_eval, float), self.substeps,
                                 force.amplitude_n, force.omega_rad_s, force.phase_rad, P, tab, out)
        if reached < len(t_eval):
            raise SimulationDiverged(float(t_eval[reached]), "implicit step did not converge "
                                     "(a chamber emptied or the piston left its stroke)")
        return out


@njit(error_model="numpy")
def _jac_fd(y, f_m, P, tab, scale, jac):
    n = N_STATES
    f = np.empty(n)
    f2 = np.empty(n)
    zt = np.empty(n)
    rhs(y, f_m, P, tab, f)
    for k in range(n):
        for i in range(n):
            zt[i] = y[i]
        h = 1e-7 * max(abs(y[k]), scale[k])
        zt[k] = y[k] + h
        rhs(zt, f_m, P, tab, f2)
        for i in range(n):
            jac[i, k] = (f2[i] - f[i]) / h


class ReferenceIntegrator:
    """scipy.integrate.solve_ivp, Radau (stiff, L-stable, order 5), tight tolerance."""

    name = "reference"

    def __init__(self, rtol: float = 1e-8, atol_scale: float = 1e-9, method: str = "Radau"):
        self.rtol = rtol
        self.atol = atol_scale * _SCALE
        self.method = method

    def run_force(self, packed, y0: np.ndarray, t_eval: np.ndarray, force: SineForce) -> np.ndarray:
        P, tab = packed
        out = np.empty(N_STATES)

        def fun(t, y):
            rhs(y, float(force(t)), P, tab, out)
            return out.copy()

        def jac(t, y):
            j = np.empty((N_STATES, N_STATES))
            _jac_fd(y, float(force(t)), P, tab, _SCALE, j)
            return j

        from scipy.integrate import solve_ivp  # only the reference integrator needs scipy's ODE solvers

        sol = solve_ivp(fun, (float(t_eval[0]), float(t_eval[-1])), np.asarray(y0, float), method=self.method,
                        t_eval=t_eval, rtol=self.rtol, atol=self.atol, jac=jac,
                        max_step=float(t_eval[1] - t_eval[0]) if len(t_eval) > 1 else np.inf)
        if sol.status != 0:
            t_fail = float(sol.t[-1]) if len(sol.t) else float(t_eval[0])
            raise SimulationDiverged(t_fail, f"reference integrator failed: {sol.message}")
        return sol.y.T.copy()


def get_integrator(name: str, **kw):
    if name == "fast":
        return FastIntegrator(**kw)
    if name == "reference":
        return ReferenceIntegrator(**kw)
    raise ValueError(f"unknown integrator '{name}'; choose fast or reference")
