"""The auto-tuning damper of Mao & Chen as a fork damper (the `Damper` protocol).

The fork's slide joint is the main piston: each physics step MuJoCo prescribes its
travel and rate, and `advance` integrates the other 14 states (film, four valves,
four pressures) over the step with one compiled backward-Euler solve (see
`forksim.damper.integrate.advance_prescribed`). The force on the fork is
p_l A_m1 - p_b A_m2 - p_a A_m3 (positive resisting compression); the main spring
is the fork's, not ours.

Logged flags (0/1 floats):
- `locked_out`: the compression circuit is shut: the contraction spool cn and the
  contraction QR cb both pass no oil (open area zero), so the fork can compress only
  through the bleed and the oil's compliance. (Not "cn and rn shut": the bike's rebound
  spool cracks at 40 N so the fork returns to sag, and would flag every extension.)
- `qr_open`: a quick-release valve (cb or rb) passes oil.
"""

from __future__ import annotations

import math

import numpy as np

from forksim.damper.integrate import (BUF_FORCE, BUF_RECORD, BUF_SENS, BUF_SIZE, BUF_WORK, BUF_YDOT, REC,
                                      advance_from_prediction, predict_buffer)
from forksim.damper.model import (IP_B, IP_L, IP_T, IP_U, IX_S, IX_VALVE, K_VALVE0, N_STATES, V_K,
                                  V_KSTOP, V_MASS, V_PRE, V_SG, V_STROKE, VALVE_BLOCK, damper_force, flows,
                                  open_area, pack)
from forksim.damper.params import BIKE, DamperParams
from forksim.errors import ParameterError, SimulationDiverged
from forksim.jit import njit

STATE_NAMES = ("p_b_pa", "p_l_pa", "p_u_pa", "p_t_pa", "x_cn_m", "x_rn_m", "x_cb_m", "x_rb_m",
               "q1_m3_s", "q3_m3_s", "x_s_m", "v_s_m_s", "locked_out", "qr_open")
N_LOGGED = len(STATE_NAMES)


@njit
def state_into(y, P, tab, out):
    """The logged values (STATE_NAMES order) of the 16-state vector y, written into out (one
    compiled call: `state()` and the ride's fused fork step both use it)."""
    q1, q3, _, _ = flows(y, P, tab)
    cn_open = cb_open = rb_open = False
    for j in (0, 2, 3):     # cn, cb, rb (the index from a loop: one compiled open_area, model.flows)
        is_open = open_area(j, y[IX_VALVE[j]], P, tab) > 0.0
        if j == 0:
            cn_open = is_open
        elif j == 2:
            cb_open = is_open
        else:
            rb_open = is_open
    qr = cb_open or rb_open
    out[0] = y[IP_B]
    out[1] = y[IP_L]
    out[2] = y[IP_U]
    out[3] = y[IP_T]
    out[4] = y[IX_VALVE[0]]
    out[5] = y[IX_VALVE[1]]
    out[6] = y[IX_VALVE[2]]
    out[7] = y[IX_VALVE[3]]
    out[8] = q1
    out[9] = q3
    out[10] = y[IX_S]
    out[11] = y[IX_S + 1]
    out[12] = 0.0 if (cn_open or cb_open) else 1.0
    out[13] = 1.0 if qr else 0.0


