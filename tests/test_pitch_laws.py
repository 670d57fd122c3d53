"""Pitch laws: the active law's properties (docs/method.md §11.5), registry and case-file checks."""

import math

import numpy as np
import pytest

from tbem.config import Case
from tbem.heave import SinusoidalHeave
from tbem.pitch_laws import PITCH_LAWS, ActivePitchLaw, HarmonicPitchLaw, PassivePitchLaw, smooth_ramp
from tbem.validation import InputError

U = 1.0


@pytest.mark.parametrize("variant", ["seed", "exact"])
@pytest.mark.parametrize("strouhal", [0.2, 0.3, 0.7])
def test_active_law_properties(variant, strouhal):
    h0, a_max = 1.0, math.radians(10.0)
    heave = SinusoidalHeave(h0, strouhal * U / (2 * h0))
    law = ActivePitchLaw(a_max, heave, U, variant)
    t = np.linspace(0, 2 / heave.frequency, 4001)
    states = [law.at(ti) for ti in t]
    theta = np.array([s.theta for s in states])
    hdot = np.array([heave(ti)[1] for ti in t])
    beta = np.arctan(np.abs(hdot) / U)
    alpha = theta - np.arctan(hdot / U)
    assert np.all(np.abs(alpha) <= a_max + 1e-12)  # |alpha| <= A always
    below = beta <= a_max
    assert np.all(theta[below] == 0.0)  # no pitch while the inflow is below A
    if variant == "exact":
        np.testing.assert_allclose(np.abs(alpha[~below]), a_max, atol=1e-12)
    elif strouhal == 0.3:  # the seed law's |alpha| dips mid-stroke: 7.4 deg at St 0.3 (docs/method.md §8.3)
        assert math.degrees(np.abs(alpha[np.argmax(np.abs(hdot))])) == pytest.approx(7.4, abs=0.05)
    # Analytic rates against central differences, away from the switching instants.
    h = 1e-6
    switch = np.abs(beta - a_max) < 0.02
    for ti, s, sw in list(zip(t, states, switch))[::37]:
        if sw:
            continue
        fd1 = (law.at(ti + h).theta - law.at(ti - h).theta) / (2 * h)
        fd2 = (law.at(ti + h).thetadot - law.at(ti - h).thetadot) / (2 * h)
        assert s.thetadot == pytest.approx(fd1, rel=1e-6, abs=1e-8)
        assert s.thetaddot == pytest.approx(fd2, rel=1e-5, abs=1e-6)


def test_registry_and_builders():
    assert set(PITCH_LAWS) == {"harmonic", "active", "passive"}
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0}})
    law = PITCH_LAWS[case.pitch.law].from_case(case, SinusoidalHeave(1.0, case.frequency))
    assert isinstance(law, ActivePitchLaw) and law.variant == "seed"
    case = Case.from_dict({"pitch": {"law": "passive", "stiffness_over_density": 4.0}})
    law = PITCH_LAWS["passive"].from_case(case, None)
    assert isinstance(law, PassivePitchLaw) and law.stiffness == pytest.approx(4000.0)
    # Aluminium shell t_sh = 0.01 c: I = 2700 * 0.01 * s * 0.2994 c³, critical damping C = 2 sqrt(I K).
    assert law.inertia == pytest.approx(2700 * 0.01 * 4.0 * 0.2994, rel=1e-3)
    assert law.damping == pytest.approx(2 * math.sqrt(law.inertia * law.stiffness))
    assert isinstance(PITCH_LAWS["harmonic"].from_case(Case(), None), HarmonicPitchLaw)


@pytest.mark.parametrize(
    "pitch,needle",
    [({"law": "magic"}, "choose one of \\['active', 'harmonic', 'passive'\\]"),
     ({"law": "passive", "stiffness": 0.0}, "pitch.stiffness"),
     ({"law": "passive", "stiffness": -5.0}, "pitch.stiffness"),
     ({"law": "passive"}, "exactly one of 'stiffness'"),
     ({"law": "passive", "stiffness": 10.0, "damping_ratio": -0.1}, "pitch.damping_ratio"),
     ({"law": "passive", "stiffness": 10.0, "inertia": 0.0}, "pitch.inertia"),
     ({"law": "passive", "stiffness": 10.0, "shell_thickness": 0.0}, "pitch.shell_thickness"),
     ({"law": "passive", "stiffness": 10.0, "shell_thickness": 0.06}, "shell_thickness"),
     ({"law": "passive", "stiffness": 10.0, "coupling": "implicit"}, "pitch.coupling"),
     ({"law": "active"}, "a_max_deg"), ({"law": "active", "a_max_deg": 0.0}, "pitch.a_max_deg"),
     ({"law": "active", "a_max_deg": 90.0}, "pitch.a_max_deg"),
     ({"law": "active", "a_max_deg": 5.0, "amplitude_deg": 3.0}, "do not apply"),
     ({"law": "harmonic", "stiffness": 3.0}, "do not apply")],
)
def test_bad_pitch_input(pitch, needle):
    with pytest.raises(InputError, match=needle):
        Case.from_dict({"pitch": pitch})


