"""Surface velocity, pressure coefficient and integrated loads (METHOD.md §6).

Frame A (moving with the mean advance, onset +U e_x); SI units. On the body phi = mu, so the
surface velocity relative to the body needs no influence coefficients:

    Q_j = grad_s(mu)_j + (U e_x - V_B,j)_t,

and the unsteady Bernoulli equation with the time derivative taken in the body frame gives

    Cp_j = (p_j - p_inf) / (rho U² / 2) = [ |U e_x - V_B,j|² - |Q_j|² - 2 dmu_j/dt ] / U².

Loads (fluid on body): F = -(rho U²/2) sum_j Cp_j a_j and
M = -(rho U²/2) sum_j Cp_j (c_j - x_ref) x a_j; the nose-up pitch moment about a spanwise axis
is M_theta = -M_z.
"""

from __future__ import annotations

import numpy as np

from tbem.geometry.mesh import StructuredSurface
from tbem.surface_gradient import surface_gradient


def tangential(vectors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Part of each vector (N, 3) tangent to the panel with unit normal (N, 3)."""
    return vectors - np.einsum("nk,nk->n", vectors, normals)[:, None] * normals


def surface_velocity(surface: StructuredSurface, mu: np.ndarray, relative_onset: np.ndarray) -> np.ndarray:
    """Fluid velocity relative to the body at the panel centroids, Q = grad_s mu + (U e_x - V_B)_t.

    Parameters
    ----------
    surface : StructuredSurface
        Body panels in the frame of ``relative_onset``.
    mu : ndarray of shape (N,)
        Doublet strengths (= perturbation potential on the body). [m²/s]
    relative_onset : ndarray of shape (N, 3)
        U e_x - V_B at each centroid. [m/s]

    Returns
    -------
    ndarray of shape (N, 3)
        Q. [m/s]
    """
    return surface_gradient(surface, mu) + tangential(relative_onset, surface.panels.normal)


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


def integrate_loads(surface: StructuredSurface, cp: np.ndarray, dynamic_pressure: float, reference_point):
    """Force and moment of the pressure field on the body.

    Parameters
    ----------
    surface : StructuredSurface
        Body panels (outward vector areas).
    cp : ndarray of shape (N,)
        Pressure coefficient. [-]
    dynamic_pressure : float
        rho U² / 2. [Pa]
    reference_point : array_like of shape (3,)
        Moment reference (the pitch axis). [m]

    Returns
    -------
    force : ndarray of shape (3,)
        F = -q sum Cp a. [N]
    moment : ndarray of shape (3,)
        M = -q sum Cp (c - x_ref) x a. [N m]
    """
    panels = surface.panels
    pa = -dynamic_pressure * cp[:, None] * panels.vector_area
    force = pa.sum(axis=0)
    arm = panels.centroid - np.asarray(reference_point, dtype=float)
    moment = np.cross(arm, pa).sum(axis=0)
    return force, moment
