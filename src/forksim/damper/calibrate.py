"""Fit the completion parameters of the damper to targets (scipy.optimize.least_squares).

Two kinds of targets:

- `fit_paper`: the paper's Fig. 9 figures (peak x_m, peak x_s, peak piston velocity,
  and the 0.05 s delay in one of its two readings), on the paper scenario with the
  literal model. `reading="lag"` (the `paper` set): the delay is the lag of the
  displacement peak behind the force peak; free: PAPER_FREE (spool and contraction-QR
  cracking forces, open areas, V_t0). `reading="onset"` (the `paper-onset` set): the
  piston starts to move 0.05 s after t = 0 (forksim.damper.paper.start_of_motion_s);
  free: ONSET_FREE, the contraction spool's cracking force, open area and damping (the
  "throttling effect of the spool valves" the paper names as the delay's cause), the
  contraction QR's cracking force and open area, and V_t0. Everything else stays at
  Table I or its documented choice.
- `fit_dyno`: a measured force-velocity curve (shaft velocity m/s, force N), as a
  damper dyno gives it. Each point is simulated as a constant-speed stroke through
  mid-travel (prescribed piston motion) and its force is the damping force above the
  static gas force. Free: cracking forces and open areas of both spools.

Residuals are relative errors; parameters are fitted in log space (all positive).
Every evaluation counts against `max_evaluations`, a hard bound; the result is the best
point seen, with `success` only if the optimizer converged within the bound.
`FitResult.check(tolerance)` refuses a fit that misses a target by more than the tolerance
(DEFAULT_TOLERANCE), saying whether the optimizer had converged; that is what `forksim
calibrate` exits 1 on. A fit within the tolerance is accepted even if the optimizer's own
stopping test was not reached within the budget.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import pathlib
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, minimize

from forksim import schema
from forksim.damper.paper import PAPER_TARGETS, PaperScenario, run_paper
from forksim.damper.params import VALVE_NAMES, DamperParams, ValveParams
from forksim.errors import CalibrationError, ParameterError, SimulationDiverged

PAPER_FREE = ("cn_crack_n", "rn_crack_n", "spool_open_area_m2", "v_t0_m3", "cb_crack_n", "cb_open_area_m2",
              "rb_open_area_m2")
ONSET_FREE = ("cn_crack_n", "cn_open_area_m2", "cn_damping_n_s_m", "cb_crack_n", "cb_open_area_m2", "v_t0_m3")
#: The delay readings fit_paper knows: the PaperMetrics field each targets, and its free parameters.
READINGS = {"lag": ("delay_lag_s", PAPER_FREE), "onset": ("delay_start_s", ONSET_FREE)}
DYNO_FREE = ("cn_crack_n", "cn_open_area_m2", "rn_crack_n", "rn_open_area_m2")


def _with_valve(v: ValveParams, *, crack_n: float | None = None, open_area_m2: float | None = None,
                a_m1: float) -> ValveParams:
    ch = {}
    if crack_n is not None:
        ch["preload_n"] = crack_n / a_m1 * v.pressure_area_m2   # cracking fork force -> spring preload
    if open_area_m2 is not None:
        ch["open_area_table"] = ((0.0, 0.0), (v.stroke_m, open_area_m2))
    return dataclasses.replace(v, **ch)


def crack_force_n(params: DamperParams, valve: str) -> float:
    """The piston force (p_l - p_u) A_m1 at which a valve's spring preload is balanced."""
    v = getattr(params, valve)
    return v.preload_n / v.pressure_area_m2 * params.piston_area_top_m2


