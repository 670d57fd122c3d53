"""Mid-span mirror symmetry of a structured wing and its wake (docs/method.md §5.6).

A wing that is mirror-symmetric about its mid-span plane z = 0, moving in that plane (heave
along y, pitch about z, onset along x: every case tbem runs today), has a mirror-symmetric flow:
mu(x, y, -z) = mu(x, y, z), and the velocity at the image point is the image of the velocity,
u(M p) = M u(p) with M = diag(1, 1, -1) (Katz & Plotkin §12.2). The solver then

* solves for the doublets of one half of the body only (the other half is their image);
* evaluates the wake's potential at half of the collocation points;
* evaluates the roll-up velocity at half of the wake nodes and mirrors it to the rest,

while every sheet keeps both halves as sources. That halves the receivers (the pair count of the
two O(N N_w) evaluations) and quarters the Woodbury update, and it keeps the wake symmetric by
construction: a full solve only keeps it to round-off, which a free wake amplifies.

Index conventions are those of :class:`tbem.geometry.mesh.StructuredSurface`: panel (i, j) is
``i * N_s + j`` with j the spanwise index from -s/2 to +s/2; strip j is the spanwise panel
column; wake node column j runs over the N_s + 1 trailing-edge nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The reflection z -> -z.
MIRROR = np.array([1.0, 1.0, -1.0])


@dataclass(frozen=True)
class MidSpanMirror:
    """Index maps of the mirror image z -> -z on a structured (rows x N_s) wing.

    Attributes
    ----------
    num_rows : int
        Panel rows around the section (2 N_c).
    num_spanwise : int
        Spanwise panels N_s.
    panel_image : ndarray of shape (num_rows * N_s,)
        Index of each panel's image panel.
    representatives : ndarray of shape (n_half,)
        The panels solved for: spanwise index j >= (N_s - 1) / 2 (the middle column, if N_s is
        odd, is its own image).
    strip_image, strip_representatives : ndarray
        The same for the strips (spanwise panel columns).
    column_image, column_representatives : ndarray
        The same for the N_s + 1 node columns (the trailing-edge and wake node columns).
    """

    num_rows: int
    num_spanwise: int
    panel_image: np.ndarray
    representatives: np.ndarray
    strip_image: np.ndarray
    strip_representatives: np.ndarray
    column_image: np.ndarray
    column_representatives: np.ndarray

    @classmethod
    def of_nodes(cls, nodes: np.ndarray) -> "MidSpanMirror | None":
        """The mirror of a structured node grid (rows + 1, N_s + 1, 3), or None if the grid is
        not exactly (bitwise) its own image about z = 0 with the columns reversed."""
        nodes = np.asarray(nodes, dtype=float)
        if nodes.ndim != 3 or nodes.shape[2] != 3 or nodes.shape[1] < 3:
            return None
        image = nodes[:, ::-1] * MIRROR
        if not np.array_equal(image, nodes):
            return None
        return cls.of_shape(nodes.shape[0] - 1, nodes.shape[1] - 1)

    @classmethod
    def of_shape(cls, num_rows: int, num_spanwise: int) -> "MidSpanMirror":
        """Index maps of a (num_rows x num_spanwise) panel grid (geometry not checked)."""
        j = np.arange(num_spanwise)
        strip_image = num_spanwise - 1 - j
        strip_rep = j[j >= strip_image]
        c = np.arange(num_spanwise + 1)
        column_image = num_spanwise - c
        column_rep = c[c >= column_image]
        rows = np.arange(num_rows)
        panel_image = (rows[:, None] * num_spanwise + strip_image[None]).ravel()
        reps = (rows[:, None] * num_spanwise + strip_rep[None]).ravel()
        return cls(num_rows, num_spanwise, panel_image, reps, strip_image, strip_rep, column_image, column_rep)

    @property
    def num_half(self) -> int:
        """Panels solved for."""
        return self.representatives.size

    def expand(self, values_rep: np.ndarray, *, strips: bool = False) -> np.ndarray:
        """Full panel (or strip) values from the representatives' values (symmetric field)."""
        reps, image = ((self.strip_representatives, self.strip_image) if strips
                       else (self.representatives, self.panel_image))
        size = self.num_spanwise if strips else self.num_rows * self.num_spanwise
        out = np.empty((size,) + np.shape(values_rep)[1:])
        out[image[reps]] = values_rep
        out[reps] = values_rep
        return out

    def mirror_columns(self, velocity_rep: np.ndarray) -> np.ndarray:
        """Full node-column vectors (..., N_s + 1, 3) from those of the representative columns
        (..., n_rep, 3): the image columns get M u; a column on the plane gets u_z = 0 exactly."""
        shape = velocity_rep.shape[:-2] + (self.num_spanwise + 1, 3)
        out = np.empty(shape)
        reps = self.column_representatives
        out[..., self.column_image[reps], :] = velocity_rep * MIRROR
        out[..., reps, :] = velocity_rep
        on_plane = reps[self.column_image[reps] == reps]
        out[..., on_plane, 2] = 0.0
        return out
