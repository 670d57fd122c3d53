"""Closed rectangular wings of NACA 4-digit section (docs/method.md §2).

Body frame B: origin on the pitch axis, x chordwise (LE -> TE), y normal to the chord (heave
direction), z spanwise; the LE is at ``x = -pitch_axis * chord``. The node grid is
``X[i, j]`` with i = 0..2 N_c around the section (0 lower TE, N_c LE, 2 N_c upper TE, the same
point as 0) and j = 0..N_s along the span from z = -s/2 to +s/2.

Tips are closed by rounding the thickness over the last ``tip_radius`` of span,
``y_t -> y_t sqrt(1 - ((|z| - z_t)/r)²)``, down to a zero-thickness end station at |z| = s/2, so
every panel stays a quad and the surface is closed, as the Dirichlet formulation needs. No wake
leaves the tip edges (side-edge separation is not modelled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbem.geometry.airfoils import Naca4, section_ring
from tbem.geometry.mesh import StructuredSurface
from tbem.validation import InputError, require_choice, require_int, require_positive, require_real

SPANWISE_SPACINGS = ("cosine", "uniform")


def default_num_spanwise(span_over_chord: float) -> int:
    """docs/method.md §13 default N_s = 5 s/c + 10 (20/30/40 for s/c = 2/4/6)."""
    return int(round(5.0 * span_over_chord + 10.0))


def spanwise_stations(span: float, num_spanwise: int, spacing: str = "cosine") -> np.ndarray:
    """Spanwise node positions z_j, j = 0..N_s, from -s/2 to s/2. [m]

    ``"cosine"``: z_j = -(s/2) cos(pi j / N_s), clustered at both tips; ``"uniform"``: equal steps.
    """
    require_choice("spanwise_spacing", spacing, SPANWISE_SPACINGS)
    j = np.arange(num_spanwise + 1)
    if spacing == "cosine":
        z = -0.5 * span * np.cos(np.pi * j / num_spanwise)
    else:
        z = -0.5 * span + span * j / num_spanwise
    # Bitwise mirror symmetry about mid-span (cos(pi - x) != -cos(x) in floating point): the
    # symmetric flapping case then stays symmetric to round-off, far-field switches included.
    half = (num_spanwise + 1) // 2
    z[num_spanwise - np.arange(half)] = -z[:half]
    if num_spanwise % 2 == 0:
        z[num_spanwise // 2] = 0.0
    z[0], z[-1] = -0.5 * span, 0.5 * span
    return z


@dataclass(frozen=True)
class WingGeometry:
    """A closed rectangular wing and its trailing-edge bookkeeping, in the body frame.

    Attributes
    ----------
    surface : StructuredSurface
        Panels (2 N_c x N_s), outward normals.
    span, chord : float
        s and c. [m]
    section : Naca4
        Section profile.
    pitch_axis : float
        Pitch-axis position aft of the LE. [chord]
    tip_radius : float
        Span over which the thickness is rounded off at each tip. [m]
    spanwise_spacing : str
        "cosine" or "uniform".
    """

    surface: StructuredSurface
    span: float
    chord: float
    section: Naca4
    pitch_axis: float
    tip_radius: float
    spanwise_spacing: str

    @property
    def num_chordwise(self) -> int:
        """Panels per side N_c."""
        return self.surface.shape[0] // 2

    @property
    def num_spanwise(self) -> int:
        """Spanwise panels N_s."""
        return self.surface.shape[1]

    @property
    def te_lower(self) -> np.ndarray:
        """Panel indices of the lower TE panels (row i = 0), shape (N_s,)."""
        return np.arange(self.num_spanwise)

    @property
    def te_upper(self) -> np.ndarray:
        """Panel indices of the upper TE panels (row i = 2 N_c - 1), shape (N_s,)."""
        n_i, n_j = self.surface.shape
        return (n_i - 1) * n_j + np.arange(n_j)

    @property
    def te_nodes(self) -> np.ndarray:
        """Trailing-edge nodes, shape (N_s + 1, 3), from -s/2 to s/2. [m]"""
        return self.surface.nodes[0].copy()

    @property
    def planform_area(self) -> float:
        """s c. [m²]"""
        return self.span * self.chord

    @property
    def reference_length(self) -> float:
        """The chord c, the length scale of the body's motion. [m]"""
        return self.chord

    @property
    def num_strips(self) -> int:
        """Spanwise strips that shed wake, N_s."""
        return self.num_spanwise

    def te_panel_length(self) -> float:
        """The shortest trailing-edge panel, chordwise, upper or lower side. [m]"""
        nodes = self.surface.nodes
        return float(min(np.min(np.linalg.norm(nodes[0] - nodes[1], axis=1)),
                         np.min(np.linalg.norm(nodes[-1] - nodes[-2], axis=1))))

    def te_bisector(self) -> np.ndarray:
        """Unit bisector of the trailing-edge wedge at each TE node, (N_s + 1, 3), pointing aft."""
        nodes = self.surface.nodes
        te = nodes[0]
        d_low = te - nodes[1]
        d_up = te - nodes[-2]
        bis = d_low / np.linalg.norm(d_low, axis=1)[:, None] + d_up / np.linalg.norm(d_up, axis=1)[:, None]
        return bis / np.linalg.norm(bis, axis=1)[:, None]