def apply(params: DamperParams, names: tuple[str, ...], values) -> DamperParams:
    a1 = params.piston_area_top_m2
    p = params
    for name, val in zip(names, values):
        val = float(val)
        if name == "v_t0_m3":
            p = p.replace(v_t0_m3=val)
        elif name == "spool_open_area_m2":
            p = p.replace(cn=_with_valve(p.cn, open_area_m2=val, a_m1=a1), rn=_with_valve(p.rn, open_area_m2=val, a_m1=a1))
        elif name.endswith("_damping_n_s_m") and name.split("_")[0] in VALVE_NAMES:
            vn = name.split("_")[0]
            p = p.replace(**{vn: dataclasses.replace(getattr(p, vn), damping_n_s_m=val)})
        elif name.endswith("_crack_n"):
            vn = name.split("_")[0]
            p = p.replace(**{vn: _with_valve(getattr(p, vn), crack_n=val, a_m1=a1)})
        elif name.endswith("_open_area_m2"):
            vn = name.split("_")[0]
            p = p.replace(**{vn: _with_valve(getattr(p, vn), open_area_m2=val, a_m1=a1)})
        else:
            raise ParameterError(f"calibrate: unknown free parameter '{name}'")
    return p


def current_values(params: DamperParams, names: tuple[str, ...]) -> np.ndarray:
    out = []
    for name in names:
        if name == "v_t0_m3":
            out.append(params.v_t0_m3)
        elif name == "spool_open_area_m2":
            out.append(params.cn.open_area_table[-1][1])
        elif name.endswith("_damping_n_s_m") and name.split("_")[0] in VALVE_NAMES:
            out.append(getattr(params, name.split("_")[0]).damping_n_s_m)
        elif name.endswith("_crack_n"):
            out.append(crack_force_n(params, name.split("_")[0]))
        elif name.endswith("_open_area_m2"):
            out.append(getattr(params, name.split("_")[0]).open_area_table[-1][1])
    return np.array(out)


#: Largest relative residual a fit may leave on any target, chosen: 5 %. The paper prints its
#: figures to 2-4 digits and its delay is read off a plot; a dyno point's residual is relative to
#: the larger of its force and 5 % of the curve's peak (as the fit weighs it). `--tolerance` sets it.
DEFAULT_TOLERANCE = 0.05


@dataclass(frozen=True)
class FitResult:
    params: DamperParams
    names: tuple[str, ...]
    start: tuple[float, ...]
    fitted: tuple[float, ...]
    targets: dict
    achieved: dict
    residuals: dict
    evaluations: int
    success: bool                 # the optimizer converged within its evaluation budget

    @property
    def worst_residual(self) -> float:
        """The largest |relative residual| over the targets (inf if any is not finite)."""
        worst = max((abs(r) for r in self.residuals.values()), default=0.0)
        return worst if math.isfinite(worst) else math.inf

    def problem(self, tolerance: float = DEFAULT_TOLERANCE, *, advice: bool = True) -> str | None:
        """Why the fit is not good enough, or None: it is when every target is met within
        `tolerance`, whether or not the optimizer's own stopping test was reached in the budget
        (the fits are not unique: the simplex can wander along a valley where every target is
        met, docs/damper.md). Not `advice`: without what to do about it (--force was given)."""
        if self.worst_residual <= tolerance:
            return None
        key = max(self.residuals, key=lambda k: abs(self.residuals[k]) if math.isfinite(self.residuals[k])
                  else math.inf)
        missed = (f"the fit misses {key} by {100 * self.residuals[key]:+.3g} %, more than the tolerance "
                  f"{100 * tolerance:g} %")
        if not self.success:
            missed = f"{missed}, and did not converge in {self.evaluations} evaluations"
            return f"{missed}; raise --max-evaluations, or --force to write it anyway" if advice else missed
        return f"{missed}; --force writes it anyway" if advice else missed

    def check(self, tolerance: float = DEFAULT_TOLERANCE) -> None:
        """Raise CalibrationError unless the fit meets every target within tolerance (`problem`)."""
        p = self.problem(tolerance)
        if p:
            raise CalibrationError(p, evaluations=self.evaluations, worst_residual=self.worst_residual)

    def summary(self) -> dict:
        return {"free": dict(zip(self.names, self.fitted)), "start": dict(zip(self.names, self.start)),
                "targets": self.targets, "achieved": self.achieved, "relative_residuals": self.residuals,
                "evaluations": self.evaluations, "success": self.success,
                "worst_residual": self.worst_residual}


