"""Parameters of the auto-tuning damper (Mao & Chen), frozen and in SI units.

`ValveParams` describes one of the four valves (contraction spool `cn`, rebound
spool `rn`, contraction quick-release `cb`, rebound quick-release `rb`);
`DamperParams` the whole leg: Table I of the paper plus what the paper leaves
out (open-area tables, preloads, stops, oil density, laminar core, cavitation,
top-chamber volume, strokes). Every number in `PAPER` and `BIKE` carries its
provenance in the comment beside it. Construction validates every field (forksim.schema:
each field's rule sits beside it) and raises `ParameterError` naming the field,
the value and the bound.

TOML: `dump_params` writes every field (tomli-w; floats in their shortest
round-trip form); `load_params` reads it back to an identical object and
refuses unknown or missing keys, in the one-line "<file>: <key>: <problem>" form.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from dataclasses import dataclass

from forksim import schema
from forksim.errors import ParameterError
from forksim.schema import param

VALVE_NAMES = ("cn", "rn", "cb", "rb")

# Bounds on the oil and gas that are choices, each with its reason (physics where it is physics).
MAX_PRESSURE_PA = 1.0e8
PRESSURE_WHY = "chosen: 100 MPa, 30 times a shock absorber's gas charge"
BULK_MODULUS_WHY = ("chosen around Table I's 1.49 GPa: below 0.1 GPa the oil is mostly entrained air, "
                    "above 10 GPa stiffer than any oil")
DENSITY_WHY = "chosen: any liquid a damper could hold (fork oils are 820-900 kg/m3)"
# Upper bounds on the leg's sizes, masses, springs and dampings, chosen generously: areas and lengths
# are the widest and longest bicycle fork's (gravity 3 g), the others at least 10 times every shipped set's value,
# and what the calibration fits (valve preloads, open areas and
# dampings, V_t0) stays inside them over its whole reach (e^4 = 55 times its start), so a typo
# (cn.preload_n = 1e30) is refused naming its key instead of running to a divergence.
MAX_AREA_M2 = 1.3e-3
AREA_WHY = "chosen: a 40 mm bore, wider than any bicycle fork's (Table I's piston is 22 mm)"
MAX_OPEN_AREA_M2 = 0.05
OPEN_AREA_WHY = "chosen: 100 x the largest shipped fully-open area (4.6 cm2), beyond the fit's e^4 reach"
MAX_LENGTH_M = 0.3
LENGTH_WHY = "chosen: 1.5 x a downhill fork's 200 mm travel"
MAX_VOLUME_M3 = 0.02
VOLUME_WHY = "chosen: 20 litres, 100 x the largest shipped chamber (V_t0, 0.19 L), beyond the fit's e^4 reach"
MAX_MASS_KG = 10.0
MASS_WHY = "chosen: a whole bicycle fork weighs 1.5-3 kg"
MAX_FORCE_N = MAX_PRESSURE_PA * MAX_AREA_M2
FORCE_WHY = "chosen: 100 MPa on the 40 mm bore; a valve preloaded more never opens"
MAX_SPRING_N_M = 1.0e7
SPRING_WHY = "chosen: 1000 x a coil fork's 10 N/mm spring (Table I's valve springs are 1-1.4 N/m)"
MAX_DAMPING_N_S_M = 1.0e6
DAMPING_WHY = "chosen: 1000 x the stiffest shipped valve's 1.2e3 N s/m"
MAX_GRAVITY_M_S2 = 30.0
GRAVITY_WHY = "chosen: 3 x standard gravity"
MAX_STOP_FREQUENCY_RAD_S = 1.0e6
STOP_WHY = "chosen: 33 x the shipped 3e4 rad/s"


def _positive(doc: str = "", **kw):
    return param(gt=0.0, doc=doc, **kw)


def _non_negative(doc: str = "", **kw):
    return param(ge=0.0, doc=doc, **kw)


#: Each sized quantity's upper bound with its reason (the constants above): one pairing, used by
#: every field of that kind.
SIZE_BOUNDS = {
    "mass": (MAX_MASS_KG, MASS_WHY), "spring": (MAX_SPRING_N_M, SPRING_WHY),
    "damping": (MAX_DAMPING_N_S_M, DAMPING_WHY), "force": (MAX_FORCE_N, FORCE_WHY),
    "length": (MAX_LENGTH_M, LENGTH_WHY), "area": (MAX_AREA_M2, AREA_WHY), "volume": (MAX_VOLUME_M3, VOLUME_WHY),
    "pressure": (MAX_PRESSURE_PA, PRESSURE_WHY), "gravity": (MAX_GRAVITY_M_S2, GRAVITY_WHY),
    "stop frequency": (MAX_STOP_FREQUENCY_RAD_S, STOP_WHY),
}


def _sized(kind: str, doc: str = "", *, zero: bool = False):
    """A field of a sized kind (SIZE_BOUNDS): above 0 (at least 0 with `zero`), at most its kind's bound."""
    le, why = SIZE_BOUNDS[kind]
    return (_non_negative if zero else _positive)(doc, le=le, why=why)


