"""Prescribed heave and pitch, pose and body-point velocities (docs/method.md §1)."""

import math

import numpy as np
import pytest

from tbem.heave import SinusoidalHeave
from tbem.kinematics import BodyState
from tbem.pitch_laws import HarmonicPitchLaw


def prescribed_state(t, heave, pitch):
    p = pitch.at(t)
    return BodyState(t, *heave(t), p.theta, p.thetadot, p.thetaddot)


class _Tuple:
    """Adapter: a pitch law as a callable returning (theta, thetadot, thetaddot)."""

    def __init__(self, law):
        self.law = law

    def __call__(self, t):
        p = self.law.at(t)
        return p.theta, p.thetadot, p.thetaddot


def test_rates_match_finite_differences():
    heave, pitch = SinusoidalHeave(1.0, 0.15), _Tuple(HarmonicPitchLaw(math.radians(30), math.radians(90), 0.15))
    h = 1e-5
    for t in (0.0, 0.7, 2.3):
        for law in (heave, pitch):
            x0, v0, a0 = law(t)
            assert v0 == pytest.approx((law(t + h)[0] - law(t - h)[0]) / (2 * h), rel=1e-8, abs=1e-10)
            assert a0 == pytest.approx((law(t + h)[1] - law(t - h)[1]) / (2 * h), rel=1e-7, abs=1e-9)
    # psi = +90 deg: pitch leads heave by a quarter period (feathering).
    assert pitch(0.0)[0] == pytest.approx(math.radians(30))


def test_pose_and_point_velocity_are_consistent():
    heave, pitch = SinusoidalHeave(0.8, 0.2), HarmonicPitchLaw(0.4, 1.0, 0.2)
    x_body = np.array([[0.75, 0.0, 1.0], [-0.25, 0.05, -2.0]])
    t, h = 1.3, 1e-6
    s = prescribed_state(t, heave, pitch)
    numeric = (prescribed_state(t + h, heave, pitch).to_frame_a(x_body)
               - prescribed_state(t - h, heave, pitch).to_frame_a(x_body)) / (2 * h)
    np.testing.assert_allclose(s.point_velocity(s.to_frame_a(x_body)), numeric, rtol=1e-7, atol=1e-9)


def test_nose_up_and_angle_of_attack():
    s = BodyState(0.0, 0.0, 0.5, 0.0, math.radians(10), 0.0, 0.0)
    le, te = s.to_frame_a(np.array([[-0.25, 0, 0], [0.75, 0, 0]]))
    assert le[1] > 0 > te[1]  # theta > 0 lifts the LE
    assert s.angle_of_attack(1.0) == pytest.approx(math.radians(10) - math.atan(0.5))  # eq. 1