def equilibrium_state(params: DamperParams, travel_m: float, P: np.ndarray | None = None) -> np.ndarray:
    """The 16-state vector at rest at travel x_m: no flow (p_l = p_u), film balanced,
    gas chambers at their adiabatic pressures, oil mass as at the initial state,
    valves where their springs, weight and seat/stroke stops balance."""
    p = params
    if P is None:
        P, _ = pack(p)
    y = np.zeros(N_STATES)
    y[0] = travel_m
    a1, a_s = p.piston_area_top_m2, p.film_area_m2
    beta = p.bulk_modulus_pa
    # oil mass (as liquid volume at p = 0 reference, rho ~ exp(p / beta))
    w0 = p.v_l0_m3 * math.exp(p.p_l0_pa / beta) + p.v_u0_m3 * math.exp(p.p_u0_pa / beta)
    film_dp = p.film_mass_kg * p.gravity_m_s2 / a_s
    v_l = p.v_l0_m3 - a1 * travel_m
    x_s = a1 * travel_m / a_s
    for _ in range(30):   # Newton on the film position: oil fills both chambers at the gas pressure
        v_t = p.v_t0_m3 - a_s * x_s
        if v_t <= 0:
            raise SimulationDiverged(0.0, f"reset at travel {travel_m:g} m empties the top gas chamber")
        p_t = p.p_t0_pa * (p.v_t0_m3 / v_t) ** p.gamma
        p_oil = p_t + film_dp
        v_u = p.v_u0_m3 + a_s * x_s
        e = math.exp(p_oil / beta)
        r = (v_l + v_u) * e - w0
        dpt = p.gamma * p_t * a_s / v_t
        dr = a_s * e + (v_l + v_u) * e * dpt / beta
        step = r / dr
        x_s -= step
        if abs(step) < 1e-15:
            break
    v_t = p.v_t0_m3 - a_s * x_s
    p_t = p.p_t0_pa * (p.v_t0_m3 / v_t) ** p.gamma
    y[IX_S] = x_s
    y[IP_T] = p_t
    y[IP_U] = y[IP_L] = p_t + film_dp
    y[IP_B] = p.p_b0_pa * (p.v_b0_m3 / (p.v_b0_m3 + p.piston_area_bottom_m2 * travel_m)) ** p.gamma
    for j, ix in enumerate(IX_VALVE):
        b = K_VALVE0 + VALVE_BLOCK * j
        f0 = P[b + V_SG] * P[b + V_MASS] * p.gravity_m_s2 - P[b + V_PRE]   # net force at x = 0, dp = 0
        k, kst, stroke = P[b + V_K], P[b + V_KSTOP], P[b + V_STROKE]
        if f0 <= 0.0:
            x = f0 / (k + kst)                     # pressed onto the seat
        elif k > 0.0 and f0 / k <= stroke:
            x = f0 / k
        else:
            x = stroke + (f0 - k * stroke) / (k + kst)   # against the stroke end
        y[ix] = x
    return y