#: Most breakpoints of a valve's open-area table (the compiled model's fixed table size).
MAX_TABLE_POINTS = 8


@dataclass(frozen=True)
class ValveParams:
    """One spring-loaded valve: a mass on a preloaded spring between a seat and a stroke end.

    Displacement `x` >= 0 opens the valve (0 = on its seat). The hydraulic force is
    (p_l - p_u) * pressure_area_m2 in the valve's opening direction (contraction
    valves) or its opposite (rebound valves); the spring pushes back with
    preload_n + spring_n_m * x. `open_area_table` holds (displacement m, open area
    m2) breakpoints: linear between them, zero below the first, constant above the last.
    """

    mass_kg: float = _sized("mass")
    spring_n_m: float = _sized("spring", zero=True)
    damping_n_s_m: float = _sized("damping", zero=True)
    preload_n: float = _sized("force", zero=True)
    stroke_m: float = _sized("length")
    pressure_area_m2: float = _sized("area")
    open_area_table: tuple[tuple[float, float], ...] = param(kind="pairs", doc="[displacement m, area m2] pairs")
    name: str = "valve"               # its key in DamperParams (cn, rn, cb, rb); not a TOML key

    def __post_init__(self) -> None:
        who = f"valve '{self.name}'"
        schema.check(self, error=ParameterError, source=who)
        table = tuple((float(x), float(a)) for x, a in self.open_area_table)
        object.__setattr__(self, "open_area_table", table)

        def bad(problem: str) -> ParameterError:
            return ParameterError(source=who, key="open_area_table", problem=problem)

        if not 1 <= len(table) <= MAX_TABLE_POINTS:
            raise bad(f"must have 1..{MAX_TABLE_POINTS} points, got {len(table)}")
        prev = -math.inf
        for i, (x, a) in enumerate(table):
            if not 0.0 <= x <= self.stroke_m:
                raise bad(f"point {i}: displacement must be in [0, stroke_m = {self.stroke_m:g}], got {x:g}")
            if not x > prev:
                raise bad(f"displacements must increase, got {x:g} after {prev:g}")
            if not 0.0 <= a <= MAX_OPEN_AREA_M2:
                raise bad(f"point {i}: area must be in [0, {MAX_OPEN_AREA_M2:g}] m2 ({OPEN_AREA_WHY}), got {a:g}")
            prev = x
        if max(a for _, a in table) <= 0.0:
            raise bad("must open (some area > 0), got all zero")

    def open_area_m2(self, x_m: float) -> float:
        """Open flow area at displacement x_m (the same law the compiled model uses)."""
        xs = [p[0] for p in self.open_area_table]
        aa = [p[1] for p in self.open_area_table]
        if x_m < xs[0]:
            return 0.0
        for i in range(1, len(xs)):
            if x_m < xs[i]:
                return aa[i - 1] + (aa[i] - aa[i - 1]) * (x_m - xs[i - 1]) / (xs[i] - xs[i - 1])
        return aa[-1]


def _valve():
    return param(kind="table", table=ValveParams)


