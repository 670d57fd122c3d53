"""Seeded random panels and receivers shared by the kernel tests."""

import numpy as np

from tbem.kernels import PanelSet

_SQUARE = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]])


def random_panels(num: int, seed: int, warp: float = 0.02, spread: float = 2.0) -> np.ndarray:
    """(num, 4, 3) corners: randomly stretched, jittered, warped, rotated and placed quads."""
    rng = np.random.default_rng(seed)
    corners = _SQUARE[None] * np.array([1.0, 1.0, 0.0]) * rng.uniform(0.3, 1.0, (num, 1, 3))
    corners = corners + rng.normal(0.0, 0.03, (num, 4, 3)) * np.array([1.0, 1.0, 0.0])
    corners[:, :, 2] += rng.normal(0.0, warp, (num, 4))
    q, _ = np.linalg.qr(rng.normal(size=(num, 3, 3)))
    q *= np.sign(np.linalg.det(q))[:, None, None]
    return np.einsum("nij,nkj->nki", q, corners) + rng.normal(0.0, spread, (num, 1, 3))


def random_points(num: int, seed: int, spread: float = 2.0) -> np.ndarray:
    """(num, 3) receivers."""
    return np.random.default_rng(seed).normal(0.0, spread, (num, 3))


def near_points(panels: PanelSet, seed: int) -> np.ndarray:
    """Receivers close to panels: just above and below centroids, near edges and corners."""
    rng = np.random.default_rng(seed)
    c, n = panels.centroid, panels.normal
    size = np.sqrt(panels.area)[:, None]
    above = c + 0.05 * size * n
    below = c - 0.05 * size * n
    edge = 0.5 * (panels.corners[:, 0] + panels.corners[:, 1]) + 0.01 * size * rng.normal(size=c.shape)
    corner = panels.corners[:, 2] + 0.01 * size * rng.normal(size=c.shape)
    return np.vstack([above, below, edge, corner])
