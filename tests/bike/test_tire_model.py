"""The enveloping tyre: flat-ground stiffness, the overlap area against its closed form, edge
enveloping without jumps or inverted normals, and the friction limit."""

import bisect
import math

import numpy as np
import pytest

from forksim.bike import tire as tr

P = tr.TireParams()
M = tr.TireModel(P)
R = P.radius_m


def _force(z_grid, dx, c, v=(5.0, 0.0, 0.0), spin=None, axle=(0.0, 1.0, 0.0), slip=None, dt=1e-3):
    out = np.zeros(tr.N_OUT)
    slip = np.zeros(2) if slip is None else slip
    c = np.asarray(c, dtype=float)
    if spin is None:
        spin = v[0] / max(c[2], 1e-6)  # rolling without slip about the centre height
    om = np.array([0.0, spin, 0.0])
    t = tr.wheel_force(c, np.asarray(axle, float), np.asarray(v, float), om, z_grid, dx, M.u, M.du,
                       M.table_area, M.table_defl, M.packed, dt, slip, out)
    return out, np.array(t)


def test_overlap_area_matches_closed_form():
    # Continuous radial overlap of a circle pressed delta into flat ground:
    # A = R a - h^2 ln((a + R) / h), h = R - delta, a = sqrt(R^2 - h^2).
    for delta in (0.002, 0.005, 0.01, 0.02, 0.04):
        h = R - delta
        a = math.sqrt(R * R - h * h)
        exact = R * a - h * h * math.log((a + R) / h)
        got = np.interp(delta, M.table_defl, M.table_area)
        assert got == pytest.approx(exact, rel=0.03), delta


@pytest.mark.parametrize("delta", [0.001, 0.003, 0.01, 0.03])
def test_flat_ground_is_the_linear_tyre_spring(delta):
    z = np.zeros(2000)
    out, _ = _force(z, 0.01, (5.0, 0.0, R - delta), v=(0.0, 0.0, 0.0), spin=0.0)
    assert out[tr.OUT_DEFL] == pytest.approx(delta, abs=2e-6)
    assert out[tr.OUT_N] == pytest.approx(P.vertical_stiffness_n_m * delta, rel=1e-3)
    assert out[tr.OUT_NX] == pytest.approx(0.0, abs=1e-9)
    assert out[tr.OUT_NZ] == pytest.approx(1.0, abs=1e-12)
    assert out[tr.OUT_FY] == 0.0


def test_no_contact_no_force():
    out, t = _force(np.zeros(100), 0.01, (0.5, 0.0, R + 0.001))
    assert np.all(out == 0.0) and np.all(t == 0.0)


def test_square_edge_is_enveloped_smoothly_and_normals_never_invert():
    # A 10 cm step at x = 2 m; push the centre into it at the static height until the tyre carries
    # 5x its static load, as a wheel does in the first instants of an edge strike.
    dx = 0.005
    x = np.arange(0, 4, dx)
    z = np.where(x >= 2.0, 0.10, 0.0)
    defl0 = 0.003
    prev = None
    nz_min = 1.0
    jumps = []
    for xc in np.arange(1.5, 2.0, 0.0005):
        out, _ = _force(z, dx, (xc, 0.0, R - defl0), v=(0.0, 0.0, 0.0), spin=0.0)
        assert out[tr.OUT_NZ] >= 0.0                 # never pointing into the ground
        assert out[tr.OUT_FY] == 0.0                 # no sideways normal on a laterally uniform course
        nz_min = min(nz_min, out[tr.OUT_NZ])
        if prev is not None:
            jumps.append(abs(out[tr.OUT_N] - prev))
        prev = out[tr.OUT_N]
        if prev > 1500.0:
            break
    assert prev > 1500.0
    # The edge loads the tyre gradually (a rigid disc would jump from 360 N to an impact): no step
    # in force over 0.5 mm of approach larger than 3 % of the final load.
    assert max(jumps) < 0.03 * 1500.0
    # ...and tilts the force back toward the rider (the edge pushes back as well as up).
    assert nz_min < 0.9


