"""Steady Morino solution of a wing at incidence with a flat wake (the steady limit, docs/method.md §4).

The wing is posed at pitch theta = alpha about its pitch axis in frame A, where the onset is
U e_x; the wake is one flat doublet panel per spanwise strip leaving the trailing edge along
e_x, of strength mu_K = mu_upperTE - mu_lowerTE (Morino's Kutta condition), long enough
(``wake_length``) that its far edge does not matter. The body matrices are built once in the
body frame and LU-factored once; every incidence is a Woodbury solve (:mod:`tbem.morino`), the
path the unsteady solver takes with its Kutta row.

Reported coefficients use the planform area S = s c and the chord c:

* C_L = F_y / (q S), lift normal to the onset, from the integrated pressure;
* C_L,KJ = 2 sum_j mu_K,j dz_j / (U S), Kutta-Joukowski on the wake doublet jump;
* C_Di, Trefftz-plane induced drag of the trailing sheet (Glauert series fitted to the strip
  circulations, :func:`trefftz_induced_drag`); C_D,p = F_x / (q S), the pressure-integrated drag, which
  needs N_c >= 40 per side to be accurate (docs/method.md §12.1);
* C_M = M_theta / (q S c), nose-up moment about the pitch axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbem.forces import PressureLoads
from tbem.frames import pitch_rotation
from tbem.geometry.mesh import StructuredSurface
from tbem.geometry.wing import WingGeometry
from tbem.kernels import PanelSet, get_backend
from tbem.morino import BodySystem
from tbem.resources import body_memory, largest_panel_count, require_memory
from tbem.validation import require_positive, require_real


@dataclass(frozen=True)
class SteadyResult:
    """Steady solution at one incidence.

    Attributes
    ----------
    alpha : float
        Incidence = pitch angle, nose up. [rad]
    CL, CL_kutta_joukowski, CDi, CD_pressure, CM, CY : float
        Coefficients (see module docstring). [-]
    mu, sigma, cp : ndarray of shape (N,)
        Body doublet [m²/s], source [m/s] and pressure coefficient [-] per panel.
    mu_wake : ndarray of shape (N_s,)
        Wake doublet per strip = bound circulation. [m²/s]
    surface : StructuredSurface
        The posed body in frame A. [m]
    wake_corners : ndarray of shape (N_s, 4, 3)
        The flat wake panels in frame A. [m]
    force, moment : ndarray of shape (3,)
        Pressure force [N] and moment about the pitch axis [N m], frame A.
    """

    alpha: float
    CL: float
    CL_kutta_joukowski: float
    CDi: float
    CD_pressure: float
    CM: float
    CY: float
    mu: np.ndarray
    sigma: np.ndarray
    cp: np.ndarray
    mu_wake: np.ndarray
    surface: StructuredSurface
    wake_corners: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    def coefficients(self) -> dict:
        """The scalar results as a plain dict (JSON-ready)."""
        return {
            "alpha_deg": float(np.degrees(self.alpha)),
            "CL": float(self.CL),
            "CL_kutta_joukowski": float(self.CL_kutta_joukowski),
            "CDi": float(self.CDi),
            "CD_pressure": float(self.CD_pressure),
            "CM": float(self.CM),
            "CY": float(self.CY),
            "panels": int(self.mu.size),
        }


def trefftz_induced_drag(z_nodes: np.ndarray, circulation: np.ndarray) -> float:
    """Induced drag per density, D_i / rho, of a flat trailing sheet (Trefftz plane). [m⁴/s²]

    The strip circulations Gamma_j (on [z_j, z_j+1]) are expanded in the Glauert series
    Gamma(phi) = sum_n b_n sin(n phi), z = -(s/2) cos(phi), fitted by least squares at the strip
    midpoints; then D_i / rho = (pi/8) sum_n n b_n² (lifting-line energy of the sheet). The
    series is exact for an elliptic load and converges spectrally for the smooth-in-phi loads
    of wings, whereas point trailing vortices with midpoint downwash under-predict D_i by
    O(1/N_s) (3% at N_s = 40: measured in tests/test_steady_wing.py).
    """
    z = np.asarray(z_nodes, dtype=float)
    gamma = np.asarray(circulation, dtype=float)
    half = 0.5 * (z[-1] - z[0])
    zm = 0.5 * (z[1:] + z[:-1]) - 0.5 * (z[-1] + z[0])
    phi = np.arccos(np.clip(-zm / half, -1.0, 1.0))
    modes = np.arange(1, gamma.size + 1)
    basis = np.sin(np.outer(phi, modes))
    b, *_ = np.linalg.lstsq(basis, gamma, rcond=1e-10)
    return float(np.pi / 8.0 * np.sum(modes * b**2))


class SteadySolver:
    """Steady solutions of one wing at any incidence, sharing one factored body system.

    Parameters
    ----------
    wing : WingGeometry
        The wing in its body frame.
    speed : float
        Onset speed U. [m/s]
    density : float
        Fluid density rho. [kg/m³]
    backend : {"taichi", "numpy"}
        Kernel backend.
    wake_length : float or None
        Length of the flat wake; None gives 1000 spans. [m]
    self_influence : {"interior", "gauss"}
        Diagonal of C (:class:`tbem.morino.BodySystem`).
    """

    def __init__(self, wing: WingGeometry, *, speed: float = 1.0, density: float = 1000.0,
                 backend: str = "taichi", wake_length: float | None = None,
                 self_influence: str = "interior") -> None:
        self.wing = wing
        self.speed = require_positive("speed", speed, unit="m/s")
        self.density = require_positive("density", density, unit="kg/m^3")
        self.kernels = get_backend(backend)
        self.wake_length = 1000.0 * wing.span if wake_length is None else require_positive(
            "wake_length", wake_length, unit="m")
        n = wing.surface.num_panels
        require_memory(body_memory(n), f"a steady solve of {n} body panels",
                       f"fewer panels (at most about {largest_panel_count()} = 2 x chordwise x spanwise)")
        self.system = BodySystem(wing.surface.panels, self.kernels, self_influence=self_influence)
        self.loads = PressureLoads(wing.surface)

    def solve(self, alpha: float) -> SteadyResult:
        """Solve at incidence ``alpha`` [rad] (nose up, |alpha| < 90 deg)."""
        alpha = require_real("alpha", alpha, minimum=-np.pi / 2, maximum=np.pi / 2,
                             include_minimum=False, include_maximum=False, unit="rad")
        wing = self.wing
        R = pitch_rotation(alpha)
        body = wing.surface.transformed(R, np.zeros(3))
        panels = body.panels
        onset = np.array([self.speed, 0.0, 0.0])
        sigma = -panels.normal @ onset  # n·(V_B - U e_x) with V_B = 0
        te = body.nodes[0]
        far = te + self.wake_length * np.array([1.0, 0.0, 0.0])
        wake_corners = np.stack([te[:-1], te[1:], far[1:], far[:-1]], axis=1)
        wake = PanelSet.from_corners(wake_corners)
        W = self.kernels.doublet_potential_matrix(panels.centroid, wake)
        mu, mu_k = self.system.solve_kutta(-self.system.B @ sigma, W, wing.te_upper, wing.te_lower)

        relative_onset = np.broadcast_to(onset, panels.centroid.shape)
        loads = self.loads(mu, relative_onset, speed=self.speed, density=self.density, rotation=R)
        cp, force, moment = loads.cp, loads.force, loads.moment
        qdyn = 0.5 * self.density * self.speed**2
        area = wing.planform_area
        dz = np.diff(te[:, 2])
        CL_kj = 2.0 * float(np.sum(mu_k * dz)) / (self.speed * area)
        CDi = trefftz_induced_drag(te[:, 2], mu_k) / (0.5 * self.speed**2 * area)
        return SteadyResult(
            alpha=alpha, CL=force[1] / (qdyn * area), CL_kutta_joukowski=CL_kj, CDi=CDi,
            CD_pressure=force[0] / (qdyn * area), CM=loads.pitch_moment / (qdyn * area * wing.chord),
            CY=force[2] / (qdyn * area), mu=mu, sigma=sigma, cp=cp, mu_wake=mu_k, surface=body,
            wake_corners=wake_corners, force=force, moment=moment,
        )
