"""NACA 4-digit sections and chordwise spacings.

Lengths are fractions of the chord unless stated. The thickness law is Abbott & von Doenhoff's
with the closed-trailing-edge coefficient (-0.1036 instead of -0.1015), so that upper and lower
surfaces meet in one trailing-edge point (docs/method.md §2).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from tbem.validation import InputError, require_int

_NACA4 = re.compile(r"^(?:NACA)?\s*(\d)(\d)(\d\d)$", re.IGNORECASE)


@dataclass(frozen=True)
class Naca4:
    """A NACA 4-digit section ``NACA mpxx``.

    Attributes
    ----------
    max_camber : float
        m, maximum camber. [chord]
    camber_position : float
        p, chordwise position of the maximum camber. [chord]
    thickness : float
        t, maximum thickness. [chord]
    """

    max_camber: float
    camber_position: float
    thickness: float

    @classmethod
    def from_code(cls, code: str) -> "Naca4":
        """Parse ``"NACA0012"`` or ``"0012"``; raise InputError for anything else."""
        match = _NACA4.match(str(code).strip())
        if not match:
            raise InputError(
                f"section = {code!r} is not a NACA 4-digit code: expected 'NACAmpxx' with four digits, e.g. 'NACA0012'"
            )
        m, p, t = int(match.group(1)), int(match.group(2)), int(match.group(3))
        if t == 0:
            raise InputError(f"section = {code!r} has zero thickness: the body must enclose a volume (thickness 01-99)")
        if (m == 0) != (p == 0):
            raise InputError(f"section = {code!r}: camber m and its position p must both be zero or both non-zero")
        return cls(m / 100.0, p / 10.0, t / 100.0)

    @property
    def name(self) -> str:
        """Canonical code, e.g. ``"NACA0012"``."""
        return f"NACA{round(self.max_camber * 100):d}{round(self.camber_position * 10):d}{round(self.thickness * 100):02d}"

    def half_thickness(self, x: np.ndarray) -> np.ndarray:
        """Half thickness y_t(x) with a closed trailing edge, x in [0, 1]. [chord]"""
        x = np.asarray(x, dtype=float)
        return 5.0 * self.thickness * (
            0.2969 * np.sqrt(np.clip(x, 0.0, None)) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4
        )

    def camber_line(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean line y_c(x) and its slope dy_c/dx. [chord], [-]"""
        x = np.asarray(x, dtype=float)
        m, p = self.max_camber, self.camber_position
        if m == 0.0:
            return np.zeros_like(x), np.zeros_like(x)
        fore = x < p
        yc = np.where(fore, m / p**2 * (2 * p * x - x**2), m / (1 - p) ** 2 * ((1 - 2 * p) + 2 * p * x - x**2))
        dyc = np.where(fore, 2 * m / p**2 * (p - x), 2 * m / (1 - p) ** 2 * (p - x))
        return yc, dyc

    def surface(self, x: np.ndarray, upper: bool) -> np.ndarray:
        """Points of the upper or lower surface at chord stations x, thickness normal to the mean line.

        Returns
        -------
        ndarray of shape (len(x), 2)
            (x, y) in chord units.
        """
        yt = self.half_thickness(x)
        yc, dyc = self.camber_line(x)
        angle = np.arctan(dyc)
        sign = 1.0 if upper else -1.0
        return np.column_stack([x - sign * yt * np.sin(angle), yc + sign * yt * np.cos(angle)])

    def area(self) -> float:
        """Section area of the closed-TE profile (Simpson on a fine cosine grid). [chord²]"""
        x = cosine_spacing(2000)
        return float(np.trapezoid(2.0 * self.half_thickness(x), x)) if hasattr(np, "trapezoid") else float(
            np.trapz(2.0 * self.half_thickness(x), x)
        )


def cosine_spacing(num_panels: int) -> np.ndarray:
    """Cosine stations ``x_i = (1 - cos(pi i / N)) / 2``, i = 0..N, clustered at both ends. [-]"""
    n = require_int("num_panels", num_panels, minimum=1)
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(n + 1) / n))


def section_ring(section: Naca4, num_chordwise: int) -> np.ndarray:
    """Closed section outline from the lower TE around the LE to the upper TE (docs/method.md §2).

    Parameters
    ----------
    section : Naca4
        The profile.
    num_chordwise : int
        Panels per side N_c (cosine spacing).

    Returns
    -------
    ndarray of shape (2 N_c + 1, 2)
        Node i = 0 is the lower TE, i = N_c the LE, i = 2 N_c the upper TE (the same point as
        i = 0 for a closed TE). Chord units, LE at x = 0.
    """
    x = cosine_spacing(num_chordwise)
    lower = section.surface(x[::-1], upper=False)  # TE -> LE
    upper = section.surface(x[1:], upper=True)  # LE (exclusive) -> TE
    ring = np.vstack([lower, upper])
    # Exact closure: the closed-TE law gives y_t(1) = 0 up to 1e-17; snap both ends together.
    ring[0] = ring[-1] = 0.5 * (ring[0] + ring[-1])
    return ring