class _BudgetSpent(Exception):
    """Raised inside the optimizer when the evaluation budget is used up."""


class _Budget:
    """Counts objective evaluations, stops the optimizer at the bound, keeps the best point seen.

    scipy's own limits (maxfev, max_nfev) leave out the evaluations of the initial simplex or of
    the finite-difference Jacobian; this one counts every call, so the bound is hard."""

    def __init__(self, max_evaluations: int, progress=None):
        if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int) or max_evaluations < 1:
            raise ParameterError(source="calibrate", key="max_evaluations",
                                 problem=f"must be an integer >= 1, got {max_evaluations!r}")
        self.max, self.calls, self.progress = max_evaluations, 0, progress
        self.best_cost, self.best_x, self.best_out = math.inf, None, None

    def __call__(self, evaluate, x):
        if self.calls >= self.max:
            raise _BudgetSpent
        self.calls += 1
        if self.progress is not None:
            self.progress.update(1)
        resid, out = evaluate(x)
        cost = float(np.sum(np.square(resid)))
        if out is not None and cost < self.best_cost:
            self.best_cost, self.best_x, self.best_out = cost, np.array(x, dtype=float), out
        return resid


def _paper_achieved(p: DamperParams, sc: PaperScenario, reading: str = "lag") -> dict:
    m = run_paper(p, sc).metrics
    return {"peak_x_m_m": m.peak_x_m_m, "peak_x_s_m": m.peak_x_s_m, "peak_v_m_m_s": m.peak_v_m_m_s,
            "delay_s": getattr(m, READINGS[reading][0])}


#: The onset refit's prior: a small cost on moving away from the `paper` set, sum of squared
#: log-ratios times this weight (chosen: 1e-6, so a factor e on one parameter costs as much as a
#: 0.1 % miss on a target). Many valve settings meet the four targets; the prior picks the one
#: closest to the lag fit, so the refit changes what the onset reading needs and no more.
ONSET_PRIOR_WEIGHT = 1e-6
#: Where the onset refit starts: the `paper` set with the contraction spool damped to 200 N s/m
#: (chosen from a scan of 2-3000 N s/m: from the lag set's 2 N s/m the piston moves at 0.014 s,
#: and the simplex does not reach the throttled-spool solutions from there).
ONSET_START = {"cn_damping_n_s_m": 200.0}


def fit_paper(params: DamperParams, *, reading: str = "lag", scenario: PaperScenario | None = None,
              start: dict[str, float] | None = None, prior_weight: float = 0.0, restarts: int = 1,
              max_evaluations: int = 400, progress=None) -> FitResult:
    """Fit the reading's free parameters to the Fig. 9 targets (literal model, paper scenario), in at
    most `max_evaluations` paper runs per restart.

    `params` is the set refitted; `start` overrides some free parameters' starting values;
    `prior_weight` adds prior_weight * sum(log(x / x_params)^2) to the squared relative
    residuals (see ONSET_PRIOR_WEIGHT); `restarts` reruns the simplex from its best point.
    The `paper-onset` set is fit_paper(PAPER, reading="onset", start=ONSET_START,
    prior_weight=ONSET_PRIOR_WEIGHT, restarts=3, max_evaluations=1500).
    """
    if reading not in READINGS:
        raise ParameterError(f"calibrate: delay reading must be one of {', '.join(READINGS)}, got {reading!r}")
    sc = scenario or PaperScenario(cavitation=False)
    targets = {k: PAPER_TARGETS[k] for k in ("peak_x_m_m", "peak_x_s_m", "peak_v_m_m_s", "delay_s")}
    names = READINGS[reading][1]
    ref = np.log(current_values(params, names))
    x0 = current_values(params, names)
    for k, v in (start or {}).items():
        if k not in names:
            raise ParameterError(f"calibrate: start value for '{k}', which the {reading} fit does not free "
                                 f"({', '.join(names)})")
        x0[names.index(k)] = float(v)
    restarts = max(1, int(restarts))
    budget = _Budget(max_evaluations * restarts, progress)
    prior = math.sqrt(prior_weight)

    def evaluate(logx):
        try:
            got = _paper_achieved(apply(params, names, np.exp(logx)), sc, reading)
        except (SimulationDiverged, ParameterError):
            return np.full(len(targets), 10.0), None
        r = np.array([(got[k] - v) / v for k, v in targets.items()])
        r = np.where(np.isfinite(r), r, 10.0)
        return (np.concatenate((r, prior * (np.asarray(logx) - ref))) if prior else r), got

    converged = False
    lx = np.log(x0)
    try:
        for _ in range(restarts):
            sol = minimize(lambda x: float(np.sum(budget(evaluate, x) ** 2)), lx, method="Nelder-Mead",
                           options={"maxfev": max_evaluations, "xatol": 1e-4 if prior else 1e-3,
                                    "fatol": 1e-11 if prior else 1e-7,
                                    "initial_simplex": _simplex(lx, 0.3 if prior else 0.15)})
            converged = bool(sol.success)
            lx = budget.best_x if budget.best_x is not None else sol.x
    except _BudgetSpent:
        pass
    return _result(params, names, x0, budget, targets, converged,
                   lambda got: {k: (got[k] - v) / v for k, v in targets.items()})


