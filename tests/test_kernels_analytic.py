"""Kernels against closed forms, quadrature and each other (docs/method.md §11.1).

Every sign is pinned here: the doublet velocity is the gradient of the doublet potential, the
source velocity the gradient of the source potential, and the doublet panel is the vortex ring
of its edges, turning clockwise seen from +n.
"""

import numpy as np
import pytest
from scipy import integrate

from panel_samples import random_panels, random_points
from tbem.geometry.primitives import sphere
from tbem.geometry.wing import rectangular_wing
from tbem.kernels import PanelSet, VortexCore
from tbem.kernels.influence import BLEND
from tbem.kernels.panels import FAR_FIELD_FACTOR_POTENTIAL, FAR_FIELD_FACTOR_VELOCITY

FLAT_QUAD = np.array([[[0.0, 0.0, 0.0], [1.2, -0.1, 0.0], [1.0, 0.9, 0.0], [0.1, 0.7, 0.0]]])


def _quadrature(points, corners, integrand, epsrel=1e-11):
    """Adaptive quadrature over the bilinear map of a flat quad."""
    p1, p2, p3, p4 = corners

    def q(u, v):
        return (1 - u) * (1 - v) * p1 + u * (1 - v) * p2 + u * v * p3 + (1 - u) * v * p4

    def jac(u, v):
        du = (1 - v) * (p2 - p1) + v * (p3 - p4)
        dv = (1 - u) * (p4 - p1) + u * (p3 - p2)
        return np.linalg.norm(np.cross(du, dv))

    out = []
    for p in points:
        val, _ = integrate.dblquad(lambda v, u: integrand(p, q(u, v)) * jac(u, v), 0, 1, 0, 1,
                                   epsabs=1e-13, epsrel=epsrel)
        out.append(val)
    return np.array(out)


QUAD_POINTS = np.array([[0.5, 0.4, 0.3], [0.5, 0.4, -0.2], [2.0, 1.0, 0.5], [-0.7, 0.3, -1.1], [0.4, 0.3, 1e-1]])


def test_doublet_potential_is_solid_angle_by_quadrature(kernels):
    panel = PanelSet.from_corners(FLAT_QUAD)
    n = panel.normal[0]
    exact = _quadrature(QUAD_POINTS, FLAT_QUAD[0], lambda p, q: n @ (p - q) / np.linalg.norm(p - q) ** 3)
    for k in kernels.values():
        got = k.doublet_potential_matrix(QUAD_POINTS, panel)[:, 0] * 4 * np.pi
        np.testing.assert_allclose(got, exact, rtol=1e-9, atol=1e-11)
    assert exact[0] > 0 > exact[1]  # Omega > 0 on the +n side


def test_source_potential_by_quadrature(kernels):
    panel = PanelSet.from_corners(FLAT_QUAD)
    exact = -_quadrature(QUAD_POINTS, FLAT_QUAD[0], lambda p, q: 1.0 / np.linalg.norm(p - q)) / (4 * np.pi)
    for k in kernels.values():
        got = k.source_potential_matrix(QUAD_POINTS, panel)[:, 0]
        np.testing.assert_allclose(got, exact, rtol=1e-9, atol=1e-12)
    # In the panel's own plane (the self-influence B_ii) the formula stays finite and exact.
    centre = panel.centroid
    exact_self = -_quadrature(centre, FLAT_QUAD[0], lambda p, q: 1.0 / max(np.linalg.norm(p - q), 1e-300),
                             epsrel=1e-8)
    got_self = kernels["taichi"].source_potential_matrix(centre, panel)[0, 0]
    np.testing.assert_allclose(got_self, exact_self / (4 * np.pi), rtol=1e-6)


