"""Convergence of the flapping run's mean C_T and eta (slow; make test-all). docs/method.md §12.

The default kinematics (s/c = 4, h0 = c, St = 0.3, pitch 30 deg at +90 deg, free wake). Base: N_c =
24 per side, N_s = 16, 40 steps a period, 3 periods: C_T 0.23027, eta 0.77080; 80 steps a period
0.22955, 0.77005 (-0.3%, -0.1%); 160: 0.22942, 0.76985. Chordwise 48 / 96: C_T 0.21758 / 0.21236,
eta 0.74557 / 0.73803 (-2.4% / -1.0% from 48 to 96). Each variant below must stay within 2% of the
base; chordwise from 48 on as well.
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


def test_chordwise_refinement_converges(base):
    """N_c = 24 / 48 / 96: C_T 0.23027 / 0.21758 / 0.21236 (changes -5.5%, -2.4%: ratio 0.41,
    order 1.3), eta 0.77080 / 0.74557 / 0.73803 (-3.3%, -1.0%). Tolerances: the changes fall by at
    least 0.6 per halving, and from 48 to 96 C_T moves less than 3%, eta less than 2%."""
    coarse = performance(chordwise=48)
    fine = performance(chordwise=96)
    for k in (0, 1):
        d1, d2 = coarse[k] - base[k], fine[k] - coarse[k]
        assert abs(d2) < 0.6 * abs(d1)
    assert fine[0] == pytest.approx(coarse[0], rel=0.03)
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


def _ladder(numerics, key, values):
    out = []
    for v in values:
        sim = Simulation(Case(numerics=NumericsConfig(**{**numerics, key: v})))
        sim.run()
        out.append(summary(sim)["C_T"])
    return out


COARSE = dict(chordwise=12, spanwise=10, periods=3)


def test_time_convergence_without_a_knob_prescribed_wake():
    """No Kutta strip: with the wake convected at U, C_T does not move with dt. Measured 0.28854,
    0.28846, 0.28854 at 40 / 80 / 160 steps a period (the strip gave 0.2623 -> 0.2751)."""
    ct = _ladder({**COARSE, "wake": "prescribed"}, "steps_per_period", (40, 80, 160))
    assert max(ct) - min(ct) < 1e-3 * ct[-1]


def test_time_convergence_free_wake_observed_order():
    """Free wake, body sources cored at the wake nodes (docs/method.md §5.4), direct sums: C_T
    0.287474, 0.286928, 0.286890 at 40 / 80 / 160 steps a period, changes falling by 0.07 (with exact
    sources they fell by 0.63 only: 0.28722, 0.28627, 0.28567). Tolerances, the convergence issue's:
    each change at most 0.6 of the one before (observed order >= 0.74) and 40 steps within 2% of the
    Richardson limit (measured 0.2%). eta moves by 0.025% in all on this mesh (0.913441, 0.913318,
    0.913207: changes 1.23e-4, 1.11e-4); at N_c 24 and 96 its ratios are 0.25-0.37 (docs/method.md
    §12.2). Here its changes must shrink and stay below 0.05%. The direct sums keep the treecode out
    of a test of the time discretisation: with fast_wake = "auto" the runs switch to the treecode
    at 1500 panels, at a different step for each rung, and eta's changes (1.57e-4, 1.97e-4) are then
    ordered by that switch's 1e-4 noise, not by the step."""
    from tbem.convergence import richardson

    ct, eta = [], []
    for steps in (40, 80, 160):
        sim = Simulation(Case(numerics=NumericsConfig(**{**COARSE, "wake": "free", "steps_per_period": steps,
                                                           "fast_wake": "off"})))
        sim.run()
        s = summary(sim)
        ct.append(s["C_T"])
        eta.append(s["eta"])
    e = richardson(ct)
    assert abs(e.values[2] - e.values[1]) <= 0.6 * abs(e.values[1] - e.values[0])
    assert abs(e.values[0] - e.extrapolated) < 0.02 * abs(e.extrapolated)
    d = [abs(b - a) for a, b in zip(eta, eta[1:])]
    assert d[1] < d[0] < 5e-4 * eta[-1]


def test_time_ladder_of_the_default_mesh_converges_with_cored_sources():
    """The default kinematics at N_c 24, N_s 16: C_T 0.23027 / 0.22955 / 0.22942 at 40 / 80 / 160
    steps a period (0.22946 at 320), change ratio 0.18, where the exact body sources drifted by
    -0.5%, -0.3%, -0.2% (0.23002 / 0.22884 / 0.22809 / 0.22758, ratios 0.64, 0.68: docs/method.md
    §12.2). Tolerances: ratio at most 0.6, 40 steps within 1% of the Richardson value (measured
    0.4%)."""
    from tbem.convergence import richardson

    e = richardson(_ladder(dict(chordwise=24, spanwise=16, periods=3), "steps_per_period", (40, 80, 160)))
    assert abs(e.values[2] - e.values[1]) <= 0.6 * abs(e.values[1] - e.values[0])
    assert abs(e.values[0] - e.extrapolated) < 0.01 * abs(e.extrapolated)