@dataclass(frozen=True)
class DamperParams:
    """The damper leg: piston, film, four chambers, four valves, oil and gas."""

    # main piston (paper III.C); in the bike its mass belongs to MuJoCo's body
    piston_mass_kg: float = _sized("mass")
    piston_area_top_m2: float = _sized("area", "A_m1, faces the lower (oil) chamber")
    piston_area_bottom_m2: float = _sized("area", "A_m2, faces the bottom (air) chamber")
    rod_area_m2: float = _sized("area", "A_m3 = A_m1 - A_m2, at atmosphere")
    piston_damping_n_s_m: float = _sized("damping", "C_m", zero=True)
    main_spring_n_m: float = _sized("spring", "k_m (the other leg; 0 in the paper scenario)", zero=True)
    piston_stroke_m: float = _sized("length", "usable compression from x_m = 0")
    piston_extension_m: float = _sized("length", "usable extension below x_m = 0", zero=True)
    # separation film (III.E)
    film_mass_kg: float = _sized("mass")
    film_area_m2: float = _sized("area", "A_s")
    film_damping_n_s_m: float = _sized("damping", "C_s", zero=True)
    # chambers (III.F-H)
    v_b0_m3: float = _sized("volume")
    v_l0_m3: float = _sized("volume")
    v_u0_m3: float = _sized("volume")
    v_t0_m3: float = _sized("volume")
    p_b0_pa: float = _sized("pressure")
    p_l0_pa: float = _sized("pressure")
    p_u0_pa: float = _sized("pressure")
    p_t0_pa: float = _sized("pressure")
    atmospheric_pressure_pa: float = param(ge=3.0e4, le=1.1e5, why="air pressure from 9 km up to below sea level")
    # oil and gas
    bulk_modulus_pa: float = param(ge=1.0e8, le=1.0e10, why=BULK_MODULUS_WHY)
    gamma: float = param(gt=1.0, le=5.0 / 3.0, why="a gas's adiabatic index: above 1 (isothermal), "
                                                   "at most 5/3 (monatomic)")
    discharge_coefficient: float = param(gt=0.0, le=1.0, why="an orifice passes at most its ideal flow")
    oil_density_kg_m3: float = param(ge=500.0, le=2000.0, why=DENSITY_WHY)
    laminar_dp_pa: float = _sized("pressure", "below ~this pressure drop the orifice law turns linear")
    vapour_pressure_pa: float = _sized("pressure", "cavitation floor (cavitating model only)", zero=True)
    cavitation_knee_pa: float = _sized("pressure", "width above the floor over which the oil softens")
    bleed_area_m2: float = _sized("area", "always-open bypass (0 = none)", zero=True)
    gravity_m_s2: float = _sized("gravity", zero=True)
    stop_frequency_rad_s: float = _sized("stop frequency", "valve seat/stroke stops: stiffness m w^2, critical damping")
    # valves
    cn: ValveParams = _valve()
    rn: ValveParams = _valve()
    cb: ValveParams = _valve()
    rb: ValveParams = _valve()
    name: str = param("custom", kind="str")

    def __post_init__(self) -> None:
        who = f"damper params '{self.name}'"
        for vname in VALVE_NAMES:
            v = getattr(self, vname)
            if not isinstance(v, ValveParams):
                raise ParameterError(source=who, key=vname, problem=f"must be ValveParams, got {type(v).__name__}")
            if v.name != vname:
                object.__setattr__(self, vname, dataclasses.replace(v, name=vname))
        schema.check(self, error=ParameterError, source=who)

        def bad(key: str, problem: str) -> ParameterError:
            return ParameterError(source=who, key=key, problem=problem)

        a1, a2, a3 = self.piston_area_top_m2, self.piston_area_bottom_m2, self.rod_area_m2
        if abs(a1 - a2 - a3) > 1e-2 * a3:
            raise bad("rod_area_m2", f"must equal piston_area_top_m2 - piston_area_bottom_m2 = {a1 - a2:g} "
                                     f"within 1 %, got {a3:g}")
        if self.vapour_pressure_pa >= min(self.p_l0_pa, self.p_u0_pa):
            raise bad("vapour_pressure_pa", f"must be < the initial oil pressure "
                                            f"{min(self.p_l0_pa, self.p_u0_pa):g}, got {self.vapour_pressure_pa:g}")
        # strokes must stay inside their chambers (the oil a piston displaces must fit)
        bounds = (
            ("piston_stroke_m", self.piston_stroke_m, self.v_l0_m3 / a1, "the lower chamber (v_l0_m3 / A_m1)"),
            ("piston_stroke_m", self.piston_stroke_m, self.v_t0_m3 / a1, "the top chamber (v_t0_m3 / A_m1)"),
            ("piston_extension_m", self.piston_extension_m, self.v_b0_m3 / a2, "the bottom chamber (v_b0_m3 / A_m2)"),
            ("piston_extension_m", self.piston_extension_m, self.v_u0_m3 / a1, "the upper chamber (v_u0_m3 / A_m1)"),
        )
        for fname, value, bound, what in bounds:
            if not value < bound:
                raise bad(fname, f"must be < {bound:g} m, the stroke that empties {what}; got {value:g}")

    @property
    def valves(self) -> tuple[ValveParams, ValveParams, ValveParams, ValveParams]:
        return (self.cn, self.rn, self.cb, self.rb)

    @property
    def usable_travel_m(self) -> float:
        """The compression stroke the damper allows from x_m = 0 (a ride must not ask for more)."""
        return self.piston_stroke_m

    def replace(self, **changes) -> DamperParams:
        """A copy with some fields changed (valves by name, e.g. cn=ValveParams(...))."""
        return dataclasses.replace(self, **changes)


