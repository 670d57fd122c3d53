"""Surface gradient of a per-panel scalar on a structured surface (docs/method.md §6).

Along each grid line the derivative with respect to arc length (through the panel centroids) is
taken with the 3-point unequal-spacing formula

    f'_0 = [h_-² (f_+ - f_0) + h_+² (f_0 - f_-)] / (h_+ h_- (h_+ + h_-)),

one-sided 3-point at cut edges (the trailing edge, never differenced across since μ jumps there)
and at the last rows before the tips or poles. The same weights applied to the centroid
positions give the grid-line tangent, so the two directional derivatives D_1, D_2 satisfy
``grad_s(f)·t_k = D_k`` consistently; the 2 x 2 system is solved in each panel's plane, which
handles non-orthogonal grids.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

from tbem.geometry.mesh import StructuredSurface


def _weights_along(points: np.ndarray, periodic: bool) -> tuple[np.ndarray, np.ndarray]:
    """Three-point derivative weights along axis 0 of a line of points (n, ..., 3).

    Returns ``(index, weight)`` with index of shape (n, 3) (neighbour rows used by each row) and
    weight of shape (n, ..., 3), so that ``f'_r = sum_k weight[r, ..., k] f[index[r, k]]``.
    """
    n = points.shape[0]
    if n < 3:
        raise ValueError(f"a grid line needs >= 3 panels for 3-point derivatives, got {n}")
    idx = np.empty((n, 3), dtype=int)
    rows = np.arange(n)
    if periodic:
        idx[:, 0], idx[:, 1], idx[:, 2] = (rows - 1) % n, rows, (rows + 1) % n
    else:
        idx[1:-1, 0], idx[1:-1, 1], idx[1:-1, 2] = rows[:-2], rows[1:-1], rows[2:]
        idx[0] = [0, 1, 2]
        idx[-1] = [n - 3, n - 2, n - 1]
    pa, pb, pc = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    hab = np.linalg.norm(pb - pa, axis=-1)
    hbc = np.linalg.norm(pc - pb, axis=-1)
    # Arc-length coordinates of the three nodes relative to the row's own point s_r.
    s = np.stack([np.zeros_like(hab), hab, hab + hbc], axis=-1)
    own = np.ones(n, dtype=int)
    if not periodic:
        own[0], own[-1] = 0, 2
    x = s - np.take_along_axis(s, own.reshape((n,) + (1,) * (s.ndim - 1)), axis=-1)
    # Derivative at x = 0 of the Lagrange basis through the three offsets (x_0, x_1, x_2).
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    w0 = (-(x1 + x2)) / ((x0 - x1) * (x0 - x2))
    w1 = (-(x0 + x2)) / ((x1 - x0) * (x1 - x2))
    w2 = (-(x0 + x1)) / ((x2 - x0) * (x2 - x1))
    return idx, np.stack([w0, w1, w2], axis=-1)


def _line_stencil(centroids: np.ndarray, periodic: bool, axis: int):
    """Neighbour panel indices (N, 3), derivative weights (N, 3) and tangents (N, 3) along one
    grid axis of the (n_i, n_j, 3) centroid grid; panel k = i * n_j + j."""
    n_i, n_j = centroids.shape[:2]
    flat = np.arange(n_i * n_j).reshape(n_i, n_j)
    c = np.moveaxis(centroids, axis, 0)
    ids = np.moveaxis(flat, axis, 0)
    idx, w = _weights_along(c, periodic)  # idx (n, 3) along the line, w (n, m, 3)
    neighbours = ids[idx]  # (n, 3, m)
    neighbours = np.moveaxis(neighbours, 1, -1)  # (n, m, 3)
    tangent = sum(w[..., k][..., None] * c[idx[:, k]] for k in range(3))
    back = lambda a: np.moveaxis(a, 0, axis).reshape(n_i * n_j, *a.shape[2:])  # noqa: E731
    return back(neighbours), back(w), back(tangent)


def gradient_operator(surface: StructuredSurface) -> scipy.sparse.csr_matrix:
    """Sparse (3N, N) operator of :func:`surface_gradient`: rows 3k..3k+2 give grad_s at panel k.

    The surface gradient is linear in the panel values, so for a rigid body it is built once (in
    the body frame) and applied each step; a rotated body rotates its gradients.
    """
    panels = surface.panels
    n_i, n_j = surface.shape
    c = panels.centroid.reshape(n_i, n_j, 3)
    nb1, w1, t1 = _line_stencil(c, surface.periodic_i, axis=0)
    nb2, w2, t2 = _line_stencil(c, False, axis=1)
    n = panels.normal
    # Orthonormal in-plane frame (l, m): l along the projected t1.
    l = t1 - np.einsum("nk,nk->n", t1, n)[:, None] * n
    l /= np.linalg.norm(l, axis=1)[:, None]
    m = np.cross(n, l)
    a11 = np.einsum("nk,nk->n", t1, l)
    a12 = np.einsum("nk,nk->n", t1, m)
    a21 = np.einsum("nk,nk->n", t2, l)
    a22 = np.einsum("nk,nk->n", t2, m)
    det = a11 * a22 - a12 * a21
    # grad = gl l + gm m with gl = (D1 a22 - a12 D2)/det, gm = (a11 D2 - a21 D1)/det.
    c1 = (a22[:, None] * l - a21[:, None] * m) / det[:, None]  # coefficient vector of D1
    c2 = (a11[:, None] * m - a12[:, None] * l) / det[:, None]  # coefficient vector of D2
    num = panels.num_panels
    rows, cols, vals = [], [], []
    for nb, w, coef in ((nb1, w1, c1), (nb2, w2, c2)):
        for comp in range(3):
            rows.append(np.repeat(3 * np.arange(num) + comp, 3))
            cols.append(nb.reshape(-1))
            vals.append((w * coef[:, comp:comp + 1]).reshape(-1))
    return scipy.sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * num, num)
    )


def surface_gradient(surface: StructuredSurface, values: np.ndarray) -> np.ndarray:
    """Tangential gradient of a per-panel scalar field.

    Parameters
    ----------
    surface : StructuredSurface
        The panels, with their grid structure.
    values : ndarray of shape (N,)
        One value per panel, e.g. the doublet strength mu. [unit]

    Returns
    -------
    ndarray of shape (N, 3)
        ``grad_s(values)`` at the panel centroids, in each panel's plane. [unit/m]
    """
    return (gradient_operator(surface) @ np.asarray(values, dtype=float)).reshape(-1, 3)
