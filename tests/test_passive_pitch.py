"""Passive (spring-damper) pitch coupled to the BEM (docs/method.md §7).

Small, fast cases (prescribed wake): the point is the coupling, not converged thrust.
"""

import numpy as np
import pytest

from tbem.config import Case
from tbem.results import summary
from tbem.unsteady import Simulation, SimulationDiverged


def passive_case(steps_per_period=20, periods=2, chordwise=6, **pitch):
    opts = {"law": "passive", "stiffness_over_density": 4.0}
    opts.update(pitch)
    return Case.from_dict({"pitch": opts, "numerics": {"chordwise": chordwise, "spanwise": 6,
                                                        "steps_per_period": steps_per_period, "periods": periods,
                                                        "wake": "prescribed"}})


def theta_history(case):
    sim = Simulation(case)
    sim.run()
    return sim, sim.history["theta"].copy()


def test_added_inertia_is_the_flat_plate_value_within_thickness_and_span_effects():
    """2-D flat plate about the quarter chord: I_a = (3 pi / 128) rho c⁴ s = 295 kg m² for s/c = 4.
    The BEM's own (no wake) added inertia of the thick 3-D wing: measured 301 / 284 / 275 kg m² at
    N_c = 6 / 12 / 24 (N_s = 6), converging (changes -17, -9): 0.93-1.02 of the plate's, the
    section's thickness raising it and the finite span lowering it. Tolerance: 0.85-1.10."""
    sim = Simulation(passive_case(chordwise=12))
    flat = 3 * np.pi / 128 * 1000.0 * 1.0 * 4.0
    assert 0.85 * flat < sim.added_inertia() < 1.10 * flat


def test_explicit_coupling_diverges_for_a_light_wing_and_says_so():
    """Aluminium shell t_sh = 0.01 c: I_a / I ~ 9 > 1.236, the explicit scheme's stability limit."""
    case = passive_case(coupling="explicit", shell_thickness=0.01, periods=3)
    sim = Simulation(case)
    assert sim.added_inertia() > 1.236 * sim.pitch_law.inertia
    with pytest.raises(SimulationDiverged, match='coupling = "strong"'):
        sim.run()


def test_added_inertia_scheme_runs_the_light_wing():
    """The staggered added-inertia coupling runs I_a / I ~ 11 (measured at N_c 6: stable from 20
    steps a period, amplitude 29.6 / 27.2 / 26.6 deg at 20 / 40 / 80; the plain one-step lag
    diverged at 20 steps), and follows the strong coupling on the same case: at 40 steps its theta(t)
    is within 4.5% of the amplitude of the strong one's (measured 3.55%, amplitudes 27.15 and 26.54
    deg; its lag is first order, docs/method.md §11.5), and its last two periods repeat to 0.16%."""
    sim, theta = theta_history(passive_case(steps_per_period=40, shell_thickness=0.01, periods=3,
                                            coupling="added-inertia"))
    _, strong = theta_history(passive_case(steps_per_period=40, shell_thickness=0.01, periods=3, coupling="strong"))
    nsp = sim.case.numerics.steps_per_period
    amplitude = np.max(np.abs(strong[-nsp:]))
    assert np.max(np.abs(theta[-nsp:] - strong[-nsp:])) < 0.045 * amplitude
    # Periodic response: the last two periods repeat.
    assert np.max(np.abs(theta[-nsp:] - theta[-2 * nsp:-nsp])) < 0.005 * np.max(np.abs(theta[-nsp:]))