def test_the_core_radius_moves_c_t_by_less_than_one_percent_per_doubling():
    """With the sources cored, r_c is the length below which the finite-angle TE's weak stagnation
    is smoothed, and the loads feel it (docs/method.md §12.2): at 80 steps a period (N_c 12, N_s 10)
    r_c = 0.025 / 0.05 / 0.1 c. Measured at N_c 24, 160 steps: C_T 0.22879 / 0.22942 / 0.23037
    (+0.3%, +0.4% per doubling); eta within 0.01%. Tolerance: below 1% per doubling, eta 0.2%."""
    out = []
    for rc in (0.025, 0.05, 0.1):
        sim = Simulation(Case(numerics=NumericsConfig(**{**COARSE, "steps_per_period": 80, "core_radius": rc})))
        sim.run()
        s = summary(sim)
        out.append((s["C_T"], s["eta"]))
    for (ct0, eta0), (ct1, eta1) in zip(out, out[1:]):
        assert 0.0 < ct1 - ct0 < 0.01 * ct0
        assert abs(eta1 - eta0) < 2e-3 * eta0


def test_time_convergence_with_the_near_wake():
    """With numerics.near_wake_length = 0.5 c (docs/method.md §5.3; measured with the exact body
    sources of tbem 0.1.0, which the near wake's onset convection kept away from the TE): C_T 0.29038 / 0.29035 /
    0.29043 at 40 / 80 / 160 steps a period (0.29056 at 320), flat to 0.05%; eta 0.90815 /
    0.90717 / 0.90666 (ratio 0.52, first order). Tolerances: C_T within 0.1% over the ladder;
    eta's changes fall by at least 0.6 and 40 steps lie within 2% of its Richardson limit."""
    from tbem.convergence import richardson

    ct, eta = [], []
    for steps in (40, 80, 160):
        numerics = {**COARSE, "wake": "free", "steps_per_period": steps, "near_wake_length": 0.5}
        sim = Simulation(Case(numerics=NumericsConfig(**numerics)))
        sim.run()
        s = summary(sim)
        ct.append(s["C_T"])
        eta.append(s["eta"])
    assert max(ct) - min(ct) < 1e-3 * ct[-1]
    e = richardson(eta)
    assert (e.values[2] - e.values[1]) / (e.values[1] - e.values[0]) < 0.6
    assert abs(e.values[0] - e.extrapolated) < 0.02 * abs(e.extrapolated)


def test_near_wake_length_is_not_a_knob_in_the_answer():
    """Halving or doubling the near wake (0.25 / 0.5 / 1.0 m of travel, c = 1 m) moves C_T by less
    than 1% at 80 steps a period: measured 0.29015 / 0.29035 / 0.28971 (N_c 12, N_s 10); and at
    N_c 24, N_s 16: 0.23291 / 0.23305 / 0.23244 (with the exact body sources of tbem 0.1.0, whose
    free sheet drifted in dt). Without it (0, the default) the free sheet gives 0.28693 here."""
    ct = _ladder({**COARSE, "wake": "free", "steps_per_period": 80}, "near_wake_length", (0.25, 0.5, 1.0))
    assert max(abs(ct[0] - ct[1]), abs(ct[2] - ct[1])) < 0.01 * ct[1]


def test_wake_resolution_is_not_a_knob_in_the_answer():
    """Halving or doubling R (sub-rows no longer than 1/R of their distance from the TE) moves C_T
    by less than 1% at 80 steps a period: measured 0.28827 / 0.28846 / 0.28854 at R = 5 / 10 / 20
    (prescribed wake); the free wake is checked here."""
    ct = _ladder({**COARSE, "wake": "free", "steps_per_period": 80}, "wake_resolution", (5, 10, 20))
    assert max(abs(ct[0] - ct[1]), abs(ct[2] - ct[1])) < 0.01 * ct[1]


def test_the_passive_paper_case_as_shipped_converges_in_time_from_40_steps():
    """The paper's PPC s/c 4 case (studies/cases/ppc_s4_st03_k4.toml: N_c 20, N_s 30, 4 periods, free
    wake frozen after a period of travel, r_c = 0.1 c) at 40 / 80 / 160 steps a period. Measured (tbem
    0.2.13 / 0.2.14, one thread): C_T 0.54209 / 0.54129 / 0.54110, change ratio 0.24; eta 0.64261 /
    0.64293 / 0.64289. With r_c = 0.05 c the ratio was 0.76 (0.54284 / 0.54145 / 0.54040): the rows
    released at U dt / 2 = 0.083 c from the TE at 40 steps sample the near-TE flow outside that core,
    and the ladder is regular only once U dt / 2 < r_c (docs/method.md §12.5). Tolerances: the issue's
    0.6 for the ratio and 2% of the Richardson value for the 40-step C_T (measured 0.19%); eta, whose
    changes here (+0.051%, -0.006%) are of the size of the free wake's own sensitivity to round-off (0.011% to
    0.049% on the paper cases, §12.4-§12.5), within 0.1% at every rung."""
    from pathlib import Path

    from tbem.config import load_case
    from tbem.convergence import richardson

    case = load_case(Path(__file__).resolve().parents[1] / "studies" / "cases" / "ppc_s4_st03_k4.toml")
    ct, eta = [], []
    for steps in (40, 80, 160):
        sim = Simulation(dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, steps_per_period=steps)))
        sim.run()
        s = summary(sim)
        ct.append(s["C_T"])
        eta.append(s["eta"])
    e = richardson(ct)
    d = [b - a for a, b in zip(ct, ct[1:])]
    assert d[0] * d[1] > 0 and abs(d[1]) <= 0.6 * abs(d[0]), ct
    assert abs(ct[0] - e.extrapolated) < 0.02 * abs(e.extrapolated)
    assert max(eta) - min(eta) < 1e-3 * eta[-1], eta
