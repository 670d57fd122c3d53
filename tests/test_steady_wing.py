"""Steady rectangular NACA0012 wings: symmetry, lift slope, Kutta-Joukowski, induced drag.

Reference for the lift slope (docs/method.md §11.2): the thin-wing lifting-surface slope
of a flat rectangular plate (the vortex-lattice solution in reference_solutions.py, converged
to 1e-4) times the section's 2-D thickness factor, a_0 / 2 pi of NACA0012 from the Hess-Smith
panel solution there (1.101, Richardson-extrapolated from 400 and 800 panels). Multiplying a
3-D slope by a 2-D factor over-states the thickness gain at low aspect ratio (lifting-line
theory puts the 3-D gain at 2.7% for s/c = 2 and 5.5% for s/c = 6 instead of 10%); the BEM
lands between the two, 2-2.5% below this reference at N_c = 40 (docs/method.md §11.2). The
tolerance, 4%, covers that gap and the first-order mesh error of the lift (about 1% at N_c = 40).
"""

import numpy as np
import pytest

from reference_solutions import hess_smith_lift_slope, vlm_lift_slope
from tbem.geometry.wing import rectangular_wing
from tbem.steady import SteadySolver, trefftz_induced_drag

ALPHA = np.radians(4.0)


@pytest.fixture(scope="module")
def thickness_factor():
    coarse = hess_smith_lift_slope(0.12, 400)
    fine = hess_smith_lift_slope(0.12, 800)
    thin = hess_smith_lift_slope(0.001, 800)
    assert thin / (2 * np.pi) == pytest.approx(1.0, abs=3e-3)  # thin-airfoil limit
    return (2 * fine - coarse) / (2 * np.pi)  # first-order Richardson in the panel count


def solve(span_over_chord, nc, ns=None, alpha=ALPHA, **kw):
    wing = rectangular_wing(float(span_over_chord), 1.0, num_chordwise=nc, num_spanwise=ns)
    return wing, SteadySolver(wing, **kw).solve(alpha)


def test_symmetric_wing_at_zero_incidence_has_no_lift_or_moment():
    wing, r = solve(4, 16, 12, alpha=0.0)
    assert abs(r.CL) < 1e-10 and abs(r.CM) < 1e-10 and abs(r.CL_kutta_joukowski) < 1e-10
    mu = wing.surface.grid(r.mu)
    np.testing.assert_allclose(mu, mu[::-1], atol=1e-10 * np.max(np.abs(mu)))  # upper = lower
    assert abs(r.CDi) < 1e-18


def test_spanwise_mirror_symmetry_and_sign_of_lift():
    wing, r = solve(4, 12, 12, alpha=np.radians(6.0))
    mu = wing.surface.grid(r.mu)
    np.testing.assert_allclose(mu, mu[:, ::-1], rtol=0, atol=1e-11 * np.max(np.abs(mu)))
    assert abs(r.CY) < 1e-12
    assert r.CL > 0 and r.CDi > 0 and np.all(r.mu_wake > 0)
    neg = solve(4, 12, 12, alpha=np.radians(-6.0))[1]
    assert neg.CL == pytest.approx(-r.CL, rel=1e-10) and neg.CM == pytest.approx(-r.CM, rel=1e-8)


def test_backends_agree_in_the_solver():
    a = solve(2, 6, 6, backend="taichi")[1]
    b = solve(2, 6, 6, backend="numpy")[1]
    assert a.CL == pytest.approx(b.CL, rel=1e-10)
    np.testing.assert_allclose(a.mu, b.mu, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("span_over_chord", [2, 4, 6])
def test_lift_slope_against_lifting_surface_times_thickness_factor(span_over_chord, thickness_factor):
    _, r = solve(span_over_chord, 40)
    reference = vlm_lift_slope(span_over_chord, 16, 40) * thickness_factor
    slope = r.CL / ALPHA
    assert slope == pytest.approx(reference, rel=0.04)
    # Thickness raises the slope above the thin plate's (a flat-plate match would be wrong).
    assert slope > 1.05 * vlm_lift_slope(span_over_chord, 16, 40)
    # Pressure-integrated and Kutta-Joukowski lift agree (measured within 0.4% at N_c = 40).
    assert r.CL_kutta_joukowski == pytest.approx(r.CL, rel=0.01)
    # Munk: no planar wing beats the elliptic load, so 0.9 < e = CL² / (pi AR CDi) < 1.
    e = r.CL_kutta_joukowski**2 / (np.pi * span_over_chord * r.CDi)
    assert 0.9 < e < 1.0


def test_trefftz_drag_of_elliptic_load_is_exact():
    span = 4.0
    for ns, spacing in [(10, "cosine"), (40, "uniform")]:
        j = np.arange(ns + 1)
        z = -span / 2 * np.cos(np.pi * j / ns) if spacing == "cosine" else np.linspace(-span / 2, span / 2, ns + 1)
        zm = 0.5 * (z[1:] + z[:-1])
        gamma0 = 1.3
        gamma = gamma0 * np.sqrt(1 - (2 * zm / span) ** 2)
        # D_i / rho = pi Gamma0² / 8 for the elliptic load.
        assert trefftz_induced_drag(z, gamma) == pytest.approx(np.pi * gamma0**2 / 8, rel=1e-9)


@pytest.mark.slow
def test_lift_converges_under_refinement():
    """First-order convergence of the low-order Morino lift in N_c and N_s: each doubling halves
    the change (measured at s/c = 4, CL_KJ/alpha: N_c 20/40/80 -> 3.824/3.875/3.902;
    N_s 20/40/80 -> see the closing note)."""
    chordwise = [solve(4, nc, 30)[1].CL_kutta_joukowski for nc in (20, 40, 80)]
    spanwise = [solve(4, 40, ns)[1].CL_kutta_joukowski for ns in (20, 40, 80)]
    for seq in (chordwise, spanwise):
        d1, d2 = seq[1] - seq[0], seq[2] - seq[1]
        assert abs(d2) < 0.65 * abs(d1)
        assert abs(d2 / seq[2]) < 0.01
    # Pressure drag tends to the Trefftz induced drag as N_c grows (docs/method.md §12.1: needs N_c >= 40).
    gaps = []
    for nc in (20, 40, 80):
        r = solve(4, nc, 30)[1]
        gaps.append(abs(r.CD_pressure / r.CDi - 1))
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.05
