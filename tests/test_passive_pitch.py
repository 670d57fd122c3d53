"""Passive (spring-damper) pitch coupled to the BEM (METHOD.md §7, review corrections RC2-RC3).

Small, fast cases (prescribed wake): the point is the coupling, not converged thrust.
"""

import numpy as np
import pytest

from tbem.config import Case
from tbem.unsteady import Simulation, SimulationDiverged


def passive_case(steps_per_period=20, periods=2, **pitch):
    opts = {"law": "passive", "stiffness_over_density": 4.0}
    opts.update(pitch)
    return Case.from_dict({"pitch": opts, "numerics": {"chordwise": 6, "spanwise": 6, "steps_per_period": steps_per_period,
                                                        "periods": periods, "wake": "prescribed"}})


def theta_history(case):
    sim = Simulation(case)
    sim.run()
    return sim, sim.history["theta"].copy()


def test_added_inertia_is_positive_and_of_flat_plate_size():
    """2-D flat plate about the quarter chord: I_a = (3 pi / 128) rho c⁴ s = 0.0736 rho c⁴ s; the
    3-D thick wing with the Kutta strip has the same order (RC2: 1.2-1.9x the no-wake value)."""
    sim = Simulation(passive_case())
    i_a = sim.added_inertia()
    flat = 3 * np.pi / 128 * 1000.0 * 1.0 * 4.0
    assert 0.3 * flat < i_a < 2.0 * flat


def test_explicit_coupling_diverges_for_a_light_wing_and_says_so():
    """Aluminium shell t_sh = 0.01 c: I_a / I ~ 9 > 1.236, the explicit scheme's stability limit."""
    case = passive_case(coupling="explicit", shell_thickness=0.01, periods=3)
    sim = Simulation(case)
    assert sim.added_inertia() > 1.236 * sim.pitch_law.inertia
    with pytest.raises(SimulationDiverged, match="added-inertia"):
        sim.run()


def test_stable_scheme_runs_the_light_wing():
    """The added-inertia coupling runs I_a / I ~ 11 (measured; at 20 steps a period the lagged
    moment still diverges, from 40 on it is stable: amplitude 23.9 / 24.6 deg at 40 / 80)."""
    sim, theta = theta_history(passive_case(steps_per_period=40, shell_thickness=0.01, periods=3))
    assert np.all(np.isfinite(theta)) and np.max(np.abs(theta)) < np.radians(60)
    nsp = sim.case.numerics.steps_per_period
    # Periodic response: the last two periods nearly repeat.
    assert np.max(np.abs(theta[-nsp:] - theta[-2 * nsp:-nsp])) < 0.05 * np.max(np.abs(theta[-nsp:]))


def test_explicit_and_added_inertia_agree_on_a_heavy_wing():
    """Both stable (I = 20 I_a): the same pitch history within 1% of its amplitude."""
    probe = Simulation(passive_case())
    heavy = 20.0 * probe.added_inertia()
    _, a = theta_history(passive_case(inertia=heavy, coupling="added-inertia"))
    _, b = theta_history(passive_case(inertia=heavy, coupling="explicit"))
    assert np.max(np.abs(a - b)) < 0.01 * np.max(np.abs(a))


def test_coupled_response_converges_with_the_time_step():
    """Pitch amplitude at 40 / 80 / 160 / 320 steps a period (light wing): 23.88, 24.63, 25.32,
    25.78 deg. The changes fall (0.75, 0.69, 0.46) but slowly: the staggered moment lags one step
    (first order) and the Kutta strip, 0.25 U dt long, shifts the added inertia with dt
    (363 -> 310 kg m²). Sub-iterated (strong) coupling would remove the lag."""
    amplitudes = []
    for spp in (40, 80, 160):
        sim, theta = theta_history(passive_case(steps_per_period=spp, shell_thickness=0.01, periods=3))
        amplitudes.append(0.5 * np.ptp(theta[-spp:]))
    d1, d2 = abs(amplitudes[1] - amplitudes[0]), abs(amplitudes[2] - amplitudes[1])
    assert d2 < d1 and d2 < 0.03 * amplitudes[2]
