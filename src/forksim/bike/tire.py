"""Tyre-terrain contact as forces: an enveloping radial-overlap tyre on a profile z(x).

Why not MuJoCo contact: a cylinder on a height field gets 2-6 contacts that
change every few ms (10-30 % normal-force noise, inverted normals; measured,
see docs/bike.md), which would drive a velocity-sensitive damper.
Here each wheel's force is a smooth function of its hub position, axle
direction and velocities, computed from the terrain profile every step:

1. Enveloping. Terrain samples are taken at fixed in-plane forward offsets
   u_j = R sin(phi_j), |phi_j| <= 65 deg (161 samples, 5.3 mm apart at the bottom, 2.2 mm at
   the ends), of the wheel centre (so nothing "cogs" as the wheel rolls over the terrain grid).
   For each, the terrain point in the wheel plane is found and its radial overlap with the
   undeformed tyre circle, delta_j = R - |p_j - c|, enters an overlap area A = integral of
   delta du by the trapezoid over the pieces between neighbouring samples, where a piece with
   one end outside the circle counts only up to where delta, linear between its ends, reaches
   zero (so A has no kink as a sample enters the circle). A square edge thus loads the tyre
   gradually as it enters the circle, from the edge's corner, instead of striking a rigid disc
   (Davis's radial-spring idea, in overlap-area form).
   Kinks. The terrain is the straight-line interpolation of its grid; between two samples the
   trapezoid sees it as straight, blind to a grid vertex between them. A square edge's face is
   one grid step wide, so the fixed samples alone read it as stairs: as the wheel rolled, A
   rose only while a sample crossed the face (35-70 N steps of normal force, the area 4.8 % off
   the exact integral, a corner sinking ~3.5 mm into the tyre before any sample saw it). So each
   vertex under the arc between samples j and j+1 is made a node of the trapezoid, and what it
   adds is the sums (area, normal, contact point) over its pieces on the real terrain less the
   same pieces on the straight line between the two samples' terrain points: exactly nothing
   where the terrain is straight (flat ground, a constant grade), nothing as the vertex reaches a
   sample (A is continuous in the hub's position), and on a square edge the exact area within
   0.3 %. A vertex within KINK_MIN_M (0.05 mm) of that straight line is taken on it, one beyond
   KINK_FULL_M (0.1 mm) where it is, part way between: smooth and rough ground (99 % of class C's
   vertices lie within 0.055 mm) stays with the samples and costs nothing, edges, steps, lips and
   rock faces (centimetres) do not (tests/bike/test_tire_model.py).
2. Equivalent deflection. A is mapped back to the deflection delta_eff that
   the same sample set and rule give on flat ground (a table built once), so on flat
   ground delta_eff is exactly the centre's penetration and the vertical
   stiffness is the tyre's linear k_v.
3. Direction. The normal is the overlap-weighted mean of the unit vectors
   from the terrain points to the centre, with its lateral (y) part dropped:
   the course is laterally uniform, so a ground normal has no y part. Every
   terrain point is below the centre, so n_z >= 0: no inverted normals.
4. Normal force N = k_v delta_eff + c_v d(delta)/dt, >= 0: the casing's. k_v is set by the
   inflation pressure (`TireParams`: k_v = k_carcass + p dA/d(delta)).
   Rim strike: the rim reaches the terrain through the casing where the LOCAL deflection at
   the deepest terrain point, delta_local = R - (the least distance from the centre to the
   terrain), exceeds the rim-strike clearance; then a stiff force k_rim (delta_local -
   clearance) pushes the hub straight away from that point (through the hub: no moment). The
   deepest point is taken over the samples and over the terrain's grid points under the arc
   (where each one's ridge line, the course being laterally uniform, crosses the wheel plane):
   on a smooth face the samples find it to second order, but a convex corner (a square edge's)
   is a grid point, which the fixed samples straddle: from them alone delta_local read up to
   sin(theta) x 3.8 mm short (2.6 mm on the 10 cm edge), a sawtooth that repeats every sample
   spacing the wheel rolls (0.6 ms at 6 m/s) and swung the rim force by half
   (tests/bike/test_tire_model.py). The area-
   equivalent deflection of step 2 is the casing's load; on a 10 cm edge the local deflection
   is 2-3 times larger, which is how an edge pinches a tyre that a flat landing would not.
5. Tangential force: slip velocity of the contact point in the ground
   tangent plane, linear slip stiffness (longitudinal c_x N per unit slip,
   cornering c_y N per rad, camber thrust c_gamma N per rad), combined and
   limited smoothly by mu N, and lagged by a relaxation length sigma (a
   first-order tyre transient, which also keeps the explicit force stable at
   a 1 ms step). Rolling resistance is a moment -C_rr N R about the axle
   (the forward shift of the pressure centre), not a force.
6. Exact early-outs (what a step costs, not what it computes). A sample j adds to the overlap
   only if its terrain point lies inside the circle, w_j < sqrt(R^2 - u_j^2). Its two look-ups
   read the terrain within a quarter grid step of x_u (the second one moves along d by w dx_d,
   bounded from the lowest grid point near x_u), so where the highest of the six grid points
   around x_u lies below the circle's point by a margin (the straight line between two
   samples' circle points can dip inside the circle by its sagitta, up to 22 um; twice that), the
   sample cannot overlap, nor make a straight terrain line overlap with its neighbour, and is
   skipped: 80-95 % of the 161 on the benchmark ride's rough ground (all of them in the air),
   its look-ups done later only if a neighbour inside the circle or a vertex needs them.
   Likewise a terrain vertex whose distance from the centre in x and z alone reaches R - (the
   deepest local deflection so far) cannot deepen it, and one outside the circle, with its
   neighbours, between samples that are outside it by that margin, changes no sum. What is
   skipped would have added nothing, so the forces are the same to the bit; the sums are
   checked against a plain numpy reference in tests/bike/test_tire_model.py.

Forces are applied as `xfrc_applied` on the wheel bodies (force at the hub,
torque (p - c) x F + rolling moment), which MuJoCo integrates with the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forksim.errors import ParameterError
from forksim.jit import named_indices, njit


#: Section radius of the 2.4 in (61 mm) casing, as a torus: half its width.
SECTION_RADIUS_M = 0.0305
#: Carcass (casing structure) stiffness at zero pressure, chosen: ~15 % of the air term at 1.6 bar.
CARCASS_STIFFNESS_N_M = 15_000.0
#: The kink rule (module docstring, 1), chosen: a grid vertex within 0.1 mm of the straight line
#: between the samples either side of it is taken on that line (it would change the overlap area
#: by at most 0.1 mm x half a 5 mm piece, 0.1 % of the area at the static 4 mm deflection: below
#: the samples' own error on curved ground), one 0.2 mm off or more where it is, between them part
#: way. On class C ground 99 % of the grid vertices lie within 0.055 mm of that line (the benchmark
#: course), so smooth and rough ground are left to the samples; square edges, steps, a drop's lip
#: and rock faces (centimetres) are not.
KINK_MIN_M = 5.0e-5
KINK_FULL_M = 1.0e-4
#: Bead-seat radius of a 29 in (ETRTO 622) rim.
BEAD_SEAT_RADIUS_M = 0.311


def vertical_stiffness_n_m(pressure_bar: float, radius_m: float = 0.37, section_radius_m: float = SECTION_RADIUS_M,
                           carcass_n_m: float = CARCASS_STIFFNESS_N_M) -> float:
    """k_v = k_carcass + p dA/d(delta) (derived): the inflation pressure p (gauge) carries the load
    over the contact area A; for a torus of radii R, r pressed flat by delta the contact ellipse
    has A = 2 pi sqrt(R r) delta, so the air's share is linear in p, 2 pi sqrt(R r) p."""
    return carcass_n_m + pressure_bar * 1.0e5 * 2.0 * math.pi * math.sqrt(radius_m * section_radius_m)


