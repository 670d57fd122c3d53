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

A body that is its own mirror image about mid-span, in a symmetric flow, is solved for half of
its panels (:class:`MirrorBodySystem`, docs/method.md §5.6): C_h = C[H, H] + C[H, M(H)] for the
representatives H and their images M(H). Both systems take right-hand sides at their
``receivers`` (all panels, or H) and return full-length doublet vectors.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from tbem.kernels.panels import PanelSet

SELF_INFLUENCE = ("interior", "gauss")


def _set_self_influence(rows: np.ndarray, columns: np.ndarray, mode: str) -> None:
    """Set C_ii in place: row k of ``rows`` is panel ``columns[k]``'s (docs/method.md §3.2).

    "interior": -1/2; "gauss": -1 minus the rest of the row (each row sums to the interior solid angle).
    """
    k = np.arange(columns.size)
    if mode == "gauss":
        rows[k, columns] = 0.0
        rows[k, columns] = -1.0 - rows.sum(axis=1)
    else:
        rows[k, columns] = -0.5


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
        _set_self_influence(C, diag, self_influence)
        self.C = C
        self.B = kernels.source_potential_matrix(points, panels)
        self._lu = scipy.linalg.lu_factor(C, check_finite=True) if factor else None
        self.receivers = diag

    def source_potential(self, sigma: np.ndarray) -> np.ndarray:
        """``B sigma`` at the receivers: the body sources' potential at the collocation points. [m²/s]"""
        return self.B @ sigma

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


class MirrorBodySystem:
    """The Morino system of a mirror-symmetric body, solved for its representative panels.

    Parameters
    ----------
    panels : PanelSet
        Body panels in the body frame (outward normals), the whole body.
    kernels : module
        A kernel backend.
    mirror : tbem.symmetry.MidSpanMirror
        Panel and strip images; the panels' geometry must be its own mirror image.
    self_influence : {"interior", "gauss"}
        As for :class:`BodySystem`.

    Notes
    -----
    For a symmetric right-hand side the doublets are symmetric, mu[M(j)] = mu[j], so row i of
    the full system is ``sum_{j in H} (C_ij + C_iM(j)) mu_j`` (a self-image column counted once).
    Only the rows of H are built: half of the kernel evaluations of the full matrices, and an
    LU a quarter of the size (an eighth of the work).
    """

    def __init__(self, panels: PanelSet, kernels, mirror, *, self_influence: str = "interior") -> None:
        if self_influence not in SELF_INFLUENCE:
            raise ValueError(f"self_influence = {self_influence!r} is unknown: choose one of {list(SELF_INFLUENCE)}")
        if mirror.num_rows * mirror.num_spanwise != panels.num_panels:
            raise ValueError(f"the mirror maps {mirror.num_rows * mirror.num_spanwise} panels, the body has "
                             f"{panels.num_panels}")
        self.panels = panels
        self.kernels = kernels
        self.mirror = mirror
        reps = mirror.representatives
        self.receivers = reps
        points = panels.centroid[reps]
        rows = kernels.doublet_potential_matrix(points, panels)  # (n_h, N): rows H of the full C
        local = np.arange(reps.size)
        _set_self_influence(rows, reps, self_influence)
        self.C = self._fold(rows)
        self.B = kernels.source_potential_matrix(points, panels)  # (n_h, N): applied to the full sigma
        self._lu = scipy.linalg.lu_factor(self.C, check_finite=True)
        position = np.full(panels.num_panels, -1)
        position[reps] = local
        self._position = position  # full panel index -> representative row (or -1)

    def _fold(self, rows: np.ndarray) -> np.ndarray:
        """(n, N) coefficients on all panels -> (n, n_h) on the representatives (images added)."""
        reps, image = self.mirror.representatives, self.mirror.panel_image
        folded = rows[:, reps].copy()
        distinct = image[reps] != reps
        folded[:, distinct] += rows[:, image[reps][distinct]]
        return folded

    @property
    def num_panels(self) -> int:
        """Number of body panels N (the whole body)."""
        return self.panels.num_panels

    def source_potential(self, sigma: np.ndarray) -> np.ndarray:
        """``B sigma`` at the representatives, for a full and symmetric sigma (N,). [m²/s]"""
        return self.B @ sigma

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Full mu (N,) or (N, k) of the symmetric solution, from rhs at the representatives."""
        return self.mirror.expand(scipy.linalg.lu_solve(self._lu, rhs, check_finite=False))

    def solve_kutta(self, rhs: np.ndarray, W: np.ndarray, upper: np.ndarray, lower: np.ndarray):
        """Solve the symmetric Kutta system (see :meth:`BodySystem.solve_kutta`).

        Parameters
        ----------
        rhs : ndarray of shape (n_h,)
            Right-hand side at the representatives.
        W : ndarray of shape (n_h, N_s)
            Influence of the unit Kutta-row panels of every strip at the representatives.
        upper, lower : ndarray of shape (N_s,)
            Upper and lower TE panel of each strip (full indices).

        Returns
        -------
        mu : ndarray of shape (N,)
            Body doublet strengths (symmetric).
        mu_kutta : ndarray of shape (N_s,)
            Kutta-row strengths (symmetric).
        """
        m = self.mirror
        strips = m.strip_representatives
        W_h = W[:, strips].copy()
        distinct = m.strip_image[strips] != strips
        W_h[:, distinct] += W[:, m.strip_image[strips][distinct]]
        up, low = self._position[upper[strips]], self._position[lower[strips]]
        if np.any(up < 0) or np.any(low < 0):
            raise ValueError("the TE panels of the representative strips must be representatives")
        Y = scipy.linalg.lu_solve(self._lu, rhs, check_finite=False)
        Z = scipy.linalg.lu_solve(self._lu, W_h, check_finite=False)
        mu_kutta = np.linalg.solve(np.eye(strips.size) + Z[up] - Z[low], Y[up] - Y[low])
        return m.expand(Y - Z @ mu_kutta), m.expand(mu_kutta, strips=True)