@pytest.mark.parametrize("warp", [0.0, 0.05])
def test_velocities_are_gradients_of_potentials(kernels, warp):
    """u = grad(phi) by central differences (h = 1e-5: truncation ~1e-10, round-off ~1e-11)."""
    panels = PanelSet.from_corners(random_panels(30, seed=3, warp=warp))
    pts = random_points(40, seed=4)
    strengths = np.random.default_rng(5).normal(size=panels.num_panels)
    k = kernels["taichi"]
    h = 1e-5
    for phi_name, u_name in [("doublet_potential", "doublet_velocity"), ("source_potential", "source_velocity")]:
        if u_name == "source_velocity" and warp:
            continue  # the source lives on the flat projected panel: warp does not enter its pair
        u = getattr(k, u_name)(pts, panels, strengths)
        grad = np.empty_like(u)
        for axis in range(3):
            e = np.zeros(3)
            e[axis] = h
            grad[:, axis] = (getattr(k, phi_name)(pts + e, panels, strengths)
                             - getattr(k, phi_name)(pts - e, panels, strengths)) / (2 * h)
        np.testing.assert_allclose(u, grad, rtol=0, atol=1e-7 * np.max(np.abs(u)))


def test_doublet_panel_equals_its_vortex_ring(kernels):
    panels = PanelSet.from_corners(random_panels(20, seed=6))
    pts = random_points(30, seed=7)
    mu = np.random.default_rng(8).normal(size=20)
    k = kernels["taichi"]
    ring = k.doublet_velocity(pts, panels, mu)
    c = panels.corners
    starts = np.concatenate([c[:, e] for e in range(4)])
    ends = np.concatenate([c[:, (e + 1) % 4] for e in range(4)])
    # Circulation mu clockwise seen from +n = -mu along the counter-clockwise edges.
    segments = k.segment_velocity(pts, starts, ends, -np.tile(mu, 4))
    np.testing.assert_allclose(ring, segments, rtol=1e-12, atol=1e-14)


def test_square_ring_centre_and_axis(kernels):
    """|u| at the centre of a square ring of side a is 2 sqrt(2) Gamma / (pi a); on the axis
    u_z = 2 Gamma b² / (pi (z² + b²) sqrt(z² + 2 b²)), b = a/2. Clockwise seen from +n: u = -u_z n."""
    a, mu = 0.8, 1.7
    b = a / 2
    square = np.array([[[-b, -b, 0.0], [b, -b, 0.0], [b, b, 0.0], [-b, b, 0.0]]])
    panel = PanelSet.from_corners(square)
    z = np.array([0.0, 0.1, 0.5, 2.0, 7.0])
    pts = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    axis = 2 * mu * b**2 / (np.pi * (z**2 + b**2) * np.sqrt(z**2 + 2 * b**2))
    assert axis[0] == pytest.approx(2 * np.sqrt(2) * mu / (np.pi * a), rel=1e-14)
    for k in kernels.values():
        u = k.doublet_velocity(pts, panel, [mu])
        np.testing.assert_allclose(u[:, 2], -axis, rtol=1e-12)
        np.testing.assert_allclose(u[:, :2], 0.0, atol=1e-14)


@pytest.mark.parametrize("body", ["sphere", "wing"])
def test_closed_surface_solid_angles(kernels, body):
    """Sum of Omega/4pi over a closed outward surface: -1 inside, 0 outside, to round-off.

    True-corner triangles close the surface exactly (Gauss), so this holds for warped panels."""
    if body == "sphere":
        surface = sphere(1.0, 24, 14)
        inside = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [0.0, 0.0, 0.97]])
        outside = np.array([[1.5, 0.0, 0.0], [0.0, 0.0, 1.03], [3.0, -4.0, 2.0]])
    else:
        surface = rectangular_wing(4.0, 1.0, num_chordwise=12, num_spanwise=10).surface
        inside = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 1.9], [-0.2, 0.01, -1.5]])
        outside = np.array([[0.0, 0.2, 0.0], [0.0, 0.0, 2.05], [1.0, 0.0, 0.0]])
    for k in kernels.values():
        rows_in = k.doublet_potential_matrix(inside, surface.panels).sum(axis=1)
        rows_out = k.doublet_potential_matrix(outside, surface.panels).sum(axis=1)
        np.testing.assert_allclose(rows_in, -1.0, atol=1e-12)
        np.testing.assert_allclose(rows_out, 0.0, atol=1e-12)