def test_the_staggered_couplings_converge_to_the_strong_one_at_their_orders_on_a_heavy_wing():
    """Heavy wing (I = 20 I_a^), where all three couplings are stable. Against the strong coupling,
    the explicit scheme's one-step lag is first order: max |theta - theta_B| / max |theta_B| =
    0.352 / 0.192 at 20 / 40 steps a period (ratio 1.8; measured). The added-inertia coupling
    extrapolates a load that no longer holds the added inertia or damping, so it is second
    order: 0.083 / 0.022 (ratio 3.8). Tolerances: ratios above 1.6 and 3."""
    probe = Simulation(passive_case())
    heavy = 20.0 * probe.added_inertia()
    gaps = {"explicit": [], "added-inertia": []}
    for steps in (20, 40):
        _, b = theta_history(passive_case(steps_per_period=steps, inertia=heavy, coupling="strong"))
        for coupling, gap in gaps.items():
            _, theta = theta_history(passive_case(steps_per_period=steps, inertia=heavy, coupling=coupling))
            gap.append(np.max(np.abs(theta - b)) / np.max(np.abs(b)))
    assert gaps["explicit"][0] / gaps["explicit"][1] > 1.6, gaps
    assert gaps["added-inertia"][0] / gaps["added-inertia"][1] > 3.0, gaps
    assert gaps["added-inertia"][1] < 0.25 * gaps["explicit"][1], gaps


def light_wing(steps_per_period, coupling="strong", periods=3, chordwise=8):
    """The paper's PPC case (s/c 4, K/rho 4, zeta 1, aluminium shell t_sh = 0.01 c: I_a / I ~ 11)."""
    return Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0, "shell_thickness": 0.01,
                                     "coupling": coupling},
                           "numerics": {"chordwise": chordwise, "spanwise": 6, "steps_per_period": steps_per_period,
                                        "periods": periods, "wake": "prescribed"}})


@pytest.fixture(scope="module")
def strong_80():
    sim = Simulation(light_wing(80))
    sim.run()
    return sim, summary(sim)


@pytest.fixture(scope="module")
def strong_ladder(strong_80):
    """The strong coupling's light wing at 40 / 80 / 160 steps a period, each run once."""
    runs = {80: strong_80[0]}
    for steps in (40, 160):
        runs[steps] = Simulation(light_wing(steps))
        runs[steps].run()
    return runs


def test_strong_coupling_closes_the_pitch_energy_balance(strong_80):
    """Periodic state: the hydrodynamic work on the pitch DOF is what the damper dissipates,
    <M_theta thetadot> = <C thetadot²> (the spring's work averages to zero). With the moment and
    the motion consistent within each step, average-acceleration Newmark conserves the discrete
    energy exactly, so only the sampling of the two means differs: measured gaps 0.5e-4, 1.2e-4,
    1.7e-4 at 40 / 80 / 160 steps a period (the staggered added-inertia coupling leaves -0.54% at
    160, its extrapolated load; with the plain one-step lag it left 21%). Tolerance 1e-3."""
    _, s = strong_80
    p = s["pitch"]
    gap = abs(p["pitch_power_mean"] - p["damper_power_mean"]) / p["damper_power_mean"]
    assert gap < 1e-3, gap
    assert abs(p["spring_power_mean"]) < 1e-3 * p["damper_power_mean"]


def test_remedy_a_and_remedy_b_agree_within_one_percent_on_the_light_wing(strong_ladder):
    """Remedy A (added-inertia coupling, staggered with the second-order load) against remedy B
    (strong coupling) on the paper's light wing (I_a / I ~ 9): max |theta_A - theta_B| over the
    last period, relative to theta_B's amplitude, measured 3.42% / 0.85% / 0.21% at 40 / 80 / 160
    steps a period (second order; the plain one-step lag gave 10.9% / 5.5% / 2.8%). The pitch-energy
    balance of A closes at the same order: -6.8% / -2.0% / -0.54%. Tolerances: 1% at 160 steps (the
    convergence issue's), a ratio of at least 3 per halving, and the balance within 1% at 160."""
    gaps, balance = [], []
    for steps in (80, 160):
        b = strong_ladder[steps]
        a = Simulation(light_wing(steps, coupling="added-inertia"))
        a.run()
        last = slice(-steps, None)
        theta_a, theta_b = a.history["theta"][last], b.history["theta"][last]
        gaps.append(np.max(np.abs(theta_a - theta_b)) / (0.5 * np.ptp(theta_b)))
        p = summary(a)["pitch"]
        balance.append((p["pitch_power_mean"] - p["damper_power_mean"]) / p["damper_power_mean"])
    assert gaps[1] < 0.01, gaps
    assert gaps[0] / gaps[1] > 3.0, gaps
    assert abs(balance[1]) < 0.01, balance