def rectangular_wing(
    span: float,
    chord: float = 1.0,
    section: str = "NACA0012",
    *,
    num_chordwise: int = 40,
    num_spanwise: int | None = None,
    spanwise_spacing: str = "cosine",
    pitch_axis: float = 0.25,
    tip_radius: float | None = None,
) -> WingGeometry:
    """Build a closed rectangular wing with cosine chordwise spacing.

    Parameters
    ----------
    span : float
        Span s, tip to tip. [m]
    chord : float
        Chord c. [m]
    section : str
        NACA 4-digit code, e.g. "NACA0012".
    num_chordwise : int
        Panels per side N_c (>= 4); 2 N_c around the section.
    num_spanwise : int or None
        Spanwise panels N_s (>= 4); None gives 5 s/c + 10.
    spanwise_spacing : {"cosine", "uniform"}
        Spanwise node distribution.
    pitch_axis : float
        Pitch axis aft of the LE, fraction of chord in [0, 1]; the body-frame origin. [-]
    tip_radius : float or None
        Span over which each tip is rounded; None gives half the maximum thickness. [m]

    Returns
    -------
    WingGeometry
    """
    span = require_positive("span", span, unit="m")
    chord = require_positive("chord", chord, unit="m")
    profile = Naca4.from_code(section)
    n_c = require_int("num_chordwise", num_chordwise, minimum=4)
    n_s = default_num_spanwise(span / chord) if num_spanwise is None else num_spanwise
    n_s = require_int("num_spanwise", n_s, minimum=4)
    require_choice("spanwise_spacing", spanwise_spacing, SPANWISE_SPACINGS)
    pitch_axis = require_real("pitch_axis", pitch_axis, minimum=0.0, maximum=1.0, unit="chord")
    if tip_radius is None:
        tip_radius = 0.5 * profile.thickness * chord
    tip_radius = require_real("tip_radius", tip_radius, minimum=0.0, maximum=0.5 * span, unit="m")

    z = spanwise_stations(span, n_s, spanwise_spacing)
    z_t = 0.5 * span - tip_radius
    nodes = np.empty((2 * n_c + 1, n_s + 1, 3))
    for j, zj in enumerate(z):
        scale = 1.0
        if tip_radius > 0.0 and abs(zj) > z_t:
            u = min(1.0, (abs(zj) - z_t) / tip_radius)
            scale = float(np.sqrt(max(0.0, 1.0 - u * u)))
        if abs(abs(zj) - 0.5 * span) < 1e-14 * span:
            scale = 0.0  # the end station is the closed, zero-thickness tip line
        local = Naca4(profile.max_camber, profile.camber_position, profile.thickness * scale)
        ring = section_ring(local, n_c)
        nodes[:, j, 0] = (ring[:, 0] - pitch_axis) * chord
        nodes[:, j, 1] = ring[:, 1] * chord
        nodes[:, j, 2] = zj
    if tip_radius == 0.0:
        raise InputError("tip_radius = 0 leaves the tips open: the Dirichlet formulation needs a closed body (> 0)")
    surface = StructuredSurface(nodes, periodic_i=False)
    return WingGeometry(surface, span, chord, profile, pitch_axis, tip_radius, spanwise_spacing)


def wing_from_case(case) -> WingGeometry:
    """The rectangular wing a case describes ([wing] and the mesh keys of [numerics])."""
    w, nm = case.wing, case.numerics
    return rectangular_wing(w.span, w.chord, w.section, num_chordwise=nm.chordwise, num_spanwise=nm.spanwise,
                            spanwise_spacing=nm.spanwise_spacing, pitch_axis=w.pitch_axis)
