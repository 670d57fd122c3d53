"""Rigid-body state of the wing: pose and body-point velocities (docs/method.md §1).

Heave histories live in :mod:`tbem.heave`, pitch laws in :mod:`tbem.pitch_laws`; this module
combines one instant of both. The geometric angle of attack at the pivot is
alpha = theta - atan(hdot / U) (paper eq. 1). In frame A (onset +U e_x)
the pivot is at X_p = (0, h, 0), the body rotates with omega_b = -thetadot e_z, and a body
point x moves with V_B(x) = hdot e_y + omega_b x (x - X_p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tbem.frames import pitch_rotation


@dataclass(frozen=True)
class BodyState:
    """Rigid-body state of the wing at one instant (frame A).

    Attributes
    ----------
    t : float
        Time. [s]
    h, hdot, hddot : float
        Heave, its rate and acceleration. [m], [m/s], [m/s²]
    theta, thetadot, thetaddot : float
        Pitch (nose up), rate, acceleration. [rad], [rad/s], [rad/s²]
    """

    t: float
    h: float
    hdot: float
    hddot: float
    theta: float
    thetadot: float
    thetaddot: float

    @property
    def rotation(self) -> np.ndarray:
        """R(theta) of x_A = X_p + R x_B. (3, 3)"""
        return pitch_rotation(self.theta)

    @property
    def pivot(self) -> np.ndarray:
        """X_p = (0, h, 0). [m]"""
        return np.array([0.0, self.h, 0.0])

    def to_frame_a(self, x_body: np.ndarray) -> np.ndarray:
        """Body-frame points (..., 3) -> frame A. [m]"""
        return x_body @ self.rotation.T + self.pivot

    def point_velocity(self, x_a: np.ndarray) -> np.ndarray:
        """V_B at frame-A points (..., 3): hdot e_y + (-thetadot e_z) x (x - X_p). [m/s]"""
        arm = np.asarray(x_a) - self.pivot
        v = np.zeros_like(arm)
        # (-thetadot e_z) x (ax, ay, az) = (thetadot ay, -thetadot ax, 0)
        v[..., 0] = self.thetadot * arm[..., 1]
        v[..., 1] = self.hdot - self.thetadot * arm[..., 0]
        return v

    def angle_of_attack(self, speed: float) -> float:
        """alpha = theta - atan(hdot / U) at the pivot (paper eq. 1). [rad]"""
        return self.theta - math.atan2(self.hdot, speed)
