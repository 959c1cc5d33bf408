"""The 16-state right-hand side of the auto-tuning damper, as pure compiled functions.

State vector y (SI), in this order (see `STATE_NAMES`):

    x_m v_m | x_s v_s | x_cn v_cn x_rn v_rn x_cb v_cb x_rb v_rb | p_b p_l p_u p_t

Equations: Mao & Chen III.C-H (restated in docs/damper.md, "The model"), with the
completion the paper leaves out:

- valves: m x'' + C x' + k x + preload = s_dp (p_l - p_u) A + s_g m g + stop force.
  s_dp = +1 for the contraction valves (cn, cb), -1 for the rebound ones; s_g is the
  paper's gravity sign per valve (cn -, rn +, cb +, rb -). Seat (x = 0) and stroke end
  are one-sided, critically damped penalty stops of natural frequency w_stop, smoothed
  over STOP_WIDTH_M (10 um) so the right-hand side stays C1 there.
- orifices: Q = Cd A phi(dp), phi(dp) = sqrt(2/rho) dp / (dp^2 + dp_lam^2)^(1/4): the
  square root far from zero, linear (laminar core) below ~dp_lam, so the rhs is Lipschitz.
  A1 = area(cn) + area(cb) + bleed carries Q1 (lower -> upper), A3 = area(rn) + area(rb)
  + bleed carries Q3.
- oil: literal model (paper III.G): p' = beta (inflow - V') / V. Cavitating model:
  beta_eff = beta u^2/(u^2 + knee^2), u = p - p_vap: the oil turns compliant near the
  vapour pressure, so p stays above p_vap and a falling pressure opens vapour volume
  instead; written so that the liquid volume L = V / (1 - psi/beta) of each chamber
  changes exactly by the flows (see rhs), so vapour refills with the oil that flows in.

The parameters are packed into a flat float64 vector `P` and a valve table array
(`pack`), so the compiled functions stay pure: rhs(y, f_m, P, tab, out). The `_at` forms
(rhs_at, flows_at, volumes_ok_at) read a state at an offset of a larger array, so the
integrator keeps its vectors in one workspace (forksim.damper.integrate); the compiled
functions use numba's "numpy" error model as the integrator's do (IEEE division: the
parameters are validated positive where they divide).
"""

from __future__ import annotations

import math

import numpy as np

from forksim.damper.params import MAX_TABLE_POINTS, VALVE_NAMES, DamperParams
from forksim.jit import njit

STATE_NAMES = ("x_m", "v_m", "x_s", "v_s", "x_cn", "v_cn", "x_rn", "v_rn", "x_cb", "v_cb",
               "x_rb", "v_rb", "p_b", "p_l", "p_u", "p_t")
N_STATES = 16
IX_M, IV_M, IX_S, IV_S = 0, 1, 2, 3
IX_VALVE = (4, 6, 8, 10)          # cn rn cb rb positions (velocities at +1)
IP_B, IP_L, IP_U, IP_T = 12, 13, 14, 15

# packed parameter vector layout
K_MM, K_A1, K_A2, K_A3, K_CM, K_KM, K_MS, K_AS, K_CS = range(9)
K_VB0, K_VL0, K_VU0, K_VT0, K_PA, K_BETA, K_GAMMA, K_CD, K_RHO = range(9, 18)
K_DPLAM, K_PVAP, K_KNEE, K_ABLEED, K_G, K_CAV, K_ORIFICE = range(18, 25)
K_VALVE0 = 30
VALVE_BLOCK = 12
V_MASS, V_K, V_C, V_PRE, V_STROKE, V_AREA, V_SDP, V_SG, V_NPTS, V_KSTOP, V_CSTOP, V_ON = range(12)
N_PACKED = K_VALVE0 + 4 * VALVE_BLOCK

# paper III.D: sign of the pressure force and of gravity in each valve's equation
_S_DP = {"cn": 1.0, "rn": -1.0, "cb": 1.0, "rb": -1.0}
_S_G = {"cn": -1.0, "rn": 1.0, "cb": 1.0, "rb": -1.0}

STOP_WIDTH_M = 1e-5       # smoothing width of the valve stops (1 % of a mm stroke)

# natural scales of the states: FD Jacobian steps and Newton convergence are measured in these
STATE_SCALE = np.array([1e-3, 1.0, 1e-3, 1.0] + [1e-3, 1.0] * 4 + [1e5] * 4)


