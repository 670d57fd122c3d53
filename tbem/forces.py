"""Surface velocity, pressure and integrated loads: the one loads path (docs/method.md §6).

Every solver and every test takes its pressure and loads from :class:`PressureLoads`, so the
force history behind each C_T and eta is the one the analytic checks (sphere, accelerating
sphere, Theodorsen, Garrick, Wagner) test.

Frame A (moving with the mean advance, onset +U e_x); SI units. On the body phi = mu, so the
surface velocity relative to the body needs no influence coefficients:

    Q_j = grad_s(mu)_j + (U e_x - V_B,j)_t,

and the unsteady Bernoulli equation with the time derivative taken in the body frame gives

    Cp_j = (p_j - p_inf) / (rho U² / 2) = [ |U e_x - V_B,j|² - |Q_j|² - 2 dmu_j/dt ] / U².

Loads (fluid on body): F = -(rho U²/2) sum_j Cp_j a_j and
M = -(rho U²/2) sum_j Cp_j (c_j - x_ref) x a_j; the nose-up pitch moment about a spanwise axis
is M_theta = -M_z (:func:`nose_up_moment`, the only place that sign is written).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbem.geometry.mesh import StructuredSurface
from tbem.surface_gradient import gradient_operator


def tangential(vectors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Part of each vector (N, 3) tangent to the panel with unit normal (N, 3)."""
    return vectors - np.einsum("nk,nk->n", vectors, normals)[:, None] * normals


def nose_up_moment(moment) -> float:
    """M_theta = -M_z: the nose-up pitch moment of a moment vector (frame A) about z. [N m]

    theta > 0 lifts the leading edge (x points from LE to TE, y up), a rotation by -theta about z.
    """
    m = -np.asarray(moment, dtype=float)[..., 2]
    return float(m) if m.ndim == 0 else m


def pressure_coefficient(q: np.ndarray, relative_onset: np.ndarray, speed: float, dmu_dt=None) -> np.ndarray:
    """Cp = [|U e_x - V_B|² - |Q|² - 2 dmu/dt] / U² (unsteady Bernoulli, body-frame derivative).

    Parameters
    ----------
    q : ndarray of shape (N, 3)
        Surface velocity relative to the body. [m/s]
    relative_onset : ndarray of shape (N, 3)
        U e_x - V_B. [m/s]
    speed : float
        Reference speed U. [m/s]
    dmu_dt : ndarray of shape (N,) or None
        Body-frame time derivative of mu; None for steady flow. [m²/s²]
    """
    cp = (np.einsum("nk,nk->n", relative_onset, relative_onset) - np.einsum("nk,nk->n", q, q)) / speed**2
    if dmu_dt is not None:
        cp = cp - 2.0 * np.asarray(dmu_dt) / speed**2
    return cp


@dataclass(frozen=True)
class Loads:
    """Pressure and loads on the body at one instant (frame A).

    Attributes
    ----------
    q : ndarray of shape (N, 3)
        Fluid velocity relative to the body at the centroids. [m/s]
    cp : ndarray of shape (N,)
        Pressure coefficient on rho U² / 2. [-]
    panel_force : ndarray of shape (N, 3)
        Pressure force on each panel, -(rho U²/2) Cp a. [N]
    force : ndarray of shape (3,)
        Total pressure force F. [N]
    moment : ndarray of shape (3,)
        Moment about the reference point (the pitch axis). [N m]
    """

    q: np.ndarray
    cp: np.ndarray
    panel_force: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    @property
    def pitch_moment(self) -> float:
        """Nose-up moment about the pitch axis, M_theta = -M_z. [N m]"""
        return nose_up_moment(self.moment)


class PressureLoads:
    """Pressure and loads of a rigid body, posed anywhere: the surface gradient is built once.

    Parameters
    ----------
    surface : StructuredSurface
        The body in its own (body) frame; outward normals.

    Notes
    -----
    Rigid motions commute with the surface gradient, so grad_s(mu) is taken in the body frame and
    rotated into frame A: one sparse operator serves every pose of the run.
    """

    def __init__(self, surface: StructuredSurface) -> None:
        self.surface = surface
        self.gradient = gradient_operator(surface)

    def __call__(self, mu: np.ndarray, relative_onset: np.ndarray, *, speed: float, density: float,
                 rotation: np.ndarray | None = None, pivot=None, dmu_dt=None) -> Loads:
        """Loads of the doublet solution ``mu`` on the body posed at x_A = pivot + R x_B.

        Parameters
        ----------
        mu : ndarray of shape (N,)
            Doublet strengths (= perturbation potential on the body). [m²/s]
        relative_onset : ndarray of shape (N, 3)
            U e_x - V_B at each centroid, frame A. [m/s]
        speed, density : float
            Reference speed U [m/s] and fluid density rho [kg/m³].
        rotation : ndarray of shape (3, 3) or None
            R of the pose (None: identity).
        pivot : array_like of shape (3,) or None
            Body-frame origin in frame A, the moment reference (None: the origin). [m]
        dmu_dt : ndarray of shape (N,) or None
            Body-frame dmu/dt; None for steady flow. [m²/s²]
        """
        R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        x_p = np.zeros(3) if pivot is None else np.asarray(pivot, dtype=float)
        panels = self.surface.panels
        normal = panels.normal @ R.T
        grad = (self.gradient @ np.asarray(mu, dtype=float)).reshape(-1, 3) @ R.T
        q = grad + tangential(relative_onset, normal)
        cp = pressure_coefficient(q, relative_onset, speed, dmu_dt)
        panel_force = -(0.5 * density * speed**2) * cp[:, None] * (panels.vector_area @ R.T)
        arm = panels.centroid @ R.T  # c_A - x_p
        return Loads(q, cp, panel_force, panel_force.sum(axis=0), np.cross(arm, panel_force).sum(axis=0))


def step_thrust(history: dict):
    """Per-step thrust T = -F_x [N] of a Simulation history, with the impulses of the pitch rate's
    jumps in the step spread over it (``impulse_force``; docs/method.md §8.2). The one definition
    that the summary and the solver's periodicity check share."""
    return -history["force"][:, 0] - history["impulse_force"][:, 0]
