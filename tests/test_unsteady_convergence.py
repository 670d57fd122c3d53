"""Convergence of the flapping run's mean C_T and eta (slow; make test-all). docs/method.md §12.

The default case (s/c = 4, h0 = c, St = 0.3, pitch 30 deg at +90 deg, free wake) at N_c = 24 per
side, N_s = 16, 40 steps a period, 3 periods. Measured (C_T, eta):
base (0.20826, 0.77137); dt/2 (0.21180, 0.76987): +1.7%, -0.2%; N_s x 2 (0.20614, 0.77172):
-1.0%, +0.05%; core radius 0.025 c and 0.1 c: changes below 0.05%; 4 periods instead of 3:
-0.02%. Chordwise, the pressure-integrated thrust needs a fine mesh (docs/method.md §12.1): N_c = 24 / 48 / 96 give
C_T 0.20826 / 0.19723 / 0.19380 and eta 0.77137 / 0.74656 / 0.73950, so the 2% criterion holds
from N_c = 48 (-1.7%, -0.95%) and not from 24 (-5.3%, -3.2%).
"""

import dataclasses

import pytest

from tbem.config import Case, NumericsConfig
from tbem.results import summary
from tbem.unsteady import Simulation

pytestmark = pytest.mark.slow

BASE = NumericsConfig(chordwise=24, spanwise=16, steps_per_period=40, periods=3)


def performance(**changes):
    sim = Simulation(Case(numerics=dataclasses.replace(BASE, **changes)))
    sim.run()
    s = summary(sim)
    return s["C_T"], s["eta"]


@pytest.fixture(scope="module")
def base():
    return performance()


@pytest.mark.parametrize("changes", [{"steps_per_period": 80}, {"spanwise": 32}, {"periods": 4},
                                     {"core_radius": 0.025}, {"core_radius": 0.1}])
def test_mean_thrust_and_efficiency_change_less_than_two_percent(base, changes):
    ct, eta = performance(**changes)
    assert ct == pytest.approx(base[0], rel=0.02)
    assert eta == pytest.approx(base[1], rel=0.02)


def test_chordwise_refinement_from_48_panels_a_side():
    coarse = performance(chordwise=48)
    fine = performance(chordwise=96)
    assert fine[0] == pytest.approx(coarse[0], rel=0.02)
    assert fine[1] == pytest.approx(coarse[1], rel=0.02)


def test_free_wake_stays_symmetric_at_a_fine_mesh():
    """24 x 48, where PteraSoftware's free wake lost its symmetry (shared/bench/README.md: mean side
    force -3.6 N, vertical force -37 N). Measured here: mean F_z / mean T = 7.7e-8 (6.3e-5 N) and a
    relative mirror asymmetry of mu of 2.2e-5 at the last step. The geometry and kernels are
    mirror-exact (1e-14 through a whole run at 6 x 8); on the finer sheet round-off is amplified
    by the roll-up's own Kelvin-Helmholtz growth, which shorter panels resolve faster."""
    import numpy as np

    sim = Simulation(Case(numerics=NumericsConfig(chordwise=24, spanwise=48, steps_per_period=40, periods=3)))
    sim.run()
    mu = sim.body.surface.grid(sim.last.mu)
    assert np.max(np.abs(mu - mu[:, ::-1])) < 1e-4 * np.max(np.abs(mu))
    s = summary(sim)
    assert abs(s["side_force_mean"]) < 1e-6 * s["thrust_mean"]
    assert abs(s["lift_mean"]) < 1e-3 * s["thrust_mean"]