def pack(params: DamperParams, *, cavitation: bool = True, qr_valves: bool = True
         ) -> tuple[np.ndarray, np.ndarray]:
    """Flatten params for the compiled functions: (P, tab) with tab[j, 0|1, :] = x | area."""
    P = np.zeros(N_PACKED)
    p = params
    P[K_MM], P[K_A1], P[K_A2], P[K_A3] = p.piston_mass_kg, p.piston_area_top_m2, p.piston_area_bottom_m2, p.rod_area_m2
    P[K_CM], P[K_KM] = p.piston_damping_n_s_m, p.main_spring_n_m
    P[K_MS], P[K_AS], P[K_CS] = p.film_mass_kg, p.film_area_m2, p.film_damping_n_s_m
    P[K_VB0], P[K_VL0], P[K_VU0], P[K_VT0] = p.v_b0_m3, p.v_l0_m3, p.v_u0_m3, p.v_t0_m3
    P[K_PA], P[K_BETA], P[K_GAMMA], P[K_CD], P[K_RHO] = (p.atmospheric_pressure_pa, p.bulk_modulus_pa, p.gamma,
                                                        p.discharge_coefficient, p.oil_density_kg_m3)
    P[K_DPLAM], P[K_PVAP], P[K_KNEE], P[K_ABLEED], P[K_G] = (p.laminar_dp_pa, p.vapour_pressure_pa,
                                                             p.cavitation_knee_pa, p.bleed_area_m2, p.gravity_m_s2)
    P[K_CAV] = 1.0 if cavitation else 0.0
    # phi's constant sqrt(2 / rho), computed once (the same correctly rounded value compiled code gets)
    P[K_ORIFICE] = math.sqrt(2.0 / p.oil_density_kg_m3)
    tab = np.zeros((4, 2, MAX_TABLE_POINTS))
    w = p.stop_frequency_rad_s
    for j, name in enumerate(VALVE_NAMES):
        v = getattr(p, name)
        b = K_VALVE0 + VALVE_BLOCK * j
        P[b + V_MASS], P[b + V_K], P[b + V_C], P[b + V_PRE] = v.mass_kg, v.spring_n_m, v.damping_n_s_m, v.preload_n
        P[b + V_STROKE], P[b + V_AREA] = v.stroke_m, v.pressure_area_m2
        P[b + V_SDP], P[b + V_SG] = _S_DP[name], _S_G[name]
        P[b + V_NPTS] = len(v.open_area_table)
        P[b + V_KSTOP] = v.mass_kg * w * w
        P[b + V_CSTOP] = 2.0 * v.mass_kg * w
        P[b + V_ON] = 0.0 if (name in ("cb", "rb") and not qr_valves) else 1.0
        for i, (x, a) in enumerate(v.open_area_table):
            tab[j, 0, i], tab[j, 1, i] = x, a
    return P, tab


@njit(error_model="numpy")
def open_area(j, x, P, tab):
    """Open area of valve j at displacement x (piecewise linear, 0 below the first point)."""
    b = K_VALVE0 + VALVE_BLOCK * j
    if P[b + V_ON] == 0.0:
        return 0.0
    n = int(P[b + V_NPTS])
    if x < tab[j, 0, 0]:
        return 0.0
    for i in range(1, n):
        if x < tab[j, 0, i]:
            x0 = tab[j, 0, i - 1]
            a0 = tab[j, 1, i - 1]
            return a0 + (tab[j, 1, i] - a0) * (x - x0) / (tab[j, 0, i] - x0)
    return tab[j, 1, n - 1]


@njit(error_model="numpy")
def open_area_slope(j, x, P, tab):
    """d(open area)/dx of valve j at x (right-hand slope at breakpoints)."""
    b = K_VALVE0 + VALVE_BLOCK * j
    if P[b + V_ON] == 0.0:
        return 0.0
    n = int(P[b + V_NPTS])
    if x < tab[j, 0, 0]:
        return 0.0
    for i in range(1, n):
        if x < tab[j, 0, i]:
            return (tab[j, 1, i] - tab[j, 1, i - 1]) / (tab[j, 0, i] - tab[j, 0, i - 1])
    return 0.0


@njit(error_model="numpy")
def phi_slope(dp, P):
    """d phi / d dp (dp >= 0): sqrt(2/rho) (dp^2/2 + lam^2) (dp^2 + lam^2)^(-5/4)."""
    lam = P[K_DPLAM]
    q = dp * dp + lam * lam
    return P[K_ORIFICE] * (0.5 * dp * dp + lam * lam) / (q * math.sqrt(math.sqrt(q)))


@njit(error_model="numpy")
def phi(dp, P):
    """Regularised orifice law sqrt(2 dp / rho) with a laminar core (dp >= 0)."""
    lam = P[K_DPLAM]
    return P[K_ORIFICE] * dp / math.sqrt(math.sqrt(dp * dp + lam * lam))


