"""Frames and the rigid pose of the wing (docs/method.md §1).

Axes: x chordwise LE -> TE (downstream), y heave (up), z span; right-handed. Frame A moves with
the mean advance, so the onset there is +U e_x; frame B is the body frame with its origin on the
pitch axis. The pose is x_A = X_p + R(theta) x_B with X_p = (0, h, 0) and

    R(theta) = [[cos theta, sin theta, 0], [-sin theta, cos theta, 0], [0, 0, 1]],

a rotation by -theta about z, so that theta > 0 lifts the leading edge (nose up).
"""

from __future__ import annotations

import numpy as np


def pitch_rotation(theta: float) -> np.ndarray:
    """R(theta) of the pose x_A = X_p + R x_B; theta > 0 is nose up. [rad] -> (3, 3)"""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
