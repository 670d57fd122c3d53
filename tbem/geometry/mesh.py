"""Structured quadrilateral surface meshes.

A :class:`StructuredSurface` is a grid of nodes ``X[i, j]`` (i = 0..n_i, j = 0..n_j) whose cells
are the panels (i, j), numbered ``k = i * n_j + j``. Panel corners are
``P1 = X[i, j], P2 = X[i, j+1], P3 = X[i+1, j+1], P4 = X[i+1, j]``; if that order makes the
enclosed volume negative, the corner order is reversed so that every normal points into the
fluid (docs/method.md §2). ``periodic_i`` says whether the i-direction closes on itself (a sphere's
longitude); a wing's i-direction is cut at the trailing edge, where finite differences must
never reach across.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tbem.kernels.panels import PanelSet


@dataclass(frozen=True)
class StructuredSurface:
    """A closed surface of ``n_i x n_j`` quadrilateral panels on a structured node grid.

    Parameters
    ----------
    nodes : ndarray of shape (n_i + 1, n_j + 1, 3)
        Node coordinates. [m]
    periodic_i : bool
        True if panel row i = n_i - 1 neighbours row 0 smoothly (no cut).
    """

    nodes: np.ndarray
    periodic_i: bool = False
    flipped: bool = field(init=False, default=False)
    panels: PanelSet = field(init=False, repr=False)

    def __post_init__(self) -> None:
        nodes = np.ascontiguousarray(self.nodes, dtype=np.float64)
        if nodes.ndim != 3 or nodes.shape[2] != 3 or nodes.shape[0] < 2 or nodes.shape[1] < 2:
            raise ValueError(f"nodes must have shape (n_i + 1, n_j + 1, 3) with n_i, n_j >= 1, got {nodes.shape}")
        object.__setattr__(self, "nodes", nodes)
        corners = self._corners(nodes, flipped=False)
        panels = PanelSet.from_corners(corners)
        volume = float(np.sum(np.einsum("nk,nk->n", panels.centroid, panels.vector_area))) / 3.0
        if volume < 0.0:
            object.__setattr__(self, "flipped", True)
            panels = PanelSet.from_corners(self._corners(nodes, flipped=True))
        object.__setattr__(self, "panels", panels)

    @staticmethod
    def _corners(nodes: np.ndarray, flipped: bool) -> np.ndarray:
        p1 = nodes[:-1, :-1]
        p2 = nodes[:-1, 1:]
        p3 = nodes[1:, 1:]
        p4 = nodes[1:, :-1]
        order = (p1, p4, p3, p2) if flipped else (p1, p2, p3, p4)
        return np.stack(order, axis=2).reshape(-1, 4, 3)

    @property
    def shape(self) -> tuple[int, int]:
        """Panel grid shape (n_i, n_j)."""
        return self.nodes.shape[0] - 1, self.nodes.shape[1] - 1

    @property
    def num_panels(self) -> int:
        """Number of panels n_i * n_j."""
        n_i, n_j = self.shape
        return n_i * n_j

    def volume(self) -> float:
        """Enclosed volume ``(1/3) sum_j c_j · a_j`` (> 0 by construction). [m³]"""
        p = self.panels
        return float(np.sum(np.einsum("nk,nk->n", p.centroid, p.vector_area))) / 3.0

    def grid(self, values: np.ndarray) -> np.ndarray:
        """View per-panel values (N, ...) on the panel grid (n_i, n_j, ...)."""
        return np.asarray(values).reshape(self.shape + np.asarray(values).shape[1:])

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> "StructuredSurface":
        """Rigidly moved copy ``x -> R x + t`` (R a proper rotation). [m]"""
        nodes = self.nodes @ np.asarray(rotation, dtype=float).T + np.asarray(translation, dtype=float)
        return StructuredSurface(nodes, periodic_i=self.periodic_i)