def _edge_sweep(height, xs, defl0=0.004, dx=0.005):
    """An upright hub held at defl0 above the ground before a square edge of `height` (its face
    one grid step wide, the terrain's), moved across it: (equivalent deflection, normal force) at
    each position, and the exact overlap area over the sampled arc, by fine quadrature of the
    real piecewise-linear terrain."""
    x = np.arange(0.0, 4.0, dx)
    z = np.where(x >= 2.0 - 1e-9, height, 0.0)
    h = R - defl0
    got = np.array([_force(z, dx, (xc, 0.0, h), v=(0.0, 0.0, 0.0), spin=0.0)[0][[tr.OUT_DEFL, tr.OUT_N]]
                    for xc in xs])
    uf = np.linspace(M.u[0], M.u[-1], 40001)
    exact = np.array([np.trapezoid(np.maximum(R - np.hypot(uf, h - np.interp(xc + uf, x, z)), 0.0), uf)
                      for xc in xs])
    return got[:, 0], got[:, 1], exact


@pytest.mark.parametrize("height", [0.05, 0.10])
def test_overlap_area_on_a_square_edge_is_the_exact_integral(height):
    # The hub rolls into the edge until the tyre carries ~6x its flat load: the overlap area the
    # kernel forms (read back through the flat-ground table) is the exact one within 0.5 %. From
    # the fixed samples alone it read 4.8 % low to 2.9 % high, depending on where they fell.
    xs = np.arange(1.60, 2.0, 0.001)
    defl, _, exact = _edge_sweep(height, xs)
    area = np.interp(defl, M.table_defl, M.table_area)
    np.testing.assert_allclose(area, exact, rtol=0.005)


@pytest.mark.parametrize("height", [0.05, 0.10])
def test_a_square_edge_loads_the_tyre_without_stairs(height):
    # 0.05 mm steps into the edge at a fixed hub height: the normal force rises monotonically and
    # follows its own 8 mm running mean within 0.2 % of the 3 kN it reaches. With each sample
    # crossing the one-grid-step face in turn, the fixed samples alone rose in stairs: 48 N (5 cm)
    # and 57 N (10 cm) peak to peak about that mean.
    xs = np.arange(1.60, 2.0, 0.00005)
    _, normal, _ = _edge_sweep(height, xs[::20])        # where the force reaches 3 kN
    xs = xs[(xs >= xs[::20][np.argmax(normal > 500.0)]) & (xs <= xs[::20][np.argmax(normal > 3000.0)])]
    normal = np.array([_force(np.where(np.arange(0.0, 4.0, 0.005) >= 2.0 - 1e-9, height, 0.0), 0.005,
                              (xc, 0.0, R - 0.004), v=(0.0, 0.0, 0.0), spin=0.0)[0][tr.OUT_N] for xc in xs])
    assert np.all(np.diff(normal) >= 0.0)
    k = 160
    ripple = (normal - np.convolve(normal, np.ones(k) / k, mode="same"))[k:-k]
    assert np.ptp(ripple) < 0.002 * 3000.0


@pytest.mark.parametrize("height", [0.05, 0.10])
def test_a_square_edge_corner_alone_loads_the_tyre_from_zero(height):
    # The hub 10-20 mm above the ground moving into the edge: the corner alone touches first,
    # between two samples. The force starts from zero and grows by at most 1 N per 0.02 mm up to
    # 200 N. From the fixed samples alone the corner could sink ~3.5 mm into the tyre unseen, until
    # one sample on the top took it: 9-11 N steps.
    dx = 0.005
    z = np.where(np.arange(0.0, 4.0, dx) >= 2.0 - 1e-9, height, 0.0)
    for h in np.linspace(R + 0.01, R + 0.02, 5):
        prev = 0.0
        for xc in np.arange(1.5, 2.0, 0.00002):
            normal = _force(z, dx, (xc, 0.0, h), v=(0.0, 0.0, 0.0), spin=0.0)[0][tr.OUT_N]
            assert normal - prev < 1.0
            prev = normal
            if normal > 200.0:
                break
        assert prev > 200.0


