"""The flow a saved run implies: perturbation velocity and potential anywhere (public API).

For post-processing (the wake diagnostics, field plots): the body's doublets and sources and the
wake's doublet sheet, given on their structured grids as wake.nc stores them, are summed with
the solver's own kernels and wake evaluators (docs/method.md §3, §5): every doublet panel a
vortex ring with the run's core, the sources exact, the treecode beyond ``fast_wake``'s
threshold. Requires :func:`tbem.init` first.
"""

from __future__ import annotations

import numpy as np

from tbem.geometry.mesh import StructuredSurface
from tbem.kernels import NO_CORE, PanelSet, VortexCore
from tbem.kernels.panels import as_points
from tbem.wake import sheet_corners
from tbem.wake_evaluation import Sheet, evaluator_for


def _sheets(body_nodes, body_mu, body_sigma, wake_nodes, wake_mu):
    doublets, sources = [], []
    if body_nodes is not None:
        body = StructuredSurface(np.asarray(body_nodes, dtype=float))
        shape = tuple(body.shape)
        if body_mu is not None:
            doublets.append(Sheet(body.panels, np.asarray(body_mu, dtype=float).ravel(), (shape,)))
        if body_sigma is not None:
            sources.append(Sheet(body.panels, np.asarray(body_sigma, dtype=float).ravel(), (shape,)))
    if wake_nodes is not None and np.asarray(wake_nodes).shape[0] >= 2:
        wake_nodes = np.asarray(wake_nodes, dtype=float)
        mu = np.asarray(wake_mu, dtype=float)
        if mu.shape != (wake_nodes.shape[0] - 1, wake_nodes.shape[1] - 1):
            raise ValueError(f"wake_mu has shape {mu.shape}; the wake_nodes {wake_nodes.shape[:2]} need "
                             f"{(wake_nodes.shape[0] - 1, wake_nodes.shape[1] - 1)}")
        panels = PanelSet.from_corners(sheet_corners(wake_nodes))
        doublets.append(Sheet(panels, mu.ravel(), (mu.shape,)))
    return doublets, sources


def perturbation_velocity(points, *, body_nodes=None, body_mu=None, body_sigma=None, wake_nodes=None, wake_mu=None,
                          core_radius: float = 0.0, core_model: str = "vatistas", fast_wake: str = "auto",
                          backend: str = "taichi") -> np.ndarray:
    """grad phi at ``points`` (M, 3) [m/s], frame A, the onset flow U e_x not included.

    Parameters
    ----------
    points : array_like of shape (M, 3)
        Receivers. [m]
    body_nodes : array_like of shape (n_i + 1, n_j + 1, 3), optional
        The posed body grid (wake.nc ``body_nodes``). [m]
    body_mu, body_sigma : array_like of shape (n_i n_j,), optional
        Body doublet [m²/s] and source [m/s] strengths, row-major on the grid.
    wake_nodes : array_like of shape (R + 1, N_s + 1, 3), optional
        Wake node rows, oldest first (wake.nc ``wake_nodes``, NaN rows dropped). [m]
    wake_mu : array_like of shape (R, N_s), optional
        Wake doublet strength per panel. [m²/s]
    core_radius : float
        Core radius of the doublet rings, as in the roll-up (wake.nc ``core_radius``). [m]
    core_model : {"vatistas", "rosenhead"}
        The core (wake.nc ``core_model``; Vatistas of order 2, or Rosenhead-Moore).
    fast_wake : {"auto", "on", "off"}
        As ``numerics.fast_wake``.
    backend : {"taichi", "numpy"}
        Kernel backend.
    """
    pts = as_points(points)
    core = VortexCore(float(core_radius), core_model, 2.0) if core_radius else NO_CORE
    doublets, sources = _sheets(body_nodes, body_mu, body_sigma, wake_nodes, wake_mu)
    return evaluator_for(fast_wake, backend, core).velocity(pts, doublets, sources)


def perturbation_potential(points, *, body_nodes=None, body_mu=None, body_sigma=None, wake_nodes=None,
                           wake_mu=None, backend: str = "taichi") -> np.ndarray:
    """phi at ``points`` (M,) [m²/s] off the surfaces (Green's identity, docs/method.md §3): the
    doublets' solid angles and the sources' 1/r, exact (no far-field forms)."""
    from tbem.kernels import get_backend

    pts = as_points(points)
    kernels = get_backend(backend)
    doublets, sources = _sheets(body_nodes, body_mu, body_sigma, wake_nodes, wake_mu)
    phi = np.zeros(pts.shape[0])
    for s in doublets:
        phi += kernels.doublet_potential(pts, s.panels, s.strength)
    for s in sources:
        phi += kernels.source_potential(pts, s.panels, s.strength)
    return phi