@njit(error_model="numpy")
def beta_eff(p, P):
    """Bulk modulus of the oil at pressure p: constant (literal) or softening near vapour.

    Cavitating: beta u^2 / (u^2 + knee^2), u = p - p_vap: full stiffness well above the
    floor, zero at it, so a falling pressure opens vapour volume instead of going below
    p_vap (a barotropic cavitation model). Below the floor (never reached by a solved
    state) a tiny positive value.
    """
    beta = P[K_BETA]
    if P[K_CAV] == 0.0:
        return beta
    u = p - P[K_PVAP]
    if u <= 0.0:
        return 1e-12 * beta
    k = P[K_KNEE]
    return beta * u * u / (u * u + k * k)


@njit(error_model="numpy")
def oil_potential(p, P):
    """psi = beta * integral dp / beta_eff (pressure units): the oil's strain times beta.

    Literal model: psi = p. Cavitating: psi = u - knee^2 / u (u = p - p_vap), which runs
    to -inf at the floor: -psi / beta is then the vapour volume fraction. The implicit
    solver works in psi, in which the oil rows are smooth and well scaled.
    """
    if P[K_CAV] == 0.0:
        return p
    u = p - P[K_PVAP]
    if u <= 0.0:
        return -1e300
    k = P[K_KNEE]
    return u - k * k / u


@njit(error_model="numpy")
def oil_pressure(psi, P):
    """Inverse of oil_potential: u^2 - psi u - knee^2 = 0, u > 0, without cancellation."""
    if P[K_CAV] == 0.0:
        return psi
    k = P[K_KNEE]
    r = math.sqrt(psi * psi + 4.0 * k * k)
    if psi >= 0.0:
        u = 0.5 * (psi + r)
    else:
        u = 2.0 * k * k / (r - psi)
    return P[K_PVAP] + u


@njit(inline="always")
def flows_at(y, o, P, tab):
    """(Q1, Q3, A1, A3) of the state y[o:o + 16]: flow lower->upper and upper->lower, and the open
    areas carrying them. (Offset forms like this one let the integrator keep every vector in one
    workspace array: numba counts a reference for each array a compiled call is handed.)"""
    # A1 = area(cn) + area(cb) + bleed, A3 = area(rn) + area(rb) + bleed, summed in that order; the
    # valve index comes from a loop, so numba compiles open_area once (a literal index would compile
    # it once per value)
    a1 = 0.0
    for j in (0, 2):
        a1 += open_area(j, y[o + 4 + 2 * j], P, tab)
    a1 += P[K_ABLEED]
    a3 = 0.0
    for j in (1, 3):
        a3 += open_area(j, y[o + 4 + 2 * j], P, tab)
    a3 += P[K_ABLEED]
    dp = y[o + IP_L] - y[o + IP_U]
    cd = P[K_CD]
    if dp > 0.0:
        return cd * a1 * phi(dp, P), 0.0, a1, a3
    return 0.0, cd * a3 * phi(-dp, P), a1, a3


@njit(inline="always")
def flows(y, P, tab):
    """(Q1, Q3, A1, A3): flow lower->upper and upper->lower, and the open areas carrying them."""
    return flows_at(y, 0, P, tab)


@njit(error_model="numpy")
def valve_force(j, x, v, dp, P):
    """Net force on valve j at displacement x, velocity v, dp = p_l - p_u, except inertia
    (pressure, gravity, spring, damping, stops)."""
    b = K_VALVE0 + VALVE_BLOCK * j
    m = P[b + V_MASS]
    f = (P[b + V_SDP] * dp * P[b + V_AREA] + P[b + V_SG] * m * P[K_G]
         - P[b + V_PRE] - P[b + V_K] * x - P[b + V_C] * v)
    kst = P[b + V_KSTOP]
    cst = P[b + V_CSTOP]
    w = STOP_WIDTH_M
    # seat (x < 0) and stroke end (x > stroke): penalty springs smoothed over STOP_WIDTH_M
    # (a C1 contact keeps Newton's matrix honest across the contact), damped while in contact
    u = -x
    r = math.sqrt(u * u + w * w)
    f += kst * 0.5 * (u + r) - cst * v * 0.5 * (1.0 + u / r)
    u = x - P[b + V_STROKE]
    r = math.sqrt(u * u + w * w)
    f -= kst * 0.5 * (u + r) + cst * v * 0.5 * (1.0 + u / r)
    return f


