"""Sphere in uniform flow: the closed-form potential-flow solution (docs/method.md §11).

phi = U a³ x / (2 r³), so on the surface mu = U x / 2 and Cp = 1 - (9/4) sin²(theta), theta
measured from the stagnation point. The test writes Cp as vortexje's sphere test does.
"""

import numpy as np
import pytest

from tbem.forces import PressureLoads
from tbem.geometry.primitives import sphere
from tbem.morino import BodySystem

#: Rotation taking the mesh's polar axis (z) onto the onset direction (x).
POLES_ON_FLOW_AXIS = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def solve_sphere(kernels, n_lon, n_lat, rotation=None, speed=1.0):
    surface = sphere(1.0, n_lon, n_lat)
    if rotation is not None:
        surface = surface.transformed(rotation, np.zeros(3))
    p = surface.panels
    system = BodySystem(p, kernels["taichi"])
    onset = np.array([speed, 0.0, 0.0])
    sigma = -p.normal @ onset  # n·(V_B - U e_x), body at rest
    mu = system.solve(-system.B @ sigma)
    relative_onset = np.broadcast_to(onset, p.centroid.shape)
    cp = PressureLoads(surface)(mu, relative_onset, speed=speed, density=1000.0).cp  # the solvers' loads path
    cos_theta = p.centroid[:, 0] / np.linalg.norm(p.centroid, axis=1)
    C_p_ref = 1.0 - 9.0 / 4.0 * (1.0 - cos_theta**2)
    mu_ref = speed * cos_theta / 2.0
    return surface, np.max(np.abs(cp - C_p_ref)), np.max(np.abs(mu - mu_ref))


def test_sphere_cp_about_1000_panels(kernels):
    surface, cp_error, mu_error = solve_sphere(kernels, 40, 24, POLES_ON_FLOW_AXIS)
    assert surface.num_panels == 960
    # Measured 6.9e-3; the next coarser mesh (240 panels) gives 0.0195, so a lost halving of accuracy fails
    # (the error is O(h²) and the run deterministic: 30% of margin).
    assert cp_error < 9e-3
    assert mu_error < 2e-3  # measured 1.2e-3 (mu = U x / 2)


def test_sphere_cp_converges_second_order(kernels):
    """Halving the panel size cuts the max Cp error by about 4 (measured 0.0195, 0.0069, 0.0017
    at 240, 960 and 3840 panels with 336 -> 3840 spanning two halvings)."""
    errors = [solve_sphere(kernels, n_lon, n_lat, POLES_ON_FLOW_AXIS)[1] for n_lon, n_lat in [(20, 12), (40, 24), (80, 48)]]
    assert errors[0] > errors[1] > errors[2]
    assert np.log2(errors[0] / errors[2]) / 2 > 1.5  # observed order ~2


def test_sphere_cp_with_poles_across_the_flow(kernels):
    """With the grid poles off the flow axis both grid directions carry the surface gradient;
    the pole rows (collapsed quads, one-sided differences) then bound the error: measured
    0.027, 0.021, 0.016 at 960, 1904 and 3840 panels (interior rows 0.011 -> 0.003)."""
    errors = [solve_sphere(kernels, n_lon, n_lat)[1] for n_lon, n_lat in [(40, 24), (56, 34)]]
    assert errors[0] < 0.03
    assert errors[1] < errors[0]


def test_sphere_linear_in_speed(kernels):
    _, e1, m1 = solve_sphere(kernels, 24, 14, POLES_ON_FLOW_AXIS, speed=1.0)
    _, e2, m2 = solve_sphere(kernels, 24, 14, POLES_ON_FLOW_AXIS, speed=3.0)
    assert e1 == pytest.approx(e2, rel=1e-9)  # Cp is speed independent
    assert m2 == pytest.approx(3 * m1, rel=1e-9)
