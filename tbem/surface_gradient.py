"""Surface gradient of a per-panel scalar on a structured surface (METHOD.md §6).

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


def _directional(values: np.ndarray, centroids: np.ndarray, periodic: bool, axis: int):
    """Derivative of values and of centroids along one grid axis of (n_i, n_j, ...) arrays."""
    v = np.moveaxis(values, axis, 0)
    c = np.moveaxis(centroids, axis, 0)
    idx, w = _weights_along(c, periodic)
    dv = sum(w[..., k].reshape(w.shape[:-1] + (1,) * (v.ndim - 2)) * v[idx[:, k]] for k in range(3))
    dc = sum(w[..., k][..., None] * c[idx[:, k]] for k in range(3))
    return np.moveaxis(dv, 0, axis), np.moveaxis(dc, 0, axis)


def surface_gradient(surface: StructuredSurface, values: np.ndarray) -> np.ndarray:
    """Tangential gradient of a per-panel scalar field.

    Parameters
    ----------
    surface : StructuredSurface
        The panels, with their grid structure.
    values : ndarray of shape (N,)
        One value per panel, e.g. the doublet strength μ. [unit]

    Returns
    -------
    ndarray of shape (N, 3)
        ``grad_s(values)`` at the panel centroids, in each panel's plane. [unit/m]
    """
    panels = surface.panels
    n_i, n_j = surface.shape
    f = np.asarray(values, dtype=float).reshape(n_i, n_j)
    c = panels.centroid.reshape(n_i, n_j, 3)
    d1, t1 = _directional(f, c, surface.periodic_i, axis=0)
    d2, t2 = _directional(f, c, False, axis=1)
    n = panels.normal
    t1 = t1.reshape(-1, 3)
    t2 = t2.reshape(-1, 3)
    # Orthonormal in-plane frame (l, m): l along the projected t1.
    l = t1 - np.einsum("nk,nk->n", t1, n)[:, None] * n
    l /= np.linalg.norm(l, axis=1)[:, None]
    m = np.cross(n, l)
    a11 = np.einsum("nk,nk->n", t1, l)
    a12 = np.einsum("nk,nk->n", t1, m)
    a21 = np.einsum("nk,nk->n", t2, l)
    a22 = np.einsum("nk,nk->n", t2, m)
    det = a11 * a22 - a12 * a21
    b1 = d1.reshape(-1)
    b2 = d2.reshape(-1)
    gl = (b1 * a22 - a12 * b2) / det
    gm = (a11 * b2 - a21 * b1) / det
    return gl[:, None] * l + gm[:, None] * m