# ----------------------------------------------------------------------------- TOML

HEADER = "forksim damper parameters (SI units); provenance: docs/damper.md"


def params_to_dict(params: DamperParams) -> dict:
    """Every field as TOML-shaped data (valves as tables, without their name: it is their key)."""
    out = {}
    for name in schema.rules(params):
        value = getattr(params, name)
        if isinstance(value, ValveParams):
            value = {k: getattr(value, k) for k in schema.rules(value)}
        out[name] = value
    return out


def dump_params(params: DamperParams) -> str:
    """TOML text holding every field of `params`; `loads_params` gives back an identical object."""
    return schema.dumps_toml(params_to_dict(params), header=HEADER)


def params_from_dict(data: dict, source: str = "params") -> DamperParams:
    """Build DamperParams from a parsed TOML dict; unknown or missing keys are refused."""
    return schema.from_table(DamperParams, data, error=ParameterError, source=source)


def loads_params(text: str, source: str = "<string>") -> DamperParams:
    return params_from_dict(schema.loads_toml(text, error=ParameterError, source=source), source)


def load_params(path: str | pathlib.Path) -> DamperParams:
    """Read a params TOML written by `dump_params` (or by hand)."""
    return params_from_dict(schema.read_toml(path, error=ParameterError, what="params file"), str(path))


def get_params_set(name: str) -> DamperParams:
    """A shipped set by name (SETS) or a path to a TOML file."""
    if name in SETS:
        return SETS[name]
    if name.endswith(".toml") or pathlib.Path(name).exists():
        return load_params(name)
    raise ParameterError(f"unknown params set '{name}'; choose from {', '.join(SETS)} or a .toml path",
                         choices=tuple(SETS))


def valve_ratios(fitted: DamperParams, base: DamperParams) -> dict[str, dict[str, float]]:
    """Per valve, the factors a refit applied to its preload, open area (the table's areas) and
    damping: the rule that carries a paper-set refit over to the bike set (`scale_valves`)."""
    out = {}
    for name in ("cn", "rn", "cb", "rb"):
        f, b = getattr(fitted, name), getattr(base, name)
        out[name] = {"preload": f.preload_n / b.preload_n,
                     "open_area": f.open_area_table[-1][1] / b.open_area_table[-1][1],
                     "damping": f.damping_n_s_m / b.damping_n_s_m}
    return out


def scale_valves(params: DamperParams, ratios: dict[str, dict[str, float]], name: str) -> DamperParams:
    """`params` with each valve's preload, open areas and damping multiplied by `ratios` (valve_ratios)."""
    changes = {}
    for vname, r in ratios.items():
        v = getattr(params, vname)
        changes[vname] = dataclasses.replace(
            v, preload_n=v.preload_n * r["preload"], damping_n_s_m=v.damping_n_s_m * r["damping"],
            open_area_table=tuple((x, a * r["open_area"]) for x, a in v.open_area_table))
    return params.replace(name=name, **changes)