def test_collocation_row_sums_on_wing(kernels):
    """At the centroids, with C_ii = -1/2, row sums are -1 up to the panel warp (docs/method.md §3.2: <= 4e-3)."""
    from tbem.morino import BodySystem

    surface = rectangular_wing(4.0, 1.0, num_chordwise=12, num_spanwise=10).surface
    system = BodySystem(surface.panels, kernels["taichi"])
    flat = surface.panels.non_planarity() < 1e-3
    rows = system.C.sum(axis=1)
    assert np.max(np.abs(rows + 1.0)) < 4e-3
    assert np.max(np.abs(rows[flat] + 1.0)) < 1e-3
    gauss = BodySystem(surface.panels, kernels["taichi"], self_influence="gauss")
    np.testing.assert_allclose(gauss.C.sum(axis=1), -1.0, atol=1e-12)


def _far_field_errors(kernels, factor):
    """Max per-panel error of the point forms at ``factor`` diameters, over random flat panels and
    directions, relative to the point-form magnitude A / (4 pi r^k).

    The kernels blend the two forms between R and (1 + BLEND) R; the pure point form is asked for
    here (switch at factor / (1 + BLEND)), so the figure bounds the error from R on."""
    k = kernels["taichi"]
    switch = factor / (1.0 + BLEND)
    corners = random_panels(60, seed=21, warp=0.0)
    rng = np.random.default_rng(22)
    worst = {"doublet_phi": 0.0, "source_phi": 0.0, "doublet_u": 0.0, "source_u": 0.0}
    for j in range(corners.shape[0]):
        one = PanelSet.from_corners(corners[j:j + 1])
        d = rng.normal(size=(40, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        r = factor * one.diameter[0] * (1 + 1e-9)  # just beyond the end of the blend
        pts = one.area_centroid[0] + r * d
        area = one.area[0]
        pairs = [
            ("doublet_phi", lambda f: k.doublet_potential_matrix(pts, one, far_field_factor=f)[:, 0], 2),
            ("source_phi", lambda f: k.source_potential_matrix(pts, one, far_field_factor=f)[:, 0], 1),
            ("doublet_u", lambda f: k.doublet_velocity(pts, one, [1.0], far_field_factor=f), 3),
            ("source_u", lambda f: k.source_velocity(pts, one, [1.0], far_field_factor=f), 2),
        ]
        for name, fn, power in pairs:
            diff = np.atleast_2d((fn(switch) - fn(None)).T).T
            err = np.max(np.linalg.norm(diff.reshape(pts.shape[0], -1), axis=1)) / (area / (4 * np.pi * r**power))
            worst[name] = max(worst[name], err)
    return worst


def test_far_field_forms_at_switch_distance(kernels):
    pot = _far_field_errors(kernels, FAR_FIELD_FACTOR_POTENTIAL)
    vel = _far_field_errors(kernels, FAR_FIELD_FACTOR_VELOCITY)
    assert pot["doublet_phi"] < 1e-3 and pot["source_phi"] < 1e-3, pot
    assert vel["doublet_u"] < 1e-3 and vel["source_u"] < 1e-3, vel
    # Expanded about the area centroid, the error falls like 1/R² (docs/method.md §3.5): twice the distance, a
    # quarter of the error (3.2 allows for the direction sampling).
    farther = _far_field_errors(kernels, 2 * FAR_FIELD_FACTOR_POTENTIAL)
    assert pot["doublet_phi"] / farther["doublet_phi"] > 3.2
    assert pot["source_phi"] / farther["source_phi"] > 3.2


def test_vortex_cores(kernels):
    """Infinite-line limit of a long segment: v(r) = Gamma r / (2 pi (r^2n + r_c^2n)^(1/n))."""
    k = kernels["taichi"]
    rc = 0.1
    half = 1e5  # finite-length error (r/half)² / 2 <= 1.3e-9
    start, end = np.array([[0.0, 0.0, -half]]), np.array([[0.0, 0.0, half]])
    r = np.array([0.01, 0.05, 0.1, 0.3, 1.0, 5.0])
    pts = np.column_stack([r, np.zeros_like(r), np.zeros_like(r)])
    for n in [1.0, 2.0, 3.0]:
        u = k.segment_velocity(pts, start, end, [1.0], core=VortexCore(rc, exponent=n))
        np.testing.assert_allclose(u[:, 1], r / (2 * np.pi * (r ** (2 * n) + rc ** (2 * n)) ** (1 / n)), rtol=1e-7)
        np.testing.assert_allclose(u[:, [0, 2]], 0.0, atol=1e-12)
    rankine = k.segment_velocity(pts, start, end, [1.0], core=VortexCore(rc, "rankine"))
    np.testing.assert_allclose(rankine[:, 1], np.where(r < rc, r / rc**2, 1 / r) / (2 * np.pi), rtol=1e-7)
    # Vatistas n -> infinity tends to Rankine (away from r = r_c, where the limit is not uniform).
    high = k.segment_velocity(pts, start, end, [1.0], core=VortexCore(rc, exponent=60.0))
    away = np.abs(r - rc) > 0.02
    np.testing.assert_allclose(high[away, 1], rankine[away, 1], rtol=2e-2)
    # Far outside the core every model is the singular law.
    singular = k.segment_velocity(pts, start, end, [1.0])
    np.testing.assert_allclose(u[-1], singular[-1], rtol=1e-5)
    # On the segment line the regularised velocity is zero, not NaN.
    on_line = k.segment_velocity(np.array([[0.0, 0.0, 0.3]]), start, end, [1.0], core=VortexCore(rc))
    assert np.all(on_line == 0.0)


def _ring(centre, normal, radius, m=12):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    e1 = np.cross(n, [0.3, 0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    t = np.linspace(0.0, 2.0 * np.pi, m + 1)
    pts = np.asarray(centre, float) + radius * (np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2))
    return pts[:-1], pts[1:]


def _force_on(a, b, kernels, core, order=16):
    """sum over a's segments of int u_b x dl (Gauss-Legendre): the force on ring a per rho Gamma_a Gamma_b."""
    x, w = np.polynomial.legendre.leggauss(order)
    s, w = 0.5 * (x + 1.0), 0.5 * w
    force = np.zeros(3)
    for a0, a1 in zip(*a):
        u = kernels.segment_velocity(a0 + np.outer(s, a1 - a0), b[0], b[1], np.ones(len(b[0])), core=core)
        force += (w[:, None] * np.cross(u, a1 - a0)).sum(axis=0)
    return force


def test_rosenhead_moore_core_keeps_newtons_third_law_between_vortex_rings(kernels):
    """Two closed rings closer than a few core radii: with the Rosenhead-Moore segment law (the
    exact integral of the radial kernel (|x - y|² + r_c²)^(-3/2)) the mutual forces cancel, so a
    vortex system conserves its impulse; the perpendicular-distance cores (Vatistas, Rankine) break
    the symmetry by several per cent here (measured 3.7%), which is the impulse the free wake's
    older rows gain (docs/method.md §10.4)."""
    a = _ring([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5)
    b = _ring([0.1, 0.05, 0.06], [0.2, 0.1, 1.0], 0.45)
    k = kernels["taichi"]
    rm = VortexCore(0.05, "rosenhead")
    f_ab, f_ba = _force_on(a, b, k, rm), _force_on(b, a, k, rm)
    assert np.linalg.norm(f_ab + f_ba) < 1e-8 * np.linalg.norm(f_ab)  # quadrature error (measured 1e-9)
    va = VortexCore(0.05, "vatistas", 2.0)
    f_ab, f_ba = _force_on(a, b, k, va), _force_on(b, a, k, va)
    assert np.linalg.norm(f_ab + f_ba) > 1e-2 * np.linalg.norm(f_ab)


def test_rosenhead_moore_core_is_the_singular_law_far_from_the_segment(kernels):
    k = kernels["taichi"]
    pts = np.array([[0.3, 2.0, 0.1], [-1.0, 0.5, 3.0]])
    far = k.segment_velocity(pts, [[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [1.0], core=VortexCore(1e-4, "rosenhead"))
    bare = k.segment_velocity(pts, [[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [1.0], core=VortexCore(0.0, "none"))
    np.testing.assert_allclose(far, bare, rtol=1e-7)


# Receivers for the cored source panel: two beside an edge (closer than the core), one on the
# extension of the edge x = 0, one over the panel and two farther off.
CORED_SOURCE_POINTS = np.array([[0.55, -0.06, 0.01], [-0.02, 0.35, 0.0], [0.05, -0.4, 0.0], [0.5, 0.4, 0.03],
                                [2.0, 1.0, 0.5], [-0.7, 0.3, -1.1]])


def test_cored_source_velocity_is_the_plummer_kernel_in_the_plane(kernels):
    """With r_c > 0 the in-plane velocity of a source panel is the integral of the Plummer kernel
    (x - y)/(|x - y|² + r_c²)^(3/2) over the panel, by quadrature, and the normal part stays the
    exact solid angle term; r_c = 0.05 on a panel of unit size (docs/method.md §5.4)."""
    panel = PanelSet.from_corners(FLAT_QUAD)
    n = panel.normal[0]
    rc = 0.05
    core = VortexCore(rc)
    exact_plane = np.stack([
        _quadrature(CORED_SOURCE_POINTS, FLAT_QUAD[0], lambda p, q, a=a: (p - q)[a] / (np.sum((p - q) ** 2) + rc**2) ** 1.5,
                    epsrel=1e-10) for a in (0, 1)], axis=1) / (4 * np.pi)
    for k in kernels.values():
        got = k.source_velocity(CORED_SOURCE_POINTS, panel, [1.0], core=core)
        bare = k.source_velocity(CORED_SOURCE_POINTS, panel, [1.0])
        np.testing.assert_allclose(got[:, :2], exact_plane, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(got @ n, bare @ n, rtol=1e-12, atol=1e-14)  # the normal part is exact


def test_cored_source_velocity_is_bounded_on_an_edge_and_exact_away_from_it(kernels):
    """Towards an edge the exact in-plane velocity grows like ln(1/r) (the log the roll-up saw at
    a finite-angle TE, docs/method.md §12.2); the cored one tends to a finite limit. Away from the
    edges the core changes the velocity by O((r_c/r)²): a factor 100 less for r_c / 10."""
    k = kernels["taichi"]
    panel = PanelSet.from_corners(FLAT_QUAD)
    r = np.array([1e-2, 1e-4, 1e-6])  # (below ~1e-7 of the edge length the exact law returns its on-edge value 0)
    pts = np.array([0.6, -0.05, 0.0]) + r[:, None] * np.array([0.0, -1.0, 0.0])  # off the edge p1-p2, outwards
    bare = np.linalg.norm(k.source_velocity(pts, panel, [1.0]), axis=1)
    cored = np.linalg.norm(k.source_velocity(pts, panel, [1.0], core=VortexCore(0.05)), axis=1)
    steps = np.diff(bare)
    # Equal steps per factor 100, of the 2-D edge's size: a unit source sheet's in-plane velocity
    # beside a straight edge is (1 / 2 pi) ln(1 / d) + const, so each step is ln(100) / (2 pi) = 0.7329
    # (measured 0.7318, 0.7329: the first carries the O(d) terms of the finite panel).
    np.testing.assert_allclose(steps, np.log(100.0) / (2.0 * np.pi), rtol=0.005)
    assert abs(cored[2] - cored[1]) < 1e-3 * steps[0]  # has its limit (changes like r / r_c)
    far = np.array([[2.0, 1.0, 0.5], [-0.7, 0.3, -1.1]])
    bare = k.source_velocity(far, panel, [1.0])
    d1 = np.abs(k.source_velocity(far, panel, [1.0], core=VortexCore(0.05)) - bare).max()
    d2 = np.abs(k.source_velocity(far, panel, [1.0], core=VortexCore(0.005)) - bare).max()
    assert 90 < d1 / d2 < 110