@njit(inline="always")
def rhs_at(y, oy, f_m, P, tab, out, oo):
    """rhs of the state y[oy:oy + 16], written into out[oo:oo + 16] (y and out may be one array)."""
    a1 = P[K_A1]
    a2 = P[K_A2]
    a_s = P[K_AS]
    g = P[K_G]
    x_m = y[oy + IX_M]
    v_m = y[oy + IV_M]
    x_s = y[oy + IX_S]
    v_s = y[oy + IV_S]
    p_b = y[oy + IP_B]
    p_l = y[oy + IP_L]
    p_u = y[oy + IP_U]
    p_t = y[oy + IP_T]
    out[oo + 0] = v_m
    out[oo + 1] = (f_m - p_l * a1 + p_b * a2 + P[K_PA] * P[K_A3] - P[K_MM] * g
                   - P[K_CM] * v_m - P[K_KM] * x_m) / P[K_MM]
    out[oo + 2] = v_s
    out[oo + 3] = ((p_u - p_t) * a_s - P[K_MS] * g - P[K_CS] * v_s) / P[K_MS]
    for j in range(4):
        b = K_VALVE0 + VALVE_BLOCK * j
        if P[b + V_ON] == 0.0:
            out[oo + 4 + 2 * j] = 0.0
            out[oo + 5 + 2 * j] = 0.0
        else:
            out[oo + 4 + 2 * j] = y[oy + 5 + 2 * j]
            out[oo + 5 + 2 * j] = valve_force(j, y[oy + 4 + 2 * j], y[oy + 5 + 2 * j], p_l - p_u, P) / P[b + V_MASS]
    q1, q3, _, _ = flows_at(y, oy, P, tab)
    gam = P[K_GAMMA]
    out[oo + IP_B] = -gam * p_b * a2 * v_m / (P[K_VB0] + a2 * x_m)
    if P[K_CAV] == 0.0:      # paper III.G as printed
        out[oo + IP_L] = P[K_BETA] * (a1 * v_m - q1 + q3) / (P[K_VL0] - a1 * x_m)
        out[oo + IP_U] = P[K_BETA] * (-a_s * v_s + q1 - q3) / (P[K_VU0] + a_s * x_s)
    else:
        # liquid-volume-conserving form. A chamber holds liquid of reference volume L and
        # vapour; with e = psi/beta its volume is V = L (1 - e) (e = p/beta: liquid strain;
        # e < 0: -L e is vapour). Orifices pass liquid at the upstream state, so
        # L' = Q / (1 - e_upstream) leaves one chamber and enters the other exactly, and
        # psi' = beta (1 - e) ((1 - e) L' - V') / V.
        el = 1.0 - oil_potential(p_l, P) / P[K_BETA]
        eu = 1.0 - oil_potential(p_u, P) / P[K_BETA]
        dl_ref = q3 / eu - q1 / el          # L_l'; L_u' = -L_l'
        out[oo + IP_L] = beta_eff(p_l, P) * el * (el * dl_ref + a1 * v_m) / (P[K_VL0] - a1 * x_m)
        out[oo + IP_U] = beta_eff(p_u, P) * eu * (-eu * dl_ref - a_s * v_s) / (P[K_VU0] + a_s * x_s)
    out[oo + IP_T] = gam * p_t * a_s * v_s / (P[K_VT0] - a_s * x_s)


@njit(inline="always")
def rhs(y, f_m, P, tab, out):
    """dy/dt for driving force f_m on the piston (positive compressing). Pure; writes `out`."""
    rhs_at(y, 0, f_m, P, tab, out, 0)


@njit(error_model="numpy")
def damper_force(y, P):
    """Force on the fork, positive resisting compression: p_l A_m1 - p_b A_m2 - p_a A_m3."""
    return y[IP_L] * P[K_A1] - y[IP_B] * P[K_A2] - P[K_PA] * P[K_A3]


@njit(inline="always")
def volumes_ok_at(x_m, x_s, P):
    """True while every chamber keeps a positive volume at piston travel x_m and film travel x_s."""
    return (P[K_VB0] + P[K_A2] * x_m > 0.0 and P[K_VL0] - P[K_A1] * x_m > 0.0
            and P[K_VU0] + P[K_AS] * x_s > 0.0 and P[K_VT0] - P[K_AS] * x_s > 0.0)


@njit(error_model="numpy")
def volumes_ok(y, P):
    """True while every chamber keeps a positive volume."""
    return volumes_ok_at(y[IX_M], y[IX_S], P)


def rhs_py(params_packed: tuple[np.ndarray, np.ndarray], y: np.ndarray, f_m: float) -> np.ndarray:
    """Convenience: dy/dt as a new array."""
    out = np.empty(N_STATES)
    rhs(np.asarray(y, dtype=float), float(f_m), params_packed[0], params_packed[1], out)
    return out