def test_straight_and_smooth_ground_do_not_cog():
    # The vertices between samples add nothing where the terrain is straight: on a 6 % grade the
    # force is the same wherever the hub is (the terrain's grid points fall anywhere between the
    # fixed samples). On a smooth 0.5 m, 1 cm sine (grid points on a curve, each within 0.005 mm
    # of the straight line between samples: left to them) the hub, following it at a 4 mm
    # nominal deflection, sees no kink: the force's second difference over 0.1 mm stays under
    # 0.01 N (measured 0.005; 0.05 N with the old unclipped trapezoid, whose force kinked each time
    # a sample entered or left the circle).
    dx = 0.005
    x = np.arange(0.0, 6.0, dx)
    xs = np.arange(2.0, 2.5, 0.0001)
    for shape in (lambda s: 0.06 * s, lambda s: 0.01 * np.sin(2.0 * np.pi * s / 0.5)):
        z = shape(x)
        normal = np.array([_force(z, dx, (xc, 0.0, shape(xc) + R - 0.004), v=(0.0, 0.0, 0.0), spin=0.0)[0][tr.OUT_N]
                           for xc in xs])
        assert normal.min() > 400.0
        if shape(1.0) == 0.06:
            np.testing.assert_allclose(normal, normal[0], rtol=1e-9)
        else:
            assert np.abs(np.diff(normal, 2)).max() < 0.01


def test_tangential_force_never_exceeds_friction():
    z = np.zeros(2000)
    slip = np.zeros(2)
    for _ in range(300):  # a locked wheel sliding at 5 m/s: saturate the lagged force
        out, _ = _force(z, 0.01, (5.0, 0.0, R - 0.005), v=(5.0, 1.0, 0.0), spin=0.0, slip=slip)
        ft = math.hypot(out[tr.OUT_FLONG], out[tr.OUT_FLAT])
        assert ft <= P.friction_mu * out[tr.OUT_N] * (1 + 1e-12)
    assert ft > 0.9 * P.friction_mu * out[tr.OUT_N]
    assert out[tr.OUT_FLONG] < 0 and out[tr.OUT_FLAT] < 0  # opposes the sliding


def test_pure_rolling_has_no_slip_force():
    z = np.zeros(2000)
    slip = np.zeros(2)
    h = R - 0.004
    for _ in range(200):
        out, _ = _force(z, 0.01, (5.0, 0.0, h), v=(5.0, 0.0, 0.0), spin=5.0 / h, slip=slip)
    assert abs(out[tr.OUT_FLONG]) < 1e-9 and abs(out[tr.OUT_FLAT]) < 1e-9


def test_bad_parameters_are_refused():
    with pytest.raises(Exception, match="radius_m"):
        tr.TireParams(radius_m=-1.0)


@pytest.mark.parametrize("lean_deg", [0.0, 20.0])
def test_rim_strike_reads_a_square_edge_corner_exactly_wherever_the_samples_fall(lean_deg):
    # The hub held at a fixed distance d from a 10 cm edge's corner while it moves 20 mm (five
    # sample spacings there): the local deflection is R - d exactly and the rim force constant and
    # aimed from the corner at the hub. From the fixed samples alone it read 47.6-50.0 mm (the
    # samples straddle the corner) and the rim force sawed 2.6-5.0 kN every 0.6 ms at 6 m/s.
    # Leaned, the corner is the ridge line z = h at x = corner, where it crosses the wheel plane.
    dx, h, x_corner, d = 0.005, 0.10, 1.5, 0.32
    x = np.arange(0.0, 3.0, dx)
    z = np.where(x >= x_corner - 1e-9, h, 0.0)
    lean = math.radians(lean_deg)
    axle = np.array([0.0, math.cos(lean), math.sin(lean)])
    up = np.array([0.0, -math.sin(lean), math.cos(lean)])      # in the wheel plane, normal to x
    corner = np.array([x_corner, 0.0, h])
    got = []
    for cx in np.arange(1.32, 1.34, 0.0002):
        # the hub in the plane through the corner normal to the axle, d from the corner
        c = corner + (cx - x_corner) * np.array([1.0, 0.0, 0.0]) + math.sqrt(d * d - (x_corner - cx) ** 2) * up
        out, _ = _force(z, dx, c, axle=axle)
        got.append((out[tr.OUT_DLOCAL], out[tr.OUT_RIM]))
    got = np.array(got)
    np.testing.assert_allclose(got[:, 0], R - d, atol=1e-9)
    np.testing.assert_allclose(got[:, 1], P.rim_stiffness_n_m * (R - d - P.rim_deflection_m), rtol=1e-6)


