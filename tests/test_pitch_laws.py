"""Pitch laws: the active law's properties (docs/method.md §11.5), registry and case-file checks."""

import math

import numpy as np
import pytest

from tbem.config import Case
from tbem.heave import SinusoidalHeave
from tbem.pitch_laws import PITCH_LAWS, ActivePitchLaw, HarmonicPitchLaw, PassivePitchLaw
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