@dataclass(frozen=True)
class TireParams:
    """A 29 x 2.4 in trail tyre on dirt, its stiffness set by its inflation pressure.
    Provenance in docs/bike.md."""

    #: Undeformed outer radius: 622 mm bead seat / 2 + 59 mm tyre height (ETRTO 61-622).
    radius_m: float = 0.37
    #: Inflation pressure (gauge), chosen: 1.6 bar, the middle of the 1.5-1.7 bar (22-24 psi) a
    #: trail-pressure chart gives for a 29 in tubeless front tyre and a 70-85 kg rider.
    pressure_bar: float = 1.6
    #: Vertical stiffness; None: from the pressure, `vertical_stiffness_n_m(pressure_bar)`:
    #: 15 kN/m + 66.7 kN/m per bar, 122 kN/m at 1.6 bar, inside the 31-147 N/mm Rothhaemel
    #: measured on 20 in bicycle tyres ("Measuring vertical tyre stiffness of bicycle tyres",
    #: BMD 2023), who found the inflation pressure "the main factor that controls the vertical
    #: stiffness" and the type of tyre hardly any.
    vertical_stiffness_n_m: float | None = None
    #: Chosen: rubber/carcass loss gives a tyre damping ratio of about 5 % on the
    #: 2.8 kg front unsprung mass: 2*0.05*sqrt(120e3*2.8) = 58 N s/m.
    vertical_damping_n_s_m: float = 60.0
    #: Rim-strike clearance: the local deflection at which the rim reaches the terrain through the
    #: casing, derived: section height 59 mm (radius - bead seat) less the rim flange (~6 mm) and
    #: the tread and two casing layers pinched between flange and rock (~8 mm): 45 mm. Geometric,
    #: so the same at every pressure; the pressure sets how hard a hit must be to get there.
    rim_deflection_m: float = 0.045
    #: Chosen: the rim and the pinched casing, stiff enough (1 MN/m) to stop the hub within a few mm.
    rim_stiffness_n_m: float = 1.0e6
    #: Dry hard-pack dirt (chosen in the 0.8-1.0 range reported for MTB tyres on dirt).
    friction_mu: float = 0.9
    #: Longitudinal slip stiffness per unit normal load (per unit slip ratio), chosen
    #: at the low end of pneumatic tyres (10-20) for a soft knobby tyre on dirt.
    long_slip_stiffness_per_n: float = 12.0
    #: Cornering stiffness per unit load, 1/rad (bicycle tyres ~ 10-20 /rad, chosen low for knobs).
    cornering_stiffness_per_n: float = 10.0
    #: Camber thrust per unit load, 1/rad (bicycle tyres ~ 0.8-1.0 /rad).
    camber_stiffness_per_n: float = 1.0
    #: Rolling resistance on hard-pack dirt (MTB tyres ~ 0.015-0.03 off-road).
    rolling_resistance: float = 0.02
    #: Relaxation length of the slip forces (~ half a contact length to a few of them).
    relaxation_length_m: float = 0.05
    #: Slip speed floor so slip stays defined near standstill.
    min_speed_m_s: float = 1.0
    #: Enveloping samples over +-max angle of the lower arc.
    samples: int = 161
    sample_half_angle_deg: float = 65.0

    def __post_init__(self) -> None:
        if not (isinstance(self.pressure_bar, (int, float)) and 0.5 <= self.pressure_bar <= 5.0):
            raise ParameterError(f"tyre: pressure_bar must be in [0.5, 5] (chosen: below, a tyre leaves the rim; "
                                 f"above, no MTB tyre is rated), got {self.pressure_bar!r}")
        if not (isinstance(self.radius_m, (int, float)) and math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ParameterError(f"tyre: radius_m must be finite and > 0, got {self.radius_m}")
        if self.vertical_stiffness_n_m is None:
            object.__setattr__(self, "vertical_stiffness_n_m", vertical_stiffness_n_m(self.pressure_bar, self.radius_m))
        for name in ("radius_m", "vertical_stiffness_n_m", "rim_deflection_m", "rim_stiffness_n_m",
                     "friction_mu", "relaxation_length_m", "min_speed_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"tyre: {name} must be finite and > 0, got {v}")
        if self.samples < 9:
            raise ParameterError(f"tyre: samples must be >= 9, got {self.samples}")
        if not 20.0 <= self.sample_half_angle_deg <= 89.0:
            raise ParameterError(f"tyre: sample_half_angle_deg must be in [20, 89], got {self.sample_half_angle_deg}")
        if self.rim_deflection_m >= self.radius_m:
            raise ParameterError(f"tyre: rim_deflection_m must be < radius_m, got {self.rim_deflection_m}")

    def clearance_at_rest_m(self, load_n: float) -> float:
        """How far the rim is from the ground under a static load on flat ground: the rim-strike
        clearance less the static deflection, which the pressure sets."""
        return self.rim_deflection_m - float(load_n) / self.vertical_stiffness_n_m


# Packed parameter vector indices (numba takes one float array).
P_R, P_K, P_C, P_DRIM, P_KRIM, P_MU, P_CX, P_CY, P_CG, P_CRR, P_SIGMA, P_VMIN = range(12)
#: Per-wheel output row (`wheel_force`'s `out`): force on the hub (world), contact point (world),
#: normal force, longitudinal and lateral force, equivalent deflection, ground normal's x and z.
OUT = named_indices("TyreOut", ("force_x_n", "force_y_n", "force_z_n", "contact_x_m", "contact_y_m",
                                "contact_z_m", "normal_n", "long_n", "lat_n", "deflection_m", "normal_x",
                                "normal_z", "local_deflection_m", "rim_n", "rolling_moment_nm", "damping_n"))
(OUT_FX, OUT_FY, OUT_FZ, OUT_PX, OUT_PY, OUT_PZ, OUT_N, OUT_FLONG, OUT_FLAT, OUT_DEFL, OUT_NX, OUT_NZ, OUT_DLOCAL,
 OUT_RIM, OUT_MRR, OUT_DAMP) = OUT
N_OUT = len(OUT)


def clipped_trapezoid(u: np.ndarray, overlap: np.ndarray) -> np.ndarray:
    """The overlap area by the kernel's rule (module docstring, 1): the trapezoid over the pieces
    between neighbouring samples u (increasing), where a piece with one end outside (overlap <= 0)
    counts only up to where the overlap, linear between its ends, reaches zero. overlap: (..., n)."""
    da, db = overlap[..., :-1], overlap[..., 1:]
    half = 0.5 * np.diff(u)
    both = (da > 0.0) & (db > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        one = np.where(da > 0.0, da * da / (da - db), db * db / (db - da))
    piece = np.where(both, da + db, np.where((da > 0.0) | (db > 0.0), one, 0.0)) * half
    return piece.sum(axis=-1)


class TireModel:
    """Precomputed samples, calibration table and packed parameters for the kernel."""

    def __init__(self, params: TireParams):
        self.params = params
        R = params.radius_m
        phi_max = math.radians(params.sample_half_angle_deg)
        phi = np.linspace(-phi_max, phi_max, params.samples)
        self.u = R * np.sin(phi)
        #: the pieces of the trapezoid between neighbouring samples (m)
        self.du = np.diff(self.u)
        # Flat-ground calibration: overlap area of this sample set vs centre penetration.
        self.table_defl = np.linspace(0.0, 0.5 * R, 4001)
        r = np.sqrt(self.u[None, :] ** 2 + (R - self.table_defl[:, None]) ** 2)
        self.table_area = clipped_trapezoid(self.u, R - r)
        self.packed = np.array([
            R, params.vertical_stiffness_n_m, params.vertical_damping_n_s_m, params.rim_deflection_m,
            params.rim_stiffness_n_m, params.friction_mu, params.long_slip_stiffness_per_n,
            params.cornering_stiffness_per_n, params.camber_stiffness_per_n, params.rolling_resistance,
            params.relaxation_length_m, params.min_speed_m_s,
        ])


@njit(inline="always")
def _height(z, dx, x):
    """Terrain height by linear interpolation on the uniform grid from x=0; clamps outside."""
    s = x / dx
    n = z.shape[0]
    if s <= 0.0:
        return z[0]
    i = int(s)
    if i >= n - 1:
        return z[n - 1]
    t = s - i
    return z[i] + t * (z[i + 1] - z[i])


@njit(inline="always")
def _sample_w(z, dx, xu, zu, dxv, dzv):
    """The terrain's distance w along d below the point (xu, zu) of a sample's chord: two look-ups
    (the second where the first one's point lies), clamped at 0 (terrain above the centre)."""
    w = (_height(z, dx, xu) - zu) / dzv
    w = (_height(z, dx, xu + w * dxv) - zu) / dzv
    return w if w > 0.0 else 0.0


@njit
def _fill(j, wbuf, rbuf, u, z, dx, c, fx, fz, dxv, dzv):
    """Sample j's terrain distance and radius, where the early-out skipped it (wbuf[j] < 0; called
    only then, a call and not inlined: rare, and inlined it slowed every pass of its loops)."""
    w = _sample_w(z, dx, c[0] + u[j] * fx, c[2] + u[j] * fz, dxv, dzv)
    wbuf[j] = w
    rbuf[j] = math.sqrt(u[j] * u[j] + w * w)


@njit(inline="always")
def _node(acc, wt, r, vx, vy, vz):
    """Add a node of weight wt (its overlap times its share of the trapezoid) at the point v from
    the centre, r = |v|, to the sums acc = (area, normal x, normal z, moment of the point x, y, z)."""
    acc[0] += wt
    inv = wt / max(r, 1e-9)
    acc[1] -= vx * inv
    acc[2] -= vz * inv
    acc[3] += vx * wt
    acc[4] += vy * wt
    acc[5] += vz * wt


@njit(inline="always")
def _side(length, d, d_next):
    """A node's share of the piece of `length` to its neighbour, the node d inside the circle and
    the neighbour d_next: half the piece, or where the neighbour is outside (d_next <= 0), half the
    part up to where the overlap, linear between them, reaches zero."""
    if d_next > 0.0:
        return 0.5 * length
    return 0.5 * length * d / (d - d_next)


@njit(inline="always")
def _kinked(w, w_straight):
    """A vertex's distance w along d as the kink rule takes it (module docstring, 1): on the
    straight line w_straight where it departs from it by less than KINK_MIN_M, where it is beyond
    KINK_FULL_M, and part way in between."""
    e = w - w_straight
    ae = abs(e)
    if ae <= KINK_MIN_M:
        return w_straight
    if ae >= KINK_FULL_M:
        return w
    return w_straight + e * (ae - KINK_MIN_M) / (KINK_FULL_M - KINK_MIN_M)


@njit(inline="always")
def _deepest(dl, r, vx, vy, vz):
    """A new deepest local deflection dl at the terrain point (vx, vy, vz) from the centre, r away:
    (dl, the unit direction from that point to the centre)."""
    ir = 1.0 / max(r, 1e-9)
    return dl, -vx * ir, -vy * ir, -vz * ir


@njit
def _invert_area(area, table_area, table_defl):
    n = table_area.shape[0]
    if area <= 0.0:
        return 0.0
    if area >= table_area[n - 1]:
        # Beyond the table (never on a rideable course): extend with the last slope.
        s = (table_defl[n - 1] - table_defl[n - 2]) / (table_area[n - 1] - table_area[n - 2])
        return table_defl[n - 1] + (area - table_area[n - 1]) * s
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if table_area[mid] <= area:
            lo = mid
        else:
            hi = mid
    a0 = table_area[lo]
    a1 = table_area[hi]
    return table_defl[lo] + (area - a0) / (a1 - a0) * (table_defl[hi] - table_defl[lo])


@njit
def wheel_force(c, a, vc, om, z, dx, u, du, table_area, table_defl, P, dt, slip_state, out):
    """One wheel's contact force. c hub position, a unit axle, vc hub velocity, om wheel angular
    velocity (world frame). slip_state[2] (lagged long./lat. force) is advanced in place.
    Writes the per-wheel row `out` and returns the torque about the hub as a 3-tuple."""
    R = P[P_R]
    # In-plane down direction d (perpendicular to the axle) and forward f = d x a.
    az = a[2]
    dxv = az * a[0]
    dyv = az * a[1]
    dzv = -1.0 + az * az
    nd = math.sqrt(dxv * dxv + dyv * dyv + dzv * dzv)
    dxv /= nd
    dyv /= nd
    dzv /= nd
    fx = dyv * a[2] - dzv * a[1]
    fy = dzv * a[0] - dxv * a[2]
    fz = dxv * a[1] - dyv * a[0]
    dmax = 0.0           # the local deflection: the deepest terrain point's radial overlap
    rx = 0.0             # ... and the unit vector from it to the centre
    ry = 0.0
    rz = 0.0
    acc = np.zeros(6)    # the overlap sums: area, normal (x, z), moment of the contact point (x, y, z)
    n_u = u.shape[0]
    rr = R * R
    umax = u[n_u - 1]
    # How far the straight line between two neighbouring samples' circle points can dip inside the
    # circle (its sagitta, |b''| du^2 / 8 with b(u) = sqrt(R^2 - u^2), largest over the arc's last
    # interval), doubled: a sample farther than this outside the circle cannot, with its
    # neighbour, make a straight terrain chord overlap (the kink corrections below).
    b_end = math.sqrt(rr - umax * umax)
    sag = 0.25 * rr / (b_end * b_end * b_end) * du[n_u - 2] * du[n_u - 2]
    # Each sample's terrain distance w along d and its point's distance r from the centre; w = -1
    # where skipped (the point then lies more than `sag` outside the circle). j_in_lo..j_in_hi:
    # the samples inside the circle; j_near_lo..j_near_hi: those within `sag` of it or inside.
    wbuf = np.empty(n_u)
    rbuf = np.empty(n_u)
    j_in_lo = n_u
    j_in_hi = -1
    j_near_lo = n_u
    j_near_hi = -1
    # An exact early-out (module docstring, 6): a sample whose tyre-circle point lies above every
    # terrain height its two look-ups can reach (by `sag` more) is outside the circle and not near
    # it, so it is skipped on a bound from the grid points around it, without its divisions,
    # look-ups and root.
    n_z = z.shape[0]
    inv_dx = 1.0 / dx
    adzv = -dzv
    adxv = abs(dxv)
    may_skip = adzv > 0.5
    depth2 = adzv * adzv * (1.0 + 1e-6)   # (the circle's depth below the centre along d)^2, per R^2 - u^2
    margin = adzv * sag
    shift_max = 0.25 * dx * adzv
    for j in range(n_u):
        uj = u[j]
        xu = c[0] + uj * fx
        zu = c[2] + uj * fz
        if may_skip:
            g = int(xu * inv_dx)
            if 2 <= g and g + 3 <= n_z - 1:
                hi = z[g - 2]
                lo = hi
                for q in range(g - 1, g + 4):   # max/min, not if/elif: no branch to mispredict
                    hi = max(hi, z[q])
                    lo = min(lo, z[q])
                gap = zu - hi - margin
                if gap > 0.0 and gap * gap >= depth2 * (rr - uj * uj) and (zu - lo) * adxv <= shift_max:
                    wbuf[j] = -1.0
                    continue
        w = _sample_w(z, dx, xu, zu, dxv, dzv)
        wbuf[j] = w
        r = math.sqrt(uj * uj + w * w)
        rbuf[j] = r
        ws = w - sag
        if ws < 0.0 or ws * ws + uj * uj < rr:
            j_near_lo = min(j_near_lo, j)
            j_near_hi = max(j_near_hi, j)
        dl = R - r
        if dl > 0.0:
            j_in_lo = min(j_in_lo, j)
            j_in_hi = max(j_in_hi, j)
            if dl > dmax:
                dmax, rx, ry, rz = _deepest(dl, r, uj * fx + w * dxv, uj * fy + w * dyv, uj * fz + w * dzv)
    # The samples' trapezoid (module docstring, 1): each sample inside the circle weighs half of
    # each piece to its neighbours, or where the neighbour is outside, only up to where the
    # overlap, linear between them, reaches zero.
    for j in range(j_in_lo, j_in_hi + 1):
        if wbuf[j] < 0.0:
            continue
        r = rbuf[j]
        dl = R - r
        if dl <= 0.0:
            continue
        wt = 0.0
        if j > 0:
            if wbuf[j - 1] < 0.0:
                _fill(j - 1, wbuf, rbuf, u, z, dx, c, fx, fz, dxv, dzv)
            wt += _side(du[j - 1], dl, R - rbuf[j - 1])
        if j < n_u - 1:
            if wbuf[j + 1] < 0.0:
                _fill(j + 1, wbuf, rbuf, u, z, dx, c, fx, fz, dxv, dzv)
            wt += _side(du[j], dl, R - rbuf[j + 1])
        uj = u[j]
        w = wbuf[j]
        _node(acc, wt * dl, r, uj * fx + w * dxv, uj * fy + w * dyv, uj * fz + w * dzv)
    if abs(a[1]) > 1e-6:
        # The terrain's vertices (its grid points; a square edge's corners are two), where each
        # one's ridge line z = z[i] at x = x_i crosses the wheel plane, at (uu, ww) in the plane.
        # (1) The local deflection: on a convex corner the nearest terrain point is the vertex
        # itself, which the fixed samples straddle (module docstring, 4).
        # (2) The kinks (module docstring, 1): a vertex between samples j and j+1 is a node of the
        # trapezoid; what it changes is the sums on the real terrain less those on the straight
        # line between the two samples' points (the same nodes on it): nothing where the terrain
        # is straight, nothing as the vertex reaches a sample. A vertex within KINK_MIN_M of the
        # straight line is taken on it (smooth ground is left to the samples), one beyond
        # KINK_FULL_M where it is, and in between, part way (so nothing jumps).
        inv_a1 = 1.0 / a[1]
        kx = fx - fy * a[0] * inv_a1        # uu = f . v with the plane's vy substituted
        kz = fz - fy * a[2] * inv_a1
        ex = dxv - dyv * a[0] * inv_a1      # ww = d . v likewise
        ez = dzv - dyv * a[2] * inv_a1
        i_lo = max(0, int((c[0] - R) / dx))
        i_hi = min(n_z - 1, int((c[0] + R) / dx) + 1)
        # exact early-out: a vertex whose distance from the centre in x and z alone is already at
        # least R - dmax (plus a nanometre) cannot deepen dmax
        reach = R - dmax + 1e-9
        reach2 = reach * reach
        jv = 0
        # the vertices between samples j_near_lo - 1 and j_near_hi + 1 (an interval with a sample
        # inside or near the circle), none if no sample is near
        u_near_lo = u[max(j_near_lo - 1, 0)] if j_near_hi >= 0 else 1.0
        u_near_hi = u[min(j_near_hi + 1, n_u - 1)] if j_near_hi >= 0 else -1.0
        # A vertex can change the sums only if it or a neighbour may be inside the circle (its
        # x-z distance from the centre, |v| >= it, less than R), or a sample of its interval is
        # inside or near the circle: first the span of such vertices, in a tight loop.
        i_first = i_hi + 1
        i_last = i_lo - 1
        for i in range(i_lo, i_hi + 1):
            vx = i * dx - c[0]
            vz = z[i] - c[2]
            uu = vx * kx + vz * kz
            if vx * vx + vz * vz < rr or u_near_lo <= uu < u_near_hi:
                i_first = min(i_first, i)
                i_last = max(i_last, i)
        q_lo = i_lo                       # the vertices that can be neighbours
        q_hi = i_hi
        i_lo = max(i_lo, i_first - 1)     # those beyond the span and its neighbours change nothing
        i_hi = min(i_hi, i_last + 1)
        vx = i_lo * dx - c[0]
        vz = z[i_lo] - c[2]
        in_cur = vx * vx + vz * vz < rr
        in_prev = False                   # (vertex i_lo - 1, outside the span, is outside the circle)
        for i in range(i_lo, i_hi + 1):
            in_next = False
            if i + 1 <= i_hi:
                vx = (i + 1) * dx - c[0]
                vz = z[i + 1] - c[2]
                in_next = vx * vx + vz * vz < rr
            near_in = in_prev or in_cur or in_next
            was_in = in_cur
            in_prev = in_cur
            in_cur = in_next
            vx = i * dx - c[0]
            vz = z[i] - c[2]
            uu = vx * kx + vz * kz
            if not near_in and not u_near_lo <= uu < u_near_hi:
                continue    # exact early-out: every node near it outside the circle, real or straight
            ww = vx * ex + vz * ez
            if ww <= 0.0 or abs(uu) > umax:
                continue
            if was_in:
                rxz2 = vx * vx + vz * vz
                if rxz2 < reach2:
                    vy = -(a[0] * vx + a[2] * vz) * inv_a1
                    r = math.sqrt(rxz2 + vy * vy)
                    dl = R - r
                    if dl > dmax:
                        dmax, rx, ry, rz = _deepest(dl, r, vx, vy, vz)
                        reach = R - dmax + 1e-9
                        reach2 = reach * reach
            if abs(uu) >= umax:
                continue
            while jv < n_u - 2 and u[jv + 1] <= uu:
                jv += 1
            while jv > 0 and u[jv] > uu:
                jv -= 1
            if wbuf[jv] < 0.0:
                _fill(jv, wbuf, rbuf, u, z, dx, c, fx, fz, dxv, dzv)
            if wbuf[jv + 1] < 0.0:
                _fill(jv + 1, wbuf, rbuf, u, z, dx, c, fx, fz, dxv, dzv)
            ua = u[jv]
            ub = u[jv + 1]
            wa = wbuf[jv]
            wb = wbuf[jv + 1]
            slope = (wb - wa) / (ub - ua)
            wl = wa + (uu - ua) * slope           # the straight line's point at the vertex
            wk = _kinked(ww, wl)
            # its neighbours: the interval's samples, or the vertex before or after it where that
            # one lies nearer in the same interval (on either side: leaned and yawed, a steep
            # face's two corners can cross the plane in either order), each (u, w, straight w)
            lo_u = ua
            hi_u = ub
            lo_w = wa
            hi_w = wb
            lo_l = wa
            hi_l = wb
            for q in (i - 1, i + 1):
                if q_lo <= q <= q_hi:
                    qx = q * dx - c[0]
                    qz = z[q] - c[2]
                    wq = qx * ex + qz * ez
                    if wq > 0.0:
                        un = qx * kx + qz * kz
                        if lo_u < un < uu:
                            lo_u = un
                            lo_l = wa + (un - ua) * slope
                            lo_w = _kinked(wq, lo_l)
                        elif uu < un < hi_u:
                            hi_u = un
                            hi_l = wa + (un - ua) * slope
                            hi_w = _kinked(wq, hi_l)
            if wk == wl and lo_w == lo_l and hi_w == hi_l:
                continue    # exact early-out: it and its neighbours on the straight line: nothing changes
            rv = math.sqrt(uu * uu + wk * wk)
            rl = math.sqrt(uu * uu + wl * wl)
            dk = R - rv
            dkl = R - rl
            r_lo = rbuf[jv] if lo_u == ua else math.sqrt(lo_u * lo_u + lo_w * lo_w)
            r_hi = rbuf[jv + 1] if hi_u == ub else math.sqrt(hi_u * hi_u + hi_w * hi_w)
            d_lo = R - r_lo
            d_hi = R - r_hi
            d_lo_l = d_lo if lo_w == lo_l else R - math.sqrt(lo_u * lo_u + lo_l * lo_l)
            d_hi_l = d_hi if hi_w == hi_l else R - math.sqrt(hi_u * hi_u + hi_l * hi_l)
            # the vertex's own node, real less straight
            if dk > 0.0:
                wt = _side(uu - lo_u, dk, d_lo) + _side(hi_u - uu, dk, d_hi)
                _node(acc, wt * dk, rv, uu * fx + wk * dxv, uu * fy + wk * dyv, uu * fz + wk * dzv)
            if dkl > 0.0:
                wt = _side(uu - lo_u, dkl, d_lo_l) + _side(hi_u - uu, dkl, d_hi_l)
                _node(acc, -wt * dkl, rl, uu * fx + wl * dxv, uu * fy + wl * dyv, uu * fz + wl * dzv)
            # a neighbouring sample's share of the piece to it, real less straight
            if lo_u == ua and d_lo > 0.0:
                wt = _side(uu - ua, d_lo, dk) - _side(uu - ua, d_lo, dkl)
                if wt != 0.0:
                    _node(acc, wt * d_lo, r_lo, ua * fx + wa * dxv, ua * fy + wa * dyv, ua * fz + wa * dzv)
            if hi_u == ub and d_hi > 0.0:
                wt = _side(ub - uu, d_hi, dk) - _side(ub - uu, d_hi, dkl)
                if wt != 0.0:
                    _node(acc, wt * d_hi, r_hi, ub * fx + wb * dxv, ub * fy + wb * dyv, ub * fz + wb * dzv)
    area = acc[0]
    sx = acc[1]
    sz = acc[2]
    for k in range(N_OUT):
        out[k] = 0.0
    nn = math.sqrt(sx * sx + sz * sz)
    if area <= 0.0 or nn <= 0.0:
        # Airborne: slip forces relax to zero.
        slip_state[0] = 0.0
        slip_state[1] = 0.0
        return 0.0, 0.0, 0.0
    nx = sx / nn
    nz = sz / nn
    px = acc[3] / area
    py = acc[4] / area
    pz = acc[5] / area
    defl = _invert_area(area, table_area, table_defl)
    # Normal force: the casing (linear tyre + damping on the centre's approach rate); the rim
    # strikes where the local deflection passes the clearance (module docstring, 4).
    ddot = -(vc[0] * nx + vc[2] * nz)
    N = P[P_K] * defl + P[P_C] * ddot
    if N < 0.0:
        N = 0.0
    rim = 0.0
    if dmax > P[P_DRIM]:
        rim = P[P_KRIM] * (dmax - P[P_DRIM])
    # Ground tangent: forward t1 = f projected on the plane normal to n; lateral t2 = n x t1.
    fn = fx * nx + fz * nz
    t1x = fx - fn * nx
    t1y = fy
    t1z = fz - fn * nz
    nt = math.sqrt(t1x * t1x + t1y * t1y + t1z * t1z)
    t1x /= nt
    t1y /= nt
    t1z /= nt
    t2x = -nz * t1y
    t2y = nz * t1x - nx * t1z
    t2z = nx * t1y
    # Contact-point velocity v_c + om x (p - c).
    vpx = vc[0] + om[1] * pz - om[2] * py
    vpy = vc[1] + om[2] * px - om[0] * pz
    vpz = vc[2] + om[0] * py - om[1] * px
    vsx = vpx * t1x + vpy * t1y + vpz * t1z
    vsy = vpx * t2x + vpy * t2y + vpz * t2z
    vfwd = vc[0] * t1x + vc[1] * t1y + vc[2] * t1z
    V = max(abs(vfwd), P[P_VMIN])
    camber = a[0] * nx + a[2] * nz  # sin(camber): axle tilt out of the ground plane
    flong = -P[P_CX] * N * vsx / V
    flat = -P[P_CY] * N * vsy / V - P[P_CG] * N * camber
    lim = P[P_MU] * N
    mag = math.sqrt(flong * flong + flat * flat)
    if lim > 0.0:
        sc = 1.0 / math.sqrt(1.0 + (mag / lim) ** 2)
    else:
        sc = 0.0
    alpha = 1.0 - math.exp(-V * dt / P[P_SIGMA])
    slip_state[0] += alpha * (flong * sc - slip_state[0])
    slip_state[1] += alpha * (flat * sc - slip_state[1])
    # The friction limit holds instantly (the lag is in building force, not in losing grip).
    F0 = slip_state[0]
    F1 = slip_state[1]
    fm = math.sqrt(F0 * F0 + F1 * F1)
    if fm > lim:
        r = lim / fm
        F0 *= r
        F1 *= r
        slip_state[0] = F0
        slip_state[1] = F1
    Fx = N * nx + F0 * t1x + F1 * t2x + rim * rx
    Fy = F0 * t1y + F1 * t2y + rim * ry
    Fz = N * nz + F0 * t1z + F1 * t2z + rim * rz
    # Torque about the hub: (p - c) x F of the casing's forces at the contact point (the rim's
    # acts through the hub), plus the rolling-resistance moment about the axle.
    spin = om[0] * a[0] + om[1] * a[1] + om[2] * a[2]
    mrr = -P[P_CRR] * N * R * math.tanh(spin / 0.5)
    cx = Fx - rim * rx
    cy = Fy - rim * ry
    cz = Fz - rim * rz
    tx = py * cz - pz * cy + mrr * a[0]
    ty = pz * cx - px * cz + mrr * a[1]
    tz = px * cy - py * cx + mrr * a[2]
    out[OUT_FX] = Fx
    out[OUT_FY] = Fy
    out[OUT_FZ] = Fz
    out[OUT_PX] = c[0] + px
    out[OUT_PY] = c[1] + py
    out[OUT_PZ] = c[2] + pz
    out[OUT_N] = N
    out[OUT_FLONG] = F0
    out[OUT_FLAT] = F1
    out[OUT_DEFL] = defl
    out[OUT_NX] = nx
    out[OUT_NZ] = nz
    out[OUT_DLOCAL] = dmax
    out[OUT_RIM] = rim
    out[OUT_MRR] = mrr
    out[OUT_DAMP] = N - P[P_K] * defl      # the casing's damping part of N (after N is clamped at 0)
    return tx, ty, tz
