"""The enveloping tyre: flat-ground stiffness, the overlap area against its closed form, edge
enveloping without jumps or inverted normals, and the friction limit."""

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
    sums = np.zeros(6)        # area, normal x, normal z, moment of the contact point x, y, z

    def piece(sign, ua, va, ub, vb):
        """sign x the clipped trapezoid piece between the points va (at ua) and vb (at ub > ua)."""
        da, db = R - np.linalg.norm(va), R - np.linalg.norm(vb)
        wts = [float(tr.clipped_trapezoid(np.array([ua, ub]), np.array([da, 0.0 if db > 0 else db]))),
               float(tr.clipped_trapezoid(np.array([ua, ub]), np.array([0.0 if da > 0 else da, db])))]
        for wt, v, dl in zip(wts, (va, vb), (da, db)):
            if dl > 0.0:
                wt *= sign
                sums[:] += [wt, -wt * v[0] / np.linalg.norm(v), -wt * v[2] / np.linalg.norm(v), *(wt * v)]

    def at(uu, ww):
        return uu * f + ww * d

    for j in range(u.size - 1):
        piece(1.0, u[j], at(u[j], w[j]), u[j + 1], at(u[j + 1], w[j + 1]))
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
    for k in np.flatnonzero((wv > 0.0) & (np.abs(uv) < u[-1])):
        j = np.searchsorted(u, uv[k], side="right") - 1
        slope = (w[j + 1] - w[j]) / (u[j + 1] - u[j])
        left, right = (u[j], None), (u[j + 1], None)
        for m in (k - 1, k + 1):
            if 0 <= m < i.size and wv[m] > 0.0:
                if left[0] < uv[m] < uv[k]:
                    left = (uv[m], m)
                elif uv[k] < uv[m] < right[0]:
                    right = (uv[m], m)
        straight = at(uv[k], w[j] + (uv[k] - u[j]) * slope)
        if left[1] is None:
            piece(1.0, u[j], at(u[j], w[j]), uv[k], vv[k])
            piece(-1.0, u[j], at(u[j], w[j]), uv[k], straight)
        else:
            m = left[1]
            piece(1.0, uv[m], vv[m], uv[k], vv[k])
            piece(-1.0, uv[m], at(uv[m], w[j] + (uv[m] - u[j]) * slope), uv[k], straight)
        if right[1] is None:
            piece(1.0, uv[k], vv[k], u[j + 1], at(u[j + 1], w[j + 1]))
            piece(-1.0, uv[k], straight, u[j + 1], at(u[j + 1], w[j + 1]))
    nn = math.hypot(sums[1], sums[2])
    defl = np.interp(sums[0], M.table_area, M.table_defl)
    return defl, sums[1] / nn, sums[2] / nn, dmax, c + sums[3:] / sums[0]


def test_the_early_outs_change_nothing_over_rough_ground_edges_and_rocks():
    # wheel_force skips the samples above the terrain and the vertices too far to deepen the local
    # deflection (tire.py's docstring, 6): over class-E-like roughness, a 10 cm square edge, rocks
    # and a climb, leaned and yawed, the enveloping sums agree with the plain reference to rounding.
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
        if out[tr.OUT_N] == 0.0 and out[tr.OUT_DEFL] == 0.0:
            continue
        defl, nx, nz, dmax, p = _overlap_reference(z, dx, c, a)
        assert out[tr.OUT_DEFL] == pytest.approx(defl, rel=1e-9, abs=1e-12)
        assert (out[tr.OUT_NX], out[tr.OUT_NZ]) == pytest.approx((nx, nz), abs=1e-9)
        assert out[tr.OUT_DLOCAL] == pytest.approx(dmax, abs=1e-12)
        np.testing.assert_allclose(out[[tr.OUT_PX, tr.OUT_PY, tr.OUT_PZ]], p, atol=1e-9)
        checked += 1
    assert checked > 300
