"""Unsteady solver in the 2-D limit: Wagner, Theodorsen and Garrick (METHOD.md §10.6).

High aspect-ratio NACA0012 wings with a prescribed (flat, convected with U) wake; the mid-span
sectional force is compared with the 2-D theories. Tolerances come from what was measured and
why it differs: the finite span lowers the mid-span circulatory lift (the Wagner offset falls
from 0.03 at s/c = 20 to 0.006 at s/c = 60, like 1/AR), the thick section raises it, and the
pressure-integrated thrust converges slowly in N_c (RC8: Garrick ratio 1.086 / 1.020 / 0.995 at
N_c = 32 / 48 / 64).
"""

import numpy as np
import pytest
from scipy.special import hankel2

from tbem.config import Case, HeaveConfig, NumericsConfig, PitchConfig, WingConfig
from tbem.kinematics import BodyState
from tbem.steady import SteadySolver
from tbem.unsteady import Simulation

RHO, U, CHORD = 1000.0, 1.0, 1.0


def theodorsen_c(k):
    """C(k) = H1(k) / (H1(k) + i H0(k)), Hankel functions of the second kind."""
    return hankel2(1, k) / (hankel2(1, k) + 1j * hankel2(0, k))


def mid_span_forces(sim, nc, ns):
    """Run the simulation; return the mid-span sectional force history (steps, 3) [N/m]."""
    mid = [ns // 2 - 1, ns // 2]
    z = sim.te_body[:, 2]
    width = z[mid[-1] + 1] - z[mid[0]]
    out = []
    while sim.proceed:
        r = sim.step()
        pa = -(0.5 * RHO * U**2) * r.cp[:, None] * (sim.panels_body.vector_area @ r.state.rotation.T)
        out.append(pa.reshape(2 * nc, ns, 3)[:, mid].sum(axis=(0, 1)) / width)
    return np.array(out)


def harmonic_case(k, h0, theta0_deg, nc, ns=16, spp=40, span=20.0):
    f = k * U / (np.pi * CHORD)
    return Case(wing=WingConfig(span=span, chord=CHORD), heave=HeaveConfig(amplitude=h0, strouhal=None, frequency=f),
                pitch=PitchConfig(amplitude_deg=theta0_deg, phase_deg=90.0),
                numerics=NumericsConfig(chordwise=nc, spanwise=ns, steps_per_period=spp, periods=4, wake="prescribed"))


@pytest.mark.parametrize("h0,theta0_deg", [(0.05, 0.0), (0.05, 2.0)])
def test_harmonic_lift_matches_theodorsen(h0, theta0_deg):
    """L' = pi rho b² (-hddot + U thetadot + (b/2) thetaddot) + 2 pi rho U b C(k) (-hdot + U theta + b thetadot)
    for heave h (up) and pitch theta (nose up) about the quarter chord (a = -1/2) [Theodorsen 1935].
    Measured at N_c = 32: |L|/|L_Th| = 0.996 (heave), 0.982 (heave + pitch); phase -2.1, -1.6 deg."""
    k, nc, spp = 0.5, 32, 40
    case = harmonic_case(k, h0, theta0_deg, nc, spp=spp)
    lift = mid_span_forces(Simulation(case), nc, 16)[3 * spp:, 1]
    w = 2 * np.pi * case.frequency
    t = np.arange(3 * spp, 4 * spp) * (1.0 / (case.frequency * spp))
    a, b = np.linalg.lstsq(np.column_stack([np.cos(w * t), np.sin(w * t)]), lift, rcond=None)[0]
    bem = a - 1j * b  # L(t) = Re(bem e^{i w t})
    h_hat = -1j * h0  # h = h0 sin(w t)
    th_hat = -1j * np.radians(theta0_deg) * np.exp(1j * np.pi / 2)  # theta0 sin(w t + 90 deg)
    iw, half = 1j * w, CHORD / 2
    theory = (np.pi * RHO * half**2 * (-(iw**2) * h_hat + U * iw * th_hat + half / 2 * iw**2 * th_hat)
              + 2 * np.pi * RHO * U * half * theodorsen_c(k) * (-iw * h_hat + U * th_hat + half * iw * th_hat))
    assert abs(bem) / abs(theory) == pytest.approx(1.0, abs=0.05)
    assert abs(np.degrees(np.angle(bem / theory))) < 4.0


def test_plunge_thrust_and_efficiency_match_garrick():
    """C_T,c = pi k² (h0/b)² (F² + G²), eta = (F² + G²)/F [Garrick 1936]: 0.00299 and 0.636 at
    k = 0.5, h0 = 0.05 c. Measured at N_c = 48: ratios 1.020 (thrust) and 1.030 (eta)."""
    k, h0, nc, spp = 0.5, 0.05, 48, 40
    case = harmonic_case(k, h0, 0.0, nc, spp=spp)
    sim = Simulation(case)
    force = mid_span_forces(sim, nc, 16)[3 * spp:]
    hdot = sim.history["hdot"][3 * spp:]
    thrust = -force[:, 0].mean()
    power = -(force[:, 1] * hdot).mean()
    C = theodorsen_c(k)
    ct_garrick = np.pi * k**2 * (2 * h0 / CHORD) ** 2 * abs(C) ** 2
    eta_garrick = abs(C) ** 2 / C.real
    assert thrust / (0.5 * RHO * U**2 * CHORD) == pytest.approx(ct_garrick, rel=0.05)
    assert thrust * U / power == pytest.approx(eta_garrick, rel=0.05)


def test_impulsive_start_follows_wagner():
    """Phi(s) = 1 - 0.165 e^(-0.0455 s) - 0.335 e^(-0.3 s), s = 2 U t / c [Jones 1940], against the
    mid-span lift over its steady value (same mesh, SteadySolver). s/c = 60, 4 deg, ds = 0.1:
    measured |error| <= 0.007 for s <= 8 (0.012 at s = 16, where the finite span shows)."""
    nc, ns, ds, alpha = 16, 16, 0.1, np.radians(4.0)
    steps = 80  # s up to 8
    dt = ds * CHORD / (2 * U)
    case = Case(wing=WingConfig(span=60.0, chord=CHORD),
                heave=HeaveConfig(amplitude=1.0, strouhal=None, frequency=1.0 / (steps * dt)),
                pitch=PitchConfig(amplitude_deg=0.0),
                numerics=NumericsConfig(chordwise=nc, spanwise=ns, steps_per_period=steps, periods=1, wake="prescribed"))
    sim = Simulation(case, motion=lambda t: BodyState(t, 0.0, 0.0, 0.0, alpha, 0.0, 0.0))
    lift = mid_span_forces(sim, nc, ns)[:, 1]
    steady = SteadySolver(sim.body).solve(alpha)
    pa = -(0.5 * RHO * U**2) * steady.cp[:, None] * steady.surface.panels.vector_area
    mid = [ns // 2 - 1, ns // 2]
    z = sim.te_body[:, 2]
    lift_steady = pa.reshape(2 * nc, ns, 3)[:, mid, 1].sum() / (z[mid[-1] + 1] - z[mid[0]])
    s = 2 * U * sim.history["t"] / CHORD
    wagner = 1 - 0.165 * np.exp(-0.0455 * s) - 0.335 * np.exp(-0.3 * s)
    sel = s >= 0.5
    assert np.max(np.abs(lift[sel] / lift_steady - wagner[sel])) < 0.01