def test_smooth_ramp_is_a_c2_max():
    """smooth_ramp: max(0, u) outside |u| < width, C² inside, above max(0, u) by at most 5 width/32."""
    width = 0.3
    u = np.linspace(-2 * width, 2 * width, 2001)
    S = np.array([smooth_ramp(x, width) for x in u])
    ramp = np.maximum(0.0, u)
    assert np.all(S[:, 0] >= ramp - 1e-15) and np.max(S[:, 0] - ramp) == pytest.approx(5 * width / 32, rel=1e-12)
    outside = np.abs(u) >= width
    np.testing.assert_array_equal(S[outside, 0], ramp[outside])
    # S(u) - S(-u) = u: the smoothing is symmetric about the kink.
    np.testing.assert_allclose(S[:, 0] - S[::-1, 0], u, atol=1e-15)
    # Derivatives against central differences, and continuity of S' and S'' at u = +-width.
    h = 1e-7
    for x in u[::50]:
        assert smooth_ramp(x, width)[1] == pytest.approx((smooth_ramp(x + h, width)[0] - smooth_ramp(x - h, width)[0]) / (2 * h), abs=1e-7)
        assert smooth_ramp(x, width)[2] == pytest.approx((smooth_ramp(x + h, width)[1] - smooth_ramp(x - h, width)[1]) / (2 * h), abs=1e-6)
    for edge in (-width, width):
        below, above = smooth_ramp(edge - 1e-12, width), smooth_ramp(edge + 1e-12, width)
        np.testing.assert_allclose(below, above, atol=1e-10)
    assert smooth_ramp(0.2, 0.0) == (0.2, 1.0, 0.0) and smooth_ramp(-0.2, 0.0) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("variant", ["seed", "exact"])
def test_smoothed_switch_is_c1_keeps_the_bound_and_tends_to_the_literal_law(variant):
    heave = SinusoidalHeave(1.0, 0.15)
    a_max = math.radians(7.0)
    t = np.linspace(0, 1 / heave.frequency, 20001)
    literal = ActivePitchLaw(a_max, heave, U, variant)
    theta0 = np.array([literal.at(ti).theta for ti in t])
    gaps = []
    for width_deg in (2.0, 1.0, 0.5):
        law = ActivePitchLaw(a_max, heave, U, variant, math.radians(width_deg))
        states = [law.at(ti) for ti in t]
        theta = np.array([s.theta for s in states])
        thetadot = np.array([s.thetadot for s in states])
        hdot = np.array([heave(ti)[1] for ti in t])
        assert np.all(np.abs(theta - np.arctan(hdot / U)) <= a_max + 1e-12)  # eq. 8 still holds
        # thetadot is continuous (Lipschitz): no step between neighbouring samples larger than the
        # largest thetaddot allows (the literal law's jump is 0.87 rad/s, 6000 times that bound).
        thetaddot = np.array([s.thetaddot for s in states])
        assert np.max(np.abs(np.diff(thetadot))) <= 1.05 * np.max(np.abs(thetaddot)) * (t[1] - t[0])
        # Analytic rates against central differences everywhere, the switches included.
        h = 1e-6
        for ti, s in list(zip(t, states))[::97]:
            assert s.thetadot == pytest.approx((law.at(ti + h).theta - law.at(ti - h).theta) / (2 * h), abs=1e-7)
            assert s.thetaddot == pytest.approx((law.at(ti + h).thetadot - law.at(ti - h).thetadot) / (2 * h), abs=1e-5)
        gaps.append(np.max(np.abs(theta - theta0)))
        assert law.rate_jumps(0.0, 1 / heave.frequency) == []
    # theta tends to the literal law at first order in the width (the ramp's 5 width / 32).
    assert gaps[1] / gaps[0] == pytest.approx(0.5, abs=0.05) and gaps[2] / gaps[1] == pytest.approx(0.5, abs=0.05)
    # At most the ramp's 5 width / 32: exactly for the exact variant, and times the slope of
    # atan(tan(beta) S / beta) in S, tan(beta) / beta <= 1.006 near beta = A, for the seed law.
    assert gaps[0] <= 5 * math.radians(2.0) / 32 * (1.0 if variant == "exact" else 1.006)


