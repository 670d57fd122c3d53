"""Unsteady solver in the 2-D limit: Wagner, Theodorsen and Garrick (docs/method.md §11.3).

High aspect-ratio NACA0012 wings with a prescribed (flat, convected with U) wake; the mid-span
sectional force, from the solver's own loads path (StepResult.loads.panel_force), is compared
with the 2-D flat-plate theories. Tolerances come from what was measured and why it differs: the
12% section raises the circulatory lift (its steady 2-D lift slope is 1.10 x the flat plate's),
the finite span lowers it and delays the downwash of the trailing vortices, and the
pressure-integrated thrust converges slowly in N_c.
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


def mid_span_loads(sim, nc, ns):
    """Run the simulation; return the mid-span sectional force (steps, 3) [N/m] and nose-up
    moment about the pitch axis (steps,) [N m/m] histories, from the solver's panel forces."""
    mid = [ns // 2 - 1, ns // 2]
    z = sim.te_body[:, 2]
    width = z[mid[-1] + 1] - z[mid[0]]
    forces, moments = [], []
    while sim.proceed:
        r = sim.step()
        pf = r.loads.panel_force.reshape(2 * nc, ns, 3)[:, mid]
        arm = (sim.panels_body.centroid @ r.state.rotation.T).reshape(2 * nc, ns, 3)[:, mid]
        forces.append(pf.sum(axis=(0, 1)) / width)
        moments.append(-np.cross(arm, pf)[..., 2].sum() / width)
    return np.array(forces), np.array(moments)


def mid_span_forces(sim, nc, ns):
    """The mid-span sectional force history (steps, 3) [N/m] of :func:`mid_span_loads`."""
    return mid_span_loads(sim, nc, ns)[0]


def harmonic_case(k, h0, theta0_deg, nc, ns=16, spp=40, span=20.0):
    f = k * U / (np.pi * CHORD)
    return Case(wing=WingConfig(span=span, chord=CHORD), heave=HeaveConfig(amplitude=h0, strouhal=None, frequency=f),
                pitch=PitchConfig(amplitude_deg=theta0_deg, phase_deg=90.0),
                numerics=NumericsConfig(chordwise=nc, spanwise=ns, steps_per_period=spp, periods=4, wake="prescribed"))


@pytest.mark.parametrize("h0,theta0_deg", [(0.05, 0.0), (0.05, 2.0)])
def test_harmonic_lift_matches_theodorsen(h0, theta0_deg):
    """L' = pi rho b² (-hddot + U thetadot + (b/2) thetaddot) + 2 pi rho U b C(k) (-hdot + U theta + b thetadot)
    for heave h (up) and pitch theta (nose up) about the quarter chord (a = -1/2) [Theodorsen 1935].
    Measured at N_c = 32, s/c = 20: |L|/|L_Th| = 1.045 (heave), 1.036 (heave + pitch); phase -0.63,
    +0.33 deg: the thick section's +10% circulatory lift less the finite span's few %."""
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
    # One-sided: the thick section's circulatory lift exceeds the plate's (+10%), the finite span takes
    # a few % off; measured 1.045 / 1.036. Phase measured -0.63 / +0.33 deg.
    assert 1.0 < abs(bem) / abs(theory) < 1.05
    assert abs(np.degrees(np.angle(bem / theory))) < 1.5


def test_plunge_thrust_and_efficiency_match_garrick():
    """C_T,c = pi k² (h0/b)² (F² + G²), eta = (F² + G²)/F [Garrick 1936]: 0.00299 and 0.636 at
    k = 0.5, h0 = 0.05 c. The pressure-integrated thrust converges slowly in N_c: measured ratios
    1.129 / 1.056 / 1.027 (thrust) and 1.077 / 1.024 / 1.004 (eta) at N_c = 32 / 48 / 64, observed
    order 1.3, Richardson limit 1.007 (thrust). The test runs N_c = 64 at 5%."""
    k, h0, nc, spp = 0.5, 0.05, 64, 40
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


def wagner_error(span):
    """Mid-span lift over its steady value (same mesh, SteadySolver) minus Wagner's function, after
    an impulsive start to 4 deg, ds = 0.1, up to s = 8; returns (s, error)."""
    nc, ns, ds, alpha = 16, 16, 0.1, np.radians(4.0)
    steps = 80
    dt = ds * CHORD / (2 * U)
    case = Case(wing=WingConfig(span=span, chord=CHORD),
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
    return s, lift / lift_steady - wagner


def test_impulsive_start_follows_wagner():
    """Phi(s) = 1 - 0.165 e^(-0.0455 s) - 0.335 e^(-0.3 s), s = 2 U t / c [Jones 1940].

    On a finite wing the trailing vortices are short at first, so the mid-span lift runs ahead of
    the 2-D Wagner function normalised by the 3-D steady lift, by an excess that falls with the
    aspect ratio. Measured error at s = 0.5 / 1 / 2 / 4 / 8: s/c 60: +0.028 / +0.025 / +0.018 /
    +0.008 / +0.005; s/c 120: +0.023 / +0.019 / +0.011 / +0.001 / -0.003 (s/c 30 gives +0.037 at
    s = 1, s/c 240 +0.016; the time step does not matter: ds = 0.05 / 0.1 / 0.2 agree to 0.002).
    The 1/AR extrapolation leaves about +0.013 at s = 1 for the thick section, not explained yet.
    Tolerances: 0.03 at s/c 120 for 0.5 <= s <= 8, and the excess must shrink with aspect ratio."""
    s, e60 = wagner_error(60.0)
    _, e120 = wagner_error(120.0)
    sel = s >= 0.5
    assert np.max(np.abs(e120[sel])) < 0.03
    early = (s >= 0.5) & (s <= 4.0)
    assert np.all(e120[early] < e60[early])  # a finite-span effect: it falls with s/c


def test_pitch_moment_and_power_match_theodorsen():
    """Pure pitch about the quarter chord (a = -1/2): the circulatory moment vanishes there, and
    M_theta' = -pi rho b³ (U thetadot + (3/8) b thetaddot) per unit span [Theodorsen 1935], so the
    mean pitch power is <P_pitch> = -<M_theta thetadot> = pi rho b³ U <thetadot²>: the quarter-chord
    pitch damping that makes the active law's pitch power. Measured at N_c = 32, s/c = 20, k = 0.5,
    theta0 = 2 deg: amplitude ratio 1.038, phase -1.0 deg, mean power ratio 1.042 (the thick
    section's added inertia and damping exceed the flat plate's). Tolerances: above 1 and within 5%,
    and 1.5 deg."""
    k, nc, spp, ns = 0.5, 32, 40, 16
    case = harmonic_case(k, 1e-6, 2.0, nc, spp=spp)  # the heave only sets the frequency here
    sim = Simulation(case)
    m = mid_span_loads(sim, nc, ns)[1][3 * spp:]
    t = sim.history["t"][3 * spp:]
    thd, thdd = sim.history["thetadot"][3 * spp:], sim.history["thetaddot"][3 * spp:]
    b = CHORD / 2
    theory = -np.pi * RHO * b**3 * (U * thd + 3.0 / 8.0 * b * thdd)
    w = 2 * np.pi * case.frequency
    basis = np.column_stack([np.cos(w * t), np.sin(w * t)])
    bem, ref = (np.linalg.lstsq(basis, y, rcond=None)[0] for y in (m, theory))
    ratio = np.hypot(*bem) / np.hypot(*ref)
    phase = np.degrees(np.angle((bem[0] - 1j * bem[1]) / (ref[0] - 1j * ref[1])))
    power_ratio = np.mean(-m * thd) / (np.pi * RHO * b**3 * U * np.mean(thd**2))
    # One-sided, within the 5% the issue asks: the thick section's added inertia and damping exceed the
    # plate's (measured 1.038 and 1.042); phase measured -1.0 deg.
    assert 1.0 < ratio < 1.05, ratio
    assert abs(phase) < 1.5, phase
    assert 1.0 < power_ratio < 1.05, power_ratio