def _overlap_reference(z, dx, c, a):
    """The enveloping sums of wheel_force written plainly in numpy, with no early-outs: the
    clipped trapezoid over every sample, and for every vertex under the arc between two samples
    its pieces (to its neighbouring nodes: the samples, or the vertices before and after it where
    nearer) on the real terrain less the same pieces on the straight line between the two
    samples' points. (equivalent deflection, normal x, normal z, local deflection, contact point)."""
    c, a = np.asarray(c, float), np.asarray(a, float)
    d = np.array([a[2] * a[0], a[2] * a[1], -1.0 + a[2] * a[2]])
    d /= np.linalg.norm(d)
    f = np.cross(d, a)
    xs = np.arange(z.size) * dx

    def height(x):
        return np.interp(x, xs, z)

    u = M.u
    w = (height(c[0] + u * f[0]) - (c[2] + u * f[2])) / d[2]
    w = (height(c[0] + u * f[0] + w * d[0]) - (c[2] + u * f[2])) / d[2]
    w = np.maximum(w, 0.0)
    sums = [0.0] * 6          # area, normal x, normal z, moment of the contact point x, y, z

    def piece(sign, ua, va, ub, vb):
        """sign x the clipped trapezoid piece between the points va (at ua) and vb (at ub > ua)."""
        ra, rb = math.dist(va, (0.0, 0.0, 0.0)), math.dist(vb, (0.0, 0.0, 0.0))
        da, db = R - ra, R - rb
        half = sign * 0.5 * (ub - ua)
        if da > 0.0 and db > 0.0:
            nodes = ((half * da, va, ra), (half * db, vb, rb))
        elif da > 0.0:
            nodes = ((half * da * da / (da - db), va, ra),)
        elif db > 0.0:
            nodes = ((half * db * db / (db - da), vb, rb),)
        else:
            nodes = ()
        for wt, v, r in nodes:
            for q, add in enumerate((wt, -wt * v[0] / r, -wt * v[2] / r, wt * v[0], wt * v[1], wt * v[2])):
                sums[q] += add

    fl, dl3 = f.tolist(), d.tolist()

    def at(uu, ww):
        return (uu * fl[0] + ww * dl3[0], uu * fl[1] + ww * dl3[1], uu * fl[2] + ww * dl3[2])

    ul, wl = u.tolist(), w.tolist()
    for j in range(u.size - 1):
        piece(1.0, ul[j], at(ul[j], wl[j]), ul[j + 1], at(ul[j + 1], wl[j + 1]))
    dl = R - np.hypot(u, w)
    dmax = max(dl.max(), 0.0)
    i = np.arange(max(0, int((c[0] - R) / dx)), min(z.size - 1, int((c[0] + R) / dx) + 1) + 1)
    vx, vz = i * dx - c[0], z[i] - c[2]
    vy = -(a[0] * vx + a[2] * vz) / a[1]
    vv = np.stack([vx, vy, vz], axis=1)
    uv, wv = vv @ f, vv @ d
    under = (wv > 0.0) & (np.abs(uv) <= u[-1])
    if under.any():
        dmax = max(dmax, (R - np.linalg.norm(vv[under], axis=1)).max())
    vv, uv, wv = [tuple(v) for v in vv.tolist()], uv.tolist(), wv.tolist()

    def kinked(m, j):
        """Vertex m's point (between samples j and j+1) as the kink rule takes it, and its point on
        the straight line between the samples' points."""
        w_straight = wl[j] + (uv[m] - ul[j]) * (wl[j + 1] - wl[j]) / (ul[j + 1] - ul[j])
        e = wv[m] - w_straight
        part = min(max((abs(e) - tr.KINK_MIN_M) / (tr.KINK_FULL_M - tr.KINK_MIN_M), 0.0), 1.0)
        return at(uv[m], w_straight + part * e), at(uv[m], w_straight)

    for k in [k for k in range(len(uv)) if wv[k] > 0.0 and abs(uv[k]) < ul[-1]]:
        j = bisect.bisect_right(ul, uv[k]) - 1
        left, right = (ul[j], None), (ul[j + 1], None)
        for m in (k - 1, k + 1):
            if 0 <= m < i.size and wv[m] > 0.0:
                if left[0] < uv[m] < uv[k]:
                    left = (uv[m], m)
                elif uv[k] < uv[m] < right[0]:
                    right = (uv[m], m)
        real, straight = kinked(k, j)
        if left[1] is None:
            piece(1.0, ul[j], at(ul[j], wl[j]), uv[k], real)
            piece(-1.0, ul[j], at(ul[j], wl[j]), uv[k], straight)
        else:
            m = left[1]
            piece(1.0, uv[m], kinked(m, j)[0], uv[k], real)
            piece(-1.0, uv[m], kinked(m, j)[1], uv[k], straight)
        if right[1] is None:
            piece(1.0, uv[k], real, ul[j + 1], at(ul[j + 1], wl[j + 1]))
            piece(-1.0, uv[k], straight, ul[j + 1], at(ul[j + 1], wl[j + 1]))
    nn = math.hypot(sums[1], sums[2])
    if sums[0] <= 0.0 or nn <= 0.0:
        return None                                         # no overlap: no force
    defl = np.interp(sums[0], M.table_area, M.table_defl)
    return defl, sums[1] / nn, sums[2] / nn, dmax, c + np.array(sums[3:]) / sums[0]