# ----------------------------------------------------------------------------- the sets

P_ATM = 1.0134e5          # Table I initial pressures and III.C's atmosphere

# Table I geometry shared by both sets
_A_M1 = 3.8708e-4         # Table I
_A_M2 = 3.3681e-4         # Table I
_A_M3 = 5.0265e-5         # Table I (= A_m1 - A_m2)
_A_S = 5.9188e-4          # Table I

from forksim.damper._paper_fit import PAPER_FIT, PAPER_ONSET_FIT  # noqa: E402  (the calibrations, docs/damper.md)


def _paper_valve(name: str, mass: float, k: float, area: float, crack_n: float,
                 stroke: float, a_open: float, damping: float) -> ValveParams:
    return ValveParams(
        name=name,
        mass_kg=mass,                    # Table I (rebound twin = merged cell)
        spring_n_m=k,                    # Table I (N/m as printed; see docs for the doubt)
        damping_n_s_m=damping,           # chosen, see _paper_fit
        preload_n=crack_n / _A_M1 * area,  # calibration / choice of the cracking force, see _paper_fit
        stroke_m=stroke,                 # chosen, see _paper_fit
        pressure_area_m2=area,           # Table I "effective" area
        open_area_table=((0.0, 0.0), (stroke, a_open)),   # one ramp to a_open at full stroke, see _paper_fit
    )


_F = PAPER_FIT
PAPER = DamperParams(
    name="paper",
    piston_mass_kg=0.2363,               # Table I
    piston_area_top_m2=_A_M1,            # Table I
    piston_area_bottom_m2=_A_M2,         # Table I
    rod_area_m2=_A_M3,                   # Table I
    piston_damping_n_s_m=0.0,            # paper III: friction modelled but set to zero
    main_spring_n_m=0.0,                 # paper III.C: the main spring is in the other leg, not simulated
    piston_stroke_m=0.080,               # chosen: 20 mm short of where the lower (and top) chamber empty
    piston_extension_m=0.080,            # chosen: the upper chamber (V_u0) empties at 82.6 mm of extension
    film_mass_kg=1.0e-3,                 # Table I
    film_area_m2=_A_S,                   # Table I
    film_damping_n_s_m=PAPER_FIT["film_damping_n_s_m"],   # chosen: damps the 20 kHz film/oil mode, see _paper_fit
    v_b0_m3=3.3681e-5,                   # Table I
    v_l0_m3=3.8708e-5,                   # Table I
    v_u0_m3=3.1962e-5,                   # Table I
    v_t0_m3=PAPER_FIT["v_t0_m3"],        # calibration: not in Table I (start: V_t0 = V_u0), see _paper_fit
    p_b0_pa=P_ATM,                       # Table I
    p_l0_pa=P_ATM,                       # Table I (merged cell)
    p_u0_pa=P_ATM,                       # Table I (merged cell)
    p_t0_pa=P_ATM,                       # Table I (merged cell)
    atmospheric_pressure_pa=P_ATM,       # paper III.C
    bulk_modulus_pa=1.4911e9,            # Table I
    gamma=1.4,                           # Table I
    discharge_coefficient=0.7,           # Table I
    oil_density_kg_m3=870.0,             # chosen: mid of 850-880 kg/m3 for fork oil (typical fork-oil data sheets)
    laminar_dp_pa=1.0e3,                 # chosen: 1 kPa, < 0.1 % of the working pressure drops (MPa)
    vapour_pressure_pa=2.0e3,            # chosen: gaseous cavitation of air-saturated oil sets in near 0.02 bar
    cavitation_knee_pa=5.0e3,            # chosen: oil stiffness halves 5 kPa above the floor, 0.3 % softer at 1 atm
    bleed_area_m2=0.0,                   # paper has no bleed
    gravity_m_s2=9.81,                   # standard gravity
    stop_frequency_rad_s=3.0e4,          # chosen: seat penetration ~0.1 mm at 10 N on the 0.12 g spool (area is 0 there anyway)
    cn=_paper_valve("cn", 1.22e-4, 0.9555, 1.0179e-5, _F["cn_crack_n"], _F["spool_stroke_m"],
                    _F["spool_open_area_m2"], _F["valve_damping_n_s_m"]),
    rn=_paper_valve("rn", 1.22e-4, 0.9555, 1.0179e-5, _F["rn_crack_n"], _F["spool_stroke_m"],
                    _F["spool_open_area_m2"], _F["valve_damping_n_s_m"]),
    cb=_paper_valve("cb", 2.546e-4, 1.4333, 7.9173e-6, _F["cb_crack_n"], _F["qr_stroke_m"],
                    _F["cb_open_area_m2"], _F["valve_damping_n_s_m"]),
    rb=_paper_valve("rb", 2.546e-4, 1.4333, 7.9173e-6, _F["rb_crack_n"], _F["qr_stroke_m"],
                    _F["rb_open_area_m2"], _F["valve_damping_n_s_m"]),
)


