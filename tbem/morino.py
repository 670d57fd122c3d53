"""Morino (Dirichlet) system of a rigid closed body, factored once (docs/method.md §3-§4).

With a fictitious interior potential phi_i = 0, collocation at each panel centroid approached
from inside gives, for every body panel i,

    sum_j C_ij mu_j + sum_w C_iw mu_w + sum_j B_ij sigma_j = 0,
    C_ij = Omega_j(c_i) / (4 pi),  C_ii = -1/2,  B_ij = -(1/4 pi) int_j dS / r.

For a rigid body C and B are constant in the body frame (rigid motions preserve distances), so
they are built once and C is LU-factored once. The Kutta row (one wake panel per spanwise strip,
strength mu_K = mu_upperTE - mu_lowerTE = E mu, Morino & Kuo 1974) enters as
(C + W E) mu = b, solved without refactoring by the Woodbury identity:

    Y = C^-1 b,  Z = C^-1 W,  mu_K = (I + E Z)^-1 E Y,  mu = Y - Z mu_K.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from tbem.kernels.panels import PanelSet

SELF_INFLUENCE = ("interior", "gauss")


class BodySystem:
    """Body influence matrices C and B of a rigid surface, and the LU factors of C.

    Parameters
    ----------
    panels : PanelSet
        Body panels in the body frame (outward normals).
    kernels : module
        A kernel backend (:func:`tbem.kernels.get_backend`).
    self_influence : {"interior", "gauss"}
        ``"interior"`` sets C_ii = -1/2 (the limit from inside of a flat panel). ``"gauss"`` sets
        C_ii = -1 - sum_{j != i} C_ij so that every row sums exactly to the interior solid angle,
        which absorbs the O(warp) error of non-planar panels (docs/method.md §3.2).
    factor : bool
        LU-factor C now (for :meth:`solve` and :meth:`solve_kutta`); False keeps only the matrices.
    """

    def __init__(self, panels: PanelSet, kernels, *, self_influence: str = "interior", factor: bool = True) -> None:
        if self_influence not in SELF_INFLUENCE:
            raise ValueError(f"self_influence = {self_influence!r} is unknown: choose one of {list(SELF_INFLUENCE)}")
        self.panels = panels
        self.kernels = kernels
        points = panels.centroid
        C = kernels.doublet_potential_matrix(points, panels)
        diag = np.arange(panels.num_panels)
        if self_influence == "gauss":
            C[diag, diag] = 0.0
            C[diag, diag] = -1.0 - C.sum(axis=1)
        else:
            C[diag, diag] = -0.5
        self.C = C
        self.B = kernels.source_potential_matrix(points, panels)
        self._lu = scipy.linalg.lu_factor(C, check_finite=True) if factor else None

    @property
    def num_panels(self) -> int:
        """Number of body panels N."""
        return self.panels.num_panels

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Return ``C^-1 rhs`` for rhs of shape (N,) or (N, k)."""
        if self._lu is None:
            raise RuntimeError("this BodySystem was built with factor=False")
        return scipy.linalg.lu_solve(self._lu, rhs, check_finite=False)

    def solve_kutta(self, rhs: np.ndarray, W: np.ndarray, upper: np.ndarray, lower: np.ndarray):
        """Solve (C + W E) mu = rhs with E mu = mu[upper] - mu[lower] (Woodbury, no refactoring).

        Parameters
        ----------
        rhs : ndarray of shape (N,)
            Right-hand side b (e.g. -B sigma - D mu_wake).
        W : ndarray of shape (N, N_s)
            Influence of the unit-strength Kutta-row wake panels at the collocation points.
        upper, lower : ndarray of shape (N_s,)
            Indices of the upper and lower TE panel of each strip.

        Returns
        -------
        mu : ndarray of shape (N,)
            Body doublet strengths.
        mu_kutta : ndarray of shape (N_s,)
            Kutta-row strengths, equal to mu[upper] - mu[lower].
        """
        Y = self.solve(rhs)
        Z = self.solve(W)
        EY = Y[upper] - Y[lower]
        EZ = Z[upper] - Z[lower]
        mu_kutta = np.linalg.solve(np.eye(len(upper)) + EZ, EY)
        return Y - Z @ mu_kutta, mu_kutta