def test_the_early_outs_change_nothing_over_rough_ground_edges_and_rocks():
    # wheel_force skips the samples above the terrain, the vertices too far to deepen the local
    # deflection and those whose pieces cannot reach into the circle (tire.py's docstring, 6): over
    # class-E-like roughness, a 10 cm square edge, rocks and a climb, leaned and yawed, the
    # enveloping sums agree with the plain reference to rounding, and both see no contact alike.
    rng = np.random.default_rng(7)
    dx = 0.005
    x = np.arange(0.0, 6.0, dx)
    z = 0.06 * x + np.cumsum(rng.normal(0.0, 0.0015, x.size))
    z += np.where((x > 2.0) & (x < 3.0), 0.10, 0.0)
    for x0, hgt in ((3.6, 0.05), (4.2, 0.08), (4.5, 0.03)):
        z += hgt * np.exp(-(((x - x0) / 0.08) ** 6))
    checked = 0
    for _ in range(400):
        cx = rng.uniform(0.6, 5.4)
        ground = np.interp(cx, x, z)
        lean, yaw = rng.uniform(-0.5, 0.5), rng.uniform(-0.35, 0.35)
        a = np.array([-math.sin(yaw) * math.cos(lean), math.cos(yaw) * math.cos(lean), math.sin(lean)])
        c = np.array([cx, 0.0, ground + R * math.cos(lean) - rng.uniform(-0.01, 0.06)])
        out, _ = _force(z, dx, c, axle=a)
        ref = _overlap_reference(z, dx, c, a)
        if ref is None:
            assert out[tr.OUT_DEFL] == 0.0 and out[tr.OUT_N] == 0.0
            continue
        defl, nx, nz, dmax, p = ref
        assert out[tr.OUT_DEFL] == pytest.approx(defl, rel=1e-9, abs=1e-12)
        assert (out[tr.OUT_NX], out[tr.OUT_NZ]) == pytest.approx((nx, nz), abs=1e-9)
        assert out[tr.OUT_DLOCAL] == pytest.approx(dmax, abs=1e-12)
        np.testing.assert_allclose(out[[tr.OUT_PX, tr.OUT_PY, tr.OUT_PZ]], p, atol=1e-9)
        checked += 1
    assert checked > 300