def _result(params, names, x0, budget: _Budget, targets: dict, converged: bool, residuals) -> FitResult:
    """The best point the budget saw, with the outputs computed there (no extra evaluation)."""
    if budget.best_out is None:       # every evaluation failed: report the start, not converged
        return FitResult(params, names, tuple(x0), tuple(x0), targets, {k: math.nan for k in targets},
                         {k: math.inf for k in targets}, budget.calls, False)
    fitted = np.exp(budget.best_x)
    got = budget.best_out
    return FitResult(apply(params, names, fitted), names, tuple(x0), tuple(fitted), targets, dict(got),
                     residuals(got), budget.calls, converged)


def _simplex(x0: np.ndarray, step: float) -> np.ndarray:
    s = np.tile(x0, (len(x0) + 1, 1))
    for i in range(len(x0)):
        s[i + 1, i] += step
    return s


# ----------------------------------------------------------------------------- dyno

#: The dyno CSV's columns: name -> (quantity, factor to SI). The header names every column.
DYNO_COLUMNS = {"velocity_m_s": ("velocity", 1.0), "velocity_mm_s": ("velocity", 1e-3),
                "force_n": ("force", 1.0), "force_kn": ("force", 1e3)}
#: Bounds on a dyno curve, chosen: a bicycle fork's shaft stays under ~5 m/s, so a point past
#: 20 m/s is a unit mistake (mm/s labelled m/s, swapped columns); each point costs one simulated
#: stroke per fit evaluation, so 500 points bound the work of a fit.
MAX_DYNO_SPEED_M_S = 20.0
MAX_DYNO_POINTS = 500