def test_strong_coupling_converges_in_a_few_trial_solves(strong_80):
    """The residual theta -> Newmark(M(theta)) - theta is nearly linear, so the secant iteration
    reaches |d theta| < 1e-10 rad in a few solves. The quadratic predictor and the previous step's
    slope bring the mean to 3.53 (at most 4) at 80 steps; the Taylor predictor with a fixed-point
    first correction took 3.9, which the bound 3.75 rejects."""
    sim, s = strong_80
    assert s["pitch"]["coupling_iterations_max"] <= 6
    assert s["pitch"]["coupling_iterations_mean"] < 3.75, s["pitch"]["coupling_iterations_mean"]
    assert np.all(sim.history["coupling_iterations"][1:] >= 2)  # the check of convergence costs a solve


def test_strong_coupling_satisfies_the_equation_of_motion(strong_80):
    """Every step: I theta'' + C theta' + K theta = M_theta(t_n) of the same step, to the iteration
    tolerance (the explicit couplings satisfy it with the moment one step late)."""
    sim, _ = strong_80
    law, h = sim.pitch_law, sim.history
    residual = law.inertia * h["thetaddot"] + law.damping * h["thetadot"] + law.stiffness * h["theta"] - h["pitch_moment"]
    scale = np.max(np.abs(h["pitch_moment"]))
    assert np.max(np.abs(residual[1:])) < 1e-6 * scale


def test_coupled_response_converges_with_the_time_step(strong_ladder):
    """Strong coupling and the linear newest wake panel: the light wing's pitch amplitude converges
    in dt. Measured 15.05, 14.87, 14.82 deg at 40 / 80 / 160 steps a period (changes -0.184, -0.041:
    ratio 0.22, second order); with the old Kutta strip, whose length moved with dt, the changes
    grew (13.45, 13.58, 13.97). Tolerance: each change at most 0.6 x the previous, and the
    40-step amplitude within 2% of the Richardson extrapolation."""
    amplitudes = []
    for spp in (40, 80, 160):
        theta = strong_ladder[spp].history["theta"]
        amplitudes.append(0.5 * np.ptp(theta[-spp:]))
    d1, d2 = amplitudes[1] - amplitudes[0], amplitudes[2] - amplitudes[1]
    assert abs(d2) < 0.6 * abs(d1)
    order = np.log2(d1 / d2)
    limit = amplitudes[2] + d2 / (2**order - 1)
    assert abs(amplitudes[0] - limit) < 0.02 * abs(limit)


def test_strip_pitch_damping_is_theodorsens_quasi_steady_rate_term():
    """c_a = pi rho b³ U (1/2 - a)(-2a) s: pi rho b³ U s at the quarter chord (a = -1/2), three times
    that at the leading edge (a = -1), zero at mid-chord, and clipped to 0 aft of it, where the
    quasi-steady value is negative (the estimate only decides what remedy A lags)."""
    from tbem.pitch_laws import strip_pitch_damping

    rho, U, c, s = 1000.0, 1.0, 1.0, 4.0
    quarter = np.pi * rho * (c / 2) ** 3 * U * s
    assert strip_pitch_damping(rho, U, c, s, 0.25) == pytest.approx(quarter, rel=1e-14)
    assert strip_pitch_damping(rho, U, c, s, 0.0) == pytest.approx(3 * quarter, rel=1e-14)
    assert strip_pitch_damping(rho, U, c, s, 0.5) == 0.0
    assert strip_pitch_damping(rho, U, c, s, 0.7) == 0.0