def test_rate_jumps_are_the_switches():
    """Four switches a period, where |hdot| = U tan A, with the one-sided rates of the law; found
    the same whether a period is searched at once or step by step."""
    heave = SinusoidalHeave(1.0, 0.15)
    a_max = math.radians(7.0)
    law = ActivePitchLaw(a_max, heave, U)
    period = 1 / heave.frequency
    jumps = law.rate_jumps(0.0, period)
    assert len(jumps) == 4
    for j in jumps:
        assert abs(heave(j.t)[1]) == pytest.approx(U * math.tan(a_max), rel=1e-12)
        assert 0.0 in (j.before, j.after) and abs(j.size) > 0.5
        assert j.mean_rate == pytest.approx(0.5 * (j.before + j.after))
        assert law.at(j.t - 1e-6).thetadot == pytest.approx(j.before, abs=1e-5)
        assert law.at(j.t + 1e-6).thetadot == pytest.approx(j.after, abs=1e-5)
    stepwise = [j for k in range(40) for j in law.rate_jumps(k * period / 40, (k + 1) * period / 40)]
    np.testing.assert_allclose([j.t for j in stepwise], [j.t for j in jumps], rtol=0, atol=1e-12)
    assert HarmonicPitchLaw(0.5, 0.0, 0.15).rate_jumps(0.0, period) == []


def test_switch_width_is_checked():
    with pytest.raises(InputError, match="switch_width_deg"):
        Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0, "switch_width_deg": 3.5}})
    with pytest.raises(InputError, match="switch_width_deg"):
        Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0, "switch_width_deg": -1.0}})
    case = Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0, "switch_width_deg": 2.0}})
    assert case.pitch.switch_width_deg == 2.0
    assert Case.from_dict({"pitch": {"law": "active", "a_max_deg": 7.0}}).pitch.switch_width_deg == 0.0


@pytest.mark.parametrize("strouhal, a_max_deg", [(0.3, 7.0), (0.6, 4.0), (0.2, 20.0)])
def test_active_dwell_fraction_is_the_time_the_law_holds_theta_zero(strouhal, a_max_deg):
    """dwell_fraction(case) = asin(tan A / (pi St)) / pi is the fraction of a period, at each heave
    extreme, that the law itself gives theta = 0 (sampled over a period); the accuracy warning asks
    for the dwell to span ACTIVE_LAW_DWELL_STEPS steps, and a heave series keeps the fixed floor."""
    from tbem.accuracy import ACTIVE_LAW_DWELL_STEPS, ACTIVE_LAW_STEPS

    case = Case.from_dict({"heave": {"amplitude": 1.0, "strouhal": strouhal},
                           "pitch": {"law": "active", "a_max_deg": a_max_deg}})
    dwell = ActivePitchLaw.dwell_fraction(case)
    law = PITCH_LAWS["active"].from_case(case, SinusoidalHeave(1.0, case.frequency))
    t = (np.arange(200_000) + 0.5) / 200_000 / case.frequency
    held = np.mean([law.at(x).theta == 0.0 for x in t]) / 2.0  # two extremes a period
    assert held == pytest.approx(dwell, abs=2e-5)
    resolved = int(np.ceil(ACTIVE_LAW_DWELL_STEPS / dwell))
    for steps, warned in ((resolved - 1, True), (resolved + 1, False)):
        c = Case.from_dict({**case.to_dict(), "numerics": {"steps_per_period": steps}})
        text = ActivePitchLaw.warnings(c)
        assert bool(text) == warned
        if warned:
            assert f"{100 * dwell:.2g}% of a period" in text[0] and "steps a period" in text[0]
    series = Case.from_dict({**case.to_dict(), "heave": {"series": "h.csv", "period": 6.0, "amplitude": 1.0},
                             "numerics": {"steps_per_period": 40}})
    assert ActivePitchLaw.dwell_fraction(series) is None
    assert ActivePitchLaw.warnings(series) and f">= {ACTIVE_LAW_STEPS}" in ActivePitchLaw.warnings(series)[0]