# The bike set: a 120-160 mm trail fork built on the same valve concept, for a 75 kg rider.
# Fork force to valve pressure: during compression p_u ~ p_t, so an extra fork force dF
# raises p_l - p_u by dF / A_m1 (A_m1 = 3.87 cm2: 100 N <-> 2.58 bar).
_BIKE_P0 = 8.0e5          # chosen: cartridge pre-charge (both gas chambers) keeps p_l above vapour
                          # in rebound up to ~300 N of rebound damping; net static gas force acts on
                          # the rod area only: (8e5 - p_a) * A_m3 = 35 N at top-out
_LOCK_N = 280.0           # chosen: lockout holds up to 280 N: pedalling bob at the fork is 50-200 N
                          # (1.5-3 Hz); 40 % margin above the largest bob force
_SPOOL_FULL_N = 480.0     # chosen: spool fully open at 480 N (digressive mid-speed branch)
_QR_N = 520.0             # chosen: QR blows off at 520 N: above any pedalling/cornering load, reached
                          # by square-edge hits (fork rates 1-3 m/s) within a few ms
_REB_N = 40.0             # chosen: rebound spool cracks at 40 N so the fork returns to within
                          # ~4 mm of sag on a ~10 N/mm air spring
_REB_FULL_N = 200.0       # chosen: rebound spool fully open at 200 N
_REB_QR_N = 320.0         # chosen: rebound QR opens before p_l reaches vapour (~300 N with p0 = 8 bar)


def _dp(force_n: float) -> float:
    return force_n / _A_M1


def _bike_valve(name, mass, area, crack_n, full_n, stroke, a_open, damping_ratio=0.7):
    """Preload from the cracking fork force, spring rate from the fully-open fork force."""
    preload = _dp(crack_n) * area
    k = (_dp(full_n) - _dp(crack_n)) * area / stroke
    c = 2.0 * damping_ratio * math.sqrt(k * mass)
    return ValveParams(name=name, mass_kg=mass, spring_n_m=k, damping_n_s_m=c, preload_n=preload,
                       stroke_m=stroke, pressure_area_m2=area,
                       open_area_table=((0.0, 0.0), (stroke, a_open)))


