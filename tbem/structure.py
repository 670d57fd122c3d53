"""Mass properties of a thin-shell wing (docs/method.md §7, paper §2.2).

A shell of thickness t_sh and density rho_sh along the section outline, extruded over the span
(end caps neglected):

    m = rho_sh t_sh s oint dl,   x_cg = oint x dl / oint dl,
    I_p = rho_sh t_sh s oint ((x - x_p)² + y²) dl   (about the pitch axis x_p).

For NACA0012: oint dl = 2.040 c, x_cg = 0.493 c, oint ((x - c/4)² + y²) dl = 0.2994 c³.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbem.geometry.airfoils import Naca4, section_ring
from tbem.validation import require_positive, require_real

ALUMINIUM_DENSITY = 2700.0  # kg/m^3


@dataclass(frozen=True)
class ShellProperties:
    """Mass properties of the shell wing about the pitch axis.

    Attributes
    ----------
    mass : float
        m. [kg]
    centre_of_mass : float
        x_cg aft of the LE. [m]
    inertia : float
        I_p about the pitch axis. [kg m²]
    perimeter : float
        Section perimeter. [m]
    """

    mass: float
    centre_of_mass: float
    inertia: float
    perimeter: float


def shell_properties(section: str, chord: float, span: float, thickness: float, pitch_axis: float = 0.25,
                     density: float = ALUMINIUM_DENSITY, num_chordwise: int = 2000) -> ShellProperties:
    """Mass, centre of mass and pitch inertia of a shell wing.

    Parameters
    ----------
    section : str
        NACA 4-digit code.
    chord, span : float
        c and s. [m]
    thickness : float
        Shell thickness t_sh, 0 < t_sh < half the section's maximum thickness. [m]
    pitch_axis : float
        Pitch axis aft of the LE. [chord]
    density : float
        Shell density (default aluminium, 2700). [kg/m³]
    """
    profile = Naca4.from_code(section)
    chord = require_positive("chord", chord, unit="m")
    span = require_positive("span", span, unit="m")
    half_t = 0.5 * profile.thickness * chord
    thickness = require_real("shell_thickness", thickness, minimum=0.0, maximum=half_t, include_minimum=False,
                             include_maximum=False, unit="m")
    density = require_positive("shell_density", density, unit="kg/m^3")
    ring = section_ring(profile, num_chordwise) * chord
    mid = 0.5 * (ring[1:] + ring[:-1])
    dl = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    perimeter = float(dl.sum())
    x_p = pitch_axis * chord
    scale = density * thickness * span
    return ShellProperties(
        mass=scale * perimeter,
        centre_of_mass=float(np.sum(mid[:, 0] * dl) / perimeter),
        inertia=scale * float(np.sum(((mid[:, 0] - x_p) ** 2 + mid[:, 1] ** 2) * dl)),
        perimeter=perimeter,
    )