class AutoTuningDamper:
    """Mao & Chen's self-tuning damper with quick-release valves, advanced once per physics step.

    params: the damper parameters (default `BIKE`). cavitation: floor the oil near its
    vapour pressure (True) or the paper's literal model (False). qr_valves=False holds
    the quick-release valves cb and rb shut (the ablation). substeps: backward-Euler
    substeps per advance (1 by default: measured to be enough at 1 ms, see docs/damper.md).
    """

    state_names = STATE_NAMES

    def __init__(self, params: DamperParams | None = None, *, cavitation: bool = True,
                 qr_valves: bool = True, substeps: int = 1):
        self.params = BIKE if params is None else params
        if not isinstance(self.params, DamperParams):
            raise ParameterError(f"AutoTuningDamper: params must be DamperParams, got {type(self.params).__name__}")
        if int(substeps) < 1:
            raise ParameterError(f"AutoTuningDamper: substeps must be >= 1, got {substeps}")
        self.cavitation = bool(cavitation)
        self.qr_valves = bool(qr_valves)
        self.substeps = int(substeps)
        self._P, self._tab = pack(self.params, cavitation=self.cavitation, qr_valves=self.qr_valves)
        # buf = 16 states, force, rate sensitivity, predictor history, the step's workspace
        # (one array, one cheap compiled call that allocates nothing; see integrate.BUF_SIZE)
        self._buf = np.zeros(BUF_SIZE)
        self._y = self._buf[:N_STATES]
        # predict's copy of buf: its step, which the next advance from the same state starts from
        self._trial = np.zeros(BUF_SIZE)
        self._t = 0.0
        self._lo = -self.params.piston_extension_m - 1e-9
        self._hi = self.params.piston_stroke_m + 1e-9
        self.reset(0.0)

    # -- Damper protocol -------------------------------------------------------------
    def reset(self, travel_m: float) -> None:
        travel_m = float(travel_m)
        self._check_travel(travel_m)
        self._y[:] = equilibrium_state(self.params, travel_m, self._P)
        self._buf[BUF_YDOT:BUF_WORK] = 0.0      # no predictor history after a reset
        self._trial[BUF_RECORD + REC.done] = 0.0    # nor a prediction to start from
        if not self.qr_valves:
            self._y[IX_VALVE[2]] = self._y[IX_VALVE[3]] = 0.0
        self._t = 0.0
        self._buf[BUF_FORCE] = float(damper_force(self._y, self._P))
        # at rest every valve is shut and nothing flows: no local damping until it moves
        self._buf[BUF_SENS] = 0.0

    def advance(self, dt_s: float, travel_m: float, rate_m_s: float) -> None:
        dt_s, travel_m, rate_m_s = float(dt_s), float(travel_m), float(rate_m_s)   # numpy scalars, 0-d arrays
        if not self._lo <= travel_m <= self._hi:      # also refuses NaN
            self._check_travel(float(travel_m))
        if not dt_s > 0.0:
            raise SimulationDiverged(self._t, f"auto-tuning damper: dt_s must be > 0, got {dt_s}")
        # warm-started from the last predict() where that was a step from this state over dt_s
        if not advance_from_prediction(self._buf, self._trial, dt_s, travel_m, rate_m_s, self.substeps, self._P,
                                       self._tab):
            raise self.convergence_error(travel_m, rate_m_s)
        self._t += dt_s

    def force_n(self) -> float:
        return float(self._buf[BUF_FORCE])

    def rate_sensitivity_n_s_m(self) -> float:
        return float(self._buf[BUF_SENS])

    def state(self) -> np.ndarray:
        out = np.empty(N_LOGGED)
        state_into(self._y, self._P, self._tab, out)
        return out

    def predict(self, dt_s: float, travel_m: float, rate_m_s: float) -> tuple[float, float] | None:
        """(force_n, rate_sensitivity_n_s_m) at the end of the step `advance(dt_s, travel_m, rate_m_s)`
        would take, without taking it (the protocol's optional predictor: the coupling linearises the
        damper's force about it). None where that step would be refused or does not converge."""
        dt_s, travel_m, rate_m_s = float(dt_s), float(travel_m), float(rate_m_s)
        if not (self._lo <= travel_m <= self._hi and dt_s > 0.0 and math.isfinite(rate_m_s)):
            return None
        # the step on a copy of the buffer (its states, force, sensitivity and predictor history), by the
        # one compiled step: buf is left as it was; the next advance from here starts from it
        if not predict_buffer(self._buf, self._trial, dt_s, travel_m, rate_m_s, self.substeps, self._P, self._tab):
            return None
        return float(self._trial[BUF_FORCE]), float(self._trial[BUF_SENS])

    # -- for the coupling's compiled mode (forksim.fork.coupling) ---------------------------
    def compiled_parts(self) -> tuple:
        """(buf, trial, P, tab, substeps, travel_lo_m, travel_hi_m): what `advance` and `predict` hand
        the compiled step, so a compiled loop can make exactly the same calls (predict_buffer on buf
        into trial, advance_from_prediction on buf from trial; buf is this damper's live state, so
        force_n(), state() etc. stay true, and trial its last prediction, so an advance here after
        a compiled prediction starts from it as the compiled one would). Call `add_time` after."""
        return self._buf, self._trial, self._P, self._tab, self.substeps, self._lo, self._hi

    def add_time(self, t_s: float) -> None:
        """Account for steps advanced by a compiled loop (the clock only labels errors)."""
        self._t += float(t_s)

    def convergence_error(self, travel_m: float, rate_m_s: float) -> SimulationDiverged:
        """The error `advance` raises when the implicit step fails (same words for any caller)."""
        return SimulationDiverged(self._t, f"auto-tuning damper: implicit step did not converge at travel "
                                  f"{travel_m:.4f} m, rate {rate_m_s:.3f} m/s")

    # -- extras -----------------------------------------------------------------------
    @property
    def usable_travel_m(self) -> float:
        return self.params.usable_travel_m

    @property
    def full_state(self) -> np.ndarray:
        """The 16-state vector (see forksim.damper.model.STATE_NAMES); a copy."""
        return self._y.copy()

    def _check_travel(self, travel_m: float) -> None:
        if not math.isfinite(travel_m):
            raise SimulationDiverged(self._t, f"auto-tuning damper: travel is not finite ({travel_m})")
        lo = -self.params.piston_extension_m
        hi = self.params.piston_stroke_m
        if not (math.isfinite(travel_m) and lo - 1e-9 <= travel_m <= hi + 1e-9):
            raise SimulationDiverged(self._t, f"auto-tuning damper: travel {travel_m:.4f} m outside the "
                                     f"damper stroke [{lo:g}, {hi:g}] m")