BIKE = DamperParams(
    name="bike",
    piston_mass_kg=0.2363,               # Table I (in the ride the mass belongs to the MuJoCo body)
    piston_area_top_m2=_A_M1,            # Table I (22 mm piston)
    piston_area_bottom_m2=_A_M2,         # Table I
    rod_area_m2=_A_M3,                   # Table I (8 mm rod)
    piston_damping_n_s_m=0.0,            # seal friction belongs to the fork model, not the damper
    main_spring_n_m=0.0,                 # the air spring is the fork engineer's (forksim.fork.springs)
    piston_stroke_m=0.160,               # chosen: allows travel up to 160 mm (top of the 100-160 mm range)
    piston_extension_m=0.005,            # chosen: x_m = 0 is top-out; 5 mm of over-travel for soft joint limits
    film_mass_kg=1.0e-3,                 # Table I
    film_area_m2=_A_S,                   # Table I (27.5 mm bore)
    film_damping_n_s_m=5.0,              # chosen: as PAPER
    v_b0_m3=_A_M2 * 0.15,                # chosen: 150 mm air column below the piston at top-out
    v_l0_m3=_A_M1 * 0.17,                # chosen: 160 mm stroke + 10 mm of oil left at bottom-out
    v_u0_m3=3.1962e-5,                   # Table I
    v_t0_m3=1.5e-4,                      # chosen: 250 mm of 27.5 mm bore; gas force 35 N -> 397 N over 120 mm
    p_b0_pa=_BIKE_P0,                    # chosen, see _BIKE_P0
    p_l0_pa=_BIKE_P0,                    # chosen, see _BIKE_P0 (one charge, no flow at rest)
    p_u0_pa=_BIKE_P0,                    # chosen, see _BIKE_P0
    p_t0_pa=_BIKE_P0,                    # chosen, see _BIKE_P0
    atmospheric_pressure_pa=P_ATM,       # paper III.C
    bulk_modulus_pa=1.4911e9,            # Table I
    gamma=1.4,                           # Table I
    discharge_coefficient=0.7,           # Table I
    oil_density_kg_m3=870.0,             # chosen: as PAPER
    laminar_dp_pa=1.0e3,                 # chosen: as PAPER
    vapour_pressure_pa=2.0e3,            # chosen: as PAPER
    cavitation_knee_pa=5.0e3,            # chosen: as PAPER
    bleed_area_m2=2.0e-8,                # chosen: 0.16 mm bleed: a locked fork creeps ~1 mm/s at 200 N,
                                         # so it settles to sag over seconds yet holds against bob
    gravity_m_s2=9.81,                   # standard gravity
    stop_frequency_rad_s=3.0e4,          # chosen: as PAPER
    cn=_bike_valve("cn", 1.22e-4, 1.0179e-5, _LOCK_N, _SPOOL_FULL_N, 1.5e-3, 9.0e-6),
    # ^ spool: Table I mass/area; 9 mm2 fully open: ~480 N at ~0.8 m/s (measured 406 N at 0.5, 517 N at 1)
    rn=_bike_valve("rn", 1.22e-4, 1.0179e-5, _REB_N, _REB_FULL_N, 1.5e-3, 6.0e-6),
    # ^ rebound spool: 6 mm2 gives ~180 N at 0.3 m/s of rebound (measured, docs/damper.md)
    cb=_bike_valve("cb", 2.546e-4, 7.9173e-6, _QR_N, _QR_N + 40.0, 1.0e-3, 2.5e-5),
    # ^ QR: opens fully within 40 N of cracking (blow-off), 25 mm2 keeps ~600 N at 3 m/s
    rb=_bike_valve("rb", 2.546e-4, 7.9173e-6, _REB_QR_N, _REB_QR_N + 40.0, 1.0e-3, 1.5e-5),
    # ^ rebound QR: 15 mm2 holds rebound near the ~310 N the pre-charge allows before vapour
)


# The onset reading of the paper's delay (docs/damper.md): the paper set refitted so that the
# piston starts to move 0.05 s after t = 0 (PAPER_ONSET_FIT), and the bike set changed by the
# same rule: each valve's preload, open area and damping multiplied by the factor the refit
# applied to that valve of the paper set (valve_ratios; the rebound valves are unchanged, and
# V_t0, a chamber of the paper's cartridge, is not a valve and stays the bike's).
_O = PAPER_ONSET_FIT
PAPER_ONSET = PAPER.replace(
    name="paper-onset",
    v_t0_m3=_O["v_t0_m3"],               # calibration (onset), see _paper_fit
    cn=_paper_valve("cn", 1.22e-4, 0.9555, 1.0179e-5, _O["cn_crack_n"], _F["spool_stroke_m"],
                    _O["cn_open_area_m2"], _O["cn_damping_n_s_m"]),     # calibration (onset)
    cb=_paper_valve("cb", 2.546e-4, 1.4333, 7.9173e-6, _O["cb_crack_n"], _F["qr_stroke_m"],
                    _O["cb_open_area_m2"], _F["valve_damping_n_s_m"]),  # calibration (onset)
)
ONSET_VALVE_RATIOS = valve_ratios(PAPER_ONSET, PAPER)
BIKE_ONSET = scale_valves(BIKE, ONSET_VALVE_RATIOS, "bike-onset")

#: The shipped sets by name (`forksim params --set NAME`).
SETS = {"paper": PAPER, "bike": BIKE, "paper-onset": PAPER_ONSET, "bike-onset": BIKE_ONSET}