def parse_columns(text: str | None) -> dict[str, str]:
    """--columns "Speed=velocity_mm_s,Load=force_kn" -> {"Speed": "velocity_mm_s", "Load": "force_kn"}
    (headers as typed; read_dyno_csv matches them case-blind)."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        name, sep, known = (part.strip() for part in item.partition("="))
        if not sep or not name or known not in DYNO_COLUMNS:
            raise ParameterError(f"expected HEADER=COLUMN pairs with COLUMN one of {', '.join(DYNO_COLUMNS)}, "
                                 f"got {item.strip()!r}", choices=DYNO_COLUMNS)
        twice = [k for k in out if k.lower() == name.lower()]
        if twice:      # the later pair would silently win (headers match case-blind)
            raise ParameterError(f"header {name!r} given twice ({twice[0]}={out[twice[0]]} and {item.strip()})",
                                 choices=DYNO_COLUMNS)
        out[name] = known
    return out


def read_dyno_csv(path: str | pathlib.Path, columns: dict[str, str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A measured force-velocity curve: (shaft velocity m/s, positive = compression; force N).

    The first row names the columns with their units: velocity_m_s or velocity_mm_s, and force_n
    or force_kn (converted to SI), in either order; `columns` maps other header names onto those
    (parse_columns). Lines starting with '#' are comments. Refused in one line: no header, an unknown
    column, a mapped header the file lacks, a row that is not two finite numbers, fewer than 2 or more than MAX_DYNO_POINTS points,
    speeds past MAX_DYNO_SPEED_M_S, constant velocities, all-zero or constant forces, and forces
    that oppose their velocity (a damper's force has its velocity's sign).
    """
    p = pathlib.Path(path)
    src = str(p)
    text = schema.read_text(p, error=ParameterError, what="dyno CSV")
    rows = [(i + 1, row) for i, row in enumerate(csv.reader(text.splitlines()))
            if row and "".join(row).strip() and not row[0].strip().startswith("#")]
    if not rows:
        raise ParameterError(source=src, problem="no data; expected a header (velocity_m_s,force_n) and rows")
    line, header = rows[0]
    names = [h.strip().lower() for h in header]
    if all(_is_number(h) for h in names):
        raise ParameterError(source=f"{src}:{line}", problem="no header: the first row must name the columns "
                                                             "with their units, e.g. velocity_m_s,force_n")
    unused = [k for k in (columns or {}) if k.lower() not in names]
    if unused:     # a mapping of a header the file does not have would be dropped silently
        raise ParameterError(source=f"{src}:{line}", key=f"--columns {unused[0]}={columns[unused[0]]}",
                             problem=f"the header has no column {unused[0]!r} (it names "
                                     f"{', '.join(h.strip() for h in header)})")
    mapping = {n: n for n in DYNO_COLUMNS} | {k.lower(): v for k, v in (columns or {}).items()}
    cols: dict[str, tuple[int, float]] = {}
    for j, n in enumerate(names):
        if n not in mapping:
            raise ParameterError(source=f"{src}:{line}", key=f"column {header[j].strip()!r}",
                                 problem=f"unknown; name the columns {', '.join(DYNO_COLUMNS)} "
                                         f"(units in the name), or map this one with --columns NAME=COLUMN")
        quantity, factor = DYNO_COLUMNS[mapping[n]]
        if quantity in cols:
            raise ParameterError(source=f"{src}:{line}", key=f"column {header[j].strip()!r}",
                                 problem=f"a second {quantity} column")
        cols[quantity] = (j, factor)
    for quantity in ("velocity", "force"):
        if quantity not in cols:
            raise ParameterError(source=f"{src}:{line}", problem=f"no {quantity} column; the header needs one of "
                                 f"{', '.join(k for k, v in DYNO_COLUMNS.items() if v[0] == quantity)}")
    (jv, fv), (jf, ff) = cols["velocity"], cols["force"]
    v, f = [], []
    for line, row in rows[1:]:
        if len(row) != len(names):
            raise ParameterError(source=f"{src}:{line}", problem=f"expected {len(names)} values "
                                                                 f"({','.join(names)}), got {','.join(row)!r}")
        try:
            a, b = float(row[jv]) * fv, float(row[jf]) * ff
        except ValueError:
            raise ParameterError(source=f"{src}:{line}", problem=f"expected numbers ({','.join(names)}), "
                                                                 f"got {','.join(row)!r}") from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ParameterError(source=f"{src}:{line}", problem=f"values must be finite, got {','.join(row)!r}")
        v.append(a)
        f.append(b)
    _check_curve(src, np.array(v), np.array(f))
    return np.array(v), np.array(f)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_curve(src: str, v: np.ndarray, f: np.ndarray) -> None:
    """Refuse a curve a fit cannot mean anything on (read_dyno_csv's docstring)."""
    def bad(key, problem):
        return ParameterError(source=src, key=key, problem=problem)

    if not 2 <= v.size <= MAX_DYNO_POINTS:
        raise bad(None, f"needs 2..{MAX_DYNO_POINTS} (velocity, force) points, got {v.size} "
                        f"(chosen: each point is one simulated stroke per fit evaluation)")
    fast = np.abs(v) > MAX_DYNO_SPEED_M_S
    if fast.any():
        raise bad("velocity", f"{v[fast][0]:g} m/s is past {MAX_DYNO_SPEED_M_S:g} m/s, faster than any fork shaft; "
                              f"mm/s labelled m/s, or swapped columns?")
    if np.ptp(v) == 0.0:
        raise bad("velocity", f"all {v.size} points are at {v[0]:g} m/s; a curve needs several velocities")
    if not np.any(f):
        raise bad("force", f"all {f.size} forces are zero; there is nothing to fit")
    if np.ptp(f) == 0.0:
        raise bad("force", f"all {f.size} forces are {f[0]:g} N; a damper's force changes with velocity")
    opposed = (f * v < 0.0) & (np.abs(f) > 0.05 * np.max(np.abs(f)))
    if opposed.any():
        i = int(np.argmax(opposed))
        raise bad("force", f"{f[i]:g} N at {v[i]:+g} m/s opposes its velocity ({int(opposed.sum())} of {v.size} "
                           f"points); a damper's force has its velocity's sign (positive = compression)")


def dyno_force_n(params: DamperParams, velocity_m_s: float, *, stroke_m: float = 0.02, dt_s: float = 1e-4,
                 cavitation: bool = True) -> float:
    """Damping force at a constant shaft speed: force above the static force at the same travel,
    after a stroke of `stroke_m` centred on mid-travel."""
    from forksim.damper.auto import AutoTuningDamper

    d = AutoTuningDamper(params, cavitation=cavitation)
    mid = 0.5 * params.piston_stroke_m
    x = mid - 0.5 * stroke_m * math.copysign(1.0, velocity_m_s)
    d.reset(x)
    n = max(4, int(round(stroke_m / max(abs(velocity_m_s), 1e-6) / dt_s)))
    n = min(n, 20000)
    h = stroke_m / abs(velocity_m_s) / n if velocity_m_s != 0 else dt_s
    for _ in range(n):
        x += velocity_m_s * h
        d.advance(h, x, velocity_m_s)
    f_dyn = d.force_n()
    d.reset(x)
    return f_dyn - d.force_n()


def fit_dyno(params: DamperParams, velocity_m_s: np.ndarray, force_n: np.ndarray, *,
             max_evaluations: int = 60, progress=None) -> FitResult:
    """Fit DYNO_FREE to a measured curve, in at most `max_evaluations` evaluations of the curve
    (the finite-difference Jacobian's included)."""
    velocity_m_s, force_n = np.asarray(velocity_m_s, dtype=float), np.asarray(force_n, dtype=float)
    _check_curve("dyno curve", velocity_m_s, force_n)
    names = DYNO_FREE
    x0 = current_values(params, names)
    budget = _Budget(max_evaluations, progress)

    def model(p):
        return np.array([dyno_force_n(p, float(v)) for v in velocity_m_s])

    scale = np.maximum(np.abs(force_n), 0.05 * np.max(np.abs(force_n)))
    keys = [f"F({v:+.3f} m/s)" for v in velocity_m_s]

    def evaluate(logx):
        try:
            got = model(apply(params, names, np.exp(logx)))
        except (SimulationDiverged, ParameterError):
            return np.full(len(force_n), 10.0), None
        r = (got - force_n) / scale
        if not np.all(np.isfinite(r)):
            return np.where(np.isfinite(r), r, 10.0), None
        return r, dict(zip(keys, map(float, got)))

    converged = False
    try:
        sol = least_squares(lambda lx: budget(evaluate, lx), np.log(x0), method="trf", diff_step=1e-3,
                            max_nfev=max_evaluations, bounds=(np.log(x0) - 4.0, np.log(x0) + 4.0))
        converged = bool(sol.success) and sol.status > 0
    except _BudgetSpent:
        pass
    targets = dict(zip(keys, map(float, force_n)))
    return _result(params, names, x0, budget, targets, converged,
                   lambda got: {k: (got[k] - targets[k]) / s for k, s in zip(keys, scale)})
